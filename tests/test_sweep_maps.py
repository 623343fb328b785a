"""sweep(..., maps=...): only the maps asked for are computed; each equals the same map of the
full sweep (bitwise), the others are NaN (best_mode -1)."""

import numpy as np
import pytest

import jaxik
from jaxik._workspace import MAPS

FIELDS = {"reachable": ("reachable",), "alpha_share": ("alpha_share",), "q_range": ("q_min", "q_max"),
          "best_error": ("best_error", "best_alpha", "best_mode"), "best_cond": ("best_cond",)}


def _robot(limits):
    robot = jaxik.Manipulator(base=[[0.0, 0.0], [1.1, 0.05], [0.45, 0.95]], crank=[0.9, 1.05, 0.95],
                              coupler=[1.0, 0.85, 1.1], platform=[[-0.3, 0.02], [0.16, -0.27], [0.12, 0.25]])
    if limits:
        robot = robot.replace(joint_limits=np.array([[-2.5, 2.0], [-3.0, 1.5], [-1.0, 3.0]]))
    return robot


def _sweep(robot, **kw):
    return jaxik.sweep(robot, x=(-0.2, 1.2, 7), y=(-0.2, 1.1, 6), alpha=(-np.pi, np.pi, 5), modes=(0, 2, 5), **kw)


@pytest.mark.parametrize(("limits", "subsets"), [
    (False, [("reachable",), ("q_range", "best_error"), ("alpha_share", "best_cond")]),
    pytest.param(True, [("alpha_share", "best_cond")], marks=pytest.mark.slow)])
def test_each_map_asked_for_equals_the_full_sweeps(limits, subsets):
    robot = _robot(limits)
    full = _sweep(robot)
    assert np.isfinite(full.best_error).any() and full.reachable.any()
    for maps in subsets:
        part = _sweep(robot, maps=maps)
        for name, fields in FIELDS.items():
            for f in fields:
                got, want = np.asarray(getattr(part, f)), np.asarray(getattr(full, f))
                if name == "reachable" or name in maps:
                    np.testing.assert_array_equal(got, want, err_msg=f"{maps}: {f}")
                elif f == "best_mode":
                    assert np.all(got == -1)
                else:
                    assert np.all(np.isnan(got)), f"{maps}: {f} should not be computed"
        assert part.has_error_maps == any(m in maps for m in ("best_error", "best_cond"))


def test_maps_default_and_errors():
    robot = _robot(False)
    assert MAPS == tuple(FIELDS)
    with pytest.raises(ValueError, match="sweep: unknown maps"):
        _sweep(robot, maps=("reachable", "errors"))
    with pytest.raises(ValueError, match="sweep: error_maps=False contradicts"):
        _sweep(robot, maps=("best_cond",), error_maps=False)
    with pytest.raises(ValueError, match="sweep: maps must be names"):
        _sweep(robot, maps=3)
