"""Figures: the paper's Figs. 5-14 and workspace, singularity, error and mechanism plots.

The only module that imports matplotlib (``pip install 'jaxik[plot]'``). Functions return
``matplotlib.figure.Figure`` objects built without pyplot, so they work headless; in Jupyter a
figure that ends a cell is shown as PNG (:class:`JaxikFigure`, no ``%matplotlib`` needed);
:func:`write_all` saves every figure atomically as PNG.

Angles are in radians (arguments and axes). Lengths are in the robot's unit: axes say
``(m)`` when the robot has a ``length_unit`` ("m"), ``(length)`` otherwise. Every title and
legend is computed from what the figure draws: a robot with joint limits, passive-joint limits
or link interference gets its own edges and wording.
"""

from __future__ import annotations

import io
from pathlib import Path

import jax.numpy as jnp
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from . import _ik, _position
from ._constraints import FAILURE_NAMES, Failure, describe_failures
from ._io import atomic_path, check_writable_dir
from ._jacobians import jacobians, positioning_error
from ._manipulator import crank_angles, elbows, platform_vertices
from ._orientation_search import chain_orientations
from ._validation import normalize_mode
from ._workspace import default_box, grid_axis, sweep

__all__ = [
    "JaxikFigure", "inner_pose", "joint_surfaces", "joint_maps", "joint_scatter", "distinct_solutions",
    "solution_count", "fixed_q1_branches", "fixed_q1_maps", "feasibility_q1", "position_only_maps",
    "positioning_error_line", "workspace_maps", "singularity_maps", "draw", "mechanism_modes", "explore",
    "animate_path", "sweep_maps", "design_maps", "write_sweep_figures", "save", "paper_figures", "write_all",
    "ellipses", "actuator_maps", "mode_workspaces",
]

_PI_DENOMINATORS = (1, 2, 3, 4, 6, 8, 12)

#: How each constraint's edge of a workspace is drawn: (Failure bit, what it is, colour, colour
#: name in titles, line style, style name in titles). A reach edge is a type-I singularity (a leg
#: stretched or folded); the others are where the robot stops before one.
_EDGES = (
    (Failure.REACH, "type I (reach edge)", "tab:green", "green", "-", ""),
    (Failure.JOINT_LIMIT, "joint limit", "tab:purple", "purple", "--", " dashed"),
    (Failure.ELBOW_LIMIT, "elbow limit", "tab:brown", "brown", "-.", " dash-dot"),
    (Failure.PLATFORM_JOINT_LIMIT, "platform joint limit", "tab:olive", "olive", ":", " dotted"),
    (Failure.INTERFERENCE, "interference", "magenta", "magenta", "--", " dashed"),
)

#: The robot's optional constraints (field, what it is called in titles) beyond reach.
_CONSTRAINT_FIELDS = (("joint_limits", "joint limits"), ("elbow_limits", "elbow limits"),
                      ("platform_joint_limits", "platform joint limits"), ("link_width", "link interference"))


class JaxikFigure(Figure):
    """A matplotlib Figure that IPython/Jupyter display as PNG (``_repr_png_``) without pyplot
    or an inline backend; everything else is ``matplotlib.figure.Figure``."""

    repr_dpi = 72  # notebook PNGs: modest size (a 15-inch figure is 1080 px wide)

    def _repr_png_(self):
        buf = io.BytesIO()
        self.savefig(buf, format="png", dpi=self.repr_dpi)
        return buf.getvalue()


def _figure(w=12.0, h=4.0, layout="constrained"):
    """A JaxikFigure on an Agg canvas; layout 'compressed' for rows of equal-aspect maps."""
    fig = JaxikFigure(figsize=(w, h), dpi=100, layout=layout)
    FigureCanvasAgg(fig)
    return fig


# -- Units and wording computed from the robot ------------------------------------------------

def _unit(robot):
    """The robot's length unit for labels: its ``length_unit`` when set, else "length"."""
    unit = getattr(robot, "length_unit", None)
    return str(unit) if unit else "length"


def _xy_labels(robot, point="S"):
    """Axis labels of a map over the point's coordinates, e.g. ("xS (m)", "yS (m)")."""
    u = _unit(robot)
    return f"x{point} ({u})", f"y{point} ({u})"


def _constraints(robot):
    """Names of the constraints the robot models beyond reach (empty for a plain robot)."""
    return [name for field, name in _CONSTRAINT_FIELDS if getattr(robot, field, None) is not None]


def _not_valid(robot):
    """What an empty cell means for this robot: "unreachable", or "not valid (out of reach or
    beyond its joint limits, ...)" when the robot models more than reach."""
    names = _constraints(robot)
    return "unreachable" if not names else f"not valid (out of reach or {_join(names)})"


def _valid_word(robot):
    return "reachable" if not _constraints(robot) else "valid"


def _join(names, last="or"):
    names = list(names)
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + f" {last} " + names[-1]


def _alpha_label(alpha):
    """An orientation for a title: a simple multiple of pi as such ("π/4", "-2π/3"), any other
    value in radians ("0.3 rad")."""
    alpha = float(alpha)
    if alpha == 0:
        return "0"
    for d in _PI_DENOMINATORS:
        k = alpha * d / np.pi
        if abs(k - round(k)) < 1e-9 and 0 < abs(round(k)) <= 2 * d:
            k = int(round(k))
            num = {1: "π", -1: "-π"}.get(k, f"{k}π")
            return num if d == 1 else f"{num}/{d}"
    return f"{alpha:.4g} rad"


def _share(f):
    """A fraction as a short percentage: 0.973 -> "97%", 0.004 -> "0.4%"."""
    p = 100 * float(f)
    return f"{p:.0f}%" if p >= 9.5 else f"{p:.2g}%"


def _has_paths(cs):
    """Whether a contour set drew any line."""
    return any(len(p.vertices) for p in cs.get_paths())


def _title_lines(items, per_line=2):
    """Items joined ", " with a line break after every ``per_line``."""
    return "\n".join(", ".join(items[i:i + per_line]) for i in range(0, len(items), per_line))


def _axes3d(fig, robot, rows, cols, k, zlabel, title):
    """A 3-D axes over (xS, yS) with few ticks and room for the axis labels."""
    from matplotlib.ticker import MaxNLocator

    ax = fig.add_subplot(rows, cols, k, projection="3d")
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(4))
    ax.set_box_aspect(None, zoom=0.82)
    ax.set_title(title)
    xl, yl = _xy_labels(robot)
    ax.set_xlabel(xl, labelpad=12)
    ax.set_ylabel(yl, labelpad=12)
    ax.set_zlabel(zlabel, labelpad=6)
    ax.tick_params(labelsize=8, pad=0)
    return ax


def _map_axes(fig, robot, rows, cols, k, title):
    """A 2-D axes over (xS, yS), equal aspect, with the base triangle drawn."""
    ax = fig.add_subplot(rows, cols, k)
    _draw_base(ax, robot)
    xl, yl = _xy_labels(robot)
    ax.set(xlabel=xl, ylabel=yl, title=title, aspect="equal")
    return ax


# -- Edges of a workspace, told apart by the constraint that fails outside ---------------------

def _next_to(mask):
    """(nx, ny) bool: cells with a 4-neighbour in ``mask``."""
    out = np.zeros_like(mask)
    out[1:] |= mask[:-1]
    out[:-1] |= mask[1:]
    out[:, 1:] |= mask[:, :-1]
    out[:, :-1] |= mask[:, 1:]
    return out


def _boundary_failures(valid, failed):
    """The constraint that ends the valid set, per cell just outside it.

    Args:
      valid: (nx, ny) bool, the cells valid in one working mode.
      failed: (nx, ny, 3) uint8 :class:`~jaxik.Failure` bits per leg of that mode
        (``ik(..., reasons=True).failed``).

    Returns:
      (nx, ny) int: the or of the legs' bits of each invalid cell with a valid 4-neighbour
      (the outer side of a boundary cell), 0 elsewhere. ``REACH`` marks a reach edge (a leg
      stretched or folded: a type-I singularity); the other bits, the robot's limits and
      interference.
    """
    valid = np.asarray(valid, bool)
    bits = np.bitwise_or.reduce(np.asarray(failed).astype(np.int64), axis=-1)
    return np.where(~valid & _next_to(valid), bits, 0)


def _draw_edges(ax, xs, ys, valid, failed, lw=1.2):
    """Draw each constraint's edge of the valid set (between valid cells and cells failing that
    constraint, :data:`_EDGES` styles); returns the title items of the edges drawn."""
    outer = _boundary_failures(valid, failed)
    bits = np.bitwise_or.reduce(np.asarray(failed).astype(np.int64), axis=-1)
    drawn = []
    for flag, what, colour, colour_name, ls, style in _EDGES:
        if not (outer & int(flag)).any():
            continue
        side = ~valid & (bits & int(flag) != 0)
        field = np.ma.masked_array(np.where(valid, 1.0, -1.0), mask=~(valid | side))
        cs = ax.contour(xs, ys, field.T, levels=[0], colors=colour, linestyles=ls, linewidths=lw)
        if _has_paths(cs):
            drawn.append(f"{colour_name}{style}: {what}")
    return drawn


def _draw_type2(ax, xs, ys, det, lw=1.2):
    """The det A = 0 curve (black) where det changes sign; its title item, or []."""
    det = np.asarray(det, float)
    if not (np.isfinite(det).any() and np.nanmin(det) < 0 < np.nanmax(det)):
        return []
    cs = ax.contour(xs, ys, det.T, levels=[0], colors="k", linewidths=lw)
    return ["black: type II"] if _has_paths(cs) else []


