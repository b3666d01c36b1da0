"""The C bundle of a whole-body law on a wheeled robot (``write_wheeled_bundle``, ``casadi-manip
codegen --base``, issue 21).

One bundle is written and built (``make check``: the example, then the allocation check) for a
differential drive with a two-joint arm and a tool at its tip (the robot of
tests/control/test_whole_body.py), its robot, arm joints and a link renamed with hostile names
(names from users' files are data in every file of the bundle); one more by the command line for
the TurtleBot3 Burger.  The example's CSV is compared with ``simulate_whole_body`` of the same law,
reference and start: state, torques and tool error to 1e-9 (relative to ``max(1, |value|)``).
Both sides evaluate the same expressions in double precision, so the only difference can be the
order of the operations (the C compiler's, CasADi's virtual machine's): ~1e-16 per operation,
which the stable loop does not amplify over 2000 periods (measured: the two agree bit for bit
with gcc -O3 on x86-64); 1e-9 leaves room for a compiler that fuses multiply-adds.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import io
import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.cli import main
from casadi_manip.codegen.bundle import check_reentrant
from casadi_manip.codegen.encode import c_identifier_problem, c_string_value, markdown_value
from casadi_manip.codegen.wheeled_bundle import write_wheeled_bundle
from casadi_manip.model.tree import Tool, transform
from casadi_manip.simulate import simulate_whole_body
from tests.model.test_wheeled import AXLE_X, DRIVE, diff_drive_robot

CC = os.environ.get("CC", "cc")
BURGER = str(Path(__file__).parents[1] / "data" / "robots" / "turtlebot3_burger.urdf")
BURGER_BASE = ["--base", "diff-drive", "--wheels", "wheel_left_joint", "wheel_right_joint"]
BURGER_SIZES = ["--wheel-radius", "0.033", "--track", "0.160"]
T_FINAL, DT = 2.0, 1e-3
TRAVEL = 0.1  # the default reference's move [m], along the heading (here the world's x axis)
#: The arm's joints, a link and the robot renamed: an injection, a comment closed, a newline,
#: printf formats, a trigraph, non-ASCII letters, Markdown and HTML, a trailing backslash.
ARM = {
    "arm_1": 'x"); fclose(fopen("PWNED", "w")); printf("',
    "arm_2": "*/ int pwn; /*\n#error newline %n%s ??= é ☃ a|b `c` <b>x</b> \\",
}
LINKS = {"link_2": 'int */ "%n" ??/ \\'}
ROBOT_NAME = 'diff */ "drive"\n#error robot \\'


def _mobile() -> cm.WheeledRobot:
    r = diff_drive_robot(wheel_mass=1.5, axle_x=AXLE_X)
    joints = [dataclasses.replace(j, name=ARM.get(j.name, j.name)) for j in r.joints]
    bodies = [dataclasses.replace(b, name=LINKS.get(b.name, b.name)) for b in r.bodies]
    robot = cm.Robot(ROBOT_NAME, joints, bodies, Tool("tip", len(joints) - 1, transform(p=(0.4, 0.0, 0.0))))
    return cm.WheeledRobot(robot, DRIVE)


@pytest.fixture(scope="module")
def mobile():
    return _mobile()


@pytest.fixture(scope="module")
def law(mobile):
    return cm.whole_body_tracking(mobile)


@pytest.fixture(scope="module")
def q0(mobile):
    q = mobile.robot.q_home.copy()
    q[-1] = -0.5  # the arm's pitch off its straight, singular, pose
    return q


def _make_check(folder: Path) -> subprocess.CompletedProcess:
    if shutil.which(CC) is None:
        pytest.skip("no C compiler")
    return subprocess.run(["make", "-C", str(folder), "check"], capture_output=True, text=True, check=False)


@pytest.fixture(scope="module")
def built(tmp_path_factory, law, q0):
    """The bundle of the hostile robot, written and checked with ``make check`` once."""
    out = tmp_path_factory.mktemp("wheeled") / "bundle"
    bundle = write_wheeled_bundle(law, out, q0=q0, t_final=T_FINAL, dt=DT)
    return bundle, _make_check(out)


@pytest.fixture(scope="module")
def turtlebot(tmp_path_factory):
    """The TurtleBot3's bundle, written by the command line (with --bandwidth) and checked once."""
    out = tmp_path_factory.mktemp("burger") / "bundle"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        status = main(
            ["codegen", "--robot", BURGER, *BURGER_BASE, *BURGER_SIZES, "--bandwidth", "8", "--out", str(out)]
        )
    assert status == 0
    return out, printed.getvalue(), _make_check(out)


