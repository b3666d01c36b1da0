"""Real URDFs whose inertias no rigid body has load, as in Pinocchio, with a warning.

TIAGo's and Talos's URDFs (issue 19) carry a principal moment of ``-3.53e-8``
(``base_antenna_left_link``), moments ``0.00191 + 0.00846 < 0.01059`` (``arm_1_link``)
and a triangle inequality broken by 2.5 % (``gripper_left_motor_single_link``).  A URDF
built here with those numbers loads with an ``InertiaWarning`` per link, has Pinocchio's
dynamics, and ``regularize=eps`` makes it physical, close to the original.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from casadi_manip.cli.main import main
from casadi_manip.model.robot import Robot
from casadi_manip.model.tree import InertiaWarning, inertia_violations
from casadi_manip.model.urdf import parse_urdf

TOL = 1e-12  # |ours - Pinocchio's| / (1 + |Pinocchio's|)
GRAVITY = np.array([0.4, -0.3, -9.7])


def _rotation(rpy) -> np.ndarray:
    r, p, y = rpy
    Rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    Ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    Rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


#: link -> (mass, centre of mass, principal moments, axes as roll-pitch-yaw)
LINKS = {
    "base_antenna_left_link": (0.1, (0.05, 0.01, 0.0), (1.2e-5, 1.2e-5, -3.53e-8), (0.3, -0.2, 0.1)),
    "arm_1_link": (1.5, (0.02, -0.03, 0.1), (0.00191, 0.00846, 0.01059), (0.1, 0.4, -0.7)),
    "gripper_left_motor_single_link": (0.2, (0.0, 0.02, 0.03), (1e-4, 2e-4, 1.025 * 3e-4), (0.0, 0.0, 0.0)),
}
#: violation of each link [kg m^2]: the negative moment's magnitude plus the triangle
#: deficit ``l3 - l1 - l2`` (``l1 = -3.53e-8``, ``l2 = l3``: one deficit of ``3.53e-8``)
VIOLATION = {
    "base_antenna_left_link": 3.53e-8 + 3.53e-8,
    "arm_1_link": 0.01059 - 0.00191 - 0.00846,
    "gripper_left_motor_single_link": 0.025 * 3e-4,
}


def _link(name: str, moments=None) -> str:
    mass, com, file_moments, rpy = LINKS[name]
    moments = file_moments if moments is None else moments
    R = _rotation(rpy)
    I = R @ np.diag(moments) @ R.T
    entries = " ".join(
        f'{k}="{float(I[i, j])!r}"'
        for k, (i, j) in {
            "ixx": (0, 0),
            "ixy": (0, 1),
            "ixz": (0, 2),
            "iyy": (1, 1),
            "iyz": (1, 2),
            "izz": (2, 2),
        }.items()
    )
    return (
        f'<link name="{name}"><inertial><origin xyz="{com[0]} {com[1]} {com[2]}"/>'
        f'<mass value="{mass}"/><inertia {entries}/></inertial></link>'
    )


def _joint(name: str, parent: str, child: str, xyz: str, axis: str) -> str:
    return (
        f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{xyz}" rpy="0.1 0.2 0.3"/><axis xyz="{axis}"/>'
        '<limit lower="-2" upper="2" effort="10" velocity="3"/></joint>'
    )


URDF = (
    '<robot name="tiago_like"><link name="base_link"/>'
    + _joint("antenna_joint", "base_link", "base_antenna_left_link", "0.1 0 0.2", "1 0 0")
    + _link("base_antenna_left_link")
    + _joint("arm_1_joint", "base_link", "arm_1_link", "0 0.1 0.3", "0 0 1")
    + _link("arm_1_link")
    + _joint("gripper_joint", "arm_1_link", "gripper_left_motor_single_link", "0.2 0 0.1", "0 1 0")
    + _link("gripper_left_motor_single_link")
    + "</robot>"
)


def _load(**kwargs) -> tuple[Robot, list[str]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        robot = Robot(**parse_urdf(URDF, **kwargs), gravity=GRAVITY)
    return robot, [str(w.message) for w in caught if issubclass(w.category, InertiaWarning)]


def test_the_links_load_with_a_warning_naming_each_and_its_violation():
    robot, messages = _load()
    assert len(messages) == 3
    antenna, arm, gripper = sorted(messages)
    assert antenna.startswith("link 'arm_1_link'")
    assert "0.00191 + 0.00846 < 0.01059" in antenna and "triangle inequality" in antenna
    assert arm.startswith("link 'base_antenna_left_link'") and "not positive semidefinite" in arm
    assert (
        gripper.startswith("link 'gripper_left_motor_single_link'")
        and "triangle inequality by 2.5 %" in gripper
    )
    report = robot.is_physical()
    assert not report
    assert {name for name, _ in report.violations} == set(LINKS)
    # kept as they are: the tensors are those of the file
    for body in robot.bodies:
        np.testing.assert_allclose(
            np.linalg.eigvalsh(body.inertia), sorted(LINKS[body.name][2]), rtol=1e-12, atol=1e-18
        )


def test_the_dynamics_are_pinocchio_s():
    pin = pytest.importorskip("pinocchio")
    robot, _ = _load()
    model = pin.buildModelFromXML(URDF)
    model.gravity.linear = GRAVITY
    data = model.createData()
    np.testing.assert_allclose(
        robot.inertial_parameters(),
        np.concatenate([model.inertias[i].toDynamicParameters() for i in range(1, model.njoints)]),
        rtol=0,
        atol=1e-15,
    )

    def close(ours, theirs):
        err = np.max(np.abs(np.asarray(ours) - theirs) / (1.0 + np.abs(theirs)))
        assert err <= TOL, err

    rng = np.random.default_rng(19)
    for _ in range(20):
        q, qd, qdd, tau = (
            rng.uniform(-2, 2, 3),
            rng.uniform(-2, 2, 3),
            rng.uniform(-5, 5, 3),
            rng.uniform(-1, 1, 3),
        )
        M = pin.crba(model, data, q)
        close(robot.mass_matrix(q), np.triu(M) + np.triu(M, 1).T)
        close(robot.inverse_dynamics(q, qd, qdd), pin.rnea(model, data, q, qd, qdd))
        close(robot.forward_dynamics(q, qd, tau), pin.aba(model, data, q, qd, tau))


def test_regularize_makes_them_physical_close_to_the_originals():
    eps = 1e-9
    before, _ = _load()
    after, messages = _load(regularize=eps)
    assert len(messages) == 3 and all("regularized to principal moments" in m for m in messages)
    assert not before.is_physical()
    report = after.is_physical()
    assert report and report.violations == ()
    for old, new in zip(before.bodies, after.bodies, strict=True):
        assert not inertia_violations(new.inertia)
        assert np.linalg.eigvalsh(new.inertia).min() >= eps * (1 - 1e-6)
        # the documented bound: the violation plus 3 eps (Frobenius norm)
        assert np.linalg.norm(new.inertia - old.inertia) <= VIOLATION[old.name] + 3 * eps
        np.testing.assert_array_equal(new.com, old.com)
        assert new.mass == old.mass


def test_a_physical_link_is_not_touched_by_regularize():
    urdf = (
        '<robot name="p"><link name="b"/>'
        + _joint("j", "b", "arm_1_link", "0 0 0", "0 0 1")
        + _link("arm_1_link", moments=(0.00191, 0.00846, 0.01))
        + "</robot>"
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error", InertiaWarning)
        kept = parse_urdf(urdf)
        regularized = parse_urdf(urdf, regularize=1e-3)
    np.testing.assert_array_equal(kept["bodies"][0].inertia, regularized["bodies"][0].inertia)


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        (
            '<mass value="1.5"/>',
            '<mass value="-1.5"/>',
            "link 'arm_1_link': the mass must be finite and non-negative",
        ),
        (
            '<mass value="1.5"/>',
            '<mass value="nan"/>',
            "link 'arm_1_link': mass: value: 'nan' is not a finite decimal",
        ),
        (
            'ixx="',
            'ixx="nan" foo="',
            "link 'base_antenna_left_link': inertia: ixx: 'nan' is not a finite decimal",
        ),
    ],
)
@pytest.mark.filterwarnings("ignore::casadi_manip.model.tree.InertiaWarning")  # the other links
def test_nan_and_negative_mass_are_still_refused(old, new, match):
    with pytest.raises(ValueError, match=match):
        parse_urdf(URDF.replace(old, new, 1))


def test_a_mass_matrix_that_is_not_positive_definite_is_still_refused():
    """A negative moment about the joint axis with the centre of mass on it: ``D = Izz < 0``."""
    urdf = (
        '<robot name="s"><link name="b"/><joint name="j" type="continuous"><parent link="b"/>'
        '<child link="a"/><axis xyz="0 0 1"/></joint><link name="a"><inertial><mass value="1"/>'
        '<inertia ixx="1e-5" iyy="1e-5" izz="-1e-6" ixy="0" ixz="0" iyz="0"/></inertial></link></robot>'
    )
    with pytest.warns(InertiaWarning, match="link 'a'"), pytest.raises(ValueError, match="mass matrix"):
        Robot.from_urdf(urdf)


@pytest.mark.parametrize("bad", [0.0, -1e-9, float("nan"), True, "1e-9"])
def test_regularize_must_be_a_positive_number(bad):
    with pytest.raises(ValueError, match="regularize must be None or a positive number"):
        parse_urdf(URDF, regularize=bad)


def test_cli_regularize(tmp_path, capsys):
    path = tmp_path / "tiago_like.urdf"
    path.write_text(URDF)
    assert main(["controllability", "--robot", str(path), "--regularize", "1e-9", "--json"]) == 0
    err = capsys.readouterr().err  # the command line's own warning line, not Python's file:line format
    assert "casadi-manip: warning: " in err and "regularized to principal moments" in err
    assert "InertiaWarning" not in err
    assert main(["controllability", "--regularize", "1e-9"]) == 2
    assert "--regularize is for a --robot URDF" in capsys.readouterr().err
    assert main(["controllability", "--robot", str(path), "--regularize", "-1"]) == 2
    assert "--regularize" in capsys.readouterr().err
