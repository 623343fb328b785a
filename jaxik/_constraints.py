"""The constraints of a whole configuration: which :class:`~jaxik._failure.Failure` bits a
closed configuration sets (joint limits, and where the robot models them the passive joints'
limits and link interference of :mod:`jaxik._interference`).

The bits themselves and their names live in :mod:`jaxik._failure` (imported here too).
"""

from __future__ import annotations

import jax.numpy as jnp

from . import _interference
from ._failure import FAILURE_NAMES as FAILURE_NAMES
from ._failure import Failure as Failure
from ._failure import describe_failures as describe_failures
from ._failure import failure_names as failure_names
from ._legs import within_limits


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
    q = jnp.asarray(q)
    bits = jnp.where(within_limits(robot, q), 0, int(Failure.JOINT_LIMIT)).astype(jnp.uint8)
    if has_configuration_constraints(robot):
        bits = bits | _interference.constraint_failures(robot, q, x, y, alpha)
    return bits


def configuration_ok(robot, q, x, y, alpha):
    """(*batch,) bool: the configurations meet the passive joints' limits and avoid interference
    (see :func:`configuration_failures`; not the joint limits, nor reach). All True for a
    robot without those constraints. Pure jnp."""
    if not has_configuration_constraints(robot):
        return jnp.ones(jnp.shape(q)[:-1], bool)
    return ~jnp.any(_interference.constraint_failures(robot, q, x, y, alpha) != 0, axis=-1)


def modes_ok(robot, q_plus, q_minus, x, y, alpha, plus):
    """(*batch, nm) bool: the configurations of the working modes whose elbow signs are ``plus``
    (a concrete (nm, 3) bool array, True for sigma = +1) meet the passive joints' limits and
    avoid interference, from the crank angles of both branches q_plus, q_minus (*batch, 3)
    (absolute) at poses x, y, alpha (broadcast). The tests are shared between the modes; all
    True for a robot without those constraints. Pure jnp."""
    if not has_configuration_constraints(robot):
        return jnp.ones(jnp.shape(q_plus)[:-1] + (len(plus),), bool)
    return ~jnp.any(_interference.mode_failures(robot, q_plus, q_minus, x, y, alpha, plus) != 0, axis=-1)
