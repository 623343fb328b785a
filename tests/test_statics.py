"""Statics and actuator limits (jaxik._statics), each against an independent derivation:
virtual work by finite displacements of the direct kinematics, the equilibrium of the
platform and cranks under the coupler forces, NumPy linear algebra on the Jacobians, brute
force over directions, and finite differences of the IK along a path."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import angle_diff, assert_close, constructed_configuration, mode_index

import jaxik
from jaxik import plot

N_DIRECTIONS = 4096
PHI = np.linspace(0, 2 * np.pi, N_DIRECTIONS, endpoint=False)
DIRECTIONS = np.stack([np.cos(PHI), np.sin(PHI), np.zeros_like(PHI)], -1)   # (N, 3): a force or velocity, no rotation


def _configurations(rng, n, max_cond=1e3, **limits):
    """n random non-symmetric robots built around a configuration (robot, pose, q, mode), with
    cond J below max_cond (the finite displacements need a pose away from singularities)."""
    out = []
    while len(out) < n:
        robot, pose, q, sigma = constructed_configuration(rng, min_elbow=0.2)
        if limits:
            robot = robot.replace(**{k: rng.uniform(*v, 3) for k, v in limits.items()})
        if np.linalg.cond(np.asarray(jaxik.forward_jacobian(robot, q, *pose))) < max_cond:
            out.append((robot, pose, q, mode_index(sigma)))
    return out


def _numpy_jacobian(robot, q, pose):
    """J = A^-1 B (*b, 3, 3) by NumPy from jaxik.jacobians (tested against autodiff of the IK
    elsewhere); q, pose (*b, 3)."""
    A, B = (np.asarray(m) for m in jaxik.jacobians(robot, q, *np.moveaxis(np.asarray(pose), -1, 0)))
    return np.linalg.solve(A, B)


def _romberg(d):
    """Richardson extrapolation of central differences at steps h, h/2, h/4, ... (error O(h^2k))."""
    t = list(d)
    for level in range(1, len(t)):
        t = [(4**level * t[i + 1] - t[i]) / (4**level - 1) for i in range(len(t) - 1)]
    return t[0]


@pytest.mark.slow
def test_torques_satisfy_virtual_work_with_finite_displacements(rng):
    """tau . dq = w . dX for finite joint displacements (the pose recomputed by fk_track's
    Newton), central differences with Romberg extrapolation, to 1e-9 relative in float64, on
    random non-symmetric robots in several modes; and against jax.jacfwd of fk_track."""
    worst, worst_ad, modes = 0.0, 0.0, set()
    for robot, pose, q, mode in _configurations(rng, 8):
        modes.add(mode)
        w = rng.normal(size=3)
        tau = np.asarray(jaxik.joint_torques(robot, q, *pose, w))
        cond = np.linalg.cond(_numpy_jacobian(robot, q, pose))
        steps = 0.01 / cond * 0.5 ** np.arange(4)
        dq = np.concatenate([s * h * np.eye(3) for h in steps for s in (1, -1)])    # (24, 3)
        tr = jaxik.fk_track(robot, q + dq, np.broadcast_to(pose, dq.shape), iters=30)
        assert bool(np.all(tr.converged))
        p = np.asarray(tr.pose).reshape(len(steps), 2, 3, 3)                         # step, sign, joint, pose
        d = p[:, 0] - p[:, 1]
        d[..., 2] = angle_diff(p[:, 0, :, 2], p[:, 1, :, 2])
        dX = _romberg(d / (2 * steps[:, None, None]))                                # (joint, pose): dX / dq_j
        work = dX @ w                                                                # w . dX per unit dq_j
        worst = max(worst, np.abs(tau - work).max() / np.abs(tau).max())
        track = lambda v, robot=robot, pose=pose: jaxik.fk_track(robot, v, pose).pose
        J = np.asarray(jax.jacfwd(track)(jnp.asarray(q)))
        worst_ad = max(worst_ad, np.abs(tau - J.T @ w).max() / np.abs(tau).max())
    assert len(modes) >= 4, modes
    print(f"virtual work: worst relative disagreement {worst:.1e} (finite displacements), {worst_ad:.1e} (jacfwd)")
    assert worst < 1e-9, worst
    assert worst_ad < 1e-12, worst_ad


def test_coupler_forces_hold_the_platform_and_the_cranks(rng):
    """Newton-Euler, a second derivation: the coupler forces F_i (along the couplers) sum to the
    force f on the platform, their moments about S to m, and each motor's torque balances its
    coupler's force on the crank: tau_i = (A_i - B_i) x F_i."""
    for robot, pose, q, mode in _configurations(rng, 4):
        w = rng.normal(size=(3, 2, 3))                                        # the batch shape of another test
        res = jaxik.pose_torques(robot, *pose, w, mode=mode)
        assert bool(np.all(res.valid))
        a = np.asarray(robot.vertices(*pose))
        A = np.asarray(robot.elbows(q))
        u = (a - A) / np.asarray(robot.coupler)[:, None]                      # unit, elbow -> vertex
        F = np.asarray(res.coupler_force)[..., None] * u                      # (3, 2, 3 legs, 2)
        r = a - pose[:2]
        cross = lambda p, v: p[..., 0] * v[..., 1] - p[..., 1] * v[..., 0]
        scale = np.abs(w).max()
        assert_close(F.sum(-2), w[..., :2], atol=1e-12 * scale, what="force balance")
        assert_close(cross(r, F).sum(-1), w[..., 2], atol=1e-12 * scale, what="moment balance")
        crank = A - np.asarray(robot.base)
        assert_close(np.asarray(res.tau), cross(crank, F), atol=1e-12 * np.abs(res.tau).max(), what="cranks")


