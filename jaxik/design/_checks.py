"""Checks shared by the design modules, made before any work."""

from __future__ import annotations

import numbers

import jax
import jax.numpy as jnp
import numpy as np

from .._numerics import is_traced
from .._validation import as_real


def positive_real(fn: str, name: str, v, allow_traced: bool = True):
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


def positive_int(fn: str, name: str, v, least: int = 1) -> int:
    """An int >= ``least`` (not a bool)."""
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)) or v < least:
        raise ValueError(f"{fn}: {name} must be an int >= {least}, got {v!r}")
    return int(v)


def orientations(fn: str, alpha):
    """alpha: a scalar or (na,) of finite orientations (rad) spanning at most one turn (more is
    taken for degrees); tracers checked by shape only."""
    a = as_real(alpha, fn, "alpha")
    if a.ndim > 1 or a.size == 0:
        raise ValueError(f"{fn}: alpha must be a scalar or a non-empty (na,) array, got shape {a.shape}")
    if not is_traced(a):
        host = np.asarray(a)                  # host arithmetic: no staging inside a caller's jit
        if not np.all(np.isfinite(host)):
            raise ValueError(f"{fn}: alpha must be finite, got {host.tolist()}")
        span = float(np.max(host) - np.min(host))
        if span > 2 * np.pi * (1 + 1e-12):
            raise ValueError(f"{fn}: the orientations alpha span {span:.6g} rad, more than one turn; angles are in "
                             f"radians (degrees? convert with jaxik.deg)")
    return a


def check_box(fn: str, box) -> tuple:
    """box = (x_lo, x_hi, y_lo, y_hi), finite with lo < hi, as a tuple of floats."""
    try:
        box = tuple(float(v) for v in box)
    except (TypeError, ValueError):
        raise ValueError(f"{fn}: box must be (x_lo, x_hi, y_lo, y_hi), got {box!r}") from None
    if len(box) != 4 or not np.all(np.isfinite(box)) or not (box[0] < box[1] and box[2] < box[3]):
        raise ValueError(f"{fn}: box must be finite (x_lo, x_hi, y_lo, y_hi) with lo < hi, got {box!r}")
    return box


def check_bounds(fn: str, bounds) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi): two finite (P,) float64 arrays with lo < hi."""
    try:
        lo, hi = (np.asarray(b, np.float64) for b in bounds)
    except (TypeError, ValueError):
        raise ValueError(f"{fn}: bounds must be (lo, hi) arrays, got {bounds!r}") from None
    if lo.ndim != 1 or lo.shape != hi.shape or lo.size == 0:
        raise ValueError(f"{fn}: lo and hi must have one shape (P,), got {lo.shape}, {hi.shape}")
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo < hi)):
        raise ValueError(f"{fn}: bounds need finite lo < hi, got {lo.tolist()}, {hi.tolist()}")
    return lo, hi
