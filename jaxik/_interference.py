"""The passive joints' angles and link interference of a closed configuration (CONVENTIONS.md,
"Passive joints and interference"): the ELBOW_LIMIT, PLATFORM_JOINT_LIMIT and INTERFERENCE
bits of :func:`jaxik._constraints.configuration_failures`.

Bodies: crank i is the segment B_i -> A_i, coupler i the segment A_i -> a_i, each a capsule of
diameter ``link_width[i]`` (0: the segment itself), and the platform the filled triangle
a_1 a_2 a_3. Two bodies interfere where they touch (distance <= the sum of their radii):

- links of different legs (crank-crank, crank-coupler, coupler-coupler); this also covers a
  link hitting another leg's base point B_j or elbow, which lie on that leg's links;
- a crank and the platform;
- a coupler and the platform away from their joint at a_i: the coupler leaves a_i into the
  triangle's interior angle (its centreline crosses the platform), its elbow A_i lies inside
  the triangle, or its capsule touches the opposite edge a_j a_k. Near a_i a coupler of width
  w > 0 overlaps the edges at its own vertex by construction (that is the joint: the links lie
  in layers there); keep a clearance there with ``platform_joint_limits``.

A crank and the coupler of its own leg are jointed (never checked). Every distance is exact
in closed form: two segments in the plane are at distance 0 where they cross, otherwise the
nearest pair involves an endpoint of one of them (parallel and zero-length segments
included). Pure jnp on component arrays (fuses over grids); the bits do not carry gradients
(inputs pass through ``stop_gradient``), the distances themselves have finite gradients.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from ._failure import Failure
from ._manipulator import crank_angles, rotate
from ._numerics import safe_sqrt


def _cross(ax, ay, bx, by):
    return ax * by - ay * bx


def _opposite(u, v):
    """u and v are nonzero with opposite signs."""
    return ((u > 0) & (v < 0)) | ((u < 0) & (v > 0))


class _Plane:
    """Named points (x, y) of broadcast arrays, with the products of segment tests memoised:
    each pair of bodies shares its points' orientations and point-to-segment distances."""

    def __init__(self, points):
        self.points = points
        self._orient, self._d2 = {}, {}

    def orient(self, seg, p):
        """cross(b - a, p - a) for the segment seg = (a, b) (names)."""
        key = (seg, p)
        if key not in self._orient:
            (ax, ay), (bx, by), (px, py) = (self.points[n] for n in (*seg, p))
            self._orient[key] = _cross(bx - ax, by - ay, px - ax, py - ay)
        return self._orient[key]

    def point_segment2(self, p, seg):
        """Squared distance from point p to the segment seg (a zero-length one is its point)."""
        key = (p, seg)
        if key not in self._d2:
            (ax, ay), (bx, by), (px, py) = (self.points[n] for n in (*seg, p))
            ex, ey, wx, wy = bx - ax, by - ay, px - ax, py - ay
            n2 = ex * ex + ey * ey
            t = jnp.clip((wx * ex + wy * ey) / jnp.where(n2 > 0, n2, 1.0), 0.0, 1.0)
            dx, dy = wx - t * ex, wy - t * ey
            self._d2[key] = dx * dx + dy * dy
        return self._d2[key]

    def cross(self, s, t):
        """The segments cross at a point interior to both (touching and collinear overlaps are
        left to the endpoint distances, which are 0 there)."""
        return (_opposite(self.orient(s, t[0]), self.orient(s, t[1]))
                & _opposite(self.orient(t, s[0]), self.orient(t, s[1])))

    def segment2(self, s, t):
        """Squared distance between the segments s and t: 0 where they cross, else the least
        endpoint-to-segment distance (exact in the plane: parallel and degenerate ones too)."""
        d = jnp.minimum(jnp.minimum(self.point_segment2(s[0], t), self.point_segment2(s[1], t)),
                        jnp.minimum(self.point_segment2(t[0], s), self.point_segment2(t[1], s)))
        return jnp.where(self.cross(s, t), jnp.zeros_like(d), d)

    def inside(self, p, tri):
        """p strictly inside the triangle of names tri (either orientation; none if degenerate)."""
        c = [self.orient(e, p) for e in _edges(tri)]
        return ((c[0] > 0) & (c[1] > 0) & (c[2] > 0)) | ((c[0] < 0) & (c[1] < 0) & (c[2] < 0))

    def segment_triangle2(self, s, tri):
        """Squared distance from the segment s to the filled triangle tri: 0 where an endpoint is
        inside, else the least distance to its edges."""
        d = functools.reduce(jnp.minimum, [self.segment2(s, e) for e in _edges(tri)])
        return jnp.where(self.inside(s[0], tri) | self.inside(s[1], tri), jnp.zeros_like(d), d)


