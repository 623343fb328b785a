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
three-equation system and accepted only if it closes every loop. alpha = pi is an ordinary
point here (no tan(alpha/2) blow-up); a singular 2x2 system at a root is handled by Newton.

Order: valid solutions by increasing alpha in (-pi, pi], then NaN padding.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._ik import check_robot
from ._manipulator import Manipulator, elbows
from ._numerics import eps, wrap_angle

N_SOLUTIONS = 6
_N_SAMPLES = 8
_K = np.arange(-3, 4)                                                 # harmonics -3..3
_SAMPLE_ALPHA = 2 * np.pi * np.arange(_N_SAMPLES) / _N_SAMPLES
_DFT = np.exp(-1j * np.outer(_K, _SAMPLE_ALPHA)) / _N_SAMPLES         # (7, 8)


class FKSolution(NamedTuple):
    """Result of :func:`fk`.

    pose:  (*batch, 6, 3) every real assembly mode (x, y, alpha), by increasing alpha,
           NaN-padded.
    valid: (*batch, 6) bool.
    """

    pose: jax.Array
    valid: jax.Array


def _rot(alpha):
    c, s = jnp.cos(alpha), jnp.sin(alpha)
    return jnp.stack([jnp.stack([c, -s], -1), jnp.stack([s, c], -1)], -2)


def _linear_system(robot, A, alpha):
    """M (..., 2, 2), b (..., 2) of the two linear equations at orientation(s) alpha (...)."""
    p, l2 = robot.platform, robot.coupler
    e = p[1:] - p[0]                                                  # (2, 2)
    g = A[1:] - A[0]                                                  # (2, 2)
    Re = jnp.einsum("...ij,kj->...ki", _rot(alpha), e)               # (..., 2, 2): R e_i
    M = 2 * (Re - g)
    b = l2[1:] ** 2 - l2[0] ** 2 - jnp.sum(e * e, -1) - jnp.sum(g * g, -1) + 2 * jnp.sum(g * Re, -1)
    return M, b


def _cramer(M, b):
    """det M and adj(M) b (the numerators of Cramer's rule) for (..., 2, 2) systems."""
    det = M[..., 0, 0] * M[..., 1, 1] - M[..., 0, 1] * M[..., 1, 0]
    nx = M[..., 1, 1] * b[..., 0] - M[..., 0, 1] * b[..., 1]
    ny = -M[..., 1, 0] * b[..., 0] + M[..., 0, 0] * b[..., 1]
    return det, nx, ny


def eliminant(robot, A, alpha):
    """F(alpha) = |adj(M) b|^2 - l2_1^2 det(M)^2 for elbows A (3, 2); alpha any shape."""
    det, nx, ny = _cramer(*_linear_system(robot, A, alpha))
    return nx * nx + ny * ny - robot.coupler[0] ** 2 * det * det


def _translation(robot, A, alpha):
    """S (..., 2) from the linear equations at alpha by Cramer's rule (a start for Newton)."""
    det, nx, ny = _cramer(*_linear_system(robot, A, alpha))
    safe = jnp.where(det == 0, 1.0, det)
    P = A[0] + jnp.stack([nx / safe, ny / safe], -1)
    return P - jnp.einsum("...ij,j->...i", _rot(alpha), robot.platform[0])


def _aberth(c, iters):
    """All roots of sum_k c[k] z^k (degree 6, complex ascending coefficients), Aberth-Ehrlich."""
    n = c.shape[0] - 1
    dc = c[1:] * jnp.arange(1, n + 1)
    horner = lambda coef, z: functools.reduce(lambda acc, ck: acc * z + ck, coef[::-1][1:], coef[-1] + 0 * z)
    real = jnp.finfo(c.dtype).dtype
    k = jnp.arange(n, dtype=real)
    z0 = ((1.0 + 0.1 * (k % 2)) * jnp.exp(1j * (2 * jnp.pi * k / n + 0.4))).astype(c.dtype)
    eye = jnp.eye(n, dtype=real)

    def body(z, _):
        p, dp = horner(c, z), horner(dc, z)
        ratio = p / jnp.where(dp == 0, jnp.finfo(real).tiny, dp)
        diff = z[:, None] - z[None, :] + eye
        s = jnp.sum((1 - eye) / diff, axis=1)
        z_new = z - ratio / (1 - ratio * s)
        mag = jnp.abs(z_new)
        z_new = jnp.where(mag > 1e6, z_new / mag * 1e6, z_new)      # roots at infinity stay bounded
        return jnp.where(jnp.isfinite(z_new), z_new, z).astype(c.dtype), None

    z, _ = jax.lax.scan(body, z0, None, length=iters)
    return z


