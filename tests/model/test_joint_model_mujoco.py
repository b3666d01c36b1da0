"""The joint model against MuJoCo: the same URDF (``to_urdf`` of the double pendulum with
damping, friction and armature; no geometry, so no contacts), the same torque input, the same
integrator (RK4 at the same step, the torque held over each step).

MuJoCo reads ``<dynamics damping friction>`` as ``dof_damping`` and ``dof_frictionloss`` and
ignores ``<casadi_manip:armature>``, which is set in ``dof_armature``.  Its damping and armature
are the viscous friction and the rotor inertia of the joint model, so the trajectories agree to
rounding.  Its friction loss is a constraint, not ``fc tanh(qd / eps)``: the two agree where the
joints slide, at speeds where ``tanh(qd / eps)`` is 1 in floating point (``|qd| > 19 eps``) and
MuJoCo's constraint force saturates at the friction loss, and are compared there only.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from casadi_manip.model.dynamics import interleave
from casadi_manip.model.robot import Robot

mujoco = pytest.importorskip("mujoco")

PENDULUM = Path(__file__).parents[1] / "data" / "robots" / "double_pendulum.urdf"
DT = 1e-3
#: Agreement of the two RK4 runs [rad, rad/s]: both integrate the same ODE at the same step, so
#: they differ by the rounding of two implementations of the dynamics (measured: below 1e-14).
TOL = 1e-10


def _pair(fv, fc, armature):
    """Our pendulum with the joint model at ``(fv, fc, armature)`` per joint, and MuJoCo's model
    of its ``to_urdf``, RK4 at :data:`DT`."""
    robot = Robot.from_urdf(PENDULUM, joint_model="coulomb-viscous")
    p = robot.inertial_parameters()
    p[20:] = [v for joint in zip(fv, fc, (0.0, 0.0), armature, strict=True) for v in joint]
    robot = robot.with_parameters(p)
    model = mujoco.MjModel.from_xml_string(robot.to_urdf())
    np.testing.assert_array_equal(model.dof_damping, fv)
    np.testing.assert_array_equal(model.dof_frictionloss, fc)
    model.dof_armature[:] = armature
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    model.opt.timestep = DT
    np.testing.assert_array_equal(model.opt.gravity, robot.gravity)
    return robot, model


def _runs(robot, model, q0, qd0, torque, n_steps):
    """Both runs from ``(q0, qd0)`` under ``torque(t)``: the largest difference of positions and
    rates, and the smallest joint speed of ours along the way."""
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = q0, qd0
    f, p, F = robot.functions["state_derivative"], robot.inertial_parameters(), np.zeros(6)
    x = interleave(q0, qd0)
    worst, slowest = 0.0, np.inf
    for k in range(n_steps):
        u = torque(k * DT)
        data.qfrc_applied[:] = u
        mujoco.mj_step(model, data)
        k1 = np.array(f(x, u, F, p)).ravel()
        k2 = np.array(f(x + DT / 2 * k1, u, F, p)).ravel()
        k3 = np.array(f(x + DT / 2 * k2, u, F, p)).ravel()
        k4 = np.array(f(x + DT * k3, u, F, p)).ravel()
        x = x + DT / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        worst = max(worst, float(np.abs(x[0::2] - data.qpos).max()), float(np.abs(x[1::2] - data.qvel).max()))
        slowest = min(slowest, float(np.abs(x[1::2]).min()))
    return worst, slowest


def test_damping_and_armature_agree_with_mujoco():
    """2 s under a sinusoidal torque from rest (the pendulum swings through zero speed): the same
    trajectory to 1e-10."""
    robot, model = _pair((0.05, 0.03), (0.0, 0.0), (0.001, 0.002))

    def torque(t):
        return np.array([0.05 * np.sin(3 * t), -0.03 * np.cos(2 * t)])

    worst, _ = _runs(robot, model, np.array([0.4, -0.3]), np.zeros(2), torque, 2000)
    print(f"damping + armature against MuJoCo: {worst:.3g}")
    assert worst <= TOL


def test_coulomb_friction_agrees_with_mujoco_where_the_joints_slide():
    """0.3 s without input from ``qd = (4, 4)`` rad/s, the joints never slower than 0.5 rad/s (50
    eps, where ``tanh`` is 1): MuJoCo's friction loss is ``fc`` there and the trajectories agree to
    1e-10; without the friction loss in MuJoCo they differ by far more (the friction matters)."""
    fv, fc, armature = (0.05, 0.03), (0.02, 0.01), (0.001, 0.002)
    robot, model = _pair(fv, fc, armature)
    q0, qd0 = np.array([0.4, -0.3]), np.array([4.0, 4.0])
    worst, slowest = _runs(robot, model, q0, qd0, lambda t: np.zeros(2), 300)
    print(
        f"Coulomb friction against MuJoCo's friction loss while sliding: {worst:.3g} (slowest {slowest:.3g} rad/s)"
    )
    assert slowest >= 0.5  # the comparison's premise: tanh(qd / eps) == 1 all along
    assert worst <= TOL
    model.dof_frictionloss[:] = 0.0
    without, _ = _runs(robot, model, q0, qd0, lambda t: np.zeros(2), 300)
    assert without >= 1e-4