def _mode_fields(robot, alpha, xs, ys):
    """Every mode's fields on a grid at one orientation, in one IK and one Jacobian call:
    valid (nx, ny, 8), failed (nx, ny, 8, 3) Failure bits, det A (nx, ny, 8), NaN where not
    valid (the field :func:`jaxik.singularity_loci` gives per mode)."""
    sol = _ik.ik(robot, xs[:, None], ys[None, :], alpha, reasons=True)
    valid = np.asarray(sol.valid)
    q = jnp.where(sol.valid[..., None], sol.q, 0.0)
    mat_a, _ = jacobians(robot, q, xs[:, None, None], ys[None, :, None], alpha)
    det = np.where(valid, np.linalg.det(np.asarray(mat_a)), np.nan)
    return valid, np.asarray(sol.failed), det


# -- The paper's figures ------------------------------------------------------------------------

def inner_pose(robot, n=31, n_alpha=12):
    """A pose deep inside the workspace, to draw any robot at.

    Among the poses of a coarse grid over :func:`jaxik.default_box` and ``n_alpha``
    orientations that are valid in some mode, the one with the largest smallest reach margin
    of the three legs (ties: the smallest |alpha|).

    Args:
      robot: the mechanism.
      n: grid points per axis.
      n_alpha: orientations over [-pi, pi).

    Returns:
      (x, y, alpha): three floats (lengths in the robot's unit, alpha in radians).

    Raises:
      ValueError: no pose of the grid is valid.
    """
    xs, ys = _grid(robot, n)
    al = np.linspace(-np.pi, np.pi, n_alpha, endpoint=False)
    X, Y, A = np.meshgrid(xs, ys, al, indexing="ij")
    sol = _ik.ik(robot, X, Y, A)
    score = np.where(np.asarray(sol.valid).any(-1), np.asarray(sol.margin).min(-1), -np.inf)
    k = np.unravel_index(np.argmax(score - 1e-9 * np.abs(A)), score.shape)  # ties: the smallest |alpha|
    if not np.isfinite(score[k]):
        raise ValueError("no pose of the grid is reachable: the robot has an empty workspace")
    return float(X[k]), float(Y[k]), float(A[k])


def _grid(robot, n):
    xlo, xhi, ylo, yhi = default_box(robot)
    return grid_axis(xlo, xhi, n), grid_axis(ylo, yhi, n)


def joint_surfaces(robot, alpha, mode=0, n=121, title=None):
    """Figs. 5-7: q1, q2, q3 over (xS, yS) at a fixed orientation as 3-D surfaces.

    Args:
      robot: the mechanism.
      alpha: the orientation (radians).
      mode: working mode 0..7 (or a sign triple).
      n: grid points per axis over :func:`jaxik.default_box`.
      title: the figure title (default: computed).

    Returns:
      A :class:`JaxikFigure` with three 3-D axes; cells not valid in the mode are left out.
    """
    xs, ys = _grid(robot, n)
    sol = _ik.ik(robot, xs[:, None], ys[None, :], alpha, mode=mode)
    q = np.asarray(sol.q)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    fig = _figure(15, 5)
    for i in range(3):
        ax = _axes3d(fig, robot, 1, 3, i + 1, f"q{i + 1} (rad)", f"q{i + 1}")
        Z = np.ma.masked_invalid(_break_wraps(q[..., i]))
        ax.plot_surface(X, Y, Z, cmap="viridis", rstride=1, cstride=1, linewidth=0, antialiased=False)
    mode = normalize_mode(mode, "joint_surfaces")
    fig.suptitle(title or f"Joint angles over (xS, yS) for α = {_alpha_label(alpha)}, working mode {mode} "
                 f"({_mode_signs(mode)}); blank: {_not_valid(robot)}")
    return fig


def _break_wraps(z):
    """NaN where an angle map jumps by more than pi to a neighbour (the +-pi wrap), so a
    surface is cut there instead of drawing a wall."""
    z = np.array(z, float)
    jump = np.zeros(z.shape, bool)
    for axis in (0, 1):
        d = np.abs(np.diff(z, axis=axis)) > np.pi
        lo = [slice(None)] * 2
        hi = [slice(None)] * 2
        lo[axis], hi[axis] = slice(None, -1), slice(1, None)
        jump[tuple(lo)] |= d
        jump[tuple(hi)] |= d
    z[jump] = np.nan
    return z


def _mode_signs(mode):
    return "".join("+" if s > 0 else "-" for s in _ik.MODES[mode])


def joint_maps(robot, alpha, mode=0, n=121, title=None):
    """Fig. 10: q1, q2, q3 over (xS, yS) at a fixed orientation as colour maps.

    Args:
      robot: the mechanism.
      alpha: the orientation (radians).
      mode: working mode 0..7 (or a sign triple).
      n: grid points per axis over :func:`jaxik.default_box`.
      title: the figure title (default: computed).

    Returns:
      A :class:`JaxikFigure` with three maps (and their colorbars); cells not valid in the
      mode are white.
    """
    xs, ys = _grid(robot, n)
    q = np.asarray(_ik.ik(robot, xs[:, None], ys[None, :], alpha, mode=mode).q)
    fig = _figure(15, 4.4, "compressed")
    for i in range(3):
        ax = _map_axes(fig, robot, 1, 3, i + 1, f"q{i + 1}")
        m = ax.pcolormesh(xs, ys, np.ma.masked_invalid(q[..., i]).T, cmap="twilight", vmin=-np.pi, vmax=np.pi,
                          shading="nearest", zorder=-1)
        fig.colorbar(m, ax=ax, label=f"q{i + 1} (rad), wrapped to (-π, π]")
    mode = normalize_mode(mode, "joint_maps")
    fig.suptitle(title or f"Joint angles over (xS, yS) for α = {_alpha_label(alpha)}, mode {mode}; "
                 f"white: {_not_valid(robot)}")
    return fig


def joint_scatter(robot, joints=(0, 1, 2), mode=0, n=25, n_alpha=24, title=None):
    """Figs. 9 and 13: joint angles over (xS, yS, alpha) as 3-D scatter plots coloured by the angle.

    Args:
      robot: the mechanism.
      joints: which joints to draw (0-based), one axes each.
      mode: working mode 0..7 (or a sign triple).
      n: grid points per axis over :func:`jaxik.default_box`.
      n_alpha: orientations over [-pi, pi).
      title: the figure title (default: computed).

    Returns:
      A :class:`JaxikFigure` with one 3-D axes per joint; only valid poses are drawn.
    """
    xs, ys = _grid(robot, n)
    al = np.linspace(-np.pi, np.pi, n_alpha, endpoint=False)
    X, Y, A = np.meshgrid(xs, ys, al, indexing="ij")
    sol = _ik.ik(robot, X, Y, A, mode=mode)
    ok = np.asarray(sol.valid)
    q = np.asarray(sol.q)
    fig = _figure(5.5 * len(joints), 5)
    for k, i in enumerate(joints):
        ax = _axes3d(fig, robot, 1, len(joints), k + 1, "α (rad)", f"q{i + 1}")
        sc = ax.scatter(X[ok], Y[ok], A[ok], c=q[ok][:, i], cmap="twilight", vmin=-np.pi, vmax=np.pi, s=2)
        fig.colorbar(sc, ax=ax, shrink=0.6, pad=0.12, label=f"q{i + 1} (rad)")
    names = ", ".join(f"q{i + 1}" for i in joints)
    mode = normalize_mode(mode, "joint_scatter")
    fig.suptitle(title or f"{names} over (xS, yS, α), mode {mode}: {_valid_word(robot)} poses only")
    return fig


def distinct_solutions(q, valid, tol=1e-6):
    """Number of distinct configurations among the working modes of each pose.

    Args:
      q: (..., 8, 3) joint angles (radians) of the 8 modes (:func:`jaxik.ik`'s ``q``).
      valid: (..., 8) bool, the modes that count.
      tol: two modes count once when every angle agrees within ``tol`` (radians, wrapped).

    Returns:
      (...,) int: 0 to 8.
    """
    q, valid = np.asarray(q, float), np.asarray(valid, bool)
    d = np.abs(np.angle(np.exp(1j * (q[..., :, None, :] - q[..., None, :, :])))).max(-1)  # (..., 8, 8)
    same_earlier = (d <= tol) & valid[..., None, :] & np.tri(8, k=-1, dtype=bool)
    return (valid & ~same_earlier.any(-1)).sum(-1)


def _count_summary(robot, count, n_valid, alpha):
    """Fig. 8's title, from the map: which counts occur and on what share of the valid poses,
    and why a pose has fewer than 8 (modes merging, modes not valid)."""
    word = _valid_word(robot)
    inside = count > 0
    if not inside.any():
        return f"Uniqueness at α = {_alpha_label(alpha)}: no pose of the grid is {word}"
    values, freq = np.unique(count[inside], return_counts=True)
    total = freq.sum()
    if values.size == 1:
        head = f"every {word} pose has {values[0]} distinct configuration{'s' if values[0] != 1 else ''}"
        if values[0] == 8:
            head += " (one per working mode)"
    else:
        head = f"a {word} pose has " + _join([f"{v} ({_share(f / total)})" for v, f in
                                               zip(values[::-1], freq[::-1])]) + " distinct configurations"
    why = []
    merged = inside & (count < n_valid)
    if merged.any():
        why.append(f"modes merge pairwise where a leg is stretched or folded, on {_share(merged.sum() / total)}")
    fewer = inside & (n_valid < 8)
    if fewer.any():
        cause = f" ({_join(_constraints(robot))})" if _constraints(robot) else ""
        why.append(f"fewer than 8 modes are valid on {_share(fewer.sum() / total)}{cause}")
    tail = ("a unique solution needs the working mode fixed" if values.max() > 1
            else "the solution is unique")
    lines = [f"Uniqueness at α = {_alpha_label(alpha)}: {head}"]
    lines.append("; ".join(why + [tail]))
    return "\n".join(lines)


