import jax
import jax.numpy as jnp
import mpmath
import numpy as np
import pytest

from jaxik._numerics import SINCOS_LIMIT, fast_atan2, fast_sincos, safe_atan2, wrap_angle


@pytest.mark.parametrize("dtype, max_ulp", [(np.float64, 2), (np.float32, 3)])
def test_fast_atan2_within_stated_ulps_of_numpy(dtype, max_ulp):
    rng = np.random.default_rng(0)
    n = 400_000
    scale = lambda: rng.choice([1e-6, 1e-3, 1.0, 1e3], n)
    y = (rng.standard_normal(n) * scale()).astype(dtype)
    x = (rng.standard_normal(n) * scale()).astype(dtype)
    got = np.asarray(jax.jit(fast_atan2)(y, x))
    ref = np.arctan2(y, x)
    assert got.dtype == dtype
    ulp = np.abs(got - ref) / np.spacing(np.abs(ref).astype(dtype))
    assert ulp.max() <= max_ulp, ulp.max()


def test_fast_atan2_against_mpmath_and_special_values():
    mpmath.mp.dps = 30
    rng = np.random.default_rng(1)
    for y, x in rng.standard_normal((200, 2)):
        ref = float(mpmath.atan2(mpmath.mpf(float(y)), mpmath.mpf(float(x))))
        assert abs(float(fast_atan2(jnp.float64(y), jnp.float64(x))) - ref) <= 2 * np.spacing(abs(ref))
    cases = [(0.0, 1.0), (0.0, -1.0), (-0.0, -1.0), (1.0, 0.0), (-1.0, 0.0), (1.0, 1.0), (-1.0, -1.0), (0.0, 0.0)]
    for y, x in cases:
        assert float(fast_atan2(jnp.float64(y), jnp.float64(x))) == np.arctan2(y, x), (y, x)


def test_fast_atan2_gradient_is_exact_and_safe_at_origin():
    g = jax.grad(lambda v: fast_atan2(v[0], v[1]))(jnp.array([0.3, -0.7]))
    np.testing.assert_allclose(g, np.array([-0.7, -0.3]) / 0.58, rtol=1e-15)
    g0 = jax.grad(lambda v: safe_atan2(v[0], v[1]))(jnp.array([0.0, 0.0]))
    assert np.all(np.isfinite(g0))


def test_wrap_angle_half_open():
    w = np.asarray(wrap_angle(jnp.array([np.pi, -np.pi, 3 * np.pi, 0.5, -7.0])))
    assert np.all((w > -np.pi) & (w <= np.pi)) and w[0] == np.pi and w[1] == np.pi


@pytest.mark.slow
def test_fast_atan2_higher_derivatives_finite_at_origin():
    f = lambda v: safe_atan2(v[0], v[1])
    for g in (jax.grad(f), jax.hessian(f)):
        assert np.all(np.isfinite(np.asarray(g(jnp.array([0.0, 0.0])))))


@pytest.mark.parametrize("dtype, max_ulp", [(np.float64, 2), (np.float32, 3)])
def test_fast_sincos_within_stated_ulps(dtype, max_ulp):
    """Against numpy in float64 (reference for float32 too), over small and large angles."""
    rng = np.random.default_rng(2)
    lim = SINCOS_LIMIT[np.dtype(dtype)]
    x = np.concatenate([rng.uniform(-s, s, 100_000) for s in (1.0, 10.0, 1e3, lim)]).astype(dtype)
    s, c = (np.asarray(v) for v in jax.jit(fast_sincos)(x))
    assert s.dtype == dtype and c.dtype == dtype
    for got, ref in ((s, np.sin(x.astype(np.float64))), (c, np.cos(x.astype(np.float64)))):
        ulp = np.abs(got - ref) / np.spacing(np.abs(ref).astype(dtype))
        assert ulp.max() <= max_ulp, ulp.max()


