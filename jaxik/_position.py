"""Position-only IK: (x, y) given, the orientation chosen by the paper's rules or by optimisation."""

from __future__ import annotations

import functools
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._criteria import resolve_criterion
from ._jacobians import branch_rows, characteristic_length, leg_rows
from ._ik import MODES, branch_angles, check_robot, leg_terms, normalize_mode, solve_signed, within_limits
from ._numerics import SINCOS_LIMIT, float_dtype, reach_tol, safe_atan2, safe_sqrt, sincos_cephes, sincos_xla, wrap_angle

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
    c = crit.on_configuration(robot, jnp.where(valid[..., None], q, 0.0), x, y, alpha, ref)
    return _finite_where(valid, c)


def _finite_where(valid, c):
    return jnp.where(valid & ~jnp.isnan(c), c, jnp.inf)


def _argsmallest(v, k):
    """Indices of the k smallest entries along axis 0, smallest first: (n, ...) -> (k, ...).
    k argmin passes (XLA's CPU sort took about 150 us per point for n = 576, the passes 10)."""
    rows = jnp.arange(v.shape[0]).reshape((-1,) + (1,) * (v.ndim - 1))
    out = []
    for _ in range(k):
        i = jnp.argmin(v, 0)
        out.append(i)
        v = jnp.where(rows == i, jnp.inf, v)
    return jnp.stack(out)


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


#: Scan minima kept per mode, with a free mode, before the 8 best over all modes are chosen
#: (2: as good as 8 on the 6956 reachable points of a 6-robot check, 18% less time, A/B).
SEEDS_PER_MODE = 2
#: Newton runs: from the N_SEEDS best scan minima, and on the feasible side of each of the
#: N_TOP_ENDS best reach ends (16 runs: XLA CPU vectorises the run axis best at a multiple of 8).
N_SEEDS, N_TOP_ENDS = 8, 8
#: The side of each end of reach_interval_ends (then lo, hi) on which that leg reaches: +1 above.
#: |a_i - B_i|^2 falls with alpha at delta + arccos(t) and rises at delta - arccos(t); a leg
#: reaches below the stretched length (l1 + l2)^2 and above the folded (l1 - l2)^2.
_END_SIDES = np.array([1, -1, -1, 1] * 3 + [1, -1])


#: Newton steps taken by every run; the rest are taken only by the N_KEPT runs of each point
#: with the lowest cost so far (on the benchmark's 2036 reachable points the final winner was
#: among the 4 best after 4 steps, and the 8 best after 3).
N_STEPS_ALL, N_KEPT = 5, 4
assert (N_SEEDS + N_TOP_ENDS) % N_KEPT == 0, "the runs are stepped in groups of N_KEPT"


class _Runs(NamedTuple):
    """Newton runs, (B, n) or flat: the point's (x, y, reference), the working mode and the
    bracket [left, left + span] of each."""

    x: jax.Array
    y: jax.Array
    ref: jax.Array
    modes: jax.Array
    left: jax.Array
    span: jax.Array


class _Costs(NamedTuple):
    """The criterion as the optimiser evaluates it (see :func:`_costs`)."""

    every_mode: Callable
    in_modes: Callable


