"""Point-to-point moves under hostile input: refused up front, or stopped at a limit with IPOPT's
real status (issue 12).

Measured on 2 cores (paper's robot, default move): the holding-torque and memory checks take
under 1 ms; N = 10 with 5 substeps runs about 0.1 s per IPOPT iteration after a 1.5 s build.
"""

import csv
import dataclasses
import io
import json
import os
import re
import signal
import subprocess
import sys

import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.cli import optimize as cli_optimize
from casadi_manip.cli.main import main
from casadi_manip.cli.optimize import DEFAULT_GOAL, DEFAULT_START
from casadi_manip.optimal import memory_needed, point_to_point
from tests.cli.test_inputs import CLI_WITH_SIGINT

ptp = sys.modules["casadi_manip.optimal.point_to_point"]
START, GOAL = np.array(DEFAULT_START), np.array(DEFAULT_GOAL)
#: No solve here runs against the clock (tests/conftest.py): the limits are iterations and the
#: time limit's plumbing is checked without it.
pytestmark = pytest.mark.usefixtures("no_wall_clock")
#: Holding torques of the paper's robot's th2 at the default start and goal [N m].
G_TH2_START, G_TH2_GOAL = 1.945, 1.633

_SLIDER = """<?xml version="1.0"?>
<robot name="lift">
  <link name="base"/>
  <link name="carriage"><inertial><mass value="0.5"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <joint name="lift" type="prismatic"><parent link="base"/><child link="carriage"/><axis xyz="0 0 1"/>
    <limit lower="0" upper="0.5" effort="1" velocity="1"/></joint>
</robot>
"""


@pytest.fixture(scope="module")
def consistent():
    return cm.MobileManipulator("consistent")


@pytest.fixture
def no_solve(monkeypatch):
    """Fail the test if point_to_point builds the problem or calls IPOPT."""

    def boom(*args, **kwargs):
        raise AssertionError("the problem was built: the refusal must come before any work")

    monkeypatch.setattr(ptp, "rk4_interval", boom)
    monkeypatch.setattr(ptp.ca, "Opti", boom)


def _refused(fn, *args, **kwargs):
    """The message of the ValueError ``fn`` raises (with ``no_solve``: before any work)."""
    with pytest.raises(ValueError) as info:
        fn(*args, **kwargs)
    return str(info.value)


# ------------------------------------------------------------------ refused up front
@pytest.mark.parametrize("limit", [1e-3, 0.01, 1.9])
def test_torque_limit_below_gravity_at_the_start_is_refused_before_solving(
    consistent, no_solve, limit
):  # gh-12
    message = _refused(point_to_point, consistent, START, GOAL, torque_limit=limit, N=10)
    assert message.startswith(
        f"holding the start q_start (--start) at rest needs {G_TH2_START} N m at joint th2 "
        f"(gravity), more than the torque limit {limit:.4g} N m (torque_limit, --torque-limit)"
    )


def test_torque_limit_below_gravity_at_the_goal_is_refused(consistent, no_solve):  # gh-12
    # from the goal (1.633 N m, within 1.8) back to the start (1.945 N m, above it)
    message = _refused(point_to_point, consistent, GOAL, START, torque_limit=1.8)
    assert f"holding the goal q_goal (--goal) at rest needs {G_TH2_START} N m at joint th2" in message
    assert "more than the torque limit 1.8 N m" in message


def test_per_joint_limit_names_the_joint_that_cannot_hold(consistent, no_solve):  # gh-12
    message = _refused(point_to_point, consistent, START, GOAL, torque_limit=[10, 10, 10, 0.3])
    assert "needs 0.4807 N m at joint th3 (gravity), more than the torque limit 0.3 N m" in message


def test_holding_check_counts_the_wrench(consistent, no_solve):  # gh-12
    message = _refused(
        point_to_point, consistent, START, GOAL, torque_limit=10.0, wrench=[0, 0, -100, 0, 0, 0]
    )
    assert "(gravity and the wrench), more than the torque limit 10 N m" in message


