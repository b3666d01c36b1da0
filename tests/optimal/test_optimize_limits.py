"""Point-to-point moves under hostile input: refused up front, or stopped at a limit with IPOPT's
real status (issue 12).

Measured on 2 cores (paper's robot, default move): the holding-torque and memory checks take
under 1 ms; N = 10 with 5 substeps runs about 0.1 s per IPOPT iteration after a 1.5 s build.
"""

import json
import os
import re
import signal
import subprocess
import sys

import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.cli.main import main
from casadi_manip.cli.optimize import DEFAULT_GOAL, DEFAULT_START
from casadi_manip.optimal import memory_needed, point_to_point

ptp = sys.modules["casadi_manip.optimal.point_to_point"]
START, GOAL = np.array(DEFAULT_START), np.array(DEFAULT_GOAL)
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
    message = _refused(point_to_point, lift, [0.1], [0.3])  # effort 1 N < 0.5 kg x 9.81 m/s^2 = 4.905 N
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
               max_iter=2, ipopt_options={"hessian_approximation": sys.argv[3]}, on_failure="return")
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
        timeout=300,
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
    assert res.wall_time_s >= res.solve_time_s + res.build_time_s - 1e-9
    # progress: the size first, then one report per iteration 0..3
    assert seen[0].stage == "build" and seen[0].N == 10 and seen[0].memory_bytes > 0
    assert [p.iteration for p in seen[1:]] == [0, 1, 2, 3] and all(p.stage == "iterate" for p in seen[1:])
    assert all(np.isfinite(p.cost) and p.infeasibility >= 0 for p in seen[1:])
    assert seen[-1].cost == pytest.approx(res.cost, rel=1e-6)


def test_time_limit_reports_ipopt_wall_time_status(consistent):  # gh-12
    res = point_to_point(consistent, START, GOAL, N=10, time_limit=1e-3, on_failure="return")
    assert not res.success and res.status == "Maximum_WallTime_Exceeded"
    assert res.time_limit == 1e-3 and "time limit time_limit=0.001 s (--time-limit)" in res.message
    assert res.iterations <= 1  # stopped by the limit, as the status says, not by convergence
    assert np.all(np.isfinite(res.q))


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


def test_cli_help_shows_the_limits_and_their_defaults(capsys):  # gh-12
    with pytest.raises(SystemExit) as info:
        main(["optimize", "--help"])
    assert info.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "--max-iter MAX_ITER IPOPT's iteration limit (default: 1000)" in text
    assert "--time-limit SECONDS wall-time limit of the IPOPT solve [s] (default: 300.0)" in text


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
def test_cli_solver_limit_exits_1_with_ipopt_status(tmp_path, capsys, argv, status, reason):  # gh-12
    out = tmp_path / "opt"
    code, stdout, err = _cli(["optimize", "--out", str(out), "--N", "10", *argv], capsys)
    assert code == 1
    assert f"casadi-manip: error: IPOPT {status} after" in err and reason in err
    assert "optimize: building N=10 intervals" in err  # the progress, on stderr
    data = json.loads((out / "result.json").read_text())  # the last iterate is written
    assert data["status"] == status and data["success"] is False and reason in data["message"]
    assert status in stdout


def test_cli_ctrl_c_during_the_solve_exits_130(tmp_path):  # gh-12
    out = tmp_path / "opt"
    proc = subprocess.Popen(
        [sys.executable, "-m", "casadi_manip.cli", "optimize", "--out", str(out), "--N", "100"],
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
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 130 and "interrupted" in err, err
    assert not out.exists()
