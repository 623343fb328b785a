"""Passive-joint limits and link interference in every validity mask, checked against
independent references (dense sampling with scipy's cdist, matplotlib's polygon test,
parametric segment intersection, angles of configurations built from known joint angles)."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import angle_diff, constructed_configuration, mode_index, random_geometry
from matplotlib.path import Path
from scipy.spatial.distance import cdist

import jaxik
import jaxik._ik as ik_module
import jaxik._interference as I
from jaxik import Failure
from jaxik._constraints import configuration_failures

TWO_PI = 2 * np.pi
N_SAMPLES = 200  # points per link in the brute-force distances


def member(q, lim):
    """Some q + 2 pi k lies in [lo, hi] (k the least with q + 2 pi k >= lo)."""
    lo, hi = lim[..., 0], lim[..., 1]
    return q + TWO_PI * np.ceil((lo - q) / TWO_PI) <= hi


def points_np(robot, q, pose):
    """B, A, a (3, 2) of one configuration, in numpy."""
    B, l1, p = (np.asarray(v, float) for v in (robot.base, robot.crank, robot.platform))
    x, y, al = pose
    R = np.array([[np.cos(al), -np.sin(al)], [np.sin(al), np.cos(al)]])
    A = B + l1[:, None] * np.stack([np.cos(q), np.sin(q)], -1)
    return B, A, np.array([x, y]) + p @ R.T


def sample(p, q, n=N_SAMPLES):
    t = np.linspace(0.0, 1.0, n)[:, None]
    return p + t * (q - p), np.linalg.norm(q - p) / (n - 1)


def seg_to_region(seg, h, tri):
    """Sampled distance from segment samples to the filled triangle, and its sampling error bound."""
    path = Path(np.vstack([tri, tri[:1]]))
    if path.contains_points(seg).any():
        return 0.0, h
    edges = [sample(tri[k], tri[(k + 1) % 3]) for k in range(3)]
    return min(cdist(seg, e).min() for e, _ in edges), h / 2 + max(he for _, he in edges) / 2


def intersect_param(p0, p1, q0, q1):
    """Whether two segments meet, by solving p0 + s (p1 - p0) = q0 + t (q1 - q0) (independent of
    the orientation tests of the code); parallel ones by projection."""
    M = np.column_stack([p1 - p0, q0 - q1])
    if abs(np.linalg.det(M)) < 1e-14:
        return False  # parallel: a measure-zero event in random draws
    s, t = np.linalg.solve(M, q0 - p0)
    return bool(0 <= s <= 1 and 0 <= t <= 1)


def brute_interference(robot, q, pose, width):
    """Per leg: True (hit), False (clear) or None (within the sampling error of touching)."""
    B, A, a = points_np(robot, q, pose)
    links = [[(B[i], A[i]), (A[i], a[i])] for i in range(3)]
    verdict = [[] for _ in range(3)]  # (distance, radius sum, error) per pair touching each leg

    def judge(d, rsum, err):
        return True if d <= rsum else (False if d > rsum + err + 1e-12 else None)

    zero = np.all(width == 0)
    for i, j in ((0, 1), (0, 2), (1, 2)):
        for k in range(2):
            for m in range(2):
                if zero:
                    v = intersect_param(*links[i][k], *links[j][m])
                else:
                    (s1, h1), (s2, h2) = sample(*links[i][k]), sample(*links[j][m])
                    v = judge(cdist(s1, s2).min(), 0.5 * (width[i, k] + width[j, m]), (h1 + h2) / 2)
                verdict[i].append(v)
                verdict[j].append(v)
    path = Path(np.vstack([a, a[:1]]))
    for i in range(3):
        jj, kk = (i + 1) % 3, (i + 2) % 3
        if zero:
            crank = path.contains_points([A[i], B[i]]).any() or any(
                intersect_param(B[i], A[i], a[e], a[(e + 1) % 3]) for e in range(3))
            verdict[i].append(bool(crank))
        else:
            seg, h = sample(B[i], A[i])
            verdict[i].append(judge(*seg_to_region(seg, h, a)[:1], 0.5 * width[i, 0], seg_to_region(seg, h, a)[1]))
        # the coupler enters the triangle at its own vertex
        u = (A[i] - a[i]) / np.linalg.norm(A[i] - a[i])
        into = bool(path.contains_point(a[i] + 1e-7 * u))
        w = width[i, 1]
        inside = bool(path.contains_point(A[i]))
        if zero:
            beyond = intersect_param(A[i], a[i], a[jj], a[kk])
        else:
            (s1, h1), (s2, h2) = sample(A[i], a[i]), sample(a[jj], a[kk])
            beyond = judge(cdist(s1, s2).min(), 0.5 * w, (h1 + h2) / 2)
        beyond = True if inside else beyond
        verdict[i].append(True if into else beyond)
    out = []
    for v in verdict:
        out.append(True if any(x is True for x in v) else (None if any(x is None for x in v) else False))
    return out


def random_configurations(rng, n_robots, n_poses, **fields):
    """Valid (robot, q (abs), pose, mode) of random robots; fields given as functions of rng."""
    found = []
    for _ in range(n_robots):
        robot = random_geometry(rng)
        x, y, al = rng.uniform(-1, 1, n_poses), rng.uniform(-1, 1, n_poses), rng.uniform(-np.pi, np.pi, n_poses)
        sol = jaxik.ik(robot, x, y, al)
        robot = robot.replace(**{k: f(rng) for k, f in fields.items()})
        for n, m in zip(*np.nonzero(np.asarray(sol.valid)), strict=True):
            found.append((robot, np.asarray(sol.q[n, m]), np.array([x[n], y[n], al[n]]), m))
    return found


def batch_bits(configs):
    """configuration_failures of many configurations of one robot structure, in one jit per robot."""
    out = []
    for robot, q, pose, _ in configs:
        out.append(configuration_failures(robot, jnp.asarray(q)[None], *(jnp.asarray(v)[None] for v in pose))[0])
    return np.asarray(jnp.stack(out))


# -- 1. link interference against brute force ----------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("zero_width", [False, True])
def test_interference_matches_brute_force(rng, zero_width):
    """INTERFERENCE bits per leg agree with dense sampling (widths > 0) or with an exact
    parametric intersection test (width 0) on random non-symmetric robots and configurations."""
    width = (lambda r: np.zeros((3, 2))) if zero_width else (lambda r: r.uniform(0.0, 0.2, (3, 2)))
    configs = random_configurations(rng, 8, 12, link_width=width)[:150]
    assert len(configs) >= 100
    bits = _bits_grouped(configs)
    hits = clear = unclear = 0
    for (robot, q, pose, _), b in zip(configs, bits, strict=True):
        expect = brute_interference(robot, q, pose, np.asarray(robot.link_width))
        for i in range(3):
            got = bool(b[i] & int(Failure.INTERFERENCE))
            assert int(b[i]) & ~int(Failure.INTERFERENCE) == 0
            if expect[i] is None:
                unclear += 1
                continue
            assert got == expect[i], (robot, q, pose, i, expect)
            hits += got
            clear += not got
    print("interference cases", hits, clear, unclear)
    assert hits >= 40 and clear >= 40 and unclear <= 0.05 * (hits + clear), (hits, clear, unclear)


def _bits_grouped(configs):
    """configuration_failures for a list of configurations: one vmapped call over the stacked
    robots (one compilation)."""
    robots = jaxik.Manipulator.stack([c[0] for c in configs])
    q = jnp.asarray(np.stack([c[1] for c in configs]))
    pose = np.stack([c[2] for c in configs])
    f = jax.jit(jax.vmap(lambda r, q, x, y, a: configuration_failures(r, q, x, y, a)))
    return np.asarray(f(robots, q, *(jnp.asarray(pose[:, k]) for k in range(3))))


def test_segment_distance_exact_cases():
    """Closed-form distances on hand-made crossing, parallel, collinear, touching and
    zero-length segments (values worked out by hand), finite gradients everywhere."""
    P = lambda *v: (jnp.asarray(v[0], float), jnp.asarray(v[1], float))
    cases = [  # p0, p1, q0, q1, distance
        ((0, 0), (2, 0), (1, -1), (1, 1), 0.0),          # crossing
        ((0, 0), (2, 0), (0, 1), (2, 1), 1.0),           # parallel, overlapping in x
        ((0, 0), (2, 0), (3, 1), (5, 1), np.sqrt(2)),    # parallel, apart
        ((0, 0), (2, 0), (3, 0), (5, 0), 1.0),           # collinear, apart
        ((0, 0), (2, 0), (1, 0), (5, 0), 0.0),           # collinear, overlapping
        ((0, 0), (2, 0), (2, 0), (3, 4), 0.0),           # touching at an end
        ((0, 0), (0, 0), (3, 4), (3, 4), 5.0),           # two points
        ((1, 1), (1, 1), (0, 0), (2, 0), 1.0),           # point and segment
        ((0, 0), (2, 0), (1, 0.5), (3, 2), 0.5),         # T-shaped near miss
    ]
    arr = np.array([[*c[0], *c[1], *c[2], *c[3]] for c in cases], float)
    dist = lambda v: I.segment_distance(P(v[..., 0], v[..., 1]), P(v[..., 2], v[..., 3]),
                                        P(v[..., 4], v[..., 5]), P(v[..., 6], v[..., 7]))
    np.testing.assert_allclose(np.asarray(jax.jit(dist)(jnp.asarray(arr))), [c[4] for c in cases], atol=1e-15)
    g = jax.grad(lambda v: jnp.sum(dist(v)))(jnp.asarray(arr))
    assert np.all(np.isfinite(np.asarray(g)))


# -- 2. passive joint angles and their limits ----------------------------------------------------

@pytest.mark.slow
def test_passive_angles_of_constructed_configurations(rng):
    """Configurations built from known elbow angles phi: the elbow angle is phi, the platform
    joint angle alpha + angle(-p_i) - (q_i + phi_i) (wrapped), and ik(elbow=True) agrees."""
    made = [constructed_configuration(rng) for _ in range(20)]
    robots = jaxik.Manipulator.stack([m[0] for m in made])
    poses, qs = np.stack([m[1] for m in made]), np.stack([m[2] for m in made])
    e, p = jax.jit(jax.vmap(I.passive_angles))(robots, qs, *poses.T)
    rel = np.stack([_constructed_phi(r, pose, q) for r, pose, q, _ in made])
    pv = np.stack([np.asarray(m[0].platform) for m in made])
    np.testing.assert_allclose(angle_diff(np.asarray(e), rel), 0, atol=1e-12)
    expect_p = angle_diff(poses[:, 2:] + np.arctan2(-pv[..., 1], -pv[..., 0]), qs + rel)
    np.testing.assert_allclose(angle_diff(np.asarray(p), expect_p), 0, atol=1e-12)
    for (robot, pose, _q, sigma), r in zip(made[:5], rel[:5], strict=True):
        sol = jaxik.ik(robot, *pose, mode=mode_index(sigma), elbow=True)
        np.testing.assert_allclose(angle_diff(np.asarray(sol.elbow), r), 0, atol=1e-12)


def _constructed_phi(robot, pose, q):
    """The relative elbow angle of a configuration in numpy: the coupler's absolute direction
    (atan2 of a - A) less the crank angle, wrapped."""
    B, A, a = points_np(robot, q, pose)
    u = a - A
    return angle_diff(np.arctan2(u[:, 1], u[:, 0]), q)


def test_platform_joint_angle_where_a_vertex_is_the_working_point():
    """p_i = 0: the reference direction is the platform's x axis, R(alpha) e_x."""
    robot = jaxik.Manipulator(base=[[0, 0], [2, 0], [1, 2]], crank=1.0, coupler=1.0,
                              platform=[[0, 0], [0.3, 0], [0.1, 0.3]])
    q = jnp.array([0.3, 2.0, -1.5])
    sol_e, sol_p = I.passive_angles(robot, q, 0.8, 0.6, 0.4)
    A = np.array([np.cos(0.3), np.sin(0.3)])
    u = np.array([0.8, 0.6]) - A
    assert np.isfinite(float(sol_p[0]))
    np.testing.assert_allclose(float(angle_diff(float(sol_p[0]), 0.4 - np.arctan2(u[1], u[0]))), 0, atol=1e-14)


