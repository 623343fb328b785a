"""Closed-form inverse kinematics for a full pose (x, y, alpha): all 8 working modes."""

from __future__ import annotations

import functools
import itertools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._manipulator import Manipulator, elbows, platform_vertices
from ._numerics import pose_dtype, reach_tol, safe_atan2, safe_norm, safe_sqrt, wrap_once

#: Working modes: row m holds the elbow signs (sigma_1, sigma_2, sigma_3) of mode m,
#: in ``itertools.product((+1, -1), repeat=3)`` order: mode 0 = (+,+,+) ... mode 7 = (-,-,-).
MODES = np.array(list(itertools.product((1, -1), repeat=3)), dtype=np.int8)
MODES.setflags(write=False)


class IKSolution(NamedTuple):
    """Result of :func:`ik`. With ``mode=None`` (all modes) / ``mode=m``:

    q:      (*batch, 8, 3) / (*batch, 3) actuated angles q_i in (-pi, pi], NaN where invalid.
    valid:  (*batch, 8) / (*batch,) the pose is reachable in that mode (and within joint limits).
    elbow:  like q; passive elbow angle q_i1 in (-pi, pi]: the coupler's angle relative to
            the crank (the paper's q_11); its sign is the mode sign sigma_i.
    margin: (*batch, 3) per-leg reach margin, min(|d_i| - |l1 - l2|, l1 + l2 - |d_i|), in
            length units; negative where leg i cannot reach (mode independent).
    """

    q: jax.Array
    valid: jax.Array
    elbow: jax.Array
    margin: jax.Array


def normalize_mode(mode):
    """Accept None, an int 0..7 or a sign triple such as (+1, -1, +1); return None or an int."""
    if mode is None:
        return None
    if isinstance(mode, (tuple, list, np.ndarray)) and len(mode) == 3:
        signs = tuple(int(s) for s in mode)
        for m, row in enumerate(MODES):
            if tuple(row) == signs:
                return m
        raise ValueError(f"mode: sign triple must hold only +1 and -1, got {tuple(mode)}")
    if isinstance(mode, (int, np.integer)) and not isinstance(mode, bool) and 0 <= int(mode) < 8:
        return int(mode)
    raise ValueError(f"mode must be None, an int in 0..7 or a sign triple, got {mode!r}")


def check_robot(robot, fn: str) -> None:
    if not isinstance(robot, Manipulator):
        raise TypeError(f"{fn}: robot must be a jaxik.Manipulator, got {type(robot).__name__}")


def prepare_pose(robot, x, y, alpha, fn: str):
    """Cast a pose to one float dtype and check that its parts broadcast."""
    dt = pose_dtype(x, y, alpha, robot.dtype)
    try:
        x, y, alpha = (jnp.asarray(v, dt) for v in (x, y, alpha))
    except TypeError as err:
        raise TypeError(f"{fn}: x, y, alpha must be real numbers or arrays: {err}") from None
    try:
        np.broadcast_shapes(x.shape, y.shape, alpha.shape)
    except ValueError:
        raise ValueError(f"{fn}: x, y, alpha shapes {x.shape}, {y.shape}, {alpha.shape} "
                         "do not broadcast") from None
    return x, y, alpha


def prepare_configuration(robot, q, x, y, alpha, fn: str):
    """Check q (*batch, 3) against a pose; return the robot in the pose dtype and q, x, y,
    alpha broadcast to one batch shape."""
    check_robot(robot, fn)
    x, y, alpha = prepare_pose(robot, x, y, alpha, fn)
    q = jnp.asarray(q, x.dtype)
    if q.ndim < 1 or q.shape[-1] != 3:
        raise ValueError(f"{fn}: q must have shape (*batch, 3), got {q.shape}")
    try:
        shape = np.broadcast_shapes(q.shape[:-1], x.shape, y.shape, alpha.shape)
    except ValueError:
        raise ValueError(f"{fn}: q batch {q.shape[:-1]} does not broadcast with the pose") from None
    x, y, alpha = (jnp.broadcast_to(v, shape) for v in (x, y, alpha))
    return robot.astype(x.dtype), jnp.broadcast_to(q, shape + (3,)), x, y, alpha


def leg_geometry(robot: Manipulator, x, y, alpha):
    """Per-leg squared distances and the reach discriminant, broadcast over the pose.

    Returns (dx, dy, r2, K, h, reach, margin), each (*batch, 3), where d = a_i - B_i,
    K = l1^2 - l2^2 + |d|^2 and h = sqrt(D), D = (|d|^2 - (l1-l2)^2) ((l1+l2)^2 - |d|^2)
    = 4 l1^2 |d|^2 - K^2, clipped at 0 within a rounding tolerance.
    """
    dt = x.dtype
    base, l1, l2, p = (jnp.asarray(v, dt) for v in (robot.base, robot.crank, robot.coupler, robot.platform))
    c, s = jnp.cos(alpha)[..., None], jnp.sin(alpha)[..., None]
    # (S - B_i) + R(alpha) p_i: the rotation part depends on alpha only (one layer on a grid).
    dx = (x[..., None] - base[:, 0]) + (c * p[:, 0] - s * p[:, 1])
    dy = (y[..., None] - base[:, 1]) + (s * p[:, 0] + c * p[:, 1])
    r2 = dx * dx + dy * dy
    K = l1 * l1 - l2 * l2 + r2
    f_folded = r2 - (l1 - l2) ** 2
    f_stretched = (l1 + l2) ** 2 - r2
    tol = reach_tol(dt) * (l1 + l2) ** 2
    reach = (f_folded >= -tol) & (f_stretched >= -tol)
    h = safe_sqrt(jnp.maximum(f_folded, 0.0) * jnp.maximum(f_stretched, 0.0))
    r = safe_sqrt(r2)
    margin = jnp.minimum(r - jnp.abs(l1 - l2), (l1 + l2) - r)
    return dx, dy, r2, K, h, reach, margin


