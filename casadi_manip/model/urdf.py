"""URDF export of the rigid-body (``"consistent"``) model, for Pinocchio and other tools.

:func:`to_urdf` writes the dynamic part of a robot's description: the rail, the
chassis and the first ``n_dynamic_links`` DH links (the massless links after them
are left out), plus a fixed frame ``wrist_centre`` at the point where the wrench of
CONVENTIONS.md acts.  Three things a URDF cannot say travel beside it:

* **The rail coordinate.**  The URDF's prismatic joint ``rail`` moves the chassis by
  ``x = r * theta0`` along world X, so a model built from it uses ``x``, not the
  wheel angle: ``q_urdf = s * q``, ``qd_urdf = s * qd``, ``tau_urdf = tau / s`` and
  ``D = S D_urdf S`` with ``s = urdf_coordinate_scale(robot) = (r, 1, ..., 1)`` and
  ``S = diag(s)`` (so ``tau0 = r f_x``).
* **The wheels' inertia.**  The wheels spin at ``theta0_dot = x_dot / r``; their
  kinetic energy is that of an armature ``n_wheels * wheel_inertia / r^2`` on the
  rail joint (in ``x`` coordinates).  URDF has no standard tag for it: the file
  records it in a comment and in a custom element ``<casadi_manip:armature>`` that
  URDF parsers ignore, and :func:`urdf_armature` returns it per URDF joint, ready
  for ``pinocchio.Model.armature``.
* **Gravity**, ``robot.description.gravity`` along -Z (URDF has no gravity; set
  ``pinocchio.Model.gravity``).

Frames: URDF link ``k`` is DH frame ``k-1`` turned by ``theta_k`` about its z axis
(``link1`` is the arm base ``Tx(r theta0) Tz(l)`` turned by ``theta_1``), so joint
``k``'s origin is the fixed part ``Tz(d_{k-1}) Tx(a_{k-1}) Rx(alpha_{k-1})`` of the
previous link (``Tz(l)`` for joint 1), followed by ``Rz(theta_offset_k)``.  The DH
inertial data, given in DH frame ``k = link_k * F_k`` with ``F_k = Tz(d_k) Tx(a_k)
Rx(alpha_k)``, are carried into the link frame.  The chassis is a point mass
``n_wheels * wheel_mass + chassis_mass`` at ``com_height``: it only translates, so
its rotational inertia never enters the dynamics and is written as zero (Pinocchio
accepts a zero rotational inertia).  The joint limits are placeholders (the paper
gives none) wide enough never to bind.

Examples
--------
>>> import xml.etree.ElementTree as ET
>>> import casadi_manip as cm
>>> from casadi_manip.model.urdf import to_urdf, urdf_armature
>>> robot = cm.MobileManipulator("consistent")
>>> root = ET.fromstring(to_urdf(robot))
>>> [(j.get("name"), j.get("type")) for j in root.iter("joint")]  # doctest: +NORMALIZE_WHITESPACE
[('rail', 'prismatic'), ('joint1', 'revolute'), ('joint2', 'revolute'),
 ('joint3', 'revolute'), ('wrist_centre_joint', 'fixed')]
>>> urdf_armature(robot).round(6).tolist()
[0.888889, 0.0, 0.0, 0.0]
"""

from __future__ import annotations

import math
from xml.sax.saxutils import quoteattr

import numpy as np

from .description import DHLink, RobotDescription
from .paper import MobileManipulator

__all__ = [
    "NAMESPACE",
    "to_urdf",
    "urdf_armature",
    "urdf_coordinate_scale",
    "urdf_joint_names",
]

#: XML namespace of the custom ``<casadi_manip:armature value="..."/>`` element.
NAMESPACE = "urn:casadi-manip:urdf"

_LIMIT = 1.0e4  # placeholder joint limits [m or rad] and effort / velocity limits
_SNAP = 1e-15  # |cos|, |sin| below this are exact zeros (as in kinematics.dh_matrix)


