"""jaxik.design refuses what it cannot answer honestly, before any work: bounds that do not fit
the family, designs that are not robots, non-numeric options, constraints a measure ignores,
sizes beyond the free memory; and a partly infinite objective keeps every start's finite best."""

import pydoc
import re
import warnings

import jax.numpy as jnp
import numpy as np
import pytest

import jaxik
from jaxik import design

M = jaxik.Manipulator
BOX = (-2.0, 3.0, -2.0, 3.0)


def _cheap(robot):
    """A quadratic in the crank: compiles in a fraction of a second."""
    return -jnp.sum((robot.crank - 1.0) ** 2)


def _family2(theta):
    return M.symmetric(base_side=theta[0], crank=theta[1], coupler=1.0, platform_radius=0.3)


def test_optimize_refuses_bounds_of_another_length_than_the_family_takes():
    sym3 = ((0.5, 0.5, 0.5), (2.0, 2.0, 2.0))
    for family in ("symmetric", design.symmetric_family):
        with pytest.raises(ValueError, match=r"optimize: this family takes 4 parameters .* bounds have 3"):
            design.optimize(_cheap, family, sym3, starts=1, steps=1)
    with pytest.raises(ValueError, match=r"takes 3 parameters .*crank_share.* bounds have 4"):
        design.optimize(_cheap, design.budget_family(2.0), ((0.5, 0.1, 0.1, 0.1), (2.0, 0.9, 0.5, 0.5)),
                        starts=1, steps=1)
    # A custom family that indexes past the bounds' length (JAX would clamp the index).
    with pytest.raises(ValueError, match=r"optimize: the family is not a valid robot .*index 2"):
        design.optimize(_cheap, lambda t: M.symmetric(base_side=t[0], crank=t[1], coupler=t[2]),
                        ((0.5, 0.5), (2.0, 2.0)), starts=1, steps=1)


def test_optimize_refuses_a_family_that_is_no_robot_in_the_box():
    with pytest.raises(ValueError, match=r"optimize: the family is not a valid robot at the bounds' corner .*crank"):
        design.optimize(_cheap, _family2, ((0.5, -0.1), (2.0, 1.0)), starts=1, steps=1)
    with pytest.raises(ValueError, match=r"not a valid robot at the bounds' corner"):  # share 1: coupler 0
        design.optimize(_cheap, design.budget_family(2.0), ((0.5, 0.1, 0.1), (2.0, 1.0, 0.5)), starts=1, steps=1)


@pytest.mark.parametrize("kw, match", [
    (dict(init=np.array([[1.0, np.nan]])), "init must be finite"),
    (dict(init=[["a", "b"]]), "init must be a real"),
    (dict(learning_rate="0.05"), "learning_rate must be a positive finite number"),
    (dict(learning_rate=np.inf), "learning_rate"),
    (dict(learning_rate=0.0), "learning_rate"),
    (dict(learning_rate=True), "learning_rate"),
    (dict(steps=2.0), "steps must be an int"),
    (dict(starts=True), "starts must be an int"),
    (dict(seed="0"), "seed must be an int"),
    (dict(maximize="no"), "maximize must be True or False"),
])
def test_optimize_refuses_bad_options(kw, match):
    kw = {"starts": 1, "steps": 1, **kw}
    with pytest.raises(ValueError, match="optimize: " + match):
        design.optimize(_cheap, _family2, ((0.5, 0.5), (2.0, 1.5)), **kw)


@pytest.mark.slow
def test_optimize_keeps_each_starts_finite_best_where_the_objective_is_infinite_elsewhere():
    """Every start climbs from the finite part of the box into a part where the objective is
    +inf (maximising; -inf minimising): +-inf is no optimum, so each start keeps the best
    finite value it met, and no warning claims that nothing was finite."""
    def rising(robot):        # increases with the crank up to 1.4, +inf beyond (a division by zero, say)
        c = robot.crank[0]
        return jnp.where(c > 1.4, jnp.inf, -(c - 2.0) ** 2)

    init = np.array([[1.0, 0.7], [1.0, 1.0]])
    for objective, maximize, sign in ((rising, True, 1), (lambda r: -rising(r), False, -1)):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            res = design.optimize(objective, _family2, ((0.5, 0.5), (2.0, 1.6)), maximize=maximize,
                                  starts=2, steps=30, init=init)
        values = sign * np.asarray(res.values)
        assert np.all((values > -0.45) & (values <= -0.36)), values     # -(1.4 - 2)^2 = -0.36
        assert np.all(np.asarray(res.thetas)[:, 1] <= 1.4) and np.isfinite(float(res.value))


