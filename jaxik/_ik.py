"""Closed-form inverse kinematics for a full pose (x, y, alpha): all 8 working modes."""

from __future__ import annotations

import functools
import itertools
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np

from ._manipulator import Manipulator, elbows, platform_vertices
from ._numerics import fast_sincos, pose_dtype, reach_tol, safe_atan2, safe_norm, safe_sqrt, with_fast_sincos

#: Working modes: row m holds the elbow signs (sigma_1, sigma_2, sigma_3) of mode m,
#: in ``itertools.product((+1, -1), repeat=3)`` order: mode 0 = (+,+,+) ... mode 7 = (-,-,-).
MODES = np.array(list(itertools.product((1, -1), repeat=3)), dtype=np.int8)
MODES.setflags(write=False)


class IKSolution(NamedTuple):
    """Result of :func:`ik`. With ``mode=None`` (all modes) / ``mode=m``:

    q:      (*batch, 8, 3) / (*batch, 3) actuated angles q_i in (-pi, pi], NaN where invalid.
    valid:  (*batch, 8) / (*batch,) the pose is reachable in that mode (and within joint limits).
    elbow:  like q, or None unless ``ik(..., elbow=True)``: passive elbow angle q_i1 in
            (-pi, pi], the coupler's angle relative to the crank (the paper's q_11); its sign
            is the mode sign sigma_i.
    margin: (*batch, 3) per-leg reach margin, min(|d_i| - |l1 - l2|, l1 + l2 - |d_i|), in
            length units; negative where leg i cannot reach (mode independent).
    """

    q: jax.Array
    valid: jax.Array
    elbow: Optional[jax.Array]
    margin: jax.Array


def normalize_mode(mode):
    """Accept None, an int 0..7 or a sign triple such as (+1, -1, +1); return None or an int."""
    if mode is None:
        return None
    if isinstance(mode, (tuple, list, np.ndarray)) and len(mode) == 3:
        signs = tuple(int(s) for s in mode)
        for m, row in enumerate(MODES):
            if tuple(row) == signs:
                return m
        raise ValueError(f"mode: sign triple must hold only +1 and -1, got {tuple(mode)}")
    if isinstance(mode, (int, np.integer)) and not isinstance(mode, bool) and 0 <= int(mode) < 8:
        return int(mode)
    raise ValueError(f"mode must be None, an int in 0..7 or a sign triple, got {mode!r}")


def check_robot(robot, fn: str) -> None:
    if not isinstance(robot, Manipulator):
        raise TypeError(f"{fn}: robot must be a jaxik.Manipulator, got {type(robot).__name__}")


def prepare_pose(robot, x, y, alpha, fn: str):
    """Cast a pose to one float dtype and check that its parts broadcast."""
    dt = pose_dtype(x, y, alpha, robot.dtype)
    try:
        x, y, alpha = (jnp.asarray(v, dt) for v in (x, y, alpha))
    except TypeError as err:
        raise TypeError(f"{fn}: x, y, alpha must be real numbers or arrays: {err}") from None
    try:
        np.broadcast_shapes(x.shape, y.shape, alpha.shape)
    except ValueError:
        raise ValueError(f"{fn}: x, y, alpha shapes {x.shape}, {y.shape}, {alpha.shape} "
                         "do not broadcast") from None
    return x, y, alpha


def prepare_configuration(robot, q, x, y, alpha, fn: str):
    """Check q (*batch, 3) against a pose; return the robot in the pose dtype and q, x, y,
    alpha broadcast to one batch shape."""
    check_robot(robot, fn)
    x, y, alpha = prepare_pose(robot, x, y, alpha, fn)
    q = jnp.asarray(q, x.dtype)
    if q.ndim < 1 or q.shape[-1] != 3:
        raise ValueError(f"{fn}: q must have shape (*batch, 3), got {q.shape}")
    try:
        shape = np.broadcast_shapes(q.shape[:-1], x.shape, y.shape, alpha.shape)
    except ValueError:
        raise ValueError(f"{fn}: q batch {q.shape[:-1]} does not broadcast with the pose") from None
    x, y, alpha = (jnp.broadcast_to(v, shape) for v in (x, y, alpha))
    return robot.astype(x.dtype), jnp.broadcast_to(q, shape + (3,)), x, y, alpha


def leg_geometry(robot: Manipulator, x, y, alpha, sincos=fast_sincos):
    """Per-leg squared distances and the reach discriminant, broadcast over the pose.

    Returns (dx, dy, r2, K, h, reach, margin), each (*batch, 3), where d = a_i - B_i,
    K = l1^2 - l2^2 + |d|^2 and h = sqrt(D), D = (|d|^2 - (l1-l2)^2) ((l1+l2)^2 - |d|^2)
    = 4 l1^2 |d|^2 - K^2, clipped at 0 within a rounding tolerance. ``sincos`` maps alpha
    to (sin, cos).
    """
    s, c = (v[..., None] for v in sincos(alpha))  # once per pose, then per leg
    dx, dy, r2, K, h, reach, _, _ = leg_terms(robot, x[..., None], y[..., None], s, c)
    l1, l2 = (jnp.asarray(v, x.dtype) for v in (robot.crank, robot.coupler))
    r = safe_sqrt(r2)
    margin = jnp.minimum(r - jnp.abs(l1 - l2), (l1 + l2) - r)
    return dx, dy, r2, K, h, reach, margin


