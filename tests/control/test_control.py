"""Controllers (Eqs. 42-57) in closed loop: closed-form error dynamics, wrench compensation, adaptation."""

import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.control import CONTROLLER_INPUTS, make_controller
from casadi_manip.paper import LAMBDA_EQ65, Q0_EQ62, eq59_reference, eq60_reference, pulse_eq64
from casadi_manip.simulate import ClosedLoop, SimulationError, simulate
from casadi_manip.simulate.signals import constant_wrench, reference


@pytest.fixture(scope="module")
def robot():
    return cm.MobileManipulator("consistent")


def test_shared_signature(robot):
    for name in ("feedforward", "feedback_linearization", "impedance", "adaptive"):
        fn = make_controller(name, robot).function
        assert fn.name() == name
        assert fn.name_in() == CONTROLLER_INPUTS and fn.name_out() == ["tau", "zdot", "F_hat"]


def test_eq59_inverse_then_forward_dynamics_tracks(robot):
    res = simulate(robot, make_controller("feedforward", robot), eq59_reference())
    assert np.abs(res.joint_error).max() < 1e-8
    # The feedforward torque is the inverse dynamics along the reference (Eq. 42).
    k = 400
    np.testing.assert_allclose(
        res.tau[k], robot.inverse_dynamics(res.q_ref[k], res.qd_ref[k], res.qdd_ref[k]), atol=1e-12
    )


def test_feedback_linearization_error_has_closed_form(robot):
    """e'' + 2 Lam e' + Lam^2 e = 0: e(t) = (e0 + (ed0 + lam e0) t) exp(-lam t) per joint."""
    ref = eq60_reference()
    res = simulate(robot, make_controller("feedback_linearization", robot), ref, q0=Q0_EQ62, qd0=np.zeros(4))
    r0 = ref(0.0)
    e0, ed0 = Q0_EQ62 - r0[0], -r0[1]
    t = res.t[:, None]
    lam = LAMBDA_EQ65[None, :]
    closed = (e0 + (ed0 + lam * e0) * t) * np.exp(-lam * t)
    assert np.abs(e0).max() > 0.05  # a real initial error
    assert np.abs(res.joint_error - closed).max() < 1e-6


def test_impedance_with_exact_wrench_recovers_unforced_response(robot):
    ref, pulse = eq60_reference(), pulse_eq64()
    fl = make_controller("feedback_linearization", robot)
    free = simulate(robot, fl, ref, q0=Q0_EQ62, qd0=np.zeros(4))
    forced = simulate(robot, fl, ref, pulse, q0=Q0_EQ62, qd0=np.zeros(4))
    imp = simulate(
        robot,
        make_controller("impedance", robot),
        ref,
        pulse,
        controller_wrench=pulse,
        q0=Q0_EQ62,
        qd0=np.zeros(4),
    )
    assert np.abs(imp.q - free.q).max() < 1e-8
    assert np.abs(forced.q - free.q).max() > 1e-3  # the uncompensated wrench degrades tracking


def test_adaptive_law_identifies_the_visible_wrench(robot):
    """Constant wrench, regulation: J^T F_hat -> J^T F and e -> 0 (not F_hat -> F)."""
    q_goal = np.array([0.0, 0.3, 0.4, 0.5])
    ref = reference("hold", lambda t: np.array(q_goal) + 0 * t)
    F = np.array([1.0, -1.0, 2.0, 0.1, 0.2, -0.1])
    ctrl = make_controller("adaptive", robot, F_hat0=np.zeros(6))
    res = ClosedLoop(robot, ctrl, ref, constant_wrench(F)).run(q_goal, np.zeros(4), t_final=4.0, dt=1e-2)
    J = robot.wrench_jacobian(res.q[-1])
    seen0 = np.linalg.norm(J.T @ (res.F_hat[0] - F))
    seen = np.linalg.norm(J.T @ (res.F_hat[-1] - F))
    assert seen < 1e-3 * seen0
    assert np.abs(res.joint_error[-1]).max() < 1e-5
    assert np.linalg.norm(res.F_hat[-1] - F) > 0.1  # the invisible part is not identified


def test_adaptive_estimate_bounded_under_pulse(robot):
    res = simulate(
        robot, make_controller("adaptive", robot), eq60_reference(), pulse_eq64(), q0=Q0_EQ62, qd0=np.zeros(4)
    )
    assert np.all(np.isfinite(res.F_hat)) and np.abs(res.F_hat).max() < 100


def test_rk4_and_cvodes_agree_and_split_at_breakpoints(robot):
    loop = ClosedLoop(robot, make_controller("adaptive", robot), eq60_reference(), pulse_eq64())
    assert loop.segments(1.0, 1e-3) == [(0.0, 0.5, 500), (0.5, 0.6, 100), (0.6, 0.8, 200), (0.8, 1.0, 200)]
    a = loop.run(Q0_EQ62, np.zeros(4))
    b = loop.run(Q0_EQ62, np.zeros(4), method="rk4", substeps=4)  # h = 2.5e-4 s
    assert np.isclose(a.t, 0.6).any() and np.isclose(a.t, 0.8).any()
    # Measured 5.7e-10: RK4 error ~ h^4 once no step reads the pulse from the next segment.
    assert np.abs(a.q - b.q).max() < 1e-8


