"""Torque-limited point-to-point moves: CasADi ``Opti`` and IPOPT, direct multiple shooting.

:func:`point_to_point` moves the ``n`` joints ``q`` of any robot (a
:class:`~casadi_manip.model.robot.Robot` or the paper's
:class:`~casadi_manip.model.paper.MobileManipulator`) from rest at ``q_start`` to rest at
``q_goal`` in minimum time or with minimum effort, subject to the torque limits
``|tau_i| <= tau_max_i`` and the joint bounds, on the model's
``state_derivative(x, u, F, p)`` (the interleaved state of Eq. 37) integrated over each
shooting interval by RK4 with a few substeps, the torque held constant on the interval.
The inertial parameters ``p`` are the model's nominal ones unless ``p=`` plans with others
(a payload, identified parameters).

Defaults (SI units; radians for revolute joints, metres for prismatic ones), taken from the
robot (:func:`default_torque_limit`, :func:`default_joint_bounds`):

* torque limit: the robot's ``effort_limit`` where it is finite, else
  :data:`DEFAULT_TORQUE_LIMIT` = 10 N m.  The paper's robot has no effort limits, so 10 N m
  on every joint: its gravity torques are below 2 N m (about 1.96 N m on th2 and 0.49 N m on
  th3 with the arm stretched out horizontally), which leaves the motors about five times the
  holding torque for accelerating;
* joint bounds: the robot's ``lower``/``upper`` where finite, else :data:`REVOLUTE_BOUNDS`
  ``[-pi, pi]`` rad for a revolute joint and :data:`PRISMATIC_BOUNDS` ``[-1, 1]`` m for a
  prismatic one.  The paper's robot: rail wheel angle th0 in :data:`RAIL_BOUNDS` ``[-2, 2]``
  rad (the chassis within +-0.3 m of its start, r = 0.15 m), arm joints in ``[-pi, pi]``;
* minimum time: the final time is free in :data:`DEFAULT_T_BOUNDS` = [0.05, 10] s;
  minimum effort: the duration is fixed, 1 s unless given.
"""

from __future__ import annotations

import dataclasses
import time
import weakref
from typing import Any

import casadi as ca
import numpy as np

from .._checks import as_array, as_int, as_positive, as_vector, as_wrench
from ..simulate.closed_loop import rk4_step

__all__ = [
    "DEFAULT_TORQUE_LIMIT",
    "DEFAULT_T_BOUNDS",
    "EFFORT_REGULARISATION",
    "IPOPT_OPTIONS",
    "MAX_SUBSTEP",
    "OBJECTIVES",
    "PRISMATIC_BOUNDS",
    "RAIL_BOUNDS",
    "REVOLUTE_BOUNDS",
    "PointToPointResult",
    "as_torque_limit",
    "check_inside",
    "default_joint_bounds",
    "default_torque_limit",
    "joint_units",
    "point_to_point",
    "rk4_interval",
]

#: Torque limit [N m] of a joint without an effort limit (the paper's robot: about five
#: times its largest gravity torque).
DEFAULT_TORQUE_LIMIT = 10.0
#: Bounds of a revolute joint without position limits [rad].
REVOLUTE_BOUNDS = (-np.pi, np.pi)
#: Bounds of a prismatic joint without position limits [m].
PRISMATIC_BOUNDS = (-1.0, 1.0)
#: Bounds of the paper's rail wheel angle th0 [rad] (the chassis within +-0.3 m, r = 0.15 m).
RAIL_BOUNDS = (-2.0, 2.0)
#: Bounds of the free final time of ``objective="min_time"`` [s].
DEFAULT_T_BOUNDS = (0.05, 10.0)
#: Weight of the effort term added to ``T`` in ``min_time``: the cost is
#: ``T + EFFORT_REGULARISATION * integral of sum_i (tau_i / tau_max_i)^2 dt``.  The term is at
#: most ``n 1e-4 T``, so it moves the optimal ``T`` by far less than 0.1 %, and it makes the
#: torques of joints that are not time-critical unique (smooth instead of arbitrary).
EFFORT_REGULARISATION = 1e-4
#: Longest RK4 step of the default ``substeps`` of :func:`point_to_point` [s].
MAX_SUBSTEP = 5e-3
#: The objectives of :func:`point_to_point`.
OBJECTIVES = ("min_time", "min_effort")
#: IPOPT options of every solve (silent); ``ipopt_options`` adds to or overrides them.
IPOPT_OPTIONS: dict[str, Any] = {"print_level": 0, "sb": "yes", "max_iter": 1000}

