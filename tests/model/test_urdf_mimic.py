"""Mimic joints (``<mimic joint=... multiplier=... offset=...>``): one coordinate for the master
and its mimics, ``q_mimic = multiplier * q_master + offset``.

Against Pinocchio's ``buildModelFromUrdf(path, mimic=True)`` on the Panda (a finger mimics the
other) and Baxter (two grippers whose second finger mimics the first with multiplier -1), at
random configurations within the limits: the mass matrix (``crba``), inverse dynamics
(``rnea``), gravity, ``C(q, qd) qd`` (``nonLinearEffects - gravity``), the tool frame (a tool on
the mimic finger, so that the mimic moves it) and its Jacobian.  Pinocchio 4.1's ``aba`` and
``computeJointTorqueRegressor`` refuse mimic joints ("This algorithm does not support Joint
Mimic"), so forward dynamics are compared with ``crba^-1 (tau - nonLinearEffects)`` and the
regressor with ``Y p = rnea``.  Errors are ``max |ours - theirs| / max(1, max |theirs|)``,
printed with ``pytest -s``.  A hand-built two-joint mimic against its closed form, and every
refusal.
"""

from __future__ import annotations

import dataclasses
import math
import pickle
from pathlib import Path

import numpy as np
import pytest

from casadi_manip.model.robot import Robot
from casadi_manip.model.tree import Body, Joint, Mimic, Tool, mimic_coupling, transform
from casadi_manip.model.urdf import parse_urdf, to_urdf, urdf_armature, urdf_joint_names

pin = pytest.importorskip("pinocchio")

DATA = Path(__file__).parents[1] / "data" / "robots"
TOL = 1e-12
GRAVITY = np.array([0.4, -0.3, -9.7])
TOOLS = {"panda": "panda_rightfinger", "baxter": "r_gripper_r_finger_tip"}
N_STATES = 25


def _error(ours, theirs) -> float:
    ours, theirs = np.asarray(ours, dtype=float), np.asarray(theirs, dtype=float)
    return float(np.max(np.abs(ours - theirs)) / max(1.0, float(np.max(np.abs(theirs)))))


