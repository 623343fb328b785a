"""Dtype handling, tolerances and NaN-safe primitives (the only place tolerances live)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

# Reach tolerance, in units of eps * (l1 + l2)**2 on the squared leg length:
# a pose within rounding of a stretched or folded leg counts as reachable.
REACH_TOL_ULPS = 64.0


def float_dtype(*arrays):
    """The floating dtype a computation on ``arrays`` runs in (float32 or float64).

    Python scalars are weakly typed and follow the arrays; integers become the
    default float dtype.
    """
    dt = jnp.result_type(*arrays)
    if not jnp.issubdtype(dt, jnp.floating):
        dt = jnp.result_type(dt, float)
    return jnp.dtype(dt)


def pose_dtype(x, y, alpha, robot_dtype):
    """Dtype for a pose computation: the pose's own dtype; the robot's if all are Python scalars."""
    if all(isinstance(v, (int, float)) for v in (x, y, alpha)):
        return jnp.dtype(robot_dtype) if jnp.issubdtype(robot_dtype, jnp.floating) else float_dtype(0.0)
    return float_dtype(x, y, alpha)


def eps(dtype) -> float:
    return float(np.finfo(dtype).eps)


def reach_tol(dtype) -> float:
    """Relative tolerance on squared leg lengths when testing reach."""
    return REACH_TOL_ULPS * eps(dtype)


def safe_sqrt(v):
    """sqrt(max(v, 0)) with a finite (zero) gradient where v <= 0; NaN stays NaN."""
    pos = v > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, v, 1.0)), jnp.where(jnp.isnan(v), v, 0.0))


def safe_norm(v, axis=-1):
    """Euclidean norm along ``axis`` with a finite gradient at the origin."""
    return safe_sqrt(jnp.sum(v * v, axis=axis))


# Cephes atan (S. Moshier): atan(t) = t + t z P(z) / Q(z), z = t^2, for |t| <= 0.66.
_ATAN_P64 = (-8.750608600031904122785e-1, -1.615753718733365076637e1, -7.500855792314704667340e1,
             -1.228866684490136173410e2, -6.485021904942025371773e1)
_ATAN_Q64 = (1.0, 2.485846490142306297962e1, 1.650270098316988542046e2, 4.328810604912902668951e2,
             4.853903996359136964868e2, 1.945506571482613964425e2)
_ATAN_P32 = (8.05374449538e-2, -1.38776856032e-1, 1.99777106478e-1, -3.33329491539e-1)
_MOREBITS = 6.123233995736765886130e-17  # pi/2 - float64(pi/2)


def _horner(coef, z):
    acc = jnp.full_like(z, coef[0])
    for c in coef[1:]:
        acc = acc * z + c
    return acc


@jax.custom_jvp
def fast_atan2(y, x):
    """atan2(y, x) in [-pi, pi] from a range reduction and Cephes' rational approximation.

    Several times faster than XLA's atan2 on CPU; within 2 ulp of numpy.arctan2 in float64
    and float32 for finite inputs (tested). fast_atan2(0, 0) = 0; signed zeros follow atan2.
    """
    ax, ay = jnp.abs(x), jnp.abs(y)
    swap = ay > ax
    num, den = jnp.where(swap, ax, ay), jnp.where(swap, ay, ax)
    t = num / jnp.where(den == 0, 1.0, den)                   # in [0, 1]
    f64 = x.dtype == jnp.float64
    big = t > (0.66 if f64 else 0.4142135623730950)           # Cephes' ranges for atan / atanf
    t = jnp.where(big, (t - 1) / (t + 1), t)
    z = t * t
    if f64:
        r = t + t * (z * _horner(_ATAN_P64, z) / _horner(_ATAN_Q64, z))
        r = jnp.where(big, r + (jnp.pi / 4 + 0.5 * _MOREBITS), r)
        r = jnp.where(swap, (jnp.pi / 2 + _MOREBITS) - r, r)
    else:
        r = t + t * z * _horner(_ATAN_P32, z)
        r = jnp.where(big, r + jnp.pi / 4, r)
        r = jnp.where(swap, jnp.pi / 2 - r, r)
    r = jnp.where(jnp.signbit(x), jnp.pi - r, r)
    return jnp.where(jnp.signbit(y), -r, r)


@fast_atan2.defjvp
def _fast_atan2_jvp(primals, tangents):
    y, x = primals
    dy, dx = tangents
    r2 = x * x + y * y
    return fast_atan2(y, x), (x * dy - y * dx) / jnp.where(r2 == 0, 1.0, r2)


def safe_atan2(y, x):
    """Fast atan2 with a finite gradient at (0, 0), where it returns 0."""
    y, x = jnp.broadcast_arrays(y, x)
    zero = (x == 0) & (y == 0)
    return jnp.where(zero, 0.0, fast_atan2(jnp.where(zero, 0.0, y), jnp.where(zero, 1.0, x)))


def wrap_angle(q):
    """Wrap angles to (-pi, pi] (exactly pi stays pi; -pi becomes pi)."""
    w = jnp.remainder(q + jnp.pi, 2 * jnp.pi) - jnp.pi
    return jnp.where(w <= -jnp.pi, w + 2 * jnp.pi, w)


def wrap_once(q):
    """Map angles in [-2 pi, 2 pi] to (-pi, pi] with selects (no modulo)."""
    two_pi = 2 * jnp.pi
    return jnp.where(q > jnp.pi, q - two_pi, jnp.where(q <= -jnp.pi, q + two_pi, q))
