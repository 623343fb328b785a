"""Process-wide JAX settings a user opts into."""

from __future__ import annotations


def enable_x64() -> None:
    """Compute in float64 by default: JAX's default float is float32 until ``jax_enable_x64``
    is set, and jaxik follows its inputs' dtype (closed loops to ~1e-12 in float64, ~1e-4
    relative in float32). Call it once, before creating arrays; the command line always runs in
    float64 unless ``--float32``. Same as ``jax.config.update("jax_enable_x64", True)``.

    >>> import jaxik
    >>> jaxik.enable_x64()
    >>> import jax.numpy as jnp
    >>> jnp.asarray(1.0).dtype
    dtype('float64')
    """
    import jax

    jax.config.update("jax_enable_x64", True)
