"""Several tools through the control layers (gh-19): Baxter's two grippers, 12 wrench entries.

The laws' wrench input ``F``, the adaptive laws' estimate ``z = F_hat``, ``Gamma`` and
``F_hat0``, the observer's estimate, the wrench signals and the closed loop are sized from the
model (``robot.n_wrench``: 6 per tool).  With the reference held and a constant wrench on each
gripper, the closed loop of Eq. 47 with ``F_hat' = -Gam^-1 J s`` has ``V' = -s^T Lam s`` and
``J^T`` of full column rank (7 joints per arm, 6 wrench entries), so its estimate converges to
the two wrenches; so does the momentum observer's.  NMPC and RTI take the 12-entry estimate too
(a small two-arm tree, to keep their build short).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.analysis.lyapunov import evaluate_lyapunov
from casadi_manip.control import make_controller
from casadi_manip.control.laws import gains
from casadi_manip.model.tree import InertiaWarning, Joint, Tool, transform
from casadi_manip.optimal import NMPC, simulate_nmpc, simulate_rti
from casadi_manip.simulate import simulate
from casadi_manip.simulate.closed_loop import ClosedLoop
from casadi_manip.simulate.signals import (
    as_wrench_signal,
    constant_wrench,
    piecewise_constant_wrench,
    reference,
    wrench_profile,
)

BAXTER = str(Path(__file__).parents[1] / "data" / "robots" / "baxter.urdf")
TOOLS = ["left_gripper", "right_gripper"]
#: A constant wrench on each gripper [N, N m], the two different.
WRENCH = np.array([4.0, -3.0, 5.0, 0.4, -0.3, 0.2, -2.0, 6.0, -4.0, -0.2, 0.5, 0.3])
SIZE = r"12 entries \(6 per tool: left_gripper, right_gripper\)"


def _baxter(tool=TOOLS) -> cm.Robot:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InertiaWarning)
        return cm.Robot.from_urdf(BAXTER, tool=tool)


@pytest.fixture(scope="module")
def baxter():
    return _baxter()


@pytest.fixture(scope="module")
def hold(baxter):
    """The reference held at ``q_home``."""
    q0 = ca.DM(baxter.q_home)
    return reference("hold", lambda t: q0)


def test_adaptive_estimate_has_12_entries_and_converges_to_the_two_wrenches(baxter, hold):
    ctrl = make_controller("adaptive", baxter, Lam=20.0, Gam=1e-3)
    assert ctrl.z0.shape == (12,) and ctrl.gains["Gamma"].shape == (12, 12)
    assert ctrl.function.size1_in(7) == ctrl.function.size1_out(2) == 12
    res = simulate(baxter, ctrl, hold, constant_wrench(WRENCH), t_final=2.0, dt=0.01)
    assert res.F_hat.shape == res.wrench.shape == (201, 12)
    np.testing.assert_array_equal(res.wrench[-1], WRENCH)
    error = np.abs(res.F_hat - WRENCH).max(axis=1)
    # measured: 0.15 at 0.5 s, 4.6e-3 at 1 s, 4.4e-6 at 2 s [N, N m]
    assert error[0] == np.abs(WRENCH).max() and error[-1] <= 1e-4
    assert np.abs(res.q - res.q_ref).max() <= 0.05  # the robot holds its pose
    # Along the run V' is the one of its derivation, with the 12-entry wrenches.
    lyap = evaluate_lyapunov(baxter, ctrl, res)
    assert np.abs(lyap["Vdot"] - lyap["Vdot_derived"]).max() <= 1e-9 * max(1.0, np.abs(lyap["Vdot"]).max())


def test_observer_estimate_converges_to_the_two_wrenches(baxter, hold):
    ctrl = make_controller("momentum_observer", baxter, Lam=20.0, K_O=100.0)
    res = simulate(baxter, ctrl, hold, WRENCH, t_final=1.0, dt=0.01)
    assert res.F_hat.shape == (101, 12)
    # J^T (17 x 12) has full column rank: the minimum-norm estimate is the wrench (measured 2e-9)
    assert np.abs(res.F_hat[-1] - WRENCH).max() <= 1e-6


def test_impedance_told_the_two_wrenches_cancels_them(baxter, hold):
    ctrl = make_controller("impedance", baxter, Lam=20.0)
    told = simulate(baxter, ctrl, hold, WRENCH, controller_wrench=WRENCH, t_final=0.5, dt=0.01)
    blind = simulate(baxter, ctrl, hold, WRENCH, t_final=0.5, dt=0.01)
    np.testing.assert_array_equal(told.F_hat[-1], WRENCH)
    assert np.abs(told.q - told.q_ref).max() <= 1e-6 < np.abs(blind.q - blind.q_ref).max()
    names, _ = told.columns()
    assert "Fx_left_gripper" in names and "Mz_hat_right_gripper" in names and "z_right_gripper" in names


def test_default_wrench_gains_are_per_tool():
    """A robot's default of one tool (6 diagonal entries, a 6-vector) is repeated for each tool."""
    robot = _two_arms()
    _, Gam, F_hat0 = gains(robot)
    assert Gam.shape == (12, 12) and F_hat0.shape == (12,) and not F_hat0.any()
    robot.controller_defaults = {"Gamma": np.arange(1.0, 7.0) * 1e-3, "F_hat0": np.full(6, 2.25)}
    _, Gam, F_hat0 = gains(robot)
    np.testing.assert_array_equal(np.diag(Gam), np.tile(np.arange(1.0, 7.0) * 1e-3, 2))
    np.testing.assert_array_equal(F_hat0, np.full(12, 2.25))
    assert make_controller("slotine_li", robot).z0.tolist() == [2.25] * 12