def solution_count(robot, alpha=np.pi / 4, n=121, title=None):
    """Fig. 8: where the solution is unique and where several exist at a fixed orientation.

    Args:
      robot: the mechanism.
      alpha: the orientation of the count map (radians).
      n: grid points per axis over :func:`jaxik.default_box`.
      title: the figure title (default: computed from the map: which counts occur, and why).

    Returns:
      A :class:`JaxikFigure`: the paper's q1 over (xS, yS, alpha) in mode 0 (3-D) and, per
      (xS, yS), the number of distinct valid configurations (:func:`distinct_solutions`).
    """
    xs, ys = _grid(robot, n)
    sol = _ik.ik(robot, xs[:, None], ys[None, :], alpha)
    count = distinct_solutions(sol.q, sol.valid)
    n_valid = np.asarray(sol.valid).sum(-1)
    fig = _figure(13, 5.2)
    jx, jy = _grid(robot, 25)
    al = np.linspace(-np.pi, np.pi, 24, endpoint=False)
    X, Y, A = np.meshgrid(jx, jy, al, indexing="ij")
    s3 = _ik.ik(robot, X, Y, A, mode=0)
    ok, q = np.asarray(s3.valid), np.asarray(s3.q)
    ax = _axes3d(fig, robot, 1, 2, 1, "α (rad)", "q1 over (xS, yS, α), mode 0")
    sc = ax.scatter(X[ok], Y[ok], A[ok], c=q[ok][:, 0], cmap="twilight", vmin=-np.pi, vmax=np.pi, s=2)
    fig.colorbar(sc, ax=ax, shrink=0.6, pad=0.12, label="q1 (rad)")
    present = sorted(set(np.unique(count).tolist()) - {0})
    span = "none" if not present else (f"{present[0]}" if len(present) == 1 else f"{present[0]} to {present[-1]}")
    ax = _map_axes(fig, robot, 1, 2, 2, f"distinct (q1, q2, q3) at α = {_alpha_label(alpha)}: {span}")
    from matplotlib.colors import BoundaryNorm, ListedColormap

    cmap = ListedColormap(["white", "tab:red", "tab:orange", "tab:brown", "gold", "tab:olive", "tab:green",
                           "tab:cyan", "tab:blue"])
    m = ax.pcolormesh(xs, ys, count.T, cmap=cmap, norm=BoundaryNorm(np.arange(-0.5, 9), cmap.N),
                      shading="nearest", zorder=-1)
    fig.colorbar(m, ax=ax, ticks=range(9), label="number of configurations (count)")
    fig.suptitle(title or _count_summary(robot, count, n_valid, alpha))
    return fig


def fixed_q1_branches(robot, xs, ys, q1, tau, legs23):
    """Crank 1 held at q1 on a grid, one chain branch and one leg-2/3 branch pair over the
    whole map (continuous), unlike the hold rule's per-point choice by cost.

    Args:
      robot: the mechanism.
      xs: (nx,) x of the grid.
      ys: (ny,) y of the grid.
      q1: the joint reading of crank 1 (radians).
      tau: +1 or -1, the chain elbow (CONVENTIONS #6-7).
      legs23: (s2, s3), the signs of legs 2 and 3.

    Returns:
      (q, alpha, valid): q (nx, ny, 3) joint readings, alpha (nx, ny) the orientation (both
      NaN where not valid), valid (nx, ny) bool; ``q[..., 0] == q1`` where valid.
    """
    X, Y = np.meshgrid(np.asarray(xs, float), np.asarray(ys, float), indexing="ij")
    alpha2, ok = chain_orientations(robot, jnp.asarray(X), jnp.asarray(Y), jnp.asarray(q1, float))
    alpha = np.asarray(alpha2)[..., 0 if tau > 0 else 1]
    sol = _ik.ik(robot, X, Y, alpha)  # (nx, ny, 8, 3): pick the leg-1 branch that is the held crank
    q, v = np.asarray(sol.q), np.asarray(sol.valid) & np.asarray(ok)[..., None]
    modes = [m for m in range(8) if tuple(_ik.MODES[m][1:]) == tuple(legs23)]
    held = [v[..., m] & (np.abs(np.angle(np.exp(1j * (q[..., m, 0] - q1)))) < 1e-6) for m in modes]
    pick = np.where(held[0], modes[0], modes[1])
    qq = np.take_along_axis(q, pick[..., None, None], -2)[..., 0, :]
    valid = held[0] | held[1]
    return np.where(valid[..., None], qq, np.nan), np.where(valid, alpha, np.nan), valid


def fixed_q1_maps(robot, q1=np.pi / 4, mode=0, n=121):
    """Fig. 11: q2, q3 and the implied alpha over (xS, yS) with crank 1 held at q1.

    Args:
      robot: the mechanism.
      q1: the joint reading of crank 1 (radians).
      mode: legs 2 and 3 stay in the branches of this mode (0..7) over the whole map.
      n: grid points per axis over :func:`jaxik.default_box`.

    Returns:
      A :class:`JaxikFigure` of 2 x 3 maps: one chain branch per row (:func:`fixed_q1_branches`).
    """
    mode = normalize_mode(mode, "fixed_q1_maps")
    xs, ys = _grid(robot, n)
    legs23 = tuple(_ik.MODES[mode][1:])
    fig = _figure(15, 8.4, "compressed")
    for r, tau in enumerate((1, -1)):
        q, alpha, valid = fixed_q1_branches(robot, xs, ys, q1, tau, legs23)
        for k, (v, name) in enumerate([(q[..., 1], "q2"), (q[..., 2], "q3"), (alpha, "α")]):
            ax = _map_axes(fig, robot, 2, 3, 3 * r + k + 1, f"{name}, chain branch τ = {tau:+d}")
            m = ax.pcolormesh(xs, ys, np.ma.masked_invalid(v).T, cmap="twilight", vmin=-np.pi, vmax=np.pi,
                              shading="nearest", zorder=-1)
            fig.colorbar(m, ax=ax, label=f"{name} (rad)")
    s2, s3 = ("+" if s > 0 else "-" for s in legs23)
    blank = "not closable" if not _constraints(robot) else f"not closable or {_join(_constraints(robot))}"
    fig.suptitle(f"q2, q3 over (xS, yS) for fixed q1 = {q1:.4g} rad: one chain branch per row, legs 2, 3 in "
                 f"branches ({s2}, {s3}) everywhere (continuous)\nwhite: {blank}")
    return fig


def feasibility_q1(robot, n=31, n_q1=24):
    """Fig. 12: which (xS, yS, q1) admit a valid configuration with crank 1 held at q1 (any mode).

    Args:
      robot: the mechanism.
      n: grid points per axis over :func:`jaxik.default_box`.
      n_q1: crank-1 readings over [-pi, pi).

    Returns:
      A :class:`JaxikFigure` with one 3-D scatter of the feasible samples, coloured by q2.
    """
    xs, ys = _grid(robot, n)
    q1 = np.linspace(-np.pi, np.pi, n_q1, endpoint=False)
    X, Y, Q = np.meshgrid(xs, ys, q1, indexing="ij")
    pos = _position.ik_position(robot, X, Y, method="hold", q1=Q)
    ok = np.asarray(pos.valid) & (np.asarray(pos.rule) == _position.RULES.index("hold"))
    fig = _figure(7, 6)
    ax = _axes3d(fig, robot, 1, 1, 1, "q1 (rad)", f"{ok.mean():.1%} of (xS, yS, q1) samples feasible")
    sc = ax.scatter(X[ok], Y[ok], Q[ok], c=np.asarray(pos.q)[ok][:, 1], cmap="twilight", s=3, vmin=-np.pi, vmax=np.pi)
    fig.colorbar(sc, ax=ax, shrink=0.6, pad=0.12, label="q2 (rad)")
    fig.suptitle("Feasibility over (xS, yS, q1) with crank 1 held (coloured by q2)")
    return fig


def position_only_maps(robot, n=61, criterion="rms"):
    """Fig. 13 / extra: the optimal orientation, its joint angles and error over (xS, yS).

    Args:
      robot: the mechanism.
      n: grid points per axis over :func:`jaxik.default_box`.
      criterion: the cost :func:`jaxik.ik_position` minimises ("rms", "rms_safe", ...).

    Returns:
      A :class:`JaxikFigure` of five maps: q1, q2, q3, the chosen alpha and its cost.
    """
    u = _unit(robot)
    xs, ys = _grid(robot, n)
    pos = _position.ik_position(robot, xs[:, None], ys[None, :], criterion=criterion)
    v = np.asarray(pos.valid)
    panels = [(np.asarray(pos.q)[..., i], f"q{i + 1}", "twilight", (-np.pi, np.pi), f"q{i + 1} (rad)")
              for i in range(3)]
    panels += [(np.asarray(pos.alpha), "α (chosen)", "twilight", (-np.pi, np.pi), "α (rad)"),
               (np.asarray(pos.cost), f"{criterion} error", "magma", (None, None), f"error ({u} per rad)")]
    fig = _figure(22, 4.4, "compressed")
    for k, (val, name, cmap, (lo, hi), label) in enumerate(panels):
        ax = _map_axes(fig, robot, 1, 5, k + 1, name)
        m = ax.pcolormesh(xs, ys, np.ma.masked_where(~v, val).T, cmap=cmap, vmin=lo, vmax=hi, shading="nearest",
                          zorder=-1)
        fig.colorbar(m, ax=ax, shrink=0.8, label=label)
    fig.suptitle(f"Position-only IK with the optimal orientation ({criterion!r} criterion): joint angles, "
                 "α and positioning error per unit joint error")
    return fig


