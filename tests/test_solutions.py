"""jaxik._solutions: distinct configurations, the fixed-q1 branches, a deep pose and the forward
check along the legs, each against an expectation computed another way."""

import doctest
import itertools
import math

import numpy as np
import pytest
from helpers import assert_close

import jaxik
import jaxik._solutions


def _distinct_reference(q, valid, tol):
    """Distinct configurations of one pose by plain Python: a valid mode counts unless an earlier
    valid mode has every angle within tol, the differences wrapped with math.remainder."""
    kept = []
    for m in range(8):
        if valid[m] and not any(all(abs(math.remainder(q[m][i] - q[k][i], 2 * math.pi)) <= tol for i in range(3))
                                for k in kept):
            kept.append(m)
    return len(kept)


def test_distinct_solutions_against_a_plain_python_count():
    rng = np.random.default_rng(11)
    q = rng.uniform(-np.pi, np.pi, (50, 8, 3))
    valid = rng.uniform(size=(50, 8)) < 0.8
    for k in range(50):  # merge random pairs, some across the +-pi wrap
        for a, b in rng.integers(0, 8, (k % 5, 2)):
            q[k, b] = q[k, a] + rng.choice([0.0, 2 * np.pi, -2 * np.pi]) + rng.uniform(-1e-8, 1e-8, 3)
    got = np.asarray(jaxik.distinct_solutions(q, valid))
    want = [_distinct_reference(q[k].tolist(), valid[k].tolist(), 1e-6) for k in range(50)]
    assert got.tolist() == want
    assert got.shape == (50,) and len(set(want)) > 3


def test_distinct_solutions_of_the_paper_robot_merge_on_a_reach_edge():
    """Where one leg is stretched its two branches coincide: 8 modes give 4 configurations."""
    robot = jaxik.Manipulator.paper()
    b, l1, l2, p = (np.asarray(v, float) for v in (robot.base, robot.crank, robot.coupler, robot.platform))
    alpha, direction = 0.3, np.array([np.cos(1.0), np.sin(1.0)])
    R = np.array([[np.cos(alpha), -np.sin(alpha)], [np.sin(alpha), np.cos(alpha)]])
    S = b[0] + (l1[0] + l2[0] - 1e-12) * direction - R @ p[0]  # vertex 1 at full stretch of leg 1
    sol = jaxik.ik(robot, S[0], S[1], alpha)
    if np.asarray(sol.valid).all():
        assert int(jaxik.distinct_solutions(sol.q, sol.valid, tol=1e-5)) == 4
    inside = jaxik.ik(robot, 0.5, 0.3, 0.2)
    assert int(jaxik.distinct_solutions(inside.q, inside.valid)) == 8
    with pytest.raises(ValueError, match="distinct_solutions"):
        jaxik.distinct_solutions(np.zeros((4, 3)), np.ones(4, bool))


@pytest.mark.slow
@pytest.mark.parametrize("offsets", [None, [0.3, -0.2, 0.1]])
def test_fixed_q1_branches_close_the_chain_with_the_crank_held(offsets):
    """Every valid point: crank 1 reads q1, and the mechanism's points are rigid: |A_i - B_i| = l1,
    |a_i - A_i| = l2 (from the elbow and platform points, not from the IK's equations), in the
    chosen leg-2/3 branches; the two chain branches give different orientations."""
    robot = jaxik.Manipulator.paper()
    if offsets is not None:
        robot = robot.replace(joint_offsets=offsets)
    xs = ys = np.linspace(-0.5, 1.5, 21)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    q1 = np.pi / 4
    alphas = []
    for tau in (1, -1):
        br = jaxik.fixed_q1_branches(robot, xs, ys, q1, tau, (1, -1))
        v = np.asarray(br.valid)
        assert v.sum() > 20
        q, alpha = np.asarray(br.q)[v], np.asarray(br.alpha)[v]
        assert_close(q[:, 0], np.full(v.sum(), q1), 1e-12, what="held crank")
        crank = q + (0.0 if offsets is None else np.asarray(offsets))
        A = np.asarray(robot.base) + np.asarray(robot.crank)[:, None] * np.stack([np.cos(crank), np.sin(crank)], -1)
        a = np.asarray(jaxik.platform_vertices(robot, X[v], Y[v], alpha))
        assert_close(np.linalg.norm(A - np.asarray(robot.base), axis=-1), np.broadcast_to(robot.crank, A.shape[:2]),
                     1e-12)
        assert_close(np.linalg.norm(a - A, axis=-1), np.broadcast_to(robot.coupler, A.shape[:2]), 1e-10)
        sol = jaxik.ik(robot, X[v], Y[v], alpha)
        modes = [m for m in range(8) if tuple(jaxik.MODES[m][1:]) == (1, -1)]
        same = [np.abs(np.angle(np.exp(1j * (np.asarray(sol.q)[:, m] - q)))).max(-1) < 1e-9 for m in modes]
        assert (same[0] | same[1]).all()
        assert not np.asarray(br.valid)[~np.isfinite(np.asarray(br.alpha))].any()
        alphas.append(np.asarray(br.alpha))
    both = np.isfinite(alphas[0]) & np.isfinite(alphas[1])
    assert np.abs(np.angle(np.exp(1j * (alphas[0] - alphas[1]))))[both].max() > 0.1
    with pytest.raises(ValueError, match="tau"):
        jaxik.fixed_q1_branches(robot, xs, ys, q1, 0, (1, 1))


