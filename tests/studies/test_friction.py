"""The friction study (issue 20): which law keeps its tracking on a plant with joint friction.

The double pendulum with the study's default friction (``fv = 0.5 D_ii``, ``fc = D_ii`` per joint,
``D_ii`` the inertia each joint moves at home), 5 periods of 2 s of the periodic reference.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from casadi_manip.model.robot import Robot
from casadi_manip.studies.friction import friction_robots, friction_study, friction_table, main

PENDULUM = Path(__file__).parents[1] / "data" / "robots" / "double_pendulum.urdf"
COMPUTED_TORQUE = ("feedback_linearization", "slotine_li", "momentum_observer")
ADAPTIVE = ("slotine_li_parameters", "composite")


@pytest.fixture(scope="module")
def robot():
    return Robot.from_urdf(PENDULUM)


@pytest.fixture(scope="module")
def study(robot):
    return friction_study(robot, laws=COMPUTED_TORQUE + ADAPTIVE)


def test_the_plant_has_the_stated_friction(robot):
    models = friction_robots(robot, viscous=0.5, coulomb=1.0)
    d = np.diag(robot.mass_matrix(robot.q_home))
    joint = models["plant"].inertial_parameters()[robot.n_params :].reshape(2, 4)
    np.testing.assert_allclose(joint[:, :3], np.column_stack([0.5 * d, d, 0 * d]), rtol=1e-15)
    for name in ("nominal", "zero"):  # the same inertia, no friction
        np.testing.assert_allclose(
            models[name].mass_matrix([0.3, -0.2]), robot.mass_matrix([0.3, -0.2]), rtol=1e-14
        )
        assert not np.any(models[name].joint_torque([1.0, -2.0]))


def test_compensation_removes_the_friction_error_of_the_computed_torque_laws(study):
    """With the true friction in their model the laws track to the integration error; without it
    the friction costs them at least 1 mrad RMS.  Measured: 24 mrad (feedback linearization), 19
    (Slotine-Li), 3.9 (the observer, which takes the friction for a wrench) against 4e-9 rad."""
    for name in COMPUTED_TORQUE:
        runs = study["runs"][name]
        assert runs["nominal"]["rms"] >= 1e-3, name
        assert runs["compensated"]["rms"] <= 1e-3 * runs["nominal"]["rms"], name


def test_adaptation_from_zero_friction_lowers_the_error_period_by_period(study):
    """Starting from zero friction, the parameter-adaptive laws learn it: their error falls from
    the second period on, and the composite law's by a quarter at least over the five (measured
    2.09 to 1.44 mrad); with no joint model their error grows instead (1.0 to 1.3 mrad)."""
    for name in ADAPTIVE:
        per = np.array(study["runs"][name]["adaptive"]["per_period"])
        assert np.all(np.diff(per[1:]) < 0), (name, per)
        assert per[-1] < per[0], (name, per)
        assert per[-1] < study["runs"][name]["nominal"]["per_period"][-1], name
    composite = study["runs"]["composite"]["adaptive"]["per_period"]
    assert composite[-1] <= 0.75 * composite[0]


def test_the_table_has_a_row_per_law(study):
    table = friction_table(study).splitlines()
    assert len(table) == 2 + len(COMPUTED_TORQUE + ADAPTIVE)
    assert table[2].startswith("| `feedback_linearization` | 24.") and table[2].endswith("| — |")


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"viscous": -1.0}, "viscous must be >= 0"),
        ({"coulomb": float("nan")}, "coulomb must be finite"),
        ({"dt": 0.003}, "dt must divide period"),
        ({"periods": 0}, "periods must be an integer >= 1"),
        ({"laws": ["slotine"]}, "laws must be one of"),
        ({"laws": "composite"}, "laws must be a sequence of controller names"),
        ({"laws": 5}, "laws must be a sequence of controller names"),
    ],
)
def test_bad_options_are_refused(robot, options, match):
    with pytest.raises(ValueError, match=match):
        friction_study(robot, **options)


def test_bad_robot_and_command_line(tmp_path, capsys):
    with pytest.raises(ValueError, match="robot must be a Robot"):
        friction_study("double_pendulum.urdf")
    with pytest.raises(SystemExit) as exit_info:
        main([str(tmp_path / "missing.urdf")])
    assert exit_info.value.code == 2
    assert "error:" in capsys.readouterr().err
