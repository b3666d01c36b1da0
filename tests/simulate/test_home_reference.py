"""The default reference ``home_reference`` stays within every joint's limits: its swing is
bounded per joint to a quarter of the range (``HOME_SWING_FRACTION``) and to the room from
``q_home`` to the limit it swings towards."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.simulate.signals import HOME_SWING_FRACTION, home_reference, home_swing

DATA = Path(__file__).parents[1] / "data" / "robots"


@pytest.fixture(scope="module")
def panda():
    return cm.Robot.from_urdf(DATA / "panda.urdf")


def swept(robot, ref, period=1.0, n=201):
    return np.array([np.asarray(ref(t)[0]).ravel() for t in np.linspace(0.0, period, n)])


@pytest.mark.parametrize("amplitude", [0.1, -0.1, 2.0])
def test_the_panda_reference_stays_within_its_limits(panda, amplitude):
    """The finger's range is 0 to 0.04 m: a swing of 0.1 m (before) left it at 0.12 m."""
    q = swept(panda, home_reference(panda, amplitude=amplitude))
    assert np.all(q >= panda.lower - 1e-15) and np.all(q <= panda.upper + 1e-15)
    finger = panda.joint_names.index("panda_finger_joint1")
    span = panda.upper - panda.lower
    reach = q.max(axis=0) - q.min(axis=0)
    assert reach[finger] == pytest.approx(min(abs(amplitude), HOME_SWING_FRACTION * 0.04), rel=1e-12)
    assert np.all(reach <= HOME_SWING_FRACTION * span + 1e-12)


def test_joints_with_room_swing_the_amplitude(panda):
    ur5 = cm.Robot.from_urdf(DATA / "ur5_robot.urdf")  # ranges of 2 pi and more
    np.testing.assert_array_equal(home_swing(ur5), np.full(6, 0.1))
    np.testing.assert_array_equal(home_swing(cm.MobileManipulator(), -0.2), np.full(4, -0.2))  # no limits
    swing = home_swing(panda)
    assert swing[panda.joint_names.index("panda_finger_joint1")] == pytest.approx(0.01, rel=1e-12)
    assert np.count_nonzero(swing == 0.1) == panda.n_dof - 1


def test_bad_amplitude_is_refused(panda):
    with pytest.raises(ValueError, match="amplitude must be finite"):
        home_reference(panda, amplitude=np.inf)
