"""Why a configuration is not valid: one bit per constraint, per working mode and leg.

The bits of :class:`Failure` are or-ed into a ``uint8`` per leg (``ik(..., reasons=True)``
gives ``failed`` of shape (*batch, 8, 3)); 0 means the leg meets every constraint the robot
models. A constraint between two legs (their links touching) sets its bit on both.

A leaf of the package: it imports nothing of jaxik, so that every module computing or naming
the bits (``_constraints``, ``_interference``, ``_ik``, ``plot``, ``cli``) can import it.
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
    """The names of the constraints set in one leg's ``bits`` (an int), in bit order.

    >>> failure_names(Failure.REACH | Failure.INTERFERENCE)
    ['reach', 'interference']
    """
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
