import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import angle_diff, assert_close, constructed_configuration, mode_index, random_geometry
from hypothesis import given
from hypothesis import strategies as st

import jaxik

seeds = st.integers(0, 2**32 - 1)


def well_conditioned(seed):
    rng = np.random.default_rng(seed)
    while True:
        robot, pose, q, sigma = constructed_configuration(rng, min_elbow=0.5)
        A, B = jaxik.jacobians(robot, q, *pose)
        if abs(np.linalg.det(A)) > 1e-2:
            return robot, pose, q, sigma


@given(seeds)
def test_formula_matches_autodiff_of_closure(seed):
    robot, pose, q, _ = well_conditioned(seed)
    A, B = (np.asarray(m) for m in jaxik.jacobians(robot, q, *pose))
    F = lambda q, p: jaxik.closure_residual(robot, q, p[0], p[1], p[2])
    dF_dq = np.asarray(jax.jacfwd(F, 0)(jnp.asarray(q), jnp.asarray(pose)))
    dF_dp = np.asarray(jax.jacfwd(F, 1)(jnp.asarray(q), jnp.asarray(pose)))
    l2 = np.asarray(robot.coupler)[:, None]
    # F_i = |u_i| - l2_i: its derivatives are the rows of A and -B divided by |u_i| = l2_i.
    assert_close(dF_dp * l2, A, atol=1e-12, what="A")
    assert_close(-dF_dq * l2, B, atol=1e-12, what="B")
    J = np.asarray(jaxik.forward_jacobian(robot, q, *pose))
    assert_close(J, -np.linalg.solve(dF_dp, dF_dq), atol=1e-9, rtol=1e-9, what="J implicit")


@pytest.mark.slow
@given(seeds)
def test_forward_jacobian_matches_finite_differences_of_ik(seed):
    robot, pose, q, sigma = well_conditioned(seed)
    m = mode_index(sigma)
    J = np.asarray(jaxik.forward_jacobian(robot, q, *pose))
    h = 1e-6
    cols = []
    for k in range(3):
        dp = np.zeros(3)
        dp[k] = h
        qp = np.asarray(jaxik.ik(robot, *(pose + dp), mode=m).q)
        qm = np.asarray(jaxik.ik(robot, *(pose - dp), mode=m).q)
        cols.append(angle_diff(qp, qm) / (2 * h))
    Jinv_fd = np.stack(cols, -1)  # dq/dpose
    assert_close(Jinv_fd @ J, np.eye(3), atol=1e-6, what="J^-1 by finite differences of ik")


def test_positioning_error_definitions(rng):
    robot = jaxik.Manipulator.paper()
    x, y, a = rng.uniform(0.2, 0.8, 50), rng.uniform(0.2, 0.6, 50), rng.uniform(-1, 1, 50)
    q = jaxik.ik(robot, x, y, a, mode=0).q
    ok = np.asarray(jaxik.ik(robot, x, y, a, mode=0).valid)
    J = np.asarray(jaxik.forward_jacobian(robot, q, x, y, a))[ok]
    Js = J[:, :2, :]
    rms = np.asarray(jaxik.positioning_error(robot, q, x, y, a))[ok]
    assert_close(rms, np.linalg.norm(Js, axis=(1, 2)), atol=0, rtol=1e-10)
    # Monte-Carlo: RMS error of S for unit-variance independent joint errors.
    dq = np.random.default_rng(0).standard_normal((20000, 3))
    mc = np.sqrt(np.mean(np.sum((dq @ Js[0].T) ** 2, -1)))
    assert abs(mc / rms[0] - 1) < 0.03
    worst = np.asarray(jaxik.positioning_error(robot, q, x, y, a, kind="worst"))[ok]
    corners = np.array(np.meshgrid(*[[-1, 1]] * 3)).reshape(3, -1).T
    brute = np.max(np.linalg.norm(np.einsum("nij,sj->nsi", Js, corners), axis=-1), -1)
    assert_close(worst, brute, atol=0, rtol=1e-10)
    assert np.all(worst >= rms / np.sqrt(3) - 1e-12)
    with pytest.raises(ValueError, match="kind"):
        jaxik.positioning_error(robot, q, x, y, a, kind="max")