def _margins(robot, X, Y, A):
    """Reach margins by NumPy from the geometry: min(|d_i| - |l1 - l2|, l1 + l2 - |d_i|), d_i the
    vector from B_i to the platform vertex a_i."""
    b, l1, l2, p = (np.asarray(v, float) for v in (robot.base, robot.crank, robot.coupler, robot.platform))
    c, s = np.cos(A)[..., None], np.sin(A)[..., None]
    ax = X[..., None] + c * p[:, 0] - s * p[:, 1] - b[:, 0]
    ay = Y[..., None] + s * p[:, 0] + c * p[:, 1] - b[:, 1]
    d = np.hypot(ax, ay)
    return np.minimum(d - np.abs(l1 - l2), l1 + l2 - d).min(-1)


def test_inner_pose_has_the_largest_margin_of_its_grid():
    robot = jaxik.Manipulator.paper()
    x, y, alpha = jaxik.inner_pose(robot, n=15, n_alpha=6)
    assert np.asarray(jaxik.ik(robot, x, y, alpha).valid).all()
    xlo, xhi, ylo, yhi = jaxik.default_box(robot)
    X, Y, A = np.meshgrid(jaxik.grid_axis(xlo, xhi, 15), jaxik.grid_axis(ylo, yhi, 15),
                          np.linspace(-np.pi, np.pi, 6, endpoint=False), indexing="ij")
    best = _margins(robot, X, Y, A).max()
    assert _margins(robot, np.array(x), np.array(y), np.array(alpha)) == pytest.approx(best, abs=1e-12)
    tiny = jaxik.Manipulator(base=[[0, 0], [2.4, 0], [1.2, 2.0]], crank=[1, 1, 1], coupler=[0.2, 0.2, 0.2],
                             platform=[[-0.1, 0], [0.1, 0], [0, 0.1]])
    with pytest.raises(ValueError, match="empty workspace"):
        jaxik.inner_pose(tiny, n=9, n_alpha=4)


def test_leg_chain_error_is_the_chord_of_a_turned_joint():
    """A configuration built from its joint angles: the error is 0; turning leg i's elbow by d
    moves its vertex on a circle of radius l2 (chord 2 l2 sin(d/2)); turning its crank by d
    turns the whole leg about B_i (chord 2 |a_i - B_i| sin(d/2)); the other legs stay at 0."""
    rng = np.random.default_rng(5)
    for _ in range(5):
        S, alpha = rng.uniform(-1, 1, 2), rng.uniform(-np.pi, np.pi)
        p, l1, l2 = rng.uniform(-0.5, 0.5, (3, 2)), rng.uniform(0.3, 1.5, 3), rng.uniform(0.3, 1.5, 3)
        crank, phi, offsets = rng.uniform(-np.pi, np.pi, 3), rng.uniform(-3, 3, 3), rng.uniform(-1, 1, 3)
        R = np.array([[np.cos(alpha), -np.sin(alpha)], [np.sin(alpha), np.cos(alpha)]])
        a = S + p @ R.T
        A = a - l2[:, None] * np.stack([np.cos(crank + phi), np.sin(crank + phi)], -1)
        B = A - l1[:, None] * np.stack([np.cos(crank), np.sin(crank)], -1)
        robot = jaxik.Manipulator(base=B, crank=l1, coupler=l2, platform=p, joint_offsets=offsets)
        q = crank - offsets
        assert_close(jaxik.leg_chain_error(robot, q, phi, S[0], S[1], alpha), np.zeros(3), 1e-12)
        for i, d in itertools.product(range(3), (0.2, -1.3)):
            turn = np.eye(3)[i] * d
            chord = np.zeros(3)
            chord[i] = 2 * l2[i] * abs(np.sin(d / 2))
            assert_close(jaxik.leg_chain_error(robot, q, phi + turn, S[0], S[1], alpha), chord, 1e-12)
            chord[i] = 2 * np.linalg.norm(a[i] - B[i]) * abs(np.sin(d / 2))
            assert_close(jaxik.leg_chain_error(robot, q + turn, phi, S[0], S[1], alpha), chord, 1e-12)
    batch = jaxik.leg_chain_error(robot, np.tile(q, (4, 1)), np.tile(phi, (4, 1)), S[0], S[1], alpha)
    assert batch.shape == (4, 3)
    with pytest.raises(ValueError, match="leg_chain_error"):
        jaxik.leg_chain_error(robot, q, phi[:2], S[0], S[1], alpha)


@pytest.mark.slow
def test_docstring_examples_run():
    result = doctest.testmod(jaxik._solutions, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0


def test_inner_pose_and_distinct_solutions_take_their_options_by_keyword():
    """inner_pose(robot, *, n, n_alpha) and distinct_solutions(q, valid, *, tol): the grid
    sizes and the tolerance are keyword-only."""
    robot = jaxik.Manipulator.paper()
    assert len(jaxik._solutions.inner_pose(robot, n=5, n_alpha=2)) == 3
    with pytest.raises(TypeError):
        jaxik._solutions.inner_pose(robot, 5, 2)
    sol = jaxik.ik(robot, 0.5, 0.35, 0.5)
    assert int(jaxik._solutions.distinct_solutions(sol.q, sol.valid, tol=1e-6)) >= 1
    with pytest.raises(TypeError):
        jaxik._solutions.distinct_solutions(sol.q, sol.valid, 1e-6)
