"""Dtype handling, tolerances and NaN-safe primitives (the only place tolerances live)."""

from __future__ import annotations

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
    """sqrt(max(v, 0)) with a finite (zero) gradient where v <= 0."""
    pos = v > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, v, 1.0)), 0.0)


def safe_norm(v, axis=-1):
    """Euclidean norm along ``axis`` with a finite gradient at the origin."""
    return safe_sqrt(jnp.sum(v * v, axis=axis))


def safe_atan2(y, x):
    """atan2 with a finite gradient at (0, 0), where it returns 0."""
    zero = (x == 0) & (y == 0)
    return jnp.where(zero, 0.0, jnp.arctan2(jnp.where(zero, 0.0, y), jnp.where(zero, 1.0, x)))


def wrap_angle(q):
    """Wrap angles to (-pi, pi] (exactly pi stays pi; -pi becomes pi)."""
    w = jnp.remainder(q + jnp.pi, 2 * jnp.pi) - jnp.pi
    return jnp.where(w <= -jnp.pi, w + 2 * jnp.pi, w)


def wrap_once(q):
    """Map angles in [-2 pi, 2 pi] to (-pi, pi] with selects (no modulo)."""
    two_pi = 2 * jnp.pi
    return jnp.where(q > jnp.pi, q - two_pi, jnp.where(q <= -jnp.pi, q + two_pi, q))
