"""Joint locking (``parse_urdf(..., lock={joint: value})``, ``Robot.from_urdf(..., lock=...)``):
a locked joint is a fixed joint at its value, as Pinocchio's ``buildReducedModel``.

Against ``pin.buildReducedModel`` of the mimic model (``mimic=True``) at random states: the
Panda with both fingers locked (locking the master locks its mimic), Baxter with its head pan
and its right arm locked (the right gripper's fingers then hang on the base, through seven
locked revolute joints).  Mass matrix, inverse dynamics, the tool frame and its Jacobian, to
``1e-12`` of ``max(1, max |theirs|)``; the refusals, each before anything is built.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from casadi_manip.model.robot import Robot
from casadi_manip.model.urdf import parse_urdf

pin = pytest.importorskip("pinocchio")

DATA = Path(__file__).parents[1] / "data" / "robots"
PANDA, BAXTER = str(DATA / "panda.urdf"), str(DATA / "baxter.urdf")
TOL = 1e-12
GRAVITY = np.array([0.4, -0.3, -9.7])
RIGHT_ARM = ("right_s0", "right_s1", "right_e0", "right_e1", "right_w0", "right_w1", "right_w2")


def _error(ours, theirs) -> float:
    ours, theirs = np.asarray(ours, dtype=float), np.asarray(theirs, dtype=float)
    return float(np.max(np.abs(ours - theirs)) / max(1.0, float(np.max(np.abs(theirs)))))


def _reference(path: str, lock: dict[str, float]):
    """Pinocchio's reduced model: the mimic model with the joints of ``lock`` (a mimic locked
    with its master, at ``multiplier * value + offset``) locked at those values."""
    full = pin.buildModelFromUrdf(path, mimic=True)
    q_ref = pin.neutral(full)
    ids = []
    for name, value in lock.items():
        i = full.getJointId(name)
        ids.append(i)
        q_ref[full.idx_qs[i]] = value
    reduced = pin.buildReducedModel(full, sorted(ids), q_ref)
    reduced.gravity.linear = GRAVITY
    return reduced


CASES = {
    # name: (path, our lock=, Pinocchio's locked joints and values, tool)
    "panda": (
        PANDA,
        {"panda_finger_joint1": 0.013},
        {"panda_finger_joint1": 0.013, "panda_finger_joint2": 0.013},
        "panda_rightfinger",
    ),
    "baxter": (
        BAXTER,
        {"head_pan": 0.7, **dict(zip(RIGHT_ARM, (0.3, -0.8, 1.2, 1.9, -2.1, 0.4, -1.7), strict=True))},
        None,
        "r_gripper_r_finger_tip",
    ),
}


@pytest.fixture(scope="module", params=list(CASES))
def case(request):
    path, lock, theirs, tool = CASES[request.param]
    robot = Robot(**parse_urdf(path, tool=tool, lock=lock), gravity=GRAVITY)
    model = _reference(path, lock if theirs is None else theirs)
    return request.param, robot, model, tool


def test_locked_joints_agree_with_build_reduced_model(case):
    which, robot, model, tool = case
    data, frame = model.createData(), model.getFrameId(tool)
    assert robot.n_dof == model.nv == model.nq
    assert list(robot.joint_names) == [model.names[i] for i in range(1, model.njoints) if model.nvs[i] > 0]
    rng = np.random.default_rng(11)
    errors: dict[str, float] = {}

    def check(what, ours, theirs):
        err = _error(ours, theirs)
        errors[what] = max(errors.get(what, 0.0), err)
        assert err <= TOL, f"{which}: {what}: {err:.3g}"

    for _ in range(25):
        q = robot.random_configuration(rng)
        qd, qdd, F = rng.uniform(-2, 2, robot.n_dof), rng.uniform(-5, 5, robot.n_dof), rng.uniform(-4, 4, 6)
        D = pin.crba(model, data, q)
        check("mass matrix (crba)", robot.mass_matrix(q), np.triu(D) + np.triu(D, 1).T)
        rnea = pin.rnea(model, data, q, qd, qdd)
        check("inverse dynamics (rnea)", robot.inverse_dynamics(q, qd, qdd), rnea)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        J = pin.getFrameJacobian(model, data, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        check("tool position", robot.tool_position(q), data.oMf[frame].translation)
        check("tool transform", robot.tool_transform(q), data.oMf[frame].homogeneous)
        check("tool Jacobian", robot.wrench_jacobian(q), J)
        check("inverse dynamics + J^T F", robot.inverse_dynamics(q, qd, qdd, F), rnea + J.T @ F)
    print(which, {k: f"{v:.1e}" for k, v in errors.items()})


def test_locking_the_master_locks_its_mimic():
    """Locking ``panda_finger_joint1`` locks ``panda_finger_joint2`` (its mimic) at the same value;
    locking both at that value is the same robot."""
    one = parse_urdf(PANDA, lock={"panda_finger_joint1": 0.02})
    both = parse_urdf(PANDA, lock={"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02})
    assert [j.name for j in one["joints"]] == [f"panda_joint{i}" for i in range(1, 8)]
    assert all(j.mimic is None for j in one["joints"])
    np.testing.assert_array_equal(one["bodies"][-1].parameters(), both["bodies"][-1].parameters())
    # The fingers' masses are merged into the last arm body, at their locked places.
    free = parse_urdf(PANDA)
    assert one["bodies"][-1].mass == pytest.approx(sum(b.mass for b in free["bodies"][6:]), rel=1e-15)
    robot = Robot.from_urdf(PANDA, lock={"panda_finger_joint1": 0.02})
    assert robot.n_dof == 7 and robot.n_params == 70


def test_a_continuous_joint_locks_at_any_angle():
    """Kinova's continuous joints have no limits: any finite angle locks; the robot equals
    Pinocchio's reduced model there too (``q`` of a continuous joint is ``(cos, sin)``)."""
    path = str(DATA / "kinova.urdf")
    full = pin.buildModelFromUrdf(path)
    continuous = [full.names[i] for i in range(1, full.njoints) if full.nqs[i] == 2]
    name, angle = continuous[0], 7.5
    q_ref = pin.neutral(full)
    k = full.idx_qs[full.getJointId(name)]
    q_ref[k : k + 2] = math.cos(angle), math.sin(angle)
    model = pin.buildReducedModel(full, [full.getJointId(name)], q_ref)
    data = model.createData()
    robot = Robot.from_urdf(path, lock={name: angle})
    assert name not in robot.joint_names and robot.n_dof == model.nv
    rng = np.random.default_rng(12)
    for _ in range(10):
        q = robot.random_configuration(rng)
        qp = np.zeros(model.nq)
        for i in range(1, model.njoints):
            j, v, nq = model.idx_qs[i], model.idx_vs[i], model.nqs[i]
            qp[j : j + nq] = (math.cos(q[v]), math.sin(q[v])) if nq == 2 else q[v]
        D = pin.crba(model, data, qp)
        assert _error(robot.mass_matrix(q), np.triu(D) + np.triu(D, 1).T) <= TOL


