"""Design optimisation: a batched multi-start, bounded gradient optimiser (optax) over a
parametrisation theta -> Manipulator, for any differentiable measure of a design."""

from __future__ import annotations

import functools
from typing import Callable, NamedTuple, Union

import jax
import jax.numpy as jnp
import numpy as np
import optax

from ._manipulator import Manipulator


def symmetric_family(theta) -> Manipulator:
    """The paper's layout from theta (4,) = (base_side, crank, coupler, platform_radius).

    >>> symmetric_family(jnp.array([1.0, 0.9, 1.1, 0.3])).coupler.tolist()
    [1.1, 1.1, 1.1]
    """
    return Manipulator.symmetric(base_side=theta[0], crank=theta[1], coupler=theta[2], platform_radius=theta[3])


#: Built-in families: name -> (theta -> Manipulator, parameter names, default (lo, hi) bounds).
FAMILIES = {
    "symmetric": (symmetric_family, ("base_side", "crank", "coupler", "platform_radius"),
                  ((0.3, 0.1, 0.1, 0.05), (3.0, 3.0, 3.0, 1.0))),
}


class DesignResult(NamedTuple):
    """Result of :func:`optimize` (P parameters, ``starts`` initial designs).

    theta:   (P,) best parameters found over all starts and steps.
    value:   () the objective there (in the caller's sense: the maximum when maximising).
    robot:   the Manipulator ``family(theta)``.
    thetas:  (starts, P) best parameters of each start; values: (starts,) their objective.
    history: (steps,) best objective over all starts before each step's update
             (history[k] uses k + 1 gradient evaluations per start).
    evaluations: value-and-gradient evaluations made, starts * (steps + 1).
    """

    theta: jax.Array
    value: jax.Array
    robot: Manipulator
    thetas: jax.Array
    values: jax.Array
    history: jax.Array
    evaluations: int


@functools.partial(jax.jit, static_argnames=("objective", "family", "maximize", "steps"))
def _run(objective, family, maximize, steps, lo, hi, u0, learning_rate):
    """Projected Adam in the unit box u in [0, 1]^P (theta = lo + (hi - lo) u), per start."""
    sign = -1.0 if maximize else 1.0
    loss = lambda u: sign * objective(family(lo + (hi - lo) * u))
    value_and_grad = jax.value_and_grad(loss)
    opt = optax.adam(optax.cosine_decay_schedule(learning_rate, steps, alpha=0.01))
    inf = jnp.asarray(jnp.inf, u0.dtype)

    def keep_best(best, v, u):
        better = v < best[0]                                   # NaN never wins
        return jnp.where(better, v, best[0]), jnp.where(better, u, best[1])

    def one(u_init):
        def step(carry, _):
            u, state, best = carry
            v, g = value_and_grad(u)
            best = keep_best(best, v, u)
            g = jnp.where(jnp.isfinite(g), g, 0.0)
            updates, state = opt.update(g, state, u)
            u = optax.projections.projection_box(optax.apply_updates(u, updates), 0.0, 1.0)
            return (u, state, best), best[0]

        (u, _, best), hist = jax.lax.scan(step, (u_init, opt.init(u_init), (inf, u_init)), None, length=steps)
        best = keep_best(best, loss(u), u)
        return best[1], best[0], hist

    u, v, hist = jax.vmap(one)(u0)
    return lo + (hi - lo) * u, sign * v, sign * jnp.min(hist, axis=0)


def _resolve_family(family):
    if isinstance(family, str):
        if family not in FAMILIES:
            raise ValueError(f"optimize: unknown family {family!r}; built-in: {sorted(FAMILIES)}")
        return FAMILIES[family][0], FAMILIES[family][2]
    if not callable(family):
        raise TypeError(f"optimize: family must be a name or a callable theta -> Manipulator, got {family!r}")
    return family, None


