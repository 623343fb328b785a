"""design.optimize with constraints (known KKT points, an infeasible problem, a constrained
exhaustive scan), fixed parameters, the built-in families and their readers, and the smooth
measures' joint, elbow and platform joint limits against grid counts of ``ik(...).valid``."""

import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import assert_close, random_geometry
from test_design import _family2, _volume

import jaxik
from jaxik import design

M = jaxik.Manipulator


def _lengths(theta):
    return M.symmetric(base_side=1.0, crank=theta[0], coupler=theta[1], platform_radius=0.3)


_lengths.parameters = ("crank", "coupler")
LO, HI = np.array([0.2, 0.2]), np.array([2.0, 2.0])


def _quadratic(robot):
    """-( (l1 - 1.2)^2 + 2 (l2 - 0.9)^2 ): maximised at (1.2, 0.9), l1 + l2 = 2.1."""
    return -((robot.crank[0] - 1.2) ** 2 + 2 * (robot.coupler[0] - 0.9) ** 2)


def budget(robot):
    """l1 + l2 <= 1.8 (active at the quadratic's optimum)."""
    return 1.8 - robot.crank[0] - robot.coupler[0]


def _kkt():
    """The KKT point of min (a - 1.2)^2 + 2 (b - 0.9)^2 s.t. a + b = 1.8: a linear system."""
    k = np.array([[2.0, 0.0, 1.0], [0.0, 4.0, 1.0], [1.0, 1.0, 0.0]])
    return np.linalg.solve(k, [2.4, 3.6, 1.8])


def test_an_active_linear_constraint_lands_on_the_kkt_point():
    a, b, lam = _kkt()
    assert lam > 0                                                        # active
    res = design.optimize(_quadratic, _lengths, (LO, HI), constraints=[budget], starts=4, steps=300)
    assert bool(res.feasible) and res.violated == ()
    assert_close(res.theta, [a, b], atol=2e-3, what="theta")
    assert float(res.constraints["budget"]) >= -1e-6
    assert_close(res.value, -((a - 1.2) ** 2 + 2 * (b - 0.9) ** 2), atol=2e-3, what="value")
    assert set(res.start_constraints) == {"budget"} and res.start_constraints["budget"].shape == (4,)
    assert res.start_feasible.shape == (4,) and res.active_bounds.tolist() == [0, 0]


def test_an_inactive_constraint_leaves_the_unconstrained_optimum():
    res = design.optimize(_quadratic, _lengths, (LO, HI), constraints={"loose": lambda r: 3.0 - r.crank[0]},
                          starts=4, steps=300)
    assert bool(res.feasible)
    assert_close(res.theta, [1.2, 0.9], atol=2e-3, what="theta")


def test_an_infeasible_problem_is_reported_infeasible_and_names_the_constraint():
    def tiny(robot):                    # l1 + l2 <= 0.1, below the bounds' 0.4
        return 0.1 - robot.crank[0] - robot.coupler[0]

    with pytest.warns(RuntimeWarning, match=r"no start found a feasible design.*violated: tiny"):
        res = design.optimize(_quadratic, _lengths, (LO, HI), constraints=[tiny, budget], starts=3, steps=60)
    assert not bool(res.feasible) and res.violated == ("tiny",)
    assert not np.any(np.asarray(res.start_feasible))
    assert_close(res.theta, LO, atol=1e-3, what="least violated")        # as close as the box allows
    assert res.active_bounds.tolist() == [-1, -1]


def test_fixed_parameters_stay_at_their_start_values():
    init = np.array([[0.7, 1.5], [1.1, 1.5]])
    res = design.optimize(_quadratic, _lengths, (LO, HI), fixed=["coupler"], init=init, starts=2, steps=100)
    assert_close(np.asarray(res.thetas)[:, 1], [1.5, 1.5], atol=0, what="held")
    assert_close(res.theta[0], 1.2, atol=2e-3, what="free")
    res = design.optimize(_quadratic, _lengths, (LO, HI), fixed=np.array([True, False]), starts=2, steps=50)
    assert_close(np.asarray(res.thetas)[:, 0], [1.1, 1.1], atol=1e-12, what="centre")


@pytest.mark.parametrize("kw, match", [
    (dict(constraints=[lambda r: r.crank]), r"optimize: constraint 'g0' must return a float scalar"),
    (dict(constraints=[1.0]), "constraint 0 must be a callable"),
    (dict(bounds=(np.array([np.nan, 0.2]), HI)), "bounds need finite lo < hi"),
    (dict(bounds=(np.array([0.2, 0.2, 0.2]), np.array([2.0, 2.0, 2.0]))), "this family takes 2 parameters"),
    (dict(fixed=["platform"]), r"fixed names \['platform'\] are not parameters"),
    (dict(fixed=np.array([True, True])), "nothing is left to optimise"),
    (dict(constraint_tol=-1.0), "constraint_tol must be a positive"),
    (dict(progress="yes"), "progress must be True or False"),
])
def test_bad_constrained_problems_are_refused_before_any_work(kw, match):
    kw = {"bounds": (LO, HI), **kw}
    with pytest.raises((ValueError, TypeError), match=match):
        design.optimize(_quadratic, _lengths, kw.pop("bounds"), starts=2, steps=2, **kw)


