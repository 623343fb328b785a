"""Design optimisation: a batched multi-start, bounded gradient optimiser (optax) over a
parametrisation theta -> Manipulator, for any differentiable measure of a design."""

from __future__ import annotations

import functools
import itertools
import numbers
import warnings
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax
from jaxtyping import Array, Float

from . import _memory
from ._area import UNMODELLED
from ._jacobians import characteristic_length
from ._legs import leg, leg_row, leg_terms
from ._manipulator import MODES, OPTIONAL, Manipulator
from ._matrix3 import adjugate_det_rows
from ._memory import format_bytes
from ._numerics import float_dtype, grid_axis, is_traced, reach_margin, safe_sqrt
from ._validation import as_real, check_robot, normalize_mode

__all__ = ["smooth_area", "conditioning_index", "task_feasibility", "inverse_condition", "symmetric_family",
           "budget_family", "FAMILIES", "DesignResult", "optimize", "BUDGET_RANGE", "CELL_BYTES",
           "IGNORED_CONSTRAINTS", "symmetric_parameters", "budget_parameters", "is_symmetric", "volume_fields"]


# -- checks made before any work ------------------------------------------------------------------

#: The fields of a robot that constrain its configurations beyond the reach (they make ``ik``
#: invalid); the grid measures below model the reach only and refuse a robot that has one.
IGNORED_CONSTRAINTS = ("joint_limits", "elbow_limits", "platform_joint_limits", "link_width")

#: Bytes per grid cell and orientation (per pose for :func:`task_feasibility`) that the value and
#: the gradient of each measure hold at once in float64 (measured from XLA's buffer assignment on
#: the CPU: 128, 656 and 2472 for smooth_area, conditioning_index in one mode and in all 8, and 576
#: for task_feasibility), with a safety factor of 2. Halved in float32.
CELL_BYTES = {"smooth_area": 256, "conditioning_index": 1312, "conditioning_index_all_modes": 4944,
              "task_feasibility": 1152}


def _refuse_constraints(robot, fn: str) -> None:
    for field in IGNORED_CONSTRAINTS:
        if getattr(robot, field, None) is not None:
            raise ValueError(f"{fn}: the robot has {field}, which this measure ignores (it models the reach "
                             f"only); measure such a robot with jaxik.sweep, or drop the field "
                             f"(robot.replace({field}=None)) to measure the reach alone")


def _positive_real(fn: str, name: str, v, allow_traced: bool = True):
    """A positive finite real number (a Python or NumPy scalar, or a 0-d real array), or a
    tracer (checked by shape only); anything else is refused."""
    if allow_traced and is_traced(v):
        if jnp.ndim(v) != 0:
            raise ValueError(f"{fn}: {name} must be a scalar, got shape {jnp.shape(v)}")
        return v
    ok = isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))
    if not ok and isinstance(v, (np.ndarray, jax.Array)) and v.ndim == 0 and v.dtype.kind in "iuf":
        ok = True
    if not ok or not (np.isfinite(float(v)) and float(v) > 0):
        raise ValueError(f"{fn}: {name} must be a positive finite number, got {v!r}")
    return v


def _positive_int(fn: str, name: str, v, least: int = 1) -> int:
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)) or v < least:
        raise ValueError(f"{fn}: {name} must be an int >= {least}, got {v!r}")
    return int(v)


def _orientations(fn: str, alpha):
    """alpha: a scalar or (na,) of finite orientations (rad) spanning at most one turn (more is
    taken for degrees); tracers checked by shape only."""
    a = as_real(alpha, fn, "alpha")
    if a.ndim > 1 or a.size == 0:
        raise ValueError(f"{fn}: alpha must be a scalar or a non-empty (na,) array, got shape {a.shape}")
    if not is_traced(a):
        if not bool(jnp.all(jnp.isfinite(a))):
            raise ValueError(f"{fn}: alpha must be finite, got {np.asarray(a).tolist()}")
        span = float(jnp.max(a) - jnp.min(a))
        if span > 2 * np.pi * (1 + 1e-12):
            raise ValueError(f"{fn}: the orientations alpha span {span:.6g} rad, more than one turn; angles are in "
                             f"radians (degrees? convert with jaxik.deg)")
    return a