def leg_terms(robot: Manipulator, x, y, s, c, leg=slice(None)):
    """The quantities of :func:`leg_geometry` (less the margin) and R(alpha) p_i:
    (dx, dy, r2, K, h, reach, rpx, rpy) of leg ``leg`` (an int), or of all three along a
    trailing axis (the default; x, y, s = sin alpha, c = cos alpha then end in an axis of 1)."""
    dt = x.dtype
    base, l1, l2, p = (jnp.asarray(v, dt)[leg] for v in (robot.base, robot.crank, robot.coupler, robot.platform))
    rpx, rpy = c * p[..., 0] - s * p[..., 1], s * p[..., 0] + c * p[..., 1]
    dx = (x - base[..., 0]) + rpx
    dy = (y - base[..., 1]) + rpy
    r2 = dx * dx + dy * dy
    K = l1 * l1 - l2 * l2 + r2
    f_folded = r2 - (l1 - l2) ** 2
    f_stretched = (l1 + l2) ** 2 - r2
    tol = reach_tol(dt) * (l1 + l2) ** 2
    reach = (f_folded >= -tol) & (f_stretched >= -tol)
    h = safe_sqrt(jnp.maximum(f_folded, 0.0) * jnp.maximum(f_stretched, 0.0))
    return dx, dy, r2, K, h, reach, rpx, rpy


def branch_angles(dx, dy, K, h):
    """Crank angles of both branches, each (*batch, 3), in (-pi, pi].

    q = atan2(d) - sigma theta with theta = arccos(K / (2 l1 |d|)) = atan2(h, K), taken as
    one atan2 of d rotated by -sigma theta: the vector (dx, dy) (K - i sigma h) in complex
    form (no arccos, no division, no wrap). Returns (q_plus, q_minus).
    """
    return tuple(half_open_atan2(*v) for v in branch_vectors(dx, dy, K, h))


def branch_vectors(dx, dy, K, h):
    """(y, x) of the crank direction of each branch (see :func:`branch_angles`), unnormalised."""
    return (dy * K - dx * h, dx * K + dy * h), (dy * K + dx * h, dx * K - dy * h)


def half_open_atan2(y, x):
    """atan2 in (-pi, pi]: atan2(-0, x < 0) = -pi becomes pi."""
    q = safe_atan2(y, x)
    return jnp.where(q <= -jnp.pi, jnp.pi, q)


def pseudo_angle(y, x):
    """A cheap increasing function of half_open_atan2(y, x), in (-2, 2] (one division, no
    polynomial): y / (|x| + |y|) on the right half-plane, +-2 - that on the left."""
    s = jnp.abs(x) + jnp.abs(y)
    t = y / jnp.where(s > 0, s, 1.0)
    p = jnp.where(x >= 0, t, jnp.where(y >= 0, 2 - t, -2 - t))
    return jnp.where(p <= -2, 2.0, p)  # -2 - tiny rounds to -2: pi, as half_open_atan2 says


def angle_of_pseudo(p):
    """The angle in (-pi, pi] whose :func:`pseudo_angle` is p (inverse, to a few ulp)."""
    t = jnp.where(p > 1, 2 - p, jnp.where(p < -1, -2 - p, p))
    x = 1 - jnp.abs(t)
    return half_open_atan2(t, jnp.where(jnp.abs(p) > 1, -x, x))


def elbow_magnitude(robot: Manipulator, r2, h):
    """|q_i1| in [0, pi] (*batch, 3): the passive elbow angle's size, atan2(h, |d|^2 - l1^2 - l2^2)."""
    l1, l2 = jnp.asarray(robot.crank, r2.dtype), jnp.asarray(robot.coupler, r2.dtype)
    return safe_atan2(h, r2 - l1 * l1 - l2 * l2)


def signed_elbow(magnitude, plus):
    """The passive angle of the branch given by ``plus``, in (-pi, pi] (pi stays pi)."""
    return jnp.where(plus | (magnitude == jnp.pi), magnitude, -magnitude)


