"""URDF export (casadi_manip.model.urdf) and the Pinocchio / SciPy baselines of tests/reference/baselines.py.

The Pinocchio comparisons convert the URDF's rail coordinate ``x = r theta0`` to
theta coordinates: ``theta0 = x / r``, ``qd0 = xd / r``, ``tau0 = r f_x``,
``D_theta = T D_x T`` with ``T = diag(r, 1, 1, 1)``.
"""

import math
import xml.etree.ElementTree as ET

import casadi as ca
import numpy as np
import pytest

import casadi_manip as cm
import casadi_manip.model.urdf
import casadi_manip.simulate.signals
from casadi_manip.paper import RobotDescription
from casadi_manip.paper.description import chain_frames

N_STATES = 50
TOL = 1e-9


@pytest.fixture(scope="module")
def consistent():
    return cm.MobileManipulator("consistent")


def _custom_description() -> RobotDescription:
    """Two dynamic links with DH offsets, general twists and full inertia tensors."""
    rng = np.random.default_rng(7)

    def tensor():
        A = rng.normal(size=(3, 3))
        return A @ A.T * 0.01

    rows = (
        cm.DHRow(0.05, 0.7, 0.12, theta=0.3),
        cm.DHRow(0.25, -1.1, 0.03, theta=-1.2),
        cm.DHRow(0.0, math.pi / 2, 0.05),
    )
    bodies = (
        cm.Body("link1", 0.4, (0.01, -0.02, -0.05), tensor()),
        cm.Body("link2", 0.6, (-0.1, 0.02, 0.01), tensor()),
    )
    # Three wheels of 0.2 kg and 0.004 kg m^2 under a 1.2 kg chassis.
    rail = cm.Rail(wheel_radius=0.11, mass=3 * 0.2 + 1.2, armature=3 * 0.004, height=0.3, com_height=0.12)
    return RobotDescription("custom", rail, rows, bodies, gravity=9.7)


@pytest.fixture(scope="module")
def custom():
    return cm.MobileManipulator("consistent", description=_custom_description())


def _states(rng, n, n_dof):
    q = rng.uniform(-np.pi, np.pi, (n, n_dof))
    q[:, 0] = rng.uniform(-5, 5, n) / 0.15  # rail position x in [-5, 5] m, as theta0
    qd = rng.uniform(-3, 3, (n, n_dof))
    tau = rng.uniform(-10, 10, (n, n_dof))
    F = rng.uniform(-5, 5, (n, 6))
    return q, qd, tau, F


# ----------------------------------------------------------------------- URDF text
def test_urdf_parses_and_names(consistent):
    root = ET.fromstring(casadi_manip.model.urdf.to_urdf(consistent))
    assert root.tag == "robot" and root.get("name") == "paper"
    assert [link.get("name") for link in root.iter("link")] == [
        "world",
        "chassis",
        "link1",
        "link2",
        "link3",
        "wrist_centre",
    ]
    joints = {j.get("name"): j for j in root.iter("joint")}
    assert list(joints) == ["rail", "joint1", "joint2", "joint3", "wrist_centre_joint"]
    assert joints["rail"].find("axis").get("xyz") == "1.0 0.0 0.0"
    armature = joints["rail"].find(f"{{{casadi_manip.model.urdf.NAMESPACE}}}armature")
    p = consistent.params
    assert float(armature.get("value")) == pytest.approx(4 * p.I_wy / p.r**2, rel=1e-15)
    chassis = next(link for link in root.iter("link") if link.get("name") == "chassis")
    assert float(chassis.find("inertial/mass").get("value")) == pytest.approx(4 * p.m_w + p.m_b, rel=1e-15)


def test_urdf_helpers(consistent, custom):
    p = consistent.params
    np.testing.assert_array_equal(
        casadi_manip.model.urdf.urdf_armature(consistent), [4 * p.I_wy / p.r**2, 0, 0, 0]
    )
    np.testing.assert_array_equal(casadi_manip.model.urdf.urdf_coordinate_scale(consistent), [p.r, 1, 1, 1])
    assert casadi_manip.model.urdf.urdf_joint_names(custom) == ["rail", "joint1", "joint2"]


