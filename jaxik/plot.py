"""Figures: the paper's Figs. 5-14 and workspace, singularity, error and mechanism plots.

The only module that imports matplotlib (``pip install 'jaxik[plot]'``). Functions return
``matplotlib.figure.Figure`` objects built without pyplot, so they work headless; in Jupyter a
figure that ends a cell is shown as PNG (:class:`JaxikFigure`, no ``%matplotlib`` needed);
:func:`write_all` saves every figure atomically as PNG.
"""

from __future__ import annotations

import io
from pathlib import Path

import jax.numpy as jnp
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from . import _ik, _position
from ._io import atomic_path, check_writable_dir
from ._jacobians import positioning_error
from ._manipulator import crank_angles, elbows, platform_vertices
from ._orientation_search import chain_orientations
from ._workspace import default_box, grid_axis, singularity_loci, sweep

PI_LABELS = {np.pi / 2: "π/2", np.pi / 4: "π/4", np.pi / 6: "π/6"}
X_LABEL, Y_LABEL = "xS (length)", "yS (length)"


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


def _axes3d(fig, rows, cols, k, zlabel, title):
    """A 3-D axes over (xS, yS) with few ticks and room for the axis labels."""
    from matplotlib.ticker import MaxNLocator

    ax = fig.add_subplot(rows, cols, k, projection="3d")
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(4))
    ax.set_box_aspect(None, zoom=0.82)
    ax.set_title(title)
    ax.set_xlabel(X_LABEL, labelpad=12)
    ax.set_ylabel(Y_LABEL, labelpad=12)
    ax.set_zlabel(zlabel, labelpad=6)
    ax.tick_params(labelsize=8, pad=0)
    return ax


def _map_axes(fig, robot, rows, cols, k, title):
    """A 2-D axes over (xS, yS), equal aspect, with the base triangle drawn."""
    ax = fig.add_subplot(rows, cols, k)
    _draw_base(ax, robot)
    ax.set(xlabel=X_LABEL, ylabel=Y_LABEL, title=title, aspect="equal")
    return ax


def inner_pose(robot, n=31, n_alpha=12):
    """(x, y, alpha) deepest inside the workspace on a coarse grid (largest smallest reach
    margin of the three legs, among poses reachable in some mode): a pose to draw any robot at."""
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


def _alpha_label(alpha):
    for v, s in PI_LABELS.items():
        if abs(alpha - v) < 1e-12:
            return s
    return f"{alpha:.4g}"


def joint_surfaces(robot, alpha, mode=0, n=121, title=None):
    """q1, q2, q3 over (xS, yS) at fixed alpha as 3-D surfaces; unreachable cells masked."""
    xs, ys = _grid(robot, n)
    sol = _ik.ik(robot, xs[:, None], ys[None, :], alpha, mode=mode)
    q = np.asarray(sol.q)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    fig = _figure(15, 5)
    for i in range(3):
        ax = _axes3d(fig, 1, 3, i + 1, f"q{i + 1} (rad)", f"q{i + 1}")
        Z = np.ma.masked_invalid(_break_wraps(q[..., i]))
        ax.plot_surface(X, Y, Z, cmap="viridis", rstride=1, cstride=1, linewidth=0, antialiased=False)
    fig.suptitle(title or f"Joint angles over (xS, yS) for α = {_alpha_label(alpha)}, working mode {mode} "
                 f"({_mode_signs(mode)}); blank: unreachable")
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
    """q1, q2, q3 over (xS, yS) at fixed alpha as colour maps; unreachable cells white."""
    xs, ys = _grid(robot, n)
    q = np.asarray(_ik.ik(robot, xs[:, None], ys[None, :], alpha, mode=mode).q)
    fig = _figure(15, 4.4, "compressed")
    for i in range(3):
        ax = _map_axes(fig, robot, 1, 3, i + 1, f"q{i + 1}")
        m = ax.pcolormesh(xs, ys, np.ma.masked_invalid(q[..., i]).T, cmap="twilight", vmin=-np.pi, vmax=np.pi,
                          shading="nearest", zorder=-1)
        fig.colorbar(m, ax=ax, label=f"q{i + 1} (rad), wrapped to (-π, π]")
    fig.suptitle(title or f"Joint angles over (xS, yS) for α = {_alpha_label(alpha)}, mode {mode}; white: unreachable")
    return fig