def _quintic(x0, d, T):
    def reference(t):
        u = ca.fmin(t / T, 1)
        return ca.DM(x0) + ca.DM(d) * (10 * u**3 - 15 * u**4 + 6 * u**5)

    return reference


def _tool(model: cm.WheeledRobot, q) -> np.ndarray:
    return np.array(model.robot.functions["tool_transform"](q)[0:3, 3]).ravel()


def _read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open(newline="", encoding="utf-8") as f:
        header, *rows = list(csv.reader(f))
    return header, np.array(rows, dtype=float)


def _compare_with_python(folder: Path, law, model: cm.WheeledRobot, q0) -> tuple[np.ndarray, object]:
    """The example's CSV against ``simulate_whole_body`` of the same law, reference (the tool
    moved by TRAVEL along x, yaw 0 at the start) and start; returns the table and the run."""
    header, table = _read_csv(folder / "example.csv")
    assert header == [
        "t",
        *(f"q_{n}" for n in model.joint_names),
        *(f"nu_{n}" for n in model.pseudo_velocity_names),
        *(f"tau_{n}" for n in model.actuated_names),
        "e_x",
        "e_y",
        "e_z",
    ]
    x0 = _tool(model, q0)
    reference = _quintic(x0, [TRAVEL, 0.0, 0.0], T_FINAL)
    run = simulate_whole_body(law, reference, q0, t_final=T_FINAL, dt=DT)
    n_x, n_act = model.n_q + model.n_nu, model.n_act
    assert table.shape == (run.t.size, 1 + n_x + n_act + 3) and run.t.size == round(T_FINAL / DT) + 1
    assert np.array_equal(table[:, 0], run.t)
    state = np.hstack([run.q, run.nu])
    assert np.array_equal(table[0, 1 : 1 + n_x], np.concatenate([q0, np.zeros(model.n_nu)]))  # q0, at rest
    assert np.max(np.abs(table[:, 1 : 1 + n_x] - state) / np.maximum(1.0, np.abs(state))) <= 1e-9
    tau = table[:, 1 + n_x : 1 + n_x + n_act]
    assert np.abs(tau[:-1] - run.tau).max() <= 1e-9 * max(1.0, np.abs(run.tau).max())
    assert np.abs(table[:, -3:] - run.e).max() <= 1e-9
    # The last row's torques are the law's output at the last state (not applied).
    last, _ = law(run.q[-1], run.nu[-1], x0 + [TRAVEL, 0.0, 0.0], np.zeros(3), np.zeros(3))
    assert np.abs(tau[-1] - last).max() <= 1e-9 * max(1.0, np.abs(last).max())
    return table, run


# ------------------------------------------------------------------ the bundle in C
@pytest.mark.needs_cc
def test_make_check_builds_strictly_runs_the_example_and_allocates_nothing(built):
    bundle, proc = built
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "warning" not in proc.stderr.lower(), proc.stderr
    compiles = [line for line in proc.stdout.splitlines() if line.startswith(CC) or " -o " in line]
    assert compiles and all("-Wall -Wextra -Werror" in line for line in compiles), proc.stdout
    assert "./example example.csv" in proc.stdout and (bundle.folder / "example.csv").exists()
    assert "heap allocations in 1000 steps: 0" in proc.stdout
    assert not list(bundle.folder.parent.rglob("PWNED")), "a name ran as code"
    assert set(bundle.work) == {"tool_reference", "whole_body", "plant_step"}


@pytest.mark.needs_cc
def test_the_example_is_simulate_whole_body_in_c(built, law, mobile, q0):
    bundle, proc = built
    assert proc.returncode == 0, proc.stdout + proc.stderr
    _, run = _compare_with_python(bundle.folder, law, mobile, q0)
    # Not a loop that stood still: the tool followed the move ahead, the base driving it (both
    # wheels turned by the distance over the radius).
    assert run.q[-1, 0] == pytest.approx(TRAVEL, abs=1e-4)
    np.testing.assert_allclose(run.q[-1, 3:5], TRAVEL / DRIVE.radius, atol=1e-3)
    assert np.abs(run.e).max() < 1e-4 and np.abs(run.e[-1]).max() < 1e-5
    # ./example prints on stdout what it writes into a file, and refuses extra arguments.
    printed = subprocess.run([str(bundle.folder / "example")], capture_output=True, text=True, check=True)
    assert printed.stdout == (bundle.folder / "example.csv").read_text(encoding="utf-8")
    usage = subprocess.run(
        [str(bundle.folder / "example"), "a", "b"], capture_output=True, text=True, check=False
    )
    assert usage.returncode == 2 and "usage" in usage.stderr


