"""Design tools: traced constructors, measures built on the exact area, the optimiser."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import assert_close

import jaxik

M = jaxik.Manipulator


def _leaves(robot):
    return [np.asarray(v) for v in jax.tree.leaves(robot)]


@pytest.mark.slow
def test_symmetric_traced_scalars_match_concrete_and_differentiate():
    """symmetric under grad / vmap / jit gives the concrete robot; its gradient matches central
    differences of a function of the IK (traced scalar lengths are broadcast to the three legs,
    not refused as a wrong shape)."""
    args = dict(base_side=1.1, crank=0.9, coupler=1.05, platform_radius=0.27)
    concrete = M.symmetric(**args)
    for name in args:
        traced = jax.jit(lambda v, name=name: M.symmetric(**{**args, name: v}))(args[name])
        for a, b in zip(_leaves(traced), _leaves(concrete), strict=True):
            assert_close(a, b, atol=1e-15, what=name)
    per_leg = jax.jit(lambda c: M.symmetric(crank=c, coupler=jnp.array([1.0, 1.1, 1.2])))(
        jnp.array([0.8, 0.9, 1.0]))
    assert_close(per_leg.coupler, [1.0, 1.1, 1.2], atol=0)
    assert jax.vmap(lambda c: M.symmetric(crank=c).base)(jnp.array([1.0, 2.0])).shape == (2, 3, 2)

    def f(v):
        robot = M.symmetric(base_side=v[0], crank=v[1], coupler=v[2], platform_radius=v[3])
        return jnp.nansum(jaxik.ik(robot, 0.45, 0.3, 0.2).q[0])

    v0 = np.array([1.1, 0.9, 1.05, 0.27])
    g = jax.grad(f)(v0)
    h = 1e-6
    fd = [(f(v0 + h * e) - f(v0 - h * e)) / (2 * h) for e in np.eye(4)]
    assert_close(g, fd, atol=1e-7, rtol=1e-6, what="grad")


def test_symmetric_validation_kept():
    for kw in (dict(crank=-1.0), dict(coupler=0.0), dict(base_side=-1.0), dict(platform_radius=0.0)):
        with pytest.raises(ValueError, match="positive"):
            M.symmetric(**kw)
    with pytest.raises(ValueError, match="shape"):
        jax.jit(lambda c: M.symmetric(crank=jnp.stack([c, c])))(1.0)
    with pytest.raises(ValueError, match="positive"):       # concrete value beside a traced one
        jax.jit(lambda c: M.symmetric(crank=c, coupler=-1.0))(1.0)


ALPHA = (np.pi / 6 - np.pi / 4, np.pi / 6 + np.pi / 4)


def _family2(theta):
    """Base side s, crank fraction f of a link budget l1 + l2 = 2; platform radius 0.3."""
    return M.symmetric(base_side=theta[0], crank=2 * theta[1], coupler=2 * (1 - theta[1]), platform_radius=0.3)


def _volume(robot):
    return jaxik.orientation_volume(robot, alpha_range=ALPHA, panels=4)


@pytest.mark.slow
def test_optimize_matches_exhaustive_scan_on_two_parameters():
    """Known answer: the multi-start optimum of the exact (x, y, alpha) volume over (s, f)
    lies within one cell of the best point of an exhaustive 53 x 25 scan and is at least as
    good; the scan is symmetric in f <-> 1 - f (l1 <-> l2 leaves every annulus unchanged)."""
    lo, hi = np.array([0.2, 0.2]), np.array([1.5, 0.8])
    s, f = np.linspace(0.2, 1.5, 53), np.linspace(0.2, 0.8, 25)
    S, F = np.meshgrid(s, f, indexing="ij")
    scan = np.asarray(jax.jit(jax.vmap(lambda t: _volume(_family2(t))))(
        jnp.stack([S.ravel(), F.ravel()], -1))).reshape(S.shape)
    assert_close(scan, scan[:, ::-1], atol=1e-12, what="f <-> 1 - f")
    i, j = np.unravel_index(np.argmax(scan), scan.shape)
    assert 0 < i < len(s) - 1 and 0 < j < len(f) - 1          # an interior optimum
    res = jaxik.design.optimize(_volume, _family2, (lo, hi), starts=8, steps=100)
    theta = np.asarray(res.theta)
    assert abs(theta[0] - s[i]) <= s[1] - s[0] and abs(theta[1] - f[j]) <= f[1] - f[0], (theta, s[i], f[j])
    assert float(res.value) >= scan[i, j] - 1e-12
    assert_close(res.value, _volume(_family2(res.theta)), atol=1e-12, what="value")
    assert res.thetas.shape == (8, 2) and res.values.shape == (8,) and res.history.shape == (100,)
    assert np.all(np.diff(np.asarray(res.history)) >= 0) and res.evaluations == 8 * 101
    assert np.all((np.asarray(res.thetas) >= lo) & (np.asarray(res.thetas) <= hi))
    assert isinstance(res.robot, M)


def test_optimize_minimises_and_respects_bounds():
    """Minimising a quadratic whose unconstrained minimum lies outside the box ends on the
    bound (projection), inside it at the minimum; init gives the starts."""
    target = jnp.array([0.7, 1.4, 0.25])

    def objective(robot):
        return jnp.sum((jnp.stack([robot.base[1, 0], robot.crank[0], robot.platform[1, 0] * 2]) - target) ** 2)

    fam = jaxik.design.symmetric_family
    lo, hi = np.array([0.5, 0.5, 0.5, 0.1]), np.array([2.0, 1.2, 2.0, 0.4])
    init = np.array([[1.5, 0.6, 1.0, 0.3], [0.6, 1.1, 1.9, 0.15]])
    res = jaxik.design.optimize(objective, fam, (lo, hi), maximize=False, starts=2, steps=150, init=init)
    # platform[1, 0] = l3 cos(-pi/3) = l3 / 2, so 2 * platform[1, 0] = l3 -> 0.25 (inside).
    assert_close(np.asarray(res.theta)[[0, 1, 3]], [0.7, 1.2, 0.25], atol=1e-4, what="theta")


def test_optimize_validation():
    opt = jaxik.design.optimize
    with pytest.raises(ValueError, match="unknown family"):
        opt(_volume, "nope")
    with pytest.raises(ValueError, match="lo < hi"):
        opt(_volume, _family2, ((0.2, 0.9), (1.5, 0.8)))
    with pytest.raises(ValueError, match="required"):
        opt(_volume, _family2)
    with pytest.raises(ValueError, match="scalar"):
        opt(lambda r: r.crank, _family2, ((0.2, 0.2), (1.5, 0.8)))
    with pytest.raises(TypeError, match="Manipulator"):
        opt(_volume, lambda t: t, ((0.2, 0.2), (1.5, 0.8)))
    with pytest.raises(ValueError, match="starts"):
        opt(_volume, _family2, ((0.2, 0.2), (1.5, 0.8)), starts=0)
    with pytest.raises(ValueError, match="init"):
        opt(_volume, _family2, ((0.2, 0.2), (1.5, 0.8)), starts=2, init=np.zeros((2, 2)))


def test_docstring_examples():
    import doctest

    from jaxik.design import _families, _measures, _optimize
    for module in (_families, _measures, _optimize):
        result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
        assert result.attempted > 0 and result.failed == 0, module.__name__


@pytest.mark.slow
def test_smooth_area_and_its_gradient_converge_to_the_exact_area():
    """Smoothed grid area (width = cell) against the exact area: value and gradient errors
    shrink as the cell does (measured: value 4.0e-2 -> 1.9e-3, gradient 2.6e-2 -> 8.0e-3
    relative, n = 64 -> 512)."""
    from jax.flatten_util import ravel_pytree

    robot = M.symmetric(base_side=1.1, crank=0.8, coupler=1.15, platform_radius=0.3)
    alpha, box = 0.3, (-2.2, 3.3, -2.2, 3.2)
    v0, unravel = ravel_pytree(robot)
    exact = float(jaxik.constant_orientation_area(robot, alpha))
    g_exact = np.asarray(jax.grad(lambda v: jaxik.constant_orientation_area(unravel(v), alpha))(v0))
    errs = []
    for n in (64, 512):
        val, g = jax.value_and_grad(lambda v, n=n: jaxik.design.smooth_area(unravel(v), alpha, box=box, n=n))(v0)
        errs.append((abs(float(val) - exact), np.max(np.abs(np.asarray(g) - g_exact)) / np.max(np.abs(g_exact))))
    assert errs[1][0] < errs[0][0] / 10 and errs[1][0] < 5e-3 * exact, errs
    assert errs[1][1] < errs[0][1] / 2.5 and errs[1][1] < 1.5e-2, errs


def _kappa_frobenius_numpy(robot, q, pose, length):
    A, B = (np.asarray(m) for m in jaxik.jacobians(robot, q, *pose))
    J = np.linalg.solve(A, B)                             # (xdot, ydot, alphadot) per qdot
    DJ = np.diag([1.0, 1.0, length]) @ J
    return np.linalg.norm(DJ) * np.linalg.norm(np.linalg.inv(DJ)) / 3


@pytest.mark.slow
def test_inverse_condition_matches_numpy_frobenius_condition(rng):
    """1 / kappa_F from the IK leg terms against |D J|_F |(D J)^-1|_F / 3 from jaxik.jacobians
    and NumPy, random robots, poses and modes."""
    from helpers import random_geometry

    from jaxik._legs import leg_terms
    from jaxik.design import inverse_condition

    checked = 0
    while checked < 12:
        robot = random_geometry(rng)
        pose = rng.uniform(-1, 1, 3)
        sol = jaxik.ik(robot, *pose)
        m = int(rng.integers(8))
        if not bool(sol.valid[m]):
            continue
        length = float(jaxik.characteristic_length(robot))
        a = jnp.float64(pose[2])
        legs = leg_terms(robot.astype(jnp.float64), jnp.float64(pose[0])[None], jnp.float64(pose[1])[None],
                         jnp.sin(a)[None], jnp.cos(a)[None])
        got = float(inverse_condition(legs, jaxik.MODES[m] > 0, length))
        want = 1 / _kappa_frobenius_numpy(robot, np.asarray(sol.q[m]), pose, length)
        assert abs(got - want) <= 1e-10 * max(want, 1e-3), (got, want)
        checked += 1


@pytest.mark.slow
def test_conditioning_index_and_task_feasibility():
    """GCI on the smoothed grid against the hard grid mean of 1 / kappa_F (NumPy, from IK and
    jaxik.jacobians) within 2e-2; both measures differentiable (central differences, which
    failed before 1 / kappa_F was zeroed outside the reach, where it is 0 / 0 noise) and in
    range; poses far outside score 0, well inside 1."""
    robot = M.symmetric(crank=0.9, coupler=1.1)
    box, n = (-1.5, 2.5, -1.5, 2.5), 48
    gci = float(jaxik.design.conditioning_index(robot, 0.2, box=box, n=n))
    x = np.linspace(box[0], box[1], n + 1)[:-1] + (box[1] - box[0]) / (2 * n)
    X, Y = np.meshgrid(x, x, indexing="ij")
    sol = jaxik.ik(robot, X.ravel(), Y.ravel(), 0.2, mode=0)
    valid = np.asarray(sol.valid)
    q = np.asarray(sol.q)[valid]
    A, B = (np.asarray(v) for v in jaxik.jacobians(robot, q, X.ravel()[valid], Y.ravel()[valid], 0.2))
    DJ = np.diag([1.0, 1.0, float(jaxik.characteristic_length(robot))]) @ np.linalg.solve(A, B)
    inv = 3 / (np.linalg.norm(DJ, axis=(1, 2)) * np.linalg.norm(np.linalg.inv(DJ), axis=(1, 2)))
    assert 0 < gci < 1 and abs(gci - inv.mean()) < 2e-2, (gci, inv.mean())

    f = lambda c: jaxik.design.conditioning_index(M.symmetric(crank=c, coupler=1.1), 0.2, box=box, n=n)
    g, h = float(jax.grad(f)(0.9)), 1e-6     # 1/kappa_F ~ sqrt(margin) at the edge: a small step
    assert np.isfinite(g) and abs(g - (f(0.9 + h) - f(0.9 - h)) / (2 * h)) <= 1e-5 * max(abs(g), 1e-3)

    poses = jnp.array([[0.5, 0.3, 0.1], [0.45, 0.35, 0.0], [9.0, 9.0, 0.0]])
    feas = jaxik.design.task_feasibility
    assert float(feas(robot, poses[:2])) > 0.999 and float(feas(robot, poses[2:])) < 1e-6
    tight = float(feas(robot, poses[:2], kappa=1.01))
    assert 0 <= tight < 0.5
    fk = lambda c: feas(M.symmetric(crank=c, coupler=1.1), poses, kappa=5.0)
    g = float(jax.grad(fk)(0.9))
    assert np.isfinite(g) and abs(g - (fk(0.9 + h) - fk(0.9 - h)) / (2 * h)) <= 1e-5 * max(abs(g), 1e-3)
    with pytest.raises(ValueError, match="box"):
        jaxik.design.conditioning_index(robot, 0.0, box=(1.0, 0.0, 0.0, 1.0))
    with pytest.raises(ValueError, match="poses"):
        feas(robot, jnp.zeros((3, 2)))


def test_optimize_with_a_nowhere_finite_objective_says_so():
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = jaxik.design.optimize(lambda r: jnp.sum(r.crank) * jnp.nan, starts=2, steps=3)
    assert any("not finite at any design" in str(w.message) for w in caught)
    assert np.isnan(float(res.value)) and np.all(np.isnan(np.asarray(res.values)))


def test_a_robot_read_back_into_design_parameters():
    # The symmetric layout written out by hand: base side 2, platform circumradius 0.4 about S,
    # p_i = 0.4 (cos phi_i, sin phi_i) with phi = (pi, -pi/3, pi/3).
    phi = np.array([np.pi, -np.pi / 3, np.pi / 3])
    robot = jaxik.Manipulator(base=[[0, 0], [2, 0], [1, np.sqrt(3)]], crank=[0.7] * 3, coupler=[1.3] * 3,
                              platform=0.4 * np.stack([np.cos(phi), np.sin(phi)], -1))
    assert_close(jaxik.design.symmetric_parameters(robot), np.array([2.0, 0.7, 1.3, 0.4]), 1e-12)
    assert_close(jaxik.design.budget_parameters(robot, 2.0), np.array([2.0, 0.35, 0.4]), 1e-12)
    assert jaxik.design.is_symmetric(robot)
    turned = phi + 0.1
    for change in ({"crank": [0.7, 0.7, 0.8]}, {"base": [[0, 0], [2, 0], [1.1, np.sqrt(3)]]},
                   {"platform": 0.4 * np.stack([np.cos(turned), np.sin(turned)], -1)}):
        assert not jaxik.design.is_symmetric(robot.replace(**change)), change
    kept, refused = jaxik.design.volume_fields(robot.replace(joint_offsets=[0.1, 0.0, 0.0], link_width=0.02,
                                                             joint_limits=[[-3, 3]] * 3))
    assert sorted(kept) == ["joint_limits", "joint_offsets"] and refused == ("link_width",)
    assert jaxik.design.volume_fields(robot) == ({}, ())