def test_fast_sincos_mpmath_large_fallback_and_gradient():
    mpmath.mp.dps = 30
    for v in (0.0, 1e-300, 0.5, np.pi / 4, np.pi / 2, 3.0, -100.0, 1e5, 1.6e6):
        s, c = fast_sincos(jnp.float64(v))
        assert abs(float(s) - float(mpmath.sin(v))) <= 2 * np.spacing(abs(float(mpmath.sin(v)))) + 1e-300
        assert abs(float(c) - float(mpmath.cos(v))) <= 2 * np.spacing(abs(float(mpmath.cos(v))))
    # Beyond the exact-reduction limit the whole batch uses XLA's sin and cos: |sin| <= 1 always.
    big = jnp.array([0.5, 1e300, -3e9])
    s, c = fast_sincos(big)
    np.testing.assert_array_equal(s, jnp.sin(big))
    np.testing.assert_array_equal(c, jnp.cos(big))
    g = jax.grad(lambda a: fast_sincos(a)[0] + 2 * fast_sincos(a)[1])(0.3)
    assert float(g) == pytest.approx(np.cos(0.3) - 2 * np.sin(0.3), rel=1e-15)


def test_safe_sqrt_values_and_derivatives():
    from jaxik._numerics import safe_sqrt

    v = jnp.array([4.0, 0.0, -1.0, np.nan])
    np.testing.assert_array_equal(safe_sqrt(v), [2.0, 0.0, 0.0, np.nan])
    np.testing.assert_array_equal(jax.jit(lambda v: safe_sqrt(v * v - 1.0))(v), [np.sqrt(15.0), 0.0, 0.0, np.nan])
    g = jax.vmap(jax.grad(safe_sqrt))(jnp.array([4.0, 0.0, -1.0]))
    np.testing.assert_array_equal(g, [0.25, 0.0, 0.0])
    for point in (0.0, -1.0, 4.0):
        assert np.isfinite(float(jax.grad(jax.grad(safe_sqrt))(point)))
    assert float(jax.grad(jax.grad(safe_sqrt))(4.0)) == pytest.approx(-1 / 32, rel=1e-14)


def test_pseudo_angle_orders_like_atan2_and_inverts():
    from jaxik._legs import angle_of_pseudo, half_open_atan2, pseudo_angle

    rng = np.random.default_rng(4)
    v = rng.normal(size=(2, 50000)) * 10.0 ** rng.uniform(-6, 6, (1, 50000))
    special = [[0.0, -0.0, 1, -1, 0, 0, 1e-300, -1e-300, 2.0], [-1, -1, 0, 0, 1, -1, -1, -1, 2.0]]
    y, x = (jnp.asarray(a) for a in np.concatenate([v, special], 1))
    exact = np.arctan2(np.asarray(y), np.asarray(x))
    exact = np.where(exact <= -np.pi, np.pi, exact)  # (-pi, pi]
    p = np.asarray(pseudo_angle(y, x))
    assert np.all(np.abs(p) <= 2)
    assert np.max(np.abs(np.asarray(angle_of_pseudo(jnp.asarray(p))) - exact)) <= 4e-15
    np.testing.assert_array_equal(np.asarray(half_open_atan2(y, x))[-9:], exact[-9:])
    # Increasing in the angle: sorted by the exact angle, p never falls by more than rounding.
    order = np.argsort(exact, kind="stable")
    assert np.diff(p[order]).min() >= -1e-15


def test_argsmallest_matches_argsort():
    from jaxik._orientation_search import _argsmallest

    v = np.random.default_rng(0).permutation(np.linspace(0, 1, 576))
    v[::7] = np.inf
    np.testing.assert_array_equal(np.asarray(_argsmallest(jnp.asarray(v), 8)), np.argsort(v)[:8])
    # Along axis 0 of a (samples, modes) table: per column, as the optimiser's seed selection uses it.
    table = np.random.default_rng(1).permutation(np.linspace(0, 1, 72 * 8)).reshape(72, 8)
    table[::5, 3] = np.inf
    np.testing.assert_array_equal(np.asarray(_argsmallest(jnp.asarray(table), 3)), np.argsort(table, 0)[:3])
