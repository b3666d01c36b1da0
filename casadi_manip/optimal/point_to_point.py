"""Torque-limited point-to-point moves: CasADi ``Opti`` and IPOPT, direct multiple shooting.

:func:`point_to_point` moves the ``n`` joints ``q`` of any robot (a
:class:`~casadi_manip.model.robot.Robot` or the paper's
:class:`~casadi_manip.paper.robot.MobileManipulator`) from rest at ``q_start`` to rest at
``q_goal`` in minimum time or with minimum effort, subject to the torque limits
``|tau_i| <= tau_max_i`` and the joint bounds, on the model's
``state_derivative(x, u, F, p)`` (the interleaved state of Eq. 37) integrated over each
shooting interval by RK4 with a few substeps, the torque held constant on the interval.
The inertial parameters ``p`` are the model's nominal ones unless ``p=`` plans with others
(a payload, identified parameters).

Defaults (SI units; radians for revolute joints, metres for prismatic ones), taken from the
robot (:func:`default_torque_limit`, :func:`default_joint_bounds`, defined with the other limit
helpers in :mod:`casadi_manip.optimal.limits`; :func:`rk4_interval` is
:mod:`casadi_manip.optimal.integrators`'):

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
  minimum effort: the duration is fixed, 1 s unless given;
* solver limits: IPOPT stops after :data:`DEFAULT_MAX_ITER` = 1000 iterations or
  :data:`DEFAULT_TIME_LIMIT` = 300 s of solving, and the result reports IPOPT's status
  (``Maximum_Iterations_Exceeded``, ``Maximum_WallTime_Exceeded``, ...).

Before anything is built, a move is refused (``ValueError``) when it cannot be made or would
not fit in memory: when holding the start or the goal at rest needs more torque than the
limit (:func:`check_holding`), or when the problem's estimated memory
(:func:`memory_needed`) exceeds half the memory available.
"""

from __future__ import annotations

import contextlib
import dataclasses
import signal
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import casadi as ca
import numpy as np

from .._budget import check_memory, format_bytes
from .._checks import (
    SolverError,
    as_array,
    as_choice,
    as_instance,
    as_int,
    as_positive,
    as_vector,
    as_wrench,
)
from .._progress import CallbackBar, note
from .._progress import progress as progress_bar
from ..model.dynamics import interleave
from ._guards import as_parameters
from .integrators import rk4_interval
from .limits import (
    DEFAULT_TORQUE_LIMIT,
    PRISMATIC_BOUNDS,
    RAIL_BOUNDS,
    REVOLUTE_BOUNDS,
    as_joint_bounds,
    as_torque_limit,
    check_holding,
    check_inside,
    default_joint_bounds,
    default_torque_limit,
    joint_units,
)
from .solver_options import check_solver_options