def test_holding_check_of_a_prismatic_joint_is_in_newtons(tmp_path, no_solve):  # gh-12
    urdf = tmp_path / "lift.urdf"
    urdf.write_text(_SLIDER)
    lift = cm.Robot.from_urdf(str(urdf))
    # effort 1 N < 0.5 kg x 9.81 m/s^2 = 4.905 N (given: the default would be raised, gh-19)
    message = _refused(point_to_point, lift, [0.1], [0.3], torque_limit=1.0)
    assert "needs 4.905 N at joint lift (gravity), more than the torque limit 1 N (torque_limit" in message


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"N": 10**7}, r"^N=10000000 \(--N\) would need about [\d.]+ TB of memory, more than half the"),
        (
            {"N": 10, "substeps": 10**6},
            r"^N=10 \(--N\) with substeps=1000000 would need about [\d.]+ TB of memory",
        ),
        (
            {"N": 10, "substeps": 10**6, "ipopt_options": {"hessian_approximation": "limited-memory"}},
            r"substeps=1000000 would need about [\d.]+ TB",
        ),
    ],
)
def test_problem_too_large_for_memory_is_refused_before_building(
    consistent, no_solve, kwargs, message
):  # gh-12
    assert re.search(message, _refused(point_to_point, consistent, START, GOAL, **kwargs))


# The peak memory of the process image (VmHWM; ru_maxrss would start at the parent's size at fork).
_MEASURE = """
import sys
import casadi_manip as cm
from casadi_manip.optimal import point_to_point

def peak():
    with open("/proc/self/status") as f:
        return next(1024 * int(line.split()[1]) for line in f if line.startswith("VmHWM:"))

robot = cm.MobileManipulator("consistent")
base = peak()
point_to_point(robot, [0, 0.1, 0.1, 0.1], [0.45, 1.0, 0.5, 0.3], N=int(sys.argv[1]), substeps=int(sys.argv[2]),
               max_iter=2, time_limit=1e20, ipopt_options={"hessian_approximation": sys.argv[3]}, on_failure="return")
print(peak() - base)
"""


@pytest.mark.parametrize(
    "N,substeps,hessian", [(10, 8, "exact"), (400, 1, "exact"), (10, 8, "limited-memory")]
)
@pytest.mark.skipif(not os.path.exists("/proc/self/status"), reason="reads VmHWM from /proc")
def test_memory_estimate_is_generous_but_honest(consistent, N, substeps, hessian):  # gh-12
    proc = subprocess.run(
        [sys.executable, "-c", _MEASURE, str(N), str(substeps), hessian],
        capture_output=True,
        text=True,
        check=True,
    )
    measured = float(proc.stdout.split()[-1])
    estimate = memory_needed(consistent, N, substeps, hessian)
    assert measured <= estimate <= 3 * measured + 64e6, (measured, estimate)


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"max_iter": 0}, "max_iter must be an integer >= 1"),
        ({"max_iter": 2.5}, "max_iter must be an integer"),
        ({"max_iter": True}, "max_iter must be an integer"),
        ({"max_iter": "10"}, "max_iter must be an integer"),
        ({"time_limit": 0}, "time_limit must be positive"),
        ({"time_limit": float("nan")}, "time_limit must be positive"),
        ({"time_limit": "5"}, "time_limit must be positive"),
        ({"torque_limit": "1e-3"}, "torque_limit must be positive"),
        ({"torque_limit": True}, "torque_limit must be positive"),
        ({"torque_limit": [1, 2, np.nan, 4]}, "torque_limit must be finite"),
        ({"torque_limit": [1, 2, 0, 4]}, "torque_limit must be positive"),
        ({"progress": 3}, "progress must be a callable"),
        (
            {"ipopt_options": {"max_iter": 3}, "max_iter": 4},
            r"give max_iter or ipopt_options\['max_iter'\], not both",
        ),
        ({"ipopt_options": {"max_wall_time": 3}, "time_limit": 4}, "give time_limit or ipopt_options"),
        ({"ipopt_options": {1: 2}}, "ipopt_options must be a dict with option names"),
        ({"ipopt_options": [("max_iter", 3)]}, "ipopt_options must be a dict"),
        ({"objective": None}, "objective must be one of"),
        ({"N": "50"}, "N must be an integer"),
        ({"substeps": 2.0}, "substeps must be an integer"),
        ({"on_failure": "hold"}, "on_failure must be one of 'raise', 'return'"),  # gh-17
        ({"p": -np.ones(40)}, "p does not describe a valid robot: body 'chassis'"),  # gh-17
    ],
)
def test_bad_arguments_are_refused_naming_them(consistent, no_solve, kwargs, message):  # gh-12
    with pytest.raises(ValueError, match=message):
        point_to_point(consistent, START, GOAL, **kwargs)


