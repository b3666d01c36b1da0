"""The optimal move of a robot on a wheeled base (``point_to_point`` of a ``WheeledRobot``, issue 21):
closed forms of bang-bang moves, the differential drive's manoeuvre to a goal beside it, the mecanum
base's direct sideways move, a base and an arm together, the checks after the solve, the refusals,
and ``casadi-manip optimize --base`` on the TurtleBot3 Burger.

The robots are small URDFs written here (a cart of 20 kg on two massless wheels of axle inertia
0.02 kg m^2, with or without a two-joint arm; the same chassis on four mecanum wheels), their wheel
torques limited by the URDF's ``effort`` (4 N m).  Measured on 2 cores: each solve takes 0.3 to 3 s
(N <= 20, 1 or 2 RK4 substeps); the refusals take no solve.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.cli import main
from casadi_manip.optimal import LimitWarning, point_to_point
from casadi_manip.optimal.wheeled import SLIP_TOLERANCE, WheeledPointToPointResult, wheeled_point_to_point
from casadi_manip.simulate.signals import Signal

wpp = sys.modules["casadi_manip.optimal.wheeled"]

R, W, M, I_YAW, J_WHEEL = (
    0.1,
    0.5,
    20.0,
    1.5,
    0.02,
)  # wheel radius, track, chassis mass and yaw inertia, axle inertia
EFFORT = 4.0  # the wheels' effort limit [N m]
A_HALF, B_HALF, M_WHEEL = 0.3, 0.25, 0.8  # the mecanum base's half length and width, and wheel mass
#: IPOPT's default tolerance (1e-6) leaves the bang-bang torques some 1e-4 of their limit inside
#: it (the interior point), which lengthens T by about 1e-5 relative; at tol 1e-10, by 1e-9.
CLOSED_FORM_RTOL, TIGHT_RTOL = 1e-4, 1e-7
TIGHT = {"tol": 1e-10}


def _inertial(mass, ixx, iyy, izz, xyz="0 0 0"):
    return (
        f'<inertial><origin xyz="{xyz}"/><mass value="{mass}"/>'
        f'<inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="0" ixz="0" iyz="0"/></inertial>'
    )


def _wheel(name, xyz, mass=0.0, side=J_WHEEL / 2):
    return (
        f'<link name="{name}_link">{_inertial(mass, side, J_WHEEL, side)}</link>'
        f'<joint name="{name}" type="continuous"><parent link="chassis"/><child link="{name}_link"/>'
        f'<origin xyz="{xyz}"/><axis xyz="0 1 0"/><limit effort="{EFFORT}" velocity="100"/></joint>'
    )


def arm_urdf(effort: float = 20.0) -> str:
    """A yaw joint on the chassis and a pitch joint (gravity works on it: 1.962 N m at 0), 3 rad/s."""
    limit = f'<limit lower="-2.5" upper="2.5" effort="{effort}" velocity="3"/>'
    return (
        f'<link name="link_1">{_inertial(2.0, 0.02, 0.02, 0.01, "0 0.02 0.1")}</link>'
        f'<link name="link_2">{_inertial(1.0, 0.005, 0.02, 0.02, "0.2 0 0")}</link>'
        '<joint name="arm_1" type="revolute"><parent link="chassis"/><child link="link_1"/>'
        f'<origin xyz="0.1 0 0.3"/><axis xyz="0 0 1"/>{limit}</joint>'
        '<joint name="arm_2" type="revolute"><parent link="link_1"/><child link="link_2"/>'
        f'<origin xyz="0 0 0.2"/><axis xyz="0 1 0"/>{limit}</joint>'
    )


def cart_urdf(arm: bool = False, arm_effort: float = 20.0) -> str:
    """A differential drive: the chassis' centre of mass above the axle's centre (the frame's origin)."""
    wheels = _wheel("wheel_l", f"0 {W / 2} {R}") + _wheel("wheel_r", f"0 {-W / 2} {R}")
    chassis = f'<link name="chassis">{_inertial(M, 1.0, 1.2, I_YAW, "0 0 0.1")}</link>'
    return f'<robot name="cart">{chassis}{wheels}{arm_urdf(arm_effort) if arm else ""}</robot>'


def mecanum_urdf() -> str:
    corners = (
        ("fl", A_HALF, B_HALF),
        ("fr", A_HALF, -B_HALF),
        ("rl", -A_HALF, B_HALF),
        ("rr", -A_HALF, -B_HALF),
    )
    wheels = "".join(_wheel(name, f"{x} {y} {R}", mass=M_WHEEL) for name, x, y in corners)
    chassis = f'<link name="chassis">{_inertial(M, 1.0, 1.2, I_YAW, "0 0 0.1")}</link>'
    return f'<robot name="mecanum">{chassis}{wheels}</robot>'


DRIVE = cm.DifferentialDrive(left="wheel_l", right="wheel_r", radius=R, track=W)
MECANUM = cm.Omnidirectional(wheels=("fl", "fr", "rl", "rr"), radius=R, half_length=A_HALF, half_width=B_HALF)


#: The cart with an arm: 0.3 m ahead, the arm turned by 0.5 rad and lifted by 0.3 rad (its joints
#: ``root_x, root_y, root_yaw, arm_1, arm_2, wheel_l, wheel_r``; the wheels' goal is free).
START, GOAL = np.zeros(7), [0.3, 0, 0, 0.5, 0.3, 0, 0]


@pytest.fixture(scope="module")
def cart():
    return cm.WheeledRobot.from_urdf(cart_urdf(), DRIVE)


@pytest.fixture(scope="module")
def cart_arm():
    return cm.WheeledRobot.from_urdf(cart_urdf(arm=True), DRIVE)


@pytest.fixture(scope="module")
def mecanum():
    return cm.WheeledRobot.from_urdf(mecanum_urdf(), MECANUM)


@pytest.fixture(scope="module")
def forward(cart):
    """The cart's minimum-time move 0.5 m straight ahead."""
    return point_to_point(cart, np.zeros(5), [0.5, 0, 0, 0, 0], N=10, substeps=1)


@pytest.fixture(scope="module")
def sideways(cart):
    """The cart's minimum-time move to 0.5 m on its left, the same heading."""
    return point_to_point(cart, np.zeros(5), [0, 0.5, 0, 0, 0], N=20, substeps=2)


def _slip(model, res):
    """The largest slip speed along the result, by ``constraint_violation`` at every node [m/s]."""
    return max(np.abs(model.constraint_violation(q, qd)).max() for q, qd in zip(res.q, res.qd, strict=True))


# ------------------------------------------------------------------ closed forms
def test_forward_move_is_the_bang_bang_closed_form(cart, forward):
    """Both wheels at their torque limit to the middle, then at minus it: with the yaw still,
    ``Mr (a_w, a_w) = (tau, tau)`` gives the wheels' angular acceleration ``a_w = tau / (Mr_LL +
    Mr_LR)`` (the yaw terms ``+-I r^2 / w^2`` cancel: ``Mr_LL + Mr_LR = m r^2 / 2 + J``), the cart's
    ``a = r a_w = 2 r tau / (m r^2 + 2 J)``, and ``T = 2 sqrt(d / a)``.  No move is faster: the
    cart's speed along its heading obeys ``|v'| <= a`` whatever the wheels do (``hr = 0``, the
    centre of mass on the axle), and covering ``d`` from rest to rest at ``|v'| <= a`` takes
    ``2 sqrt(d / a)``.  The switch falls on the middle node (N even) and RK4 is exact for a constant
    acceleration, so the discrete optimum is the continuous one."""
    Mr = cart.mass_matrix(np.zeros(5))
    assert Mr[0, 0] + Mr[0, 1] == pytest.approx(M * R**2 / 2 + J_WHEEL, rel=1e-12)
    a = R * EFFORT / (Mr[0, 0] + Mr[0, 1])
    T = 2 * math.sqrt(0.5 / a)  # 0.7746 s
    assert isinstance(forward, WheeledPointToPointResult) and forward.success
    assert forward.T == pytest.approx(T, rel=CLOSED_FORM_RTOL)
    tight = point_to_point(cart, np.zeros(5), [0.5, 0, 0, 0, 0], N=10, substeps=1, ipopt_options=TIGHT)
    assert tight.T == pytest.approx(T, rel=TIGHT_RTOL)
    np.testing.assert_allclose(tight.tau_actuated[:5], EFFORT, rtol=1e-6)  # the URDF's effort, not 10
    np.testing.assert_allclose(tight.tau_actuated[5:], -EFFORT, rtol=1e-6)
    np.testing.assert_allclose(
        forward.q[-1], [0.5, 0, 0, 0.5 / R, 0.5 / R], atol=1e-6
    )  # the wheels rolled d / r
    assert forward.max_slip <= SLIP_TOLERANCE and _slip(cart, forward) <= SLIP_TOLERANCE


def test_mecanum_moves_sideways_directly_as_fast_as_forwards(mecanum):
    """Four mecanum wheels at their torque limit drive the base straight in any of its axes'
    directions: forwards ``omega = (1, 1, 1, 1) v / r``, to the left ``(-1, 1, 1, -1) v / r``; the
    power ``sum tau_i omega_i = 4 tau v / r`` against the kinetic energy ``(m + 4 J / r^2) v^2 / 2``
    gives the same ``a = 4 tau r / (m r^2 + 4 J)`` both ways (``m`` with the wheels' mass), so the
    same ``T = 2 sqrt(d / a)``; the base does not turn."""
    m = M + 4 * M_WHEEL
    T = 2 * math.sqrt(0.5 / (4 * EFFORT * R / (m * R**2 + 4 * J_WHEEL)))
    ahead = point_to_point(
        mecanum, np.zeros(7), [0.5, 0, 0, 0, 0, 0, 0], N=10, substeps=1, ipopt_options=TIGHT
    )
    left = point_to_point(
        mecanum, np.zeros(7), [0, 0.5, 0, 0, 0, 0, 0], N=10, substeps=1, ipopt_options=TIGHT
    )
    assert ahead.T == pytest.approx(T, rel=TIGHT_RTOL) and left.T == pytest.approx(T, rel=TIGHT_RTOL)
    assert np.abs(left.q[:, [0, 2]]).max() < 1e-6  # straight to the left: no x, no yaw
    assert np.all(np.diff(left.q[:, 1]) > 0)
    np.testing.assert_allclose(np.sign(left.tau_actuated[0]), [-1, 1, 1, -1])
    assert max(left.max_slip, _slip(mecanum, left)) <= SLIP_TOLERANCE


# ------------------------------------------------------------------ the manoeuvre
def test_a_differential_drive_reaches_a_goal_beside_it_by_a_manoeuvre(cart, forward, sideways):
    """0.5 m to the left, the same heading: a differential drive cannot move sideways, so it turns,
    drives and turns back; the goal is reached, the wheels never slip and the move takes longer
    than driving 0.5 m ahead."""
    assert sideways.success, sideways.message
    np.testing.assert_allclose(sideways.q[-1, :3], [0, 0.5, 0], atol=1e-6)
    np.testing.assert_allclose(sideways.nu[-1], 0, atol=1e-6)
    assert np.abs(sideways.q[:, 2]).max() > 0.5  # it turns (measured 1.9 rad)
    yaw, xd, yd = sideways.q[:, 2], sideways.qd[:, 0], sideways.qd[:, 1]
    assert np.abs(-np.sin(yaw) * xd + np.cos(yaw) * yd).max() <= SLIP_TOLERANCE  # no sideways speed
    assert sideways.max_slip <= SLIP_TOLERANCE and _slip(cart, sideways) <= SLIP_TOLERANCE
    assert sideways.T > forward.T  # measured 1.69 s against 0.775 s
    assert np.abs(sideways.tau_actuated).max() <= EFFORT * (1 + 1e-6)


def test_the_solution_moves_the_robot_to_the_goal_under_its_torques(cart, sideways):
    """The torques of the solution, held on each interval and integrated by the model's own cvodes
    simulation (cvodes at 1e-10, not the transcription's RK4), take the cart through the nodes to
    the goal: within 1e-5 m and rad (measured 1.1e-6: RK4's two substeps of 42 ms an interval)."""
    t = ca.SX.sym("t")
    tau = ca.DM(sideways.tau_actuated[-1])
    for k in range(sideways.tau_actuated.shape[0] - 2, -1, -1):  # tau[k] on [t[k], t[k + 1])
        tau = ca.if_else(t < sideways.t[k + 1], ca.DM(sideways.tau_actuated[k]), tau)
    run = cart.simulate(
        np.zeros(5),
        np.zeros(2),
        Signal(ca.Function("tau", [t], [tau]), sideways.t[1:-1]),
        sideways.T,
        sideways.T / 40,
    )
    np.testing.assert_allclose(run.q[-1, :3], [0, 0.5, 0], atol=1e-5)
    np.testing.assert_allclose(run.q[::2], sideways.q, atol=1e-5)


# ------------------------------------------------------------------ base and arm
def test_base_and_arm_move_together_within_the_urdf_limits(cart_arm):
    """The cart drives 0.3 m while its arm turns and lifts: every goal reached, the arm within its
    URDF velocity (3 rad/s) and effort, the wheels within theirs; the minimum-effort move of the
    same goal over 2 s costs ``h sum tau^2``."""
    assert cart_arm.joint_names == ("root_x", "root_y", "root_yaw", "arm_1", "arm_2", "wheel_l", "wheel_r")
    res = point_to_point(cart_arm, START, GOAL, N=12, substeps=2)
    assert res.success, res.message
    np.testing.assert_allclose(res.q[-1, :5], GOAL[:5], atol=1e-6)
    assert res.actuated_names == ("wheel_l", "wheel_r", "arm_1", "arm_2")
    np.testing.assert_array_equal(res.torque_limit, [np.inf, np.inf, np.inf, 20, 20, EFFORT, EFFORT])
    assert np.all(np.abs(res.qd[:, 3:5]).max(axis=0) <= 3 * (1 + 1e-6))
    assert np.all(np.abs(res.tau).max(axis=0) <= res.torque_limit * (1 + 1e-6))
    assert np.all(res.tau[:, :3] == 0)  # the ground moves the base
    effort = point_to_point(cart_arm, START, GOAL, N=12, substeps=2, objective="min_effort", T=2.0)
    assert effort.success and effort.T == 2.0
    assert effort.cost == pytest.approx(2.0 / 12 * np.sum(effort.tau_actuated**2), rel=1e-9)
    np.testing.assert_allclose(effort.q[-1, :5], GOAL[:5], atol=1e-6)


def test_velocity_and_acceleration_limits_bind_the_wheels(cart):
    """Given for the two wheels, the limits hold at every node (velocity) and at both ends of every
    interval (acceleration), and they bind: the move is slower than the torque-limited one."""
    res = point_to_point(
        cart,
        np.zeros(5),
        [0.5, 0, 0, 0, 0],
        N=10,
        substeps=1,
        velocity_limit=3.0,
        acceleration_limit=[20.0, 20.0],
    )
    assert res.success, res.message
    assert np.abs(res.qd[:, 3:]).max() <= 3.0 * (1 + 1e-6) and res.peak_qdd[3:].max() <= 20 * (1 + 1e-6)
    assert np.abs(res.qd[:, 3:]).max() > 2.9 and res.T > 1.5  # 0.5 m at 0.3 m/s: 1.67 s at least


# ------------------------------------------------------------------ the result
def test_the_result_writes_free_goals_and_missing_limits_as_none(forward):
    """The wheels have no goal, the base no torque limit: None in ``as_dict`` (valid JSON, no NaN or
    Infinity), ``free`` and ``-`` in the summary, empty in its CSV."""
    data = json.loads(json.dumps(forward.as_dict(), allow_nan=False))
    assert data["q_goal"] == [0.5, 0.0, 0.0, None, None]
    assert data["torque_limit"] == [None, None, None, EFFORT, EFFORT]
    assert data["joint_bounds"][0] == [None, None] and data["free_goal"] == ["wheel_l", "wheel_r"]
    assert len(data["nu"]) == 11 and data["base"] == "DifferentialDrive"
    rows = {r["name"]: r for r in forward.joints()}
    assert rows["wheel_l"]["goal"] is None and rows["root_x"]["torque_limit"] is None
    text = forward.report()
    assert re.search(r"wheel_l\s+0 rad\s+free", text) and re.search(r"root_x\s+0 m\s+0.5 m", text)
    table = list(csv.DictReader(io.StringIO(forward.report("csv"))))
    assert (
        table[3]["goal"] == "" and table[0]["torque_limit"] == "" and table[3]["torque_limit"] == repr(EFFORT)
    )


def test_a_slipping_solution_is_no_success(cart, monkeypatch):
    """The slip is checked after the solve, from the model's constraint matrix: a model whose
    constraints the solution breaks (a matrix that does not annihilate ``G``) gives
    ``Constraint_Violated`` and a SolverError."""
    monkeypatch.setattr(cart, "constraint_matrix", lambda q: np.ones((3, 5)))
    kwargs = {"N": 4, "substeps": 1, "objective": "min_effort", "T": 1.0}
    res = point_to_point(cart, np.zeros(5), [0.2, 0, 0, 0, 0], on_failure="return", **kwargs)
    assert res.ipopt_status == "Solve_Succeeded" and res.status == "Constraint_Violated"
    assert res.max_slip > SLIP_TOLERANCE and "contact points slip at node" in res.message
    with pytest.raises(cm.SolverError, match="contact points slip"):
        point_to_point(cart, np.zeros(5), [0.2, 0, 0, 0, 0], **kwargs)


def test_a_solve_that_stops_early_raises_or_returns_its_last_iterate(cart):
    with pytest.raises(cm.SolverError, match="Maximum_Iterations_Exceeded") as info:
        point_to_point(cart, np.zeros(5), [0, 0.5, 0, 0, 0], N=6, substeps=1, max_iter=2)
    assert info.value.status == "Maximum_Iterations_Exceeded" and info.value.iteration == 2
    res = point_to_point(
        cart, np.zeros(5), [0, 0.5, 0, 0, 0], N=6, substeps=1, max_iter=2, on_failure="return"
    )
    assert not res.success and "max_iter=2" in res.message


# ------------------------------------------------------------------ refusals
@pytest.fixture
def no_solve(monkeypatch):
    """Fail the test if the problem is built or IPOPT called."""

    def boom(*args, **kwargs):
        raise AssertionError("the problem was built: the refusal must come before any work")

    monkeypatch.setattr(wpp, "rk4_interval", boom)
    monkeypatch.setattr(wpp, "_guess_nodes", boom)
    monkeypatch.setattr(wpp.ca, "Opti", boom)


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"q_start": np.zeros(5)}, r"q_start must have shape \(7\)"),
        ({"q_goal": [0.3, 0, 0, np.nan, 0, 0, 0]}, "q_goal must be finite"),
        ({"torque_limit": [1, 2, 3, 4, 5, 6, 7]}, r"torque_limit must be a scalar or have shape \(4,\)"),
        ({"torque_limit": -1.0}, "torque_limit must be positive"),
        ({"velocity_limit": [1, 2, 0, 4]}, r"velocity_limit must be positive \(inf for no limit\)"),
        ({"acceleration_limit": [1, 2, 3]}, r"acceleration_limit must be a scalar or have shape \(4,\)"),
        ({"joint_bounds": np.zeros((4, 2))}, r"joint_bounds must have shape \(7x2\)"),
        ({"joint_bounds": [[np.nan, 1]] + [[-np.inf, np.inf]] * 6}, "joint_bounds must be numbers or"),
        ({"joint_bounds": [[-0.1, 0.1]] + [[-np.inf, np.inf]] * 6}, r"q_goal\[0\] \(joint root_x\) = 0.3 m"),
        ({"N": 1}, "N must be"),
        ({"T": 1.0}, "T is the fixed duration of a min_effort move"),
        ({"objective": "fastest"}, "objective must be one of"),
        ({"method": "collocation"}, "method must be one of"),
        ({"wrench": [1, 2]}, "wrench"),
        ({"p": np.zeros(3)}, "p must have shape"),
        ({"ipopt_options": {"no_such_option": 1}}, "no_such_option"),
        ({"progress": "yes"}, "progress must be a callable"),
        ({"on_failure": "ignore"}, "on_failure must be one of"),
        (
            {"torque_limit": 0.5},
            r"holding the start q_start \(--start\) at rest needs [\d.]+ N m at joint arm_2",
        ),
        ({"acceleration_limit": [np.inf, np.inf, 1e-3, np.inf]}, "moving joint arm_1 by 0.5 rad from rest"),
        ({"N": 10**9}, r"N=1000000000 \(--N\)"),
    ],
)
def test_bad_arguments_are_refused_before_any_work(cart_arm, no_solve, kwargs, message):
    args = {"q_start": START, "q_goal": GOAL, **kwargs}
    with pytest.raises(ValueError, match=message):
        point_to_point(cart_arm, args.pop("q_start"), args.pop("q_goal"), **args)


