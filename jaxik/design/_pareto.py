"""design.pareto: the trade-off front of two objectives by an epsilon-constraint sweep, every
level's starts solved at once (one vmapped, jitted run)."""

from __future__ import annotations

import functools
import warnings
from collections.abc import Callable
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float

from ._checks import positive_int
from ._optimize import check_problem, solve, start_points

__all__ = ["ParetoFront", "pareto"]


class ParetoFront(NamedTuple):
    """Result of :func:`pareto` (K levels, P parameters, m constraints).

    thetas:  (K, P) the best feasible design of each level (the least violated where none is).
    values:  (K, 2) both objectives there, in the caller's sense.
    levels:  (K,) the bound on the second objective at each level (f2 >= level when it is
             maximised, f2 <= level when minimised).
    feasible: (K,) bool: the design meets the level and every constraint.
    efficient: (K,) bool: feasible and dominated by no other feasible point of the front.
    constraints: name -> (K,) each user constraint at each design.
    """

    thetas: Float[Array, "K P"]
    values: Float[Array, "K 2"]
    levels: Float[Array, " K"]
    feasible: Bool[Array, " K"]
    efficient: Bool[Array, " K"]
    constraints: dict[str, Float[Array, " K"]]


@functools.lru_cache(maxsize=64)
def _signed(f: Callable, sign: float) -> Callable:
    """sign * f, cached so that the solver's compiled code is reused."""
    def level(robot):
        return sign * f(robot)

    return level


def _efficient(values, ok):
    """(K,) bool: feasible and not dominated (values to maximise, (K, 2))."""
    out = np.zeros(len(values), bool)
    for k in range(len(values)):
        if not ok[k]:
            continue
        others = values[ok]
        dominated = np.any(np.all(others >= values[k], axis=1) & np.any(others > values[k], axis=1))
        out[k] = not dominated
    return out


def _best_per_level(carry, levels_count, starts):
    """(index (K,) of each level's best start, ok (K,))."""
    v = np.asarray(carry.best_v).reshape(levels_count, starts)
    ok = np.asarray(carry.best_ok).reshape(levels_count, starts)
    viol = np.asarray(carry.best_viol).reshape(levels_count, starts)
    pick = np.where(ok.any(1), np.argmax(np.where(ok, v, -np.inf), 1), np.argmin(viol, 1))
    return np.arange(levels_count) * starts + pick, ok.any(1)