@pytest.mark.parametrize(
    "lock,message",
    [
        (
            {"nowhere": 0.0},
            "lock: 'nowhere' is not a joint of the URDF; its movable joints are 'panda_joint1', ",
        ),
        ({"panda_joint8": 0.0}, "lock: 'panda_joint8' is a fixed joint of the URDF; its movable joints are"),
        ({"panda_joint1": math.nan}, "lock: the value of joint 'panda_joint1' must be finite"),
        ({"panda_joint1": math.inf}, "lock: the value of joint 'panda_joint1' must be finite"),
        ({"panda_joint1": True}, "lock: the value of joint 'panda_joint1' must be a real number"),
        ({"panda_joint1": "0.1"}, "lock: the value of joint 'panda_joint1' must be a real number"),
        (
            {"panda_finger_joint1": 0.05},
            "lock: joint 'panda_finger_joint1' at 0.05 is outside its limits [0.0, 0.04]",
        ),
        ({"panda_joint4": 0.5}, "lock: joint 'panda_joint4' at 0.5 is outside its limits [-3.0718, -0.0698]"),
        (
            {"panda_finger_joint2": 0.01},
            "lock: joint 'panda_finger_joint2' mimics 'panda_finger_joint1': lock its master 'panda_finger_joint1'",
        ),
        (
            {"panda_finger_joint1": 0.01, "panda_finger_joint2": 0.02},
            "lock: joint 'panda_finger_joint2' mimics 'panda_finger_joint1', locked at 0.01, which puts it at 0.01",
        ),
        (
            {
                **{f"panda_joint{i}": 0.0 for i in (1, 2, 3, 5, 6, 7)},
                "panda_joint4": -1.0,
                "panda_finger_joint1": 0.0,
            },
            "lock: every movable joint of the URDF",
        ),
        ({1: 0.0}, "lock: a joint name must be a non-empty string, got 1"),
        ([("panda_joint1", 0.0)], "lock: must be a mapping of joint names to values"),
    ],
)
def test_bad_lock_is_refused_before_anything_is_built(lock, message, monkeypatch):
    def never(self):
        raise AssertionError("the robot was built")

    monkeypatch.setattr(Robot, "_build", never)
    with pytest.raises(ValueError) as err:
        Robot.from_urdf(PANDA, lock=lock)
    assert message in str(err.value)


def test_a_mimic_locked_outside_its_own_limits_is_refused():
    link = (
        '<link name="{}"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" '
        'iyz="0"/></inertial></link>'
    )
    joint = (
        '<joint name="{}" type="prismatic"><parent link="{}"/><child link="{}"/><axis xyz="1 0 0"/>'
        '<limit lower="0" upper="1" effort="1" velocity="1"/>{}</joint>'
    )
    urdf = (
        '<robot name="t">'
        + "".join(link.format(n) for n in ("base", "a", "b", "c"))
        + joint.format("master", "base", "a", "")
        + joint.format("follower", "a", "b", '<mimic joint="master" multiplier="2" offset="-0.1"/>')
        + joint.format("free", "b", "c", "")
        + "</robot>"
    )
    parts = parse_urdf(urdf, lock={"master": 0.5})
    assert [j.name for j in parts["joints"]] == ["free"]
    # follower = 2 * 0.5 - 0.1 = 0.9: the body of "b" sits at 0.5 + 0.9 along x.
    assert parts["joints"][0].origin[0, 3] == pytest.approx(1.4, abs=1e-15)
    with pytest.raises(
        ValueError, match=r"lock: joint 'follower' at 1\.5 \(it mimics 'master', locked at 0\.8\) is "
    ):
        parse_urdf(urdf, lock={"master": 0.8})
