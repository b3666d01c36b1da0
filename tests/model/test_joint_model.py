"""The joint model (``Robot(..., joint_model=...)``): viscous and Coulomb friction, a torque
offset and the armature of each coordinate joint, appended to ``p``.

``tau = ID_rigid(q, qd, qdd, F, p) + Ia qdd + fv qd + fc tanh(qd / eps) + f0``: against
Pinocchio on the UR5 with ``<dynamics damping friction>`` set (Pinocchio's ``rnea`` and ``aba``
have the armature but no friction, which is added by hand), the regressor times ``p``, a
hand-built mimic in closed form, the energy rate, reading and writing (URDF, TOML), the physical
bounds (``with_parameters``, the adaptive laws' projection, the identification's fit) and the
refusals.  With the joint model off nothing changes: the Functions are bitwise those of the
same robot without friction data.
"""

from __future__ import annotations

import dataclasses
import math
import pickle
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from casadi_manip.model.parameters import read_joint_tables, read_toml, write_joint_tables
from casadi_manip.model.robot import Robot
from casadi_manip.model.tree import JOINT_MODELS, Body, Joint, Mimic, Tool, transform
from casadi_manip.model.urdf import NAMESPACE, parse_urdf

DATA = Path(__file__).parents[1] / "data" / "robots"
UR5 = DATA / "ur5_robot.urdf"
PENDULUM = DATA / "double_pendulum.urdf"
TOL = 1e-12
#: (damping, friction, armature, offset) of the UR5's six joints, in joint order.
UR5_JOINTS = [
    (0.8, 2.1, 0.12, 0.3),
    (0.7, 1.9, 0.11, -0.2),
    (0.5, 1.2, 0.05, 0.1),
    (0.2, 0.4, 0.02, 0.0),
    (0.1, 0.3, 0.01, -0.05),
    (0.05, 0.2, 0.004, 0.02),
]


def _ur5_xml() -> str:
    """The UR5 URDF with friction, armature and offset on every joint."""
    values = iter(UR5_JOINTS)

    def joint_model(_match) -> str:
        damping, friction, armature, offset = next(values)
        return (
            f'<dynamics damping="{damping}" friction="{friction}"/>'
            f'<casadi_manip:armature value="{armature}"/><casadi_manip:offset value="{offset}"/>'
        )

    xml = re.sub(r'<dynamics damping="0.0" friction="0.0"/>', joint_model, UR5.read_text())
    return xml.replace("<robot ", f'<robot xmlns:casadi_manip="{NAMESPACE}" ', 1)


def _error(ours, theirs) -> float:
    ours, theirs = np.asarray(ours), np.asarray(theirs)
    return float(np.abs(ours - theirs).max() / max(1.0, float(np.abs(theirs).max())))


