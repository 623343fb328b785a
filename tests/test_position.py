import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import angle_diff, random_geometry

import jaxik


def brute_force(robot, x, y, n_alpha=4000, kind="rms"):
    """Least positioning error over a dense alpha grid and all 8 modes, per point: (n,) cost."""
    al = np.linspace(-np.pi, np.pi, n_alpha, endpoint=False)
    X, Y, A = np.broadcast_arrays(x[:, None], y[:, None], al[None, :])
    sol = jaxik.ik(robot, X, Y, A)
    q = jnp.where(sol.valid[..., None], sol.q, 0.0)
    e = jaxik.positioning_error(robot, q, X[..., None], Y[..., None], A[..., None], kind=kind)
    e = np.where(np.asarray(sol.valid), np.asarray(e), np.inf)
    return e.reshape(len(x), -1).min(-1)


def closes(robot, pos, x, y):
    res = np.asarray(jaxik.closure_residual(robot, pos.q, x, y, pos.alpha))
    return np.abs(res[np.asarray(pos.valid)]).max(initial=0.0)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])  # two random robots: the sweep's 1.6M poses each cost more than the search
def test_optimal_reaches_the_global_optimum(seed):
    rng = np.random.default_rng(seed)
    robot = random_geometry(rng)
    centre = np.asarray(robot.base).mean(0)
    x, y = centre[0] + rng.uniform(-1.5, 1.5, 400), centre[1] + rng.uniform(-1.5, 1.5, 400)
    pos = jaxik.ik_position(robot, x, y)
    best = brute_force(robot, x, y)
    found = np.isfinite(best)
    assert found.sum() >= 30
    assert np.all(np.asarray(pos.valid)[found]), "a configuration wherever the sweep finds one"
    cost = np.asarray(pos.cost)
    ok = cost[found] <= best[found] * (1 + 1e-6)
    assert ok.mean() >= 0.99, f"worse than the sweep on {np.sum(~ok)} of {found.sum()} points"
    assert closes(robot, pos, x, y) <= 1e-12
    # Reported cost is the criterion at the reported configuration.
    v = np.asarray(pos.valid)
    recomputed = jaxik.positioning_error(robot, pos.q[v], x[v], y[v], pos.alpha[v])
    np.testing.assert_allclose(cost[v], recomputed, rtol=1e-12)
    modes = np.asarray(pos.mode)[v]
    sol = jaxik.ik(robot, x[v], y[v], pos.alpha[v])
    np.testing.assert_allclose(np.asarray(sol.q)[np.arange(v.sum()), modes], pos.q[v], atol=1e-12)


@pytest.mark.slow
def test_more_newton_steps_never_cost_more():
    """Each run's best cost only falls, and the runs kept after N_STEPS_ALL steps include the
    best one: the optimum found cannot get worse with more steps."""
    from jaxik._orientation_search import N_STEPS_ALL
    rng = np.random.default_rng(11)
    robot = random_geometry(rng)
    centre = np.asarray(robot.base).mean(0)
    x, y = centre[0] + rng.uniform(-1.5, 1.5, 300), centre[1] + rng.uniform(-1.5, 1.5, 300)
    fewer, more = (np.asarray(jaxik.ik_position(robot, x, y, n_newton=n).cost) for n in (N_STEPS_ALL, 10))
    fin = np.isfinite(fewer)
    assert fin.sum() > 50 and np.array_equal(np.isfinite(more), fin)
    assert np.all(more[fin] <= fewer[fin] * (1 + 1e-12))
    assert np.any(more[fin] < fewer[fin] * (1 - 1e-9)), "the kept runs' steps improve some points"


