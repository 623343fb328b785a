import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import angle_diff, assert_close, constructed_configuration, mode_index

import jaxik


def loop_path(pose0, t, r=0.02, turn=0.1):
    """A closed loop through pose0 with its analytic first and second time derivatives."""
    x0, y0, a0 = pose0
    pose = np.stack([x0 + r * (np.cos(t) - 1), y0 + r * np.sin(t), a0 + turn * np.sin(2 * t)], -1)
    dot = np.stack([-r * np.sin(t), r * np.cos(t), 2 * turn * np.cos(2 * t)], -1)
    ddot = np.stack([-r * np.cos(t), -r * np.sin(t), -4 * turn * np.sin(2 * t)], -1)
    return pose, dot, ddot


def configuration_in_mode(rng, mode, **kwargs):
    """A random robot built around a configuration (constructed_configuration) in working mode
    ``mode``: (robot, pose, q). The path kernels compile once per mode."""
    while True:
        robot, pose, q, sigma = constructed_configuration(rng, **kwargs)
        if mode_index(sigma) == mode:
            return robot, pose, q


def held_arc(T):
    """Points along an arc about crank 1's elbow from a point the crank rule reaches (|S - B_1|
    >= 1.7) on the paper robot, where holding crank 1 keeps the chain closed."""
    s = np.linspace(0, 1, T)
    q1 = np.arctan2(0.15, 1.75)
    r, th = 0.757 + 0.15 * np.sin(np.pi * s), q1 + 1.2 * s
    return np.cos(q1) + r * np.cos(th), np.sin(q1) + r * np.sin(th)


@pytest.mark.slow
def test_joint_path_rates_against_finite_differences_and_autodiff(rng):
    # 50 samples and modes 1 and 6 (opposite elbows on every leg), as the other tests' paths:
    # the path kernel compiles once per mode; the references take mode m of the IK of every
    # mode (one kernel, and one per derivative, for both modes).
    t = np.linspace(0, 2 * np.pi, 50)
    h = 1e-4
    for m in (1, 6, 1, 6):
        robot, pose0, q0 = configuration_in_mode(rng, m, min_elbow=0.5)
        pose, dot, ddot = loop_path(pose0, t)
        jp = jaxik.ik_path(robot, pose, m, dot, ddot)
        assert np.all(np.asarray(jp.valid))
        # Each sample is the closed-form IK of its pose, continuous along the path.
        ref = np.asarray(jaxik.ik(robot, pose[:, 0], pose[:, 1], pose[:, 2]).q)[:, m]
        assert_close(angle_diff(jp.q, ref), np.zeros_like(ref), 1e-13, what="q")
        assert np.all(np.abs(np.diff(np.asarray(jp.q), axis=0)) < 0.5)
        assert_close(angle_diff(jp.q[0], q0), np.zeros(3), 1e-10, what="q0")
        # Central differences of the IK along the analytic path (independent of the formula).
        qa = lambda s, robot=robot, pose0=pose0, m=m: np.asarray(jaxik.ik(robot, *loop_path(pose0, s)[0].T).q)[:, m]
        fd1 = angle_diff(qa(t + h), qa(t - h)) / (2 * h)
        fd2 = (angle_diff(qa(t + h), qa(t)) - angle_diff(qa(t), qa(t - h))) / h**2
        scale = np.abs(fd1).max() + np.abs(fd2).max()
        assert_close(jp.q_dot, fd1, 1e-7 * scale, what="q_dot vs differences")
        assert_close(jp.q_ddot, fd2, 2e-5 * scale, what="q_ddot vs differences")
        # Forward-mode autodiff through the closed-form IK itself.
        f = lambda p, robot=robot, m=m: jaxik.ik(robot, p[:, 0], p[:, 1], p[:, 2]).q[:, m]
        g = lambda p, f=f, dot=dot: jax.jvp(f, (p,), (jnp.asarray(dot),))[1]
        P = jnp.asarray(pose)
        ad2 = jax.jvp(g, (P,), (jnp.asarray(dot),))[1] + jax.jvp(f, (P,), (jnp.asarray(ddot),))[1]
        assert_close(jp.q_dot, g(P), 1e-12 * scale, what="q_dot vs jvp")
        assert_close(jp.q_ddot, ad2, 1e-11 * scale, what="q_ddot vs jvp")


