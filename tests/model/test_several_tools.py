"""Several tools, each with its own wrench (gh-19): Baxter's two grippers against Pinocchio.

``Robot.from_urdf(baxter, tool=["left_gripper", "right_gripper"])``: the wrench input ``F`` of
every dynamics Function stacks one ``(Fx, Fy, Fz, Mx, My, Mz)`` per tool (world axes, at the
tool origin, the load the motors bear: docs/conventions.md), ``wrench_jacobian`` the tools'
``(6, n)`` Jacobians and ``tool_position`` their positions.  Pinocchio
(``buildModelFromUrdf(path, mimic=True)``, Baxter's second fingers mimic the first) gives the
same with ``rnea`` and the external forces ``-F`` on each gripper's joint, and with
``tau + sum_k J_k^T F_k``; a wrench on one gripper moves no joint of the other arm.
"""

from __future__ import annotations

import pickle
import warnings
from pathlib import Path

import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.model.tree import InertiaWarning, Joint, Tool, transform
from casadi_manip.model.urdf import parse_urdf, to_urdf

pin = pytest.importorskip("pinocchio")

DATA = Path(__file__).parents[1] / "data" / "robots"
BAXTER, UR5 = str(DATA / "baxter.urdf"), str(DATA / "ur5_robot.urdf")
TOOLS = ["left_gripper", "right_gripper"]
TOL = 1e-12  # relative to max(1, the largest entry), as tests/model/test_urdf_mimic.py
N_STATES = 10


def _error(ours, theirs) -> float:
    ours, theirs = np.asarray(ours, dtype=float), np.asarray(theirs, dtype=float)
    return float(np.max(np.abs(ours - theirs)) / max(1.0, float(np.max(np.abs(theirs)))))


class Pair:
    """Our two-tool Baxter and Pinocchio's mimic model of the same URDF."""

    def __init__(self) -> None:
        with warnings.catch_warnings():  # Baxter's vendor inertias (InertiaWarning), as in Pinocchio
            warnings.simplefilter("ignore", InertiaWarning)
            self.robot = cm.Robot.from_urdf(BAXTER, tool=TOOLS)
        self.model = pin.buildModelFromUrdf(BAXTER, mimic=True)
        self.model.gravity.linear = self.robot.gravity
        self.data = self.model.createData()
        self.frames = [self.model.getFrameId(name) for name in TOOLS]

    def kinematics(self, q: np.ndarray) -> list[np.ndarray]:
        """Pinocchio's frame Jacobians of the tools at ``q`` (LOCAL_WORLD_ALIGNED), frames placed."""
        m, d = self.model, self.data
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        return [pin.getFrameJacobian(m, d, f, pin.LOCAL_WORLD_ALIGNED) for f in self.frames]

    def rnea(self, q, qd, qdd, F) -> np.ndarray:
        """``rnea`` with each tool's wrench as the external force ``-F_k`` on its gripper's joint
        (the load the motors bear is the opposite of the force the world applies)."""
        m, d = self.model, self.data
        pin.forwardKinematics(m, d, q)
        pin.updateFramePlacements(m, d)
        fext = [pin.Force.Zero() for _ in range(m.njoints)]
        for k, frame in enumerate(self.frames):
            joint, origin = m.frames[frame].parentJoint, d.oMf[frame].translation
            force, moment = F[6 * k : 6 * k + 3], F[6 * k + 3 : 6 * k + 6]
            world = pin.Force(-force, -(moment + np.cross(origin, force)))  # about the world origin
            fext[joint] = fext[joint] + d.oMi[joint].actInv(world)
        return pin.rnea(m, d, q, qd, qdd, fext)


@pytest.fixture(scope="module")
def pair():
    return Pair()


def _states(robot, seed: int):
    rng = np.random.default_rng(seed)
    n = robot.n_dof
    for _ in range(N_STATES):
        yield (
            robot.random_configuration(rng),
            rng.uniform(-2, 2, n),
            rng.uniform(-5, 5, n),
            rng.uniform(-3, 3, n),
            rng.uniform(-20, 20, 12),  # a different wrench on each gripper
        )


def test_two_tools_are_the_model_s_attributes(pair):
    r = pair.robot
    assert (r.n_tools, r.n_wrench, r.tool_names) == (2, 12, tuple(TOOLS))
    assert [t.name for t in r.tools] == TOOLS and r.tool is r.tools[0]
    assert r.n_dof == pair.model.nv == pair.model.nq
    names = [pair.model.names[i] for i in range(1, pair.model.njoints) if pair.model.nvs[i] > 0]
    assert list(r.joint_names) == names
    assert r.functions["inverse_dynamics"].size1_in(3) == 12
    assert r.functions["wrench_jacobian"].size_out(0) == (12, r.n_dof)
    assert r.functions["tool_position"].size_out(0) == (6, 1)
    # The paper's robot and a one-tool robot keep one 6-vector.
    assert (cm.MobileManipulator().n_wrench, cm.MobileManipulator().n_tools) == (6, 1)
    assert (cm.Robot.from_urdf(UR5, tool="tool0").n_wrench, cm.Robot.from_urdf(UR5).n_tools) == (6, 1)


