"""What a robot is: a kinematic tree of joints and rigid bodies, as plain validated data.

A robot is a tree of joints in Pinocchio's order (depth-first; see :mod:`.urdf`): each
joint has a parent (``-1``: the base), a fixed placement in its parent's joint frame,
a motion (a rotation about, or a translation along, a constant unit axis) and the
rigid body it moves.  Fixed joints do not appear: their child bodies are merged into
the parent body, as Pinocchio does.  A joint may move through a transmission
(``scale``: the joint displacement is ``scale * q``, the paper's wheel radius) and
carry a rotor inertia (``armature``, on ``q``), viscous and Coulomb friction
(``damping``, ``friction``) and a torque offset (``torque_offset``), the nominal values of
a robot's joint model (:data:`JOINT_MODELS`).  A joint may *mimic* another
(:class:`Mimic`, a URDF ``<mimic>``): it moves by ``multiplier * q_master + offset``
and is no coordinate of its own (:func:`mimic_coupling`).

A joint of more than one degree of freedom (a URDF ``planar`` or ``floating`` joint, a
mobile base) is a *chart*: a chain of 1-DoF joints (:func:`chart_joints`), so that the state stays
``(q, qd)`` with ``len(q) == len(qd)``.  A planar joint of normal ``n`` (a unit vector of its
frame) is ``<name>_x`` and ``<name>_y``, prismatic along the orthonormal ``e1, e2 = n x e1``
of the plane (``e1`` the frame's x axis projected on the plane; its y axis where x is the
normal), then ``<name>_yaw``, revolute about ``n``: ``q = (x, y, yaw)`` in the parent frame,
``qd`` their rates (world rates, not Pinocchio's velocity in the moving frame), regular
everywhere.  A floating joint is ``<name>_x``, ``_y``, ``_z``, prismatic along the frame's
axes, then ``<name>_yaw``, ``_pitch``, ``_roll``, revolute about z, the new y and the new x:
``R = Rz(yaw) Ry(pitch) Rx(roll)`` (the Z-Y-X angles, URDF's roll-pitch-yaw), pitch limited
to ``[-pi/2, pi/2]``.  That chart is singular at ``pitch = +-pi/2`` (gimbal lock: yaw and
roll turn about the same axis and the mass matrix is singular there); a base that tumbles
through it is outside what this chart models.  Every joint of a chart but the last carries
a massless body (``Body(name, 0.0)``); the last carries the moved link's body.  Each has
``Joint.chart`` set to the kind, which :func:`~.urdf.to_urdf` reads to write the chain
back as one URDF joint.

Each body's inertia is given in its joint frame.  Its 10 standard parameters, in the
order of Pinocchio's ``Inertia.toDynamicParameters()``, are
``(m, m cx, m cy, m cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz)`` with the rotational inertia
taken about the joint-frame origin (:func:`body_parameters`).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Iterable

import numpy as np

from .._checks import as_array, as_choice, as_float, as_int

__all__ = [
    "CHARTS",
    "COULOMB_EPS",
    "JOINT_KINDS",
    "JOINT_MODELS",
    "N_BODY_PARAMETERS",
    "PARAMETER_NAMES",
    "SNAP",
    "Body",
    "InertiaWarning",
    "Joint",
    "Mimic",
    "Tool",
    "as_items",
    "body_from_parameters",
    "body_parameters",
    "chart_joints",
    "check_inertia",
    "cos_sin",
    "inertia_violations",
    "mimic_coupling",
    "plane_axes",
    "snap",
    "transform",
]

#: Kinds of movable joint (a URDF ``continuous`` joint is a ``revolute`` one without limits).
JOINT_KINDS = ("revolute", "prismatic")
#: The joints of several degrees of freedom, each a chart of 1-DoF joints (:func:`chart_joints`): the
#: suffixes of the chart's joint names, in tree order.
CHARTS = {"planar": ("x", "y", "yaw"), "floating": ("x", "y", "z", "yaw", "pitch", "roll")}
#: The standard parameters of one body, Pinocchio's order.
PARAMETER_NAMES = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
N_BODY_PARAMETERS = len(PARAMETER_NAMES)
#: The joint models of a robot (``Robot(..., joint_model=...)``) and the parameters each
#: appends to ``p`` per coordinate joint, in this order: viscous friction ``fv`` [N m s/rad
#: or N s/m], Coulomb friction ``fc`` [N m or N], a torque offset ``f0`` [N m or N] and the
#: armature ``Ia`` [kg m^2 or kg].  Each joint then needs the torque
#: ``Ia qdd + fv qd + fc tanh(qd / eps) + f0`` on top of the rigid bodies' (``None``: no
#: joint block; the armature is ``Joint.armature``, a constant).  ``"sigmoid"`` is the
#: Stribeck-free sigmoid friction of torque-sensing arm identifications (Gaz et al. 2019,
#: the Panda: ``phi1 / (1 + exp(-phi2 qd)) - phi1 / 2 = (phi1 / 2) tanh(phi2 qd / 2)``, so
#: ``fc = phi1 / 2`` and ``eps = 2 / phi2``) with no viscous term, an offset and the armature.
JOINT_MODELS = {
    "armature": ("Ia",),
    "viscous": ("fv", "Ia"),
    "coulomb-viscous": ("fv", "fc", "f0", "Ia"),
    "sigmoid": ("fc", "f0", "Ia"),
}
#: Default velocity scale ``eps`` of the smooth sign ``tanh(qd / eps)`` of Coulomb friction
#: [rad/s or m/s]: at ``|qd| = 3 eps`` the friction is 99.5 % of ``fc``.
COULOMB_EPS = 0.01

#: Round-off threshold of constant geometry: an entry of a placement or an axis, or the cosine
#: or sine of a constant angle, with ``|x|`` below this is an exact zero (``cos(pi/2)`` is
#: ``6e-17`` in floating point), so that the zeros stay structural in the CasADi expressions.
SNAP = 1e-15

_TOL = 1e-10  # relative tolerance of the physical-consistency checks


def snap(x):
    """``x`` with its round-off entries (``|x| <`` :data:`SNAP`) made exact zeros.

    Parameters
    ----------
    x : float or array_like
        A constant number or array.

    Returns
    -------
    float or ndarray
        A float for a scalar ``x``, else a float array of the shape of ``x``.
    """
    a = np.asarray(x, dtype=float)
    a = np.where(np.abs(a) < SNAP, 0.0, a)
    return float(a) if a.ndim == 0 else a


def cos_sin(angle: float) -> tuple[float, float]:
    """``(cos(angle), sin(angle))`` of a constant angle [rad], round-off :func:`snap` ped to zero.

    Parameters
    ----------
    angle : float
        The angle [rad].
    """
    return snap(math.cos(angle)), snap(math.sin(angle))


def as_items(value, name: str) -> tuple:
    """``value`` (a list, tuple or other iterable, not a string) as a tuple, else
    ``ValueError`` naming ``name``."""
    if isinstance(value, (str, bytes, dict)) or not isinstance(value, Iterable):
        raise ValueError(f"{name} must be a sequence, got {type(value).__name__} {value!r:.60}")
    return tuple(value)


def _finite(value, shape, what: str) -> np.ndarray:
    """A finite real array of ``shape`` (a copy), else ``ValueError`` naming ``what``."""
    return np.array(as_array(value, shape, what))


def transform(R=None, p=None) -> np.ndarray:
    """A 4x4 homogeneous transform from a rotation ``R`` (3x3) and a translation ``p`` (3)."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if p is not None:
        T[:3, 3] = p
    return T


