"""Direct kinematics on degenerate configurations: parallelogram leg pairs, lengths
spanning decades, type-II singular poses (double roots), alpha = pi, similar elbow and
platform triangles, self-motions. Each case is built around a known pose on a random robot;
the pose must come back (and, where the independent scan applies, every mode it finds)."""

import numpy as np
from fk_reference import scan_solutions
from helpers import angle_diff

import jaxik
from jaxik._numerics import RANGE_RATIO


def rot(a):
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


def unit(t):
    return np.stack([np.cos(t), np.sin(t)], -1)


def robot_from_elbows(rng, S, alpha, p, A, l1=None):
    """The robot whose elbows are A (3, 2) at actuated angles q drawn at random, with couplers
    closing the loops at pose (S, alpha): (robot, pose (3,), q (3,))."""
    a = S + p @ rot(alpha).T
    l2 = np.linalg.norm(a - A, axis=1)
    l1 = rng.uniform(0.3, 1.5, 3) if l1 is None else l1
    q = rng.uniform(-np.pi, np.pi, 3)
    B = A - l1[:, None] * unit(q)
    return jaxik.Manipulator(base=B, crank=l1, coupler=l2, platform=p), np.array([S[0], S[1], alpha]), q


def random_pose(rng):
    return rng.uniform(-1, 1, 2), rng.uniform(-np.pi, np.pi), rng.uniform(-0.6, 0.6, (3, 2))


def solve(robot, q):
    dk = jaxik.fk(robot, q)
    v = np.asarray(dk.valid)
    return dk, np.asarray(dk.pose)[v], np.asarray(dk.uncertain)[v]


def contains(found, pose, tol):
    if len(found) == 0:
        return False
    d = np.abs(found - pose)
    d[:, 2] = np.abs(angle_diff(found[:, 2], pose[2]))
    return bool(np.any(np.all(d < tol, -1)))


def closes(robot, q, found, tol=1e-10):
    res = np.asarray(jaxik.closure_residual(robot, np.broadcast_to(q, (len(found), 3)), *found.T))
    return np.abs(res).max(initial=0) <= tol


def same_set(robot, q, found, order=(0, 1, 2), tol=1e-6):
    """found equals the independent scan's modes (legs given to the scan in ``order``)."""
    o = list(order)
    ref = scan_solutions(*(np.asarray(v)[o] for v in (robot.base, robot.crank, robot.coupler, robot.platform)),
                         np.asarray(q)[o])
    return (len(ref) == len(found) and all(contains(found, r, tol) for r in ref)
            and all(contains(ref, f, tol) for f in found))


def scaled_det_a(robot, q, pose):
    """det A with rows divided by l2_i and the orientation column by the platform's RMS radius
    about its centroid (NumPy)."""
    A = np.asarray(robot.base) + np.asarray(robot.crank)[:, None] * unit(np.asarray(q))
    p = np.asarray(robot.platform)
    rp = p @ rot(pose[2]).T
    d = pose[:2] + rp - A
    radius = np.sqrt(np.mean(np.sum((p - p.mean(0)) ** 2, -1)))
    rows = np.stack([d[:, 0], d[:, 1], (rp[:, 0] * d[:, 1] - rp[:, 1] * d[:, 0]) / radius], -1)
    return np.linalg.det(rows / np.asarray(robot.coupler)[:, None])


def test_parallelogram_leg_pairs_on_random_robots():
    """Two legs with one coupler vector at the pose: both line-circle intersections are modes."""
    rng = np.random.default_rng(17)
    for k in range(40):
        S, alpha, p = random_pose(rng)
        a = S + p @ rot(alpha).T
        i, j = [(0, 1), (0, 2), (1, 2)][k % 3]
        v = rng.uniform(0.4, 1.2) * unit(rng.uniform(-np.pi, np.pi))
        A = a - rng.uniform(0.4, 1.2, 3)[:, None] * unit(rng.uniform(-np.pi, np.pi, 3))
        A[i], A[j] = a[i] - v, a[j] - v
        robot, pose, q = robot_from_elbows(rng, S, alpha, p, A)
        dk, found, _ = solve(robot, q)
        assert contains(found, pose, 1e-9), (k, pose, found)
        assert closes(robot, q, found)
        # The scan's circles 1 and 2 coincide when legs 1, 2 are the pair: give it the pair last.
        order = [m for m in range(3) if m not in (i, j)] + [i, j]
        assert same_set(robot, q, found, order), (k, found)