def _macros(header: str, prefix: str) -> list[tuple[str, int, str]]:
    found = re.findall(rf"^#define ({prefix}\w+) (\d+) /\* (\".*\") \*/$", header, flags=re.MULTILINE)
    return [(macro, int(i), c_string_value(literal)) for macro, i, literal in found]


@pytest.mark.needs_cc
def test_the_header_gives_the_sizes_and_names_of_q_nu_and_tau(built, mobile):
    bundle, _ = built
    header = (bundle.folder / "casadi_manip_bundle.h").read_text(encoding="utf-8")
    for prefix, names, count in (
        ("CASADI_MANIP_JOINT_", mobile.joint_names, "CASADI_MANIP_N_JOINTS"),
        ("CASADI_MANIP_NU_", mobile.pseudo_velocity_names, "CASADI_MANIP_N_NU"),
        ("CASADI_MANIP_TAU_", mobile.actuated_names, "CASADI_MANIP_N_TAU"),
    ):
        macros = _macros(header, prefix)
        assert [(i, n) for _, i, n in macros] == list(enumerate(names))  # the order, the names back
        assert len({m for m, _, _ in macros}) == len(names)
        assert all(c_identifier_problem(m) is None for m, _, _ in macros)
        assert f"#define {count} {len(names)}\n" in header
    assert f"#define CASADI_MANIP_N_X {mobile.n_q + mobile.n_nu}\n" in header
    assert '"wheel_l" (left wheel): a positive rate drives the base forward' in header
    assert '"wheel_r" (right wheel): a positive rate drives the base forward' in header
    assert "State (q, nu), not interleaved" in header
    whole_body = header[header.index("/* whole_body: 7 inputs, 2 outputs.") :]
    ports = re.findall(
        r"^ \*   (arg|res)\[(\d)\]  (\w+) ", whole_body[: whole_body.index("*/")], flags=re.MULTILINE
    )
    assert [p[2] for p in ports] == ["q", "nu", "x_ref", "xd_ref", "xdd_ref", "F", "p", "tau", "e"]
    check_reentrant((bundle.folder / "casadi_manip_bundle.c").read_text(encoding="utf-8"))


@pytest.mark.needs_cc
def test_the_readme_says_how_to_call_the_law_and_what_nu_is(built, mobile):
    bundle, _ = built
    readme = (bundle.folder / "README.md").read_text(encoding="utf-8")
    assert "`whole_body(q, nu, x_ref, xd_ref, xdd_ref, F, p) -> (tau, e)`" in readme
    assert "not interleaved" in readme and "qd = G(q) nu" in readme
    rows = re.findall(
        r"^\| (\d+) \| (.*) \| `(CASADI_MANIP_NU_\w+)` \| (.*) \| (.*) \|$", readme, flags=re.MULTILINE
    )
    assert [(int(i), markdown_value(n)) for i, n, *_ in rows] == list(enumerate(mobile.pseudo_velocity_names))
    assert rows[0][3] == "the left wheel's joint rate [rad/s]: positive drives forward"
    assert [float(r[4]) for r in rows] == [1.0] * mobile.n_nu  # the law's weights
    work = json.loads((bundle.folder / "work_sizes.json").read_text())
    table = re.findall(
        r"^\| `(\w+)` \| (\d+) \| (\d+) \| (\d+) \| (\d+) \| \d+ \|$", readme, flags=re.MULTILINE
    )
    assert {
        name: dict(zip(("sz_arg", "sz_res", "sz_iw", "sz_w"), map(int, s), strict=True)) for name, *s in table
    } == work


@pytest.mark.needs_cc
def test_the_bundle_is_deterministic(built, law, q0, tmp_path):
    bundle, _ = built
    again = write_wheeled_bundle(law, tmp_path / "again", q0=q0, t_final=T_FINAL, dt=DT)
    files = sorted(p.name for p in again.folder.iterdir())
    assert len(files) == 10 and "Makefile" in files and "CMakeLists.txt" in files
    assert all((bundle.folder / f).read_bytes() == (again.folder / f).read_bytes() for f in files)