def optimize(objective: Callable[[Manipulator], jax.Array], family: Union[str, Callable] = "symmetric",
             bounds=None, *, maximize: bool = True, starts: int = 16, steps: int = 200,
             learning_rate: float = 0.05, seed: int = 0, init=None) -> DesignResult:
    """Maximise (or minimise) ``objective(family(theta))`` over the box ``bounds``.

    All starts run at once in one jitted, vmapped call: projected Adam (optax) with a cosine
    learning-rate decay, in coordinates scaled to the unit box, keeping each start's best
    point. The objective must be differentiable (e.g. :func:`jaxik.orientation_volume`);
    non-finite gradients are zeroed. ``objective`` and ``family`` are static: pass the same
    function objects to reuse the compiled code.

    Args:
      objective: Manipulator -> () float.
      family: "symmetric" (theta = base_side, crank, coupler, platform_radius; see
        :data:`FAMILIES`) or a callable theta (P,) -> Manipulator.
      bounds: (lo, hi), each (P,), lo < hi; None for a built-in family's defaults.
      starts: number of initial designs, uniform in the box (``seed``) unless ``init``
        (starts, P) gives them. steps: Adam steps per start. learning_rate: in units of the
        box width.
    Returns:
      :class:`DesignResult`.

    >>> import jaxik
    >>> res = jaxik.design.optimize(lambda r: -jnp.sum((r.crank - 0.7) ** 2), bounds=None, starts=2, steps=50)
    >>> [round(float(v), 3) for v in res.theta[1:3]][0]
    0.7
    """
    if not callable(objective):
        raise TypeError(f"optimize: objective must be a callable Manipulator -> scalar, got {objective!r}")
    fam, default = _resolve_family(family)
    if bounds is None:
        if default is None:
            raise ValueError("optimize: bounds (lo, hi) are required for a custom family")
        bounds = default
    try:
        lo, hi = (np.asarray(b, np.float64) for b in bounds)
    except (TypeError, ValueError):
        raise ValueError(f"optimize: bounds must be (lo, hi) arrays, got {bounds!r}") from None
    if lo.ndim != 1 or lo.shape != hi.shape or lo.size == 0:
        raise ValueError(f"optimize: lo and hi must have one shape (P,), got {lo.shape}, {hi.shape}")
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo < hi)):
        raise ValueError(f"optimize: bounds need finite lo < hi, got {lo.tolist()}, {hi.tolist()}")
    for name, v in (("starts", starts), ("steps", steps)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ValueError(f"optimize: {name} must be a positive int, got {v!r}")
    if not (np.isfinite(learning_rate) and learning_rate > 0):
        raise ValueError(f"optimize: learning_rate must be positive, got {learning_rate!r}")
    dt = jnp.result_type(float)
    mid = jnp.asarray((lo + hi) / 2, dt)
    robot = jax.eval_shape(fam, mid)
    if not isinstance(robot, Manipulator):
        raise TypeError(f"optimize: family must return a Manipulator, got {type(robot).__name__}")
    out = jax.eval_shape(lambda t: objective(fam(t)), mid)
    if getattr(out, "shape", None) != () or not jnp.issubdtype(out.dtype, jnp.floating):
        raise ValueError(f"optimize: objective must return a float scalar, got {out}")
    if init is None:
        u0 = jax.random.uniform(jax.random.PRNGKey(seed), (int(starts), lo.size), dt)
    else:
        init = np.asarray(init, np.float64)
        if init.shape != (int(starts), lo.size):
            raise ValueError(f"optimize: init must have shape {(int(starts), lo.size)}, got {init.shape}")
        if np.any(init < lo) or np.any(init > hi):
            raise ValueError("optimize: init must lie within the bounds")
        u0 = jnp.asarray((init - lo) / (hi - lo), dt)
    lo_j, hi_j = jnp.asarray(lo, dt), jnp.asarray(hi, dt)
    thetas, values, history = _run(objective, fam, bool(maximize), int(steps), lo_j, hi_j, u0,
                                   jnp.asarray(learning_rate, dt))
    k = jnp.argmax(values) if maximize else jnp.argmin(values)
    theta = thetas[k]
    return DesignResult(theta, values[k], fam(theta), thetas, values, history, int(starts) * (int(steps) + 1))