def joint_scatter(robot, joints=(0, 1, 2), mode=0, n=25, n_alpha=24, title=None):
    """Joint angles over (xS, yS, alpha) as 3-D scatter plots coloured by the angle."""
    xs, ys = _grid(robot, n)
    al = np.linspace(-np.pi, np.pi, n_alpha, endpoint=False)
    X, Y, A = np.meshgrid(xs, ys, al, indexing="ij")
    sol = _ik.ik(robot, X, Y, A, mode=mode)
    ok = np.asarray(sol.valid)
    q = np.asarray(sol.q)
    fig = _figure(5.5 * len(joints), 5)
    for k, i in enumerate(joints):
        ax = _axes3d(fig, 1, len(joints), k + 1, "α (rad)", f"q{i + 1}")
        sc = ax.scatter(X[ok], Y[ok], A[ok], c=q[ok][:, i], cmap="twilight", vmin=-np.pi, vmax=np.pi, s=2)
        fig.colorbar(sc, ax=ax, shrink=0.6, pad=0.12, label=f"q{i + 1} (rad)")
    names = ", ".join(f"q{i + 1}" for i in joints)
    fig.suptitle(title or f"{names} over (xS, yS, α), mode {mode}: reachable poses only")
    return fig


def distinct_solutions(q, valid, tol=1e-6):
    """Number of distinct configurations among the modes: q (..., 8, 3), valid (..., 8) ->
    (...,) int; two modes count once when every angle agrees within tol (rad, wrapped)."""
    q, valid = np.asarray(q, float), np.asarray(valid, bool)
    d = np.abs(np.angle(np.exp(1j * (q[..., :, None, :] - q[..., None, :, :])))).max(-1)  # (..., 8, 8)
    same_earlier = (d <= tol) & valid[..., None, :] & np.tri(8, k=-1, dtype=bool)
    return (valid & ~same_earlier.any(-1)).sum(-1)


def solution_count(robot, alpha=np.pi / 4, n=121, title=None):
    """Fig. 8: where the solution is unique and where several exist at fixed alpha: the paper's
    q1 over (xS, yS, alpha) and, per (xS, yS), the number of distinct configurations."""
    xs, ys = _grid(robot, n)
    sol = _ik.ik(robot, xs[:, None], ys[None, :], alpha)
    count = distinct_solutions(sol.q, sol.valid)
    fig = _figure(13, 5.2)
    jx, jy = _grid(robot, 25)
    al = np.linspace(-np.pi, np.pi, 24, endpoint=False)
    X, Y, A = np.meshgrid(jx, jy, al, indexing="ij")
    s3 = _ik.ik(robot, X, Y, A, mode=0)
    ok, q = np.asarray(s3.valid), np.asarray(s3.q)
    ax = _axes3d(fig, 1, 2, 1, "α (rad)", "q1 over (xS, yS, α), mode 0")
    sc = ax.scatter(X[ok], Y[ok], A[ok], c=q[ok][:, 0], cmap="twilight", vmin=-np.pi, vmax=np.pi, s=2)
    fig.colorbar(sc, ax=ax, shrink=0.6, pad=0.12, label="q1 (rad)")
    ax = _map_axes(fig, robot, 1, 2, 2, f"distinct (q1, q2, q3) at α = {_alpha_label(alpha)}: "
                   f"{count.max()} inside")
    from matplotlib.colors import BoundaryNorm, ListedColormap

    levels = [0, 1, 2, 4, 8]
    cmap = ListedColormap(["white", "tab:red", "tab:orange", "gold", "tab:blue"])
    m = ax.pcolormesh(xs, ys, count.T, cmap=cmap, norm=BoundaryNorm([-0.5, 0.5, 1.5, 3, 6, 8.5], cmap.N),
                      shading="nearest", zorder=-1)
    cb = fig.colorbar(m, ax=ax, ticks=levels, label="number of configurations (count)")
    cb.ax.set_yticklabels([str(v) for v in levels])
    fig.suptitle(title or "Uniqueness: every reachable pose has 8 configurations (one per working mode), merging "
                 "pairwise only where a leg is stretched or folded\n(the workspace edge); a unique solution "
                 "needs the working mode fixed")
    return fig