def test_parallelogram_on_an_equal_base_and_platform_side_and_on_the_paper_robot():
    base = [[0, 0], [3, 0], [1.5, 3]]
    robot = jaxik.Manipulator(base=base, crank=[1, 1, 1], coupler=[2, 2, 2],
                              platform=[[0, 0], [3, 0], [1.5, 2.598076211353316]])
    q = np.array([2.089405726355745, 2.089405726355745, 2.0719662437872106])
    for e in (0.0, 1e-12, 1e-9, 1e-6):
        _, found, _ = solve(robot, q + [0, e, 0])
        assert len(found) == 6, (e, found)
        assert contains(found, np.array([1.5, 1.0, 0.0]), 1e-9 + 1e3 * e)  # moves 62 e
    # The paper robot: legs i, j with the same coupler vector at random orientations.
    paper = jaxik.Manipulator.paper()
    rng = np.random.default_rng(5)
    for k in range(12):
        i, j = [(0, 1), (0, 2), (1, 2)][k % 3]
        alpha = rng.uniform(-np.pi, np.pi)
        a_rel = np.asarray(paper.platform) @ rot(alpha).T
        # a_i - A_i = a_j - A_j = v with |A - B| = 1: choose S so that elbow i is reachable.
        for _ in range(200):
            S, v = rng.uniform(-0.2, 1.2, 2), unit(rng.uniform(-np.pi, np.pi))
            A = S + a_rel - v
            if all(abs(np.linalg.norm(A[m] - np.asarray(paper.base)[m]) - 1) < 1 for m in (i, j)):
                break
        sol = jaxik.ik(paper, S[0], S[1], alpha)
        qs = np.asarray(sol.q)[np.asarray(sol.valid)]
        A_all = np.asarray(paper.elbows(qs))                            # (m, 3, 2)
        d = S + a_rel - A_all
        pick = np.all(np.abs(d[:, i] - d[:, j]) < 1e-9, -1)               # the parallelogram working modes
        for qq in qs[pick]:
            _, found, _ = solve(paper, qq)
            assert contains(found, np.array([S[0], S[1], alpha]), 1e-9), (k, found)


def test_lengths_spanning_decades():
    """Crank, coupler and platform lengths log-uniform over 1e-3 .. 1e3 (ratio 1e6): inside the
    supported range (platform diameter <= 1e3 x shortest coupler) the pose always comes back;
    outside it every pose found is flagged uncertain."""
    robot = jaxik.Manipulator(base=[[-561.472, 826.816], [-0.531, 0.152], [933.9, 354.912]],
                              crank=[1e-3, 1, 1e3], coupler=[1e3, 1e-3, 1], platform=[[1, 0], [0, 1], [-1, 0]])
    q = np.asarray(jaxik.ik(robot, 0.0, 0.0, 0.0, mode=0).q)
    _, found, _ = solve(robot, q)
    assert contains(found, np.zeros(3), 1e-9), found
    rng = np.random.default_rng(1)
    missed, inside = [], 0
    for k in range(120):
        logu = lambda n: 10.0 ** rng.uniform(-3, 3, n)
        ls = logu(1)[0]
        S, alpha = rng.uniform(-1, 1, 2) * ls, rng.uniform(-np.pi, np.pi)
        p = rng.uniform(-1, 1, (3, 2)) * logu(1)
        l2, l1 = logu(3), logu(3)
        a = S + p @ rot(alpha).T
        A = a - l2[:, None] * unit(rng.uniform(-np.pi, np.pi, 3))
        robot, pose, q = robot_from_elbows(rng, S, alpha, p, A, l1)
        size = l1.max() + l2.max() + np.abs(np.asarray(robot.base)).max() + np.abs(p).max()
        _, found, unc = solve(robot, q)
        diameter = max(np.linalg.norm(p[i] - p[j]) for i, j in ((0, 1), (0, 2), (1, 2)))
        if diameter <= 1e3 * l2.min():
            inside += 1
            if not contains(found, pose, np.array([1e-9 * size, 1e-9 * size, 1e-6])):
                missed.append((k, pose, found))
        if diameter > RANGE_RATIO * l2.min():
            assert np.all(unc), (k, found, unc)
    assert not missed and inside >= 80, (inside, missed)


def test_a_wide_robot_that_misses_a_mode_is_flagged():
    # Platform diameter 990 x the shortest coupler, beyond RANGE_RATIO; fk finds 3
    # of the 4 modes (the fourth, (-0.037651, -0.255249, 0.7860949), closes to 1e-14 with
    # det A = 2.4, its root within 1e-3 rad of another). Outside RANGE_RATIO: all flagged.
    robot = jaxik.Manipulator(
        base=[[34.50937293634101, 2.339374610991458], [-25.023721425540476, -78.8413011924817],
              [-775.7675317197707, -666.3931695499708]],
        crank=[1.0648527425061698, 2.0940358495029825, 939.7269903317783],
        coupler=[0.15770814679812428, 0.11389849400563856, 1.57673348619826],
        platform=[[25.273881042908165, -23.192070427449373], [-75.34409510601658, -38.465161468026864],
                  [-83.89332699866593, 5.088150504997943]])
    dk = jaxik.fk(robot, [-1.9476446635660465, -2.1077667467772745, 0.7071071880441118])
    valid = np.asarray(dk.valid)
    assert valid.sum() >= 3 and np.all(np.asarray(dk.uncertain)[valid])


