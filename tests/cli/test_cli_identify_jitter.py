"""``casadi-manip identify`` on real logs (issue 20): jittered timestamps, gaps, --dt and
--max-gap, recordings of a subset of the URDF's joints with --lock, and what it refuses or
warns about.

The jittered recording is made by the project's simulator (feedback linearization tracks an
exciting trajectory of the double pendulum at 0.1 ms for one 4 s period), sampled at steps
drawn uniformly from 0.7 to 8.8 ms (seeded).
"""

import math
from pathlib import Path

import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.analysis.excitation import FourierTrajectory, exciting_trajectory
from casadi_manip.analysis.identification import base_parameters
from casadi_manip.cli import main
from casadi_manip.model.parameters import read_toml
from casadi_manip.model.tree import Body, Joint

PENDULUM = Path(__file__).resolve().parents[1] / "data" / "robots" / "double_pendulum.urdf"


def _write(path, t, columns):
    """A CSV with the column ``t`` and the named columns of ``columns`` (name -> vector)."""
    names = ["t", *columns]
    table = np.column_stack([t, *columns.values()])
    np.savetxt(path, table, delimiter=",", header=",".join(names), comments="", fmt="%.17g")
    return path


def _pendulum_columns(q, tau, scale=1.0):
    return {
        **{f"q_joint{i + 1}": q[:, i] * scale for i in range(2)},
        **{f"tau_joint{i + 1}": tau[:, i] for i in range(2)},
    }


@pytest.fixture(scope="module")
def jittered(tmp_path_factory):
    """The CSV of the jittered recording (torque noise 1e-3 N m, position noise 1e-6 rad), its
    samples, and the pendulum's true base parameters."""
    from casadi_manip.control import make_controller
    from casadi_manip.simulate import simulate

    robot = cm.Robot.from_urdf(PENDULUM)
    ex = exciting_trajectory(robot, harmonics=3, period=4.0)
    res = simulate(
        robot, make_controller("feedback_linearization", robot), ex.reference, t_final=4.0, dt=1e-4
    )
    rng = np.random.default_rng(3)
    k = np.concatenate([[0], np.cumsum(rng.integers(7, 89, size=2000))])
    k = k[k < res.t.size]
    t, q, tau = (
        res.t[k],
        res.q[k] + rng.normal(0, 1e-6, (k.size, 2)),
        res.tau[k] + rng.normal(0, 1e-3, (k.size, 2)),
    )
    folder = tmp_path_factory.mktemp("jitter")
    csv = _write(folder / "run.csv", t, _pendulum_columns(q, tau))
    base = base_parameters(robot)
    return csv, (t, q, tau), base, base.beta(robot.inertial_parameters())