def test_urdf_full_precision(consistent):
    text = casadi_manip.model.urdf.to_urdf(consistent)
    assert repr(4 * 0.005 / 0.15**2) in text


@pytest.mark.parametrize("model", ["paper", "eq39"])
def test_urdf_rejects_non_rigid_variants(robots, model):
    with pytest.raises(ValueError, match="consistent"):
        casadi_manip.model.urdf.to_urdf(robots[model])
    with pytest.raises(ValueError, match="consistent"):
        casadi_manip.model.urdf.urdf_armature(robots[model])


def test_urdf_rejects_non_robot():
    with pytest.raises(ValueError, match="MobileManipulator"):
        casadi_manip.model.urdf.to_urdf("robot")


@pytest.mark.parametrize("R", [np.eye(3), np.diag([1.0, -1.0, -1.0])])
@pytest.mark.parametrize("angles", [(0.3, -0.4, 2.0), (0.0, math.pi / 2, 0.0), (1.1, -math.pi / 2, 0.0)])
def test_rpy_round_trip(R, angles):
    r, p, y = angles

    def rot(axis, a):
        c, s = math.cos(a), math.sin(a)
        i, j = [(1, 2), (2, 0), (0, 1)][axis]
        out = np.eye(3)
        out[i, i], out[i, j], out[j, i], out[j, j] = c, -s, s, c
        return out

    target = rot(2, y) @ rot(1, p) @ rot(0, r) @ R
    r2, p2, y2 = casadi_manip.model.urdf._rpy(target)
    np.testing.assert_allclose(rot(2, y2) @ rot(1, p2) @ rot(0, r2), target, atol=1e-12)


# ------------------------------------------------------------------ Pinocchio checks
@pytest.fixture(scope="module")
def pin():
    return pytest.importorskip("pinocchio")


@pytest.fixture(scope="module")
def baselines(pin):
    from ..reference import baselines

    return baselines


def _pin_model(pin, robot):
    model = pin.buildModelFromXML(casadi_manip.model.urdf.to_urdf(robot))
    model.armature = casadi_manip.model.urdf.urdf_armature(robot)
    model.gravity.linear = np.array([0.0, 0.0, -robot.description.gravity])
    return model, model.createData()


def _close(actual, expected, what, errors):
    err = np.max(np.abs(np.asarray(actual) - np.asarray(expected)))
    errors[what] = max(errors.get(what, 0.0), float(err))
    np.testing.assert_allclose(actual, expected, rtol=TOL, atol=TOL, err_msg=what)


@pytest.mark.parametrize("which", ["consistent", "custom"])
def test_pinocchio_dynamics_agree(pin, which, request, rng):
    robot = request.getfixturevalue(which)
    model, data = _pin_model(pin, robot)
    n = robot.n_dof
    assert (model.nq, model.nv) == (n, n)
    s = casadi_manip.model.urdf.urdf_coordinate_scale(robot)
    T = np.diag(s)
    fid = model.getFrameId("wrist_centre")
    errors: dict[str, float] = {}
    for q, qd, tau, F in zip(*_states(rng, N_STATES, n), strict=False):
        q_x, v_x, tau_x = s * q, s * qd, tau / s
        M = pin.crba(model, data, q_x)
        M = np.triu(M) + np.triu(M, 1).T
        _close(T @ M @ T, robot.mass_matrix(q), "mass_matrix (crba)", errors)
        G_x = pin.rnea(model, data, q_x, np.zeros(n), np.zeros(n))
        _close(s * G_x, robot.gravity_vector(q), "gravity (rnea)", errors)
        h_x = pin.nonLinearEffects(model, data, q_x, v_x)
        _close(s * h_x, robot.coriolis_vector(q, qd) + robot.gravity_vector(q), "C qd + G (nle)", errors)
        a_x = pin.aba(model, data, q_x, v_x, tau_x)
        _close(a_x / s, robot.forward_dynamics(q, qd, tau), "forward dynamics (aba)", errors)
        # The wrench term: tau = rnea + J^T F, with J the world-aligned frame Jacobian.
        pin.computeJointJacobians(model, data, q_x)
        J_x = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        qdd = rng.uniform(-10, 10, n)
        tau_pin = s * (pin.rnea(model, data, q_x, v_x, s * qdd) + J_x.T @ F)
        _close(tau_pin, robot.inverse_dynamics(q, qd, qdd, F), "inverse dynamics + J^T F (rnea)", errors)
        _close(J_x @ T, robot.wrench_jacobian(q), "wrist-centre Jacobian", errors)
    print(which, {k: f"{v:.1e}" for k, v in errors.items()})


