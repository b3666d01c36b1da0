"""Every law compensates the friction of its model's joint model (issue 19 follow-up).

On a plant ``D qdd + C qd + G + F_j(qd) = tau - J^T F`` whose model is the controller's,
``F_j = fv qd + fc tanh(qd / eps) + f0`` (``control.base.joint_friction``) cancels at the
measured ``qd``, so each law's closed loop is the one its proof states (docs/controllers.md),
pointwise at random states with the velocities near and far from rest, where ``tanh`` is and is
not saturated.  Without the compensation each identity is off by ``F_j``.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from casadi_manip.control import make_controller
from casadi_manip.model.robot import Robot
from casadi_manip.simulate import ClosedLoop
from casadi_manip.simulate.signals import reference

PENDULUM = Path(__file__).parents[1] / "data" / "robots" / "double_pendulum.urdf"
#: (fv [N m s/rad], fc [N m], f0 [N m]) of both joints of the plant.
FRICTION = (0.3, 0.2, 0.1)
F = np.array([0.4, -0.3, 0.2, 0.05, -0.02, 0.03])
TOL = 1e-9


@pytest.fixture(scope="module")
def plant():
    robot = Robot.from_urdf(PENDULUM, joint_model="coulomb-viscous")
    p = robot.inertial_parameters()
    for c in range(robot.n_dof):
        p[robot.n_body_params + 4 * c : robot.n_body_params + 4 * c + 3] = FRICTION
    return robot.with_parameters(p)


def states(robot, n=12, seed=3):
    rng = np.random.default_rng(seed)
    for k in range(n):
        speed = 0.004 if k % 3 == 0 else 2.0  # near rest (tanh not saturated) or not
        q, q_ref = robot.random_configuration(rng), robot.random_configuration(rng)
        yield (
            q,
            rng.uniform(-speed, speed, robot.n_dof),
            q_ref,
            rng.uniform(-1, 1, robot.n_dof),
            rng.uniform(-3, 3, robot.n_dof),
        )


def qdd_of(plant, ctrl, q, qd, z, q_ref, qd_ref, qdd_ref):
    tau, zdot, _ = ctrl(0.0, q, qd, z, q_ref, qd_ref, qdd_ref, F)
    return plant.forward_dynamics(q, qd, tau, F), zdot


def test_friction_is_large_enough_to_matter(plant):
    """The identities below would miss by the friction: at least 0.02 N m at every state (near
    rest, where ``tanh`` is not saturated), 7 orders of magnitude above their tolerances."""
    for _, qd, *_ in states(plant):
        assert np.abs(plant.joint_torque(qd)).max() >= 0.02


@pytest.mark.parametrize("name", ["feedback_linearization", "impedance", "adaptive", "adaptive_dinv"])
def test_eq43_laws_give_the_linear_error_dynamics(plant, name):
    """``e'' + 2 Lam e' + Lam^2 e = 0`` with the wrench known (``impedance``) or estimated
    exactly (``F_hat = F``); feedback linearization has no wrench term, so it runs with none."""
    ctrl = make_controller(name, plant)
    Lam = ctrl.gains["Lambda"]
    for q, qd, q_ref, qd_ref, qdd_ref in states(plant):
        wrench = np.zeros(6) if name == "feedback_linearization" else F
        tau = ctrl(0.0, q, qd, F, q_ref, qd_ref, qdd_ref, F)[0]
        qdd = plant.forward_dynamics(q, qd, tau, wrench)
        e, ed = q - q_ref, qd - qd_ref
        np.testing.assert_allclose(qdd, qdd_ref - 2 * Lam @ ed - Lam @ Lam @ e, rtol=0, atol=1e-8)


@pytest.mark.parametrize("name", ["slotine_li", "slotine_li_parameters", "combined"])
def test_slotine_li_laws_give_their_closed_loop(plant, name):
    """``D s' + C s + K s = 0`` (with ``F_hat = F``, ``p_hat = p``), from which the proofs' ``V' =
    -s^T K s`` follows by the skew symmetry of ``D' - 2C``."""
    ctrl = make_controller(name, plant)
    Lam, K = ctrl.gains["Lambda"], ctrl.gains["K"]
    z = {"slotine_li": F, "slotine_li_parameters": plant.inertial_parameters()}.get(
        name, np.concatenate([plant.inertial_parameters(), F])
    )
    for q, qd, q_ref, qd_ref, qdd_ref in states(plant):
        qdd, _ = qdd_of(plant, ctrl, q, qd, z, q_ref, qd_ref, qdd_ref)
        e, ed = q - q_ref, qd - qd_ref
        s, qd_r, qdd_r = ed + Lam @ e, qd_ref - Lam @ e, qdd_ref - Lam @ ed
        D, C = plant.mass_matrix(q), plant.coriolis_matrix(q, qd)
        residual = D @ (qdd - qdd_r) + C @ (qd - qd_r) + K @ s
        np.testing.assert_allclose(residual, 0.0, rtol=0, atol=TOL)


