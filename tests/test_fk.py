import jax
import jax.numpy as jnp
import numpy as np
import pytest
from fk_reference import scan_solutions
from helpers import angle_diff, constructed_configuration, mode_index, random_geometry
from hypothesis import given, settings
from hypothesis import strategies as st

import jaxik

seeds = st.integers(0, 2**32 - 1)


def match(a, b, tol):
    """For each row of a, whether some row of b equals it (alpha compared modulo 2 pi)."""
    if len(b) == 0:
        return np.zeros(len(a), bool)
    d = np.abs(a[:, None, :] - b[None, :, :])
    d[..., 2] = np.abs(angle_diff(a[:, None, 2], b[None, :, 2]))
    return np.any(np.all(d < tol, -1), 1)


def check_against_scan(robot, q):
    dk = jaxik.fk(robot, q)
    found = np.asarray(dk.pose)[np.asarray(dk.valid)]
    ref = scan_solutions(np.asarray(robot.base), np.asarray(robot.crank), np.asarray(robot.coupler),
                         np.asarray(robot.platform), np.asarray(q))
    # Every solution closes every loop ...
    res = np.asarray(jaxik.closure_residual(robot, np.broadcast_to(q, (len(found), 3)), found[:, 0], found[:, 1],
                                            found[:, 2]))
    assert np.all(np.abs(res) <= 1e-10), res
    # ... the scan's roots are all found, and fk has no root the scan does not know.
    assert np.all(match(ref, found, 1e-6)), (ref, found)
    assert np.all(match(found, ref, 1e-6)), (ref, found)
    # Order: by increasing alpha, valid first.
    v = np.asarray(dk.valid)
    assert np.all(v[:v.sum()]) and not np.any(v[v.sum():])
    assert np.all(np.diff(found[:, 2]) > 0)
    return len(found)


@pytest.mark.slow
@settings(max_examples=100)
@given(seeds)
def test_fk_recovers_the_pose_and_matches_an_independent_scan(seed):
    robot, pose, q, sigma = constructed_configuration(np.random.default_rng(seed))
    dk = jaxik.fk(robot, q)
    found = np.asarray(dk.pose)[np.asarray(dk.valid)]
    assert match(pose[None], found, 1e-9)[0], (pose, found)
    check_against_scan(robot, q)


@pytest.mark.slow
def test_random_joint_vectors_and_six_solutions():
    rng = np.random.default_rng(2024)
    counts = []
    for _ in range(200):
        robot = random_geometry(rng)
        q = rng.uniform(-np.pi, np.pi, 3)
        counts.append(check_against_scan(robot, q))
    assert max(counts) >= 4 and min(counts) == 0, counts


@pytest.mark.slow
def test_six_real_assembly_modes():
    """Search random robots until the independent scan finds six solutions; fk must too."""
    rng = np.random.default_rng(6)
    for _ in range(400):
        base = rng.uniform(-1, 1, (3, 2))
        platform = rng.uniform(-0.6, 0.6, (3, 2))
        crank, coupler = rng.uniform(0.2, 0.6, 3), rng.uniform(0.6, 1.4, 3)
        q = rng.uniform(-np.pi, np.pi, 3)
        ref = scan_solutions(base, crank, coupler, platform, q, n=4000)
        if len(ref) == 6:
            robot = jaxik.Manipulator(base=base, crank=crank, coupler=coupler, platform=platform)
            assert check_against_scan(robot, q) == 6
            return
    pytest.fail("no six-solution case found")


@pytest.mark.slow
def test_ik_fk_ik_round_trip():
    rng = np.random.default_rng(3)
    for _ in range(10):
        robot, pose, q, sigma = constructed_configuration(rng)
        m = mode_index(sigma)
        dk = jaxik.fk(robot, q)
        for p in np.asarray(dk.pose)[np.asarray(dk.valid)]:
            back = jaxik.ik(robot, *p)
            # q is a valid IK solution of every assembly mode, in some working mode.
            assert np.any(np.all(np.abs(angle_diff(np.asarray(back.q), q)) < 1e-9, -1))
        k = np.flatnonzero(match(np.asarray(dk.pose), pose[None], 1e-9))[0]
        again = jaxik.ik(robot, *np.asarray(dk.pose)[k], mode=m)
        np.testing.assert_allclose(angle_diff(again.q, q), 0, atol=1e-10)


@pytest.mark.slow
def test_fk_at_alpha_pi_and_batch_shapes():
    robot = jaxik.Manipulator.paper()
    sol = jaxik.ik(robot, 0.5, 0.4, np.pi)
    dk = jaxik.fk(robot, sol.q)                      # (8, 3) -> (8, 6, 3)
    assert dk.pose.shape == (8, 6, 3) and dk.valid.shape == (8, 6)
    for m in range(8):
        found = np.asarray(dk.pose[m])[np.asarray(dk.valid[m])]
        assert match(np.array([[0.5, 0.4, np.pi]]), found, 1e-9)[0]
    assert jaxik.fk(robot, np.zeros((2, 1, 3))).pose.shape == (2, 1, 6, 3)
    with pytest.raises(ValueError, match="shape"):
        jaxik.fk(robot, np.zeros(2))


