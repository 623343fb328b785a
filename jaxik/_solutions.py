"""The solution set of a pose and of a held crank: how many distinct configurations the working
modes give, the continuous branches with crank 1 held, a pose deep inside any workspace, and
the forward check of the closed form along each leg.

These are the kinematics behind the figures (Figs. 8, 11 and 14, and every drawing of the
mechanism), kept here so that :mod:`jaxik.plot` only draws.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Bool, Float, Int

from ._ik import ik
from ._manipulator import MODES, Manipulator, crank_angles, elbows, rotated_platform
from ._numerics import grid_axis, wrap_angle
from ._orientation_search import chain_orientations
from ._validation import check_robot
from ._workspace import default_box

#: Two joint readings within this many radians (wrapped) are the same configuration.
SAME_CONFIGURATION_TOL = 1e-6


def _host_or_jax(v, dtype=None):
    """A JAX array (or tracer) as is, anything else as a NumPy array: jnp.asarray would compile
    a staging kernel per shape; the jitted kernels take NumPy arrays as they are."""
    if isinstance(v, jax.Array):
        return v if dtype is None else v.astype(dtype)
    return np.asarray(v, dtype)


@jax.jit
def _distinct(q, valid, tol):
    d = jnp.max(jnp.abs(wrap_angle(q[..., :, None, :] - q[..., None, :, :])), -1)  # (..., 8, 8)
    same_earlier = (d <= tol) & valid[..., None, :] & jnp.tri(8, k=-1, dtype=bool)
    return jnp.sum(valid & ~jnp.any(same_earlier, -1), -1)


def distinct_solutions(q: Float[ArrayLike, "*batch 8 3"], valid: Bool[ArrayLike, "*batch 8"], *,
                       tol: float = SAME_CONFIGURATION_TOL) -> Int[Array, "*batch"]:
    """Number of distinct configurations among the working modes of each pose.

    Two valid modes count once when every joint angle agrees within ``tol`` (wrapped): where
    a leg is stretched or folded its two branches meet, and the modes that differ only in
    that leg merge pairwise.

    Args:
      q: (*batch, 8, 3) joint readings (radians) of the 8 modes (:func:`jaxik.ik`'s ``q``).
      valid: (*batch, 8) bool, the modes that count.
      tol: the largest wrapped difference (radians) of one configuration.

    Returns:
      (*batch,) int: 0 to 8.

    Raises:
      ValueError: q is not (*batch, 8, 3) or valid not (*batch, 8).

    Example:
      >>> import jaxik
      >>> sol = jaxik.ik(jaxik.Manipulator.paper(), 0.5, 0.3, 0.2)
      >>> int(jaxik.distinct_solutions(sol.q, sol.valid))
      8
    """
    q, valid = _host_or_jax(q), _host_or_jax(valid, bool)
    if q.ndim < 2 or q.shape[-2:] != (8, 3) or valid.shape != q.shape[:-1]:
        raise ValueError(f"distinct_solutions: q must be (*batch, 8, 3) and valid (*batch, 8), got q {q.shape}, "
                         f"valid {valid.shape}")
    if not jnp.issubdtype(q.dtype, jnp.floating):
        q = q.astype(float)
    return _distinct(q, valid, np.asarray(tol, q.dtype))


class FixedQ1Branch(NamedTuple):
    """Result of :func:`fixed_q1_branches`, per point of an (nx, ny) grid.

    q:     (nx, ny, 3) joint readings, ``q[..., 0]`` the held q1; NaN where not valid.
    alpha: (nx, ny) the orientation the held crank implies; NaN where not valid.
    valid: (nx, ny) the chain closes in the branch and the pose is valid in the mode of the
           chosen leg-2/3 branches.
    """

    q: Float[Array, "nx ny 3"]
    alpha: Float[Array, "nx ny"]
    valid: Bool[Array, "nx ny"]


def fixed_q1_branches(robot: Manipulator, xs: Float[ArrayLike, " nx"], ys: Float[ArrayLike, " ny"], q1: float,
                      tau: int, legs23: tuple[int, int]) -> FixedQ1Branch:
    """Crank 1 held at q1 on a grid: one chain branch and one leg-2/3 branch pair over the whole
    map (so every field is continuous), unlike the hold rule's per-point choice by cost
    (:func:`jaxik.ik_position` with ``method="hold"``).

    The chain B_1-A_1-a_1-S closes for two orientations per point, one per coupler elbow tau
    (CONVENTIONS #6-7); legs 2 and 3 then take the branches ``legs23``.

    Args:
      robot: the mechanism.
      xs: (nx,) x of the grid.
      ys: (ny,) y of the grid.
      q1: the joint reading of crank 1 (radians; the robot's joint offset is added).
      tau: +1 or -1, the chain elbow.
      legs23: (s2, s3), the branch signs (+1 or -1) of legs 2 and 3.

    Returns:
      A :class:`FixedQ1Branch` (q, alpha, valid) over the (nx, ny) grid.

    Raises:
      ValueError: tau or legs23 not signs, xs or ys not 1-D.

    Example:
      >>> import numpy as np, jaxik
      >>> xs = ys = np.linspace(-0.5, 1.5, 5)
      >>> br = jaxik.fixed_q1_branches(jaxik.Manipulator.paper(), xs, ys, np.pi / 4, 1, (1, 1))
      >>> br.q.shape, bool(br.valid.any())
      ((5, 5, 3), True)
    """
    check_robot(robot, "fixed_q1_branches")
    signs = (1, -1)
    if tau not in signs or len(legs23) != 2 or any(s not in signs for s in legs23):
        raise ValueError(f"fixed_q1_branches: tau and legs23 must be signs +1/-1, got tau={tau!r}, "
                         f"legs23={legs23!r}")
    xs, ys = np.asarray(xs, float), np.asarray(ys, float)
    if xs.ndim != 1 or ys.ndim != 1:
        raise ValueError(f"fixed_q1_branches: xs and ys must be 1-D, got {xs.shape}, {ys.shape}")
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    q1 = np.asarray(q1, X.dtype)
    alpha, closes = _held_chain(robot, X, Y, q1, np.asarray(tau, X.dtype))
    sol = ik(robot, X, Y, alpha)                                      # (nx, ny, 8, 3), a shared bucketed kernel
    # The two modes with these leg-2/3 branches (leg 1 + first), traced: one kernel for every choice.
    modes = np.asarray([m for m in range(8) if tuple(int(s) for s in MODES[m][1:]) == tuple(legs23)])
    return _held_branch(sol.q, sol.valid, closes, alpha, q1, modes)


@jax.jit
def _held_chain(robot, X, Y, q1, tau):
    """The orientation of chain elbow tau with crank 1 held at reading q1, and where it closes."""
    crank1 = crank_angles(robot, jnp.broadcast_to(q1, (3,)))[0]       # chain_orientations holds the crank's angle
    alphas, closes = chain_orientations(robot, X, Y, crank1)
    return jnp.where(tau > 0, alphas[..., 0], alphas[..., 1]), closes


@jax.jit
def _held_branch(q, valid, closes, alpha, q1, modes):
    """Of the two modes ``modes`` (same leg-2/3 branches), the one whose leg-1 branch is the held crank."""
    qm, vm = q[..., modes, :], valid[..., modes]                      # (nx, ny, 2, 3), (nx, ny, 2)
    held = vm & closes[..., None] & (jnp.abs(wrap_angle(qm[..., 0] - q1)) < SAME_CONFIGURATION_TOL)
    q = jnp.where(held[..., 0, None], qm[..., 0, :], qm[..., 1, :])
    ok = held[..., 0] | held[..., 1]
    return FixedQ1Branch(jnp.where(ok[..., None], q, jnp.nan), jnp.where(ok, alpha, jnp.nan), ok)


def inner_pose(robot: Manipulator, *, n: int = 31, n_alpha: int = 12) -> tuple[float, float, float]:
    """A pose deep inside the workspace, to draw any robot at.

    Among the poses of a coarse grid over :func:`jaxik.default_box` and ``n_alpha``
    orientations that are valid in some mode, the one with the largest smallest reach margin
    of the three legs (ties: the smallest |alpha|).

    Args:
      robot: the mechanism.
      n: grid points per axis.
      n_alpha: orientations over [-pi, pi).

    Returns:
      (x, y, alpha): three floats (lengths in the robot's unit, alpha in radians).

    Raises:
      ValueError: no pose of the grid is valid.

    Example:
      >>> import jaxik
      >>> x, y, alpha = jaxik.inner_pose(jaxik.Manipulator.paper())
      >>> bool(jaxik.ik(jaxik.Manipulator.paper(), x, y, alpha).valid.all())
      True
    """
    check_robot(robot, "inner_pose")
    xlo, xhi, ylo, yhi = default_box(robot)
    xs, ys = grid_axis(xlo, xhi, n), grid_axis(ylo, yhi, n)
    al = np.linspace(-np.pi, np.pi, n_alpha, endpoint=False)
    X, Y, A = np.meshgrid(xs, ys, al, indexing="ij")
    sol = ik(robot, X, Y, A)
    score = np.where(np.asarray(sol.valid).any(-1), np.asarray(sol.margin).min(-1), -np.inf)
    k = np.unravel_index(np.argmax(score - 1e-9 * np.abs(A)), score.shape)  # ties: the smallest |alpha|
    if not np.isfinite(score[k]):
        raise ValueError("inner_pose: no pose of the grid is reachable: the robot has an empty workspace")
    return float(X[k]), float(Y[k]), float(A[k])


@jax.jit
def _chain_error(robot, q, elbow, x, y, alpha):
    dt = q.dtype if jnp.issubdtype(q.dtype, jnp.floating) else jnp.dtype(jnp.float32)  # as int + float32
    robot = robot.astype(dt)
    x, y, alpha = (jnp.asarray(v, dt) for v in (x, y, alpha))
    shape = jnp.broadcast_shapes(q.shape[:-1], x.shape, y.shape, alpha.shape)
    q, elbow = (jnp.broadcast_to(v.astype(dt), shape + (3,)) for v in (q, elbow))
    x, y, alpha = (jnp.broadcast_to(v, shape) for v in (x, y, alpha))
    a_elbow = elbows(robot, crank_angles(robot, q))                   # A_i (*b, 3, 2)
    theta = crank_angles(robot, q) + elbow                            # the couplers' directions
    l2 = jnp.asarray(robot.coupler, q.dtype)
    vertex = a_elbow + l2[:, None] * jnp.stack([jnp.cos(theta), jnp.sin(theta)], -1)  # a_i
    s = vertex - rotated_platform(robot, alpha)                       # S reached along each leg
    return jnp.hypot(s[..., 0] - x[..., None], s[..., 1] - y[..., None])


def leg_chain_error(robot: Manipulator, q: Float[ArrayLike, "*batch 3"], elbow: Float[ArrayLike, "*batch 3"],
                    x: ArrayLike, y: ArrayLike, alpha: ArrayLike) -> Float[Array, "*batch 3"]:
    """How far the working point found forward along each leg lies from S: the closed form's
    forward check (Fig. 14).

    Each leg is walked from its base joint B_i: the crank at its reading plus the robot's joint
    offset to A_i, the coupler at the elbow angle to the vertex a_i, then back by R(alpha) p_i
    to S_i; the error is |S_i - S|.

    Args:
      robot: the mechanism.
      q: (*batch, 3) joint readings (radians).
      elbow: (*batch, 3) passive elbow angles (:func:`jaxik.ik` with ``elbow=True``).
      x: the working point's x, broadcast with the batch.
      y: its y.
      alpha: the orientation (radians).

    Returns:
      (*batch, 3) |S_i - S| per leg, in the robot's length unit.

    Example:
      >>> import jaxik
      >>> robot = jaxik.Manipulator.paper()
      >>> sol = jaxik.ik(robot, 0.5, 0.3, 0.2, mode=0, elbow=True)
      >>> bool(jaxik.leg_chain_error(robot, sol.q, sol.elbow, 0.5, 0.3, 0.2).max() < 1e-5)
      True
    """
    check_robot(robot, "leg_chain_error")
    q, elbow = _host_or_jax(q), _host_or_jax(elbow)
    if q.ndim < 1 or q.shape[-1] != 3 or elbow.shape != q.shape:
        raise ValueError(f"leg_chain_error: q and elbow must be (*batch, 3) alike, got {q.shape}, {elbow.shape}")
    return _chain_error(robot, q, elbow, x, y, alpha)  # casts and broadcasts inside: one kernel, no eager ops

