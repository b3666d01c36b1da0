"""``casadi-manip optimize`` with the robot's own limits (issue 19): ``--velocity-limit``,
``--acceleration-limit`` and their scales, ``--substeps``, the per-joint summary, and hints that
name only options that exist and that were not given.

Measured on 2 cores: each solve here (the paper's robot or a one-joint lift, N <= 10, at most a few
IPOPT iterations) takes under 2 s; the refusals take no solve at all.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import re
import sys

import numpy as np
import pytest

from casadi_manip.cli.main import build_parser, main
from casadi_manip.optimal import point_to_point
from casadi_manip.optimal.point_to_point import PointToPointResult

ptp = sys.modules["casadi_manip.optimal.point_to_point"]
#: No solve here runs against the clock (tests/conftest.py): the limits are iterations.
pytestmark = pytest.mark.usefixtures("no_wall_clock")
#: IPOPT's iterates stay within the bounds of the variables up to its bound_relax_factor (1e-8).
RATE_TOL = 1e-6
#: A one-joint lift: 0.5 kg on a vertical slider, effort 20 N, velocity 1 m/s, acceleration 4 m/s^2.
LIFT = """<?xml version="1.0"?>
<robot name="lift" xmlns:drake="http://drake.mit.edu">
  <link name="base"/>
  <link name="carriage"><inertial><mass value="0.5"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <joint name="{name}" type="prismatic"><parent link="base"/><child link="carriage"/><axis xyz="0 0 1"/>
    <limit lower="0" upper="0.5" effort="20" velocity="1" drake:acceleration="4"/></joint>
