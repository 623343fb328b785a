"""Design optimisation: a batched multi-start, bounded gradient optimiser (optax) over a
parametrisation theta -> Manipulator, for any differentiable measure of a design."""

from __future__ import annotations

import functools
import warnings
from typing import Callable, NamedTuple, Union

import jax
import jax.numpy as jnp
import numpy as np
import optax

from ._jacobians import characteristic_length
from ._legs import leg, leg_row, leg_terms
from ._manipulator import MODES, Manipulator
from ._matrix3 import adjugate_det_rows
from ._numerics import safe_sqrt
from ._validation import check_robot, normalize_mode


# -- smooth grid measures ---------------------------------------------------------------------


def _leg_quantities(robot, X, Y, alpha):
    """IK leg terms (each (..., 3)) at S = (X, Y) and orientation alpha (broadcast), and the
    reach margin min_i min(|d_i| - |l1 - l2|, l1 + l2 - |d_i|) (...)."""
    dt = X.dtype
    s, c = jnp.sin(alpha)[..., None], jnp.cos(alpha)[..., None]
    legs = leg_terms(robot, X[..., None], Y[..., None], s, c)
    l1, l2 = (jnp.asarray(v, dt) for v in (robot.crank, robot.coupler))
    r = safe_sqrt(legs.r2)
    margin = jnp.min(jnp.minimum(r - jnp.abs(l1 - l2), (l1 + l2) - r), axis=-1)
    return legs, margin


def inverse_condition(legs, plus, length):
    """1 / kappa_F of J = A^-1 B with the orientation row scaled by ``length``, where
    kappa_F = |D J|_F |(D J)^-1|_F / 3 is the Frobenius-norm condition number that Gosselin
    and Angeles (1991) integrate; in [0, 1], 1 where isotropic, 0 at type-I and type-II
    singularities, a polynomial ratio (smooth) in between.

    legs: :class:`jaxik._legs.LegTerms` (..., 3); plus: (3,) bool, sigma_i = +1. Returns (...).
    With M = B^-1 A D^-1 (rows m_i = a_i D^-1 / B_ii): 1 / kappa_F = 3 |det(A D^-1)| |prod B_ii|
    / sqrt(sum_i |a_i D^-1|^2 prod_{j != i} B_jj^2 * sum_rc adj(A D^-1)_rc^2 B_cc^2).
    """
    rows, b = [], []
    for i in range(3):
        row = leg_row(leg(legs, i), bool(plus[i]))
        rows.append((row.ax, row.ay, row.arot / length))
        b.append(row.b)
    adj, det = adjugate_det_rows(rows)
    b2 = [v * v for v in b]
    n2 = [sum(x * x for x in row) for row in rows]
    s1 = n2[0] * b2[1] * b2[2] + n2[1] * b2[0] * b2[2] + n2[2] * b2[0] * b2[1]
    s2 = sum(adj[r][c] * adj[r][c] * b2[c] for r in range(3) for c in range(3))
    tiny = jnp.finfo(det.dtype).tiny
    return 3 * jnp.abs(det * b[0] * b[1] * b[2]) / safe_sqrt(jnp.maximum(s1 * s2, tiny))


def _grid(box, n, dt):
    x = jnp.asarray(np.linspace(box[0], box[1], n + 1)[:-1] + (box[1] - box[0]) / (2 * n), dt)
    y = jnp.asarray(np.linspace(box[2], box[3], n + 1)[:-1] + (box[3] - box[2]) / (2 * n), dt)
    return jnp.meshgrid(x, y, indexing="ij")


def _check_grid(fn, robot, box, n, width, mode):
    check_robot(robot, fn)
    try:
        box = tuple(float(v) for v in box)
    except (TypeError, ValueError):
        raise ValueError(f"{fn}: box must be (x_lo, x_hi, y_lo, y_hi), got {box!r}") from None
    if len(box) != 4 or not (box[0] < box[1] and box[2] < box[3]) or not np.all(np.isfinite(box)):
        raise ValueError(f"{fn}: box must be finite (x_lo, x_hi, y_lo, y_hi) with lo < hi, got {box!r}")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
        raise ValueError(f"{fn}: n must be an int >= 2, got {n!r}")
    h = max((box[1] - box[0]) / n, (box[3] - box[2]) / n)
    width = h if width is None else width
    if not isinstance(width, jax.core.Tracer) and not float(width) > 0:
        raise ValueError(f"{fn}: width must be positive, got {width!r}")
    return box, int(n), width, (None if mode is None else normalize_mode(mode))