@pytest.mark.slow
def test_pose_torques_every_mode_shapes_offsets_and_invalid_poses():
    robot = jaxik.Manipulator.paper()
    x = np.array([[0.5], [0.3], [5.0]])                                       # (3, 1): the last unreachable
    y = np.array([0.3, 0.35])                                                 # (2,)
    alpha, w = 0.2, np.array([0.3, -1.0, 0.05])
    every = jaxik.pose_torques(robot, x, y, alpha, w)
    assert every.tau.shape == (3, 2, 8, 3) and every.valid.shape == (3, 2, 8)
    sol = jaxik.ik(robot, x, y, alpha)
    np.testing.assert_array_equal(every.valid, sol.valid)
    assert not bool(every.valid[2].any()) and bool(np.all(np.isnan(every.tau[2])))
    ok = np.asarray(sol.valid)
    q = np.where(ok[..., None], np.asarray(sol.q), 0.0)
    ref = jaxik.joint_torques(robot, q, np.asarray(x)[..., None], np.asarray(y)[:, None], alpha, w)
    assert_close(np.asarray(every.tau)[ok], np.asarray(ref)[ok], atol=1e-12, what="modes vs joint_torques")
    one = jaxik.pose_torques(robot, x, y, alpha, w, mode=(-1, 1, -1))
    assert one.tau.shape == (3, 2, 3)
    np.testing.assert_allclose(one.tau, every.tau[..., 5, :], rtol=0, atol=1e-14)
    # Joint offsets move the readings, not the torques; joint_torques takes readings.
    offsets = np.array([0.1, -0.2, 0.3])
    shifted = robot.replace(joint_offsets=offsets)
    q_c = q[0, 0, 3]                                                          # crank angles, mode 3 at (0.5, 0.3)
    ref = np.asarray(every.tau[0, 0, 3])
    assert_close(jaxik.joint_torques(shifted, q_c - offsets, 0.5, 0.3, alpha, w), ref, atol=1e-13, what="offsets")
    assert_close(jaxik.pose_torques(shifted, 0.5, 0.3, alpha, w, 3).tau, ref, atol=1e-13, what="offsets, pose form")
    # float32 follows the inputs.
    t32 = jaxik.pose_torques(robot, np.float32(0.5), np.float32(0.3), np.float32(alpha), w.astype(np.float32), 3).tau
    assert t32.dtype == jnp.float32
    assert_close(t32, ref, atol=1e-4, what="float32")


