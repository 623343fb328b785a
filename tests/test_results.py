"""Every public result type types its fields: a jaxtyping array annotation (dtype and shape) on
each array field, as IKSolution does; plain Python types only for static metadata, named here
with the reason."""

from __future__ import annotations

import types
import typing

import jaxtyping
import pytest

import jaxik
import jaxik.design
import jaxik.plot

#: (result type, field) -> why the field is not an array: static metadata only.
STATIC_FIELDS: dict[tuple[str, str], str] = {
    ("Calibration", "rank"): "a Python int: the numerical rank, counted on the host from the singular values",
    ("Calibration", "iterations"): "a Python int: the solver's step count, read back to the host after the solve",
    ("Calibration", "converged"): "a Python bool: the solver's stopping test, read back to the host after the solve",
    ("DesignResult", "evaluations"): "a Python int: starts * (steps + 1), known before the optimiser runs",
    ("PathFrames", "marks"): "a Python list of (flags, name) pairs for the figure's legend, only those that occur",
    ("PathFrames", "word"): "a Python str for the figure's titles",
    ("PlannedPath", "status"): "a PlanStatus (a Python IntEnum): decided on the host between the planner's stages",
    ("PlannedPath", "message"): "a Python str: what was found, or why not",
}

_MODULES = (jaxik, jaxik.design, jaxik.plot)


def _is_result(obj) -> bool:
    return isinstance(obj, type) and issubclass(obj, tuple) and hasattr(obj, "_fields")


def _hints(obj) -> dict:
    return typing.get_type_hints(obj, vars(__import__(obj.__module__, fromlist=["_"])))


def _results() -> dict:
    """The public named-tuple results, by name: those in the modules' ``__all__``, the return
    types of their public functions, and (recursively) the named tuples in their fields."""
    todo = []
    for module in _MODULES:
        for name in module.__all__:
            obj = getattr(module, name)
            if _is_result(obj):
                todo.append(obj)
            elif callable(obj) and not isinstance(obj, type):
                try:
                    ret = typing.get_type_hints(obj).get("return")
                except Exception:  # an annotation that does not resolve: not a result type
                    continue
                todo.extend(t for t in _members(ret) if _is_result(t))
    found = {}
    while todo:
        cls = todo.pop()
        if cls.__name__ in found:
            continue
        found[cls.__name__] = cls
        for hint in _hints(cls).values():
            todo.extend(t for t in _members(hint) if _is_result(t))
    return found


def _members(hint) -> tuple:
    """The alternatives of a union (``X | Y | None``), or the hint itself."""
    if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
        return typing.get_args(hint)
    return (hint,)


def _is_array_type(t) -> bool:
    """A jaxtyping array type (dtype and shape), a mapping of names to one (``dict[str,
    Float[Array, "*shape"]]``: per-parameter values), or the robot (a result carries what it was
    computed from; :class:`jaxik.Manipulator` is a pytree of typed arrays)."""
    if typing.get_origin(t) is dict:
        key, value = typing.get_args(t)
        return key is str and all(_is_array_type(v) for v in _members(value) if v is not type(None))
    return isinstance(t, type) and (issubclass(t, jaxtyping.AbstractArray) or issubclass(t, jaxik.Manipulator))


RESULTS = _results()


def test_results_are_found():
    """The walk sees the results the API promises (guards against an empty parametrisation)."""
    assert {"IKSolution", "FKSolution", "TrackResult", "Singularity", "SingularityLoci", "PoseTorques"} <= set(RESULTS)


@pytest.mark.parametrize("name", sorted(RESULTS))
def test_fields_are_typed_arrays(name):
    cls = RESULTS[name]
    hints = _hints(cls)
    bad = []
    for field in cls._fields:
        if (name, field) in STATIC_FIELDS:
            continue
        hint = hints.get(field)
        alternatives = [t for t in _members(hint) if t is not type(None)]
        if hint is None or not alternatives or not all(_is_array_type(t) or _is_result(t) for t in alternatives):
            bad.append(f"{field}: {hint!r}")
    assert not bad, (f"{name} ({cls.__module__}): fields without a jaxtyping array annotation "
                     f"(Float[Array, \"*batch 3\"] style), or not named in STATIC_FIELDS: {bad}")


@pytest.mark.parametrize("name", sorted(RESULTS))
def test_docstring_gives_every_field_its_shape(name):
    """Every field is named in the docstring (where its shape is written)."""
    cls = RESULTS[name]
    doc = cls.__doc__ or ""
    missing = [f for f in cls._fields if f not in doc]
    assert not missing, f"{name}: fields not described in the docstring: {missing}"


def test_static_fields_exist():
    for name, field in STATIC_FIELDS:
        assert field in RESULTS[name]._fields, (name, field)
