"""Dynamics (Eqs. 12-35): structure, independent derivations, energy conservation."""

import casadi as ca
import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.model.lagrangian import spd_solve
from casadi_manip.paper import RobotDescription

from ..conftest import random_states
from ..reference.dynamics import P, lagrange_terms, paper_energies, rnea

N_RANDOM = 1000


def batch(robot, name, *args):
    """Evaluate a robot Function on many points at once (columns), nominal parameters."""
    f = robot.functions[name].map(args[0].shape[0])
    out = f(*[a.T for a in args], robot.inertial_parameters())
    return [np.array(o) for o in (out if isinstance(out, tuple) else [out])]


def test_mass_matrix_spd_and_skew_symmetry(robot, rng):
    """D symmetric positive definite and Ddot - 2C skew-symmetric at 1000 random states."""
    e = robot.eom
    Ddot = ca.reshape(ca.jtimes(ca.vec(e.D), e.q, e.qd), 4, 4)
    N = ca.Function("N", [e.q, e.qd, e.p], [e.D, Ddot - 2 * e.christoffel()]).map(N_RANDOM)
    q, qd = random_states(rng, N_RANDOM)
    D_all, N_all = (
        np.array(M).reshape(4, N_RANDOM, 4).transpose(1, 0, 2)
        for M in N(q.T, qd.T, robot.inertial_parameters())
    )
    assert np.abs(D_all - D_all.transpose(0, 2, 1)).max() < 1e-15
    assert np.linalg.eigvalsh(D_all).min() > 1e-4
    scale = np.abs(N_all).max()
    assert scale > 1e-3  # the check is not vacuous
    assert np.abs(N_all + N_all.transpose(0, 2, 1)).max() < 1e-12 * max(1.0, scale)


def test_christoffel_factorisation_gives_coriolis_vector(robot, rng):
    q, qd = random_states(rng, N_RANDOM)
    C, Cqd = batch(robot, "coriolis_matrix", q, qd)[0], batch(robot, "coriolis_vector", q, qd)[0]
    C = C.reshape(4, N_RANDOM, 4).transpose(1, 0, 2)
    np.testing.assert_allclose(np.einsum("nij,nj->in", C, qd), Cqd, atol=1e-12)


def test_forward_and_inverse_dynamics_are_inverse(robot, rng):
    q, qd = random_states(rng, 200)
    qdd = rng.normal(size=(200, 4)) * 5
    F = rng.normal(size=(200, 6)) * 3
    for wrench in (np.zeros((200, 6)), F):
        tau = batch(robot, "inverse_dynamics", q, qd, qdd, wrench)[0]
        back = batch(robot, "forward_dynamics", q, qd, tau.T, wrench)[0]
        np.testing.assert_allclose(back, qdd.T, rtol=1e-10, atol=1e-9)


def test_wrench_enters_through_jacobian_transpose(robot, rng):
    q, qd = random_states(rng, 1)
    F = np.array([1.0, -2.0, 0.5, 0.3, 0.2, -0.1])
    dtau = robot.inverse_dynamics(q[0], qd[0], np.zeros(4), F) - robot.inverse_dynamics(
        q[0], qd[0], np.zeros(4)
    )
    np.testing.assert_allclose(dtau, robot.wrench_jacobian(q[0]).T @ F, atol=1e-13)


def test_consistent_against_newton_euler(rng):
    """D, C qd, G and the wrench term against an independent recursive Newton-Euler."""
    robot = cm.MobileManipulator("consistent")
    worst = 0.0
    for q, qd in zip(*random_states(rng, 100), strict=False):
        qdd = rng.normal(size=4)
        F = rng.normal(size=6)
        G = rnea(q, np.zeros(4), np.zeros(4))
        D = np.column_stack([rnea(q, np.zeros(4), e, gravity=False) for e in np.eye(4)])
        Cqd = rnea(q, qd, np.zeros(4), gravity=False)
        worst = max(
            worst,
            np.abs(robot.mass_matrix(q) - D).max(),
            np.abs(robot.gravity_vector(q) - G).max(),
            np.abs(robot.coriolis_vector(q, qd) - Cqd).max(),
            np.abs(robot.inverse_dynamics(q, qd, qdd, F) - rnea(q, qd, qdd, F)).max(),
        )
    assert worst < 1e-9


@pytest.mark.parametrize("model,a3", [("paper", 1.0), ("eq39", 0.5)])
def test_printed_variants_against_numeric_lagrangian(model, a3, rng):
    """D, C qd, G of the printed energies against a numpy Lagrangian derivation."""
    robot = cm.MobileManipulator(model)

    def energies(q, qd):
        return paper_energies(q, qd, link3_a3=a3)

    for q, qd in zip(*random_states(rng, 30), strict=False):
        D, Cqd, G = lagrange_terms(energies, q, qd)
        np.testing.assert_allclose(robot.mass_matrix(q), D, atol=1e-12)
        np.testing.assert_allclose(robot.gravity_vector(q), G, atol=1e-9)
        np.testing.assert_allclose(robot.coriolis_vector(q, qd), Cqd, atol=1e-9)
        T, U = robot.energy(q, qd)
        assert np.allclose((T, U), energies(q, qd), atol=1e-13)