def _coupler_vectors(robot, A, pose):
    """a_i - A_i for pose (..., 3) as (x, y, alpha): (..., 3, 2)."""
    return pose[..., None, :2] + jnp.einsum("...ij,kj->...ki", _rot(pose[..., 2]), robot.platform) - A


def closure_sq(robot, A, pose):
    """|a_i - A_i|^2 - l2_i^2 for pose (..., 3): (..., 3); smooth, for Newton."""
    d = _coupler_vectors(robot, A, pose)
    return jnp.sum(d * d, -1) - robot.coupler ** 2


def _newton(robot, A, pose, iters):
    """Newton on the three closure equations from one pose (3,); the Jacobian is 2 A."""
    residual = lambda p: closure_sq(robot, A, p)

    def body(pose, _):
        new = pose - jnp.linalg.solve(jax.jacfwd(residual)(pose), residual(pose))
        return jnp.where(jnp.all(jnp.isfinite(new)), new, pose), None

    pose, _ = jax.lax.scan(body, pose, None, length=iters)
    return pose


def _fk_one(robot, q, newton_iters=6, aberth_iters=60):
    dt = q.dtype
    A = elbows(robot, q)                                               # (3, 2)
    F = eliminant(robot, A, jnp.asarray(_SAMPLE_ALPHA, dt))           # (8,)
    ctype = jnp.complex128 if dt == jnp.float64 else jnp.complex64
    f = jnp.asarray(_DFT, ctype) @ F.astype(ctype)                    # harmonics -3..3
    scale = jnp.max(jnp.abs(f))
    degenerate = ~(scale > 0)
    c = f / jnp.where(degenerate, 1.0, scale)                          # z^3 F: ascending powers
    z = _aberth(c, aberth_iters)
    near = jnp.abs(jnp.abs(z) - 1) < 0.05
    alpha = jnp.angle(z).astype(dt)
    S = _translation(robot, A, alpha)                                  # (6, 2)
    pose = jnp.concatenate([S, alpha[:, None]], -1)
    pose = jax.vmap(lambda p: _newton(robot, A, p, newton_iters))(pose)
    pose = pose.at[:, 2].set(wrap_angle(pose[:, 2]))
    size = _size(robot)
    res = jnp.abs(safe_closure(robot, A, pose))
    ok = near & jnp.all(res <= 1e4 * eps(dt) * size, -1) & jnp.all(jnp.isfinite(pose), -1) & ~degenerate
    # Duplicates (two roots polished onto one pose, e.g. at a double root): keep the first.
    d = pose[:, None, :] - pose[None, :, :]
    d = d.at[..., 2].set(wrap_angle(d[..., 2]) * size)
    # Roots polished from a double root agree to about sqrt(eps); distinct modes are farther.
    same = jnp.max(jnp.abs(d), -1) <= 30 * jnp.sqrt(eps(dt)) * size
    earlier = jnp.tril(same & ok[None, :] & ok[:, None], k=-1)
    ok = ok & ~jnp.any(earlier, axis=1)
    key = jnp.where(ok, pose[:, 2], jnp.inf)
    order = jnp.argsort(key)
    pose, ok = pose[order], ok[order]
    return jnp.where(ok[:, None], pose, jnp.nan), ok


def _size(robot):
    """Length scale of a robot, for residual tolerances."""
    return (jnp.max(jnp.asarray(robot.crank) + jnp.asarray(robot.coupler)) + jnp.max(jnp.abs(jnp.asarray(robot.base)))
            + jnp.max(jnp.abs(jnp.asarray(robot.platform))))


def safe_closure(robot, A, pose):
    """|a_i - A_i| - l2_i (length units) for pose (..., 3)."""
    return jnp.sqrt(jnp.sum(_coupler_vectors(robot, A, pose) ** 2, -1)) - robot.coupler


@jax.custom_jvp
def _fk_pose(robot, q):
    return _fk_one(robot, q)[0]