def fixed_q1_branches(robot, xs, ys, q1, tau, legs23):
    """Crank 1 held at q1 on a grid, one chain branch and one leg-2/3 branch pair over the
    whole map (continuous), unlike the hold rule's per-point choice by cost.

    xs (nx,), ys (ny,); tau = +1 or -1 (the chain elbow, CONVENTIONS #6-7); legs23 = (s2, s3)
    signs. Returns q (nx, ny, 3), alpha (nx, ny), valid (nx, ny); q[..., 0] == q1 where valid.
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
    """Fig. 11: q2, q3 and the implied alpha over (xS, yS) with crank 1 held at q1, on each
    chain branch (rows), legs 2 and 3 in the branches of ``mode`` over the whole map."""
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
    fig.suptitle(f"q2, q3 over (xS, yS) for fixed q1 = {q1:.4g} rad: one chain branch per row, legs 2, 3 in "
                 f"branches ({s2}, {s3}) everywhere (continuous); white: not closable")
    return fig


def feasibility_q1(robot, n=31, n_q1=24):
    """Fig. 12: which (xS, yS, q1) admit a configuration with crank 1 held at q1 (any mode)."""
    xs, ys = _grid(robot, n)
    q1 = np.linspace(-np.pi, np.pi, n_q1, endpoint=False)
    X, Y, Q = np.meshgrid(xs, ys, q1, indexing="ij")
    pos = _position.ik_position(robot, X, Y, method="hold", q1=Q)
    ok = np.asarray(pos.valid) & (np.asarray(pos.rule) == _position.RULES.index("hold"))
    fig = _figure(7, 6)
    ax = _axes3d(fig, 1, 1, 1, "q1 (rad)", f"{ok.mean():.1%} of (xS, yS, q1) samples feasible")
    sc = ax.scatter(X[ok], Y[ok], Q[ok], c=np.asarray(pos.q)[ok][:, 1], cmap="twilight", s=3, vmin=-np.pi, vmax=np.pi)
    fig.colorbar(sc, ax=ax, shrink=0.6, pad=0.12, label="q2 (rad)")
    fig.suptitle("Feasibility over (xS, yS, q1) with crank 1 held (coloured by q2)")
    return fig


def position_only_maps(robot, n=61, criterion="rms"):
    """Fig. 13 / extra: the optimal orientation and its joint angles and error over (xS, yS)."""
    xs, ys = _grid(robot, n)
    pos = _position.ik_position(robot, xs[:, None], ys[None, :], criterion=criterion)
    v = np.asarray(pos.valid)
    panels = [(np.asarray(pos.q)[..., i], f"q{i + 1}", "twilight", (-np.pi, np.pi), f"q{i + 1} (rad)")
              for i in range(3)]
    panels += [(np.asarray(pos.alpha), "α (chosen)", "twilight", (-np.pi, np.pi), "α (rad)"),
               (np.asarray(pos.cost), f"{criterion} error", "magma", (None, None), "error (length per rad)")]
    fig = _figure(22, 4.4, "compressed")
    for k, (val, name, cmap, (lo, hi), label) in enumerate(panels):
        ax = _map_axes(fig, robot, 1, 5, k + 1, name)
        m = ax.pcolormesh(xs, ys, np.ma.masked_where(~v, val).T, cmap=cmap, vmin=lo, vmax=hi, shading="nearest",
                          zorder=-1)
        fig.colorbar(m, ax=ax, shrink=0.8, label=label)
    fig.suptitle(f"Position-only IK with the optimal orientation ({criterion!r} criterion): joint angles, "
                 "α and positioning error per unit joint error")
    return fig


def positioning_error_line(robot, y=None, alpha=None, mode=0, n=400):
    """Fig. 14: along xS, the closed form's loop-closure error (rounding level) and the
    joint-error sensitivity (RMS error of S per unit joint error) that actually matters.
    y, alpha default to :func:`inner_pose`'s (a line through the workspace of any robot)."""
    if y is None or alpha is None:
        _, y0, a0 = inner_pose(robot)
        y, alpha = y0 if y is None else y, a0 if alpha is None else alpha
    xlo, xhi, _, _ = default_box(robot)
    xs = np.linspace(xlo, xhi, n)
    sol = _ik.ik(robot, xs, y, alpha, mode=mode, elbow=True)
    v = np.asarray(sol.valid)
    # Forward along leg 1 (B1 -> A1 -> a1 -> S) from q1, the passive angle and alpha.
    q, el = np.asarray(sol.q), np.asarray(sol.elbow)
    A1 = np.asarray(_elbows_at(robot, q))[:, 0]
    l2 = float(robot.coupler[0])
    a1 = A1 + l2 * np.stack([np.cos(q[:, 0] + el[:, 0]), np.sin(q[:, 0] + el[:, 0])], -1)
    p1 = np.asarray(robot.platform)[0]
    R = np.array([[np.cos(alpha), -np.sin(alpha)], [np.sin(alpha), np.cos(alpha)]])
    S_fwd = a1 - R @ p1
    err = np.hypot(S_fwd[:, 0] - xs, S_fwd[:, 1] - y)
    res = np.abs(np.asarray(_ik.closure_residual(robot, jnp.where(v[:, None], q, 0.0), xs, y, alpha))).max(-1)
    sens = np.asarray(positioning_error(robot, jnp.where(v[:, None], q, 0.0), xs, y, alpha))
    worst = np.asarray(positioning_error(robot, jnp.where(v[:, None], q, 0.0), xs, y, alpha, kind="worst"))
    pos = _position.ik_position(robot, xs, np.full_like(xs, y))
    fig = _figure(13, 4.4)
    ax = fig.add_subplot(1, 2, 1)
    floor = 1e-19
    ax.semilogy(xs[v], np.maximum(err[v], floor), ".", ms=3, label="|S(fk of leg 1) - S|")
    ax.semilogy(xs[v], np.maximum(res[v], floor), ".", ms=3, label="max loop residual")
    ax.axhline(np.finfo(q.dtype).eps, color="k", lw=0.8, ls=":", label=f"{q.dtype} eps")
    ax.set(xlabel=X_LABEL, ylabel="error (length)", ylim=(floor / 3, 1e-12),
           title=f"closed-form error (rounding level; exact 0 drawn at {floor:g})")
    ax.legend()
    ax = fig.add_subplot(1, 2, 2)
    ax.plot(xs[v], sens[v], label=f"RMS, α = {_alpha_label(alpha)}, mode {mode}")
    ax.plot(xs[v], worst[v], label=f"worst case, α = {_alpha_label(alpha)}")
    pv = np.asarray(pos.valid)
    ax.plot(xs[pv], np.asarray(pos.cost)[pv], label="RMS, optimal α and mode")
    ax.set(xlabel=X_LABEL, ylabel="S error per joint error (length per rad)", title="joint-error sensitivity",
           ylim=(0, np.nanpercentile(np.where(v, worst, np.nan), 95) * 1.2 if v.any() else 1))
    ax.legend()
    fig.suptitle(f"Positioning error along xS at yS = {y:.4g}")
    return fig


