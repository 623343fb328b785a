import jax
import jax.numpy as jnp
import mpmath
import numpy as np
import pytest
from helpers import angle_diff, assert_close, constructed_configuration, mode_index, random_geometry
from hypothesis import given
from hypothesis import strategies as st
from jax.test_util import check_grads

import jaxik

seeds = st.integers(0, 2**32 - 1)


def independent_leg_distances(robot, x, y, alpha):
    """|a_i - B_i| in numpy, from the definitions (not from jaxik's kernel)."""
    B, p = np.asarray(robot.base), np.asarray(robot.platform)
    x, y, alpha = np.broadcast_arrays(x, y, alpha)
    c, s = np.cos(alpha)[..., None], np.sin(alpha)[..., None]
    ax = x[..., None] + c * p[:, 0] - s * p[:, 1]
    ay = y[..., None] + s * p[:, 0] + c * p[:, 1]
    return np.hypot(ax - B[:, 0], ay - B[:, 1])


@pytest.mark.slow
@given(seeds)
def test_constructed_configuration_is_recovered_in_its_mode(seed):
    robot, (x, y, alpha), q, sigma = constructed_configuration(np.random.default_rng(seed))
    sol = jaxik.ik(robot, x, y, alpha)
    assert sol.valid.all()  # reach does not depend on the elbow signs
    m = mode_index(sigma)
    assert_close(angle_diff(sol.q[m], q), np.zeros(3), atol=1e-11, what="recovered q")
    one = jaxik.ik(robot, x, y, alpha, mode=m)
    assert_close(one.q, sol.q[m], atol=0, what="mode=m equals row m")
    assert_close(jaxik.ik(robot, x, y, alpha, mode=tuple(sigma)).q, sol.q[m], atol=0)


@pytest.mark.slow
@given(seeds)
def test_every_valid_mode_closes_and_has_its_sign(seed):
    rng = np.random.default_rng(seed)
    robot = random_geometry(rng)
    n = 200
    x, y = rng.uniform(-2.5, 2.5, n), rng.uniform(-2.5, 2.5, n)
    alpha = rng.uniform(-np.pi, np.pi, n)
    sol = jaxik.ik(robot, x, y, alpha, elbow=True)
    q, valid = np.asarray(sol.q), np.asarray(sol.valid)
    np.testing.assert_allclose(jaxik.ik(robot, x, y, alpha).q, q, rtol=0, atol=1e-14)  # same q without elbows
    # Reach predicted independently; skip the few poses within 1e-9 of a reach boundary.
    r = independent_leg_distances(robot, x, y, alpha)
    l1, l2 = np.asarray(robot.crank), np.asarray(robot.coupler)
    lo, hi = np.abs(l1 - l2), l1 + l2
    inside = np.all((r >= lo) & (r <= hi), axis=-1)
    clear = np.all((np.abs(r - lo) > 1e-9) & (np.abs(r - hi) > 1e-9), axis=-1)
    assert np.array_equal(valid[clear], np.repeat(inside[clear, None], 8, axis=1))
    assert np.all(np.isnan(q[~valid])) and np.all(np.isfinite(q[valid]))
    assert np.all((q[valid] > -np.pi) & (q[valid] <= np.pi))
    # Loop closure and the mode sign, checked from the points themselves.
    xb, yb, ab = (np.repeat(v[:, None], 8, 1) for v in (x, y, alpha))
    res = np.asarray(jaxik.closure_residual(robot, sol.q, xb, yb, ab))
    assert np.all(np.abs(res[valid]) <= 1e-12)
    A = np.asarray(jaxik.elbows(robot, sol.q))
    a = np.asarray(jaxik.platform_vertices(robot, xb, yb, ab))
    crank, coupler = A - np.asarray(robot.base), a - A
    cross = crank[..., 0] * coupler[..., 1] - crank[..., 1] * coupler[..., 0]
    signs = np.broadcast_to(jaxik.MODES, cross.shape)
    strict = valid[..., None] & (np.abs(cross) > 1e-9)
    assert strict.any() or not valid.any()
    assert np.array_equal(np.sign(cross[strict]), signs[strict])
    # Passive elbow angle: the coupler's direction minus the crank's.
    rel = angle_diff(np.arctan2(coupler[..., 1], coupler[..., 0]), np.asarray(sol.q))
    assert_close(angle_diff(np.asarray(sol.elbow)[valid], rel[valid]), np.zeros_like(rel[valid]), atol=1e-10)
    # Margin: min distance to the reach bounds (signed), from the independent distances.
    assert_close(sol.margin, np.minimum(r - lo, hi - r), atol=1e-12, what="margin")


