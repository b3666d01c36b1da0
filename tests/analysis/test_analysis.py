"""Linearization, controllability (Eqs. 36-41) and the Eq. 39 operating-point fit."""

import casadi as ca
import control
import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.paper import PRINTED_A, PRINTED_B, reading_family

EQ39_X0 = cm.interleave(np.array(cm.EQ39_OPERATING_POINT["q0"]), np.zeros(4))


def test_state_derivative_interleaves_eq37(robot):
    q, qd, tau = (
        np.array([0.1, 0.2, 0.3, 0.4]),
        np.array([1.0, -1.0, 0.5, 2.0]),
        np.array([1.0, 0.0, -1.0, 0.5]),
    )
    xdot = robot.state_derivative(cm.interleave(q, qd), tau)
    np.testing.assert_array_equal(xdot[0::2], qd)
    np.testing.assert_allclose(xdot[1::2], robot.forward_dynamics(q, qd, tau), atol=1e-14)


def test_linearization_against_finite_differences(robot, rng):
    x0 = rng.uniform(-1, 1, 8)
    u0 = rng.uniform(-1, 1, 4)
    F = rng.uniform(-1, 1, 6)
    A, B = cm.linearize(robot, x0, u0, F)
    h = 1e-6
    Afd = np.column_stack(
        [
            (robot.state_derivative(x0 + h * e, u0, F) - robot.state_derivative(x0 - h * e, u0, F)) / (2 * h)
            for e in np.eye(8)
        ]
    )
    Bfd = np.column_stack(
        [
            (robot.state_derivative(x0, u0 + h * e, F) - robot.state_derivative(x0, u0 - h * e, F)) / (2 * h)
            for e in np.eye(4)
        ]
    )
    np.testing.assert_allclose(A, Afd, atol=1e-6 * max(1, np.abs(A).max()))
    np.testing.assert_allclose(B, Bfd, atol=1e-6 * max(1, np.abs(B).max()))


def test_linearization_is_the_jacobian_of_the_state_derivative(robot, rng):
    # The linearization comes from the inverse dynamics' derivatives (-D^-1 dID/d(q, qd) at
    # qdd = FD, B = D^-1); the Jacobian of the forward dynamics by AD is the reference.
    f = robot.functions["state_derivative"]
    x, u, F, p = f.sx_in()
    xdot = f(x, u, F, p)
    jacobian = ca.Function("ad_jacobian", [x, u, F, p], [ca.jacobian(xdot, x), ca.jacobian(xdot, u)])
    for _ in range(5):
        x0, u0, F0 = rng.uniform(-1, 1, 8), rng.uniform(-20, 20, 4), rng.uniform(-5, 5, 6)
        reference = jacobian(x0, u0, F0, robot.inertial_parameters())
        for ours, ad in zip(cm.linearize(robot, x0, u0, F0), reference, strict=True):
            ad = np.array(ad)
            assert np.abs(ours - ad).max() <= 1e-12 * np.abs(ad).max()


def test_B_is_inverse_mass_matrix(robot):
    q = np.array([0.0, 0.3, -0.2, 0.9])
    _, B = cm.linearize(robot, cm.interleave(q, np.zeros(4)), np.zeros(4))
    np.testing.assert_allclose(B[1::2] @ robot.mass_matrix(q), np.eye(4), atol=1e-12)
    assert np.all(B[0::2] == 0)


def test_eq39_variant_reproduces_printed_A_and_B():
    A, B = cm.linearize(cm.MobileManipulator("eq39"), EQ39_X0, np.zeros(4))
    assert np.abs(A - PRINTED_A).max() < 5e-5  # printed to four decimals
    assert max(abs(B[i, j] - v) for (i, j), v in PRINTED_B.items()) < 5e-5
    # The shredded B entries (docs/paper-errata.md): "06.9782" is 206.9782, "2.2449" reads 2.2445.
    assert B[7, 3] == pytest.approx(206.9782, abs=5e-5)
    assert B[1, 1] == pytest.approx(2.2445, abs=5e-5)


def test_printed_model_does_not_reproduce_eq39():
    A, _ = cm.linearize(cm.MobileManipulator("paper"), EQ39_X0, np.zeros(4))
    assert np.abs(A - PRINTED_A).max() > 1.0