def _edges(tri):
    return ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0]))


def segment_distance(p0, p1, q0, q1):
    """Exact distance between the segments p0 -> p1 and q0 -> q1 (points as (x, y) pairs of
    broadcast arrays): 0 where they cross, else the least of the four endpoint-to-segment
    distances. Finite gradients everywhere."""
    plane = _Plane(dict(p0=p0, p1=p1, q0=q0, q1=q1))
    return safe_sqrt(plane.segment2(("p0", "p1"), ("q0", "q1")))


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
        self.rp = [rotate(p[i, 0], p[i, 1], s, c) for i in range(3)]
        self.a = [(x + rx, y + ry) for rx, ry in self.rp]
        self.ex = (c, s)
        self.p = p


def passive_joint_angles(robot, q, x, y, alpha):
    """The passive joints' angles (elbow, platform), each (*batch, 3) in (-pi, pi], of joint
    readings q (*batch, 3) (the robot's ``joint_offsets`` added) at poses x, y, alpha broadcast
    against the batch (CONVENTIONS.md, "Passive joints and interference"): the elbow angle from
    the crank to the coupler, the platform joint angle from the coupler to S - a_i. Meaningful
    for configurations that close; differentiable (finite away from zero-length vectors).

    >>> import jaxik
    >>> robot = jaxik.Manipulator.paper()
    >>> sol = jaxik.ik(robot, 0.5, 0.3, 0.1, mode=0, elbow=True)
    >>> e, p = jaxik.passive_joint_angles(robot, sol.q, 0.5, 0.3, 0.1)
    >>> bool(jnp.allclose(e, sol.elbow))
    True
    """
    from ._validation import prepare_configuration

    robot, q, x, y, alpha = prepare_configuration(robot, q, x, y, alpha, "passive_joint_angles")
    return _passive_jit(robot, crank_angles(robot, q), x, y, alpha)


@jax.jit
def _passive_jit(robot, q, x, y, alpha):
    pts = Points(robot, q, x, y, alpha)
    return tuple(jnp.stack(v, -1) for v in zip(*(_passive(pts, i) for i in range(3)), strict=True))


def passive_angles(robot, q, x, y, alpha):
    """(elbow, platform) passive joint angles (*batch, 3) each, in (-pi, pi], of crank angles
    q (*batch, 3) (absolute) at poses x, y, alpha (*batch,): the elbow angle q_i1 from the
    crank A_i - B_i to the coupler u_i = a_i - A_i (``ik(..., elbow=True)``), and the platform
    joint angle q_i2 from u_i to the platform direction S - a_i = -R(alpha) p_i (to R(alpha) e_x
    where p_i = 0), so q_i + q_i1 + q_i2 = alpha + angle(-p_i) modulo 2 pi."""
    q, x, y, alpha = _prepared(q, x, y, alpha)
    pts = Points(robot, q, x, y, alpha)
    return tuple(jnp.stack(v, -1) for v in zip(*(_passive(pts, i) for i in range(3)), strict=True))


def _passive(pts, i, A=None):
    (bx, by), (ax, ay), (vx, vy) = pts.B[i], pts.A[i] if A is None else A, pts.a[i]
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


def _names(pts, branches):
    """The named points of a _Plane: B{i}, a{i}, and the elbows A{i}{b} of each branch b."""
    names = {f"{n}{i}": getattr(pts, n)[i] for n in ("B", "a") for i in range(3)}
    names.update({f"A{i}{b}": A[i] for b, A in branches.items() for i in range(3)})
    return names