# -- smooth grid measures ---------------------------------------------------------------------


def _leg_quantities(robot, X, Y, alpha):
    """IK leg terms (each (..., 3)) at S = (X, Y) and orientation alpha (broadcast), and the
    reach margin min_i min(|d_i| - |l1 - l2|, l1 + l2 - |d_i|) (...)."""
    dt = X.dtype
    s, c = jnp.sin(alpha)[..., None], jnp.cos(alpha)[..., None]
    legs = leg_terms(robot, X[..., None], Y[..., None], s, c)
    l1, l2 = (jnp.asarray(v, dt) for v in (robot.crank, robot.coupler))
    margin = jnp.min(reach_margin(safe_sqrt(legs.r2), l1, l2), axis=-1)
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
    x = jnp.asarray(grid_axis(box[0], box[1], n), dt)
    y = jnp.asarray(grid_axis(box[2], box[3], n), dt)
    return jnp.meshgrid(x, y, indexing="ij")


def _check_grid(fn, robot, alpha, box, n, width, mode, length=None, memory_key=None):
    """Every argument of a grid measure checked before any work; returns them normalised."""
    check_robot(robot, fn)
    _refuse_constraints(robot, fn)
    alpha = _orientations(fn, alpha)
    try:
        box = tuple(float(v) for v in box)
    except (TypeError, ValueError):
        raise ValueError(f"{fn}: box must be (x_lo, x_hi, y_lo, y_hi), got {box!r}") from None
    if len(box) != 4 or not np.all(np.isfinite(box)) or not (box[0] < box[1] and box[2] < box[3]):
        raise ValueError(f"{fn}: box must be finite (x_lo, x_hi, y_lo, y_hi) with lo < hi, got {box!r}")
    n = _positive_int(fn, "n", n, least=2)
    mode = None if mode is None else normalize_mode(mode, fn)
    h = max((box[1] - box[0]) / n, (box[3] - box[2]) / n)
    width = h if width is None else _positive_real(fn, "width", width)
    if length is not None:
        _positive_real(fn, "length", length)
    key = memory_key or fn
    if key == "conditioning_index" and mode is None:
        key = "conditioning_index_all_modes"
    scale = np.dtype(float_dtype(alpha.dtype)).itemsize / 8
    na = int(np.size(alpha))
    _memory.check_memory(fn, CELL_BYTES[key] * scale * n * n * na,
                  f"n={n} ({n} x {n} cells) at {na} orientation{'s' * (na > 1)} (value and gradient)",
                  "use a smaller n or fewer orientations", device=True)
    return alpha, box, n, width, mode


@functools.partial(jax.jit, static_argnames=("box", "n", "mode"))
def _smooth_maps(robot, alpha, box, n, width, mode, length):
    dt = float_dtype(alpha)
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


def smooth_area(robot: Manipulator, alpha, *, box, n: int = 128, width=None):
    """Smoothed grid area of the constant-orientation workspace, averaged over the
    orientations ``alpha`` (scalar or (na,), rad, spanning at most one turn): sum over the n x n cell centres of
    ``box`` = (x_lo, x_hi, y_lo, y_hi) of sigmoid(reach margin / width) * cell area.
    ``width`` (length, default the cell size) and the cell shrink together: the value and
    its gradient converge to those of :func:`jaxik.constant_orientation_area` (tested).

    It models the reach of the legs only: the area is the same in every working mode, and
    ``joint_offsets`` do not change it. A robot with a constraint it does not model
    (``joint_limits``, ``elbow_limits``, ``platform_joint_limits`` or ``link_width``) is
    refused with a ValueError naming the field: measure such a robot with :func:`jaxik.sweep`.
    Sizes are checked against the free memory before any work: the value and its gradient hold
    about :data:`CELL_BYTES` bytes per cell and orientation at once.

    >>> import jaxik
    >>> robot = jaxik.Manipulator.symmetric(crank=0.9, coupler=1.1)
    >>> a = jaxik.design.smooth_area(robot, 0.0, box=(-2.0, 3.0, -2.0, 3.0), n=128)
    >>> abs(float(a) - float(jaxik.constant_orientation_area(robot, 0.0))) < 0.05
    True
    """
    alpha, box, n, width, _ = _check_grid("smooth_area", robot, alpha, box, n, width, 0)
    weight, _, cell = _smooth_maps(robot, alpha, box, n, width, 0, None)
    return jnp.sum(weight) * cell / weight.shape[0]