def test_robot_of_the_wrong_type_is_a_value_error(no_solve):  # gh-12
    with pytest.raises(ValueError, match="robot must be a DynamicsModel, got str"):
        point_to_point("consistent", START, GOAL)


def test_option_ipopt_refuses_is_a_value_error_not_an_opti_message(consistent):  # gh-12
    with pytest.raises(ValueError, match=r"ipopt_options\['no_such_option'\] = 1: ipopt refuses it") as info:
        point_to_point(consistent, START, GOAL, N=5, ipopt_options={"no_such_option": 1})
    assert "Opti stack" not in str(info.value)


# ------------------------------------------------------------------ stopped at a limit
def test_iteration_limit_reports_ipopt_status(consistent):  # gh-12
    seen = []
    res = point_to_point(consistent, START, GOAL, N=10, max_iter=3, progress=seen.append, on_failure="return")
    assert not res.success and res.status == "Maximum_Iterations_Exceeded"
    assert res.iterations == 3 and res.max_iter == 3
    assert "iteration limit max_iter=3 (--max-iter)" in res.message
    assert res.q.shape == (11, 4) and np.all(np.isfinite(res.tau))  # the last iterate
    # progress: the size first, then one report per iteration 0..3
    assert seen[0].stage == "build" and seen[0].N == 10 and seen[0].memory_bytes > 0
    assert [p.iteration for p in seen[1:]] == [0, 1, 2, 3] and all(p.stage == "iterate" for p in seen[1:])
    assert all(np.isfinite(p.cost) and p.infeasibility >= 0 for p in seen[1:])
    assert seen[-1].cost == pytest.approx(res.cost, rel=1e-6)


def test_time_limit_reaches_ipopt_and_its_status_names_the_option(consistent):  # gh-12
    """Without the clock: time_limit is IPOPT's max_wall_time (default DEFAULT_TIME_LIMIT), the
    result carries the limit it ran under, and a result stopped by it names time_limit and
    --time-limit (IPOPT's own Maximum_WallTime_Exceeded is its business, not timed here)."""
    assert ptp._ipopt_options(None, None, 0.25)["max_wall_time"] == 0.25
    assert ptp._ipopt_options(None, None, None)["max_wall_time"] == ptp.DEFAULT_TIME_LIMIT
    res = point_to_point(consistent, START, GOAL, N=10, max_iter=2, time_limit=1e19, on_failure="return")
    assert res.status == "Maximum_Iterations_Exceeded" and res.time_limit == 1e19
    wall = "Maximum_WallTime_Exceeded"
    stopped = dataclasses.replace(res, status=wall, ipopt_status=wall, time_limit=1e-3)
    assert stopped.message.startswith(f"IPOPT {wall} after 2 iterations")
    assert "time limit time_limit=0.001 s (--time-limit)" in stopped.message
    assert "iteration limit" not in stopped.message