def _pair_hits(plane, w, i, j, bi, bj):
    """Some link of leg i (elbow branch bi) touches some link of leg j (branch bj)."""
    links = lambda n, b: ((f"B{n}", f"A{n}{b}"), (f"A{n}{b}", f"a{n}"))
    hit = None
    for k, s in enumerate(links(i, bi)):
        for m, t in enumerate(links(j, bj)):
            h = plane.segment2(s, t) <= (0.5 * (w[i, k] + w[j, m])) ** 2
            hit = h if hit is None else hit | h
    return hit


def _platform_hits(plane, w, i, b):
    """Crank i (elbow branch b) touches the platform, or coupler i does away from its joint:
    it leaves a_i into the interior angle, its elbow is inside, or it touches the opposite edge."""
    a_i, a_j, a_k, A = f"a{i}", f"a{(i + 1) % 3}", f"a{(i + 2) % 3}", f"A{i}{b}"
    crank = plane.segment_triangle2((f"B{i}", A), ("a0", "a1", "a2")) <= (0.5 * w[i, 0]) ** 2
    o = plane.orient((a_i, a_j), a_k)
    c1, c2 = plane.orient((a_i, a_j), A), -plane.orient((a_i, a_k), A)
    into = ((o > 0) & (c1 > 0) & (c2 > 0)) | ((o < 0) & (c1 < 0) & (c2 < 0))
    far = plane.segment2((A, a_i), (a_j, a_k)) <= (0.5 * w[i, 1]) ** 2
    return crank | into | far | plane.inside(A, (a_i, a_j, a_k))


def _leg_limit_bits(robot, pts, i, A):
    """ELBOW_LIMIT | PLATFORM_JOINT_LIMIT bits of leg i with elbow point A, or None."""
    if robot.elbow_limits is None and robot.platform_joint_limits is None:
        return None
    angles = _passive(pts, i, A)
    bits = None
    for name, k, f in (("elbow_limits", 0, Failure.ELBOW_LIMIT),
                       ("platform_joint_limits", 1, Failure.PLATFORM_JOINT_LIMIT)):
        lim = getattr(robot, name)
        if lim is not None:
            lim = jax.lax.stop_gradient(jnp.asarray(lim, pts.ex[0].dtype))[i]
            b = jnp.where(in_interval(angles[k], lim), jnp.uint8(0), jnp.uint8(int(f)))
            bits = b if bits is None else bits | b
    return bits


def _failures(robot, pts, branches, signs):
    """Bits (*batch, len(signs), 3) uint8 of the elbow choices ``signs`` (rows of branch keys
    per leg) from the elbows of each branch (``branches``: key -> list of 3 points): each leg's
    limits and each pair of legs are evaluated once per branch (pair), then combined per row."""
    shape = pts.ex[0].shape
    keys = list(branches)
    limits = {(i, b): _leg_limit_bits(robot, pts, i, branches[b][i]) for i in range(3) for b in keys}
    hits = {}
    if robot.link_width is not None:
        w = jax.lax.stop_gradient(jnp.asarray(robot.link_width, pts.ex[0].dtype))
        plane = _Plane(_names(pts, branches))
        used = {(i, row[i]) for row in signs for i in range(3)}
        hits = {(i, b): _platform_hits(plane, w, i, b) for i, b in sorted(used)}
        pairs = {(i, j, row[i], row[j]) for row in signs for i, j in ((0, 1), (0, 2), (1, 2))}
        hits.update({p: _pair_hits(plane, w, *p) for p in sorted(pairs)})
    rows = []
    for row in signs:
        legs = []
        for i in range(3):
            bits = limits[(i, row[i])]
            bits = jnp.zeros(shape, jnp.uint8) if bits is None else jnp.broadcast_to(bits, shape)
            if hits:
                hit = hits[(i, row[i])]
                for j in range(3):
                    if j != i:
                        hit = hit | hits[(min(i, j), max(i, j), row[min(i, j)], row[max(i, j)])]
                bits = bits | jnp.where(hit, jnp.uint8(int(Failure.INTERFERENCE)), jnp.uint8(0))
            legs.append(bits)
        rows.append(jnp.stack(legs, -1))
    return jnp.stack(rows, -2)