def test_passive_limits_bits(rng):
    """ELBOW_LIMIT / PLATFORM_JOINT_LIMIT set exactly where the angle is outside its interval
    modulo 2 pi (intervals shifted by whole turns), on random configurations."""
    lims = lambda r: (lambda lo: np.stack([lo, lo + r.uniform(1.0, 5.0, 3)], -1) + TWO_PI * r.integers(-2, 3, (3, 1)))(
        r.uniform(-np.pi, np.pi, 3))
    configs = random_configurations(rng, 4, 15, elbow_limits=lims, platform_joint_limits=lims)[:120]
    bits = _bits_grouped(configs)
    seen = set()
    for (robot, q, pose, _), b in zip(configs, bits, strict=True):
        B, A, a = points_np(robot, q, pose)
        rel = _constructed_phi(robot, pose, q)
        pv = np.asarray(robot.platform)
        plat = angle_diff(pose[2] + np.arctan2(-pv[:, 1], -pv[:, 0]), q + rel)
        e_out = ~member(rel, np.asarray(robot.elbow_limits))
        p_out = ~member(plat, np.asarray(robot.platform_joint_limits))
        np.testing.assert_array_equal((b & int(Failure.ELBOW_LIMIT)) != 0, e_out)
        np.testing.assert_array_equal((b & int(Failure.PLATFORM_JOINT_LIMIT)) != 0, p_out)
        seen.update(zip(e_out.tolist(), p_out.tolist(), strict=True))
    assert seen == {(False, False), (False, True), (True, False), (True, True)}


