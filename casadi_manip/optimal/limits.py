"""The limits of the optimal-control problems, taken from the robot: torque limits
(:func:`default_torque_limit`, :func:`as_torque_limit`), joint bounds
(:func:`default_joint_bounds`, :func:`check_inside`), velocity and acceleration limits
(:func:`default_velocity_limit`, :func:`default_acceleration_limit`, :func:`as_rate_limit`), the
torque needed to hold a configuration at rest (:func:`holding_torques`, :func:`check_holding`) and
the shortest rest-to-rest time the rate limits allow (:func:`shortest_move`).

Defaults (SI units; radians for revolute joints, metres for prismatic ones):

* torque limit: the robot's ``effort_limit`` where it is finite, else
  :data:`DEFAULT_TORQUE_LIMIT` = 10 N m.  The paper's robot has no effort limits, so 10 N m
  on every joint: its gravity torques are below 2 N m (about 1.96 N m on th2 and 0.49 N m on
  th3 with the arm stretched out horizontally), which leaves the motors about five times the
  holding torque for accelerating.  For a move (``default_torque_limit(robot, hold=...)``), a
  joint whose limit cannot hold the move's configurations at rest (a URDF whose ``effort`` is
  below its own links' weight) gets :data:`HOLDING_MARGIN` = 2 times the holding torque instead,
  with a :class:`LimitWarning`;
* velocity and acceleration limits: the robot's ``velocity_limit`` and ``acceleration_limit``
  (a URDF's ``velocity`` and Drake's ``drake:acceleration``) where finite, else none (``inf``);
* joint bounds: the robot's ``lower``/``upper`` where finite, else :data:`REVOLUTE_BOUNDS`
  ``[-pi, pi]`` rad for a revolute joint and :data:`PRISMATIC_BOUNDS` ``[-1, 1]`` m for a
  prismatic one.  A robot without joint data whose description has a rail base (the paper's
  robot, whose coordinates are the rail wheel angle th0 and the arm angles) gets
  :data:`RAIL_BOUNDS` ``[-2, 2]`` rad on the wheel angle (the chassis within +-0.3 m of its
  start, r = 0.15 m) and ``[-pi, pi]`` on the arm joints.

A :class:`~casadi_manip.model.wheeled.WheeledRobot` is taken too: its torques drive the joints of
:func:`actuated_joints` (the wheels, then the arm; not the base's ``x, y, yaw``), so its torque,
velocity and acceleration limits are those joints' (the robot's, as above), the torque that holds
it at rest is that of its reduced dynamics, and its base's position and heading and its wheels'
angles are unbounded.
"""

from __future__ import annotations

import numbers

import numpy as np

from .._checks import as_array, as_float, as_positive, as_real_array, as_vector, check_finite

__all__ = [
    "DEFAULT_TORQUE_LIMIT",
    "HOLDING_MARGIN",
    "PRISMATIC_BOUNDS",
    "RAIL_BOUNDS",
    "REVOLUTE_BOUNDS",
    "LimitWarning",
    "actuated_joints",
    "as_joint_bounds",
    "as_rate_limit",
    "as_torque_limit",
    "check_holding",
    "check_inside",
    "default_acceleration_limit",
    "default_joint_bounds",
    "default_torque_limit",
    "default_velocity_limit",
    "holding_torques",
    "joint_units",
    "shortest_move",
    "torque_names",
]

#: Torque limit [N m] of a joint without an effort limit (the paper's robot: about five
#: times its largest gravity torque).
DEFAULT_TORQUE_LIMIT = 10.0
#: Where a joint's own torque limit cannot hold a move's configurations at rest, its default
#: limit for the move is this many times the largest holding torque: half of it left for
#: accelerating.
HOLDING_MARGIN = 2.0
#: Bounds of a revolute joint without position limits [rad].
REVOLUTE_BOUNDS = (-np.pi, np.pi)
#: Bounds of a prismatic joint without position limits [m].
PRISMATIC_BOUNDS = (-1.0, 1.0)
#: Bounds of the rail wheel angle (th0) of a robot on a rail without joint data [rad]: the
#: paper's chassis within +-0.3 m of its start (r = 0.15 m).
RAIL_BOUNDS = (-2.0, 2.0)


def _wheeled(robot) -> bool:
    """Whether ``robot`` is a :class:`~casadi_manip.model.wheeled.WheeledRobot`."""
    from ..model.wheeled import WheeledRobot

    return isinstance(robot, WheeledRobot)