def test_dynamics_with_two_wrenches_agree_with_pinocchio(pair):
    r, m, d = pair.robot, pair.model, pair.data
    worst = {}

    def check(what, ours, theirs):
        worst[what] = max(worst.get(what, 0.0), _error(ours, theirs))
        assert worst[what] <= TOL, f"{what}: {worst[what]:.3g}"

    for q, qd, qdd, tau, F in _states(r, 1):
        J_left, J_right = pair.kinematics(q)
        check("wrench_jacobian stacked", r.wrench_jacobian(q), np.vstack([J_left, J_right]))
        positions = [d.oMf[f].translation for f in pair.frames]
        check("tool_position stacked", r.tool_position(q), np.concatenate(positions))
        for k, name in enumerate(TOOLS):
            check("tool_transform(tool=k)", r.tool_transform(q, tool=k), d.oMf[pair.frames[k]].homogeneous)
            check(
                "tool_transform(tool=name)", r.tool_transform(q, tool=name), d.oMf[pair.frames[k]].homogeneous
            )
        check("tool_transform of the first", r.tool_transform(q), d.oMf[pair.frames[0]].homogeneous)
        rnea = pin.rnea(m, d, q, qd, qdd)
        with_jacobians = rnea + J_left.T @ F[:6] + J_right.T @ F[6:]
        ours = r.inverse_dynamics(q, qd, qdd, F)
        check("inverse dynamics, tau + sum J_k^T F_k", ours, with_jacobians)
        check("inverse dynamics, rnea with external forces", ours, pair.rnea(q, qd, qdd, F))
        D = pin.crba(m, d, q)
        D = np.triu(D) + np.triu(D, 1).T
        nle = pin.nonLinearEffects(m, d, q, qd)
        expected = np.linalg.solve(D, tau - nle - J_left.T @ F[:6] - J_right.T @ F[6:])
        check("forward dynamics", r.forward_dynamics(q, qd, tau, F), expected)
        x = cm.interleave(q, qd)
        check("state_derivative", r.state_derivative(x, tau, F)[1::2], expected)
    print({k: f"{v:.1e}" for k, v in worst.items()})


def test_each_wrench_loads_its_own_arm_only(pair):
    """A wrench on the left gripper bears on the left arm's joints, none of the right arm's
    nor the head's (the torso is fixed: the arms are apart), and the other way round."""
    r = pair.robot
    left = [i for i, n in enumerate(r.joint_names) if n.startswith("left_")]
    right = [i for i, n in enumerate(r.joint_names) if n.startswith("right_")]
    assert len(left) == len(right) == 7
    for q, qd, qdd, tau, F in _states(r, 2):
        zero = np.zeros(6)
        base = r.inverse_dynamics(q, qd, qdd)
        by_left = r.inverse_dynamics(q, qd, qdd, np.r_[F[:6], zero]) - base
        by_right = r.inverse_dynamics(q, qd, qdd, np.r_[zero, F[6:]]) - base
        others_left = np.setdiff1d(np.arange(r.n_dof), left)
        others_right = np.setdiff1d(np.arange(r.n_dof), right)
        assert np.abs(by_left[others_left]).max() <= 1e-12 * np.abs(by_left).max()
        assert np.abs(by_right[others_right]).max() <= 1e-12 * np.abs(by_right).max()
        assert np.abs(by_left[left]).max() > 1e-3 and np.abs(by_right[right]).max() > 1e-3
        # The wrenches add up, and so do their accelerations.
        both = r.inverse_dynamics(q, qd, qdd, F) - base
        assert _error(both, by_left + by_right) <= TOL
        qdd_left = r.forward_dynamics(q, qd, tau, np.r_[F[:6], zero]) - r.forward_dynamics(q, qd, tau)
        assert np.abs(qdd_left[right]).max() <= 1e-12 * max(1.0, np.abs(qdd_left).max())


def test_one_tool_in_a_list_is_bitwise_the_one_tool():
    """``tool=["tool0"]`` and ``Robot(tool=[Tool])`` build the very Functions of ``tool="tool0"``."""
    one = cm.Robot.from_urdf(UR5, tool="tool0")
    listed = cm.Robot.from_urdf(UR5, tool=["tool0"])
    parts = parse_urdf(UR5, tool="tool0")
    built = cm.Robot(**{**parts, "tool": [parts["tool"]]})
    for name in one.functions.available():
        if name in ("coriolis_matrix", "regressor"):
            continue
        reference = one.functions[name].serialize()
        assert listed.functions[name].serialize() == reference, name
        assert built.functions[name].serialize() == reference, name
    assert listed.tool_names == built.tool_names == ("tool0",) and listed.n_wrench == 6