def _consistent_description(robot) -> RobotDescription:
    if not isinstance(robot, MobileManipulator):
        raise ValueError(f"robot must be a casadi_manip.MobileManipulator, got {type(robot).__name__}")
    if robot.model != "consistent":
        raise ValueError(f"only the rigid-body model 'consistent' has a URDF; robot.model is {robot.model!r} "
                         "(the 'paper' and 'eq39' energies are not those of a rigid-body chain)")
    return robot.description


def _num(value: float) -> str:
    """A float at full precision (``repr``), with ``-0.0`` written as ``0.0``."""
    value = float(value)
    return repr(value + 0.0 if value == 0.0 else value)


def _vec(values) -> str:
    return " ".join(_num(v) for v in values)


def _cos_sin(angle: float) -> tuple[float, float]:
    c, s = math.cos(angle), math.sin(angle)
    return (0.0 if abs(c) < _SNAP else c), (0.0 if abs(s) < _SNAP else s)


def _rot_x(angle: float) -> np.ndarray:
    c, s = _cos_sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_z(angle: float) -> np.ndarray:
    c, s = _cos_sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rpy(R: np.ndarray) -> tuple[float, float, float]:
    """URDF ``rpy`` (fixed axes x, y, z): ``R = Rz(yaw) Ry(pitch) Rx(roll)``."""
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if math.hypot(R[0, 0], R[1, 0]) > 1e-12:
        return math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])
    # Gimbal lock (pitch = +-pi/2): only roll - yaw (or roll + yaw) is defined; take yaw = 0.
    return math.atan2(math.copysign(1.0, -R[2, 0]) * R[0, 1], R[1, 1]), pitch, 0.0


def _fixed_part(link: DHLink) -> tuple[np.ndarray, np.ndarray]:
    """``F = Tz(d) Tx(a) Rx(alpha)`` of a DH link as (rotation, translation)."""
    return _rot_x(link.alpha), np.array([link.a, 0.0, link.d])


def _origin(R: np.ndarray, p: np.ndarray) -> str:
    return f'<origin xyz="{_vec(p)}" rpy="{_vec(_rpy(R))}"/>'


def _inertial(mass: float, com: np.ndarray, inertia: np.ndarray, indent: str) -> list[str]:
    I = 0.5 * (inertia + inertia.T)
    names = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    values = (I[0, 0], I[0, 1], I[0, 2], I[1, 1], I[1, 2], I[2, 2])
    attrs = " ".join(f'{n}="{_num(v)}"' for n, v in zip(names, values))
    return [f"{indent}<inertial>",
            f'{indent}  <origin xyz="{_vec(com)}" rpy="0.0 0.0 0.0"/>',
            f'{indent}  <mass value="{_num(mass)}"/>',
            f"{indent}  <inertia {attrs}/>",
            f"{indent}</inertial>"]


def _limit() -> str:
    lim = _num(_LIMIT)
    return f'<limit lower="{_num(-_LIMIT)}" upper="{lim}" effort="{lim}" velocity="{lim}"/>'


def urdf_joint_names(robot) -> list[str]:
    """Names of the URDF's moving joints, in Pinocchio's order: ``rail, joint1, ..., jointk``."""
    desc = _consistent_description(robot)
    return ["rail"] + [f"joint{k}" for k in range(1, desc.n_dynamic_links + 1)]


def urdf_armature(robot) -> np.ndarray:
    """Armature (rotor inertia) of each URDF joint, shape ``(n_dof,)``.

    Entry 0 is the wheels' inertia seen by the rail coordinate ``x``,
    ``n_wheels * wheel_inertia / r^2`` [kg]; the arm joints have none.  Set it with
    ``pinocchio_model.armature[:] = urdf_armature(robot)``.
    """
    desc = _consistent_description(robot)
    b = desc.base
    arm = np.zeros(desc.n_dof)
    arm[0] = b.n_wheels * b.wheel_inertia / b.wheel_radius**2
    return arm


def urdf_coordinate_scale(robot) -> np.ndarray:
    """``s = (r, 1, ..., 1)``, shape ``(n_dof,)``: URDF coordinates are ``s * q``.

    The rail joint of the URDF is the chassis position ``x = r * theta0``; the arm
    joints are the same angles.  Velocities and accelerations scale like ``q``,
    generalized forces inversely (``tau_urdf = tau / s``), and the mass matrix as
    ``D = diag(s) D_urdf diag(s)``.
    """
    desc = _consistent_description(robot)
    s = np.ones(desc.n_dof)
    s[0] = desc.base.wheel_radius
    return s


