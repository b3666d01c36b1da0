"""Controllability of wheeled bases (``casadi_manip.analysis.wheeled``) against closed forms.

A differential drive at rest: its linearization misses exactly the sideways direction of the
chassis, ``(-sin yaw, cos yaw)``, so its linear rank is ``n - 1``; the drift-free kinematics
``qdot = G nu`` reach every pose at depth 2, the bracket of the two wheels' fields being the
sideways direction ``(r^2 / w) (sin yaw, -cos yaw, 0)``; the dynamics with drift are accessible.
Four mecanum wheels are holonomic: every test is full at once (kinematic depth 1).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import null_space

import casadi_manip as cm
from casadi_manip.analysis.controllability import controllability_matrix
from casadi_manip.analysis.wheeled import wheeled_controllability
from casadi_manip.model.tree import Body
from tests.model.test_wheeled import DRIVE, MECANUM, R, W, diff_drive_robot, mecanum_robot

YAW = 0.7


@pytest.fixture(scope="module")
def drive():
    return cm.WheeledRobot(diff_drive_robot(wheel_mass=1.5), DRIVE)


def _q0(model):
    q0 = model.robot.q_home.copy()
    q0[2], q0[-1] = YAW, -0.5
    return q0


def test_a_differential_drive_is_not_linearly_controllable_but_accessible(drive):
    res = wheeled_controllability(drive, _q0(drive))
    assert res.kept == ("root_x", "root_y", "root_yaw", "arm_1", "arm_2")  # the wheel angles unused
    n = len(res.states)
    assert (res.linear.rank, res.linear.n_states) == (n - 1, n)
    # the direction no input reaches: sideways, x and y only
    C = controllability_matrix(res.A, res.B)
    missing = null_space(C.T, rcond=1e-9)
    assert missing.shape[1] == 1
    np.testing.assert_allclose(
        np.abs(missing[:, 0]), np.abs([-np.sin(YAW), np.cos(YAW), *[0.0] * (n - 2)]), atol=1e-9
    )
    assert (res.kinematic.rank, res.kinematic.depth, res.kinematic.n_states) == (5, 2, 5)
    k = res.kinematic.basis.index("[g1,g2]")
    bracket = res.kinematic.values[:, k]
    np.testing.assert_allclose(
        bracket, R * R / W * np.array([np.sin(YAW), -np.cos(YAW), 0, 0, 0]), atol=1e-13
    )
    assert res.dynamic.full and res.dynamic.n_states == n
    d = res.as_dict()
    assert (d["rank"], d["lie_rank"], d["kinematic_lie_rank"]) == (n - 1, n, 5)


def test_mecanum_wheels_are_holonomic():
    omni = cm.WheeledRobot(mecanum_robot(), MECANUM)
    res = wheeled_controllability(omni, _q0(omni))
    n = len(res.states)
    assert res.linear.rank == n
    assert (res.kinematic.rank, res.kinematic.depth) == (5, 1)
    assert res.dynamic.full


def test_a_wheel_whose_angle_matters_stays_in_the_state():
    """An unbalanced wheel (a lump off its axle): the dynamics depend on its angle, so it is kept
    in the state; the balanced right wheel's angle is left out, so nothing ties the left one to the
    yaw and the kinematic rank is still full."""
    robot = diff_drive_robot(wheel_mass=1.5)
    bodies = list(robot.bodies)
    i = robot.joint_names.index("wheel_l")
    bodies[i] = Body(bodies[i].name, 1.5, (0.05, 0.0, 0.0), np.diag([0.01, 0.02, 0.01]))
    model = cm.WheeledRobot(cm.Robot(robot.name, robot.joints, bodies), DRIVE)
    res = wheeled_controllability(model, _q0(model))
    assert "wheel_l" in res.kept and "wheel_r" not in res.kept
    assert res.kinematic.rank == res.kinematic.n_states  # wheel_l's angle moves with x, y, yaw
    assert res.dynamic.rank >= res.linear.rank


def test_bad_inputs(drive):
    with pytest.raises(ValueError, match="WheeledRobot"):
        wheeled_controllability(drive.robot, np.zeros(drive.n_q))
    with pytest.raises(ValueError, match="q0"):
        wheeled_controllability(drive, np.zeros(3))
    with pytest.raises(ValueError, match="nu0"):
        wheeled_controllability(drive, _q0(drive), np.full(drive.n_nu, np.nan))
