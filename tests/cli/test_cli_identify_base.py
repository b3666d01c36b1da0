"""``casadi-manip identify --base``: a wheeled robot identified from a CSV of its wheels and arm.

The recordings are Pinocchio's (``tests/analysis/test_identify_wheeled.py``: an exciting
trajectory, jittered timestamps, noise): the TurtleBot3 Burger's vendor URDF on a differential
drive, and a mecanum cart with an arm joint written here (four wheel torque columns folded onto
the three independent wheels, ``u = Br tau``).  The base parameters the command writes lie
within five standard deviations of the truth's; ``identified.urdf`` loads back on the same
base with the identified parameters; a base pose in the CSV is ignored.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
import tomllib

import casadi_manip as cm
from casadi_manip.analysis.identification import base_parameters
from casadi_manip.cli import main
from casadi_manip.model.wheeled import WheeledRobot
from tests.analysis.test_identify_wheeled import BURGER, BURGER_DRIVE, PinocchioDynamics, _record
from tests.cli.test_cli_base import DRIVE, SIZES

pytest.importorskip("pinocchio")

BURGER_OPTIONS = [*DRIVE, *SIZES]  # the TurtleBot3's differential drive


def _wheel(name: str, x: float, y: float) -> str:
    return (
        f'<link name="{name}_link"><inertial><mass value="0.8"/><inertia ixx="0.012" iyy="0.02" izz="0.012" '
        f'ixy="0" ixz="0" iyz="0"/></inertial></link>'
        f'<joint name="{name}" type="continuous"><parent link="chassis"/><child link="{name}_link"/>'
        f'<origin xyz="{x} {y} 0.1"/><axis xyz="0 1 0"/></joint>'
    )


MECANUM_CART = (
    '<robot name="mecanum_cart"><link name="chassis"><inertial><origin xyz="0.02 0 0.1"/><mass value="20"/>'
    '<inertia ixx="1.0" iyy="1.2" izz="1.5" ixy="0" ixz="0" iyz="0"/></inertial></link>'
    + "".join(
        _wheel(n, x, y)
        for n, x, y in (("fl", 0.3, 0.25), ("fr", 0.3, -0.25), ("rl", -0.3, 0.25), ("rr", -0.3, -0.25))
    )
    + '<link name="link_1"><inertial><origin xyz="0.1 0.02 0.1"/><mass value="2"/>'
    '<inertia ixx="0.02" iyy="0.03" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>'
    '<joint name="arm_1" type="revolute"><parent link="chassis"/><child link="link_1"/>'
    '<origin xyz="0.1 0 0.3"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="50" velocity="2"/></joint>'
    "</robot>"
)
MECANUM = cm.Omnidirectional(wheels=("fl", "fr", "rl", "rr"), radius=0.1, half_length=0.3, half_width=0.25)
MECANUM_OPTIONS = [
    "--base",
    "omni",
    "--wheels",
    "fl",
    "fr",
    "rl",
    "rr",
    "--wheel-radius",
    "0.1",
    "--half-length",
    "0.3",
    "--half-width",
    "0.25",
]


def _write_csv(path: Path, wr: WheeledRobot, t, theta, tau, extra: dict | None = None) -> None:
    """The columns ``t``, ``q_<joint>`` of every wheel and arm joint (a dependent wheel's angle
    from the rolling), ``tau_<joint>`` and ``extra``."""
    q = np.array([wr.reduced.joint_positions(th) for th in theta])
    names = wr.actuated_names
    columns = {"t": t}
    columns |= {f"q_{n}": q[:, wr.joint_names.index(n)] for n in names}
    columns |= {f"tau_{n}": tau[:, k] for k, n in enumerate(names)}
    columns |= extra or {}
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(columns)
        writer.writerows(np.column_stack(list(columns.values())).tolist())


def _identify(
    tmp_path: Path, urdf: Path, options, wr, dyn, extra=None, name="out"
) -> tuple[Path, np.ndarray]:
    t, theta, _, tau, _ = _record(wr, dyn, 10.0, seed=5)
    data = tmp_path / f"{name}.csv"
    _write_csv(data, wr, t, theta, tau, None if extra is None else extra(t))
    out = tmp_path / name
    assert main(["identify", "--robot", str(urdf), *options, "--data", str(data), "--out", str(out)]) == 0
    tables = tomllib.loads((out / "base_parameters.toml").read_text())
    beta = np.array(list(tables["base_parameters"].values()))
    std = np.array(list(tables["base_parameters_std"].values()))
    base = base_parameters(wr)
    z = (beta - base.K @ wr.robot.inertial_parameters()) / std
    assert beta.size == base.rank and np.all(np.abs(z) <= 5.0), np.round(z, 2)
    return out, beta


@pytest.fixture(scope="module")
def burger():
    wr = WheeledRobot.from_urdf(BURGER, BURGER_DRIVE)
    return wr, PinocchioDynamics(wr, BURGER)


def test_identify_the_turtlebot3_from_its_wheels(burger, tmp_path, capsys):
    wr, dyn = burger
    out, beta = _identify(tmp_path, BURGER, BURGER_OPTIONS, wr, dyn)
    printed = capsys.readouterr().out
    assert "held-out RMS torque error per joint" in printed
    report = (out / "report.md").read_text()
    assert "- base: DifferentialDrive on the wheels wheel_left_joint, wheel_right_joint;" in report
    # identified.urdf loads back on the same base, with the parameters of identified.toml
    again = WheeledRobot.from_urdf(out / "identified.urdf", BURGER_DRIVE)
    p = again.robot.parameters_from_toml(out / "identified.toml")
    np.testing.assert_allclose(again.robot.inertial_parameters(), p, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(base_parameters(again).K @ p, beta, rtol=1e-6, atol=1e-9)


def test_a_base_pose_in_the_recording_is_ignored(burger, tmp_path):
    """Columns of the base's pose (odometry) change nothing: the same base parameters."""
    wr, dyn = burger
    _, plain = _identify(tmp_path, BURGER, BURGER_OPTIONS, wr, dyn, name="plain")
    pose = {"q_root_x": lambda t: np.sin(t), "q_root_y": np.cos, "q_root_yaw": lambda t: 0.3 * t}
    _, posed = _identify(
        tmp_path,
        BURGER,
        BURGER_OPTIONS,
        wr,
        dyn,
        extra=lambda t: {k: f(t) for k, f in pose.items()},
        name="posed",
    )
    np.testing.assert_array_equal(posed, plain)


