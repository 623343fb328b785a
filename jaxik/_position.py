"""Position-only IK: (x, y) given, the orientation chosen by the paper's rules or by optimisation."""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._criteria import resolve_criterion
from ._ik import MODES, branch_angles, check_robot, leg_geometry, normalize_mode, select_mode, solve_signed
from ._numerics import float_dtype, reach_tol, safe_atan2, safe_sqrt, wrap_angle

#: Which rule produced a configuration (``PositionSolution.rule`` indexes this).
RULES = ("optimal", "crank", "hold")
METHODS = RULES
_PLUS = MODES > 0  # (8, 3)


class PositionSolution(NamedTuple):
    """Result of :func:`ik_position`, per point of the broadcast (x, y) batch.

    q:     (*batch, 3) actuated angles, NaN where no configuration was found.
    alpha: (*batch,) the chosen orientation in (-pi, pi].
    mode:  (*batch,) int8 working mode 0..7 (-1 where invalid).
    valid: (*batch,) bool.
    cost:  (*batch,) criterion value at the chosen configuration (inf where invalid).
    rule:  (*batch,) int8 index into :data:`RULES`: "hold" points that fell back say "crank".
    """

    q: jax.Array
    alpha: jax.Array
    mode: jax.Array
    valid: jax.Array
    cost: jax.Array
    rule: jax.Array


def chain_orientations(robot, x, y, q1):
    """Orientations closing the chain B_1-A-a-S for a given crank angle q1: (*b, 2) per coupler
    elbow tau = +1, -1 (CONVENTIONS #6, #7), and whether |l2 - l3| <= |S - A| <= l2 + l3.

    The elbow a is found like an IK leg with "crank" l2 from A and "coupler" l3 = |p_1| to S;
    then alpha turns -p_1 onto S - a.
    """
    dt = x.dtype
    b1, l1, l2 = jnp.asarray(robot.base[0], dt), jnp.asarray(robot.crank[0], dt), jnp.asarray(robot.coupler[0], dt)
    p1 = jnp.asarray(robot.platform[0], dt)
    l3 = jnp.sqrt(p1 @ p1)
    dx = x - (b1[0] + l1 * jnp.cos(q1))
    dy = y - (b1[1] + l1 * jnp.sin(q1))
    r2 = dx * dx + dy * dy
    K = l2 * l2 - l3 * l3 + r2
    f_folded, f_stretched = r2 - (l2 - l3) ** 2, (l2 + l3) ** 2 - r2
    tol = reach_tol(dt) * (l2 + l3) ** 2
    ok = (f_folded >= -tol) & (f_stretched >= -tol)
    h = safe_sqrt(jnp.maximum(f_folded, 0.0) * jnp.maximum(f_stretched, 0.0))
    tau = jnp.asarray([1.0, -1.0], dt)
    psi = safe_atan2(dy, dx)[..., None] - tau * safe_atan2(h, K)[..., None]  # direction of a - A
    sx = dx[..., None] - l2 * jnp.cos(psi)  # S - a
    sy = dy[..., None] - l2 * jnp.sin(psi)
    alpha = wrap_angle(safe_atan2(sy, sx) - jnp.arctan2(-p1[1], -p1[0]))
    return alpha, ok


def _cost(robot, crit, q, x, y, alpha, valid, ref):
    c = crit(robot, jnp.where(valid[..., None], q, 0.0), x, y, alpha, ref)
    return jnp.where(valid & ~jnp.isnan(c), c, jnp.inf)


def _pick(q, alpha, cost, valid, modes):
    """Best candidate along the last axis: q (..., n, 3), alpha/cost/valid/modes (..., n)."""
    k = jnp.argmin(cost, axis=-1)
    take = lambda v: jnp.take_along_axis(v, k[..., None], -1)[..., 0]
    q = jnp.take_along_axis(q, k[..., None, None], -2)[..., 0, :]
    return q, take(alpha), take(modes), take(valid) & jnp.isfinite(take(cost)), take(cost)


