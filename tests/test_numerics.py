import jax
import jax.numpy as jnp
import mpmath
import numpy as np
import pytest

from jaxik._numerics import fast_atan2, safe_atan2, wrap_angle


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
