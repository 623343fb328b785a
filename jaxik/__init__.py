"""jaxik: kinematics of planar 3-RRR parallel manipulators in JAX.

Pure, jitted, batched functions over (x, y, alpha) grids; gradients flow through the
pose and the geometry. Conventions (geometry, angles, working modes, the paper's typos):
CONVENTIONS.md in the source repository. Plotting lives in ``jaxik.plot`` (matplotlib).
"""

from ._manipulator import Manipulator as Manipulator
from ._manipulator import elbows as elbows
from ._manipulator import platform_vertices as platform_vertices
from ._ik import MODES as MODES
from ._ik import IKSolution as IKSolution
from ._ik import closure_residual as closure_residual
from ._ik import ik as ik

__version__ = "0.1.0"
from ._jacobians import POSITIONING_ERRORS as POSITIONING_ERRORS
from ._jacobians import Singularity as Singularity
from ._jacobians import characteristic_length as characteristic_length
from ._jacobians import forward_jacobian as forward_jacobian
from ._jacobians import jacobians as jacobians
from ._jacobians import positioning_error as positioning_error
from ._jacobians import singularity as singularity
from ._workspace import Workspace as Workspace
from ._workspace import grid_axis as grid_axis
from ._workspace import SingularityLoci as SingularityLoci
from ._workspace import singularity_loci as singularity_loci
from ._workspace import sweep as sweep
from ._criteria import CRITERIA as CRITERIA
from ._position import RULES as RULES
from ._position import PositionSolution as PositionSolution
from ._position import chain_orientations as chain_orientations
from ._position import ik_position as ik_position
from ._fk import FKSolution as FKSolution
from ._fk import TrackResult as TrackResult
from ._fk import fk as fk
from ._fk import fk_track as fk_track
from ._trajectory import JointPath as JointPath
from ._trajectory import PosePath as PosePath
from ._trajectory import PositionPath as PositionPath
from ._trajectory import fk_path as fk_path
from ._trajectory import ik_path as ik_path
from ._trajectory import position_path as position_path
from ._calibration import PARAMETERS as CALIBRATION_PARAMETERS
from ._calibration import Calibration as Calibration
from ._calibration import calibrate as calibrate
from ._area import annulus_circles as annulus_circles
from ._area import constant_orientation_area as constant_orientation_area
from ._area import workspace_perimeter as workspace_perimeter
from ._area import orientation_volume as orientation_volume
from . import _design as design  # jaxik.design.optimize, .symmetric_family, .FAMILIES
from ._design import DesignResult as DesignResult
