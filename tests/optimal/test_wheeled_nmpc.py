"""NMPC of a robot on a wheeled base (issue 21): ``NMPC(model, ...)`` of a ``WheeledRobot``, its
state ``(q, nu)``, the reference ``(q_ref, nu_ref)``, the intervals RK4 steps of the reduced
dynamics.  Closed loops on the model's own dynamics (RK4, 10 steps per sample, the torque held):
a drive then an arc followed from 0.1 m behind, a goal beside a differential drive (which must
manoeuvre), a failed solve, and the refusals (the RTI of the same problem:
``tests/optimal/test_wheeled_rti.py``).

The robot is the differential-drive chassis of ``tests/model/test_wheeled.py`` (20 kg, wheels of
radius 0.1 m on a track of 0.5 m; ``q = (x, y, yaw, wheel_l, wheel_r)``, ``nu`` the wheel rates),
the torques limited to 5 N m.  Measured on 2 cores: about 10 to 40 ms an IPOPT solve at horizon 10.
"""

from __future__ import annotations

import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.optimal import NMPC, StepStatus, TrackingProblem, rk4_interval
from tests.model.test_wheeled import DRIVE, R, W, diff_drive_robot

LIMIT = 5.0  # the wheels' torque limit [N m]
SLIP = 1e-9  # the largest slip speed of a contact point [m/s]
SPEED, TURN, T_STRAIGHT = (
    0.5,
    1.0,
    1.0,
)  # the reference's speed [m/s], yaw rate on the arc [rad/s], straight part [s]


@pytest.fixture(scope="module")
def cart():
    return cm.WheeledRobot(diff_drive_robot(with_arm=False), DRIVE)


def drive_then_arc(t):
    """``(q_ref, nu_ref)`` at the times ``t``: straight ahead at SPEED for T_STRAIGHT, then an arc
    of radius SPEED / TURN to the left; the wheel angles and rates those of rolling without slip."""
    t = np.asarray(t, dtype=float)
    yaw = TURN * np.maximum(t - T_STRAIGHT, 0.0)
    yaw_rate = np.where(t > T_STRAIGHT, TURN, 0.0)
    x = SPEED * np.minimum(t, T_STRAIGHT) + SPEED / TURN * np.sin(yaw)
    y = SPEED / TURN * (1.0 - np.cos(yaw))
    q = np.column_stack([x, y, yaw, (SPEED * t - W / 2 * yaw) / R, (SPEED * t + W / 2 * yaw) / R])
    nu = np.column_stack([SPEED - W / 2 * yaw_rate, SPEED + W / 2 * yaw_rate]) / R
    return q, nu


def closed_loop(model, mpc, x0, reference, steps):
    """Run ``mpc`` on the model's reduced dynamics (RK4, 10 steps a sample, the torque held);
    return the states ``(steps + 1, n_x)``, the torques ``(steps, n_act)``, the slip speeds at
    every sample and the statuses (None for ``on_failure="raise"``)."""
    plant, p, F = rk4_interval(model, 10), model.robot.inertial_parameters(), np.zeros(6)
    H, dt, n_q = mpc.horizon, mpc.dt, model.n_q
    X, U, slip, status = [np.asarray(x0, dtype=float)], [], [], []
    for k in range(steps):
        q_ref, nu_ref = reference(k * dt + dt * np.arange(H + 1))
        out = mpc.step(X[-1], q_ref, nu_ref)
        u, s = out if mpc.on_failure == "hold" else (out, None)
        U.append(u)
        status.append(s)
        X.append(np.array(plant(X[-1], u, dt, F, p)).ravel())
    for x in X:
        q, nu = x[:n_q], x[n_q:]
        slip.append(np.abs(model.constraint_violation(q, model.joint_velocities(q, nu))).max())
    return np.array(X), np.array(U), np.array(slip), status


def test_default_weights_free_the_wheel_angles(cart):
    problem = TrackingProblem(cart, horizon=3)
    assert (problem.n_x, problem.n_u, problem.n_rate) == (7, 2, 2)
    np.testing.assert_array_equal(np.diag(problem.Q), [1e4, 1e4, 1e4, 0.0, 0.0, 10.0, 10.0])
    assert problem.R.shape == (2, 2)


def test_tracks_a_drive_then_an_arc(cart):
    """From 0.1 m behind the reference, at rest, with the pair ``Q = (1e4, 1)`` (position, rate;
    the wheel angles weighted 0): the position error falls from 0.1 m below 1e-3 m within 1 s
    (measured 2.9e-4 m) and below 1e-4 m by 4 s (6e-5 m), the heading error below 1e-3 rad from
    0.5 s after the corner; no slip; the torques within their limits (the start saturates them).
    With the default rate weight (10 per (rad/s)^2 of wheel rate, 1000 per (m/s)^2) the catching
    up is slower: 1.1e-2 m left at 2 s, 4.4e-3 m at 4 s."""
    dt = 0.05
    mpc = NMPC(cart, horizon=10, dt=dt, Q=(1e4, 1.0), torque_limit=LIMIT)
    np.testing.assert_array_equal(np.diag(mpc.Q), [1e4, 1e4, 1e4, 0.0, 0.0, 1.0, 1.0])
    x0 = np.zeros(7)
    x0[0] = -0.1
    X, U, slip, _ = closed_loop(cart, mpc, x0, drive_then_arc, 80)
    assert_tracks_drive_then_arc(mpc, X, U, slip, dt)