def _costs(robot, crit, mode_mask, lo, hi, periodic, sincos) -> _Costs:
    """The criterion's cost at orientations alpha of points (x, y, ref):

    every_mode(x, y, ref, alpha): one point, alpha (m,) -> (m, 8), each orientation's legs
      shared by the 8 modes;
    in_modes(runs, alpha): flat runs, the cost of each run's orientation in its mode.
    """
    inside = lambda a: periodic | ((a >= lo) & (a <= hi))
    length = characteristic_length(robot)
    # Criteria of A and B alone are evaluated from the leg quantities: no crank angles (and
    # their atan2, cos, sin) unless joint limits need them.
    need_q = crit.from_rows is None or robot.joint_limits is not None

    def legs_at(x, y, alpha):  # per leg, (dx, dy, r2, K, h, reach, rpx, rpy)
        s, c = sincos(alpha)
        return [leg_terms(robot, x, y, s, c, i) for i in range(3)]

    def cost_from(x, y, ref, alpha, legs, plus, mode_ok):  # in the modes given by plus[i]
        valid = legs[0][5] & legs[1][5] & legs[2][5] & mode_ok & inside(alpha)
        if need_q:
            q = jnp.stack([jnp.where(pl, *branch_angles(dx, dy, K, h))
                           for (dx, dy, _, K, h, _, _, _), pl in zip(legs, plus)], -1)
            valid = valid & jnp.all(within_limits(robot, q), -1)
        if crit.from_rows is None:
            return _cost(robot, crit, q, x, y, alpha, valid, ref)
        rows, b = zip(*(leg_rows(dx, dy, r2, K, h, rpx, rpy, pl)
                        for (dx, dy, r2, K, h, _, rpx, rpy), pl in zip(legs, plus)))
        return _finite_where(valid, crit.from_rows(rows, b, length))

    def every_mode(x, y, ref, alpha):
        if need_q or crit.every_mode is None:
            return cost_from(x, y, ref, alpha[:, None], [tuple(v[:, None] for v in leg) for leg in legs_at(x, y, alpha)],
                             [_PLUS[:, i] for i in range(3)], mode_mask)
        sin, cos = (v[:, None] for v in sincos(alpha))
        dx, dy, r2, K, h, reach, rpx, rpy = leg_terms(robot, x, y, sin, cos)
        c = crit.every_mode(*branch_rows(dx, dy, r2, K, h, rpx, rpy), length)
        return _finite_where(jnp.all(reach, -1)[:, None] & mode_mask & inside(alpha)[:, None], c)

    def in_modes(runs, alpha):
        plus, mode_ok = jnp.asarray(_PLUS)[runs.modes], mode_mask[runs.modes]
        return cost_from(runs.x, runs.y, runs.ref, alpha, legs_at(runs.x, runs.y, alpha),
                         [plus[:, i] for i in range(3)], mode_ok)

    return _Costs(every_mode, in_modes)


def _newton_on_bracket(costs, runs, u0, c0, n_newton):
    """Safeguarded Newton for min over each run's bracket of its cost: runs (B, n) for B points,
    N_STEPS_ALL steps on every run, then the rest on each point's N_KEPT best runs.

    Works in u in [0, 1] with alpha = left + span S(u), S(u) = 3 u^2 - 2 u^3: near a reach end
    the cost behaves like sqrt(alpha - end), which this map makes smooth in u. The runs are
    stepped N_KEPT per point at a time, on flat (B N_KEPT,) arrays, so that one compiled Newton
    step serves both phases: the n / N_KEPT groups of runs, then each point's N_KEPT best.
    Returns, for the runs kept ((B, N_KEPT), or all (B, n) if n_newton <= N_STEPS_ALL), the best
    alpha seen (u0's alpha if nothing beat c0), its cost and the run's mode.
    """
    to_alpha = lambda runs, u: runs.left + runs.span * (u * u * (3 - 2 * u))

    def step(runs, state):
        g_u = lambda u: costs.in_modes(runs, to_alpha(runs, u))
        g_dg = lambda u: jax.jvp(g_u, (u,), (jnp.ones_like(u),))
        u, lo_b, hi_b, best_u, best_c = state
        (c, g), (_, h) = jax.jvp(g_dg, (u,), (jnp.ones_like(u),))  # cost, d/du, d2/du2
        better = c < best_c
        best_u, best_c = jnp.where(better, u, best_u), jnp.where(better, c, best_c)
        finite = jnp.isfinite(c) & jnp.isfinite(g)
        # Shrink the bracket on the side the derivative points away from; an infeasible
        # point moves back toward the best one seen.
        toward_lo = jnp.where(finite, g > 0, u > best_u)
        hi_b = jnp.where(toward_lo, u, hi_b)
        lo_b = jnp.where(toward_lo, lo_b, u)
        trial = u - g / h
        ok = finite & jnp.isfinite(h) & (h > 0) & (trial > lo_b) & (trial < hi_b)
        return jnp.where(ok, trial, 0.5 * (lo_b + hi_b)), lo_b, hi_b, best_u, best_c

    n_points, n = u0.shape
    state = (u0, jnp.zeros_like(u0), jnp.ones_like(u0), u0, c0)
    n_groups = n // N_KEPT
    n_all = min(n_newton, N_STEPS_ALL)
    two_phases = n_newton > N_STEPS_ALL
    points = jnp.arange(n_points)[:, None]

    def job(j, carry):  # N_STEPS_ALL steps on group j of every point, or the rest on its N_KEPT best
        state, _ = carry
        first = j < n_groups
        rows = jnp.where(first, N_KEPT * j + jnp.arange(N_KEPT), _argsmallest(state[4].T, N_KEPT).T)  # (B, N_KEPT)
        flat = lambda v: v[points, rows].reshape(-1)
        sub_runs = _Runs(*map(flat, runs))
        sub = jax.lax.fori_loop(0, jnp.where(first, n_all, n_newton - N_STEPS_ALL),
                                lambda _, s: step(sub_runs, s), tuple(map(flat, state)))
        return tuple(v.at[points, rows].set(w.reshape(rows.shape)) for v, w in zip(state, sub)), rows

    rows = jnp.broadcast_to(jnp.arange(n), (n_points, n))
    if n_all:
        state, last = jax.lax.fori_loop(0, n_groups + two_phases, job, (state, rows[:, :N_KEPT]))
        rows = last if two_phases else rows
    runs, state = _Runs(*(v[points, rows] for v in runs)), tuple(v[points, rows] for v in state)
    u, _, _, best_u, best_c = state
    c_last = costs.in_modes(_Runs(*(v.reshape(-1) for v in runs)), to_alpha(runs, u).reshape(-1)).reshape(u.shape)
    best_u, best_c = jnp.where(c_last < best_c, u, best_u), jnp.minimum(c_last, best_c)
    return to_alpha(runs, best_u), best_c, runs.modes


