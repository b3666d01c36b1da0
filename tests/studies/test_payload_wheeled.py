"""The payload study on a wheeled base (``payload --base``): the joint-space laws act on the
reduced model in the wheel and arm coordinates (``WheeledRobot.reduced``).

First that the reduced model is the wheeled robot's dynamics: integrated in ``theta`` it gives
the pseudo-velocities of ``WheeledRobot.simulate`` and the wheel and arm positions, and its
tool is the robot's tool seen from the chassis.  Then the study from the command line, on a
differential-drive cart with a two-joint arm: the parameter-adaptive laws, which learn the
payload, track the tool more closely than the laws that do not.
"""

from __future__ import annotations

import json
import math

import casadi as ca
import numpy as np
import pytest

from casadi_manip.cli import main
from casadi_manip.model.wheeled import WheeledRobot
from tests.model.test_wheeled import AXLE_X, DRIVE, diff_drive_robot
from tests.studies.test_montecarlo_wheeled import CART, CART_BASE


@pytest.fixture(scope="module")
def mobile():
    return WheeledRobot(diff_drive_robot(wheel_mass=1.5, axle_x=AXLE_X), DRIVE)


def test_the_reduced_model_integrates_as_the_wheeled_robot(mobile):
    """Constant wheel and arm torques for 1 s from rest: the reduced model's interleaved state
    (cvodes here) against ``WheeledRobot.simulate`` (both at tolerances 1e-12): ``nu``, the
    wheel and arm positions and the tool in the chassis frame (``R(yaw)^T (p_tool - p_base)``)
    to 1e-8 relative."""
    red = mobile.reduced
    tau = np.array([0.8, -0.3, 0.4, 6.0])  # the arm's pitch joint held roughly against gravity
    run = mobile.simulate(
        np.zeros(mobile.n_q), np.zeros(mobile.n_nu), tau, t_final=1.0, dt=0.1, rtol=1e-12, atol=1e-12
    )
    x = ca.SX.sym("x", 2 * red.n_dof)
    p, F0 = red.inertial_parameters(), np.zeros(red.n_wrench)
    ode = {"x": x, "ode": red.functions["state_derivative"](x, tau, F0, p)}
    grid = list(run.t[1:])
    out = ca.integrator("reduced", "cvodes", ode, 0.0, grid, {"abstol": 1e-12, "reltol": 1e-12})(
        x0=np.zeros(8)
    )
    X = np.hstack([np.zeros((8, 1)), np.array(out["xf"])]).T
    theta, nu = X[:, 0::2], X[:, 1::2]
    np.testing.assert_allclose(nu, run.nu, rtol=1e-8, atol=1e-10)
    index = [mobile.joint_names.index(n) for n in red.joint_names]
    np.testing.assert_allclose(theta, run.q[:, index], rtol=1e-8, atol=1e-10)
    assert np.abs(run.q[-1, :3]).max() > 0.01  # the base did move
    for k in range(run.t.size):
        q = run.q[k]
        yaw = q[2]
        R = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]])
        base = np.array([q[0], q[1], 0.0])
        seen = R.T @ (mobile.robot.tool_position(q) - base)
        np.testing.assert_allclose(red.tool_position(theta[k]), seen, rtol=0, atol=1e-8)


def test_the_reduced_model_pickles_and_its_linearization_is_its_own(mobile):
    import pickle

    red = mobile.reduced
    again = pickle.loads(pickle.dumps(red))
    x0, u0 = np.arange(8) * 0.1, np.array([0.1, 0.2, 0.0, 5.0])
    A, B = red.linearize(x0, u0)
    np.testing.assert_array_equal(again.linearize(x0, u0)[0], A)
    h = 1e-6  # the rate rows of A by central differences of the state derivative
    for j in range(8):
        e = np.zeros(8)
        e[j] = h
        fd = (red.state_derivative(x0 + e, u0) - red.state_derivative(x0 - e, u0)) / (2 * h)
        np.testing.assert_allclose(A[:, j], fd, rtol=0, atol=1e-6)
    np.testing.assert_allclose(B[1::2], np.linalg.inv(red.mass_matrix(x0[0::2])), rtol=1e-10)


def test_payload_on_a_wheeled_cart(tmp_path, capsys):
    """The study from the command line: every law runs, and the parameter-adaptive laws'
    tool error (95th percentile of the RMS over the draws) is at most half the wrench-only and
    computed-torque laws' (measured: 20 to 60 times smaller)."""
    urdf = tmp_path / "cart.urdf"
    urdf.write_text(CART)
    out = tmp_path / "payload"
    argv = ["payload", "--robot", str(urdf), "--tool", "muzzle", *CART_BASE, "--runs", "4"]
    assert main([*argv, "--t-final", "1", "--t-switch", "0.5", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    rms = {name: s["tool_rms_mm_p95"] for name, s in summary["monte_carlo"]["controllers"].items()}
    assert set(rms) == {
        "feedback_linearization",
        "slotine_li",
        "adaptive",
        "slotine_li_parameters",
        "composite",
        "combined",
    }
    learning = max(rms[n] for n in ("slotine_li_parameters", "composite", "combined"))
    fixed = min(rms[n] for n in ("feedback_linearization", "slotine_li", "adaptive"))
    assert learning <= 0.5 * fixed, rms
    assert "wrote" in capsys.readouterr().out