class InertiaWarning(UserWarning):
    """An inertia tensor that no rigid body has, accepted as it is (as Pinocchio does).

    Real URDFs carry such tensors (TIAGo's ``base_antenna_left_link`` has a principal
    moment of ``-3.5e-8``, its ``arm_1_link`` breaks the triangle inequality); the
    dynamics are defined all the same.  The message names the body and the violation.
    """


def _check_defined(mass: float, inertia: np.ndarray, what: str) -> None:
    """``ValueError`` naming ``what`` unless ``mass`` is finite and non-negative and
    ``inertia`` symmetric (what the dynamics need)."""
    if not math.isfinite(mass) or mass < 0:
        raise ValueError(f"{what}: the mass must be finite and non-negative, got {mass}")
    scale = max(1.0, float(np.abs(inertia).max()))
    if not np.allclose(inertia, inertia.T, rtol=0, atol=_TOL * scale):
        raise ValueError(f"{what}: the inertia tensor must be symmetric, got {inertia.tolist()}")


def inertia_violations(inertia: np.ndarray, triangle: bool = True) -> list[str]:
    """What makes a finite symmetric rotational inertia (about the centre of mass) one that
    no rigid body has: a negative principal moment and (``triangle=True``) a break of the
    triangle inequality ``l1 + l2 >= l3`` of the principal moments, each with its numbers.

    A violation up to ``1e-10 * max(1, max |I_ij|)`` [kg m^2] is rounding and not
    reported; any larger one is, with its size: a negative moment relative to the trace
    (the sum of the moments' magnitudes), a triangle deficit ``l3 - l1 - l2`` relative to
    ``l1 + l2``.

    Parameters
    ----------
    inertia : ndarray, shape (3, 3)
        The tensor [kg m^2].
    triangle : bool
        Whether to check the triangle inequality too.

    Returns
    -------
    list of str
        One sentence per violation; empty for a physical tensor.
    """
    tol = _TOL * max(1.0, float(np.abs(inertia).max()))
    eig = _eigvalsh(inertia)
    size = float(np.abs(eig).sum())
    problems = []
    if eig.min() < -tol:
        problems.append(
            f"the inertia tensor is not positive semidefinite, principal moments {eig.tolist()} "
            f"(the negative one is {100 * -eig.min() / size:.3g} % of the trace)"
        )
    if triangle:
        l1, l2, l3 = eig
        if l1 + l2 < l3 - tol:
            by = f" by {100 * (l3 - l1 - l2) / (l1 + l2):.3g} %" if l1 + l2 > 0 else ""
            problems.append(
                f"the principal moments {eig.tolist()} break the triangle inequality{by}: "
                f"{l1:.6g} + {l2:.6g} < {l3:.6g}"
            )
    return problems