def actuated_joints(robot) -> np.ndarray:
    """The indices in ``robot.joint_names`` of the joints the torques drive, in the torques' order:
    every joint of a fixed-base model; the ``actuated_names`` of a
    :class:`~casadi_manip.model.wheeled.WheeledRobot` (its wheels, then its arm: not the base's
    ``x, y, yaw``, which the ground moves).

    Parameters
    ----------
    robot : Robot, MobileManipulator or WheeledRobot
        The model.
    """
    if _wheeled(robot):
        return np.array([robot.joint_names.index(name) for name in robot.actuated_names], dtype=int)
    return np.arange(robot.n_dof)


def torque_names(robot) -> list[tuple[str, str]]:
    """``(joint name, unit)`` of each torque, in order (the joints of :func:`actuated_joints`):
    ``"N"`` on a prismatic joint, else ``"N m"``.

    Parameters
    ----------
    robot : Robot, MobileManipulator or WheeledRobot
        The model.
    """
    units = joint_units(robot)
    return [
        (robot.joint_names[i], "N" if units[i] == "m" else "N m") for i in actuated_joints(robot).tolist()
    ]


def _joint_kinds(robot) -> list[str]:
    """``"revolute"`` or ``"prismatic"`` per joint; a robot without joint data (the paper's
    robot, whose coordinates are all angles): all revolute."""
    if _wheeled(robot):
        return _joint_kinds(robot.robot)
    joints = getattr(robot, "coordinate_joints", None)  # a Robot's, one per coordinate (no mimic joint)
    if joints is None:
        return ["revolute"] * robot.n_dof
    return [j.kind for j in joints]


def _on_rail(robot) -> bool:
    """Whether the first coordinate is the wheel angle of a rail base: a robot without joint
    data whose description has a rail (with a wheel radius), as the paper's robot."""
    rail = getattr(getattr(robot, "description", None), "rail", None)
    return getattr(robot, "joints", None) is None and hasattr(rail, "wheel_radius")


def joint_units(robot) -> list[str]:
    """The unit of each joint coordinate: ``"rad"`` (revolute) or ``"m"`` (prismatic).

    Parameters
    ----------
    robot : Robot, MobileManipulator or WheeledRobot
        The model.
    """
    return ["m" if k == "prismatic" else "rad" for k in _joint_kinds(robot)]


class LimitWarning(UserWarning):
    """A default limit of a move is not the robot's own: its torque limit cannot hold the move
    at rest (:func:`default_torque_limit` with ``hold``)."""


def default_torque_limit(robot, hold=None, F=None, p=None) -> np.ndarray:
    """``(n,)``: the robot's ``effort_limit`` where finite and positive, else
    :data:`DEFAULT_TORQUE_LIMIT` (always the latter for the paper's robot) [N m or N].

    With ``hold``, the configurations a move passes through at rest (its start, goal and the
    straight line between them), a joint whose limit is below the torque needed to hold one of
    them (:func:`holding_torques`) gets :data:`HOLDING_MARGIN` times the largest such torque
    instead, so that the default never makes the move impossible at its ends (a URDF whose
    ``effort`` is below its own links' weight: the 12-joint test tree needs 134 N at a joint
    given 13.3 N).  A :class:`~casadi_manip.model.wheeled.WheeledRobot`'s limits are those of its
    actuated joints (:func:`actuated_joints`), ``(n_act,)``.

    Parameters
    ----------
    robot : Robot, MobileManipulator or WheeledRobot
        The model.
    hold : array_like, shape (k, n), optional
        Configurations to hold at rest [rad or m]; default none (the robot's limits as they are).
    F : array_like, shape (n_wrench,), optional
        The wrench acting while holding them (default none).
    p : array_like, optional
        The inertial parameters (default the nominal ones).
    """
    if _wheeled(robot):
        limit = default_torque_limit(robot.robot)[actuated_joints(robot)]
    elif getattr(robot, "effort_limit", None) is None:
        limit = np.full(robot.n_dof, DEFAULT_TORQUE_LIMIT)
    else:
        effort = np.asarray(robot.effort_limit, dtype=float)
        limit = np.where(np.isfinite(effort) & (effort > 0), effort, DEFAULT_TORQUE_LIMIT)
    if hold is None:
        return limit
    need = np.abs(holding_torques(robot, hold, F, p)).max(axis=0)
    return np.where(limit < need, HOLDING_MARGIN * need, limit)


