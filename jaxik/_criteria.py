"""Differentiable criteria for choosing a configuration: cost(robot, q, x, y, alpha), lower is better."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import NamedTuple

import jax.numpy as jnp

from ._jacobians import (
    characteristic_length,
    condition_from_rows,
    jacobian_parts,
    positioning_error_from_rows,
    rms_every_mode,
)
from ._manipulator import joint_readings
from ._matrix3 import cross, diag_of, rows_of
from ._numerics import wrap_angle

#: cond0 of the "rms_safe" criterion: |J_S|_F (1 + (cond / SAFE_COND) ** 2).
SAFE_COND = 10.0


def _rms_r(rows, b, length):
    return positioning_error_from_rows(rows, b, "rms")


def _worst_r(rows, b, length):
    return positioning_error_from_rows(rows, b, "worst")


def _cond_r(rows, b, length):
    return condition_from_rows(rows, b, length)


def _rms_safe_r(rows, b, length):
    cond = condition_from_rows(rows, b, length)
    return positioning_error_from_rows(rows, b, "rms") * (1 + (cond / SAFE_COND) ** 2)


def _type2_r(rows, b, length):
    """-|det A_n|: A with each row scaled to unit force direction and moment arm / L."""
    scaled = []
    for r in rows:
        u = jnp.sqrt(r[0] ** 2 + r[1] ** 2)
        scaled.append((r[0] / u, r[1] / u, (r[2] / length) / u))
    return -jnp.abs(sum(a * c for a, c in zip(scaled[0], cross(scaled[1], scaled[2]), strict=True)))


#: The criteria that depend on the configuration only through A and diag(B):
#: cost(rows, b, length) -> (...), rows[i] = (A_i0, A_i1, A_i2) and b[i] = B_ii, each (...).
#: The optimiser evaluates these from the IK's leg quantities, without the crank angles'
#: trigonometry, leg by leg (a trailing leg axis made its Newton steps about 20% slower).
FROM_ROWS = {"rms": _rms_r, "worst": _worst_r, "cond": _cond_r, "rms_safe": _rms_safe_r,
             "type2": _type2_r}


def _rms_every_mode(rows, b, length):
    return rms_every_mode(rows, b)


#: Forms over all 8 modes at once (..., 8), sharing work between modes (see :class:`Criterion`).
EVERY_MODE = {"rms": _rms_every_mode}


def _on_configuration(from_rows):
    def cost(robot, q, x, y, alpha, ref):
        mat_a, b_diag = jacobian_parts(robot, q, x, y, alpha)
        return from_rows(rows_of(mat_a), diag_of(b_diag), characteristic_length(robot))

    cost.__doc__ = from_rows.__doc__
    return cost


_rms, _worst, _cond, _rms_safe, _type2 = (_on_configuration(FROM_ROWS[k])
                                          for k in ("rms", "worst", "cond", "rms_safe", "type2"))


def _limits(robot, q, x, y, alpha, ref):
    """-(smallest distance of a joint reading to its nearest limit), radians (q: crank angles)."""
    lim = jnp.asarray(robot.joint_limits, q.dtype)
    lo, hi = lim[:, 0], lim[:, 1]
    if robot.joint_offsets is not None:  # the limits are on the readings q - offsets
        q = q - jnp.asarray(robot.joint_offsets, q.dtype)
    centre, half = (lo + hi) / 2, (hi - lo) / 2
    return -jnp.min(half - jnp.abs(wrap_angle(q - centre)), -1)


def _reference(robot, q, x, y, alpha, ref):
    return wrap_angle(alpha - ref) ** 2


#: Built-in criteria by name. Which to pick:
#:   rms       RMS positioning error |J_S|_F (default; the paper's "positioning error").
#:             Its optimum often sits on the edge of reach (a stretched or folded leg: a
#:             type-I singularity, where the robot loses a direction of motion).
#:   rms_safe  |J_S|_F (1 + (cond / 10)^2): close to rms while cond << 10, unbounded at both
#:             singularity types; pick it for a configuration to actually work in.
#:   worst     worst-case positioning error for |dq_i| <= 1.
#:   cond      condition number of J (orientation row scaled by the RMS platform radius).
#:   type2     -|det A| of the row-normalised A: distance from type-II (parallel) singularity.
#:   limits    -(distance of the closest joint to its limit); needs joint_limits.
#:   reference (alpha - reference)^2, wrapped: closeness to a reference orientation.
CRITERIA = {"rms": _rms, "rms_safe": _rms_safe, "worst": _worst, "cond": _cond, "type2": _type2,
            "limits": _limits, "reference": _reference}


@functools.lru_cache(maxsize=128)
def _user_criterion(criterion):
    """Vectorise a per-pose user criterion; cached so repeated calls do not recompile."""
    def user(robot, q, x, y, alpha, ref):  # q: crank angles; the user sees joint readings
        f = lambda q, x, y, a: criterion(robot, joint_readings(robot, q), x, y, a)
        return jnp.vectorize(f, signature="(3),(),(),()->()")(q, x, y, alpha)

    return user


class Criterion(NamedTuple):
    """A resolved criterion: ``on_configuration(robot, q, x, y, alpha, ref)``, vectorised, and
    ``from_rows(rows, b, length)`` where the cost depends on A and B only (else None; see
    :data:`FROM_ROWS`),
    and ``every_mode(rows, b, length) -> (..., 8)`` from :func:`branch_rows` where the modes can
    share work (else None)."""

    on_configuration: Callable
    from_rows: Callable | None = None
    every_mode: Callable | None = None


def resolve_criterion(criterion, robot, fn="ik_position") -> Criterion:
    """The :class:`Criterion` for a name or a user callable."""
    if callable(criterion):
        return Criterion(_user_criterion(criterion))
    if criterion not in CRITERIA:
        raise ValueError(f"{fn}: unknown criterion {criterion!r}; choose one of {sorted(CRITERIA)} or a callable")
    if criterion == "limits" and robot.joint_limits is None:
        raise ValueError(f"{fn}: criterion 'limits' needs a robot with joint_limits")
    return Criterion(CRITERIA[criterion], FROM_ROWS.get(criterion), EVERY_MODE.get(criterion))