@pytest.mark.slow
def test_unwrapping_over_several_turns_and_across_gaps():
    robot = jaxik.Manipulator.paper()
    # S circles twice around B_1 with the platform turning along: crank 1 winds twice (in
    # mode 1 this circle stays clear of parallel singularities: cond <= 8.4).
    t = np.linspace(0, 4 * np.pi, 801)
    pose = np.stack([0.6 * np.cos(t), 0.6 * np.sin(t), t + 2.0], -1)
    pose[400:420, 0] = 5.0                                           # out of reach for a while
    jp = jaxik.ik_path(robot, pose, 1)
    v = np.asarray(jp.valid)
    assert not v[400:420].any() and v[:400].all() and v[420:].all()
    q = np.asarray(jp.q)
    assert np.all(np.isnan(q[400:420]))
    step = np.abs(np.diff(q[v], axis=0))
    assert np.all(np.delete(step, 399, axis=0) < 0.1)                # continuous along the path
    assert np.all(step[399] < np.pi)                                 # the nearest branch across the gap
    ref = np.asarray(jaxik.ik(robot, pose[:, 0], pose[:, 1], pose[:, 2], mode=1).q)[v]
    turns = (q[v] - ref) / (2 * np.pi)
    assert_close(turns, np.round(turns), 1e-12, what="multiple of 2 pi")
    assert abs(q[-1, 0] - q[0, 0] - 4 * np.pi) < 0.1                # crank 1 turned twice
    assert np.all(np.abs(q[0]) <= np.pi)
    # The continuation's orientation winds the same way.
    keep = np.flatnonzero(v)[:400]
    pp = jaxik.fk_path(robot, q[keep], pose[0])
    assert np.asarray(pp.converged).all()
    assert_close(pp.pose, pose[keep], 1e-10, what="fk_path over two turns")


@pytest.mark.slow
def test_type_two_crossings_match_the_sign_of_det_a(rng):
    robot = jaxik.Manipulator.paper()
    t = np.linspace(0, 2 * np.pi, 400)
    pose = np.stack([0.5 + 0.15 * np.cos(t), 0.3 + 0.15 * np.sin(t), 0.3 * np.sin(2 * t)], -1)
    total = 0
    # Three modes, both elbows of every leg among them (each mode compiles the path again): 7
    # crosses det A = 0 four times on this circle (test_trajectory_crossings), 1 and 6 as the
    # round trip below.
    for m in (1, 6, 7):
        jp = jaxik.ik_path(robot, pose, m)
        v = np.asarray(jp.valid)
        det = np.asarray(jaxik.singularity(robot, np.where(v[:, None], jp.q, 0.0), *pose.T).det_a)
        idx = np.flatnonzero(v)
        expect = np.zeros(len(t), bool)
        expect[idx[1:]] = np.sign(det[idx[1:]]) != np.sign(det[idx[:-1]])
        assert np.array_equal(np.asarray(jp.type2_crossing), expect)
        total += expect.sum()
        if expect.any():  # fk continuation along such a joint path cannot stay on the pose path
            # The whole joint path, its infeasible samples NaN (refused, skipped): one shape, one
            # compiled continuation for every mode.
            pp = jaxik.fk_path(robot, jp.q, pose[v][0])
            assert np.asarray(pp.type2_crossing).any() or not np.asarray(pp.converged)[v].all()
    assert total > 0  # the circle crosses parallel singularities in some mode


