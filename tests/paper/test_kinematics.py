"""Kinematics (Eqs. 1-11) against an independent numpy DH product and finite differences."""

import warnings

import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.paper import RobotDescription
from casadi_manip.paper.printed_kinematics import AGREES_WITH_DH

P = cm.Parameters()
DH = [
    (0.0, np.pi / 2, P.d1),
    (P.a2, 0.0, 0.0),
    (P.a3, np.pi / 2, 0.0),
    (0.0, np.pi / 2, 0.0),
    (0.0, -np.pi / 2, 0.0),
    (0.0, 0.0, P.d6),
]


def numpy_chain(q7, upto=6):
    """World transforms of base and DH frames by plain numpy products (independent)."""
    T = np.eye(4)
    T[0, 3], T[2, 3] = P.r * q7[0], P.l
    frames = [T]
    for (a, al, d), th in zip(DH[:upto], q7[1 : upto + 1], strict=False):
        A = np.array(
            [
                [np.cos(th), -np.sin(th) * np.cos(al), np.sin(th) * np.sin(al), a * np.cos(th)],
                [np.sin(th), np.cos(th) * np.cos(al), -np.cos(th) * np.sin(al), a * np.sin(th)],
                [0, np.sin(al), np.cos(al), d],
                [0, 0, 0, 1],
            ]
        )
        frames.append(frames[-1] @ A)
    return frames


def rz(a):
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])


def ry(a):
    return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])


def rx(a):
    return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])


@pytest.fixture(scope="module")
def kin():
    return cm.MobileManipulator("consistent")


@pytest.fixture(scope="module")
def configs():
    rng = np.random.default_rng(1)
    q = rng.uniform(-np.pi, np.pi, (200, 7))
    q[:, 0] = rng.uniform(-10, 10, 200)
    return q


def test_tool_transform_matches_dh_product(kin, configs):
    err = max(np.abs(kin.tool_transform(q) - numpy_chain(q)[-1]).max() for q in configs)
    assert err < 1e-12


def test_home_pose_closed_form(kin):
    # q = 0: arm stretched along +X at height l + d1, wrist then points down by d6 (alpha3 = pi/2).
    T = kin.tool_transform(np.zeros(7))
    np.testing.assert_allclose(T[:3, 3], [P.a2 + P.a3, 0.0, P.l + P.d1 - P.d6], atol=1e-15)


def test_zyx_pose_reconstructs_rotation(kin, configs):
    for q in configs[:50]:
        pose = kin.tool_pose(q)
        R = kin.tool_transform(q)[:3, :3]
        psi, theta, phi = pose[3:]
        np.testing.assert_allclose(rz(phi) @ ry(theta) @ rx(psi), R, atol=1e-12)
        assert -np.pi / 2 <= theta <= np.pi / 2


def test_printed_equations_where_they_agree(kin, configs):
    assert AGREES_WITH_DH == ("x", "y", "z", "theta")
    for q in configs:
        std, prt = kin.tool_pose(q), kin.tool_pose(q, form="printed")
        np.testing.assert_allclose(prt[[0, 1, 2, 4]], std[[0, 1, 2, 4]], atol=1e-11)


def test_printed_equations_where_they_disagree(kin, configs):
    """Eqs. 4 and 6 use the reciprocal ratio: printed = pi/2 - standard (mod pi)."""
    differ = 0
    for q in configs:
        std, prt = kin.tool_pose(q), kin.tool_pose(q, form="printed")
        for k in (3, 5):
            wrapped = np.angle(np.exp(2j * (prt[k] - (np.pi / 2 - std[k])))) / 2  # residue mod pi
            assert abs(wrapped) < 1e-10
            differ += abs(prt[k] - std[k]) > 1e-6
    assert differ > 0.9 * 2 * len(configs)


def test_analytical_jacobian_against_finite_differences(kin, configs):
    h = 1e-6
    for q in configs[:40]:
        J = kin.tool_jacobian(q)
        Jfd = np.empty((6, 7))
        for i in range(7):
            dq = np.zeros(7)
            dq[i] = h
            d = kin.tool_pose(q + dq) - kin.tool_pose(q - dq)
            d[3:] = (d[3:] + np.pi) % (2 * np.pi) - np.pi
            Jfd[:, i] = d / (2 * h)
        np.testing.assert_allclose(J, Jfd, atol=1e-7)