def _rule_point(robot, x, y, q1, ref, crit, mode_mask):
    """Hold q1 (or crank rule when q1 is the crank direction): best of 2 elbows x 8 modes."""
    alpha2, ok = chain_orientations(robot, x, y, q1)
    alpha = jnp.repeat(alpha2, 8)                       # (16,): tau-major
    plus = jnp.tile(_PLUS, (2, 1))                      # (16, 3)
    q, _, valid = solve_signed(robot, x, y, alpha, plus)
    # The IK's leg-1 branch must be the held crank angle (not its mirror image).
    same_q1 = jnp.abs(wrap_angle(q[:, 0] - q1)) <= 1e3 * jnp.sqrt(jnp.finfo(x.dtype).eps)
    valid = valid & ok & same_q1 & jnp.tile(mode_mask, 2)
    cost = _cost(robot, crit, q, x, y, alpha, valid, ref)
    return _pick(q, alpha, cost, valid, jnp.tile(jnp.arange(8, dtype=jnp.int8), 2))


def reach_interval_ends(robot, x, y):
    """Orientations where some leg is exactly stretched or folded: (12,) (NaN where none).

    |a_i - B_i|^2 = |w|^2 + |p|^2 + 2 |(P, Q)| cos(alpha - delta), w = S - B_i, P = w.p_i,
    Q = w x p_i; setting it to (l1 +- l2)^2 gives alpha = delta +- arccos(t) in closed form.
    """
    dt = x.dtype
    base, p = jnp.asarray(robot.base, dt), jnp.asarray(robot.platform, dt)
    l1, l2 = jnp.asarray(robot.crank, dt), jnp.asarray(robot.coupler, dt)
    wx, wy = x - base[:, 0], y - base[:, 1]
    P = wx * p[:, 0] + wy * p[:, 1]
    Q = wx * p[:, 1] - wy * p[:, 0]
    M = jnp.sqrt(P * P + Q * Q)
    delta = safe_atan2(-Q, P)
    c0 = wx * wx + wy * wy + jnp.sum(p * p, -1)
    bounds = jnp.stack([(l1 + l2) ** 2, (l1 - l2) ** 2], -1)      # (3, 2)
    t = (bounds - c0[:, None]) / jnp.where(M > 0, 2 * M, 1.0)[:, None]
    ok = (jnp.abs(t) <= 1) & (M > 0)[:, None]
    acos = jnp.arccos(jnp.clip(t, -1.0, 1.0))
    ends = jnp.stack([delta[:, None] + acos, delta[:, None] - acos], -1)  # (3, 2, 2)
    return jnp.where(ok[..., None], wrap_angle(ends), jnp.nan).reshape(-1)