__all__ = [
    "DEFAULT_MAX_ITER",
    "DEFAULT_TIME_LIMIT",
    "DEFAULT_TORQUE_LIMIT",
    "DEFAULT_T_BOUNDS",
    "EFFORT_REGULARISATION",
    "IPOPT_OPTIONS",
    "MAX_SUBSTEP",
    "OBJECTIVES",
    "ON_FAILURE",
    "PRISMATIC_BOUNDS",
    "RAIL_BOUNDS",
    "REVOLUTE_BOUNDS",
    "PointToPointResult",
    "SolverBar",
    "SolverProgress",
    "as_torque_limit",
    "check_holding",
    "check_inside",
    "default_joint_bounds",
    "default_torque_limit",
    "joint_units",
    "memory_needed",
    "point_to_point",
    "rk4_interval",
]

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
IPOPT_OPTIONS: dict[str, Any] = {"print_level": 0, "sb": "yes"}
#: IPOPT's iteration limit (``max_iter``) unless given: the moves of the tests converge in 30 to
#: 110 iterations, a UR5 in a few hundred.
DEFAULT_MAX_ITER = 1000
#: Wall-time limit of the IPOPT solve unless given [s] (``max_wall_time``): a UR5 move with the
#: exact Hessian takes about 75 s on 2 cores.
DEFAULT_TIME_LIMIT = 300.0
#: Memory model of :func:`memory_needed` [bytes], fitted to the peak memory on the paper's robot
#: and a UR5 (N = 10 to 3000, 1 to 50 substeps; the fits are within 5 %) and rounded up by about
#: 30 %, so that the estimate is 1.3 (large problems) to 2 (small ones) times the measured peak:
#: per node of the interval Function and per variable of an interval (the exact Hessian's
#: symbolic construction dominates: 776 measured; L-BFGS needs the Jacobian only: 307) ...
_BYTES_PER_NODE_VARIABLE = {"exact": 1000, "limited-memory": 400}
#: ... per entry ``m (m + n_state)`` of an interval's Hessian and Jacobian blocks, per interval
#: (sparse matrices, factorisation, IPOPT's vectors: 700 measured with the exact Hessian, 560
#: with L-BFGS) ...
_BYTES_PER_INTERVAL_ENTRY = {"exact": 1000, "limited-memory": 800}
#: ... and a fixed part (solver, Opti, the problem's graph).
_BYTES_FIXED = 64e6
#: Most RK4 substeps per interval (far beyond any memory: it bounds the arithmetic of the estimate).
_MAX_SUBSTEPS = 2**31
#: IPOPT statuses that mean a solution.
_SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
#: What :func:`point_to_point` does when IPOPT does not succeed: ``"raise"`` a
#: :class:`~casadi_manip.SolverError` (the default), or ``"return"`` the last iterate in a
#: :class:`PointToPointResult` whose ``success`` is False.
ON_FAILURE = ("raise", "return")


def _time_bounds(value) -> tuple[float, float]:
    lo, hi = as_array(value, (2,), "T_bounds (lower, upper) [s]")
    if not 0 < lo < hi:
        raise ValueError(f"T_bounds must satisfy 0 < lower < upper < inf, got {value!r}")
    return float(lo), float(hi)


def memory_needed(robot, N: int, substeps: int, hessian: str = "exact") -> float:
    """Estimated peak memory of :func:`point_to_point` [bytes], an upper estimate.

    One interval has ``m = n_state + n + 1`` variables (state, torque, duration) and its RK4
    Function about ``4 substeps`` copies of the ``state_derivative`` nodes.  IPOPT's derivatives
    are built symbolically from that Function (``m`` directions over its nodes), and the
    sparse problem has about ``m (m + n_state)`` entries per interval (its Hessian and
    Jacobian blocks)::

        bytes = a * nodes * m + b * N * m * (m + n_state) + 64 MB

    with ``a = 1000`` (exact Hessian) or ``400`` (``hessian="limited-memory"``) and ``b = 1000``
    or ``800``: measured peaks on the paper's robot and a UR5 rounded up by 30 %; the estimate
    is 1.3 to 2 times the measured peak (e.g. 9.6 GB for a measured 7.1 GB at N = 10 with 200
    substeps, ``tests/optimal/test_optimize_limits.py``).

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model.
    N : int
        Shooting intervals.
    substeps : int
        RK4 steps per interval.
    hessian : {"exact", "limited-memory"}
        IPOPT's Hessian.
    """
    key = "limited-memory" if hessian == "limited-memory" else "exact"
    m = robot.n_state + robot.n_dof + 1
    nodes = 4 * substeps * robot.functions["state_derivative"].n_nodes()
    return (
        _BYTES_PER_NODE_VARIABLE[key] * nodes * m
        + _BYTES_PER_INTERVAL_ENTRY[key] * N * m * (m + robot.n_state)
        + _BYTES_FIXED
    )