</robot>
"""


def _cli(argv, capsys):
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own exit
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def options() -> set[str]:
    """Every option string of ``casadi-manip optimize``, from its parser."""
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return set(sub.choices["optimize"]._option_string_actions)


def _named(text: str) -> set[str]:
    """The command-line options a message names."""
    return set(re.findall(r"(?<![\w-])--[A-Za-z][A-Za-z-]*", text))


@pytest.fixture
def no_solve(monkeypatch):
    """Fail the test if the problem is built."""

    def boom(*args, **kwargs):
        raise AssertionError("the problem was built: the refusal must come before any work")

    monkeypatch.setattr(ptp, "rk4_interval", boom)


@pytest.fixture
def lift(tmp_path):
    path = tmp_path / "lift.urdf"
    path.write_text(LIFT.format(name="lift"))
    return path


# ------------------------------------------------------------------ --substeps
def test_substeps_changes_the_problem(tmp_path, capsys):  # gh-19
    argv = ["optimize", "--N", "10", "--max-iter", "1"]
    code, _, err = _cli([*argv, "--out", str(tmp_path / "five"), "--substeps", "5"], capsys)
    assert code == 1 and "building N=10 intervals x 5 RK4 substeps" in err
    five = json.loads((tmp_path / "five" / "result.json").read_text())
    code, _, err = _cli([*argv, "--out", str(tmp_path / "default")], capsys)
    default = json.loads((tmp_path / "default" / "result.json").read_text())
    assert five["substeps"] == 5 and default["substeps"] == 2 and "x 2 RK4 substeps" in err
    # the same first step of IPOPT from the same guess, on another integration of the dynamics
    assert not np.allclose(five["q"], default["q"], rtol=0, atol=1e-9)


@pytest.mark.parametrize(
    "argv,message",
    [
        (["--substeps", "0"], "--substeps"),
        (["--substeps", "2.5"], "--substeps"),
        (["--velocity-limit", "0"], "--velocity-limit must be positive numbers (inf for no limit)"),
        (["--velocity-limit", "nan"], "--velocity-limit must be positive numbers"),
        (["--velocity-limit", "fast"], "--velocity-limit must be numbers (inf for no limit)"),
        (["--velocity-limit", "1", "2"], "--velocity-limit must be 1 number (every joint) or 4 numbers"),
        (["--acceleration-limit", "-1"], "--acceleration-limit must be positive numbers"),
        (["--velocity-scale", "0"], "--velocity-scale"),
        (["--acceleration-scale", "inf"], "--acceleration-scale"),
        (
            ["--velocity-limit", "0.1", "--objective", "min_effort", "--duration", "0.5"],
            (
                "moving joint th1 by 0.9 rad from rest to rest takes at least 9 s within its velocity limit "
                "0.1 rad/s (velocity_limit, --velocity-limit), not less than the duration T = 0.5 s (T, --duration)"
            ),
        ),
    ],
)
def test_bad_limits_exit_2_naming_the_option(tmp_path, capsys, no_solve, argv, message):  # gh-19
    out = tmp_path / "opt"
    code, _, err = _cli(["optimize", "--out", str(out), *argv], capsys)
    assert code == 2 and message in err and "Traceback" not in err, err
    assert not out.exists()


# ------------------------------------------------------------------ the limits of the command line
def test_velocity_limit_applies_to_every_joint(tmp_path, capsys):  # gh-19
    out = tmp_path / "opt"
    code, stdout, _ = _cli(["optimize", "--out", str(out), "--N", "8", "--velocity-limit", "5"], capsys)
    assert code == 0, stdout
    data = json.loads((out / "result.json").read_text())
    assert data["velocity_limit"] == [5.0] * 4 and data["acceleration_limit"] == [None] * 4
    assert np.abs(data["qd"]).max() <= 5.0 * (1 + RATE_TOL)
    assert [j["velocity_limit"] for j in data["joints"]] == [5.0] * 4


def test_scales_multiply_the_urdf_limits_and_inf_removes_one(tmp_path, capsys, lift):  # gh-19
    base = ["optimize", "--robot", str(lift), "--start", "0.1", "--goal", "0.3", "--N", "8"]
    code, _, err = _cli(
        [*base, "--out", str(tmp_path / "a"), "--velocity-scale", "0.5", "--acceleration-scale", "0.5"],
        capsys,
    )
    assert code == 0, err
    data = json.loads((tmp_path / "a" / "result.json").read_text())
    assert data["velocity_limit"] == [0.5] and data["acceleration_limit"] == [2.0]
    assert np.abs(data["qd"]).max() <= 0.5 * (1 + RATE_TOL)
    assert data["joints"][0]["peak_qdd"] <= 2.0 * (1 + 1e-5)
    code, _, err = _cli([*base, "--out", str(tmp_path / "b"), "--acceleration-limit", "inf"], capsys)
    assert code == 0, err
    data = json.loads((tmp_path / "b" / "result.json").read_text())
    assert data["velocity_limit"] == [1.0] and data["acceleration_limit"] == [None]
    assert data["joints"][0]["peak_qdd"] > 4.0  # 20 N on 0.5 kg, no longer held to 4 m/s^2


# ------------------------------------------------------------------ the per-joint summary
def test_summary_lists_every_joint_on_stdout_and_in_the_files(tmp_path, capsys):  # gh-19
    out = tmp_path / "opt"
    code, stdout, _ = _cli(
        ["optimize", "--out", str(out), "--N", "8", "--torque-limit", "10", "12", "10", "11"], capsys
    )
    assert code == 0
    lines = stdout.splitlines()
    table = lines[lines.index(next(x for x in lines if x.startswith("joint "))) :]
    assert [row.split()[0] for row in table[1:]] == ["th0", "th1", "th2", "th3"]
    for row, limit in zip(table[1:], (10, 12, 10, 11), strict=True):
        peak_tau, tau_limit = row.split()[7:9]
        assert float(tau_limit) == limit and float(peak_tau) <= limit * (1 + RATE_TOL)
    rows = list(csv.DictReader(io.StringIO((out / "joints.csv").read_text())))
    data = json.loads((out / "result.json").read_text())
    assert [r["name"] for r in rows] == [j["name"] for j in data["joints"]] == data["joint_names"]
    assert [float(r["torque_limit"]) for r in rows] == [10.0, 12.0, 10.0, 11.0]
    assert [float(r["peak_tau"]) for r in rows] == [j["peak_tau"] for j in data["joints"]]


def test_joint_names_from_the_urdf_are_encoded_in_the_summary(tmp_path, capsys):  # gh-19
    name = 'sl|de "x",&#10;y'  # in the URDF's XML: a newline
    path = tmp_path / "lift.urdf"
    path.write_text(LIFT.format(name=name.replace('"', "&quot;")))
    out = tmp_path / "opt"
    code, stdout, err = _cli(
        ["optimize", "--robot", str(path), "--out", str(out), "--start", "0.1", "--goal", "0.2", "--N", "6"],
        capsys,
    )
    assert code == 0, err
    read = 'sl|de "x",\ny'
    assert 'sl|de "x",\\ny' in stdout and read not in stdout  # one line per joint on the terminal
    rows = list(csv.reader(io.StringIO((out / "joints.csv").read_text())))
    assert len(rows) == 2 and rows[1][0] == read  # quoted: read back exactly
    assert json.loads((out / "result.json").read_text())["joints"][0]["name"] == read


# ------------------------------------------------------------------ hints
@pytest.mark.parametrize(
    "argv,named,not_named",
    [
        (["--N", "10000000"], {"--N", "--hessian"}, {"--substeps"}),
        (["--N", "10000000", "--hessian", "limited-memory"], {"--N"}, {"--hessian", "--substeps"}),
        (["--N", "10", "--substeps", "1000000"], {"--N", "--substeps", "--hessian"}, set()),
        (
            ["--N", "10", "--substeps", "1000000", "--hessian", "limited-memory"],
            {"--N", "--substeps"},
            {"--hessian"},
        ),
        (["--torque-limit", "0.01"], {"--torque-limit", "--start"}, set()),
    ],
)
def test_refusals_name_only_options_that_exist_and_were_not_given(
    tmp_path, capsys, no_solve, options, argv, named, not_named
):  # gh-19: TIAGo was told to use --hessian limited-memory (given) and substeps= (no option)
    code, _, err = _cli(["optimize", "--out", str(tmp_path / "opt"), *argv], capsys)
    assert code == 2
    assert _named(err) <= options, _named(err) - options
    assert named <= _named(err) and not (not_named & _named(err)), err
    if "--hessian" in argv:
        assert "--hessian limited-memory" not in err and "L-BFGS" not in err


def _stopped(status: str, **fields) -> PointToPointResult:
    n = 4
    defaults = {
        "success": False,
        "status": status,
        "objective": "min_time",
        "cost": 1.0,
        "torque_limit": np.full(n, 10.0),
        "max_abs_torque": 10.0,
        "solve_time_s": 300.0,
        "T": 1.0,
        "t": np.linspace(0, 1, 31),
        "q": np.zeros((31, n)),
        "qd": np.zeros((31, n)),
        "tau": np.zeros((30, n)),
        "substeps": 1,
        "q_start": np.zeros(n),
        "q_goal": np.ones(n),
        "joint_bounds": np.tile([-3.0, 3.0], (n, 1)),
        "joint_names": ("a", "b", "c", "d"),
        "velocity_limit": np.full(n, np.inf),
        "acceleration_limit": np.full(n, np.inf),
        "peak_qdd": np.zeros(n),
        "joint_units": ("rad",) * n,
    }
    return PointToPointResult(**{**defaults, **fields})


STATUSES = (
    "Maximum_Iterations_Exceeded",
    "Maximum_WallTime_Exceeded",
    "Maximum_CpuTime_Exceeded",
    "Infeasible_Problem_Detected",
    "Restoration_Failed",
    "Invalid_Number_Detected",
    "Error_In_Step_Computation",
)


@pytest.mark.parametrize("status", STATUSES)
@pytest.mark.parametrize(
    "fields",
    [
        {},
        {"hessian": "limited-memory"},
        {"substeps": 3},
        {"objective": "min_effort"},
        {"velocity_limit": np.full(4, 2.0), "acceleration_limit": np.full(4, 9.0)},
        {"t": np.linspace(0, 1, 5)},
    ],
)
def test_what_a_failed_solve_suggests_exists_and_was_not_given(options, status, fields):  # gh-19
    res = _stopped(status, **fields)
    message = res.message
    assert _named(message) <= options, (_named(message) - options, message)
    if res.hessian == "limited-memory":
        assert "--hessian" not in message and "L-BFGS" not in message
    if res.substeps == 1:
        assert "--substeps" not in message
    if res.objective == "min_time":
        assert "--duration" not in message  # a fixed duration is for min_effort only
    if status == "Invalid_Number_Detected":  # a velocity limit is suggested only to joints without one
        assert ("--velocity-limit" in message) != bool(np.isfinite(res.velocity_limit).all())
    elif not np.isfinite(res.velocity_limit).any():  # no larger limits than none
        assert "--velocity" not in message
    if status == "Maximum_WallTime_Exceeded" and res.t.size == 31 and res.hessian == "exact":
        assert "--hessian limited-memory" in message and "--N" in message


def test_a_solve_that_stops_names_only_existing_options(tmp_path, capsys, options):  # gh-19
    code, _, err = _cli(
        [
            "optimize",
            "--out",
            str(tmp_path / "opt"),
            "--N",
            "10",
            "--max-iter",
            "2",
            "--hessian",
            "limited-memory",
        ],
        capsys,
    )
    assert code == 1 and "Maximum_Iterations_Exceeded" in err
    assert _named(err) <= options and "--hessian" not in err.split("error:")[1]
    assert "fewer intervals (--N)" not in err  # N = 10: nothing to gain


def test_the_python_summary_matches_the_command_line(tmp_path, capsys):  # gh-19
    res = point_to_point(
        __import__("casadi_manip").MobileManipulator("consistent"),
        [0, 0.1, 0.1, 0.1],
        [0.45, 1.0, 0.5, 0.3],
        N=8,
        velocity_limit=[np.inf, 20, np.inf, 20],
    )
    code, stdout, _ = _cli(
        [
            "optimize",
            "--out",
            str(tmp_path / "opt"),
            "--N",
            "8",
            "--velocity-limit",
            "inf",
            "20",
            "inf",
            "20",
        ],
        capsys,
    )
    assert code == 0 and res.report() in stdout
