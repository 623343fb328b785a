import numpy as np
import pytest
from helpers import angle_diff, assert_close, constructed_configuration, mode_index
from scipy.optimize import least_squares

import jaxik

GROUPS = ("base", "crank", "coupler", "platform")


def perturbed(robot, rng, scale):
    return jaxik.Manipulator(**{g: np.asarray(getattr(robot, g)) + rng.normal(0, scale, np.shape(getattr(robot, g)))
                                for g in GROUPS})


def measurements(true, offsets, rng, n, centre, spread, mode):
    """n reachable poses near centre and the encoder readings q_true - offsets there. The tests
    take n = 40: calibrate compiles once per measurement count and parameter set."""
    P = centre + rng.uniform(-1, 1, (20 * n, 3)) * spread
    sol = jaxik.ik(true, *P.T, mode=mode)
    v = np.asarray(sol.valid)
    assert v.sum() >= n
    return np.asarray(sol.q)[v][:n] - offsets, P[v][:n]


def closure_numpy(theta, q, pose):
    """The loop-closure residuals written out in NumPy (parameters in calibrate's order)."""
    B, l1, l2, p, off = theta[:6].reshape(3, 2), theta[6:9], theta[9:12], theta[12:18].reshape(3, 2), theta[18:]
    c, s = np.cos(pose[:, 2:3]), np.sin(pose[:, 2:3])
    a = np.stack([pose[:, :1] + c * p[:, 0] - s * p[:, 1], pose[:, 1:2] + s * p[:, 0] + c * p[:, 1]], -1)
    A = B + l1[:, None] * np.stack([np.cos(q + off), np.sin(q + off)], -1)
    return (np.linalg.norm(a - A, axis=-1) - l2).ravel()


def flat(robot, offsets):
    return np.concatenate([np.ravel(getattr(robot, g)) for g in GROUPS] + [np.ravel(offsets)])


@pytest.mark.slow
def test_recovers_a_random_geometry_without_noise(rng):
    cases = [(jaxik.Manipulator.paper(), np.array([0.5, 0.35, 0.0]), np.array([0.3, 0.25, 0.6]), 0)]
    robot, pose0, _, sigma = constructed_configuration(rng, min_elbow=0.6)
    cases.append((robot, pose0, np.array([0.05, 0.05, 0.15]), mode_index(sigma)))
    for true, centre, spread, mode in cases:
        offsets = rng.normal(0, 0.02, 3)
        q, P = measurements(true, offsets, rng, 40, centre, spread, mode)
        nominal = perturbed(true, rng, 0.01)
        c = jaxik.calibrate(nominal, q, P)
        assert c.converged and c.rank == 21
        assert_close(flat(c.robot, c.offsets), flat(true, offsets), 1e-10, what="parameters")
        assert float(c.rms) < 1e-13
        assert_close(c.residuals, np.zeros((40, 3)), 1e-12)


@pytest.mark.slow
def test_noise_statistics_and_an_independent_solver(rng):
    true = jaxik.Manipulator.paper()
    offsets = rng.normal(0, 0.02, 3)
    q, P = measurements(true, offsets, rng, 40, np.array([0.5, 0.35, 0.0]), np.array([0.3, 0.25, 0.6]), 0)
    sigma = 1e-4
    P = P + rng.normal(0, sigma, P.shape)
    nominal = perturbed(true, rng, 0.01)
    c = jaxik.calibrate(nominal, q, P)
    assert c.converged and c.rank == 21
    est, std = flat(c.robot, c.offsets), np.concatenate([np.ravel(c.std[g]) for g in GROUPS + ("offsets",)])
    z = (est - flat(true, offsets)) / std
    assert np.all(np.abs(z) < 5), z
    assert 0.2 < np.mean(z**2) < 3, np.mean(z**2)
    assert 0.3 * sigma < float(c.rms) < 3 * sigma
    # SciPy's trust-region least squares on the NumPy residuals reaches the same minimum.
    ref = least_squares(closure_numpy, flat(nominal, np.zeros(3)), args=(q, P), xtol=1e-15, ftol=1e-15, gtol=1e-15)
    assert_close(est, ref.x, 1e-3 * std.min(), what="vs scipy")
    assert_close(c.residuals.ravel(), closure_numpy(est, q, P), 1e-14, what="residuals")


