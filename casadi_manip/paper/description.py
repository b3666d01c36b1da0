"""What a robot is: a rail-guided wheeled chassis and a DH arm with inertial data.

The paper's robot (Tables 1 and 2) is :func:`paper_robot`; another arm is one
:class:`RobotDescription` away (for example the full wrist with masses, by giving
links 4-6 inertial data and ``n_dynamic_links=6``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .._checks import as_array, as_float, as_instance, as_int
from ..model.dh import DHRow, Rail
from ..model.robot import Robot
from ..model.tree import Body, as_items
from .parameters import Parameters

__all__ = ["DHLink", "RailBase", "RobotDescription", "dh_rotation", "paper_robot"]

_Vec3 = tuple[float, float, float]
_Mat3 = tuple[_Vec3, _Vec3, _Vec3]
_ZERO3: _Mat3 = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def dh_rotation(alpha: float, theta: float) -> np.ndarray:
    """Rotation part of the standard DH transform ``Rz(theta) Rx(alpha)``."""
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array([[ct, -st * ca, st * sa], [st, ct * ca, -ct * sa], [0.0, sa, ca]])


@dataclasses.dataclass(frozen=True)
class DHLink:
    """One revolute arm joint and the link it moves (standard DH, Table 1).

    ``A_i = Rz(theta_i + theta_offset) Tz(d) Tx(a) Rx(alpha)``.  The inertial data are
    expressed in DH frame ``i`` (the frame at the link's far end): ``com`` is the
    centre of mass and ``inertia`` the 3x3 inertia tensor about it [kg m^2].
    """

    a: float
    alpha: float
    d: float
    theta_offset: float = 0.0
    mass: float = 0.0
    com: _Vec3 = (0.0, 0.0, 0.0)
    inertia: _Mat3 = _ZERO3

    def __post_init__(self) -> None:
        for name in ("a", "alpha", "d", "theta_offset", "mass"):
            object.__setattr__(self, name, as_float(getattr(self, name), f"DHLink.{name}"))
        if self.mass < 0:
            raise ValueError(f"DHLink.mass must be non-negative, got {self.mass}")
        com = as_array(self.com, (3,), "DHLink.com")
        inertia = as_array(self.inertia, (3, 3), "DHLink.inertia")
        if not np.allclose(inertia, inertia.T, atol=1e-14):
            raise ValueError("DHLink.inertia must be symmetric")
        if np.linalg.eigvalsh(inertia).min() < -1e-14:
            raise ValueError("DHLink.inertia must be positive semi-definite")
        object.__setattr__(self, "com", tuple(float(c) for c in com))
        object.__setattr__(self, "inertia", tuple(tuple(float(c) for c in row) for row in inertia))


@dataclasses.dataclass(frozen=True)
class RailBase:
    """The chassis on its rail: ``x = wheel_radius * theta0``, arm base at ``height``.

    Every wheel spins at ``theta0_dot`` about the world Y axis with moment of inertia
    ``wheel_inertia``; wheels and chassis carry their mass at ``com_height`` (the
    paper's ``l/2``, Eqs. 13-14; it only shifts the potential energy by a constant).
    """

    wheel_radius: float
    n_wheels: int
    wheel_mass: float
    wheel_inertia: float
    chassis_mass: float
    height: float
    com_height: float

    def __post_init__(self) -> None:
        if isinstance(self.n_wheels, bool) or not isinstance(self.n_wheels, int) or self.n_wheels < 1:
            raise ValueError(f"RailBase.n_wheels must be a positive integer, got {self.n_wheels!r}")
        for name in ("wheel_radius", "wheel_mass", "wheel_inertia", "chassis_mass", "height", "com_height"):
            object.__setattr__(self, name, as_float(getattr(self, name), f"RailBase.{name}"))
        if not self.wheel_radius > 0:
            raise ValueError(f"RailBase.wheel_radius must be positive, got {self.wheel_radius}")
        for name in ("wheel_mass", "wheel_inertia", "chassis_mass"):
            if getattr(self, name) < 0:
                raise ValueError(f"RailBase.{name} must be non-negative, got {getattr(self, name)}")


@dataclasses.dataclass(frozen=True)
class RobotDescription:
    """A rail-guided mobile manipulator: base, DH arm, and how much of it is dynamic.

    The kinematics use every arm link (joints ``theta0 ... theta_n``); the dynamics
    use the rail joint and the first ``n_dynamic_links`` arm joints (the paper drops
    the wrist, Section 2.2).  The wrench of docs/conventions.md acts at the origin of DH
    frame ``n_dynamic_links`` (the wrist centre for the paper's robot).
    """

    name: str
    base: RailBase
    arm: tuple[DHLink, ...]
    n_dynamic_links: int
    gravity: float = 9.81

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"RobotDescription.name must be a non-empty string, got {self.name!r}")
        as_instance(self.base, RailBase, "RobotDescription.base")
        arm = as_items(self.arm, "RobotDescription.arm")
        for i, link in enumerate(arm):
            as_instance(link, DHLink, f"RobotDescription.arm[{i}]")
        object.__setattr__(self, "arm", arm)
        if not arm:
            raise ValueError("RobotDescription.arm must have at least one DHLink")
        try:
            as_int(self.n_dynamic_links, "n_dynamic_links", minimum=1, maximum=len(arm))
        except ValueError:
            raise ValueError(
                f"n_dynamic_links must be an integer between 1 and {len(arm)}, got {self.n_dynamic_links!r}"
            ) from None
        object.__setattr__(self, "gravity", as_float(self.gravity, "RobotDescription.gravity"))

    @property
    def n_joints(self) -> int:
        """Joints of the kinematic chain, rail joint included (7 for the paper)."""
        return 1 + len(self.arm)

    @property
    def n_dof(self) -> int:
        """Joints of the dynamic model, rail joint included (4 for the paper)."""
        return 1 + self.n_dynamic_links

    def to_robot(self):
        """The dynamic part as a :class:`~casadi_manip.model.robot.Robot`: the rail (a
        prismatic joint through the wheel radius, the wheels' spin inertia as its
        armature, wheels and chassis as one translating body) and the first
        ``n_dynamic_links`` DH links; the tool, ``wrist_centre``, at the origin of DH frame
        ``n_dynamic_links``, where the wrench acts.

        Raises ``ValueError`` if a dynamic link moves no inertia (a singular mass matrix).
        """
        b = self.base
        rail = Rail(
            b.wheel_radius,
            b.n_wheels * b.wheel_mass + b.chassis_mass,
            b.n_wheels * b.wheel_inertia,
            b.height,
            b.com_height,
        )
        links = self.arm[: self.n_dynamic_links]
        rows = [DHRow(link.a, link.alpha, link.d, link.theta_offset) for link in links]
        bodies = [Body(f"link{i + 1}", link.mass, link.com, link.inertia) for i, link in enumerate(links)]
        return Robot.from_dh(
            rows,
            name=self.name,
            bodies=bodies,
            base=rail,
            tool="wrist_centre",
            gravity=(0.0, 0.0, -self.gravity),
        )


def _world_aligned(params_R0: np.ndarray, com_world: np.ndarray, inertia_world: np.ndarray):
    """Express a COM offset and an inertia tensor, given in world-aligned axes at the
    zero configuration, in the DH frame whose zero-configuration rotation is ``R0``."""
    return tuple(params_R0.T @ com_world), tuple(map(tuple, params_R0.T @ inertia_world @ params_R0))


def paper_robot(params: Parameters | None = None) -> RobotDescription:
    """The robot of the paper: Table 1 DH chain, Table 2 masses and inertias.

    Link centres of mass sit at the links' mid-points (link 1 on the yaw axis at
    height ``l + d1/2``), and each inertia tensor is the paper's diagonal tensor of
    Eqs. 27-29 in a link-fixed frame aligned with the world at zero joint angles
    (docs/conventions.md, variant ``consistent``).  The wrist links 4-6 are massless.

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
    links = []
    R0 = np.eye(3)
    for i, (a, alpha, d) in enumerate(dh):
        R0 = R0 @ dh_rotation(alpha, 0.0)
        if i < len(inertial):
            mass, com_w, inertia_w = inertial[i]
            com, inertia = _world_aligned(R0, com_w, inertia_w)
            links.append(DHLink(a, alpha, d, mass=mass, com=com, inertia=inertia))
        else:
            links.append(DHLink(a, alpha, d))
    base = RailBase(
        wheel_radius=p.r,
        n_wheels=4,
        wheel_mass=p.m_w,
        wheel_inertia=p.I_wy,
        chassis_mass=p.m_b,
        height=p.l,
        com_height=p.l / 2,
    )
    return RobotDescription("paper", base, tuple(links), n_dynamic_links=3, gravity=p.g)