def constraint_failures(robot, q, x, y, alpha):
    """ELBOW_LIMIT, PLATFORM_JOINT_LIMIT and INTERFERENCE bits (*batch, 3) uint8 of crank
    angles q (*batch, 3) (absolute) at poses x, y, alpha (broadcast against *batch), for the
    fields the robot has (0 where it has none)."""
    q, x, y, alpha = _prepared(q, x, y, alpha)
    pts = Points(robot, q, x, y, alpha)
    return _failures(robot, pts, {"": pts.A}, [("", "", "")])[..., 0, :]


def mode_failures(robot, q_plus, q_minus, x, y, alpha, plus):
    """The bits of :func:`constraint_failures` (*batch, nm, 3) of the working modes whose elbow
    signs are ``plus`` (a concrete (nm, 3) bool array: True for sigma = +1), from the crank
    angles of both branches q_plus, q_minus (*batch, 3) (absolute) at poses x, y, alpha. Each
    leg is evaluated on an axis of its 2 branches and each pair of legs on a (2, 2) axis of
    branch pairs, then the modes pick their entries: for 8 modes about half the tests of one
    call per mode, in a graph the size of one configuration's."""
    q_plus, x, y, alpha = _prepared(q_plus, x, y, alpha)
    q_minus = jnp.broadcast_to(jax.lax.stop_gradient(jnp.asarray(q_minus, q_plus.dtype)), q_plus.shape)
    pts = Points(robot, q_plus, x, y, alpha)
    dt = q_plus.dtype
    base, l1 = jnp.asarray(robot.base, dt), jnp.asarray(robot.crank, dt)
    qb = jnp.stack([q_plus, q_minus], -1)                                      # (*b, 3, 2)
    A = [(base[i, 0] + l1[i] * jnp.cos(qb[..., i, :]), base[i, 1] + l1[i] * jnp.sin(qb[..., i, :])) for i in range(3)]
    one = _Expanded(pts, 1)                                                    # poses (*b, 1) against branches (*b, 2)
    limits = [_leg_limit_bits(robot, one, i, A[i]) for i in range(3)]
    plat, pairs = None, {}
    if robot.link_width is not None:
        w = jax.lax.stop_gradient(jnp.asarray(robot.link_width, dt))
        names = {f"B{i}": pts.B[i] for i in range(3)}
        plat_plane = _Plane({**names, **{f"a{i}": one.a[i] for i in range(3)}, **{f"A{i}": A[i] for i in range(3)}})
        plat = [_platform_hits(plat_plane, w, i, "") for i in range(3)]      # (*b, 2)
        two = _Expanded(pts, 2)
        for i, j in ((0, 1), (0, 2), (1, 2)):
            plane = _Plane({**names, **{f"a{k}": two.a[k] for k in range(3)},
                            f"A{i}": tuple(v[..., :, None] for v in A[i]),
                            f"A{j}": tuple(v[..., None, :] for v in A[j])})
            pairs[(i, j)] = _pair_hits(plane, w, i, j, "", "")                 # (*b, 2, 2): branch of i, of j
    rows = []
    for row in np.asarray(plus, bool).reshape(-1, 3):
        s = [0 if v else 1 for v in row]
        legs = []
        for i in range(3):
            bits = jnp.zeros(x.shape, jnp.uint8) if limits[i] is None else limits[i][..., s[i]]
            if plat is not None:
                hit = plat[i][..., s[i]]
                for j in range(3):
                    if j != i:
                        lo, hi = min(i, j), max(i, j)
                        hit = hit | pairs[(lo, hi)][..., s[lo], s[hi]]
                bits = bits | jnp.where(hit, jnp.uint8(int(Failure.INTERFERENCE)), jnp.uint8(0))
            legs.append(bits)
        rows.append(jnp.stack(legs, -1))
    return jnp.stack(rows, -2)


class _Expanded:
    """The pose-dependent points of ``pts`` with ``extra`` trailing axes of 1 (to broadcast
    against branch axes)."""

    def __init__(self, pts, extra):
        e = lambda v: v.reshape(v.shape + (1,) * extra)
        pair = lambda v: (e(v[0]), e(v[1]))
        self.B, self.p = pts.B, pts.p
        self.a, self.rp, self.ex = [pair(v) for v in pts.a], [pair(v) for v in pts.rp], pair(pts.ex)
