"""``casadi-manip identify --friction`` (issue 20): the joint model's options, the sigmoid model end
to end on names that need encoding, and what the command refuses.

The recording is made by the project's simulator: the double pendulum with the ``sigmoid`` joint
model (Coulomb friction ``fc tanh(qd / eps)``, offsets, the armature; no viscous term) tracks an
exciting trajectory under feedback linearization of the rigid model (which leaves the friction to
its PD), 4 s at 0.1 ms, sampled every 2 ms with torque noise 1e-3 N m.  The independent check
against MuJoCo is ``tests/analysis/test_identify_mujoco.py``.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.cli import main
from casadi_manip.cli.args import JOINT_MODEL_CHOICES, load_robot, robot_parent
from casadi_manip.model.parameters import read_toml
from casadi_manip.model.tree import JOINT_MODELS

PENDULUM = Path(__file__).resolve().parents[1] / "data" / "robots" / "double_pendulum.urdf"
#: The joint names of the renamed pendulum: a quote, brackets, a dot and a line break, each of
#: which would break TOML, Markdown or the CSV if written as they are.
NAMES = ('sh"oulder]', "el.bow\n[parameters]")
#: The sigmoid model's true values per joint: Coulomb friction, offset, armature.
TRUE = {"coulomb": (0.05, 0.03), "offset": (0.01, -0.005), "armature": (0.0, 1e-3)}


def _renamed_urdf(folder: Path) -> Path:
    """The pendulum's URDF with its joints named :data:`NAMES` (XML-escaped)."""
    text = PENDULUM.read_text(encoding="utf-8")
    for old, new in zip(("joint1", "joint2"), NAMES, strict=True):
        escaped = new.replace('"', "&quot;").replace("\n", "&#10;")
        text = text.replace(f'name="{old}"', f'name="{escaped}"')
    path = folder / "renamed.urdf"
    path.write_text(text, encoding="utf-8")
    return path


def _simulate(coulomb=TRUE["coulomb"]):
    """``(t, q, tau)`` of the sigmoid pendulum (:data:`TRUE`, with ``coulomb`` as its Coulomb
    friction), every 2 ms, torque noise 1e-3 N m."""
    from casadi_manip.analysis.excitation import exciting_trajectory
    from casadi_manip.control import make_controller
    from casadi_manip.simulate import simulate

    rigid = cm.Robot.from_urdf(PENDULUM)
    plant = cm.Robot.from_urdf(PENDULUM, joint_model="sigmoid")
    p = plant.inertial_parameters()
    p[20:] = [v for j in zip(coulomb, TRUE["offset"], TRUE["armature"], strict=True) for v in j]
    plant = plant.with_parameters(p)
    ex = exciting_trajectory(rigid, harmonics=3, period=4.0)
    res = simulate(
        plant, make_controller("feedback_linearization", rigid), ex.reference, t_final=4.0, dt=1e-4
    )
    k = np.arange(0, res.t.size, 20)
    return res.t[k], res.q[k], res.tau[k] + np.random.default_rng(0).normal(0.0, 1e-3, (k.size, 2))


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """The renamed URDF and the CSV of the simulated sigmoid pendulum, its columns named after
    :data:`NAMES` (quoted as CSV quotes them)."""
    t, q, tau = _simulate()
    folder = tmp_path_factory.mktemp("sigmoid")
    path = folder / "run.csv"
    with path.open("w", encoding="utf-8", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["t", *(f"q_{n}" for n in NAMES), *(f"tau_{n}" for n in NAMES)])
        writer.writerows(np.column_stack([t, q, tau]).tolist())
    return _renamed_urdf(folder), path


def test_sigmoid_friction_identified_and_written_with_the_names_encoded(recording, tmp_path, capsys):
    """``--friction sigmoid --coulomb-eps 0.01``: each Coulomb friction within 2%, the offsets within
    1e-3 N m, the second joint's armature within 5%; identified.toml holds ``[joint_model]`` and one
    ``[joints.<name>]`` table per joint under the names as they are (read back exactly, also by
    ``--params``), with the sigmoid model's keys alone; identified.urdf has no damping (the model has
    none: the URDF's 0.05 is not written back) and the identified friction; report.md shows the
    names escaped."""
    urdf, data = recording
    out = tmp_path / "out"
    argv = ["identify", "--robot", str(urdf), "--data", str(data), "--out", str(out), "--friction", "sigmoid"]
    assert main([*argv, "--coulomb-eps", "0.01"]) == 0
    printed = capsys.readouterr().out
    assert "friction-dominated (at least 0.5)" in printed
    saved = read_toml(out / "identified.toml")
    assert saved["joint_model"] == {"name": "sigmoid", "coulomb_eps": 0.01}
    assert list(saved["joints"]) == list(NAMES)
    for i, name in enumerate(NAMES):
        table = saved["joints"][name]
        assert set(table) == {"coulomb", "offset", "armature"}
        print(name.encode("unicode_escape").decode(), table)
        assert table["coulomb"] == pytest.approx(TRUE["coulomb"][i], rel=0.02)
        assert table["offset"] == pytest.approx(TRUE["offset"][i], abs=1e-3)
    assert saved["joints"][NAMES[1]]["armature"] == pytest.approx(TRUE["armature"][1], rel=0.05)
    robot = cm.Robot.from_urdf(urdf, joint_model="sigmoid")
    p = robot.parameters_from_toml(out / "identified.toml")
    written = cm.Robot.from_urdf(out / "identified.urdf", joint_model="sigmoid")
    np.testing.assert_allclose(written.inertial_parameters(), p, rtol=1e-14, atol=1e-18)
    assert [j.damping for j in written.joints] == [0.0, 0.0]
    assert [j.friction for j in written.joints] == [saved["joints"][n]["coulomb"] for n in NAMES]
    report = (out / "report.md").read_text(encoding="utf-8")
    assert "| sh&#34;oulder\\] |" in report and "| el\\.bow\\\\n\\[parameters\\] |" in report
    assert "\n[parameters]" not in report
    again = tmp_path / "again"
    params = ["--params", str(out / "identified.toml"), "--joint-model", "sigmoid"]
    assert main(["identify", "--robot", str(urdf), "--data", str(data), "--out", str(again), *params]) == 0