def to_urdf(robot) -> str:
    """URDF of the rigid-body model of ``robot`` (rail, chassis, dynamic links, wrist centre).

    Parameters
    ----------
    robot : MobileManipulator
        A robot whose ``model`` is ``"consistent"``.

    Returns
    -------
    str
        The URDF document.  Its coordinates are ``urdf_coordinate_scale(robot) * q``;
        the wheels' inertia is :func:`urdf_armature` and gravity
        ``robot.description.gravity`` along -Z, neither of which URDF can express
        (see the module docstring).

    Raises
    ------
    ValueError
        If ``robot`` is not a :class:`~casadi_manip.MobileManipulator` or its model
        is not ``"consistent"`` (the ``paper`` and ``eq39`` energies are not a
        rigid-body chain).
    """
    desc = _consistent_description(robot)
    b = desc.base
    k_dyn = desc.n_dynamic_links
    armature = urdf_armature(robot)[0]
    eye, zero = np.eye(3), np.zeros(3)
    out = ['<?xml version="1.0"?>',
           "<!-- Generated by casadi_manip.model.urdf.to_urdf: the rigid-body ('consistent') model of",
           f"     {desc.name!s}: rail, chassis and DH links 1..{k_dyn}. The rail coordinate is",
           f"     x = r*theta0 with r = {_num(b.wheel_radius)} m. Not expressible in URDF:",
           f"     gravity {_num(desc.gravity)} m/s^2 along -Z, and the rail armature (wheel inertia)",
           f"     n_wheels*wheel_inertia/r^2 = {_num(armature)} kg (see <casadi_manip:armature>).",
           "     Joint limits are placeholders: the paper gives none. -->",
           f'<robot name={quoteattr(desc.name)} xmlns:casadi_manip="{NAMESPACE}">',
           '  <link name="world"/>',
           '  <joint name="rail" type="prismatic">',
           '    <parent link="world"/>',
           '    <child link="chassis"/>',
           f"    {_origin(eye, zero)}",
           '    <axis xyz="1.0 0.0 0.0"/>',
           f"    {_limit()}",
           f"    <!-- armature {b.n_wheels} * {_num(b.wheel_inertia)} / {_num(b.wheel_radius)}^2 [kg] -->",
           f'    <casadi_manip:armature value="{_num(armature)}"/>',
           "  </joint>",
           '  <link name="chassis">',
           *_inertial(b.n_wheels * b.wheel_mass + b.chassis_mass, np.array([0.0, 0.0, b.com_height]),
                      np.zeros((3, 3)), "    "),
           "  </link>"]
    parent, R_prev, p_prev = "chassis", eye, np.array([0.0, 0.0, b.height])
    for k in range(1, k_dyn + 1):
        link = desc.arm[k - 1]
        name = f"link{k}"
        out += [f'  <joint name="joint{k}" type="revolute">',
                f'    <parent link="{parent}"/>',
                f'    <child link="{name}"/>',
                f"    {_origin(R_prev @ _rot_z(link.theta_offset), p_prev)}",
                '    <axis xyz="0.0 0.0 1.0"/>',
                f"    {_limit()}",
                "  </joint>"]
        R_F, p_F = _fixed_part(link)
        com = R_F @ np.asarray(link.com) + p_F
        inertia = R_F @ np.asarray(link.inertia) @ R_F.T
        out += [f'  <link name="{name}">', *_inertial(link.mass, com, inertia, "    "), "  </link>"]
        parent, R_prev, p_prev = name, R_F, p_F
    out += [f"  <!-- The point where the wrench F acts: the origin of DH frame {k_dyn} (CONVENTIONS.md). -->",
            '  <joint name="wrist_centre_joint" type="fixed">',
            f'    <parent link="{parent}"/>',
            '    <child link="wrist_centre"/>',
            f"    {_origin(R_prev, p_prev)}",
            "  </joint>",
            '  <link name="wrist_centre"/>',
            "</robot>",
            ""]
    return "\n".join(out)