def test_printed_eq61_jump_is_integrated_without_straddling(robot):
    """With the printed (discontinuous) Eq. 61 the reference jumps at 0.5; the split keeps cvodes accurate."""
    ref = eq60_reference("printed")
    q_before, q_after = ref(0.5)[0], ref(0.5 + 1e-9)[0]
    assert abs(q_after[1] - q_before[1]) > 0.8
    loop = ClosedLoop(robot, make_controller("feedback_linearization", robot), ref)
    a = loop.run(Q0_EQ62, np.zeros(4))
    b = loop.run(Q0_EQ62, np.zeros(4), method="rk4", substeps=4)
    assert np.abs(a.q - b.q).max() < 1e-6


@pytest.mark.parametrize(
    "gains,match",
    [
        ({"Lam": [1.0, 2.0, 3.0]}, "Lambda"),
        ({"Lam": [1.0, -2.0, 3.0, 4.0]}, "positive definite"),
        ({"Lam": np.ones((4, 4))}, "positive definite"),
        ({"Lam": [[1, 2, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}, "symmetric"),
        ({"Gam": np.zeros(6)}, "Gamma"),
        ({"Gam": [1.0] * 5}, "Gamma"),
        ({"F_hat0": [np.nan] * 6}, "F_hat0"),
    ],
)
def test_bad_gains(robot, gains, match):
    with pytest.raises(ValueError, match=match):
        make_controller("adaptive", robot, **gains)


def test_unknown_controller(robot):
    with pytest.raises(ValueError, match="unknown controller"):
        make_controller("pid", robot)


def test_unstable_run_raises_with_time_and_state(robot):
    ctrl = make_controller("feedback_linearization", robot, Lam=1e4)
    loop = ClosedLoop(robot, ctrl, eq60_reference())
    with pytest.raises(SimulationError, match=r"diverged .* at t = 0.01 s"):
        loop.run(Q0_EQ62, np.zeros(4), dt=1e-2, method="rk4")


def test_result_export(robot, tmp_path):
    res = simulate(robot, make_controller("feedforward", robot), eq59_reference(), dt=0.01)
    res.to_csv(tmp_path / "r.csv")
    table = np.loadtxt(tmp_path / "r.csv", delimiter=",", skiprows=1)
    assert table.shape == (101, 1 + 4 * 7 + 6 * 2 + 3 * 2)
    np.testing.assert_array_equal(table[:, 1:5], res.q)
    res.to_npz(tmp_path / "r.npz")
    back = cm.simulate.SimulationResult.from_npz(tmp_path / "r.npz")
    np.testing.assert_array_equal(back.tau, res.tau)
    assert back.controller == "feedforward"


def test_rollout_specialized_for_deployment_equals_the_general_one(robot):
    """rollout(parameters="nominal") binds p_plant and p_controller as constants (so CasADi
    folds them); it must equal the rollout with p as inputs at the nominal values, and the
    general rollout must follow a changed p_plant."""
    from casadi_manip.paper import Q0_EQ62, eq60_reference

    loop = ClosedLoop(robot, make_controller("adaptive", robot), eq60_reference())
    X0 = loop.initial_state(Q0_EQ62, np.zeros(4))
    general, nominal = loop.rollout(200), loop.rollout(200, parameters="nominal")
    assert nominal.name_in() == ["X0", "t0", "h"]
    a = np.array(general(X0, 0.0, 1e-3, loop.p_plant, loop.p_controller))
    np.testing.assert_allclose(np.array(nominal(X0, 0.0, 1e-3)), a, rtol=0, atol=1e-12)
    heavier = np.array(general(X0, 0.0, 1e-3, 1.5 * loop.p_plant, loop.p_controller))
    assert np.abs(heavier - a).max() > 1e-4
    with pytest.raises(ValueError, match="parameters"):
        loop.rollout(10, parameters="bound")


def test_csv_header_keeps_hostile_joint_names(tmp_path):  # gh-17
    """Joint names with a comma, a quote and a line break reach the CSV header quoted as RFC
    4180 says: the csv module reads back every name and the columns line up with the data."""
    import csv

    from casadi_manip.simulate.signals import home_reference

    names = ("a,b", 'say "hi"\nnext')
    robot = cm.Robot.from_urdf(_renamed_pendulum(names))
    res = simulate(robot, make_controller("feedforward", robot), home_reference(robot), t_final=0.02, dt=0.01)
    res.to_csv(tmp_path / "r.csv")
    with open(tmp_path / "r.csv", newline="", encoding="utf-8") as f:
        header, *rows = list(csv.reader(f))
    assert f"q_{names[0]}" in header and f"tau_{names[1]}" in header
    assert all(len(row) == len(header) for row in rows) and len(rows) == 3
    np.testing.assert_array_equal(np.array(rows, dtype=float)[:, header.index(f"q_{names[1]}")], res.q[:, 1])


def _renamed_pendulum(joints):
    from tools.hostile_campaign.families import renamed_urdf

    return renamed_urdf(tuple(joints))