def within_limits(robot: Manipulator, q):
    """True where q_i (*batch, 3) lies in the joint interval [lo_i, hi_i] modulo 2 pi.

    The interval may sit anywhere on the real line and cross +-pi ([2, 4], [2 + 2 pi,
    4 + 2 pi] and [2 - 2 pi, 4 - 2 pi] are the same limits): q is inside when
    (q - lo) mod 2 pi <= hi - lo; a width of 2 pi (or more, possible for traced limits,
    which are not checked) admits every angle. Works on traced limits (jit, grad).
    """
    if robot.joint_limits is None:
        return jnp.ones(q.shape, bool)
    lim = jnp.asarray(robot.joint_limits, q.dtype)
    lo, hi = lim[:, 0], lim[:, 1]
    two_pi = 2 * jnp.pi
    width = hi - lo
    # remainder is in [0, 2 pi] (2 pi itself only by rounding just below a lower limit);
    # NaN angles stay outside.
    return (jnp.remainder(q - lo, two_pi) <= width) | ((width >= two_pi) & ~jnp.isnan(q))


def select_mode(robot, q_p, q_m, reach, plus):
    """Angles (*b, 3) and validity (*b,) of the mode whose legs have sigma=+1 where ``plus``."""
    q = jnp.where(plus, q_p, q_m)
    return q, jnp.all(reach & within_limits(robot, q), axis=-1)


def solve_signed(robot, x, y, alpha, plus, sincos=fast_sincos):
    """Raw (not NaN-masked) q (*b, 3) and valid (*b,) of the mode given by ``plus``
    (bool, broadcast to (*b, 3)); x, y, alpha already of one float dtype."""
    dx, dy, r2, K, h, reach, _ = leg_geometry(robot, x, y, alpha, sincos)
    return select_mode(robot, *branch_angles(dx, dy, K, h), reach, plus)


def _legs(robot, elbow, sincos, alpha, x, y):
    """Both branches of every leg (*batch, 3): q_plus, q_minus, reach, margin, |elbow| or None."""
    dx, dy, r2, K, h, reach, margin = leg_geometry(robot, x, y, alpha, sincos)
    return branch_angles(dx, dy, K, h) + (reach, margin, elbow_magnitude(robot, r2, h) if elbow else None)


@functools.partial(jax.jit, static_argnames=("mode", "elbow"))
def _ik(robot, x, y, alpha, mode, elbow=False):
    q_p, q_m, reach, margin, size = with_fast_sincos(functools.partial(_legs, robot, elbow), alpha, x, y)
    plus = MODES > 0 if mode is None else MODES[mode] > 0
    if mode is None:  # a mode axis before the legs
        q_p, q_m, reach, size = (None if v is None else v[..., None, :] for v in (q_p, q_m, reach, size))
    q, valid = select_mode(robot, q_p, q_m, reach, plus)
    keep = lambda v: jnp.where(valid[..., None], v, jnp.asarray(jnp.nan, x.dtype))
    return IKSolution(keep(q), valid, None if size is None else keep(signed_elbow(size, plus)), margin)


def ik(robot: Manipulator, x, y, alpha, mode=None, elbow: bool = False) -> IKSolution:
    """Inverse kinematics of a full pose in closed form, for every working mode.

    Args:
      robot: the mechanism.
      x, y, alpha: working point S and orientation (radians); arrays that broadcast
        like numpy to a common ``batch`` shape (scalars, 1-D, grids).
      mode: None for all 8 working modes (see :data:`MODES`), or one mode as an int
        0..7 or a sign triple like ``(+1, -1, +1)``.
      elbow: also return the passive elbow angles (one more atan2 per leg and an output
        as large as q; off by default: 2-4x the time of q alone at 10^5 poses, measured).

    Returns:
      :class:`IKSolution` with q (*batch, 8, 3), valid (*batch, 8), elbow (*batch, 8, 3)
      or None, and margin (*batch, 3); with ``mode=m``, q (*batch, 3) and valid (*batch,).
      Unreachable poses are NaN with ``valid=False``. Computed in the pose's float dtype.

    >>> import jaxik
    >>> sol = jaxik.ik(jaxik.Manipulator.paper(), 0.5, 0.3, 0.1)
    >>> sol.q.shape, bool(sol.valid.all())
    ((8, 3), True)
    """
    check_robot(robot, "ik")
    mode = normalize_mode(mode)
    x, y, alpha = prepare_pose(robot, x, y, alpha, "ik")
    if not isinstance(elbow, (bool, np.bool_)):
        raise TypeError(f"ik: elbow must be True or False, got {elbow!r}")
    return _ik(robot, x, y, alpha, mode, bool(elbow))


@jax.jit
def _closure_residual(robot, q, x, y, alpha):
    return safe_norm(platform_vertices(robot, x, y, alpha) - elbows(robot, q)) - robot.coupler


def closure_residual(robot: Manipulator, q, x, y, alpha):
    """Loop-closure residual |a_i - A_i| - l2_i of each leg, in length units.

    q: (*batch, 3) actuated angles; x, y, alpha broadcast against ``batch``.
    Returns (*batch, 3); zero for a configuration that closes.
    """
    return _closure_residual(*prepare_configuration(robot, q, x, y, alpha, "closure_residual"))