def test_coupler_against_its_own_platform_by_hand():
    """Platform a_1 = (0, 0), a_2 = (0.5, 0), a_3 = (0.25, 0.4); coupler 1 of width 0.1 ends at
    a_1. Along the outside of edge a_1 a_2 at -0.1 rad it passes a_2 at 0.5 sin 0.1 = 0.0499 <
    0.05 (hit), at -0.2 rad at 0.0993 (clear: its overlap at a_1 is the joint); pointing along
    -x it is 0.424 from the opposite edge (clear); into the interior angle, long or short (its
    elbow inside), it crosses the platform (hit)."""
    plat = [[0.0, 0.0], [0.5, 0.0], [0.25, 0.4]]
    cases = [((np.cos(-0.1), np.sin(-0.1)), True), ((np.cos(-0.2), np.sin(-0.2)), False), ((-1.0, 0.0), False),
             ((0.8, 0.4), True), ((0.1, 0.05), True)]
    got = []
    for A1, _ in cases:
        pts = {f"a{k}": tuple(jnp.asarray(v) for v in plat[k]) for k in range(3)}
        pts["A0"] = tuple(jnp.asarray(v) for v in A1)
        pts["B0"] = tuple(jnp.asarray(6.0 * v) for v in A1)  # the crank (width 0) continues the coupler outwards
        w = jnp.asarray([[0.0, 0.1]] * 3)
        got.append(bool(I._platform_hits(I._Plane(pts), w, 0, "")))
    assert got == [c[1] for c in cases]


