"""Planar and floating joints (``root_joint=``, URDF ``planar`` and ``floating`` joints) against Pinocchio.

Our planar joint is the chart ``q = (x, y, yaw)``, the floating one ``q = (x, y, z, yaw,
pitch, roll)`` with ``R = Rz(yaw) Ry(pitch) Rx(roll)``, their velocities the rates of those
coordinates.  Pinocchio's configuration is ``(x, y, cos yaw, sin yaw)`` and ``(p,
quaternion xyzw)``, its velocity ``v`` the twist of the moving frame in that frame: linear
``R^T pdot`` (``R`` the 2x2 rotation by yaw for the planar joint), angular ``yawdot`` (planar)
and, for the floating joint, ``omega = E (yawdot, pitchdot, rolldot)`` with

    E = [[-sin p, 0, 1], [sin r cos p, cos r, 0], [cos r cos p, -sin r, 0]]

(``omega = R^T Rdot`` of ``R = Rz Ry Rx``: ``Rx^T Ry^T e_z yawdot + Rx^T e_y pitchdot + e_x
rolldot``; checked against ``pinocchio.rpy.computeRpyJacobian``).  So ``v = Jc(q) qd`` with
``Jc = blockdiag(R^T, 1 or E, 1, ..., 1)``, and ``M = Jc^T M_pin Jc``, ``tau = Jc^T
rnea_pin(q, Jc qd, Jc qdd + Jcdot qd)`` (``Jcdot qd`` by CasADi AD of the closed form),
``qdd = Jc^-1 (aba_pin(q, v, Jc^-T tau) - Jcdot qd)``, ``T = T_pin``.  The robots: the UR5
and the Panda with its fingers locked, each on a planar and a floating root joint
(``pin.buildModelFromUrdf(path, pin.JointModelPlanar())`` / ``JointModelFreeFlyer()``), and
a small URDF with a ``planar`` joint of its own.  The largest errors are printed (``pytest -s``).
"""

from __future__ import annotations

import json
import math
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from casadi_manip import NumericalError
from casadi_manip.cli import main
from casadi_manip.model.robot import Robot
from casadi_manip.model.tree import InertiaWarning, Joint
from casadi_manip.model.urdf import parse_urdf

pin = pytest.importorskip("pinocchio")

DATA = Path(__file__).parents[1] / "data" / "robots"
UR5, PANDA, PR2 = str(DATA / "ur5_robot.urdf"), str(DATA / "panda.urdf"), str(DATA / "pr2.urdf")
FINGERS = ("panda_finger_joint1", "panda_finger_joint2")  # the second mimics the first
N_STATES = 100
TOL = 1e-10
GRAVITY = np.array([0.4, -0.3, -9.7])
PITCH = 1.2  # |pitch| < PITCH in the random states


def _rotation(yaw, pitch, roll):
    """``Rz(yaw) Ry(pitch) Rx(roll)`` in CasADi SX."""
    cy, sy, cp, sp, cr, sr = (
        ca.cos(yaw),
        ca.sin(yaw),
        ca.cos(pitch),
        ca.sin(pitch),
        ca.cos(roll),
        ca.sin(roll),
    )
    Rz = ca.vertcat(ca.horzcat(cy, -sy, 0), ca.horzcat(sy, cy, 0), ca.horzcat(0, 0, 1))
    Ry = ca.vertcat(ca.horzcat(cp, 0, sp), ca.horzcat(0, 1, 0), ca.horzcat(-sp, 0, cp))
    Rx = ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, cr, -sr), ca.horzcat(0, sr, cr))
    return Rz @ Ry @ Rx


def _chart_map(kind: str, n: int) -> ca.Function:
    """``(q, qd) -> (Jc, Jcdot qd)`` of a robot of ``n`` coordinates whose chart of ``kind`` comes first."""
    q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
    J = ca.SX.eye(n)
    if kind == "planar":
        c, s = ca.cos(q[2]), ca.sin(q[2])
        J[0:2, 0:2] = ca.vertcat(ca.horzcat(c, s), ca.horzcat(-s, c))
    else:
        yaw, pitch, roll = q[3], q[4], q[5]
        J[0:3, 0:3] = _rotation(yaw, pitch, roll).T
        cp, sp, cr, sr = ca.cos(pitch), ca.sin(pitch), ca.cos(roll), ca.sin(roll)
        J[3:6, 3:6] = ca.vertcat(
            ca.horzcat(-sp, 0, 1), ca.horzcat(sr * cp, cr, 0), ca.horzcat(cr * cp, -sr, 0)
        )
    return ca.Function("chart", [q, qd], [J, ca.jacobian(J @ qd, q) @ qd])


