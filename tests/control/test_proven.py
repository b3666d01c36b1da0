"""The adaptive laws with complete proofs and the momentum observer (issue 5).

The proofs (docs/controllers.md) predict V' exactly for a constant wrench; the
tests check the prediction along simulated closed-loop runs, both pointwise (with the
simulated accelerations) and integrated over the run (V(t) - V(0) against the
integral of the predicted V'), which does not rely on any derivative formula.
"""

import casadi as ca
import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.control import make_controller
from casadi_manip.simulate import ClosedLoop
from casadi_manip.simulate.signals import constant_wrench, reference

F_CONST = np.array([1.5, -1.0, 2.0, 0.2, 0.3, -0.1])


@pytest.fixture(scope="module")
def robot():
    return cm.MobileManipulator("consistent")


def moving_reference():
    return reference(
        "wave",
        lambda t: ca.vertcat(
            0.2 * ca.sin(3 * t),
            0.3 + 0.4 * ca.sin(2 * t),
            0.4 - 0.3 * ca.cos(2.5 * t),
            0.2 + 0.2 * ca.sin(4 * t),
        ),
    )


def run(robot, name, **gains):
    ctrl = make_controller(name, robot, **gains)
    ref = moving_reference()
    loop = ClosedLoop(robot, ctrl, ref, constant_wrench(F_CONST))
    r0 = ref(0.0)
    return ctrl, loop.run(r0[0] + np.array([0.05, -0.05, 0.08, -0.1]), r0[1], t_final=1.0, dt=2.5e-4)


def sliding(ctrl, res):
    lam = ctrl.gains["Lambda"]
    e, ed = res.q - res.q_ref, res.qd - res.qd_ref
    s = ed + e @ lam.T
    sd = (res.qdd - res.qdd_ref) + ed @ lam.T
    return s, sd


def zdots(ctrl, res):
    return np.array(
        [
            ctrl(t, q, qd, z, qr, qdr, qddr, np.zeros(6))[1]
            for t, q, qd, z, qr, qdr, qddr in zip(
                res.t, res.q, res.qd, res.F_hat, res.q_ref, res.qd_ref, res.qdd_ref, strict=False
            )
        ]
    )


def integral_gap(V, Vdot, t, t0=0.1):
    """max |V(t) - V(t0) - int_t0^t Vdot| / V(t0) for t >= t0, by the trapezoidal rule.

    It starts after the first 0.1 s: there ``F_hat`` and ``s`` exchange energy in a
    millisecond oscillation (the gains ``Gam^-1 J D^-1`` reach 1e5 1/s) that the
    0.25 ms output grid does not resolve, although the pointwise identity holds.
    """
    k = np.searchsorted(t, t0)
    V, Vdot, t = V[k:], Vdot[k:], t[k:]
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (Vdot[1:] + Vdot[:-1]) * np.diff(t))])
    return np.abs(V - V[0] - integral).max() / V[0]


def test_adaptive_dinv_lyapunov_derivative(robot):
    ctrl, res = run(robot, "adaptive_dinv")
    Gam, Lam = ctrl.gains["Gamma"], ctrl.gains["Lambda"]
    s, sd = sliding(ctrl, res)
    Ft = res.F_hat - F_CONST
    V = 0.5 * np.einsum("ni,ni->n", s, s) + 0.5 * np.einsum("ni,ij,nj->n", Ft, Gam, Ft)
    Vdot = np.einsum("ni,ni->n", s, sd) + np.einsum("ni,ij,nj->n", Ft, Gam, zdots(ctrl, res))
    proven = -np.einsum("ni,ij,nj->n", s, Lam, s)
    assert np.abs(proven).max() > 1e-3  # the run is not trivial
    assert np.abs(Vdot - proven).max() <= 1e-8 * np.abs(proven).max()
    assert integral_gap(V, proven, res.t) <= 1e-4