@pytest.mark.slow
def test_singular_platform_is_data_and_gradients_are_finite_where_regular():
    """A platform shrunk to a point (det A = 0 exactly): torques inf/NaN, force map NaN (0/0),
    no exception; across a parallel singularity the force map goes to 0 with det A; at regular
    poses the gradients in pose, wrench and geometry are finite and agree with central
    differences."""
    point = jaxik.Manipulator(base=[[0, 0], [1, 0], [0.5, 0.8]], crank=1.0, coupler=1.0, platform=np.zeros((3, 2)))
    res = jaxik.pose_torques(point, 0.5, 0.3, 0.0, [1.0, 0.0, 0.0], 0)
    assert bool(res.valid) and not np.all(np.isfinite(res.tau))
    assert np.isnan(float(jaxik.actuator_maps(point, 0.5, 0.3, 0.0, 0).force))
    robot = jaxik.Manipulator.paper()
    xs = np.linspace(-0.5, 1.5, 2001)

    def det_at(x):
        sol = jaxik.ik(robot, x, 0.2, np.pi / 4, 0)
        A = np.asarray(jaxik.jacobians(robot, sol.q, x, 0.2, np.pi / 4)[0])
        return np.where(sol.valid, np.linalg.det(A), np.nan)

    det = det_at(xs)
    cross = np.flatnonzero(np.isfinite(det[:-1]) & (det[:-1] * det[1:] < 0))
    assert cross.size > 0
    lo, hi = xs.copy(), xs.copy()                                             # one shape: no recompilation
    lo[:cross.size], hi[:cross.size] = xs[cross], xs[cross + 1]
    for _ in range(45):                                                       # bisection on det A
        mid = (lo + hi) / 2
        left = det_at(mid) * det_at(lo) > 0
        lo, hi = np.where(left, mid, lo), np.where(left, hi, mid)
    at_root = np.asarray(jaxik.actuator_maps(robot, lo, 0.2, np.pi / 4, 0).force)[:cross.size]
    typical = np.nanmedian(np.asarray(jaxik.actuator_maps(robot, xs, 0.2, np.pi / 4, 0).force))
    assert np.all(at_root < 1e-10 * typical), (at_root, typical)
    xs_grid = jnp.linspace(-1.5, 2.5, 9)                                     # some cells unreachable
    q0 = jaxik.ik(robot, xs, 0.2, np.pi / 4, 0).q[1000]                       # a configuration, held fixed

    def total(crank, pose, w):
        r = robot.replace(crank=crank)
        t = jaxik.pose_torques(r, pose[0] + xs_grid, pose[1], pose[2], w, 2).tau
        m = jaxik.actuator_maps(r, pose[0] + xs_grid, pose[1], pose[2], 2)
        e = jaxik.ellipses(r, 0.5 + pose[0], pose[1], pose[2], 2)
        j = jaxik.joint_torques(r, q0, 0.5 + pose[0], pose[1], pose[2], w)
        return (jnp.nansum(t * jnp.array([1.0, -2.0, 0.5])) + jnp.nansum(m.force) + 3 * jnp.nansum(m.speed)
                + jnp.sum(e.velocity_axes) + jnp.sum(e.force_axes) + e.velocity_angle + e.force_angle + j @ j)

    # One compiled program (value and gradient), also evaluated at the 18 central-difference neighbours.
    args = (jnp.array([1.0, 1.1, 0.9]), jnp.array([0.0, 0.3, 0.2]), jnp.array([0.3, -1.0, 0.1]))
    value_and_grad = jax.jit(jax.value_and_grad(total, argnums=(0, 1, 2)))
    _, grads = value_and_grad(*args)
    h = 1e-6
    for k, g in enumerate(grads):
        assert np.all(np.isfinite(g))
        moved = lambda step, k=k: float(value_and_grad(*[a + step if i == k else a for i, a in enumerate(args)])[0])
        fd = [(moved(h * e) - moved(-h * e)) / (2 * h) for e in np.eye(3)]
        assert_close(g, np.array(fd), atol=0, rtol=1e-6, what="gradient")


