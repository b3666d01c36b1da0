"""URDF import and export (casadi_manip.model.urdf) against Pinocchio's and MuJoCo's URDF readers.

No dynamics of our own: the parser's joints, placements and merged inertias are
compared with ``pinocchio.buildModelFromXML`` of the same file, the exporter's text is
read back by Pinocchio, MuJoCo and :func:`parse_urdf`.  The dynamics of a parsed
``Robot`` are in ``test_robot_pinocchio.py``.
"""

from __future__ import annotations

import math
import types
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from casadi_manip.model.tree import Body, InertiaWarning, Joint, Tool, transform
from casadi_manip.model.urdf import (
    NAMESPACE,
    PLACEHOLDER_LIMIT,
    parse_urdf,
    regularize_inertia,
    to_urdf,
    urdf_armature,
    urdf_coordinate_scale,
    urdf_joint_names,
)

from ..reference.robots import TREE_JOINTS, tree_urdf

pin = pytest.importorskip("pinocchio")

DATA = Path(__file__).parents[1] / "data" / "robots"
TOL = 1e-12
SOURCES = ("ur5", "double_pendulum", "tree0", "tree1", "tree2")


def _xml(which: str) -> str:
    if which.startswith("tree"):
        return tree_urdf(int(which[4:]))
    return (DATA / {"ur5": "ur5_robot.urdf", "double_pendulum": "double_pendulum.urdf"}[which]).read_text()


@pytest.fixture(scope="module", params=SOURCES)
def case(request):
    xml = _xml(request.param)
    return request.param, xml, parse_urdf(xml), pin.buildModelFromXML(xml)


def _robot(parts: dict):
    """A ``Robot`` of the parts once casadi_manip.model.robot exists, a plain namespace
    with the same attributes until then (``to_urdf`` reads only those)."""
    try:
        from casadi_manip.model.robot import Robot
    except ModuleNotFoundError as err:
        if err.name != "casadi_manip.model.robot":
            raise
        return types.SimpleNamespace(gravity=(0.0, 0.0, -9.81), **parts)
    return Robot(**parts)


def _urdf(body: str, name: str = "t") -> str:
    return f'<robot name="{name}" xmlns:casadi_manip="{NAMESPACE}">{body}</robot>'


def _link(name: str, mass: float = 1.0, inertia=(0.01, 0.0, 0.0, 0.02, 0.0, 0.02), extra: str = "") -> str:
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    attrs = " ".join(f'{k}="{v!r}"' for k, v in zip(keys, inertia, strict=False))
    return (
        f'<link name="{name}"><inertial><origin xyz="0.1 0.0 0.0" {extra}/><mass value="{mass!r}"/>'
        f"<inertia {attrs}/></inertial></link>"
    )


def _joint(name: str, parent: str, child: str, kind: str = "revolute", inner: str = "") -> str:
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>{inner}</joint>'
    )


_ARM = _urdf('<link name="base"/>' + _joint("j", "base", "a") + _link("a"))


# ------------------------------------------------------------------ against Pinocchio
def test_joint_order_and_names(case):
    """Depth first, children by joint name, continuous/prismatic/revolute kept, fixed ones gone."""
    which, _, parts, model = case
    names = [j.name for j in parts["joints"]]
    assert names == list(model.names)[1:]
    assert [j.parent for j in parts["joints"]] == [p - 1 for p in list(model.parents)[1:]]
    assert len(parts["bodies"]) == len(parts["joints"])
    child_links = {}  # joint index -> the first body frame on it: the joint's child link
    for frame in model.frames:
        if frame.type == pin.FrameType.BODY:
            child_links.setdefault(frame.parentJoint, frame.name)
    assert [b.name for b in parts["bodies"]] == [child_links[i] for i in range(1, model.njoints)]
    np.testing.assert_array_equal(parts["base"], np.eye(4))
    if which.startswith("tree"):
        assert tuple(names) == TREE_JOINTS  # not the file order (shuffled) nor the order of definition
        kinds = {j.name: j.kind for j in parts["joints"]}
        assert kinds["m02"] == kinds["b04"] == "prismatic" and kinds["m05"] == kinds["b03"] == "revolute"


def test_tree_generator_is_deterministic():
    text = tree_urdf(3)
    assert text == tree_urdf(3) != tree_urdf(4)
    root = ET.fromstring(text)
    assert len(root.findall("joint")) == 16 and len(root.findall("link")) == 17
    assert sum(j.get("type") != "fixed" for j in root.findall("joint")) == len(TREE_JOINTS) == 12