def test_slotine_li_lyapunov_derivative(robot):
    ctrl, res = run(robot, "slotine_li")
    Gam, K = ctrl.gains["Gamma"], ctrl.gains["K"]
    s, sd = sliding(ctrl, res)
    Ft = res.F_hat - F_CONST
    e = robot.eom
    Ddot = ca.Function(
        "Ddot",
        [e.q, e.qd],
        [
            ca.substitute(
                ca.reshape(ca.jtimes(ca.vec(e.D), e.q, e.qd), 4, 4), e.p, ca.DM(robot.inertial_parameters())
            )
        ],
    )
    D = np.array([robot.mass_matrix(q) for q in res.q])
    Dd = np.array([np.array(Ddot(q, qd)) for q, qd in zip(res.q, res.qd, strict=False)])
    V = 0.5 * np.einsum("ni,nij,nj->n", s, D, s) + 0.5 * np.einsum("ni,ij,nj->n", Ft, Gam, Ft)
    Vdot = (
        np.einsum("ni,nij,nj->n", s, D, sd)
        + 0.5 * np.einsum("ni,nij,nj->n", s, Dd, s)
        + np.einsum("ni,ij,nj->n", Ft, Gam, zdots(ctrl, res))
    )
    proven = -np.einsum("ni,ij,nj->n", s, K, s)
    assert np.abs(proven).max() > 1e-4
    assert np.abs(Vdot - proven).max() <= 1e-8 * np.abs(proven).max()
    assert integral_gap(V, proven, res.t) <= 1e-4


def test_paper_adaptive_law_violates_its_own_eq58(robot):
    """For contrast: along the same run the paper's law does not give V' = -s^T Lam s."""
    from casadi_manip.analysis.lyapunov import evaluate_lyapunov

    ctrl, res = run(robot, "adaptive")
    L = evaluate_lyapunov(robot, ctrl, res)
    assert np.abs(L["Vdot"] - L["Vdot_paper"]).max() > 0.1 * np.abs(L["Vdot_paper"]).max()
    np.testing.assert_allclose(L["Vdot"], L["Vdot_derived"], atol=1e-9 * np.abs(L["Vdot"]).max())


def test_momentum_observer_residual_is_a_first_order_filter(robot):
    """Holding still under a constant wrench: r' = K_O (tau_ext - r), so the estimate of
    J^T F follows 1 - exp(-K_O t) and the wrench estimate reproduces J^T F."""
    q_hold = np.array([0.1, 0.3, 0.4, 0.5])
    ctrl = make_controller("momentum_observer", robot, K_O=50.0)
    loop = ClosedLoop(
        robot, ctrl, reference("hold", lambda t: ca.DM(q_hold) + 0 * t), constant_wrench(F_CONST)
    )
    res = loop.run(q_hold, np.zeros(4), t_final=0.5, dt=1e-3)
    J = robot.wrench_jacobian(q_hold)
    seen = J.T @ F_CONST
    est = np.array([robot.wrench_jacobian(q).T @ f for q, f in zip(res.q, res.F_hat, strict=False)])
    closed = np.outer(1 - np.exp(-50.0 * res.t), seen)
    assert np.abs(est - closed).max() < 5e-3 * np.abs(seen).max()
    np.testing.assert_allclose(est[-1], seen, rtol=1e-6, atol=1e-9)
    assert np.abs(res.joint_error[-1]).max() < 1e-6  # the fed-forward estimate cancels the wrench


@pytest.mark.parametrize("name", ["adaptive_dinv", "slotine_li", "momentum_observer"])
def test_new_laws_regulate_under_a_constant_wrench(robot, name):
    q_goal = np.array([0.0, 0.3, 0.4, 0.5])
    ctrl = (
        make_controller(name, robot)
        if name == "momentum_observer"
        else make_controller(name, robot, F_hat0=np.zeros(6))
    )
    res = ClosedLoop(
        robot, ctrl, reference("hold", lambda t: ca.DM(q_goal) + 0 * t), constant_wrench(F_CONST)
    ).run(q_goal, np.zeros(4), t_final=3.0, dt=1e-2)
    assert np.abs(res.joint_error[-1]).max() < 1e-4


@pytest.mark.parametrize(
    "name,gains,match",
    [
        ("slotine_li", {"K": -np.eye(4)}, "K"),
        ("momentum_observer", {"K_O": 0.0}, "K_O"),
        ("adaptive_dinv", {"Gam": np.ones((6, 6))}, "Gamma"),
    ],
)
def test_bad_gains_of_the_new_laws(robot, name, gains, match):
    with pytest.raises(ValueError, match=match):
        make_controller(name, robot, **gains)


def test_coriolis_product_without_forming_christoffel(robot):
    from casadi_manip.control.proven import coriolis_product

    rng = np.random.default_rng(4)
    q, a, b = (ca.SX.sym(n, 4) for n in "qab")
    f = ca.Function("Cab", [q, a, b], [coriolis_product(robot, q, a, b, robot.inertial_parameters())])
    for _ in range(20):
        qn, an, bn = rng.normal(size=(3, 4))
        np.testing.assert_allclose(
            np.array(f(qn, an, bn)).ravel(), robot.coriolis_matrix(qn, an) @ bn, atol=1e-12
        )