@pytest.mark.slow
def test_optimize_refuses_more_starts_than_fit_in_memory(monkeypatch):
    """The compiled run's buffers (all starts) are counted and compared with the free memory."""
    monkeypatch.setattr(jaxik._memory, "device_available", lambda: 100_000)
    with pytest.raises(ValueError, match=r"optimize: starts=8192 \(about .* per start\) needs about .* of "
                                         r"memory, more than the 100 kB available; use fewer starts"):
        design.optimize(_cheap, _family2, ((0.5, 0.5), (2.0, 1.5)), starts=8192, steps=1)
    res = design.optimize(_cheap, _family2, ((0.5, 0.5), (2.0, 1.5)), starts=2, steps=1)   # a small run fits
    assert res.thetas.shape == (2, 2)


def test_grid_measures_refuse_interference_which_they_do_not_model():
    robot = M.paper().replace(link_width=[[0.01, 0.01]] * 3)
    poses = jnp.array([[0.5, 0.3, 0.1]])
    calls = {"smooth_area": lambda: design.smooth_area(robot, 0.0, box=BOX, n=4),
             "conditioning_index": lambda: design.conditioning_index(robot, 0.0, box=BOX, n=4),
             "dexterous_area": lambda: design.dexterous_area(robot, alpha_range=(0.0, 0.1), box=BOX, n=4),
             "maximal_area": lambda: design.maximal_area(robot, alpha_range=(0.0, 0.1), box=BOX, n=4),
             "task_feasibility": lambda: design.task_feasibility(robot, poses),
             "worst_conditioning": lambda: design.worst_conditioning(robot, poses)}
    for fn, call in calls.items():
        with pytest.raises(ValueError, match=rf"{fn}: the robot has link_width, which this measure ignores.*sweep"):
            call()
    # Offsets alone do not change the reach or the conditioning: accepted, same value.
    offset = M.paper().replace(joint_offsets=[0.1, -0.2, 0.3])
    assert float(design.task_feasibility(offset, poses)) == float(design.task_feasibility(M.paper(), poses))


@pytest.mark.parametrize("call, match", [
    (lambda r: design.smooth_area(r, 0.0, box=BOX, n=True), "smooth_area: n must be an int >= 2"),
    (lambda r: design.smooth_area(r, 0.0, box=BOX, n=8.0), "n must be an int"),
    (lambda r: design.smooth_area(r, 0.0, box=BOX, n=8, width=np.inf), "width must be a positive finite number"),
    (lambda r: design.smooth_area(r, 0.0, box=BOX, n=8, width="0.1"), "width must be a positive finite number"),
    (lambda r: design.smooth_area(r, 0.0, box=BOX, n=8, width=np.nan), "width"),
    (lambda r: design.smooth_area(r, np.nan, box=BOX, n=8), "smooth_area: alpha must be finite"),
    (lambda r: design.smooth_area(r, np.zeros((2, 2)), box=BOX, n=8), "alpha must be a scalar or"),
    (lambda r: design.smooth_area(r, "0", box=BOX, n=8), "alpha must be a real"),
    (lambda r: design.smooth_area(r, np.linspace(-30, 30, 7), box=BOX, n=8),
     r"span 60 rad, more than one turn.*degrees"),
    (lambda r: design.conditioning_index(r, [0.0, 7.0], box=BOX, n=8), "more than one turn"),
    (lambda r: design.smooth_area(r, 0.0, box=(0, 1, 0, np.inf), n=8), "box must be finite"),
    (lambda r: design.conditioning_index(r, 0.0, box=BOX, n=8, mode=9), "conditioning_index: mode"),
    (lambda r: design.conditioning_index(r, 0.0, box=BOX, n=8, length=-1.0), "length must be a positive"),
    (lambda r: design.task_feasibility(r, [[0.5, 0.3, 0.1]], mode=None), "task_feasibility: mode must be one"),
    (lambda r: design.task_feasibility(r, [[0.5, np.nan, 0.1]]), "poses must be finite"),
    (lambda r: design.task_feasibility(r, [[0.5, 0.3, 0.1]], kappa="5"), "kappa must be a positive finite"),
    (lambda r: design.task_feasibility(r, [[0.5, 0.3, 0.1]], kappa=0.5), "kappa must be a condition number bound"),
    (lambda r: design.task_feasibility(r, [[0.5, 0.3, 0.1]], tau=np.inf), "tau must be a positive finite"),
    (lambda r: design.task_feasibility(r, [["a", "b", "c"]]), "poses must be a real"),
])
def test_grid_measures_refuse_bad_arguments(call, match):
    with pytest.raises(ValueError, match=match):
        call(M.paper())