def check_inertia(mass: float, inertia: np.ndarray, what: str, triangle: bool = True) -> None:
    """Raise ``ValueError`` naming ``what`` unless ``mass >= 0`` and the rotational inertia
    about the centre of mass is symmetric, positive semidefinite and (``triangle=True``)
    obeys the triangle inequalities of its principal moments (``Ixx + Iyy >= Izz`` and
    permutations), which every real rigid body does (:func:`inertia_violations`)."""
    _check_defined(mass, inertia, what)
    problems = inertia_violations(inertia, triangle)
    if problems:
        raise ValueError(f"{what}: {problems[0]}")


def _eigh(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``eigh`` of the symmetric part of a finite 3x3 matrix, scaled by a power of two first so
    that entries near the float limit do not overflow."""
    scale = math.ldexp(1.0, math.frexp(max(1.0, float(np.abs(matrix).max())))[1] - 1)  # 2^1024 is not a float
    eig, V = np.linalg.eigh(0.5 * (matrix / scale) + 0.5 * (matrix / scale).T)
    return eig * scale, V


def _eigvalsh(matrix: np.ndarray) -> np.ndarray:
    return _eigh(matrix)[0]


class _ReadOnlyArrays:
    """Keeps the arrays of a frozen dataclass read-only when it is unpickled (pickle gives
    arrays back writable)."""

    def __setstate__(self, state: dict) -> None:
        for value in state.values():
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
        self.__dict__.update(state)


@dataclasses.dataclass(frozen=True)
class Mimic:
    """A joint that moves with another (URDF's ``<mimic>``, Pinocchio's mimic joints):
    ``q = multiplier * q_master + offset``.

    Parameters
    ----------
    joint : int
        Index of the master among the robot's joints (``Robot.joints``, every movable
        joint of the tree); the master is not a mimic joint itself.
    multiplier : float
        ``k`` in ``q = k q_master + c`` (default 1), finite.
    offset : float
        ``c`` [rad or m] (default 0), finite.
    """

    joint: int
    multiplier: float = 1.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "joint", as_int(self.joint, "mimic: joint", minimum=0))
        for attr in ("multiplier", "offset"):
            object.__setattr__(self, attr, as_float(getattr(self, attr), f"mimic: {attr}"))


@dataclasses.dataclass(frozen=True, eq=False)
class Joint(_ReadOnlyArrays):
    """One movable joint of the tree.

    Parameters
    ----------
    name : str
    kind : {"revolute", "prismatic"}
    parent : int
        Index of the parent joint (``-1``: the robot's base).
    origin : array_like, shape (4, 4)
        Placement of this joint's frame in the parent joint's frame (at ``q = 0``).
    axis : array_like, shape (3,)
        Unit axis of rotation or translation, in this joint's frame.
    lower, upper : float
        Position limits of ``q`` [rad or m]; ``-inf``/``inf`` for none.
    velocity, effort : float
        Limits of ``|qd|`` and ``|tau|``; ``inf`` for none.
    scale : float
        Transmission: the joint turns or slides by ``scale * q`` (default 1).
    armature : float
        Rotor inertia on the coordinate ``q`` [kg m^2 or kg] (default 0), finite and
        non-negative.
    mimic : Mimic, optional
        This joint moves with another, ``q = multiplier * q_master + offset``, and is
        not a coordinate of the robot (its limits are not coordinate limits); default
        None, an independent joint.
    damping : float
        Viscous friction coefficient on ``q`` [N m s/rad or N s/m] (default 0), finite and
        non-negative: the URDF's ``<dynamics damping>``.
    friction : float
        Coulomb friction on ``q`` [N m or N] (default 0), finite and non-negative: the
        URDF's ``<dynamics friction>``.
    torque_offset : float
        A constant torque the motor supplies on top [N m or N] (default 0), finite.
    acceleration : float
        Limit of ``|qdd|`` [rad/s^2 or m/s^2], positive; ``inf`` (the default) for none: a
        URDF's ``drake:acceleration``.  Used by the planners (``point_to_point``), not the dynamics.
    chart : {None, "planar", "floating"}
        The joint is one coordinate of the chart of a joint of that kind (:func:`chart_joints`, a
        URDF ``planar`` or ``floating`` joint, a mobile base); default None, a joint of its
        own.  Only :func:`~.urdf.to_urdf` reads it, to write an intact chart back as one
        URDF joint; the dynamics are those of the 1-DoF joints.

    Notes
    -----
    ``damping``, ``friction`` and ``torque_offset`` enter the dynamics only through a
    robot's joint model (``Robot(..., joint_model=...)``, :data:`JOINT_MODELS`); without
    one they are carried (and written back to a URDF) but not modelled, as in Pinocchio's
    algorithms.
    """

    name: str
    kind: str
    parent: int
    origin: np.ndarray
    axis: np.ndarray
    lower: float = -math.inf
    upper: float = math.inf
    velocity: float = math.inf
    effort: float = math.inf
    scale: float = 1.0
    armature: float = 0.0
    mimic: Mimic | None = None
    damping: float = 0.0
    friction: float = 0.0
    torque_offset: float = 0.0
    acceleration: float = math.inf
    chart: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"a joint needs a non-empty name, got {self.name!r}")
        what = f"joint {self.name!r}"
        if self.chart is not None and self.chart not in CHARTS:
            raise ValueError(f"{what}: chart must be None or one of {list(CHARTS)}, got {self.chart!r:.60}")
        if self.mimic is not None and not isinstance(self.mimic, Mimic):
            raise ValueError(f"{what}: mimic must be a casadi_manip Mimic or None, got {self.mimic!r:.80}")
        if self.kind not in JOINT_KINDS:
            raise ValueError(f"{what}: unknown kind {self.kind!r}; expected one of {list(JOINT_KINDS)}")
        if (
            isinstance(self.parent, bool)
            or not isinstance(self.parent, (int, np.integer))
            or self.parent < -1
        ):
            raise ValueError(f"{what}: parent must be a joint index or -1, got {self.parent!r}")
        origin = _finite(self.origin, (4, 4), f"{what}: origin")
        R = origin[:3, :3]
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
            raise ValueError(f"{what}: the origin's rotation is not a rotation matrix")
        if not np.allclose(origin[3], [0.0, 0.0, 0.0, 1.0]):
            raise ValueError(f"{what}: the origin's last row must be (0, 0, 0, 1)")
        axis = _finite(self.axis, (3,), f"{what}: axis")
        norm = float(np.linalg.norm(axis))
        if norm < 1e-9:
            raise ValueError(f"{what}: the axis must not be zero")
        for attr in ("lower", "upper", "velocity", "effort", "scale", "armature"):
            object.__setattr__(self, attr, as_float(getattr(self, attr), f"{what}: {attr}", finite=False))
        for attr in ("damping", "friction"):
            object.__setattr__(self, attr, as_float(getattr(self, attr), f"{what}: {attr}", low=0.0))
        object.__setattr__(self, "torque_offset", as_float(self.torque_offset, f"{what}: torque_offset"))
        object.__setattr__(
            self,
            "acceleration",
            as_float(self.acceleration, f"{what}: acceleration", low=0.0, low_open=True, finite=False),
        )
        if not self.lower <= self.upper:
            raise ValueError(f"{what}: lower limit {self.lower} is above the upper limit {self.upper}")
        if not (self.velocity > 0 and self.effort > 0):
            raise ValueError(f"{what}: velocity and effort limits must be positive")
        if not (math.isfinite(self.scale) and self.scale != 0):
            raise ValueError(f"{what}: scale must be finite and non-zero, got {self.scale}")
        if not (math.isfinite(self.armature) and self.armature >= 0):
            raise ValueError(f"{what}: armature must be finite and non-negative, got {self.armature}")
        object.__setattr__(self, "parent", int(self.parent))
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "axis", axis / norm)
        origin.setflags(write=False)
        self.axis.setflags(write=False)


def plane_axes(normal) -> np.ndarray:
    """The axes ``(e1, e2, n)`` (rows, right-handed and orthonormal) of the chart of a planar
    joint of ``normal``: ``e1`` the x axis projected on the plane (the y axis where x is
    the normal), ``e2 = n x e1``.

    Parameters
    ----------
    normal : array_like, shape (3,)
        The plane's normal (non-zero; normalized here).
    """
    n = _finite(normal, (3,), "planar joint: axis")
    norm = float(np.linalg.norm(n))
    if norm < 1e-9:
        raise ValueError("planar joint: the axis (the plane's normal) must not be zero")
    n = n / norm
    e1 = np.array([1.0, 0.0, 0.0]) - n[0] * n
    if np.linalg.norm(e1) < 1e-6:  # x is (nearly) the normal
        e1 = np.array([0.0, 1.0, 0.0]) - n[1] * n
    e1 = snap(e1 / np.linalg.norm(e1))
    return np.array([e1, snap(np.cross(n, e1)), n])


def chart_joints(
    kind: str, name: str, parent: int, first: int, origin, body: Body, normal=(0.0, 0.0, 1.0)
) -> tuple[tuple[Joint, ...], tuple[Body, ...]]:
    """The 1-DoF joints and bodies of the chart of a planar or floating joint (module docstring).

    Parameters
    ----------
    kind : {"planar", "floating"}
        The joint's kind (:data:`CHARTS`).
    name : str
        The joint's name; the chart's joints are ``<name>_<suffix>`` (:data:`CHARTS`).
    parent : int
        Index of the joint the chart hangs from (``-1``: the base).
    first : int
        Index the chart's first joint has in the tree (the others follow it).
    origin : array_like, shape (4, 4)
        The joint frame in the parent's, the first chart joint's origin (the others have
        the identity).
    body : Body
        The body the joint moves, on the chart's last joint.
    normal : array_like, shape (3,)
        A planar joint's normal in its frame (:func:`plane_axes`); not used by a floating one.

    Returns
    -------
    joints : tuple of Joint
        ``x, y, yaw`` (planar) or ``x, y, z, yaw, pitch, roll`` (floating), each a child of
        the one before, with ``chart=kind``; no limits but the floating pitch's
        ``[-pi/2, pi/2]``.
    bodies : tuple of Body
        Massless bodies named like their joints, then ``body``.
    """
    suffixes = CHARTS[as_choice(kind, "kind", CHARTS)]
    eye = np.eye(3)
    motions: tuple[tuple[str, np.ndarray], ...]
    if kind == "planar":
        e1, e2, n = plane_axes(normal)
        motions = (("prismatic", e1), ("prismatic", e2), ("revolute", n))
    else:
        motions = (*(("prismatic", eye[k]) for k in range(3)), *(("revolute", eye[k]) for k in (2, 1, 0)))
    joints = []
    for k, (suffix, (motion, axis)) in enumerate(zip(suffixes, motions, strict=True)):
        pitch = kind == "floating" and suffix == "pitch"
        joints.append(
            Joint(
                f"{name}_{suffix}",
                motion,
                parent if k == 0 else first + k - 1,
                origin if k == 0 else np.eye(4),
                axis,
                lower=-math.pi / 2 if pitch else -math.inf,
                upper=math.pi / 2 if pitch else math.inf,
                chart=kind,
            )
        )
    bodies = (*(Body(j.name, 0.0) for j in joints[:-1]), body)
    return tuple(joints), bodies


def mimic_coupling(joints) -> tuple[tuple[int, ...], np.ndarray, np.ndarray]:
    """The coordinates of a tree whose joints may mimic others, and how every joint follows them.

    The independent joints (no :class:`Mimic`) are the coordinates ``q``, in tree order;
    every joint's displacement is ``q_all = S q + c`` (so ``qd_all = S qd``), where row ``i``
    of ``S`` is a unit vector for an independent joint and ``multiplier`` times one for a
    mimic joint, and ``c`` holds the offsets.

    Parameters
    ----------
    joints : sequence of Joint
        Every movable joint of the tree.

    Returns
    -------
    coordinates : tuple of int
        Indices in ``joints`` of the independent joints.
    S : ndarray, shape (len(joints), len(coordinates))
    c : ndarray, shape (len(joints),)

    Raises
    ------
    ValueError
        Naming the joint whose mimic names no joint of the tree, itself, or another mimic
        joint (give the root master: ``q = k2 (k1 q0 + c1) + c2`` is ``k2 k1 q0 + k2 c1 + c2``).
    """
    joints = tuple(joints)
    coordinates = tuple(i for i, j in enumerate(joints) if j.mimic is None)
    column = {i: k for k, i in enumerate(coordinates)}
    S, c = np.zeros((len(joints), len(coordinates))), np.zeros(len(joints))
    for i, j in enumerate(joints):
        if j.mimic is None:
            S[i, column[i]] = 1.0
            continue
        master, what = j.mimic.joint, f"joint {j.name!r}"
        if master >= len(joints):
            raise ValueError(f"{what} mimics joint index {master}, but the robot has {len(joints)} joints")
        if master == i:
            raise ValueError(f"{what} mimics itself")
        if master not in column:
            raise ValueError(
                f"{what} mimics {joints[master].name!r}, which is a mimic joint itself; give the master "
                "of that one, with q = k2 (k1 q0 + c1) + c2 = k2 k1 q0 + (k2 c1 + c2)"
            )
        S[i, column[master]], c[i] = j.mimic.multiplier, j.mimic.offset
    return coordinates, S, c


@dataclasses.dataclass(frozen=True, eq=False)
class Body(_ReadOnlyArrays):
    """The rigid body moved by a joint: mass [kg], centre of mass [m] and the rotational
    inertia about the centre of mass [kg m^2], both in the joint frame.

    The mass must be finite and non-negative and the inertia symmetric.  A tensor that is
    not positive semidefinite (beyond rounding, :func:`inertia_violations`) is kept as it
    is with an :class:`InertiaWarning`, as Pinocchio keeps it.  The triangle inequality
    of the principal moments is not checked here, because the paper's idealized links
    (``diag(0, 0, I)``) break it; :meth:`is_physical` tells.
    """

    name: str
    mass: float
    com: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((3, 3)))

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"a body needs a non-empty name, got {self.name!r}")
        what = f"body {self.name!r}"
        mass = as_float(self.mass, f"{what}: mass", finite=False)
        com = _finite(self.com, (3,), f"{what}: com")
        inertia = _finite(self.inertia, (3, 3), f"{what}: inertia")
        _check_defined(mass, inertia, what)
        for problem in inertia_violations(inertia, triangle=False):
            warnings.warn(f"{what}: {problem}", InertiaWarning, stacklevel=3)
        inertia = 0.5 * (inertia + inertia.T)
        object.__setattr__(self, "mass", mass)
        object.__setattr__(self, "com", com)
        object.__setattr__(self, "inertia", inertia)
        com.setflags(write=False)
        inertia.setflags(write=False)

    def is_physical(self) -> bool:
        """Whether the inertia is positive semidefinite and its principal moments obey the
        triangle inequality (a real rigid body), up to rounding (:func:`inertia_violations`)."""
        return not self.violations()

    def violations(self) -> list[str]:
        """What makes this body's inertia one no rigid body has (:func:`inertia_violations`)."""
        return inertia_violations(self.inertia)

    def parameters(self) -> np.ndarray:
        """The 10 standard parameters (:func:`body_parameters`)."""
        return body_parameters(self.mass, self.com, self.inertia)

    def merged(self, other: Body, placement: np.ndarray) -> Body:
        """This body with ``other`` rigidly attached at ``placement`` (4x4, other's frame in
        this one): the union of the two, as a fixed joint merges its child.

        Parameters
        ----------
        other : Body
            The body attached.
        placement : ndarray, shape (4, 4)
            Its frame in this body's.
        """
        p_other = transform_parameters(other.parameters(), placement)
        return body_from_parameters(self.name, self.parameters() + p_other, strict=False)


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def body_parameters(mass: float, com, inertia_com) -> np.ndarray:
    """``(m, m cx, m cy, m cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz)`` with the rotational inertia
    about the frame origin, ``I_o = I_c + m (|c|^2 1 - c c^T)`` (Pinocchio's order)."""
    c = np.asarray(com, dtype=float)
    I = np.asarray(inertia_com, dtype=float) - mass * _skew(c) @ _skew(c)
    return np.array([mass, *(mass * c), I[0, 0], I[0, 1], I[1, 1], I[0, 2], I[1, 2], I[2, 2]])


def _inertia_from(pi: np.ndarray) -> np.ndarray:
    return np.array([[pi[4], pi[5], pi[7]], [pi[5], pi[6], pi[8]], [pi[7], pi[8], pi[9]]])


def transform_parameters(pi: np.ndarray, placement: np.ndarray) -> np.ndarray:
    """The 10 parameters of a body given in frame B, expressed in frame A (``placement`` = A_T_B)."""
    R, t = placement[:3, :3], placement[:3, 3]
    m, h, I_o = pi[0], pi[1:4], _inertia_from(pi)
    h_a = R @ h + m * t
    # I about A's origin = R I_B R^T - m [t]x^2 - [t]x [Rh]x - [Rh]x [t]x
    Rh = R @ h
    I_a = R @ I_o @ R.T - m * _skew(t) @ _skew(t) - _skew(t) @ _skew(Rh) - _skew(Rh) @ _skew(t)
    return np.array([m, *h_a, I_a[0, 0], I_a[0, 1], I_a[1, 1], I_a[0, 2], I_a[1, 2], I_a[2, 2]])


def body_from_parameters(name: str, pi, strict: bool = True) -> Body:
    """The :class:`Body` of 10 standard parameters.

    ``ValueError`` for a negative mass, a first moment without mass and, if ``strict``
    (default), an inertia about the centre of mass that is not positive semidefinite;
    ``strict=False`` keeps such an inertia with an :class:`InertiaWarning` (the union of
    bodies a URDF's fixed joints merge, one of which may be so).
    """
    pi = _finite(pi, (N_BODY_PARAMETERS,), f"body {name!r}: parameters")
    m = pi[0]
    if m < 0:
        raise ValueError(f"body {name!r}: the mass must be non-negative, got {m}")
    c = pi[1:4] / m if m > 0 else np.zeros(3)
    if m == 0 and np.any(pi[1:4] != 0):
        raise ValueError(f"body {name!r}: a massless body cannot have a first moment {pi[1:4].tolist()}")
    I_o = _inertia_from(pi)
    with np.errstate(over="ignore", invalid="ignore"):
        I_c = I_o + m * _skew(c) @ _skew(c)
    if not np.all(np.isfinite(I_c)):
        raise ValueError(
            f"body {name!r}: parameters {pi.tolist()} overflow the inertia about the centre of mass"
        )
    # Shifting to the centre of mass cancels terms of size m |c|^2, which may dwarf I_c:
    # clip the eigenvalues that rounding at that size made negative.
    eig, V = _eigh(I_c)
    rounding = _TOL * max(1.0, float(np.abs(I_o).max()), m * float(c @ c))
    if -rounding <= eig.min() < -_TOL * max(1.0, float(np.abs(I_c).max())):
        I_c = V @ np.diag(np.maximum(eig, 0.0)) @ V.T
    if strict:
        check_inertia(m, I_c, f"body {name!r}", triangle=False)
    return Body(name, m, c, I_c)


@dataclasses.dataclass(frozen=True, eq=False)
class Tool(_ReadOnlyArrays):
    """The frame where the tool sits and the external wrench acts.

    ``joint`` is the index of the joint whose frame carries it (``-1``: the base);
    ``placement`` (4x4) is the tool frame in that joint frame.
    """

    name: str
    joint: int
    placement: np.ndarray = dataclasses.field(default_factory=lambda: np.eye(4))

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"a tool needs a non-empty name, got {self.name!r}")
        if isinstance(self.joint, bool) or not isinstance(self.joint, (int, np.integer)) or self.joint < -1:
            raise ValueError(f"tool {self.name!r}: joint must be a joint index or -1, got {self.joint!r}")
        object.__setattr__(self, "joint", int(self.joint))
        placement = _finite(self.placement, (4, 4), f"tool {self.name!r}: placement")
        object.__setattr__(self, "placement", placement)
        placement.setflags(write=False)