def _states(robot: Robot, seed: int, n: int = 40):
    """Random ``(q, qd, qdd, tau)``; some joint speeds within a few ``eps`` of rest, where
    ``tanh(qd / eps)`` is not saturated."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = robot.random_configuration(rng)
        qd = rng.uniform(-2, 2, robot.n_dof) * rng.choice([1.0, 0.005], robot.n_dof)
        yield q, qd, rng.uniform(-5, 5, robot.n_dof), rng.uniform(-20, 20, robot.n_dof)


# ====================================================================== Pinocchio
def test_ur5_with_friction_against_pinocchio():
    """Inverse dynamics, forward dynamics, mass matrix and ``Y p`` on the UR5 against Pinocchio's
    ``rnea``, ``aba`` and ``crba`` with ``model.armature`` set and the friction and offset added
    by hand: ``tau = rnea + damping qd + friction tanh(qd / eps) + offset`` (Pinocchio's ``rnea``
    has ``armature * qdd`` itself: checked), to 1e-12."""
    pin = pytest.importorskip("pinocchio")
    xml = _ur5_xml()
    robot = Robot.from_urdf(xml, tool="tool0", joint_model="coulomb-viscous")
    model = pin.buildModelFromXML(xml)
    data = model.createData()
    damping, friction, armature, offset = (np.array(v) for v in zip(*UR5_JOINTS, strict=True))
    # Pinocchio reads <dynamics> as we do.
    np.testing.assert_array_equal(model.damping, damping)
    np.testing.assert_array_equal(model.friction, friction)
    eps = robot.coulomb_eps
    errors = {"rnea armature": 0.0, "inverse": 0.0, "forward": 0.0, "mass": 0.0, "regressor": 0.0}
    for q, qd, qdd, tau in _states(robot, 1):
        rigid = pin.rnea(model, data, q, qd, qdd)
        model.armature = armature
        with_rotor = pin.rnea(model, data, q, qd, qdd)
        errors["rnea armature"] = max(errors["rnea armature"], _error(with_rotor - rigid, armature * qdd))
        friction_torque = damping * qd + friction * np.tanh(qd / eps) + offset
        errors["inverse"] = max(
            errors["inverse"], _error(robot.inverse_dynamics(q, qd, qdd), with_rotor + friction_torque)
        )
        reference = pin.aba(model, data, q, qd, tau - friction_torque)
        errors["forward"] = max(errors["forward"], _error(robot.forward_dynamics(q, qd, tau), reference))
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        errors["mass"] = max(errors["mass"], _error(robot.mass_matrix(q), M))
        Yp = robot.regressor(q, qd, qdd) @ robot.inertial_parameters()
        errors["regressor"] = max(errors["regressor"], _error(Yp, with_rotor + friction_torque))
        model.armature = np.zeros(6)
    print("UR5 with friction against Pinocchio, largest relative errors:", errors)
    assert max(errors.values()) <= TOL, errors


def test_forward_dynamics_by_aba_has_the_joint_model():
    """From ``ABA_FROM`` joints on the forward dynamics are the articulated-body algorithm, with
    the armature in its articulated inertias and the friction taken from ``tau``: on the
    generated 12-joint tree (``tests/reference/robots.py``) with a joint model they are
    ``D^-1 (tau - ID(q, qd, 0))``, to 1e-10."""
    from ..reference.robots import tree_urdf

    robot = Robot.from_urdf(tree_urdf(0), joint_model="coulomb-viscous")
    assert robot.n_dof >= 10
    p = robot.inertial_parameters()
    rng = np.random.default_rng(2)
    p[robot.n_body_params :] = np.abs(rng.normal(0.1, 0.05, robot.n_params - robot.n_body_params))
    robot = robot.with_parameters(p)
    for q, qd, _, tau in _states(robot, 3, 10):
        D = robot.mass_matrix(q)
        bias = robot.inverse_dynamics(q, qd, np.zeros(robot.n_dof))
        assert _error(robot.forward_dynamics(q, qd, tau), np.linalg.solve(D, tau - bias)) <= 1e-10


# ====================================================================== layout, regressor
def test_layout_of_p_and_nominal_values():
    """The joint block follows the bodies' 10 per body: per coordinate joint the names of the
    joint model, in the order (fv, fc, f0, Ia), nominal from the URDF."""
    xml = _ur5_xml()
    off = Robot.from_urdf(xml, tool="tool0")
    assert off.n_params == off.n_body_params == 60 and off.joint_parameter_names == ()
    for mode, terms in JOINT_MODELS.items():
        robot = Robot.from_urdf(xml, tool="tool0", joint_model=mode)
        assert robot.n_body_params == 60 and robot.n_params == 60 + len(terms) * 6
        assert robot.parameter_names[:60] == off.parameter_names
        names = [f"{t}_{j}" for j in robot.joint_names for t in terms]
        assert list(robot.joint_parameter_names) == names == list(robot.parameter_names[60:])
        field = {"fv": 0, "fc": 1, "Ia": 2, "f0": 3}
        nominal = [UR5_JOINTS[c][field[t]] for c in range(6) for t in terms]
        np.testing.assert_array_equal(robot.inertial_parameters()[60:], nominal)
        np.testing.assert_array_equal(robot.inertial_parameters()[:60], off.inertial_parameters())
    assert JOINT_MODELS["coulomb-viscous"] == ("fv", "fc", "f0", "Ia")


@pytest.mark.parametrize("mode", list(JOINT_MODELS))
def test_regressor_times_p_is_the_whole_torque(mode):
    """``Y p = tau`` with the joint terms (the armature in ``p`` too), at random ``p`` of the
    joint block; the joint columns are ``qd``, ``tanh(qd / eps)``, 1 and ``qdd`` on the joint's
    own row."""
    robot = Robot.from_urdf(_ur5_xml(), tool="tool0", joint_model=mode)
    rng = np.random.default_rng(4)
    p = robot.inertial_parameters()
    p[60:] = rng.uniform(0.0, 2.0, p.size - 60)
    terms = JOINT_MODELS[mode]
    for q, qd, qdd, _ in _states(robot, 5, 10):
        Y = robot.regressor(q, qd, qdd)
        assert _error(Y @ p, robot.inverse_dynamics(q, qd, qdd, p=p)) <= TOL
        column = {"fv": qd, "fc": np.tanh(qd / robot.coulomb_eps), "f0": np.ones(6), "Ia": qdd}
        for m, t in enumerate(terms):
            block = Y[:, 60 + m :: len(terms)]
            np.testing.assert_allclose(block, np.diag(column[t]), rtol=1e-15, atol=1e-15)


def test_joint_model_off_is_bitwise_the_robot_without_friction():
    """The pendulum's URDF has ``damping="0.05"``; without a joint model its Functions are
    bitwise those of the same joints with no damping (the damping is carried, not modelled), and
    ``p`` is the bodies' alone."""
    parts = parse_urdf(PENDULUM)
    assert [j.damping for j in parts["joints"]] == [0.05, 0.05]
    robot = Robot(**parts)
    bare = Robot(**{**parts, "joints": tuple(dataclasses.replace(j, damping=0.0) for j in parts["joints"])})
    assert robot.n_params == 20 and robot.parameter_names == bare.parameter_names
    for name in robot.functions.available():
        assert robot.functions[name].serialize() == bare.functions[name].serialize(), name
    np.testing.assert_array_equal(robot.joint_torque([1.0, -2.0]), [0.0, 0.0])


