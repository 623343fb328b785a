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
from ._manipulator import Manipulator, elbows, platform_vertices
from ._workspace import grid_axis, singularity_loci, sweep

PI_LABELS = {np.pi / 2: "π/2", np.pi / 4: "π/4", np.pi / 6: "π/6"}
Q_LABEL = "angle (rad, wrapped to (-π, π])"


class JaxikFigure(Figure):
    """A matplotlib Figure that IPython/Jupyter display as PNG (``_repr_png_``) without pyplot
    or an inline backend; everything else is ``matplotlib.figure.Figure``."""

    repr_dpi = 72  # notebook PNGs: modest size (a 15-inch figure is 1080 px wide)

    def _repr_png_(self):
        buf = io.BytesIO()
        self.savefig(buf, format="png", dpi=self.repr_dpi)
        return buf.getvalue()


def _figure(w=12.0, h=4.0):
    fig = JaxikFigure(figsize=(w, h), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def default_box(robot: Manipulator, margin=0.05):
    """(xlo, xhi, ylo, yhi) enclosing every point any leg can reach (with the platform)."""
    base = np.asarray(robot.base)
    reach = np.asarray(robot.crank) + np.asarray(robot.coupler) + np.linalg.norm(robot.platform, axis=1)
    lo = np.max(base - reach[:, None], axis=0)
    hi = np.min(base + reach[:, None], axis=0)
    pad = margin * (hi - lo)
    return lo[0] - pad[0], hi[0] + pad[0], lo[1] - pad[1], hi[1] + pad[1]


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
    fig = _figure(15, 4.8)
    for i in range(3):
        ax = fig.add_subplot(1, 3, i + 1, projection="3d")
        Z = np.ma.masked_invalid(_break_wraps(q[..., i]))
        ax.plot_surface(X, Y, Z, cmap="viridis", rstride=1, cstride=1, linewidth=0, antialiased=False)
        ax.set(xlabel="xS", ylabel="yS", zlabel=f"q{i + 1}", title=f"q{i + 1}")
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
    fig = _figure(15, 4.4)
    for i in range(3):
        ax = fig.add_subplot(1, 3, i + 1)
        m = ax.pcolormesh(xs, ys, np.ma.masked_invalid(q[..., i]).T, cmap="twilight", vmin=-np.pi, vmax=np.pi,
                          shading="nearest")
        _draw_base(ax, robot)
        ax.set(xlabel="xS", ylabel="yS", title=f"q{i + 1}", aspect="equal")
        fig.colorbar(m, ax=ax, label=Q_LABEL)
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
        ax = fig.add_subplot(1, len(joints), k + 1, projection="3d")
        sc = ax.scatter(X[ok], Y[ok], A[ok], c=q[ok][:, i], cmap="twilight", vmin=-np.pi, vmax=np.pi, s=2)
        ax.set(xlabel="xS", ylabel="yS", zlabel="α", title=f"q{i + 1}")
        fig.colorbar(sc, ax=ax, shrink=0.6, label=f"q{i + 1} (rad)")
    names = ", ".join(f"q{i + 1}" for i in joints)
    fig.suptitle(title or f"{names} over (xS, yS, α), mode {mode}: reachable poses only")
    return fig


def fixed_q1_maps(robot, q1=np.pi / 4, mode=0, n=121):
    """Fig. 11: q2, q3 over (xS, yS) with crank 1 held at q1 (no fallback); and the alpha it implies."""
    xs, ys = _grid(robot, n)
    pos = _position.ik_position(robot, xs[:, None], ys[None, :], method="hold", q1=q1, mode=mode)
    held = np.asarray(pos.valid) & (np.asarray(pos.rule) == _position.RULES.index("hold"))
    fig = _figure(15, 4.4)
    panels = [(np.asarray(pos.q)[..., 1], "q2"), (np.asarray(pos.q)[..., 2], "q3"), (np.asarray(pos.alpha), "α")]
    for k, (v, name) in enumerate(panels):
        ax = fig.add_subplot(1, 3, k + 1)
        m = ax.pcolormesh(xs, ys, np.ma.masked_where(~held, v).T, cmap="twilight", vmin=-np.pi, vmax=np.pi,
                          shading="nearest")
        _draw_base(ax, robot)
        ax.set(xlabel="xS", ylabel="yS", title=name, aspect="equal")
        fig.colorbar(m, ax=ax, label="rad")
    fig.suptitle(f"q2, q3 over (xS, yS) for fixed q1 = {q1:.4g} (mode {mode}); white: infeasible with this q1")
    return fig


def feasibility_q1(robot, n=31, n_q1=24):
    """Fig. 12: which (xS, yS, q1) admit a configuration with crank 1 held at q1 (any mode)."""
    xs, ys = _grid(robot, n)
    q1 = np.linspace(-np.pi, np.pi, n_q1, endpoint=False)
    X, Y, Q = np.meshgrid(xs, ys, q1, indexing="ij")
    pos = _position.ik_position(robot, X, Y, method="hold", q1=Q)
    ok = np.asarray(pos.valid) & (np.asarray(pos.rule) == _position.RULES.index("hold"))
    fig = _figure(7, 6)
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    sc = ax.scatter(X[ok], Y[ok], Q[ok], c=np.asarray(pos.q)[ok][:, 1], cmap="twilight", s=3, vmin=-np.pi, vmax=np.pi)
    fig.colorbar(sc, ax=ax, shrink=0.6, label="q2 (rad)")
    ax.set(xlabel="xS", ylabel="yS", zlabel="q1", title=f"{ok.mean():.1%} of (xS, yS, q1) samples feasible")
    fig.suptitle("Feasibility over (xS, yS, q1) with crank 1 held (coloured by q2)")
    return fig


def position_only_maps(robot, n=61, criterion="rms"):
    """Fig. 13 / extra: the optimal orientation and its joint angles and error over (xS, yS)."""
    xs, ys = _grid(robot, n)
    pos = _position.ik_position(robot, xs[:, None], ys[None, :], criterion=criterion)
    v = np.asarray(pos.valid)
    panels = [(np.asarray(pos.q)[..., i], f"q{i + 1}", "twilight", (-np.pi, np.pi)) for i in range(3)]
    panels += [(np.asarray(pos.alpha), "α (chosen)", "twilight", (-np.pi, np.pi)),
               (np.asarray(pos.cost), f"{criterion} error", "magma", (None, None))]
    fig = _figure(22, 4.4)
    for k, (val, name, cmap, (lo, hi)) in enumerate(panels):
        ax = fig.add_subplot(1, 5, k + 1)
        m = ax.pcolormesh(xs, ys, np.ma.masked_where(~v, val).T, cmap=cmap, vmin=lo, vmax=hi, shading="nearest")
        _draw_base(ax, robot)
        ax.set(xlabel="xS", ylabel="yS", title=name, aspect="equal")
        fig.colorbar(m, ax=ax, shrink=0.8)
    fig.suptitle(f"Position-only IK with the optimal orientation ({criterion!r} criterion): joint angles, "
                 "α and positioning error per unit joint error")
    return fig


def positioning_error_line(robot, y=0.4, alpha=np.pi / 4, mode=0, n=400):
    """Fig. 14: along xS, the closed form's loop-closure error (rounding level) and the
    joint-error sensitivity (RMS error of S per unit joint error) that actually matters."""
    xlo, xhi, _, _ = default_box(robot)
    xs = np.linspace(xlo, xhi, n)
    sol = _ik.ik(robot, xs, y, alpha, mode=mode, elbow=True)
    v = np.asarray(sol.valid)
    # Forward along leg 1 (B1 -> A1 -> a1 -> S) from q1, the passive angle and alpha.
    q, el = np.asarray(sol.q), np.asarray(sol.elbow)
    A1 = np.asarray(elbows(robot, q))[:, 0]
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
    ax.set(xlabel="xS", ylabel="length", ylim=(floor / 3, 1e-12),
           title=f"closed-form error (rounding level; exact 0 drawn at {floor:g})")
    ax.legend()
    ax = fig.add_subplot(1, 2, 2)
    ax.plot(xs[v], sens[v], label=f"RMS, α = {_alpha_label(alpha)}, mode {mode}")
    ax.plot(xs[v], worst[v], label=f"worst case, α = {_alpha_label(alpha)}")
    pv = np.asarray(pos.valid)
    ax.plot(xs[pv], np.asarray(pos.cost)[pv], label="RMS, optimal α and mode")
    ax.set(xlabel="xS", ylabel="error of S per unit joint error", title="joint-error sensitivity",
           ylim=(0, np.nanpercentile(np.where(v, worst, np.nan), 95) * 1.2 if v.any() else 1))
    ax.legend()
    fig.suptitle(f"Positioning error along xS at yS = {y}")
    return fig


def workspace_maps(robot, n=161, n_alpha=72, alphas=(0.0, np.pi / 6, np.pi / 4, np.pi / 2)):
    """Constant-orientation workspaces at a few alphas, and the maximal and dexterous ones."""
    xlo, xhi, ylo, yhi = default_box(robot)
    al = np.linspace(-np.pi, np.pi, n_alpha, endpoint=False)
    al = np.sort(np.concatenate([al, alphas]))
    ws = sweep(robot, x=(xlo, xhi, n), y=(ylo, yhi, n), alpha=al, error_maps=False)
    panels = [(ws.constant_orientation(int(np.argmin(np.abs(al - a)))), f"α = {_alpha_label(a)}") for a in alphas]
    panels += [(ws.maximal(), "maximal (some α)"), (ws.dexterous(), "dexterous (every α)")]
    fig = _figure(4 * len(panels), 4.4)
    for k, (mask, name) in enumerate(panels):
        ax = fig.add_subplot(1, len(panels), k + 1)
        ax.pcolormesh(ws.x, ws.y, mask.T, cmap="Blues", vmin=0, vmax=1.3, shading="nearest")
        _draw_base(ax, robot)
        ax.set(xlabel="xS", ylabel="yS", title=f"{name}\narea {ws.area(mask):.4g}", aspect="equal")
    fig.suptitle("Workspaces (any working mode; without joint limits every mode has the same one)")
    return fig


def singularity_maps(robot, alpha=np.pi / 4, modes=(0, 1, 2, 3), n=241):
    """Type-I (a leg stretched or folded: B_ii = 0) and type-II (det A = 0) loci at fixed alpha."""
    xlo, xhi, ylo, yhi = default_box(robot)
    fig = _figure(4.4 * len(modes), 4.6)
    for k, m in enumerate(modes):
        loci = singularity_loci(robot, alpha, m, x=(xlo, xhi, n), y=(ylo, yhi, n))
        xs, ys, det = loci.x, loci.y, loci.det_a
        ax = fig.add_subplot(1, len(modes), k + 1)
        ax.pcolormesh(xs, ys, np.ma.masked_invalid(np.sign(det)).T, cmap="coolwarm", vmin=-3, vmax=3,
                      shading="nearest")
        if np.nanmin(det) < 0 < np.nanmax(det):
            ax.contour(xs, ys, det.T, levels=[0], colors="k", linewidths=1.2)
        ax.contour(xs, ys, np.nan_to_num(loci.margin, nan=-1.0).T, levels=[0], colors="tab:green", linewidths=1.2)
        _draw_base(ax, robot)
        ax.set(xlabel="xS", ylabel="yS", aspect="equal",
               title=f"mode {m} ({_mode_signs(m)})\nblack: type II, green: type I (reach edge)")
    fig.suptitle(f"Singularity loci at α = {_alpha_label(alpha)}; colour: sign of det A")
    return fig


def _draw_base(ax, robot):
    b = np.asarray(robot.base)
    ax.plot(*np.vstack([b, b[:1]]).T, "k--", lw=0.8)
    ax.plot(*b.T, "ks", ms=4)


def draw(robot, q, x, y, alpha, ax=None, title=None):
    """Draw the mechanism (base, cranks, couplers, platform) in configuration q at pose (x, y, alpha)."""
    if ax is None:
        fig = _figure(5, 5)
        ax = fig.add_subplot(1, 1, 1)
    q = np.asarray(q, float)
    b = np.asarray(robot.base)
    A = np.asarray(elbows(robot, q))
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
    ax.set(aspect="equal", title=title or f"q = ({q[0]:.3f}, {q[1]:.3f}, {q[2]:.3f})")
    return ax.figure


def mechanism_modes(robot, x=0.5, y=0.35, alpha=np.pi / 6):
    """All 8 working modes of one pose, drawn."""
    sol = _ik.ik(robot, x, y, alpha)
    fig = _figure(16, 8.5)
    pts = np.concatenate([np.asarray(robot.base), np.asarray(elbows(robot, sol.q)).reshape(-1, 2)])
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
    fig.suptitle(f"The 8 working modes at S = ({x}, {y}), α = {_alpha_label(alpha)}")
    return fig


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
        ("fig08_q1_over_x_y_alpha.png", lambda: joint_scatter(robot, joints=(0,))),
        ("fig09_q_over_x_y_alpha.png", lambda: joint_scatter(robot)),
        ("fig10_q_maps_alpha_pi4.png", lambda: joint_maps(robot, np.pi / 4, n=n)),
        ("fig11_q2_q3_fixed_q1_pi4.png", lambda: fixed_q1_maps(robot, np.pi / 4, n=n)),
        ("fig12_feasibility_x_y_q1.png", lambda: feasibility_q1(robot)),
        ("fig13_position_only_optimal.png", lambda: position_only_maps(robot, n=max(21, n // 2))),
        ("fig14_positioning_error_along_x.png", lambda: positioning_error_line(robot)),
        ("extra_workspaces.png", lambda: workspace_maps(robot, n=n)),
        ("extra_singularity_loci.png", lambda: singularity_maps(robot, n=2 * n)),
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