def _radius(axes, angle, phi):
    """Distance from the centre to an ellipse of semi-axes (a, b), major axis at ``angle``, in direction phi."""
    a, b = axes
    return 1 / np.sqrt(np.cos(phi - angle) ** 2 / a**2 + np.sin(phi - angle) ** 2 / b**2)


def test_ellipses_and_maps_against_linear_algebra_and_brute_force(rng):
    """Velocity ellipse: boundary radius 1 / |diag(1/q'max) B^-1 A u| in every direction u
    (alpha' = 0); force ellipse: 1 / |diag(1/tau_max) J^T [u; 0]|; both with NumPy's solve.
    Maps: the minimum over 4096 directions of the largest feasible magnitude, from the same
    NumPy rates and torques; the speed map is the same in every mode."""
    configs = _configurations(rng, 4, torque_limits=(0.5, 2.0), speed_limits=(0.5, 2.0))
    for robot, pose, q, mode in configs:
        A, B = (np.asarray(m) for m in jaxik.jacobians(robot, q, *pose))
        qmax, tmax = np.asarray(robot.speed_limits), np.asarray(robot.torque_limits)
        q_dot = np.linalg.solve(B, A @ DIRECTIONS.T).T                                  # (N, 3)
        tau = (np.linalg.solve(A, B).T @ DIRECTIONS.T).T
        el = jaxik.ellipses(robot, *pose, mode, limits=True)
        assert bool(el.valid)
        for axes, angle, joint, lim in ((el.velocity_axes, el.velocity_angle, q_dot, qmax),
                                        (el.force_axes, el.force_angle, tau, tmax)):
            expected = 1 / np.linalg.norm(joint / lim, axis=-1)
            assert_close(_radius(np.asarray(axes), float(angle), PHI), expected, atol=0, rtol=1e-12, what="radius")
            assert axes[0] >= axes[1] and -np.pi / 2 < float(angle) <= np.pi / 2
        unit = jaxik.ellipses(robot, *pose, mode)                                      # per unit speed and torque
        assert_close(_radius(np.asarray(unit.velocity_axes), float(unit.velocity_angle), PHI),
                     1 / np.linalg.norm(q_dot, axis=-1), atol=0, rtol=1e-12, what="unit velocity ellipse")
        maps = jaxik.actuator_maps(robot, *pose, mode)
        brute_speed = np.min(qmax / np.abs(q_dot))
        brute_force = np.min(tmax / np.abs(tau))
        for closed, brute in ((float(maps.speed), brute_speed), (float(maps.force), brute_force)):
            assert closed <= brute * (1 + 1e-12) and brute <= closed * (1 + 1e-6), (closed, brute)
        # The box of |q'_i| <= q'max_i contains the ellipse of |diag(1/q'max) q'|_2 <= 1, inside sqrt(3) x it.
        for value, minor in ((maps.speed, el.velocity_axes[1]), (maps.force, el.force_axes[1])):
            assert minor <= value * (1 + 1e-12) and value <= np.sqrt(3) * minor
        every = [float(jaxik.actuator_maps(robot, *pose, m).speed) for m in range(8)]
        assert_close(every, np.full(8, float(maps.speed)), atol=0, rtol=1e-12, what="speed in every mode")