def test_zero_joint_parameters_give_the_rigid_dynamics():
    """With the joint block at zero (and no armature) the joint model adds nothing: the same
    inverse and forward dynamics as without it, to rounding (1e-14)."""
    off = Robot.from_urdf(UR5, tool="tool0")
    on = Robot.from_urdf(UR5, tool="tool0", joint_model="coulomb-viscous")
    assert np.all(on.inertial_parameters()[60:] == 0)
    for q, qd, qdd, tau in _states(on, 6, 10):
        assert _error(on.inverse_dynamics(q, qd, qdd), off.inverse_dynamics(q, qd, qdd)) <= 1e-14
        assert _error(on.forward_dynamics(q, qd, tau), off.forward_dynamics(q, qd, tau)) <= 1e-14
        np.testing.assert_array_equal(on.regressor(q, qd, qdd)[:, :60], off.regressor(q, qd, qdd))


# ====================================================================== energy
def test_energy_decays_at_the_viscous_rate():
    """``dE/dt = qd^T (tau - fv qd - fc tanh(qd / eps) - f0)`` along the dynamics (the armature's
    kinetic energy in ``E``), by automatic differentiation of ``energy`` along
    ``state_derivative``; with ``fc = f0 = 0`` and no input it is ``-sum fv qd^2``, to 1e-12 of
    the power terms; and along an RK4 run (dt = 1 ms, 1 s) ``E(1) - E(0)`` is the integral of
    ``-sum fv qd^2`` (Simpson's rule on the steps) to 1e-9 of the energy lost."""
    robot = Robot.from_urdf(PENDULUM, joint_model="coulomb-viscous")
    p = robot.inertial_parameters()
    p[-8:] = [0.05, 0.0, 0.0, 0.001, 0.03, 0.0, 0.0, 0.002]
    x, u = ca.SX.sym("x", 4), ca.SX.sym("u", 2)
    f = robot.functions["state_derivative"](x, u, ca.DM.zeros(6), p)
    E = robot.functions["energy"](x[0::2], x[1::2], p)[2]
    rate = ca.Function("rate", [x, u], [ca.jtimes(E, x, f)])
    rng = np.random.default_rng(8)
    fv = p[[-8, -4]]
    for _ in range(20):
        state, tau = rng.uniform(-2, 2, 4), rng.uniform(-0.5, 0.5, 2)
        qd = state[1::2]
        expected = -(fv * qd**2).sum()
        assert abs(float(rate(state, 0 * tau)) - expected) <= 1e-12 * max(1.0, abs(expected))
        power = qd @ tau - (fv * qd**2).sum()
        assert abs(float(rate(state, tau)) - power) <= 1e-12 * max(1.0, abs(qd @ tau))
    # With Coulomb friction and an offset the rate is qd^T (tau - joint torque).
    p2 = p.copy()
    p2[[-7, -6, -3, -2]] = [0.02, 0.01, 0.01, -0.03]
    f2 = robot.functions["state_derivative"](x, u, ca.DM.zeros(6), p2)
    rate2 = ca.Function(
        "rate2", [x, u], [ca.jtimes(robot.functions["energy"](x[0::2], x[1::2], p2)[2], x, f2)]
    )
    for _ in range(10):
        state, tau = rng.uniform(-2, 2, 4), rng.uniform(-0.5, 0.5, 2)
        qd = state[1::2]
        power = qd @ (tau - robot.joint_torque(qd, p2))
        assert abs(float(rate2(state, tau)) - power) <= 1e-12 * max(1.0, float(np.abs(qd) @ np.abs(tau)))
    # Along a run: the energy lost is the viscous dissipation.
    step, dt, n = robot.functions["state_derivative"], 1e-3, 1000
    state, zero, F = np.array([0.4, 0.0, -0.3, 0.0]), np.zeros(2), np.zeros(6)
    energies, dissipation = [robot.energy(state[0::2], state[1::2], p)], [0.0]
    for _ in range(n):
        k1 = np.array(step(state, zero, F, p)).ravel()
        k2 = np.array(step(state + dt / 2 * k1, zero, F, p)).ravel()
        k3 = np.array(step(state + dt / 2 * k2, zero, F, p)).ravel()
        k4 = np.array(step(state + dt * k3, zero, F, p)).ravel()
        state = state + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        energies.append(robot.energy(state[0::2], state[1::2], p))
        dissipation.append(float((fv * state[1::2] ** 2).sum()))
    lost = sum(energies[0]) - sum(energies[-1])
    d = np.array(dissipation)
    integral = dt / 3 * (d[0] + d[-1] + 4 * d[1:-1:2].sum() + 2 * d[2:-1:2].sum())
    assert lost > 0 and abs(lost - integral) <= 1e-9 * lost


