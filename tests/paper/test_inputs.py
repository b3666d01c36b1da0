"""Every bad input named by the public API raises ValueError saying what was expected."""

import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.paper import RobotDescription


@pytest.fixture(scope="module")
def r():
    return cm.MobileManipulator("consistent")


GOOD_Q = [0.0, 0.1, 0.2, 0.3]


@pytest.mark.parametrize(
    "call,match",
    [
        (lambda r: r.mass_matrix([0.0, 0.1, 0.2]), r"shape \(4\)"),
        (lambda r: r.mass_matrix(np.zeros((4, 4))), r"shape \(4\)"),
        (lambda r: r.mass_matrix([0.0, np.nan, 0.2, 0.3]), "finite"),
        (lambda r: r.mass_matrix([0.0, np.inf, 0.2, 0.3]), "finite"),
        (lambda r: r.mass_matrix("0 0 0 0"), "string"),
        (lambda r: r.mass_matrix(["a", "b", "c", "d"]), "numeric"),
        (lambda r: r.mass_matrix(None), "numeric"),
        (lambda r: r.coriolis_matrix(GOOD_Q, [1.0, 2.0]), "qd"),
        (lambda r: r.gravity_vector(5.0), r"shape \(4\)"),
        (lambda r: r.forward_dynamics(GOOD_Q, GOOD_Q, [1.0, 2.0, 3.0]), "tau"),
        (
            lambda r: r.forward_dynamics(GOOD_Q, GOOD_Q, GOOD_Q, wrench=[1.0, 2.0]),
            r"wrench must have shape \(6\)",
        ),
        (lambda r: r.inverse_dynamics(GOOD_Q, GOOD_Q, [np.nan] * 4), "qdd"),
        (lambda r: r.wrench_jacobian([[0.0, 1.0]]), r"shape \(4\)"),
        (lambda r: r.tool_transform(GOOD_Q), r"q7 must have shape \(7\)"),
        (lambda r: r.tool_pose(np.zeros(7), form="euler"), "form"),
        (lambda r: r.tool_jacobian(np.zeros(8)), r"shape \(7\)"),
        (lambda r: r.inverse_velocity(np.zeros(7), np.zeros(5)), r"pdot must have shape \(6\)"),
        (lambda r: r.inverse_velocity(np.ones(7), np.zeros(6), method="svd"), "method"),
        (lambda r: r.inverse_velocity(np.ones(7), np.zeros(6), method="dls", damping=-1.0), "damping"),
        (lambda r: r.state_derivative(np.zeros(7), np.zeros(4)), r"x must have shape \(8\)"),
        (lambda r: cm.linearize(r, np.zeros(8), np.zeros(3)), r"u0 must have shape \(4\)"),
        (lambda r: cm.linearize(r, np.full(8, np.nan), np.zeros(4)), "x0 must be finite"),
        (lambda r: cm.controllability(np.zeros((3, 4)), np.zeros((3, 1))), "square"),
        (lambda r: cm.controllability(np.zeros((3, 3)), np.zeros((4, 1))), r"B must have shape \(3, m\)"),
        (lambda r: cm.controllability(np.eye(2), np.ones((2, 1)), tol=-1.0), "tol"),
        (lambda r: cm.controllability([[np.nan, 0], [0, 0]], np.ones((2, 1))), "finite"),
    ],
)
def test_bad_input_raises_value_error(r, call, match):
    with pytest.raises(ValueError, match=match):
        call(r)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"model": "pape"}, "unknown model 'pape'"),
        ({"model": 3}, "unknown model"),
        ({"params": {"m1": 0.3}}, "Parameters"),
        ({"model": "paper", "description": cm.paper_robot()}, "consistent"),
    ],
)
def test_bad_robot_construction(kwargs, match):
    with pytest.raises(ValueError, match=match):
        cm.MobileManipulator(**kwargs)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"inertia_frame": "body"}, "inertia_frame"),
        ({"n_wheels": 0}, "n_wheels"),
    ],
)
def test_bad_paper_reading(kwargs, match):
    with pytest.raises(ValueError, match=match):
        cm.PaperReading(**kwargs)


def test_bad_description():
    paper = cm.paper_robot()
    with pytest.raises(ValueError, match="non-negative"):
        cm.Body("link1", -1.0)
    with pytest.raises(ValueError, match="symmetric"):
        cm.Body("link1", 1.0, inertia=((0, 1, 0), (0, 0, 0), (0, 0, 0)))
    with pytest.raises(ValueError, match=r"RobotDescription\.bodies must have between 1 and 6 bodies"):
        RobotDescription("x", paper.rail, paper.rows, paper.bodies * 3)
    with pytest.raises(ValueError, match=r"RobotDescription\.bodies must have between 1 and 6 bodies"):
        RobotDescription("x", paper.rail, paper.rows, ())
    with pytest.raises(ValueError, match=r"RobotDescription\.rows\[1\] must be revolute"):
        RobotDescription(
            "x", paper.rail, (paper.rows[0], cm.DHRow(0.1, 0.0, 0.0, kind="prismatic")), paper.bodies[:1]
        )


def test_casadi_dm_column_accepted(r):
    import casadi as ca

    np.testing.assert_allclose(r.mass_matrix(ca.DM(GOOD_Q)), r.mass_matrix(GOOD_Q))