@pytest.mark.slow
def test_actuator_maps_over_a_grid_match_the_pointwise_values_and_ik_validity():
    robot = jaxik.Manipulator.paper().replace(torque_limits=[2.0, 1.0, 1.5], speed_limits=1.5)
    xs, ys = np.linspace(-1.2, 2.2, 7), np.linspace(-1.2, 2.0, 6)
    grid = jaxik.actuator_maps(robot, xs[:, None], ys[None, :], np.pi / 6, 4)
    assert grid.force.shape == (7, 6)
    valid = np.asarray(jaxik.ik(robot, xs[:, None], ys[None, :], np.pi / 6, 4).valid)
    np.testing.assert_array_equal(grid.valid, valid)
    assert 0 < valid.sum() < valid.size
    assert np.all(np.isnan(grid.force[~valid])) and np.all(np.isfinite(grid.force[valid]))
    i, j = np.argwhere(valid)[len(np.argwhere(valid)) // 2]
    point = jaxik.actuator_maps(robot, xs[i], ys[j], np.pi / 6, 4)
    assert_close([grid.force[i, j], grid.speed[i, j]], [point.force, point.speed], atol=0, rtol=1e-14, what="grid")
    # Without limits every actuator counts 1 (speed per unit joint speed).
    bare = jaxik.actuator_maps(jaxik.Manipulator.paper(), xs[i], ys[j], np.pi / 6, 4)
    assert float(bare.speed) * 1.5 == pytest.approx(float(point.speed), rel=1e-14)
    # vmap over designs: torque limits doubled double the force map.
    designs = jaxik.Manipulator.stack([robot, robot.replace(torque_limits=2 * robot.torque_limits)])
    both = jax.vmap(lambda r: jaxik.actuator_maps(r, xs[:, None], ys[None, :], np.pi / 6, 4).force)(designs)
    np.testing.assert_allclose(both[0], grid.force, rtol=1e-14)
    np.testing.assert_allclose(both[1], 2 * grid.force, rtol=1e-14)


@pytest.mark.slow
def test_actuator_usage_on_a_hand_built_line():
    """A line at constant velocity with a constant load: the rates against central differences
    of the IK in time, the torques against NumPy's J^T w, and the masks against those."""
    robot = jaxik.Manipulator.paper().replace(torque_limits=[1.2, 0.8, 1.0], speed_limits=[2.0, 3.0, 4.0])
    mode, v, alpha = 0, np.array([0.6, -0.2, 0.3]), 0.1
    t = np.linspace(0.0, 1.0, 41)
    start = np.array([0.15, 0.45, alpha])
    pose = start + t[:, None] * v                                             # (T, 3)
    pose[-1] = [5.0, 5.0, 0.0]                                                # one unreachable sample
    w = np.array([0.0, -1.0, 0.02])                                           # a weight and a small moment
    use = jaxik.actuator_usage(robot, pose, mode, np.broadcast_to(v, pose.shape), w)
    dt = 1e-6
    sol = jaxik.ik(robot, *np.stack([pose, pose + dt * v, pose - dt * v]).T, mode)   # (T, 3) samples
    ok = np.asarray(sol.valid)[:, 0]
    np.testing.assert_array_equal(use.valid, ok)
    assert not ok[-1] and ok[:-1].all()
    q, qp, qm = np.moveaxis(np.asarray(sol.q)[:-1], 1, 0)
    q_dot = angle_diff(qp, qm) / (2 * dt)
    assert_close(np.asarray(use.q_dot)[:-1], q_dot, atol=1e-6, what="rates")
    tau = np.einsum("tij,i->tj", _numpy_jacobian(robot, q, pose[:-1]), w)
    assert_close(np.asarray(use.torque)[:-1], tau, atol=1e-12, what="torques")
    speed_ratio = np.abs(q_dot) / robot.speed_limits
    torque_ratio = np.abs(tau) / robot.torque_limits
    within = (speed_ratio.max(-1) <= 1) & (torque_ratio.max(-1) <= 1)
    assert 0 < within.sum() < len(within), within                            # the limits bind somewhere
    np.testing.assert_array_equal(np.asarray(use.within)[:-1], within)
    assert not bool(use.within[-1]) and np.all(np.isnan(use.speed_ratio[-1]))
    assert float(use.worst_speed) == pytest.approx(speed_ratio.max(), rel=1e-6)
    assert float(use.worst_torque) == pytest.approx(torque_ratio.max(), rel=1e-12)
    # Only torques; batched paths; the rates of ik_path.
    only = jaxik.actuator_usage(robot, np.stack([pose, pose]), mode, wrench=w)
    assert only.q_dot is None and only.speed_ratio is None and only.worst_speed is None
    assert only.within.shape == (2, 41) and only.worst_torque.shape == (2,)
    path = jaxik.ik_path(robot, pose, mode, np.broadcast_to(v, pose.shape))
    assert_close(np.asarray(use.q_dot)[:-1], np.asarray(path.q_dot)[:-1], atol=1e-12, what="ik_path rates")


def test_bad_input_raises_before_work():
    robot = jaxik.Manipulator.paper()
    pose = np.zeros((4, 3))
    with pytest.raises(ValueError, match="speed_limits"):
        jaxik.actuator_usage(robot, pose, 0, pose_dot=pose)
    with pytest.raises(ValueError, match="torque_limits"):
        jaxik.actuator_usage(robot, pose, 0, wrench=[0, 1, 0])
    with pytest.raises(ValueError, match="pose_dot .speeds., wrench"):
        jaxik.actuator_usage(robot, pose, 0)
    with pytest.raises(ValueError, match="one working mode"):
        jaxik.actuator_usage(robot.replace(torque_limits=1.0), pose, None, wrench=[0, 1, 0])
    with pytest.raises(ValueError, match="shape"):
        jaxik.actuator_usage(robot.replace(speed_limits=1.0), pose, 0, pose_dot=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="wrench"):
        jaxik.joint_torques(robot, [0.1, 0.2, 0.3], 0.5, 0.3, 0.1, [1.0, 2.0])
    with pytest.raises(ValueError, match="broadcast"):
        jaxik.pose_torques(robot, np.zeros(4), 0.3, 0.1, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="float16"):
        jaxik.pose_torques(robot, 0.5, 0.3, 0.1, np.zeros(3, np.float16))
    with pytest.raises(ValueError, match="one working mode"):
        jaxik.actuator_maps(robot, 0.5, 0.3, 0.1, None)
    with pytest.raises(ValueError, match="speed_limits"):
        jaxik.ellipses(robot, 0.5, 0.3, 0.1, 0, limits=True)
    with pytest.raises(TypeError, match="limits"):
        jaxik.ellipses(robot, 0.5, 0.3, 0.1, 0, limits=1)
    with pytest.raises(ValueError, match="mode"):
        jaxik.ellipses(robot, 0.5, 0.3, 0.1, 9)


@pytest.mark.slow
def test_figures_draw_the_ellipses_and_the_maps_with_units():
    from test_figures_layout import _labelled, layout_problems

    robot = jaxik.Manipulator.paper().replace(torque_limits=2.0, speed_limits=[1.0, 1.5, 2.0])
    fig = plot.ellipses(robot, (0.5, 0.3, 0.2), 0, limits=True)
    labels = fig.axes[0].get_legend_handles_labels()[1]
    assert any(s.startswith("velocity: ") and "(length/s)" in s for s in labels), labels
    assert any(s.startswith("force: ") and "(torque/length)" in s for s in labels), labels
    with pytest.raises(ValueError, match="not reachable"):
        plot.ellipses(robot, (5.0, 5.0, 0.0), 0)
    maps = plot.actuator_maps(robot, np.pi / 6, 1, n=21)
    for f in (fig, maps):
        assert layout_problems(f) == []
    for ax in maps.axes:
        missing = [m for m in _labelled(ax) if "length/s" not in m and "torque/length" not in m]
        assert not missing, missing


def test_docstring_examples_run():
    import doctest

    import jaxik._statics

    result = doctest.testmod(jaxik._statics, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0