@pytest.mark.slow
def test_fk_gradient_equals_forward_jacobian():
    rng = np.random.default_rng(8)
    robot, pose, q, sigma = constructed_configuration(rng, min_elbow=0.5)
    dk = jaxik.fk(robot, q)
    k = int(np.flatnonzero(match(np.asarray(dk.pose), pose[None], 1e-9))[0])
    Jq = np.asarray(jax.jacfwd(lambda q: jaxik.fk(robot, q).pose[k])(jnp.asarray(q)))
    J = np.asarray(jaxik.forward_jacobian(robot, q, *pose))
    np.testing.assert_allclose(Jq, J, rtol=1e-8, atol=1e-10)
    Jr = np.asarray(jax.jacrev(lambda q: jaxik.fk(robot, q).pose[k])(jnp.asarray(q)))
    np.testing.assert_allclose(Jr, J, rtol=1e-8, atol=1e-10)
    # Third way: finite differences of fk itself.
    h = 1e-6
    fd = np.stack([(np.asarray(jaxik.fk(robot, q + h * e).pose[k]) - np.asarray(jaxik.fk(robot, q - h * e).pose[k]))
                   / (2 * h) for e in np.eye(3)], -1)
    np.testing.assert_allclose(fd, J, rtol=1e-6, atol=1e-7)
    # Geometry: gradient of x with respect to the crank lengths, against finite differences.
    g = jax.grad(lambda r: jaxik.fk(r, q).pose[k, 0])(robot)
    assert all(np.all(np.isfinite(v)) for v in jax.tree.leaves(g))
    l1 = np.asarray(robot.crank)
    fd_l = []
    for i in range(3):
        dl = np.zeros(3)
        dl[i] = h
        up = jaxik.Manipulator(robot.base, l1 + dl, robot.coupler, robot.platform)
        dn = jaxik.Manipulator(robot.base, l1 - dl, robot.coupler, robot.platform)
        fd_l.append((float(jaxik.fk(up, q).pose[k, 0]) - float(jaxik.fk(dn, q).pose[k, 0])) / (2 * h))
    np.testing.assert_allclose(g.crank, fd_l, rtol=1e-5, atol=1e-8)


def test_fk_track_converges_quadratically_and_reports_failure():
    rng = np.random.default_rng(12)
    robot, pose, q, _ = constructed_configuration(rng, min_elbow=0.5)
    guess = pose + np.array([0.02, -0.015, 0.03])
    res = [float(jaxik.fk_track(robot, q, guess, iters=k).residual) for k in (1, 2, 3, 4)]
    assert res[0] > 1e-6, res
    for r0, r1 in zip(res[:-1], res[1:], strict=True):
        assert r1 <= max(100 * r0**2, 1e-14), res  # quadratic convergence
    assert res[3] < 1e-13
    out = jaxik.fk_track(robot, q, guess)
    assert bool(out.converged)
    np.testing.assert_allclose(angle_diff(out.pose, pose), 0, atol=1e-12)
    bad = jaxik.fk_track(robot, q, pose + np.array([5.0, 5.0, 0.0]), iters=3)
    assert not bool(bad.converged) and np.all(np.isnan(np.asarray(bad.pose)))


def test_near_a_type_two_singularity():
    """On the det A = 0 curve two assembly modes merge (a double root): fk still finds it."""
    robot = jaxik.Manipulator.paper()
    alpha, y = np.pi / 4, 0.35

    def det(x):
        q = jaxik.ik(robot, x, y, alpha, mode=0).q
        return float(np.linalg.det(np.asarray(jaxik.jacobians(robot, q, x, y, alpha)[0])))

    xs = np.linspace(-1.0, 2.0, 601)
    d = np.array([det(x) for x in xs])
    k = np.flatnonzero(np.isfinite(d[:-1]) & (d[:-1] * d[1:] < 0))[0]
    lo, hi = xs[k], xs[k + 1]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if det(mid) * det(lo) > 0 else (lo, mid)
    x = 0.5 * (lo + hi)
    q = np.asarray(jaxik.ik(robot, x, y, alpha, mode=0).q)
    dk = jaxik.fk(robot, q)
    found = np.asarray(dk.pose)[np.asarray(dk.valid)]
    assert match(np.array([[x, y, alpha]]), found, 1e-6)[0], found
    res = np.asarray(jaxik.closure_residual(robot, np.broadcast_to(q, found.shape), *found.T))
    assert np.abs(res).max() <= 1e-10