class Pair:
    """Our robot and Pinocchio's mimic model of the same vendor URDF."""

    def __init__(self, which: str) -> None:
        path = str(DATA / f"{which}.urdf")
        self.which = which
        self.robot = Robot(**parse_urdf(path, tool=TOOLS[which]), gravity=GRAVITY)
        self.model = pin.buildModelFromUrdf(path, mimic=True)
        self.model.gravity.linear = GRAVITY
        self.data = self.model.createData()
        self.frame = self.model.getFrameId(TOOLS[which])
        self.errors: dict[str, float] = {}

    def q(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's configuration (``(cos, sin)`` for a continuous joint, none here)."""
        out = np.zeros(self.model.nq)
        for i in range(1, self.model.njoints):
            k, v, nq = self.model.idx_qs[i], self.model.idx_vs[i], self.model.nqs[i]
            if nq:
                out[k : k + nq] = (math.cos(q[v]), math.sin(q[v])) if nq == 2 else q[v]
        return out

    def check(self, what: str, ours, theirs) -> None:
        err = _error(ours, theirs)
        self.errors[what] = max(self.errors.get(what, 0.0), err)
        assert err <= TOL, f"{self.which}: {what}: {err:.3g}"


@pytest.fixture(scope="module", params=["panda", "baxter"])
def pair(request):
    return Pair(request.param)


def _states(robot: Robot, seed: int):
    rng = np.random.default_rng(seed)
    n = robot.n_dof
    for _ in range(N_STATES):
        yield (
            robot.random_configuration(rng),
            rng.uniform(-2, 2, n),
            rng.uniform(-5, 5, n),
            rng.uniform(-3, 3, n),
            rng.uniform(-4, 4, 6),
        )


def test_coordinates_are_pinocchio_s(pair):
    robot, model = pair.robot, pair.model
    assert robot.n_dof == model.nv == model.nq
    mimic = {
        "panda": ["panda_finger_joint2"],
        "baxter": ["l_gripper_r_finger_joint", "r_gripper_r_finger_joint"],
    }
    independent = [model.names[i] for i in range(1, model.njoints) if model.nvs[i] > 0]
    assert list(robot.joint_names) == independent == urdf_joint_names(robot)
    assert sorted(j.name for j in robot.joints if j.mimic is not None) == mimic[pair.which]
    assert len(robot.joints) == model.njoints - 1 and robot.n_params == 10 * len(robot.joints)
    # A mimic joint's limits are not coordinate limits: those of the independent joints only.
    limits = [(j.lower, j.upper) for j in robot.joints if j.mimic is None]
    np.testing.assert_array_equal(np.column_stack([robot.lower, robot.upper]), limits)
    np.testing.assert_array_equal(robot.lower, model.lowerPositionLimit)
    np.testing.assert_array_equal(robot.upper, model.upperPositionLimit)


def test_dynamics_agree_with_pinocchio(pair):
    r, m, d = pair.robot, pair.model, pair.data
    p = r.inertial_parameters()
    for q, qd, qdd, tau, F in _states(r, 1):
        qp = pair.q(q)
        D = pin.crba(m, d, qp)
        D = np.triu(D) + np.triu(D, 1).T
        pair.check("mass matrix (crba)", r.mass_matrix(q), D)
        rnea = pin.rnea(m, d, qp, qd, qdd)
        pair.check("inverse dynamics (rnea)", r.inverse_dynamics(q, qd, qdd), rnea)
        gravity = pin.computeGeneralizedGravity(m, d, qp)
        pair.check("gravity", r.gravity_vector(q), gravity)
        nle = pin.nonLinearEffects(m, d, qp, qd)
        pair.check("C qd (nonLinearEffects - gravity)", r.coriolis_vector(q, qd), nle - gravity)
        pin.computeJointJacobians(m, d, qp)
        pin.updateFramePlacements(m, d)
        J = pin.getFrameJacobian(m, d, pair.frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        pair.check("tool position", r.tool_position(q), d.oMf[pair.frame].translation)
        pair.check("tool transform", r.tool_transform(q), d.oMf[pair.frame].homogeneous)
        pair.check("tool Jacobian", r.wrench_jacobian(q), J)
        pair.check("inverse dynamics + J^T F", r.inverse_dynamics(q, qd, qdd, F), rnea + J.T @ F)
        pair.check("forward dynamics", r.forward_dynamics(q, qd, tau), np.linalg.solve(D, tau - nle))
        pair.check(
            "forward dynamics - J^T F",
            r.forward_dynamics(q, qd, tau, F),
            np.linalg.solve(D, tau - nle - J.T @ F),
        )
        pair.check("regressor p (rnea)", r.regressor(q, qd, qdd) @ p, rnea)
        T, _ = r.energy(q, qd)
        assert T == pytest.approx(0.5 * qd @ D @ qd, rel=TOL)
    print(pair.which, {k: f"{v:.1e}" for k, v in pair.errors.items()})
    pair.errors.clear()


def test_export_writes_the_mimic(pair):
    """``to_urdf`` writes each ``<mimic>``: read back by us and by Pinocchio (``mimic=True``),
    the same coordinates and dynamics."""
    text = to_urdf(pair.robot)
    again = Robot(**parse_urdf(text, tool=TOOLS[pair.which]), gravity=GRAVITY)
    model = pin.buildModelFromXML(text, mimic=True)
    assert again.joint_names == pair.robot.joint_names and model.nv == pair.robot.n_dof
    for q, qd, qdd, *_ in _states(pair.robot, 2):
        np.testing.assert_allclose(again.mass_matrix(q), pair.robot.mass_matrix(q), rtol=TOL, atol=TOL)
        np.testing.assert_allclose(
            again.inverse_dynamics(q, qd, qdd), pair.robot.inverse_dynamics(q, qd, qdd), rtol=TOL, atol=TOL
        )


# ------------------------------------------------------------------ a hand-built mimic
L1, L2, M1, M2, A1, A2, G = 0.5, 0.3, 2.0, 1.5, 0.01, 0.02, 9.81


def _planar(k: float, c: float) -> Robot:
    """Two joints about z in the x-y plane, point masses at the links' ends, gravity along -y;
    joint 2 mimics joint 1: ``theta2 = k theta1 + c``."""
    z = (0.0, 0.0, 1.0)
    joints = (
        Joint("shoulder", "revolute", -1, np.eye(4), z, armature=A1),
        Joint("elbow", "revolute", 0, transform(p=(L1, 0.0, 0.0)), z, armature=A2, mimic=Mimic(0, k, c)),
    )
    bodies = (Body("upper", M1, (L1, 0.0, 0.0)), Body("fore", M2, (L2, 0.0, 0.0)))
    tool = Tool("tip", 1, transform(p=(L2, 0.0, 0.0)))
    return Robot("planar", joints, bodies, tool, gravity=(0.0, -G, 0.0))


def test_two_joint_mimic_closed_form():
    k, c = -0.7, 0.3
    robot = _planar(k, c)
    assert robot.n_dof == 1 and robot.joint_names == ("shoulder",) and robot.n_params == 20
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, qd, qdd, tau = rng.uniform(-3, 3, 4)
        phi = (1 + k) * q + c  # the absolute angle of the forearm
        D = M1 * L1**2 + M2 * (L1**2 + L2**2 * (1 + k) ** 2 + 2 * L1 * L2 * (1 + k) * math.cos(k * q + c))
        D += A1 + k**2 * A2
        Cqd = -M2 * L1 * L2 * (1 + k) * k * math.sin(k * q + c) * qd**2
        Gq = G * ((M1 + M2) * L1 * math.cos(q) + M2 * L2 * (1 + k) * math.cos(phi))
        tip = [L1 * math.cos(q) + L2 * math.cos(phi), L1 * math.sin(q) + L2 * math.sin(phi), 0.0]
        J = [
            -L1 * math.sin(q) - L2 * (1 + k) * math.sin(phi),
            L1 * math.cos(q) + L2 * (1 + k) * math.cos(phi),
        ]
        np.testing.assert_allclose(robot.mass_matrix([q]), [[D]], rtol=TOL)
        np.testing.assert_allclose(robot.coriolis_vector([q], [qd]), [Cqd], rtol=TOL, atol=TOL)
        np.testing.assert_allclose(robot.gravity_vector([q]), [Gq], rtol=TOL, atol=TOL)
        np.testing.assert_allclose(robot.inverse_dynamics([q], [qd], [qdd]), [D * qdd + Cqd + Gq], rtol=TOL)
        np.testing.assert_allclose(robot.forward_dynamics([q], [qd], [tau]), [(tau - Cqd - Gq) / D], rtol=TOL)
        np.testing.assert_allclose(robot.tool_position([q]), tip, rtol=TOL, atol=TOL)
        np.testing.assert_allclose(robot.wrench_jacobian([q])[:3, 0], [*J, 0.0], rtol=TOL, atol=TOL)
        np.testing.assert_allclose(robot.wrench_jacobian([q])[3:, 0], [0.0, 0.0, 1 + k], rtol=TOL, atol=TOL)
        T, U = robot.energy([q], [qd])
        assert T == pytest.approx(0.5 * D * qd**2, rel=TOL)
        assert U == pytest.approx(G * (M1 * L1 * math.sin(q) + M2 * tip[1]), rel=TOL, abs=TOL)
        np.testing.assert_allclose(
            robot.regressor([q], [qd], [qdd]) @ robot.inertial_parameters(),
            [D * qdd + Cqd + Gq - (A1 + k**2 * A2) * qdd],
            rtol=1e-11,
        )
    # The rotor of the mimic joint turns with its master: k^2 of its armature on it.
    assert urdf_armature(robot) == pytest.approx([A1 + k**2 * A2])
    again = pickle.loads(pickle.dumps(robot))
    np.testing.assert_array_equal(again.mass_matrix([0.4]), robot.mass_matrix([0.4]))


def test_hand_built_mimic_through_pinocchio():
    """The hand-built mimic robot exported and read by Pinocchio (``mimic=True``, the armature of
    :func:`urdf_armature`)."""
    robot = _planar(1.8, -0.2)
    model = pin.buildModelFromXML(to_urdf(robot), mimic=True)
    model.gravity.linear = robot.gravity
    model.armature = urdf_armature(robot)
    data = model.createData()
    for q, qd, qdd in np.random.default_rng(4).uniform(-2, 2, (10, 3, 1)):
        np.testing.assert_allclose(robot.mass_matrix(q), pin.crba(model, data, q), rtol=TOL)
        np.testing.assert_allclose(
            robot.inverse_dynamics(q, qd, qdd), pin.rnea(model, data, q, qd, qdd), rtol=TOL
        )


def test_master_after_its_mimic_and_mimic_of_a_mimic():
    """A master may come after its mimic in joint order (Pinocchio refuses that), and a mimic of
    a mimic resolves to the root master, ``q3 = k2 (k1 q + c1) + c2``."""

    def link(name: str) -> str:
        return (
            f'<link name="{name}"><inertial><origin xyz="0.1 0.02 0.03"/><mass value="1.2"/><inertia ixx="0.01" '
            'iyy="0.02" izz="0.015" ixy="0.001" ixz="0" iyz="0"/></inertial></link>'
        )

    def joint(name: str, parent: str, child: str, mimic: str = "") -> str:
        return (
            f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="0.3 0 0.1" rpy="0.1 0.2 0.3"/><axis xyz="0 1 1"/>{mimic}</joint>'
        )

    urdf = (
        '<robot name="t">'
        + "".join(link(n) for n in ("base", "l1", "l2", "l3", "l4"))
        + joint("a_mimic", "base", "l1", '<mimic joint="z_master" multiplier="-0.5" offset="0.1"/>')
        + joint("z_master", "base", "l2")
        + joint("b", "l2", "l3", '<mimic joint="z_master" multiplier="2"/>')
        + joint("c", "l3", "l4", '<mimic joint="b" multiplier="3" offset="0.2"/>')
        + "</robot>"
    )
    parts = parse_urdf(urdf)
    names = [j.name for j in parts["joints"]]
    assert names == ["a_mimic", "z_master", "b", "c"]
    mimics = [j.mimic for j in parts["joints"]]
    assert mimics == [Mimic(1, -0.5, 0.1), None, Mimic(1, 2.0, 0.0), Mimic(1, 6.0, 0.2)]
    robot = Robot(**parts)
    assert robot.joint_names == ("z_master",)
    # The same robot with every joint independent, at q_all = S q + c:
    free = Robot(**{**parts, "joints": tuple(dataclasses.replace(j, mimic=None) for j in parts["joints"])})
    _, S, c = mimic_coupling(parts["joints"])
    np.testing.assert_array_equal(S.ravel(), [-0.5, 1.0, 2.0, 6.0])
    for q, qd, qdd in np.random.default_rng(5).uniform(-1, 1, (10, 3, 1)):
        qa, qda, qdda = S @ q + c, S @ qd, S @ qdd
        np.testing.assert_allclose(robot.mass_matrix(q), S.T @ free.mass_matrix(qa) @ S, rtol=TOL)
        np.testing.assert_allclose(
            robot.inverse_dynamics(q, qd, qdd), S.T @ free.inverse_dynamics(qa, qda, qdda), rtol=TOL, atol=TOL
        )
        np.testing.assert_allclose(robot.tool_transform(q), free.tool_transform(qa), rtol=TOL, atol=TOL)


# ------------------------------------------------------------------ refusals
_LINKS = "".join(
    f'<link name="{n}"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" '
    'ixz="0" iyz="0"/><origin xyz="0.1 0 0"/></inertial></link>'
    for n in ("base", "l1", "l2", "l3")
)


def _chain(mimic1: str = "", mimic2: str = "", kind0: str = "revolute") -> str:
    def joint(name, parent, child, kind="revolute", inner=""):
        return (
            f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="0.2 0 0"/><axis xyz="0 0 1"/>{inner}</joint>'
        )

    return (
        f'<robot name="t">{_LINKS}{joint("j0", "base", "l1", kind0)}{joint("j1", "l1", "l2", inner=mimic1)}'
        f"{joint('j2', 'l2', 'l3', inner=mimic2)}</robot>"
    )


@pytest.mark.parametrize(
    "mimic1,mimic2,kind0,message",
    [
        ('<mimic joint="nowhere"/>', "", "revolute", "joint 'j1' mimics 'nowhere', which is not a joint"),
        ('<mimic joint="j0"/>', "", "fixed", "joint 'j1' mimics 'j0', a fixed joint"),
        ('<mimic joint="j1"/>', "", "revolute", "joint 'j1' mimics itself"),
        ('<mimic joint="j2"/>', '<mimic joint="j1"/>', "revolute", "mimic chain j1 -> j2 -> j1 loops"),
        (
            '<mimic joint="j0" multiplier="nan"/>',
            "",
            "revolute",
            "joint 'j1': mimic: multiplier: 'nan' is not",
        ),
        ('<mimic joint="j0" offset="inf"/>', "", "revolute", "joint 'j1': mimic: offset: 'inf' is not"),
        ('<mimic joint="j0" multiplier="1e999"/>', "", "revolute", "must be finite"),
        (
            '<mimic joint="j0" multiplier="1e200"/>',
            '<mimic joint="j1" multiplier="1e200"/>',
            "revolute",
            "joint 'j2': its mimic chain j2 -> j1 -> j0 has multiplier inf",
        ),
        ("<mimic/>", "", "revolute", "joint 'j1': <mimic> needs joint="),
    ],
)
def test_bad_mimic_is_refused(mimic1, mimic2, kind0, message):
    with pytest.raises(ValueError) as err:
        parse_urdf(_chain(mimic1, mimic2, kind0))
    assert message in str(err.value)


def test_a_fixed_joint_s_mimic_moves_nothing():
    parts = parse_urdf(
        _chain(mimic1='<mimic joint="j0"/>').replace('name="j1" type="revolute"', 'name="j1" type="fixed"')
    )
    assert [j.name for j in parts["joints"]] == ["j0", "j2"] and all(j.mimic is None for j in parts["joints"])


def test_robot_refuses_a_bad_mimic_index():
    z = (0.0, 0.0, 1.0)
    bodies = (Body("a", 1.0, (0.1, 0, 0), np.eye(3) * 0.01), Body("b", 1.0, (0.1, 0, 0), np.eye(3) * 0.01))

    def robot(mimic0, mimic1):
        joints = (
            Joint("j0", "revolute", -1, np.eye(4), z, mimic=mimic0),
            Joint("j1", "revolute", 0, transform(p=(0.2, 0, 0)), z, mimic=mimic1),
        )
        return Robot("r", joints, bodies)

    with pytest.raises(ValueError, match="joint 'j1' mimics joint index 5, but the robot has 2 joints"):
        robot(None, Mimic(5))
    with pytest.raises(ValueError, match="joint 'j1' mimics itself"):
        robot(None, Mimic(1))
    with pytest.raises(ValueError, match="joint 'j0' mimics 'j1', which is a mimic joint itself"):
        robot(Mimic(1), Mimic(0))
    with pytest.raises(ValueError, match="mimic: multiplier must be finite"):
        Mimic(0, math.inf)
    with pytest.raises(ValueError, match="mimic: offset must be finite"):
        Mimic(0, 1.0, math.nan)
    with pytest.raises(ValueError, match="mimic: joint must be an integer >= 0"):
        Mimic(True)
    with pytest.raises(ValueError, match="joint 'j0': mimic must be a casadi_manip Mimic or None"):
        Joint("j0", "revolute", -1, np.eye(4), z, mimic=(1, 2.0, 0.0))