class Case:
    """Our robot and Pinocchio's model of it, whose first joint is a planar or floating one."""

    def __init__(self, name: str, robot: Robot, model, kind: str) -> None:
        self.name, self.robot, self.model, self.kind = name, robot, model, kind
        self.model.gravity.linear = GRAVITY
        self.data = model.createData()
        self.n_root = {"planar": 3, "floating": 6}[kind]
        # (cos, sin) of the planar root and of each continuous joint, or the root's quaternion
        continuous = [j.nq == 2 for j in model.joints[2:]]
        assert model.nv == robot.n_dof and model.nq == robot.n_dof + 1 + sum(continuous)
        self.continuous = continuous
        assert list(robot.joint_names[self.n_root :]) == list(model.names)[2:]
        self.chart = _chart_map(kind, robot.n_dof)
        self.frame = model.getFrameId(robot.tool.name)
        self.errors: dict[str, float] = {}

    def q(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's configuration of ours."""
        if self.kind == "planar":
            root = [q[0], q[1], math.cos(q[2]), math.sin(q[2])]
        else:
            R = pin.rpy.rpyToMatrix(q[5], q[4], q[3])
            root = [*q[0:3], *pin.Quaternion(R).coeffs()]
        rest = []
        for turn, value in zip(self.continuous, q[self.n_root :], strict=True):
            rest += [math.cos(value), math.sin(value)] if turn else [value]
        return np.concatenate([root, rest])

    def states(self, seed: int, n: int = N_STATES):
        """``n`` random ``(q, qd, qdd, tau)``, ``q`` within the limits (``|pitch| < 1.2``)."""
        rng = np.random.default_rng(seed)
        lo, hi = self.robot.lower.copy(), self.robot.upper.copy()
        root = {"planar": [1.0, 1.0, math.pi], "floating": [1.0, 1.0, 1.0, math.pi, PITCH, math.pi]}[
            self.kind
        ]
        lo[: self.n_root], hi[: self.n_root] = -np.array(root), root
        lo, hi = np.maximum(lo, -math.pi), np.minimum(hi, math.pi)  # a continuous joint: one turn
        for _ in range(n):
            yield (
                rng.uniform(lo, hi),
                rng.uniform(-2, 2, self.robot.n_dof),
                rng.uniform(-5, 5, self.robot.n_dof),
                rng.uniform(-20, 20, self.robot.n_dof),
            )

    def check(self, what: str, ours, theirs) -> None:
        ours, theirs = np.asarray(ours, dtype=float), np.asarray(theirs, dtype=float)
        err = float(np.max(np.abs(ours - theirs) / (1.0 + np.abs(theirs))))
        self.errors[what] = max(self.errors.get(what, 0.0), err)
        np.testing.assert_allclose(ours, theirs, rtol=TOL, atol=TOL, err_msg=f"{self.name}: {what}")


def _pinocchio(path: str, kind: str, lock: dict[str, float] | None = None):
    """Pinocchio's model of the URDF on a planar or free-flyer root joint, ``lock`` locked."""
    root = {"planar": pin.JointModelPlanar(), "floating": pin.JointModelFreeFlyer()}[kind]
    model = pin.buildModelFromUrdf(path, root)
    if lock:
        q_ref = pin.neutral(model)
        for joint, value in lock.items():
            i = model.getJointId(joint)
            if model.joints[i].nq == 2:  # a continuous joint: (cos, sin)
                q_ref[model.idx_qs[i] : model.idx_qs[i] + 2] = math.cos(value), math.sin(value)
            else:
                q_ref[model.idx_qs[i]] = value
        model = pin.buildReducedModel(model, sorted(model.getJointId(j) for j in lock), q_ref)
    return model


def pr2_locks() -> tuple[dict[str, float], dict[str, float]]:
    """The PR2 as a mobile manipulator: its right arm on the planar base, the torso at 0.1 m and
    every other joint locked at 0; ``(ours, Pinocchio's)``: ours locks the grippers' masters (their
    mimics follow), Pinocchio's, built without mimic joints, every gripper joint."""
    movable = ("revolute", "continuous", "prismatic")
    names = [j.get("name") for j in ET.parse(PR2).getroot().iter("joint") if j.get("type") in movable]
    arm = [n for n in names if n.startswith("r_") and "gripper" not in n]
    every = {n: 0.0 for n in names if n not in arm} | {"torso_lift_joint": 0.1}
    mimics = {"parallel_root", "finger_tip", "_r_finger_joint"}
    ours = {n: v for n, v in every.items() if not any(m in n for m in mimics)}
    return ours, every


@pytest.fixture(
    scope="module", params=["ur5-planar", "ur5-floating", "panda-planar", "panda-floating", "pr2-planar"]
)
def case(request):
    which, kind = request.param.split("-")
    if which == "pr2":
        ours, theirs = pr2_locks()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", InertiaWarning)  # two sensor links break the triangle inequality
            parts = parse_urdf(PR2, root_joint=kind, lock=ours, tool="r_gripper_tool_frame")
            robot = Robot(**parts, gravity=GRAVITY)
        return Case(request.param, robot, _pinocchio(PR2, kind, theirs), kind)
    if which == "ur5":
        robot = Robot(**parse_urdf(UR5, root_joint=kind), gravity=GRAVITY)
        return Case(request.param, robot, _pinocchio(UR5, kind), kind)
    parts = parse_urdf(PANDA, root_joint=kind, lock={"panda_finger_joint1": 0.02})
    return Case(
        request.param,
        Robot(**parts, gravity=GRAVITY),
        _pinocchio(PANDA, kind, dict.fromkeys(FINGERS, 0.02)),
        kind,
    )


def test_the_root_joint_is_a_chart_on_the_root_link(case):
    """The chart's joints come first, massless but the last, which carries Pinocchio's root body."""
    robot, n = case.robot, case.n_root
    suffixes = ("x", "y", "yaw") if case.kind == "planar" else ("x", "y", "z", "yaw", "pitch", "roll")
    assert robot.joint_names[:n] == tuple(f"root_{s}" for s in suffixes)
    assert all(j.chart == case.kind for j in robot.joints[:n]) and not any(j.chart for j in robot.joints[n:])
    assert all(b.mass == 0.0 and not b.parameters().any() for b in robot.bodies[: n - 1])
    np.testing.assert_allclose(
        robot.bodies[n - 1].parameters(), case.model.inertias[1].toDynamicParameters(), atol=1e-12
    )
    limits = [(j.lower, j.upper) for j in robot.joints[:n]]
    if case.kind == "floating":
        assert limits.pop(4) == (-math.pi / 2, math.pi / 2)
    assert all(lim == (-math.inf, math.inf) for lim in limits)


def test_dynamics_agree_with_pinocchio(case):
    """Mass matrix, RNEA, gravity, forward dynamics, kinetic energy and the tool frame at 100 states."""
    model, data, robot = case.model, case.data, case.robot
    for q, qd, qdd, tau in case.states(1):
        qp = case.q(q)
        J, drift = (np.array(x) for x in case.chart(q, qd))
        drift = drift.ravel()
        v, a = J @ qd, J @ qdd + drift
        if case.kind == "floating":  # the closed form of E is Pinocchio's rpy Jacobian (columns r, p, y)
            E = pin.rpy.computeRpyJacobian(q[[5, 4, 3]], pin.ReferenceFrame.LOCAL)[:, ::-1]
            np.testing.assert_allclose(J[3:6, 3:6], E, rtol=0, atol=1e-14)
        M = pin.crba(model, data, qp)
        case.check("mass matrix", robot.mass_matrix(q), J.T @ (np.triu(M) + np.triu(M, 1).T) @ J)
        case.check(
            "inverse dynamics", robot.inverse_dynamics(q, qd, qdd), J.T @ pin.rnea(model, data, qp, v, a)
        )
        case.check("gravity", robot.gravity_vector(q), J.T @ pin.computeGeneralizedGravity(model, data, qp))
        a_pin = pin.aba(model, data, qp, v, np.linalg.solve(J.T, tau))
        case.check("forward dynamics", robot.forward_dynamics(q, qd, tau), np.linalg.solve(J, a_pin - drift))
        case.check("kinetic energy", robot.energy(q, qd)[0], pin.computeKineticEnergy(model, data, qp, v))
        pin.framesForwardKinematics(model, data, qp)
        case.check("tool frame", robot.tool_transform(q), data.oMf[case.frame].homogeneous)
    print(case.name, {k: f"{v:.1e}" for k, v in case.errors.items()})


def test_the_floating_chart_is_singular_at_pitch_pi_2():
    """At ``pitch = pi/2`` yaw and roll turn about one axis: the mass matrix is singular there and
    forward dynamics refuse to answer, rather than give a number."""
    robot = Robot.from_urdf(UR5, root_joint="floating")
    q = robot.q_home
    q[4] = math.pi / 2
    eig = np.linalg.eigvalsh(robot.mass_matrix(q))
    assert eig.min() < 1e-12 * eig.max()
    with pytest.raises(NumericalError):
        robot.forward_dynamics(q, np.zeros(robot.n_dof), np.zeros(robot.n_dof))


def test_home_leaves_the_base_at_the_origin_and_moves_the_arm_off_its_singularity():
    """The UR5's middle is singular (its arm stretched): q_home offsets the arm joints as the
    fixed-base UR5's, and leaves the base's chart at 0 (a chart moves the tool rigidly)."""
    fixed, planar = Robot.from_urdf(UR5), Robot.from_urdf(UR5, root_joint="planar")
    assert np.any(fixed.q_home != 0.5 * (fixed.lower + fixed.upper))
    np.testing.assert_array_equal(planar.q_home[:3], 0.0)
    np.testing.assert_array_equal(planar.q_home[3:], fixed.q_home)


def test_a_planar_base_conserves_energy_and_momentum():
    """The UR5 on a planar base, no torque, gravity along the normal: total energy, the linear
    momentum in the plane (``p_x, p_y``, the generalized momenta ``(D qd)[:2]``: gravity does no
    work in the plane) and the angular momentum about the world's z axis (``p_yaw + x p_y -
    y p_x``) stay constant to 1e-8 relative over 0.5 s (CVODES at 1e-12)."""
    robot = Robot.from_urdf(UR5, root_joint="planar")
    x, p = ca.SX.sym("x", robot.n_state), robot.inertial_parameters()
    ode = robot.functions["state_derivative"](x, np.zeros(robot.n_dof), np.zeros(robot.n_wrench), p)
    times = np.linspace(0.0, 0.5, 6)[1:]
    sim = ca.integrator("sim", "cvodes", {"x": x, "ode": ode}, 0.0, times, {"abstol": 1e-12, "reltol": 1e-12})
    q0, qd0 = robot.q_home, np.array([0.3, -0.2, 0.5, 0.4, -0.3, 0.6, 0.2, -0.5, 0.1])
    x0 = np.ravel(np.column_stack([q0, qd0]))
    X = np.array(sim(x0=x0)["xf"])

    def invariants(state):
        q, qd = state[0::2], state[1::2]
        px, py, pyaw = robot.mass_matrix(q)[:3] @ qd  # the generalized momenta of x, y, yaw
        return sum(robot.energy(q, qd)), np.array([px, py, pyaw + q[0] * py - q[1] * px])

    E0, h0 = invariants(x0)
    drift_E = drift_h = 0.0
    for k in range(X.shape[1]):
        E, h = invariants(X[:, k])
        drift_E = max(drift_E, abs(E - E0) / abs(E0))
        drift_h = max(drift_h, float(np.max(np.abs(h - h0))) / float(np.max(np.abs(h0))))
    assert np.all(np.abs(X[0:6:2, -1] - q0[:3]) > 0.01)  # the base moved
    print("planar UR5 drift: energy", f"{drift_E:.1e}", "momenta", f"{drift_h:.1e}")
    assert drift_E < 1e-8 and drift_h < 1e-8


def _two_link(inner: str = "") -> str:
    """A cart on a planar joint (``inner`` in its element), a pole on a revolute joint."""
    inertia = '<inertia ixx="{0}" iyy="{1}" izz="{2}" ixy="0.01" ixz="0" iyz="-0.02"/>'
    return f"""<?xml version="1.0"?>
<robot name="cart_pole">
  <link name="floor"/>
  <joint name="slide" type="planar">
    <parent link="floor"/> <child link="cart"/> <origin xyz="0.1 -0.2 0.3" rpy="0.2 -0.1 0.4"/>{inner}
  </joint>
  <link name="cart">
    <inertial> <origin xyz="0.05 0.02 -0.01" rpy="0.3 0 0"/> <mass value="3.0"/>
      {inertia.format(0.2, 0.3, 0.4)} </inertial>
  </link>
  <joint name="hinge" type="revolute">
    <parent link="cart"/> <child link="pole"/> <origin xyz="0.2 0 0.1"/> <axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="10" velocity="5"/>
  </joint>
  <link name="pole">
    <inertial> <origin xyz="0 0 0.4"/> <mass value="0.7"/> {inertia.format(0.08, 0.09, 0.07)} </inertial>
  </link>
</robot>
"""


def test_a_planar_joint_of_the_urdf_loads_and_round_trips(tmp_path):
    """A URDF's own planar joint (no axis: the normal is z, as Pinocchio reads it) agrees with
    Pinocchio's JointModelPlanar; to_urdf writes it back as a planar joint, which Pinocchio and
    parse_urdf read again."""
    path = tmp_path / "cart_pole.urdf"
    path.write_text(_two_link())
    robot = Robot.from_urdf(path)
    assert robot.joint_names == ("slide_x", "slide_y", "slide_yaw", "hinge")
    assert [b.name for b in robot.bodies] == ["slide_x", "slide_y", "cart", "pole"]
    model = pin.buildModelFromUrdf(str(path))
    case = Case("cart_pole", Robot(**parse_urdf(path), gravity=GRAVITY), model, "planar")
    for q, qd, qdd, _ in case.states(2, 20):
        qp = case.q(q)
        J, drift = (np.array(x) for x in case.chart(q, qd))
        M = pin.crba(model, case.data, qp)
        case.check("mass matrix", case.robot.mass_matrix(q), J.T @ (np.triu(M) + np.triu(M, 1).T) @ J)
        rnea = pin.rnea(model, case.data, qp, J @ qd, J @ qdd + drift.ravel())
        case.check("inverse dynamics", case.robot.inverse_dynamics(q, qd, qdd), J.T @ rnea)
    print(case.name, {k: f"{v:.1e}" for k, v in case.errors.items()})

    text = robot.to_urdf()
    assert text.count('type="planar"') == 1 and 'type="prismatic"' not in text
    again = parse_urdf(text)
    assert [(j.name, j.kind, j.chart) for j in again["joints"]] == [
        (j.name, j.kind, j.chart) for j in robot.joints
    ]
    exported = pin.buildModelFromXML(text)
    assert (exported.nq, exported.nv, list(exported.names)) == (5, 4, ["universe", "slide", "hinge"])
    q = robot.q_home
    np.testing.assert_allclose(Robot(**again).mass_matrix(q), robot.mass_matrix(q), rtol=0, atol=1e-12)


def test_a_planar_joint_s_axis_is_the_normal_of_its_plane():
    """``<axis xyz="1 0 0">``: the plane is the joint frame's y-z plane, ``e1 = y`` (x is the
    normal), ``e2 = n x e1 = z``; a general normal gives an orthonormal right-handed chart."""
    joints = parse_urdf(_two_link('<axis xyz="2 0 0"/>'))["joints"]
    np.testing.assert_array_equal([j.axis for j in joints[:3]], [[0, 1, 0], [0, 0, 1], [1, 0, 0]])
    joints = parse_urdf(_two_link('<axis xyz="1 2 2"/>'))["joints"]
    A = np.array([j.axis for j in joints[:3]])
    np.testing.assert_allclose(A @ A.T, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(A[2], [1 / 3, 2 / 3, 2 / 3], atol=1e-15)
    np.testing.assert_allclose(A[0], np.array([4, -1, -1]) / math.sqrt(18), atol=1e-15)  # x projected
    assert np.linalg.det(A) > 0
    with pytest.raises(ValueError, match="joint 'slide': the axis"):
        parse_urdf(_two_link('<axis xyz="0 0 0"/>'))


def test_a_floating_root_round_trips_and_a_changed_chart_is_written_as_its_joints():
    robot = Robot.from_urdf(UR5, root_joint="floating")
    text = robot.to_urdf()
    assert text.count('type="floating"') == 1 and 'type="prismatic"' not in text
    again = parse_urdf(text)
    assert [j.name for j in again["joints"]] == list(robot.joint_names)
    q = robot.random_configuration(np.random.default_rng(3))
    np.testing.assert_allclose(Robot(**again).mass_matrix(q), robot.mass_matrix(q), rtol=0, atol=1e-12)
    # A mass on an inner body of the chart: no floating joint has it, so the chain is written.
    p = robot.inertial_parameters()
    p[robot.parameter_names.index("m_root_y")] = 1.5
    heavier = robot.with_parameters(p)
    text = heavier.to_urdf()
    assert 'type="floating"' not in text and text.count('type="prismatic"') == 3
    np.testing.assert_allclose(
        Robot(**parse_urdf(text)).mass_matrix(q), heavier.mass_matrix(q), rtol=0, atol=1e-12
    )


def test_every_urdf_joint_locked_leaves_the_base_moving():
    robot = Robot.from_urdf(
        DATA / "double_pendulum.urdf", root_joint="planar", lock={"joint1": 0.3, "joint2": -0.2}
    )
    assert robot.joint_names == ("root_x", "root_y", "root_yaw")


@pytest.mark.parametrize("value", ["ball", "Planar", "", 3])
def test_an_unknown_root_joint_is_refused_before_the_file_is_read(value):
    for call in (parse_urdf, Robot.from_urdf):
        with pytest.raises(ValueError, match=r"root_joint must be one of 'planar', 'floating'; got"):
            call("no such file.urdf", root_joint=value)


def test_chart_names_that_clash_are_refused():
    xml = _two_link().replace('"cart"', '"slide_y"')
    with pytest.raises(ValueError, match=r"link name\(s\) 'slide_y' appear twice: .* 'slide'"):
        parse_urdf(xml)
    xml = _two_link().replace('name="hinge"', 'name="root_yaw"')
    with pytest.raises(ValueError, match=r"joint name\(s\) 'root_yaw' appear twice"):
        parse_urdf(xml, root_joint="floating")
    with pytest.raises(ValueError, match="chart must be None or one of"):
        Joint("j", "revolute", -1, np.eye(4), [0, 0, 1], chart="spherical")


def test_root_joint_on_the_command_line(capsys):
    assert main(["controllability", "--robot", UR5, "--root-joint", "planar", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["n_states"] == 18 and report["joints"][:3] == ["root_x", "root_y", "root_yaw"]


@pytest.mark.parametrize(
    "argv,message",
    [
        (["--robot", UR5, "--root-joint", "ball"], "argument --root-joint: invalid choice: 'ball'"),
        (["--root-joint", "planar"], "casadi-manip: error: --root-joint is for a --robot URDF"),
    ],
)
def test_bad_root_joint_exits_2(argv, message, capsys):
    assert main(["controllability", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_every_command_with_a_robot_has_root_joint():
    from casadi_manip.cli.main import build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    with_robot = [name for name, p in sub.choices.items() if any(a.dest == "robot" for a in p._actions)]
    assert with_robot
    for name in with_robot:
        assert any(a.dest == "root_joint" for a in sub.choices[name]._actions), name


def test_a_written_planar_root_loads_back_with_the_same_root_joint():
    """``to_urdf`` writes the planar root as a joint ``root`` from a link ``world``; reading that
    file with ``root_joint="planar"`` again takes the file's joint instead of adding a second
    one (whose chart's names would clash), and gives the same robot."""
    burger = Path(__file__).resolve().parents[1] / "data" / "robots" / "turtlebot3_burger.urdf"
    robot = Robot.from_urdf(burger, root_joint="planar")
    text = robot.to_urdf()
    assert '<joint name="root" type="planar">' in text
    for root_joint in ("planar", None):
        again = Robot.from_urdf(text, root_joint=root_joint)
        assert again.joint_names == robot.joint_names
        np.testing.assert_allclose(
            again.inertial_parameters(), robot.inertial_parameters(), rtol=1e-12, atol=1e-15
        )
    with pytest.raises(ValueError, match="appear twice"):  # a floating root on top still clashes
        Robot.from_urdf(text, root_joint="floating")


def test_the_chart_joints_terms_are_kept_at_the_prior_by_the_identification():
    """A floating UR5 with a viscous joint model: ``chart_joint_parameters`` are the ``fv`` and
    ``Ia`` of the six chart joints and no other, ``fixed_parameters`` adds the chart's five
    massless links, and the identification's base parameters leave them all out (their
    columns are not in any base parameter)."""
    from casadi_manip.analysis.identification import base_parameters

    robot = Robot.from_urdf(UR5, root_joint="floating", joint_model="viscous")
    chart = [j.name for j in robot.coordinate_joints if j.chart]
    assert len(chart) == 6
    names = [robot.parameter_names[i] for i in robot.chart_joint_parameters]
    assert names == [f"{t}_{j}" for j in chart for t in ("fv", "Ia")]
    fixed = set(robot.fixed_parameters)
    assert set(robot.chart_joint_parameters) <= fixed
    assert len(fixed) == 10 * len(robot.fixed_bodies) + 12 and len(robot.fixed_bodies) == 5
    base = base_parameters(robot, n_samples=60)
    assert not np.any(base.K[:, sorted(fixed)])
    assert np.any(base.K[:, robot.joint_parameter_indices(["shoulder_pan_joint"])], axis=0).all()
    with pytest.raises(ValueError, match="joints"):
        robot.joint_parameter_indices(["no_such_joint"])
