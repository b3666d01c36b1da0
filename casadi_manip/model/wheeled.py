"""Wheeled bases: the no-slip constraints of a planar base's wheels, and the constrained model.

A wheeled mobile manipulator is a :class:`~casadi_manip.model.robot.Robot` whose base moves on
a plane through three 1-DoF joints (the chart of a planar root joint,
``Robot.from_urdf(..., root_joint="planar")``): ``root_x``, ``root_y`` (prismatic) and
``root_yaw`` (revolute about the plane's normal), ``q = (x, y, yaw)`` and ``qd`` their rates in
the world.  The wheels are revolute joints on the chassis (children of the yaw joint).  Rolling
without slipping ties the base's rates to the wheels' (:class:`DifferentialDrive`,
:class:`Omnidirectional`): ``A(q) qd = 0``, or ``qd = G(q) nu`` with the pseudo-velocities
``nu`` (the independent wheel rates, then every other joint's rate), ``A G = 0``.  Projecting
``M qdd + h = S^T tau + A^T lambda`` on the motions the constraints allow gives
(:class:`WheeledRobot`)::

    Mr(q) nudot + hr(q, nu) = Br tau,    Mr = G^T M G,    hr = G^T (M Gdot nu + h(q, G nu)),

with ``tau`` the torques of the wheels and of the other joints (the base's ``x, y, yaw`` are
not actuated: the ground pushes them, through ``lambda``, which does no work).

Frames and signs.  The *heading frame* rotates with the chassis: its x axis is the direction of
``root_x`` at ``yaw = 0`` (forward), its y axis that of ``root_y`` (to the left), its z axis the
normal (up), the yaw axis.  For the planar root of a URDF (normal z) it is the chassis link's own
frame.
Every wheel turns about the heading frame's lateral (y) axis (within 1e-3 rad, the rounding of a
URDF's ``rpy="1.57 0 0"``); its forward-driving rate is
``omega = s scale qd_wheel`` with ``s = +1`` when the joint's axis points to the left (then a
positive joint rate drives forward: the contact point of a wheel of radius ``r`` turning at
``omega`` about ``+y`` moves at ``-r omega`` along x, the chassis at ``+r omega``) and ``s = -1``
when it points to the right.  The kinematics are written about the centre of the wheels (the
mean of the wheel joints' positions in the plane), which need not be the chassis frame's origin.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
import re
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._budget import check_memory
from .._casadi_errors import casadi_reason
from .._checks import NumericalError, as_instance, as_positive, as_vector, check_finite, real_array
from .dynamics import check_mass_matrix
from .lagrangian import spd_reciprocal_condition, spd_solve
from .reduced import ReducedModel
from .robot import Robot

__all__ = ["PLANAR_ROOT", "DifferentialDrive", "Omnidirectional", "WheeledRobot", "WheeledTrajectory"]

#: The names of the planar root's joints, ``Robot.from_urdf(..., root_joint="planar")``'s.
PLANAR_ROOT = ("root_x", "root_y", "root_yaw")
#: Tolerance of the geometric checks of the base's axes [1] and of the wheels' sides [m].
_TOL = 1e-9
#: How far from the lateral axis a wheel's axis may be, the sine of the angle: a URDF's
#: ``rpy="1.57 0 0"`` for pi/2 tilts it by 8e-4; the constraints take it as lateral.
_AXIS_TOL = 1e-3
#: A rate [rad/s or m/s] beyond this means a simulation diverged.
_DIVERGED = 1e6
#: cvodes steps allowed within one output interval.
_MAX_NUM_STEPS = 100000
#: How far inside its piece of a run the torques are read, as a share of the piece.
_EDGE = 1e-12


def _joint_name(value: Any, name: str) -> str:
    """``value`` if it is a non-empty string, else ``ValueError`` naming ``name``."""
    if not isinstance(value, str) or not value:
        raise ValueError(f"{name} must be a joint name (a non-empty string), got {value!r:.60}")
    return value


def _names(value: Any, n: int, name: str) -> tuple[str, ...]:
    """``value`` as ``n`` joint names (a list or tuple), else ``ValueError`` naming ``name``."""
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise ValueError(f"{name} must be a sequence of {n} joint names, got {value!r:.80}")
    return tuple(_joint_name(v, f"{name}[{k}]") for k, v in enumerate(value))


def _check_distinct(kind: str, wheels: tuple[tuple[str, str], ...], base: tuple[str, ...]) -> None:
    """``ValueError`` naming the argument if a wheel is a base joint or another wheel, or the base
    names one joint twice."""
    if len(set(base)) != 3:
        raise ValueError(f"{kind} base must name three different joints (x, y, yaw), got {base}")
    seen: dict[str, str] = {}
    for argument, joint in wheels:
        if joint in base:
            raise ValueError(
                f"{kind} {argument}: {joint!r} is one of the base's joints (base={base}); a wheel is a "
                "joint of its own, on the chassis"
            )
        if joint in seen:
            raise ValueError(f"{kind} {argument}: {joint!r} is already the wheel {seen[joint]}")
        seen[joint] = argument


@dataclasses.dataclass(frozen=True)
class _Kinematics:
    """The constant matrices of a wheel layout, in the heading frame about the wheels' centre.

    ``u = forward @ omega``: the centre's ``(vx, vy, yawdot)`` from the forward-driving wheel
    rates ``omega``; ``slip @ u + rolling @ omega``: the no-slip residuals [m/s];
    ``omega = independent @ omega[:n_i]``: every wheel's rate from the independent ones."""

    forward: np.ndarray
    slip: np.ndarray
    rolling: np.ndarray
    independent: np.ndarray


