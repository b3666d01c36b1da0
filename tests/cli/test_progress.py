"""Progress of the long runs (issue 13): one helper on tqdm, quiet library functions, bars only
on a terminal, status lines in logs, and the aligned tables of the command line."""

import fcntl
import os
import pty
import re
import struct
import subprocess
import sys
import termios

import casadi as ca
import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip._progress import CallbackBar, bar_for, ipopt_iterations, is_enabled, note, progress
from casadi_manip.cli.table import format_table


# ------------------------------------------------------------------ the helper
def test_a_bar_is_shown_only_on_a_terminal_unless_forced(capsys):
    with progress(3, desc="work", enabled=None) as bar:  # capsys: stderr is not a terminal
        bar.update(3)
    assert capsys.readouterr().err == ""
    with progress(3, desc="work", enabled=True) as bar:
        bar.update(3)
    err = capsys.readouterr().err
    assert "work" in err and "3/3" in err
    with progress(3, desc="work", enabled=False) as bar:
        bar.update(3)
    assert capsys.readouterr().err == ""


def test_a_progress_argument_is_false_true_or_a_bar(capsys):
    for quiet in (False, None):
        assert not is_enabled(quiet)
        with bar_for(quiet, 5, desc="quiet") as bar:
            bar.update(5)
        note("a status line", quiet)
    assert capsys.readouterr().err == ""
    assert is_enabled(True)
    with pytest.raises(
        ValueError, match=r"progress must be True, False or a progress bar \(a tqdm\), got int 3"
    ):
        is_enabled(3)
    with pytest.raises(
        ValueError, match=r"progress must be True, False or a progress bar \(a tqdm\), got str"
    ):
        is_enabled("yes")
    with progress(10, desc="shared", enabled=True) as shared:
        with bar_for(shared, 4) as bar:  # a bar passed in is that bar, left open
            assert bar is shared
            bar.update(4)
        assert not shared.disable and shared.n == 4
        note("a status line", shared)
    assert "a status line\n" in capsys.readouterr().err


def test_callback_adapter_sets_the_position_and_the_text(capsys):
    with progress(None, desc="solve", enabled=True) as bar:
        by_one = CallbackBar(bar)
        by_one()
        by_one()
        assert bar.n == 2
        at = CallbackBar(bar, lambda e: f"cost {e[1]:.3g}", lambda e: e[0])
        at((7, 0.5))
        assert bar.n == 7 and bar.postfix == "cost 0.5"
        at((3, 0.25))  # never backwards
        assert bar.n == 7


def test_ipopt_iterations_advance_the_bar_once_per_iterate(capsys):
    x = ca.SX.sym("x", 2)
    nlp = {"x": x, "f": (x[0] - 1) ** 2 + 100 * (x[1] - x[0] ** 2) ** 2, "g": x[0] + x[1]}
    with progress(None, desc="ipopt", enabled=True) as bar:
        callback = ipopt_iterations("rosenbrock_progress", 2, 1, 0, bar)
        solver = ca.nlpsol(
            "rosenbrock",
            "ipopt",
            nlp,
            {"iteration_callback": callback, "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"},
        )
        solver(x0=[0, 0], lbg=-10, ubg=10)
    iterations = solver.stats()["iter_count"]
    assert iterations > 5 and bar.n == iterations + 1  # iteration 0 is the starting point
    assert "objective" in bar.postfix


# ------------------------------------------------------------ the library is quiet
def test_the_fit_is_quiet_by_default_and_counts_every_start(capfd):
    robot = cm.MobileManipulator("eq39")
    cm.fit_operating_point(robot, n_starts=2)
    assert capfd.readouterr().err == ""
    with progress(None, enabled=True) as bar:
        results = cm.search_readings(cm.paper.reading_family()[:3], n_starts=2, progress=bar)
    assert len(results) == 3 and bar.n == 6
    with pytest.raises(ValueError, match="progress must be True, False or a progress bar"):
        cm.fit_operating_point(robot, n_starts=1, progress="on")


def test_point_to_point_shows_its_size_and_the_iterations(capfd):
    from casadi_manip.optimal import point_to_point
    from casadi_manip.optimal.point_to_point import SolverBar

    start, goal = [0, 0.1, 0.1, 0.1], [0.2, 0.3, 0.2, 0.1]
    robot = cm.MobileManipulator("consistent")
    point_to_point(
        robot, start, goal, N=8, max_iter=5, on_failure="return"
    )  # stopped at the limit, on purpose
    assert capfd.readouterr().err == ""  # quiet by default
    with SolverBar("p2p", enabled=True) as shown:
        res = point_to_point(robot, start, goal, N=8, max_iter=5, progress=shown, on_failure="return")
        bar = shown.bar.bar
        assert bar.n == res.iterations == 5 and not bar.disable
    err = capfd.readouterr().err
    assert "p2p: building N=8 intervals" in err and "IPOPT stops after 5 iterations" in err
    assert "p2p: iteration 0 at" in err and "constraint violation" in err and "p2p: IPOPT: 5it" in err
    res = point_to_point(
        robot, start, goal, N=8, max_iter=2, progress=True, on_failure="return"
    )  # not a terminal
    err = capfd.readouterr().err
    assert "point_to_point: building N=8" in err and "\r" not in err