# ====================================================================== mimic joints
K, C_OFFSET = -0.7, 0.3


def _planar(joint_model=None) -> Robot:
    """Two joints about z, point masses at the links' ends, gravity along -y; joint 2 mimics
    joint 1 (``theta2 = K theta1 + C``), each with its own armature, damping, friction and offset."""
    z = (0.0, 0.0, 1.0)
    joints = (
        Joint(
            "shoulder",
            "revolute",
            -1,
            np.eye(4),
            z,
            armature=0.01,
            damping=0.4,
            friction=0.5,
            torque_offset=0.1,
        ),
        Joint(
            "elbow",
            "revolute",
            0,
            transform(p=(0.5, 0.0, 0.0)),
            z,
            armature=0.02,
            mimic=Mimic(0, K, C_OFFSET),
            damping=0.3,
            friction=0.2,
            torque_offset=0.05,
        ),
    )
    bodies = (Body("upper", 2.0, (0.5, 0.0, 0.0)), Body("fore", 1.5, (0.3, 0.0, 0.0)))
    return Robot("planar", joints, bodies, Tool("tip", 1), gravity=(0.0, -9.81, 0.0), joint_model=joint_model)


def test_a_mimic_joint_s_share_goes_to_its_master():
    """A mimic's rotor and friction act on its master's coordinate: ``Ia = a1 + k^2 a2``,
    ``fv = d1 + k^2 d2``, ``fc = f1 + |k| f2``, ``f0 = o1 + k o2``; the dynamics are the rigid
    ones (their armature in the tree, as without a joint model) plus those terms, to 1e-12."""
    off, on = _planar(), _planar("coulomb-viscous")
    assert on.joint_parameter_names == ("fv_shoulder", "fc_shoulder", "f0_shoulder", "Ia_shoulder")
    fv, fc, f0, Ia = on.inertial_parameters()[20:]
    assert (fv, fc, f0, Ia) == pytest.approx(
        (0.4 + K**2 * 0.3, 0.5 + abs(K) * 0.2, 0.1 + K * 0.05, 0.01 + K**2 * 0.02)
    )
    rng = np.random.default_rng(9)
    for q, qd, qdd, tau in rng.uniform(-2, 2, (20, 4, 1)):
        joint = fv * qd + fc * np.tanh(qd / on.coulomb_eps) + f0
        assert _error(on.inverse_dynamics(q, qd, qdd), off.inverse_dynamics(q, qd, qdd) + joint) <= TOL
        assert _error(on.forward_dynamics(q, qd, tau), off.forward_dynamics(q, qd, tau - joint)) <= TOL
        assert _error(on.mass_matrix(q), off.mass_matrix(q)) <= TOL
        assert (
            _error(on.regressor(q, qd, qdd) @ on.inertial_parameters(), on.inverse_dynamics(q, qd, qdd))
            <= TOL
        )
    # The new robot of a p: the master carries the values, the mimic none; its nominal p is p.
    p = on.inertial_parameters()
    p[20:] = [1.0, 2.0, -0.5, 0.03]
    again = on.with_parameters(p)
    np.testing.assert_array_equal(again.inertial_parameters(), p)
    assert (again.joints[1].damping, again.joints[1].friction, again.joints[1].armature) == (0.0, 0.0, 0.0)