def test_identify_a_jittered_csv_prints_the_jitter_and_the_segments(jittered, tmp_path, capsys):
    """Exit 0; the jitter (0.7 / 4.7 / 8.8 ms), the grid and the one segment are printed and in
    report.md; the identified base parameters within 5 standard deviations of the truth."""
    csv, (t, _, _), base, beta = jittered
    assert np.median(np.diff(t)) == pytest.approx(4.7e-3, rel=1e-9)
    out = tmp_path / "out"
    assert main(["identify", "--robot", str(PENDULUM), "--data", str(csv), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert f"sampling: {t.size} samples, steps min 0.7 ms, median 4.7 ms, max 8.8 ms" in printed
    assert "resampled to a uniform grid of 4.7 ms" in printed
    assert (
        f"segments: 1 ({t[-1] - t[0]:.4g} s); no gap (steps longer than 47 ms split the recording" in printed
    )
    report = (out / "report.md").read_text(encoding="utf-8")
    assert "- sampling: " in report and "- segments: 1 (" in report
    p = cm.Robot.from_urdf(PENDULUM).parameters_from_toml(out / "identified.toml")
    std = np.array([read_toml(out / "base_parameters.toml")["base_parameters_std"][n] for n in base.names])
    assert np.all(np.abs(base.beta(p) - beta) <= 5 * std + 1e-9 * np.abs(beta).max())


def test_a_gap_splits_the_csv_and_max_gap_and_dt_are_options(jittered, tmp_path, capsys):
    """A 0.4 s pause in logging: two segments and the gap printed; --max-gap 1 bridges it (one
    segment); --dt 0.002 sets the grid step."""
    csv, (t, q, tau), _, _ = jittered
    cut = t.size // 2
    paused = np.concatenate([t[:cut], t[cut:] + 0.4])
    data = _write(tmp_path / "paused.csv", paused, _pendulum_columns(q, tau))
    argv = ["identify", "--robot", str(PENDULUM), "--data", str(data)]
    assert main([*argv, "--out", str(tmp_path / "a")]) == 0
    printed = capsys.readouterr().out
    gap = (paused[cut] - paused[cut - 1]) * 1e3  # 0.4 s and a step
    assert "segments: 2 (" in printed and f"gaps: {gap:.3g} ms at t = {t[cut - 1]:.6g} s" in printed
    assert main([*argv, "--out", str(tmp_path / "b"), "--max-gap", "1"]) == 0
    assert "segments: 1 (" in capsys.readouterr().out
    assert (
        main(
            [
                "identify",
                "--robot",
                str(PENDULUM),
                "--data",
                str(csv),
                "--out",
                str(tmp_path / "c"),
                "--dt",
                "0.002",
            ]
        )
        == 0
    )
    assert "resampled to a uniform grid of 2 ms" in capsys.readouterr().out


def test_time_that_goes_back_exits_2_naming_the_row(jittered, tmp_path, capsys):
    _, (t, q, tau), _, _ = jittered
    back = np.concatenate([t[:30], [t[28]], t[31:]])
    data = _write(tmp_path / "bad.csv", back, _pendulum_columns(q, tau))
    assert (
        main(["identify", "--robot", str(PENDULUM), "--data", str(data), "--out", str(tmp_path / "o")]) == 2
    )
    err = capsys.readouterr().err
    assert err.startswith("casadi-manip: error: time must increase strictly: t[30] = ")
    assert "(data row 31 goes back in time)" in err
    assert not (tmp_path / "o").exists()


def test_a_max_gap_shorter_than_the_grid_step_exits_2(jittered, tmp_path, capsys):
    csv = jittered[0]
    argv = ["identify", "--robot", str(PENDULUM), "--data", str(csv), "--out", str(tmp_path / "o")]
    assert main([*argv, "--max-gap", "0.001"]) == 2
    assert (
        "max_gap (0.001 s) must be at least the grid step dt (0.0047 s, the median step)"
        in capsys.readouterr().err
    )
    assert main([*argv, "--max-gap", "0.001", "--dt", "0.002"]) == 2
    assert "error: --max-gap (0.001 s) must be at least --dt (0.002 s)" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_angles_in_degrees_are_warned_about(jittered, tmp_path, capsys):
    """The pendulum's angles written in degrees: 'casadi-manip: warning: ... look like degrees'
    for each joint, on stderr, before the run goes on (and fails or not: here it fits nonsense)."""
    _, (t, q, tau), _, _ = jittered
    data = _write(tmp_path / "deg.csv", t, _pendulum_columns(q, tau, scale=180 / math.pi))
    main(["identify", "--robot", str(PENDULUM), "--data", str(data), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert "casadi-manip: warning: joint 'joint1': the positions look like degrees" in err
    assert "casadi-manip: warning: joint 'joint2': the positions look like degrees" in err


# ================================================================= subsets, --lock
def _arm_urdf(folder):
    """A planar 3R arm in the vertical plane (axes y, links 0.4 m), as a URDF."""
    T = np.eye(4)
    T[0, 3] = 0.4
    joints = [
        Joint(f"joint{i + 1}", "revolute", i - 1, np.eye(4) if i == 0 else T, [0.0, 1.0, 0.0])
        for i in range(3)
    ]
    bodies = [
        Body(
            f"link{i + 1}",
            1.0 + 0.3 * i,
            np.array([0.2, 0.0, 0.02 * i]),
            np.diag([0.02, 0.03 + 0.005 * i, 0.025]),
        )
        for i in range(3)
    ]
    path = folder / "arm.urdf"
    path.write_text(cm.Robot("arm", joints, bodies).to_urdf(), encoding="utf-8")
    return path


#: The two unlocked joints move with speed and acceleration (2 s period).
TRAJECTORY = FourierTrajectory(
    2.0, [0.1, -0.2], [[0.8, 0.3, 0.2], [0.5, -0.4, 0.3]], [[0.2, -0.5, 0.3], [0.6, 0.2, -0.3]]
)


def _locked_recording(urdf, folder, joint3=None):
    """A 2 s recording at 100 Hz of the arm with joint3 locked at 0.2 (its joints 1 and 2),
    torque noise 1e-3; ``joint3``: also write joint3's columns with these positions."""
    robot = cm.Robot.from_urdf(urdf, lock={"joint3": 0.2})
    t = np.arange(200) * 0.01
    q, qd, qdd = TRAJECTORY.evaluate(t)
    tau = np.array([robot.inverse_dynamics(*s) for s in zip(q, qd, qdd, strict=True)])
    tau += np.random.default_rng(0).normal(0, 1e-3, tau.shape)
    columns = {"q_joint1": q[:, 0], "q_joint2": q[:, 1], "tau_joint1": tau[:, 0], "tau_joint2": tau[:, 1]}
    if joint3 is not None:
        columns |= {"q_joint3": joint3, "tau_joint3": np.zeros(t.size)}
    return _write(folder / "run.csv", t, columns)


def test_a_recording_of_some_joints_needs_the_others_locked(tmp_path, capsys):
    """The arm's joints 1 and 2 recorded: without --lock refused, naming joint3 and suggesting
    --lock; with --lock joint3=0.2 identified; a recording that also has joint3's columns is
    accepted when they hold 0.2 and refused when joint3 moved."""
    urdf = _arm_urdf(tmp_path)
    data = _locked_recording(urdf, tmp_path)
    argv = ["identify", "--robot", str(urdf), "--data", str(data)]
    assert main([*argv, "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err
    assert "has no positions of the robot's joint(s) ['joint3']" in err and "--lock joint3=VALUE" in err
    assert main([*argv, "--out", str(tmp_path / "b"), "--lock", "joint3=0.2"]) == 0
    assert "locked: joint3 = 0.2" in (tmp_path / "b" / "report.md").read_text(encoding="utf-8")
    capsys.readouterr()

    held = _locked_recording(urdf, tmp_path, joint3=np.full(200, 0.2))
    argv = ["identify", "--robot", str(urdf), "--data", str(held), "--lock", "joint3=0.2"]
    assert main([*argv, "--out", str(tmp_path / "c")]) == 0
    moved = _locked_recording(urdf, tmp_path, joint3=np.linspace(0.2, 0.5, 200))
    argv = ["identify", "--robot", str(urdf), "--data", str(moved), "--lock", "joint3=0.2"]
    assert main([*argv, "--out", str(tmp_path / "d")]) == 2
    assert "joint 'joint3', locked at 0.2, but they range from 0.2 to 0.5" in capsys.readouterr().err
    assert not (tmp_path / "d").exists()


@pytest.mark.parametrize(
    ("option", "value"), [("--dt", "0"), ("--dt", "nan"), ("--max-gap", "-1"), ("--max-gap", "inf")]
)
def test_dt_and_max_gap_must_be_positive_seconds(tmp_path, capsys, option, value):
    argv = [
        "identify",
        "--robot",
        str(PENDULUM),
        "--data",
        "run.csv",
        "--out",
        str(tmp_path / "o"),
        option,
        value,
    ]
    assert main(argv) == 2
    assert (
        f"argument {option}: {option} must be positive and finite, got '{value}'" in capsys.readouterr().err
    )
