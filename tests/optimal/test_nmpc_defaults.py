"""The NMPC's adaptive estimator takes the default Gamma of the law it builds, ``adaptive``.

For a robot without ``controller_defaults`` that Gamma is derived from the robot
(``control.defaults``), not the generic ``0.01 I``; the paper's robot keeps Eq. 65.
"""

from __future__ import annotations

import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.control import make_controller
from casadi_manip.optimal import ADAPTIVE_GAMMA_FACTOR, adaptive_gamma
from casadi_manip.paper.scenario import GAMMA_EQ65


@pytest.mark.parametrize("robot", ["arm", "paper"])
def test_adaptive_gamma_is_the_adaptive_law_s_default_times_the_factor(robot):
    if robot == "arm":
        rows = [{"a": 0.5, "alpha": 0.0, "d": 0.0}, {"a": 0.4, "alpha": 0.0, "d": 0.0}]
        model = cm.Robot.from_dh(rows, masses=[1.0, 1.0], gravity=(0, -9.81, 0))
    else:
        model = cm.MobileManipulator()
    law = make_controller("adaptive", model).gains["Gamma"]
    np.testing.assert_allclose(adaptive_gamma(model), ADAPTIVE_GAMMA_FACTOR * law, rtol=1e-14, atol=0)
    if robot == "arm":  # derived from the arm: not the generic 0.01 I
        assert not np.allclose(law, 0.01 * np.eye(6))
    else:
        np.testing.assert_allclose(law, np.diag(GAMMA_EQ65), rtol=0, atol=0)