# ====================================================================== read and write
def test_urdf_round_trip_is_exact():
    """``to_urdf`` writes ``<dynamics damping friction>`` (the meaning Pinocchio and MuJoCo give
    them) and ``<casadi_manip:offset>``, and reading it back gives the same joints and the same
    ``p``, bitwise."""
    robot = Robot.from_urdf(_ur5_xml(), tool="tool0", joint_model="coulomb-viscous")
    text = robot.to_urdf()
    root = ET.fromstring(text)
    first = root.find("joint")
    assert first.find("dynamics").attrib == {"damping": "0.8", "friction": "2.1"}
    assert first.find(f"{{{NAMESPACE}}}offset").get("value") == "0.3"
    again = Robot.from_urdf(text, tool="tool0", joint_model="coulomb-viscous")
    np.testing.assert_array_equal(again.inertial_parameters(), robot.inertial_parameters())
    for a, b in zip(again.joints, robot.joints, strict=True):
        assert (a.damping, a.friction, a.torque_offset, a.armature) == (
            b.damping,
            b.friction,
            b.torque_offset,
            b.armature,
        )
    # A joint without friction writes no <dynamics>.
    assert "<dynamics" not in Robot.from_urdf(UR5, tool="tool0").to_urdf()


def test_parameters_from_toml_by_name_and_joint_tables(tmp_path):
    """``fv_<joint> = ...`` in ``[parameters]`` and ``[joints.<name>]`` tables (viscous, coulomb,
    offset, armature) both set the joint block; :func:`write_joint_tables` writes what
    :meth:`Robot.parameters_from_toml` reads back exactly, names of any unicode encoded by
    ``tomli_w``."""
    robot = Robot.from_urdf(_ur5_xml(), tool="tool0", joint_model="coulomb-viscous")
    path = tmp_path / "params.toml"
    path.write_text(
        "[parameters]\nfv_elbow_joint = 0.25\n\n[joints.wrist_1_joint]\ncoulomb = 3.5\narmature = 0.5\n"
    )
    p = robot.parameters_from_toml(path)
    expected = robot.inertial_parameters()
    for name, value in (("fv_elbow_joint", 0.25), ("fc_wrist_1_joint", 3.5), ("Ia_wrist_1_joint", 0.5)):
        expected[robot.parameter_names.index(name)] = value
    np.testing.assert_array_equal(p, expected)
    # The writer and the reader: every joint's table.
    rng = np.random.default_rng(11)
    p = robot.inertial_parameters()
    p[60:] = rng.uniform(0.0, 3.0, 24)
    path.write_text(write_joint_tables(robot.joint_tables(p)), encoding="utf-8")
    np.testing.assert_array_equal(robot.parameters_from_toml(path), p)
    # Names are data: a joint name with quotes, brackets, an equals sign and non-ASCII letters.
    name = 'шарнир "1" = [x]\\'
    tables = {name: {"viscous": 0.5, "offset": -1.0}}
    text = write_joint_tables(tables)
    path.write_text(text, encoding="utf-8")
    assert read_joint_tables(read_toml(path), path) == tables


