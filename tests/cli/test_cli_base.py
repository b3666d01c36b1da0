"""``--base``: a wheeled base on the command line, on the TurtleBot3 Burger's vendor URDF.

``controllability`` gives the classic answer of a differential drive at rest: the linear test
misses the sideways direction (rank 4 of 5 in (x, y, yaw, wheel rates)), the kinematic Lie rank
is full at depth 2 (every pose), the dynamic one full; the options are checked before any work.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from casadi_manip.cli import main

BURGER = str(Path(__file__).parents[1] / "data" / "robots" / "turtlebot3_burger.urdf")
DRIVE = ["--base", "diff-drive", "--wheels", "wheel_left_joint", "wheel_right_joint"]
SIZES = ["--wheel-radius", "0.033", "--track", "0.160"]


def test_controllability_of_the_turtlebot3(capsys):
    assert main(["controllability", "--robot", BURGER, *DRIVE, *SIZES, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["states"] == [
        "root_x",
        "root_y",
        "root_yaw",
        "wheel_left_joint rate",
        "wheel_right_joint rate",
    ]
    assert (out["rank"], out["n_states"]) == (4, 5)
    assert (out["kinematic_lie_rank"], out["kinematic_lie_depth"]) == (3, 2)
    assert out["lie_rank"] == 5
    assert max(out["wheel_imbalance"].values()) < 1e-5  # the file's wheels are balanced to its rounding


def test_controllability_text_puts_the_answers_side_by_side(capsys):
    assert main(["controllability", "--robot", BURGER, *DRIVE, *SIZES]) == 0
    out = capsys.readouterr().out
    assert "linear rank             4 of 5" in out and "kinematic Lie rank      3 of 3" in out


@pytest.mark.parametrize(
    "argv,message",
    [
        ([*DRIVE, "--wheel-radius", "0.033"], "--base diff-drive needs --track"),
        (
            ["--base", "diff-drive", "--wheels", "wheel_left_joint", *SIZES],
            "--wheels: --base diff-drive has 2 wheels",
        ),
        ([*DRIVE, *SIZES, "--half-width", "0.1"], "--half-width is not an option of --base diff-drive"),
        (["--wheel-radius", "0.033"], "--wheel-radius is for a wheeled --base"),
        ([*DRIVE, *SIZES, "--root-joint", "floating"], "rolls on a planar root joint"),
        (
            ["--base", "diff-drive", "--wheels", "wheel_left_joint", "nope", *SIZES],
            "--base: .*no joint 'nope'",
        ),
        (["--base", "omni", "--wheels", "a", "b", "c", "d", "--wheel-radius", "0.03"], "needs --half-length"),
    ],
)
def test_bad_base_options_exit_2(argv, message, capsys):
    assert main(["controllability", "--robot", BURGER, *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("casadi-manip: error: ")
    assert re.search(message, err), err