def workspace_maps(robot, n=161, n_alpha=72, alphas=(0.0, np.pi / 6, np.pi / 4, np.pi / 2)):
    """Constant-orientation workspaces at a few alphas, and the maximal and dexterous ones."""
    xlo, xhi, ylo, yhi = default_box(robot)
    al = np.linspace(-np.pi, np.pi, n_alpha, endpoint=False)
    al = np.sort(np.concatenate([al, alphas]))
    ws = sweep(robot, x=(xlo, xhi, n), y=(ylo, yhi, n), alpha=al, error_maps=False)
    panels = [(ws.constant_orientation(int(np.argmin(np.abs(al - a)))), f"α = {_alpha_label(a)}") for a in alphas]
    panels += [(ws.maximal(), "maximal (some α)"), (ws.dexterous(), "dexterous (every α)")]
    fig = _figure(4 * len(panels), 4.8, "compressed")
    for k, (mask, name) in enumerate(panels):
        ax = _map_axes(fig, robot, 1, len(panels), k + 1, f"{name}\narea {ws.area(mask):.4g} (length²)")
        ax.pcolormesh(ws.x, ws.y, mask.T, cmap="Blues", vmin=0, vmax=1.3, shading="nearest", zorder=-1)
    fig.suptitle("Workspaces (any working mode; without joint limits every mode has the same one)")
    return fig


