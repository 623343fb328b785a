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