def test_a_built_in_family_refuses_bounds_of_another_length():
    with pytest.raises(ValueError, match=r"this family takes 12 parameters"):
        design.optimize(lambda r: jnp.sum(r.crank), "per_leg", (np.zeros(4) + 0.1, np.ones(4)))


# -- families ---------------------------------------------------------------------------------


def test_every_built_in_family_has_names_and_bounds_and_is_a_robot_there():
    for name, (family, names, (lo, hi)) in design.FAMILIES.items():
        assert len(names) == len(lo) == len(hi) and np.all(lo < hi), name
        robot = family(jnp.asarray((lo + hi) / 2))
        assert isinstance(robot, M), name


def test_per_leg_and_free_parameters_rebuild_a_non_symmetric_robot(rng):
    robot = random_geometry(rng)
    for name in ("per_leg", "free"):
        family, theta = design.family_parameters(name, robot)
        rebuilt = family(jnp.asarray(theta))
        for field in ("base", "crank", "coupler", "platform"):
            assert_close(getattr(rebuilt, field), getattr(robot, field), atol=1e-12, what=f"{name} {field}")
    for name in ("symmetric", "budget"):
        with pytest.raises(ValueError, match=rf"family_parameters: the robot is not of the {name} family"):
            design.family_parameters(name, robot)
    family, theta = design.family_parameters("budget", M.symmetric(crank=0.5, coupler=1.5))
    assert_close(theta, [1.0, 0.25, 0.3], atol=1e-12)


def test_per_leg_platform_points_from_radius_and_angle():
    theta = np.r_[[1.0, 1.1, 1.2], [0.9, 1.0, 1.1], [0.2, 0.3, 0.4], [np.pi, -1.0, 1.0]]
    robot = design.per_leg_family()(jnp.asarray(theta))
    want = np.stack([theta[6:9] * np.cos(theta[9:]), theta[6:9] * np.sin(theta[9:])], -1)
    assert_close(robot.platform, want, atol=1e-12)
    assert_close(robot.base, M.symmetric(base_side=1.0).base, atol=1e-12)


# -- the smooth measures honour the angle limits --------------------------------------------------

LIMITED = dict(joint_limits=[[-2.5, 1.0], [-1.0, 2.8], [-3.0, 0.5]], elbow_limits=[[-2.6, 2.6]] * 3,
               platform_joint_limits=[[-2.5, 2.5], [-2.9, 2.9], [-2.2, 2.2]], joint_offsets=[0.1, -0.2, 0.0])


def _limited_robot():
    return M(base=[[0.0, 0.0], [1.1, 0.1], [0.45, 0.95]], crank=[0.8, 0.9, 0.75], coupler=[0.7, 0.85, 0.9],
             platform=[[-0.25, -0.05], [0.2, -0.15], [0.05, 0.25]]).replace(**LIMITED)


def _cells(box, n):
    x = (np.arange(n) + 0.5) / n * (box[1] - box[0]) + box[0]
    y = (np.arange(n) + 0.5) / n * (box[3] - box[2]) + box[2]
    return np.meshgrid(x, y, indexing="ij")


@pytest.mark.slow
def test_smooth_areas_match_the_grid_count_of_ik_validity_with_the_same_limits():
    robot, box, n, alpha = _limited_robot(), (-1.5, 2.5, -1.5, 2.5), 160, 0.2
    X, Y = _cells(box, n)
    cell = (box[1] - box[0]) * (box[3] - box[2]) / n ** 2
    valid = np.asarray(jaxik.ik(robot, X, Y, np.full_like(X, alpha)).valid)               # (n, n, 8)
    unlimited = np.asarray(jaxik.ik(robot.replace(**{k: None for k in LIMITED}), X, Y, np.full_like(X, alpha)).valid)
    assert valid.any(-1).sum() < 0.9 * unlimited.any(-1).sum()                        # the limits bite
    width = (box[1] - box[0]) / n / 4          # a quarter cell: the value converges faster
    assert_close(design.smooth_area(robot, alpha, box=box, n=n, width=width), valid.any(-1).sum() * cell, atol=0,
                 rtol=0.01)
    alphas = np.linspace(-0.2, 0.3, 5)
    every = np.ones(X.shape, bool)
    some = np.zeros(X.shape, bool)
    for a in alphas:
        v = np.asarray(jaxik.ik(robot, X, Y, np.full_like(X, a)).valid).any(-1)
        every &= v
        some |= v
    kw = dict(alpha_range=(-0.2, 0.3), box=box, n=n, n_alpha=5, width=width)
    assert_close(design.dexterous_area(robot, **kw), every.sum() * cell, atol=0, rtol=0.02, what="dexterous")
    assert_close(design.maximal_area(robot, **kw), some.sum() * cell, atol=0, rtol=0.01, what="maximal")