def conditioning_index(robot: Manipulator, alpha, mode=0, *, box, n: int = 128, width=None, length=None):
    """Global conditioning index (Gosselin and Angeles 1991): the mean of 1 / kappa_F
    (:func:`inverse_condition`) over the workspace, in working mode ``mode`` (an int, a sign
    triple, or None for the best mode at each point), on the smoothed grid of
    :func:`smooth_area` and averaged over the orientations ``alpha``. In [0, 1]; smooth in the
    geometry. ``length`` (default :func:`jaxik.characteristic_length`) scales the orientation
    row of the Jacobian.

    Like :func:`smooth_area` it models the reach only (kappa_F does not depend on
    ``joint_offsets``) and refuses a robot with ``joint_limits``, ``elbow_limits``,
    ``platform_joint_limits`` or ``link_width`` (use :func:`jaxik.sweep`, whose condition maps
    honour them); sizes are checked against the free memory first.

    >>> import jaxik
    >>> g = jaxik.design.conditioning_index(jaxik.Manipulator.paper(), 0.0, box=(-2.0, 3.0, -2.0, 3.0), n=32)
    >>> 0 < float(g) < 1
    True
    """
    alpha, box, n, width, mode = _check_grid("conditioning_index", robot, alpha, box, n, width, mode, length)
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


def task_feasibility(robot: Manipulator, poses, mode=0, *, kappa=None, width=0.01, tau=0.05, length=None):
    """Smooth share of a task reached in one working mode: the mean over poses (N, 3) of
    sigmoid(reach margin / width), times sigmoid((log kappa - log kappa_F) / tau) when a
    condition bound ``kappa`` is given (kappa_F: :func:`inverse_condition`). In [0, 1]; 1 when
    every pose is reached well inside with kappa_F well below kappa. For an (x, y) box times an
    alpha range, pass a grid of its poses.

    Like :func:`smooth_area` it models the reach only and refuses a robot with
    ``joint_limits``, ``elbow_limits``, ``platform_joint_limits`` or ``link_width`` (check such
    a robot's task with ``jaxik.ik(...).valid`` or :func:`jaxik.sweep`); poses must be finite,
    and their number is checked against the free memory first.

    >>> import jaxik
    >>> poses = jnp.array([[0.5, 0.3, 0.1], [0.4, 0.35, 0.0], [9.0, 9.0, 0.0]])
    >>> round(float(jaxik.design.task_feasibility(jaxik.Manipulator.paper(), poses)), 3)
    0.667
    """
    fn = "task_feasibility"
    check_robot(robot, fn)
    _refuse_constraints(robot, fn)
    mode = normalize_mode(mode, fn)
    if mode is None:
        raise ValueError(f"{fn}: mode must be one working mode (an int 0..7 or a sign triple), got None")
    poses = as_real(poses, fn, "poses")
    if poses.ndim != 2 or poses.shape[1] != 3 or poses.shape[0] == 0:
        raise ValueError(f"{fn}: poses must have shape (N, 3), got {poses.shape}")
    if not is_traced(poses) and not bool(jnp.all(jnp.isfinite(poses))):
        raise ValueError(f"{fn}: poses must be finite")
    _positive_real(fn, "width", width)
    _positive_real(fn, "tau", tau)
    if kappa is not None:
        _positive_real(fn, "kappa", kappa)
        if not is_traced(kappa) and not float(kappa) > 1:
            raise ValueError(f"{fn}: kappa must be a condition number bound > 1, got {kappa!r}")
    if length is not None:
        _positive_real(fn, "length", length)
    _memory.check_memory(fn, CELL_BYTES[fn] * np.dtype(poses.dtype).itemsize / 8 * poses.shape[0],
                  f"{poses.shape[0]} poses (value and gradient)", "use fewer poses", device=True)
    return _feasibility(robot, poses, mode, width, kappa, tau, length)