@pytest.mark.slow
def test_optimal_gradients_finite_and_equal_to_those_of_the_optimal_cost():
    """alpha and the mode are held at the optimum: where it lies inside the feasible
    interval, d cost / d(x, geometry) equals the central difference of the optimal cost.
    The points are off the paper robot's mirror lines, where mirror-image optima tie."""
    paper = jaxik.Manipulator.paper()
    robot = lambda crank: jaxik.Manipulator(paper.base, crank, paper.coupler, paper.platform)
    x, y = np.array([0.57, 0.45, 0.62, 0.35, 0.55, 5.0]), np.array([0.27, 0.22, 0.41, 0.3, 0.1, 5.0])
    crank = jnp.asarray(paper.crank)
    cost = lambda crank, x: jaxik.ik_position(robot(crank), x, y).cost
    pos = jaxik.ik_position(paper, x, y)
    margin = np.asarray(jaxik.ik(paper, x, y, pos.alpha).margin).min(-1)
    inside = np.asarray(pos.valid) & (margin > 1e-3)
    assert inside.sum() >= 4 and not inside[-1]
    # One gradient over all points, the unreachable one included: nothing leaks from it.
    g_crank, g_x = jax.grad(lambda c, x: jnp.sum(jnp.where(inside, cost(c, x), 0.0)), argnums=(0, 1))(crank, x)
    assert np.all(np.isfinite(g_crank)) and np.all(np.isfinite(g_x)) and np.all(np.asarray(g_x)[~inside] == 0)
    eps = 1e-6

    def central(f, d):  # the unreachable point gives inf - inf before it is dropped
        with np.errstate(invalid="ignore"):
            return ((np.asarray(f(d)) - np.asarray(f(-d))) / (2 * eps))[inside]

    np.testing.assert_allclose(np.asarray(g_x)[inside], central(lambda d: cost(crank, x + d), eps), rtol=1e-5)
    for i in range(3):
        fd = central(lambda d, i=i: cost(crank + d * np.eye(3)[i], x), eps)
        np.testing.assert_allclose(g_crank[i], fd.sum(), rtol=1e-5)


@pytest.mark.slow
def test_optimal_with_fixed_mode_and_worst_criterion():
    robot = jaxik.Manipulator.paper()
    rng = np.random.default_rng(5)
    x, y = rng.uniform(-0.5, 1.5, 100), rng.uniform(-0.5, 1.3, 100)
    pos = jaxik.ik_position(robot, x, y, mode=3, criterion="worst", n_newton=40)  # kinks: bisection
    v = np.asarray(pos.valid)
    assert v.mean() > 0.5 and np.all(np.asarray(pos.mode)[v] == 3)
    # Dense mode-3 sweep of the worst-case error.
    al = np.linspace(-np.pi, np.pi, 3000, endpoint=False)
    X, Y, A = np.broadcast_arrays(x[:, None], y[:, None], al)
    s = jaxik.ik(robot, X, Y, A, mode=3)
    e = np.where(s.valid, jaxik.positioning_error(robot, jnp.where(s.valid[..., None], s.q, 0), X, Y, A,
                                                  kind="worst"), np.inf).min(-1)
    assert np.mean(np.asarray(pos.cost)[v] <= e[v] * (1 + 1e-6)) >= 0.99


@pytest.mark.slow
def test_crank_rule_definition():
    rng = np.random.default_rng(9)
    for _ in range(3):
        robot = random_geometry(rng)
        b1 = np.asarray(robot.base)[0]
        x, y = b1[0] + rng.uniform(-2.5, 2.5, 400), b1[1] + rng.uniform(-2.5, 2.5, 400)
        pos = jaxik.ik_position(robot, x, y, method="crank")
        v = np.asarray(pos.valid)
        if not v.any():
            continue
        assert np.all(np.asarray(pos.rule)[v] == jaxik.RULES.index("crank"))
        # Eq. (6): crank 1 points at the target.
        np.testing.assert_allclose(angle_diff(pos.q[v, 0], np.arctan2(y - b1[1], x - b1[0])[v]), 0, atol=1e-10)
        assert closes(robot, pos, x, y) <= 1e-12
        # Feasible exactly where |l2 - l3| <= |S - A| <= l2 + l3 allows a chain and legs 2, 3 reach.
        l1, l2, l3 = float(robot.crank[0]), float(robot.coupler[0]), float(np.linalg.norm(robot.platform[0]))
        dist = np.abs(np.hypot(x - b1[0], y - b1[1]) - l1)
        chain = (dist >= abs(l2 - l3) + 1e-9) & (dist <= l2 + l3 - 1e-9)
        assert not np.any(v & ~chain & (np.abs(dist - abs(l2 - l3)) > 1e-9) & (np.abs(dist - l2 - l3) > 1e-9))
        # One fixed mode (each mode compiles the rule again; mode 2 is also the one of
        # test_joint_limits: one kernel for both).
        one = jaxik.ik_position(robot, x, y, method="crank", mode=2)
        vm = np.asarray(one.valid)
        assert vm.any() and np.all(np.asarray(one.mode)[vm] == 2)
        assert np.all(v[vm]), "a mode-2 solution means the best-of-modes search finds one"
        assert np.all(np.asarray(pos.cost)[vm] <= np.asarray(one.cost)[vm] + 1e-12)
        return
    pytest.fail("no random geometry admitted the crank rule")