def _optimal_point(robot, x, y, ref, crit, mode_mask, lo, hi, periodic, n_scan, n_newton):
    dt = x.dtype
    width = hi - lo
    steps = jnp.arange(n_scan, dtype=dt)
    scan = lo + steps * width / (n_scan if periodic else n_scan - 1)

    def cost_modes(alpha):  # alpha (..., 8) -> q (..., 8, 3), cost (..., 8), valid (..., 8)
        q, _, valid = solve_signed(robot, x, y, alpha, _PLUS)
        inside = periodic | ((alpha >= lo) & (alpha <= hi))
        valid = valid & mode_mask & inside
        return q, _cost(robot, crit, q, x, y, alpha, valid, ref), valid

    # The scan shares each orientation's leg geometry between the 8 modes.
    dx, dy, r2, K, h, reach, _ = leg_geometry(robot, x, y, scan)     # (n_scan, 3)
    branches = (v[:, None, :] for v in branch_angles(robot, dx, dy, r2, K, h))
    q_scan, _, v_scan = select_mode(robot, *branches, reach[:, None, :], _PLUS)  # (n_scan, 8, 3)
    v_scan = v_scan & mode_mask & (periodic | ((scan >= lo) & (scan <= hi)))[:, None]
    c_scan = _cost(robot, crit, q_scan, x, y, scan[:, None], v_scan, ref)     # (n_scan, 8)
    k = jnp.argmin(c_scan, axis=0)                         # best sample per mode
    step = width / (n_scan if periodic else n_scan - 1)
    a0 = scan[k]
    c0 = c_scan[k, jnp.arange(8)]
    lo_b, hi_b = a0 - step, a0 + step
    if not periodic:
        lo_b, hi_b = jnp.maximum(lo_b, lo), jnp.minimum(hi_b, hi)

    f = lambda a: cost_modes(a)[1]
    f_df = lambda a: jax.jvp(f, (a,), (jnp.ones_like(a),))

    def derivatives(a):  # cost and its first two derivatives, elementwise, in one pass
        (c, g), (_, h) = jax.jvp(f_df, (a,), (jnp.ones_like(a),))
        return c, g, h

    def newton(state, _):
        a, lo_b, hi_b, best_a, best_c = state
        c, g, h = derivatives(a)
        better = c < best_c
        best_a, best_c = jnp.where(better, a, best_a), jnp.where(better, c, best_c)
        finite = jnp.isfinite(c) & jnp.isfinite(g)
        # Shrink the bracket on the side the derivative points away from; an infeasible
        # point moves back toward the best one seen.
        toward_lo = jnp.where(finite, g > 0, a > best_a)
        hi_b = jnp.where(toward_lo, a, hi_b)
        lo_b = jnp.where(toward_lo, lo_b, a)
        trial = a - g / h
        ok = finite & jnp.isfinite(h) & (h > 0) & (trial > lo_b) & (trial < hi_b)
        a = jnp.where(ok, trial, 0.5 * (lo_b + hi_b))
        return (a, lo_b, hi_b, best_a, best_c), None

    init = (a0, lo_b, hi_b, a0, c0)
    (a, _, _, best_a, best_c), _ = jax.lax.scan(newton, init, None, length=n_newton)
    c_last = f(a)
    best_a = jnp.where(c_last < best_c, a, best_a)
    # Constrained optima: the closed-form ends of the feasible intervals (and the bounds).
    ends = reach_interval_ends(robot, x, y)
    if not periodic:
        ends = jnp.concatenate([ends, jnp.stack([lo, hi]).astype(dt)])
    cand = jnp.concatenate([best_a[None, :], jnp.broadcast_to(ends[:, None], (ends.shape[0], 8))], 0)
    missing = jnp.isnan(cand)
    q, cost, valid = cost_modes(jnp.where(missing, 0.0, cand))  # (n_cand, 8, ...)
    cost, valid = jnp.where(missing, jnp.inf, cost), valid & ~missing
    n = cand.shape[0] * 8
    modes = jnp.broadcast_to(jnp.arange(8, dtype=jnp.int8), cand.shape)
    return _pick(q.reshape(n, 3), cand.reshape(n), cost.reshape(n), valid.reshape(n), modes.reshape(n))


@functools.partial(jax.jit, static_argnames=("method", "crit", "mode", "periodic", "n_scan", "n_newton",
                                             "batch_size"))
def _ik_position(robot, x, y, q1, ref, lo, hi, method, crit, mode, periodic, n_scan, n_newton, batch_size):
    mode_mask = jnp.ones(8, bool) if mode is None else jnp.arange(8) == mode
    shape = x.shape
    flat = [v.reshape(-1) for v in (x, y, q1, ref)]
    b1 = jnp.asarray(robot.base[0], x.dtype)

    def point(args):
        x, y, q1, ref = args
        crank_q1 = jnp.arctan2(y - b1[1], x - b1[0])
        if method == "optimal":
            res = _optimal_point(robot, x, y, ref, crit, mode_mask, lo, hi, periodic, n_scan, n_newton)
            return res + (jnp.int8(0),)
        crank = _rule_point(robot, x, y, crank_q1, ref, crit, mode_mask)
        if method == "crank":
            return crank + (jnp.int8(1),)
        held = _rule_point(robot, x, y, q1, ref, crit, mode_mask)
        use = held[3]
        res = tuple(jnp.where(use if v.ndim == 0 else use[..., None], a, b) for v, a, b in zip(held, held, crank))
        return res + (jnp.where(use, jnp.int8(2), jnp.int8(1)),)

    q, alpha, m, valid, cost, rule = jax.lax.map(point, flat, batch_size=batch_size)
    nan = jnp.asarray(jnp.nan, x.dtype)
    q = jnp.where(valid[:, None], q, nan)
    alpha = jnp.where(valid, wrap_angle(alpha), nan)
    m = jnp.where(valid, m, jnp.int8(-1))
    return PositionSolution(q.reshape(shape + (3,)), alpha.reshape(shape), m.reshape(shape),
                            valid.reshape(shape), cost.reshape(shape), rule.reshape(shape))