def test_feedforward_compensates_along_the_reference(plant):
    """On the reference the plant follows it exactly: ``qdd = qdd_ref`` (the friction at
    ``qd_ref``, which is the measured ``qd`` there)."""
    ctrl = make_controller("feedforward", plant)
    for _, _, q_ref, qd_ref, qdd_ref in states(plant):
        tau = ctrl(0.0, q_ref, qd_ref, np.zeros(6), q_ref, qd_ref, qdd_ref, np.zeros(6))[0]
        np.testing.assert_allclose(plant.forward_dynamics(q_ref, qd_ref, tau), qdd_ref, rtol=0, atol=1e-8)


def test_momentum_observer_has_the_friction_in_its_model(plant):
    """``d/dt (D qd) - xi' = tau_ext - r`` with ``tau_ext = -J^T F``: the friction is not part
    of what the residual sees."""
    ctrl = make_controller("momentum_observer", plant)
    q_s, qd_s, qdd_s = (ca.SX.sym(n, 2) for n in ("q", "qd", "qdd"))
    D = plant.functions["mass_matrix"](q_s, plant.inertial_parameters())
    pdot = ca.Function("pdot", [q_s, qd_s, qdd_s], [D @ qdd_s + ca.jtimes(D @ qd_s, q_s, qd_s)])
    K_O = ctrl.gains["K_O"]
    rng = np.random.default_rng(5)
    for q, qd, q_ref, qd_ref, qdd_ref in states(plant):
        z = rng.normal(size=2)
        qdd, zdot = qdd_of(plant, ctrl, q, qd, z, q_ref, qd_ref, qdd_ref)
        r = K_O @ (plant.mass_matrix(q) @ qd - z)
        tau_ext = -plant.wrench_jacobian(q).T @ F
        np.testing.assert_allclose(np.array(pdot(q, qd, qdd)).ravel() - zdot, tau_ext - r, rtol=0, atol=TOL)


def test_momentum_observer_does_not_report_friction_as_a_wrench(plant):
    """Along a run with no wrench and the joints sliding, the observer's estimate stays at zero
    (it reported the friction, up to 0.3 N m on each joint, before)."""
    ctrl = make_controller("momentum_observer", plant)
    ref = reference("swing", lambda t: ca.vertcat(0.3 * (1 - ca.cos(3 * t)), 0.2 * (1 - ca.cos(4 * t))))
    q0, qd0, _ = ref(0.0)
    res = ClosedLoop(plant, ctrl, ref).run(q0, qd0, t_final=1.0, dt=1e-3, rtol=1e-10, atol=1e-10)
    assert np.abs(res.qd).max() > 0.5  # the joints slide, and the friction acts
    torque = np.array([plant.wrench_jacobian(q).T @ f for q, f in zip(res.q, res.F_hat, strict=True)])
    assert np.abs(torque).max() <= 1e-6
    assert np.abs(res.joint_error).max() <= 1e-6