# -- 3. every validity mask ----------------------------------------------------------------------

def _robots():
    """A non-symmetric robot near the paper's layout, without and with the new constraints."""
    r = np.random.default_rng(0)
    plain = jaxik.Manipulator(base=np.array([[0, 0], [1, 0], [0.5, 0.87]]) + r.uniform(-0.1, 0.1, (3, 2)),
                              crank=r.uniform(0.6, 0.9, 3), coupler=r.uniform(0.6, 0.9, 3),
                              platform=(np.array([[-0.25, 0.02], [0.15, -0.22], [0.12, 0.2]])
                                        + r.uniform(-0.05, 0.05, (3, 2))))
    return plain, plain.replace(link_width=[[0.04, 0.03], [0.05, 0.02], [0.03, 0.06]],
                                elbow_limits=[[-2.8, 2.8], [0.2, 3.0], [-3.0, 3.0]])


@pytest.fixture(scope="module")
def constrained():
    """(plain robot, constrained robot, a sweep of the constrained one over all 8 modes)."""
    plain, robot = _robots()
    return plain, robot, jaxik.sweep(robot, x=(-1.5, 1.5, 18), y=(-1.5, 1.5, 18), alpha=(-3.0, 3.0, 7),
                                     error_maps=False)


@pytest.mark.slow
def test_every_mask_agrees_with_configuration_failures(constrained):
    """ik (valid, failed), sweep, ik_path, ik_position and position_path use the same constraints:
    ik's masks are the plain robot's less configuration_failures; the sweep's bits are ik's; an
    ik_path's valid is ik's in its mode; ik_position returns only configurations that ik accepts
    in the mode and orientation it chose (position_path runs the same search and costs)."""
    plain, robot, ws = constrained
    X, Y, AL = ws.x[:, None, None], ws.y[None, :, None], ws.alpha[None, None, :]
    grid = np.stack(np.broadcast_arrays(X, Y, AL), -1)                                 # (nx, ny, na, 3)
    # The orientations to check ik_position against (below): its chosen one, then a scan of 73.
    px, py = ws.x[::3, None], ws.y[None, ::3]
    pos = jaxik.ik_position(robot, px, py, batch_size=16)
    alphas = np.concatenate([np.where(pos.valid, pos.alpha, 0.0)[..., None],
                             np.broadcast_to(np.linspace(-np.pi, np.pi, 73), px.shape[:1] + py.shape[1:] + (73,))], -1)
    scanned = np.stack(np.broadcast_arrays(px[..., None], py[..., None], alphas), -1)  # (nx, ny, 74, 3)
    # One ik call of the constrained robot for both (one compilation).
    poses = np.concatenate([grid.reshape(-1, 3), scanned.reshape(-1, 3)])
    every = jaxik.ik(robot, *poses.T, reasons=True)
    cut = grid[..., 0].size
    sol = type(every)(*(None if v is None else np.asarray(v)[:cut].reshape(grid.shape[:-1] + v.shape[1:])
                        for v in every))
    sol0 = jaxik.ik(plain, X, Y, AL, reasons=True)
    q0 = np.where(np.asarray(sol0.valid)[..., None], np.asarray(sol0.q), 0.0)
    bits = np.asarray(jax.jit(configuration_failures)(robot, q0, X[..., None], Y[..., None], AL[..., None]))
    expect = np.asarray(sol0.valid) & ~np.any(bits != 0, -1)
    np.testing.assert_array_equal(np.asarray(sol.valid), expect)
    reach = np.all(np.asarray(sol0.failed) & int(Failure.REACH) == 0, -1, keepdims=True)
    np.testing.assert_array_equal(np.asarray(sol.failed), np.asarray(sol0.failed) | np.where(reach, bits, 0))
    assert expect.sum() >= 100 and expect.sum() < 0.9 * np.asarray(sol0.valid).sum()
    per_mode = expect.sum((0, 1, 2))
    assert len(set(per_mode.tolist())) >= 4, per_mode  # the modes differ
    packed = (expect.astype(np.uint8) << np.arange(8, dtype=np.uint8)).sum(-1, dtype=np.uint8)
    np.testing.assert_array_equal(ws.reachable, packed)
    # a path through the grid in the mode with most valid poses
    m = int(np.argmax(per_mode))
    path = np.stack(np.broadcast_arrays(ws.x, ws.y[5], ws.alpha[3]), -1)
    jp = jaxik.ik_path(robot, path, m)
    np.testing.assert_array_equal(np.asarray(jp.valid), expect[:, 5, 3, m])
    # position-only IK: every configuration returned is one ik accepts
    both = np.asarray(every.valid)[cut:].reshape(scanned.shape[:-1] + (8,))            # (nx, ny, 74, 8)
    check, scan = both[..., 0, :], both[..., 1:, :]
    v, mode = np.asarray(pos.valid), np.maximum(np.asarray(pos.mode), 0)
    assert v.sum() > 3 and np.all(np.take_along_axis(check, mode[..., None], -1)[..., 0][v])
    # ... and it finds one wherever some scanned orientation is valid in some mode
    assert np.all(v[scan.any((-1, -2))])