def ik_position(robot, x, y, method: str = "optimal", mode=None, *, q1=None, criterion="rms", reference=0.0,
                alpha_bounds=None, n_scan: int = 72, n_newton: int = 8, batch_size: int = 256) -> PositionSolution:
    """Position-only IK: the working point (x, y) is given, the orientation is chosen.

    Methods:
      "optimal" (default): alpha (and, with ``mode=None``, the working mode) minimising
        ``criterion``: a scan of ``n_scan`` orientations, safeguarded Newton on the autodiff
        derivatives around the best sample of each mode, and the closed-form ends of the
        feasible alpha intervals (where a leg is stretched or folded), all compared.
      "crank": the paper's Eqs. (6)-(11): crank 1 points at the target; the chain A-a-S
        fixes alpha (two coupler elbows); legs 2 and 3 follow.
      "hold": crank 1 held at ``q1`` (scalar or per point); where no configuration exists
        with that q1, the crank rule is used and ``rule`` says "crank".
    With ``mode=m`` only working mode m is considered; otherwise the best under ``criterion``.

    Args:
      x, y: broadcast like numpy to a batch shape.
      criterion: a name in :data:`jaxik.CRITERIA` or ``criterion(robot, q, x, y, alpha) -> scalar``.
      reference: reference orientation for ``criterion="reference"`` (scalar or per point).
      alpha_bounds: optional (lo, hi) with lo < hi <= lo + 2 pi restricting the orientation.
      batch_size: points evaluated together (memory ~ batch_size * n_scan * 8 poses).

    Returns a :class:`PositionSolution`.
    """
    check_robot(robot, "ik_position")
    if method not in METHODS:
        raise ValueError(f"ik_position: method must be one of {METHODS}, got {method!r}")
    mode = normalize_mode(mode)
    crit = resolve_criterion(criterion, robot)
    if method == "hold" and q1 is None:
        raise ValueError("ik_position: method='hold' needs q1")
    if method != "hold" and q1 is not None:
        raise ValueError("ik_position: q1 is only used by method='hold'")
    for name, v in (("n_scan", n_scan), ("n_newton", n_newton), ("batch_size", batch_size)):
        if not isinstance(v, (int, np.integer)) or v < (2 if name == "n_scan" else 0 if name == "n_newton" else 1):
            raise ValueError(f"ik_position: bad {name} {v!r}")
    periodic = alpha_bounds is None
    if periodic:
        lo, hi = -np.pi, np.pi
    else:
        lo, hi = (float(v) for v in alpha_bounds)
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi <= lo + 2 * np.pi):
            raise ValueError(f"ik_position: alpha_bounds need lo < hi <= lo + 2 pi, got {alpha_bounds}")
    dt = float_dtype(x, y) if not all(isinstance(v, (int, float)) for v in (x, y)) else jnp.dtype(robot.dtype)
    x, y = jnp.asarray(x, dt), jnp.asarray(y, dt)
    q1 = jnp.asarray(0.0 if q1 is None else q1, dt)
    ref = jnp.asarray(reference, dt)
    try:
        shape = np.broadcast_shapes(x.shape, y.shape, q1.shape, ref.shape)
    except ValueError:
        raise ValueError(f"ik_position: shapes of x {x.shape}, y {y.shape}, q1 {q1.shape}, reference "
                         f"{ref.shape} do not broadcast") from None
    x, y, q1, ref = (jnp.broadcast_to(v, shape) for v in (x, y, q1, ref))
    return _ik_position(robot.astype(dt), x, y, q1, ref, jnp.asarray(lo, dt), jnp.asarray(hi, dt),
                        method, crit, mode, periodic, int(n_scan), int(n_newton), int(batch_size))
