"""Direct kinematics: every assembly mode (at most 6) for given actuated angles q.

Method. With the elbows A_i fixed by q the problem is a general 3-RPR. Write the platform
vertices as a_i = P + R(alpha) e_i with P = a_1 and e_i = p_i - p_1. Subtracting the first
closure equation from the others gives two equations linear in u = P - A_1:

    M(alpha) u = b(alpha),   M rows 2 (R e_i - g_i),  g_i = A_i - A_1,
    b_i = l2_i^2 - l2_1^2 - |e_i|^2 - |g_i|^2 + 2 g_i . R e_i          (i = 2, 3)

and, by Cramer's rule, the eliminant F(alpha) = |adj(M) b|^2 - l2_1^2 det(M)^2 = 0. F is a
trigonometric polynomial of degree 3 in alpha (the degree-4 harmonics cancel: the 1 + t^2
factor of the tan-half-angle octic), so with z = exp(i alpha), z^3 F(z) is a polynomial of
degree 6 (the sextic of Gosselin, Sefrioui and Richard) whose roots on the unit circle are the
real assembly modes. Its coefficients are computed exactly from 8 samples of F by a discrete
Fourier transform (no symbolic expansion), its roots by Aberth-Ehrlich iterations (pure jnp:
runs on CPU and GPU, inside jit and vmap), and each root is polished by Newton on the full
three-equation system (closed-form Jacobian, 2 A of the kinematics) and accepted only if it
closes every loop. alpha = pi is an ordinary point here (no tan(alpha/2) blow-up); a
singular 2x2 system at a root is handled by Newton.

Layout. The kernel works on a flat batch of n joint vectors with the batch as the last axis
and the 6 roots (and the 3 legs) as leading axes or Python lists, in real arithmetic: every
operation is then a loop over n that XLA vectorises (13x faster on 2 CPU cores than vmap of
a per-point solver with complex (6,) arrays and a batched 3x3 LU). Batches larger than BLOCK
run block after block.

Order: valid solutions by increasing alpha in (-pi, pi], then NaN padding.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxtyping import Array, ArrayLike, Bool, Float

from ._closure import (closure_legs, closure_lengths, closure_rows, closure_sq, default_closure_tol, elbow_lists,
                       max_closure, newton, robot_size)
from ._manipulator import Manipulator
from ._matrix3 import solve3
from ._numerics import UNIT_CIRCLE_BAND, eps, same_root_tol, wrap_angle
from ._validation import prepare_joints
from ._display import result_repr

N_SOLUTIONS = 6
_N_SAMPLES = 8
_SAMPLE_ALPHA = 2 * np.pi * np.arange(_N_SAMPLES) / _N_SAMPLES
_HARMONIC = np.arange(4)[:, None] * _SAMPLE_ALPHA                     # (4, 8): k alpha_j, k = 0..3
#: Aberth-Ehrlich iterations: at most ABERTH_MAX_ITERS, fewer once no root of any point in
#: the batch moves by more than sqrt(eps) (relative); then NEWTON_ITERS polishing steps on
#: the closure equations. On 80,000 random joint vectors of 4 robots every root near the unit
#: circle had converged to 1e-10 after 16 Aberth iterations.
ABERTH_MAX_ITERS, NEWTON_ITERS = 60, 6
#: Joint vectors solved together (on 2 CPU cores 4096 was as fast as 2048 and faster than 8192
#: to 65536, and than one block at 2 x 10^4 and 10^6 points); larger batches
#: run block after block.
BLOCK = 4096


class FKSolution(NamedTuple):
    """Result of :func:`fk`.

    pose:  (*batch, 6, 3) every real assembly mode (x, y, alpha), by increasing alpha,
           NaN-padded.
    valid: (*batch, 6) bool.
    """

    pose: jax.Array
    valid: jax.Array

    __repr__ = result_repr


def eliminant(robot, Ax, Ay, c, s):
    """F(alpha) = |adj(M) b|^2 - l2_1^2 det(M)^2 at cos/sin c, s; Ax, Ay per-leg lists; broadcast."""
    det, nx, ny = _cramer(robot, Ax, Ay, c, s)
    return nx * nx + ny * ny - robot.coupler[0] ** 2 * det * det


def _cramer(robot, Ax, Ay, c, s):
    """det M and adj(M) b (the numerators of Cramer's rule for u = P - A_1) at cos/sin c, s."""
    p, l2 = robot.platform, robot.coupler
    rows = []
    for i in (1, 2):
        ex, ey = p[i, 0] - p[0, 0], p[i, 1] - p[0, 1]
        gx, gy = Ax[i] - Ax[0], Ay[i] - Ay[0]
        rx, ry = c * ex - s * ey, s * ex + c * ey                     # R e_i
        b = l2[i] ** 2 - l2[0] ** 2 - (ex * ex + ey * ey) - (gx * gx + gy * gy) + 2 * (gx * rx + gy * ry)
        rows.append((2 * (rx - gx), 2 * (ry - gy), b))
    (m00, m01, b0), (m10, m11, b1) = rows
    return m00 * m11 - m01 * m10, m11 * b0 - m01 * b1, m00 * b1 - m10 * b0


def _translation(robot, Ax, Ay, c, s):
    """S = a_1 - R p_1 from the linear equations at cos/sin c, s (a start for Newton)."""
    det, nx, ny = _cramer(robot, Ax, Ay, c, s)
    safe = jnp.where(det == 0, 1.0, det)
    p1 = robot.platform[0]
    return Ax[0] + nx / safe - (c * p1[0] - s * p1[1]), Ay[0] + ny / safe - (s * p1[0] + c * p1[1])


def _aberth(cr, ci, max_iters):
    """All 6 roots of sum_k c_k z^k (c_k = cr[k] + i ci[k], k = 0..6, each (n,)) by
    Aberth-Ehrlich in real arithmetic: (zr, zi), each (6, n), and the iterations taken."""
    dt = cr[0].dtype
    k = np.arange(6)
    start = (1.0 + 0.1 * (k % 2)) * np.exp(1j * (2 * np.pi * k / 6 + 0.4))
    shape = (6,) + cr[0].shape
    z0 = tuple(jnp.broadcast_to(jnp.asarray(v, dt)[:, None], shape) for v in (start.real, start.imag))
    # Roots at infinity (a vanishing leading coefficient) stay bounded; the bound keeps
    # |p'|^2 finite in float32.
    bound = 1e6 if dt == jnp.float64 else 1e3
    tiny = jnp.finfo(dt).tiny
    tol2 = eps(dt)                                                     # (sqrt(eps))^2

    def body(state):
        it, (zr, zi), _ = state                                        # (6, n) each
        # 1 / (z_j - z_k) for the 15 pairs j < k; s_j = sum over k != j.
        sr, si = [0.0] * 6, [0.0] * 6
        for j in range(6):
            for k in range(j + 1, 6):
                xr, xi = zr[j] - zr[k], zi[j] - zi[k]
                inv = 1 / (xr * xr + xi * xi)
                ur, ui = xr * inv, -xi * inv
                sr[j], si[j], sr[k], si[k] = sr[j] + ur, si[j] + ui, sr[k] - ur, si[k] - ui
        sr, si = jnp.stack(sr), jnp.stack(si)
        pr, pi, dr, di = cr[6] + 0 * zr, ci[6] + 0 * zr, 0.0, 0.0      # Horner: p and p'
        for m in range(5, -1, -1):
            dr, di = dr * zr - di * zi + pr, dr * zi + di * zr + pi
            pr, pi = pr * zr - pi * zi + cr[m], pr * zi + pi * zr + ci[m]
        inv = 1 / jnp.maximum(dr * dr + di * di, tiny)
        wr, wi = (pr * dr + pi * di) * inv, (pi * dr - pr * di) * inv  # w = p / p'
        er, ei = 1 - (wr * sr - wi * si), -(wr * si + wi * sr)
        inv = 1 / (er * er + ei * ei)
        nr, ni = zr - (wr * er + wi * ei) * inv, zi - (wi * er - wr * ei) * inv  # z - w / (1 - w s)
        mag2 = nr * nr + ni * ni
        shrink = jnp.where(mag2 > bound * bound, bound / jnp.sqrt(mag2), 1.0)
        nr, ni = nr * shrink, ni * shrink
        ok = jnp.isfinite(nr) & jnp.isfinite(ni)
        nr, ni = jnp.where(ok, nr, zr), jnp.where(ok, ni, zi)
        moved = jnp.any((nr - zr) ** 2 + (ni - zi) ** 2 > tol2 * jnp.maximum(nr * nr + ni * ni, 1.0))
        return it + 1, (nr, ni), moved

    it, (zr, zi), _ = jax.lax.while_loop(lambda s: (s[0] < max_iters) & s[2], body, (0, z0, jnp.asarray(True)))
    return zr, zi, it


def _sorted_by(key, values):
    """values (each (6, n)) reordered along axis 0 by increasing key (ties by position)."""
    k = jnp.arange(6)[:, None, None]
    before = (key[None] < key[:, None]) | ((key[None] == key[:, None]) & (k.swapaxes(0, 1) < k))
    rank = jnp.sum(before, 1)                                          # (6, n): rank of entry j
    pick = rank[None] == k                                             # (6 ranks, 6 entries, n)
    return [jnp.any(pick & v[None], 1) if v.dtype == bool else jnp.sum(jnp.where(pick, v[None], 0), 1)
            for v in values]


def _fk_flat(robot, q):
    """Every assembly mode for q (n, 3): pose (n, 6, 3), NaN where invalid."""
    dt = q.dtype
    Ax, Ay = elbow_lists(robot, q)                                    # 3 x (n,)
    F = eliminant(robot, Ax, Ay, jnp.asarray(np.cos(_SAMPLE_ALPHA)[:, None], dt),
                  jnp.asarray(np.sin(_SAMPLE_ALPHA)[:, None], dt))    # (8, n)
    # Harmonics f_k = mean_j F_j exp(-i k alpha_j), k = 0..3 (f_-k = conj f_k); z^3 F(z) has
    # coefficients c_{3+k} = f_k, c_{3-k} = conj f_k.
    dft = functools.partial(jnp.matmul, precision=jax.lax.Precision.HIGHEST)  # no TF32 on GPUs
    fr = dft(jnp.asarray(np.cos(_HARMONIC) / _N_SAMPLES, dt), F)
    fi = -dft(jnp.asarray(np.sin(_HARMONIC) / _N_SAMPLES, dt), F)
    scale = jnp.max(jnp.sqrt(fr * fr + fi * fi), 0)
    degenerate = ~(scale > 0)
    fr, fi = fr / jnp.where(degenerate, 1.0, scale), fi / jnp.where(degenerate, 1.0, scale)
    cr = [fr[3], fr[2], fr[1], fr[0], fr[1], fr[2], fr[3]]
    ci = [-fi[3], -fi[2], -fi[1], jnp.zeros_like(fi[0]), fi[1], fi[2], fi[3]]
    zr, zi, _ = _aberth(cr, ci, ABERTH_MAX_ITERS)                      # (6, n)
    near = jnp.abs(jnp.sqrt(zr * zr + zi * zi) - 1) < UNIT_CIRCLE_BAND
    alpha = jnp.arctan2(zi, zr)
    start = _translation(robot, Ax, Ay, jnp.cos(alpha), jnp.sin(alpha)) + (alpha,)
    x, y, alpha = newton(robot, Ax, Ay, start, NEWTON_ITERS)             # alpha in (-pi, pi]
    size = robot_size(robot)
    tol = default_closure_tol(robot, dt)
    ok = near & ~degenerate & jnp.isfinite(x) & jnp.isfinite(y) & jnp.isfinite(alpha)
    for r in closure_lengths(robot, Ax, Ay, x, y, alpha):
        ok = ok & (jnp.abs(r) <= tol)
    # Duplicates (two roots polished onto one pose, e.g. at a double root): keep the first.
    # Roots polished from a double root agree to about sqrt(eps); distinct modes are farther.
    gap = jnp.maximum(jnp.maximum(jnp.abs(x[:, None] - x[None]), jnp.abs(y[:, None] - y[None])),
                      jnp.abs(wrap_angle(alpha[:, None] - alpha[None])) * size)
    earlier = np.tril(np.ones((6, 6), bool), -1)[..., None]           # entry k < j
    dup = jnp.any(earlier & (gap <= same_root_tol(dt) * size) & ok[None] & ok[:, None], 1)
    ok = ok & ~dup
    x, y, alpha, ok = _sorted_by(jnp.where(ok, alpha, jnp.inf), [x, y, alpha, ok])
    pose = jnp.stack([x, y, alpha], -1).swapaxes(0, 1)                 # (n, 6, 3)
    return jnp.where(ok.T[..., None], pose, jnp.nan)


@jax.custom_jvp
def _fk_pose(robot, q):
    return _fk_flat(robot, q)


@_fk_pose.defjvp
def _fk_pose_jvp(primals, tangents):
    """Implicit differentiation of closure(pose, q, robot) = 0: d pose = -(dF/dpose)^-1 dF."""
    robot, q = primals
    d_robot, dq = tangents
    pose = _fk_pose(robot, q)                                          # (n, 6, 3)
    ok = jnp.all(jnp.isfinite(pose), -1).T                             # (6, n)
    x, y, alpha = (jnp.where(ok, pose[..., k].T, 0.0) for k in range(3))
    rows = closure_rows(closure_legs(robot, *elbow_lists(robot, q), x, y, alpha))
    eye = ((1, 0, 0), (0, 1, 0), (0, 0, 1))
    rows = [[jnp.where(ok, v, e) for v, e in zip(row, er)] for row, er in zip(rows, eye)]
    _, dF = jax.jvp(lambda q, r: closure_sq(r, *elbow_lists(r, q), x, y, alpha), (q, robot), (dq, d_robot))
    d_pose = jnp.stack([jnp.where(ok, -v, 0.0) for v in solve3(rows, dF)], -1).swapaxes(0, 1)
    return pose, d_pose


@functools.partial(jax.jit, static_argnames=("block",))
def _fk(robot, q, block=BLOCK):
    shape = q.shape[:-1]
    flat = q.reshape(-1, 3)
    n = flat.shape[0]
    if n <= block:
        pose = _fk_pose(robot, flat)
    else:  # blocks in sequence: memory stays bounded and each block's Aberth stops on its own
        padded = jnp.pad(flat, ((0, -n % block), (0, 0)), mode="edge").reshape(-1, block, 3)
        pose = jax.lax.map(lambda qb: _fk_pose(robot, qb), padded).reshape(-1, N_SOLUTIONS, 3)[:n]
    pose = pose.reshape(shape + (N_SOLUTIONS, 3))
    return FKSolution(pose, jnp.all(jnp.isfinite(pose), -1))


def fk(robot: Manipulator, q: Float[ArrayLike, "*batch 3"]) -> FKSolution:
    """Direct kinematics: every real assembly mode for actuated angles q (*batch, 3).

    Returns :class:`FKSolution` with pose (*batch, 6, 3) as (x, y, alpha) by increasing
    alpha, NaN-padded, and valid (*batch, 6). Differentiable with respect to q and the
    geometry (implicit differentiation: d pose / d q = J = A^-1 B). Works for any 3-RRR.
    Batches are solved in blocks of BLOCK joint vectors; a pose agrees with a single-point
    call to rounding times the conditioning of the pose (the root finder's iteration count
    depends on the block).

    >>> import jaxik, numpy as np
    >>> robot = jaxik.Manipulator.paper()
    >>> q = jaxik.ik(robot, 0.5, 0.3, 0.2, mode=0).q
    >>> dk = jaxik.fk(robot, q)
    >>> bool(np.any(np.all(np.abs(np.asarray(dk.pose) - [0.5, 0.3, 0.2]) < 1e-6, -1)))
    True
    """
    robot, q = prepare_joints(robot, q, "fk")
    return _fk(robot, q)


class TrackResult(NamedTuple):
    """Result of :func:`fk_track`: pose (*batch, 3) (NaN where not converged), converged
    (*batch,), residual (*batch,): the largest |closure| in length units."""

    pose: jax.Array
    converged: jax.Array
    residual: jax.Array

    __repr__ = result_repr


@functools.partial(jax.jit, static_argnames=("iters",))
def _fk_track(robot, q, guess, iters, tol):
    Ax, Ay = elbow_lists(robot, q)                                    # 3 x (*b,)
    x, y, alpha = newton(robot, Ax, Ay, [guess[..., k] for k in range(3)], iters)
    res = max_closure(robot, Ax, Ay, x, y, alpha)
    ok = (res <= tol) & jnp.isfinite(x) & jnp.isfinite(y) & jnp.isfinite(alpha)
    pose = jnp.stack([x, y, alpha], -1)                                # alpha wrapped by _newton
    return TrackResult(jnp.where(ok[..., None], pose, jnp.nan), ok, res)


def fk_track(robot: Manipulator, q: Float[ArrayLike, "*batch 3"], guess: Float[ArrayLike, "*batch 3"], *,
             iters: int = 8, tol=None) -> TrackResult:
    """Direct kinematics by Newton from a nearby pose (trajectory following, control).

    q (*batch, 3), guess (*batch, 3) as (x, y, alpha). Quadratic convergence near a regular
    solution; where it does not close the loops to ``tol`` (default 1e4 eps x robot size)
    it reports ``converged=False`` and NaN instead of a wrong pose (for example across a
    type-II singularity, where the assembly mode cannot be followed).
    """
    robot, q = prepare_joints(robot, q, "fk_track")
    guess = jnp.asarray(guess, q.dtype)
    if guess.shape[-1:] != (3,):
        raise ValueError(f"fk_track: guess must have shape (*batch, 3), got {guess.shape}")
    try:
        shape = np.broadcast_shapes(q.shape, guess.shape)
    except ValueError:
        raise ValueError(f"fk_track: q {q.shape} and guess {guess.shape} do not broadcast") from None
    if not isinstance(iters, (int, np.integer)) or iters < 1:
        raise ValueError(f"fk_track: iters must be a positive int, got {iters!r}")
    if tol is None:
        tol = default_closure_tol(robot, q.dtype)
    return _fk_track(robot, jnp.broadcast_to(q, shape), jnp.broadcast_to(guess, shape), int(iters),
                     jnp.asarray(tol, q.dtype))