@pytest.mark.slow
def test_fast_path_unchanged_for_robots_without_the_fields(monkeypatch):
    """A robot without elbow/platform joint limits or link widths never evaluates the new
    constraints (ik, ik_path, sweep); one with them does (the probe is live)."""
    def boom(*_):
        raise AssertionError("constraints evaluated")

    monkeypatch.setattr(ik_module, "mode_failures", boom)
    for name in ("constraint_failures", "mode_failures"):
        monkeypatch.setattr(I, name, boom)
    plain = jaxik.Manipulator.paper()
    xs = np.linspace(0.2, 0.8, 13)  # shapes used nowhere else: a fresh trace
    jaxik.ik(plain, xs, 0.4, 0.1, reasons=True)
    jaxik.ik_path(plain, np.stack(np.broadcast_arrays(xs, 0.4, 0.1), -1)[None], 3)
    jaxik.sweep(plain, x=(0.1, 0.9, 13), y=(0.1, 0.9, 11), alpha=[0.1, 0.2, 0.3], error_maps=False)
    with pytest.raises(AssertionError, match="constraints evaluated"):
        jaxik.ik(plain.replace(link_width=0.01), xs, 0.4, 0.1)
    with pytest.raises(AssertionError, match="constraints evaluated"):
        jaxik.ik_path(plain.replace(elbow_limits=[[-3, 3]] * 3),
                      np.stack(np.broadcast_arrays(xs, 0.4, 0.1), -1)[None], 3)