def test_pickle_keeps_the_joint_model():
    robot = Robot.from_urdf(PENDULUM, joint_model="viscous", coulomb_eps=0.05)
    again = pickle.loads(pickle.dumps(robot))
    assert (again.joint_model, again.coulomb_eps, again.parameter_names) == (
        "viscous",
        0.05,
        robot.parameter_names,
    )
    np.testing.assert_array_equal(
        again.inverse_dynamics([0.1, 0.2], [1.0, -1.0], [0.0, 0.5]),
        robot.inverse_dynamics([0.1, 0.2], [1.0, -1.0], [0.0, 0.5]),
    )


def test_coulomb_eps_sets_the_smooth_sign():
    """``fc tanh(qd / eps)``: at ``qd = eps`` it is ``tanh(1) fc``."""
    robot = Robot.from_urdf(_ur5_xml(), tool="tool0", joint_model="coulomb-viscous", coulomb_eps=0.2)
    qd = np.full(6, 0.2)
    damping, friction, _, offset = (np.array(v) for v in zip(*UR5_JOINTS, strict=True))
    np.testing.assert_allclose(
        robot.joint_torque(qd), damping * qd + friction * math.tanh(1.0) + offset, rtol=1e-15
    )


# ====================================================================== physical bounds
def test_with_parameters_refuses_negative_friction_and_armature():
    robot = Robot.from_urdf(_ur5_xml(), tool="tool0", joint_model="coulomb-viscous")
    assert len(robot.nonnegative_joint_parameters) == 18  # fv, fc, Ia of 6 joints, not f0
    for name in ("fv_shoulder_pan_joint", "fc_elbow_joint", "Ia_wrist_3_joint"):
        p = robot.inertial_parameters()
        p[robot.parameter_names.index(name)] = -0.1
        with pytest.raises(
            ValueError, match=rf"p does not describe a valid robot: p\[\d+\] \({name}\) = -0.1 is negative"
        ):
            robot.with_parameters(p)
    p = robot.inertial_parameters()
    p[robot.parameter_names.index("f0_elbow_joint")] = -5.0  # an offset may be negative
    assert robot.with_parameters(p).joints[2].torque_offset == -5.0


def test_adaptive_projection_keeps_friction_and_armature_non_negative():
    """The parameter-adaptive laws take a robot with a joint model: ``Y p + tau_a`` of the
    Slotine-Li regressor is ``D qdd_r + C qd_r + G + joint torque(qd)``, and the projection bounds
    each ``fv``, ``fc`` and ``Ia`` as the masses: at ``fv_hat = 0`` a rate that would make it
    negative is cut to 0."""
    from casadi_manip.control import make_controller
    from casadi_manip.control.parameter_adaptive import (
        ParameterSet,
        parameter_gain,
        parameter_scales,
        slotine_li_regressor,
    )

    robot = Robot.from_urdf(PENDULUM, joint_model="coulomb-viscous")
    p = robot.inertial_parameters()
    p[-8:] = [0.05, 0.02, 0.01, 0.001, 0.03, 0.01, -0.02, 0.002]
    S = parameter_scales(robot)
    assert S.shape == (28,) and np.all(S > 0)
    np.testing.assert_array_equal(S[20:], robot.joint_parameter_scales())
    q, qd, qd_r, qdd_r = (ca.DM(v) for v in ([0.3, -0.2], [0.7, -0.01], [0.5, 0.2], [1.0, -2.0]))
    sym = [ca.SX.sym(n, 2) for n in ("q", "qd", "qd_r", "qdd_r")]
    Y, tau_a = slotine_li_regressor(robot, *sym)
    value = ca.Function("rhs", sym, [Y @ ca.DM(p) + tau_a])(q, qd, qd_r, qdd_r)
    x = [np.array(v).ravel() for v in (q, qd, qd_r, qdd_r)]
    C = robot.coriolis_matrix(x[0], x[1], p)
    expected = (
        robot.mass_matrix(x[0], p) @ x[3]
        + C @ x[2]
        + robot.gravity_vector(x[0], p)
        + robot.joint_torque(x[1], p)
    )
    assert _error(np.array(value).ravel(), expected) <= TOL
    # The projection: the bounded entries are the masses and fv, fc, Ia.
    ctrl = make_controller("slotine_li_parameters", robot)
    assert ctrl.z0.size == 28
    Gam = parameter_gain(robot)
    bounded = np.r_[0, 10, robot.nonnegative_joint_parameters]
    pset = ParameterSet(S, 2.0, 0.1, bounded)
    assert sorted(robot.parameter_names[i] for i in pset.bounded) == sorted(
        ["m_link1", "m_link2", "fv_joint1", "fc_joint1", "Ia_joint1", "fv_joint2", "fc_joint2", "Ia_joint2"]
    )
    p_hat = robot.inertial_parameters()
    i = robot.parameter_names.index("fv_joint1")
    p_hat[i] = 0.0  # on the boundary of the outer set: P = layer
    u = np.zeros(28)
    u[i] = -1.0
    rate = np.array(
        pset.project(ca.DM(p_hat), ca.DM(robot.inertial_parameters()), ca.DM(u), np.linalg.inv(Gam))
    ).ravel()
    assert rate[i] >= -1e-15 and abs(rate[i]) <= 1e-15