def _inverse_kappa_numpy(robot, q, pose, length):
    """1 / kappa_F of J = A^-1 B (orientation row scaled by length) from jaxik.jacobians."""
    a, b = (np.asarray(m) for m in jaxik.jacobians(robot, jnp.asarray(q), *(jnp.float64(v) for v in pose)))
    j = np.linalg.solve(a, b)
    dj = np.diag([1.0, 1.0, length]) @ j
    return 3 / (np.linalg.norm(dj) * np.linalg.norm(np.linalg.inv(dj)))


@pytest.mark.slow
def test_conditioning_index_and_task_measures_count_only_valid_configurations():
    robot, box, n, alpha, mode = _limited_robot(), (-1.5, 2.5, -1.5, 2.5), 96, 0.2, 7
    X, Y = _cells(box, n)
    sol = jaxik.ik(robot, X, Y, np.full_like(X, alpha))
    valid = np.asarray(sol.valid[..., mode])
    length = float(jaxik.characteristic_length(robot))
    inv = [_inverse_kappa_numpy(robot, sol.q[i, j, mode], (X[i, j], Y[i, j], alpha), length)
           for i, j in zip(*np.nonzero(valid), strict=True)]
    want = np.mean(inv)
    got = float(design.conditioning_index(robot, alpha, mode, box=box, n=n, width=(box[1] - box[0]) / n / 4))
    assert abs(got - want) <= 0.02 * want, (got, want)
    # task_feasibility with a narrow width is the share of poses valid in the mode.
    poses = np.stack([X.ravel(), Y.ravel(), np.full(X.size, alpha)], -1)[::7]
    share = float(design.task_feasibility(robot, poses, mode, width=1e-4))
    assert abs(share - valid.ravel()[::7].mean()) <= 0.01
    # worst_conditioning over valid poses is the smallest 1 / kappa_F there; 0 once one is invalid.
    ok = poses[valid.ravel()[::7]][:20]
    worst = min(_inverse_kappa_numpy(robot, jaxik.ik(robot, *p).q[mode], p, length) for p in ok)
    assert_close(design.worst_conditioning(robot, ok, mode), worst, atol=1e-9)
    bad = poses[~valid.ravel()[::7]][:1]
    assert float(design.worst_conditioning(robot, np.vstack([ok, bad]), mode)) == 0.0


def test_the_smooth_measures_differentiate_through_the_limits():
    robot = _limited_robot()
    box = (-1.5, 2.5, -1.5, 2.5)
    g = jax.grad(lambda c: design.smooth_area(robot.replace(crank=c), 0.2, box=box, n=24))(jnp.asarray(robot.crank))
    assert np.all(np.isfinite(np.asarray(g))) and np.any(np.asarray(g) != 0)


# -- a constrained exhaustive scan -----------------------------------------------------------------

# The problem of test_design's exhaustive scan, with a disc constraint.


@pytest.mark.slow
def test_a_constrained_volume_lands_within_one_scan_cell_of_the_best_feasible_cell():
    """max volume(s, f) s.t. s^2 + (l1 - l2)^2 <= R^2, R set to cut off the unconstrained
    optimum (so the constraint is active): the optimiser ends feasible within one cell of the
    best feasible cell of an exhaustive 53 x 49 scan, and at least as good."""
    s, f = np.linspace(0.2, 1.5, 53), np.linspace(0.2, 0.8, 49)
    S, F = np.meshgrid(s, f, indexing="ij")
    vol = np.asarray(jax.jit(jax.vmap(lambda t: _volume(_family2(t))))(
        jnp.stack([S.ravel(), F.ravel()], -1))).reshape(S.shape)
    i, j = np.unravel_index(np.argmax(vol), vol.shape)
    r2 = 0.6 ** 2 * (s[i] ** 2 + (4 * f[j] - 2) ** 2 + 0.3)

    def disc(robot):
        side = robot.base[1, 0] - robot.base[0, 0]
        return r2 - side ** 2 - (robot.crank[0] - robot.coupler[0]) ** 2

    feasible = r2 - S ** 2 - (4 * F - 2) ** 2 >= 0
    assert not feasible[i, j]
    k, m = np.unravel_index(np.argmax(np.where(feasible, vol, -np.inf)), vol.shape)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = design.optimize(_volume, _family2, ((0.2, 0.2), (1.5, 0.8)), constraints=[disc], starts=8, steps=200)
    theta = np.asarray(res.theta)
    assert bool(res.feasible) and float(res.constraints["disc"]) >= -1e-6
    assert abs(theta[0] - s[k]) <= s[1] - s[0] and abs(theta[1] - f[m]) <= f[1] - f[0], (theta, s[k], f[m])
    assert float(res.value) >= vol[k, m] - 1e-9
