"""The batched multi-start solver behind :func:`jaxik.design.optimize` and
:func:`jaxik.design.pareto`: projected Adam (optax) in the unit box, all starts vmapped, with
inequality constraints g(robot) >= 0 by an augmented Lagrangian (Rockafellar's form for
inequalities: multipliers and a penalty weight per start, updated every few steps).

Per start s the loss is  sum_i W_si f_i / F + sum_j (mu / 2) max(0, lam_j / mu - (g_j - c_sj) / G_j)^2
(F and G_j: the largest |value| over the starts at their first point, so that the penalty is
independent of the user's units). Its gradient is one reverse pass: the cotangents of
(f, g) are chosen after the forward pass (``jax.vjp``). Every evaluated point is kept if it is
the start's best feasible one (every g_j - c_sj >= -tol) or, while none is, its least violated.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax

#: Penalty weight at the start, its growth when the violation did not fall to a quarter, its cap.
MU_START, MU_GROWTH, MU_MAX = 10.0, 10.0, 1e8


class Plan(NamedTuple):
    """The static description of one solve: the objective terms and constraint functions
    (Manipulator -> ()), the family, the number of steps, outer (multiplier) updates and the
    steps per compiled chunk."""

    objectives: tuple
    constraints: tuple
    family: object
    steps: int
    outer: int
    chunk: int


class Data(NamedTuple):
    """The per-solve arrays: bounds lo, hi (P,), fixed (P,) bool, weights (S, n) of the
    objective terms, offsets c (S, m) and active (S, m) of the constraints, tol (m,) and
    the learning rate ()."""

    lo: jax.Array
    hi: jax.Array
    fixed: jax.Array
    weights: jax.Array
    offsets: jax.Array
    active: jax.Array
    tol: jax.Array
    learning_rate: jax.Array


class Carry(NamedTuple):
    """Each start's state between steps (leading axis: starts)."""

    k: jax.Array            # () step index
    u: jax.Array            # (P,) point in the unit box
    opt: object             # optax state
    lam: jax.Array          # (m,) multipliers
    mu: jax.Array           # () penalty weight
    viol: jax.Array         # () violation at the last multiplier update
    scale_f: jax.Array      # ()
    scale_g: jax.Array      # (m,)
    best_u: jax.Array       # (P,) best point: feasible if best_ok, else least violated
    best_v: jax.Array       # () its weighted objective (to maximise); -inf: none finite
    best_f: jax.Array       # (n,) its objective terms
    best_g: jax.Array       # (m,) its constraints less the offsets
    best_ok: jax.Array      # () bool: a feasible point was found
    best_viol: jax.Array    # () its violation (max_j -(g_j - c_j) / G_j, 0 where feasible)


def _optimizer(plan, learning_rate):
    return optax.adam(optax.cosine_decay_schedule(learning_rate, plan.steps, alpha=0.01))


def _evaluate(plan, data, u, offsets, active):
    theta = data.lo + (data.hi - data.lo) * u
    robot = plan.family(theta)
    f = jnp.stack([jnp.asarray(fn(robot), u.dtype) for fn in plan.objectives])
    if plan.constraints:
        g = jnp.stack([jnp.asarray(fn(robot), u.dtype) for fn in plan.constraints]) - offsets
        g = jnp.where(active, g, jnp.inf)
    else:
        g = jnp.zeros((0,), u.dtype)
    return f, g


def init_carry(plan, data, u0):
    """The starting state of every start (u0 (S, P))."""
    dt = u0.dtype
    opt = _optimizer(plan, data.learning_rate)
    S, m, n = u0.shape[0], len(plan.constraints), len(plan.objectives)
    full = lambda shape, v: jnp.full(shape, v, dt)
    return Carry(jnp.zeros((S,), jnp.int32), u0, jax.vmap(opt.init)(u0), full((S, m), 0.0), full((S,), MU_START),
                 full((S,), jnp.inf), full((S,), 1.0), full((S, m), 1.0), u0, full((S,), -jnp.inf),
                 full((S, n), jnp.nan), full((S, m), jnp.nan), jnp.zeros((S,), bool), full((S,), jnp.inf))