_INTERVALS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def rk4_interval(robot, substeps: int = 2) -> ca.Function:
    """``rk4_interval(x, u, h, F, p) -> x_next``: ``substeps`` RK4 steps of the plant alone,
    ``robot.functions["state_derivative"](x, u, F, p)``, over an interval of length ``h``
    with the torque ``u``, the wrench ``F`` and the inertial parameters ``p`` held constant.

    Built once per robot and ``substeps`` (cached), an SX Function on
    :func:`casadi_manip.simulate.closed_loop.rk4_step`.

    Examples
    --------
    >>> import casadi_manip as cm
    >>> from casadi_manip.optimal import rk4_interval
    >>> rk4_interval(cm.MobileManipulator(), 2).name_in()
    ['x', 'u', 'h', 'F', 'p']
    """
    substeps = as_int(substeps, "substeps")
    cache = _INTERVALS.setdefault(robot, {})
    if substeps not in cache:
        f = robot.functions["state_derivative"]
        x, u = ca.SX.sym("x", robot.n_state), ca.SX.sym("u", robot.n_dof)
        h, F, p = ca.SX.sym("h"), ca.SX.sym("F", 6), ca.SX.sym("p", robot.n_params)
        dt = h / substeps
        xk = x
        for _ in range(substeps):  # the project's RK4 step; the dynamics are autonomous here
            xk = rk4_step(lambda _t, state, _lo, _hi: f(state, u, F, p), 0.0, xk, dt)
        cache[substeps] = ca.Function(f"rk4_interval_{substeps}", [x, u, h, F, p], [xk],
                                      ["x", "u", "h", "F", "p"], ["x_next"])
    return cache[substeps]


def _is_paper_robot(robot) -> bool:
    from ..model.paper import MobileManipulator

    return isinstance(robot, MobileManipulator)


def _joint_kinds(robot) -> list[str]:
    """``"revolute"`` or ``"prismatic"`` per joint (the paper's robot: all angles)."""
    joints = getattr(robot, "joints", None)
    if joints is None or _is_paper_robot(robot):
        return ["revolute"] * robot.n_dof
    return [j.kind for j in joints]


def joint_units(robot) -> list[str]:
    """The unit of each joint coordinate: ``"rad"`` (revolute) or ``"m"`` (prismatic)."""
    return ["m" if k == "prismatic" else "rad" for k in _joint_kinds(robot)]


def default_torque_limit(robot) -> np.ndarray:
    """``(n,)``: the robot's ``effort_limit`` where finite and positive, else
    :data:`DEFAULT_TORQUE_LIMIT` (always the latter for the paper's robot) [N m or N]."""
    n = robot.n_dof
    effort = getattr(robot, "effort_limit", None)
    if effort is None:
        return np.full(n, DEFAULT_TORQUE_LIMIT)
    effort = np.asarray(effort, dtype=float)
    return np.where(np.isfinite(effort) & (effort > 0), effort, DEFAULT_TORQUE_LIMIT)