@functools.partial(jax.jit, static_argnames=("box", "n", "mode"))
def _smooth_maps(robot, alpha, box, n, width, mode, length):
    dt = jnp.result_type(alpha, float)
    X, Y = _grid(box, n, dt)
    alpha = jnp.asarray(alpha, dt).reshape(-1)[:, None, None]                 # (na, 1, 1)
    legs, margin = _leg_quantities(robot.astype(dt), X, Y, alpha)
    weight = jax.nn.sigmoid(margin / width)                                   # (na, n, n)
    length = characteristic_length(robot) if length is None else length
    modes = range(8) if mode is None else (mode,)
    inv = jnp.max(jnp.stack([inverse_condition(legs, MODES[m] > 0, length) for m in modes]), axis=0)
    # Outside the reach the B_ii are rounding noise (0 / 0): 0 there, continuous since a leg at
    # its reach limit has B_ii = 0.
    inv = jnp.where(margin > 0, inv, 0.0)
    cell = (box[1] - box[0]) * (box[3] - box[2]) / n ** 2
    return weight, inv, cell


def smooth_area(robot: Manipulator, alpha, box, n: int = 128, width=None):
    """Smoothed grid area of the constant-orientation workspace (no joint limits), averaged
    over the orientations ``alpha`` (scalar or (na,)): sum over the n x n cell centres of
    ``box`` = (x_lo, x_hi, y_lo, y_hi) of sigmoid(reach margin / width) * cell area.
    ``width`` (length, default the cell size) and the cell shrink together: the value and
    its gradient converge to those of :func:`jaxik.constant_orientation_area` (tested).

    >>> import jaxik
    >>> robot = jaxik.Manipulator.symmetric(crank=0.9, coupler=1.1)
    >>> a = jaxik.design.smooth_area(robot, 0.0, (-2.0, 3.0, -2.0, 3.0), n=128)
    >>> abs(float(a) - float(jaxik.constant_orientation_area(robot, 0.0))) < 0.05
    True
    """
    box, n, width, _ = _check_grid("smooth_area", robot, box, n, width, 0)
    weight, _, cell = _smooth_maps(robot, alpha, box, n, width, 0, None)
    return jnp.sum(weight) * cell / weight.shape[0]


def conditioning_index(robot: Manipulator, alpha, box, n: int = 128, mode=0, width=None, length=None):
    """Global conditioning index (Gosselin and Angeles 1991): the mean of 1 / kappa_F
    (:func:`inverse_condition`) over the workspace, in working mode ``mode`` (an int, a sign
    triple, or None for the best mode at each point), on the smoothed grid of
    :func:`smooth_area` and averaged over the orientations ``alpha``. In [0, 1]; smooth in the
    geometry. Joint limits are not considered.

    >>> import jaxik
    >>> g = jaxik.design.conditioning_index(jaxik.Manipulator.paper(), 0.0, (-2.0, 3.0, -2.0, 3.0), n=32)
    >>> 0 < float(g) < 1
    True
    """
    box, n, width, mode = _check_grid("conditioning_index", robot, box, n, width, mode)
    weight, inv, _ = _smooth_maps(robot, alpha, box, n, width, mode, length)
    return jnp.sum(weight * inv) / jnp.sum(weight)


@functools.partial(jax.jit, static_argnames=("mode",))
def _feasibility(robot, poses, mode, width, kappa, tau, length):
    dt = poses.dtype
    legs, margin = _leg_quantities(robot.astype(dt), poses[:, 0], poses[:, 1], poses[:, 2])
    length = characteristic_length(robot) if length is None else length
    inv = jnp.where(margin > 0, inverse_condition(legs, MODES[mode] > 0, length), 0.0)
    score = jax.nn.sigmoid(margin / width)
    if kappa is not None:
        log_inv = jnp.log(jnp.maximum(inv, jnp.finfo(dt).tiny))
        score = score * jax.nn.sigmoid((jnp.log(kappa) + log_inv) / tau)
    return jnp.mean(score)