def singularity_maps(robot, alpha=np.pi / 4, modes=(0, 1, 2, 3), n=241):
    """Type-I (a leg stretched or folded: B_ii = 0) and type-II (det A = 0) loci at fixed alpha."""
    xlo, xhi, ylo, yhi = default_box(robot)
    fig = _figure(4.4 * len(modes), 4.6, "compressed")
    for k, m in enumerate(modes):
        loci = singularity_loci(robot, alpha, m, x=(xlo, xhi, n), y=(ylo, yhi, n))
        xs, ys, det = loci.x, loci.y, loci.det_a
        ax = _map_axes(fig, robot, 1, len(modes), k + 1,
                       f"mode {m} ({_mode_signs(m)})\nblack: type II, green: type I (reach edge)")
        ax.pcolormesh(xs, ys, np.ma.masked_invalid(np.sign(det)).T, cmap="coolwarm", vmin=-3, vmax=3,
                      shading="nearest", zorder=-1)
        if np.nanmin(det) < 0 < np.nanmax(det):
            ax.contour(xs, ys, det.T, levels=[0], colors="k", linewidths=1.2)
        ax.contour(xs, ys, np.nan_to_num(loci.margin, nan=-1.0).T, levels=[0], colors="tab:green", linewidths=1.2)
    fig.suptitle(f"Singularity loci at α = {_alpha_label(alpha)}; colour: sign of det A")
    return fig


def _draw_base(ax, robot):
    b = np.asarray(robot.base)
    ax.plot(*np.vstack([b, b[:1]]).T, "k--", lw=0.8)
    ax.plot(*b.T, "ks", ms=4)


def _elbows_at(robot, q):
    """Elbow points (*, 3, 2) from joint readings q (*, 3) (the robot's joint offsets added)."""
    return elbows(robot, crank_angles(robot, jnp.asarray(q)))


def draw(robot, q, x, y, alpha, ax=None, title=None):
    """Draw the mechanism (base, cranks, couplers, platform) with joint readings q at pose (x, y, alpha)."""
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
    ax.set(aspect="equal", xlabel="x (length)", ylabel="y (length)",
           title=title or f"q = ({q[0]:.3f}, {q[1]:.3f}, {q[2]:.3f}) rad")
    return ax.figure


def mechanism_modes(robot, x=None, y=None, alpha=None):
    """All 8 working modes of one pose, drawn; the pose defaults to :func:`inner_pose`."""
    if x is None or y is None or alpha is None:
        x, y, alpha = inner_pose(robot)
    sol = _ik.ik(robot, x, y, alpha)
    fig = _figure(16, 8.5)
    pts = np.concatenate([np.asarray(robot.base), np.asarray(_elbows_at(robot, sol.q)).reshape(-1, 2)])
    lo, hi = np.nanmin(pts, 0), np.nanmax(pts, 0)
    pad = 0.08 * (hi - lo).max()
    for m in range(8):
        ax = fig.add_subplot(2, 4, m + 1)
        if bool(sol.valid[m]):
            draw(robot, sol.q[m], x, y, alpha, ax=ax, title=f"mode {m} ({_mode_signs(m)})")
        else:
            ax.set_title(f"mode {m}: unreachable")
        ax.set(xlim=(lo[0] - pad, hi[0] + pad), ylim=(lo[1] - pad, hi[1] + pad), aspect="equal")
    fig.axes[0].legend(loc="lower left", fontsize=7)
    fig.suptitle(f"The 8 working modes at S = ({x:.4g}, {y:.4g}), α = {_alpha_label(alpha)}")
    return fig


def explore(robot, x, y, alpha, mode=0, n=61):
    """One view of a pose for interactive exploration (what a slider callback redraws): the
    constant-orientation workspace of ``mode`` at alpha with its singularity curves and S,
    the mechanism in ``mode`` over its other valid modes (grey), and the legs' reach margins
    with the Jacobian's condition number. x, y, alpha: floats; mode: 0..7."""
    if isinstance(mode, bool) or not isinstance(mode, (int, np.integer)) or not 0 <= mode < 8:
        raise ValueError(f"explore: mode must be an int in 0..7, got {mode!r}")
    x, y, alpha = (float(v) for v in (x, y, alpha))
    from ._jacobians import singularity

    xlo, xhi, ylo, yhi = default_box(robot)
    loci = singularity_loci(robot, alpha, mode, x=(xlo, xhi, n), y=(ylo, yhi, n))
    sol = _ik.ik(robot, x, y, alpha)
    valid, q, margin = np.asarray(sol.valid), np.asarray(sol.q), np.asarray(sol.margin)
    fig = _figure(15, 4.8)
    ax = _map_axes(fig, robot, 1, 3, 1, f"workspace at α = {_alpha_label(alpha)}, mode {mode}\n"
                   "black: type II, green: type I")
    reach = np.where(np.isnan(loci.margin), 0.0, (loci.margin >= 0).astype(float))
    ax.pcolormesh(loci.x, loci.y, reach.T, cmap="Blues", vmin=0, vmax=1.3, shading="nearest", zorder=-1)
    det = np.asarray(loci.det_a)
    if np.nanmin(det) < 0 < np.nanmax(det):
        ax.contour(loci.x, loci.y, det.T, levels=[0], colors="k", linewidths=1.0)
    ax.contour(loci.x, loci.y, np.nan_to_num(loci.margin, nan=-1.0).T, levels=[0], colors="tab:green",
               linewidths=1.0)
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
        ax.set(xlabel="x (length)", ylabel="y (length)", aspect="equal",
               title=f"mode {mode}: S = ({x:.3g}, {y:.3g}) unreachable")
        _draw_base(ax, robot)
        ax.plot(x, y, "r+", ms=12, mew=2)
    ax = fig.add_subplot(1, 3, 3)
    ax.barh([1, 2, 3], margin, color=["tab:blue" if v >= 0 else "tab:red" for v in margin])
    ax.axvline(0, color="k", lw=0.8)
    ax.set(yticks=[1, 2, 3], yticklabels=["leg 1", "leg 2", "leg 3"], xlabel="reach margin (length)",
           title=f"reach margins: {int(valid.sum())} of 8 modes valid")
    ax.invert_yaxis()
    return fig