def pareto(objectives, family="symmetric", bounds=None, *, levels=8, constraints=None, maximize=(True, True),
           starts: int = 8, steps: int = 200, learning_rate: float = 0.05, seed: int = 0, fixed=None,
           constraint_tol: float = 1e-6, progress: bool = False) -> ParetoFront:
    """The Pareto front of ``objectives = (f1, f2)`` (each Manipulator -> ()) over ``family``
    and ``bounds``, by the epsilon-constraint method: at each level e, the best f1 subject to
    f2 >= e (f2 <= e when minimised) and ``constraints``, solved as :func:`optimize` does, with
    ``starts`` starts per level and every level's starts in one vmapped run.

    ``levels``: an int K, for K levels evenly from f2 at the best f1 to the best f2 (found
    first, by one run of the same compiled code: half the starts maximise f1, half f2), or a
    (K,) array of levels in f2's units. A level no start can meet is reported with
    ``feasible`` False, never as a point of the front.

    Args:
      objectives: (f1, f2).
      family, bounds, constraints, starts, steps, learning_rate, seed, fixed, constraint_tol,
        progress: as in :func:`optimize` (``starts`` per level).
      levels: an int >= 2 or a (K,) array.
      maximize: (bool, bool) per objective.

    Returns:
      :class:`ParetoFront`.

    >>> import jax.numpy as jnp
    >>> f1 = lambda r: -(r.crank[0] - 1.0) ** 2
    >>> f2 = lambda r: -(r.crank[0] - 2.0) ** 2
    >>> front = pareto((f1, f2), levels=3, starts=2, steps=100)
    >>> bool(front.feasible.all()), front.values.shape
    (True, (3, 2))
    """
    fn = "pareto"
    if not isinstance(objectives, (tuple, list)) or len(objectives) != 2:
        raise ValueError(f"{fn}: objectives must be a pair (f1, f2), got {objectives!r}")
    if not (isinstance(maximize, (tuple, list)) and len(maximize) == 2
            and all(isinstance(m, (bool, np.bool_)) for m in maximize)):
        raise ValueError(f"{fn}: maximize must be a pair of bools, got {maximize!r}")
    if isinstance(levels, (int, np.integer)) and not isinstance(levels, (bool, np.bool_)):
        count, given = positive_int(fn, "levels", levels, least=2), None
    else:
        try:
            given = np.asarray(levels, np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{fn}: levels must be an int >= 2 or a (K,) array, got {levels!r}") from None
        if given.ndim != 1 or given.size == 0 or not np.all(np.isfinite(given)):
            raise ValueError(f"{fn}: levels must be a non-empty finite (K,) array, got {levels!r}")
        count = given.size
    s1, s2 = (1.0 if m else -1.0 for m in maximize)
    f1, f2 = objectives
    user = check_problem(fn, (f1, f2), family, bounds, constraints, starts, steps, learning_rate, seed, None, fixed,
                         constraint_tol)
    names = ("level",) + user.names
    pb = user._replace(constraints=(_signed(f2, s2),) + user.constraints, names=names,
                       starts=count * user.starts)
    dt = jnp.result_type(float)
    total, m = pb.starts, len(pb.constraints)
    u0 = start_points(pb, seed, dt)
    active = np.ones((total, m), bool)
    if given is None:            # the anchors: the best f1, and the best f2
        half = total // 2
        weights = np.zeros((total, 2))
        weights[:half, 0], weights[half:, 1] = s1, s2
        active[:, 0] = False
        carry, _ = solve(pb, (f1, f2), weights, np.zeros((total, m)), active, u0, learning_rate, progress,
                         "design: pareto ends", fn)
        ok = np.asarray(carry.best_ok)
        v, fs = np.asarray(carry.best_v), np.asarray(carry.best_f)
        if not ok[:half].any() or not ok[half:].any():
            raise ValueError(f"{fn}: no feasible design found for the front's ends (the constraints "
                             f"{', '.join(user.names)} hold nowhere the starts reached)")
        a = int(np.argmax(np.where(ok[:half], v[:half], -np.inf)))
        b = half + int(np.argmax(np.where(ok[half:], v[half:], -np.inf)))
        lo_level, hi_level = s2 * fs[a, 1], s2 * fs[b, 1]
        signed_levels = np.linspace(lo_level, hi_level, count)
        active[:, 0] = True
        ends = (np.asarray(carry.best_u)[[a, b]], fs[[a, b]], np.asarray(carry.best_g)[[a, b]])
    else:
        signed_levels, ends = s2 * given, None
    weights = np.zeros((total, 2))
    weights[:, 0] = s1
    offsets = np.zeros((total, m))
    offsets[:, 0] = np.repeat(signed_levels, user.starts)
    carry, _ = solve(pb, (f1, f2), weights, offsets, active, u0, learning_rate, progress, "design: pareto", fn)
    index, ok = _best_per_level(carry, count, user.starts)
    u, fs, g = (np.asarray(v)[index] for v in (carry.best_u, carry.best_f, carry.best_g))
    if ends is not None:        # an end of the front meets a level as well as the sweep's point
        for e in range(2):
            for k in range(count):
                meets = s2 * ends[1][e, 1] >= signed_levels[k] - pb.tol
                if meets and (not ok[k] or s1 * ends[1][e, 0] > s1 * fs[k, 0]):
                    u[k], fs[k], ok[k] = ends[0][e], ends[1][e], True
                    g[k] = ends[2][e]
                    g[k, 0] = s2 * ends[1][e, 1] - signed_levels[k]
    lo, hi = np.asarray(pb.lo), np.asarray(pb.hi)
    thetas = lo + (hi - lo) * u
    if not ok.all():
        warnings.warn(f"{fn}: no feasible design at levels {np.flatnonzero(~ok).tolist()}; they are reported with "
                      "feasible=False", RuntimeWarning, stacklevel=2)
    return ParetoFront(jnp.asarray(thetas), jnp.asarray(fs), jnp.asarray(s2 * signed_levels), jnp.asarray(ok),
                       jnp.asarray(_efficient(fs * np.array([s1, s2]), ok)),
                       {n: jnp.asarray(g[:, j + 1]) for j, n in enumerate(user.names)})
