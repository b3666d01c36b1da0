"""The recoil Monte Carlo from a differential-drive base: the whole-body law holds the tool at
the aim with the base and the arm while the shots push along the barrel.

On the nominal plant the aim holds exactly until the first shot; the recoil knocks the tool by
millimetres; a drawn plant (bodies scaled) sags before the shot, as the law compensates a
gravity it does not feel; the compiled rollout equals the interpreted one; the command line
runs it on a URDF with wheels and an arm.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.cli import main
from casadi_manip.model.tree import Tool, transform
from casadi_manip.studies.firing import RecoilDistribution
from casadi_manip.studies.montecarlo import MonteCarlo
from tests.model.test_wheeled import AXLE_X, DRIVE, diff_drive_robot

TWO_SHOTS = RecoilDistribution(n_shots=2)


@pytest.fixture(scope="module")
def study():
    r = diff_drive_robot(wheel_mass=1.5, axle_x=AXLE_X)
    r = cm.Robot(r.name, r.joints, r.bodies, Tool("tip", len(r.joints) - 1, transform(p=(0.4, 0.0, 0.0))))
    model = cm.WheeledRobot(r, DRIVE)
    q_aim = model.robot.q_home.copy()
    q_aim[-1] = -0.5
    return MonteCarlo(robot=model, distribution=TWO_SHOTS, q_aim=q_aim)


def test_the_whole_body_law_holds_the_aim_until_the_shot_and_the_recoil_knocks_it(study):
    assert study.controllers == ("whole_body",)
    S = TWO_SHOTS.n_shots
    P, _ = study.draw(2, seed=3)
    nominal = P[:, 0].copy()
    nominal[3 * S :] = study.rigid.inertial_parameters()[: study.rigid.n_body_params]
    rollout, X0 = study.compiled()["whole_body"], study.initial_state("whole_body")
    first = round(P[0, 0] / study.dt)
    E = np.array(rollout(X0, nominal))
    assert np.abs(E[:, : first - 1]).max() < 1e-9
    assert E[0].max() > 1.0  # mm: the recoil moves the tool
    drawn = np.array(rollout(X0, P[:, 0]))
    assert drawn[0, first - 2] > 1e-4  # the drawn plant sags before the shot (mm)
    interpreted = np.array(study.rollout("whole_body")(X0, P[:, 0]))
    np.testing.assert_allclose(drawn, interpreted, rtol=1e-9, atol=1e-9)


def test_joint_space_laws_are_refused_on_a_wheeled_base(study):
    with pytest.raises(ValueError, match=r"unknown controller\(s\) \['impedance'\] on a wheeled base"):
        MonteCarlo(robot=study.robot, distribution=TWO_SHOTS, controllers=("impedance",))


CART = """<robot name="cart">
  <link name="chassis"><inertial><origin xyz="0 0 0.1"/><mass value="20"/>
    <inertia ixx="1.0" iyy="1.2" izz="1.5" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="wheel_l_link"><inertial><mass value="1.5"/>
    <inertia ixx="0.01" iyy="0.02" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="wheel_r_link"><inertial><mass value="1.5"/>
    <inertia ixx="0.01" iyy="0.02" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="link_1"><inertial><origin xyz="0 0.02 0.1"/><mass value="2"/>
    <inertia ixx="0.02" iyy="0.02" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="link_2"><inertial><origin xyz="0.2 0 0"/><mass value="1"/>
    <inertia ixx="0.005" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="muzzle"/>
  <joint name="wheel_l" type="continuous"><parent link="chassis"/><child link="wheel_l_link"/>
    <origin xyz="-0.15 0.25 0.1"/><axis xyz="0 1 0"/></joint>
  <joint name="wheel_r" type="continuous"><parent link="chassis"/><child link="wheel_r_link"/>
    <origin xyz="-0.15 -0.25 0.1"/><axis xyz="0 1 0"/></joint>
  <joint name="arm_1" type="revolute"><parent link="chassis"/><child link="link_1"/>
    <origin xyz="0.1 0 0.3"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="50" velocity="2"/></joint>
  <joint name="arm_2" type="revolute"><parent link="link_1"/><child link="link_2"/>
    <origin xyz="0 0 0.2"/><axis xyz="0 1 0"/><limit lower="-2" upper="0" effort="50" velocity="2"/></joint>
  <joint name="muzzle_joint" type="fixed"><parent link="link_2"/><child link="muzzle"/>
    <origin xyz="0.4 0 0" rpy="0 1.5707963267948966 0"/></joint>
</robot>"""

#: The options of CART's differential drive.
CART_BASE = [
    "--base",
    "diff-drive",
    "--wheels",
    "wheel_l",
    "wheel_r",
    "--wheel-radius",
    "0.1",
    "--track",
    "0.5",
]


def test_the_command_line_runs_it_from_a_urdf(tmp_path, capsys):
    urdf = tmp_path / "cart.urdf"
    urdf.write_text(CART)
    argv = ["montecarlo", "--robot", str(urdf), "--tool", "muzzle", *CART_BASE, "--runs", "4", "--out"]
    assert main([*argv, str(tmp_path / "mc")]) == 0
    summary = json.loads((tmp_path / "mc" / "summary.json").read_text())
    row = summary["controllers"]["whole_body"]
    assert row["ee_error_mm_p95"] > 0.1  # the barrel along the arm: the recoil pushes the tool back
    capsys.readouterr()
    gains = tmp_path / "gains.toml"
    gains.write_text("[whole_body]\n")
    assert main([*argv, str(tmp_path / "mc2"), "--gains", str(gains)]) == 2
    assert "--gains: the whole-body law of a wheeled --base" in capsys.readouterr().err
    assert not (tmp_path / "mc2").exists()
