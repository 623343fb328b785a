"""Batch-size buckets: the public batched functions flatten their batch and pad it to one of a
few sizes, so that a new batch length reuses a compiled kernel instead of compiling another.

Buckets (:func:`bucket_size`): one point alone (the most frequent call, left unpadded: its
kernel runs the scalar code path, and a pose at an ill-conditioned root, such as the direct
kinematics' double roots, comes out exactly as before); MIN_BUCKET for 2 to MIN_BUCKET points;
powers of two up to POW2_LIMIT; then
QUARTERS_PER_OCTAVE sizes per octave (multiples of an eighth of the next power of two: at most
25% padding) up to PAD_LIMIT; larger batches keep their exact size (compiling costs less than
padding there, and the padding's memory stays below PAD_LIMIT points). The padding repeats the
last point, so every batch-wide choice of the kernels (the fast sin/cos branch, the direct
kinematics' iteration count) is the one of the unpadded batch, and the results, sliced back,
are those of the unpadded call (see tests/test_compile_count.py).

Under a trace (``jit``, ``grad``, ``vmap``) nothing is padded: the caller's transformation sees
the exact shapes. On the CPU the padding and the slicing are done on the host, without an XLA
computation per shape (the sliced results are views of the padded ones, not copies); on other
devices they are small jnp operations.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from ._numerics import is_traced

__all__ = ["MIN_BUCKET", "PAD_LIMIT", "POW2_LIMIT", "bucket_size", "call_bucketed", "first_points"]

#: The least bucket above one point: batches of 2 to MIN_BUCKET points share one kernel.
MIN_BUCKET = 8
#: Up to this size the buckets are powers of two.
POW2_LIMIT = 1 << 10
#: Batches above this size are not padded.
PAD_LIMIT = 1 << 16


def bucket_size(n: int) -> int:
    """The padded length of a flat batch of n points (n itself for n <= 1 and n > PAD_LIMIT)."""
    if n <= 1 or n > PAD_LIMIT:
        return n
    if n <= MIN_BUCKET:
        return MIN_BUCKET
    p = 1 << (n - 1).bit_length()  # the next power of two
    if p <= POW2_LIMIT:
        return p
    step = p >> 3                  # 4 sizes in (p / 2, p]
    return -(-n // step) * step


def _on_cpu(v) -> bool:
    """A host value, or a jax array whose buffers live on CPU devices."""
    if isinstance(v, jax.Array):
        return all(d.platform == "cpu" for d in v.devices())
    return True


def _flat_padded(v, shape, core: int, size: int, host: bool):
    """v broadcast to shape + its last ``core`` axes, flattened over the batch, padded to size
    points by repeating the last one."""
    xp = np if host else jnp
    v = xp.asarray(v)
    full = tuple(shape) + tuple(v.shape[v.ndim - core:])
    flat = xp.broadcast_to(v, full).reshape((-1,) + full[len(shape):])
    n = flat.shape[0]
    if size > n:
        flat = xp.concatenate([flat, xp.broadcast_to(flat[-1:], (size - n,) + flat.shape[1:])])
    return jax.device_put(flat) if host else flat


def first_points(v, n: int, shape):
    """The first n points of a flat array (its leading axis), reshaped to the batch ``shape``:
    on the CPU a view of v's buffer (no copy, no XLA computation per shape)."""
    return _sliced(v, n, shape)


def _sliced(v, n: int, shape):
    """The first n points of a flat result, reshaped to the batch shape."""
    if v is None:
        return None
    if not is_traced(v) and _on_cpu(v):
        view = np.asarray(v)[:n].reshape(tuple(shape) + v.shape[1:])  # a view of v's buffer
        return jax.device_put(view)                                    # on the CPU, no copy
    return v[:n].reshape(tuple(shape) + v.shape[1:])


def call_bucketed(kernel: Callable, batched: Sequence, cores: Sequence[int], shape, *rest, broadcast: bool = False,
                  **static):
    """``kernel(*batched, *rest, **static)`` on the batch padded to :func:`bucket_size`.

    Args:
      kernel: a jitted function of the batched arrays (leading axes the batch) and ``rest``,
        returning a pytree of arrays (or None) whose leading axes are the batch's.
      batched: arrays that broadcast, over their leading axes, to ``shape``.
      cores: per batched array, the number of its trailing axes that are not batch axes.
      shape: the batch shape.
      rest, static: passed through (robots, options).
      broadcast: where the kernel is called as is, broadcast the batched arrays to ``shape``
        first (for kernels that need one batch shape).

    Returns the kernel's result for the batch ``shape``. Under a trace, or for a batch that
    needs no padding and is already flat, the kernel is called as is.
    """
    n = int(np.prod(shape, dtype=np.int64))
    size = bucket_size(n)
    if n == 0 or size == n and len(shape) == 1 or is_traced(batched, rest):
        if broadcast:
            batched = [jnp.broadcast_to(v, tuple(shape) + jnp.shape(v)[jnp.ndim(v) - c:])
                       for v, c in zip(batched, cores, strict=True)]
        return kernel(*batched, *rest, **static)
    host = all(_on_cpu(v) for v in batched)
    flat = [_flat_padded(v, shape, c, size, host) for v, c in zip(batched, cores, strict=True)]
    out = kernel(*flat, *rest, **static)
    return jax.tree_util.tree_map(lambda v: _sliced(v, n, shape), out)