def test_singularity_measures(rng):
    robot = jaxik.Manipulator.paper()
    x, y, a = 0.5, 0.3, 0.2
    sol = jaxik.ik(robot, x, y, a)
    sing = jaxik.singularity(robot, sol.q, x, y, a)
    A, B = (np.asarray(m) for m in jaxik.jacobians(robot, sol.q, x, y, a))
    assert_close(sing.det_a, np.linalg.det(A), atol=1e-13)
    assert_close(sing.b_diag, np.diagonal(B, axis1=-2, axis2=-1), atol=0)
    L = float(jaxik.characteristic_length(robot))
    assert abs(L - 0.3) < 1e-15
    J = np.linalg.solve(A, B)
    DJ = J * np.array([1, 1, L])[:, None]
    assert_close(sing.cond, np.linalg.cond(DJ), atol=0, rtol=1e-9)
    # A stretched leg is a type-I singularity: B_ii = 0 and cond = inf.
    s1 = jaxik.singularity(robot, np.array([0.0, 2.0, 2.0]), 2.0 + 0.3 * np.cos(0.0), 0.0, 0.0)
    assert abs(float(s1.b_diag[0])) < 1e-15
    assert float(s1.cond) > 1e12


def test_det_a_is_the_concurrency_determinant_of_the_coupler_lines():
    robot = jaxik.Manipulator.paper()
    c = np.array([0.5, np.sqrt(3) / 6])
    sol = jaxik.ik(robot, c[0], c[1], np.pi / 6)
    A, _ = jaxik.jacobians(robot, sol.q, c[0], c[1], np.pi / 6)
    # Independent check: det A = 0 iff the three coupler lines are concurrent (or parallel).
    a = np.asarray(jaxik.platform_vertices(robot, c[0], c[1], np.pi / 6))
    El = np.asarray(jaxik.elbows(robot, sol.q))
    for m in range(8):
        u = a - El[m]
        n = np.stack([-u[:, 1], u[:, 0]], -1)  # line normal
        M = np.concatenate([n, -np.sum(n * a, -1, keepdims=True)], -1)
        assert_close(np.linalg.det(np.asarray(A)[m]) / np.prod(np.linalg.norm(u, axis=-1)),
                     np.linalg.det(M) / np.prod(np.linalg.norm(u, axis=-1)), atol=1e-12)