def test_wrench_sizes_are_checked_naming_the_argument(baxter, hold):
    with pytest.raises(ValueError, match="F_hat0 must have " + SIZE):
        make_controller("adaptive", baxter, F_hat0=np.zeros(6))
    with pytest.raises(ValueError, match="Gamma must be a scalar, 12 diagonal entries or a 12x12 matrix"):
        make_controller("slotine_li", baxter, Gam=np.eye(6))
    ctrl = make_controller("adaptive", baxter)
    with pytest.raises(ValueError, match="wrench must have " + SIZE):
        simulate(baxter, ctrl, hold, np.zeros(6), t_final=0.1)
    with pytest.raises(ValueError, match="controller_wrench must have " + SIZE):
        simulate(baxter, ctrl, hold, controller_wrench=np.zeros(6), t_final=0.1)
    with pytest.raises(ValueError, match=r"wrench must be a Signal of 12 components \(a wrench \(6 per tool"):
        simulate(baxter, ctrl, hold, constant_wrench(np.zeros(6)), t_final=0.1)
    n = baxter.n_dof
    with pytest.raises(ValueError, match=r"F must have shape \(12\)"):
        ctrl(0.0, baxter.q_home, np.zeros(n), ctrl.z0, baxter.q_home, np.zeros(n), np.zeros(n), np.zeros(6))
    one_tool = make_controller("adaptive", _baxter("left_gripper"))
    with pytest.raises(
        ValueError, match="controller: it was built for a wrench of 6 entries, the plant's has 12"
    ):
        ClosedLoop(baxter, one_tool, hold)
    with pytest.raises(ValueError, match="wrench must have " + SIZE):
        as_wrench_signal(np.zeros(6), "wrench", baxter)


def test_wrench_signals_of_several_tools():
    assert constant_wrench(WRENCH).function.numel_out(0) == 12
    np.testing.assert_array_equal(constant_wrench(WRENCH)(0.3), WRENCH)
    pulse = piecewise_constant_wrench([0.2, 0.4], [WRENCH, np.zeros(12)])
    np.testing.assert_array_equal(pulse(0.3), WRENCH)
    np.testing.assert_array_equal(pulse(0.5), np.zeros(12))
    assert wrench_profile("ramp", lambda t: t * ca.DM(WRENCH)).function.numel_out(0) == 12
    with pytest.raises(
        ValueError, match=r"value must be a vector of 6 wrench entries per tool \(6, 12, ...\)"
    ):
        constant_wrench(np.zeros(7))
    with pytest.raises(ValueError, match="values must be a table of 2 rows of 6 wrench entries per tool"):
        piecewise_constant_wrench([0.2, 0.4], np.zeros((2, 8)))
    with pytest.raises(ValueError, match=r"expr must return a wrench: 6 components per tool"):
        wrench_profile("bad", lambda t: ca.DM.zeros(5))


def _two_arms() -> cm.Robot:
    """A base with two 2-joint arms, a tool at each tip."""
    z, y = np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0])
    joints = [
        Joint("a1", "revolute", -1, transform(p=(0.0, 0.2, 0.1)), z),
        Joint("a2", "revolute", 0, transform(p=(0.4, 0.0, 0.0)), y),
        Joint("b1", "revolute", -1, transform(p=(0.0, -0.2, 0.1)), z),
        Joint("b2", "revolute", 2, transform(p=(0.4, 0.0, 0.0)), y),
    ]
    bodies = [cm.Body(f"link_{j.name}", 1.0, (0.2, 0.0, 0.0), np.diag([0.01, 0.02, 0.02])) for j in joints]
    tools = [Tool("tip_a", 1, transform(p=(0.3, 0.0, 0.0))), Tool("tip_b", 3, transform(p=(0.3, 0.0, 0.0)))]
    return cm.Robot("two_arms", joints, bodies, tool=tools)


def test_predictive_control_takes_the_two_wrenches():
    robot = _two_arms()
    q0 = robot.q_home + 0.3
    held = reference("held", lambda t: ca.DM(q0))
    F = np.r_[0.0, 0.0, -5.0, 0.0, 0.0, 0.0, 0.0, 0.0, -2.0, 0.0, 0.0, 0.0]
    mpc = NMPC(robot, horizon=3, dt=0.05)
    x = cm.interleave(q0, np.zeros(4))
    traj = np.tile(q0, (4, 1))
    tau = mpc.step(x, traj, np.zeros((4, 4)), F)
    # at rest on the reference, the torque that holds the arms against gravity and the wrenches
    np.testing.assert_allclose(tau, robot.inverse_dynamics(q0, np.zeros(4), np.zeros(4), F), atol=1e-4)
    with pytest.raises(ValueError, match=r"F_hat must have 12 entries \(6 per tool: tip_a, tip_b\)"):
        mpc.step(x, traj, np.zeros((4, 4)), np.zeros(6))
    for run in (simulate_nmpc, simulate_rti):
        res = run(robot, held, F, estimator="adaptive", t_final=0.1, dt=0.05, horizon=3)
        assert res.F_hat.shape == res.wrench.shape == (3, 12)
        np.testing.assert_array_equal(res.wrench[-1], F)
    with pytest.raises(ValueError, match=r"wrench must have 12 entries"):
        simulate_nmpc(robot, held, np.zeros(6), t_final=0.1, dt=0.05, horizon=3)