def test_mid_point_reading_of_print_equals_consistent_chain(rng):
    """The printed energies with both points at mid-link and rotating tensors are the
    rigid-body chain: two independent constructions of the same Lagrangian."""
    chain = cm.MobileManipulator("consistent")
    reading = cm.MobileManipulator(cm.PaperReading(link2_z=0.5, link3_a3=0.5, inertia_frame="link"))
    for q, qd in zip(*random_states(rng, 50), strict=False):
        np.testing.assert_allclose(reading.mass_matrix(q), chain.mass_matrix(q), atol=1e-14)
        np.testing.assert_allclose(reading.coriolis_vector(q, qd), chain.coriolis_vector(q, qd), atol=1e-13)
        np.testing.assert_allclose(reading.gravity_vector(q), chain.gravity_vector(q), atol=1e-13)


def test_hand_derived_closed_forms(robots):
    p = P
    m_rail = 4 * p.m_w + p.m_b + p.m1 + p.m2 + p.m3
    for q in ([0.0, 0.0, 0.0, 0.0], [1.0, 0.3, -0.5, 0.7], [-2.0, 1.2, 0.4, -1.1]):
        t2, t23 = q[2], q[2] + q[3]
        c2, c23 = np.cos(t2), np.cos(t23)
        G = np.array(
            [
                0,
                0,
                p.g * (p.m2 * p.a2 / 2 * c2 + p.m3 * (p.a2 * c2 + p.a3 / 2 * c23)),
                p.g * p.m3 * p.a3 / 2 * c23,
            ]
        )
        for robot in robots.values():
            D = robot.mass_matrix(q)
            assert D[0, 0] == pytest.approx(m_rail * p.r**2 + 4 * p.I_wy, abs=1e-15)
            np.testing.assert_allclose(robot.gravity_vector(q), G, atol=1e-14)  # Eqs. 15-17 in every variant
        # d22 (yaw inertia) of the printed reading: fixed tensors, link-2 radius a2/2, link-3 radius at the tip.
        d22_paper = (
            p.I_1z + p.I_2z + p.I_3z + p.m2 * (p.a2 / 2 * c2) ** 2 + p.m3 * (p.a2 * c2 + p.a3 * c23) ** 2
        )
        assert robots["paper"].mass_matrix(q)[1, 1] == pytest.approx(d22_paper, abs=1e-15)
        d22_chain = (
            p.I_1z
            + p.I_2z * c2**2
            + p.I_3z * c23**2
            + p.m2 * (p.a2 / 2 * c2) ** 2
            + p.m3 * (p.a2 * c2 + p.a3 / 2 * c23) ** 2
        )
        assert robots["consistent"].mass_matrix(q)[1, 1] == pytest.approx(d22_chain, abs=1e-15)
        # d44 = I_3y + m3 |d(point)/d th3|^2
        assert robots["paper"].mass_matrix(q)[3, 3] == pytest.approx(p.I_3y + p.m3 * p.a3**2, abs=1e-15)
        assert robots["eq39"].mass_matrix(q)[3, 3] == pytest.approx(p.I_3y + p.m3 * p.a3**2 / 4, abs=1e-15)


# Eq. 35 as printed: 1 where the paper shows a symbol, 0 where it shows a zero.
PRINTED_D = np.array([[1, 1, 1, 1], [1, 1, 0, 0], [1, 0, 1, 1], [1, 0, 1, 1]])
PRINTED_C = np.array([[0, 1, 1, 1], [0, 1, 1, 1], [0, 1, 1, 1], [0, 1, 1, 1]])
PRINTED_G = np.array([0, 1, 1, 1])


def test_structure_of_eq35(robot, rng):
    """Which entries of D, C, G vanish identically, against the structure printed in Eq. 35.

    D agrees with the print.  C and G differ in two places, recorded in the errata:
    c44 = 1/2 dd44/dq . qd vanishes because d44 is constant, and g(theta1) = dU/dtheta1
    vanishes because no potential energy depends on the yaw angle.
    """
    q, qd = random_states(rng, 50)
    D = np.array([robot.mass_matrix(x) for x in q])
    C = np.array([robot.coriolis_matrix(x, v) for x, v in zip(q, qd, strict=False)])
    G = np.array([robot.gravity_vector(x) for x in q])

    def mask(M):
        return (np.abs(M).max(axis=0) > 1e-12).astype(int)

    np.testing.assert_array_equal(mask(D), PRINTED_D)
    expected_C = PRINTED_C.copy()
    expected_C[3, 3] = 0
    np.testing.assert_array_equal(mask(C), expected_C)
    expected_G = PRINTED_G.copy()
    expected_G[1] = 0
    np.testing.assert_array_equal(mask(G), expected_G)
    # Zero to round-off: no velocity term of the rail, no gravity torque on rail or yaw.
    # (The recursive algorithms leave 1e-17 where the first edition's formulation had
    # structural zeros.)
    assert np.abs(C[:, :, 0]).max() < 1e-15 and np.abs(G[:, :2]).max() < 1e-15