def test_physically_consistent_fit_keeps_friction_non_negative():
    """Identification of the pendulum with a joint model from samples made with a negative
    Coulomb friction on joint 2 (-0.005 N m, so that the least-squares estimate is negative
    there): the physically consistent fit's ``fv``, ``fc`` and ``Ia`` are >= 0, that one on its
    bound (within 1e-6), and ``is_physical(p, robot)`` holds; joint 1's friction and offset and
    joint 2's offset are recovered (1e-3; joint 2's viscous friction moves to make up for the
    Coulomb friction held at 0)."""
    from casadi_manip.analysis.identification import (
        base_parameters,
        estimate,
        is_physical,
        physically_consistent,
    )

    robot = Robot.from_urdf(PENDULUM, joint_model="coulomb-viscous")
    p_true = robot.inertial_parameters()
    p_true[-8:] = [0.05, 0.02, 0.01, 0.001, 0.03, -0.005, -0.02, 0.002]
    rng = np.random.default_rng(12)
    N = 400
    q = rng.uniform(-3, 3, (N, 2))
    qd = rng.uniform(-3, 3, (N, 2))
    qdd = rng.uniform(-10, 10, (N, 2))
    tau = np.array([robot.inverse_dynamics(*s, p=p_true) for s in zip(q, qd, qdd, strict=True)])
    base = base_parameters(robot)
    tau_noisy = tau + rng.normal(0, 2e-3, tau.shape)
    est = estimate(robot, q, qd, qdd, tau_noisy, base)
    i = robot.parameter_names.index("fc_joint2")
    assert base.full_parameters(est.beta, robot.inertial_parameters())[i] < -0.004
    assert not is_physical(p_true, robot)
    phys = physically_consistent(robot, est)
    bounded = list(robot.nonnegative_joint_parameters)
    assert np.all(phys.p[bounded] >= 0) and is_physical(phys.p, robot)
    assert 0 <= phys.p[i] <= 1e-6
    for name in ("fv_joint1", "fc_joint1", "f0_joint1", "f0_joint2"):
        k = robot.parameter_names.index(name)
        assert abs(phys.p[k] - p_true[k]) <= 1e-3, name
    assert robot.with_parameters(phys.p).n_params == 28