def holding_torques(robot, Q, F=None, p=None) -> np.ndarray:
    """``(k, n)``: the torques ``G(q) + J(q)^T F`` that hold each configuration of ``Q`` at rest
    (``inverse_dynamics`` with ``qd = qdd = 0``) [N m or N]; :class:`~casadi_manip.NumericalError`
    if one is not finite.

    A :class:`~casadi_manip.model.wheeled.WheeledRobot`: ``(k, n_act)``, the least torques (in
    norm) of its reduced dynamics at rest, ``Br tau = hr(q, 0, F)``: the ground holds the base (on
    a level floor the wheels need none).

    Parameters
    ----------
    robot : Robot, MobileManipulator or WheeledRobot
        The model.
    Q : array_like, shape (k, n)
        The configurations [rad or m].
    F : array_like, shape (n_wrench,), optional
        The wrench acting (default none).
    p : array_like, optional
        The inertial parameters (default the nominal ones).
    """
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    k = Q.shape[0]
    if _wheeled(robot):
        rigid = robot.robot
        F = np.zeros(rigid.n_wrench) if F is None else np.asarray(F, dtype=float)
        p = rigid.inertial_parameters() if p is None else np.asarray(p, dtype=float)
        hr = np.array(robot.functions["bias"].map(k)(Q.T, np.zeros((robot.n_nu, k)), F, p), dtype=float)
        tau = (np.linalg.pinv(robot.input_matrix) @ hr).T
        check_finite(tau, "bias (the holding torque)", ("q", "F", "p"))
        return tau
    n = robot.n_dof
    F = np.zeros(robot.functions["inverse_dynamics"].size1_in(3)) if F is None else np.asarray(F, dtype=float)
    p = robot.inertial_parameters() if p is None else np.asarray(p, dtype=float)
    zeros = np.zeros((n, k))
    tau = np.array(robot.functions["inverse_dynamics"].map(k)(Q.T, zeros, zeros, F, p), dtype=float).T
    check_finite(tau, "inverse_dynamics (the holding torque)", ("q", "F", "p"))
    return tau


def default_joint_bounds(robot) -> np.ndarray:
    """``(n, 2)``: ``(lower, upper)`` of each joint, the robot's limits where finite.

    A joint without a limit gets :data:`REVOLUTE_BOUNDS` (revolute) or
    :data:`PRISMATIC_BOUNDS` (prismatic) on that side, and the rail wheel angle of a robot on a
    rail without joint data (the paper's robot's th0) :data:`RAIL_BOUNDS`.  A joint limited on
    one side only keeps a range of the default width on the other.  A
    :class:`~casadi_manip.model.wheeled.WheeledRobot`'s base joints (``x, y, yaw``) and wheels are
    unbounded (``-inf, inf``), its arm's joints as above.

    Parameters
    ----------
    robot : Robot, MobileManipulator or WheeledRobot
        The model.
    """
    if _wheeled(robot):
        bounds = default_joint_bounds(robot.robot)
        free = [robot.joint_names.index(name) for name in (*robot.base.base, *robot.base.wheels)]
        bounds[free] = (-np.inf, np.inf)
        return bounds
    n = robot.n_dof
    default = np.array(
        [PRISMATIC_BOUNDS if k == "prismatic" else REVOLUTE_BOUNDS for k in _joint_kinds(robot)]
    )
    if _on_rail(robot):
        default[0] = RAIL_BOUNDS
    lower = np.asarray(getattr(robot, "lower", np.full(n, -np.inf)), dtype=float)
    upper = np.asarray(getattr(robot, "upper", np.full(n, np.inf)), dtype=float)
    width = default[:, 1] - default[:, 0]
    lo = np.where(
        np.isfinite(lower),
        lower,
        np.where(np.isfinite(upper), np.minimum(default[:, 0], upper - width), default[:, 0]),
    )
    hi = np.where(np.isfinite(upper), upper, np.maximum(default[:, 1], lo + width))
    return np.column_stack([lo, hi])


def as_torque_limit(value, n: int, name: str = "torque_limit") -> np.ndarray:
    """A torque limit as ``n`` positive finite numbers [N m] (a scalar applies to every joint);
    ``ValueError`` naming ``name`` otherwise (a string, a bool, NaN, a wrong shape, ...).

    Parameters
    ----------
    value : float or array_like
        The limit: a scalar or ``n`` entries.
    n : int
        The number of joints.
    name : str
        The argument's name, for the messages.
    """
    if (
        value is None
        or isinstance(value, (numbers.Number, np.generic, str, bytes))
        or (isinstance(value, np.ndarray) and value.ndim == 0)
    ):
        return np.full(n, as_positive(value, name))
    shape = _shape(value)
    if shape is not None and shape not in ((n,), (n, 1), (1, n)):
        raise ValueError(f"{name} must be a scalar or have shape ({n},), got shape {shape}")
    arr = as_vector(value, n, name)
    if not np.all(arr > 0):
        raise ValueError(f"{name} must be positive and finite, got {arr.tolist()}")
    return arr