def test_unforced_model_conserves_energy(robot):
    """5 s from a moving state, no torque and no wrench: relative drift < 1e-8."""
    x = ca.SX.sym("x", 8)
    ode = robot.functions["state_derivative"](x, ca.DM.zeros(4), ca.DM.zeros(6), robot.inertial_parameters())
    sim = ca.integrator(
        "sim",
        "cvodes",
        {"x": x, "ode": ode},
        0.0,
        np.linspace(0, 5, 51)[1:],
        {"abstol": 1e-14, "reltol": 1e-13, "max_num_steps": 200000},
    )
    q0, qd0 = np.array([0.0, 0.2, 0.4, -0.3]), np.array([0.5, 1.0, -1.5, 2.0])
    X = np.array(sim(x0=cm.interleave(q0, qd0))["xf"])
    E = np.array([sum(robot.energy(col[0::2], col[1::2])) for col in X.T])
    E0 = sum(robot.energy(q0, qd0))
    T0 = robot.energy(q0, qd0)[0]
    assert np.abs(X[1::2, -1] - qd0).max() > 0.1  # it really moved
    assert np.abs(E - E0).max() / abs(E0) < 1e-8
    assert np.abs(E - E0).max() / T0 < 1e-8


def test_spd_solve_against_numpy(rng):
    M = ca.SX.sym("M", 5, 5)
    b = ca.SX.sym("b", 5)
    f = ca.Function("f", [M, b], [spd_solve(M, b)])
    for _ in range(20):
        A = rng.normal(size=(5, 5))
        A = A @ A.T + 0.1 * np.eye(5)
        rhs = rng.normal(size=5)
        np.testing.assert_allclose(np.array(f(A, rhs)).ravel(), np.linalg.solve(A, rhs), rtol=1e-10)


def test_full_arm_with_wrist_masses_is_one_description_away(rng):
    """The 7-joint chain with massive wrist links: same code, a 7x7 model."""
    base = cm.paper_robot()
    wrist = tuple(
        cm.Body(f"link{i}", 0.1, (0.0, 0.0, -0.01), ((1e-4, 0, 0), (0, 1e-4, 0), (0, 0, 1e-4)))
        for i in (4, 5, 6)
    )
    desc = RobotDescription("full_arm", base.rail, base.rows, base.bodies + wrist)
    robot = cm.MobileManipulator("consistent", description=desc)
    q, qd = random_states(rng, 20, n_dof=7)
    for x, v in zip(q, qd, strict=False):
        D = robot.mass_matrix(x)
        assert D.shape == (7, 7) and np.linalg.eigvalsh(D).min() > 0
        np.testing.assert_allclose(
            robot.inverse_dynamics(x, v, robot.forward_dynamics(x, v, np.ones(7))), np.ones(7), atol=1e-9
        )
    assert robot.wrench_jacobian(np.zeros(7)).shape == (6, 7)
    # Wrist rows without bodies are kinematics only: the paper's 4-joint dynamics, whatever the name.
    paper = cm.MobileManipulator("consistent")
    light = RobotDescription("light", base.rail, base.rows, base.bodies)
    np.testing.assert_allclose(
        cm.MobileManipulator("consistent", description=light).mass_matrix(q[0, :4]),
        paper.mass_matrix(q[0, :4]),
        atol=1e-15,
    )


def test_recursive_algorithms_equal_lagrangian_of_the_dh_chain(rng):
    """The consistent model's RNEA/CRBA on the kinematic tree against the Lagrangian of
    the energies written on the DH chain (another forward kinematics, another route)."""
    from casadi_manip.model.kinematics import geometric_jacobian
    from casadi_manip.model.lagrangian import equations_of_motion
    from casadi_manip.paper.description import chain_frames

    from ..reference.dynamics import chain_energies

    robot = cm.MobileManipulator("consistent")
    e = robot.eom
    T, U = chain_energies(robot.description, e.q, e.qd)
    J = geometric_jacobian(chain_frames(robot.description, e.q)[-1], e.q)
    lag = equations_of_motion(e.q, e.qd, T, U, J, e.p)
    p0 = robot.inertial_parameters()
    f_rec = ca.Function("recursive", [e.q, e.qd, e.p], [e.D, e.Cqd, e.G, e.J, e.christoffel()])
    f_lag = ca.Function("lagrangian", [lag.q, lag.qd], [lag.D, lag.Cqd, lag.G, lag.J, lag.christoffel()])
    for q, qd in zip(*random_states(rng, 100), strict=False):
        for a, b in zip(f_rec(q, qd, p0), f_lag(q, qd), strict=False):
            np.testing.assert_allclose(np.array(a), np.array(b), atol=1e-12)