def branch_angles(robot: Manipulator, dx, dy, r2, K, h):
    """Crank and passive elbow angles of both branches, each (*batch, 3).

    q = atan2(d) - sigma theta with theta = arccos(K / (2 l1 |d|)) = atan2(h, K) in [0, pi]
    (no arccos, no division); the passive angle is sigma atan2(h, |d|^2 - l1^2 - l2^2).
    Returns (q_plus, q_minus, elbow_plus, elbow_minus), wrapped to (-pi, pi] by selects.
    """
    dt = dx.dtype
    l1, l2 = jnp.asarray(robot.crank, dt), jnp.asarray(robot.coupler, dt)
    phi = safe_atan2(dy, dx)
    theta = safe_atan2(h, K)
    elbow = safe_atan2(h, r2 - l1 * l1 - l2 * l2)  # in [0, pi]
    return (wrap_once(phi - theta), wrap_once(phi + theta),
            elbow, jnp.where(elbow == jnp.pi, elbow, -elbow))


def within_limits(robot: Manipulator, q):
    """True where q_i (*batch, 3) lies in the joint interval (which may cross +-pi)."""
    if robot.joint_limits is None:
        return jnp.ones(q.shape, bool)
    lim = jnp.asarray(robot.joint_limits, q.dtype)
    lo, hi = lim[:, 0], lim[:, 1]
    two_pi = 2 * jnp.pi
    inside = lambda v: (v >= lo) & (v <= hi)
    return inside(q) | inside(q + two_pi) | inside(q - two_pi)


def select_mode(robot, q_p, q_m, e_p, e_m, reach, plus):
    """Angles (*b, 3) and validity (*b,) of the mode whose legs have sigma=+1 where ``plus``."""
    q, elbow = jnp.where(plus, q_p, q_m), jnp.where(plus, e_p, e_m)
    return q, elbow, jnp.all(reach & within_limits(robot, q), axis=-1)


def solve_signed(robot, x, y, alpha, plus):
    """Raw (not NaN-masked) q, elbow (*b, 3) and valid (*b,) of the mode given by ``plus``
    (bool, broadcast to (*b, 3)); x, y, alpha already of one float dtype."""
    dx, dy, r2, K, h, reach, _ = leg_geometry(robot, x, y, alpha)
    return select_mode(robot, *branch_angles(robot, dx, dy, r2, K, h), reach, plus)


@functools.partial(jax.jit, static_argnames=("mode",))
def _ik(robot, x, y, alpha, mode):
    dx, dy, r2, K, h, reach, margin = leg_geometry(robot, x, y, alpha)
    q_p, q_m, e_p, e_m = branch_angles(robot, dx, dy, r2, K, h)
    nan = jnp.asarray(jnp.nan, x.dtype)
    if mode is not None:
        q, elbow, valid = select_mode(robot, q_p, q_m, e_p, e_m, reach, MODES[mode] > 0)
        keep = lambda v: jnp.where(valid[..., None], v, nan)
        return IKSolution(keep(q), valid, keep(elbow), margin)
    expand = lambda v: v[..., None, :]  # a mode axis before the legs
    q, elbow, valid = select_mode(robot, *(expand(v) for v in (q_p, q_m, e_p, e_m, reach)), MODES > 0)
    keep = lambda v: jnp.where(valid[..., None], v, nan)
    return IKSolution(keep(q), valid, keep(elbow), margin)


def ik(robot: Manipulator, x, y, alpha, mode=None) -> IKSolution:
    """Inverse kinematics of a full pose in closed form, for every working mode.

    Args:
      robot: the mechanism.
      x, y, alpha: working point S and orientation (radians); arrays that broadcast
        like numpy to a common ``batch`` shape (scalars, 1-D, grids).
      mode: None for all 8 working modes (see :data:`MODES`), or one mode as an int
        0..7 or a sign triple like ``(+1, -1, +1)``.

    Returns:
      :class:`IKSolution` with q (*batch, 8, 3), valid (*batch, 8), elbow (*batch, 8, 3)
      and margin (*batch, 3); with ``mode=m``, q (*batch, 3) and valid (*batch,).
      Unreachable poses are NaN with ``valid=False``. Computed in the pose's float dtype.

    >>> import jaxik
    >>> sol = jaxik.ik(jaxik.Manipulator.paper(), 0.5, 0.3, 0.1)
    >>> sol.q.shape, bool(sol.valid.all())
    ((8, 3), True)
    """
    check_robot(robot, "ik")
    mode = normalize_mode(mode)
    x, y, alpha = prepare_pose(robot, x, y, alpha, "ik")
    return _ik(robot, x, y, alpha, mode)


@jax.jit
def _closure_residual(robot, q, x, y, alpha):
    return safe_norm(platform_vertices(robot, x, y, alpha) - elbows(robot, q)) - robot.coupler


def closure_residual(robot: Manipulator, q, x, y, alpha):
    """Loop-closure residual |a_i - A_i| - l2_i of each leg, in length units.

    q: (*batch, 3) actuated angles; x, y, alpha broadcast against ``batch``.
    Returns (*batch, 3); zero for a configuration that closes.
    """
    return _closure_residual(*prepare_configuration(robot, q, x, y, alpha, "closure_residual"))