def test_friction_dominated_joints():
    """With a Coulomb friction of 0.3 N m on the second joint that joint is friction-dominated and
    the first is not (friction torque RMS over measured torque RMS, measured: 0.09 and 0.72); the
    friction torque RMS is ``fc tanh(qd / eps)`` of the identified ``fc`` over the fitting samples,
    to 1e-12."""
    from casadi_manip.analysis.identification import FRICTION_DOMINATED, filter_recording, identify

    t, q, tau = _simulate(coulomb=(0.05, 0.3))
    robot = cm.Robot.from_urdf(PENDULUM, joint_model="sigmoid")
    result = identify(robot, t, q, tau)
    share = result.friction_rms / result.fit_torque_rms
    print("friction torque RMS over measured torque RMS:", share)
    assert FRICTION_DOMINATED == 0.5
    assert result.friction_dominated.tolist() == [False, True]
    fc = result.p[[robot.parameter_names.index(f"fc_joint{i}") for i in (1, 2)]]
    assert fc[1] == pytest.approx(0.3, rel=0.02)
    # the fitting samples: the filtered ones but the last quarter (none left out at min_speed 0)
    rec = filter_recording(robot, t, q, tau)
    fit = slice(0, result.n_fit)
    np.testing.assert_allclose(result.fit_torque_rms, np.sqrt(np.mean(rec.tau[fit] ** 2, axis=0)), rtol=1e-12)
    direct = np.sqrt(np.mean((fc * np.tanh(rec.qd[fit] / robot.coulomb_eps)) ** 2, axis=0))
    np.testing.assert_allclose(result.friction_rms, direct, rtol=1e-12)


def test_every_command_with_robot_takes_the_joint_model():
    """``--joint-model`` and ``--coulomb-eps`` are robot options (``robot_parent``): ``load_robot``
    builds the joint model; the choices are ``none`` and the model's joint models."""
    assert JOINT_MODEL_CHOICES == ("none", *JOINT_MODELS)
    parser = robot_parent()
    args = parser.parse_args(["--robot", str(PENDULUM), "--joint-model", "sigmoid", "--coulomb-eps", "0.05"])
    robot = load_robot(args)
    assert robot.joint_model == "sigmoid" and robot.coulomb_eps == 0.05
    assert robot.joint_parameter_names[:3] == ("fc_joint1", "f0_joint1", "Ia_joint1")
    assert (
        load_robot(parser.parse_args(["--robot", str(PENDULUM), "--joint-model", "none"])).joint_model is None
    )
    with pytest.raises(ValueError, match=r"--joint-model and --coulomb-eps are for a --robot URDF"):
        load_robot(parser.parse_args(["--joint-model", "viscous"]))
    with pytest.raises(ValueError, match=r"--coulomb-eps .* --joint-model viscous has no Coulomb friction"):
        load_robot(
            parser.parse_args(["--robot", str(PENDULUM), "--joint-model", "viscous", "--coulomb-eps", "0.1"])
        )


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--friction", "stribeck"], "argument --friction: invalid choice: 'stribeck'"),
        (["--joint-model", "lugre"], "argument --joint-model: invalid choice: 'lugre'"),
        (["--min-speed", "-1"], "argument --min-speed: --min-speed must be non-negative and finite"),
        (["--coulomb-eps", "0"], "argument --coulomb-eps: --coulomb-eps must be positive and finite"),
        (
            ["--friction", "viscous", "--joint-model", "coulomb-viscous"],
            "--friction viscous contradicts --joint-model coulomb-viscous",
        ),
        (["--friction", "viscous", "--coulomb-eps", "0.05"], "--coulomb-eps is the width"),
        (["--validate", "MISSING"], "--validate: cannot read the recording"),
        (["--validate", "HEADERLESS"], "--validate: the recording"),
        (["--friction", "sigmoid", "--min-speed", "100"], "--min-speed: of the"),
    ],
)
def test_refusals_exit_2_naming_the_option(recording, tmp_path, capsys, extra, message):
    """Each bad option exits with status 2, names it, and writes nothing."""
    urdf, data = recording
    (tmp_path / "headerless.csv").write_text("1,2,3\n", encoding="utf-8")
    extra = [
        {"MISSING": str(tmp_path / "missing.csv"), "HEADERLESS": str(tmp_path / "headerless.csv")}.get(e, e)
        for e in extra
    ]
    out = tmp_path / "out"
    assert main(["identify", "--robot", str(urdf), "--data", str(data), "--out", str(out), *extra]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()