def test_joint_placements(case):
    """``Joint.origin`` is Pinocchio's ``jointPlacements`` (fixed placements composed in)."""
    _, _, parts, model = case
    for i, joint in enumerate(parts["joints"], start=1):
        np.testing.assert_allclose(
            joint.origin, model.jointPlacements[i].homogeneous, rtol=0, atol=TOL, err_msg=joint.name
        )


def test_joint_axes_and_kinds(case):
    """The unit axis of each joint is the one of Pinocchio's joint model (its motion subspace)."""
    _, _, parts, model = case
    data = model.createData()
    q = pin.neutral(model)
    pin.computeJointJacobians(model, data, q)
    for i, joint in enumerate(parts["joints"], start=1):
        S = model.joints[i].shortname()
        assert (S.startswith("JointModelP")) == (joint.kind == "prismatic"), (S, joint.kind)
        J = pin.getJointJacobian(model, data, i, pin.ReferenceFrame.LOCAL)[:, model.joints[i].idx_v]
        motion = J[:3] if joint.kind == "prismatic" else J[3:]
        np.testing.assert_allclose(motion, joint.axis, rtol=0, atol=TOL, err_msg=joint.name)
        if model.nqs[i] == 2:  # a continuous joint: (cos, sin) in Pinocchio
            assert joint.lower == -math.inf and joint.upper == math.inf


def test_body_inertias(case):
    """``Body.parameters()`` is Pinocchio's ``inertias[i].toDynamicParameters()`` (fixed links merged)."""
    _, _, parts, model = case
    for i, body in enumerate(parts["bodies"], start=1):
        np.testing.assert_allclose(
            body.parameters(), model.inertias[i].toDynamicParameters(), rtol=0, atol=TOL, err_msg=body.name
        )


def test_tool_at_every_link(case):
    """``tool=<link>`` is Pinocchio's frame of that link: its joint and placement, also for merged links."""
    _, xml, _, model = case
    for frame in model.frames:
        if frame.type != pin.FrameType.BODY:
            continue
        tool = parse_urdf(xml, tool=frame.name)["tool"]
        assert (tool.name, tool.joint) == (frame.name, frame.parentJoint - 1)
        np.testing.assert_allclose(tool.placement, frame.placement.homogeneous, rtol=0, atol=TOL)


@pytest.mark.parametrize(
    ("which", "tool", "joint"),
    [
        ("ur5", "tool0", "wrist_3_joint"),
        ("double_pendulum", "link2", "joint2"),
        ("tree0", "m_tool_link", "m07"),
    ],
)
def test_default_tool_is_last_link(which, tool, joint):
    parts = parse_urdf(_xml(which))
    assert parts["tool"].name == tool
    assert parts["joints"][parts["tool"].joint].name == joint


def test_ur5_limits_are_pinocchio_s():
    model = pin.buildModelFromUrdf(str(DATA / "ur5_robot.urdf"))
    parts = parse_urdf(DATA / "ur5_robot.urdf")
    for attr, limit in [
        ("lower", model.lowerPositionLimit),
        ("upper", model.upperPositionLimit),
        ("velocity", model.velocityLimit),
        ("effort", model.effortLimit),
    ]:
        np.testing.assert_array_equal([getattr(j, attr) for j in parts["joints"]], limit, err_msg=attr)


def test_zero_limits_mean_not_set():
    """The SolidWorks exporter's ``lower=upper=effort=velocity=0`` (Pinocchio keeps the zeros)."""
    for joint in parse_urdf(DATA / "double_pendulum.urdf")["joints"]:
        assert (joint.lower, joint.upper, joint.velocity, joint.effort) == (
            -math.inf,
            math.inf,
            math.inf,
            math.inf,
        )


@pytest.mark.parametrize(
    ("limit", "expected"),
    [
        ('<limit lower="0" upper="0" effort="3" velocity="0"/>', (-math.inf, math.inf, math.inf, 3.0)),
        ('<limit effort="3" velocity="2"/>', (-math.inf, math.inf, 2.0, 3.0)),  # lower, upper default to 0
        ('<limit lower="0.5" upper="0.5" effort="3" velocity="2"/>', (0.5, 0.5, 2.0, 3.0)),  # a locked joint
        ('<limit lower="0" upper="1.5" effort="3" velocity="2"/>', (0.0, 1.5, 2.0, 3.0)),
        ("", (-math.inf, math.inf, math.inf, math.inf)),
    ],
)
def test_limit_rules(limit, expected):
    (joint,) = parse_urdf(
        _urdf('<link name="base"/>' + _joint("j", "base", "a", "prismatic", limit) + _link("a"))
    )["joints"]
    assert (joint.lower, joint.upper, joint.velocity, joint.effort) == expected


