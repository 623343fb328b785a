"""Per-leg terms of a pose shared by the IK, its Jacobian rows, the position-only search, the
paths and the sweeps: distances, reach, both crank branches and the rows of A and B."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from ._manipulator import Manipulator, rotate
from ._numerics import fast_sincos, reach_margin, reach_tol, safe_atan2, safe_sqrt


class LegTerms(NamedTuple):
    """Per-leg quantities of a pose (see :func:`leg_terms`), each broadcast over the pose.

    dx, dy: d = a_i - B_i, platform vertex relative to the base joint.
    r2:     |d|^2.
    K:      l1^2 - l2^2 + |d|^2.
    h:      sqrt(D), D = (|d|^2 - (l1-l2)^2) ((l1+l2)^2 - |d|^2) = 4 l1^2 |d|^2 - K^2, clipped at 0.
    reach:  the leg reaches (within a rounding tolerance).
    rpx, rpy: R(alpha) p_i.
    """

    dx: jax.Array
    dy: jax.Array
    r2: jax.Array
    K: jax.Array
    h: jax.Array
    reach: jax.Array
    rpx: jax.Array
    rpy: jax.Array


class JacobianRow(NamedTuple):
    """Row i of A, (A_i0, A_i1, A_i2) = (u^T, u^T E R p_i) with u = a_i - A_i, and B_ii."""

    ax: jax.Array
    ay: jax.Array
    arot: jax.Array
    b: jax.Array

    @property
    def a(self):
        return (self.ax, self.ay, self.arot)


class BranchRows(NamedTuple):
    """Rows of A and diag(B) of both branches of every leg: ``a[i][s]`` = (A_i0, A_i1, A_i2)
    and ``b[i][s]`` = B_ii for leg i and branch s (0: sigma = +1, 1: sigma = -1)."""

    a: tuple
    b: tuple


def leg_terms(robot: Manipulator, x, y, s, c, leg=slice(None)) -> LegTerms:
    """:class:`LegTerms` of leg ``leg`` (an int), or of all three along a trailing axis (the
    default; x, y, s = sin alpha, c = cos alpha then end in an axis of 1)."""
    dt = x.dtype
    base, l1, l2, p = (jnp.asarray(v, dt)[leg] for v in (robot.base, robot.crank, robot.coupler, robot.platform))
    rpx, rpy = rotate(p[..., 0], p[..., 1], s, c)
    dx = (x - base[..., 0]) + rpx
    dy = (y - base[..., 1]) + rpy
    r2 = dx * dx + dy * dy
    K = l1 * l1 - l2 * l2 + r2
    f_folded = r2 - (l1 - l2) ** 2
    f_stretched = (l1 + l2) ** 2 - r2
    tol = reach_tol(dt) * (l1 + l2) ** 2
    reach = (f_folded >= -tol) & (f_stretched >= -tol)
    h = safe_sqrt(jnp.maximum(f_folded, 0.0) * jnp.maximum(f_stretched, 0.0))
    return LegTerms(dx, dy, r2, K, h, reach, rpx, rpy)


def leg_geometry(robot: Manipulator, x, y, alpha, sincos=fast_sincos):
    """:class:`LegTerms` of all three legs (*batch, 3) of a pose, and the reach margin
    min(|d| - |l1 - l2|, l1 + l2 - |d|) (*batch, 3). ``sincos`` maps alpha to (sin, cos)."""
    s, c = (v[..., None] for v in sincos(alpha))  # once per pose, then per leg
    legs = leg_terms(robot, x[..., None], y[..., None], s, c)
    l1, l2 = (jnp.asarray(v, x.dtype) for v in (robot.crank, robot.coupler))
    r = safe_sqrt(legs.r2)
    return legs, reach_margin(r, l1, l2)


def branch_vectors(dx, dy, K, h):
    """(y, x) of the crank direction of each branch (see :func:`branch_angles`), unnormalised."""
    return (dy * K - dx * h, dx * K + dy * h), (dy * K + dx * h, dx * K - dy * h)


def branch_angles(dx, dy, K, h):
    """Crank angles of both branches, each (*batch, 3), in (-pi, pi].

    q = atan2(d) - sigma theta with theta = arccos(K / (2 l1 |d|)) = atan2(h, K), taken as
    one atan2 of d rotated by -sigma theta: the vector (dx, dy) (K - i sigma h) in complex
    form (no arccos, no division, no wrap). Returns (q_plus, q_minus).
    """
    return tuple(half_open_atan2(*v) for v in branch_vectors(dx, dy, K, h))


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
    """True where the crank angles q_i (*batch, 3) (absolute, as the geometry uses them) put
    the joint readings q_i - offset_i in the joint interval [lo_i, hi_i] modulo 2 pi.

    The interval may sit anywhere on the real line and cross +-pi ([2, 4], [2 + 2 pi,
    4 + 2 pi] and [2 - 2 pi, 4 - 2 pi] are the same limits): q is inside when
    (q - lo) mod 2 pi <= hi - lo; a width of 2 pi (or more, possible for traced limits,
    which are not checked) admits every angle. Works on traced limits (jit, grad).
    """
    if robot.joint_limits is None:
        return jnp.ones(q.shape, bool)
    lim = jnp.asarray(robot.joint_limits, q.dtype)
    lo, hi = lim[:, 0], lim[:, 1]
    if robot.joint_offsets is not None:
        lo = lo + jnp.asarray(robot.joint_offsets, q.dtype)
        hi = hi + jnp.asarray(robot.joint_offsets, q.dtype)
    return angle_in_interval(q, lo, hi)


def angle_in_interval(q, lo, hi):
    """q lies in [lo, hi] modulo 2 pi: (q - lo) mod 2 pi <= hi - lo (see :func:`within_limits`);
    NaN is outside."""
    two_pi = 2 * jnp.pi
    width = hi - lo
    # remainder is in [0, 2 pi] (2 pi itself only by rounding just below a lower limit);
    # NaN angles stay outside.
    return (jnp.remainder(q - lo, two_pi) <= width) | ((width >= two_pi) & ~jnp.isnan(q))


def select_mode(robot: Manipulator, q_p, q_m, reach, plus):
    """Angles (*b, 3) and validity (*b,) of the mode whose legs have sigma=+1 where ``plus``."""
    q = jnp.where(plus, q_p, q_m)
    return q, jnp.all(reach & within_limits(robot, q), axis=-1)


def solve_signed(robot: Manipulator, x, y, alpha, plus, sincos=fast_sincos):
    """Raw (not NaN-masked) q (*b, 3) and valid (*b,) of the mode given by ``plus``
    (bool, broadcast to (*b, 3)); x, y, alpha already of one float dtype."""
    legs, _ = leg_geometry(robot, x, y, alpha, sincos)
    return select_mode(robot, *branch_angles(legs.dx, legs.dy, legs.K, legs.h), legs.reach, plus)


def leg_row(legs: LegTerms, plus) -> JacobianRow:
    """Row of A and B_ii of one leg from its :class:`LegTerms`, without trigonometry (each
    array broadcasts against the others).

    The crank vector of branch sigma is A_i - B_i = (K d + sigma h E^T d) / (2 |d|^2) (the
    law of cosines), the coupler vector u = d - (A_i - B_i); ``plus`` is True for sigma = +1.
    """
    dx, dy, r2, K, h, _, rpx, rpy = legs
    sh = jnp.where(plus, h, -h)
    inv = 1 / jnp.where(r2 > 0, 2 * r2, 1.0)
    cx, cy = (K * dx + sh * dy) * inv, (K * dy - sh * dx) * inv
    ux, uy = dx - cx, dy - cy
    return JacobianRow(ux, uy, rpx * uy - rpy * ux, cx * uy - cy * ux)


def leg(legs: LegTerms, i: int) -> LegTerms:
    """The terms of leg i from those of all legs along a trailing axis (None stays None)."""
    return LegTerms(*(None if v is None else v[..., i] for v in legs))


def branch_rows(legs: LegTerms) -> BranchRows:
    """:class:`BranchRows` from the :class:`LegTerms` of all legs (..., 3), for sharing
    between the modes."""
    a, b = [], []
    for i in range(3):
        rows = [leg_row(leg(legs, i), plus) for plus in (True, False)]
        a.append(tuple(r.a for r in rows))
        b.append(tuple(r.b for r in rows))
    return BranchRows(tuple(a), tuple(b))