def assert_tracks_drive_then_arc(controller, X, U, slip, dt: float) -> None:
    """The closed loop of ``controller`` from 0.1 m behind the drive-then-arc reference: below
    1e-3 m from 1 s on and 1e-4 m at the end, the heading within 1e-3 rad from 0.5 s after the
    corner, no slip, the torques within their limits and at them at the start, every step solved."""
    steps = len(U)
    q_ref, _ = drive_then_arc(dt * np.arange(steps + 1))
    error = np.linalg.norm(X[:, :2] - q_ref[:, :2], axis=1)
    heading = np.abs(X[:, 2] - q_ref[:, 2])
    assert error[0] == pytest.approx(0.1)
    assert error[20:].max() < 1e-3, error[::10]
    assert error[-1] < 1e-4, error[::10]
    assert heading[30:].max() < 1e-3, heading[::10]
    assert slip.max() <= SLIP
    assert np.abs(U).max() <= LIMIT
    assert np.abs(U).max() == pytest.approx(LIMIT)  # the start is torque-limited
    assert all(controller.successes) and len(controller.solve_times) == steps


def test_a_goal_beside_a_differential_drive(cart):
    """0.3 m to the left, at rest: a differential drive cannot move sideways at once.  With the
    default weights (yaw as dear as position) the controller holds still (the turn costs more
    over the horizon than it gains): no failure, the lateral error bounded.  With a light yaw
    weight and a 1 s horizon it manoeuvres: it turns, drives and the lateral error falls from
    0.3 m to under 0.02 m within 3 s.  No slip, the torques within the limits, either way."""
    goal = np.array([0.0, 0.3, 0.0, 0.0, 0.0])

    def beside(t):
        return np.tile(goal, (np.size(t), 1)), np.zeros((np.size(t), 2))

    x0 = np.zeros(7)
    x0[2] = 0.1  # a small heading off the goal's (from 0 exactly, the plan "stay" is stationary)
    for Q, tolerance in ((None, None), ([1e4, 1e4, 10.0, 0.0, 0.0, 10.0, 10.0], 0.02)):
        mpc = NMPC(cart, horizon=10, dt=0.1, Q=Q, torque_limit=LIMIT, on_failure="hold")
        X, U, slip, status = closed_loop(cart, mpc, x0, beside, 30)
        lateral = goal[1] - X[:, 1]
        assert all(isinstance(s, StepStatus) and s.success for s in status)
        assert np.abs(lateral).max() <= 0.3 + 1e-3
        assert slip.max() <= SLIP
        assert np.abs(U).max() <= LIMIT
        if tolerance is not None:
            assert np.abs(X[:, 2]).max() > 1.0  # it turned towards the goal
            assert np.abs(lateral[-1]) < tolerance, lateral[::5]


def test_a_failed_solve_is_reported(cart):
    q_ref, nu_ref = drive_then_arc(0.05 * np.arange(6))
    x = np.zeros(7)
    x[0] = -0.1
    options = {"ipopt.max_iter": 1}
    mpc = NMPC(cart, horizon=5, dt=0.05, torque_limit=LIMIT, solver_options=options)
    with pytest.raises(cm.SolverError, match="did not solve") as info:
        mpc.step(x, q_ref, nu_ref)
    assert info.value.status == "Maximum_Iterations_Exceeded"
    assert info.value.inputs["qd_ref_traj"].shape == (6, 2)
    held = NMPC(cart, horizon=5, dt=0.05, torque_limit=LIMIT, solver_options=options, on_failure="hold")
    u, status = held.step(x, q_ref, nu_ref)
    assert not status.success and status.status == "Maximum_Iterations_Exceeded"
    np.testing.assert_array_equal(u, np.zeros(2))  # no good step yet: zeros held
    assert held.successes == [False]


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"Q": [1.0, 2.0, 3.0]}, "Q must be a scalar, 2 weights"),
        ({"Q": -1.0}, "Q"),
        ({"Q_terminal": np.ones(5)}, "Q_terminal"),
        ({"R": [1.0, 2.0, 3.0]}, "R must be"),
        ({"R": 0.0}, "R"),
        ({"torque_limit": [1.0, 2.0, 3.0]}, "torque_limit"),
        ({"p": np.zeros(3)}, "p"),
    ],
)
def test_refuses_bad_problems(cart, kwargs, match):
    with pytest.raises(ValueError, match=match):
        NMPC(cart, horizon=3, **kwargs)


def test_refuses_bad_steps(cart):
    mpc = NMPC(cart, horizon=3, dt=0.05)
    q_ref, nu_ref = drive_then_arc(0.05 * np.arange(4))
    x = np.zeros(7)
    with pytest.raises(ValueError, match="x"):
        mpc.step(np.zeros(10), q_ref, nu_ref)  # an interleaved fixed-base state's size
    with pytest.raises(ValueError, match="q_ref_traj"):
        mpc.step(x, q_ref[:, :3], nu_ref)
    with pytest.raises(ValueError, match="qd_ref_traj"):
        mpc.step(x, q_ref, np.zeros((4, 5)))  # joint rates, not pseudo-velocities
    with pytest.raises(ValueError, match="qd_ref_traj"):
        mpc.step(x, q_ref, nu_ref[:3])
    with pytest.raises(ValueError, match="F_hat"):
        mpc.step(x, q_ref, nu_ref, F_hat=np.zeros(3))
