"""The limits of the optimal-control problems, taken from the robot: torque limits
(:func:`default_torque_limit`, :func:`as_torque_limit`), joint bounds
(:func:`default_joint_bounds`, :func:`check_inside`) and the torque needed to hold a
configuration at rest (:func:`check_holding`).

Defaults (SI units; radians for revolute joints, metres for prismatic ones):

* torque limit: the robot's ``effort_limit`` where it is finite, else
  :data:`DEFAULT_TORQUE_LIMIT` = 10 N m.  The paper's robot has no effort limits, so 10 N m
  on every joint: its gravity torques are below 2 N m (about 1.96 N m on th2 and 0.49 N m on
  th3 with the arm stretched out horizontally), which leaves the motors about five times the
  holding torque for accelerating;
* joint bounds: the robot's ``lower``/``upper`` where finite, else :data:`REVOLUTE_BOUNDS`
  ``[-pi, pi]`` rad for a revolute joint and :data:`PRISMATIC_BOUNDS` ``[-1, 1]`` m for a
  prismatic one.  A robot without joint data whose description has a rail base (the paper's
  robot, whose coordinates are the rail wheel angle th0 and the arm angles) gets
  :data:`RAIL_BOUNDS` ``[-2, 2]`` rad on the wheel angle (the chassis within +-0.3 m of its
  start, r = 0.15 m) and ``[-pi, pi]`` on the arm joints.
"""

from __future__ import annotations

import numbers

import numpy as np

from .._checks import as_array, as_positive, as_vector, check_finite

__all__ = [
    "DEFAULT_TORQUE_LIMIT",
    "PRISMATIC_BOUNDS",
    "RAIL_BOUNDS",
    "REVOLUTE_BOUNDS",
    "as_joint_bounds",
    "as_torque_limit",
    "check_holding",
    "check_inside",
    "default_joint_bounds",
    "default_torque_limit",
    "joint_units",
]

#: Torque limit [N m] of a joint without an effort limit (the paper's robot: about five
#: times its largest gravity torque).
DEFAULT_TORQUE_LIMIT = 10.0
#: Bounds of a revolute joint without position limits [rad].
REVOLUTE_BOUNDS = (-np.pi, np.pi)
#: Bounds of a prismatic joint without position limits [m].
PRISMATIC_BOUNDS = (-1.0, 1.0)
#: Bounds of the rail wheel angle (th0) of a robot on a rail without joint data [rad]: the
#: paper's chassis within +-0.3 m of its start (r = 0.15 m).
RAIL_BOUNDS = (-2.0, 2.0)


def _joint_kinds(robot) -> list[str]:
    """``"revolute"`` or ``"prismatic"`` per joint; a robot without joint data (the paper's
    robot, whose coordinates are all angles): all revolute."""
    joints = getattr(robot, "joints", None)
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
    robot : Robot or MobileManipulator
        The model.
    """
    return ["m" if k == "prismatic" else "rad" for k in _joint_kinds(robot)]


def default_torque_limit(robot) -> np.ndarray:
    """``(n,)``: the robot's ``effort_limit`` where finite and positive, else
    :data:`DEFAULT_TORQUE_LIMIT` (always the latter for the paper's robot) [N m or N].

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model.
    """
    n = robot.n_dof
    effort = getattr(robot, "effort_limit", None)
    if effort is None:
        return np.full(n, DEFAULT_TORQUE_LIMIT)
    effort = np.asarray(effort, dtype=float)
    return np.where(np.isfinite(effort) & (effort > 0), effort, DEFAULT_TORQUE_LIMIT)


def default_joint_bounds(robot) -> np.ndarray:
    """``(n, 2)``: ``(lower, upper)`` of each joint, the robot's limits where finite.

    A joint without a limit gets :data:`REVOLUTE_BOUNDS` (revolute) or
    :data:`PRISMATIC_BOUNDS` (prismatic) on that side, and the rail wheel angle of a robot on a
    rail without joint data (the paper's robot's th0) :data:`RAIL_BOUNDS`.  A joint limited on
    one side only keeps a range of the default width on the other.

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model.
    """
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


def as_joint_bounds(value, n: int) -> np.ndarray:
    """Joint bounds as an ``(n, 2)`` array with ``lower < upper`` in every row; ``ValueError``
    naming ``joint_bounds`` otherwise.

    Parameters
    ----------
    value : array_like
        ``(n, 2)``: ``(lower, upper)`` of each joint.
    n : int
        The number of joints.
    """
    bounds = as_array(value, (n, 2), "joint_bounds")
    if not np.all(bounds[:, 0] < bounds[:, 1]):
        raise ValueError(f"joint_bounds must have lower < upper in every row, got {bounds.tolist()}")
    return bounds


def check_inside(robot, q: np.ndarray, bounds: np.ndarray, name: str) -> None:
    """``ValueError`` naming the first joint of ``q`` outside ``bounds`` (``(n, 2)``), if any.

    Parameters
    ----------
    robot : Robot or MobileManipulator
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
    and the argument ``torque_limit`` (``--torque-limit``).

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model.
    q : ndarray, shape (n,)
        The configuration held [rad or m].
    limit : ndarray, shape (n,)
        The torque limits [N m or N].
    F : ndarray, shape (6,)
        The wrench acting.
    p : ndarray, shape (n_params,)
        The inertial parameters.
    what : str
        Names the configuration in the message.
    """
    n = robot.n_dof
    tau = np.asarray(
        robot.functions["inverse_dynamics"](q, np.zeros(n), np.zeros(n), F, p), dtype=float
    ).ravel()
    check_finite(tau, "inverse_dynamics (the holding torque)", ("q", "F", "p"))
    # round-off (a rail's gravity of 5e-17 N m) is not an excess
    over = np.abs(tau) - limit > 1e-9 * max(1.0, float(np.abs(tau).max()))
    if over.any():
        i = int(np.argmax(np.where(over, np.abs(tau) / limit, 0.0)))
        unit = "N" if joint_units(robot)[i] == "m" else "N m"
        cause = "gravity and the wrench" if np.any(F) else "gravity"
        raise ValueError(
            f"holding {what} at rest needs {abs(tau[i]):.4g} {unit} at joint {robot.joint_names[i]} "
            f"({cause}), more than the torque limit {limit[i]:.4g} {unit} (torque_limit, "
            f"--torque-limit): no move can start or end there; raise the limit of "
            f"{robot.joint_names[i]} above {abs(tau[i]):.4g} {unit} or choose another configuration"
        )