def test_grid_measures_refuse_sizes_beyond_the_free_memory(monkeypatch):
    robot = M.paper()
    with pytest.raises(ValueError, match=r"smooth_area: n=1000000 \(1000000 x 1000000 cells\) at 1 orientation "
                                         r"\(value and gradient\) needs about 256 TB"):
        design.smooth_area(robot, 0.0, box=BOX, n=10 ** 6)
    monkeypatch.setattr(jaxik._memory, "device_available", lambda: 1_000_000)
    with pytest.raises(ValueError, match=r"smooth_area: n=256 .* at 2 orientations .* needs about 33.6 MB .* "
                                         r"than the 1 MB available; use a smaller n"):
        design.smooth_area(robot, jnp.array([0.0, 0.1]), box=BOX, n=256)
    with pytest.raises(ValueError, match=r"conditioning_index: n=64 .* needs about 20.3 MB"):   # all 8 modes
        design.conditioning_index(robot, 0.0, box=BOX, n=64, mode=None)
    with pytest.raises(ValueError, match=r"task_feasibility: 1000 poses .* needs about 1.15 MB"):
        design.task_feasibility(robot, jnp.full((1000, 3), 0.3))


@pytest.mark.parametrize("budget", [1e300, np.nan, -1.0, 0.0, 1e-12, "2.0", [2.0], True, None])
def test_budget_family_refuses_what_is_no_usable_length(budget):
    with pytest.raises(ValueError, match="budget_family: budget must be a"):
        design.budget_family(budget)


def test_budget_family_is_cached_per_budget():
    assert design.budget_family(2.0) is design.budget_family(np.float64(2.0))


def test_help_lists_the_public_names_only():
    text = pydoc.render_doc(design, renderer=pydoc.plaintext)
    for imported in ("safe_sqrt", "leg_row", "adjugate_det_rows", "check_robot", "characteristic_length"):
        assert not re.search(rf"^    {imported}\(", text, re.M), imported      # no entry of its own
    assert set(design.__all__) <= set(dir(design))
    for name in ("optimize", "smooth_area", "conditioning_index", "task_feasibility", "budget_family"):
        assert name in design.__all__ and name in text


@pytest.mark.parametrize("measure", ["smooth_area", "conditioning_index"])
def test_grid_measures_take_their_box_by_keyword(measure):
    """The grid measures take (robot, alpha[, mode]) positionally and the box and its
    resolution by keyword: the old positional box is refused by Python before any work."""
    robot = M.symmetric(crank=0.9, coupler=1.1)
    f = getattr(design, measure)
    assert np.isfinite(float(f(robot, 0.0, box=BOX, n=4)))
    with pytest.raises(TypeError):
        f(robot, 0.0, BOX, 4)
    with pytest.raises(TypeError):
        f(robot, 0.0, BOX) if measure == "smooth_area" else f(robot, 0.0, 0, BOX)


def test_task_feasibility_takes_its_options_by_keyword():
    """task_feasibility(robot, poses, mode, *, kappa, width, tau, length)."""
    robot = M.symmetric(crank=0.9, coupler=1.1)
    poses = np.array([[0.5, 0.4, 0.0], [0.6, 0.5, 0.1]])
    assert 0 <= float(design.task_feasibility(robot, poses, 0, kappa=50.0, width=0.02)) <= 1
    with pytest.raises(TypeError):
        design.task_feasibility(robot, poses, 0, 50.0)