# -- the optimiser -------------------------------------------------------------------------------


def symmetric_family(theta) -> Manipulator:
    """The paper's layout from theta (4,) = (base_side, crank, coupler, platform_radius).

    >>> symmetric_family(jnp.array([1.0, 0.9, 1.1, 0.3])).coupler.tolist()
    [1.1, 1.1, 1.1]
    """
    return Manipulator.symmetric(base_side=theta[0], crank=theta[1], coupler=theta[2], platform_radius=theta[3])


#: The names of theta's entries (:func:`optimize` refuses bounds of another length).
symmetric_family.parameters = ("base_side", "crank", "coupler", "platform_radius")

#: The link budgets :func:`budget_family` takes: its fourth power (areas squared, as the
#: conditioning measures form them) stays a normal float32 number, in any length unit.
BUDGET_RANGE = (1e-9, 1e9)


def budget_family(budget: float) -> Callable:
    """The symmetric layout at a fixed link budget: theta (3,) = (base_side, crank share,
    platform_radius) -> crank = share * budget, coupler = (1 - share) * budget. Cached per
    budget, so that :func:`optimize` reuses its compiled code. ``budget``: a real number in
    :data:`BUDGET_RANGE` (others are refused).

    >>> budget_family(2.0)(jnp.array([1.0, 0.25, 0.3])).coupler.tolist()
    [1.5, 1.5, 1.5]
    """
    ok = isinstance(budget, numbers.Real) and not isinstance(budget, (bool, np.bool_))
    if not ok and isinstance(budget, (np.ndarray, jax.Array)) and budget.ndim == 0 and budget.dtype.kind in "iuf":
        ok = not is_traced(budget)
    if not ok:
        raise ValueError(f"budget_family: budget must be a real number (a length), got {budget!r}")
    value = float(budget)
    if not (np.isfinite(value) and BUDGET_RANGE[0] <= value <= BUDGET_RANGE[1]):
        raise ValueError(f"budget_family: budget must be a length between {BUDGET_RANGE[0]:g} and "
                         f"{BUDGET_RANGE[1]:g}, got {value!r}")
    return _budget_family(value)


@functools.lru_cache(maxsize=32)
def _budget_family(budget: float) -> Callable:
    def family(theta):
        return Manipulator.symmetric(base_side=theta[0], crank=theta[1] * budget, coupler=(1 - theta[1]) * budget,
                                     platform_radius=theta[2])

    family.parameters = ("base_side", "crank_share", "platform_radius")
    return family


def symmetric_parameters(robot: Manipulator) -> np.ndarray:
    """The :func:`symmetric_family` parameters (4,) = (base_side, crank, coupler,
    platform_radius) read back from a robot: the distance B_1 B_2, the mean crank and coupler
    lengths and the RMS distance of the platform points from S. For a robot of the symmetric
    layout (:func:`is_symmetric`) they rebuild it; for another they are its nearest summary.
    Host code (NumPy, float64).

    Args:
      robot: one Manipulator.

    Returns:
      A (4,) float64 array.

    >>> symmetric_parameters(Manipulator.symmetric(base_side=2.0, crank=0.8)).round(12).tolist()
    [2.0, 0.8, 1.0, 0.3]
    """
    base, platform = np.asarray(robot.base, float), np.asarray(robot.platform, float)
    side = float(np.linalg.norm(base[1] - base[0]))
    radius = float(np.sqrt(np.mean(np.sum(platform ** 2, -1))))
    return np.array([side, float(np.mean(np.asarray(robot.crank, float))),
                     float(np.mean(np.asarray(robot.coupler, float))), radius])