@pytest.mark.slow
def test_hold_rule_and_fallback():
    robot = jaxik.Manipulator.symmetric(crank=0.8, coupler=1.0, platform_radius=0.3)
    rng = np.random.default_rng(4)
    x, y = rng.uniform(-0.5, 1.5, 300), rng.uniform(-0.5, 1.5, 300)
    q1 = 0.9
    pos = jaxik.ik_position(robot, x, y, method="hold", q1=q1)
    v, rule = np.asarray(pos.valid), np.asarray(pos.rule)
    held = v & (rule == jaxik.RULES.index("hold"))
    fell = rule == jaxik.RULES.index("crank")
    assert held.any() and fell.any()
    np.testing.assert_allclose(angle_diff(pos.q[held, 0], q1), 0, atol=1e-10)
    assert closes(robot, pos, x, y) <= 1e-12
    # The corrected reach test: |l2 - l3| <= |S - A(q1)| <= l2 + l3.
    A = np.asarray(robot.base)[0] + 0.8 * np.array([np.cos(q1), np.sin(q1)])
    dist = np.hypot(x - A[0], y - A[1])
    outside = (dist < 0.7 - 1e-9) | (dist > 1.3 + 1e-9)
    assert np.all(fell[outside]), "out of reach with the held q1: the crank rule is used"
    crank = jaxik.ik_position(robot, x, y, method="crank")
    np.testing.assert_array_equal(np.asarray(pos.q)[fell], np.asarray(crank.q)[fell])
    # Per-point q1 (a path holding the previous value).
    per = jaxik.ik_position(robot, x, y, method="hold", q1=np.full(300, q1))
    np.testing.assert_array_equal(per.q, pos.q)


def crank_rule_candidates(robot, x, y):
    """The crank rule's orientations written out (NumPy): crank 1 points at S, and a_1 closes
    the chain A_1-a_1-S (circles of radii l2 about A_1 and |p_1| about S): (n, 2) alpha and the
    crank-1 angle (n,), for points where the chain closes."""
    b1, l1, l2, p1 = (np.asarray(v, float)[0] for v in (robot.base, robot.crank, robot.coupler, robot.platform))
    s = np.stack([x, y], -1)
    q1 = np.arctan2(y - b1[1], x - b1[0])
    a1 = b1 + l1 * np.stack([np.cos(q1), np.sin(q1)], -1)
    d = s - a1
    r = np.hypot(d[:, 0], d[:, 1])
    u = d / r[:, None]
    along = (l2**2 - p1 @ p1 + r**2) / (2 * r)
    h = np.sqrt(l2**2 - along**2)
    elbow = [a1 + along[:, None] * u + sign * h[:, None] * np.stack([-u[:, 1], u[:, 0]], -1) for sign in (1, -1)]
    alpha = np.stack([np.arctan2(e[:, 1] - y, e[:, 0] - x) - np.arctan2(p1[1], p1[0]) for e in elbow], -1)
    return alpha, q1