# ------------------------------------------------------------------ the command line
def _cli(argv, capsys):
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own exit, whichever way main forwards it
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize(
    "argv,option,message",
    [
        (["--torque-limit", "0.01", "--N", "10"], "--torque-limit", "needs 1.945 N m at joint th2"),
        (["--torque-limit", "1e-3"], "--torque-limit", "more than the torque limit 0.001 N m"),
        (["--N", "10000000"], "--N", "would need about"),
        (["--N", "1e7"], "--N", "would need about"),
        (["--N", "1"], "--N", "--N must be an integer >= 2"),
        (["--N", "2.5"], "--N", "--N must be an integer"),
        (["--N", "1e400"], "--N", "--N must be"),
        (["--max-iter", "0"], "--max-iter", "positive integer"),
        (["--max-iter", "ten"], "--max-iter", "positive integer"),
        (["--time-limit", "nan"], "--time-limit", "positive and finite"),
        (["--time-limit", "-5"], "--time-limit", "positive and finite"),
        (["--duration", "inf", "--objective", "min_effort"], "--duration", "positive and finite"),
        (["--torque-limit", "-1"], "--torque-limit", "positive"),
    ],
)
def test_cli_bad_input_exits_2_naming_the_option(tmp_path, capsys, no_solve, argv, option, message):  # gh-12
    out = tmp_path / "opt"
    code, _, err = _cli(["optimize", "--out", str(out), *argv], capsys)
    assert code == 2 and option in err and message in err, err
    assert not out.exists()


def test_cli_help_shows_the_limits_and_their_defaults(capsys, monkeypatch):  # gh-12
    monkeypatch.undo()  # the shipped defaults, not no_wall_clock's
    with pytest.raises(SystemExit) as info:
        main(["optimize", "--help"])
    assert info.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "--max-iter MAX_ITER IPOPT's iteration limit (default: 1000)" in text
    assert "--time-limit SECONDS wall-time limit of the IPOPT solve [s] (default: 300.0)" in text


def _stopped_by_the_clock(monkeypatch, passed: dict):
    """Make the CLI's solve stop as if by --time-limit, without the clock: the real solve, two
    iterations, its result given the wall-time status and the limit the CLI passed."""
    real = cli_optimize.point_to_point

    def solve(*args, **kwargs):
        passed.update(kwargs)
        res = real(*args, **{**kwargs, "max_iter": 2, "time_limit": None})
        wall = "Maximum_WallTime_Exceeded"
        return dataclasses.replace(res, status=wall, ipopt_status=wall, time_limit=kwargs["time_limit"])

    monkeypatch.setattr(cli_optimize, "point_to_point", solve)


@pytest.mark.parametrize(
    "argv,status,reason",
    [
        (["--max-iter", "2"], "Maximum_Iterations_Exceeded", "iteration limit max_iter=2 (--max-iter)"),
        (
            ["--time-limit", "0.001"],
            "Maximum_WallTime_Exceeded",
            "time limit time_limit=0.001 s (--time-limit)",
        ),
    ],
)
def test_cli_solver_limit_exits_1_with_ipopt_status(
    tmp_path, capsys, monkeypatch, argv, status, reason
):  # gh-12
    passed: dict = {}
    if "--time-limit" in argv:
        _stopped_by_the_clock(monkeypatch, passed)
    out = tmp_path / "opt"
    code, stdout, err = _cli(["optimize", "--out", str(out), "--N", "10", *argv], capsys)
    assert code == 1
    assert f"casadi-manip: error: IPOPT {status} after" in err and reason in err
    assert "optimize: building N=10 intervals" in err  # the progress, on stderr
    data = json.loads((out / "result.json").read_text())  # the last iterate is written
    assert data["status"] == status and data["success"] is False and reason in data["message"]
    assert status in stdout
    if "--time-limit" in argv:
        assert passed["time_limit"] == 0.001  # the option reaches the solver


