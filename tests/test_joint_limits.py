"""Joint limits compared modulo 2 pi by ik, ik_position and sweep, checked against an
independent membership test; full-turn limits; limits under tracing."""


import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import random_geometry

import jaxik
from jaxik._legs import within_limits

TWO_PI = 2 * np.pi


def member(q, lim):
    """Independent reference: some q + 2 pi k lies in [lo, hi] (k the least with q + 2 pi k >= lo)."""
    lo, hi = lim[:, 0], lim[:, 1]
    k = np.ceil((lo - q) / TWO_PI)
    return q + TWO_PI * k <= hi


def with_limits(robot, lim):
    return jaxik.Manipulator(robot.base, robot.crank, robot.coupler, robot.platform, lim)


@pytest.mark.slow
def test_limits_are_compared_modulo_two_pi(rng):
    """ik, ik_position and sweep accept q where some q + 2 pi k is in [lo, hi], for intervals
    shifted by whole turns."""
    robot = random_geometry(rng)
    x, y, a = rng.uniform(-1, 1, 500), rng.uniform(-1, 1, 500), rng.uniform(-np.pi, np.pi, 500)
    free = jaxik.ik(robot, x, y, a)
    q_free, v_free = np.asarray(free.q), np.asarray(free.valid)
    assert v_free.mean() > 0.1
    base = np.stack([rng.uniform(-np.pi, np.pi, 3), rng.uniform(0.5, 4.0, 3)], -1)
    base[:, 1] += base[:, 0]
    for turns in (0, 1, -1, 2, 15, -15):
        lim = base + TWO_PI * np.array([turns, -turns, 3 * turns])[:, None]  # a different shift per joint
        sol = jaxik.ik(with_limits(robot, lim), x, y, a)
        with np.errstate(invalid="ignore"):
            expect = v_free & np.all(member(q_free, lim), -1)
        np.testing.assert_array_equal(np.asarray(sol.valid), expect, err_msg=f"turns {turns}")
        assert 0.005 < expect.mean() < v_free.mean()
    # The paper robot: [2, 4] shifted by a turn, [93.7, 95.7] = [93.7 - 30 pi, ...].
    paper = jaxik.Manipulator.paper()
    counts = [int(np.asarray(jaxik.ik(with_limits(paper, [lim] * 3), x, y, a).valid).sum())
              for lim in ([2, 4], [2 + TWO_PI, 4 + TWO_PI], [93.7, 95.7], [93.7 - 15 * TWO_PI, 95.7 - 15 * TWO_PI])]
    assert counts[0] == counts[1] > 0 and counts[2] == counts[3] > 0, counts