def _leg1_forward_error(robot, q, elbow, xs, y, alpha):
    """|S - S| (n,) with S found forward along leg 1 (B1 -> A1 -> a1 -> S) from the joint
    readings q (n, 3) (the crank at q1 + its offset), the elbow angles (n, 3) and alpha."""
    A1 = np.asarray(_elbows_at(robot, q))[:, 0]
    th = np.asarray(crank_angles(robot, jnp.asarray(q)))[:, 0] + elbow[:, 0]
    a1 = A1 + float(robot.coupler[0]) * np.stack([np.cos(th), np.sin(th)], -1)
    R = np.array([[np.cos(alpha), -np.sin(alpha)], [np.sin(alpha), np.cos(alpha)]])
    s_fwd = a1 - R @ np.asarray(robot.platform)[0]
    return np.hypot(s_fwd[:, 0] - xs, s_fwd[:, 1] - y)


def positioning_error_line(robot, y=None, alpha=None, mode=0, n=400):
    """Fig. 14: the closed form's error and the joint-error sensitivity along xS.

    Left: the loop-closure error of the closed form (rounding level); right: the RMS and worst
    error of S per unit joint error in ``mode`` and with the optimal orientation.

    Args:
      robot: the mechanism.
      y: the line's yS; alpha: its orientation (radians); both default to
        :func:`inner_pose`'s (a line through the workspace of any robot).
      mode: working mode 0..7.
      n: samples along xS over :func:`jaxik.default_box`.

    Returns:
      A :class:`JaxikFigure` with two axes.
    """
    if y is None or alpha is None:
        _, y0, a0 = inner_pose(robot)
        y, alpha = y0 if y is None else y, a0 if alpha is None else alpha
    mode = normalize_mode(mode, "positioning_error_line")
    u = _unit(robot)
    xlo, xhi, _, _ = default_box(robot)
    xs = np.linspace(xlo, xhi, n)
    sol = _ik.ik(robot, xs, y, alpha, mode=mode, elbow=True)
    v = np.asarray(sol.valid)
    q = np.asarray(sol.q)
    err = _leg1_forward_error(robot, q, np.asarray(sol.elbow), xs, y, alpha)
    res = np.abs(np.asarray(_ik.closure_residual(robot, jnp.where(v[:, None], q, 0.0), xs, y, alpha))).max(-1)
    sens = np.asarray(positioning_error(robot, jnp.where(v[:, None], q, 0.0), xs, y, alpha))
    worst = np.asarray(positioning_error(robot, jnp.where(v[:, None], q, 0.0), xs, y, alpha, kind="worst"))
    pos = _position.ik_position(robot, xs, np.full_like(xs, y))
    fig = _figure(13, 4.4)
    ax = fig.add_subplot(1, 2, 1)
    floor = 1e-19
    eps = float(np.finfo(q.dtype).eps)
    top = max(1e-12, 10 * eps, 10 * float(np.nanmax(np.concatenate([err[v], res[v]]), initial=0.0)))
    ax.semilogy(xs[v], np.maximum(err[v], floor), ".", ms=3, label="|S(fk of leg 1) - S|")
    ax.semilogy(xs[v], np.maximum(res[v], floor), ".", ms=3, label="max loop residual")
    ax.axhline(eps, color="k", lw=0.8, ls=":", label=f"{q.dtype} eps")
    ax.set(xlabel=_xy_labels(robot)[0], ylabel=f"error ({u})", ylim=(floor / 3, top),
           title=f"closed-form error (rounding level; exact 0 drawn at {floor:g})")
    ax.legend()
    ax = fig.add_subplot(1, 2, 2)
    ax.plot(xs[v], sens[v], label=f"RMS, α = {_alpha_label(alpha)}, mode {mode}")
    ax.plot(xs[v], worst[v], label=f"worst case, α = {_alpha_label(alpha)}")
    pv = np.asarray(pos.valid)
    ax.plot(xs[pv], np.asarray(pos.cost)[pv], label="RMS, optimal α and mode")
    ax.set(xlabel=_xy_labels(robot)[0], ylabel=f"S error per joint error ({u} per rad)",
           title="joint-error sensitivity",
           ylim=(0, np.nanpercentile(np.where(v, worst, np.nan), 95) * 1.2 if v.any() else 1))
    ax.legend()
    fig.suptitle(f"Positioning error along xS at yS = {y:.4g}")
    return fig


# -- Workspaces and singularities ---------------------------------------------------------------