@pytest.mark.slow
def test_named_and_user_criteria():
    robot = jaxik.Manipulator.paper()
    x, y = np.array([0.5, 0.2, 0.7]), np.array([0.3, 0.5, 0.4])
    # Every named criterion ranks the candidates of a rule (each criterion compiles the kernel
    # again: rms is the crank rule's default above, rms_safe and worst drive the optimiser in
    # test_trajectory and test_optimal_with_fixed_mode_and_worst_criterion) ...
    far = np.array([1.75, 1.8, 0.2]), np.array([0.1, 0.3, 0.05])  # where the crank rule is feasible
    for name in ("cond", "type2"):
        pos = jaxik.ik_position(robot, *far, method="crank", criterion=name)
        assert np.all(np.asarray(pos.valid)), name
        assert np.all(np.isfinite(np.asarray(pos.cost))), name
    # ... "reference" picks, of the rule's feasible orientations (written out in NumPy, their
    # configurations from ik), the one nearest the reference ...
    ref = jaxik.ik_position(robot, *far, method="crank", criterion="reference", reference=0.4)
    alpha, q1 = crank_rule_candidates(robot, *far)
    sol = jaxik.ik(robot, far[0][:, None], far[1][:, None], alpha)                     # (3, 2, 8)
    feasible = np.any(np.asarray(sol.valid) & (np.abs(angle_diff(np.asarray(sol.q)[..., 0], q1[:, None, None]))
                                                < 1e-8), -1)
    assert np.all(feasible.any(-1))
    expect = alpha[np.arange(3), np.argmin(np.where(feasible, angle_diff(alpha, 0.4) ** 2, np.inf), -1)]
    assert np.all(np.asarray(ref.valid))
    np.testing.assert_allclose(angle_diff(ref.alpha, expect), 0, atol=1e-10)
    np.testing.assert_allclose(ref.cost, angle_diff(expect, 0.4) ** 2, rtol=1e-10)
    # ... and the optimiser takes a user criterion (the path of every criterion without a form
    # on the Jacobian's rows, as reference's; rms_safe's optimum is drawn by the figure and
    # notebook tests).
    user = jaxik.ik_position(robot, x, y, criterion=lambda r, q, x, y, a: (a - 0.4) ** 2)
    np.testing.assert_allclose(user.alpha, 0.4, atol=1e-8)
    limited = jaxik.Manipulator.symmetric(joint_limits=[[-3, 3]] * 3)
    # In mode 2, as test_joint_limits' crank rule on a robot with limits: one kernel for both.
    lim = jaxik.ik_position(limited, *far, 2, method="crank", criterion="limits")
    assert np.all(np.asarray(lim.valid)) and np.all(np.asarray(lim.mode) == 2)
    with pytest.raises(ValueError, match="joint_limits"):
        jaxik.ik_position(robot, x, y, criterion="limits")
    with pytest.raises(ValueError, match="unknown criterion"):
        jaxik.ik_position(robot, x, y, criterion="fastest")


@pytest.mark.slow
def test_alpha_bounds_and_shapes():
    robot = jaxik.Manipulator.paper()
    x, y = np.linspace(0.2, 0.8, 6)[:, None], np.linspace(0.2, 0.6, 2)[None, :]
    pos = jaxik.ik_position(robot, x, y, alpha_bounds=(0.0, 0.5))
    assert pos.q.shape == (6, 2, 3) and pos.alpha.shape == (6, 2)
    a = np.asarray(pos.alpha)[np.asarray(pos.valid)]
    assert a.size and np.all((a >= -1e-12) & (a <= 0.5 + 1e-12))
    scalar = jaxik.ik_position(robot, 0.5, 0.3)
    assert scalar.q.shape == (3,) and scalar.valid.shape == ()


@pytest.mark.slow
def test_alpha_bounds_across_pi_match_a_dense_scan():
    """Bounds that cross +-pi (closed-form interval ends come wrapped to (-pi, pi])."""
    robot = jaxik.Manipulator.paper()
    rng = np.random.default_rng(3)
    x, y = rng.uniform(-0.5, 1.5, 100), rng.uniform(-0.5, 1.3, 100)
    lo, hi = 3.0, 4.0
    pos = jaxik.ik_position(robot, x, y, alpha_bounds=(lo, hi))
    al = np.linspace(lo, hi, 1001)
    X, Y = (np.repeat(v[:, None], al.size, 1) for v in (x, y))
    A = np.broadcast_to(al, X.shape)
    sol = jaxik.ik(robot, X, Y, A)
    q = jnp.where(sol.valid[..., None], sol.q, 0.0)
    dense = np.where(sol.valid, jaxik.positioning_error(robot, q, X[..., None], Y[..., None], A[..., None]), np.inf)
    best = dense.min((1, 2))
    found = np.isfinite(best)
    assert found.sum() >= 50 and np.all(np.asarray(pos.valid)[found])
    assert np.all(np.asarray(pos.cost)[found] <= best[found] * (1 + 1e-9))
    a = np.mod(np.asarray(pos.alpha)[found] - lo, 2 * np.pi) + lo  # reported wrapped to (-pi, pi]
    assert np.all((a >= lo - 1e-12) & (a <= hi + 1e-12))
    # Far-away bounds (beyond the polynomial sin/cos range: XLA's are used) give the same optimum.
    turns = 2 * np.pi * 400000
    far = jaxik.ik_position(robot, x, y, alpha_bounds=(lo + turns, hi + turns))
    np.testing.assert_array_equal(np.asarray(far.valid), np.asarray(pos.valid))
    np.testing.assert_allclose(np.asarray(far.cost)[found], np.asarray(pos.cost)[found], rtol=1e-8)