def _cond_mpmath(M):
    import mpmath
    mpmath.mp.dps = 40
    s = mpmath.svd_r(mpmath.matrix(M.tolist()), compute_uv=False)
    return float(max(s) / min(s))


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_closed_form_condition_against_mpmath(dtype):
    """The sweeps' and criteria's closed-form cond against a 40-digit SVD, on matrices D J with
    prescribed singular values (1, s_mid, s_min) up to cond 1e6 (1e3 in float32): separated,
    nearly equal small or large ones."""
    from jaxik._jacobians import condition_closed_form
    rng = np.random.default_rng(3)
    eps = np.finfo(dtype).eps
    length = 0.7
    closed_form = jax.jit(condition_closed_form)
    D, D_inv = np.diag([1.0, 1.0, length]), np.diag([1.0, 1.0, 1 / length])
    worst = {}
    for s_min in ((0.5, 1e-2, 1e-4, 1e-6) if dtype == np.float64 else (0.5, 1e-2, 1e-3)):
        for s_mid, case in ((np.sqrt(s_min), "separated"), ((1 + s_min) / 2, "separated"),
                            (s_min * (1 + 1e-7), "small pair"), (1.0, "large pair")):
            for _ in range(5):
                U, _ = np.linalg.qr(rng.normal(size=(3, 3)))
                V, _ = np.linalg.qr(rng.normal(size=(3, 3)))
                DJ = U @ np.diag([1.0, max(s_mid, s_min), s_min]) @ V.T
                # condition_closed_form takes A and diag(B), J = A^-1 B: with B = 1, A = J^-1.
                A = np.linalg.inv(D_inv @ DJ).astype(dtype)
                got = float(closed_form(jnp.asarray(A)[None], jnp.ones((1, 3), dtype), length)[0])
                want = _cond_mpmath(D @ np.linalg.inv(A.astype(np.float64)))  # of the rounded A
                err = abs(got / want - 1) / (np.sqrt(eps) if case == "small pair" else eps * want ** 2)
                worst[case] = max(worst.get(case, 0.0), err)
    # Relative error per unit of eps x cond^2 (the determinant of M = (D J)^-1 from its rows),
    # and of sqrt(eps) where the two small singular values nearly coincide (the closed-form
    # largest eigenvalue of M^T M): below 1 in every case, up to cond 1e6.
    assert worst["separated"] < 1 and worst["small pair"] < 1 and worst["large pair"] < 1, worst


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_largest_eigenvalue_against_eigvalsh_over_scales(dtype):
    """The trig-free closed-form largest eigenvalue of symmetric 3x3 matrices against LAPACK,
    on random spectra spanning 1e-6..1e6 scaled by up to 1e+-140 (1e+-12 in float32: the
    cubes inside would overflow without the exact power-of-two scaling), a double top
    eigenvalue (sqrt(eps) there, as documented) and zero or scalar matrices."""
    from jaxik._jacobians import _largest_eigenvalue
    rng = np.random.default_rng(11)
    eps, n = np.finfo(dtype).eps, 4000
    Q = np.linalg.qr(rng.normal(size=(n, 3, 3)))[0]
    ev = np.exp(rng.uniform(-14, 14, (n, 3)))
    top = rng.random(n) < 0.25                         # a double top eigenvalue
    ev[top, 1] = ev[top, 0] = np.maximum(ev[top, 0], ev[top, 1])
    big = 140 if dtype == np.float64 else 12  # squares stay finite; cubes would not (f32: 1e54)
    scale = 10.0 ** rng.uniform(-big, big, (n, 1))
    G = np.einsum("nij,nj,nkj->nik", Q, ev * scale, Q).astype(dtype)
    want = np.linalg.eigvalsh(G.astype(np.float64))[:, -1]
    got = np.asarray(_largest_eigenvalue(*(jnp.asarray(G[:, i, j]) for i, j in
                                           ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)))), np.float64)
    rel = np.abs(got / want - 1)
    assert np.isfinite(got).all()
    assert rel[~top].max() < 1e3 * eps and rel[top].max() < 30 * np.sqrt(eps), (rel[~top].max(), rel[top].max())
    z = jnp.zeros(2, dtype)
    np.testing.assert_array_equal(_largest_eigenvalue(z, z, z, z, z, z), 0.0)
    np.testing.assert_allclose(_largest_eigenvalue(z + 3, z + 3, z + 3, z, z, z), 3.0, rtol=4 * eps)


@pytest.mark.slow
def test_closed_form_condition_on_robot_configurations():
    """On the configurations the crank rule picks for cond (random robots): the closed form
    against singularity()'s SVD; the trigonometric eigenvalues alone gave up to 5e-8 here."""
    from jaxik._jacobians import characteristic_length, condition_closed_form
    from jaxik._jacobians import jacobian_parts as _jacobians
    rng = np.random.default_rng(5)
    checked = 0
    closed_form = jax.jit(lambda *v: condition_closed_form(*_jacobians(*v), characteristic_length(v[0])))
    for k in range(4):
        robot = jaxik.Manipulator.paper() if k == 0 else random_geometry(rng)
        c = np.asarray(robot.base).mean(0)
        x, y = c[0] + rng.uniform(-2, 2, 2000), c[1] + rng.uniform(-2, 2, 2000)
        pos = jaxik.ik_position(robot, x, y, method="crank", criterion="cond")
        v = np.asarray(pos.valid)
        checked += v.sum()
        if not v.any():
            continue
        q, a = jnp.where(pos.valid[:, None], pos.q, 0.0), jnp.where(pos.valid, pos.alpha, 0.0)  # one shape
        svd = np.asarray(jaxik.singularity(robot, q, x, y, a).cond)[v]
        closed = np.asarray(closed_form(robot, q, x, y, a))[v]
        assert np.all(svd < 1e4)
        np.testing.assert_allclose(closed, svd, rtol=1e-12)
        np.testing.assert_allclose(np.asarray(pos.cost)[v], svd, rtol=1e-12)
    assert checked > 500


