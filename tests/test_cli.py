"""The command line: output of the two commands, and clear errors with non-zero exits."""

import json
import subprocess
import sys

import numpy as np
import pytest

from casadi_manip.analysis import PRINTED_A
from casadi_manip.cli import main


def test_controllability_json_shows_eq39(capsys):
    assert main(["controllability", "--model", "eq39", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert np.abs(np.array(out["A"]) - PRINTED_A).max() < 5e-5
    assert out["rank"] == 8 and out["controllable"] is True
    assert len(out["singular_values"]) == 8 and out["condition_number"] > 1


def test_controllability_text(capsys):
    assert main(["controllability", "--model", "eq39"]) == 0
    out = capsys.readouterr().out
    assert "42.3584" in out and "8 of 8" in out and "-0.0000" not in out


def test_controllability_other_point(capsys):
    assert main(["controllability", "--q0", "0 0.1 0.2 0.3", "--qd0", "0,0,0,0", "--u0", "1 0 0 0", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["q0"] == [0.0, 0.1, 0.2, 0.3] and out["model"] == "consistent"


@pytest.mark.parametrize("argv,message", [
    (["controllability", "--model", "nonsense"], "invalid choice"),
    (["controllability", "--q0", "0 1 2"], "--q0 must be 4"),
    (["controllability", "--u0", "a b c d"], "--u0 must be 4"),
    (["controllability", "--qd0", "nan 0 0 0"], "finite"),
    (["controllability", "--params", "/nonexistent/p.toml"], "cannot read"),
])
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
    proc = subprocess.run([sys.executable, "-m", "casadi_manip.cli", "controllability", "--json"],
                          capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["rank"] == 8