def animate_path(robot, path, out, *, q=None, pose=None, fps=12, dpi=60, stride=1):
    """Write a GIF (or MP4 when ffmpeg is present) of the mechanism following a path, atomically.

    path: a result of :func:`jaxik.ik_path` (give ``pose`` (T, 3)), :func:`jaxik.fk_path` (give
    the joint path ``q`` (T, 3)) or :func:`jaxik.position_path` (give ``pose`` (T, 2) or (T, 3)).
    Shows the trace of S, marks type-II crossings (black x) and restarts (orange o), and the
    joint angles over the samples. Frames every ``stride`` samples. Returns the output path.
    """
    from matplotlib import animation

    out = Path(out)
    if out.suffix not in (".gif", ".mp4"):
        raise ValueError(f"animate_path: out must end in .gif or .mp4, got {out.name!r}")
    if out.suffix == ".mp4" and not animation.FFMpegWriter.isAvailable():
        raise ValueError("animate_path: .mp4 needs ffmpeg on PATH; write a .gif instead")
    fields = getattr(path, "_fields", ())
    crossings = restarts = None
    if "converged" in fields:                       # PosePath: the joints were given
        if q is None:
            raise ValueError("animate_path: an fk_path result needs q=, the joint path (T, 3)")
        P, ok, crossings = np.asarray(path.pose), np.asarray(path.converged), np.asarray(path.type2_crossing)
        Q = np.asarray(q, float)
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
    if not isinstance(stride, (int, np.integer)) or stride < 1:
        raise ValueError(f"animate_path: stride must be a positive int, got {stride!r}")
    T = len(Q)
    t = np.arange(T)
    b = np.asarray(robot.base)
    A = np.asarray(_elbows_at(robot, np.where(ok[:, None], Q, 0.0)))                      # (T, 3, 2)
    V = np.asarray(platform_vertices(robot, *np.where(ok[:, None], P, 0.0).T))           # (T, 3, 2)
    pts = np.concatenate([b, A[ok].reshape(-1, 2), V[ok].reshape(-1, 2)])
    lo, hi = pts.min(0), pts.max(0)
    pad = 0.06 * (hi - lo).max()
    fig = _figure(10, 4.6)
    ax = fig.add_subplot(1, 2, 1)
    ax.set(xlim=(lo[0] - pad, hi[0] + pad), ylim=(lo[1] - pad, hi[1] + pad), aspect="equal",
           xlabel="x (length)", ylabel="y (length)")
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
    for flags, name in marks:
        for k in np.flatnonzero(flags):
            bx.axvline(k, color="k" if name != "restart" else "tab:orange", lw=0.8, ls="--")
    now = bx.axvline(0, color="r", lw=1)
    bx.set(xlabel="sample (index)", ylabel="joint angle (rad)", title="joint angles")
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
        ax.set_title(f"sample {k} of {T}" + ("" if ok[k] else ", unreachable") + flag)

    frame(0)
    ax.set_title(f"sample {T} of {T}, type-II crossing, restart, unreachable")  # room for the longest title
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