def default_joint_bounds(robot) -> np.ndarray:
    """``(n, 2)``: ``(lower, upper)`` of each joint, the robot's limits where finite.

    A joint without a limit gets :data:`REVOLUTE_BOUNDS` (revolute) or
    :data:`PRISMATIC_BOUNDS` (prismatic) on that side; the paper's robot, which has no
    limits, gets :data:`RAIL_BOUNDS` on th0 and ``[-pi, pi]`` on the arm joints.  A joint
    limited on one side only keeps a range of the default width on the other.
    """
    n = robot.n_dof
    if _is_paper_robot(robot):
        return np.array([RAIL_BOUNDS] + [REVOLUTE_BOUNDS] * (n - 1), dtype=float)
    default = np.array([PRISMATIC_BOUNDS if k == "prismatic" else REVOLUTE_BOUNDS for k in _joint_kinds(robot)])
    lower = np.asarray(getattr(robot, "lower", np.full(n, -np.inf)), dtype=float)
    upper = np.asarray(getattr(robot, "upper", np.full(n, np.inf)), dtype=float)
    width = default[:, 1] - default[:, 0]
    lo = np.where(np.isfinite(lower), lower, np.where(np.isfinite(upper), np.minimum(default[:, 0], upper - width),
                                                      default[:, 0]))
    hi = np.where(np.isfinite(upper), upper, np.maximum(default[:, 1], lo + width))
    return np.column_stack([lo, hi])