def test_mpmath_reference():
    """The conventions' formula (atan2 - sigma arccos) at 40 digits, on non-symmetric robots."""
    mpmath.mp.dps = 40
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(6):
        robot, pose, _, _ = constructed_configuration(rng)
        B, p = np.asarray(robot.base), np.asarray(robot.platform)
        l1, l2 = np.asarray(robot.crank), np.asarray(robot.coupler)
        x, y, al = (mpmath.mpf(float(v)) for v in pose)
        sol = jaxik.ik(robot, *pose)
        for m, sig in enumerate(jaxik.MODES):
            for i in range(3):
                ax = x + mpmath.cos(al) * p[i, 0] - mpmath.sin(al) * p[i, 1] - B[i, 0]
                ay = y + mpmath.sin(al) * p[i, 0] + mpmath.cos(al) * p[i, 1] - B[i, 1]
                rr = mpmath.sqrt(ax**2 + ay**2)
                c = (mpmath.mpf(l1[i]) ** 2 - mpmath.mpf(l2[i]) ** 2 + rr**2) / (2 * l1[i] * rr)
                ref = mpmath.atan2(ay, ax) - int(sig[i]) * mpmath.acos(c)
                assert abs(angle_diff(float(sol.q[m, i]), float(ref))) < 1e-12
                checked += 1
    assert checked == 6 * 8 * 3


def test_paper_robot_default_pose_against_mpmath():
    robot = jaxik.Manipulator.paper()
    mpmath.mp.dps = 40
    x, y, al = mpmath.mpf("0.5"), mpmath.mpf("0.3"), mpmath.pi / 4
    sol = jaxik.ik(robot, 0.5, 0.3, np.pi / 4)
    l3 = mpmath.mpf("0.3")
    s3 = mpmath.sqrt(3)
    bases = [(0, 0), (1, 0), (mpmath.mpf(1) / 2, s3 / 2)]
    phis = [mpmath.pi, -mpmath.pi / 3, mpmath.pi / 3]
    for i in range(3):
        ax = x + l3 * mpmath.cos(al + phis[i]) - bases[i][0]
        ay = y + l3 * mpmath.sin(al + phis[i]) - bases[i][1]
        rr = mpmath.sqrt(ax**2 + ay**2)
        ref = mpmath.atan2(ay, ax) - mpmath.acos(rr / 2)  # l1 = l2 = 1: (l1^2-l2^2+r^2)/(2 l1 r) = r/2
        assert abs(angle_diff(float(sol.q[0, i]), float(ref))) < 1e-13


@pytest.mark.slow
@pytest.mark.parametrize("shape", [(), (1,), (3, 1, 2)])
def test_batch_shapes(shape, rng):
    robot = jaxik.Manipulator.paper()
    x, y = rng.uniform(0, 1, shape), rng.uniform(0, 1, shape)
    sol = jaxik.ik(robot, x, y, 0.3, elbow=True)
    assert sol.q.shape == shape + (8, 3) and sol.valid.shape == shape + (8,)
    assert sol.elbow.shape == shape + (8, 3) and sol.margin.shape == shape + (3,)
    assert jaxik.ik(robot, x, y, 0.3).elbow is None
    one = jaxik.ik(robot, x, y, 0.3, mode=5, elbow=True)
    assert one.q.shape == shape + (3,) and one.valid.shape == shape and one.elbow.shape == shape + (3,)
    # Results agree across shapes to rounding (XLA may vectorise each shape differently).
    same = lambda a, b: np.testing.assert_allclose(a, b, rtol=0, atol=4e-15)
    same(one.elbow, np.asarray(sol.elbow)[..., 5, :])
    flat = jaxik.ik(robot, np.ravel(x), np.ravel(y), np.full(np.size(x), 0.3))
    same(np.asarray(sol.q).reshape(-1, 8, 3), flat.q)


