"""Closed-form 3x3 algebra on matrices given as rows of broadcastable arrays (component
arithmetic that XLA vectorises over any batch; differentiable)."""

from __future__ import annotations

import jax.numpy as jnp


def cross(u, v):
    """u x v of 3-vectors given as 3 arrays each."""
    return [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]


def adjugate_det_rows(rows):
    """Adjugate and determinant of 3x3 matrices given as 3 rows of 3 broadcastable arrays:
    (3 rows of 3 arrays, det)."""
    (a, b, c), (d, e, f), (g, h, i) = rows
    adj = ((e * i - f * h, c * h - b * i, b * f - c * e),
           (f * g - d * i, a * i - c * g, c * d - a * f),
           (d * h - e * g, b * g - a * h, a * e - b * d))
    return adj, a * adj[0][0] + b * adj[1][0] + c * adj[2][0]


def adjugate_det(m):
    """Adjugate (..., 3, 3) and determinant (...,) of (..., 3, 3) matrices."""
    adj, det = adjugate_det_rows(rows_of(m))
    return jnp.stack([jnp.stack(row, -1) for row in adj], -2), det


def solve3(rows, r):
    """v with rows . v = r (adjugate / det; inf or NaN where singular)."""
    adj, det = adjugate_det_rows(rows)
    return [(row[0] * r[0] + row[1] * r[1] + row[2] * r[2]) / det for row in adj]


def rows_of(m):
    """The rows of (..., 3, 3) matrices as 3 lists of 3 arrays (...)."""
    return [[m[..., i, j] for j in range(3)] for i in range(3)]


def diag_of(d):
    """The entries of diagonals (..., 3) as a list of 3 arrays (...)."""
    return [d[..., j] for j in range(3)]