@pytest.mark.slow
def test_one_orientation_leaves_base_and_platform_points_undetermined(rng):
    true = jaxik.Manipulator.paper()
    q, P = measurements(true, np.zeros(3), rng, 40, np.array([0.5, 0.35, 0.2]), np.array([0.3, 0.25, 0.0]), 0)
    c = jaxik.calibrate(perturbed(true, rng, 0.01), q, P)
    # B_i + d and p_i + R^T d give the same residuals: 2 directions per leg.
    assert c.rank == 15
    sv = np.asarray(c.singular_values)
    assert sv[14] > 1e6 * sv[15]
    assert all(np.all(np.isnan(v)) for v in c.std.values())
    # The loops still close: the data are explained.
    assert float(c.rms) < 1e-12


@pytest.mark.slow
def test_a_subset_of_the_parameters(rng):
    true = jaxik.Manipulator.paper()
    offsets = np.array([0.01, -0.02, 0.015])
    q, P = measurements(true, offsets, rng, 40, np.array([0.5, 0.35, 0.0]), np.array([0.3, 0.25, 0.6]), 0)
    c = jaxik.calibrate(true, q, P, params=("offsets",))
    assert_close(c.offsets, offsets, 1e-13)
    assert set(c.std) == {"offsets"}
    for g in GROUPS:
        assert np.array_equal(np.asarray(getattr(c.robot, g)), np.asarray(getattr(true, g)))
    # Lengths only, offsets given.
    wrong = jaxik.Manipulator(base=true.base, crank=true.crank * 1.01, coupler=true.coupler * 0.99,
                              platform=true.platform)
    c = jaxik.calibrate(wrong, q, P, params=("crank", "coupler"), offsets=offsets)
    assert_close(c.robot.crank, true.crank, 1e-12)
    assert_close(c.robot.coupler, true.coupler, 1e-12)
    assert_close(c.offsets, offsets, 0)


def test_bad_input():
    robot = jaxik.Manipulator.paper()
    q, P = np.zeros((10, 3)), np.zeros((10, 3))
    with pytest.raises(ValueError, match="params"):
        jaxik.calibrate(robot, q, P, params=("length",))
    with pytest.raises(ValueError, match="params"):
        jaxik.calibrate(robot, q, P, params=())
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        jaxik.calibrate(robot, q, np.zeros((10, 4)))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        jaxik.calibrate(robot, q, P[:9])
    with pytest.raises(ValueError, match="equations"):
        jaxik.calibrate(robot, q[:6], P[:6, :2])                       # 18 equations, 20 + 6 unknowns
    with pytest.raises(ValueError, match="finite"):
        jaxik.calibrate(robot, np.full((10, 3), np.nan), P)
    with pytest.raises(ValueError, match="equations"):
        jaxik.calibrate(robot, q[:5], P[:5])
    with pytest.raises(ValueError, match="offsets"):
        jaxik.calibrate(robot, q, P, offsets=[0.0, 1.0])
    with pytest.raises(ValueError, match="max_iters"):
        jaxik.calibrate(robot, q, P, max_iters=0)
    with pytest.raises(TypeError, match="Manipulator"):
        jaxik.calibrate(None, q, P)


def test_float32(rng):
    true = jaxik.Manipulator.paper()
    offsets = np.array([0.01, -0.02, 0.015])
    q, P = measurements(true, offsets, rng, 40, np.array([0.5, 0.35, 0.0]), np.array([0.3, 0.25, 0.6]), 0)
    c = jaxik.calibrate(perturbed(true, rng, 0.01), q.astype(np.float32), P.astype(np.float32))
    assert c.offsets.dtype == np.float32 and c.converged and c.rank == 21
    assert_close(flat(c.robot, c.offsets), flat(true, offsets), 1e-4, what="float32 parameters")


@pytest.mark.slow
def test_positions_only(rng):
    """A tracker on S and no orientation: the orientations are estimated with the geometry."""
    nominal = jaxik.Manipulator.paper()
    # The platform frame's gauge: point 1 keeps its direction (here along -x), its distance varies.
    true = perturbed(nominal, rng, 0.01)
    p = np.asarray(true.platform).copy()
    p[0] = np.asarray(nominal.platform)[0] * (1 + 0.004 / 0.3)
    true = jaxik.Manipulator(base=true.base, crank=true.crank, coupler=true.coupler, platform=p)
    offsets = rng.normal(0, 0.02, 3)
    q, P = measurements(true, offsets, rng, 40, np.array([0.5, 0.35, 0.0]), np.array([0.3, 0.25, 0.6]), 0)
    c = jaxik.calibrate(nominal, q, P[:, :2])
    assert c.converged and c.rank == 20 + 40
    assert_close(flat(c.robot, c.offsets), flat(true, offsets), 1e-10, what="parameters")
    assert_close(angle_diff(c.alpha, P[:, 2]), np.zeros(40), 1e-10, what="orientations")
    assert c.std["alpha"].shape == (40,)
    p1, p1_nominal = np.asarray(c.robot.platform)[0], np.asarray(nominal.platform)[0]
    assert abs(p1[0] * p1_nominal[1] - p1[1] * p1_nominal[0]) < 1e-16        # the same direction
    # With the platform known, no gauge: every group else, from noisy positions.
    Pn = P[:, :2] + rng.normal(0, 1e-5, (40, 2))
    c = jaxik.calibrate(true, q, Pn, params=("base", "crank", "coupler", "offsets"))
    assert c.rank == 15 + 40
    est = np.concatenate([np.ravel(getattr(c.robot, g)) for g in ("base", "crank", "coupler")] + [c.offsets])
    ref = np.concatenate([np.ravel(getattr(true, g)) for g in ("base", "crank", "coupler")] + [offsets])
    std = np.concatenate([np.ravel(c.std[g]) for g in ("base", "crank", "coupler", "offsets")])
    assert np.all(np.abs(est - ref) < 5 * std)


