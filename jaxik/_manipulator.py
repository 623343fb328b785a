"""The 3-RRR mechanism as a frozen JAX pytree, and the points of a configuration."""

from __future__ import annotations

import dataclasses
import itertools
from typing import Optional, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from ._numerics import JOINT_LIMIT_MAX

_LEAVES = ("base", "crank", "coupler", "platform", "joint_limits")

#: Working modes: row m holds the elbow signs (sigma_1, sigma_2, sigma_3) of mode m,
#: in ``itertools.product((+1, -1), repeat=3)`` order: mode 0 = (+,+,+) ... mode 7 = (-,-,-).
MODES = np.array(list(itertools.product((1, -1), repeat=3)), dtype=np.int8)
MODES.setflags(write=False)


def _is_traced(v) -> bool:
    return isinstance(v, jax.core.Tracer)


def _as_geometry(name: str, value, shape: tuple[int, ...]) -> np.ndarray:
    if np.iscomplexobj(value):
        raise ValueError(f"Manipulator: {name} must be real, got complex values")
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"Manipulator: {name} must be a real array of shape {shape}: {err}") from None
    if arr.shape != shape:
        raise ValueError(f"Manipulator: {name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"Manipulator: {name} has non-finite values: {arr.tolist()}")
    return arr


def _check_joint_limits(lim: np.ndarray) -> np.ndarray:
    """[lower, upper] rows with 0 < upper - lower <= 2 pi (up to the rounding of lower + 2 pi),
    anywhere on the real line up to JOINT_LIMIT_MAX (compared modulo 2 pi, see within_limits)."""
    if np.any(np.abs(lim) > JOINT_LIMIT_MAX):
        raise ValueError(f"Manipulator: joint_limits beyond +-{JOINT_LIMIT_MAX:g} rad lose their place "
                         f"modulo 2 pi; give them within a few turns of zero, got {lim.tolist()}")
    width = lim[:, 1] - lim[:, 0]
    full = 2 * np.pi + 4 * np.spacing(np.maximum(np.abs(lim).max(axis=1), 2 * np.pi))
    if np.any(width <= 0) or np.any(width > full):
        raise ValueError("Manipulator: joint_limits need lower < upper <= lower + 2 pi, "
                         f"got {lim.tolist()}")
    return lim


@jax.tree_util.register_pytree_node_class
@dataclasses.dataclass(frozen=True, eq=False)
class Manipulator:
    """A planar 3-RRR parallel manipulator (see CONVENTIONS.md).

    Leg i: actuated joint at ``base[i]`` (the paper's O, M, N), crank of length
    ``crank[i]`` at absolute angle q_i, coupler of length ``coupler[i]`` to the
    platform vertex ``S + R(alpha) @ platform[i]``.

    Attributes:
      base: (3, 2) base joint positions B_i.
      crank: (3,) crank lengths l1_i > 0.
      coupler: (3,) coupler lengths l2_i > 0.
      platform: (3, 2) platform vertices p_i in the platform frame, relative to S.
      joint_limits: optional (3, 2) [lower, upper] per actuated joint, radians,
        lower < upper <= lower + 2 pi, compared modulo 2 pi: an interval may cross +-pi
        ([2, 4]) or lie turns away ([2 + 2 pi, 4 + 2 pi] is the same joint range).

    Every array is a pytree leaf, so ``jax.grad`` flows into the geometry and
    ``jax.vmap`` over a stacked batch (:meth:`stack`) evaluates many designs.

    >>> robot = Manipulator.paper()
    >>> robot.crank.tolist()
    [1.0, 1.0, 1.0]
    """

    base: np.ndarray
    crank: np.ndarray
    coupler: np.ndarray
    platform: np.ndarray
    joint_limits: Optional[np.ndarray] = None

    def __init__(self, base, crank, coupler, platform, joint_limits=None):
        values = (base, crank, coupler, platform, joint_limits)
        if any(_is_traced(v) for v in values):
            # Built inside a transformation (e.g. a user's jitted design loop):
            # shapes are checked, values cannot be.
            base, crank, coupler, platform = (jnp.asarray(v) for v in values[:4])
            joint_limits = None if joint_limits is None else jnp.asarray(joint_limits)
            for name, v, shape in (("base", base, (3, 2)), ("crank", crank, (3,)),
                                   ("coupler", coupler, (3,)), ("platform", platform, (3, 2))):
                if v.shape != shape:
                    raise ValueError(f"Manipulator: {name} must have shape {shape}, got {v.shape}")
        else:
            base = _as_geometry("base", base, (3, 2))
            crank = _as_geometry("crank", np.broadcast_to(crank, (3,)) if np.ndim(crank) == 0 else crank, (3,))
            coupler = _as_geometry("coupler", np.broadcast_to(coupler, (3,)) if np.ndim(coupler) == 0 else coupler,
                                   (3,))
            platform = _as_geometry("platform", platform, (3, 2))
            for name, v in (("crank", crank), ("coupler", coupler)):
                if np.any(v <= 0):
                    raise ValueError(f"Manipulator: {name} lengths must be positive, got {v.tolist()}")
            scale = max(np.abs(base).max(), crank.max(), coupler.max(), 1.0)
            for i, j in ((0, 1), (0, 2), (1, 2)):
                if np.linalg.norm(base[i] - base[j]) <= 1e-12 * scale:
                    raise ValueError(f"Manipulator: base points {i} and {j} coincide ({base[i].tolist()})")
            if joint_limits is not None:
                joint_limits = _check_joint_limits(_as_geometry("joint_limits", joint_limits, (3, 2)))
        for name, v in zip(_LEAVES, (base, crank, coupler, platform, joint_limits)):
            object.__setattr__(self, name, v)

    # -- pytree protocol: leaves in _LEAVES order; unflatten skips validation.
    def tree_flatten(self):
        return tuple(getattr(self, n) for n in _LEAVES), None

    @classmethod
    def tree_unflatten(cls, aux, children):
        obj = object.__new__(cls)
        for name, v in zip(_LEAVES, children):
            object.__setattr__(obj, name, v)
        return obj

    # -- constructors
    @classmethod
    def symmetric(cls, base_side=1.0, crank=1.0, coupler=1.0, platform_radius=0.3, joint_limits=None):
        """The paper's layout: equilateral base of side ``base_side`` and an equilateral
        platform of circumradius ``platform_radius`` with S at its centroid.

        B = (0, 0), (s, 0), (s/2, s sqrt(3)/2); p_i = l3 (cos phi_i, sin phi_i) with
        phi = (pi, -pi/3, pi/3), so alpha is the direction from vertex a to S. ``crank`` and
        ``coupler`` are scalars or (3,). Every argument may be a traced scalar (inside
        ``jax.grad``, ``jit`` or ``vmap``), so gradients flow from a parametrisation; concrete
        values are validated (positive, finite), traced ones only by shape.

        >>> g = jax.grad(lambda c: Manipulator.symmetric(crank=c).crank.sum())(1.0)
        >>> float(g)
        3.0
        """
        args = (base_side, crank, coupler, platform_radius)
        if any(_is_traced(v) for v in args + (joint_limits,)):
            for name, v in (("base_side", base_side), ("platform_radius", platform_radius)):
                if jnp.ndim(v) != 0:
                    raise ValueError(f"Manipulator.symmetric: {name} must be a scalar, got shape {jnp.shape(v)}")
                if not _is_traced(v) and not (np.isfinite(float(v)) and float(v) > 0):
                    raise ValueError(f"Manipulator.symmetric: {name} must be positive, got {v}")
            dt = jnp.result_type(*(jnp.asarray(v) for v in args), float)
            s, l3 = jnp.asarray(base_side, dt), jnp.asarray(platform_radius, dt)
            lengths = []
            for name, v in (("crank", crank), ("coupler", coupler)):
                if jnp.ndim(v) not in (0, 1) or (jnp.ndim(v) == 1 and jnp.shape(v) != (3,)):
                    raise ValueError(f"Manipulator.symmetric: {name} must be a scalar or have shape (3,), "
                                     f"got {jnp.shape(v)}")
                if not _is_traced(v) and np.any(~(np.asarray(v, float) > 0)):
                    raise ValueError(f"Manipulator.symmetric: {name} lengths must be positive, got {v}")
                lengths.append(jnp.broadcast_to(jnp.asarray(v, dt), (3,)))
            unit = jnp.asarray([[0.0, 0.0], [1.0, 0.0], [0.5, np.sqrt(3) / 2]], dt)
            phi = np.array([np.pi, -np.pi / 3, np.pi / 3])
            circle = jnp.asarray(np.stack([np.cos(phi), np.sin(phi)], axis=-1), dt)
            return cls(s * unit, lengths[0], lengths[1], l3 * circle, joint_limits)
        s, l3 = float(base_side), float(platform_radius)
        if not (np.isfinite(s) and s > 0):
            raise ValueError(f"Manipulator.symmetric: base_side must be positive, got {base_side}")
        if not (np.isfinite(l3) and l3 > 0):
            raise ValueError(f"Manipulator.symmetric: platform_radius must be positive, got {platform_radius}")
        base = np.array([[0.0, 0.0], [s, 0.0], [s / 2, s * np.sqrt(3) / 2]])
        phi = np.array([np.pi, -np.pi / 3, np.pi / 3])
        platform = l3 * np.stack([np.cos(phi), np.sin(phi)], axis=-1)
        return cls(base, crank, coupler, platform, joint_limits)

    @classmethod
    def paper(cls):
        """The default robot: s = l1 = l2 = 1, l3 = 0.3 (the paper gives no numbers)."""
        return cls.symmetric(base_side=1.0, crank=1.0, coupler=1.0, platform_radius=0.3)

    @staticmethod
    def stack(robots: Sequence["Manipulator"]) -> "Manipulator":
        """Stack robots along a new leading axis, for ``jax.vmap`` over designs."""
        robots = list(robots)
        if not robots:
            raise ValueError("Manipulator.stack: need at least one robot")
        if len({r.joint_limits is None for r in robots}) != 1:
            raise ValueError("Manipulator.stack: either all robots have joint_limits or none")
        return jax.tree.map(lambda *leaves: jnp.stack([jnp.asarray(v) for v in leaves]), *robots)

    # -- derived quantities
    @property
    def dtype(self):
        return jnp.result_type(self.crank)

    def astype(self, dtype) -> "Manipulator":
        return jax.tree.map(lambda v: jnp.asarray(v, dtype), self)

    def elbows(self, q):
        """Elbow points A_i = B_i + l1_i (cos q_i, sin q_i). q: (*batch, 3) -> (*batch, 3, 2)."""
        return elbows(self, q)

    def vertices(self, x, y, alpha):
        """Platform vertices a_i = S + R(alpha) p_i for broadcast x, y, alpha -> (*batch, 3, 2)."""
        return platform_vertices(self, x, y, alpha)

    def to_dict(self) -> dict:
        """Plain-number description (for files); inverse of ``Manipulator(**d)``."""
        d = {n: np.asarray(getattr(self, n)).tolist() for n in _LEAVES[:4]}
        if self.joint_limits is not None:
            d["joint_limits"] = np.asarray(self.joint_limits).tolist()
        return d


def elbows(robot: Manipulator, q):
    """Elbow points A_i. q: (*batch, 3) -> (*batch, 3, 2)."""
    q = jnp.asarray(q)
    base = jnp.asarray(robot.base, q.dtype)
    l1 = jnp.asarray(robot.crank, q.dtype)
    return base + (l1 * jnp.stack([jnp.cos(q), jnp.sin(q)], axis=-2)).swapaxes(-1, -2)


def platform_vertices(robot: Manipulator, x, y, alpha):
    """Platform vertices a_i = S + R(alpha) p_i. Broadcast (x, y, alpha) -> (*batch, 3, 2)."""
    x, y, alpha = jnp.broadcast_arrays(*(jnp.asarray(v) for v in (x, y, alpha)))
    p = jnp.asarray(robot.platform, x.dtype)
    c, s = jnp.cos(alpha)[..., None], jnp.sin(alpha)[..., None]
    ax = x[..., None] + c * p[:, 0] - s * p[:, 1]
    ay = y[..., None] + s * p[:, 0] + c * p[:, 1]
    return jnp.stack([ax, ay], axis=-1)