def test_grid_broadcasting():
    robot = jaxik.Manipulator.paper()
    xs, ys, al = np.linspace(-1.5, 2.5, 7), np.linspace(-1.5, 2.5, 5), np.array([0.1, 0.7])
    grid = jaxik.ik(robot, xs[:, None, None], ys[None, :, None], al)
    assert grid.q.shape == (7, 5, 2, 8, 3)
    X, Y, AL = np.meshgrid(xs, ys, al, indexing="ij")
    full = jaxik.ik(robot, X, Y, AL)
    np.testing.assert_array_equal(grid.q, full.q)
    np.testing.assert_array_equal(grid.valid, full.valid)
    assert 0 < grid.valid.mean() < 1


def test_float32_accuracy_and_dtype(rng):
    robot = jaxik.Manipulator.paper()
    x = rng.uniform(-0.3, 1.3, 2000).astype(np.float32)
    y = rng.uniform(-0.3, 1.3, 2000).astype(np.float32)
    a = rng.uniform(-np.pi, np.pi, 2000).astype(np.float32)
    sol = jaxik.ik(robot, x, y, a)
    assert sol.q.dtype == jnp.float32 and sol.margin.dtype == jnp.float32
    sol64 = jaxik.ik(robot, x.astype(float), y.astype(float), a.astype(float))
    assert sol.valid.any()
    res = jaxik.closure_residual(robot, np.asarray(sol.q, float), *(np.repeat(v.astype(float)[:, None], 8, 1)
                                                                   for v in (x, y, a)))
    valid = np.asarray(sol.valid)
    # Documented float32 accuracy: loops close within 1e-5 length units (unit-size robot).
    assert np.nanmax(np.abs(np.asarray(res)[valid])) < 1e-5
    both = valid & np.asarray(sol64.valid)
    assert both.mean() > 0.99 * valid.mean()