@dataclasses.dataclass
class PointToPointResult:
    """The solution of :func:`point_to_point` (SI units; rad or m per joint), ``n`` joints.

    Attributes
    ----------
    success : bool
        IPOPT reported success (``Solve_Succeeded`` or ``Solved_To_Acceptable_Level``) and its
        solution is finite.  :func:`point_to_point` returns a result without success only with
        ``on_failure="return"``.
    status : str
        IPOPT's return status (``return_status``), e.g. ``Solve_Succeeded``,
        ``Maximum_Iterations_Exceeded``, ``Maximum_WallTime_Exceeded``,
        ``Infeasible_Problem_Detected``; :attr:`message` explains it.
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
    wall_time_s : float
        Wall time of the whole call: validation, building and solving [s].
    max_iter : int
        IPOPT's iteration limit used.
    time_limit : float
        IPOPT's wall-time limit used [s].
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
    wall_time_s: float = 0.0
    max_iter: int = DEFAULT_MAX_ITER
    time_limit: float = DEFAULT_TIME_LIMIT

    @property
    def message(self) -> str:
        """One sentence: the outcome, and for a failure what stopped IPOPT and what to change."""
        reasons = {
            "Maximum_Iterations_Exceeded": f"it reached the iteration limit max_iter={self.max_iter} (--max-iter) "
            "before converging",
            "Maximum_WallTime_Exceeded": f"it reached the time limit time_limit={self.time_limit:g} s "
            "(--time-limit) before converging",
            "Maximum_CpuTime_Exceeded": "it reached its CPU-time limit (max_cpu_time) before converging",
            "Infeasible_Problem_Detected": "it found the constraints locally infeasible: the torque limits, joint "
            "bounds and time bounds may not allow this move (a larger torque limit, "
            "wider bounds or a longer duration may)",
            "Restoration_Failed": "its restoration phase failed to find a feasible point (the move may be "
            "infeasible, or a larger N or another objective may help)",
        }
        done = f"IPOPT {self.status} after {self.iterations} iterations in {self.solve_time_s:.3g} s"
        if self.success:
            return done
        if self.status in _SUCCESS:  # IPOPT's word, but NaN or inf in its solution
            return f"{done}: its solution is not finite; the result holds the last iterate"
        return f"{done}: {reasons.get(self.status, 'it did not converge')}; the result holds the last iterate"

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


def point_to_point(
    robot,
    q_start,
    q_goal,
    *,
    torque_limit=None,
    joint_bounds=None,
    objective: str = "min_time",
    N: int = 50,
    T: float | None = None,
    method: str = "multiple_shooting",
    substeps: int | None = None,
    wrench=None,
    T_bounds: tuple[float, float] = DEFAULT_T_BOUNDS,
    ipopt_options: dict[str, Any] | None = None,
    p=None,
    max_iter: int | None = None,
    time_limit: float | None = None,
    progress: bool | Callable[[SolverProgress], None] | None = False,
    on_failure: str = "raise",
) -> PointToPointResult:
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
        Added to :data:`IPOPT_OPTIONS` (e.g. ``{"hessian_approximation": "limited-memory"}``);
        its ``max_iter`` or ``max_wall_time`` stand for the arguments below.
    p : array_like, optional
        The inertial parameters to plan with, ``(robot.n_params,)``; default the model's
        nominal ones (``robot.inertial_parameters()``).
    max_iter : int, optional
        IPOPT's iteration limit (>= 1), default :data:`DEFAULT_MAX_ITER` (1000).
    time_limit : float, optional
        Wall-time limit of the IPOPT solve [s] (IPOPT's ``max_wall_time``, checked once per
        iteration), default :data:`DEFAULT_TIME_LIMIT` (300 s).  Building the problem is not
        counted; its memory is estimated and refused up front instead.
    progress : bool or callable
        False (default) or None: nothing is shown (IPOPT itself prints nothing).  True: the
        problem's size on stderr, then a progress bar of the IPOPT iterations with the cost
        and the constraint violation when stderr is a terminal (:class:`SolverBar`).  A
        callable is called with a :class:`SolverProgress` once before the problem is built
        (its size and estimated memory), then after every IPOPT iteration (iteration,
        elapsed time, cost, constraint violation).
    on_failure : {"raise", "return"}
        When IPOPT does not succeed (it fails, or stops at a limit): ``"raise"`` (default) a
        :class:`~casadi_manip.SolverError`; ``"return"`` the last iterate in a result whose
        ``success`` is False (``status`` is IPOPT's ``return_status``, ``message`` explains it),
        as the command line does to write it.

    Returns
    -------
    PointToPointResult
        The solution (``success`` True); with ``on_failure="return"`` also the last iterate of
        a solve that did not succeed (``success`` False).

    Raises
    ------
    SolverError
        With ``on_failure="raise"``, when IPOPT does not succeed or its solution is not finite:
        ``status`` is IPOPT's ``return_status``, ``iteration`` its iteration count, ``inputs``
        the move's ``q_start``, ``q_goal``, ``N``, ``T``, ``torque_limit`` and ``p``; the
        message says what stopped IPOPT and what to change.  Also when IPOPT cannot start.
    ValueError
        Before any work, for a wrong type, shape or range of any argument, a non-finite
        value, a non-positive limit, a start or goal outside the joint bounds, an unknown
        objective or method; when holding the start or the goal at rest needs more torque
        than the limit (:func:`check_holding`); when the problem would need more than half
        the available memory (:func:`memory_needed`, naming ``N``); when IPOPT refuses an
        entry of ``ipopt_options``.
    KeyboardInterrupt
        On Ctrl-C during the solve (CasADi would turn it into the status
        ``NonIpopt_Exception_Thrown``).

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
    t_call = time.perf_counter()
    from ..model.dynamics import DynamicsModel

    as_instance(robot, DynamicsModel, "robot")
    n = robot.n_dof
    q_start = as_vector(q_start, n, "q_start")
    q_goal = as_vector(q_goal, n, "q_goal")
    limit = as_torque_limit(default_torque_limit(robot) if torque_limit is None else torque_limit, n)
    bounds = as_joint_bounds(default_joint_bounds(robot) if joint_bounds is None else joint_bounds, n)
    check_inside(robot, q_start, bounds, "q_start")
    check_inside(robot, q_goal, bounds, "q_goal")
    as_choice(objective, "objective", OBJECTIVES)
    as_choice(method, "method", ("multiple_shooting",))
    N = as_int(N, "N", 2)
    F = as_wrench(wrench)
    params = as_parameters(robot, p)
    T_lo, T_hi = _time_bounds(T_bounds)
    if objective == "min_time":
        if T is not None:
            raise ValueError(
                "T is the fixed duration of a min_effort move; min_time chooses it (see T_bounds)"
            )
    else:
        T = 1.0 if T is None else as_positive(T, "T")
    if substeps is not None:
        substeps = as_int(substeps, "substeps", maximum=_MAX_SUBSTEPS)
    opts = _ipopt_options(ipopt_options, max_iter, time_limit)
    if not (isinstance(progress, bool) or progress is None or callable(progress)):
        raise ValueError(f"progress must be a callable, True, False or None, got {type(progress).__name__}")
    as_choice(on_failure, "on_failure", ON_FAILURE)
    with contextlib.ExitStack() as stack:
        if progress is True:
            progress = stack.enter_context(SolverBar("point_to_point"))
        res = _point_to_point(
            robot,
            t_call,
            n,
            q_start,
            q_goal,
            limit,
            bounds,
            objective,
            N,
            T,
            F,
            params,
            (T_lo, T_hi),
            substeps,
            opts,
            progress or None,
        )
    if not res.success and on_failure == "raise":
        reason = res.message.removesuffix("; the result holds the last iterate")
        raise SolverError(
            f"point_to_point: {reason}; no trajectory is returned (on_failure='return' gives the "
            "last iterate, flagged success=False)",
            solver="ipopt",
            status=res.status,
            iteration=res.iterations,
            inputs={"q_start": q_start, "q_goal": q_goal, "N": N, "T": T, "torque_limit": limit, "p": params},
        )
    return res


def _point_to_point(
    robot,
    t_call: float,
    n: int,
    q_start: np.ndarray,
    q_goal: np.ndarray,
    limit: np.ndarray,
    bounds: np.ndarray,
    objective: str,
    N: int,
    T: float | None,
    F: np.ndarray,
    params: np.ndarray,
    T_bounds: tuple[float, float],
    substeps: int | None,
    opts: dict,
    progress: Callable[[SolverProgress], None] | None,
) -> PointToPointResult:
    """:func:`point_to_point` once every argument is checked."""
    T_lo, T_hi = T_bounds
    check_holding(robot, q_start, limit, F, params, "the start q_start (--start)")
    check_holding(robot, q_goal, limit, F, params, "the goal q_goal (--goal)")

    t_build = time.perf_counter()
    if objective == "min_effort":
        T_guess = T
    else:
        T_guess = float(np.clip(_time_guess(robot, q_start, q_goal, limit, params), T_lo, T_hi))
    given = substeps is not None
    if not given:
        substeps = int(np.clip(np.ceil(T_guess / N / MAX_SUBSTEP - 1e-9), 1, _MAX_SUBSTEPS))
    hessian = str(opts.get("hessian_approximation", "exact"))
    memory = _check_size(robot, N, substeps, given, T_guess, hessian)
    start = SolverProgress(
        "build",
        -1,
        time.perf_counter() - t_call,
        float("nan"),
        float("nan"),
        N,
        substeps,
        memory,
        hessian,
        int(opts["max_iter"]),
        float(opts["max_wall_time"]),
    )
    if progress is not None:
        progress(start)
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
    opti.subject_to(X[:, 0] == ca.DM(interleave(q_start, np.zeros(n))))
    opti.subject_to(X[:, -1] == ca.DM(interleave(q_goal, np.zeros(n))))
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
    hold = robot.functions["inverse_dynamics"].map(N)(
        Q0[:-1].T, np.zeros((n, N)), np.zeros((n, N)), F, params
    )
    opti.set_initial(U, np.clip(np.array(hold), -limit[:, None], limit[:, None]))
    opti.solver("ipopt", {"print_time": False, "error_on_fail": False}, opts)
    build_time = time.perf_counter() - t_build

    t0 = time.perf_counter()
    if progress is not None:
        opti.callback(_reporter(opti, progress, start, t_call))
    value, stats = _solve(opti)
    solve_time = time.perf_counter() - t0
    Tv = float(value(duration)) if objective == "min_time" else float(T)
    Xv = np.array(value(X)).reshape(robot.n_state, N + 1)
    Uv = np.array(value(U)).reshape(n, N)
    status = str(stats.get("return_status", "unknown"))
    finite = bool(np.all(np.isfinite(Xv)) and np.all(np.isfinite(Uv)) and np.isfinite(Tv))
    return PointToPointResult(
        success=bool(stats.get("success", False)) and status in _SUCCESS and finite,
        status=status,
        objective=objective,
        cost=float(value(opti.f)),
        torque_limit=limit,
        max_abs_torque=float(np.abs(Uv).max()),
        solve_time_s=solve_time,
        T=Tv,
        t=np.linspace(0.0, Tv, N + 1),
        q=Xv[0::2].T.copy(),
        qd=Xv[1::2].T.copy(),
        tau=Uv.T.copy(),
        iterations=int(stats.get("iter_count", 0)),
        substeps=substeps,
        build_time_s=build_time,
        q_start=q_start,
        q_goal=q_goal,
        joint_bounds=bounds,
        joint_names=tuple(robot.joint_names),
        p=params,
        wall_time_s=time.perf_counter() - t_call,
        max_iter=int(opts["max_iter"]),
        time_limit=float(opts["max_wall_time"]),
    )


@dataclasses.dataclass(frozen=True)
class SolverProgress:
    """What :func:`point_to_point` passes to ``progress``: once with ``stage="build"`` before
    the problem is built (IPOPT's derivatives can take minutes for many substeps), then with
    ``stage="iterate"`` after every IPOPT iteration."""

    #: ``"build"`` or ``"iterate"``.
    stage: str
    #: IPOPT's iteration number (0 is the initial point; -1 while building).
    iteration: int
    #: Wall time since :func:`point_to_point` was called [s].
    elapsed_s: float
    #: The objective at the iterate (NaN while building).
    cost: float
    #: IPOPT's primal infeasibility, the largest constraint violation ``inf_pr`` (NaN while building).
    infeasibility: float
    #: Shooting intervals and RK4 substeps per interval.
    N: int
    substeps: int
    #: :func:`memory_needed` for the problem [bytes].
    memory_bytes: float
    #: IPOPT's Hessian (``"exact"`` or ``"limited-memory"``) and its limits: iterations and wall time [s].
    hessian: str = "exact"
    max_iter: int = DEFAULT_MAX_ITER
    time_limit: float = DEFAULT_TIME_LIMIT


class SolverBar(contextlib.AbstractContextManager):
    """The ``progress`` of :func:`point_to_point` that shows it on stderr
    (``casadi_manip._progress``): the problem's size before it is built and the first
    iterate as lines of their own (shown also when stderr is not a terminal, so that a log
    says what runs), then a bar of the IPOPT iterations with the cost and the constraint
    violation (shown when stderr is a terminal).  Use it as a context manager, so that the
    bar is closed when the solve ends.

    Parameters
    ----------
    prefix : str
        Put in front of each line (``"optimize"`` for the command line).
    enabled : bool, optional
        Whether the bar is shown: None (default) when stderr is a terminal, True always,
        False never (the lines are printed all the same).
    """

    def __init__(self, prefix: str = "point_to_point", enabled: bool | None = None) -> None:
        self.prefix, self.enabled, self.bar = prefix, enabled, None

    def __call__(self, p: SolverProgress) -> None:
        """Show one :class:`SolverProgress`.

        Parameters
        ----------
        p : SolverProgress
            What :func:`point_to_point` reports.
        """
        if p.stage == "build":
            steps = f"{p.substeps} RK4 substep{'s' if p.substeps > 1 else ''}"
            note(
                f"{self.prefix}: building N={p.N} intervals x {steps}, {p.hessian} Hessian (about "
                f"{format_bytes(p.memory_bytes)} of memory); IPOPT stops after {p.max_iter} iterations or "
                f"{p.time_limit:g} s"
            )
            self.close()
            bar = progress_bar(None, desc=f"{self.prefix}: IPOPT", unit="it", enabled=self.enabled)
            self.bar = CallbackBar(bar, _describe_iterate, lambda q: q.iteration)
            return
        if p.iteration == 0:
            note(f"{self.prefix}: iteration 0 at {p.elapsed_s:.1f} s: {_describe_iterate(p)}")
        if self.bar is not None:
            self.bar(p)

    def close(self) -> None:
        """End the bar's line (nothing if none is open)."""
        if self.bar is not None:
            self.bar.bar.close()
            self.bar = None

    def __exit__(self, *exc) -> None:
        self.close()


def _describe_iterate(p: SolverProgress) -> str:
    return f"cost {p.cost:.6g}, constraint violation {p.infeasibility:.2g}"


def _ipopt_options(ipopt_options, max_iter, time_limit) -> dict[str, Any]:
    """:data:`IPOPT_OPTIONS`, the limits and the user's options, validated."""
    if ipopt_options is None:
        ipopt_options = {}
    if not isinstance(ipopt_options, dict) or not all(isinstance(k, str) for k in ipopt_options):
        raise ValueError(f"ipopt_options must be a dict with option names as keys, got {ipopt_options!r:.80}")
    check_solver_options(
        "ipopt",
        ipopt_options,
        {"print_time": False, **{f"ipopt.{k}": v for k, v in IPOPT_OPTIONS.items()}},
        "ipopt_options",
        prefix="ipopt.",
    )
    for arg, option in (("max_iter", "max_iter"), ("time_limit", "max_wall_time")):
        if option in ipopt_options and {"max_iter": max_iter, "time_limit": time_limit}[arg] is not None:
            raise ValueError(f"give {arg} or ipopt_options[{option!r}], not both")
    max_iter = ipopt_options.get("max_iter", DEFAULT_MAX_ITER if max_iter is None else max_iter)
    time_limit = ipopt_options.get("max_wall_time", DEFAULT_TIME_LIMIT if time_limit is None else time_limit)
    return {
        **IPOPT_OPTIONS,
        **ipopt_options,
        "max_iter": as_int(max_iter, "max_iter"),
        "max_wall_time": as_positive(time_limit, "time_limit"),
    }


def _check_size(robot, N: int, substeps: int, given: bool, T_guess: float, hessian: str) -> float:
    """:func:`memory_needed`, refused naming ``N`` and the substeps if it exceeds half the memory
    available; the estimate [bytes]."""
    argument = f"N={N} (--N)" + (f" with substeps={substeps}" if given or substeps > 1 else "")
    why = (
        ""
        if given or substeps == 1
        else (
            f"the {substeps} substeps are one RK4 step per {MAX_SUBSTEP * 1e3:g} ms "
            f"of the {T_guess:.3g} s move; "
        )
    )
    return check_memory(
        memory_needed(robot, N, substeps, hessian),
        argument,
        f"{why}choose a smaller N, fewer substeps (substeps=), or the L-BFGS Hessian "
        "(ipopt_options={'hessian_approximation': 'limited-memory'}, --hessian limited-memory)",
    )


def _reporter(
    opti: ca.Opti, progress: Callable[[SolverProgress], None], start: SolverProgress, t_call: float
) -> Callable[[int], None]:
    """The ``Opti.callback`` that passes a :class:`SolverProgress` to ``progress``."""

    def report(i: int) -> None:
        iterations = opti.debug.stats().get("iterations", {})
        last = {k: float(v[-1]) for k, v in iterations.items() if k in ("obj", "inf_pr") and len(v)}
        progress(
            dataclasses.replace(
                start,
                stage="iterate",
                iteration=int(i),
                elapsed_s=time.perf_counter() - t_call,
                cost=last.get("obj", float("nan")),
                infeasibility=last.get("inf_pr", float("nan")),
            )
        )

    return report


@contextlib.contextmanager
def _interrupts() -> Iterator[list]:
    """Record a Ctrl-C during the solve: CasADi turns it into the IPOPT status
    ``NonIpopt_Exception_Thrown`` (and a warning), so the caller re-raises it."""
    hits: list = []
    if (
        threading.current_thread() is not threading.main_thread()
        or signal.getsignal(signal.SIGINT) is not signal.default_int_handler
    ):
        yield hits
        return

    def handler(signum, frame):
        hits.append(signum)
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield hits
    finally:
        signal.signal(signal.SIGINT, previous)


def _solve(opti: ca.Opti) -> tuple[Callable, dict]:
    """Run IPOPT: ``(value, stats)`` of the solution or the last iterate."""
    with _interrupts() as hits:
        try:
            value = opti.solve_limited().value  # the solution, or the last iterate at a limit
        except RuntimeError as exc:  # IPOPT failed (infeasible, restoration failed, ...): the last iterate
            value, failure = opti.debug.value, str(exc)
        else:
            failure = ""
    if hits:
        raise KeyboardInterrupt
    try:
        return value, opti.stats()
    except RuntimeError:  # no iterate at all: the solver could not start (its options were checked before)
        pass
    last = (failure.strip().splitlines() or ["no message"])[-1][-300:]
    raise SolverError(
        f"point_to_point: IPOPT could not start: {last}", solver="ipopt", status="not_started"
    ) from None


def _time_guess(robot, q_start: np.ndarray, q_goal: np.ndarray, limit: np.ndarray, p: np.ndarray) -> float:
    """1.5 times the slowest joint's bang-bang time ``2 sqrt(|dq| D_ii / tau_max)`` at the midpoint."""
    D = np.array(robot.functions["mass_matrix"]((q_start + q_goal) / 2, p))
    return 1.5 * float(np.max(2.0 * np.sqrt(np.abs(q_goal - q_start) * np.diag(D) / limit))) + 1e-3