def test_identify_counts_its_stages(capfd):
    from casadi_manip.analysis import exciting_trajectory, identify

    robot = cm.Robot.from_urdf(
        os.path.join(os.path.dirname(os.path.dirname(__file__)), "data", "robots", "double_pendulum.urdf")
    )
    ex = exciting_trajectory(robot, harmonics=3, period=4.0)
    assert capfd.readouterr().err == ""
    t = np.arange(1500) * 2e-3
    q, qd, qdd = ex.trajectory.evaluate(t)
    tau = np.array([robot.inverse_dynamics(*s) for s in zip(q, qd, qdd, strict=False)])
    identify(robot, t, q, tau)
    assert capfd.readouterr().err == ""
    with progress(5, enabled=True) as bar:
        identify(robot, t, q, tau, progress=bar)
    assert bar.n == 5 and bar.postfix == "held-out prediction"
    with progress(None, enabled=True) as bar:
        exciting_trajectory(robot, harmonics=3, period=4.0, max_iter=20, progress=bar)
    assert 1 <= bar.n <= 21


def test_the_monte_carlo_counts_every_run(capfd):
    from casadi_manip.studies.firing import RecoilDistribution
    from casadi_manip.studies.montecarlo import MonteCarlo

    study = MonteCarlo(
        robot=cm.MobileManipulator("consistent"),
        controllers=("impedance",),
        t_final=0.2,
        distribution=RecoilDistribution(n_shots=1, first_shot=(0.05, 0.06)),
        chunk=4,
    )
    study.run(10, 0)
    assert capfd.readouterr().err == ""
    with progress(None, enabled=True) as bar:
        study.run(10, 0, progress=bar)
    assert bar.n == 10 and bar.postfix == "impedance"


# ------------------------------------------------------------------ the CLI
def test_tables_are_aligned_on_their_widest_cell():
    lines = format_table(["name", "value"], [("a", "1.5"), ("longer name", "-20")]).splitlines()
    assert lines == ["name         value", "-----------  -----", "a              1.5", "longer name    -20"]
    assert format_table(["x"], [("1",)], indent="  ").splitlines() == ["  x", "  -", "  1"]
    with pytest.raises(ValueError, match="every row must have 2 cells"):
        format_table(["a", "b"], [("1",)])
    with pytest.raises(ValueError, match="align must be 2 characters"):
        format_table(["a", "b"], [("1", "2")], align="<^")


def _fit_cli(stderr):
    return subprocess.run(
        [sys.executable, "-m", "casadi_manip.cli", "fit-operating-point", "--starts", "1"],
        stdout=subprocess.PIPE,
        stderr=stderr,
        text=True,
        timeout=300,
        check=True,
    )


def test_fit_operating_point_prints_an_aligned_table_and_a_bar_on_a_terminal():
    piped = _fit_cli(subprocess.PIPE)
    assert piped.stderr == ""  # a log gets no bar
    lines = piped.stdout.splitlines()
    head = next(i for i, line in enumerate(lines) if line.startswith("reading of Eqs. 22-31"))
    table = lines[head : head + 18]
    assert set(table[1]) <= {"-", " "}
    rules = list(re.finditer(r"-+", table[1]))
    ends = {m.end() for m in rules[1:]}
    for row in table[2:]:  # every number ends where its column's rule ends
        cells = {m.end() for m in re.compile(r"-?\d\.\d+(e[+-]\d+)?").finditer(row, rules[0].end())}
        assert cells == ends, row
    leader, follower = pty.openpty()
    fcntl.ioctl(follower, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 160, 0, 0))  # a 160-column terminal
    try:
        _fit_cli(follower)
        os.close(follower)
        chunks = []
        while True:
            try:
                data = os.read(leader, 65536)
            except OSError:  # the terminal closed
                break
            if not data:
                break
            chunks.append(data)
    finally:
        os.close(leader)
    shown = b"".join(chunks).decode(errors="replace")
    assert "fit Eq. 39" in shown and "16/16" in shown and "start/s" in shown, shown[-500:]