def _seed_point(robot, costs, x, y, ref, lo, hi, periodic, n_scan, free_mode):
    """The scan and the reach ends of one point: its Newton runs (n,) (mode, left, right, u0,
    cost at u0) and the ends as candidates (n_ends * 8,) (alpha, cost, mode)."""
    dt = x.dtype
    width = hi - lo
    step = width / (n_scan if periodic else n_scan - 1)
    scan = lo + jnp.arange(n_scan, dtype=dt) * step

    # 1. Scan, and the closed-form ends of the feasible intervals (a leg stretched or folded),
    # every mode, in one evaluation.
    ends = reach_interval_ends(robot, x, y)                           # (12,)
    if not periodic:
        ends = jnp.concatenate([ends, jnp.stack([lo, hi]).astype(dt)])
    n_ends = ends.shape[0]
    missing = jnp.isnan(ends)
    c_both = costs.every_mode(x, y, ref, jnp.concatenate([scan, jnp.where(missing, 0.0, ends)]))
    c_scan = c_both[:n_scan]                                           # (n_scan, 8)
    c_e = jnp.where(missing[:, None], jnp.inf, c_both[n_scan:]).reshape(-1)
    # The 8 best local minima of the scan (over samples and modes; with a free mode, at most
    # SEEDS_PER_MODE of each mode) seed the refinement.
    prev, nxt = jnp.roll(c_scan, 1, axis=0), jnp.roll(c_scan, -1, axis=0)
    if not periodic:
        prev, nxt = prev.at[0].set(jnp.inf), nxt.at[-1].set(jnp.inf)
    local = jnp.where((c_scan <= prev) & (c_scan <= nxt) & jnp.isfinite(c_scan), c_scan, jnp.inf)
    if free_mode:  # the best minima of each mode first: fewer argmin passes over all samples
        cand = (_argsmallest(local, SEEDS_PER_MODE) * 8 + jnp.arange(8)).reshape(-1)
    else:
        cand = jnp.arange(n_scan * 8)
    seeds = cand[_argsmallest(local.reshape(-1)[cand], N_SEEDS)]
    a0, s_modes, c0 = scan[seeds // 8], seeds % 8, c_scan.reshape(-1)[seeds]

    e_modes = jnp.broadcast_to(jnp.arange(8), (n_ends, 8)).reshape(-1)
    e_alpha = jnp.repeat(jnp.where(missing, 0.0, ends), 8)

    def gaps(centre):  # distance to the nearest end above and below each centre
        rel = wrap_angle(jnp.where(missing, jnp.nan, ends)[None, :] - centre[:, None])
        above = jnp.min(jnp.where(rel > 0, rel, jnp.inf), -1)
        below = jnp.max(jnp.where(rel < 0, rel, -jnp.inf), -1)
        return below, above

    # 2. The Newton runs: around each seed, and on the feasible side of each of the best ends.
    below, above = gaps(a0)
    left, right = a0 + jnp.maximum(below, -step), a0 + jnp.minimum(above, step)
    if not periodic:  # before u_a: the run starts at a0, whose cost is c0
        left, right = jnp.maximum(left, lo), jnp.minimum(right, hi)
    t = jnp.clip((a0 - left) / jnp.where(right > left, right - left, 1.0), 0.0, 1.0)
    u_a = 0.5 - jnp.sin(jnp.arcsin(1 - 2 * t) / 3)                  # S(u_a) = t
    top = _argsmallest(c_e, N_TOP_ENDS)
    t_alpha, t_modes = e_alpha[top], e_modes[top]
    t_right = jnp.repeat(jnp.asarray(_END_SIDES[:n_ends] > 0), 8)[top]
    t_below, t_above = gaps(t_alpha)
    left = jnp.concatenate([left, jnp.where(t_right, t_alpha, t_alpha + jnp.maximum(t_below, -step))])
    right = jnp.concatenate([right, jnp.where(t_right, t_alpha + jnp.minimum(t_above, step), t_alpha)])
    if not periodic:
        left, right = jnp.maximum(left, lo), jnp.minimum(right, hi)
    r_modes = jnp.concatenate([s_modes, t_modes])
    u0 = jnp.concatenate([u_a, jnp.full(N_TOP_ENDS, 0.5, dt)])
    c_start = jnp.concatenate([c0, jnp.full(N_TOP_ENDS, jnp.inf, dt)])
    return (r_modes, left, right, u0, c_start), (e_alpha, c_e, e_modes)


def _optimal(robot, x, y, ref, crit, mode_mask, lo, hi, periodic, n_scan, n_newton, sincos, free_mode):
    """The optimal orientation and mode of points (B,): seeds per point, Newton on all the
    points' runs at once, then each point's best candidate. Returns alpha, mode (int8), valid."""
    # ``sincos`` is chosen per call, not per batch by fast_sincos: under vmap that branch
    # becomes a select that evaluates both (measured slower).
    costs = _costs(robot, crit, mode_mask, lo, hi, periodic, sincos)
    seed = lambda x, y, ref: _seed_point(robot, costs, x, y, ref, lo, hi, periodic, n_scan, free_mode)
    (r_modes, left, right, u0, c_start), (e_alpha, c_e, e_modes) = jax.vmap(seed)(x, y, ref)
    runs = _Runs(*(jnp.broadcast_to(v[:, None], u0.shape) for v in (x, y, ref)), r_modes, left, right - left)
    r_alpha, c_r, r_modes = _newton_on_bracket(costs, runs, u0, c_start, n_newton)
    # The best candidate (its configuration is solved by the caller).
    alpha_all = jnp.concatenate([r_alpha, e_alpha], 1)
    cost_all = jnp.concatenate([c_r, c_e], 1)
    modes_all = jnp.concatenate([r_modes, e_modes], 1)
    k = jnp.argmin(cost_all, 1)[:, None]
    pick = lambda v: jnp.take_along_axis(v, k, 1)[:, 0]
    return pick(alpha_all), pick(modes_all).astype(jnp.int8), jnp.isfinite(pick(cost_all))


def _rule_choice(robot, costs, x, y, q1, ref):
    """Crank 1 held at q1 (the crank rule when q1 points at S), one point: the best of the 2
    chain orientations x 8 modes. Returns alpha, mode (int8), valid; alpha follows x, y, q1
    and the geometry in closed form."""
    alpha2, ok = chain_orientations(robot, x, y, q1)                  # (2,): tau = +1, -1
    c = costs.every_mode(x, y, ref, alpha2)                           # (2, 8)
    # The IK's leg-1 branch must be the held crank angle (not its mirror image).
    s, co = sincos_cephes(alpha2)
    dx, dy, _, K, h, _, _, _ = leg_terms(robot, x, y, s, co, 0)
    q_leg1 = jnp.stack(branch_angles(dx, dy, K, h), -1)               # (2, 2): sigma = +1, -1
    same = jnp.abs(wrap_angle(q_leg1 - q1)) <= 30 * jnp.sqrt(jnp.finfo(x.dtype).eps)
    same = jnp.where(_PLUS[:, 0], same[:, :1], same[:, 1:])            # (2, 8)
    c = jnp.where(ok & same, c, jnp.inf).reshape(-1)                 # tau-major
    k = jnp.argmin(c)
    return alpha2[k // 8], (k % 8).astype(jnp.int8), jnp.isfinite(c[k])


@functools.partial(jax.jit, static_argnames=("method", "crit", "mode", "periodic", "n_scan", "n_newton", "sincos"))
def _ik_position_block(robot, x, y, q1, ref, lo, hi, method, crit, mode, periodic, n_scan, n_newton, sincos):
    """One block of points (B,): every batch shape reuses this one compiled kernel."""
    mode_mask = jnp.ones(8, bool) if mode is None else jnp.arange(8) == mode
    b1 = jnp.asarray(robot.base[0], x.dtype)

    if method == "optimal":
        # The search is not differentiated: alpha and the mode are held at the optimum found,
        # and q and the cost are differentiated there (for an optimum inside the feasible
        # interval, the cost's gradient is then that of the optimal cost: envelope theorem).
        nodiff = functools.partial(jax.tree_util.tree_map, jax.lax.stop_gradient)
        alpha, m, valid = _optimal(*nodiff((robot, x, y, ref)), crit, mode_mask, *nodiff((lo, hi)),
                                   periodic, n_scan, n_newton, sincos, mode is None)
        rule = jnp.zeros_like(m)
    else:
        # Every orientation of the chain is wrapped: the polynomial sin/cos is exact.
        costs = _costs(robot, crit, mode_mask, lo, hi, True, sincos_cephes)

        def point(x, y, q1, ref):
            crank = _rule_choice(robot, costs, x, y, jnp.arctan2(y - b1[1], x - b1[0]), ref)
            if method == "crank":
                return crank + (jnp.int8(1),)
            held = _rule_choice(robot, costs, x, y, q1, ref)
            use = held[2]
            return tuple(jnp.where(use, a, b) for a, b in zip(held, crank)) + (jnp.where(use, jnp.int8(2), jnp.int8(1)),)

        alpha, m, valid, rule = jax.vmap(point)(x, y, q1, ref)
    return configuration_at(robot, crit, x, y, ref, alpha, m, valid, rule)


def configuration_at(robot, crit, x, y, ref, alpha, m, valid, rule):
    """The configuration of the chosen (alpha, mode m) of points (B,), and the cost there,
    differentiably; masked where not valid (q, alpha NaN, mode -1, cost inf)."""
    alpha, m = jnp.where(valid, alpha, 0.0), jnp.where(valid, m, 0)
    q, _ = solve_signed(robot, x, y, alpha, jnp.asarray(_PLUS)[m], sincos_xla)
    cost = _cost(robot, crit, q, x, y, alpha, valid, ref)
    return _masked(q, alpha, m, valid, cost, rule)


def _masked(q, alpha, m, valid, cost, rule):
    nan = jnp.asarray(jnp.nan, q.dtype)
    return (jnp.where(valid[:, None], q, nan), jnp.where(valid, wrap_angle(alpha), nan),
            jnp.where(valid, m, jnp.int8(-1)), valid, cost, rule)


def ik_position(robot, x, y, method: str = "optimal", mode=None, *, q1=None, criterion="rms", reference=0.0,
                alpha_bounds=None, n_scan: int = 72, n_newton: int = 10, batch_size: int = 512) -> PositionSolution:
    """Position-only IK: the working point (x, y) is given, the orientation is chosen.

    Methods:
      "optimal" (default): alpha (and, with ``mode=None``, the working mode) minimising
        ``criterion``: a scan of ``n_scan`` orientations in every mode, safeguarded Newton on
        the autodiff derivatives from the 8 best local minima of the scan (at most
        SEEDS_PER_MODE = 2 per mode unless ``mode`` is fixed) and on the feasible side of the 8
        best closed-form ends of the feasible alpha intervals (where a leg is stretched or
        folded), ``n_newton`` steps in all: the first N_STEPS_ALL = 5 on all 16 runs, the
        rest on each point's N_KEPT = 4 best; the ends themselves compete too. Points where
        some leg is out of reach for every orientation are found on the host and not solved.
      "crank": the paper's Eqs. (6)-(11): crank 1 points at the target; the chain A-a-S
        fixes alpha (two coupler elbows); legs 2 and 3 follow.
      "hold": crank 1 held at ``q1`` (scalar or per point); where no configuration exists
        with that q1, the crank rule is used and ``rule`` says "crank".
    With ``mode=m`` only working mode m is considered; otherwise the best under ``criterion``.

    Gradients (with respect to x, y, the geometry, ``reference``): with "optimal", alpha and
    the mode are held at the optimum found and q and the cost are differentiated there, so
    the cost's gradient is that of the optimal cost wherever the optimum lies inside the
    feasible interval (envelope theorem; at a reach end it is the gradient at fixed alpha).
    The rules' alpha follows x, y and the geometry in closed form.

    Args:
      x, y: broadcast like numpy to a batch shape.
      criterion: a name in :data:`jaxik.CRITERIA` or ``criterion(robot, q, x, y, alpha) -> scalar``.
      reference: reference orientation for ``criterion="reference"`` (scalar or per point).
      alpha_bounds: optional (lo, hi) with lo < hi <= lo + 2 pi restricting the orientation
        (method="optimal" only).
      batch_size: points per compiled block (memory ~ batch_size * n_scan * 8 poses); every batch
        shape reuses one compiled kernel, small batches are padded to one block.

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
    if method != "optimal" and alpha_bounds is not None:
        raise ValueError("ik_position: alpha_bounds is only used by method='optimal' (the rules fix alpha)")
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
    n = int(np.prod(shape))
    block = int(batch_size)
    # Whole blocks, cut on the host unless traced: slicing device arrays queues each slice behind
    # the running block (measured: 30 ms of a 100 ms call at 2048 points).
    traced = any(isinstance(v, jax.core.Tracer) for v in (x, y, q1, ref, *jax.tree_util.tree_leaves(robot)))
    xp = jnp if traced else np
    flat = [xp.broadcast_to(xp.asarray(v), shape).reshape(-1) for v in (x, y, q1, ref)]
    # The optimiser skips the points that no orientation can reach (no leg can for any alpha).
    keep = None if traced or method != "optimal" else np.flatnonzero(_maybe_reachable(robot, flat[0], flat[1]))
    if keep is not None:
        flat = [v[keep] for v in flat]
    n_run = flat[0].shape[0]
    flat = [xp.pad(v, (0, -n_run % block), mode="edge") if n_run else v for v in flat]
    # Every orientation tried lies within 2 pi of the bounds: the polynomial sin/cos is exact there
    # unless the bounds are huge.
    sincos = sincos_cephes if max(abs(lo), abs(hi)) + 2 * np.pi <= SINCOS_LIMIT[jnp.dtype(dt)] else sincos_xla
    robot, lo, hi = robot.astype(dt), jnp.asarray(lo, dt), jnp.asarray(hi, dt)
    static = (method, crit, mode, periodic, int(n_scan), int(n_newton), sincos)
    parts = [_ik_position_block(robot, *(v[k:k + block] for v in flat), lo, hi, *static)
             for k in range(0, n_run, block)]
    if not parts:  # nothing to solve
        parts = [_ik_position_block(robot, *(jnp.zeros(block, dt) for _ in range(4)), lo, hi, *static)]
    out = [jnp.concatenate(vs)[:n_run] for vs in zip(*parts)]
    if keep is not None and n_run < n:  # the skipped points are unreachable: NaN, -1, False, inf
        fills = (np.nan, np.nan, -1, False, np.inf, 0)
        full = [np.full((n,) + v.shape[1:], f, v.dtype) for v, f in zip(out, fills)]
        for v, o in zip(full, out):
            v[keep] = np.asarray(o)
        out = [jnp.asarray(v) for v in full]
    q, alpha, m, valid, cost, rule = out
    return PositionSolution(q.reshape(shape + (3,)), alpha.reshape(shape), m.reshape(shape), valid.reshape(shape),
                            cost.reshape(shape), rule.reshape(shape))


def _maybe_reachable(robot, x, y):
    """(n,) bool on the host, False only where some leg reaches for no orientation: a_i - B_i
    sweeps the circle of radius |p_i| about S - B_i, which must meet the annulus
    |l1 - l2| <= r <= l1 + l2. The margin, 4096 eps of x's dtype times the leg's size, keeps
    every point the kernel's reach tolerance (64 eps on squared lengths) could accept."""
    base, p = np.asarray(robot.base, np.float64), np.asarray(robot.platform, np.float64)
    l1, l2 = np.asarray(robot.crank, np.float64), np.asarray(robot.coupler, np.float64)
    rp = np.hypot(p[:, 0], p[:, 1])
    margin = 4096 * np.finfo(x.dtype).eps * (l1 + l2 + rp)
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    d = np.hypot(x[:, None] - base[:, 0], y[:, None] - base[:, 1])
    with np.errstate(invalid="ignore"):  # NaN points are kept: the kernel reports them invalid
        out = (np.abs(d - rp) > l1 + l2 + margin) | (d + rp < np.abs(l1 - l2) - margin)
    return ~np.any(out, -1)
