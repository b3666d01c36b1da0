"""Failures that must be clean: corrupted caches, failed runs, unwritable folders, bad CLI input (issue 6)."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.cli import main
from casadi_manip.control import make_controller
from casadi_manip.paper import Q0_EQ62, eq60_reference
from casadi_manip.simulate import ClosedLoop, SimulationError
from casadi_manip.studies.reproduce import reproduce

_CORRUPT = """
import casadi as ca, sys
from casadi_manip.codegen import compile_functions
from casadi_manip.codegen.compiler import cache_dir
x = ca.SX.sym("x", 2)
f = ca.Function("corrupt_me", [x], [2 * x])
if sys.argv[1] == "build":
    compile_functions([f], "corrupt")
    lib = next(cache_dir().glob("cm_corrupt_*.so"))
    lib.write_bytes(b"not an ELF file")  # a truncated or damaged cache entry
else:
    print(float(compile_functions([f], "corrupt")["corrupt_me"]([1, 2])[1]))
"""


def test_corrupted_cache_entry_is_rebuilt(tmp_path):
    env = dict(os.environ, CASADI_MANIP_CACHE=str(tmp_path))
    subprocess.run([sys.executable, "-c", _CORRUPT, "build"], env=env, check=True, capture_output=True)
    proc = subprocess.run(
        [sys.executable, "-c", _CORRUPT, "load"], env=env, capture_output=True, text=True, check=False
    )
    assert proc.returncode == 0, proc.stderr
    assert float(proc.stdout) == 4.0
    assert next(tmp_path.glob("cm_corrupt_*.so")).read_bytes()[:4] == b"\x7fELF"


def test_failed_reproduce_leaves_no_partial_output(tmp_path, monkeypatch):
    from casadi_manip import report

    out = tmp_path / "results"
    out.mkdir()
    (out / "keep.txt").write_text("a file of the user's")

    def broken(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(report, "force_estimate", broken)
    with pytest.raises(RuntimeError, match="disk full"):
        reproduce(out, sweep=False, dt=0.01, progress=lambda s: None)
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]  # no temporary folder left


def test_cvodes_failure_names_time_and_state():
    robot = cm.MobileManipulator("consistent")
    loop = ClosedLoop(robot, make_controller("feedback_linearization", robot, Lam=1e7), eq60_reference())
    with pytest.raises(SimulationError, match=r"cvodes failed in \[0, 0\.5\] s starting from X = \["):
        loop.run(Q0_EQ62, np.zeros(4), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(
    "argv,message",
    [
        (["codegen", "--out", "x", "--controller", "pid"], "invalid choice"),
        (["reproduce", "--eq61", "guess"], "invalid choice"),
        (["controllability", "--tol", "-1"], "tol"),
        (["controllability", "--params"], "expected one argument"),
        (
            ["montecarlo", "--runs", "ten"],
            "argument --runs: --runs must be a positive integer, got 'ten'",
        ),  # gh-12
        (["codegen", "--out", "/dev/null/bundle"], "cannot write"),
        (["montecarlo", "--runs", "2", "--out", "/dev/null/mc"], "cannot write"),
        (["montecarlo", "--runs", "2", "--uncertainty", "3"], "uncertainty"),
        (["nonsense"], "invalid choice"),
    ],
)
def test_bad_cli_input_exits_nonzero_with_a_message(argv, message, capsys):
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    assert code != 0
    assert message in capsys.readouterr().err


def test_malformed_params_file_on_the_cli(tmp_path, capsys):
    bad = tmp_path / "p.toml"
    bad.write_text("m1 = = 3")
    assert main(["controllability", "--params", str(bad)]) == 2
    assert "malformed TOML" in capsys.readouterr().err
    good = tmp_path / "q.toml"
    cm.Parameters(m3=0.7).to_toml(good)
    assert main(["controllability", "--params", str(good), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["rank"] == 8


@pytest.mark.parametrize(
    "command,text,message",
    [
        (
            "payload",
            "Lam = 10.0\nbogus = 1.0\n",
            (
                r"unknown gain\(s\) bogus: none of the controllers feedback_linearization, slotine_li, "
                r"adaptive, slotine_li_parameters, composite, combined takes them; they take F_hat0, Gam,"
            ),
        ),
        (
            "payload",
            "[slotine_li]\nK = [1.0, 2.0]\n",
            r"\[slotine_li\] K must be a scalar, 4 diagonal entries",
        ),
        (
            "payload",
            "[impedance]\nLam = 1.0\n",
            r"\[impedance\] is not a table of a controller this command makes",
        ),
        (
            "montecarlo",
            "[adaptive]\nnu = 1.0\n",
            r"unknown gain\(s\) nu of controller 'adaptive'; it takes Lam, Gam, F_hat0",
        ),
        ("montecarlo", "Gam = -1.0\n", r"\[adaptive\] Gamma must be positive definite"),
    ],
)
def test_gains_files_of_the_studies_are_checked_before_any_work(tmp_path, capsys, command, text, message):
    """issue 19: --gains on the commands that make controllers; a table per law or top-level gains
    for every law that takes them; a bad file is refused naming --gains and the file, exit 2."""
    import re

    path = tmp_path / "g.toml"
    path.write_text(text)
    out = tmp_path / "out"
    assert main([command, "--runs", "1", "--out", str(out), "--gains", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"casadi-manip: error: --gains {path}: ") and re.search(message, err), err
    assert not out.exists()