def test_cli_ctrl_c_during_the_solve_exits_130(tmp_path):  # gh-12
    out = tmp_path / "opt"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-c",
            CLI_WITH_SIGINT,
            "optimize",
            "--out",
            str(out),
            "--N",
            "100",
            "--time-limit",
            "1e20",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
    )
    try:
        for line in proc.stderr:  # wait until IPOPT iterates
            if "optimize: iteration 0" in line:
                break
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate()
    finally:
        proc.kill()
    assert proc.returncode == 130 and "interrupted" in err, err
    assert not out.exists()


# ------------------------------------------------------------------ gh-19: the robot's own limits
# Measured on 2 cores: the Panda's min-time moves of these tests (N = 12, one RK4 substep) take 3 to
# 8 s each; a 0.3 rad move of panda_joint1 keeps the other joints within 0.08 rad of their start
# (N = 12; 0.13 rad without the path term, 1.31 rad without it and without velocity limits, as
# before gh-19); every node of a min-time move is within 1e-6 of the velocity limits.
PANDA = os.path.join(os.path.dirname(os.path.dirname(__file__)), "data", "robots", "panda.urdf")
#: IPOPT's iterates stay within the bounds of the variables up to its bound_relax_factor (1e-8).
RATE_TOL = 1e-6


@pytest.fixture(scope="module")
def panda():
    return cm.Robot.from_urdf(PANDA, tool="panda_hand")


@pytest.fixture(scope="module")
def panda_move(panda):
    """The CLI's default move of the Panda (every joint 0.3 rad or 0.02 m), minimum time."""
    from casadi_manip.cli.optimize import default_move

    start, goal = default_move(panda)
    return point_to_point(panda, start, goal, N=12)


def test_velocity_limits_from_the_urdf_hold_at_every_node(panda, panda_move):  # gh-19
    res = panda_move
    limit = np.asarray(panda.velocity_limit)
    assert res.success and np.array_equal(res.velocity_limit, limit)
    peak = np.abs(res.qd).max(axis=0)
    assert np.all(peak <= limit * (1 + RATE_TOL)), (peak, limit)  # at every node
    # they bind: minimum time runs the arm joints at their limits (the former problem: 79 rad/s)
    assert np.all(peak[:7] >= limit[:7] * (1 - 1e-2)), (peak, limit)
    assert np.all(np.abs(res.tau) <= res.torque_limit * (1 + RATE_TOL))
    assert not res.violations and res.status == "Solve_Succeeded" and res.ipopt_status == res.status


def test_velocity_limit_argument_overrides_the_urdf(panda):  # gh-19
    start = np.array(panda.q_home)
    goal = start.copy()
    goal[0] += 0.3
    res = point_to_point(panda, start, goal, N=10, velocity_limit=1.0)
    assert res.success and np.array_equal(res.velocity_limit, np.ones(panda.n_dof))
    assert np.abs(res.qd).max() <= 1.0 + RATE_TOL
    assert np.abs(res.qd[:, 0]).max() >= 1.0 - 1e-3  # the slower limit binds ...
    assert res.T > 0.3  # ... and the move takes longer than 0.3 rad at 1 rad/s


def test_joints_the_move_does_not_need_stay_still(panda):  # gh-19
    start = np.array(panda.q_home)
    goal = start.copy()
    goal[0] += 0.3  # panda_joint1 alone
    res = point_to_point(panda, start, goal, N=12)
    assert res.success
    others = np.abs(res.q[:, 1:] - start[1:]).max()
    assert others < 0.1, others  # 0.08 rad; 1.3 rad without velocity limits and path term, before gh-19
    assert np.abs(res.q[:, 0] - start[0]).max() <= 0.3 + 1e-6  # no overshoot of the moved joint


