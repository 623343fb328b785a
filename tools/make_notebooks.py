"""Regenerate notebooks/*.ipynb from the cell sources below (outputs are not stored)."""

from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

HERE = Path(__file__).resolve().parent.parent / "notebooks"

SETUP = """import jax
jax.config.update("jax_enable_x64", True)
import numpy as np
import jaxik
from jaxik import plot
robot = jaxik.Manipulator.paper()"""

NOTEBOOKS = {
    "01_quickstart.ipynb": [
        new_markdown_cell("# jaxik quick start\nInverse kinematics of one pose, a drawing, then a grid."),
        new_code_cell(SETUP),
        new_code_cell("sol = jaxik.ik(robot, 0.5, 0.35, np.pi / 6)\n"
                      "for m in range(8):\n"
                      "    print(m, jaxik.MODES[m], bool(sol.valid[m]), np.round(np.asarray(sol.q[m]), 6))"),
        new_code_cell("print('loop closure:', np.abs(np.asarray(jaxik.closure_residual(robot, sol.q, 0.5, 0.35, np.pi / 6))).max())\n"
                      "plot.mechanism_modes(robot)"),
        new_code_cell("xs, ys = np.linspace(-1.5, 2.5, 300), np.linspace(-1.5, 2.5, 300)\n"
                      "grid = jaxik.ik(robot, xs[:, None], ys[None, :], np.pi / 4)\n"
                      "print(grid.q.shape, 'reachable share', float(grid.valid[..., 0].mean()))\n"
                      "plot.joint_maps(robot, np.pi / 4, n=121)"),
    ],
    "02_workspace_and_figures.ipynb": [
        new_markdown_cell("# Workspace and the paper's figures"),
        new_code_cell(SETUP),
        new_code_cell("ws = jaxik.sweep(robot, x=(-1.5, 2.5, 120), y=(-1.5, 2.5, 120), alpha=(-np.pi, np.pi, 24))\n"
                      "ws.summary()"),
        new_code_cell("plot.workspace_maps(robot, n=101, n_alpha=24)"),
        new_code_cell("plot.joint_surfaces(robot, np.pi / 2, n=61)"),
        new_code_cell("plot.singularity_maps(robot, alpha=np.pi / 4, n=161)"),
    ],
    "03_redundancy_and_optimisation.ipynb": [
        new_markdown_cell("# Position-only IK: the paper's rules and the optimal orientation\n"
                          "With only (x, y) given the orientation is free. The paper's crank rule, the hold rule and "
                          "the gradient-based optimum of the RMS positioning error."),
        new_code_cell(SETUP),
        new_code_cell("x, y = np.linspace(-0.5, 1.5, 9), np.full(9, 0.4)\n"
                      "for method, kw in [('crank', {}), ('hold', {'q1': 0.9}), ('optimal', {})]:\n"
                      "    p = jaxik.ik_position(robot, x, y, method=method, **kw)\n"
                      "    print(method, 'valid', np.asarray(p.valid).astype(int), 'cost', np.round(np.asarray(p.cost), 4))"),
        new_code_cell("safe = jaxik.ik_position(robot, x, y, criterion='rms_safe')\n"
                      "cond = jaxik.singularity(robot, safe.q, x, y, safe.alpha).cond\n"
                      "print('rms_safe: cost', np.round(np.asarray(safe.cost), 3), 'cond', np.round(np.asarray(cond), 2))"),
        new_code_cell("plot.positioning_error_line(robot, n=120)"),
    ],
}

for name, cells in NOTEBOOKS.items():
    nb = new_notebook(cells=cells, metadata={"kernelspec": {"name": "python3", "display_name": "Python 3",
                                                            "language": "python"}})
    nbformat.write(nb, HERE / name)
    print("wrote", HERE / name)