def test_a_default_torque_limit_that_cannot_hold_the_arm_is_raised_with_a_warning(monkeypatch):
    """An arm whose URDF effort (1 N m) cannot hold it against gravity (1.962 N m at arm_2, the
    reduced dynamics at rest) plans with twice the holding torque and warns, at the caller's line."""

    class Built(Exception):
        pass

    def built(*args, **kwargs):
        raise Built

    weak = cm.WheeledRobot.from_urdf(cart_urdf(arm=True, arm_effort=1.0), DRIVE)
    monkeypatch.setattr(wpp, "rk4_interval", built)
    with pytest.warns(LimitWarning, match=r"at arm_2 1 -> 3.924 N m;") as record, pytest.raises(Built):
        point_to_point(weak, START, GOAL, N=4)
    assert len(record) == 1 and record[0].filename == __file__


def test_wheeled_point_to_point_takes_only_a_wheeled_robot(no_solve):
    with pytest.raises(ValueError, match="robot must be a WheeledRobot"):
        wheeled_point_to_point(cm.MobileManipulator(), [0, 0, 0, 0], [0, 0, 0, 0])


# ------------------------------------------------------------------ the command line
BURGER = str(Path(__file__).parents[1] / "data" / "robots" / "turtlebot3_burger.urdf")
BASE = [
    "--robot",
    BURGER,
    "--base",
    "diff-drive",
    "--wheels",
    "wheel_left_joint",
    "wheel_right_joint",
    "--wheel-radius",
    "0.033",
    "--track",
    "0.160",
]
#: The Burger's motors held to 0.1 N m and to its top speed, 0.22 m/s (6.67 rad/s at the wheels).
LIMITS = ["--torque-limit", "0.1", "--velocity-limit", "6.67", "--substeps", "2"]