def test_acceleration_limits_from_a_drake_urdf_hold_at_both_ends_of_every_interval(tmp_path):  # gh-19
    urdf = tmp_path / "lift.urdf"
    urdf.write_text(
        _SLIDER.replace(
            '<robot name="lift">', '<robot name="lift" xmlns:drake="http://drake.mit.edu">'
        ).replace('effort="1" velocity="1"/>', 'effort="20" velocity="1" drake:acceleration="4"/>')
    )
    lift = cm.Robot.from_urdf(str(urdf))
    assert lift.acceleration_limit.tolist() == [4.0]
    res = point_to_point(lift, [0.1], [0.3], N=10)
    assert res.success and res.acceleration_limit.tolist() == [4.0]
    # the accelerations of the model at both ends of every interval, with the interval's torque
    f = lift.functions["forward_dynamics"]
    p, F = lift.inertial_parameters(), np.zeros(lift.n_wrench)
    qdd = [float(f(res.q[k + j], res.qd[k + j], res.tau[k], F, p)) for k in range(10) for j in (0, 1)]
    assert max(map(abs, qdd)) <= 4.0 * (1 + 1e-5) and res.peak_qdd[0] == pytest.approx(max(map(abs, qdd)))
    assert max(map(abs, qdd)) >= 4.0 * (1 - 1e-3)  # it binds: 20 N could give 40 - 9.81 m/s^2
    # the triangle of 0.2 m at 4 m/s^2 takes 2 sqrt(0.2 / 4) = 0.447 s, the shortest possible
    assert res.T >= 0.447 * (1 - 1e-3)


@pytest.mark.parametrize(
    "kwargs,message",
    [
        (
            {"objective": "min_effort", "T": 0.1, "velocity_limit": 1.0},
            (
                r"moving joint th1 by 0.9 rad from rest to rest takes at least 0.9 s within its velocity "
                r"limit 1 rad/s \(velocity_limit, --velocity-limit\), not less than the duration T = 0.1 s "
                r"\(T, --duration\)"
            ),
        ),
        (
            {"acceleration_limit": [1, 1, 1, 1e-4]},
            (
                r"moving joint th3 by 0.2 rad .* within its acceleration limit 0.0001 rad/s\^2 "
                r"\(acceleration_limit, --acceleration-limit\), not less than the longest T_bounds\[1\] = 10 s"
            ),
        ),
        ({"velocity_limit": 0.0}, "velocity_limit must be > 0"),
        ({"velocity_limit": [1, 2, np.nan, 4]}, r"velocity_limit must be positive \(inf for no limit\)"),
        ({"velocity_limit": [1, 2]}, r"velocity_limit must be a scalar or have shape \(4,\)"),
        ({"acceleration_limit": "fast"}, "acceleration_limit must be a real number"),
    ],
)
def test_limits_no_move_can_keep_are_refused_before_any_work(consistent, no_solve, kwargs, message):  # gh-19
    assert re.search(message, _refused(point_to_point, consistent, START, GOAL, **kwargs))


def test_a_solution_beyond_a_limit_is_not_a_success(consistent):  # gh-19
    # IPOPT told to relax its bounds by 1 % (and to tolerate that): it reports success with the
    # torques 1 % beyond them
    relaxed = {"bound_relax_factor": 0.01, "honor_original_bounds": "no", "constr_viol_tol": 0.1}
    res = point_to_point(consistent, START, GOAL, N=10, ipopt_options=relaxed, on_failure="return")
    assert res.ipopt_status == "Solve_Succeeded" and np.abs(res.tau).max() > 10.0 * (1 + 1e-3)
    assert not res.success and res.status == "Constraint_Violated"
    assert re.match(r"joint th\d.s \|torque\| reaches 10.0\d+ N m", res.violations[0]), res.violations
    assert "above its limit 10 N m (torque_limit, --torque-limit)" in res.message
    with pytest.raises(cm.SolverError, match=r"IPOPT Solve_Succeeded .* but its solution breaks") as info:
        point_to_point(consistent, START, GOAL, N=10, ipopt_options=relaxed)
    assert info.value.status == "Constraint_Violated" and "torque_limit" in str(info.value)


