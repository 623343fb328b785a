"""The passive joints' angles and link interference of a closed configuration (CONVENTIONS.md,
"Passive joints and interference"): the ELBOW_LIMIT, PLATFORM_JOINT_LIMIT and INTERFERENCE
bits of :func:`jaxik._constraints.configuration_failures`.

Bodies: crank i is the segment B_i -> A_i, coupler i the segment A_i -> a_i, each a capsule of
diameter ``link_width[i]`` (0: the segment itself), and the platform the filled triangle
a_1 a_2 a_3. Two bodies interfere where they touch (distance <= the sum of their radii):

- links of different legs (crank-crank, crank-coupler, coupler-coupler); this also covers a
  link hitting another leg's base point B_j or elbow, which lie on that leg's links;
- a crank and the platform;
- a coupler and the platform, beyond its joint: the coupler leaves a_i into the triangle's
  interior, or its part farther than its width w_i from a_i (the capsule of the segment
  A_i -> a_i - w_i u / |u|, u = a_i - A_i; none where l2_i <= w_i) touches the triangle. So a
  coupler of width w > 0 may turn to within 30 degrees of a platform edge (outside) before it
  touches: there sin(angle) w = w / 2. A width of 0 checks the coupler's segment against the
  triangle's opposite edge and interior only (its contact with the edges at a_i is the joint).

A crank and the coupler of its own leg are jointed (never checked). Every distance is exact
in closed form: two segments in the plane are at distance 0 where they cross, otherwise the
nearest pair involves an endpoint of one of them (parallel and zero-length segments
included). Pure jnp on component arrays (fuses over grids); the bits do not carry gradients
(inputs pass through ``stop_gradient``), the distances themselves have finite gradients.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ._constraints import Failure
from ._numerics import safe_sqrt


def _cross(ax, ay, bx, by):
    return ax * by - ay * bx


def point_segment_distance(p, a, b):
    """Distance from point p to the segment a -> b, each an (x, y) pair of broadcast arrays;
    a zero-length segment is its point."""
    ex, ey = b[0] - a[0], b[1] - a[1]
    wx, wy = p[0] - a[0], p[1] - a[1]
    n2 = ex * ex + ey * ey
    t = jnp.clip((wx * ex + wy * ey) / jnp.where(n2 > 0, n2, 1.0), 0.0, 1.0)
    dx, dy = wx - t * ex, wy - t * ey
    return safe_sqrt(dx * dx + dy * dy)


def _opposite(u, v):
    """u and v are nonzero with opposite signs."""
    return ((u > 0) & (v < 0)) | ((u < 0) & (v > 0))


def segments_cross(p0, p1, q0, q1):
    """The segments p0 -> p1 and q0 -> q1 cross at a point interior to both (strictly: touching
    and collinear overlaps are left to the endpoint distances, which are 0 there)."""
    ux, uy, vx, vy = p1[0] - p0[0], p1[1] - p0[1], q1[0] - q0[0], q1[1] - q0[1]
    o1 = _cross(ux, uy, q0[0] - p0[0], q0[1] - p0[1])
    o2 = _cross(ux, uy, q1[0] - p0[0], q1[1] - p0[1])
    o3 = _cross(vx, vy, p0[0] - q0[0], p0[1] - q0[1])
    o4 = _cross(vx, vy, p1[0] - q0[0], p1[1] - q0[1])
    return _opposite(o1, o2) & _opposite(o3, o4)


def segment_distance(p0, p1, q0, q1):
    """Exact distance between the segments p0 -> p1 and q0 -> q1 (points as (x, y) pairs of
    broadcast arrays): 0 where they cross, else the least of the four endpoint-to-segment
    distances."""
    d = jnp.minimum(jnp.minimum(point_segment_distance(p0, q0, q1), point_segment_distance(p1, q0, q1)),
                    jnp.minimum(point_segment_distance(q0, p0, p1), point_segment_distance(q1, p0, p1)))
    return jnp.where(segments_cross(p0, p1, q0, q1), jnp.zeros_like(d), d)


def inside_triangle(p, t0, t1, t2):
    """p lies strictly inside the triangle t0 t1 t2 (either orientation; a degenerate one has
    no interior)."""
    c = [_cross(b[0] - a[0], b[1] - a[1], p[0] - a[0], p[1] - a[1]) for a, b in ((t0, t1), (t1, t2), (t2, t0))]
    return ((c[0] > 0) & (c[1] > 0) & (c[2] > 0)) | ((c[0] < 0) & (c[1] < 0) & (c[2] < 0))


def segment_triangle_distance(p0, p1, tri):
    """Distance from the segment p0 -> p1 to the filled triangle ``tri`` (three points): 0 where
    an endpoint is inside, else the least distance to its edges."""
    d = jnp.minimum(jnp.minimum(segment_distance(p0, p1, tri[0], tri[1]), segment_distance(p0, p1, tri[1], tri[2])),
                    segment_distance(p0, p1, tri[2], tri[0]))
    inside = inside_triangle(p0, *tri) | inside_triangle(p1, *tri)
    return jnp.where(inside, jnp.zeros_like(d), d)


def _angle(ux, uy, vx, vy):
    """Signed angle from u to v in (-pi, pi]."""
    from ._legs import half_open_atan2

    return half_open_atan2(_cross(ux, uy, vx, vy), ux * vx + uy * vy)


class Points:
    """The joint points of configurations, each a list over legs of (x, y) pairs (*batch,):
    B (base), A (elbows), a (platform vertices), and R(alpha) p_i as rp, R(alpha) e_x as ex."""

    def __init__(self, robot, q, x, y, alpha):
        dt = q.dtype
        base, l1, p = (jnp.asarray(v, dt) for v in (robot.base, robot.crank, robot.platform))
        c, s = jnp.cos(alpha), jnp.sin(alpha)
        cq, sq = jnp.cos(q), jnp.sin(q)
        self.B = [(base[i, 0], base[i, 1]) for i in range(3)]
        self.A = [(base[i, 0] + l1[i] * cq[..., i], base[i, 1] + l1[i] * sq[..., i]) for i in range(3)]
        self.rp = [(c * p[i, 0] - s * p[i, 1], s * p[i, 0] + c * p[i, 1]) for i in range(3)]
        self.a = [(x + rx, y + ry) for rx, ry in self.rp]
        self.ex = (c, s)
        self.p = p


def passive_angles(robot, q, x, y, alpha):
    """(elbow, platform) passive joint angles (*batch, 3) each, in (-pi, pi], of crank angles
    q (*batch, 3) (absolute) at poses x, y, alpha (*batch,): the elbow angle q_i1 from the
    crank A_i - B_i to the coupler u_i = a_i - A_i (``ik(..., elbow=True)``), and the platform
    joint angle q_i2 from u_i to the platform direction S - a_i = -R(alpha) p_i (to R(alpha) e_x
    where p_i = 0), so q_i + q_i1 + q_i2 = alpha + angle(-p_i) modulo 2 pi."""
    q, x, y, alpha = _prepared(q, x, y, alpha)
    pts = Points(robot, q, x, y, alpha)
    return tuple(jnp.stack(v, -1) for v in zip(*(_passive(pts, i) for i in range(3))))


def _passive(pts, i):
    (bx, by), (ax, ay), (vx, vy) = pts.B[i], pts.A[i], pts.a[i]
    cx, cy, ux, uy = ax - bx, ay - by, vx - ax, vy - ay
    zero = (pts.p[i, 0] == 0) & (pts.p[i, 1] == 0)
    rx, ry = pts.rp[i]
    wx, wy = jnp.where(zero, pts.ex[0], -rx), jnp.where(zero, pts.ex[1], -ry)
    return _angle(cx, cy, ux, uy), _angle(ux, uy, wx, wy)


def _prepared(q, x, y, alpha):
    q = jax.lax.stop_gradient(jnp.asarray(q))
    x, y, alpha = (jax.lax.stop_gradient(jnp.asarray(v, q.dtype)) for v in (x, y, alpha))
    shape = jnp.broadcast_shapes(x.shape, y.shape, alpha.shape, q.shape[:-1])
    return jnp.broadcast_to(q, shape + (3,)), *(jnp.broadcast_to(v, shape) for v in (x, y, alpha))


def in_interval(angle, lim):
    """angle (*batch,) lies in [lim[0], lim[1]] modulo 2 pi (as jaxik._legs.within_limits)."""
    from ._legs import angle_in_interval

    return angle_in_interval(angle, lim[0], lim[1])


def interference(robot, pts):
    """Per leg (a list of 3 bool arrays): a link of the leg touches a body it is not jointed to
    (see the module docstring)."""
    dt = pts.ex[0].dtype
    w = jax.lax.stop_gradient(jnp.asarray(robot.link_width, dt))
    l2 = jax.lax.stop_gradient(jnp.asarray(robot.coupler, dt))
    links = [[(pts.B[i], pts.A[i]), (pts.A[i], pts.a[i])] for i in range(3)]  # leg i: crank, coupler
    hit = [jnp.zeros(pts.ex[0].shape, bool) for _ in range(3)]
    for i, j in ((0, 1), (0, 2), (1, 2)):
        for k in range(2):
            for m in range(2):
                d = segment_distance(*links[i][k], *links[j][m])
                h = d <= 0.5 * (w[i, k] + w[j, m])
                hit[i], hit[j] = hit[i] | h, hit[j] | h
    tri = pts.a
    for i in range(3):
        hit[i] = hit[i] | (segment_triangle_distance(*links[i][0], tri) <= 0.5 * w[i, 0])
        hit[i] = hit[i] | _coupler_hits_platform(pts, i, w[i, 1], l2[i])
    return hit


def _coupler_hits_platform(pts, i, width, l2):
    """Coupler i against the platform beyond its joint at a_i (see the module docstring)."""
    j, k = (i + 1) % 3, (i + 2) % 3
    (ax, ay), a_i, a_j, a_k = pts.A[i], pts.a[i], pts.a[j], pts.a[k]
    e1x, e1y, e2x, e2y = a_j[0] - a_i[0], a_j[1] - a_i[1], a_k[0] - a_i[0], a_k[1] - a_i[1]
    vx, vy = ax - a_i[0], ay - a_i[1]                      # towards the elbow
    o, c1, c2 = _cross(e1x, e1y, e2x, e2y), _cross(e1x, e1y, vx, vy), _cross(vx, vy, e2x, e2y)
    into = ((o > 0) & (c1 > 0) & (c2 > 0)) | ((o < 0) & (c1 < 0) & (c2 < 0))
    n = safe_sqrt(vx * vx + vy * vy)
    t = width / jnp.where(n > 0, n, 1.0)
    end = (a_i[0] + t * vx, a_i[1] + t * vy)               # a_i moved by the width towards A_i
    seg = ((ax, ay), end)
    d = segment_distance(*seg, a_j, a_k)
    d_inc = jnp.minimum(segment_distance(*seg, a_i, a_j), segment_distance(*seg, a_k, a_i))
    d = jnp.where(width > 0, jnp.minimum(d, d_inc), d)
    inside = inside_triangle(seg[0], a_i, a_j, a_k) | inside_triangle(end, a_i, a_j, a_k)
    beyond = (l2 > width) & (inside | (d <= 0.5 * width))
    return into | beyond


def constraint_failures(robot, q, x, y, alpha):
    """ELBOW_LIMIT, PLATFORM_JOINT_LIMIT and INTERFERENCE bits (*batch, 3) uint8 of crank
    angles q (*batch, 3) (absolute) at poses x, y, alpha (broadcast against *batch), for the
    fields the robot has (0 where it has none)."""
    q, x, y, alpha = _prepared(q, x, y, alpha)
    pts = Points(robot, q, x, y, alpha)
    bits = [jnp.zeros(x.shape, jnp.uint8) for _ in range(3)]
    flag = lambda ok, f: jnp.where(ok, jnp.uint8(0), jnp.uint8(int(f)))
    if robot.elbow_limits is not None or robot.platform_joint_limits is not None:
        angles = [_passive(pts, i) for i in range(3)]
        for name, k, f in (("elbow_limits", 0, Failure.ELBOW_LIMIT),
                           ("platform_joint_limits", 1, Failure.PLATFORM_JOINT_LIMIT)):
            lim = getattr(robot, name)
            if lim is not None:
                lim = jax.lax.stop_gradient(jnp.asarray(lim, q.dtype))
                bits = [b | flag(in_interval(angles[i][k], lim[i]), f) for i, b in enumerate(bits)]
    if robot.link_width is not None:
        hit = interference(robot, pts)
        bits = [b | flag(~h, Failure.INTERFERENCE) for b, h in zip(bits, hit)]
    return jnp.stack(bits, -1)