@dataclasses.dataclass(frozen=True, kw_only=True)
class DifferentialDrive:
    """Two driven wheels on one axle of a planar base: the no-slip constraints.

    In the heading frame (module docstring), about the axle's centre (midway between the two
    wheel joints)::

        v = r (omega_L + omega_R) / 2,    v_lateral = 0,    yawdot = r (omega_R - omega_L) / w,

    with ``omega`` the wheels' forward-driving rates (``+1`` or ``-1`` times the joint rate, by the
    side the joint's axis points to: a positive rate of a joint whose axis points left drives
    forward).  As :meth:`WheeledRobot.constraint_violation` residuals, the slip speeds [m/s]:
    of the left wheel's contact point along the heading, ``v - w yawdot / 2 - r omega_L``, of the
    right one's, ``v + w yawdot / 2 - r omega_R``, and the axle's lateral speed.

    Parameters
    ----------
    left, right : str
        The wheel joints (revolute, on the chassis, turning about its lateral axis); the left
        one sits to the left of the right one.
    radius : float
        The wheel radius ``r`` [m], positive.
    track : float
        The distance ``w`` between the wheels' contact points [m], positive.
    base : tuple of str
        The base's ``(x, y, yaw)`` joints (default :data:`PLANAR_ROOT`).

    Raises
    ------
    ValueError
        Naming the argument: a name that is not a non-empty string, a wheel that is a base joint
        or the other wheel, a radius or track that is not positive and finite.
    """

    left: str
    right: str
    radius: float
    track: float
    base: tuple[str, str, str] = PLANAR_ROOT

    def __post_init__(self) -> None:
        kind = type(self).__name__
        _joint_name(self.left, f"{kind} left")
        _joint_name(self.right, f"{kind} right")
        object.__setattr__(self, "radius", as_positive(self.radius, f"{kind} radius"))
        object.__setattr__(self, "track", as_positive(self.track, f"{kind} track"))
        object.__setattr__(self, "base", _names(self.base, 3, f"{kind} base"))
        _check_distinct(kind, self.wheel_arguments, self.base)

    @property
    def wheel_arguments(self) -> tuple[tuple[str, str], ...]:
        """``(argument, joint)`` of each wheel, in the order of the wheel rates."""
        return (("left", self.left), ("right", self.right))

    @property
    def wheels(self) -> tuple[str, ...]:
        """The wheel joints, in the order of the wheel rates and torques."""
        return (self.left, self.right)

    @property
    def n_independent(self) -> int:
        """Independent wheel rates: 2."""
        return 2

    def _kinematics(self, positions: np.ndarray) -> _Kinematics:
        """The layout's matrices; ``positions`` (heading frame, about the centre) checked."""
        (_, y_left), (_, y_right) = positions
        if y_left < y_right - _TOL:
            raise ValueError(
                f"DifferentialDrive left: the joint {self.left!r} sits to the right of {self.right!r} "
                f"(lateral positions {y_left + 0.0:.6g} and {y_right + 0.0:.6g} m about the axle's centre); "
                "swap left and right"
            )
        r, w = self.radius, self.track
        return _Kinematics(
            forward=np.array([[r / 2, r / 2], [0.0, 0.0], [-r / w, r / w]]),
            slip=np.array([[1.0, 0.0, -w / 2], [1.0, 0.0, w / 2], [0.0, 1.0, 0.0]]),
            rolling=np.array([[-r, 0.0], [0.0, -r], [0.0, 0.0]]),
            independent=np.eye(2),
        )