def as_torque_limit(value, n: int) -> np.ndarray:
    """A torque limit as ``n`` positive finite numbers [N m] (a scalar applies to every joint)."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"torque_limit must be a positive number or {n} positive numbers, got {value!r}") from None
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"torque_limit must be a scalar or have shape ({n},), got shape {arr.shape}")
    if not (np.all(np.isfinite(arr)) and np.all(arr > 0)):
        raise ValueError(f"torque_limit must be positive and finite, got {arr.tolist()}")
    return arr


def _joint_bounds(value, n: int) -> np.ndarray:
    bounds = as_array(value, (n, 2), "joint_bounds")
    if not np.all(bounds[:, 0] < bounds[:, 1]):
        raise ValueError(f"joint_bounds must have lower < upper in every row, got {bounds.tolist()}")
    return bounds


def _time_bounds(value) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"T_bounds must be two numbers (lower, upper) [s], got {value!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi):
        raise ValueError(f"T_bounds must satisfy 0 < lower < upper < inf, got {value!r}")
    return lo, hi


def check_inside(robot, q: np.ndarray, bounds: np.ndarray, name: str) -> None:
    """``ValueError`` naming the first joint of ``q`` outside ``bounds`` (``(n, 2)``), if any."""
    outside = (q < bounds[:, 0]) | (q > bounds[:, 1])
    if outside.any():
        i = int(np.argmax(outside))
        unit = joint_units(robot)[i]
        raise ValueError(f"{name}[{i}] (joint {robot.joint_names[i]}) = {q[i]:g} {unit} lies outside its joint "
                         f"bounds [{bounds[i, 0]:g}, {bounds[i, 1]:g}] {unit}")


@dataclasses.dataclass
class PointToPointResult:
    """The solution of :func:`point_to_point` (SI units; rad or m per joint), ``n`` joints.

    Attributes
    ----------
    success : bool
        IPOPT reported success (``Solve_Succeeded`` or ``Solved_To_Acceptable_Level``).
    status : str
        IPOPT's return status.
    objective : str
        ``"min_time"`` or ``"min_effort"``.
    cost : float
        The objective value: ``T + EFFORT_REGULARISATION * int sum (tau/tau_max)^2 dt`` [s]
        for ``min_time``, ``int sum tau^2 dt`` [N^2 m^2 s] for ``min_effort``.
    torque_limit : numpy.ndarray
        ``(n,)`` the limits used [N m].
    max_abs_torque : float
        ``max |tau|`` over joints and intervals [N m].
    solve_time_s : float
        Wall time of the IPOPT solve (problem building excluded) [s].
    T : float
        Duration of the move [s].
    t : numpy.ndarray
        ``(N + 1,)`` the shooting nodes [s].
    q, qd : numpy.ndarray
        ``(N + 1, n)`` joint positions and rates at the nodes.
    tau : numpy.ndarray
        ``(N, n)`` torques [N m], constant on ``[t[k], t[k+1])``.
    iterations : int
        IPOPT iterations.
    substeps : int
        RK4 steps per interval used.
    build_time_s : float
        Wall time spent building the ``Opti`` problem [s].
    q_start, q_goal : numpy.ndarray
        ``(n,)`` the end points.
    joint_bounds : numpy.ndarray
        ``(n, 2)`` the joint bounds used.
    joint_names : tuple of str
        The robot's joint names.
    p : numpy.ndarray
        The inertial parameters planned with.
    """

    success: bool
    status: str
    objective: str
    cost: float
    torque_limit: np.ndarray
    max_abs_torque: float
    solve_time_s: float
    T: float
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    iterations: int = 0
    substeps: int = 1
    build_time_s: float = 0.0
    q_start: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    q_goal: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    joint_bounds: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 2)))
    joint_names: tuple[str, ...] = ()
    p: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))

    def as_dict(self) -> dict[str, Any]:
        """Every field as JSON-serialisable Python (floats, lists); ``torque_limit`` is a list of ``n``."""
        out: dict[str, Any] = {}
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, np.ndarray):
                value = value.tolist()
            elif isinstance(value, tuple):
                value = list(value)
            elif isinstance(value, (bool, np.bool_)):
                value = bool(value)
            elif isinstance(value, (int, np.integer)):
                value = int(value)
            elif isinstance(value, (float, np.floating)):
                value = float(value)
            out[field.name] = value
        return out


def point_to_point(robot, q_start, q_goal, *, torque_limit=None, joint_bounds=None,
                   objective: str = "min_time", N: int = 50, T: float | None = None,
                   method: str = "multiple_shooting", substeps: int | None = None, wrench=None,
                   T_bounds: tuple[float, float] = DEFAULT_T_BOUNDS,
                   ipopt_options: dict[str, Any] | None = None, p=None) -> PointToPointResult:
    """A torque-limited move from rest at ``q_start`` to rest at ``q_goal``.

    Direct multiple shooting: the states ``x_k`` (interleaved, Eq. 37) at ``N + 1`` nodes and
    the torques ``tau_k`` on ``N`` equal intervals are the decision variables; continuity
    ``x_{k+1} = RK4(x_k, tau_k, T / N)`` (:func:`rk4_interval`) is imposed on every
    interval, ``qd = 0`` at both ends.  The initial guess interpolates ``q`` linearly from
    start to goal with the matching constant rate, and the torques hold gravity (clipped to
    the limits).  One ``casadi.Opti`` is built per call, with all intervals evaluated by
    one (threaded) ``map`` of the interval Function.

    Parameters
    ----------
    robot : Robot or MobileManipulator
        Any model with the dynamics Functions of
        :class:`~casadi_manip.model.dynamics.DynamicsModel`; ``n = robot.n_dof`` joints.
    q_start, q_goal : array_like
        ``(n,)`` joint positions [rad or m], inside ``joint_bounds``.
    torque_limit : float or array_like, optional
        ``|tau_i| <= torque_limit_i`` [N m or N]; a scalar applies to every joint.  Default
        :func:`default_torque_limit`: the robot's effort limits where finite, else 10.
    joint_bounds : array_like, optional
        ``(n, 2)``: ``(lower, upper)`` of each joint; default :func:`default_joint_bounds`
        (the robot's limits where finite; rail [-2, 2] rad and arm [-pi, pi] for the paper's
        robot).  Imposed at the nodes.
    objective : {"min_time", "min_effort"}
        ``min_time``: free ``T`` within ``T_bounds``, cost ``T`` plus
        :data:`EFFORT_REGULARISATION` times the normalised effort.  ``min_effort``: fixed
        ``T``, cost ``int_0^T sum_i tau_i^2 dt``.
    N : int, default 50
        Shooting intervals (>= 2).
    T : float, optional
        Duration of a ``min_effort`` move [s], default 1.0; must be omitted for ``min_time``.
    method : {"multiple_shooting"}
        The transcription (the only one implemented).
    substeps : int, optional
        RK4 steps per shooting interval; default the fewest that keep each step within
        :data:`MAX_SUBSTEP` (5 ms) for the duration guessed (``min_time``) or given.
    wrench : array_like, optional
        A constant wrench ``F`` (6,) acting during the move (docs/conventions.md), default none.
    T_bounds : (float, float), default (0.05, 10)
        Bounds of the free final time of ``min_time`` [s].
    ipopt_options : dict, optional
        Added to :data:`IPOPT_OPTIONS` (e.g. ``{"hessian_approximation": "limited-memory"}``).
    p : array_like, optional
        The inertial parameters to plan with, ``(robot.n_params,)``; default the model's
        nominal ones (``robot.inertial_parameters()``).

    Returns
    -------
    PointToPointResult
        Also when IPOPT fails (``success`` False, ``status`` says why): the last iterate.

    Raises
    ------
    ValueError
        For a wrong shape, a non-finite value, a non-positive limit, a start or goal outside
        the joint bounds, an unknown objective or method.

    Notes
    -----
    IPOPT finds a local optimum.  ``min_effort`` is markedly non-convex when gravity acts:
    ``int tau^2`` includes the torque that holds the arm up, so over longer durations the
    optimum swings joints towards configurations where gravity needs little torque (on the
    paper's robot's default move over 1 s, th3 goes to its -pi bound), and which local
    optimum is found can depend on ``N``.  For the same reason the minimum effort falls with
    ``T`` only while the inertial part (about ``1/T^3``) dominates the holding part (about
    ``T``).  The exact Hessian of the Lagrangian is used; its cost grows with ``substeps``
    (``ipopt_options={"hessian_approximation": "limited-memory"}`` trades it for more
    iterations).

    Examples
    --------
    >>> import casadi_manip as cm
    >>> from casadi_manip.optimal import point_to_point
    >>> res = point_to_point(cm.MobileManipulator(), [0, 0.1, 0.1, 0.1], [0.2, 0.3, 0.2, 0.1], N=10)
    >>> res.success, res.q.shape, res.tau.shape, res.max_abs_torque <= 10 + 1e-6
    (True, (11, 4), (10, 4), True)
    """
    n = robot.n_dof
    q_start = as_vector(q_start, n, "q_start")
    q_goal = as_vector(q_goal, n, "q_goal")
    limit = as_torque_limit(default_torque_limit(robot) if torque_limit is None else torque_limit, n)
    bounds = _joint_bounds(default_joint_bounds(robot) if joint_bounds is None else joint_bounds, n)
    check_inside(robot, q_start, bounds, "q_start")
    check_inside(robot, q_goal, bounds, "q_goal")
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {list(OBJECTIVES)}, got {objective!r}")
    if method != "multiple_shooting":
        raise ValueError(f"method must be 'multiple_shooting', got {method!r}")
    N = as_int(N, "N", 2)
    F = as_wrench(wrench)
    params = robot.inertial_parameters() if p is None else as_vector(p, robot.n_params, "p")
    T_lo, T_hi = _time_bounds(T_bounds)
    if objective == "min_time":
        if T is not None:
            raise ValueError("T is the fixed duration of a min_effort move; min_time chooses it (see T_bounds)")
    else:
        T = 1.0 if T is None else as_positive(T, "T")
    if ipopt_options is not None and not isinstance(ipopt_options, dict):
        raise ValueError(f"ipopt_options must be a dict, got {type(ipopt_options).__name__}")
    t_build = time.perf_counter()
    if objective == "min_effort":
        T_guess = T
    else:
        T_guess = float(np.clip(_time_guess(robot, q_start, q_goal, limit, params), T_lo, T_hi))
    if substeps is None:
        substeps = max(1, int(np.ceil(T_guess / N / MAX_SUBSTEP - 1e-9)))
    interval = rk4_interval(robot, substeps)
    opti = ca.Opti()
    X = opti.variable(robot.n_state, N + 1)
    U = opti.variable(n, N)
    if objective == "min_time":
        T_var = opti.variable()
        opti.subject_to(opti.bounded(T_lo, T_var, T_hi))
        opti.set_initial(T_var, T_guess)
        duration = T_var
    else:
        duration = T
    h = duration / N
    X_next = interval.map(N, "thread", 2)(X[:, :-1], U, h, ca.DM(F), ca.DM(params))
    opti.subject_to(X[:, 1:] == X_next)
    opti.subject_to(X[:, 0] == ca.DM(_interleave(q_start, np.zeros(n))))
    opti.subject_to(X[:, -1] == ca.DM(_interleave(q_goal, np.zeros(n))))
    lim = ca.repmat(ca.DM(limit), 1, N)
    opti.subject_to(opti.bounded(-lim, U, lim))
    lo, hi = (ca.repmat(ca.DM(bounds[:, j]), 1, N + 1) for j in (0, 1))
    opti.subject_to(opti.bounded(lo, X[0::2, :], hi))
    if objective == "min_time":
        opti.minimize(T_var + EFFORT_REGULARISATION * h * ca.sumsqr(U / lim))
    else:
        opti.minimize(h * ca.sumsqr(U))
    # Initial guess: linear interpolation of q, the matching constant rate, gravity torques.
    s = np.linspace(0.0, 1.0, N + 1)
    Q0 = q_start[None, :] + s[:, None] * (q_goal - q_start)[None, :]
    X0 = np.empty((robot.n_state, N + 1))
    X0[0::2] = Q0.T
    X0[1::2] = ((q_goal - q_start) / T_guess)[:, None]
    opti.set_initial(X, X0)
    hold = robot.functions["inverse_dynamics"].map(N)(Q0[:-1].T, np.zeros((n, N)), np.zeros((n, N)), F, params)
    opti.set_initial(U, np.clip(np.array(hold), -limit[:, None], limit[:, None]))
    opts = {**IPOPT_OPTIONS, **(ipopt_options or {})}
    opti.solver("ipopt", {"print_time": False, "error_on_fail": False}, opts)
    build_time = time.perf_counter() - t_build

    t0 = time.perf_counter()
    try:
        value = opti.solve_limited().value  # the solution, or the last iterate at max_iter
    except RuntimeError:  # IPOPT failed (infeasible, restoration failed, ...): the last iterate
        value = opti.debug.value
    solve_time = time.perf_counter() - t0
    stats = opti.stats()
    Tv = float(value(duration)) if objective == "min_time" else float(T)
    Xv = np.array(value(X)).reshape(robot.n_state, N + 1)
    Uv = np.array(value(U)).reshape(n, N)
    return PointToPointResult(
        success=bool(stats.get("success", False)), status=str(stats.get("return_status", "unknown")),
        objective=objective, cost=float(value(opti.f)), torque_limit=limit,
        max_abs_torque=float(np.abs(Uv).max()), solve_time_s=solve_time, T=Tv,
        t=np.linspace(0.0, Tv, N + 1), q=Xv[0::2].T.copy(), qd=Xv[1::2].T.copy(), tau=Uv.T.copy(),
        iterations=int(stats.get("iter_count", 0)), substeps=substeps, build_time_s=build_time,
        q_start=q_start, q_goal=q_goal, joint_bounds=bounds, joint_names=tuple(robot.joint_names), p=params)


def _interleave(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    return np.column_stack([q, qd]).ravel()


def _time_guess(robot, q_start: np.ndarray, q_goal: np.ndarray, limit: np.ndarray, p: np.ndarray) -> float:
    """1.5 times the slowest joint's bang-bang time ``2 sqrt(|dq| D_ii / tau_max)`` at the midpoint."""
    D = np.array(robot.functions["mass_matrix"]((q_start + q_goal) / 2, p))
    return 1.5 * float(np.max(2.0 * np.sqrt(np.abs(q_goal - q_start) * np.diag(D) / limit))) + 1e-3
