"""xacro sources: expanded with the ``xacro`` package (PyPI) when it is installed, refused with
a message saying how to expand them when it is not."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from casadi_manip.model.robot import Robot
from casadi_manip.model.urdf import parse_urdf

DATA = Path(__file__).parents[1] / "data" / "robots"

XACRO = """<?xml version="1.0"?>
<robot name="arm" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:property name="reach" value="0.4"/>
  <xacro:macro name="arm_link" params="name mass">
    <link name="${name}">
      <inertial>
        <origin xyz="${reach / 2} 0 0"/>
        <mass value="${mass}"/>
        <inertia ixx="0.01" iyy="${mass * reach**2 / 12}" izz="${mass * reach**2 / 12}" ixy="0" ixz="0" iyz="0"/>
      </inertial>
    </link>
  </xacro:macro>
  <link name="base"/>
  <xacro:arm_link name="upper" mass="2"/>
  <xacro:arm_link name="fore" mass="1.5"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/> <child link="upper"/> <axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="50" velocity="3"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper"/> <child link="fore"/> <origin xyz="${reach} 0 0"/> <axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="30" velocity="3"/>
  </joint>
</robot>
"""

# The same robot expanded by hand: reach = 0.4, I = m reach^2 / 12.
URDF = """<?xml version="1.0"?>
<robot name="arm">
  <link name="base"/>
  <link name="upper">
    <inertial> <origin xyz="0.2 0 0"/> <mass value="2"/>
      <inertia ixx="0.01" iyy="0.02666666666666667" izz="0.02666666666666667" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <link name="fore">
    <inertial> <origin xyz="0.2 0 0"/> <mass value="1.5"/>
      <inertia ixx="0.01" iyy="0.020000000000000004" izz="0.020000000000000004" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/> <child link="upper"/> <axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="50" velocity="3"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper"/> <child link="fore"/> <origin xyz="0.4 0 0"/> <axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="30" velocity="3"/>
  </joint>
</robot>
"""


def _same(a: dict, b: dict) -> None:
    assert a["name"] == b["name"] and a["tool"].name == b["tool"].name
    assert [j.name for j in a["joints"]] == [j.name for j in b["joints"]]
    for ja, jb in zip(a["joints"], b["joints"], strict=True):
        np.testing.assert_array_equal(ja.origin, jb.origin)
        np.testing.assert_array_equal(ja.axis, jb.axis)
        assert (ja.lower, ja.upper, ja.velocity, ja.effort) == (jb.lower, jb.upper, jb.velocity, jb.effort)
    for ba, bb in zip(a["bodies"], b["bodies"], strict=True):
        assert ba.name == bb.name
        np.testing.assert_allclose(ba.parameters(), bb.parameters(), rtol=1e-15, atol=0)


@pytest.fixture
def xacro_installed():
    return pytest.importorskip("xacro")


@pytest.mark.parametrize("name", ["arm.urdf.xacro", "arm.xacro", "arm.urdf"])
def test_a_xacro_file_is_the_robot_it_expands_to(name, tmp_path, xacro_installed):
    """By its name (``.xacro``), or by its xacro elements whatever its name."""
    path = tmp_path / name
    path.write_text(XACRO)
    expected = parse_urdf(URDF)
    _same(parse_urdf(path), expected)
    _same(parse_urdf(str(path)), expected)
    robot, hand = Robot.from_urdf(path), Robot.from_urdf(URDF)
    q = np.array([0.3, -0.7])
    np.testing.assert_allclose(robot.mass_matrix(q), hand.mass_matrix(q), rtol=1e-14, atol=0)


def test_xacro_text_is_expanded(xacro_installed):
    _same(parse_urdf(XACRO), parse_urdf(URDF))


def test_without_the_xacro_package_a_xacro_file_is_refused(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "xacro", None)  # import xacro raises ImportError
    path = tmp_path / "arm.urdf.xacro"
    path.write_text(XACRO)
    for source, what in [(path, f"file {str(path)!r} is xacro"), (XACRO, "the XML is xacro")]:
        with pytest.raises(ValueError) as err:
            parse_urdf(source)
        message = str(err.value)
        assert what in message and "xacro FILE > FILE.urdf" in message and "pip install xacro" in message
    # A URDF that xacro wrote keeps the xmlns:xacro declaration but no xacro element: plain URDF.
    assert "xmlns:xacro" in (DATA / "panda.urdf").read_text()
    assert len(parse_urdf(DATA / "panda.urdf")["joints"]) == 9


def test_what_xacro_cannot_expand_is_a_value_error(tmp_path, xacro_installed):
    path = tmp_path / "needs_ros.urdf.xacro"
    path.write_text(
        XACRO.replace("</robot>", '<xacro:include filename="$(find arm_description)/x.xacro"/></robot>')
    )
    with pytest.raises(
        ValueError, match=r"xacro could not expand file '.*needs_ros\.urdf\.xacro': .*substitution"
    ):
        parse_urdf(path)
    path.write_text(XACRO.replace('<xacro:arm_link name="fore"', '<xacro:no_such_macro name="fore"'))
    with pytest.raises(
        ValueError, match=r"xacro could not expand .*: unknown macro name: xacro:no_such_macro"
    ):
        parse_urdf(path)
    path.write_text(XACRO[:-20])
    with pytest.raises(ValueError, match=r"xacro could not expand file '.*needs_ros\.urdf\.xacro': .*line"):
        parse_urdf(path)


def test_xacro_s_warnings_are_warnings(tmp_path, xacro_installed):
    """What xacro prints (here: a property named like a Python builtin) becomes a UserWarning,
    not text on stderr."""
    path = tmp_path / "arm.xacro"
    path.write_text(XACRO.replace("reach", "len"))
    with pytest.warns(UserWarning, match="xacro, expanding file .*redefining global symbol: len"):
        parts = parse_urdf(path)
    _same(parts, parse_urdf(URDF))
