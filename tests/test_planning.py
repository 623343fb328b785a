"""plan_path: every planned path is checked sample by sample by a NumPy checker written here from
CONVENTIONS.md (IK of each leg, det A, a polar scan for the type-II margin, joint limits); a
detour around a type-II island; goals in another region reported as none (confirmed by a NumPy
flood fill on a finer lattice); bad input refused before any work."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import jaxik

SIGNS = np.array(list(itertools.product((1, -1), repeat=3)), float)
#: A small lattice: few cells, one compiled shape for every test here.
N = (24, 24, 18)


# ---------------------------------------------------------------------------------------------
# The independent checker (NumPy, from CONVENTIONS.md)
# ---------------------------------------------------------------------------------------------

def _geometry(robot):
    return (np.asarray(robot.base, float), np.asarray(robot.crank, float), np.asarray(robot.coupler, float),
            np.asarray(robot.platform, float))


def numpy_ik(robot, pose, mode):
    """Crank angles q (N, 3), whether every leg reaches strictly (N,), and det A (N,)."""
    base, l1, l2, p = _geometry(robot)
    pose = np.asarray(pose, float)
    x, y, a = pose[:, 0], pose[:, 1], pose[:, 2]
    c, s = np.cos(a)[:, None], np.sin(a)[:, None]
    rpx, rpy = c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1]          # R(alpha) p_i, (N, 3)
    vx, vy = x[:, None] + rpx, y[:, None] + rpy                               # platform vertices a_i
    dx, dy = vx - base[:, 0], vy - base[:, 1]
    r = np.hypot(dx, dy)
    reach = (r > np.abs(l1 - l2)) & (r < l1 + l2)
    cos_g = np.clip((l1**2 - l2**2 + r**2) / (2 * l1 * np.where(r > 0, r, 1.0)), -1.0, 1.0)
    q = np.arctan2(dy, dx) - SIGNS[mode] * np.arccos(cos_g)
    ux, uy = vx - (base[:, 0] + l1 * np.cos(q)), vy - (base[:, 1] + l1 * np.sin(q))  # a_i - A_i
    rot = ux * (-rpy) + uy * rpx                                                # u^T E R p
    mat = np.stack([ux, uy, rot], -1)                                           # (N, 3, 3)
    return q, reach.all(-1), np.linalg.det(mat)


def numpy_limits_ok(robot, q):
    if robot.joint_limits is None:
        return np.ones(len(q), bool)
    lim = np.asarray(robot.joint_limits, float)
    off = 0.0 if robot.joint_offsets is None else np.asarray(robot.joint_offsets, float)
    lo, hi = lim[:, 0] + off, lim[:, 1] + off
    return np.all(np.mod(q - lo, 2 * np.pi) <= hi - lo + 1e-12, -1)


def margin_held(robot, pose, mode, margin, rays=48, rings=8):
    """(N,) bool: at each pose's orientation, det A keeps the pose's sign on a polar scan of the
    disc of radius ``margin`` (where the mode reaches)."""
    pose = np.asarray(pose, float)
    t = np.linspace(0.0, 2 * np.pi, rays, endpoint=False)
    rho = margin * np.linspace(0.0, 1.0, rings + 1)[1:] * (1 - 1e-9)
    off = (rho[:, None, None] * np.stack([np.cos(t), np.sin(t)], -1)[None]).reshape(-1, 2)
    pts = np.repeat(pose[:, None, :], len(off), 1).copy()
    pts[..., :2] += off
    _, reach, det = numpy_ik(robot, pts.reshape(-1, 3), mode)
    _, _, det0 = numpy_ik(robot, pose, mode)
    flip = (reach & (det * np.repeat(det0, len(off)) <= 0)).reshape(len(pose), -1)
    return ~flip.any(-1)


def wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def check_path(robot, res, start, goal, mode, margin, duration=1.0, dense=8, tol=1e-9):
    """Every sample: start and goal reached, same mode (legs reach), det A of the start's sign
    at the samples and on a linear resampling between them, the margin held, joint limits met,
    and the joint path's q matching NumPy's IK, its rates finite and matching differences."""
    assert res.status == jaxik.PlanStatus.FOUND, res.message
    poses = np.asarray(res.poses)
    assert np.allclose(poses[0], start, atol=tol)
    assert np.allclose(poses[-1, :2], goal[:2], atol=tol) and abs(wrap(poses[-1, 2] - goal[2])) < tol
    t = np.linspace(0.0, 1.0, dense + 1)[:-1]
    fine = np.concatenate([(poses[:-1, None] + t[:, None] * np.diff(poses, axis=0)[:, None]).reshape(-1, 3),
                           poses[-1:]])
    q, reach, det = numpy_ik(robot, fine, mode)
    assert reach.all(), "a leg out of reach (or stretched, folded) on the path"
    _, _, det0 = numpy_ik(robot, np.asarray(start, float)[None], mode)
    assert np.all(det * det0[0] > 0), "det A changes sign along the path (type II crossed)"
    assert numpy_limits_ok(robot, q).all()
    if margin > 0:
        assert margin_held(robot, poses, mode, margin).all(), "a sample closer than the margin to type II"
    assert np.all(np.asarray(res.margin) >= margin)
    jp = res.path
    assert bool(np.all(jp.valid))
    q_samples, _, _ = numpy_ik(robot, poses, mode)
    off = 0.0 if robot.joint_offsets is None else np.asarray(robot.joint_offsets, float)
    assert np.allclose(wrap(np.asarray(jp.q) - (q_samples - off)), 0.0, atol=max(1e-8, 100 * tol))
    q_dot, q_ddot = np.asarray(jp.q_dot), np.asarray(jp.q_ddot)
    assert np.isfinite(q_dot).all() and np.isfinite(q_ddot).all()
    assert np.allclose(q_dot[[0, -1]], 0.0, atol=tol), "the motion starts and ends at rest"
    dt = duration / (len(poses) - 1)
    fd = (np.unwrap(np.asarray(jp.q), axis=0)[2:] - np.unwrap(np.asarray(jp.q), axis=0)[:-2]) / (2 * dt)
    # central differences err by about dt^2 / 6 q''': q''' estimated from the accelerations' differences
    jerk = np.abs(np.diff(q_ddot, axis=0)).max() / dt
    assert np.max(np.abs(fd - q_dot[1:-1])) < 0.5 * jerk * dt**2 + 1e-3 * (np.abs(q_dot).max() + 1e-12)


# ---------------------------------------------------------------------------------------------
# Robots and cases
# ---------------------------------------------------------------------------------------------

def thin_annulus_robot():
    """Short cranks, long couplers, nothing symmetric: the mode's poses of one det A sign split
    into separate regions."""
    return jaxik.Manipulator(base=[[-0.2263, 0.0817], [0.9232, -0.1335], [0.5221, 0.926]],
                             crank=[0.405, 0.3071, 0.3897], coupler=[1.0635, 0.8307, 1.0549],
                             platform=[[-0.2942, 0.0333], [0.1438, -0.2876], [0.1675, 0.2773]])


def numpy_components(robot, mode, sign, n):
    """Labels (n) of the connected components (26 neighbours, alpha periodic) of the lattice
    nodes where the mode reaches with det A of ``sign`` (a flood fill), and the lattice axes."""
    box = jaxik.default_box(robot)
    x, y = np.linspace(box[0], box[1], n[0]), np.linspace(box[2], box[3], n[1])
    a = np.linspace(0.0, 2 * np.pi, n[2], endpoint=False)
    grid = np.stack(np.meshgrid(x, y, a, indexing="ij"), -1).reshape(-1, 3)
    _, reach, det = numpy_ik(robot, grid, mode)
    free = (reach & (det * sign > 0)).reshape(n)
    label = np.zeros(n, int)
    offsets = [o for o in itertools.product((-1, 0, 1), repeat=3) if o != (0, 0, 0)]
    count = 0
    for seed in zip(*np.nonzero(free), strict=True):
        if label[seed]:
            continue
        count += 1
        label[seed] = count
        stack = [seed]
        while stack:
            i, j, k = stack.pop()
            for di, dj, dk in offsets:
                m = (i + di, j + dj, (k + dk) % n[2])
                if 0 <= m[0] < n[0] and 0 <= m[1] < n[1] and free[m] and not label[m]:
                    label[m] = count
                    stack.append(m)
    return label, (x, y, a)


# The paper robot, mode 0, alpha = 0.3: an island of det A < 0 sits between these two poses.
DETOUR = ((0.1, 0.45, 0.3), (1.1, 0.45, 0.3))
# The thin-annulus robot, mode 0, det A > 0: two separate regions.
SPLIT = ((1.05047897, -0.5092286, 0.52359878), (0.54336952, -0.15585634, 3.92699082))


@pytest.fixture(scope="module")
def x64():
    jaxik.enable_x64()


def test_the_straight_line_of_the_detour_case_crosses_type_ii(x64):
    (s, g), t = DETOUR, np.linspace(0.0, 1.0, 101)[:, None]
    line = np.asarray(s) + t * (np.asarray(g) - np.asarray(s))
    _, reach, det = numpy_ik(jaxik.Manipulator.paper(), line, 0)
    assert reach.all() and det[0] > 0 and det[-1] > 0 and (det < 0).any()


@pytest.mark.slow
@pytest.mark.parametrize("margin", [0.0, 0.03])
def test_a_path_around_a_type_ii_island_is_found_and_checked(x64, margin):
    robot = jaxik.Manipulator.paper()
    start, goal = (np.asarray(v) for v in DETOUR)
    res = jaxik.plan_path(robot, start, goal, 0, margin=margin, n=N, samples=120, duration=2.0)
    check_path(robot, res, start, goal, 0, margin, duration=2.0)
    straight = np.linalg.norm((goal - start) * np.array([1, 1, 0.3]))
    assert float(res.length) > straight                  # a detour, not the straight line
    assert res.poses.shape == (120, 3) and res.margin.shape == (120,)


@pytest.mark.slow
def test_a_goal_in_another_region_of_the_same_sign_is_reported_as_none(x64):
    robot = thin_annulus_robot()
    start, goal = (np.asarray(v) for v in SPLIT)
    # The test's own flood fill, on a finer lattice, puts start and goal in different components.
    label, (x, y, a) = numpy_components(robot, 0, 1.0, (48, 48, 36))
    node = lambda p: (np.abs(x - p[0]).argmin(), np.abs(y - p[1]).argmin(), np.abs(wrap(a - p[2])).argmin())
    assert label[node(start)] and label[node(goal)] and label[node(start)] != label[node(goal)]
    res = jaxik.plan_path(robot, start, goal, 0, n=N)
    assert res.status == jaxik.PlanStatus.NO_PATH and res.status.name == "NO_PATH"
    assert "another singularity-free region" in res.message and "cusp" in res.message
    assert res.poses.shape == (0, 3) and res.path is None


@pytest.mark.slow
def test_a_path_inside_one_region_of_a_non_symmetric_robot(x64):
    robot = thin_annulus_robot()
    label, (x, y, a) = numpy_components(robot, 0, 1.0, (48, 48, 36))
    start = np.asarray(SPLIT[0])
    mine = label[np.abs(x - start[0]).argmin(), np.abs(y - start[1]).argmin(), np.abs(wrap(a - start[2])).argmin()]
    nodes = np.argwhere(label == mine)
    far = nodes[np.argmax(np.linalg.norm(np.stack([x[nodes[:, 0]], y[nodes[:, 1]]], -1) - start[:2], axis=1))]
    goal = np.array([x[far[0]], y[far[1]], a[far[2]]])
    res = jaxik.plan_path(robot, start, goal, 0, n=N, samples=80)
    if res.status == jaxik.PlanStatus.GOAL_INVALID:   # the far node is on the region's edge: step inwards
        goal = (goal + start) / 2
        res = jaxik.plan_path(robot, start, goal, 0, n=N, samples=80)
    check_path(robot, res, start, goal, 0, 0.0)


@pytest.mark.slow
def test_joint_limits_hold_along_the_path(x64):
    # Without limits the detour takes joint 3 to -1.58 (the goal's reading is -1.41): a lower
    # limit of -1.5 forces another path.
    paper = jaxik.Manipulator.paper()
    robot = jaxik.Manipulator(base=paper.base, crank=paper.crank, coupler=paper.coupler, platform=paper.platform,
                              joint_limits=[[-1.0, 1.0], [-1.0, 1.9], [-1.5, 2.4]])
    start, goal = (np.asarray(v) for v in DETOUR)
    free = jaxik.plan_path(paper, start, goal, 0, n=N, samples=60)
    assert np.asarray(free.path.q)[:, 2].min() < -1.5
    res = jaxik.plan_path(robot, start, goal, 0, n=N, samples=60)
    check_path(robot, res, start, goal, 0, 0.0)           # the checker tests the limits in NumPy


@pytest.mark.slow
def test_float32_plans_a_checked_path(x64):
    robot = jaxik.Manipulator.paper().astype(np.float32)
    start, goal = (np.asarray(v) for v in DETOUR)
    res = jaxik.plan_path(robot, start, goal, 0, margin=0.03, n=N, samples=60)
    assert res.poses.dtype == np.float32
    # float32 poses and joints: the checker's comparisons at float32's resolution
    check_path(robot, res, start, goal, 0, 0.03, tol=1e-6)


@pytest.mark.slow  # compiles the type-II distance (about 30 s)
def test_a_goal_of_the_other_det_sign_is_no_path(x64):
    robot = jaxik.Manipulator.paper()
    res = jaxik.plan_path(robot, DETOUR[0], (0.6, 0.45, 0.3), 0, n=N)   # inside the det A < 0 island
    assert res.status == jaxik.PlanStatus.NO_PATH and "other sign of det A" in res.message


@pytest.mark.slow  # compiles the type-II distance (about 30 s)
def test_an_unreachable_goal_is_goal_invalid(x64):
    res = jaxik.plan_path(jaxik.Manipulator.paper(), DETOUR[0], (5.0, 5.0, 0.0), 0, n=N)
    assert res.status == jaxik.PlanStatus.GOAL_INVALID and res.poses.shape == (0, 3)


@pytest.mark.parametrize("kwargs, match", [
    (dict(start=(np.nan, 0.4, 0.3)), "start must be finite"),
    (dict(goal=(0.5, np.inf, 0.3)), "goal must be finite"),
    (dict(goal=(0.5, 0.4)), "goal must be a pose"),
    (dict(mode=9), "mode"),
    (dict(mode=None), "give one working mode"),
    (dict(margin=-0.1), "margin must be >= 0"),
    (dict(margin=float("nan")), "margin must be a finite number"),
    (dict(samples=1), "samples must be an int >= 2"),
    (dict(samples=2.5), "samples must be an int >= 2"),
    (dict(duration=0.0), "duration must be positive"),
    (dict(n=(24, 24)), "n must be 3 ints"),
    (dict(box=(1.0, 0.0, 0.0, 1.0)), "box must be"),
    (dict(start=(5.0, 5.0, 0.0)), "start .* is not reachable in mode 0"),
])
def test_bad_input_is_refused_before_any_work(x64, kwargs, match):
    args = dict(start=DETOUR[0], goal=DETOUR[1], mode=0)
    args.update(kwargs)
    start, goal, mode = args.pop("start"), args.pop("goal"), args.pop("mode")
    with pytest.raises(ValueError, match=f"plan_path: {match}"):
        jaxik.plan_path(jaxik.Manipulator.paper(), start, goal, mode, **args)


@pytest.mark.slow
def test_a_start_closer_than_the_margin_is_refused(x64):
    # A pose next to the det A < 0 island: the NumPy scan finds type II within 0.2 of it.
    robot, start = jaxik.Manipulator.paper(), (0.3, 0.45, 0.3)
    assert not margin_held(robot, np.array([start]), 0, 0.2)[0]
    with pytest.raises(ValueError, match=r"plan_path: start .* from type II in mode 0, less than margin 0.2"):
        jaxik.plan_path(robot, start, DETOUR[1], 0, margin=0.2, n=N)


# ---------------------------------------------------------------------------------------------
# The command line
# ---------------------------------------------------------------------------------------------

def _plan_cli(tmp_path, *words):
    from jaxik.cli import main

    return main(["plan", *map(str, words), "--out", str(tmp_path / "path.csv")], standalone=False)


@pytest.mark.parametrize("words, match", [
    ((0.1, 0.45, 0.3, 1.1, 0.45, 0.3, "--mode", 9), "invalid choice"),
    ((0.1, 0.45, 0.3, 1.1, 0.45, 0.3, "--mode", 0, "--margin", -0.1), "--margin must be >= 0"),
    ((0.1, 0.45, 0.3, 1.1, 0.45, 0.3, "--mode", 0, "--samples", 1), "--samples must be at least 2"),
    ((0.1, 0.45, 0.3, 1.1, 0.45, "nan", "--mode", 0), "not a number"),
    ((5, 5, 0, 1.1, 0.45, 0.3, "--mode", 0), "start .* is not reachable in mode 0"),
])
def test_the_command_refuses_bad_input_with_status_2_and_writes_nothing(tmp_path, capsys, words, match):
    assert _plan_cli(tmp_path, *words) == 2
    assert __import__("re").search(match, capsys.readouterr().err)
    assert not (tmp_path / "path.csv").exists()


@pytest.mark.slow  # compiles the type-II distance (about 30 s)
def test_the_command_says_no_path_with_status_1_and_writes_nothing(tmp_path, capsys):
    assert _plan_cli(tmp_path, 0.1, 0.45, 0.3, 0.6, 0.45, 0.3, "--mode", 0, "--lattice", *N) == 1
    assert "no_path" in capsys.readouterr().err
    assert not (tmp_path / "path.csv").exists()


@pytest.mark.slow
def test_the_command_writes_the_path_as_csv(tmp_path):
    start, goal = DETOUR
    assert _plan_cli(tmp_path, *start, *goal, "--mode", 0, "--margin", 0.03, "--lattice", *N, "--samples", 50,
                     "--duration", 2) == 0
    with open(tmp_path / "path.csv") as f:
        header = f.readline().strip().split(",")
    table = np.loadtxt(tmp_path / "path.csv", delimiter=",", skiprows=1)
    assert header[:4] == ["t", "x", "y", "alpha"] and header[-1] == "margin" and table.shape == (50, len(header))
    assert np.allclose(table[[0, -1], 0], [0.0, 2.0]) and np.allclose(table[0, 1:4], start)
    q, reach, det = numpy_ik(jaxik.Manipulator.paper(), table[:, 1:4], 0)
    assert reach.all() and np.all(det > 0) and np.all(table[:, -1] >= 0.03)
    assert np.allclose(wrap(table[:, 4:7] - q), 0.0, atol=1e-8)


@pytest.mark.slow  # compiles the type-II distance (about 30 s)
def test_a_goal_equal_to_the_start_is_a_path_at_rest(x64):
    robot = jaxik.Manipulator.paper()
    res = jaxik.plan_path(robot, DETOUR[0], DETOUR[0], 0, n=N, samples=10)
    assert res.status == jaxik.PlanStatus.FOUND, res.message
    np.testing.assert_array_equal(np.asarray(res.poses), np.repeat(np.asarray([DETOUR[0]]), 10, axis=0))
    assert float(res.length) == 0 and not np.asarray(res.path.q_dot).any() and np.asarray(res.path.valid).all()