def _random_robot(rng, size=1.0):
    """A non-symmetric robot of about ``size`` (base triangle, lengths, platform all random)."""
    base = rng.uniform(-1, 1, (3, 2)) * size + np.array([[0, 0], [1, 0], [0.5, 0.9]]) * size
    return jaxik.Manipulator(base=base, crank=rng.uniform(0.7, 1.1, 3) * size, coupler=rng.uniform(0.7, 1.1, 3) * size,
                             platform=rng.uniform(-0.3, 0.3, (3, 2)) * size)


@pytest.mark.slow
def test_float32_jacobian_measures_in_any_unit():
    """positioning_error (rms, worst), singularity's cond and the closed form in float32
    equal float64 for the same robot expressed in units from 1e-6 to 1e6 (without its
    power-of-two scaling float32 overflows at 1e4 and loses 32-61% of cond beyond 1e5); cond is
    unitless and the error scales with the unit."""
    from jaxik._jacobians import characteristic_length, condition_closed_form, jacobian_parts
    rng = np.random.default_rng(5)
    robot = _random_robot(rng)
    x, y, a = rng.uniform(0.2, 0.8, 40), rng.uniform(0.1, 0.6, 40), rng.uniform(-1, 1, 40)
    sol = jaxik.ik(robot, x, y, a, mode=1)
    keep = np.asarray(sol.valid)
    q, x, y, a = np.asarray(sol.q)[keep], x[keep], y[keep], a[keep]
    assert len(q) >= 10
    want_e = {k: np.asarray(jaxik.positioning_error(robot, q, x, y, a, kind=k)) for k in ("rms", "worst")}
    want_c = np.asarray(jaxik.singularity(robot, q, x, y, a).cond)
    f32 = np.float32
    closed_form = jax.jit(lambda *v: condition_closed_form(*jacobian_parts(*v), characteristic_length(v[0])))
    for unit in (1e-6, 1e-3, 1e4, 1e6):
        r = jaxik.Manipulator(base=(robot.base * unit).astype(f32), crank=(robot.crank * unit).astype(f32),
                              coupler=(robot.coupler * unit).astype(f32), platform=(robot.platform * unit).astype(f32))
        p = [(v * s).astype(f32) for v, s in ((x, unit), (y, unit), (a, 1.0))]
        q32 = q.astype(f32)
        for k, want in want_e.items():
            got = np.asarray(jaxik.positioning_error(r, q32, *p, kind=k), np.float64)
            np.testing.assert_allclose(got / unit, want, rtol=2e-4, err_msg=f"{k} at unit {unit}")
        np.testing.assert_allclose(np.asarray(jaxik.singularity(r, q32, *p).cond, np.float64), want_c, rtol=2e-4)
        # no offsets: q is the crank
        closed = closed_form(r, q32, *p)
        np.testing.assert_allclose(np.asarray(closed, np.float64), want_c, rtol=2e-4, err_msg=f"unit {unit}")