def task_feasibility(robot: Manipulator, poses, mode=0, kappa=None, width=0.01, tau=0.05, length=None):
    """Smooth share of a task reached in one working mode: the mean over poses (N, 3) of
    sigmoid(reach margin / width), times sigmoid((log kappa - log kappa_F) / tau) when a
    condition bound ``kappa`` is given (kappa_F: :func:`inverse_condition`). In [0, 1]; 1 when
    every pose is reached well inside with kappa_F well below kappa. Joint limits are not
    considered. For an (x, y) box times an alpha range, pass a grid of its poses.

    >>> import jaxik
    >>> poses = jnp.array([[0.5, 0.3, 0.1], [0.4, 0.35, 0.0], [9.0, 9.0, 0.0]])
    >>> round(float(jaxik.design.task_feasibility(jaxik.Manipulator.paper(), poses)), 3)
    0.667
    """
    check_robot(robot, "task_feasibility")
    poses = jnp.asarray(poses)
    if poses.ndim != 2 or poses.shape[1] != 3 or poses.shape[0] == 0:
        raise ValueError(f"task_feasibility: poses must have shape (N, 3), got {poses.shape}")
    for name, v in (("width", width), ("tau", tau)) + ((("kappa", kappa),) if kappa is not None else ()):
        if not isinstance(v, jax.core.Tracer) and not float(v) > (1.0 if name == "kappa" else 0.0):
            raise ValueError(f"task_feasibility: {name} must be positive (kappa > 1), got {v!r}")
    poses = jnp.asarray(poses, jnp.result_type(poses, float))
    return _feasibility(robot, poses, normalize_mode(mode), width, kappa, tau, length)


# -- the optimiser -------------------------------------------------------------------------------


def symmetric_family(theta) -> Manipulator:
    """The paper's layout from theta (4,) = (base_side, crank, coupler, platform_radius).

    >>> symmetric_family(jnp.array([1.0, 0.9, 1.1, 0.3])).coupler.tolist()
    [1.1, 1.1, 1.1]
    """
    return Manipulator.symmetric(base_side=theta[0], crank=theta[1], coupler=theta[2], platform_radius=theta[3])


@functools.lru_cache(maxsize=32)
def budget_family(budget: float) -> Callable:
    """The symmetric layout at a fixed link budget: theta (3,) = (base_side, crank share,
    platform_radius) -> crank = share * budget, coupler = (1 - share) * budget. Cached per
    budget, so that :func:`optimize` reuses its compiled code.

    >>> budget_family(2.0)(jnp.array([1.0, 0.25, 0.3])).coupler.tolist()
    [1.5, 1.5, 1.5]
    """
    budget = float(budget)
    if not (np.isfinite(budget) and budget > 0):
        raise ValueError(f"budget_family: budget must be a positive length, got {budget}")

    def family(theta):
        return Manipulator.symmetric(base_side=theta[0], crank=theta[1] * budget, coupler=(1 - theta[1]) * budget,
                                     platform_radius=theta[2])

    return family


#: Built-in families: name -> (theta -> Manipulator, parameter names, default (lo, hi) bounds).
FAMILIES = {
    "symmetric": (symmetric_family, ("base_side", "crank", "coupler", "platform_radius"),
                  ((0.3, 0.1, 0.1, 0.05), (3.0, 3.0, 3.0, 1.0))),
}


class DesignResult(NamedTuple):
    """Result of :func:`optimize` (P parameters, ``starts`` initial designs).

    theta:   (P,) best parameters found over all starts and steps.
    value:   () the objective there (in the caller's sense: the maximum when maximising);
             NaN, with a RuntimeWarning, when the objective was finite at no design evaluated.
    robot:   the Manipulator ``family(theta)``.
    thetas:  (starts, P) best parameters of each start; values: (starts,) their objective
             (NaN for a start that never found a finite one).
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
    found = jnp.isfinite(values)
    if not bool(jnp.any(found)):
        warnings.warn("optimize: the objective was not finite at any design evaluated (every start); "
                      "the result's value is NaN", RuntimeWarning, stacklevel=2)
    values, history = (jnp.where(jnp.isfinite(v), v, jnp.nan) for v in (values, history))
    k = jnp.nanargmax(jnp.where(found, values, -jnp.inf)) if maximize else jnp.nanargmin(jnp.where(found, values, jnp.inf))
    theta = thetas[k]
    return DesignResult(theta, values[k], fam(theta), thetas, values, history, int(starts) * (int(steps) + 1))