def budget_parameters(robot: Manipulator, budget: float) -> np.ndarray:
    """The :func:`budget_family` parameters (3,) = (base_side, crank share, platform_radius)
    of a robot at the link budget ``budget`` (crank + coupler): the share is the mean crank
    length over ``budget`` (see :func:`symmetric_parameters`). Host code.

    Args:
      robot: one Manipulator.
      budget: the link budget, a positive finite length.

    Returns:
      A (3,) float64 array.

    >>> budget_parameters(Manipulator.symmetric(crank=0.5, coupler=1.5), 2.0).round(12).tolist()
    [1.0, 0.25, 0.3]
    """
    if isinstance(budget, (bool, np.bool_)) or not isinstance(budget, (int, float, np.integer, np.floating)) \
            or not (np.isfinite(budget) and budget > 0):
        raise ValueError(f"budget_parameters: budget must be a positive finite number, got {budget!r}")
    side, crank, _, radius = symmetric_parameters(robot)
    return np.array([side, crank / float(budget), radius])


def is_symmetric(robot: Manipulator) -> bool:
    """Whether ``robot`` is ``Manipulator.symmetric`` of its :func:`symmetric_parameters`
    (equilateral base with B_1 at the origin and B_2 on the x axis, equilateral platform about
    S, equal legs), to a relative 1e-9. The optional fields are not compared.

    Args:
      robot: one Manipulator.

    Returns:
      A Python bool.

    >>> is_symmetric(Manipulator.symmetric(crank=1.2)), is_symmetric(Manipulator.paper().replace(crank=[1, 1, 1.1]))
    (True, False)
    """
    theta = symmetric_parameters(robot)
    side, crank, coupler, radius = theta.tolist()
    sym = Manipulator.symmetric(base_side=side, crank=crank, coupler=coupler, platform_radius=radius)
    scale = float(np.max(theta))
    return all(np.allclose(np.asarray(getattr(robot, n), float), np.asarray(getattr(sym, n), float),
                           rtol=1e-9, atol=1e-9 * scale) for n in ("base", "crank", "coupler", "platform"))


def volume_fields(robot: Manipulator) -> tuple[dict, tuple[str, ...]]:
    """(kept, refused): the optional fields ``robot`` has, split for designing by the
    workspace volume (:func:`jaxik.orientation_volume`). ``kept`` (name -> value): those the
    volume honours (the joint, elbow and platform joint limits) or that do not depend on the
    lengths (joint offsets, actuator limits), to carry into a designed robot; ``refused``:
    those the volume does not model (``link_width``), which a design would silently ignore.

    Args:
      robot: one Manipulator.

    Returns:
      (kept, refused): a dict of field name to value, and a tuple of field names.

    >>> volume_fields(Manipulator.symmetric(link_width=0.05, joint_offsets=[0.1, 0.0, 0.0]))[1]
    ('link_width',)
    """
    present = [n for n in OPTIONAL if getattr(robot, n) is not None]
    return ({n: getattr(robot, n) for n in present if n not in UNMODELLED},
            tuple(n for n in present if n in UNMODELLED))


#: Built-in families: name -> (theta -> Manipulator, parameter names, default (lo, hi) bounds).
FAMILIES = {
    "symmetric": (symmetric_family, symmetric_family.parameters,
                  ((0.3, 0.1, 0.1, 0.05), (3.0, 3.0, 3.0, 1.0))),
}


class DesignResult(NamedTuple):
    """Result of :func:`optimize` (P parameters, ``starts`` initial designs).

    theta:   (P,) best parameters found over all starts and steps.
    value:   () the objective there (in the caller's sense: the maximum when maximising);
             NaN, with a RuntimeWarning, when the objective was finite at no design evaluated.
             Only finite values count: NaN, +inf and -inf are never a best point.
    robot:   the Manipulator ``family(theta)``.
    thetas:  (starts, P) best parameters of each start; values: (starts,) their objective
             (NaN for a start that never found a finite one).
    history: (steps,) best objective over all starts before each step's update
             (history[k] uses k + 1 gradient evaluations per start).
    evaluations: value-and-gradient evaluations made, starts * (steps + 1).

    Shapes: theta (P,), value (), thetas (starts, P), values (starts,), history (steps,).
    """

    # (a leading space in a one-axis shape: jaxtyping's way past pyflakes' F821 on " P")
    theta: Float[Array, " P"]
    value: Float[Array, ""]
    robot: Manipulator
    thetas: Float[Array, "starts P"]
    values: Float[Array, " starts"]
    history: Float[Array, " steps"]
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
        better = jnp.isfinite(v) & (v < best[0])               # NaN and +-inf never win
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


