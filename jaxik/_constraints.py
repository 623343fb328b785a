"""Why a configuration is not valid: one bit per constraint, per working mode and leg.

The bits of :class:`Failure` are or-ed into a ``uint8`` per leg (``ik(..., reasons=True)``
gives ``failed`` of shape (*batch, 8, 3)); 0 means the leg meets every constraint the robot
models. A constraint between two legs (their links touching) sets its bit on both.
"""

from __future__ import annotations

import enum

import numpy as np


class Failure(enum.IntFlag):
    """Constraint bits of ``failed`` (see the module docstring)."""

    REACH = 1                 #: the leg cannot reach the platform vertex (|d| outside [|l1 - l2|, l1 + l2])
    JOINT_LIMIT = 2           #: the actuated joint reading is outside ``joint_limits``
    ELBOW_LIMIT = 4           #: the passive elbow angle is outside ``elbow_limits``
    PLATFORM_JOINT_LIMIT = 8  #: the passive platform joint angle is outside ``platform_joint_limits``
    INTERFERENCE = 16         #: a link of this leg touches another body it is not jointed to


#: Short names of the bits, in bit order, as the command line prints them.
FAILURE_NAMES = {Failure.REACH: "reach", Failure.JOINT_LIMIT: "joint limit", Failure.ELBOW_LIMIT: "elbow limit",
                 Failure.PLATFORM_JOINT_LIMIT: "platform joint limit", Failure.INTERFERENCE: "interference"}


def failure_names(bits) -> list:
    """The names of the constraints set in one leg's ``bits`` (an int), in bit order."""
    bits = int(bits)
    return [name for flag, name in FAILURE_NAMES.items() if bits & int(flag)]


def describe_failures(failed) -> str:
    """One line for the (3,) ``failed`` bits of a mode: ``"leg 1: reach; leg 3: joint limit"``,
    or ``""`` when no leg fails."""
    parts = []
    for i, bits in enumerate(np.asarray(failed).reshape(-1)):
        names = failure_names(bits)
        if names:
            parts.append(f"leg {i + 1}: {', '.join(names)}")
    return "; ".join(parts)


def has_configuration_constraints(robot) -> bool:
    """True where the robot models a constraint that needs the whole configuration (the passive
    joints' limits or link interference), beyond reach and the actuated joints' limits."""
    return any(getattr(robot, n) is not None for n in ("elbow_limits", "platform_joint_limits", "link_width"))


def configuration_failures(robot, q, x, y, alpha):
    """Failure bits (*batch, 3) uint8 of a closed configuration, except REACH: crank angles q
    (*batch, 3) (absolute, see ``crank_angles``) with the pose x, y, alpha (*batch,), for every
    constraint the robot models (joint limits; the passive joints' limits and interference where
    the robot has them, see jaxik._interference). q and the pose broadcast: fk's assembly modes
    are ``configuration_failures(robot, crank_angles(robot, q)[..., None, :], *pose.T-like
    (*batch, 6) arrays)`` -> (*batch, 6, 3). NaN poses give meaningless bits: mask them with
    ``valid``. Pure jnp; works under jit and vmap; carries no gradient."""
    import jax.numpy as jnp

    from ._legs import within_limits

    q = jnp.asarray(q)
    bits = jnp.where(within_limits(robot, q), 0, int(Failure.JOINT_LIMIT)).astype(jnp.uint8)
    if has_configuration_constraints(robot):
        from ._interference import constraint_failures

        bits = bits | constraint_failures(robot, q, x, y, alpha)
    return bits


def configuration_ok(robot, q, x, y, alpha):
    """(*batch,) bool: the configurations meet the passive joints' limits and avoid interference
    (see :func:`configuration_failures`; not the joint limits, nor reach). All True for a
    robot without those constraints. Pure jnp."""
    import jax.numpy as jnp

    if not has_configuration_constraints(robot):
        return jnp.ones(jnp.shape(q)[:-1], bool)
    from ._interference import constraint_failures

    return ~jnp.any(constraint_failures(robot, q, x, y, alpha) != 0, axis=-1)


def modes_ok(robot, q_plus, q_minus, x, y, alpha, plus):
    """(*batch, nm) bool: the configurations of the working modes whose elbow signs are ``plus``
    (a concrete (nm, 3) bool array, True for sigma = +1) meet the passive joints' limits and
    avoid interference, from the crank angles of both branches q_plus, q_minus (*batch, 3)
    (absolute) at poses x, y, alpha (broadcast). The tests are shared between the modes; all
    True for a robot without those constraints. Pure jnp."""
    import jax.numpy as jnp

    if not has_configuration_constraints(robot):
        return jnp.ones(jnp.shape(q_plus)[:-1] + (len(plus),), bool)
    from ._interference import mode_failures

    return ~jnp.any(mode_failures(robot, q_plus, q_minus, x, y, alpha, plus) != 0, axis=-1)