@pytest.mark.parametrize("kw, msg", [
    (dict(method="best"), "method"), (dict(method="hold"), "q1"), (dict(q1=0.3), "q1"),
    (dict(alpha_bounds=(1.0, 0.0)), "alpha_bounds"), (dict(mode=9), "mode"), (dict(n_scan=1), "n_scan"),
    (dict(method="crank", alpha_bounds=(0.0, 1.0)), "alpha_bounds"),
])
def test_bad_options(kw, msg):
    with pytest.raises(ValueError, match=msg):
        jaxik.ik_position(jaxik.Manipulator.paper(), 0.5, 0.3, **kw)


@pytest.mark.slow
def test_float32_optimal():
    robot = jaxik.Manipulator.paper()
    x = np.linspace(0.1, 0.9, 20, dtype=np.float32)
    pos = jaxik.ik_position(robot, x, np.float32(0.4))
    assert pos.q.dtype == jnp.float32 and np.all(np.asarray(pos.valid))
    ref = jaxik.ik_position(robot, x.astype(float), 0.4)
    np.testing.assert_allclose(pos.cost, ref.cost, rtol=1e-3)


@pytest.mark.slow
def test_reach_interval_ends_and_their_feasible_side():
    """Each closed-form end puts its leg exactly at a stretched or folded length, and the leg
    reaches on the side _END_SIDES says (checked 1e-6 rad either side), on random robots."""
    from jaxik._orientation_search import _END_SIDES, reach_interval_ends

    rng = np.random.default_rng(11)
    checked = 0
    ends_of = jax.jit(jax.vmap(reach_interval_ends, in_axes=(None, 0, 0)))  # one compile for the three robots
    for _ in range(3):
        robot = random_geometry(rng)
        base, p = np.asarray(robot.base), np.asarray(robot.platform)
        l1, l2 = np.asarray(robot.crank), np.asarray(robot.coupler)
        centre = base.mean(0)
        x, y = centre[0] + rng.uniform(-1.5, 1.5, 200), centre[1] + rng.uniform(-1.5, 1.5, 200)
        ends = np.asarray(ends_of(robot, jnp.asarray(x), jnp.asarray(y)))
        for k in range(12):
            i, bound = k // 4, (l1[k // 4] + l2[k // 4]) ** 2 if k % 4 < 2 else (l1[k // 4] - l2[k // 4]) ** 2
            e = ends[:, k]
            f = np.isfinite(e)

            def d2(a, x=x[f], y=y[f], p=p[i], b=base[i]):  # |a_i - B_i|^2 at orientation a
                c, s = np.cos(a), np.sin(a)
                return (x + c * p[0] - s * p[1] - b[0]) ** 2 + (y + s * p[0] + c * p[1] - b[1]) ** 2

            def reach(a, lo=(l1[i] - l2[i]) ** 2, hi=(l1[i] + l2[i]) ** 2, d2=d2):
                return (lo <= d2(a)) & (d2(a) <= hi)
            np.testing.assert_allclose(d2(e[f]), bound, rtol=1e-10)
            assert np.all(reach(e[f] + _END_SIDES[k] * 1e-6)) and not np.any(reach(e[f] - _END_SIDES[k] * 1e-6))
            checked += f.sum()
    assert checked > 500


@pytest.mark.slow
def test_unreachable_points_are_skipped_exactly():
    """The host-side reach filter is conservative (never drops a point that the dense sweep
    reaches), drops far points, and the assembled batch equals solving the kept points alone."""
    from jaxik._position import _maybe_reachable

    rng = np.random.default_rng(12)
    for _ in range(2):
        robot = random_geometry(rng)
        centre = np.asarray(robot.base).mean(0)
        x, y = centre[0] + rng.uniform(-2.5, 2.5, 300), centre[1] + rng.uniform(-2.5, 2.5, 300)
        keep = _maybe_reachable(robot, x, y)
        reached = np.isfinite(brute_force(robot, x, y, n_alpha=720))
        assert np.all(keep[reached]) and 0 < keep.sum() < len(x)
        pos = jaxik.ik_position(robot, x, y)
        alone = jaxik.ik_position(robot, x[keep], y[keep])
        for name in jaxik.PositionSolution._fields:
            a, b = np.asarray(getattr(pos, name))[keep], np.asarray(getattr(alone, name))
            np.testing.assert_array_equal(a, b, err_msg=name)
        drop = ~keep
        assert np.all(np.isnan(np.asarray(pos.q)[drop])) and np.all(np.isnan(np.asarray(pos.alpha)[drop]))
        assert np.all(np.asarray(pos.mode)[drop] == -1) and not np.any(np.asarray(pos.valid)[drop])
        assert np.all(np.isinf(np.asarray(pos.cost)[drop])) and np.all(np.asarray(pos.rule)[drop] == 0)
        assert pos.q.dtype == alone.q.dtype and pos.mode.dtype == jnp.int8
    # Nothing reachable at all, and NaN input, still give a full batch.
    far = jaxik.ik_position(robot, np.array([50.0, np.nan]), np.array([50.0, 0.0]))
    assert far.q.shape == (2, 3) and not np.any(np.asarray(far.valid))