def test_type_two_singular_poses_are_found_and_flagged():
    """Coupler lines concurrent at a point C: det A = 0, a double root of the eliminant."""
    rng = np.random.default_rng(2)
    for k in range(30):
        S, alpha, p = random_pose(rng)
        a = S + p @ rot(alpha).T
        C = rng.uniform(-2, 2, 2)
        d = (a - C) / np.linalg.norm(a - C, axis=1)[:, None]
        A = a - rng.choice([-1, 1], 3)[:, None] * rng.uniform(0.4, 1.2, 3)[:, None] * d
        robot, pose, q = robot_from_elbows(rng, S, alpha, p, A)
        assert abs(scaled_det_a(robot, q, pose)) < 1e-12
        dk, found, unc = solve(robot, q)
        assert contains(found, pose, 1e-6), (k, pose, found)
        at = [m for m in range(len(found)) if contains(found[m:m + 1], pose, 1e-6)]
        assert np.all(unc[at]), (k, found, unc)
        assert closes(robot, q, found)
        assert not bool(dk.self_motion)


def test_alpha_pi_and_similar_triangles():
    """Poses at alpha = pi; elbow triangles similar to the platform (directly or mirrored),
    where the sextic's degree drops: the pose comes back and the scan agrees."""
    rng = np.random.default_rng(3)
    for k in range(30):
        S, alpha, p = random_pose(rng)
        kind = k % 3
        if kind == 0:
            alpha = np.pi
            A = S + p @ rot(alpha).T - rng.uniform(0.4, 1.2, 3)[:, None] * unit(rng.uniform(-np.pi, np.pi, 3))
        else:
            pm = p * [1, -1] if kind == 2 else p                          # mirrored or not
            A = rng.uniform(-1, 1, 2) + rng.uniform(0.5, 2) * pm @ rot(rng.uniform(-np.pi, np.pi)).T
        robot, pose, q = robot_from_elbows(rng, S, alpha, p, A)
        dk, found, unc = solve(robot, q)
        assert contains(found, pose, 1e-9), (k, pose, found)
        assert closes(robot, q, found)
        assert same_set(robot, q, found), (k, found)
        assert not bool(dk.self_motion)


def test_self_motions_are_reported():
    rng = np.random.default_rng(4)
    cases = []
    for k in range(12):
        S, alpha, p = random_pose(rng)
        a = S + p @ rot(alpha).T
        if k % 3 == 0:      # elbow triangle congruent to the platform, equal couplers: a circular translation
            A = a - rng.uniform(0.4, 1.2) * unit(rng.uniform(-np.pi, np.pi))
        elif k % 3 == 1:    # all platform vertices at one point: the platform turns freely
            p = np.broadcast_to(p[0], (3, 2)).copy()
            a = S + p @ rot(alpha).T
            A = a - rng.uniform(0.4, 1.2, 3)[:, None] * unit(rng.uniform(-np.pi, np.pi, 3))
        else:               # legs 2 and 3 on one elbow and one vertex: two constraints left
            p[2] = p[1]
            a = S + p @ rot(alpha).T
            A = a - rng.uniform(0.4, 1.2, 3)[:, None] * unit(rng.uniform(-np.pi, np.pi, 3))
            A[2] = A[1]
        robot, pose, q = robot_from_elbows(rng, S, alpha, p, A)
        dk, found, unc = solve(robot, q)
        cases.append((k, bool(dk.self_motion), len(found), found))
        assert bool(dk.self_motion), (k, found)
        assert 1 <= len(found) and np.all(unc), (k, found)
        assert closes(robot, q, found, 1e-9), (k, found)
        if k % 3 == 0:
            # The representative of the circular translation has the constructed orientation.
            assert np.any(np.abs(angle_diff(found[:, 2], alpha)) < 1e-9), (k, alpha, found)


def test_monte_carlo_counts_and_uncertain_flags():
    """Random robots and joint vectors: fk's modes are the scan's; well-conditioned poses
    are not flagged, nothing is a self-motion."""
    rng = np.random.default_rng(99)
    for k in range(60):
        while True:
            base = rng.uniform(-1.5, 1.5, (3, 2))
            if min(np.linalg.norm(base[i] - base[j]) for i, j in ((0, 1), (0, 2), (1, 2))) > 0.2:
                break
        robot = jaxik.Manipulator(base=base, crank=rng.uniform(0.3, 1.5, 3), coupler=rng.uniform(0.3, 1.5, 3),
                                  platform=rng.uniform(-0.5, 0.5, (3, 2)))
        q = rng.uniform(-np.pi, np.pi, 3)
        dk, found, unc = solve(robot, q)
        assert same_set(robot, q, found), (k, found)
        assert not bool(dk.self_motion)
        for f, u in zip(found, unc, strict=True):
            if abs(scaled_det_a(robot, q, f)) > 1e-4:
                assert not u, (k, f)
