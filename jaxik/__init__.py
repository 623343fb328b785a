"""jaxik: kinematics of planar 3-RRR parallel manipulators in JAX.

Pure, jitted, batched functions over (x, y, alpha) grids; gradients flow through the
pose and the geometry. Conventions (geometry, angles, working modes, the paper's typos):
CONVENTIONS.md in the source repository. Plotting lives in ``jaxik.plot`` (matplotlib).

Angles are radians everywhere (``jaxik.deg(30)`` converts degrees). Results follow the
inputs' dtype, and JAX's default float is float32: call ``jaxik.enable_x64()`` first for
float64 (as the command line does).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

__version__ = "0.1.0"

#: Public name -> (module, name there). Loaded on first use, so that ``import jaxik`` (and the
#: command line, which installs its signal handlers first) does not wait for JAX to import.
_EXPORTS = {
    "Manipulator": ("_manipulator", "Manipulator"),
    "elbows": ("_manipulator", "elbows"),
    "platform_vertices": ("_manipulator", "platform_vertices"),
    "MODES": ("_manipulator", "MODES"),
    "IKSolution": ("_ik", "IKSolution"),
    "closure_residual": ("_ik", "closure_residual"),
    "ik": ("_ik", "ik"),
    "POSITIONING_ERRORS": ("_jacobians", "POSITIONING_ERRORS"),
    "Singularity": ("_jacobians", "Singularity"),
    "characteristic_length": ("_jacobians", "characteristic_length"),
    "forward_jacobian": ("_jacobians", "forward_jacobian"),
    "jacobians": ("_jacobians", "jacobians"),
    "positioning_error": ("_jacobians", "positioning_error"),
    "singularity": ("_jacobians", "singularity"),
    "Workspace": ("_workspace", "Workspace"),
    "grid_axis": ("_numerics", "grid_axis"),
    "SingularityLoci": ("_workspace", "SingularityLoci"),
    "singularity_loci": ("_workspace", "singularity_loci"),
    "sweep": ("_workspace", "sweep"),
    "CRITERIA": ("_criteria", "CRITERIA"),
    "RULES": ("_position", "RULES"),
    "PositionSolution": ("_position", "PositionSolution"),
    "chain_orientations": ("_orientation_search", "chain_orientations"),
    "ik_position": ("_position", "ik_position"),
    "position_failure_reason": ("_position", "position_failure_reason"),
    "FKSolution": ("_fk", "FKSolution"),
    "TrackResult": ("_fk", "TrackResult"),
    "fk": ("_fk", "fk"),
    "fk_track": ("_fk", "fk_track"),
    "JointPath": ("_trajectory", "JointPath"),
    "PosePath": ("_trajectory", "PosePath"),
    "PositionPath": ("_trajectory", "PositionPath"),
    "fk_path": ("_trajectory", "fk_path"),
    "ik_path": ("_trajectory", "ik_path"),
    "position_path": ("_trajectory", "position_path"),
    "PlanStatus": ("_planning", "PlanStatus"),
    "PlannedPath": ("_planning", "PlannedPath"),
    "plan_path": ("_planning", "plan_path"),
    "FixedQ1Branch": ("_solutions", "FixedQ1Branch"),
    "distinct_solutions": ("_solutions", "distinct_solutions"),
    "fixed_q1_branches": ("_solutions", "fixed_q1_branches"),
    "inner_pose": ("_solutions", "inner_pose"),
    "leg_chain_error": ("_solutions", "leg_chain_error"),
    "CALIBRATION_PARAMETERS": ("_calibration", "PARAMETERS"),
    "Calibration": ("_calibration", "Calibration"),
    "calibrate": ("_calibration", "calibrate"),
    "calibration_problems": ("_calibration", "calibration_problems"),
    "annulus_circles": ("_area", "annulus_circles"),
    "constant_orientation_area": ("_area", "constant_orientation_area"),
    "workspace_perimeter": ("_area", "workspace_perimeter"),
    "orientation_volume": ("_area", "orientation_volume"),
    "DesignResult": ("design", "DesignResult"),
    "default_box": ("_workspace", "default_box"),
    "sweep_memory": ("_workspace", "sweep_memory"),
    "Failure": ("_constraints", "Failure"),
    "failure_names": ("_constraints", "failure_names"),
    "ActuatorMaps": ("_statics", "ActuatorMaps"),
    "ActuatorUsage": ("_statics", "ActuatorUsage"),
    "Ellipses": ("_statics", "Ellipses"),
    "PoseTorques": ("_statics", "PoseTorques"),
    "actuator_maps": ("_statics", "actuator_maps"),
    "actuator_usage": ("_statics", "actuator_usage"),
    "ellipses": ("_statics", "ellipses"),
    "joint_torques": ("_statics", "joint_torques"),
    "pose_torques": ("_statics", "pose_torques"),
    "passive_joint_angles": ("_interference", "passive_joint_angles"),
    "deg": ("_units", "deg"),
    "enable_x64": ("_config", "enable_x64"),
    "enable_cache": ("_cache", "enable_cache"),
    "FreeRegion": ("_free_region", "FreeRegion"),
    "singularity_free_region": ("_free_region", "singularity_free_region"),
    "FreeRadius": ("_free_radius", "FreeRadius"),
    "RADIUS_LIMITS": ("_free_radius", "RADIUS_LIMITS"),
    "singularity_free_radius": ("_free_radius", "singularity_free_radius"),
    "Type2Distance": ("_type2", "Type2Distance"),
    "det_measure": ("_type2", "det_measure"),
    "type2_distance": ("_type2", "type2_distance"),
}
#: Submodules loaded on first use as attributes (``jaxik.design.optimize``).
_SUBMODULES = ("design", "plot")
__all__ = sorted(_EXPORTS) + list(_SUBMODULES)


def __getattr__(name):
    if name in _SUBMODULES:
        return importlib.import_module(f".{name}", __name__)
    try:
        module, attr = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'jaxik' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(f".{module}", __name__), attr)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:  # static analysers see the names directly
    from . import design as design
    from . import plot as plot
    from ._area import annulus_circles as annulus_circles
    from ._area import constant_orientation_area as constant_orientation_area
    from ._area import orientation_volume as orientation_volume
    from ._area import workspace_perimeter as workspace_perimeter
    from ._cache import enable_cache as enable_cache
    from ._calibration import PARAMETERS as CALIBRATION_PARAMETERS  # noqa: F401 (public: in __all__ via _EXPORTS)
    from ._calibration import Calibration as Calibration
    from ._calibration import calibrate as calibrate
    from ._calibration import calibration_problems as calibration_problems
    from ._config import enable_x64 as enable_x64
    from ._constraints import Failure as Failure
    from ._constraints import failure_names as failure_names
    from ._criteria import CRITERIA as CRITERIA
    from ._fk import FKSolution as FKSolution
    from ._fk import TrackResult as TrackResult
    from ._fk import fk as fk
    from ._fk import fk_track as fk_track
    from ._free_radius import RADIUS_LIMITS as RADIUS_LIMITS
    from ._free_radius import FreeRadius as FreeRadius
    from ._free_radius import singularity_free_radius as singularity_free_radius
    from ._free_region import FreeRegion as FreeRegion
    from ._free_region import singularity_free_region as singularity_free_region
    from ._ik import IKSolution as IKSolution
    from ._ik import closure_residual as closure_residual
    from ._ik import ik as ik
    from ._interference import passive_joint_angles as passive_joint_angles
    from ._jacobians import POSITIONING_ERRORS as POSITIONING_ERRORS
    from ._jacobians import Singularity as Singularity
    from ._jacobians import characteristic_length as characteristic_length
    from ._jacobians import forward_jacobian as forward_jacobian
    from ._jacobians import jacobians as jacobians
    from ._jacobians import positioning_error as positioning_error
    from ._jacobians import singularity as singularity
    from ._manipulator import MODES as MODES
    from ._manipulator import Manipulator as Manipulator
    from ._manipulator import elbows as elbows
    from ._manipulator import platform_vertices as platform_vertices
    from ._numerics import grid_axis as grid_axis
    from ._orientation_search import chain_orientations as chain_orientations
    from ._planning import PlannedPath as PlannedPath
    from ._planning import PlanStatus as PlanStatus
    from ._planning import plan_path as plan_path
    from ._position import RULES as RULES
    from ._position import PositionSolution as PositionSolution
    from ._position import ik_position as ik_position
    from ._position import position_failure_reason as position_failure_reason
    from ._solutions import FixedQ1Branch as FixedQ1Branch
    from ._solutions import distinct_solutions as distinct_solutions
    from ._solutions import fixed_q1_branches as fixed_q1_branches
    from ._solutions import inner_pose as inner_pose
    from ._solutions import leg_chain_error as leg_chain_error
    from ._statics import ActuatorMaps as ActuatorMaps
    from ._statics import ActuatorUsage as ActuatorUsage
    from ._statics import Ellipses as Ellipses
    from ._statics import PoseTorques as PoseTorques
    from ._statics import actuator_maps as actuator_maps
    from ._statics import actuator_usage as actuator_usage
    from ._statics import ellipses as ellipses
    from ._statics import joint_torques as joint_torques
    from ._statics import pose_torques as pose_torques
    from ._trajectory import JointPath as JointPath
    from ._trajectory import PosePath as PosePath
    from ._trajectory import PositionPath as PositionPath
    from ._trajectory import fk_path as fk_path
    from ._trajectory import ik_path as ik_path
    from ._trajectory import position_path as position_path
    from ._type2 import Type2Distance as Type2Distance
    from ._type2 import det_measure as det_measure
    from ._type2 import type2_distance as type2_distance
    from ._units import deg as deg
    from ._workspace import SingularityLoci as SingularityLoci
    from ._workspace import Workspace as Workspace
    from ._workspace import default_box as default_box
    from ._workspace import singularity_loci as singularity_loci
    from ._workspace import sweep as sweep
    from ._workspace import sweep_memory as sweep_memory
    from .design import DesignResult as DesignResult