def _corners(lo, hi, limit=256):
    """The box's corners (every one while there are at most ``limit``), then its centre."""
    if 2 ** lo.size <= limit:
        picks = itertools.product((False, True), repeat=lo.size)
    else:  # lo, hi, and each corner one coordinate away from them
        eye = np.eye(lo.size, dtype=bool)
        picks = [np.zeros(lo.size, bool), np.ones(lo.size, bool), *eye, *~eye]
    return [np.where(np.asarray(p), hi, lo) for p in picks] + [(lo + hi) / 2]


def _check_family(fam, lo, hi, dt, init):
    """The family evaluated concretely (NumPy theta, so that an index past P raises) at the
    box's corners and centre, and at the given starts: each must be a valid Manipulator."""
    names = getattr(fam, "parameters", None)
    if names is not None and len(names) != lo.size:
        raise ValueError(f"optimize: this family takes {len(names)} parameters {tuple(names)}, but the bounds "
                         f"have {lo.size}")
    points = [("the bounds' corner", c) for c in _corners(lo, hi)]
    if init is not None:
        points += [(f"init[{k}]", row) for k, row in enumerate(np.unique(init, axis=0)[:64])]
    for where, theta in points:
        try:
            robot = fam(np.asarray(theta, dt))
        except (ValueError, TypeError, IndexError, ArithmeticError) as err:
            raise ValueError(f"optimize: the family is not a valid robot at {where} theta = "
                             f"{np.asarray(theta).tolist()}: {err}") from None
        if not isinstance(robot, Manipulator):
            raise TypeError(f"optimize: family must return a Manipulator, got {type(robot).__name__}")


def _compiled_run(objective, fam, maximize, steps, lo_j, hi_j, u0, lr):
    """_run compiled for these shapes (cached by JAX: a repeat costs nothing), after checking
    its buffers, as XLA assigns them, against the free memory."""
    # optax's schedules mix int32 step counts with floats, which strict dtype promotion refuses.
    with jax.numpy_dtype_promotion("standard"):
        compiled = _run.lower(objective, fam, maximize, steps, lo_j, hi_j, u0, lr).compile()
    try:
        m = compiled.memory_analysis()
        need = m.temp_size_in_bytes + m.argument_size_in_bytes + m.output_size_in_bytes
    except Exception:  # a backend without the analysis: nothing to check against
        need = None
    if need:
        starts = u0.shape[0]
        _memory.check_memory("optimize", need, f"starts={starts} (about {format_bytes(need / starts)} per start)",
                      "use fewer starts", device=True)
    return compiled


def _checked_options(objective, family, bounds, maximize, starts, steps, learning_rate, seed, init):
    """:func:`optimize`'s options checked before any work: (family, lo, hi, starts, steps, init)
    with lo, hi (P,) float64 and init None or (starts, P) float64 within the bounds."""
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
    starts = _positive_int("optimize", "starts", starts)
    steps = _positive_int("optimize", "steps", steps)
    _positive_real("optimize", "learning_rate", learning_rate, allow_traced=False)
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"optimize: seed must be an int, got {seed!r}")
    if not isinstance(maximize, (bool, np.bool_)):
        raise ValueError(f"optimize: maximize must be True or False, got {maximize!r}")
    return fam, lo, hi, starts, steps, _checked_init(init, starts, lo, hi)


def _checked_init(init, starts, lo, hi):
    """``init`` as a finite (starts, P) float64 array within [lo, hi], or None."""
    if init is not None:
        try:
            init = np.asarray(init, np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"optimize: init must be a real (starts, P) array, got {init!r}") from None
        if init.shape != (starts, lo.size):
            raise ValueError(f"optimize: init must have shape {(starts, lo.size)}, got {init.shape}")
        if not np.all(np.isfinite(init)):
            raise ValueError("optimize: init must be finite")
        if np.any(init < lo) or np.any(init > hi):
            raise ValueError("optimize: init must lie within the bounds")
    return init


