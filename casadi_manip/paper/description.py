"""What the paper's robot is: a DH chain (:class:`~casadi_manip.model.dh.DHRow` rows) on a
:class:`~casadi_manip.model.dh.Rail`, with the inertial data of its dynamic links.

The paper's robot (Tables 1 and 2) is :func:`paper_robot`; another rail-guided arm is one
:class:`RobotDescription` away (for example the full wrist with masses, by giving links 4-6
bodies too).
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from .._checks import as_float, as_instance
from ..model.dh import DHRow, Rail
from ..model.kinematics import dh_matrix
from ..model.robot import Robot
from ..model.tree import Body, as_items
from .parameters import Parameters

__all__ = ["RobotDescription", "chain_frames", "dh_rotation", "paper_robot"]


def dh_rotation(alpha: float, theta: float) -> np.ndarray:
    """Rotation part of the standard DH transform ``Rz(theta) Rx(alpha)``.

    Parameters
    ----------
    alpha, theta : float
        The DH twist and joint angle [rad].
    """
    ct, st, ca_, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array([[ct, -st * ca_, st * sa], [st, ct * ca_, -ct * sa], [0.0, sa, ca_]])


@dataclasses.dataclass(frozen=True)
class RobotDescription:
    """A rail-guided mobile manipulator: a standard-DH chain of revolute joints on a rail, and
    the bodies of its dynamic links.

    The kinematics use every row (joints ``theta0 ... theta_n``, the rail's wheel angle first);
    the dynamics use the rail joint and the first ``len(bodies)`` rows (the paper drops the
    wrist, Section 2.2).  ``bodies[i]`` is the link moved by row ``i``, its inertial data in DH
    frame ``i + 1`` (the frame at the link's far end).  The wrench of docs/conventions.md acts
    at the origin of DH frame ``len(bodies)`` (the wrist centre for the paper's robot).

    Parameters
    ----------
    name : str
        The robot's name (``"paper"`` for the paper's robot).
    rail : Rail
        The chassis on its rail (the wheel radius, the translating mass, the wheels' spin
        inertia, the arm base's height).
    rows : sequence of DHRow
        The standard DH table of the arm, revolute joints.
    bodies : sequence of Body
        The dynamic links, one per row from the first (at least one, at most one per row).
    gravity : float
        Gravitational acceleration along world -Z [m/s^2].
    """

    name: str
    rail: Rail
    rows: tuple[DHRow, ...]
    bodies: tuple[Body, ...]
    gravity: float = 9.81

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"RobotDescription.name must be a non-empty string, got {self.name!r}")
        as_instance(self.rail, Rail, "RobotDescription.rail")
        rows = as_items(self.rows, "RobotDescription.rows")
        if not rows:
            raise ValueError("RobotDescription.rows must have at least one DHRow")
        for i, row in enumerate(rows):
            as_instance(row, DHRow, f"RobotDescription.rows[{i}]")
            if row.kind != "revolute":
                raise ValueError(f"RobotDescription.rows[{i}] must be revolute, got {row.kind!r}")
        bodies = as_items(self.bodies, "RobotDescription.bodies")
        if not 1 <= len(bodies) <= len(rows):
            raise ValueError(
                f"RobotDescription.bodies must have between 1 and {len(rows)} bodies (one per dynamic "
                f"row), got {len(bodies)}"
            )
        for i, body in enumerate(bodies):
            as_instance(body, Body, f"RobotDescription.bodies[{i}]")
        object.__setattr__(self, "rows", rows)
        object.__setattr__(self, "bodies", bodies)
        object.__setattr__(self, "gravity", as_float(self.gravity, "RobotDescription.gravity"))

    @property
    def n_joints(self) -> int:
        """Joints of the kinematic chain, rail joint included (7 for the paper)."""
        return 1 + len(self.rows)

    @property
    def n_dynamic_links(self) -> int:
        """Arm links of the dynamic model (3 for the paper)."""
        return len(self.bodies)

    @property
    def n_dof(self) -> int:
        """Joints of the dynamic model, rail joint included (4 for the paper)."""
        return 1 + self.n_dynamic_links

    def to_robot(self) -> Robot:
        """The dynamic part as a :class:`~casadi_manip.model.robot.Robot`:
        ``Robot.from_dh(rows, base=rail)`` of the first ``n_dynamic_links`` rows, the tool,
        ``wrist_centre``, at the origin of DH frame ``n_dynamic_links``, where the wrench acts.

        Raises ``ValueError`` if a dynamic link moves no inertia (a singular mass matrix).
        """
        return Robot.from_dh(
            self.rows[: self.n_dynamic_links],
            name=self.name,
            bodies=self.bodies,
            base=self.rail,
            tool="wrist_centre",
            gravity=(0.0, 0.0, -self.gravity),
        )


def chain_frames(description: RobotDescription, q: ca.SX) -> list[ca.SX]:
    """World transforms of the arm base frame and of DH frames 1..k, ``k = len(q) - 1``.

    ``q = (theta0, theta1, ..., theta_k)``; ``frames[0]`` is the arm base ``T(axis * r *
    theta0) Tz(height)`` of the rail, ``frames[i]`` the frame at the far end of link ``i``.

    Parameters
    ----------
    description : RobotDescription
        The robot.
    q : casadi.SX
        The first ``k + 1`` joints, the rail's wheel angle first.
    """
    k = q.numel() - 1
    if k > len(description.rows):
        raise ValueError(f"q has {q.numel()} joints but the chain has {description.n_joints}")
    rail = description.rail
    base = ca.SX.eye(4)
    for axis, component in enumerate(rail.axis):
        if component != 0.0:
            base[axis, 3] = component * rail.wheel_radius * q[0]
    base[2, 3] += rail.height
    frames = [base]
    for i in range(k):
        row = description.rows[i]
        frames.append(frames[-1] @ dh_matrix(row.a, row.alpha, row.d, q[i + 1] + row.theta))
    return frames


def _world_aligned(params_R0: np.ndarray, com_world: np.ndarray, inertia_world: np.ndarray):
    """Express a COM offset and an inertia tensor, given in world-aligned axes at the
    zero configuration, in the DH frame whose zero-configuration rotation is ``R0``."""
    return tuple(params_R0.T @ com_world), tuple(map(tuple, params_R0.T @ inertia_world @ params_R0))


def paper_robot(params: Parameters | None = None) -> RobotDescription:
    """The robot of the paper: Table 1 DH chain, Table 2 masses and inertias.

    Link centres of mass sit at the links' mid-points (link 1 on the yaw axis at
    height ``l + d1/2``), and each inertia tensor is the paper's diagonal tensor of
    Eqs. 27-29 in a link-fixed frame aligned with the world at zero joint angles
    (docs/conventions.md, variant ``consistent``).  The wrist links 4-6 are massless, so
    only links 1-3 have bodies.  The rail carries the 4 wheels and the chassis, their
    centre of mass at ``l/2`` (Eqs. 13-14), and the wheels' spin inertia ``4 I_wy``.

    Parameters
    ----------
    params : Parameters, optional
        Table 2's values, or others; default ``Parameters()``.

    Examples
    --------
    >>> from casadi_manip.paper import paper_robot
    >>> robot = paper_robot()
    >>> robot.n_joints, robot.n_dof
    (7, 4)
    """
    p = params or Parameters()
    half_pi = math.pi / 2
    dh = [
        (0.0, half_pi, p.d1),
        (p.a2, 0.0, 0.0),
        (p.a3, half_pi, 0.0),
        (0.0, half_pi, 0.0),
        (0.0, -half_pi, 0.0),
        (0.0, 0.0, p.d6),
    ]
    # Offsets of each link's COM from its DH frame origin, world-aligned at q = 0,
    # and its world-aligned inertia tensor (Eqs. 27-29).
    inertial = [
        (p.m1, np.array([0.0, 0.0, -p.d1 / 2]), np.diag([0.0, 0.0, p.I_1z])),
        (p.m2, np.array([-p.a2 / 2, 0.0, 0.0]), np.diag([0.0, p.I_2y, p.I_2z])),
        (p.m3, np.array([-p.a3 / 2, 0.0, 0.0]), np.diag([0.0, p.I_3y, p.I_3z])),
    ]
    bodies = []
    R0 = np.eye(3)
    for i, (mass, com_w, inertia_w) in enumerate(inertial):
        R0 = R0 @ dh_rotation(dh[i][1], 0.0)
        com, inertia = _world_aligned(R0, com_w, inertia_w)
        bodies.append(Body(f"link{i + 1}", mass, com, inertia))
    n_wheels = 4
    rail = Rail(
        wheel_radius=p.r,
        mass=n_wheels * p.m_w + p.m_b,
        armature=n_wheels * p.I_wy,
        height=p.l,
        com_height=p.l / 2,
    )
    rows = tuple(DHRow(a, alpha, d) for a, alpha, d in dh)
    return RobotDescription("paper", rail, rows, tuple(bodies), gravity=p.g)