def test_identify_a_mecanum_cart_from_its_four_wheel_torques(tmp_path):
    urdf = tmp_path / "mecanum_cart.urdf"
    urdf.write_text(MECANUM_CART)
    wr = WheeledRobot.from_urdf(urdf, MECANUM)
    assert wr.reduced.joint_names == ("fl", "fr", "rl", "arm_1")
    out, _ = _identify(tmp_path, urdf, MECANUM_OPTIONS, wr, PinocchioDynamics(wr, urdf))
    assert (out / "identified.urdf").is_file()


def test_a_recording_without_a_wheel_is_refused(burger, tmp_path, capsys):
    wr, dyn = burger
    t, theta, _, tau, _ = _record(wr, dyn, 1.0, seed=5)
    data = tmp_path / "rec.csv"
    _write_csv(data, wr, t, theta, tau)
    text = data.read_text().splitlines()
    header = text[0].split(",")
    keep = [i for i, n in enumerate(header) if "wheel_right" not in n]
    data.write_text("\n".join(",".join(line.split(",")[i] for i in keep) for line in text) + "\n")
    argv = [
        "identify",
        "--robot",
        str(BURGER),
        *BURGER_OPTIONS,
        "--data",
        str(data),
        "--out",
        str(tmp_path / "o"),
    ]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "no positions of the robot's joint(s) ['wheel_right_joint']" in err, err
    assert not (tmp_path / "o").exists()