def test_default_config_without_x64_is_float32():
    import subprocess
    import sys

    code = ("import jaxik, numpy as np; r = jaxik.Manipulator.paper(); s = jaxik.ik(r, 0.5, 0.3, 0.2);"
            "print(s.q.dtype, bool(s.valid.all()), float(np.abs(jaxik.closure_residual(r, s.q, 0.5, 0.3, 0.2)).max()))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out[0] == "float32" and out[1] == "True" and float(out[2]) < 1e-5


def reachable_pose(seed):
    return constructed_configuration(np.random.default_rng(seed), min_elbow=0.7)  # well inside the reach


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_check_grads_pose_and_geometry(seed):
    robot, (x, y, alpha), _, _ = reachable_pose(seed)
    check_grads(lambda x, y, a: jaxik.ik(robot, x, y, a).q, (x, y, alpha), order=1, modes=("fwd", "rev"))
    check_grads(lambda r: jaxik.ik(r, x, y, alpha).q, (robot,), order=1, modes=("fwd", "rev"))
    check_grads(lambda r: jaxik.ik(r, x, y, alpha, elbow=True).elbow, (robot,), order=1, modes=("fwd", "rev"))
    check_grads(lambda q, r: jaxik.closure_residual(r, q, x, y, alpha), (jnp.array([0.1, 0.2, 0.3]), robot),
                order=1, modes=("fwd", "rev"))


@pytest.mark.slow
def test_second_order_gradients_paper_robot():
    robot = jaxik.Manipulator.paper()
    check_grads(lambda x, y, a: jaxik.ik(robot, x, y, a).q, (0.5, 0.3, 0.4), order=2, modes=("fwd", "rev"))


@pytest.mark.parametrize("elbow", [0.0, np.pi])
def test_finite_gradient_at_stretched_and_folded_leg(elbow):
    rng = np.random.default_rng(11)
    robot, pose, q, sigma = constructed_configuration(rng)
    # Rebuild leg 0 with the coupler aligned with the crank (stretched) or folded back.
    S, alpha = pose[:2], pose[2]
    R = np.array([[np.cos(alpha), -np.sin(alpha)], [np.sin(alpha), np.cos(alpha)]])
    a0 = S + R @ np.asarray(robot.platform)[0]
    l1, l2 = np.asarray(robot.crank).copy(), np.asarray(robot.coupler).copy()
    l2[0] = l1[0] * 0.7
    base = np.asarray(robot.base).copy()
    base[0] = a0 - (l1[0] + l2[0] * np.cos(elbow)) * np.array([np.cos(q[0]), np.sin(q[0])])
    robot = jaxik.Manipulator(base=base, crank=l1, coupler=l2, platform=robot.platform)
    sol = jaxik.ik(robot, *pose)
    assert sol.valid.all(), "a pose within rounding of the reach boundary is reachable"
    assert abs(float(sol.margin[0])) < 1e-12
    assert_close(angle_diff(sol.q[mode_index(sigma), 0], q[0]), 0.0, atol=1e-7)
    loss = lambda r, x, y, a: jnp.sum(jnp.sin(jaxik.ik(r, x, y, a).q))
    grads = jax.grad(loss, argnums=(0, 1, 2, 3))(robot, *pose)
    for g in jax.tree.leaves(grads):
        assert np.all(np.isfinite(g))


@pytest.mark.slow
def test_no_nan_gradient_leaks_from_invalid_points():
    robot = jaxik.Manipulator.paper()
    x = jnp.array([0.5, 5.0, 0.4, -3.0, 0.5 + 1e-300])
    y = jnp.array([0.3, 5.0, 0.2, 0.0, 0.3])

    def loss(r, x, y):
        sol = jaxik.ik(r, x, y, 0.2)
        return jnp.sum(jnp.where(sol.valid[..., None], sol.q, 0.0) ** 2) + jnp.sum(sol.margin)

    sol = jaxik.ik(robot, x, y, 0.2)
    assert list(np.asarray(sol.valid[:, 0])) == [True, False, True, False, True]
    g_r, g_x, g_y = jax.grad(loss, argnums=(0, 1, 2))(robot, x, y)
    for g in jax.tree.leaves((g_r, g_x, g_y)):
        assert np.all(np.isfinite(g))
    assert np.all(np.asarray(g_x)[[0, 2]] != 0)


def test_vmap_over_designs(rng):
    robots = [random_geometry(rng) for _ in range(3)]
    x, y, a = rng.uniform(-1, 1, 50), rng.uniform(-1, 1, 50), rng.uniform(-3, 3, 50)
    batched = jax.vmap(lambda r: jaxik.ik(r, x, y, a).q)(jaxik.Manipulator.stack(robots))
    assert batched.shape == (3, 50, 8, 3)
    for k, r in enumerate(robots):
        np.testing.assert_allclose(batched[k], jaxik.ik(r, x, y, a).q, rtol=0, atol=1e-14)


def test_jit_of_user_function_and_no_recompilation():
    robot = jaxik.Manipulator.paper()
    from jaxik import _ik

    jaxik.ik(robot, np.zeros(10), np.zeros(10), np.zeros(10))
    before = _ik._ik._cache_size()
    for k in range(3):
        jaxik.ik(robot, np.full(10, 0.1 * k), np.zeros(10), np.zeros(10))
    jaxik.ik(jaxik.Manipulator.symmetric(crank=1.2), np.zeros(10), np.zeros(10), np.zeros(10))
    assert _ik._ik._cache_size() == before
    f = jax.jit(lambda r, x: jaxik.ik(r, x, 0.3, 0.1).q)
    np.testing.assert_array_equal(f(robot, 0.5), jaxik.ik(robot, 0.5, 0.3, 0.1).q)


def test_joint_limits_mask_modes():
    free = jaxik.Manipulator.paper()
    lim = np.array([[-1.0, 1.0], [2.0, 4.0], [-np.pi, np.pi]])  # leg 2's interval crosses pi
    robot = jaxik.Manipulator.symmetric(joint_limits=lim)
    rng = np.random.default_rng(3)
    x, y, a = rng.uniform(0, 1, 300), rng.uniform(0, 1, 300), rng.uniform(-3, 3, 300)
    q_free, v_free = np.asarray(jaxik.ik(free, x, y, a).q), np.asarray(jaxik.ik(free, x, y, a).valid)
    sol = jaxik.ik(robot, x, y, a)
    q2 = np.mod(q_free[..., 1] - 2.0, 2 * np.pi) + 2.0  # leg 2 angle expressed in [2, 2 + 2 pi)
    expect = v_free & (np.abs(q_free[..., 0]) <= 1.0) & (q2 <= 4.0)
    np.testing.assert_array_equal(sol.valid, expect)
    assert 0 < expect.mean() < v_free.mean()


@pytest.mark.parametrize("bad, msg", [
    (dict(mode=8), "mode"), (dict(mode=(1, 0, 1)), "sign"), (dict(mode="up"), "mode"), (dict(mode=True), "mode"),
])
def test_bad_mode(bad, msg):
    with pytest.raises(ValueError, match=msg):
        jaxik.ik(jaxik.Manipulator.paper(), 0.5, 0.3, 0.1, **bad)


def test_bad_pose_shapes_and_robot():
    with pytest.raises(ValueError, match="broadcast"):
        jaxik.ik(jaxik.Manipulator.paper(), np.zeros(3), np.zeros(4), 0.0)
    with pytest.raises(TypeError, match="Manipulator"):
        jaxik.ik("paper", 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="q must have shape"):
        jaxik.closure_residual(jaxik.Manipulator.paper(), np.zeros(2), 0.0, 0.0, 0.0)


def test_nan_in_nan_out():
    robot = jaxik.Manipulator.paper()
    res = np.asarray(jaxik.closure_residual(robot, np.full(3, np.nan), 0.5, 0.3, 0.1))
    assert np.all(np.isnan(res)), "a NaN configuration must not look like a residual of -l2"
    q = np.where(np.arange(3000)[:, None] % 2 == 0, np.nan, 0.2).repeat(3, 1)  # a batch, as XLA fuses it
    res = np.asarray(jaxik.closure_residual(robot, q, 0.5, 0.3, 0.1))
    assert np.all(np.isnan(res[::2])) and np.all(np.isfinite(res[1::2]))
    sol = jaxik.ik(robot, np.nan, 0.3, 0.1)
    assert not np.any(sol.valid) and np.all(np.isnan(sol.q)) and np.all(np.isnan(sol.margin))
    dk = jaxik.fk(robot, np.array([np.nan, 0.0, 0.0]))
    assert not np.any(dk.valid)


def test_large_orientations_take_the_exact_branch_and_still_close():
    """|alpha| beyond the fast reduction's limit sends the batch to XLA's sin/cos: same answers."""
    robot = jaxik.Manipulator.paper()
    rng = np.random.default_rng(7)
    x, y, alpha = rng.uniform(0.2, 0.8, 50), rng.uniform(0.2, 0.8, 50), rng.uniform(-1, 1, 50)
    big = alpha + 2 * np.pi * 10**6  # |alpha| ~ 6.3e6 > SINCOS_LIMIT
    for a in (alpha, big):
        sol = jaxik.ik(robot, x, y, a)
        q, v = np.asarray(sol.q), np.asarray(sol.valid)
        assert v.any()
        res = np.asarray(jaxik.closure_residual(robot, q, *(np.repeat(w[:, None], 8, 1) for w in (x, y, a))))
        assert np.abs(res[v]).max() <= 1e-12
    # alpha + 2 pi k differs from alpha by the rounding of the big float (ulp 1e-9).
    small, large = jaxik.ik(robot, x, y, alpha), jaxik.ik(robot, x, y, big)
    np.testing.assert_array_equal(small.valid, large.valid)
    assert np.nanmax(np.abs(angle_diff(np.asarray(small.q), np.asarray(large.q)))) < 1e-7
