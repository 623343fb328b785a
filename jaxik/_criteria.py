"""Differentiable criteria for choosing a configuration: cost(robot, q, x, y, alpha), lower is better."""

from __future__ import annotations

import functools

import jax.numpy as jnp

from ._jacobians import (_adjugate_det, _jacobians, characteristic_length, condition_closed_form,
                         positioning_error_from_jacobian)
from ._numerics import wrap_angle

#: cond0 of the "rms_safe" criterion: |J_S|_F (1 + (cond / SAFE_COND) ** 2).
SAFE_COND = 10.0


def _rms(robot, q, x, y, alpha, ref):
    return positioning_error_from_jacobian(*_jacobians(robot, q, x, y, alpha), "rms")


def _worst(robot, q, x, y, alpha, ref):
    return positioning_error_from_jacobian(*_jacobians(robot, q, x, y, alpha), "worst")


def _cond(robot, q, x, y, alpha, ref):
    mat_a, b_diag = _jacobians(robot, q, x, y, alpha)
    return condition_closed_form(mat_a, b_diag, characteristic_length(robot))


def _rms_safe(robot, q, x, y, alpha, ref):
    mat_a, b_diag = _jacobians(robot, q, x, y, alpha)
    cond = condition_closed_form(mat_a, b_diag, characteristic_length(robot))
    return positioning_error_from_jacobian(mat_a, b_diag, "rms") * (1 + (cond / SAFE_COND) ** 2)


def _type2(robot, q, x, y, alpha, ref):
    """-|det A_n|: A with each row scaled to unit force direction and moment arm / L."""
    mat_a, _ = _jacobians(robot, q, x, y, alpha)
    length = characteristic_length(robot)
    u = jnp.sqrt(jnp.sum(mat_a[..., :2] ** 2, -1, keepdims=True))
    scaled = jnp.concatenate([mat_a[..., :2], mat_a[..., 2:] / length], -1) / u
    return -jnp.abs(_adjugate_det(scaled)[1])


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


def resolve_criterion(criterion, robot, fn="ik_position"):
    """A vectorised cost(robot, q, x, y, alpha, ref) for a name or a user callable."""
    if callable(criterion):
        return _user_criterion(criterion)
    if criterion not in CRITERIA:
        raise ValueError(f"{fn}: unknown criterion {criterion!r}; choose one of {sorted(CRITERIA)} or a callable")
    if criterion == "limits" and robot.joint_limits is None:
        raise ValueError(f"{fn}: criterion 'limits' needs a robot with joint_limits")
    return CRITERIA[criterion]
