"""Design tools: traced constructors, measures built on the exact area, the optimiser."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxik
from helpers import assert_close

M = jaxik.Manipulator


def _leaves(robot):
    return [np.asarray(v) for v in jax.tree.leaves(robot)]


def test_symmetric_traced_scalars_match_concrete_and_differentiate():
    """symmetric under grad / vmap / jit gives the concrete robot; its gradient matches central
    differences of a function of the IK (before: 'crank must have shape (3,)')."""
    args = dict(base_side=1.1, crank=0.9, coupler=1.05, platform_radius=0.27)
    concrete = M.symmetric(**args)
    for name in args:
        traced = jax.jit(lambda v, name=name: M.symmetric(**{**args, name: v}))(args[name])
        for a, b in zip(_leaves(traced), _leaves(concrete)):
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
    return jaxik.orientation_volume(robot, ALPHA, panels=4)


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

    import jaxik._design
    result = doctest.testmod(jaxik._design, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0