def optimize(objective: Callable[[Manipulator], jax.Array], family: str | Callable = "symmetric",
             bounds=None, *, maximize: bool = True, starts: int = 16, steps: int = 200,
             learning_rate: float = 0.05, seed: int = 0, init=None) -> DesignResult:
    """Maximise (or minimise) ``objective(family(theta))`` over the box ``bounds``.

    All starts run at once in one jitted, vmapped call: projected Adam (optax) with a cosine
    learning-rate decay, in coordinates scaled to the unit box, keeping each start's best
    point. The objective must be differentiable (e.g. :func:`jaxik.orientation_volume`);
    non-finite gradients are zeroed. ``objective`` and ``family`` are static: pass the same
    function objects to reuse the compiled code.

    Only finite objective values count as a start's best point, whether maximising or
    minimising: NaN, +inf and -inf are read as failed evaluations (a degenerate design's
    division by zero, say), never as an optimum, so a maximiser does not return +inf. A start
    that met no finite value reports NaN; where no start did, ``value`` is NaN and a
    RuntimeWarning says so.

    Checked before any work: the bounds' length against a built-in family's parameters; the
    family, evaluated concretely at the box's corners (every corner up to 8 parameters), its
    centre and each ``init`` row, must give a valid Manipulator there (so a family whose
    lengths are monotone in theta, as the built-in ones are, is valid in the whole box; a
    custom family's validity between those points is the caller's); ``starts``, ``steps``
    positive ints, ``learning_rate`` a positive finite number, ``init`` finite and within the
    bounds. Then the compiled run's buffers (XLA's buffer assignment, all starts at once) are
    checked against the free memory: too many starts are refused with a ValueError that says
    how much they need.

    Args:
      objective: Manipulator -> () float.
      family: "symmetric" (theta = base_side, crank, coupler, platform_radius; see
        :data:`FAMILIES`) or a callable theta (P,) -> Manipulator (a ``parameters`` attribute,
        a sequence of P names, makes optimize refuse bounds of another length).
      bounds: (lo, hi), each (P,), lo < hi; None for a built-in family's defaults.
      starts: number of initial designs, uniform in the box (``seed``) unless ``init``
        (starts, P) gives them. steps: Adam steps per start. learning_rate: in units of the
        box width.
    Returns:
      :class:`DesignResult`.

    >>> import jax.numpy as jnp
    >>> import jaxik
    >>> res = jaxik.design.optimize(lambda r: -jnp.sum((r.crank - 0.7) ** 2), bounds=None, starts=2, steps=50)
    >>> round(float(res.theta[1]), 3)
    0.7
    """
    fam, lo, hi, starts, steps, init = _checked_options(objective, family, bounds, maximize, starts, steps,
                                                        learning_rate, seed, init)
    dt = jnp.result_type(float)
    _check_family(fam, lo, hi, dt, init)
    mid = jnp.asarray((lo + hi) / 2, dt)
    out = jax.eval_shape(lambda t: objective(fam(t)), mid)
    if getattr(out, "shape", None) != () or not jnp.issubdtype(out.dtype, jnp.floating):
        raise ValueError(f"optimize: objective must return a float scalar, got {out}")
    if init is None:
        u0 = jax.random.uniform(jax.random.PRNGKey(seed), (starts, lo.size), dt)
    else:
        u0 = jnp.asarray((init - lo) / (hi - lo), dt)
    lo_j, hi_j, lr = jnp.asarray(lo, dt), jnp.asarray(hi, dt), jnp.asarray(float(learning_rate), dt)
    run = _compiled_run(objective, fam, bool(maximize), steps, lo_j, hi_j, u0, lr)
    thetas, values, history = run(lo_j, hi_j, u0, lr)
    found = jnp.isfinite(values)
    if not bool(jnp.any(found)):
        warnings.warn("optimize: the objective was not finite at any design evaluated (every start); "
                      "the result's value is NaN", RuntimeWarning, stacklevel=2)
    values, history = (jnp.where(jnp.isfinite(v), v, jnp.nan) for v in (values, history))
    k = (jnp.nanargmax(jnp.where(found, values, -jnp.inf)) if maximize
         else jnp.nanargmin(jnp.where(found, values, jnp.inf)))
    theta = thetas[k]
    return DesignResult(theta, values[k], fam(theta), thetas, values, history, starts * (steps + 1))