@pytest.mark.slow
def test_float32_closed_form_condition_near_type_one():
    """Near a serial singularity (B_00 -> 0) the float32 closed form follows the float64 SVD
    (it gave 7.3e8 for 3.69e4 at B_00 = 1e-5, and NaN below 1e-10) and is never NaN. Beyond
    cond ~ 1/eps its error is of order eps cond^2 (documented; up to 700x at cond 1e10), so
    there only its size is asserted."""
    from jaxik._jacobians import condition_closed_form, condition_from_jacobian
    rng = np.random.default_rng(9)
    A = rng.normal(size=(6, 3, 3))
    B = np.abs(rng.normal(size=(6, 3))) + 0.5
    B[:, 0] = [1e-2, 1e-5, 1e-10, 1e-20, 1e-30, 0.0]
    want = np.asarray(jax.jit(condition_from_jacobian)(jnp.asarray(A), jnp.asarray(B), 0.7))
    got = jax.jit(condition_closed_form)(jnp.asarray(A, jnp.float32), jnp.asarray(B, jnp.float32), np.float32(0.7))
    got = np.asarray(got, np.float64)
    assert not np.isnan(got).any(), got
    np.testing.assert_allclose(got[:2], want[:2], rtol=1e-3)
    assert np.all(got[2:5] > 1e9) and got[5] == np.inf and want[5] == np.inf


def test_largest_eigenvalue_beyond_the_squares_range():
    """Entries whose squares under- or overflow (1e-160, 1e160; 1e-19, 1e19 in float32) gave
    the diagonal's mean or NaN: the matrix is scaled by a power of two first."""
    from jaxik._jacobians import _largest_eigenvalue
    G = np.array([[2, .3, .1], [.3, 1, .2], [.1, .2, .5]])
    want = np.linalg.eigvalsh(G)[-1]
    for dtype, scales in ((np.float64, (1e-160, 1e160, 1e-300, 1e300)), (np.float32, (1e-19, 1e19, 1e-35, 1e35))):
        for s in scales:
            Gs = (G * s).astype(dtype)
            pairs = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
            got = float(_largest_eigenvalue(*(jnp.asarray(Gs[i, j]) for i, j in pairs)))
            assert abs(got / (want * s) - 1) < 50 * np.finfo(dtype).eps, (dtype, s, got)


@pytest.mark.slow
def test_float32_jacobian_measures_for_small_and_large_platforms():
    """float32 positioning error and cond equal float64's for platforms of 1e-5 to 3 of the
    legs (the scale once came from the platform: inf at 3e-5; and R p as a_i - S lost the
    platform's digits: off by 0.14-2.4 at 1e-5), and kind="worst" keeps float32 (it promoted
    to float64, which crashed ik_position's loop)."""
    rng = np.random.default_rng(8)
    f32 = np.float32
    for ratio in (1e-5, 1e-3, 3.0):  # a platform much larger than the legs reaches nothing
        base = _random_robot(rng)
        robot = jaxik.Manipulator(base=base.base, crank=base.crank, coupler=base.coupler,
                                  platform=(base.platform / np.sqrt(np.mean(np.sum(base.platform ** 2, -1)))
                                            * 0.3 * ratio))
        x, y, a = rng.uniform(0.2, 0.8, 60), rng.uniform(0.1, 0.6, 60), rng.uniform(-1, 1, 60)
        sol = jaxik.ik(robot, x, y, a, mode=2)
        keep = np.flatnonzero(np.asarray(sol.valid))[:8]  # 8 of them: one batch shape for every ratio
        assert keep.size == 8, ratio
        q, x, y, a = np.asarray(sol.q)[keep], x[keep], y[keep], a[keep]
        r32 = robot.astype(f32)
        p32 = [v.astype(f32) for v in (x, y, a)]
        for kind in ("rms", "worst"):
            want = np.asarray(jaxik.positioning_error(robot, q, x, y, a, kind=kind))
            got = jaxik.positioning_error(r32, q.astype(f32), *p32, kind=kind)
            assert got.dtype == f32
            np.testing.assert_allclose(np.asarray(got, np.float64), want, rtol=3e-4, err_msg=f"{kind} at {ratio}")
        want_c = np.asarray(jaxik.singularity(robot, q, x, y, a).cond)
        np.testing.assert_allclose(np.asarray(jaxik.singularity(r32, q.astype(f32), *p32).cond, np.float64), want_c,
                                   rtol=3e-4 * max(1.0, ratio), err_msg=f"cond at {ratio}")
    pos = jaxik.ik_position(jaxik.Manipulator.paper(), f32(0.5), f32(0.35), criterion="worst")
    assert bool(pos.valid) and pos.alpha.dtype == f32