def test_a_solution_off_its_dynamics_is_not_a_success(consistent):  # gh-19
    # IPOPT told to accept any point: it stops at the initial guess, whose nodes break the dynamics
    loose = {"tol": 1e20, "constr_viol_tol": 1e20, "dual_inf_tol": 1e20, "compl_inf_tol": 1e20}
    res = point_to_point(consistent, START, GOAL, N=10, ipopt_options=loose, on_failure="return")
    assert res.ipopt_status == "Solve_Succeeded" and res.status == "Constraint_Violated"
    assert "off the RK4 step of the dynamics from node" in res.message


def test_infeasible_limits_raise_naming_the_limits(consistent):  # gh-19
    # th1 turns 0.9 rad at 1 rad/s in 0.95 s: it must reach 1 rad/s within 0.025 s, which takes
    # about 2 N m of its inertia, not 0.3 (the rates alone allow it: no refusal up front)
    limits = {"velocity_limit": 1.0, "torque_limit": [10, 0.3, 10, 10]}
    with pytest.raises(cm.SolverError) as info:
        point_to_point(consistent, START, GOAL, objective="min_effort", T=0.95, N=6, **limits)
    message = str(info.value)
    assert info.value.status == "Infeasible_Problem_Detected", message
    assert "the limits of torque, position, velocity and time may not allow this move" in message
    assert "a larger torque limit (torque_limit, --torque-limit)" in message
    assert "larger velocity limits (velocity_limit, --velocity-limit, --velocity-scale)" in message
    assert "a longer duration (T, --duration)" in message


def test_the_default_torque_limit_holds_the_12_joint_tree(no_solve):  # gh-19
    from casadi_manip.cli.optimize import default_move
    from casadi_manip.optimal import HOLDING_MARGIN, LimitWarning
    from casadi_manip.optimal.limits import default_torque_limit, holding_torques
    from tests.reference.robots import tree_urdf

    tree = cm.Robot.from_urdf(tree_urdf())
    start, goal = default_move(tree)
    own = default_torque_limit(tree)
    need = np.abs(holding_torques(tree, start)).ravel()
    assert own[1] == pytest.approx(13.34, abs=5e-3) and need[1] > 134.0  # m02: refused before gh-19
    # no refusal: the checks pass and the problem is built (stopped there by no_solve)
    with (
        pytest.warns(LimitWarning, match=r"m02 13.34 -> 268.7 N") as seen,
        pytest.raises(AssertionError, match="the problem was built"),
    ):
        point_to_point(tree, start, goal)
    assert "give torque_limit (--torque-limit) to choose" in str(seen[0].message)
    line = start + np.linspace(0, 1, 11)[:, None] * (goal - start)
    limit = default_torque_limit(tree, hold=line)
    held = np.abs(holding_torques(tree, line)).max(axis=0)
    assert np.all(limit >= held) and np.all((limit == own) | (limit == HOLDING_MARGIN * held))
    with pytest.raises(ValueError, match="needs 134.4 N at joint m02"):  # a limit given is never raised
        point_to_point(tree, start, goal, torque_limit=own)


