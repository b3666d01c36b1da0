"""The deployment bundle of a robot of two tools (gh-19): 12 wrench entries in C.

One bundle, built with one ``make`` (the example, the timing program and the allocation
check): it compiles with the strict flags (``-Wall -Wextra -Werror``), its example follows the
interpreted closed loop of the adaptive law under a constant wrench on each tool (the 12
entries of ``F_hat`` included, their CSV columns named per tool), allocates nothing in a step,
and its header says the order of the tools.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess

import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.cli import main
from casadi_manip.codegen.bundle import C_NAME, bundle_closed_loop, write_bundle

pytestmark = pytest.mark.skipif(shutil.which(os.environ.get("CC", "cc")) is None, reason="no C compiler")

#: Two 2-joint arms on a fixed torso; the tools are links fixed to each arm's last link.
URDF = """<robot name="two_arms">
  <link name="torso"/>
  {arms}
</robot>"""
ARM = """
  <joint name="{s}_shoulder" type="revolute">
    <parent link="torso"/> <child link="{s}_upper"/> <origin xyz="0 {y} 0.3"/> <axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="50" velocity="3"/>
  </joint>
  <link name="{s}_upper">
    <inertial> <origin xyz="0.2 0 0"/> <mass value="1.5"/>
      <inertia ixx="0.004" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/> </inertial>
  </link>
  <joint name="{s}_elbow" type="revolute">
    <parent link="{s}_upper"/> <child link="{s}_fore"/> <origin xyz="0.4 0 0"/> <axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="30" velocity="3"/>
  </joint>
  <link name="{s}_fore">
    <inertial> <origin xyz="0.15 0 0"/> <mass value="0.8"/>
      <inertia ixx="0.002" iyy="0.008" izz="0.008" ixy="0" ixz="0" iyz="0"/> </inertial>
  </link>
  <joint name="{s}_hand_joint" type="fixed">
    <parent link="{s}_fore"/> <child link="{s}_gripper"/> <origin xyz="0.3 0 0.02"/>
  </joint>
  <link name="{s}_gripper"/>"""
TOOLS = ["left_gripper", "right_gripper"]
WRENCH = np.array([1.0, -2.0, 3.0, 0.1, 0.2, -0.1, -1.5, 2.5, -3.0, 0.0, 0.1, 0.2])


def two_arms() -> cm.Robot:
    arms = ARM.format(s="left", y=0.25) + ARM.format(s="right", y=-0.25)
    return cm.Robot.from_urdf(URDF.format(arms=arms), tool=TOOLS)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    robot = two_arms()
    out = tmp_path_factory.mktemp("two_tools")
    b = write_bundle(out, robot, "adaptive", dt=0.01, t_final=0.5, wrench=WRENCH)
    proc = subprocess.run(
        ["make", "-C", str(out), "example", "timing", "check"], capture_output=True, text=True, check=False
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "warning" not in proc.stderr.lower(), proc.stderr
    assert "heap allocations in 1000 steps: 0" in proc.stdout
    return b, robot


def test_bundle_example_matches_the_interpreted_loop_with_12_wrench_entries(built):
    b, robot = built
    csv = subprocess.run([str(b.folder / "example")], check=True, capture_output=True, text=True).stdout
    header, *rows = csv.strip().splitlines()
    n = robot.n_dof
    labels = header.split(",")[1 + 3 * n :]
    assert labels == [f"{c}_hat_{tool}" for tool in TOOLS for c in ("Fx", "Fy", "Fz", "Mx", "My", "Mz")]
    table = np.array([[float(v) for v in r.split(",")] for r in rows])
    assert table.shape == (b.n_steps + 1, 1 + 3 * n + 12)
    _, loop = bundle_closed_loop(robot, "adaptive", wrench=WRENCH)
    res = loop.run(robot.q_home, np.zeros(n), method="rk4", dt=b.dt, t_final=b.n_steps * b.dt)
    ours = np.column_stack([res.t, res.q, res.qd, res.tau, res.F_hat])
    assert np.abs(table - ours).max() <= 1e-9
    assert np.abs(table[-1, 1 + 3 * n :]).max() > 0.1  # the estimate moved from F_hat(0) = 0


def test_bundle_timing_runs_with_the_12_entry_estimate(built):
    b, _ = built
    assert re.search(r"\bF_hat\[12\];", (b.folder / "timing.c").read_text())  # the controller writes 12
    out = subprocess.run([str(b.folder / "timing"), "50"], check=True, capture_output=True, text=True).stdout
    assert "median" in out


def test_bundle_header_says_the_tools_and_their_sizes(built):
    b, _ = built
    header = (b.folder / f"{C_NAME}.h").read_text()
    assert re.search(
        r'Tools \(2; the wrenches F and F_hat stack 6 entries per tool.*\n \*\s+"left_gripper", "right_gripper"',
        header,
    )
    assert (
        '6 rows (vx, vy, vz, wx, wy, wz) per tool, the tools in the order "left_gripper", "right_gripper"'
        in " ".join(line.strip(" *") for line in header.splitlines())
    )
    assert re.search(r"arg\[3\]\s+F\s+12x1", header)  # inverse_dynamics(q, qd, qdd, F, p)
    assert re.search(r"res\[0\]\s+J\s+12x4", header)
    assert re.search(r"res\[0\]\s+position\s+6x1", header)


def test_codegen_command_takes_several_tools(tmp_path, capsys):
    urdf = tmp_path / "two_arms.urdf"
    urdf.write_text(URDF.format(arms=ARM.format(s="left", y=0.25) + ARM.format(s="right", y=-0.25)))
    out = tmp_path / "bundle"
    argv = ["codegen", "--robot", str(urdf), "--tool", *TOOLS, "--out", str(out), "--dt", "0.05"]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "tools left_gripper, right_gripper: the wrenches F and F_hat stack 6 entries per tool" in printed
    assert "#define N_F 12" in (out / "control_loop.c").read_text()  # the wrench the controller is told
    duplicated = ["codegen", "--robot", str(urdf), "--tool", "left_gripper", "left_gripper"]
    assert main([*duplicated, "--out", str(tmp_path / "again")]) == 2
    assert "--robot --tool: tool names the link(s) 'left_gripper' more than once" in capsys.readouterr().err