def test_continuous_joint_has_infinite_limits():
    inner = '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="7.5" velocity="2"/>'
    (joint,) = parse_urdf(
        _urdf('<link name="base"/>' + _joint("spin", "base", "a", "continuous", inner) + _link("a"))
    )["joints"]
    assert (joint.kind, joint.lower, joint.upper) == ("revolute", -math.inf, math.inf)
    assert (joint.effort, joint.velocity) == (7.5, 2.0)
    (joint,) = parse_urdf(
        _urdf('<link name="base"/>' + _joint("spin", "base", "a", "continuous") + _link("a"))
    )["joints"]
    assert (joint.lower, joint.upper, joint.effort, joint.velocity) == (
        -math.inf,
        math.inf,
        math.inf,
        math.inf,
    )


def test_axis_default_and_normalization():
    (joint,) = parse_urdf(_ARM)["joints"]
    np.testing.assert_array_equal(joint.axis, [1.0, 0.0, 0.0])
    (joint,) = parse_urdf(
        _urdf('<link name="base"/>' + _joint("j", "base", "a", inner='<axis xyz="0 3 4"/>') + _link("a"))
    )["joints"]
    np.testing.assert_allclose(joint.axis, [0.0, 0.6, 0.8], rtol=0, atol=1e-16)


def test_inertial_rpy_rotates_the_tensor():
    rpy = (0.3, -1.1, 2.5)
    xml = _urdf(
        '<link name="base"/>'
        + _joint("j", "base", "a", "continuous")
        + _link("a", 2.0, (0.01, 0.001, -0.002, 0.02, 0.003, 0.025), extra='rpy="{} {} {}"'.format(*rpy))
    )
    (body,) = parse_urdf(xml)["bodies"]
    R = pin.rpy.rpyToMatrix(*rpy)
    I = np.array([[0.01, 0.001, -0.002], [0.001, 0.02, 0.003], [-0.002, 0.003, 0.025]])
    np.testing.assert_allclose(body.inertia, R @ I @ R.T, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(body.com, [0.1, 0.0, 0.0])
    np.testing.assert_allclose(
        body.parameters(), pin.buildModelFromXML(xml).inertias[1].toDynamicParameters(), rtol=0, atol=1e-15
    )


def test_sources_path_string_and_xml(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(_ARM)
    for source in (path, str(path), "\n  " + _ARM):
        parts = parse_urdf(source)
        assert parts["name"] == "t" and [j.name for j in parts["joints"]] == ["j"]


def test_massless_links_and_armature():
    """A link without ``<inertial>`` is a massless body; ``<casadi_manip:armature>`` is read."""
    inner = '<axis xyz="0 0 1"/><casadi_manip:armature value="0.25"/>'
    parts = parse_urdf(
        _urdf('<link name="base"/>' + _joint("j", "base", "a", inner=inner) + '<link name="a"/>')
    )
    (body,) = parts["bodies"]
    assert body.mass == 0.0 and not body.inertia.any() and not body.com.any()
    assert parts["joints"][0].armature == 0.25


def test_mimic_is_ignored():
    xml = _urdf(
        '<link name="base"/>'
        + _joint("j1", "base", "a")
        + _link("a")
        + _joint("j2", "a", "b", inner='<mimic joint="j1" multiplier="-1"/>')
        + _link("b")
    )
    assert [j.name for j in parse_urdf(xml)["joints"]] == ["j1", "j2"]


# ------------------------------------------------------------------------ bad input
_SPD = (0.01, 0.0, 0.0, 0.02, 0.0, 0.02)
BAD = {
    "unknown type": (
        _urdf('<link name="base"/>' + _joint("ball", "base", "a", "spherical") + _link("a")),
        "joint 'ball' has unknown type 'spherical'",
    ),
    "missing type": (
        _urdf('<link name="base"/>' + _joint("j", "base", "a", "") + _link("a")),
        "joint 'j' has unknown type",
    ),
    "two parents": (
        _urdf(
            '<link name="base"/>'
            + _link("a")
            + _link("b")
            + _joint("j1", "base", "a")
            + _joint("j2", "base", "b")
            + _joint("j3", "a", "b")
        ),
        "link 'b' has two parent joints, 'j2' and 'j3'",
    ),
    "loop off the root": (
        _urdf(
            '<link name="base"/>'
            + _link("a")
            + _link("b")
            + _link("c")
            + _joint("j0", "base", "c")
            + _joint("j1", "a", "b")
            + _joint("j2", "b", "a")
        ),
        "closed loop through links 'a', 'b'",
    ),
    "loop without root": (
        _urdf(_link("a") + _link("b") + _joint("j1", "a", "b") + _joint("j2", "b", "a")),
        "closed loop: every link has a parent joint",
    ),
    "joint to itself": (
        _urdf('<link name="base"/>' + _joint("j", "base", "base")),
        "joint 'j' connects link 'base' to itself",
    ),
    "missing link": (
        _urdf('<link name="base"/>' + _joint("j", "base", "ghost")),
        "joint 'j': its child link 'ghost' does not exist",
    ),
    "no parent element": (
        _urdf('<link name="base"/><link name="a"/><joint name="j" type="fixed"><child link="a"/></joint>'),
        "joint 'j' has no <parent",
    ),
    "several roots": (
        _urdf('<link name="base"/><link name="spare"/>' + _joint("j", "base", "a") + _link("a")),
        "several root links 'base', 'spare'",
    ),
    "link twice": (
        _urdf('<link name="base"/>' + _link("a") + _link("a") + _joint("j", "base", "a")),
        "link 'a' is defined twice",
    ),
    "joint twice": (
        _urdf(
            '<link name="base"/>' + _link("a") + _link("b") + _joint("j", "base", "a") + _joint("j", "a", "b")
        ),
        "joint 'j' is defined twice",
    ),
    "malformed": ('<robot name="t"><link name="base"></robot>', "malformed URDF XML"),
    "not a robot": ('<sdf version="1.6"/>', "root element is <robot>, got <sdf>"),
    "no movable joint": (
        _urdf('<link name="base"/>' + _joint("weld", "base", "a", "fixed") + _link("a"), "bolt"),
        "URDF robot 'bolt' has no movable joint",
    ),
    "negative mass": (
        _urdf('<link name="base"/>' + _joint("j", "base", "heavy") + _link("heavy", -1.0)),
        "link 'heavy': the mass must be finite and non-negative",
    ),
    "NaN origin": (
        _urdf('<link name="base"/>' + _joint("j", "base", "a", inner='<origin xyz="nan 0 0"/>') + _link("a")),
        "joint 'j': origin xyz: 'nan' is not a finite decimal number",
    ),
    "infinite axis": (
        _urdf('<link name="base"/>' + _joint("j", "base", "a", inner='<axis xyz="0 0 1e999"/>') + _link("a")),
        "joint 'j': axis must be finite",
    ),
    "garbage mass": (
        _urdf(
            '<link name="base"/>'
            + _joint("j", "base", "a")
            + '<link name="a"><inertial><mass value="heavy"/><inertia ixx="1" ixy="0" ixz="0" '
            'iyy="1" iyz="0" izz="1"/></inertial></link>'
        ),
        "link 'a': mass: value: 'heavy' is not a finite decimal number",
    ),
    "short rpy": (
        _urdf('<link name="base"/>' + _joint("j", "base", "a", inner='<origin rpy="0 1"/>') + _link("a")),
        "joint 'j': origin rpy must have 3 number",
    ),
    "zero axis": (
        _urdf('<link name="base"/>' + _joint("j", "base", "a", inner='<axis xyz="0 0 0"/>') + _link("a")),
        "joint 'j': the axis must not be zero",
    ),
    "missing inertia": (
        _urdf(
            '<link name="base"/>'
            + _joint("j", "base", "a")
            + '<link name="a"><inertial><mass value="1"/></inertial></link>'
        ),
        "link 'a': <inertial> needs a <mass> and an <inertia>",
    ),
    "lower above upper": (
        _urdf(
            '<link name="base"/>'
            + _joint("j", "base", "a", inner='<limit lower="1" upper="-1" effort="1" velocity="1"/>')
            + _link("a")
        ),
        "joint 'j': lower limit 1.0 is above the upper limit -1.0",
    ),
    "negative effort": (
        _urdf(
            '<link name="base"/>'
            + _joint("j", "base", "a", inner='<limit lower="-1" upper="1" effort="-1" velocity="1"/>')
            + _link("a")
        ),
        "joint 'j': the effort limit must not be negative",
    ),
    "negative armature": (
        _urdf(
            '<link name="base"/>'
            + _joint("j", "base", "a", inner='<casadi_manip:armature value="-0.1"/>')
            + _link("a")
        ),
        "joint 'j': armature must be finite and non-neg",
    ),
}


@pytest.mark.parametrize("name", list(BAD))
def test_bad_urdf_is_a_value_error_naming_it(name):
    xml, message = BAD[name]
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        parse_urdf(xml)


def test_bad_sources(tmp_path):
    with pytest.raises(ValueError, match="URDF file '.*nowhere.urdf' does not exist"):
        parse_urdf(tmp_path / "nowhere.urdf")
    with pytest.raises(ValueError, match="URDF file 'nowhere.urdf' does not exist"):
        parse_urdf("nowhere.urdf")
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='t'><link name='a'>")
    with pytest.raises(ValueError, match="malformed URDF XML in '.*bad.urdf'"):
        parse_urdf(bad)
    with pytest.raises(ValueError, match="source must be a path"):
        parse_urdf(3)


def test_tool_must_be_a_link():
    with pytest.raises(ValueError, match="tool 'hand' is not a link of the URDF"):
        parse_urdf(_ARM, tool="hand")
    with pytest.raises(ValueError, match="tool 'j' is not a link"):
        parse_urdf(_ARM, tool="j")  # a joint's name


def test_ignored_elements_do_not_matter():
    """The UR5's ``<transmission>`` elements hold ``<joint name=...>`` children; geometry is ignored."""
    parts = parse_urdf(DATA / "ur5_robot.urdf")
    assert len(parts["joints"]) == 6
    root = ET.parse(DATA / "ur5_robot.urdf").getroot()
    assert len(list(root.iter("joint"))) > len(root.findall("joint"))


# -------------------------------------------------------------------------- export
@pytest.fixture(scope="module")
def exported(case):
    robot = _robot(case[2])
    return robot, to_urdf(robot)


def test_export_loads_in_pinocchio(case, exported):
    """Pinocchio reads the same joints, placements, inertias and tool frame from ``to_urdf``."""
    _, _, parts, model = case
    robot, text = exported
    again = pin.buildModelFromXML(text)
    assert list(again.names) == list(model.names)
    assert again.nq == again.nv == len(parts["joints"])  # continuous joints are written as revolute
    assert urdf_joint_names(robot) == list(model.names)[1:]
    for i in range(1, model.njoints):
        np.testing.assert_allclose(
            again.jointPlacements[i].homogeneous, model.jointPlacements[i].homogeneous, rtol=0, atol=TOL
        )
        np.testing.assert_allclose(
            again.inertias[i].toDynamicParameters(), model.inertias[i].toDynamicParameters(), rtol=0, atol=TOL
        )
    tool = parts["tool"]
    ours, theirs = again.frames[again.getFrameId(tool.name)], model.frames[model.getFrameId(tool.name)]
    assert ours.parentJoint == theirs.parentJoint
    np.testing.assert_allclose(ours.placement.homogeneous, theirs.placement.homogeneous, rtol=0, atol=TOL)


def test_export_round_trip(case, exported):
    """``parse_urdf(to_urdf(robot))``: the same joints and bodies (infinite limits come back as placeholders)."""
    _, _, parts, _ = case
    _, text = exported
    again = parse_urdf(text)
    assert again["name"] == parts["name"]
    for a, b in zip(parts["joints"], again["joints"], strict=True):
        assert (a.name, a.kind, a.parent, a.scale, a.armature) == (
            b.name,
            b.kind,
            b.parent,
            b.scale,
            b.armature,
        )
        np.testing.assert_allclose(b.origin, a.origin, rtol=0, atol=TOL)
        np.testing.assert_allclose(b.axis, a.axis, rtol=0, atol=1e-15)
        for attr, placeholder in [
            ("lower", -PLACEHOLDER_LIMIT),
            ("upper", PLACEHOLDER_LIMIT),
            ("velocity", PLACEHOLDER_LIMIT),
            ("effort", PLACEHOLDER_LIMIT),
        ]:
            value = getattr(a, attr)
            assert getattr(b, attr) == (value if math.isfinite(value) else placeholder), (a.name, attr)
    for a, b in zip(parts["bodies"], again["bodies"], strict=True):
        assert a.name == b.name
        np.testing.assert_allclose(b.parameters(), a.parameters(), rtol=0, atol=TOL)
    assert (again["tool"].name, again["tool"].joint) == (parts["tool"].name, parts["tool"].joint)
    np.testing.assert_allclose(again["tool"].placement, parts["tool"].placement, rtol=0, atol=TOL)


def _two_joint_parts(scale: float = 1.0, armature: float = 0.0) -> dict:
    """A prismatic joint carrying a point mass (like the paper's chassis) and a revolute one
    carrying a rod (zero moment about its own axis z), the tool at the rod's tip."""
    joints = (
        Joint(
            "slide",
            "prismatic",
            -1,
            np.eye(4),
            (1.0, 0.0, 0.0),
            -2.0,
            3.0,
            velocity=1.5,
            effort=40.0,
            scale=scale,
            armature=armature,
        ),
        Joint("swing", "revolute", 0, transform(p=(0.0, 0.0, 0.3)), (0.0, 1.0, 0.0)),
    )
    bodies = (
        Body("cart", 5.0, (0.0, 0.0, 0.1)),
        Body("rod", 0.5, (0.0, 0.0, 0.2), np.diag([1e-3, 1e-3, 0.0])),
    )
    return {
        "name": "cart_pole",
        "joints": joints,
        "bodies": bodies,
        "tool": Tool("tip", 1, transform(p=(0.0, 0.0, 0.4))),
        "base": np.eye(4),
    }


def test_export_scaled_joint_and_armature():
    """A joint with ``scale = s`` is written in ``x = s q``: limits ``s *``, velocity ``|s| *``,
    effort ``/ |s|``, armature ``/ s^2``; the helpers say so in URDF joint order."""
    robot = _robot(_two_joint_parts(scale=-0.5, armature=0.2))
    text = to_urdf(robot)
    slide = parse_urdf(text)["joints"][0]
    assert (slide.lower, slide.upper, slide.velocity, slide.effort) == (-1.5, 1.0, 0.75, 80.0)
    assert slide.armature == pytest.approx(0.8, rel=1e-15) and slide.scale == 1.0
    assert urdf_joint_names(robot) == ["slide", "swing"]
    np.testing.assert_array_equal(urdf_coordinate_scale(robot), [-0.5, 1.0])
    np.testing.assert_allclose(urdf_armature(robot), [0.8, 0.0], rtol=1e-15)
    element = ET.fromstring(text).find("joint").find(f"{{{NAMESPACE}}}armature")
    assert float(element.get("value")) == pytest.approx(0.8, rel=1e-15)
    model = pin.buildModelFromXML(text)
    assert model.getFrameId("tip") < len(model.frames)


def test_export_orders_siblings_like_pinocchio():
    """A robot whose sibling joints are not in name order: the helpers follow Pinocchio's numbering."""
    joints = (
        Joint("zeta", "revolute", -1, np.eye(4), (0.0, 0.0, 1.0)),
        Joint("beta", "revolute", 0, transform(p=(0.1, 0.0, 0.0)), (0.0, 1.0, 0.0), scale=2.0),
        Joint("alpha", "revolute", 0, transform(p=(-0.1, 0.0, 0.0)), (0.0, 1.0, 0.0), armature=0.1),
    )
    bodies = tuple(Body(f"link_{j.name}", 1.0, (0.0, 0.0, 0.1), np.diag([0.01, 0.01, 0.01])) for j in joints)
    robot = types.SimpleNamespace(joints=joints, bodies=bodies, tool=Tool("link_beta", 1), name="fork")
    text = to_urdf(robot)
    assert urdf_joint_names(robot) == list(pin.buildModelFromXML(text).names)[1:] == ["zeta", "alpha", "beta"]
    np.testing.assert_array_equal(urdf_coordinate_scale(robot), [1.0, 1.0, 2.0])
    np.testing.assert_array_equal(urdf_armature(robot), [0.0, 0.1, 0.0])
    assert "link_beta_joint" not in text  # the tool is the body's own frame: no extra link


def test_export_base_placement():
    """``robot.base`` is composed into the joints on the base and into a tool on the base."""
    parts = _two_joint_parts()
    base = transform(pin.rpy.rpyToMatrix(0.1, 0.2, 0.3), (1.0, -2.0, 0.5))
    parts.update(base=base, tool=Tool("mount", -1, transform(p=(0.0, 0.2, 0.0))))
    again = parse_urdf(to_urdf(types.SimpleNamespace(**parts)), tool="mount")
    np.testing.assert_allclose(again["joints"][0].origin, base, rtol=0, atol=TOL)
    np.testing.assert_allclose(again["joints"][1].origin, parts["joints"][1].origin, rtol=0, atol=TOL)
    np.testing.assert_allclose(again["tool"].placement, base @ transform(p=(0.0, 0.2, 0.0)), rtol=0, atol=TOL)
    assert again["tool"].joint == -1


def test_export_rejects():
    with pytest.raises(ValueError, match="Robot or MobileManipulator"):
        to_urdf("robot")
    with pytest.raises(ValueError, match="'consistent'.*model is 'paper'"):
        to_urdf(types.SimpleNamespace(robot=None, model="paper"))
    with pytest.raises(ValueError, match="regularize must be None or a positive number"):
        to_urdf(types.SimpleNamespace(**_two_joint_parts()), regularize=-1e-6)
    parts = _two_joint_parts()
    parts["bodies"] = (parts["bodies"][0], Body("cart", 1.0))
    with pytest.raises(ValueError, match="bodies 'cart' appear twice"):
        to_urdf(types.SimpleNamespace(**parts))
    parts = _two_joint_parts()
    parts["tool"] = Tool("cart", 1)
    with pytest.raises(ValueError, match="the tool 'cart' is named like a body"):
        to_urdf(types.SimpleNamespace(**parts))


def test_export_of_a_manipulator_uses_its_robot():
    """Anything with a ``.robot`` (the MobileManipulator) is written through it."""
    parts = _two_joint_parts()
    holder = types.SimpleNamespace(robot=types.SimpleNamespace(**parts), model="consistent")
    assert to_urdf(holder) == to_urdf(holder.robot)
    assert urdf_joint_names(holder) == ["slide", "swing"]


# ------------------------------------------------------------------------ MuJoCo
@pytest.fixture(scope="module")
def mujoco():
    return pytest.importorskip("mujoco")


def test_regularize_inertia_is_as_documented():
    np.testing.assert_allclose(
        regularize_inertia(np.diag([0.0, 0.0, 1e-3]), 1e-6),
        np.diag([5.005e-4, 5.005e-4, 1e-3]),
        rtol=1e-15,
        atol=0,
    )
    np.testing.assert_array_equal(
        regularize_inertia(np.diag([1e-3, 1e-3, 0.0]), 1e-6), np.diag([1e-3, 1e-3, 1e-6])
    )
    # step 1 gives (1e-6, 6e-4, 1e-3); raising the smallest alone to 4.01e-4 is enough
    np.testing.assert_allclose(
        regularize_inertia(np.diag([0.0, 6e-4, 1e-3]), 1e-6),
        np.diag([4.01e-4, 6e-4, 1e-3]),
        rtol=1e-12,
        atol=0,
    )
    # step 1 gives (1e-6, 2e-4, 1e-3); the smallest reaches the middle one, then both rise to 5.005e-4
    np.testing.assert_allclose(
        regularize_inertia(np.diag([0.0, 2e-4, 1e-3]), 1e-6),
        np.diag([5.005e-4, 5.005e-4, 1e-3]),
        rtol=1e-12,
        atol=0,
    )
    rng = np.random.default_rng(5)
    for _ in range(200):
        R = pin.rpy.rpyToMatrix(*rng.uniform(-3, 3, 3))
        moments = rng.uniform(0, 1e-2, 3) * (rng.uniform(size=3) < 0.7)
        I = R @ np.diag(moments) @ R.T
        eps = 10.0 ** rng.uniform(-8, -3)
        out = np.linalg.eigvalsh(regularize_inertia(I, eps))
        assert out.min() >= eps * (1 - 1e-9) and out[0] + out[1] >= out[2] + eps * (1 - 1e-6)
        assert np.all(out >= np.sort(moments) - 1e-15)  # only raised
    good = np.diag([0.02, 0.03, 0.04])
    assert regularize_inertia(good, 1e-6) is not good
    np.testing.assert_array_equal(regularize_inertia(good, 1e-6), good)


def test_mujoco_needs_the_paper_s_inertia_regularized(mujoco):
    """The paper's link inertia ``diag(0, 0, I)`` (no rigid body has it, but its joint turns
    it about z only) is refused by MuJoCo; ``regularize=1e-6`` writes ``diag(5.005e-4, 5.005e-4, 1e-3)``."""
    parts = {
        "name": "yaw",
        "joints": (Joint("joint1", "revolute", -1, np.eye(4), (0.0, 0.0, 1.0)),),
        "bodies": (Body("link1", 0.3, (0.0, 0.0, 0.05), np.diag([0.0, 0.0, 1e-3])),),
        "tool": Tool("link1", 0),
        "base": np.eye(4),
    }
    robot = _robot(parts)
    with pytest.raises(ValueError, match="inertia must have positive eigenvalues"):
        mujoco.MjModel.from_xml_string(to_urdf(robot))
    with pytest.warns(InertiaWarning, match="link 'link1'.*triangle inequality"):
        parse_urdf(to_urdf(robot))  # parse_urdf reads it as it is, as Pinocchio does, and warns
    text = to_urdf(robot, regularize=1e-6)
    model = mujoco.MjModel.from_xml_string(text)
    np.testing.assert_allclose(np.sort(model.body_inertia[-1]), [5.005e-4, 5.005e-4, 1e-3], rtol=1e-12)
    np.testing.assert_allclose(
        parse_urdf(text)["bodies"][0].inertia, np.diag([5.005e-4, 5.005e-4, 1e-3]), rtol=0, atol=1e-18
    )


def test_paper_robot_loads_in_mujoco_regularized(mujoco):
    """The rigid-body model of the paper (``MobileManipulator("consistent").robot``)."""
    import casadi_manip as cm

    robot = cm.MobileManipulator("consistent")
    with pytest.raises(ValueError, match="inertia must have positive eigenvalues"):
        mujoco.MjModel.from_xml_string(to_urdf(robot))
    model = mujoco.MjModel.from_xml_string(to_urdf(robot, regularize=1e-6))
    assert model.nv == robot.n_dof
    assert [
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, i) for i in range(model.njnt)
    ] == urdf_joint_names(robot)


def test_to_urdf_regularize_loads_in_mujoco(mujoco):
    """A point mass and a rod (zero moment about its axis) load in MuJoCo only regularized."""
    robot = _robot(_two_joint_parts())
    with pytest.raises(ValueError, match="inertia must have positive eigenvalues|larger than mjMINVAL"):
        mujoco.MjModel.from_xml_string(to_urdf(robot))
    text = to_urdf(robot, regularize=1e-6)
    assert "regularized with eps = 1e-06" in text
    model = mujoco.MjModel.from_xml_string(text)
    assert model.nv == 2
    np.testing.assert_allclose(
        np.sort(model.body_inertia[1:3], axis=1), [[1e-6, 1e-6, 1e-6], [1e-6, 1e-3, 1e-3]], rtol=1e-9
    )
    np.testing.assert_allclose(model.body_mass[1:3], [5.0, 0.5], rtol=1e-15)


def test_exported_ur5_in_mujoco_has_pinocchio_s_dynamics(mujoco):
    """MuJoCo's mass matrix and bias forces of ``to_urdf(UR5)`` are Pinocchio's of the original file."""
    robot = _robot(parse_urdf(DATA / "ur5_robot.urdf"))
    mj = mujoco.MjModel.from_xml_string(to_urdf(robot))
    mj_data = mujoco.MjData(mj)
    model = pin.buildModelFromUrdf(str(DATA / "ur5_robot.urdf"))
    data = model.createData()
    rng = np.random.default_rng(11)
    M = np.zeros((6, 6))
    for _ in range(20):
        q, v = rng.uniform(-3, 3, 6), rng.uniform(-2, 2, 6)
        mj_data.qpos[:], mj_data.qvel[:] = q, v
        mujoco.mj_forward(mj, mj_data)
        mujoco.mj_fullM(mj, mj_data, M)
        expected = pin.crba(model, data, q)
        np.testing.assert_allclose(M, np.triu(expected) + np.triu(expected, 1).T, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(
            mj_data.qfrc_bias, pin.rnea(model, data, q, v, np.zeros(6)), rtol=1e-10, atol=1e-10
        )


def test_drake_acceleration_limits_survive_export_and_import():  # gh-19
    """``<limit drake:acceleration>`` is read as the joint's acceleration limit and written back (in
    URDF coordinates), so a round trip keeps it; a robot without one writes no Drake namespace."""
    from casadi_manip.model.robot import Robot

    text = (DATA / "ur5_robot.urdf").read_text()
    text = text.replace("<robot ", '<robot xmlns:drake="http://drake.mit.edu" ', 1)
    text = text.replace('velocity="3.15"/>', 'velocity="3.15" drake:acceleration="7.5"/>')
    robot = Robot.from_urdf(text)
    assert robot.acceleration_limit.tolist() == [7.5] * 3 + [math.inf] * 3  # the shoulder and elbow
    again = Robot.from_urdf(robot.to_urdf())
    np.testing.assert_array_equal(again.acceleration_limit, robot.acceleration_limit)
    plain = Robot.from_urdf(DATA / "ur5_robot.urdf")
    assert np.isinf(plain.acceleration_limit).all() and "drake" not in plain.to_urdf()
