"""calibration_problems refuses what is not a calibration's inputs, before any work."""

import numpy as np
import pytest

import jaxik


def _calibration(robot):
    return jaxik.Calibration(robot, np.zeros(3), np.zeros((1, 3)), np.array(0.0), {}, 21, np.ones(21), 3, True)


@pytest.mark.parametrize("q, pose", [(np.zeros((2, 2)), np.zeros((2, 3))), (np.zeros((2, 3)), np.zeros((2, 4))),
                                     (np.zeros((2, 3)), np.zeros((3, 3))), (np.zeros(3), np.zeros(3))])
def test_calibration_problems_refuses_measurements_of_the_wrong_shape(q, pose):
    robot = jaxik.Manipulator.paper()
    with pytest.raises(ValueError, match=r"calibration_problems: q must have shape \(N, 3\)"):
        jaxik.calibration_problems(robot, _calibration(robot), q, pose)


def test_calibration_problems_refuses_what_is_not_a_calibration():
    robot = jaxik.Manipulator.paper()
    with pytest.raises(ValueError, match="calibration_problems: takes the nominal Manipulator"):
        jaxik.calibration_problems(robot, robot, np.zeros((1, 3)), np.zeros((1, 3)))
