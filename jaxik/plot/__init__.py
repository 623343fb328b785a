"""Figures: the paper's Figs. 5-14 and workspace, singularity, error and mechanism plots.

The only part of jaxik that imports matplotlib (``pip install 'jaxik[plot]'``). Functions return
``matplotlib.figure.Figure`` objects built without pyplot, so they work headless; in Jupyter a
figure that ends a cell is shown as PNG (:class:`JaxikFigure`, no ``%matplotlib`` needed);
:func:`write_all` saves every figure atomically as PNG.

Angles are in radians (arguments and axes). Lengths are in the robot's unit: axes say
``(m)`` when the robot has a ``length_unit`` ("m"), ``(length)`` otherwise. Every title and
legend is computed from what the figure draws: a robot with joint limits, passive-joint limits
or link interference gets its own edges and wording.

One module per family of figures: ``_joints`` (Figs. 5-10, 13), ``_position`` (Figs. 11, 12,
14 and the optimal orientation), ``_workspace`` (workspaces, saved sweeps, designs),
``_singularity``, ``_mechanism`` (drawings, ellipses, actuator maps), ``_animation`` and
``_paper`` (the figure set and the files); ``_common`` holds what they share. The kinematics
they draw (:func:`jaxik.distinct_solutions`, :func:`jaxik.fixed_q1_branches`,
:func:`jaxik.inner_pose`) live in jaxik and are re-exported here.
"""

from .._solutions import distinct_solutions as distinct_solutions
from .._solutions import fixed_q1_branches as fixed_q1_branches
from .._solutions import inner_pose as inner_pose
from ._animation import PathFrames as PathFrames
from ._animation import animate_path as animate_path
from ._animation import path_frames as path_frames
from ._common import JaxikFigure as JaxikFigure
from ._free_region import singularity_free_region as singularity_free_region
from ._joints import joint_maps as joint_maps
from ._joints import joint_scatter as joint_scatter
from ._joints import joint_surfaces as joint_surfaces
from ._joints import solution_count as solution_count
from ._mechanism import actuator_maps as actuator_maps
from ._mechanism import draw as draw
from ._mechanism import ellipses as ellipses
from ._mechanism import explore as explore
from ._mechanism import mechanism_modes as mechanism_modes
from ._paper import paper_figures as paper_figures
from ._paper import save as save
from ._paper import write_all as write_all
from ._paper import write_sweep_figures as write_sweep_figures
from ._pareto import pareto as pareto
from ._position import feasibility_q1 as feasibility_q1
from ._position import fixed_q1_maps as fixed_q1_maps
from ._position import position_only_maps as position_only_maps
from ._position import positioning_error_line as positioning_error_line
from ._singularity import singularity_maps as singularity_maps
from ._workspace import design_maps as design_maps
from ._workspace import mode_workspaces as mode_workspaces
from ._workspace import sweep_maps as sweep_maps
from ._workspace import workspace_maps as workspace_maps

__all__ = [
    "JaxikFigure", "inner_pose", "joint_surfaces", "joint_maps", "joint_scatter", "distinct_solutions",
    "solution_count", "fixed_q1_branches", "fixed_q1_maps", "feasibility_q1", "position_only_maps",
    "positioning_error_line", "workspace_maps", "singularity_maps", "draw", "mechanism_modes", "explore",
    "animate_path", "path_frames", "PathFrames", "sweep_maps", "design_maps", "write_sweep_figures", "save",
    "paper_figures", "write_all",
    "ellipses", "actuator_maps", "mode_workspaces", "singularity_free_region", "pareto",
]