@pytest.mark.slow
def test_fk_path_round_trip_on_random_robots(rng):
    t = np.linspace(0, 2 * np.pi, 400)           # the crossing tests' path length: their kernels
    done = 0
    while done < 4:
        robot, pose0, _ = configuration_in_mode(rng, (1, 6)[done % 2], min_elbow=0.5)
        pose, _, _ = loop_path(pose0, t, r=0.03, turn=0.2)
        jp = jaxik.ik_path(robot, pose, (1, 6)[done % 2])
        if not np.all(np.asarray(jp.valid)) or np.asarray(jp.type2_crossing).any():
            continue  # the loop leaves the workspace or crosses a parallel singularity
        done += 1
        pp = jaxik.fk_path(robot, jp.q, pose[0])
        assert np.all(np.asarray(pp.converged))
        assert_close(pp.pose, pose, 1e-11, what="fk_path(ik_path(pose))")
        assert np.all(np.asarray(pp.residual) < 1e-12)
        # Batched paths equal one path at a time.
        two = jaxik.fk_path(robot, jnp.stack([jp.q, jp.q[::-1]]), jnp.stack([pose[0], pose[-1]]))
        assert_close(two.pose[0], pp.pose, 1e-13)
        assert_close(two.pose[1], pose[::-1], 1e-11)
        assert np.array_equal(np.asarray(two.q), np.stack([jp.q, jp.q[::-1]]))   # carries its joint paths


def test_fk_path_reports_a_lost_track_and_resumes():
    robot = jaxik.Manipulator.paper()
    t = np.linspace(0, 1, 50)
    pose = np.stack([0.5 + 0.1 * t, 0.3 + 0 * t, 0.2 + 0 * t], -1)
    q = np.asarray(jaxik.ik_path(robot, pose, 0).q)
    bad = q.copy()
    bad[20] += 2.0                                                    # one sample far off the path
    pp = jaxik.fk_path(robot, bad, pose[0])
    c = np.asarray(pp.converged)
    p = np.asarray(pp.pose)
    good = np.arange(50) != 20
    assert np.all(c[good])
    assert_close(p[good], pose[good], 1e-11)
    # Newton closed sample 20's loops on another branch; the step check refused it.
    assert not c[20] and np.all(np.isnan(p[20]))
    assert float(pp.residual[20]) < 1e-12


@pytest.mark.slow
def test_position_path_holds_crank_one_and_equals_the_rule_point_by_point():
    robot = jaxik.Manipulator.paper()
    T = 40
    # Along the arc, with a detour where the held angle may not close the chain.
    x, y = held_arc(T)
    x[25:28], y[25:28] = 1.9, -0.3
    mode = None
    crank_all = jaxik.ik_position(robot, x, y, mode, method="crank")    # the crank rule needs no history
    # Both starts (none: the crank rule fixes crank 1 at the first sample; 0.3) as one batch of
    # two paths, each row checked on its own: batching mixes nothing (one compiled kernel).
    both = jaxik.position_path(robot, np.stack([x, x]), np.stack([y, y]), np.array([np.nan, 0.3]), mode)
    # A PositionPath carries its points with the orientation found, batched like the other fields.
    assert both.pose.shape == (2, T, 3)
    assert np.array_equal(np.asarray(both.pose)[..., :2], np.stack([np.stack([x, x]), np.stack([y, y])], -1))
    assert np.array_equal(np.asarray(both.pose)[..., 2], np.asarray(both.alpha), equal_nan=True)
    for row, q1_start in enumerate((None, 0.3)):
        pp = jaxik.PositionPath(*(None if f is None else np.asarray(f)[row] for f in both))
        v, rule = np.asarray(pp.valid), np.asarray(pp.rule)
        # The rule written out: hold the previous crank-1 angle, else the crank rule.
        q1 = np.nan if q1_start is None else q1_start
        for k in range(T):
            held = jaxik.ik_position(robot, x[k], y[k], mode, method="hold", q1=q1)
            if bool(held.valid) and int(held.rule) == 2:
                ref = held
            else:
                ref = jaxik.PositionSolution(*(np.asarray(f)[k] for f in crank_all))
            assert v[k] == bool(ref.valid)
            if v[k]:
                assert rule[k] == int(ref.rule) and int(pp.mode[k]) == int(ref.mode)
                assert_close(angle_diff(pp.q[k], ref.q), np.zeros(3), 1e-12)
                assert_close(angle_diff(pp.alpha[k], ref.alpha), 0.0, 1e-12)
                q1 = float(ref.q[0]) if rule[k] == 1 else q1
        # Held samples keep crank 1 exactly where it was; every configuration closes.
        qv = np.asarray(pp.q)[v]
        rv = rule[v]
        assert np.all(np.abs(np.diff(qv[:, 0])[rv[1:] == 2]) < 1e-12)
        res = jaxik.closure_residual(robot, qv, x[v], y[v], np.asarray(pp.alpha)[v])
        assert np.abs(np.asarray(res)).max() < 1e-12
        assert v.sum() > T // 2
    # A held start where the crank rule alone fails.
    assert np.asarray(both.valid)[1].all() or np.asarray(both.rule)[1, 0] == 2


