"""Results print as shapes and summaries, not whole arrays."""

import numpy as np
import pytest

import jaxik


@pytest.mark.slow
def test_result_reprs_are_short_and_say_shapes():
    robot = jaxik.Manipulator.paper()
    sol = jaxik.ik(robot, np.linspace(0.3, 0.7, 300)[:, None], np.linspace(0.1, 0.5, 200)[None, :], 0.2)
    text = repr(sol)
    assert len(text) < 300 and "q=f64[300, 200, 8, 3]" in text and "valid=bool[300, 200, 8]" in text
    assert f"({int(np.asarray(sol.valid).sum())} True)" in text
    one = repr(jaxik.ik(robot, 0.5, 0.3, 0.2, mode=0))
    q = np.asarray(jaxik.ik(robot, 0.5, 0.3, 0.2, mode=0).q)
    assert one.startswith("IKSolution(q=f64[3] [") and f"{q[0]:.6f}"[:6] in one   # small arrays in full
    nan = repr(jaxik.ik(robot, np.full(10, 9.0), 0.0, 0.0))
    assert "(240 NaN)" in nan and "(0 True)" in nan