def _orientation_range(alpha_range, fn):
    """(lo, hi) floats of a user's orientation range; refuses an empty or reversed one and one
    longer than a full turn (degrees taken for radians)."""
    try:
        lo, hi = (float(v) for v in alpha_range)
    except (TypeError, ValueError):
        raise ValueError(f"{fn}: alpha_range must be (lo, hi) in radians, got {alpha_range!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
        raise ValueError(f"{fn}: alpha_range must be finite with lo < hi, got ({lo:g}, {hi:g})")
    if hi - lo > 2 * np.pi * (1 + 1e-12):
        raise ValueError(f"{fn}: alpha_range ({lo:g}, {hi:g}) spans {hi - lo:.4g} rad, more than a full turn "
                         f"(2π): angles are in radians; degrees? use np.radians(({lo:g}, {hi:g}))")
    return lo, hi


def _over(lo, hi):
    """" in [lo, hi] rad" for a title, or "" for the full circle."""
    return "" if hi - lo >= 2 * np.pi * (1 - 1e-9) else f" in [{lo:.3g}, {hi:.3g}] rad"


def workspace_maps(robot, n=161, n_alpha=72, alphas=None, *, alpha_range=None):
    """Constant-orientation workspaces at a few orientations, and the maximal and dexterous ones.

    Args:
      robot: the mechanism.
      n: grid points per axis over :func:`jaxik.default_box`.
      n_alpha: orientations sampled for the maximal (some alpha) and dexterous (every alpha)
        workspaces: over [-pi, pi) by default, over [lo, hi] (both ends) with ``alpha_range``.
      alphas: the orientations of the constant-orientation panels (radians), inside
        ``alpha_range``; default 0, pi/6, pi/4, pi/2 (those inside the range, else its ends
        and middle).
      alpha_range: (lo, hi) in radians, at most a full turn (a ValueError otherwise: degrees
        are not taken); default the full circle.

    Returns:
      A :class:`JaxikFigure` with one map per panel, each titled with its area (any working
      mode); the title says whether the modes share one workspace on this grid.
    """
    full = alpha_range is None
    lo, hi = (-np.pi, np.pi) if full else _orientation_range(alpha_range, "workspace_maps")
    if alphas is None:
        alphas = [a for a in (0.0, np.pi / 6, np.pi / 4, np.pi / 2) if lo <= a <= hi] or [lo, (lo + hi) / 2, hi]
    alphas = [float(a) for a in alphas]
    if not full and not all(lo <= a <= hi for a in alphas):
        raise ValueError(f"workspace_maps: alphas {alphas} must lie in alpha_range ({lo:g}, {hi:g})")
    xlo, xhi, ylo, yhi = default_box(robot)
    al = np.linspace(lo, hi, n_alpha, endpoint=full)
    al = np.unique(np.concatenate([al, alphas]))
    ws = sweep(robot, x=(xlo, xhi, n), y=(ylo, yhi, n), alpha=al, error_maps=False)
    ks = [int(np.argmin(np.abs(al - a))) for a in alphas]
    over = _over(lo, hi)
    panels = [(ws.constant_orientation(k), f"α = {_alpha_label(a)}") for k, a in zip(ks, alphas)]
    panels += [(ws.maximal(), f"maximal (some α{over})"), (ws.dexterous(), f"dexterous (every α{over})")]
    area_unit = f"{_unit(robot)}²"
    fig = _figure(4 * len(panels), 4.8, "compressed")
    for k, (mask, name) in enumerate(panels):
        ax = _map_axes(fig, robot, 1, len(panels), k + 1, f"{name}\narea {ws.area(mask):.4g} ({area_unit})")
        ax.pcolormesh(ws.x, ws.y, mask.T, cmap="Blues", vmin=0, vmax=1.3, shading="nearest", zorder=-1)
    per_mode = [[ws.constant_orientation(k, m) for k in ks] + [ws.maximal(m)] for m in range(8)]
    same = all(np.array_equal(a, b) for masks in per_mode[1:] for a, b in zip(masks, per_mode[0]))
    if same and not _constraints(robot):
        note = "every mode has the same one (reach does not depend on the mode)"
    elif same:
        note = "every mode has the same one on this grid"
    else:
        note = "the modes' workspaces differ (plot.mode_workspaces draws each)"
    fig.suptitle(f"Workspaces in any working mode: {note}")
    return fig


def singularity_maps(robot, alpha=np.pi / 4, modes=(0, 1, 2, 3), n=241, *, cols=None):
    """Singularity loci and workspace edges at a fixed orientation, one map per working mode.

    Colour: the sign of det A over the cells valid in the mode. Lines: type II (det A = 0,
    black) and each edge of the valid set by the constraint that fails outside it: a reach edge
    (a leg stretched or folded, B_ii = 0: type I, green) or, for a robot that models them, a
    joint limit, a passive-joint limit or link interference (other colours and dashes). Each
    panel's title names only the lines it draws.

    Args:
      robot: the mechanism.
      alpha: the orientation (radians).
      modes: the working modes to draw (0..7 or sign triples), one panel each.
      n: grid points per axis over :func:`jaxik.default_box`.
      cols: panels per row (default: up to 4, so 8 modes make 2 rows of 4).

    Returns:
      A :class:`JaxikFigure` with one map per mode.
    """
    modes = [normalize_mode(m, "singularity_maps") for m in modes]
    if not modes or any(m is None for m in modes):
        raise ValueError("singularity_maps: give one or more working modes (0..7)")
    cols = min(len(modes), 4) if cols is None else int(cols)
    if cols < 1:
        raise ValueError(f"singularity_maps: cols must be a positive int, got {cols!r}")
    rows = -(-len(modes) // cols)
    xlo, xhi, ylo, yhi = default_box(robot)
    xs, ys = grid_axis(xlo, xhi, n), grid_axis(ylo, yhi, n)
    valid, failed, det = _mode_fields(robot, alpha, xs, ys)
    fig = _figure(4.4 * cols, 4.9 * rows, "compressed")
    if rows > 1:  # room between a row's x labels and the next row's titles
        fig.get_layout_engine().set(hspace=0.07)
    for k, m in enumerate(modes):
        ax = _map_axes(fig, robot, rows, cols, k + 1, "")
        ax.pcolormesh(xs, ys, np.ma.masked_invalid(np.sign(det[..., m])).T, cmap="coolwarm", vmin=-3, vmax=3,
                      shading="nearest", zorder=-1)
        drawn = _draw_type2(ax, xs, ys, det[..., m]) + _draw_edges(ax, xs, ys, valid[..., m], failed[..., m, :])
        lines = _title_lines(drawn) if drawn else f"no pose {_valid_word(robot)} in this mode"
        ax.set_title(f"mode {m} ({_mode_signs(m)})\n{lines}", fontsize=9)
    extra = max(ax.get_title().count("\n") for ax in fig.axes) - 1  # title lines beyond two
    if extra > 0:
        fig.set_size_inches(fig.get_figwidth(), fig.get_figheight() + 0.2 * extra * rows)
    fig.suptitle(f"Singularity loci and workspace edges at α = {_alpha_label(alpha)}; colour: sign of det A")
    return fig


def _draw_base(ax, robot):
    b = np.asarray(robot.base)
    ax.plot(*np.vstack([b, b[:1]]).T, "k--", lw=0.8)
    ax.plot(*b.T, "ks", ms=4)


def _elbows_at(robot, q):
    """Elbow points (*, 3, 2) from joint readings q (*, 3) (the robot's joint offsets added)."""
    return elbows(robot, crank_angles(robot, jnp.asarray(q)))


def draw(robot, q, x, y, alpha, ax=None, title=None):
    """Draw the mechanism (base, cranks, couplers, platform) in one configuration.

    Args:
      robot: the mechanism.
      q: (3,) joint readings (radians; the robot's joint offsets are added).
      x, y, alpha: the pose (floats; alpha in radians).
      ax: a matplotlib axes to draw into (default: a new figure).
      title: the axes title (default: the joint readings).

    Returns:
      The figure drawn into.
    """
    if ax is None:
        fig = _figure(5, 5)
        ax = fig.add_subplot(1, 1, 1)
    q = np.asarray(q, float)
    b = np.asarray(robot.base)
    A = np.asarray(_elbows_at(robot, q))
    a = np.asarray(platform_vertices(robot, x, y, alpha))
    ax.fill(*b.T, color="0.9", zorder=0)
    for i in range(3):
        ax.plot([b[i, 0], A[i, 0]], [b[i, 1], A[i, 1]], "-", color="tab:blue", lw=3, label="crank" if i == 0 else None)
        ax.plot([A[i, 0], a[i, 0]], [A[i, 1], a[i, 1]], "-", color="tab:orange", lw=2,
                label="coupler" if i == 0 else None)
    ax.fill(*a.T, color="tab:green", alpha=0.5, label="platform")
    ax.plot(*b.T, "ks", ms=7)
    ax.plot(*A.T, "o", color="tab:blue", ms=5)
    ax.plot(x, y, "r+", ms=10, mew=2, label="S")
    xl, yl = _xy_labels(robot, "")
    ax.set(aspect="equal", xlabel=xl, ylabel=yl, title=title or f"q = ({q[0]:.3f}, {q[1]:.3f}, {q[2]:.3f}) rad")
    return ax.figure


def _failure_summary(failed):
    """A mode's (3,) failure bits, grouped by constraint: "elbow limit (leg 1), interference
    (legs 1, 2)"."""
    bits = np.asarray(failed).astype(np.int64).reshape(-1)
    parts = []
    for flag, name in FAILURE_NAMES.items():
        legs = [str(i + 1) for i in np.flatnonzero(bits & int(flag))]
        if legs:
            parts.append(f"{name} (leg{'s' if len(legs) > 1 else ''} {', '.join(legs)})")
    return ", ".join(parts)


def _why_not(robot, failed, wrap=False):
    """Why a mode is not valid, from its (3,) failure bits: "unreachable" (a plain robot),
    or "not valid: joint limit (leg 1)" (``wrap``: a line break after the colon)."""
    if not _constraints(robot):
        return "unreachable"
    return "not valid:" + ("\n" if wrap else " ") + _failure_summary(failed)


def mechanism_modes(robot, x=None, y=None, alpha=None):
    """The 8 working modes of one pose, drawn (:func:`draw`), or why each is not valid.

    Args:
      robot: the mechanism.
      x, y, alpha: the pose (floats; alpha in radians); default :func:`inner_pose`.

    Returns:
      A :class:`JaxikFigure` of 2 x 4 axes, one per mode.
    """
    if x is None or y is None or alpha is None:
        x, y, alpha = inner_pose(robot)
    sol = _ik.ik(robot, x, y, alpha, reasons=True)
    fig = _figure(16, 8.5)
    pts = np.concatenate([np.asarray(robot.base), np.asarray(_elbows_at(robot, sol.q)).reshape(-1, 2)])
    lo, hi = np.nanmin(pts, 0), np.nanmax(pts, 0)
    pad = 0.08 * (hi - lo).max()
    xl, yl = _xy_labels(robot, "")
    for m in range(8):
        ax = fig.add_subplot(2, 4, m + 1)
        if bool(sol.valid[m]):
            draw(robot, sol.q[m], x, y, alpha, ax=ax, title=f"mode {m} ({_mode_signs(m)})")
        else:
            ax.set(xlabel=xl, ylabel=yl)
            ax.set_title(f"mode {m}: {_why_not(robot, np.asarray(sol.failed)[m], wrap=True)}", fontsize=10)
        ax.set(xlim=(lo[0] - pad, hi[0] + pad), ylim=(lo[1] - pad, hi[1] + pad), aspect="equal")
    drawn = [ax for ax, ok in zip(fig.axes, np.asarray(sol.valid)) if ok]
    if drawn:
        drawn[0].legend(loc="lower left", fontsize=7)
    fig.suptitle(f"The 8 working modes at S = ({x:.4g}, {y:.4g}), α = {_alpha_label(alpha)}")
    return fig


def explore(robot, x, y, alpha, mode=0, n=61):
    """One view of a pose for interactive exploration (what a slider callback redraws).

    Left: the constant-orientation workspace of ``mode`` at alpha with its type-II curve and
    its edges told apart by the constraint that ends them (as in :func:`singularity_maps`),
    and S; middle: the mechanism in ``mode`` over its other valid modes (grey), or why the
    mode is not valid; right: the legs' reach margins.

    Args:
      robot: the mechanism.
      x, y, alpha: the pose (floats; alpha in radians).
      mode: working mode, an int 0..7.
      n: grid points per axis of the workspace map.

    Returns:
      A :class:`JaxikFigure` with three axes.
    """
    if isinstance(mode, bool) or not isinstance(mode, (int, np.integer)) or not 0 <= mode < 8:
        raise ValueError(f"explore: mode must be an int in 0..7, got {mode!r}")
    x, y, alpha = (float(v) for v in (x, y, alpha))
    from ._jacobians import singularity

    xlo, xhi, ylo, yhi = default_box(robot)
    gx, gy = grid_axis(xlo, xhi, n), grid_axis(ylo, yhi, n)
    inside, grid_failed, det = (v[:, :, mode] for v in _mode_fields(robot, alpha, gx, gy))
    sol = _ik.ik(robot, x, y, alpha, reasons=True)
    valid, q, margin = np.asarray(sol.valid), np.asarray(sol.q), np.asarray(sol.margin)
    fig = _figure(15, 4.8)
    ax = _map_axes(fig, robot, 1, 3, 1, "")
    ax.pcolormesh(gx, gy, inside.astype(float).T, cmap="Blues", vmin=0, vmax=1.3, shading="nearest", zorder=-1)
    drawn = _draw_type2(ax, gx, gy, det, 1.2) + _draw_edges(ax, gx, gy, inside, grid_failed, 1.6)
    ax.set_title(f"workspace at α = {_alpha_label(alpha)}, mode {mode}"
                 + (f"\n{_title_lines(drawn)}" if drawn else f"\nno pose {_valid_word(robot)}"), fontsize=9)
    ax.plot(x, y, "r+", ms=12, mew=2)
    ax = fig.add_subplot(1, 3, 2)
    if valid[mode]:
        for m in np.flatnonzero(valid):
            if m != mode:
                A = np.asarray(_elbows_at(robot, q[m]))
                for i in range(3):
                    ax.plot(*np.stack([robot.base[i], A[i]]).T, color="0.8", lw=1)
        cond = float(np.asarray(singularity(robot, q[mode], x, y, alpha).cond))
        draw(robot, q[mode], x, y, alpha, ax=ax, title=f"mode {mode} ({_mode_signs(mode)}): cond J = {cond:.3g}")
    else:
        xl, yl = _xy_labels(robot, "")
        ax.set(xlabel=xl, ylabel=yl, aspect="equal",
               title=f"mode {mode}: S = ({x:.3g}, {y:.3g}) {_why_not(robot, np.asarray(sol.failed)[mode], wrap=True)}")
        _draw_base(ax, robot)
        ax.plot(x, y, "r+", ms=12, mew=2)
    ax = fig.add_subplot(1, 3, 3)
    ax.barh([1, 2, 3], margin, color=["tab:blue" if v >= 0 else "tab:red" for v in margin])
    ax.axvline(0, color="k", lw=0.8)
    ax.set(yticks=[1, 2, 3], yticklabels=["leg 1", "leg 2", "leg 3"], xlabel=f"reach margin ({_unit(robot)})",
           title=f"reach margins: {int(valid.sum())} of 8 modes valid")
    ax.invert_yaxis()
    return fig


# -- Paths --------------------------------------------------------------------------------------

def animate_path(robot, path, out, *, q=None, pose=None, fps=12, dpi=60, stride=1):
    """Write a GIF (or MP4 when ffmpeg is present) of the mechanism following a path, atomically.

    Left: the mechanism, the trace of S, type-II crossings (black x) and restarts (orange o);
    right: the joint angles over the whole path, samples where the path is not valid shaded,
    titled "k of T samples reachable" (valid, for a robot with limits; converged, for an
    ``fk_path``).

    Args:
      robot: the mechanism.
      path: a result of :func:`jaxik.ik_path` (give ``pose`` (T, 3)), :func:`jaxik.fk_path`
        (give the joint path ``q`` (T, 3)) or :func:`jaxik.position_path` (give ``pose``
        (T, 2) or (T, 3)), for one path of T samples.
      out: the output file, ending in ``.gif`` or ``.mp4``.
      q: (T, 3) joint readings (radians), for an ``fk_path`` result.
      pose: (T, 3) poses (or (T, 2) points for a ``position_path``).
      fps: frames per second.
      dpi: resolution of the frames.
      stride: draw every ``stride``-th sample (a positive int).

    Returns:
      ``pathlib.Path`` of the written file.

    Raises:
      ValueError: a bad ``out`` suffix, missing ``q``/``pose``, shapes of more or other than one
        path, or a bad ``stride`` (before anything is written).
      TypeError: ``path`` is not a path result.
    """
    from matplotlib import animation

    out = Path(out)
    if out.suffix not in (".gif", ".mp4"):
        raise ValueError(f"animate_path: out must end in .gif or .mp4, got {out.name!r}")
    if out.suffix == ".mp4" and not animation.FFMpegWriter.isAvailable():
        raise ValueError("animate_path: .mp4 needs ffmpeg on PATH; write a .gif instead")
    fields = getattr(path, "_fields", ())
    crossings = restarts = None
    word = _valid_word(robot)
    beyond = None
    if "converged" in fields:                       # PosePath: the joints were given
        if q is None:
            raise ValueError("animate_path: an fk_path result needs q=, the joint path (T, 3)")
        P, ok, crossings = np.asarray(path.pose), np.asarray(path.converged), np.asarray(path.type2_crossing)
        Q = np.asarray(q, float)
        word = "converged"
        if getattr(path, "failed", None) is not None:
            beyond = ok & np.asarray(path.failed).reshape(ok.shape + (-1,)).any(-1)
    elif "type2_crossing" in fields:                # JointPath: the poses were given
        if pose is None:
            raise ValueError("animate_path: an ik_path result needs pose=, the pose path (T, 3)")
        Q, ok, crossings = np.asarray(path.q), np.asarray(path.valid), np.asarray(path.type2_crossing)
        P = np.asarray(pose, float)
    elif "restart" in fields:                       # PositionPath: the points were given
        if pose is None:
            raise ValueError("animate_path: a position_path result needs pose=, the points (T, 2)")
        Q, ok, restarts = np.asarray(path.q), np.asarray(path.valid), np.asarray(path.restart)
        P = np.concatenate([np.asarray(pose, float)[:, :2], np.asarray(path.alpha)[:, None]], -1)
    else:
        raise TypeError(f"animate_path: path must come from ik_path, fk_path or position_path, got {type(path)}")
    if Q.ndim != 2 or P.shape != Q.shape or Q.shape[-1] != 3 or ok.shape != Q.shape[:1]:
        raise ValueError(f"animate_path: one path of T samples expected, got q {Q.shape}, pose {P.shape}")
    if isinstance(stride, bool) or not isinstance(stride, (int, np.integer)) or stride < 1:
        raise ValueError(f"animate_path: stride must be a positive int, got {stride!r}")
    T = len(Q)
    t = np.arange(T)
    b = np.asarray(robot.base)
    A = np.asarray(_elbows_at(robot, np.where(ok[:, None], Q, 0.0)))                      # (T, 3, 2)
    V = np.asarray(platform_vertices(robot, *np.where(ok[:, None], P, 0.0).T))           # (T, 3, 2)
    pts = np.concatenate([b, A[ok].reshape(-1, 2), V[ok].reshape(-1, 2)])
    lo, hi = pts.min(0), pts.max(0)
    pad = 0.06 * (hi - lo).max()
    xl, yl = _xy_labels(robot, "")
    fig = _figure(10, 4.6)
    ax = fig.add_subplot(1, 2, 1)
    ax.set(xlim=(lo[0] - pad, hi[0] + pad), ylim=(lo[1] - pad, hi[1] + pad), aspect="equal", xlabel=xl, ylabel=yl)
    ax.fill(*b.T, color="0.9", zorder=0)
    ax.plot(*b.T, "ks", ms=6)
    ax.plot(P[ok, 0], P[ok, 1], ":", color="0.5", lw=1)
    marks = []
    for flags, marker, color, name in ((crossings, "x", "k", "type-II crossing"),
                                       (restarts, "o", "tab:orange", "restart")):
        if flags is not None and flags.any():
            ax.plot(P[flags, 0], P[flags, 1], marker, color=color, ms=7, mfc="none", ls="none", label=name)
            marks.append((flags, name))
    cranks = [ax.plot([], [], "-", color="tab:blue", lw=3)[0] for _ in range(3)]
    couplers = [ax.plot([], [], "-", color="tab:orange", lw=2)[0] for _ in range(3)]
    plat = ax.fill(*V[0].T, color="tab:green", alpha=0.5)[0]
    trace, = ax.plot([], [], "r-", lw=1.2)
    s_mark, = ax.plot([], [], "r+", ms=10, mew=2)
    if marks:
        ax.legend(loc="upper right", fontsize=7)
    bx = fig.add_subplot(1, 2, 2)
    bx.plot(t, np.where(ok[:, None], Q, np.nan), lw=1.2, label=["q1", "q2", "q3"])
    if (~ok).any():
        bx.fill_between(t, 0, 1, where=~ok, step="mid", transform=bx.get_xaxis_transform(), color="0.88",
                        lw=0, label="not " + word)
    for flags, name in marks:
        for k in np.flatnonzero(flags):
            bx.axvline(k, color="k" if name != "restart" else "tab:orange", lw=0.8, ls="--")
    now = bx.axvline(0, color="r", lw=1)
    count = f"{int(ok.sum())} of {T} samples {word}"
    if beyond is not None and beyond.any():
        count += f", {int(beyond.sum())} beyond the robot's constraints"
    bx.set(xlabel="sample (index)", ylabel="joint angle (rad)", title=f"joint angles: {count}",
           xlim=(-0.5, T - 0.5))
    bx.legend(loc="upper right", fontsize=7)

    def frame(k):
        for i in range(3):
            if ok[k]:
                cranks[i].set_data([b[i, 0], A[k, i, 0]], [b[i, 1], A[k, i, 1]])
                couplers[i].set_data([A[k, i, 0], V[k, i, 0]], [A[k, i, 1], V[k, i, 1]])
            else:
                cranks[i].set_data([], [])
                couplers[i].set_data([], [])
        plat.set_xy(V[k] if ok[k] else np.zeros((3, 2)) + np.nan)
        plat.set_visible(bool(ok[k]))
        done = ok & (t <= k)
        trace.set_data(P[done, 0], P[done, 1])
        s_mark.set_data([P[k, 0]] if ok[k] else [], [P[k, 1]] if ok[k] else [])
        now.set_xdata([k, k])
        flag = "".join(f", {name}" for flags, name in marks if flags[k])
        ax.set_title(f"sample {k} of 0..{T - 1}" + ("" if ok[k] else f", not {word}") + flag)

    frame(0)
    ax.set_title(f"sample {T - 1} of 0..{T - 1}, not {word}, type-II crossing, restart")  # room for the longest
    fig.set_dpi(dpi)
    fig.canvas.draw()
    fig.set_layout_engine("none")  # freeze the layout: it would be solved again for every frame
    writer = animation.PillowWriter(fps=fps) if out.suffix == ".gif" else animation.FFMpegWriter(fps=fps)
    with atomic_path(out) as tmp:
        with writer.saving(fig, str(tmp), dpi):
            for k in range(0, T, stride):
                frame(k)
                writer.grab_frame()
    return out


# -- Saved sweeps, designs, files ---------------------------------------------------------------

def _log_norm(v):
    """A LogNorm from the least finite value (at least 1) to the 95th percentile of ``v`` (the
    colorbar extends beyond), or None when ``v`` has no finite value."""
    from matplotlib.colors import LogNorm

    finite = v[np.isfinite(v)]
    if not finite.size:
        return None
    lo = max(float(finite.min()), 1.0)
    hi = max(float(np.percentile(finite, 95)), lo * 1.01)
    return LogNorm(vmin=lo, vmax=hi)


def _swept_range(alphas):
    """" in [lo, hi] rad" of a sweep's orientations, or "" when they sample the whole circle."""
    al = np.sort(np.asarray(alphas, float))
    if al.size > 1:
        step = np.median(np.diff(al))
        if al[-1] - al[0] + step >= 2 * np.pi * (1 - 1e-6):
            return ""
    return f" in [{al[0]:.3g}, {al[-1]:.3g}] rad" if al.size > 1 else f" = {al[0]:.3g} rad"


def sweep_maps(ws):
    """Maps of a saved sweep, without recomputation.

    The maximal and dexterous workspaces, the share of orientations reachable and, when the
    sweep kept them, the least RMS error, the least condition number (log colour scale to its
    95th percentile) and the orientation where the error is least.

    Args:
      ws: a :class:`jaxik.Workspace` (``jaxik.sweep`` or ``Workspace.load``).

    Returns:
      A :class:`JaxikFigure` with 3 maps, or 6 with the error maps.
    """
    robot = ws.robot
    u = _unit(robot)
    share = np.asarray(ws.alpha_share).max(-1)
    over = _swept_range(ws.alpha)
    panels = [(ws.maximal().astype(float), f"maximal (some α{over})\narea {ws.area(ws.maximal()):.4g} ({u}²)",
               "Blues", {"vmin": 0, "vmax": 1.3}, None),
              (ws.dexterous().astype(float),
               f"dexterous (every α{over})\narea {ws.area(ws.dexterous()):.4g} ({u}²)", "Blues",
               {"vmin": 0, "vmax": 1.3}, None),
              (np.where(share > 0, share, np.nan), f"share of the {len(ws.alpha)} α samples\n{_valid_word(robot)} "
               "(best mode)", "viridis", {"vmin": 0, "vmax": 1}, "share of α samples (fraction)")]
    err = np.asarray(ws.best_error, float)
    clipped = set()
    if np.isfinite(err).any():
        ok = np.isfinite(err)
        cond = np.asarray(ws.best_cond, float)
        cond = np.where(ok & np.isfinite(cond), cond, np.nan)
        norm = _log_norm(cond)
        panels += [(np.where(ok, err, np.nan), "least RMS error\nover α and modes", "magma",
                    {"vmax": float(np.nanpercentile(np.where(ok, err, np.nan), 95))}, f"error ({u} per rad)"),
                   (cond, "least cond J\nover α and modes", "magma", {"norm": norm} if norm else {},
                    "condition number (ratio, log scale)"),
                   (np.where(ok, np.asarray(ws.best_alpha, float), np.nan), "α of the least error", "twilight",
                    {"vmin": -np.pi, "vmax": np.pi}, "α (rad)")]
        clipped = {3, 4}  # colour scales to the 95th percentile: the colorbar extends beyond
    fig = _figure(4.6 * len(panels), 4.8, "compressed")
    for k, (v, title, cmap, scale, label) in enumerate(panels):
        ax = _map_axes(fig, robot, 1, len(panels), k + 1, title)
        m = ax.pcolormesh(ws.x, ws.y, np.ma.masked_invalid(v).T, cmap=cmap, shading="nearest", zorder=-1, **scale)
        if label:
            cb = fig.colorbar(m, ax=ax, shrink=0.8, label=label, extend="max" if k in clipped else "neither")
            if "norm" in scale:
                from matplotlib.ticker import FuncFormatter

                plain = FuncFormatter(lambda v, _: f"{v:g}")
                cb.ax.yaxis.set_major_formatter(plain)
                cb.ax.yaxis.set_minor_formatter(plain)
    fig.suptitle(f"Sweep of {ws.n_poses} poses ({len(ws.x)} x {len(ws.y)} x {len(ws.alpha)}), modes "
                 f"{', '.join(str(int(m)) for m in ws.modes)}")
    return fig


def design_maps(before, after, alpha_range, n=101, n_alpha=13):
    """Before/after maps of a design over an orientation range.

    The maximal and dexterous workspaces of two robots (grids of the IK's validity on one
    common window), each robot titled with its exact (x, y, alpha) volume
    (:func:`jaxik.orientation_volume`).

    Args:
      before: the robot before the design.
      after: the robot after it.
      alpha_range: (lo, hi) in radians, at most a full turn.
      n: grid points per axis.
      n_alpha: orientations sampled over the range (both ends).

    Returns:
      A :class:`JaxikFigure` of 2 x 2 maps (rows: before, after).
    """
    from ._area import orientation_volume

    lo, hi = _orientation_range(alpha_range, "design_maps")
    boxes = np.array([default_box(before), default_box(after)])
    box = (boxes[:, 0].min(), boxes[:, 1].max(), boxes[:, 2].min(), boxes[:, 3].max())
    xs, ys = grid_axis(box[0], box[1], n), grid_axis(box[2], box[3], n)
    al = np.linspace(lo, hi, n_alpha)
    fig = _figure(8.5, 8.0, "compressed")
    for row, (name, robot) in enumerate((("before", before), ("after", after))):
        valid = np.asarray(_ik.ik(robot, xs[:, None, None], ys[None, :, None], al).valid).any(-1)  # (n, n, na)
        volume = float(orientation_volume(robot, (lo, hi)))
        for col, (mask, what) in enumerate(((valid.any(-1), "maximal (some α)"), (valid.all(-1), "dexterous (every α)"))):
            ax = _map_axes(fig, robot, 2, 2, 2 * row + col + 1, f"{name}: {what}")
            ax.pcolormesh(xs, ys, np.where(mask, 1.0, np.nan).T, cmap="Blues", vmin=0, vmax=1.3, shading="nearest",
                          zorder=-1)
            ax.set_xlim(box[0], box[1])
            ax.set_ylim(box[2], box[3])
            if col == 0:
                ax.text(0.02, 0.02, f"volume {volume:.4g} ({_unit(robot)}² rad)", transform=ax.transAxes, fontsize=9)
    fig.suptitle(f"Design for the (x, y, α) workspace volume over α in [{lo:.3g}, {hi:.3g}] rad")
    return fig


def write_sweep_figures(sweep_file, folder):
    """``jaxik plot SWEEP.npz --out DIR``: :func:`sweep_maps` of a saved sweep.

    Args:
      sweep_file: a sweep saved by ``Workspace.save`` (``.npz``).
      folder: the output folder (created if needed).

    Returns:
      [``pathlib.Path``] of ``DIR/sweep_maps.png``, written atomically.
    """
    from ._workspace import Workspace

    ws = Workspace.load(sweep_file)
    folder = check_writable_dir(folder)
    return [save(sweep_maps(ws), folder / "sweep_maps.png")]


def save(fig, path):
    """Save a figure as PNG atomically (temporary file, then rename).

    Args:
      fig: a matplotlib figure.
      path: the output file.

    Returns:
      ``pathlib.Path`` of the written file.
    """
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=fig.dpi)
    return Path(path)


def paper_figures(robot, resolution=121):
    """The figures :func:`write_all` writes: Figs. 5-14 and the extra ones.

    Args:
      robot: the mechanism.
      resolution: grid points per axis of the maps.

    Returns:
      [(file name, builder)]: each builder takes no argument and returns a figure.
    """
    n = resolution
    return [
        ("fig05_q_surfaces_alpha_pi2.png", lambda: joint_surfaces(robot, np.pi / 2, n=n)),
        ("fig06_q_surfaces_alpha_pi4.png", lambda: joint_surfaces(robot, np.pi / 4, n=n)),
        ("fig07_q_surfaces_alpha_pi6.png", lambda: joint_surfaces(robot, np.pi / 6, n=n)),
        ("fig08_uniqueness_alpha_pi4.png", lambda: solution_count(robot, np.pi / 4, n=n)),
        ("fig09_q2_q3_over_x_y_alpha.png", lambda: joint_scatter(robot, joints=(1, 2))),
        ("fig10_q_maps_alpha_pi4.png", lambda: joint_maps(robot, np.pi / 4, n=n)),
        ("fig11_q2_q3_fixed_q1_pi4.png", lambda: fixed_q1_maps(robot, np.pi / 4, n=n)),
        ("fig12_feasibility_x_y_q1.png", lambda: feasibility_q1(robot)),
        ("fig13_q_over_x_y_alpha.png", lambda: joint_scatter(robot)),
        ("fig14_positioning_error_along_x.png", lambda: positioning_error_line(robot)),
        ("extra_workspaces.png", lambda: workspace_maps(robot, n=n)),
        ("extra_singularity_loci.png", lambda: singularity_maps(robot, n=2 * n)),
        ("extra_position_only_optimal.png", lambda: position_only_maps(robot, n=max(21, n // 2))),
        ("extra_positioning_error_optimal_safe.png",
         lambda: position_only_maps(robot, n=max(21, n // 2), criterion="rms_safe")),
        ("extra_mechanism_modes.png", lambda: mechanism_modes(robot)),
    ]


def write_all(robot, folder, resolution=121, progress=False):
    """Write every figure of :func:`paper_figures` as PNG.

    Args:
      robot: the mechanism.
      folder: the output folder (created if needed).
      resolution: grid points per axis of the maps.
      progress: show a progress bar (tqdm).

    Returns:
      [``pathlib.Path``] of the written files, in :func:`paper_figures`' order.
    """
    folder = check_writable_dir(folder)
    items = paper_figures(robot, resolution)
    if progress:
        from tqdm.auto import tqdm

        items = tqdm(items, desc="figures", unit="fig")
    written = []
    for name, build in items:
        written.append(save(build(), folder / name))
    return written


# ---------------------------------------------------------------------------------------------
# Statics and actuator limits (jaxik.ellipses, jaxik.actuator_maps)

def _statics_units(robot, limits):
    """(velocity unit, force unit) of the ellipses and maps: per unit joint speed and torque
    without limits, physical units with them."""
    u = _unit(robot)
    speed = f"{u}/s" if limits and robot.speed_limits is not None else f"{u} per rad"
    force = f"torque/{u}" if limits and robot.torque_limits is not None else f"1/{u}"
    return speed, force


def ellipses(robot, pose=None, mode=0, ax=None, *, limits=False, title=None):
    """The mechanism at a pose with the translational velocity and force ellipses at S.

    Velocity with alpha held, force with zero moment (:func:`jaxik.ellipses`). Each ellipse is
    drawn at a scale that makes it visible next to the mechanism; the legend gives its
    semi-axes in their units.

    Args:
      robot: the mechanism.
      pose: (x, y, alpha) (alpha in radians); default :func:`inner_pose`.
      mode: working mode 0..7.
      ax: a matplotlib axes to draw into (default: a new figure).
      limits: scale by the robot's ``speed_limits`` and ``torque_limits``.
      title: the axes title (default: computed).

    Returns:
      The figure drawn into.

    Raises:
      ValueError: the pose is not valid in the mode.
    """
    from matplotlib.patches import Ellipse

    from . import _statics

    x, y, alpha = inner_pose(robot) if pose is None else (float(v) for v in pose)
    sol = _ik.ik(robot, x, y, alpha, mode, reasons=True)
    if not bool(sol.valid):
        why = "" if not _constraints(robot) else f" ({describe_failures(np.asarray(sol.failed))})"
        raise ValueError(f"plot.ellipses: the pose ({x:.4g}, {y:.4g}, {alpha:.4g}) is not "
                         f"{_valid_word(robot)} in mode {mode}{why}")
    el = _statics.ellipses(robot, x, y, alpha, mode, limits=limits)
    fig = draw(robot, np.asarray(sol.q), x, y, alpha, ax=ax,
               title=title or f"mode {mode}: ellipses at S = ({x:.3g}, {y:.3g}), α = {_alpha_label(alpha)}")
    ax = fig.axes[0] if ax is None else ax
    size = 0.35 * float(np.max(np.asarray(robot.crank) + np.asarray(robot.coupler)))
    units = _statics_units(robot, limits)
    for (axes, angle, name, colour), unit in zip(((el.velocity_axes, el.velocity_angle, "velocity", "tab:purple"),
                                                 (el.force_axes, el.force_angle, "force", "tab:red")), units):
        a, b = (float(v) for v in np.asarray(axes))
        if not (np.isfinite(a) and np.isfinite(b) and a > 0):
            continue  # singular: the ellipse degenerates
        k = size / a
        ax.add_patch(Ellipse((x, y), 2 * a * k, 2 * b * k, angle=np.degrees(float(angle)), fill=False, color=colour,
                             lw=2, label=f"{name}: {a:.3g} x {b:.3g} ({unit})"))
    ax.legend(loc="best", fontsize=7)
    ax.autoscale_view()
    return fig


def actuator_maps(robot, alpha=np.pi / 6, mode=0, n=121):
    """Maps over (xS, yS) of what the actuators can do (:func:`jaxik.actuator_maps`).

    The largest force at S the actuators exert or resist in every direction (torque_limits;
    per unit torque without them) and the largest isotropic speed of S with alpha held
    (speed_limits; per unit joint speed without them).

    Args:
      robot: the mechanism.
      alpha: the orientation (radians).
      mode: working mode 0..7.
      n: grid points per axis over :func:`jaxik.default_box`.

    Returns:
      A :class:`JaxikFigure` with two maps (colour scales to their 95th percentile).
    """
    from . import _statics

    xs, ys = _grid(robot, n)
    maps = _statics.actuator_maps(robot, xs[:, None], ys[None, :], alpha, mode)
    speed_unit, force_unit = _statics_units(robot, True)
    panels = [(np.asarray(maps.force), "largest force in every direction", f"force ({force_unit})"),
              (np.asarray(maps.speed), "largest speed in every direction\n(α held)", f"speed ({speed_unit})")]
    mode = normalize_mode(mode, "actuator_maps")
    fig = _figure(10, 4.8, "compressed")
    for k, (v, name, label) in enumerate(panels):
        ax = _map_axes(fig, robot, 1, 2, k + 1, f"mode {mode} ({_mode_signs(mode)}): {name}")
        finite = v[np.isfinite(v)]
        hi = float(np.percentile(finite, 95)) if finite.size else None
        m = ax.pcolormesh(xs, ys, np.ma.masked_invalid(v).T, cmap="viridis", vmin=0, vmax=hi, shading="nearest",
                          zorder=-1)
        fig.colorbar(m, ax=ax, shrink=0.8, label=label, extend="max" if hi is not None else "neither")
    fig.suptitle(f"Actuator limits at α = {_alpha_label(alpha)}")
    return fig


# -- Working modes with the robot's constraints -------------------------------------------------

def _without_configuration_constraints(robot):
    return robot.replace(elbow_limits=None, platform_joint_limits=None, link_width=None)


def mode_workspaces(robot, alpha=np.pi / 6, n=121, n_alpha=24, ws=None):
    """The workspace of each of the 8 working modes, one panel each.

    Dark: the constant-orientation workspace at ``alpha``; light: the maximal one (some swept
    alpha). With passive-joint limits or link interference in the robot (``elbow_limits``,
    ``platform_joint_limits``, ``link_width``), a black line shows the mode's
    constant-orientation workspace without them: reach alone, or reach and joint limits for a
    robot with ``joint_limits`` (the title says which, and only when a line is drawn).

    Args:
      robot: the mechanism.
      alpha: the orientation of the dark map (radians).
      n: grid points per axis over :func:`jaxik.default_box` (without ``ws``).
      n_alpha: orientations over [-pi, pi) of the sweep (without ``ws``), plus ``alpha``.
      ws: a sweep of the robot over all 8 modes to reuse (its alpha nearest to ``alpha`` is
        drawn).

    Returns:
      A :class:`JaxikFigure` of 2 x 4 maps, each titled with its areas.

    Raises:
      ValueError: ``ws`` lacks some of the 8 modes.
    """
    if ws is None:
        xlo, xhi, ylo, yhi = default_box(robot)
        al = np.sort(np.append(np.linspace(-np.pi, np.pi, n_alpha, endpoint=False), alpha))
        ws = sweep(robot, x=(xlo, xhi, n), y=(ylo, yhi, n), alpha=al, error_maps=False)
    if sorted(int(m) for m in ws.modes) != list(range(8)):
        raise ValueError(f"mode_workspaces: the sweep must hold all 8 modes, got {list(ws.modes)}")
    k = int(np.argmin(np.abs(np.asarray(ws.alpha) - alpha)))
    a_k = float(ws.alpha[k])
    plain = _without_configuration_constraints(robot)
    differs = any(getattr(robot, f) is not None for f in ("elbow_limits", "platform_joint_limits", "link_width"))
    refs = [None] * 8
    if differs:
        ref_ws = sweep(plain, x=np.asarray(ws.x), y=np.asarray(ws.y), alpha=[a_k], error_maps=False)
        refs = [ref_ws.constant_orientation(0, m) for m in range(8)]
    ref_areas = {f"{ws.area(r):.3g}" for r in refs if r is not None}
    area_unit = f"{_unit(robot)}²"
    fig = _figure(16, 8.8, "compressed")
    drew = False
    for m in range(8):
        fixed, some = ws.constant_orientation(k, m), ws.maximal(m)
        title = (f"mode {m} ({_mode_signs(m)})\nα = {_alpha_label(a_k)}: {ws.area(fixed):.3g}; some α: "
                 f"{ws.area(some):.3g} ({area_unit})")
        ax = _map_axes(fig, robot, 2, 4, m + 1, "")
        ax.pcolormesh(ws.x, ws.y, (fixed.astype(float) + some).T, cmap="Blues", vmin=0, vmax=2.4,
                      shading="nearest", zorder=-1)
        ref = refs[m]
        if ref is not None and ref.any() and not ref.all():
            cs = ax.contour(ws.x, ws.y, ref.T.astype(float), levels=[0.5], colors="k", linewidths=0.8)
            if _has_paths(cs):
                drew = True
                if len(ref_areas) > 1:
                    title += f"\nblack line: {ws.area(ref):.3g} ({area_unit})"
        ax.set_title(title)
    what = "reach and joint limits" if robot.joint_limits is not None else "reach alone"
    line = ""
    if drew:
        line = f"; black line: {what} at that α" + (f", area {ref_areas.pop()}" if len(ref_areas) == 1 else "")
    fig.suptitle(f"Workspaces per working mode with the robot's constraints (dark: α = {_alpha_label(a_k)}, "
                 f"light: some α{_swept_range(ws.alpha)}{line})")
    return fig
