"""Differentiable criteria for choosing a configuration: cost(robot, q, x, y, alpha), lower is better."""

from __future__ import annotations

import functools
from typing import Callable, NamedTuple, Optional

import jax.numpy as jnp

from ._jacobians import (_adjugate_det, _jacobians, characteristic_length, condition_closed_form,
                         positioning_error_from_jacobian, rms_every_mode)
from ._numerics import wrap_angle

#: cond0 of the "rms_safe" criterion: |J_S|_F (1 + (cond / SAFE_COND) ** 2).
SAFE_COND = 10.0


def _rms_j(mat_a, b_diag, length):
    return positioning_error_from_jacobian(mat_a, b_diag, "rms")


def _worst_j(mat_a, b_diag, length):
    return positioning_error_from_jacobian(mat_a, b_diag, "worst")


def _cond_j(mat_a, b_diag, length):
    return condition_closed_form(mat_a, b_diag, length)


def _rms_safe_j(mat_a, b_diag, length):
    cond = condition_closed_form(mat_a, b_diag, length)
    return positioning_error_from_jacobian(mat_a, b_diag, "rms") * (1 + (cond / SAFE_COND) ** 2)


def _type2_j(mat_a, b_diag, length):
    """-|det A_n|: A with each row scaled to unit force direction and moment arm / L."""
    u = jnp.sqrt(jnp.sum(mat_a[..., :2] ** 2, -1, keepdims=True))
    scaled = jnp.concatenate([mat_a[..., :2], mat_a[..., 2:] / length], -1) / u
    return -jnp.abs(_adjugate_det(scaled)[1])


#: The criteria that depend on the configuration only through A and diag(B):
#: cost(mat_a (..., 3, 3), b_diag (..., 3), length) -> (...). The optimiser evaluates these
#: from the IK's leg quantities, without the crank angles' trigonometry.
FROM_JACOBIANS = {"rms": _rms_j, "worst": _worst_j, "cond": _cond_j, "rms_safe": _rms_safe_j, "type2": _type2_j}


def _rms_every_mode(rows, b, length):
    return rms_every_mode(rows, b)


#: Forms over all 8 modes at once (..., 8), sharing work between modes (see :class:`Criterion`).
EVERY_MODE = {"rms": _rms_every_mode}


def _on_configuration(from_jacobians):
    def cost(robot, q, x, y, alpha, ref):
        return from_jacobians(*_jacobians(robot, q, x, y, alpha), characteristic_length(robot))

    cost.__doc__ = from_jacobians.__doc__
    return cost


_rms, _worst, _cond, _rms_safe, _type2 = (_on_configuration(FROM_JACOBIANS[k])
                                          for k in ("rms", "worst", "cond", "rms_safe", "type2"))


def _limits(robot, q, x, y, alpha, ref):
    """-(smallest distance of a joint to its nearest limit), radians."""
    lim = jnp.asarray(robot.joint_limits, q.dtype)
    lo, hi = lim[:, 0], lim[:, 1]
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
    def user(robot, q, x, y, alpha, ref):
        f = lambda q, x, y, a: criterion(robot, q, x, y, a)
        return jnp.vectorize(f, signature="(3),(),(),()->()")(q, x, y, alpha)

    return user


class Criterion(NamedTuple):
    """A resolved criterion: ``on_configuration(robot, q, x, y, alpha, ref)``, vectorised, and
    ``from_jacobians(mat_a, b_diag, length)`` where the cost depends on A and B only (else None),
    and ``every_mode(rows, b, length) -> (..., 8)`` from :func:`branch_rows` where the modes can
    share work (else None)."""

    on_configuration: Callable
    from_jacobians: Optional[Callable] = None
    every_mode: Optional[Callable] = None


def resolve_criterion(criterion, robot, fn="ik_position") -> Criterion:
    """The :class:`Criterion` for a name or a user callable."""
    if callable(criterion):
        return Criterion(_user_criterion(criterion))
    if criterion not in CRITERIA:
        raise ValueError(f"{fn}: unknown criterion {criterion!r}; choose one of {sorted(CRITERIA)} or a callable")
    if criterion == "limits" and robot.joint_limits is None:
        raise ValueError(f"{fn}: criterion 'limits' needs a robot with joint_limits")
    return Criterion(CRITERIA[criterion], FROM_JACOBIANS.get(criterion), EVERY_MODE.get(criterion))