@pytest.mark.slow
def test_gradients_through_paths(rng):
    m = 1                                      # the mode and path length of the rates test: its kernel
    robot, pose0, _ = configuration_in_mode(rng, m, min_elbow=0.5)
    pose, dot, ddot = loop_path(pose0, np.linspace(0, 2 * np.pi, 50))

    def total(r):
        jp = jaxik.ik_path(r, pose, m, dot, ddot)
        return jnp.sum(jp.q) + jnp.sum(jp.q_dot ** 2) + jnp.sum(jp.q_ddot)

    g = jax.grad(total)(robot)
    for name in ("base", "crank", "coupler", "platform"):
        v = np.asarray(getattr(robot, name), float)
        gn = np.asarray(getattr(g, name))
        assert np.all(np.isfinite(gn))
        e = np.zeros_like(v)
        e.flat[0] = 1e-6
        kw = {k: np.asarray(getattr(robot, k)) for k in ("base", "crank", "coupler", "platform")}
        fd = (total(jaxik.Manipulator(**{**kw, name: v + e})) - total(jaxik.Manipulator(**{**kw, name: v - e}))) / 2e-6
        assert abs(float(fd) - gn.flat[0]) <= 1e-6 * (1 + abs(float(fd))), name
    # Through the continuation too (implicit in each Newton solve's last iterate).
    q = jaxik.ik_path(robot, pose, m).q
    gq = jax.grad(lambda q: jnp.sum(jaxik.fk_path(robot, q, pose[0]).pose))(q)
    J = np.asarray(jaxik.forward_jacobian(robot, q, *pose.T))
    assert_close(gq, J.sum(1), 1e-8, what="d sum(pose) / dq = column sums of J")


def test_bad_input():
    robot = jaxik.Manipulator.paper()
    pose = np.zeros((5, 3))
    with pytest.raises(ValueError, match="one working mode"):
        jaxik.ik_path(robot, pose, None)
    with pytest.raises(ValueError, match="mode"):
        jaxik.ik_path(robot, pose, 9)
    with pytest.raises(ValueError, match=r"\(\*batch, T, 3\)"):
        jaxik.ik_path(robot, np.zeros(3), 0)
    with pytest.raises(ValueError, match="pose_dot"):
        jaxik.ik_path(robot, pose, 0, np.zeros((4, 3)))
    with pytest.raises(ValueError, match="needs pose_dot"):
        jaxik.ik_path(robot, pose, 0, None, np.zeros((5, 3)))
    with pytest.raises(ValueError, match="start"):
        jaxik.fk_path(robot, pose, np.zeros(2))
    with pytest.raises(ValueError, match="iters"):
        jaxik.fk_path(robot, pose, np.zeros(3), iters=0)
    with pytest.raises(TypeError, match="Manipulator"):
        jaxik.fk_path("robot", pose, np.zeros(3))
    with pytest.raises(ValueError, match="criterion"):
        jaxik.position_path(robot, np.zeros(4), np.zeros(4), criterion="nope")
    with pytest.raises(ValueError, match="q1_start"):
        jaxik.position_path(robot, np.zeros((2, 4)), np.zeros(4), q1_start=np.zeros(3))
    with pytest.raises(ValueError, match="T >= 1"):
        jaxik.position_path(robot, 0.5, 0.3)
    with pytest.raises(ValueError, match="method"):
        jaxik.position_path(robot, np.zeros(4), np.zeros(4), method="crank")
    with pytest.raises(ValueError, match="q1_start"):
        jaxik.position_path(robot, np.zeros(4), np.zeros(4), 0.3, method="optimal")