def _optimize(tmp_path, name, goal, N, capsys):
    out = tmp_path / name
    code = main(
        ["optimize", *BASE, *LIMITS, "--N", str(N), "--start", "0 0 0 0 0", "--goal", goal, "--out", str(out)]
    )
    printed = capsys.readouterr().out
    return code, out, json.loads((out / "result.json").read_text(), parse_constant=_no_constant), printed


def _no_constant(name):
    raise AssertionError(f"result.json holds {name}, which is not JSON")


def test_cli_moves_the_turtlebot3_ahead_and_beside_itself(tmp_path, capsys):
    """0.3 m ahead and 0.2 m to the left both solve and write what ``optimize`` writes for a
    fixed-base robot (result.json, joints.csv, the figure, the summary), with the wheeled model's
    pseudo-velocities and slip; the goal beside it takes a manoeuvre, longer."""
    code, out, ahead, printed = _optimize(tmp_path, "ahead", "0.3 0 0 0 0", 12, capsys)
    assert code == 0, printed
    assert (
        "turtlebot3_burger (5 joints on a DifferentialDrive base" in printed and "Solve_Succeeded" in printed
    )
    assert re.search(r"wheel_left_joint\s+0 rad\s+free", printed)
    assert {p.name for p in out.iterdir()} == {"result.json", "joints.csv", "optimal_trajectory.png"}
    assert ahead["success"] and ahead["base"] == "DifferentialDrive" and ahead["max_slip"] <= SLIP_TOLERANCE
    np.testing.assert_allclose(ahead["q"][-1][:3], [0.3, 0, 0], atol=1e-6)
    assert ahead["q_goal"][3:] == [None, None] and ahead["torque_limit"] == [None, None, None, 0.1, 0.1]
    assert np.abs(np.array(ahead["nu"])).max() <= 6.67 * (1 + 1e-6)
    rows = list(csv.DictReader(io.StringIO((out / "joints.csv").read_text())))
    assert [r["name"] for r in rows] == [
        "root_x",
        "root_y",
        "root_yaw",
        "wheel_left_joint",
        "wheel_right_joint",
    ]

    code, out, beside, printed = _optimize(tmp_path, "beside", "0 0.2 0 0 0", 16, capsys)
    assert code == 0, printed
    np.testing.assert_allclose(beside["q"][-1][:3], [0, 0.2, 0], atol=1e-6)
    assert max(abs(q[2]) for q in beside["q"]) > 0.3 and beside["max_slip"] <= SLIP_TOLERANCE
    assert beside["T"] > ahead["T"]  # measured 2.20 s against 1.49 s


@pytest.mark.parametrize(
    "argv,message",
    [
        (
            ["--torque-limit", "1", "2", "3"],
            r"--torque-limit must be 1 number \(every wheel and arm joint\) or 2",
        ),
        (
            ["--velocity-limit", "1", "2", "3"],
            "one per wheel and arm joint: wheel_left_joint wheel_right_joint",
        ),
        (["--start", "0", "0", "0"], r"--start must be 5 numbers"),
        (["--goal", "0.3"], r"--goal must be 5 numbers"),
    ],
)
def test_cli_bad_wheeled_input_exits_2(tmp_path, capsys, monkeypatch, argv, message):
    monkeypatch.setattr(wpp.ca, "Opti", lambda: pytest.fail("the problem was built"))
    assert main(["optimize", *BASE, *argv, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("casadi-manip: error: ") and re.search(message, err), err
    assert not (tmp_path / "o").exists()