def _scale(x):
    """The largest finite |x| over the starts (axis name "starts"), 1 where none is positive."""
    a = jnp.where(jnp.isfinite(x), jnp.abs(x), 0.0)
    top = jax.lax.pmax(a, "starts")
    return jnp.where(top > 0, top, 1.0)


def _step(plan, data, c: Carry, offsets, active, weights):
    dt = c.u.dtype
    opt = _optimizer(plan, data.learning_rate)
    (f, g), pullback = jax.vjp(lambda u: _evaluate(plan, data, u, offsets, active), c.u)
    v = jnp.sum(weights * f)                                     # to maximise
    first = c.k == 0
    scale_f = jnp.where(first, _scale(v), c.scale_f)
    scale_g = jnp.where(first, _scale(jnp.where(active, g, 0.0)), c.scale_g)
    gs = jnp.where(active, g / scale_g, jnp.inf)
    viol = jnp.max(jnp.append(jnp.maximum(-gs, 0.0), 0.0))
    finite = jnp.isfinite(v) & jnp.all(jnp.isfinite(jnp.where(active, g, 0.0)))
    ok = finite & jnp.all(g >= -data.tol)
    # The best point: feasible beats infeasible; among feasible the larger objective, among
    # infeasible the smaller violation.
    better = finite & jnp.where(ok, ~c.best_ok | (v > c.best_v), ~c.best_ok & (viol < c.best_viol))
    pick = lambda new, old: jnp.where(better, new, old)
    best = dict(best_u=pick(c.u, c.best_u), best_v=pick(v, c.best_v), best_f=pick(f, c.best_f),
                best_g=pick(g, c.best_g), best_ok=c.best_ok | (better & ok), best_viol=pick(viol, c.best_viol))
    # Gradient of the augmented Lagrangian, through one reverse pass.
    pull_g = jnp.where(active, -jnp.maximum(c.lam - c.mu * gs, 0.0) / scale_g, 0.0)
    (grad,) = pullback((-weights / scale_f, jnp.where(jnp.isfinite(pull_g), pull_g, 0.0).astype(dt)))
    grad = jnp.where(jnp.isfinite(grad) & ~data.fixed, grad, 0.0)
    updates, state = opt.update(grad, c.opt, c.u)
    u = optax.projections.projection_box(optax.apply_updates(c.u, updates), 0.0, 1.0)
    live = c.k < plan.steps
    u = jnp.where(live & ~data.fixed, u, c.u)
    state = jax.tree_util.tree_map(lambda a, b: jnp.where(live, a, b), state, c.opt)
    # Multipliers and penalty, every steps // outer steps.
    period = max(plan.steps // plan.outer, 1)
    update = (live & ((c.k + 1) % period == 0)) if plan.constraints else jnp.zeros((), bool)
    lam = jnp.where(update & active, jnp.maximum(c.lam - c.mu * jnp.where(active, gs, 0.0), 0.0), c.lam)
    grow = update & (viol > 0.25 * c.viol)
    mu = jnp.where(grow, jnp.minimum(c.mu * MU_GROWTH, MU_MAX), c.mu)
    last = jnp.where(update, viol, c.viol)
    return Carry(c.k + 1, u, state, lam, mu, last, scale_f, scale_g, **best)


@functools.partial(jax.jit, static_argnames=("plan",))
def run_chunk(plan: Plan, data: Data, carry: Carry):
    """``plan.chunk`` evaluations of every start (steps past ``plan.steps`` only evaluate; the
    evaluation at step ``steps`` is the last point's). Returns (carry, history (chunk,)): the
    best feasible weighted objective over the starts before each step's update (-inf: none)."""

    def one(c, offsets, active, weights):
        def body(c, _):
            c = _step(plan, data, c, offsets, active, weights)
            return c, jnp.where(c.best_ok, c.best_v, -jnp.inf)

        return jax.lax.scan(body, c, None, length=plan.chunk)

    carry, hist = jax.vmap(one, axis_name="starts")(carry, data.offsets, data.active, data.weights)
    return carry, jnp.max(hist, axis=0)