@pytest.mark.slow
def test_float32_paths():
    robot = jaxik.Manipulator.paper()
    t = np.linspace(0, 2 * np.pi, 50)                     # the rates test's length: its float64 kernel
    pose, dot, ddot = loop_path((0.5, 0.3, 0.0), t, r=0.15, turn=0.3)
    ref = jaxik.ik_path(robot, pose, 1, dot, ddot)
    p32, d32, dd32 = (v.astype(np.float32) for v in (pose, dot, ddot))
    f32 = jaxik.ik_path(robot, p32, 1, d32, dd32)
    assert f32.q.dtype == jnp.float32 and f32.q_ddot.dtype == jnp.float32
    assert np.array_equal(np.asarray(f32.valid), np.asarray(ref.valid))
    assert_close(f32.q, ref.q, 1e-4, what="float32 q")
    assert_close(f32.q_dot, ref.q_dot, 1e-3 * np.abs(np.asarray(ref.q_dot)).max(), what="float32 q_dot")
    pp = jaxik.fk_path(robot, f32.q, pose[0].astype(np.float32))
    assert pp.pose.dtype == jnp.float32 and np.asarray(pp.converged).all()
    assert_close(pp.pose, pose, 1e-4, what="float32 fk_path")


@pytest.mark.slow
def test_infeasible_samples_put_no_nan_into_gradients():
    robot = jaxik.Manipulator.paper()
    t = np.linspace(0, 1, 50)
    pose = jnp.asarray(np.stack([0.3 + 2.5 * t, 0.3 + 0 * t, 0.1 + 0 * t], -1))   # leaves the workspace
    dot = jnp.ones_like(pose) * jnp.asarray([1.0, 0, 0])
    v = np.asarray(jaxik.ik_path(robot, pose, 0).valid)
    assert 10 < v.sum() < 50

    def through_ik(r, p):
        jp = jaxik.ik_path(r, p, 0, dot, dot)
        ok = jp.valid[:, None]
        return sum(jnp.sum(jnp.where(ok, w, 0.0)) for w in (jp.q, jp.q_dot, jp.q_ddot))

    def through_fk(r, p):
        pp = jaxik.fk_path(r, jaxik.ik_path(r, p, 0).q, p[0])
        return jnp.sum(jnp.where(pp.converged[:, None], pp.pose, 0.0))

    pose_grad = {}
    for f in (through_ik, through_fk):
        gr, gp = jax.grad(f, argnums=(0, 1))(robot, pose)
        assert all(np.all(np.isfinite(np.asarray(w))) for w in jax.tree.leaves(gr)), f.__name__
        assert np.all(np.isfinite(np.asarray(gp))), f.__name__
        pose_grad[f] = gp
    # The valid samples' gradient is the same as on the valid part alone.
    keep = np.flatnonzero(v)
    g_all = pose_grad[through_ik]
    dot_kept = dot[keep]

    def on_the_valid_part(p):
        jp = jaxik.ik_path(robot, p, 0, dot_kept, dot_kept)
        return jnp.sum(jp.q) + jnp.sum(jp.q_dot) + jnp.sum(jp.q_ddot)

    g_part = np.asarray(jax.grad(on_the_valid_part)(pose[keep]))
    assert_close(np.asarray(g_all)[keep], g_part, 1e-11, rtol=1e-12)
    assert np.all(np.asarray(g_all)[~v] == 0)