def _shape(value) -> tuple[int, ...] | None:
    """The shape of an array, a casadi matrix or a (regular) nested sequence, else None."""
    shape = getattr(value, "shape", None)
    if shape is None:
        try:
            shape = np.shape(value)
        except ValueError:  # a ragged sequence: as_vector says what is wrong
            return None
    return tuple(int(k) for k in shape)


def default_velocity_limit(robot) -> np.ndarray:
    """``(n,)``: the robot's ``velocity_limit`` where finite and positive, else ``inf`` (no
    limit; always for the paper's robot) [rad/s or m/s]; a
    :class:`~casadi_manip.model.wheeled.WheeledRobot`'s actuated joints' (:func:`actuated_joints`).

    Parameters
    ----------
    robot : Robot, MobileManipulator or WheeledRobot
        The model.
    """
    return _rate_limit(robot, "velocity_limit")


def default_acceleration_limit(robot) -> np.ndarray:
    """``(n,)``: the robot's ``acceleration_limit`` (a URDF's ``drake:acceleration``) where
    finite and positive, else ``inf`` (no limit) [rad/s^2 or m/s^2]; a
    :class:`~casadi_manip.model.wheeled.WheeledRobot`'s actuated joints' (:func:`actuated_joints`).

    Parameters
    ----------
    robot : Robot, MobileManipulator or WheeledRobot
        The model.
    """
    return _rate_limit(robot, "acceleration_limit")


def _rate_limit(robot, attribute: str) -> np.ndarray:
    if _wheeled(robot):
        return _rate_limit(robot.robot, attribute)[actuated_joints(robot)]
    value = getattr(robot, attribute, None)
    if value is None:
        return np.full(robot.n_dof, np.inf)
    value = np.asarray(value, dtype=float)
    return np.where(np.isfinite(value) & (value > 0), value, np.inf)


def as_rate_limit(value, n: int, name: str) -> np.ndarray:
    """A velocity or acceleration limit as ``n`` positive numbers, ``inf`` for none (a scalar
    applies to every joint); ``ValueError`` naming ``name`` otherwise (NaN, zero, negative, a
    string, a wrong shape, ...).

    Parameters
    ----------
    value : float or array_like
        The limit: a scalar or ``n`` entries.
    n : int
        The number of joints.
    name : str
        The argument's name, for the messages.
    """
    what = "positive (inf for no limit)"
    if (
        value is None
        or isinstance(value, (numbers.Number, np.generic, str, bytes))
        or (isinstance(value, np.ndarray) and value.ndim == 0)
    ):
        return np.full(n, as_float(value, name, low=0.0, low_open=True, finite=False))
    arr = as_real_array(value, name, f"a scalar or {n} numbers")
    if arr.shape not in ((n,), (n, 1), (1, n)):
        raise ValueError(f"{name} must be a scalar or have shape ({n},), got shape {arr.shape}")
    arr = arr.reshape(n)
    if not np.all(arr > 0):  # NaN fails too
        raise ValueError(f"{name} must be {what}, got {arr.tolist()}")
    return arr


def shortest_move(distance, velocity, acceleration) -> np.ndarray:
    """The shortest time of a rest-to-rest move of each joint over ``distance`` within its
    velocity and acceleration limits [s]: ``2 sqrt(d / a)`` (a triangle) when ``d <= v^2 / a``,
    else ``d / v + v / a`` (a trapezoid); ``d / v`` without an acceleration limit,
    ``2 sqrt(d / a)`` without a velocity limit, 0 without either.  A lower bound of any move
    that also obeys torque limits.

    Parameters
    ----------
    distance : array_like, shape (n,)
        ``|q_goal - q_start|`` [rad or m].
    velocity, acceleration : array_like, shape (n,)
        The limits, ``inf`` for none.
    """
    d = np.abs(np.asarray(distance, dtype=float))
    v, a = (np.asarray(x, dtype=float) for x in (velocity, acceleration))
    with np.errstate(divide="ignore", invalid="ignore"):
        triangle = 2.0 * np.sqrt(d / a)
        trapezoid = d / v + v / a
        t = np.where(np.isfinite(a), np.where(d * a <= v * v, triangle, trapezoid), d / v)
    return np.where(d > 0, t, 0.0)


