"""``--lock JOINT=VALUE`` on every command that takes ``--robot`` (the shared robot options)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from casadi_manip.cli import main

PANDA = str(Path(__file__).parents[1] / "data" / "robots" / "panda.urdf")


def test_lock_the_fingers_of_the_panda(capsys):
    """Locking the finger (and with it its mimic) leaves the 7 arm joints: 14 states."""
    assert main(["controllability", "--robot", PANDA, "--lock", "panda_finger_joint1=0.01", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["n_states"] == 14 and len(out["q0"]) == 7
    assert out["joints"] == [f"panda_joint{i}" for i in range(1, 8)]
    argv = ["controllability", "--robot", PANDA, "--json"]
    argv += [
        "--lock",
        "panda_finger_joint1=0.02",
        "--lock",
        "panda_finger_joint2=0.02",
        "--lock",
        "panda_joint7=0.5",
    ]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["n_states"] == 12 and "panda_joint7" not in out["joints"]
    # Without --lock the mimic finger is no coordinate: 8 joints, 16 states.
    assert main(["controllability", "--robot", PANDA, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["n_states"] == 16


@pytest.mark.parametrize(
    "lock,message",
    [
        (
            ["--lock", "nowhere=0.1"],
            "casadi-manip: error: --lock: 'nowhere' is not a joint of the URDF; its movable",
        ),
        (
            ["--lock", "panda_finger_joint1=0.5"],
            "casadi-manip: error: --lock: joint 'panda_finger_joint1' at 0.5 is ",
        ),
        (
            ["--lock", "panda_finger_joint2=0.01"],
            "casadi-manip: error: --lock: joint 'panda_finger_joint2' mimics",
        ),
        (
            ["--lock", "panda_joint1=0", "--lock", "panda_joint1=0.1"],
            "--lock: joint 'panda_joint1' is given twice",
        ),
        (["--lock", "panda_joint1"], "argument --lock: --lock must be JOINT=VALUE"),
        (["--lock", "=0.1"], "argument --lock: --lock must be JOINT=VALUE"),
        (
            ["--lock", "panda_joint1=nan"],
            "argument --lock: --lock 'panda_joint1': the value must be a finite number",
        ),
        (["--lock", "panda_joint1=1e400"], "the value must be a finite number"),
        (["--lock", "panda_joint1=a"], "the value must be a finite number"),
    ],
)
def test_bad_lock_exits_2(lock, message, capsys):
    assert main(["controllability", "--robot", PANDA, *lock]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_lock_needs_a_robot(capsys):
    assert main(["controllability", "--lock", "theta1=0.1"]) == 2
    assert "casadi-manip: error: --lock is for a --robot URDF" in capsys.readouterr().err


def test_every_command_with_a_robot_has_lock(capsys):
    from casadi_manip.cli.main import COMMANDS, build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    with_robot = [name for name, p in sub.choices.items() if any(a.dest == "robot" for a in p._actions)]
    assert with_robot and len(COMMANDS) >= len(with_robot)
    for name in with_robot:
        assert any(a.dest == "lock" for a in sub.choices[name]._actions), name