def rms_safe_public(robot, x, y, alpha):
    """rms_safe = |J_S|_F (1 + (cond / 10)^2) of every mode (..., 8) from the public IK, error
    and SVD condition number (one compilation per shape, all modes at once)."""
    x, y, alpha = (np.asarray(v, float)[..., None] for v in np.broadcast_arrays(x, y, alpha))
    q = jaxik.ik(robot, x[..., 0], y[..., 0], alpha[..., 0]).q
    cond = np.asarray(jaxik.singularity(robot, q, x, y, alpha).cond)
    return np.asarray(jaxik.positioning_error(robot, q, x, y, alpha)) * (1 + (cond / 10) ** 2)


@pytest.mark.slow
def test_tracked_optimal_orientation_is_a_continuous_local_optimum():
    robot = jaxik.Manipulator.paper()
    T = 40
    s = np.linspace(0, 1, T)
    x, y = 0.2 + 0.6 * s, 0.25 + 0.2 * np.sin(np.pi * s)
    x[20:23] = 3.0                                                   # out of reach for a while
    pp = jaxik.position_path(robot, x, y, method="optimal", criterion="rms_safe")
    v, restart = np.asarray(pp.valid), np.asarray(pp.restart)
    assert np.array_equal(v, ~np.isin(np.arange(T), [20, 21, 22]))
    # Afresh at the first sample; after the gap it goes on from the last valid orientation if
    # that is feasible there, else afresh.
    assert restart[0] and not restart[1:20].any() and not restart[24:].any()
    assert np.all(np.asarray(pp.rule)[v] == 0)
    a, m, cost = np.asarray(pp.alpha), np.asarray(pp.mode), np.asarray(pp.cost)
    # Where it starts afresh it is the global optimum: at or below a brute-force scan of the
    # criterion (evaluated independently) over 1440 orientations x 8 modes, and near its best.
    grid = np.linspace(-np.pi, np.pi, 1440, endpoint=False)
    ks = np.flatnonzero(restart)
    brute = np.nanmin(rms_safe_public(robot, x[ks, None], y[ks, None], grid[None, :]), axis=(1, 2))
    assert np.all(brute * (1 - 1e-3) <= cost[ks]) and np.all(cost[ks] <= brute * (1 + 1e-12))
    # One mode and a continuous orientation along each stretch.
    for part in (slice(0, 20), slice(23, T)):
        assert len(np.unique(m[part])) == 1
        assert np.abs(np.diff(a[part])).max() < 0.1
    # Each sample is a local minimum of the criterion evaluated independently (SVD condition).
    k = np.flatnonzero(v)
    around = rms_safe_public(robot, x[k, None], y[k, None], a[k, None] + np.array([0.0, -1e-4, 1e-4]))
    around = np.take_along_axis(around, m[k][:, None, None].astype(int), -1)[..., 0]   # (n, 3) in its mode
    assert_close(cost[k], around[:, 0], 0, rtol=1e-9, what="cost")
    assert np.all(around[:, :1] <= around[:, 1:] * (1 + 1e-12))
    q = np.asarray(pp.q)[v]
    res = jaxik.closure_residual(robot, q, x[v], y[v], a[v])
    assert np.abs(np.asarray(res)).max() < 1e-12



@pytest.mark.slow
def test_batched_paths_equal_single_paths():
    robot = jaxik.Manipulator.paper()
    t = np.linspace(0, 2 * np.pi, 50)
    pose, dot, ddot = loop_path((0.5, 0.3, 0.0), t, r=0.1, turn=0.2)
    both = jaxik.ik_path(robot, np.stack([pose, pose[::-1]]), 1, np.stack([dot, -dot[::-1]]),
                         np.stack([ddot, ddot[::-1]]))
    for k, (p, d, dd) in enumerate(((pose, dot, ddot), (pose[::-1], -dot[::-1], ddot[::-1]))):
        one = jaxik.ik_path(robot, p, 1, d, dd)
        for a, b in zip(both, one, strict=True):
            if a is None:  # the margins, not asked for
                assert b is None
                continue
            assert_close(np.asarray(a)[k], b, 1e-13)
    # A JointPath carries its pose path, batched like the other fields (position_path's batches:
    # each row checked against the rule point by point in the holds test).
    assert np.array_equal(np.asarray(both.pose), np.stack([pose, pose[::-1]]))