@pytest.mark.slow
def test_positions_only_from_a_far_nominal_design():
    """5% off (platform points by a sixth of its radius): some orientations start in another
    assembly mode's basin and are started again from the estimate."""
    rng = np.random.default_rng(3)
    true = perturbed(jaxik.Manipulator.paper(), rng, 0.01)
    offsets = rng.normal(0, 0.02, 3)
    q, P = measurements(true, offsets, rng, 40, np.array([0.5, 0.35, 0.0]), np.array([0.3, 0.25, 0.6]), 0)
    c = jaxik.calibrate(perturbed(true, rng, 0.05), q, P[:, :2])
    assert c.converged and float(c.rms) < 1e-12
    # What the frame's gauge leaves unchanged: base, lengths, offsets, the platform's shape.
    shape = lambda p: np.linalg.norm(np.asarray(p)[:, None] - np.asarray(p)[None], axis=-1)
    for g in ("base", "crank", "coupler"):
        assert_close(getattr(c.robot, g), getattr(true, g), 1e-10, what=g)
    assert_close(c.offsets, offsets, 1e-10)
    assert_close(shape(c.robot.platform), shape(true.platform), 1e-10)
    assert_close(np.linalg.norm(c.robot.platform, axis=1), np.linalg.norm(true.platform, axis=1), 1e-10)


def test_calibration_problems_name_each_implausible_change(rng):
    """A fit of exact data is plausible; each change made to it by hand is named, with the
    factor or percentage worked out by hand (paper robot: unit crank, coupler and base side)."""
    nominal = jaxik.Manipulator.paper()
    q, P = measurements(nominal, np.zeros(3), rng, 40, np.array([0.5, 0.35, 0.0]), np.array([0.3, 0.25, 0.6]), 0)
    cal = jaxik.calibrate(nominal, q, P)
    assert cal.converged and jaxik.calibration_problems(nominal, cal, q, P) == ()
    robot = cal.robot
    base = np.asarray(nominal.base, float).copy()
    base[1] = base[0] + [1e-4, 0.0]        # side 1-2 from 1 to 1e-4: a factor of 1e4; sides 2-3, 3-1 ~1
    cases = [(cal._replace(robot=robot.replace(crank=[1.0, 3.0, 1.0])), ["crank lengths off the nominal by a "
                                                                          "factor of 3"]),
             (cal._replace(robot=robot.replace(coupler=[1.0, 1.0, 0.4])), ["coupler lengths off the nominal by a "
                                                                           "factor of 2.5"]),
             (cal._replace(robot=robot.replace(platform=np.asarray(nominal.platform) / 4)),
              ["platform sides off the nominal by a factor of 4"]),
             (cal._replace(robot=robot.replace(base=base)), ["base sides off the nominal by a factor of 1e+04",
                                                             "base points coincide"]),
             (cal._replace(rms=np.float64(0.05)), ["rms residual 0.05, 5% of the mean link length"]),
             (cal._replace(converged=False, iterations=50), ["not converged after 50 iterations"])]
    for bad, want in cases:
        assert list(jaxik.calibration_problems(nominal, bad, q, P)) == want
    # Angles beyond a turn suggest degrees, only where something is wrong.
    deg = np.degrees(q)
    assert jaxik.calibration_problems(nominal, cal, deg, P) == ()
    got = jaxik.calibration_problems(nominal, cal._replace(converged=False), deg, P)
    top = np.max(np.abs(np.concatenate([deg.ravel(), P[:, 2]])))
    assert got[-1] == f"angles up to {top:.4g} read: degrees? angles are radians"