@pytest.mark.slow
def test_reach_filter_keeps_float32_borderline_points():
    """A point whose leg 1 is stretched by less than float32's reach tolerance is solved, not
    skipped: the filter's margin covers the kernel's tolerance in either dtype."""
    from jaxik._position import _maybe_reachable

    robot = jaxik.Manipulator.symmetric(crank=0.9, coupler=1.05)
    b, p = np.asarray(robot.base), np.asarray(robot.platform)
    reach = 0.9 + 1.05 + np.hypot(*p[0])        # farthest S from B_1 with leg 1 stretched
    u = b.mean(0) - b[0]
    u /= np.hypot(*u)                           # towards the other bases: their legs reach
    at = lambda scale, dt: [np.array([v], dt) for v in b[0] + u * reach * scale]
    for dt, rel in ((np.float32, 3e-6), (np.float64, 1e-13)):
        assert _maybe_reachable(robot, *at(1 + rel, dt))[0]
        assert not _maybe_reachable(robot, *at(1.01, dt))[0]
    sol = jaxik.ik_position(robot, *at(1 - 1e-9, np.float64))
    assert bool(sol.valid[0])  # just inside: a configuration exists and is found


@pytest.mark.slow
def test_traced_inputs_match_eager():
    """Under jit the points are sliced on the device and none is skipped by the host filter:
    the same results as the eager call, unreachable points included."""
    robot = jaxik.Manipulator.paper()
    x, y = np.array([0.5, 0.3, 5.0, 1.2, -3.0]), np.array([0.4, 0.5, 5.0, 0.2, 0.1])
    eager = jaxik.ik_position(robot, x, y)
    traced = jax.jit(lambda x, y: jaxik.ik_position(robot, x, y, batch_size=8))(x, y)
    e, t = ({k: np.asarray(v) for k, v in s._asdict().items()} for s in (eager, traced))
    assert not np.all(e["valid"]) and np.any(e["valid"])
    for name in ("valid", "rule"):
        np.testing.assert_array_equal(t[name], e[name], err_msg=name)
    # The two compiled programs round differently: the cost agrees to the optimiser's
    # tolerance; where two modes tie that closely (as at (0.5, 0.4) here, modes 2 and 3 within
    # 3e-9) either may win, elsewhere the configuration is the same.
    np.testing.assert_allclose(t["cost"], e["cost"], rtol=1e-8)
    same = t["mode"] == e["mode"]
    assert same[1:].all()
    for name in ("q", "alpha"):
        np.testing.assert_allclose(t[name][same], e[name][same], atol=1e-6, err_msg=name)


def _newton_reference(left, span, w, t, yy, u0, c0, n_newton):
    """The documented two-phase safeguarded Newton, written out in NumPy for one point's runs
    on f(alpha) = w (alpha - t)^2 + yy sin(3 alpha), with hand-derived derivatives in u."""
    from jaxik._orientation_search import N_KEPT, N_STEPS_ALL

    def f(u, k):
        s, ds, dds = u * u * (3 - 2 * u), 6 * u * (1 - u), 6 * (1 - 2 * u)
        a = left[k] + span[k] * s
        f0 = w[k] * (a - t[k]) ** 2 + yy * np.sin(3 * a)
        f1 = 2 * w[k] * (a - t[k]) + 3 * yy * np.cos(3 * a)
        f2 = 2 * w[k] - 9 * yy * np.sin(3 * a)
        return f0, f1 * span[k] * ds, f2 * (span[k] * ds) ** 2 + f1 * span[k] * dds

    runs = [dict(u=u0[k], lo=0.0, hi=1.0, bu=u0[k], bc=c0[k]) for k in range(len(u0))]

    def steps(ks, count):
        for _ in range(count):
            for k in ks:
                r = runs[k]
                c, g, h = f(r["u"], k)
                if c < r["bc"]:
                    r["bu"], r["bc"] = r["u"], c
                if g > 0:
                    r["hi"] = r["u"]
                else:
                    r["lo"] = r["u"]
                trial = r["u"] - g / h
                r["u"] = trial if h > 0 and r["lo"] < trial < r["hi"] else 0.5 * (r["lo"] + r["hi"])

    ks = list(range(len(u0)))
    steps(ks, min(n_newton, N_STEPS_ALL))
    if n_newton > N_STEPS_ALL:
        ks = sorted(ks, key=lambda k: (runs[k]["bc"], k))[:N_KEPT]
        steps(ks, n_newton - N_STEPS_ALL)
    out = []
    for k in ks:
        r = runs[k]
        c = f(r["u"], k)[0]
        bu = r["u"] if c < r["bc"] else r["bu"]
        out.append((left[k] + span[k] * bu * bu * (3 - 2 * bu), min(c, r["bc"]), k))
    return np.array(out)