def sweep_maps(ws):
    """Maps of a saved sweep (:class:`jaxik.Workspace`, no recomputation): the maximal and
    dexterous workspaces, the share of alphas reachable, and, when the sweep kept them, the
    best error, condition number, and the orientation and mode where the error is least."""
    robot = ws.robot
    share = np.asarray(ws.alpha_share).max(-1)
    panels = [(ws.maximal().astype(float), f"maximal (some α)\narea {ws.area(ws.maximal()):.4g} (length²)",
               "Blues", (0, 1.3), None),
              (ws.dexterous().astype(float), f"dexterous (every α)\narea {ws.area(ws.dexterous()):.4g} (length²)",
               "Blues", (0, 1.3), None),
              (np.where(share > 0, share, np.nan), "share of α reachable\n(best mode)", "viridis", (0, 1),
               "share of α samples (fraction)")]
    err = np.asarray(ws.best_error, float)
    if np.isfinite(err).any():
        ok = np.isfinite(err)
        panels += [(np.where(ok, err, np.nan), "least RMS error\nover α and modes", "magma",
                    (None, float(np.nanpercentile(np.where(ok, err, np.nan), 95))), "error (length per rad)"),
                   (np.where(ok, np.asarray(ws.best_cond, float), np.nan), "least cond J\nover α and modes",
                    "magma", (1, None), "condition number (ratio)"),
                   (np.where(ok, np.asarray(ws.best_alpha, float), np.nan), "α of the least error", "twilight",
                    (-np.pi, np.pi), "α (rad)")]
    fig = _figure(4.6 * len(panels), 4.8, "compressed")
    for k, (v, title, cmap, (lo, hi), label) in enumerate(panels):
        ax = _map_axes(fig, robot, 1, len(panels), k + 1, title)
        m = ax.pcolormesh(ws.x, ws.y, np.ma.masked_invalid(v).T, cmap=cmap, vmin=lo, vmax=hi, shading="nearest",
                          zorder=-1)
        if label:
            fig.colorbar(m, ax=ax, shrink=0.8, label=label)
    fig.suptitle(f"Sweep of {ws.n_poses} poses ({len(ws.x)} x {len(ws.y)} x {len(ws.alpha)}), modes "
                 f"{', '.join(str(int(m)) for m in ws.modes)}")
    return fig


def design_maps(before, after, alpha_range, n=101, n_alpha=13):
    """Before/after maps of a design: the maximal and dexterous workspaces of two robots over
    an orientation range (grids of the IK's validity on one common window), titled with the
    exact (x, y, alpha) volume of each (:func:`jaxik.orientation_volume`)."""
    from ._area import orientation_volume

    lo, hi = (float(v) for v in alpha_range)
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
                ax.text(0.02, 0.02, f"volume {volume:.4g} (length² rad)", transform=ax.transAxes, fontsize=9)
    fig.suptitle(f"Design for the (x, y, α) workspace volume over α in [{lo:.3g}, {hi:.3g}] rad")
    return fig


def write_sweep_figures(sweep_file, folder):
    """``jaxik plot SWEEP.npz --out DIR``: :func:`sweep_maps` of a saved sweep, written as
    ``DIR/sweep_maps.png`` (atomically); returns the written paths."""
    from ._workspace import Workspace

    ws = Workspace.load(sweep_file)
    folder = check_writable_dir(folder)
    return [save(sweep_maps(ws), folder / "sweep_maps.png")]


def save(fig, path):
    """Save a figure as PNG atomically (temporary file, then rename)."""
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=fig.dpi)
    return Path(path)


def paper_figures(robot, resolution=121):
    """(file name, builder) pairs for Figs. 5-14 and the extra figures."""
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
    """Write every figure of :func:`paper_figures` into ``folder`` (created if needed)."""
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
    speed = "length/s" if limits and robot.speed_limits is not None else "length per rad"
    force = "torque/length" if limits and robot.torque_limits is not None else "1/length"
    return speed, force