@dataclasses.dataclass(frozen=True, kw_only=True)
class Omnidirectional:
    """Four mecanum wheels (rollers at 45 degrees) at the corners of a rectangle: the no-slip
    constraints of an omnidirectional base.

    The wheels, in this order: front-left (1), front-right (2), rear-left (3), rear-right (4), at
    ``(a, b), (a, -b), (-a, b), (-a, -b)`` about the centre in the heading frame.  The roller in
    contact with the ground of wheels 1 and 4 runs along ``(1, -1) / sqrt(2)`` (forward-right), that
    of wheels 2 and 3 along ``(1, 1) / sqrt(2)`` (seen from above, the upper rollers form an X).
    With ``omega_i`` the forward-driving rates (signs as :class:`DifferentialDrive`'s) and
    ``(vx, vy, yawdot)`` the centre's velocity in the heading frame (``vy`` to the left)::

        vx     = r (omega_1 + omega_2 + omega_3 + omega_4) / 4
        vy     = r (-omega_1 + omega_2 + omega_3 - omega_4) / 4
        yawdot = r (-omega_1 + omega_2 - omega_3 + omega_4) / (4 (a + b))

    and, four wheels for three base rates, ``omega_1 + omega_2 = omega_3 + omega_4``: the rate of
    wheel 4 follows from the others'.  Pure sideways motion to the left at ``vy`` is
    ``omega = (-1, 1, 1, -1) vy / r``.  The :meth:`WheeledRobot.constraint_violation` residuals are
    each contact point's slip speed along its roller's axis, ``(vx_i -+ vy_i - r omega_i) /
    sqrt(2)`` [m/s] (``-`` for wheels 1 and 4) with ``(vx_i, vy_i)`` the wheel centre's velocity.

    Parameters
    ----------
    wheels : sequence of 4 str
        The wheel joints, front-left, front-right, rear-left, rear-right (revolute, on the
        chassis, turning about its lateral axis).
    radius : float
        The wheel radius ``r`` [m], positive.
    half_length : float
        ``a``, half the distance between the front and rear axles [m], positive.
    half_width : float
        ``b``, half the distance between the left and right wheels [m], positive.
    base : tuple of str
        The base's ``(x, y, yaw)`` joints (default :data:`PLANAR_ROOT`).

    Raises
    ------
    ValueError
        Naming the argument, as :class:`DifferentialDrive`.
    """

    wheels: tuple[str, str, str, str]
    radius: float
    half_length: float
    half_width: float
    base: tuple[str, str, str] = PLANAR_ROOT

    #: The wheels' corners, (sign of x, sign of y) about the centre.
    _CORNERS = ((1, 1), (1, -1), (-1, 1), (-1, -1))
    _PLACES = ("front-left", "front-right", "rear-left", "rear-right")

    def __post_init__(self) -> None:
        kind = type(self).__name__
        object.__setattr__(self, "wheels", _names(self.wheels, 4, f"{kind} wheels"))
        object.__setattr__(self, "radius", as_positive(self.radius, f"{kind} radius"))
        object.__setattr__(self, "half_length", as_positive(self.half_length, f"{kind} half_length"))
        object.__setattr__(self, "half_width", as_positive(self.half_width, f"{kind} half_width"))
        object.__setattr__(self, "base", _names(self.base, 3, f"{kind} base"))
        _check_distinct(kind, self.wheel_arguments, self.base)

    @property
    def wheel_arguments(self) -> tuple[tuple[str, str], ...]:
        """``(argument, joint)`` of each wheel, in the order of the wheel rates."""
        return tuple((f"wheels[{k}]", joint) for k, joint in enumerate(self.wheels))

    @property
    def n_independent(self) -> int:
        """Independent wheel rates: 3 (wheel 4's follows)."""
        return 3

    def _kinematics(self, positions: np.ndarray) -> _Kinematics:
        """The layout's matrices; ``positions`` (heading frame, about the centre) checked."""
        for k, ((sx, sy), (x, y)) in enumerate(zip(self._CORNERS, positions, strict=True)):
            if sx * x < -_TOL or sy * y < -_TOL:
                raise ValueError(
                    f"Omnidirectional wheels[{k}]: the joint {self.wheels[k]!r} is not the {self._PLACES[k]} "
                    f"wheel: it sits at ({x + 0.0:.6g}, {y + 0.0:.6g}) m about the wheels' centre (x forward, "
                    "y to the left); give the wheels in the order front-left, front-right, rear-left, rear-right"
                )
        r, k_ = self.radius, self.half_length + self.half_width
        h = 1.0 / math.sqrt(2.0)
        return _Kinematics(
            forward=r
            / 4
            * np.array([[1.0, 1.0, 1.0, 1.0], [-1.0, 1.0, 1.0, -1.0], np.array([-1.0, 1.0, -1.0, 1.0]) / k_]),
            slip=h * np.array([[1.0, -1.0, -k_], [1.0, 1.0, k_], [1.0, 1.0, -k_], [1.0, -1.0, k_]]),
            rolling=-r * h * np.eye(4),
            independent=np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, -1.0]]),
        )


_BASES = (DifferentialDrive, Omnidirectional)


@dataclasses.dataclass(frozen=True)
class WheeledTrajectory:
    """A run of :meth:`WheeledRobot.simulate`, sampled at the times ``t`` (shape ``(N,)``).

    Attributes
    ----------
    t : ndarray, shape (N,)
        Times [s], from 0 to ``t_final``.
    q : ndarray, shape (N, n_q)
        Joint positions (``joint_names``).
    nu : ndarray, shape (N, n_nu)
        Pseudo-velocities (``pseudo_velocity_names``).
    qd : ndarray, shape (N, n_q)
        Joint rates, ``G(q) nu``.
    tau : ndarray, shape (N, n_act)
        The torques applied (``actuated_names``).
    joint_names, pseudo_velocity_names, actuated_names : tuple of str
    """

    t: np.ndarray
    q: np.ndarray
    nu: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    joint_names: tuple[str, ...]
    pseudo_velocity_names: tuple[str, ...]
    actuated_names: tuple[str, ...]