@pytest.mark.slow
def test_float32_fk_recovers_the_pose():
    robot = jaxik.Manipulator.paper()
    rng = np.random.default_rng(0)
    P = np.stack([rng.uniform(0, 1, 500), rng.uniform(0, 0.8, 500), rng.uniform(-3, 3, 500)], -1).astype(np.float32)
    s = jaxik.ik(robot, P[:, 0], P[:, 1], P[:, 2], mode=0)
    v = np.asarray(s.valid)
    dk = jaxik.fk(robot, np.asarray(s.q)[v])
    assert dk.pose.dtype == jnp.float32
    pose = np.asarray(dk.pose, float)
    d = np.abs(pose - P[v][:, None, :])
    d[..., 2] = np.abs(angle_diff(pose[..., 2], P[v][:, None, 2]))
    err = np.min(np.where(np.asarray(dk.valid), np.max(d, -1), np.inf), -1)
    # Documented float32 accuracy of fk: every pose found to 1e-2, 99% of them to 1e-3 (the
    # rest sit near a type-II singularity, where float32 loses about sqrt(eps) x the conditioning).
    assert np.all(err < 1e-2) and np.mean(err < 1e-3) >= 0.99, np.sort(err)[-5:]


def test_aberth_finds_known_roots_and_stops_early():
    """Polynomials built from known roots (some on the unit circle, a near-double pair, one
    large): every root is found, in fewer iterations than the cap."""
    from jaxik._fk import ABERTH_MAX_ITERS, _aberth
    rng = np.random.default_rng(11)
    n = 64
    on = np.exp(1j * rng.uniform(-np.pi, np.pi, (n, 2)))
    pair = np.exp(1j * rng.uniform(-np.pi, np.pi, (n, 1))) * (1 + np.array([0.0, 1e-4]))
    other = rng.uniform(0.2, 3, (n, 1)) * np.exp(1j * rng.uniform(-np.pi, np.pi, (n, 1)))
    roots = np.concatenate([on, pair, other, 40 * np.exp(1j * rng.uniform(-np.pi, np.pi, (n, 1)))], 1)
    coef = np.stack([np.poly(r)[::-1] for r in roots], 1)                 # (7, n) ascending
    coef = coef / np.max(np.abs(coef), 0)
    zr, zi, iters = _aberth(list(jnp.asarray(coef.real)), list(jnp.asarray(coef.imag)), ABERTH_MAX_ITERS)
    z = (np.asarray(zr) + 1j * np.asarray(zi)).T                           # (n, 6)
    assert int(iters) < ABERTH_MAX_ITERS
    for found, true in zip(z, roots, strict=True):
        d = np.abs(found[:, None] - true[None, :])
        tol = np.where(np.arange(6) == 3, 1e-6, 1e-9) * np.maximum(np.abs(true), 1)
        assert np.all(d.min(0) <= tol), (found, true)                      # every true root is found


def test_solve3_and_sort_against_numpy():
    from jaxik._fk import _sorted_by
    from jaxik._matrix3 import solve3 as _solve3
    rng = np.random.default_rng(4)
    M, r = rng.normal(size=(3, 3, 50)), rng.normal(size=(3, 50))
    v = np.stack(_solve3([[jnp.asarray(M[i, j]) for j in range(3)] for i in range(3)], list(jnp.asarray(r))))
    want = np.linalg.solve(M.transpose(2, 0, 1), r.T[..., None])[..., 0].T
    np.testing.assert_allclose(v, want, rtol=1e-9, atol=1e-12)
    key = rng.integers(0, 4, (6, 200)).astype(float)
    key[key == 3] = np.inf                                                 # ties and infinities
    vals = rng.normal(size=(6, 200))
    out = _sorted_by(jnp.asarray(key), [jnp.asarray(key), jnp.asarray(vals), jnp.asarray(vals > 0)])
    order = np.argsort(key, 0, kind="stable")
    np.testing.assert_array_equal(out[0], np.take_along_axis(key, order, 0))
    np.testing.assert_array_equal(out[1], np.take_along_axis(vals, order, 0))
    np.testing.assert_array_equal(out[2], np.take_along_axis(vals > 0, order, 0))


@pytest.mark.slow
def test_blocks_equal_one_call_and_carry_gradients():
    """Batches larger than a block run block after block (padded): the same modes and poses,
    and the Jacobian through the blocks is J = A^-1 B."""
    from jaxik._fk import _fk
    rng = np.random.default_rng(21)
    robot = jaxik.Manipulator.paper()
    P = np.stack([rng.uniform(0, 1, 11), rng.uniform(0, 0.8, 11), rng.uniform(-3, 3, 11)], -1)
    q = jnp.asarray(np.asarray(jaxik.ik(robot, *P.T, mode=0).q))
    one, blocks = _fk(robot, q, block=64), _fk(robot, q, block=4)
    valid = np.asarray(one.valid)
    np.testing.assert_array_equal(np.asarray(blocks.valid), valid)
    np.testing.assert_allclose(np.asarray(blocks.pose), np.asarray(one.pose), atol=1e-10)
    jac = np.asarray(jax.jacfwd(lambda q: jnp.where(valid[..., None], _fk(robot, q, block=4).pose, 0.0))(q))
    i, k = np.nonzero(valid)
    pose = np.asarray(one.pose)[i, k]
    J = np.asarray(jaxik.forward_jacobian(robot, np.asarray(q)[i], *pose.T))
    np.testing.assert_allclose(jac[i, k, :, i, :], J, rtol=1e-7, atol=1e-9)
    other = np.arange(11)[None, :] != i[:, None]                          # (modes, points)
    assert np.all(jac[i, k].transpose(0, 2, 1, 3)[other] == 0)             # no coupling across points
