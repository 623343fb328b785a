"""Joint offsets applied by every public function that takes or returns actuated angles, and fk's
constraint flags: random non-symmetric robots with offsets and limits."""

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import angle_diff, constructed_configuration

import jaxik

OFFSETS = np.array([0.7, -2.9, 1.3])


def _robots(seed=3):
    """A random non-symmetric robot built around a known configuration, with and without offsets."""
    robot, pose, q_crank, sigma = constructed_configuration(np.random.default_rng(seed))
    return robot, robot.replace(joint_offsets=OFFSETS), pose, q_crank


@pytest.mark.slow
def test_ik_fk_round_trip_and_readings():
    robot, with_off, pose, q_crank = _robots()
    sol = jaxik.ik(with_off, *pose)
    plain = jaxik.ik(robot, *pose)
    ok = np.asarray(sol.valid)
    assert ok.sum() >= 1 and np.array_equal(ok, np.asarray(plain.valid))
    # Readings: the crank angles (independent: the zero-offset robot) less the offsets, wrapped.
    np.testing.assert_allclose(angle_diff(sol.q[ok], np.asarray(plain.q)[ok] - OFFSETS), 0, atol=1e-12)
    assert np.all(np.abs(np.asarray(sol.q)[ok]) <= np.pi)
    dk = jaxik.fk(with_off, sol.q[ok])                                    # (k, 6, 3)
    for k in range(ok.sum()):
        err = np.abs(np.asarray(dk.pose[k]) - pose)
        err[:, 2] = np.abs(angle_diff(np.asarray(dk.pose[k])[:, 2], pose[2]))
        assert np.nanmin(np.max(err, -1)) < 1e-12
    # fk_track from a nearby pose converges onto the pose itself.
    tr = jaxik.fk_track(with_off, sol.q[ok], jnp.broadcast_to(pose + [1e-3, -1e-3, 2e-3], (ok.sum(), 3)))
    assert np.all(np.asarray(tr.converged)) and not np.any(np.asarray(tr.failed))
    np.testing.assert_allclose(tr.pose[:, :2], np.broadcast_to(pose[:2], (ok.sum(), 2)), atol=1e-12)
    np.testing.assert_allclose(angle_diff(tr.pose[:, 2], pose[2]), 0, atol=1e-12)
    np.testing.assert_allclose(jaxik.closure_residual(with_off, sol.q[ok], *pose), 0, atol=1e-12)


def test_jacobians_take_readings():
    robot, with_off, pose, q_crank = _robots(5)
    readings = q_crank - OFFSETS
    for f in (jaxik.jacobians, jaxik.forward_jacobian, jaxik.positioning_error, jaxik.singularity):
        a, b = f(with_off, readings, *pose), f(robot, q_crank, *pose)
        for u, v in zip(*(x if isinstance(x, tuple) else (x,) for x in (a, b)), strict=True):
            np.testing.assert_allclose(u, v, rtol=1e-12, atol=1e-12)
        # and differ from the readings taken as crank angles: the offsets are really applied
        wrong = f(robot, readings, *pose)
        first = lambda x: np.asarray(x[0] if isinstance(x, tuple) else x)
        assert not np.allclose(first(wrong), first(a))


@pytest.mark.slow
def test_paths_round_trip_with_offsets():
    robot, with_off, pose, q_crank = _robots(7)
    m = int(np.flatnonzero(np.asarray(jaxik.ik(robot, *pose).valid))[0])
    t = np.linspace(0, 1, 9)[:, None]
    path = pose + 0.01 * t * np.array([1.0, -0.5, 0.3])
    jp, jp0 = jaxik.ik_path(with_off, path, m, np.ones_like(path)), jaxik.ik_path(robot, path, m, np.ones_like(path))
    assert np.all(np.asarray(jp.valid))
    np.testing.assert_allclose(angle_diff(jp.q, np.asarray(jp0.q) - OFFSETS), 0, atol=1e-12)
    assert np.all(np.abs(np.asarray(jp.q)[0]) <= np.pi)                   # the first sample wrapped
    np.testing.assert_allclose(jp.q_dot, jp0.q_dot, atol=1e-12)           # rates unchanged
    assert np.array_equal(np.asarray(jp.pose), path)                        # carries its pose path
    pp = jaxik.fk_path(with_off, jp.q, path[0])
    assert np.array_equal(np.asarray(pp.q), np.asarray(jp.q))               # carries the readings as given
    assert np.all(np.asarray(pp.converged)) and not np.any(np.asarray(pp.failed))
    np.testing.assert_allclose(pp.pose[..., :2], path[..., :2], atol=1e-12)
    np.testing.assert_allclose(angle_diff(pp.pose[..., 2], path[..., 2]), 0, atol=1e-12)