def as_joint_bounds(value, n: int, unbounded: bool = False) -> np.ndarray:
    """Joint bounds as an ``(n, 2)`` array with ``lower < upper`` in every row; ``ValueError``
    naming ``joint_bounds`` otherwise.

    Parameters
    ----------
    value : array_like
        ``(n, 2)``: ``(lower, upper)`` of each joint.
    n : int
        The number of joints.
    unbounded : bool
        Whether ``-inf`` and ``inf`` are allowed (a wheeled base's joints); NaN never is.
    """
    if not unbounded:
        bounds = as_array(value, (n, 2), "joint_bounds")
    else:
        bounds = as_real_array(value, "joint_bounds", f"a real numeric array of shape ({n}x2)")
        if bounds.shape != (n, 2):
            raise ValueError(f"joint_bounds must have shape ({n}x2), got shape {bounds.shape}")
        if np.isnan(bounds).any():
            row = int(np.isnan(bounds).any(axis=1).argmax())
            raise ValueError(f"joint_bounds must be numbers or +-inf, got NaN in row {row}")
    if not np.all(bounds[:, 0] < bounds[:, 1]):
        raise ValueError(f"joint_bounds must have lower < upper in every row, got {bounds.tolist()}")
    return bounds


def check_inside(robot, q: np.ndarray, bounds: np.ndarray, name: str) -> None:
    """``ValueError`` naming the first joint of ``q`` outside ``bounds`` (``(n, 2)``), if any.

    Parameters
    ----------
    robot : Robot, MobileManipulator or WheeledRobot
        The model.
    q : ndarray, shape (n,)
        The configuration [rad or m].
    bounds : ndarray, shape (n, 2)
        The joint bounds.
    name : str
        The argument's name, for the message.
    """
    outside = (q < bounds[:, 0]) | (q > bounds[:, 1])
    if outside.any():
        i = int(np.argmax(outside))
        unit = joint_units(robot)[i]
        raise ValueError(
            f"{name}[{i}] (joint {robot.joint_names[i]}) = {q[i]:g} {unit} lies outside its joint "
            f"bounds [{bounds[i, 0]:g}, {bounds[i, 1]:g}] {unit}"
        )


def check_holding(robot, q: np.ndarray, limit: np.ndarray, F: np.ndarray, p: np.ndarray, what: str) -> None:
    """``ValueError`` if holding ``q`` at rest under the wrench ``F`` needs more torque than ``limit``.

    A move from rest to rest holds the robot at its start before the move and at its goal after
    it, with the torque ``tau = G(q) + J(q)^T F`` (``inverse_dynamics`` at rest), so each
    ``|tau_i|`` must be within ``limit_i``.  ``what`` names the configuration, e.g.
    ``"the start q_start (--start)"``.  The message names the joint, the torque needed, the limit
    and the argument ``torque_limit`` (``--torque-limit``).  A
    :class:`~casadi_manip.model.wheeled.WheeledRobot` is held by the torques of its actuated joints
    (:func:`holding_torques`).

    Parameters
    ----------
    robot : Robot, MobileManipulator or WheeledRobot
        The model.
    q : ndarray, shape (n,)
        The configuration held [rad or m].
    limit : ndarray, shape (n,)
        The torque limits [N m or N], one per torque (``n_act`` of a wheeled robot).
    F : ndarray, shape (n_wrench,)
        The wrench acting (6 entries per tool).
    p : ndarray, shape (n_params,)
        The inertial parameters.
    what : str
        Names the configuration in the message.
    """
    tau = holding_torques(robot, np.asarray(q, dtype=float)[None, :], F, p)[0]
    # round-off (a rail's gravity of 5e-17 N m) is not an excess
    over = np.abs(tau) - limit > 1e-9 * max(1.0, float(np.abs(tau).max()))
    if over.any():
        i = int(np.argmax(np.where(over, np.abs(tau) / limit, 0.0)))
        name, unit = torque_names(robot)[i]
        cause = "gravity and the wrench" if np.any(F) else "gravity"
        raise ValueError(
            f"holding {what} at rest needs {abs(tau[i]):.4g} {unit} at joint {name} "
            f"({cause}), more than the torque limit {limit[i]:.4g} {unit} (torque_limit, "
            f"--torque-limit): no move can start or end there; raise the limit of "
            f"{name} above {abs(tau[i]):.4g} {unit} or choose another configuration"
        )