def test_casadi_warnings_during_a_solve_become_one_explained_warning(capfd):  # gh-19
    import casadi as ca

    from casadi_manip.optimal import EvaluationWarning

    x = ca.SX.sym("x")
    solver = ca.nlpsol(
        "nan",
        "ipopt",
        {"x": x, "f": (x - 3) ** 2, "g": ca.sqrt(x)},
        {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes"},
    )

    def solve():
        with ptp._explained_warnings():
            solver(x0=-1.0, lbg=0.0, ubg=10.0)
            print("kept", file=sys.stderr)  # anything else still reaches stderr

    explained = (
        r"the dynamics were not finite at \d+ of the points IPOPT tried \(CasADi: 'nan:nlp_.*NaN detected"
    )
    with pytest.warns(EvaluationWarning, match=explained + ".*IPOPT steps back"):
        solve()
    err = capfd.readouterr().err
    assert "CasADi" not in err and "WARNING" not in err and "kept" in err


# ------------------------------------------------------------------ gh-19: the per-joint summary
def _result(names, units=None):
    n = len(names)
    return ptp.PointToPointResult(
        success=True,
        status="Solve_Succeeded",
        objective="min_time",
        cost=1.0,
        torque_limit=np.full(n, 5.0),
        max_abs_torque=4.0,
        solve_time_s=1.0,
        T=1.0,
        t=np.linspace(0, 1, 3),
        q=np.zeros((3, n)),
        qd=np.tile(np.arange(1.0, n + 1), (3, 1)),
        tau=np.full((2, n), -4.0),
        q_start=np.zeros(n),
        q_goal=np.full(n, 0.3),
        joint_bounds=np.tile([-1.0, 1.0], (n, 1)),
        joint_names=tuple(names),
        velocity_limit=np.r_[np.full(n - 1, 10.0), np.inf],
        acceleration_limit=np.full(n, np.inf),
        peak_qdd=np.full(n, 7.0),
        joint_units=units or ("rad",) * n,
    )


def test_the_summary_lists_every_joint(panda, panda_move):  # gh-19
    rows = panda_move.joints()
    assert [r["name"] for r in rows] == list(panda.joint_names)
    for row, v, tau in zip(rows, panda.velocity_limit, panda_move.torque_limit, strict=True):
        assert row["velocity_limit"] == v and row["torque_limit"] == tau
        assert row["peak_qd"] <= v * (1 + RATE_TOL) and row["acceleration_limit"] is None
    assert rows[-1]["unit"] == "m" and rows[0]["unit"] == "rad"
    text = panda_move.report()
    lines = text.splitlines()
    assert len(lines) == panda.n_dof + 1 and lines[0].split()[0] == "joint"
    for name, v, line in zip(panda.joint_names, panda.velocity_limit, lines[1:], strict=True):
        assert line.startswith(name) and f" {v:.4g} " in line, line
    csv_rows = list(csv.DictReader(io.StringIO(panda_move.report("csv"))))
    assert [r["name"] for r in csv_rows] == list(panda.joint_names)
    assert float(csv_rows[0]["peak_qd"]) == pytest.approx(np.abs(panda_move.qd[:, 0]).max(), rel=1e-15)
    assert csv_rows[0]["acceleration_limit"] == ""  # none
    data = json.loads(json.dumps(panda_move.as_dict()))
    assert data["acceleration_limit"] == [None] * panda.n_dof and data["velocity_limit"][0] == 2.175


def test_the_summary_encodes_joint_names_for_where_they_go():  # gh-19
    hostile = ["a|b `c`", 'q"1,2\n*x*', "\x1b[31mred"]
    res = _result(hostile)
    md = res.report("markdown").splitlines()
    assert len(md) == 2 + 3 and all(line.count("|") - line.count("\\|") == 10 for line in md)
    assert "a\\|b \\`c\\`" in md[2] and "&#10;" in md[3] and "\x1b" not in "".join(md)
    rows = list(csv.reader(io.StringIO(res.report("csv"))))
    assert [r[0] for r in rows[1:]] == hostile  # quoted, read back exactly
    assert (
        rows[1][rows[0].index("velocity_limit")] == "10.0" and rows[3][rows[0].index("velocity_limit")] == ""
    )
    text = res.report("text")
    assert "\x1b" not in text and "\\x1b[31mred" in text and len(text.splitlines()) == 4
    assert text.splitlines()[3].split()[-5:] == ["-", "4", "5", "7", "-"]  # no velocity or acceleration limit
    with pytest.raises(ValueError, match="fmt must be one of 'text', 'markdown', 'csv'"):
        res.report("html")