@pytest.mark.slow
def test_limits_modulo_in_ik_position_and_sweep(rng):
    robot = random_geometry(rng)
    box = (-2.5, 2.5, -2.5, 2.5)  # holds the reach of random_geometry's robots, mostly
    px, py = rng.uniform(box[0], box[1], 600), rng.uniform(box[2], box[3], 600)
    free = jaxik.ik_position(robot, px, py, method="crank", mode=2)
    q_free = np.asarray(free.q)
    # Limits that cut about half of each joint's range, shifted by different whole turns.
    centre, half = np.nanmedian(q_free, 0), 0.25 * (np.nanmax(q_free, 0) - np.nanmin(q_free, 0)) + 0.1
    lim = np.stack([centre - half, centre + half], -1) + TWO_PI * np.array([[7], [-3], [1]])
    limited = with_limits(robot, lim)
    # ik_position (the crank rule): validity = reach & the reference membership of its q. With
    # the mode fixed the criterion only ranks the rule's feasible orientations, so validity does
    # not depend on it: "limits", as test_position's crank rule on a robot with limits (one kernel).
    pos = jaxik.ik_position(limited, px, py, method="crank", mode=2, criterion="limits")
    with np.errstate(invalid="ignore"):
        expect = np.asarray(free.valid) & np.all(member(q_free, lim), -1)
    assert 0 < expect.sum() < np.asarray(free.valid).sum()
    np.testing.assert_array_equal(np.asarray(pos.valid), expect)
    # sweep: its bits against the reference membership of the free IK at the same poses, with
    # limits cutting the joint ranges (all modes). Grid, alphas and chunks as in test_workspace's
    # test_maps_match_pointwise_ik: one compiled sweep for both.
    xs, ys = jaxik.grid_axis(box[0], box[1], 13), jaxik.grid_axis(box[2], box[3], 11)
    X, Y, A = np.meshgrid(xs, ys, np.linspace(-3, 3, 7), indexing="ij")
    sol = jaxik.ik(robot, X, Y, A)
    q = np.asarray(sol.q)
    centre, half = np.nanmedian(q, (0, 1, 2, 3)), 0.3 * (np.nanmax(q, (0, 1, 2, 3)) - np.nanmin(q, (0, 1, 2, 3))) + 0.1
    lim = np.stack([centre - half, centre + half], -1) + TWO_PI * np.array([[-5], [2], [11]])
    ws = jaxik.sweep(with_limits(robot, lim), x=xs, y=ys, alpha=(-3, 3, 7), chunk_poses=300)
    with np.errstate(invalid="ignore"):
        ok = np.asarray(sol.valid) & np.all(member(q, lim), -1)
    bits = sum(ok[..., m].astype(np.uint8) << m for m in range(8))
    assert 0 < ok.sum() < np.asarray(sol.valid).sum()
    np.testing.assert_array_equal(ws.reachable, bits)


def test_full_turn_limits_and_construction_rounding():
    """Width 2 pi (written lo + 2 pi, rounded either way) admits every angle; wider, huge or
    NaN limits are refused."""
    paper = jaxik.Manipulator.paper()
    q = jnp.asarray(np.linspace(-np.pi, np.pi, 1001)[:, None] * np.ones(3))
    for lo in np.linspace(-20, 20, 81):
        r = jaxik.Manipulator.symmetric(joint_limits=[[lo, lo + TWO_PI]] * 3)
        assert bool(jnp.all(within_limits(r, q))), lo
    assert not bool(jnp.any(within_limits(with_limits(paper, [[-np.pi, np.pi]] * 3), jnp.full((1, 3), jnp.nan))))
    for bad in ([[0, 6.3]] * 3, [[1e7, 1e7 + 1]] * 3, [[np.nan, 1]] * 3, [[1, 1]] * 3):
        with pytest.raises(ValueError, match="joint_limits"):
            jaxik.Manipulator.symmetric(joint_limits=bad)


def test_limits_modulo_when_traced():
    """Limits as traced jnp arrays (jit over the robot, a robot built inside jit, grad)."""
    paper = jaxik.Manipulator.paper()
    q = jnp.asarray(np.random.default_rng(1).uniform(-np.pi, np.pi, (200, 3)))
    lim = np.array([[2.0, 4.0], [-3.0, -1.0], [0.0, 2.5]])
    expect = member(np.asarray(q), lim)
    build = jax.jit(lambda lims: within_limits(with_limits(paper, lims), q))  # one compilation for the shifts
    for shift in (0.0, TWO_PI, 15 * TWO_PI):
        got = jax.jit(within_limits)(with_limits(paper, lim + shift), q)
        np.testing.assert_array_equal(np.asarray(got), expect)
        built = build(jnp.asarray(lim + shift))
        np.testing.assert_array_equal(np.asarray(built), expect)
    cost = lambda lims: jnp.sum(jnp.where(within_limits(with_limits(paper, lims), q), q * lims[:, 0], 0.0))
    g = jax.grad(cost)(jnp.asarray(lim + TWO_PI))
    np.testing.assert_allclose(g[:, 0], np.sum(np.where(expect, np.asarray(q), 0), 0), rtol=1e-12)
    assert np.all(np.asarray(g[:, 1]) == 0)