def test_controllability_rank_eight_where_expected(robot):
    A, B = cm.linearize(robot, EQ39_X0, np.zeros(4))
    rep = cm.controllability(A, B)
    assert rep.rank == 8 and rep.controllable
    assert rep.matrix.shape == (8, 32)
    assert rep.singular_values.shape == (8,)
    assert rep.condition_number == pytest.approx(rep.singular_values[0] / rep.singular_values[-1])


def test_controllability_matrix_agrees_with_python_control(robot):
    A, B = cm.linearize(robot, EQ39_X0, np.zeros(4))
    np.testing.assert_allclose(cm.controllability(A, B).matrix, control.ctrb(A, B), rtol=1e-12)


def test_rank_deficient_system_detected():
    # A double integrator and an oscillator; the input drives only the integrator.
    A = np.zeros((4, 4))
    A[0, 1] = A[2, 3] = 1.0
    A[3, 2] = -1.0
    B = np.array([[0.0], [1.0], [0.0], [0.0]])
    rep = cm.controllability(A, B)
    assert rep.rank == 2 and not rep.controllable and rep.condition_number == np.inf
    # A weak coupling makes it controllable, with a rank that depends on the stated tolerance.
    B2 = np.array([[0.0], [1.0], [0.0], [1e-7]])
    assert cm.controllability(A, B2).rank == 4
    assert cm.controllability(A, B2, tol=1e-4).rank == 2


def test_robot_driven_by_the_rail_alone_is_uncontrollable():
    """With only the rail motor, the yaw joint is unreachable at the stretched, resting
    arm: by symmetry y = 0, yaw does not couple to the rail there (d12 = 0)."""
    robot = cm.MobileManipulator("consistent")
    q0 = np.zeros(4)
    A, B = cm.linearize(robot, np.zeros(8), robot.gravity_vector(q0))
    assert abs(robot.mass_matrix(q0)[0, 1]) < 1e-15
    assert cm.controllability(A, B[:, :1]).rank < 8
    assert cm.controllability(A, B).rank == 8


def test_state_space_object(robot):
    sys = cm.state_space(robot, EQ39_X0, np.zeros(4))
    A, B = cm.linearize(robot, EQ39_X0, np.zeros(4))
    np.testing.assert_array_equal(sys.A, A)
    np.testing.assert_array_equal(sys.B, B)
    assert sys.nstates == 8 and sys.ninputs == 4


def test_fit_recovers_operating_point():
    fit = cm.fit_operating_point(cm.MobileManipulator("eq39"))
    np.testing.assert_allclose(fit.q0[1:], [0.45, 0.45, 0.45], atol=1e-4)
    np.testing.assert_allclose(fit.u0, 0.0, atol=1e-4)
    assert fit.max_abs_error_A < 5e-5 and fit.max_abs_error_B < 5e-5


def test_fit_from_a_synthetic_operating_point():
    """A closed-form check of the fitter: recover a point we chose from A alone."""
    robot = cm.MobileManipulator("consistent")
    q0, u0 = np.array([0.0, -0.7, 0.3, 1.1]), np.array([0.2, -0.1, 0.5, 0.3])
    A, _ = cm.linearize(robot, cm.interleave(q0, np.zeros(4)), u0)
    fit = cm.fit_operating_point(robot, A=A, n_starts=16, seed=3)
    assert fit.max_abs_error_A < 1e-8
    np.testing.assert_allclose(fit.u0, u0, atol=1e-6)


def test_search_finds_the_eq39_reading():
    results = cm.search_readings(n_starts=4)
    assert len(results) == len(reading_family()) == 16
    best_reading, best = results[0]
    assert best_reading == cm.PaperReading(link3_a3=0.5)
    assert best.max_abs_error_A < 5e-5
    runner_up = results[1][1]
    assert runner_up.max_abs_error_A > 100 * best.max_abs_error_A


def test_fit_rejects_bad_entries():
    robot = cm.MobileManipulator("eq39")
    with pytest.raises(ValueError, match="shape"):
        cm.fit_operating_point(robot, A=np.zeros((4, 4)))
    with pytest.raises(ValueError, match="outside"):
        cm.fit_operating_point(robot, A={(9, 0): 1.0})
    with pytest.raises(ValueError, match="at least one"):
        cm.fit_operating_point(robot, A=None, B=None)