@pytest.mark.parametrize("n_newton", [0, 3, 10, 17])
def test_grouped_newton_equals_the_two_phases_written_out(n_newton):
    # The kernel steps the runs N_KEPT at a time so that both phases share one compiled step;
    # this checks the grouping, the choice of the kept runs and the returned order.
    from jaxik._orientation_search import Costs as _Costs
    from jaxik._orientation_search import Runs as _Runs
    from jaxik._orientation_search import _newton_on_bracket

    rng = np.random.default_rng(n_newton)
    n_points, n = 3, 16
    left = rng.uniform(-2, 1, (n_points, n))
    span = rng.uniform(0.1, 1.5, (n_points, n))
    w = rng.uniform(0.5, 3, (n_points, n))
    t = left + span * rng.uniform(-0.2, 1.2, (n_points, n))
    yy = rng.uniform(0, 0.3, n_points)
    u0 = rng.uniform(0.05, 0.95, (n_points, n))
    c0 = np.where(rng.random((n_points, n)) < 0.3, np.inf, rng.uniform(0, 2, (n_points, n)))

    def in_modes(runs, alpha):  # runs.modes indexes the run's (w, t) in the tables below
        return W[runs.modes] * (alpha - T[runs.modes]) ** 2 + runs.y * jnp.sin(3 * alpha)

    W, T = jnp.asarray(w.reshape(-1)), jnp.asarray(t.reshape(-1))
    ids = np.arange(n_points * n).reshape(n_points, n)
    zeros = jnp.zeros((n_points, n))
    runs = _Runs(zeros, jnp.broadcast_to(jnp.asarray(yy)[:, None], (n_points, n)), zeros, jnp.asarray(ids),
                 jnp.asarray(left), jnp.asarray(span))
    alpha, cost, modes = jax.jit(_newton_on_bracket, static_argnums=(0, 4))(
        _Costs(None, in_modes), runs, jnp.asarray(u0), jnp.asarray(c0), n_newton)
    for p in range(n_points):
        ref = _newton_reference(left[p], span[p], w[p], t[p], yy[p], u0[p], c0[p], n_newton)
        np.testing.assert_array_equal(np.asarray(modes[p]) - ids[p, 0], ref[:, 2])
        # flat minima: rounding picks the best step
        np.testing.assert_allclose(np.asarray(alpha[p]), ref[:, 0], rtol=0, atol=1e-7)
        np.testing.assert_allclose(np.asarray(cost[p]), ref[:, 1], rtol=1e-12, atol=1e-14)


@pytest.mark.slow
def test_narrow_minima_near_a_folded_leg_are_found():
    # Points where a platform vertex passes within a few thousandths of a base point: the rms
    # error dips in a window of 0.003-0.01 rad that the 72-sample scan steps over (the default
    # optimum was 6-20% above a 72000-sample scan before the leg-length extremes were searched).
    robot = jaxik.Manipulator.paper()
    pts = np.array([[0.49587631278019045, 0.5653614646743932], [-0.2805655582182199, 0.10757850352973825],
                    [1.287237165730312, 0.08719530262741343]])
    pos = jaxik.ik_position(robot, pts[:, 0], pts[:, 1])
    A = np.linspace(-np.pi, np.pi, 72000, endpoint=False)
    sol = jaxik.ik(robot, pts[:, :1], pts[:, 1:], A[None, :])
    q = jnp.where(sol.valid[..., None], sol.q, 0.0)
    e = jaxik.positioning_error(robot, q, pts[:, :1, None], pts[:, 1:, None], A[None, :, None])
    scan = np.where(np.asarray(sol.valid), np.asarray(e), np.inf).reshape(3, -1).min(-1)
    assert np.all(np.asarray(pos.cost) <= scan * (1 + 1e-6)), (np.asarray(pos.cost), scan)