@pytest.mark.slow
def test_gradients_finite_with_constraints():
    """Gradients of the valid joint angles with respect to the geometry and the pose stay finite
    with the new constraints on (the bits carry no gradient)."""
    robot = _robots()[1]
    xs = jnp.linspace(0.0, 1.0, 9)

    def f(r, x):
        sol = jaxik.ik(r, x, 0.2, 0.3)
        return jnp.sum(jnp.where(sol.valid[..., None], sol.q, 0.0)), sol.valid

    (g_r, g_x), valid = jax.grad(f, argnums=(0, 1), has_aux=True)(robot, xs)
    assert np.asarray(valid).any()
    for leaf in jax.tree.leaves((g_r, g_x)):
        assert np.all(np.isfinite(np.asarray(leaf)))


@pytest.mark.slow
def test_mode_workspaces_figure(constrained):
    """plot.mode_workspaces: 8 panels whose titles carry each mode's areas (which differ), no
    overlapping or clipped text, every axis labelled with a unit."""
    from test_figures_layout import _labelled, layout_problems

    from jaxik import plot

    _, robot, ws = constrained
    fig = plot.mode_workspaces(robot, alpha=float(ws.alpha[3]), ws=ws)
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert len(axes) == 8
    titles = [ax.get_title() for ax in axes]
    k = 3
    for m, t in enumerate(titles):
        assert f"{ws.area(ws.constant_orientation(k, m)):.3g}" in t and f"{ws.area(ws.maximal(m)):.3g}" in t, t
    assert len({t.split(")", 1)[1] for t in titles}) > 2  # the areas differ between modes
    assert layout_problems(fig) == []
    assert not [m for ax in axes for m in _labelled(ax)]
    with pytest.raises(ValueError, match="all 8 modes"):
        plot.mode_workspaces(robot, ws=dataclasses.replace(ws, modes=ws.modes[:2]))  # as a sweep of modes 0, 1


@pytest.mark.slow
def test_public_passive_joint_angles_take_joint_readings_and_differentiate(rng):
    """jaxik.passive_joint_angles: joint readings (offsets added), broadcast poses, the angles of
    the base function, finite gradients; bad shapes raise before work."""
    robot, pose, q, sigma = constructed_configuration(rng)
    offsets = np.array([0.1, -0.2, 0.3])
    shifted = robot.replace(joint_offsets=offsets)
    e, p = jaxik.passive_joint_angles(shifted, (q - offsets)[None], *(np.full(1, v) for v in pose))
    e0, p0 = I.passive_angles(robot, jnp.asarray(q), *pose)
    np.testing.assert_allclose(angle_diff(np.asarray(e[0]), np.asarray(e0)), 0, atol=1e-12)
    np.testing.assert_allclose(angle_diff(np.asarray(p[0]), np.asarray(p0)), 0, atol=1e-12)
    g = jax.grad(lambda r, a: jnp.sum(jnp.stack(jaxik.passive_joint_angles(r, jnp.asarray(q), pose[0], pose[1], a))),
                 argnums=(0, 1))(robot, pose[2])
    assert all(np.all(np.isfinite(np.asarray(v))) for v in jax.tree.leaves(g))
    with pytest.raises(ValueError, match="passive_joint_angles"):
        jaxik.passive_joint_angles(robot, np.zeros(2), 0.0, 0.0, 0.0)