def test_geometric_jacobian_against_finite_differences(kin, configs):
    h = 1e-6
    for q in configs[:40]:
        J = kin.geometric_jacobian(q)
        R = numpy_chain(q)[-1][:3, :3]
        for i in range(7):
            dq = np.zeros(7)
            dq[i] = h
            Tp, Tm = numpy_chain(q + dq)[-1], numpy_chain(q - dq)[-1]
            v = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
            W = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h) @ R.T
            w = np.array([W[2, 1], W[0, 2], W[1, 0]])
            np.testing.assert_allclose(J[:, i], np.r_[v, w], atol=1e-8)


def test_wrench_jacobian_is_wrist_centre_jacobian(kin, configs):
    """J(q) of J^T F: the wrist centre (DH frame 3 origin), columns theta0..theta3."""
    h = 1e-6
    for q7 in configs[:40]:
        q = q7[:4]
        J = kin.wrench_jacobian(q)
        for i in range(4):
            dq = np.zeros(7)
            dq[i] = h
            Tp, Tm = numpy_chain(q7 + dq, 3)[-1], numpy_chain(q7 - dq, 3)[-1]
            R = numpy_chain(q7, 3)[-1][:3, :3]
            W = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h) @ R.T
            np.testing.assert_allclose(
                J[:, i], np.r_[(Tp[:3, 3] - Tm[:3, 3]) / (2 * h), W[2, 1], W[0, 2], W[1, 0]], atol=1e-8
            )
    # Closed form of the rail column and of the yaw axis.
    J = kin.wrench_jacobian([0.3, 0.2, 0.1, -0.4])
    np.testing.assert_allclose(J[:, 0], [P.r, 0, 0, 0, 0, 0], atol=1e-15)
    np.testing.assert_allclose(J[3:, 1], [0, 0, 1], atol=1e-15)


def test_inverse_velocity_eq11_is_minimum_norm(kin, configs):
    rng = np.random.default_rng(2)
    for q in configs[:30]:
        J = kin.tool_jacobian(q)
        if np.linalg.cond(J) > 1e6:
            continue
        pdot = rng.normal(size=6)
        qd = kin.inverse_velocity(q, pdot)
        np.testing.assert_allclose(J @ qd, pdot, atol=1e-9)
        np.testing.assert_allclose(qd, np.linalg.pinv(J) @ pdot, atol=1e-8)  # minimum norm


def test_dls_tends_to_eq11_and_is_bounded_at_singularity(kin):
    q = np.array([0.1, 0.2, 0.3, -0.4, 0.5, 0.6, 0.7])
    pdot = np.array([0.1, -0.2, 0.05, 0.3, 0.0, -0.1])
    np.testing.assert_allclose(
        kin.inverse_velocity(q, pdot, method="dls", damping=1e-7), kin.inverse_velocity(q, pdot), atol=1e-8
    )
    home = np.zeros(7)  # sigma_min(J) = 0 at the home pose
    assert kin.manipulability(home) < 1e-12
    with pytest.raises(cm.SingularConfigurationError, match="use method='dls'"):
        kin.inverse_velocity(home, pdot)
    with pytest.warns(cm.SingularityWarning):
        qd = kin.inverse_velocity(home, pdot, method="dls", damping=0.05)
    assert np.all(np.isfinite(qd)) and np.linalg.norm(qd) < np.linalg.norm(pdot) / 0.05 / 2 + 1e-9


def test_no_warning_far_from_singularity(kin):
    q = np.array([0.1, 0.2, 0.3, -0.4, 0.5, 0.6, 0.7])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        kin.inverse_velocity(q, np.ones(6), method="dls", damping=1e-3)


@pytest.mark.parametrize("axis", [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.6, 0.0, 0.8)])
def test_rail_axis_moves_both_kinematic_routes(axis, configs):
    """The DH chain of the description (wrist centre, tool) and its rigid-body robot agree on a
    rail along any axis: the rail is one ``Rail`` for both."""
    paper = cm.paper_robot()
    rail = cm.Rail(0.15, 2.5, 0.02, height=0.23, com_height=0.115, axis=axis)
    robot = cm.MobileManipulator(
        "consistent", description=RobotDescription("rail", rail, paper.rows, paper.bodies)
    )
    for q7 in configs[:10]:
        q = q7[:4]
        np.testing.assert_allclose(robot.wrist_centre(q), robot.robot.tool_position(q), rtol=0, atol=1e-12)
        shift = 0.15 * q[0] * np.asarray(axis) + np.array([0.0, 0.0, 0.23])
        reference = cm.MobileManipulator("consistent").tool_transform(np.r_[0.0, q7[1:]])[0:3, 3] - [
            0.0,
            0.0,
            0.23,
        ]
        np.testing.assert_allclose(robot.tool_transform(q7)[0:3, 3], reference + shift, rtol=0, atol=1e-12)