def test_simulation_and_compiled_code_take_the_joint_model():
    """The simulator's plant and the generated C take the joint block with no further change.
    The feedforward law (``D qdd_ref + C qd_ref + G`` from the reference, no friction) tracks a
    plant whose joint block is zero to the integration error, and lags one with friction: the
    plant's forward dynamics have it.  The compiled inverse and forward dynamics agree with the
    interpreted ones to 1e-12."""
    from casadi_manip.control import make_controller
    from casadi_manip.simulate import simulate
    from casadi_manip.simulate.signals import home_reference

    robot = Robot.from_urdf(PENDULUM, joint_model="coulomb-viscous")
    compiled = robot.compiled()
    for q, qd, qdd, tau in _states(robot, 13, 5):
        assert _error(compiled.inverse_dynamics(q, qd, qdd), robot.inverse_dynamics(q, qd, qdd)) <= TOL
        assert _error(compiled.forward_dynamics(q, qd, tau), robot.forward_dynamics(q, qd, tau)) <= TOL
    ctrl = make_controller("feedforward", robot)
    frictionless = robot.inertial_parameters()
    frictionless[20:] = 0.0
    damped = frictionless.copy()
    damped[[20, 24]] = 0.05  # fv of both joints
    errors = []
    for p_plant in (frictionless, damped):
        res = simulate(
            robot,
            ctrl,
            home_reference(robot),
            t_final=0.5,
            dt=0.01,
            p_plant=p_plant,
            p_controller=frictionless,
        )
        errors.append(float(np.abs(res.q - res.q_ref).max()))
    assert errors[0] <= 1e-6 and errors[1] >= 1e-3, errors


# ====================================================================== refusals
def _pendulum_with(dynamics: str) -> str:
    return PENDULUM.read_text().replace('damping="0.05" />', dynamics, 1)


@pytest.mark.parametrize(
    ("dynamics", "message"),
    [
        ('damping="-0.1" />', r"joint 'joint1': <dynamics damping> must not be negative, got -0.1"),
        (
            'damping="0.1" friction="-2" />',
            r"joint 'joint1': <dynamics friction> must not be negative, got -2",
        ),
        ('damping="nan" />', r"joint 'joint1': dynamics: damping: 'nan' is not a finite decimal number"),
        ('damping="0" friction="1e999" />', r"joint 'joint1': dynamics: friction must be finite"),
    ],
)
def test_bad_dynamics_in_a_urdf_are_refused(dynamics, message):
    with pytest.raises(ValueError, match=message):
        parse_urdf(_pendulum_with(dynamics))


def test_bad_joint_tables_are_refused(tmp_path):
    robot = Robot.from_urdf(PENDULUM, joint_model="viscous")
    path = tmp_path / "p.toml"
    cases = [
        (
            "[joints.elbow]\nviscous = 1.0\n",
            r"joints\] table of 'elbow': no coordinate joint of this robot has that name.*\['joint1', 'joint2'\]",
        ),
        ("[joints.joint1]\nstiction = 1.0\n", r"unknown key\(s\) \['stiction'\]"),
        (
            "[joints.joint1]\ncoulomb = 1.0\n",
            r"coulomb: this robot's joint model 'viscous' has no such parameter",
        ),
        ("[joints.joint1]\nviscous = nan\n", r"viscous must be a finite number"),
        ("[joints.joint1]\nviscous = true\n", r"viscous must be a finite number"),
        ("joints = 3\n", r"joints must be tables"),
        ("fv_joint1 = 1.0\n[joints.joint1]\nviscous = 2.0\n", r"viscous is given twice, also as fv_joint1"),
    ]
    for text, message in cases:
        path.write_text(text)
        with pytest.raises(ValueError, match=message):
            robot.parameters_from_toml(path)
    with pytest.raises(ValueError, match="unknown parameter"):
        Robot.from_urdf(PENDULUM).parameters_from_toml(tmp_path / "p.toml")


def test_bad_joint_model_arguments_are_refused():
    with pytest.raises(
        ValueError, match="joint_model must be one of 'armature', 'viscous', 'coulomb-viscous'"
    ):
        Robot.from_urdf(PENDULUM, joint_model="stribeck")
    with pytest.raises(ValueError, match="coulomb_eps must be positive and finite"):
        Robot.from_urdf(PENDULUM, joint_model="coulomb-viscous", coulomb_eps=0.0)
    with pytest.raises(ValueError, match=r"joint 'j': damping must be >= 0, got -1"):
        Joint("j", "revolute", -1, np.eye(4), (0, 0, 1), damping=-1.0)
    with pytest.raises(ValueError, match=r"joint 'j': torque_offset must be finite"):
        Joint("j", "revolute", -1, np.eye(4), (0, 0, 1), torque_offset=math.inf)
    with pytest.raises(ValueError, match="unknown key"):
        write_joint_tables({"j": {"stiction": 1.0}})