@pytest.mark.needs_cc
@pytest.mark.skipif(
    shutil.which("cmake") is None, reason="cmake is not installed: the CMake build is not tested"
)
def test_the_cmake_build_has_the_same_check(built, tmp_path):
    bundle, _ = built
    subprocess.run(["cmake", "-S", str(bundle.folder), "-B", str(tmp_path)], check=True, capture_output=True)
    proc = subprocess.run(
        ["cmake", "--build", str(tmp_path), "--target", "check"], capture_output=True, text=True, check=False
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "heap allocations in 1000 steps: 0" in proc.stdout and (tmp_path / "example.csv").exists()


# ------------------------------------------------------------------ the command line
@pytest.mark.needs_cc
def test_codegen_base_on_the_turtlebot3_passes_make_check(turtlebot):
    out, printed, proc = turtlebot
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "heap allocations in 1000 steps: 0" in proc.stdout
    assert "whole-body law (bandwidth 8 rad/s)" in printed and "2000 steps" in printed
    assert "bandwidth `w` = 8.0 rad/s" in (out / "README.md").read_text()
    # The base alone moves the tool (the file's last link, the right wheel's) 0.1 m ahead.
    model = cm.WheeledRobot.from_urdf(
        BURGER,
        cm.DifferentialDrive(left="wheel_left_joint", right="wheel_right_joint", radius=0.033, track=0.160),
    )
    _compare_with_python(out, cm.whole_body_tracking(model, bandwidth=8.0), model, model.robot.q_home)


def _write_gains(tmp_path: Path) -> str:
    path = tmp_path / "gains.toml"
    path.write_text("Lam = 1.0\n")
    return str(path)


@pytest.mark.parametrize(
    ("extra", "base", "message"),
    [
        (["--controller", "adaptive"], True, "--controller: with --base the bundle runs the whole-body law"),
        (["--gains", "GAINS"], True, "--gains: with --base the bundle runs the whole-body law"),
        (["--controller", "impedance", "--gains", "GAINS"], True, "--controller and --gains: with --base"),
        (["--bandwidth", "5"], False, "--bandwidth is the whole-body law's, for a wheeled --base"),
    ],
)
def test_codegen_refuses_the_options_of_the_other_bundle(extra, base, message, tmp_path, capsys):
    extra = [_write_gains(tmp_path) if e == "GAINS" else e for e in extra]
    wheels = [*BURGER_BASE, *BURGER_SIZES] if base else []
    assert main(["codegen", "--robot", BURGER, *wheels, *extra, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("casadi-manip: error: ") and message in err, err
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------ refusals, before any work
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"controller": "whole_body"}, "controller must be"),
        (
            {"dt": 0.2, "t_final": 1.0},
            r"dt = 0.2 s \(--dt\): the whole-body law held over dt is unstable.* stable up to about dt = 0.1 s",
        ),
        ({"t_final": 1.0005}, "must be a positive multiple of dt"),
        ({"reference": lambda t: ca.vertcat(t, t, t), "offset": [0.1, 0, 0]}, "not both"),
        ({"reference": lambda t: ca.vertcat(t, t)}, "3 expressions"),
        ({"offset": [0.1, 0.0]}, "offset"),
        ({"q0": [0.0, 0.0]}, "q0"),
        ({"dt": -1e-3}, "dt"),
    ],
)
def test_bad_arguments_are_refused_before_anything_is_written(kwargs, match, law, tmp_path):
    kwargs = {"controller": law, **kwargs}
    with pytest.raises(ValueError, match=match):
        write_wheeled_bundle(out=tmp_path / "out", **kwargs)
    assert not (tmp_path / "out").exists()


def test_a_law_of_a_robot_without_wheels_takes_the_joint_space_bundle(mobile, tmp_path):
    law = cm.whole_body_tracking(mobile.robot)  # the chart's base driven in x, y and yaw
    with pytest.raises(
        ValueError, match="a whole-body law of a WheeledRobot.*joint-space bundle, write_bundle"
    ):
        write_wheeled_bundle(law, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_a_csv_column_named_with_a_line_break_is_quoted():
    """The example's CSV header had a column of a joint named with a line break unquoted, which
    split the row in two (``csv_row`` quoted commas and quotes only)."""
    from casadi_manip.codegen.encode import csv_row

    names = ["t", ARM["arm_2"], "a\rb", 'c,"d"']
    assert list(csv.reader(io.StringIO(csv_row(names) + "\n", newline=""))) == [names]
