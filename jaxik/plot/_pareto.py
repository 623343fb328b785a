"""The Pareto front of a design trade-off, with a few of its designs drawn as robots."""

from __future__ import annotations

import numpy as np

from .._ik import ik
from .._solutions import inner_pose
from ._common import figure
from ._mechanism import draw


def _picks(front, count):
    """Indices of up to ``count`` efficient points spread along the front (ends first)."""
    eff = np.flatnonzero(np.asarray(front.efficient))
    if eff.size <= count:
        return eff.tolist()
    return eff[np.unique(np.round(np.linspace(0, eff.size - 1, count)).astype(int))].tolist()


def pareto(front, family, *, labels=("objective 1", "objective 2"), designs: int = 3):
    """The front of :func:`jaxik.design.pareto`, and up to ``designs`` of its efficient designs
    drawn as robots (each at a pose deep inside its workspace, :func:`jaxik.inner_pose`, in the
    first working mode valid there).

    Args:
      front: a :class:`jaxik.design.ParetoFront`.
      family: the family it was computed over (a name of ``jaxik.design.FAMILIES`` or a callable
        theta -> Manipulator).
      labels: the two objectives' names, for the axes.
      designs: how many designs to draw (0 for the front alone).

    Returns:
      A :class:`JaxikFigure`: the front (efficient points joined, dominated ones hollow,
      infeasible levels as crosses at their level), then the designs drawn.
    """
    from ..design import FAMILIES

    fam = FAMILIES[family][0] if isinstance(family, str) else family
    if isinstance(designs, bool) or not isinstance(designs, (int, np.integer)) or designs < 0:
        raise ValueError(f"pareto: designs must be an int >= 0, got {designs!r}")
    values, ok, eff = (np.asarray(v) for v in (front.values, front.feasible, front.efficient))
    picks = _picks(front, int(designs))
    fig = figure(4.5 + 3.2 * len(picks), 4.2)
    ax = fig.add_subplot(1, 1 + len(picks), 1)
    order = np.argsort(values[eff, 1])
    ax.plot(values[eff, 1][order], values[eff, 0][order], "o-", color="tab:blue", label="efficient")
    dominated = ok & ~eff
    if dominated.any():
        ax.plot(values[dominated, 1], values[dominated, 0], "o", mfc="none", color="tab:blue", label="dominated")
    if (~ok).any():
        ax.plot(np.asarray(front.levels)[~ok], np.full((~ok).sum(), np.nanmin(values[ok, 0]) if ok.any() else 0.0),
                "x", color="tab:red", label="no feasible design")
    for k, i in enumerate(picks):
        ax.annotate(chr(ord("A") + k), (values[i, 1], values[i, 0]), textcoords="offset points", xytext=(5, 5))
    ax.set_xlabel(labels[1])
    ax.set_ylabel(labels[0])
    ax.set_title("Pareto front")
    ax.legend(fontsize=8)
    for k, i in enumerate(picks):
        robot = fam(np.asarray(front.thetas[i]))
        sub = fig.add_subplot(1, 1 + len(picks), 2 + k)
        x, y, alpha = inner_pose(robot)
        sol = ik(robot, x, y, alpha)
        m = int(np.argmax(np.asarray(sol.valid)))
        draw(robot, np.asarray(sol.q[m]), x, y, alpha, ax=sub,
             title=f"{chr(ord('A') + k)}: {labels[0]} {values[i, 0]:.4g}, {labels[1]} {values[i, 1]:.4g}")
        sub.set_aspect("equal")
        if sub.get_legend() is not None:
            sub.get_legend().remove()
    return fig