def test_pickle_and_new_parameters_keep_the_tools(pair):
    r = pair.robot
    q = r.q_home
    F = np.arange(12.0)
    again = pickle.loads(pickle.dumps(r))
    assert again.tool_names == r.tool_names
    np.testing.assert_array_equal(again.inverse_dynamics(q, q, q, F), r.inverse_dynamics(q, q, q, F))
    heavier = r.with_parameters(1.1 * r.inertial_parameters())
    assert heavier.tool_names == r.tool_names and heavier.n_wrench == 12


def _two_arms() -> cm.Robot:
    """A base with two 2-joint arms; a tool at each arm's tip, off the last joint's frame."""
    z, y = np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0])
    joints = [
        Joint("a1", "revolute", -1, transform(p=(0.0, 0.2, 0.1)), z),
        Joint("a2", "revolute", 0, transform(p=(0.4, 0.0, 0.0)), y),
        Joint("b1", "revolute", -1, transform(p=(0.0, -0.2, 0.1)), z),
        Joint("b2", "revolute", 2, transform(p=(0.4, 0.0, 0.0)), y),
    ]
    bodies = [cm.Body(f"link_{j.name}", 1.0, (0.2, 0.0, 0.0), np.diag([0.01, 0.02, 0.02])) for j in joints]
    tools = [Tool("tip_a", 1, transform(p=(0.3, 0.0, 0.05))), Tool("tip_b", 3, transform(p=(0.3, 0.0, 0.0)))]
    return cm.Robot("two_arms", joints, bodies, tool=tools)


def test_export_writes_every_tool():
    robot = _two_arms()
    text = to_urdf(robot)
    again = cm.Robot.from_urdf(text, tool=list(robot.tool_names))
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, qd, qdd, F = (
            rng.uniform(-2, 2, 4),
            rng.uniform(-2, 2, 4),
            rng.uniform(-2, 2, 4),
            rng.uniform(-5, 5, 12),
        )
        assert _error(again.wrench_jacobian(q), robot.wrench_jacobian(q)) <= TOL
        assert _error(again.inverse_dynamics(q, qd, qdd, F), robot.inverse_dynamics(q, qd, qdd, F)) <= TOL
    model = pin.buildModelFromXML(text)
    assert model.existFrame("tip_a") and model.existFrame("tip_b")


@pytest.mark.parametrize(
    "tool, message",
    [
        ([], "tool must name a link or a non-empty sequence"),
        (["left_gripper", "left_gripper"], "tool names the link\\(s\\) 'left_gripper' more than once"),
        (["left_gripper", "no_such_link"], "tool 'no_such_link' is not a link of the URDF"),
        (["left_gripper", 3], "tool 3 is not a link name"),
    ],
)
def test_bad_tools_are_refused_naming_the_argument(tool, message):
    with pytest.raises(ValueError, match=message):
        parse_urdf(BAXTER, tool=tool)
    with pytest.raises(ValueError, match=message):
        cm.Robot.from_urdf(BAXTER, tool=tool)


def test_bad_tool_objects_are_refused_naming_the_argument():
    parts = parse_urdf(UR5, tool="tool0")
    with pytest.raises(ValueError, match="tool must be a casadi_manip Tool or a non-empty sequence"):
        cm.Robot(**{**parts, "tool": []})
    with pytest.raises(ValueError, match="tool: the tools must have distinct names"):
        cm.Robot(**{**parts, "tool": [parts["tool"], Tool("tool0", 2)]})
    with pytest.raises(ValueError, match="tool must be a casadi_manip Tool on a joint"):
        cm.Robot(**{**parts, "tool": [parts["tool"], Tool("far", 6)]})
    with pytest.raises(ValueError, match="tool must be a casadi_manip Tool or a sequence"):
        cm.Robot(**{**parts, "tool": "tool0"})


def test_wrench_and_tool_of_the_wrong_size_name_the_argument(pair):
    r = pair.robot
    q = r.q_home
    expected = r"wrench must have 12 entries \(6 per tool: left_gripper, right_gripper\), got shape \(6,\)"
    for call in (
        lambda: r.inverse_dynamics(q, q, q, np.zeros(6)),
        lambda: r.forward_dynamics(q, q, q, np.zeros(6)),
        lambda: r.state_derivative(cm.interleave(q, q), q, np.zeros(6)),
    ):
        with pytest.raises(ValueError, match=expected):
            call()
    with pytest.raises(ValueError, match=r"wrench must have 12 entries .*got shape \(13,\)"):
        r.inverse_dynamics(q, q, q, np.zeros(13))
    with pytest.raises(ValueError, match="wrench must be finite"):
        r.inverse_dynamics(q, q, q, np.r_[np.zeros(11), np.nan])
    with pytest.raises(ValueError, match=r"wrench must have 12 entries \(6 per tool"):
        r.linearize(cm.interleave(q, q), q, np.zeros(6))
    with pytest.raises(ValueError, match="tool 'head' is not a tool of this robot"):
        r.tool_transform(q, tool="head")
    with pytest.raises(ValueError, match="tool 2 is not a tool index of this robot: it has 2 tool"):
        r.tool_transform(q, tool=2)
    with pytest.raises(ValueError, match="tool must be"):
        r.tool_transform(q, tool=-1)