class WheeledRobot:
    """A robot on a wheeled base: its dynamics under the wheels' no-slip constraints.

    The state is ``(q, nu)``: the robot's joint positions (``n_q = robot.n_dof``, the base's
    ``x, y, yaw`` included) and the pseudo-velocities ``nu`` (``n_nu``): the independent wheel
    rates (both wheels of a :class:`DifferentialDrive`, the first three of an
    :class:`Omnidirectional`), then the rate of every joint that is neither a base joint nor a
    wheel, in the robot's order (the "arm"; a passive joint gets a zero torque).  The joint rates
    are ``qd = G(q) nu`` and the no-slip residuals ``A(q) qd`` (``A G = 0``).  The reduced
    dynamics (module docstring) ``Mr(q) nudot + hr(q, nu) = Br tau`` take the torques ``tau`` of
    every wheel (in the base's order) and then of the arm's joints (``actuated_names``); ``Br``
    is constant.  ``hr`` is ``G^T`` times the robot's inverse dynamics at ``(q, G nu, Gdot nu)``
    (one recursive Newton-Euler pass), with ``Gdot nu`` the derivative of ``G(q) nu`` along
    ``qd = G nu`` by automatic differentiation; so it holds the joint model's friction and the
    tool wrench's ``J^T F`` where the robot has them.

    The named CasADi Functions (``functions``) are built once, with the robot's inertial
    parameters ``p`` as an input: ``velocity_map(q) -> G``, ``joint_velocities(q, nu) -> qd``,
    ``constraint_matrix(q) -> A``, ``mass_matrix(q, p) -> Mr``, ``bias(q, nu, F, p) -> hr``,
    ``forward_dynamics(q, nu, tau, F, p) -> nudot``, ``state_derivative(x, tau, F, p) -> xdot``
    (``x = (q, nu)``, not interleaved), ``energy(q, nu, p) -> (T, U, E)`` and
    ``mass_matrix_rcond(q, p) -> rcond``.

    Parameters
    ----------
    robot : Robot
        The robot, with the base's three joints (the chart of a planar root: see
        :meth:`from_urdf`) and the wheels.
    base : DifferentialDrive or Omnidirectional
        The wheels and their kinematics.

    Attributes
    ----------
    robot : Robot
    base : DifferentialDrive or Omnidirectional
    n_q, n_nu, n_act : int
        The lengths of ``q``, ``nu`` and ``tau``.
    joint_names, pseudo_velocity_names, actuated_names : tuple of str
        The names of ``q`` (the robot's), ``nu`` and ``tau``.
    input_matrix : ndarray, shape (n_nu, n_act)
        ``Br``.

    Raises
    ------
    ValueError
        Naming the argument of ``base`` (``left``, ``wheels[2]``, ``base``, ...): a joint the robot
        does not have among its coordinates (the message lists them), base joints that are not
        ``x, y`` prismatic and ``yaw`` revolute, each the parent of the next and the first on the
        robot's base, with scale 1 and orthonormal right-handed axes; a wheel that is prismatic,
        not a child of the yaw joint, does not turn about the heading frame's lateral axis, or sits
        on the wrong side (corner) of the wheels' centre.

    Examples
    --------
    >>> import casadi_manip as cm
    >>> drive = cm.DifferentialDrive(left="wheel_l", right="wheel_r", radius=0.1, track=0.5)
    >>> drive.wheels, drive.base
    (('wheel_l', 'wheel_r'), ('root_x', 'root_y', 'root_yaw'))

    ``cm.WheeledRobot(robot, drive)`` then constrains a robot that has those joints, and
    ``cm.WheeledRobot.from_urdf("cart.urdf", drive)`` one read from a URDF (docs/mobile.md).
    """

    def __init__(self, robot: Robot, base: DifferentialDrive | Omnidirectional) -> None:
        self.robot = robot = as_instance(robot, Robot, "robot")
        self.base = base = as_instance(base, _BASES, "base")
        names = robot.joint_names
        tree = {j.name: i for i, j in enumerate(robot.joints)}
        kind = type(base).__name__

        def coordinate(joint: str, argument: str) -> int:
            if joint not in names:
                mimic = " (a mimic joint is not a coordinate)" if joint in tree else ""
                raise ValueError(
                    f"{kind} {argument}: the robot has no joint {joint!r}{mimic}; its joints are {list(names)}"
                )
            return names.index(joint)

        base_index = tuple(coordinate(j, "base") for j in base.base)
        C = self._check_base(kind, base.base, tree)
        wheel_index, sigma, positions = [], [], []
        for argument, joint in base.wheel_arguments:
            wheel_index.append(coordinate(joint, argument))
            s, position = self._check_wheel(kind, argument, robot.joints[tree[joint]], tree[base.base[2]], C)
            sigma.append(s)
            positions.append(position)
        centre = np.mean(positions, axis=0)
        kin = base._kinematics(np.array(positions) - centre)
        arm = tuple(i for i in range(robot.n_dof) if i not in base_index and i not in wheel_index)
        n_i = base.n_independent
        self.n_q, self.n_nu, self.n_act = robot.n_dof, n_i + len(arm), len(wheel_index) + len(arm)
        self.joint_names = names
        self.pseudo_velocity_names = tuple(names[i] for i in wheel_index[:n_i]) + tuple(names[i] for i in arm)
        self.actuated_names = tuple(names[i] for i in wheel_index) + tuple(names[i] for i in arm)
        self._build(base_index, tuple(wheel_index), arm, np.array(sigma), centre, kin)

    def __reduce__(self):
        # The SX Functions cannot be pickled: built again from the robot and the base.
        return WheeledRobot, (self.robot, self.base)

    def __repr__(self) -> str:
        return (
            f"WheeledRobot({self.robot.name!r}, {type(self.base).__name__}, n_q={self.n_q}, n_nu={self.n_nu})"
        )

    @functools.cached_property
    def reduced(self) -> ReducedModel:
        """The reduced dynamics in the wheel and arm coordinates ``theta`` (``theta' = nu``), with a
        robot's interface for the identification: :class:`~casadi_manip.model.reduced.ReducedModel`
        (built once, on first use).

        Raises
        ------
        ValueError
            On a tilted floor (gravity not along the yaw axis).
        """
        return ReducedModel(self)

    # ------------------------------------------------------------------ checks
    def _check_base(self, kind: str, base: tuple[str, ...], tree: dict[str, int]) -> np.ndarray:
        """Check the base's joints; return ``C = E^T R2 R3``, which takes a vector of the chassis
        (yaw joint) frame to the heading frame (``E``: the plane's axes ``x, y, n`` as columns, in
        the first joint's frame; ``R2``, ``R3`` the rotations of the y and yaw joints' origins)."""
        joints = [self.robot.joints[tree[name]] for name in base]
        for joint, role, want in zip(
            joints, ("x", "y", "yaw"), ("prismatic", "prismatic", "revolute"), strict=True
        ):
            if joint.kind != want:
                raise ValueError(
                    f"{kind} base: the {role} joint {joint.name!r} is {joint.kind}; the base's x and y joints "
                    "are prismatic and its yaw joint revolute (a planar root joint's chart)"
                )
            if joint.scale != 1.0:
                raise ValueError(
                    f"{kind} base: the {role} joint {joint.name!r} has scale {joint.scale:g}; the base's joints "
                    "move by their coordinates (scale 1)"
                )
        jx, jy, jyaw = joints
        for child, parent, index in ((jx, None, -1), (jy, jx, tree[jx.name]), (jyaw, jy, tree[jy.name])):
            if child.parent != index:
                on = "the robot's base" if parent is None else f"{parent.name!r}"
                raise ValueError(
                    f"{kind} base: the joint {child.name!r} must hang on {on}, the base's joints being a chain "
                    "x, y, yaw from the robot's base (a planar root joint's chart)"
                )
        R2, R3 = jy.origin[:3, :3], jyaw.origin[:3, :3]
        E = np.column_stack([jx.axis, R2 @ jy.axis, R2 @ R3 @ jyaw.axis])
        if not np.allclose(E.T @ E, np.eye(3), rtol=0, atol=_TOL) or np.linalg.det(E) < 0:
            raise ValueError(
                f"{kind} base: the axes of {jx.name!r}, {jy.name!r} and {jyaw.name!r} are not orthonormal and "
                f"right-handed (x, y and the yaw axis their normal), got {np.round(E.T, 12).tolist()}"
            )
        return E.T @ R2 @ R3

    @staticmethod
    def _check_wheel(
        kind: str, argument: str, joint, chassis: int, C: np.ndarray
    ) -> tuple[float, np.ndarray]:
        """Check a wheel joint; return its rate's factor ``s scale`` (the forward-driving rate per
        unit of joint rate) and its position in the plane (heading frame)."""
        if joint.kind != "revolute":
            raise ValueError(
                f"{kind} {argument}: the joint {joint.name!r} is {joint.kind}; a wheel is a revolute "
                "(or continuous) joint"
            )
        if joint.parent != chassis:
            raise ValueError(
                f"{kind} {argument}: the joint {joint.name!r} does not hang on the chassis (the base's yaw "
                "joint); a wheel's axis is fixed in the chassis"
            )
        axis = C @ joint.origin[:3, :3] @ joint.axis
        if math.hypot(axis[0], axis[2]) > _AXIS_TOL:
            raise ValueError(
                f"{kind} {argument}: the joint {joint.name!r} turns about {np.round(axis, 12).tolist()} in the "
                "heading frame (x forward, y to the left, z up); a wheel turns about the lateral axis "
                f"(0, +-1, 0), within {_AXIS_TOL:g} rad"
            )
        return joint.scale * math.copysign(1.0, axis[1]), (C @ joint.origin[:3, 3])[:2]

    # ---------------------------------------------------------------- building
    def _build(self, base_index, wheel_index, arm, sigma, centre, kin: _Kinematics) -> None:
        robot, n, n_nu, n_i = self.robot, self.n_q, self.n_nu, self.base.n_independent
        ix, iy, iyaw = base_index
        q, qd, nu = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("nu", n_nu)
        tau, F, p = (
            ca.SX.sym("tau", self.n_act),
            ca.SX.sym("F", robot.n_wrench),
            ca.SX.sym("p", robot.n_params),
        )
        c, s = ca.cos(q[iyaw]), ca.sin(q[iyaw])
        cx, cy = float(centre[0]), float(centre[1])
        # qd = G(q) nu: the wheels' forward-driving rates, the centre's velocity, the chassis origin's.
        omega = ca.DM(kin.independent) @ (ca.DM(sigma[:n_i]) * nu[:n_i])
        u = ca.DM(kin.forward) @ omega
        vx, vy = u[0] + cy * u[2], u[1] - cx * u[2]
        rates = ca.SX.zeros(n)
        rates[ix], rates[iy], rates[iyaw] = c * vx - s * vy, s * vx + c * vy, u[2]
        for k, i in enumerate(wheel_index):
            rates[i] = omega[k] / sigma[k]
        for k, i in enumerate(arm):
            rates[i] = nu[n_i + k]
        G = ca.jacobian(rates, nu)
        # A(q) qd: the slip speeds of the contact points from the centre's velocity and the wheels'.
        ox, oy, yawdot = c * qd[ix] + s * qd[iy], -s * qd[ix] + c * qd[iy], qd[iyaw]
        centre_velocity = ca.vertcat(ox - cy * yawdot, oy + cx * yawdot, yawdot)
        wheel_rates = ca.vertcat(*(sigma[k] * qd[i] for k, i in enumerate(wheel_index)))
        A = ca.jacobian(ca.DM(kin.slip) @ centre_velocity + ca.DM(kin.rolling) @ wheel_rates, qd)
        # Mr = G^T M G (its lower triangle the mirror of the upper), hr = G^T ID(q, G nu, Gdot nu, F).
        full = G.T @ robot.functions["mass_matrix"](q, p) @ G
        Mr = ca.SX(n_nu, n_nu)
        for i in range(n_nu):
            for k in range(i, n_nu):
                Mr[i, k] = Mr[k, i] = full[i, k]
        Gdot_nu = ca.jtimes(rates, q, rates)
        hr = G.T @ robot.functions["inverse_dynamics"](q, rates, Gdot_nu, F, p)
        # Br = (S G)^T with S selecting the actuated joints: the wheels' and the arm's rows of G,
        # which are constant.
        self.input_matrix = np.array(ca.evalf(G[[*wheel_index, *arm], :])).T
        nudot = spd_solve(Mr, ca.DM(self.input_matrix) @ tau - hr)
        T = 0.5 * ca.dot(nu, Mr @ nu)
        U = robot.functions["energy"](q, rates, p)[1]
        x, xdot = ca.vertcat(q, nu), ca.vertcat(rates, nudot)
        f = ca.Function
        self.functions = {
            "velocity_map": f("velocity_map", [q], [G], ["q"], ["G"]),
            "joint_velocities": f("joint_velocities", [q, nu], [rates], ["q", "nu"], ["qd"]),
            "constraint_matrix": f("constraint_matrix", [q], [A], ["q"], ["A"]),
            "mass_matrix": f("mass_matrix", [q, p], [Mr], ["q", "p"], ["Mr"]),
            "bias": f("bias", [q, nu, F, p], [hr], ["q", "nu", "F", "p"], ["hr"]),
            "forward_dynamics": f(
                "forward_dynamics", [q, nu, tau, F, p], [nudot], ["q", "nu", "tau", "F", "p"], ["nudot"]
            ),
            "state_derivative": f(
                "state_derivative", [x, tau, F, p], [xdot], ["x", "tau", "F", "p"], ["xdot"]
            ),
            "energy": f("energy", [q, nu, p], [T, U, T + U], ["q", "nu", "p"], ["T", "U", "E"]),
            "mass_matrix_rcond": f(
                "mass_matrix_rcond", [q, p], [spd_reciprocal_condition(Mr)], ["q", "p"], ["rcond"]
            ),
        }

    # ---------------------------------------------------------- constructors
    @classmethod
    def from_urdf(
        cls, source: str | Path, base: DifferentialDrive | Omnidirectional, **options
    ) -> WheeledRobot:
        """The wheeled robot of a URDF whose root link is the chassis: ``Robot.from_urdf(source,
        root_joint="planar", **options)`` (the planar root's chart ``root_x, root_y, root_yaw``,
        :data:`PLANAR_ROOT`) under the constraints of ``base``.

        Parameters
        ----------
        source : str or Path
            A URDF file or its XML text; its root link is the chassis, the wheels its children.
        base : DifferentialDrive or Omnidirectional
            The wheels and their kinematics.
        **options
            The other keywords of :meth:`Robot.from_urdf <casadi_manip.model.robot.Robot.from_urdf>`
            (``tool``, ``lock``, ``joint_model``, ...).

        Raises
        ------
        ValueError
            Before anything is built: ``base`` not a wheeled base, ``root_joint`` among the
            options (it is ``"planar"``); then the errors of :meth:`Robot.from_urdf` and of :class:`WheeledRobot`.
        """
        as_instance(base, _BASES, "base")
        if "root_joint" in options:
            raise ValueError("root_joint: WheeledRobot.from_urdf sets it (to 'planar'); do not pass it")
        return cls(Robot.from_urdf(source, root_joint="planar", **options), base)

    # ------------------------------------------------------------------ calling
    def _params(self, p: ArrayLike | None) -> np.ndarray:
        return self.robot.inertial_parameters() if p is None else as_vector(p, self.robot.n_params, "p")

    def _eval(self, name: str, *args, inputs: tuple[str, ...]) -> list[np.ndarray]:
        fn = self.functions[name]
        out = [np.array(o) for o in fn.call(list(args))]
        check_finite(out, name, inputs)
        return out

    def _q(self, q: ArrayLike, name: str = "q") -> np.ndarray:
        return as_vector(q, self.n_q, name)

    def _nu(self, nu: ArrayLike, name: str = "nu") -> np.ndarray:
        return as_vector(nu, self.n_nu, name)

    def velocity_map(self, q: ArrayLike) -> np.ndarray:
        """``G(q)``, shape ``(n_q, n_nu)``: ``qd = G(q) nu``.

        Parameters
        ----------
        q : array_like, shape (n_q,)
            Joint positions [m, rad].
        """
        return self._eval("velocity_map", self._q(q), inputs=("q",))[0]

    def joint_velocities(self, q: ArrayLike, nu: ArrayLike) -> np.ndarray:
        """``qd = G(q) nu``, shape ``(n_q,)``.

        Parameters
        ----------
        q : array_like, shape (n_q,)
            Joint positions [m, rad].
        nu : array_like, shape (n_nu,)
            Pseudo-velocities [rad/s, m/s].
        """
        return self._eval("joint_velocities", self._q(q), self._nu(nu), inputs=("q", "nu"))[0].ravel()

    def constraint_matrix(self, q: ArrayLike) -> np.ndarray:
        """``A(q)``, shape ``(n_q - n_nu, n_q)``: the no-slip residuals ``A(q) qd`` (``A G = 0``).

        Parameters
        ----------
        q : array_like, shape (n_q,)
            Joint positions [m, rad].
        """
        return self._eval("constraint_matrix", self._q(q), inputs=("q",))[0]

    def constraint_violation(self, q: ArrayLike, qd: ArrayLike) -> np.ndarray:
        """The no-slip residuals ``A(q) qd`` [m/s], shape ``(n_q - n_nu,)``: the slip speeds of the
        contact points (:class:`DifferentialDrive`, :class:`Omnidirectional`); zero for any
        ``qd = G(q) nu``.

        Parameters
        ----------
        q : array_like, shape (n_q,)
            Joint positions [m, rad].
        qd : array_like, shape (n_q,)
            Joint rates [m/s, rad/s].
        """
        return self.constraint_matrix(q) @ self._q(qd, "qd")

    def mass_matrix(self, q: ArrayLike, p: ArrayLike | None = None) -> np.ndarray:
        """``Mr(q) = G^T M G``, shape ``(n_nu, n_nu)``.

        Parameters
        ----------
        q : array_like, shape (n_q,)
            Joint positions [m, rad].
        p : array_like, shape (robot.n_params,), optional
            The robot's inertial parameters; default the nominal ones.
        """
        return self._eval("mass_matrix", self._q(q), self._params(p), inputs=("q", "p"))[0]

    def bias(
        self, q: ArrayLike, nu: ArrayLike, p: ArrayLike | None = None, *, wrench: ArrayLike | None = None
    ) -> np.ndarray:
        """``hr(q, nu) = G^T (M Gdot nu + h(q, G nu))``, shape ``(n_nu,)`` (with the tool wrench's
        ``G^T J^T F``).

        Parameters
        ----------
        q : array_like, shape (n_q,)
            Joint positions [m, rad].
        nu : array_like, shape (n_nu,)
            Pseudo-velocities.
        p : array_like, shape (robot.n_params,), optional
            The robot's inertial parameters; default the nominal ones.
        wrench : array_like, shape (robot.n_wrench,), optional
            The tool wrench ``F`` (the robot's convention); default none.
        """
        args = self._q(q), self._nu(nu), self.robot.as_wrench(wrench), self._params(p)
        return self._eval("bias", *args, inputs=("q", "nu", "wrench", "p"))[0].ravel()

    def forward_dynamics(
        self,
        q: ArrayLike,
        nu: ArrayLike,
        tau: ArrayLike,
        p: ArrayLike | None = None,
        *,
        wrench: ArrayLike | None = None,
    ) -> np.ndarray:
        """``nudot = Mr^-1 (Br tau - hr)``, shape ``(n_nu,)``.

        Parameters
        ----------
        q : array_like, shape (n_q,)
            Joint positions [m, rad].
        nu : array_like, shape (n_nu,)
            Pseudo-velocities.
        tau : array_like, shape (n_act,)
            The torques of the wheels and the arm (``actuated_names``) [N m, N].
        p : array_like, shape (robot.n_params,), optional
            The robot's inertial parameters; default the nominal ones.
        wrench : array_like, shape (robot.n_wrench,), optional
            The tool wrench ``F``; default none.

        Raises
        ------
        NumericalError
            Where ``Mr(q)`` is singular or ill-conditioned (``RCOND_MIN``), or the result overflows.
        """
        q, p = self._q(q), self._params(p)
        args = q, self._nu(nu), as_vector(tau, self.n_act, "tau"), self.robot.as_wrench(wrench), p
        inputs = ("q", "nu", "tau", "wrench", "p")
        (rcond,) = self._eval("mass_matrix_rcond", q, p, inputs=("q", "p"))
        check_mass_matrix(float(rcond.item()), q, "forward_dynamics", inputs)
        return self._eval("forward_dynamics", *args, inputs=inputs)[0].ravel()

    def energy(self, q: ArrayLike, nu: ArrayLike, p: ArrayLike | None = None) -> tuple[float, float]:
        """Kinetic and potential energy ``(T, U)`` [J]: ``T = nu^T Mr nu / 2`` (the robot's kinetic
        energy at ``qd = G nu``), ``U`` the robot's.

        Parameters
        ----------
        q : array_like, shape (n_q,)
            Joint positions [m, rad].
        nu : array_like, shape (n_nu,)
            Pseudo-velocities.
        p : array_like, shape (robot.n_params,), optional
            The robot's inertial parameters; default the nominal ones.
        """
        T, U, _ = self._eval("energy", self._q(q), self._nu(nu), self._params(p), inputs=("q", "nu", "p"))
        return float(T.item()), float(U.item())

    # --------------------------------------------------------------- simulation
    def simulate(
        self,
        q0: ArrayLike,
        nu0: ArrayLike,
        tau: Any,
        t_final: float = 1.0,
        dt: float = 1e-3,
        *,
        p: ArrayLike | None = None,
        rtol: float = 1e-10,
        atol: float = 1e-10,
    ) -> WheeledTrajectory:
        """Integrate the reduced dynamics from ``(q0, nu0)`` under the torques ``tau``, with
        CasADi's cvodes, outputs every ``dt``.

        ``tau`` is a constant vector of ``n_act`` torques; a callable ``tau(t)`` of an SX time ``t``
        returning an expression of ``n_act`` entries (``lambda t: [ca.sin(t), 0.0, ...]``, a
        list or a column); or a :class:`~casadi_manip.simulate.signals.Signal` (any object with a
        casadi ``function`` of ``t`` giving ``n_act`` entries, and ``breakpoints``).  The run is
        split at the break points, and each piece reads the torques strictly inside itself, so
        that no step straddles a switch.

        Parameters
        ----------
        q0 : array_like, shape (n_q,)
            Initial joint positions.
        nu0 : array_like, shape (n_nu,)
            Initial pseudo-velocities.
        tau : array_like, callable or Signal
            The torques of the wheels and the arm (``actuated_names``) [N m, N].
        t_final : float
            Duration [s].
        dt : float
            Output step [s].
        p : array_like, shape (robot.n_params,), optional
            The robot's inertial parameters; default the nominal ones.
        rtol, atol : float
            Tolerances of cvodes.

        Returns
        -------
        WheeledTrajectory
            ``t``, ``q``, ``nu``, ``qd = G nu`` and ``tau`` at every output time.

        Raises
        ------
        ValueError
            Before any work, naming the argument: a wrong shape or type, a ``dt`` outside ``(0,
            t_final]``, a run whose output would not fit in memory.
        NumericalError
            The right-hand side is not finite at the initial state; cvodes failed (the message
            names the piece of the run and cvodes' reason), or the state became non-finite or a
            rate beyond 1e6.
        """
        q0, nu0, pv = self._q(q0, "q0"), self._nu(nu0, "nu0"), self._params(p)
        t_final, dt = as_positive(t_final, "t_final"), as_positive(dt, "dt")
        if dt > t_final:
            raise ValueError(f"dt must be in (0, t_final], got dt={dt:g} with t_final={t_final:g}")
        rtol, atol = as_positive(rtol, "rtol"), as_positive(atol, "atol")
        torque, breakpoints = self._torque_function(tau)
        edges = [0.0, *(b for b in breakpoints if 0.0 < b < t_final), t_final]
        segments = [(a, b, max(1, round((b - a) / dt))) for a, b in itertools.pairwise(edges)]
        n_samples = 1 + sum(K for _, _, K in segments)
        check_memory(
            n_samples * (8.0 * 4 * (2 * self.n_q + self.n_nu + self.n_act) + 200.0),
            f"dt={dt:g} with t_final={t_final:g}",
            "use a larger dt or a shorter t_final",
        )
        X, P, s = ca.SX.sym("X", self.n_q + self.n_nu), ca.SX.sym("p", self.robot.n_params), ca.SX.sym("s")
        sd, F0 = self.functions["state_derivative"], ca.DM.zeros(self.robot.n_wrench)
        X0 = np.concatenate([q0, nu0])
        start = ca.Function("wheeled_ode", [X, P], [sd(X, torque(0.0), F0, P)])
        check_finite(np.array(start(X0, pv)), "wheeled_ode", ("q0", "nu0", "tau", "p"))
        opts = {"abstol": atol, "reltol": rtol, "max_num_steps": _MAX_NUM_STEPS}
        times, states = [0.0], [X0]
        for t0, t1, K in segments:
            # The piece's time t0 + (t1 - t0) s, s in [0, 1]; the torques read strictly inside it.
            span = t1 - t0
            inside = ca.fmin(ca.fmax(t0 + span * s, t0 + _EDGE * span), t1 - _EDGE * span)
            dae = {"t": s, "x": X, "p": P, "ode": span * sd(X, torque(inside), F0, P)}
            grid = list(np.arange(1, K + 1) / K)
            try:
                out = ca.integrator("wheeled_cvodes", "cvodes", dae, 0.0, grid, opts)(x0=states[-1], p=pv)
            except RuntimeError as exc:
                flag = re.search(r'CVode returned "(\w+)"', str(exc))
                raise NumericalError(
                    f"simulate: cvodes failed in [{t0:g}, {t1:g}] s ("
                    f"{flag.group(1) if flag else casadi_reason(str(exc))}); a smaller dt (each output interval "
                    f"has {_MAX_NUM_STEPS} steps), looser rtol and atol, or smaller torques may help",
                    "cvodes",
                    ("q0", "nu0", "tau", "p"),
                ) from None
            segment = np.array(out["xf"]).T
            bad = ~np.all(np.isfinite(segment), axis=1) | np.any(
                np.abs(segment[:, self.n_q :]) > _DIVERGED, axis=1
            )
            if bad.any():
                raise NumericalError(
                    f"simulate: the state diverged (non-finite, or a rate beyond {_DIVERGED:g}) at t = "
                    f"{t0 + span * (int(np.argmax(bad)) + 1) / K:.6g} s; use smaller torques or a shorter run",
                    "cvodes",
                    ("q0", "nu0", "tau", "p"),
                )
            times += list(t0 + span * np.arange(1, K + 1) / K)
            states += list(segment)
        T, S = np.array(times), np.array(states)
        q, nu = S[:, : self.n_q], S[:, self.n_q :]
        qd = np.array(self.functions["joint_velocities"].map(T.size)(q.T, nu.T)).T
        torques = np.array(torque.map(T.size)(T[None, :])).T
        check_finite([qd, torques], "simulate", ("q0", "nu0", "tau", "p"))
        return WheeledTrajectory(
            T, q, nu, qd, torques, self.joint_names, self.pseudo_velocity_names, self.actuated_names
        )

    def _torque_function(self, tau: Any) -> tuple[ca.Function, tuple[float, ...]]:
        """``(tau(t), break points)`` of :meth:`simulate`'s ``tau``, else ``ValueError`` naming it."""
        what = f"tau must give the {self.n_act} torques ({', '.join(self.actuated_names)})"
        function, breakpoints = getattr(tau, "function", None), getattr(tau, "breakpoints", None)
        if isinstance(function, ca.Function) and breakpoints is not None:  # a Signal
            times = np.sort(real_array(breakpoints, "tau.breakpoints").ravel())
        elif callable(tau):
            t, times = ca.SX.sym("t"), np.zeros(0)
            try:
                out = tau(t)
                expr = ca.vertcat(*out) if isinstance(out, (list, tuple)) else ca.SX(out)
                function = ca.Function("tau", [t], [expr], ["t"], ["tau"])
            except (TypeError, ValueError, NotImplementedError, RuntimeError) as exc:
                raise ValueError(
                    f"{what}: tau(t) of an SX time t is no expression of t ({casadi_reason(str(exc))})"
                ) from None
        else:
            t, times = ca.SX.sym("t"), np.zeros(0)
            function = ca.Function("tau", [t], [ca.DM(as_vector(tau, self.n_act, "tau"))], ["t"], ["tau"])
        if function.n_in() != 1 or function.numel_in(0) != 1 or function.n_out() != 1:
            raise ValueError(
                f"{what}: a function of the time alone with one output, got {function.name_in()} -> "
                f"{function.name_out()}"
            )
        if function.numel_out(0) != self.n_act or function.size2_out(0) != 1:
            raise ValueError(f"{what} as a column, got shape {function.size_out(0)}")
        return function, tuple(times.tolist())