@pytest.mark.slow
def test_a_narrow_interior_minimum_of_another_mode_is_found():
    # Mode 2's minimum (0.7517) lies in a dip between two steep walls, where the 72-sample scan
    # sees 1.34, worse than 8 other modes' minima: a search seeded from only the 8 best scan
    # minima returns mode 3 at 1.0647 (42% worse). The default must find mode 2's minimum.
    robot = jaxik.Manipulator(
        base=[[2.0409191213851825, -2.5556650313141818], [0.41809884672577885, -0.5677696061279298],
              [-0.45264929211044586, -0.2155971630897659]],
        crank=[0.9445024163313422, 1.0694388571505125, 1.190270229833728],
        coupler=[1.3650138038688788, 0.8273609309990331, 1.11883776566386],
        platform=[[-0.6059958387441753, -0.06957971329325684], [-0.2595639228824825, 0.9968998549934648],
                  [0.06773598396837653, -0.10578923830247862]])
    x, y = 0.6831394406269921, -1.564523265286103
    A = np.linspace(-np.pi, np.pi, 40000, endpoint=False)
    sol = jaxik.ik(robot, x, y, A)
    q = jnp.where(sol.valid[..., None], sol.q, 0.0)
    scan = np.where(np.asarray(sol.valid), np.asarray(jaxik.positioning_error(robot, q, x, y, A[:, None])), np.inf)
    assert float(jaxik.ik_position(robot, x, y).cost) <= scan.min() * (1 + 1e-6)


@pytest.mark.slow
def test_position_failure_reason_names_the_reach_leg_1_needs():
    # l1 = 1.2, l2 = 0.8, |p_1| = 0.25: crank 1 pointed at S leaves |S - A_1| = | |S - B_1| - 1.2 |,
    # which must lie in [0.55, 1.05]: |S - B_1| in [0.15, 0.65] or [1.75, 2.25]. At S = (0.9, 0),
    # B_1 = (0, 0), |S - B_1| = 0.9.
    robot = jaxik.Manipulator.symmetric(crank=1.2, coupler=0.8, platform_radius=0.25)
    assert not bool(jaxik.ik_position(robot, 0.9, 0.0, method="crank").valid)
    text = jaxik.position_failure_reason(robot, 0.9, 0.0, method="crank")
    assert "needs |S - B_1| in [0.15, 0.65] or [1.75, 2.25] on this robot (here 0.9)" in text, text
    # Crank 1 held at q1 = pi/2: A_1 = (0, 1.2), |S - A_1| = sqrt(0.81 + 1.44) = 1.5 > 1.05; the
    # reading q1 = 0 with a joint offset of pi/2 is the same crank angle.
    want = "crank 1 held at q1 = 1.5708 needs |S - A_1| in [0.55, 1.05] (here 1.5), and, as the fallback, the crank"
    assert jaxik.position_failure_reason(robot, 0.9, 0.0, method="hold", q1=np.pi / 2).startswith(want)
    shifted = robot.replace(joint_offsets=[np.pi / 2, 0.0, 0.0])
    assert "(here 1.5)" in jaxik.position_failure_reason(shifted, 0.9, 0.0, method="hold", q1=0.0)
    # Where leg 1 reaches (|S - B_1| = 1.8), the other legs are blamed; the mode asked for is named.
    assert "legs 2 and 3 reach at neither chain orientation in mode 3" in jaxik.position_failure_reason(
        robot, 1.8, 0.0, method="crank", mode=3)
    assert "no orientation reaches this point in mode 3" in jaxik.position_failure_reason(robot, 5.0, 0.0, mode=3)
    with pytest.raises(ValueError, match="needs q1"):
        jaxik.position_failure_reason(robot, 0.9, 0.0, method="hold")


@pytest.mark.parametrize("kw, msg", [(dict(mode=9), "mode"), (dict(x=np.nan), "x must be one finite"),
                                     (dict(x=np.array([0.5, 0.6])), "x must be one finite"),
                                     (dict(q1=1.0), "q1 applies to method='hold' only"),
                                     (dict(method="hold"), "needs q1")])
def test_position_failure_reason_refuses_bad_input(kw, msg):
    args = {"x": 3.0, "y": 0.3, **kw}
    with pytest.raises(ValueError, match=msg):
        jaxik.position_failure_reason(jaxik.Manipulator.paper(), args.pop("x"), args.pop("y"), **args)
