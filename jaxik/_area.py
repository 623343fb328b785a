"""Exact constant-orientation workspace area (no grid), by Green's theorem on circle arcs.

At a fixed orientation alpha, leg i reaches the working point S exactly when
|l1_i - l2_i| <= |S - C_i| <= l1_i + l2_i with C_i = B_i - R(alpha) p_i: S lies on an
annulus. The (joint-limit free) workspace is the intersection of three annuli, bounded by
arcs of 6 circles. An arc of circle k lies on the boundary where it is inside the annuli of
the two other legs (its own annulus holds it: the two circles of a leg are concentric with
different radii), so each circle is cut by the 4 circles of the other legs (at most 8
points) and

    area = sum over boundary arcs of 1/2 (x dy - y dx)
         = sigma_k / 2 [r^2 (t1 - t0) + r (cx (sin t1 - sin t0) - cy (cos t1 - cos t0))],

sigma = +1 on outer circles (counter-clockwise), -1 on inner ones. Fixed-size arrays
throughout: jit, vmap and grad over the Manipulator pytree and alpha.

Degenerate cases: tangency gives arcs of zero length; an inner radius 0 (l1 = l2) is a
circle of zero length; containment and empty intersections follow from the arc tests.
Coincident circles (same centre and radius, within a rounding tolerance) are resolved as if
circle k's radius were enlarged by (k + 1) * epsilon (circles numbered outer legs 0-2, inner
legs 3-5): a point of circle k is inside coincident circle j iff k < j, so a shared
boundary counts once (or, for an outer and an inner circle bounding an empty sliver, its
two opposite traversals cancel).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from ._legs import branch_angles, within_limits
from ._manipulator import Manipulator
from ._numerics import eps, float_dtype, reach_tol, safe_atan2, safe_norm, safe_sqrt
from ._validation import as_real, check_robot, is_traced

# Circle k (0..5): leg k % 3, outer for k < 3; the 4 circles of the other legs.
_LEG = np.array([0, 1, 2, 0, 1, 2])
_OTHERS = np.array([[j for j in range(6) if _LEG[j] != _LEG[k]] for k in range(6)])   # (6, 4)
_SIGN = np.array([1.0, 1.0, 1.0, -1.0, -1.0, -1.0])
_K_LT_J = np.arange(6)[:, None] < _OTHERS                                           # (6, 4)


def annulus_circles(robot: Manipulator, alpha):
    """Centres (6, 2) and radii (6,) of the workspace circles at one orientation alpha ().

    Rows 0-2: outer circles (radius l1 + l2) of legs 1-3; rows 3-5: inner ones (|l1 - l2|);
    centre C_i = B_i - R(alpha) p_i for both circles of leg i.
    """
    dt = jnp.result_type(alpha)
    base, l1, l2, p = (jnp.asarray(v, dt) for v in (robot.base, robot.crank, robot.coupler, robot.platform))
    s, c = jnp.sin(alpha), jnp.cos(alpha)
    rp = jnp.stack([c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1]], axis=-1)
    centre = base - rp
    return jnp.concatenate([centre, centre]), jnp.concatenate([l1 + l2, jnp.abs(l1 - l2)])


def _wrap(t):
    """Angles to [-pi, pi)."""
    return jnp.remainder(t + jnp.pi, 2 * jnp.pi) - jnp.pi


def _area_one(robot: Manipulator, alpha):
    """(area, perimeter) of the workspace at one orientation; alpha a 0-d float array."""
    centres, radii = annulus_circles(robot, alpha)
    centres = centres - jnp.mean(centres[:3], axis=0)          # translation invariant; for accuracy
    tol = reach_tol(alpha.dtype) * (jnp.max(radii) + jnp.max(jnp.abs(centres)))
    ck, rk = centres[:, None, :], radii[:, None]                # circle k
    cj, rj = centres[_OTHERS], radii[_OTHERS]                   # (6, 4, 2), (6, 4): circle j
    v = cj - ck
    d = safe_norm(v)
    concentric = d <= tol
    coincident = concentric & (jnp.abs(rk - rj) <= tol)
    dd = jnp.where(concentric, 1.0, d)
    a = (rk * rk - rj * rj + d * d) / (2 * dd)                  # along v, from C_k to the chord
    h2 = rk * rk - a * a
    cross = (~concentric) & (h2 >= 0)
    phi, off = safe_atan2(v[..., 1], v[..., 0]), safe_atan2(safe_sqrt(h2), a)
    dummy = jnp.asarray(-jnp.pi, alpha.dtype)
    cuts = jnp.where(cross[..., None], _wrap(jnp.stack([phi - off, phi + off], -1)), dummy)   # (6, 4, 2)
    t = jnp.sort(jnp.concatenate([cuts.reshape(6, 8), jnp.full((6, 1), dummy)], -1), axis=-1)  # (6, 9)
    t0, t1 = t, jnp.concatenate([t[:, 1:], t[:, :1] + 2 * jnp.pi], -1)                        # 9 arcs
    sin0, cos0 = jnp.sin(t0), jnp.cos(t0)
    sin1, cos1 = jnp.roll(sin0, -1, axis=-1), jnp.roll(cos0, -1, axis=-1)   # t1 = next t0 (mod 2 pi)
    tm = 0.5 * (t0 + t1)
    mid = ck + rk[..., None] * jnp.stack([jnp.cos(tm), jnp.sin(tm)], -1)                   # (6, 9, 2)
    # Is the midpoint inside (outer j) / outside (inner j) each of the 4 other circles?
    diff = mid[:, :, None, :] - cj[:, None, :, :]
    dist2 = jnp.sum(diff * diff, axis=-1)                                                  # (6, 9, 4)
    sj = jnp.asarray(_SIGN, alpha.dtype)[_OTHERS][:, None, :]
    side = sj * (jnp.square(rj[:, None, :]) - dist2) >= 0
    tie = jnp.where(sj > 0, _K_LT_J[:, None, :], ~_K_LT_J[:, None, :])
    on = jnp.all(jnp.where(coincident[:, None, :], tie, side), axis=-1)                   # (6, 9)
    cx, cy, r = ck[..., 0], ck[..., 1], rk
    green = 0.5 * (r * r * (t1 - t0) + r * (cx * (sin1 - sin0) - cy * (cos1 - cos0)))
    sk = jnp.asarray(_SIGN, alpha.dtype)[:, None]
    zero = jnp.zeros((), alpha.dtype)
    area = jnp.sum(jnp.where(on, sk * green, zero))
    perimeter = jnp.sum(jnp.where(on, r * (t1 - t0), zero))
    return area, perimeter


# With crank limits [lo_i, hi_i], leg i reaches S on the set swept by the coupler circle about
# the elbow A_i(q), q in [lo_i, hi_i]: bounded by arcs of the outer and inner circles and of the
# two circles of radius l2 about the limit elbows. Each of these 12 circles is cut by the 11
# others; an arc is on the workspace boundary where membership (the exact reach-and-limits test)
# differs just inside and just outside it, at a distance of _SIDE_ULPS * eps * scale
# (64: as the reach tolerance; 4096 misjudged arcs beside the structural tangencies in float32).
_SIDE_ULPS = 64.0
_OTHERS12 = np.array([[j for j in range(12) if j != k] for k in range(12)])          # (12, 11)
# Pairs tangent by construction (outer or inner circle and a limit-elbow circle of one leg, at
# the stretched or folded limit configuration): their crossing is not computed (rounding would
# make it appear or vanish); the tangent points enter as known cuts instead.
_TANGENT = {frozenset((a + i, b + i)) for i in range(3) for a in (0, 3) for b in (6, 9)}
_TANGENT12 = np.array([[frozenset((k, j)) in _TANGENT for j in _OTHERS12[k]] for k in range(12)])


def _limited_circles(robot, alpha):
    """Centres (12, 2) and radii (12,): outer, inner, elbow-at-lower, elbow-at-upper (rows
    0-2, 3-5, 6-8, 9-11 for legs 1-3), in the plane of S at orientation alpha; the leg
    centres B_i - R p_i (3, 2); the polar angles (12, 2) of each circle's tangent points
    (the stretched and folded limit configurations)."""
    dt = jnp.result_type(alpha)
    base, l1, l2, p, lim = (jnp.asarray(v, dt) for v in (robot.base, robot.crank, robot.coupler, robot.platform,
                                                         robot.joint_limits))
    s, c = jnp.sin(alpha), jnp.cos(alpha)
    shift = -jnp.stack([c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1]], axis=-1)
    elbow = lambda q: base + l1[:, None] * jnp.stack([jnp.cos(q), jnp.sin(q)], -1) + shift
    centres = jnp.concatenate([base + shift, base + shift, elbow(lim[:, 0]), elbow(lim[:, 1])])
    lo, hi = lim[:, 0], lim[:, 1]
    fold = jnp.where(l1 >= l2, 0.0, jnp.pi)
    known = jnp.concatenate([jnp.stack(v, -1) for v in ((lo, hi), (lo + fold, hi + fold), (lo, lo + jnp.pi),
                                                         (hi, hi + jnp.pi))])
    return centres, jnp.concatenate([l1 + l2, jnp.abs(l1 - l2), l2, l2]), base + shift, known


def _member(robot, leg_centre, pts):
    """pts (..., 2) -> (...,) bool: every leg reaches S = pts within its crank limits."""
    dt = pts.dtype
    l1, l2 = (jnp.asarray(v, dt) for v in (robot.crank, robot.coupler))
    d = pts[..., None, :] - leg_centre                          # a_i - B_i, (..., 3, 2)
    dx, dy = d[..., 0], d[..., 1]
    r2 = dx * dx + dy * dy
    folded, stretched = r2 - (l1 - l2) ** 2, (l1 + l2) ** 2 - r2
    h = safe_sqrt(jnp.maximum(folded, 0.0) * jnp.maximum(stretched, 0.0))
    q_p, q_m = branch_angles(dx, dy, l1 * l1 - l2 * l2 + r2, h)
    ok = (folded >= 0) & (stretched >= 0) & (within_limits(robot, q_p) | within_limits(robot, q_m))
    return jnp.all(ok, axis=-1)


def _limited_area_one(robot, alpha):
    """(area, perimeter) with crank joint limits; alpha a 0-d float array."""
    centres, radii, leg_centre, known = _limited_circles(robot, alpha)
    ref = jnp.mean(leg_centre, axis=0)
    centres, leg_centre = centres - ref, leg_centre - ref
    scale = jnp.max(radii) + jnp.max(jnp.abs(centres))
    tol = reach_tol(alpha.dtype) * scale
    delta = _SIDE_ULPS * eps(alpha.dtype) * scale
    ck, rk = centres[:, None, :], radii[:, None]
    cj, rj = centres[_OTHERS12], radii[_OTHERS12]               # (12, 11, 2), (12, 11)
    v = cj - ck
    d = safe_norm(v)
    concentric = d <= tol
    # A circle coincident with a lower-numbered one is counted by that one only.
    dup = jnp.any(concentric & (jnp.abs(rk - rj) <= tol) & (_OTHERS12 < np.arange(12)[:, None]), axis=-1)
    dd = jnp.where(concentric, 1.0, d)
    a = (rk * rk - rj * rj + d * d) / (2 * dd)
    h2 = rk * rk - a * a
    cross = (~concentric) & (h2 >= 0) & ~_TANGENT12
    phi, off = safe_atan2(v[..., 1], v[..., 0]), safe_atan2(safe_sqrt(h2), a)
    dummy = jnp.asarray(-jnp.pi, alpha.dtype)
    cuts = jnp.where(cross[..., None], _wrap(jnp.stack([phi - off, phi + off], -1)), dummy)   # (12, 11, 2)
    cuts = jnp.concatenate([cuts.reshape(12, 22), _wrap(known), jnp.full((12, 1), dummy)], -1)
    t = jnp.sort(cuts, axis=-1)                                                             # (12, 25)
    t0, t1 = t, jnp.concatenate([t[:, 1:], t[:, :1] + 2 * jnp.pi], -1)
    sin0, cos0 = jnp.sin(t0), jnp.cos(t0)
    sin1, cos1 = jnp.roll(sin0, -1, axis=-1), jnp.roll(cos0, -1, axis=-1)
    tm = 0.5 * (t0 + t1)
    normal = jnp.stack([jnp.cos(tm), jnp.sin(tm)], -1)                                      # (12, 25, 2)
    mid = ck + rk[..., None] * normal
    inside = _member(robot, leg_centre, mid - delta * normal)
    outside = _member(robot, leg_centre, mid + delta * normal)
    zero = jnp.zeros((), alpha.dtype)
    sign = jnp.where(inside & ~outside, 1.0, jnp.where(outside & ~inside, -1.0, zero))
    sign = jnp.where(dup[:, None], zero, sign)
    cx, cy, r = ck[..., 0], ck[..., 1], rk
    green = 0.5 * (r * r * (t1 - t0) + r * (cx * (sin1 - sin0) - cy * (cos1 - cos0)))
    return jnp.sum(sign * green), jnp.sum(jnp.abs(sign) * r * (t1 - t0))


def _area_any(robot, alpha):
    return (_area_one if robot.joint_limits is None else _limited_area_one)(robot, alpha)


@jax.jit
def _area(robot, alpha):
    """(area, perimeter), NaN where alpha or the geometry is not finite (a traced NaN would
    otherwise read as an empty workspace)."""
    area, perimeter = jnp.vectorize(functools.partial(_area_any, robot))(alpha)
    finite = jnp.isfinite(alpha)
    for leaf in jax.tree_util.tree_leaves(robot):
        finite = finite & jnp.all(jnp.isfinite(leaf))
    return jnp.where(finite, area, jnp.nan), jnp.where(finite, perimeter, jnp.nan)


def _prepare(robot, alpha, fn: str):
    check_robot(robot, fn)
    if jnp.ndim(robot.crank) != 1:
        raise ValueError(f"{fn}: one robot at a time (crank shape {jnp.shape(robot.crank)}); "
                         "use jax.vmap over a stacked Manipulator")
    alpha = alpha if isinstance(alpha, (int, float)) and not isinstance(alpha, bool) else as_real(alpha, fn, "alpha")
    if not is_traced(alpha) and not np.all(np.isfinite(np.asarray(alpha))):
        raise ValueError(f"{fn}: alpha must be finite, got {alpha!r}")
    dt = float_dtype(alpha, robot.crank)
    return robot.astype(dt), jnp.asarray(alpha, dt)


def constant_orientation_area(robot: Manipulator, alpha):
    """Exact area of the constant-orientation workspace (all working modes).

    The set of S = (x, y) that every leg reaches at orientation ``alpha``: without joint
    limits an intersection of three annuli; with crank limits (``robot.joint_limits``) each
    leg's set is bounded by arcs of its outer and inner circles and of the circles of radius
    l2 about its two limit elbows. Integrated exactly along the boundary arcs (module
    docstring). With limits, an arc is judged by the exact membership test at
    64 eps * scale on either side of its midpoint, so arcs cut by circles crossing at
    angles below ~sqrt(64 eps) may be misjudged (in float32 with limits: errors up to ~4e-3
    relative measured on random robots; float64 to rounding). Differentiable in the geometry, the
    limits and alpha: the derivative is exact wherever the boundary's topology does not
    change (no new tangency), finite everywhere.

    Args:
      robot: the mechanism (a traced one is fine: jit, grad, vmap over designs).
      alpha: orientation(s) in radians, any shape.
    Returns:
      Area (alpha's shape), in the robot's length unit squared.

    >>> import jaxik
    >>> robot = jaxik.Manipulator.symmetric(crank=1.0, coupler=1.0)   # l1 = l2: discs
    >>> a = jaxik.constant_orientation_area(robot, 0.0)
    >>> a.shape, round(float(a), 6)
    ((), 9.091043)
    """
    robot, alpha = _prepare(robot, alpha, "constant_orientation_area")
    return _area(robot, alpha)[0]


def workspace_perimeter(robot: Manipulator, alpha):
    """Exact boundary length of the constant-orientation workspace (alpha's shape).

    Every boundary arc, outer and inner, counted once (see :func:`constant_orientation_area`).

    >>> import jaxik
    >>> round(float(jaxik.workspace_perimeter(jaxik.Manipulator.paper(), 0.0)), 6) > 0
    True
    """
    robot, alpha = _prepare(robot, alpha, "workspace_perimeter")
    return _area(robot, alpha)[1]


@functools.partial(jax.jit, static_argnames=("panels", "order"))
def _volume(robot, lo, hi, panels, order):
    nodes, weights = np.polynomial.legendre.leggauss(order)
    dt = lo.dtype
    width = (hi - lo) / panels
    left = lo + width * jnp.arange(panels, dtype=dt)
    alpha = left[:, None] + width * jnp.asarray((nodes + 1) / 2, dt)            # (panels, order)
    area = jax.vmap(jax.vmap(lambda a: _area_any(robot, a)[0]))(alpha)
    return 0.5 * width * jnp.sum(area * jnp.asarray(weights, dt))


def orientation_volume(robot: Manipulator, alpha_range=(-np.pi, np.pi), panels: int = 64, order: int = 4):
    """Volume of the (x, y, alpha) workspace over an orientation range: the integral of the
    exact :func:`constant_orientation_area` over alpha, by composite Gauss-Legendre
    quadrature (``panels`` equal panels of ``order`` nodes; panels * order area evaluations).

    The area is smooth in alpha except at a few orientations where two circles become
    tangent (there it behaves like |alpha - a0|^(3/2)), so the error falls like
    panels^(-2.5) (measured against adaptive quadrature on 6 random robots: relative error
    <= 1.4e-6 at the default 64 x 4 nodes, <= 2.2e-7 at 128 x 4, <= 4e-8 at 256 x 4). Differentiable in the geometry and the range.

    Args:
      robot: the mechanism (no joint limits).
      alpha_range: (lo, hi) radians, lo < hi <= lo + 2 pi.
    Returns:
      () volume in length^2 * radian.

    >>> import jaxik
    >>> v = jaxik.orientation_volume(jaxik.Manipulator.symmetric(crank=0.9, coupler=1.1))
    >>> v.shape, float(v) > 0
    ((), True)
    """
    fn = "orientation_volume"
    robot, _ = _prepare(robot, 0.0, fn)
    if isinstance(panels, bool) or not isinstance(panels, (int, np.integer)) or panels < 1:
        raise ValueError(f"{fn}: panels must be a positive int, got {panels!r}")
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or not 1 <= order <= 32:
        raise ValueError(f"{fn}: order must be an int in 1..32, got {order!r}")
    if len(alpha_range) != 2:
        raise ValueError(f"{fn}: alpha_range must be (lo, hi), got {alpha_range!r}")
    lo, hi = (jnp.asarray(v if isinstance(v, (int, float)) else as_real(v, fn, "alpha_range"), robot.dtype)
              for v in alpha_range)
    traced = any(isinstance(v, jax.core.Tracer) for v in (lo, hi))
    if not traced and not (float(lo) < float(hi) <= float(lo) + 2 * np.pi):
        raise ValueError(f"{fn}: alpha_range needs lo < hi <= lo + 2 pi (a longer range counts orientations twice), "
                         f"got {alpha_range!r}")
    return _volume(robot, lo, hi, int(panels), int(order))
