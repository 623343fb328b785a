"""design.pareto: the front of two known objectives against its closed form, monotone, each
point against a separately solved constrained problem; bad input refused."""

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import assert_close

import jaxik
from jaxik import design

M = jaxik.Manipulator
P1, P2 = np.array([0.5, 0.5]), np.array([1.5, 1.0])


def _lengths(theta):
    return M.symmetric(base_side=1.0, crank=theta[0], coupler=theta[1], platform_radius=0.3)


_lengths.parameters = ("crank", "coupler")
BOUNDS = ((0.2, 0.2), (2.0, 2.0))


def near_p1(robot):
    return -((robot.crank[0] - P1[0]) ** 2 + (robot.coupler[0] - P1[1]) ** 2)


def near_p2(robot):
    return -((robot.crank[0] - P2[0]) ** 2 + (robot.coupler[0] - P2[1]) ** 2)


def test_the_front_of_two_distances_is_the_segment_between_their_optima():
    """max -|x - p1|^2 s.t. -|x - p2|^2 >= e: x on the segment p1 p2 at distance sqrt(-e) from
    p2, so f1 = -(d - sqrt(-e))^2 with d = |p2 - p1| (closed form)."""
    front = design.pareto((near_p1, near_p2), _lengths, BOUNDS, levels=5, starts=4, steps=300)
    d = float(np.linalg.norm(P2 - P1))
    levels = np.asarray(front.levels)
    assert_close(levels[[0, -1]], [-d * d, 0.0], atol=1e-5, what="the ends")
    assert bool(np.all(np.asarray(front.feasible))) and bool(np.all(np.asarray(front.efficient)))
    values = np.asarray(front.values)
    assert np.all(values[:, 1] >= levels - 1e-6)
    assert_close(values[:, 0], -(d - np.sqrt(-np.minimum(levels, 0))) ** 2, atol=3e-3, what="f1 on the front")
    assert np.all(np.diff(values[:, 0]) <= 1e-9) and np.all(np.diff(values[:, 1]) >= -1e-6)   # monotone
    t = np.clip(1 - np.sqrt(-np.minimum(levels, 0)) / d, 0, 1)
    assert_close(front.thetas, P1 + t[:, None] * (P2 - P1), atol=3e-3, what="designs on the segment")


def test_each_level_matches_a_separately_solved_constrained_problem():
    levels = np.array([-0.8, -0.3])
    front = design.pareto((near_p1, near_p2), _lengths, BOUNDS, levels=levels, starts=4, steps=300)
    for k, e in enumerate(levels):
        res = design.optimize(near_p1, _lengths, BOUNDS, constraints=[lambda r, e=e: near_p2(r) - e], starts=4,
                              steps=300)
        assert_close(front.values[k, 0], res.value, atol=2e-3, what=f"level {e}")
        assert_close(front.thetas[k], res.theta, atol=5e-3, what=f"theta at level {e}")


def test_minimised_objectives_and_an_unreachable_level():
    dist = lambda r: -near_p2(r)                     # minimised: |x - p2|^2 <= level
    with pytest.warns(RuntimeWarning, match=r"no feasible design at levels \[0\]"):
        front = design.pareto((near_p1, dist), _lengths, BOUNDS, levels=np.array([-0.5, 0.25]),
                              maximize=(True, False), starts=3, steps=200)
    assert np.asarray(front.feasible).tolist() == [False, True]
    assert float(front.values[1, 1]) <= 0.25 + 1e-6


@pytest.mark.parametrize("kw, match", [
    (dict(objectives=(near_p1,)), "objectives must be a pair"),
    (dict(levels=1), "levels must be an int >= 2"),
    (dict(levels=np.array([np.nan])), "levels must be a non-empty finite"),
    (dict(maximize=(True,)), "maximize must be a pair of bools"),
    (dict(constraints=[lambda r: r.crank]), "constraint 'g0' must return a float scalar"),
])
def test_bad_fronts_are_refused(kw, match):
    kw = {"objectives": (near_p1, near_p2), **kw}
    with pytest.raises(ValueError, match=match):
        design.pareto(kw.pop("objectives"), _lengths, BOUNDS, starts=2, steps=2, **kw)


def test_the_front_values_are_the_objectives_at_its_designs():
    front = design.pareto((near_p1, near_p2), _lengths, BOUNDS, levels=3, starts=2, steps=100)
    for k in range(3):
        robot = _lengths(jnp.asarray(front.thetas[k]))
        assert_close(front.values[k], [near_p1(robot), near_p2(robot)], atol=1e-12)


def test_plot_pareto_draws_the_front_and_its_designs():
    """A hand-built front (no solve): the efficient points joined, a dominated one hollow, an
    infeasible level crossed, and the chosen designs drawn as robots."""
    pytest.importorskip("matplotlib")
    thetas = jnp.array([[0.5, 0.5], [0.8, 0.65], [1.0, 0.75], [1.5, 1.0]])
    values = jnp.array([[0.0, -1.25], [-0.1, -0.6], [-0.3, -0.7], [-1.25, 0.0]])
    front = design.ParetoFront(thetas, values, jnp.array([-1.25, -0.6, -0.3, 0.0]),
                               jnp.array([True, True, True, False]), jnp.array([True, True, False, False]),
                               {})
    fig = jaxik.plot.pareto(front, _lengths, labels=("near p1", "near p2"), designs=2)
    axes = fig.axes
    assert len(axes) == 3 and axes[0].get_xlabel() == "near p2"
    labels = [line.get_label() for line in axes[0].get_lines()]
    assert labels[:3] == ["efficient", "dominated", "no feasible design"]
    assert axes[1].get_title().startswith("A: near p1 0")
    with pytest.raises(ValueError, match="designs must be an int"):
        jaxik.plot.pareto(front, _lengths, designs=-1)