@pytest.mark.slow
def test_fk_flags_joint_limits_and_keeps_the_pose():
    robot, _, pose, q_crank = _robots(11)
    # Limits on the readings that exclude leg 3's reading only (a 0.2 rad window away from it).
    r = q_crank - OFFSETS
    lim = np.stack([r - 0.1, r + 0.1], -1)
    lim[2] = [r[2] + 0.5, r[2] + 1.0]
    bot = robot.replace(joint_offsets=OFFSETS, joint_limits=lim)
    dk = jaxik.fk(bot, jnp.asarray(r))
    exists = np.all(np.isfinite(np.asarray(dk.pose)), -1)
    assert exists.sum() >= 1 and not np.any(np.asarray(dk.valid))       # every mode violates leg 3's limit
    failed = np.asarray(dk.failed)
    assert np.all(failed[exists] == [0, 0, int(jaxik.Failure.JOINT_LIMIT)]) and np.all(failed[~exists] == 0)
    err = np.max(np.abs(np.asarray(dk.pose)[exists] - pose), -1)
    assert err.min() < 1e-10                                             # the pose is kept, not NaN
    # ik agrees: the same pose is invalid by leg 3's joint limit.
    sol = jaxik.ik(bot, *pose, reasons=True)
    assert not np.any(np.asarray(sol.valid))
    # A leg out of reach has no angle: REACH only, not also JOINT_LIMIT.
    far = jaxik.ik(bot, 50.0, 50.0, 0.0, reasons=True)
    assert np.all(np.asarray(far.failed) == int(jaxik.Failure.REACH))
    # Inside the limits everything is valid again.
    ok = jaxik.fk(robot.replace(joint_offsets=OFFSETS, joint_limits=np.stack([r - 0.1, r + 0.1], -1)), jnp.asarray(r))
    assert np.array_equal(np.asarray(ok.valid), exists) and not np.any(np.asarray(ok.failed))


@pytest.mark.slow
def test_position_returns_readings_and_holds_a_reading():
    with_off = jaxik.Manipulator.paper().replace(joint_offsets=OFFSETS)
    # Joint 1 held at a reading: ik's (checked against the crank angles above) at a pose there.
    # (One rule, one compiled kernel: every method turns the crank angles it finds into
    # readings the same way, after the search.)
    r1 = float(jaxik.ik(with_off, 0.5, 0.3, 0.0, 0).q[0])
    b = jaxik.ik_position(with_off, 0.5, 0.3, method="hold", q1=r1)              # q1 is a reading
    assert bool(b.valid) and jaxik.RULES[int(b.rule)] == "hold"
    np.testing.assert_allclose(angle_diff(b.q[0], r1), 0, atol=1e-12)
    # the readings are those ik gives at the chosen orientation and mode, and they close the
    # loops through the offsets
    np.testing.assert_allclose(angle_diff(b.q, jaxik.ik(with_off, 0.5, 0.3, b.alpha, int(b.mode)).q), 0, atol=1e-12)
    np.testing.assert_allclose(jaxik.closure_residual(with_off, b.q, 0.5, 0.3, b.alpha), 0, atol=1e-12)
    x = jnp.linspace(0.45, 0.5, 4)
    pp = jaxik.position_path(with_off, x, 0.3, float(b.q[0]), int(b.mode))      # q1_start is a reading
    assert np.all(np.asarray(pp.valid)) and np.all(np.asarray(pp.rule) == 2)
    np.testing.assert_allclose(angle_diff(pp.q[:, 0], b.q[0]), 0, atol=1e-12)    # joint 1 held
    np.testing.assert_allclose(jaxik.closure_residual(with_off, pp.q, x, 0.3, pp.alpha), 0, atol=1e-10)
    # 'limits' criterion: distance of the readings to the limits
    lim = np.array([[-3.0, 3.0]] * 3)
    crit = jaxik.CRITERIA["limits"]
    qc = jnp.asarray([[0.1, 2.0, -1.0]])
    d = crit(with_off.replace(joint_limits=lim), qc, 0.5, 0.3, 0.0, 0.0)
    reading = np.asarray(angle_diff(qc[0], OFFSETS))
    assert abs(float(d[0]) + np.min(3.0 - np.abs(reading))) < 1e-12


@pytest.mark.slow
def test_calibrated_robot_carries_its_offsets():
    rng = np.random.default_rng(0)
    truth = jaxik.Manipulator.paper().replace(joint_offsets=[0.02, -0.03, 0.01])
    poses = np.stack([rng.uniform(0.4, 0.6, 30), rng.uniform(0.2, 0.4, 30), rng.uniform(-0.3, 0.3, 30)], -1)
    sol = jaxik.ik(truth, poses[:, 0], poses[:, 1], poses[:, 2], mode=0)
    assert np.all(np.asarray(sol.valid))
    cal = jaxik.calibrate(jaxik.Manipulator.paper(), sol.q, poses, params=("crank", "offsets"))
    np.testing.assert_allclose(cal.offsets, truth.joint_offsets, atol=1e-9)
    np.testing.assert_allclose(cal.robot.joint_offsets, truth.joint_offsets, atol=1e-9)
    assert float(cal.rms) < 1e-10
    # cal.robot alone reproduces the measurements (residuals count the offsets once)
    np.testing.assert_allclose(jaxik.closure_residual(cal.robot, sol.q, *poses.T), 0, atol=1e-9)
    # the robot's own offsets are the default start and kept when not estimated
    kept = jaxik.calibrate(truth, sol.q, poses, params=("crank",))
    np.testing.assert_allclose(kept.robot.joint_offsets, truth.joint_offsets, atol=0)
    assert float(kept.rms) < 1e-10


@pytest.mark.slow
def test_singularity_loci_independent_of_offsets():
    """The loci are geometry: a robot with joint offsets has the same ones (ik's readings are
    turned back into crank angles before the Jacobians)."""
    plain = jaxik.Manipulator.paper()
    shifted = plain.replace(joint_offsets=[0.3, -0.2, 0.1])
    a, b = (jaxik.singularity_loci(r, 0.3, 0, x=(0, 1, 12), y=(0, 1, 12)) for r in (plain, shifted))
    for u, v in zip(a, b, strict=True):
        u, v = np.asarray(u), np.asarray(v)
        if u.dtype.kind == "f":
            np.testing.assert_allclose(u, v, atol=1e-12, rtol=1e-12)
