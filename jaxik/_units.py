"""Angles in degrees: jaxik takes and returns radians everywhere; ``deg`` converts."""

from __future__ import annotations

import math

import numpy as np

#: A measured or given angle beyond this many radians (a turn and a bit) is most likely degrees
#: read as radians; the command line and calibrate's plausibility check say so.
SUSPECT_RADIANS = 2 * math.pi + 0.5


def deg(value):
    """Degrees to radians: ``value * pi / 180``, for any function that takes angles.

    Python numbers and sequences give a float (or a NumPy float64 array); arrays keep their
    float dtype (integer arrays become the default float); traced values work (jit, grad).

    >>> import jaxik
    >>> round(jaxik.deg(30), 12)
    0.523598775598
    >>> alpha = (jaxik.deg(-30), jaxik.deg(30), 7)   # a sweep's alpha range, in radians
    """
    if value is None or isinstance(value, (bool, str, bytes)):
        raise ValueError(f"deg: expected a real number or array, got {value!r}")
    if isinstance(value, (int, float)):
        return float(value) * (math.pi / 180)
    if isinstance(value, (list, tuple)):
        try:
            value = np.asarray(value, np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"deg: expected real numbers, got {value!r}") from None
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "iuf":
            raise ValueError(f"deg: expected real numbers, got dtype {value.dtype}")
        return value * (np.pi / 180) if value.dtype.kind == "f" else value.astype(np.float64) * (np.pi / 180)
    import jax.numpy as jnp  # here: the command line imports this module before it needs JAX

    arr = jnp.asarray(value)
    if not (jnp.issubdtype(arr.dtype, jnp.floating) or jnp.issubdtype(arr.dtype, jnp.integer)):
        raise ValueError(f"deg: expected real numbers, got dtype {arr.dtype}")
    if not jnp.issubdtype(arr.dtype, jnp.floating):
        arr = arr.astype(jnp.result_type(float))
    return arr * jnp.asarray(jnp.pi / 180, arr.dtype)