@pytest.mark.parametrize("which", ["consistent", "custom"])
def test_pinocchio_wrist_centre_placement(pin, which, request, rng):
    robot = request.getfixturevalue(which)
    model, data = _pin_model(pin, robot)
    s = casadi_manip.model.urdf.urdf_coordinate_scale(robot)
    qs = ca.SX.sym("q", robot.n_dof)
    frame = ca.Function("wrist", [qs], [chain_frames(robot.description, qs)[-1]])
    fid = model.getFrameId("wrist_centre")
    for q, *_ in zip(*_states(rng, 10, robot.n_dof), strict=False):
        pin.framesForwardKinematics(model, data, s * q)
        np.testing.assert_allclose(data.oMf[fid].homogeneous, np.array(frame(q)), rtol=0, atol=1e-12)


@pytest.mark.parametrize("which", ["consistent", "custom"])
def test_baseline_forward_dynamics(baselines, which, request, rng):
    robot = request.getfixturevalue(which)
    model, data = baselines.pinocchio_model(robot)
    fd = baselines.pinocchio_forward_dynamics(model, data, robot)
    err = 0.0
    for q, qd, tau, F in zip(*_states(rng, N_STATES, robot.n_dof), strict=False):
        expected = robot.forward_dynamics(q, qd, tau, F)
        actual = fd(q, qd, tau, F)
        err = max(err, float(np.max(np.abs(actual - expected))))
        np.testing.assert_allclose(actual, expected, rtol=TOL, atol=TOL)
    print(which, f"fd with wrench: {err:.1e}")


def test_baseline_signals(baselines):
    ref = cm.paper.eq60_reference("offset")
    wrench = cm.paper.pulse_eq64()
    for t in np.linspace(0, 1, 201):
        for actual, expected in zip(baselines.eq60_offset_reference(t), ref(t), strict=False):
            np.testing.assert_allclose(actual, expected, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(baselines.pulse_eq64_wrench(t), wrench(t))


def test_scipy_adaptive_simulation_matches_simulate(baselines, consistent):
    from casadi_manip.control import make_controller
    from casadi_manip.paper import Q0_EQ62, eq60_reference, pulse_eq64
    from casadi_manip.simulate import simulate

    assert baselines.scipy_numpy_rhs_available()
    model, data = baselines.pinocchio_model(consistent)
    t, q, F_hat = baselines.scipy_adaptive_simulation(model, data, consistent)
    ours = simulate(
        consistent,
        make_controller("adaptive", consistent),
        eq60_reference("offset"),
        pulse_eq64(),
        q0=Q0_EQ62,
        qd0=np.zeros(4),
    )
    assert q.shape == ours.q.shape and F_hat.shape == ours.F_hat.shape
    np.testing.assert_allclose(t, ours.t, rtol=0, atol=1e-12)
    err_q = float(np.max(np.abs(q - ours.q)))
    err_F = float(np.max(np.abs(F_hat - ours.F_hat)))
    print(f"scipy vs simulate: max |q| error {err_q:.1e}, max |F_hat| error {err_F:.1e}")
    np.testing.assert_allclose(q, ours.q, rtol=0, atol=1e-5)