@_fk_pose.defjvp
def _fk_pose_jvp(primals, tangents):
    """Implicit differentiation of closure(pose, q, robot) = 0: d pose = -(dF/dpose)^-1 dF."""
    robot, q = primals
    d_robot, dq = tangents
    pose = _fk_pose(robot, q)
    ok = jnp.all(jnp.isfinite(pose), -1)
    safe = jnp.where(ok[:, None], pose, 0.0)

    def residual(pose, q, robot):
        return closure_sq(robot, elbows(robot, q), pose)

    J = jax.vmap(jax.jacfwd(residual), (0, None, None))(safe, q, robot)          # (6, 3, 3)
    _, dF = jax.vmap(lambda p: jax.jvp(lambda q, r: residual(p, q, r), (q, robot), (dq, d_robot)))(safe)
    J = jnp.where(ok[:, None, None], J, jnp.eye(3, dtype=q.dtype))
    d_pose = -jnp.linalg.solve(J, dF[..., None])[..., 0]
    return pose, jnp.where(ok[:, None], d_pose, 0.0)


@jax.jit
def _fk(robot, q):
    shape = q.shape[:-1]
    flat = q.reshape(-1, 3)
    pose = jax.vmap(_fk_pose, (None, 0))(robot, flat)
    pose = pose.reshape(shape + (N_SOLUTIONS, 3))
    return FKSolution(pose, jnp.all(jnp.isfinite(pose), -1))


def _prepare_q(robot, q, fn):
    check_robot(robot, fn)
    q = jnp.asarray(q)
    if not jnp.issubdtype(q.dtype, jnp.floating):
        q = q.astype(jnp.result_type(float))
    if q.ndim < 1 or q.shape[-1] != 3:
        raise ValueError(f"{fn}: q must have shape (*batch, 3), got {q.shape}")
    return robot.astype(q.dtype), q


def fk(robot: Manipulator, q) -> FKSolution:
    """Direct kinematics: every real assembly mode for actuated angles q (*batch, 3).

    Returns :class:`FKSolution` with pose (*batch, 6, 3) as (x, y, alpha) by increasing
    alpha, NaN-padded, and valid (*batch, 6). Differentiable with respect to q and the
    geometry (implicit differentiation: d pose / d q = J = A^-1 B). Works for any 3-RRR.

    >>> import jaxik, numpy as np
    >>> robot = jaxik.Manipulator.paper()
    >>> q = jaxik.ik(robot, 0.5, 0.3, 0.2, mode=0).q
    >>> dk = jaxik.fk(robot, q)
    >>> bool(np.any(np.all(np.abs(np.asarray(dk.pose) - [0.5, 0.3, 0.2]) < 1e-6, -1)))
    True
    """
    robot, q = _prepare_q(robot, q, "fk")
    return _fk(robot, q)


class TrackResult(NamedTuple):
    """Result of :func:`fk_track`: pose (*batch, 3) (NaN where not converged), converged
    (*batch,), residual (*batch,): the largest |closure| in length units."""

    pose: jax.Array
    converged: jax.Array
    residual: jax.Array


@functools.partial(jax.jit, static_argnames=("iters",))
def _fk_track(robot, q, guess, iters, tol):
    A = elbows(robot, q)                                              # (*b, 3, 2)

    flat_A, flat_g = A.reshape(-1, 3, 2), guess.reshape(-1, 3)
    pose = jax.vmap(lambda A, p: _newton(robot, A, p, iters))(flat_A, flat_g).reshape(guess.shape)
    res = jnp.max(jnp.abs(safe_closure(robot, A, pose)), -1)
    ok = (res <= tol) & jnp.all(jnp.isfinite(pose), -1)
    pose = pose.at[..., 2].set(wrap_angle(pose[..., 2]))
    return TrackResult(jnp.where(ok[..., None], pose, jnp.nan), ok, res)


def fk_track(robot: Manipulator, q, guess, iters: int = 8, tol=None) -> TrackResult:
    """Direct kinematics by Newton from a nearby pose (trajectory following, control).

    q (*batch, 3), guess (*batch, 3) as (x, y, alpha). Quadratic convergence near a regular
    solution; where it does not close the loops to ``tol`` (default 1e4 eps x robot size)
    it reports ``converged=False`` and NaN instead of a wrong pose (for example across a
    type-II singularity, where the assembly mode cannot be followed).
    """
    size = _size(robot)
    robot, q = _prepare_q(robot, q, "fk_track")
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
        tol = 1e4 * eps(q.dtype) * size
    return _fk_track(robot, jnp.broadcast_to(q, shape), jnp.broadcast_to(guess, shape), int(iters),
                     jnp.asarray(tol, q.dtype))
