"""The command line: output of the two commands, and clear errors with non-zero exits."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from casadi_manip.cli import main
from casadi_manip.paper import PRINTED_A


def test_controllability_json_shows_eq39(capsys):
    # The printed Eq. 39 is the linearization at u0 = 0 (docs/paper-errata.md), not at the equilibrium.
    assert main(["controllability", "--model", "eq39", "--u0", "0", "0", "0", "0", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert np.abs(np.array(out["A"]) - PRINTED_A).max() < 5e-5
    assert out["rank"] == 8 and out["controllable"] is True
    assert len(out["singular_values"]) == 8 and out["condition_number"] > 1


def test_controllability_text(capsys):
    assert main(["controllability", "--model", "eq39", "--u0", "0,0,0,0"]) == 0
    out = capsys.readouterr().out
    assert "42.3584" in out and "8 of 8" in out and "-0.0000" not in out
    assert "NOT an equilibrium" in out  # gravity is not balanced at u0 = 0


def test_controllability_defaults_to_an_equilibrium(capsys):
    """u0 = G(q0) by default: f(x0, u0) = 0, and the output says so."""
    assert main(["controllability", "--model", "eq39", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["f_norm"] < 1e-12 and np.abs(out["u0"]).max() > 0.1  # gravity torques are not small here
    assert main(["controllability", "--q0", "0", "0.1", "0.2", "0.3"]) == 0
    assert "an equilibrium" in capsys.readouterr().out


def test_controllability_other_point(capsys):
    assert (
        main(["controllability", "--q0", "0 0.1 0.2 0.3", "--qd0", "0,0,0,0", "--u0", "1 0 0 0", "--json"])
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out["q0"] == [0.0, 0.1, 0.2, 0.3] and out["model"] == "consistent"


@pytest.mark.parametrize(
    "argv,message",
    [
        (["controllability", "--model", "nonsense"], "invalid choice"),
        (["controllability", "--q0", "0 1 2"], "--q0 must be 4"),
        (["controllability", "--u0", "a b c d"], "--u0 must be numbers"),
        (["controllability", "--qd0", "nan 0 0 0"], "finite"),
        (["controllability", "--params", "/nonexistent/p.toml"], "cannot read"),
    ],
)
def test_bad_arguments_exit_nonzero(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        code = main(argv)
        raise SystemExit(code)
    assert exc.value.code != 0
    assert message in capsys.readouterr().err


def test_fit_operating_point_command(capsys):
    assert main(["fit-operating-point", "--starts", "3", "--json"]) == 0
    results = json.loads(capsys.readouterr().out)
    assert results[0]["reading"] == "Eq. 24 uses 0.5*a3"
    np.testing.assert_allclose(results[0]["q0"][1:], [0.45] * 3, atol=1e-4)
    assert results[0]["max_abs_error_A"] < 5e-5


def test_entry_point_runs_as_module():
    proc = subprocess.run(
        [sys.executable, "-m", "casadi_manip.cli", "controllability", "--json"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["rank"] == 8


UR5 = str(Path(__file__).parents[1] / "data" / "robots" / "ur5_robot.urdf")


def test_controllability_of_a_urdf_robot(capsys):
    """A user's URDF through the command: the UR5 at rest at home with gravity balanced is
    controllable (B is the inverse mass matrix, invertible)."""
    assert main(["controllability", "--robot", UR5, "--tool", "tool0", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["joints"][0] == "shoulder_pan_joint" and len(out["q0"]) == 6
    assert out["rank"] == 12 and out["controllable"] is True and out["f_norm"] < 1e-9
    assert main(["controllability", "--robot", UR5, "--q0", "0", "0.1", "0.2", "0.3"]) == 2
    assert "--q0 must be 6 numbers" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv,message",
    [
        (["controllability", "--robot", "/nonexistent/arm.urdf"], "arm.urdf"),
        (["controllability", "--robot", UR5, "--model", "paper"], "--model"),
        (["controllability", "--tool", "tool0"], "--tool"),
        (["controllability", "--robot", UR5, "--tool", "no_such_link"], "no_such_link"),
    ],
)
def test_bad_robot_options_exit_nonzero(argv, message, capsys):
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_urdf_robot_parameters_from_toml(tmp_path, capsys):
    """--params for a URDF robot: a [parameters] table of inertial parameters by name."""
    toml = tmp_path / "payload.toml"
    toml.write_text("[parameters]\nm_wrist_3_link = 3.0\n")
    assert main(["controllability", "--robot", UR5, "--json"]) == 0
    light = json.loads(capsys.readouterr().out)
    assert main(["controllability", "--robot", UR5, "--params", str(toml), "--json"]) == 0
    heavy = json.loads(capsys.readouterr().out)
    assert not np.allclose(light["u0"], heavy["u0"])  # gravity torques of the heavier wrist
    toml.write_text("[parameters]\nm_no_such_body = 3.0\n")
    assert main(["controllability", "--robot", UR5, "--params", str(toml)]) == 2
    assert "m_no_such_body" in capsys.readouterr().err


def test_version_and_top_level_help(capsys):
    import casadi_manip as cm

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.strip() == f"casadi-manip {cm.__version__}"
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "your own URDF" in capsys.readouterr().out