def ellipses(robot, pose=None, mode=0, ax=None, *, limits=False, title=None):
    """The mechanism at ``pose`` (x, y, alpha; default :func:`inner_pose`) in one working mode,
    with the translational velocity and force ellipses at S (:func:`jaxik.ellipses`; velocity
    with alpha held, force with zero moment). Each ellipse is drawn at a scale that makes it
    visible next to the mechanism; the legend gives its semi-axes in their units."""
    from matplotlib.patches import Ellipse

    from . import _statics

    x, y, alpha = inner_pose(robot) if pose is None else (float(v) for v in pose)
    sol = _ik.ik(robot, x, y, alpha, mode)
    if not bool(sol.valid):
        raise ValueError(f"plot.ellipses: the pose ({x:.4g}, {y:.4g}, {alpha:.4g}) is not reachable in mode {mode}")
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
    """Maps over (xS, yS) at one orientation and mode (:func:`jaxik.actuator_maps`): the largest
    force at S the actuators exert or resist in every direction (torque_limits; per unit
    torque without them) and the largest isotropic speed of S with alpha held (speed_limits;
    per unit joint speed without them)."""
    from . import _statics

    xs, ys = _grid(robot, n)
    maps = _statics.actuator_maps(robot, xs[:, None], ys[None, :], alpha, mode)
    speed_unit, force_unit = _statics_units(robot, True)
    panels = [(np.asarray(maps.force), "largest force in every direction", f"force ({force_unit})"),
              (np.asarray(maps.speed), "largest speed in every direction\n(α held)", f"speed ({speed_unit})")]
    fig = _figure(10, 4.8, "compressed")
    for k, (v, name, label) in enumerate(panels):
        ax = _map_axes(fig, robot, 1, 2, k + 1, f"mode {mode} ({_mode_signs(mode)}): {name}")
        finite = v[np.isfinite(v)]
        hi = float(np.percentile(finite, 95)) if finite.size else None
        m = ax.pcolormesh(xs, ys, np.ma.masked_invalid(v).T, cmap="viridis", vmin=0, vmax=hi, shading="nearest",
                          zorder=-1)
        fig.colorbar(m, ax=ax, shrink=0.8, label=label)
    fig.suptitle(f"Actuator limits at α = {_alpha_label(alpha)}")
    return fig


# -- Working modes with link interference and passive-joint limits (issue 23) ----------------------

def _without_configuration_constraints(robot):
    return robot.replace(elbow_limits=None, platform_joint_limits=None, link_width=None)


def mode_workspaces(robot, alpha=np.pi / 6, n=121, n_alpha=24, ws=None):
    """The workspace of each of the 8 working modes, one panel each: dark, the constant-orientation
    workspace at ``alpha``; light, the maximal one (some swept alpha); the black line, the
    constant-orientation workspace of reach (and joint limits) alone, the same for every mode.

    With link interference or passive-joint limits in the robot (``link_width``,
    ``elbow_limits``, ``platform_joint_limits``) the modes differ. ``ws``: a sweep of the robot
    over all 8 modes to reuse (its alpha nearest to ``alpha`` is drawn); otherwise one is run on
    an n x n grid over :func:`default_box` with n_alpha orientations plus ``alpha``.
    """
    if ws is None:
        xlo, xhi, ylo, yhi = default_box(robot)
        al = np.sort(np.append(np.linspace(-np.pi, np.pi, n_alpha, endpoint=False), alpha))
        ws = sweep(robot, x=(xlo, xhi, n), y=(ylo, yhi, n), alpha=al, error_maps=False)
    if sorted(int(m) for m in ws.modes) != list(range(8)):
        raise ValueError(f"mode_workspaces: the sweep must hold all 8 modes, got {list(ws.modes)}")
    k = int(np.argmin(np.abs(np.asarray(ws.alpha) - alpha)))
    ref = sweep(_without_configuration_constraints(robot), x=np.asarray(ws.x), y=np.asarray(ws.y),
                alpha=[float(ws.alpha[k])], error_maps=False).constant_orientation(0)
    fig = _figure(16, 8.8, "compressed")
    for m in range(8):
        fixed, some = ws.constant_orientation(k, m), ws.maximal(m)
        ax = _map_axes(fig, robot, 2, 4, m + 1, f"mode {m} ({_mode_signs(m)})\nα = {_alpha_label(float(ws.alpha[k]))}: "
                       f"{ws.area(fixed):.3g}; some α: {ws.area(some):.3g} (length²)")
        ax.pcolormesh(ws.x, ws.y, (fixed.astype(float) + some).T, cmap="Blues", vmin=0, vmax=2.4,
                      shading="nearest", zorder=-1)
        if ref.any() and not ref.all():
            ax.contour(ws.x, ws.y, ref.T.astype(float), levels=[0.5], colors="k", linewidths=0.8)
    fig.suptitle(f"Workspaces per working mode with the robot's constraints (dark: α = "
                 f"{_alpha_label(float(ws.alpha[k]))}, light: some α; black line: reach alone at that α, "
                 f"area {ws.area(ref):.3g})")
    return fig
