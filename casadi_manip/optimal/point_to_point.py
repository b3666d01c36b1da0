"""Torque-limited point-to-point moves: CasADi ``Opti`` and IPOPT, direct multiple shooting.

:func:`point_to_point` moves the ``n`` joints ``q`` of any robot (a
:class:`~casadi_manip.model.robot.Robot` or the paper's
:class:`~casadi_manip.paper.robot.MobileManipulator`) from rest at ``q_start`` to rest at
``q_goal`` in minimum time or with minimum effort, subject to the torque limits
``|tau_i| <= tau_max_i``, the velocity limits ``|qd_i| <= qd_max_i``, the acceleration limits
``|qdd_i| <= qdd_max_i`` and the joint bounds, on the model's
``state_derivative(x, u, F, p)`` (the interleaved state of Eq. 37) integrated over each
shooting interval by RK4 with a few substeps, the torque held constant on the interval.
The inertial parameters ``p`` are the model's nominal ones unless ``p=`` plans with others
(a payload, identified parameters).  A robot on a wheeled base
(:class:`~casadi_manip.model.wheeled.WheeledRobot`) is moved by
:func:`~casadi_manip.optimal.wheeled.wheeled_point_to_point`: the same transcription, options and
checks on its reduced dynamics, its wheels rolling without slipping.

Defaults (SI units; radians for revolute joints, metres for prismatic ones), taken from the
robot (:func:`default_torque_limit`, :func:`default_joint_bounds`, defined with the other limit
helpers in :mod:`casadi_manip.optimal.limits`; :func:`rk4_interval` is
:mod:`casadi_manip.optimal.integrators`'):

* torque limit: the robot's ``effort_limit`` where it is finite, else
  :data:`DEFAULT_TORQUE_LIMIT` = 10 N m.  The paper's robot has no effort limits, so 10 N m
  on every joint: its gravity torques are below 2 N m (about 1.96 N m on th2 and 0.49 N m on
  th3 with the arm stretched out horizontally), which leaves the motors about five times the
  holding torque for accelerating.  Where that cannot hold the start, the goal or the straight
  line between them at rest (a URDF whose ``effort`` is below its links' weight), the default
  is :data:`~casadi_manip.optimal.limits.HOLDING_MARGIN` = 2 times the holding torque, with a
  :class:`LimitWarning`;
* velocity and acceleration limits: the robot's ``velocity_limit`` (a URDF's ``velocity``) and
  ``acceleration_limit`` (Drake's ``drake:acceleration``) where finite, else none; imposed at
  every node (the velocity) and at both ends of every interval (the acceleration);
* joint bounds: the robot's ``lower``/``upper`` where finite, else :data:`REVOLUTE_BOUNDS`
  ``[-pi, pi]`` rad for a revolute joint and :data:`PRISMATIC_BOUNDS` ``[-1, 1]`` m for a
  prismatic one.  The paper's robot: rail wheel angle th0 in :data:`RAIL_BOUNDS` ``[-2, 2]``
  rad (the chassis within +-0.3 m of its start, r = 0.15 m), arm joints in ``[-pi, pi]``;
* minimum time: the final time is free in :data:`DEFAULT_T_BOUNDS` = [0.05, 10] s, and the
  cost adds to ``T`` two small terms: the normalised effort (:data:`EFFORT_REGULARISATION`)
  and the distance of the path from the straight line from start to goal
  (:data:`PATH_REGULARISATION`), which keeps the joints a move does not need still;
  minimum effort: the duration is fixed, 1 s unless given;
* transcription: :data:`DEFAULT_N` = 30 intervals, each with the fewest RK4 substeps that keep
  a step within :data:`MAX_SUBSTEP` = 10 ms of the duration guessed; the exact Hessian;
* solver limits: IPOPT stops after :data:`DEFAULT_MAX_ITER` = 1000 iterations or
  :data:`DEFAULT_TIME_LIMIT` = 300 s of solving, and the result reports IPOPT's status
  (``Maximum_Iterations_Exceeded``, ``Maximum_WallTime_Exceeded``, ...).

Before anything is built, a move is refused (``ValueError``) when it cannot be made or would
not fit in memory: when holding the start or the goal at rest needs more torque than the
limit (:func:`check_holding`), when a joint's velocity and acceleration limits cannot make
its move within the duration (:func:`~casadi_manip.optimal.limits.shortest_move`), or when the
problem's estimated memory (:func:`memory_needed`) exceeds half the memory available.  After
the solve, the trajectory is checked: a torque, position, velocity or acceleration beyond its
limit, or a node off the RK4 step of the dynamics, by more than :data:`LIMIT_TOLERANCE`, makes
the result no success (``"Constraint_Violated"``), whatever IPOPT reported.

Measured on 2 cores (a cold start of ``casadi-manip optimize``, the default move of 0.3 rad on
every joint): the Panda (``tests/data/robots/panda.urdf --tool panda_hand``, 8 coordinates) in
10 s, T = 0.2058 s with every arm joint at its velocity limit, where the former defaults (N = 50,
5 ms substeps, IPOPT's ``tol`` 1e-8, no velocity limits) took 75 s and moved joints at up to 79
rad/s against their 2.6 rad/s; the iiwa 14 of Drake (velocity and ``drake:acceleration``
limits) in 23 s.  The cost of an iteration grows as ``N`` times the substeps (the exact
Hessian's evaluation dominates: about 0.2 s of the 0.3 s of the Panda's iteration).
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import re
import signal
import sys
import threading
import time
import warnings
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
    check_finite,
)
from .._progress import CallbackBar, note
from .._progress import progress as progress_bar
from ..model.dynamics import interleave
from ._guards import as_parameters
from .integrators import rk4_interval
from .limits import (
    DEFAULT_TORQUE_LIMIT,
    HOLDING_MARGIN,
    PRISMATIC_BOUNDS,
    RAIL_BOUNDS,
    REVOLUTE_BOUNDS,
    LimitWarning,
    actuated_joints,
    as_joint_bounds,
    as_rate_limit,
    as_torque_limit,
    check_holding,
    check_inside,
    default_acceleration_limit,
    default_joint_bounds,
    default_torque_limit,
    default_velocity_limit,
    holding_torques,
    joint_units,
    shortest_move,
    torque_names,
)
from .solver_options import check_solver_options

__all__ = [
    "DEFAULT_MAX_ITER",
    "DEFAULT_N",
    "DEFAULT_TIME_LIMIT",
    "DEFAULT_TORQUE_LIMIT",
    "DEFAULT_T_BOUNDS",
    "EFFORT_REGULARISATION",
    "IPOPT_OPTIONS",
    "LIMIT_TOLERANCE",
    "MAX_SUBSTEP",
    "OBJECTIVES",
    "ON_FAILURE",
    "PATH_REGULARISATION",
    "PRISMATIC_BOUNDS",
    "RAIL_BOUNDS",
    "REPORT_FORMATS",
    "REVOLUTE_BOUNDS",
    "EvaluationWarning",
    "LimitWarning",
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
#: Weight of the path term added to the cost of ``min_time``:
#: ``PATH_REGULARISATION * integral of |P (q(t) - q_start)|^2 dt`` [1/rad^2 or 1/m^2], ``P`` the
#: projection off the straight line from ``q_start`` to ``q_goal`` (``I - u u^T``, ``u`` its unit
#: direction): the distance of the path from that line, whatever the timing along it.  Minimum
#: time alone leaves the joints a move does not need free to swing (the optimum is degenerate in
#: them, or gains a few percent of ``T`` by swinging them through radians); this keeps them near
#: the line: a distance of 0.1 rad held over the whole move costs 1 % of ``T``.  Measured on the
#: Panda (velocity limits from its URDF): its default move (every joint by 0.3 rad) 0.5 % longer
#: (T = 0.2058 s against 0.2048 s) with no joint beyond its goal by more than 0.03 rad (0.085
#: without); a 0.3 rad move of one joint keeps the others within 0.06 rad (0.17 without).  The
#: paper's robot, which has no velocity limits, takes 0.1275 s instead of 0.1120 s for its
#: default move, no longer swinging th3 1.5 rad beyond its goal.
PATH_REGULARISATION = 1.0
#: Shooting intervals of :func:`point_to_point` unless given.
DEFAULT_N = 30
#: Longest RK4 step of the default ``substeps`` of :func:`point_to_point` [s].
MAX_SUBSTEP = 1e-2
#: A solution whose torque, position, velocity or acceleration exceeds its limit by more than
#: this (relative to the limit, absolute below 1: IPOPT's own ``constr_viol_tol``) is no success.
LIMIT_TOLERANCE = 1e-4
#: The formats of :meth:`PointToPointResult.report`.
REPORT_FORMATS = ("text", "markdown", "csv")
#: The objectives of :func:`point_to_point`.
OBJECTIVES = ("min_time", "min_effort")
#: IPOPT options of every solve (silent; converged to ``tol = 1e-6``, which bounds the constraint
#: violation and the scaled optimality error: IPOPT's default 1e-8 costs the iiwa's and Panda's
#: default moves 2 to 4 times the iterations, spent creeping along a flat, non-convex valley, for
#: a ``T`` within 1e-4 of this one); ``ipopt_options`` adds to or overrides them.
IPOPT_OPTIONS: dict[str, Any] = {"print_level": 0, "sb": "yes", "tol": 1e-6}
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


def memory_needed(robot, N: int, substeps: int, hessian: str = "exact", accelerations: bool = False) -> float:
    """Estimated peak memory of :func:`point_to_point` [bytes], an upper estimate.

    One interval has ``m = n_state + n_u + 1`` variables (state, torques, duration: the sizes of
    the inputs of ``state_derivative``) and its RK4 Function about ``4 substeps`` copies of the
    ``state_derivative`` nodes (2 more for the
    accelerations at its ends, with acceleration limits: measured 375 MB against 285 MB without
    on Drake's iiwa 14 at N = 30 with 2 substeps, estimated 514 MB).  IPOPT's derivatives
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
    robot : Robot, MobileManipulator or WheeledRobot
        The model.
    N : int
        Shooting intervals.
    substeps : int
        RK4 steps per interval.
    hessian : {"exact", "limited-memory"}
        IPOPT's Hessian.
    accelerations : bool
        Whether acceleration limits are imposed (default False).
    """
    key = "limited-memory" if hessian == "limited-memory" else "exact"
    f = robot.functions["state_derivative"]
    n_state = f.numel_in(0)
    m = n_state + f.numel_in(1) + 1
    nodes = (4 * substeps + 2 * bool(accelerations)) * f.n_nodes()
    return (
        _BYTES_PER_NODE_VARIABLE[key] * nodes * m
        + _BYTES_PER_INTERVAL_ENTRY[key] * N * m * (m + n_state)
        + _BYTES_FIXED
    )


@dataclasses.dataclass
class PointToPointResult:
    """The solution of :func:`point_to_point` (SI units; rad or m per joint), ``n`` joints.

    Attributes
    ----------
    success : bool
        IPOPT reported success (``Solve_Succeeded`` or ``Solved_To_Acceptable_Level``), its
        solution is finite and it keeps every limit within :data:`LIMIT_TOLERANCE` (checked
        after the solve: :attr:`violations`).  :func:`point_to_point` returns a result without
        success only with ``on_failure="return"``.
    status : str
        IPOPT's return status (``return_status``), e.g. ``Solve_Succeeded``,
        ``Maximum_Iterations_Exceeded``, ``Maximum_WallTime_Exceeded``,
        ``Infeasible_Problem_Detected``; or ``"Constraint_Violated"`` when IPOPT reported
        success but the solution exceeds a limit or breaks the dynamics beyond
        :data:`LIMIT_TOLERANCE` (:attr:`ipopt_status` keeps IPOPT's word); :attr:`message`
        explains it.
    objective : str
        ``"min_time"`` or ``"min_effort"``.
    cost : float
        The objective value: ``T + EFFORT_REGULARISATION * int sum (tau/tau_max)^2 dt
        + PATH_REGULARISATION * int |P (q - q_start)|^2 dt`` [s] for ``min_time`` (``P`` the
        projection off the straight line from start to goal), ``int sum tau^2 dt`` [N^2 m^2 s]
        for ``min_effort``.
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
        ``(n,)`` the end points; NaN in ``q_goal`` where a joint has no goal (a wheel).
    joint_bounds : numpy.ndarray
        ``(n, 2)`` the joint bounds used (``-inf, inf`` where none: a wheeled base's).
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
    velocity_limit, acceleration_limit : numpy.ndarray
        ``(n,)`` the limits used [rad/s, rad/s^2 or m/s, m/s^2], ``inf`` where there is none.
    peak_qdd : numpy.ndarray
        ``(n,)`` the largest ``|qdd|`` of each joint at the ends of the intervals (the
        acceleration the interval's torque gives at its first and its last node).
    joint_units : tuple of str
        ``"rad"`` or ``"m"`` per joint.
    hessian : str
        IPOPT's Hessian: ``"exact"`` or ``"limited-memory"``.
    ipopt_status : str
        IPOPT's own return status (the same as :attr:`status` unless that is ``"Constraint_Violated"``).
    violations : tuple of str
        The limits the trajectory exceeds beyond :data:`LIMIT_TOLERANCE`, worst first, each
        a phrase naming the joint and the argument, then the intervals whose end is off the RK4
        step of the dynamics by more (empty when it keeps them all).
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
    velocity_limit: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    acceleration_limit: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    peak_qdd: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    joint_units: tuple[str, ...] = ()
    hessian: str = "exact"
    ipopt_status: str = ""
    violations: tuple[str, ...] = ()

    @property
    def message(self) -> str:
        """One sentence: the outcome, and for a failure what stopped IPOPT and what to change
        (naming only options that exist and would change something)."""
        ipopt = self.ipopt_status or self.status
        done = f"IPOPT {ipopt} after {self.iterations} iterations in {self.solve_time_s:.3g} s"
        if self.success:
            return done
        limits = [v for v in self.violations if not v.startswith(_DYNAMICS)]
        exceeds = f"; in the last iterate {limits[0]}" if limits else ""
        if self.status == "Constraint_Violated":
            return (
                f"{done}, but its solution breaks {len(self.violations)} constraint(s) beyond the tolerance "
                f"{LIMIT_TOLERANCE:g}: {self.violations[0]}; the result holds it"
            )
        if self.status in _SUCCESS:  # IPOPT's word, but NaN or inf in its solution
            return f"{done}: its solution is not finite; the result holds the last iterate"
        reason = self._reasons().get(self.status, "it did not converge")
        return f"{done}: {reason}{exceeds}; the result holds the last iterate"

    def _reasons(self) -> dict[str, str]:
        """What stopped IPOPT, by status, with what may help."""
        cheaper = _join(
            ([] if self.hessian == "limited-memory" else ["the L-BFGS Hessian (--hessian limited-memory)"])
            + (["fewer intervals (--N)"] if self.t.size > 11 else [])
            + (["fewer substeps (--substeps)"] if self.substeps > 1 else [])
        )
        limits = ["a larger torque limit (torque_limit, --torque-limit)"]
        kinds = ["torque", "position"]
        kinds += [
            k
            for k, v in (("velocity", self.velocity_limit), ("acceleration", self.acceleration_limit))
            if np.isfinite(v).any()
        ]
        kinds.append("time")
        if np.isfinite(self.velocity_limit).any():
            limits.append("larger velocity limits (velocity_limit, --velocity-limit, --velocity-scale)")
        if np.isfinite(self.acceleration_limit).any():
            limits.append(
                "larger acceleration limits (acceleration_limit, --acceleration-limit, --acceleration-scale)"
            )
        limits.append(
            "a longer duration (T, --duration)"
            if self.objective == "min_effort"
            else "a larger upper T_bounds"
        )
        return {
            "Maximum_Iterations_Exceeded": f"it reached the iteration limit max_iter={self.max_iter} (--max-iter) "
            "before converging",
            "Maximum_WallTime_Exceeded": f"it reached the time limit time_limit={self.time_limit:g} s "
            "(--time-limit) before converging" + (f"; {cheaper} make iterations cheaper" if cheaper else ""),
            "Maximum_CpuTime_Exceeded": "it reached its CPU-time limit (max_cpu_time) before converging",
            "Infeasible_Problem_Detected": "it found the constraints locally infeasible: the limits of "
            + _join(kinds).replace(" or ", " and ")
            + " may not allow this move ("
            + _join(limits)
            + " may)",
            "Restoration_Failed": "its restoration phase failed to find a feasible point (the move may be "
            "infeasible: " + _join(limits) + " may help)",
            "Invalid_Number_Detected": "the dynamics were not finite at its iterates"
            + (
                " (velocities far beyond the move on joints without a velocity limit: velocity_limit, "
                "--velocity-limit, keeps them bounded)"
                if not np.isfinite(self.velocity_limit).all()
                else ", although every rate is bounded (the model overflows within its limits)"
            ),
        }

    def joints(self) -> list[dict[str, Any]]:
        """Per joint, in order: ``name``, ``unit`` (``"rad"`` or ``"m"``), ``start``, ``goal``,
        ``peak_qd`` and ``velocity_limit``, ``peak_tau`` and ``torque_limit``, ``peak_qdd`` and
        ``acceleration_limit`` (floats; a limit is None where there is none, the goal None where
        the joint has none: a wheel of a wheeled base)."""
        names = list(self.joint_names) or [f"q{i}" for i in range(self.q.shape[1])]
        n = len(names)

        def limit(values: np.ndarray, i: int) -> float | None:
            return float(values[i]) if values.size == n and np.isfinite(values[i]) else None

        peak_qd, peak_tau = np.abs(self.qd).max(axis=0), np.abs(self.tau).max(axis=0)
        return [
            {
                "name": name,
                "unit": self.joint_units[i] if len(self.joint_units) == n else "rad",
                "start": float(self.q_start[i]),
                "goal": float(self.q_goal[i]) if np.isfinite(self.q_goal[i]) else None,
                "peak_qd": float(peak_qd[i]),
                "velocity_limit": limit(self.velocity_limit, i),
                "peak_tau": float(peak_tau[i]),
                "torque_limit": limit(self.torque_limit, i),
                "peak_qdd": float(self.peak_qdd[i]) if self.peak_qdd.size == n else float("nan"),
                "acceleration_limit": limit(self.acceleration_limit, i),
            }
            for i, name in enumerate(names)
        ]

    def report(self, fmt: str = "text") -> str:
        """The per-joint summary (:meth:`joints`) as a table, one row per joint: start, goal
        (``free`` for none), peak ``|qd|`` against its velocity limit, peak ``|tau|`` against its
        torque limit and peak ``|qdd|`` against its acceleration limit (``-`` for none).  Joint names are encoded for
        where the table goes (:mod:`casadi_manip.codegen.encode`): ``"text"`` for a terminal
        (unprintable characters escaped), ``"markdown"`` (no markup, no table break), ``"csv"``
        (RFC 4180 quoting, a header line and numbers in full precision, empty for no limit).

        Parameters
        ----------
        fmt : {"text", "markdown", "csv"}
            The format.
        """
        from ..codegen.encode import csv_row, markdown_text, printable

        fmt = as_choice(fmt, "fmt", REPORT_FORMATS)
        rows = self.joints()
        if fmt == "csv":
            keys = list(rows[0])

            def field(value: Any) -> str:
                return value if isinstance(value, str) else "" if value is None else repr(value)

            return "".join(
                csv_row(line) + "\n" for line in [keys] + [[field(r[k]) for k in keys] for r in rows]
            )

        def num(x: float | None) -> str:
            return "-" if x is None else f"{x:.4g}"

        header = [
            "joint",
            "start",
            "goal",
            "peak |qd|",
            "limit",
            "peak |tau|",
            "limit",
            "peak |qdd|",
            "limit",
        ]
        table = [
            [
                row["name"],
                f"{row['start']:.4g} {row['unit']}",
                "free" if row["goal"] is None else f"{row['goal']:.4g} {row['unit']}",
                num(row["peak_qd"]),
                num(row["velocity_limit"]),
                num(row["peak_tau"]),
                num(row["torque_limit"]),
                num(row["peak_qdd"]),
                num(row["acceleration_limit"]),
            ]
            for row in rows
        ]
        if fmt == "markdown":
            lines = ["| " + " | ".join(markdown_text(h) for h in header) + " |", "|" + "---|" * len(header)]
            lines += ["| " + " | ".join(markdown_text(c) for c in cells) + " |" for cells in table]
            return "\n".join(lines) + "\n"
        table = [header] + [[printable(cells[0]), *cells[1:]] for cells in table]
        widths = [max(len(r[j]) for r in table) for j in range(len(header))]
        lines = [
            "  ".join([r[0].ljust(widths[0])] + [c.rjust(w) for c, w in zip(r[1:], widths[1:], strict=True)])
            for r in table
        ]
        return "".join(line.rstrip() + "\n" for line in lines)

    def as_dict(self) -> dict[str, Any]:
        """Every field as JSON-serialisable Python (floats, lists); ``torque_limit``,
        ``velocity_limit``, ``acceleration_limit``, ``q_goal`` and ``joint_bounds`` with None
        where there is no limit, goal or bound."""
        out: dict[str, Any] = {}
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if field.name in _OPEN_FIELDS:
                value = _listed(np.asarray(value, dtype=float))
            elif isinstance(value, np.ndarray):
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

    def plot(self, robot=None, *, joints=None, path=None):
        """One figure of the move: per joint, ``q`` with its goal, ``qd`` against the robot's
        velocity limits (dashed, where finite) and ``tau`` against :attr:`torque_limit` (dashed),
        in the report's style (:func:`casadi_manip.report.plots.move_figure`).

        Parameters
        ----------
        robot : Robot or MobileManipulator, optional
            The robot (the same joints): its velocity limits and joint units.
        joints : str, int or sequence of str and int, optional
            The joints to show, by name or index; default the first 7 (at most 24).
        path : str or os.PathLike, optional
            A PNG to write, replaced whole.

        Returns
        -------
        matplotlib.figure.Figure
            Three panels per joint shown.
        """
        from ..report.plots import move_figure  # lazy: matplotlib only when a figure is drawn

        return move_figure(self, robot, joints=joints, path=path)


def point_to_point(
    robot,
    q_start,
    q_goal,
    *,
    torque_limit=None,
    joint_bounds=None,
    objective: str = "min_time",
    N: int = DEFAULT_N,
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
    velocity_limit=None,
    acceleration_limit=None,
) -> PointToPointResult:
    """A torque-, velocity- and acceleration-limited move from rest at ``q_start`` to rest at
    ``q_goal``.

    Direct multiple shooting: the states ``x_k`` (interleaved, Eq. 37) at ``N + 1`` nodes and
    the torques ``tau_k`` on ``N`` equal intervals are the decision variables; continuity
    ``x_{k+1} = RK4(x_k, tau_k, T / N)`` (:func:`rk4_interval`) is imposed on every
    interval, ``qd = 0`` at both ends.  The limits of ``tau``, ``q`` and ``qd`` are bounds of
    the variables at every node (IPOPT's iterates stay within them), the acceleration limits
    constraints on ``qdd`` at both ends of every interval.  The initial guess interpolates
    ``q`` linearly from start to goal with the matching constant rate, and the torques hold
    gravity (clipped to the limits).  One ``casadi.Opti`` is built per call, with all intervals
    evaluated by one (threaded) ``map`` of the interval Function.  After the solve the
    trajectory is checked against every limit (:data:`LIMIT_TOLERANCE`): a solution that
    exceeds one, or whose nodes are off the RK4 steps of its torques, is no success (status
    ``"Constraint_Violated"``).

    Parameters
    ----------
    robot : Robot, MobileManipulator or WheeledRobot
        Any model with the dynamics Functions of
        :class:`~casadi_manip.model.dynamics.DynamicsModel`; ``n = robot.n_dof`` joints.  A
        :class:`~casadi_manip.model.wheeled.WheeledRobot` is passed on, with every argument, to
        :func:`~casadi_manip.optimal.wheeled.wheeled_point_to_point` (its sizes and goal there).
    q_start, q_goal : array_like
        ``(n,)`` joint positions [rad or m], inside ``joint_bounds``.
    torque_limit : float or array_like, optional
        ``|tau_i| <= torque_limit_i`` [N m or N]; a scalar applies to every joint.  Default
        :func:`default_torque_limit`: the robot's effort limits where finite, else 10; where
        that cannot hold the start, the goal or the straight line between them at rest,
        :data:`HOLDING_MARGIN` (2) times the holding torque, with a :class:`LimitWarning`.
    joint_bounds : array_like, optional
        ``(n, 2)``: ``(lower, upper)`` of each joint; default :func:`default_joint_bounds`
        (the robot's limits where finite; rail [-2, 2] rad and arm [-pi, pi] for the paper's
        robot).  Imposed at the nodes.
    objective : {"min_time", "min_effort"}
        ``min_time``: free ``T`` within ``T_bounds``, cost ``T`` plus
        :data:`EFFORT_REGULARISATION` times the normalised effort plus
        :data:`PATH_REGULARISATION` times ``int |P (q - q_start)|^2 dt``, the squared distance
        of the path from the straight line from start to goal (``P`` the projection off it;
        it keeps the joints the move does not need still).  ``min_effort``: fixed ``T``, cost
        ``int_0^T sum_i tau_i^2 dt``.
    N : int, default 30
        Shooting intervals (>= 2, :data:`DEFAULT_N`).
    T : float, optional
        Duration of a ``min_effort`` move [s], default 1.0; must be omitted for ``min_time``.
    method : {"multiple_shooting"}
        The transcription (the only one implemented).
    substeps : int, optional
        RK4 steps per shooting interval (``--substeps``); default the fewest that keep each step
        within :data:`MAX_SUBSTEP` (10 ms) for the duration guessed (``min_time``) or given.
    wrench : array_like, optional
        A constant wrench ``F`` (``(n_wrench,)``: 6 per tool) acting during the move (docs/conventions.md),
        default none.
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
    velocity_limit : float or array_like, optional
        ``|qd_i| <= velocity_limit_i`` at every node [rad/s or m/s]; a scalar applies to every
        joint, ``inf`` means none.  Default :func:`~casadi_manip.optimal.limits.default_velocity_limit`:
        the robot's ``velocity_limit`` (a URDF's ``velocity``) where finite, else none.
    acceleration_limit : float or array_like, optional
        ``|qdd_i| <= acceleration_limit_i`` at both ends of every interval [rad/s^2 or m/s^2]
        (``inf``: none).  Default :func:`~casadi_manip.optimal.limits.default_acceleration_limit`:
        the robot's ``acceleration_limit`` (a URDF's ``drake:acceleration``) where finite, else none.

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
        than the limit (:func:`check_holding`); when a joint's velocity and acceleration
        limits cannot move it from rest to rest within the duration (``T``, or the upper
        ``T_bounds``: :func:`~casadi_manip.optimal.limits.shortest_move`); when the problem
        would need more than half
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
    ``T``).  The exact Hessian of the Lagrangian is used; its cost grows as ``N`` times
    ``substeps`` times the robot's dynamics (about 0.3 s an iteration for a 7-joint arm at the
    defaults on 2 cores), and ``ipopt_options={"hessian_approximation": "limited-memory"}``
    trades it for more iterations.

    CasADi warns (``nlp_g failed: NaN detected``) when IPOPT tries a point where the dynamics
    are not finite (a line-search trial with huge velocities, possible only on joints without a
    velocity limit); IPOPT steps back from such points by itself.  These warnings do not reach
    stderr: their count is given in one :class:`EvaluationWarning` after the solve, which
    explains them.  The initial guess is evaluated before the solve: a dynamics that is not
    finite there is a :class:`~casadi_manip.NumericalError`.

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
    from ..model.wheeled import WheeledRobot

    as_choice(method, "method", ("multiple_shooting",))
    if isinstance(robot, WheeledRobot):
        from .wheeled import wheeled_point_to_point

        return wheeled_point_to_point(
            robot,
            q_start,
            q_goal,
            torque_limit=torque_limit,
            joint_bounds=joint_bounds,
            objective=objective,
            N=N,
            T=T,
            substeps=substeps,
            wrench=wrench,
            T_bounds=T_bounds,
            ipopt_options=ipopt_options,
            p=p,
            max_iter=max_iter,
            time_limit=time_limit,
            progress=progress,
            on_failure=on_failure,
            velocity_limit=velocity_limit,
            acceleration_limit=acceleration_limit,
        )
    as_instance(robot, DynamicsModel, "robot")
    n = robot.n_dof
    q_start = as_vector(q_start, n, "q_start")
    q_goal = as_vector(q_goal, n, "q_goal")
    limit = None if torque_limit is None else as_torque_limit(torque_limit, n)
    bounds = as_joint_bounds(default_joint_bounds(robot) if joint_bounds is None else joint_bounds, n)
    check_inside(robot, q_start, bounds, "q_start")
    check_inside(robot, q_goal, bounds, "q_goal")
    N, T, T_bounds, substeps, opts = _solver_arguments(
        objective, N, T, T_bounds, substeps, ipopt_options, max_iter, time_limit, progress, on_failure
    )
    F = robot.as_wrench(wrench)
    params = as_parameters(robot, p)
    velocity = as_rate_limit(
        default_velocity_limit(robot) if velocity_limit is None else velocity_limit, n, "velocity_limit"
    )
    acceleration = as_rate_limit(
        default_acceleration_limit(robot) if acceleration_limit is None else acceleration_limit,
        n,
        "acceleration_limit",
    )
    _check_reachable(robot, q_goal - q_start, velocity, acceleration, objective, T, T_bounds[1])
    if limit is None:
        limit = _default_torque_limit(robot, q_start, q_goal, F, params)
    limits = (limit, velocity, acceleration)
    return _solved(
        progress,
        lambda shown: _point_to_point(
            robot,
            t_call,
            n,
            q_start,
            q_goal,
            limits,
            bounds,
            objective,
            N,
            T,
            F,
            params,
            T_bounds,
            substeps,
            opts,
            shown,
        ),
        on_failure,
        {
            "q_start": q_start,
            "q_goal": q_goal,
            "N": N,
            "T": T,
            "torque_limit": limit,
            "velocity_limit": velocity,
            "acceleration_limit": acceleration,
            "p": params,
        },
    )


def _solver_arguments(
    objective, N, T, T_bounds, substeps, ipopt_options, max_iter, time_limit, progress, on_failure
) -> tuple[int, float | None, tuple[float, float], int | None, dict[str, Any]]:
    """The arguments of :func:`point_to_point` that do not depend on the model, checked (a
    ``ValueError`` naming the first bad one): ``(N, T, T_bounds, substeps, IPOPT's options)``,
    ``T`` 1 s for a ``min_effort`` move without one, None for ``min_time``."""
    as_choice(objective, "objective", OBJECTIVES)
    N = as_int(N, "N", 2)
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
    return N, T, (T_lo, T_hi), substeps, opts


def _solved(
    progress,
    solve: Callable[[Callable[[SolverProgress], None] | None], PointToPointResult],
    on_failure: str,
    inputs: dict[str, Any],
) -> PointToPointResult:
    """``solve(progress)``, with a :class:`SolverBar` for ``progress=True``; a result without
    success raises :class:`~casadi_manip.SolverError` (with the move's ``inputs``) unless
    ``on_failure="return"``."""
    with contextlib.ExitStack() as stack:
        if progress is True:
            progress = stack.enter_context(SolverBar("point_to_point"))
        res = solve(progress or None)
    if not res.success and on_failure == "raise":
        reason = res.message.removesuffix("; the result holds the last iterate").removesuffix(
            "; the result holds it"
        )
        raise SolverError(
            f"point_to_point: {reason}; no trajectory is returned (on_failure='return' gives the "
            "last iterate, flagged success=False)",
            solver="ipopt",
            status=res.status,
            iteration=res.iterations,
            inputs=inputs,
        )
    return res


def _point_to_point(
    robot,
    t_call: float,
    n: int,
    q_start: np.ndarray,
    q_goal: np.ndarray,
    limits: tuple[np.ndarray, np.ndarray, np.ndarray],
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
    """:func:`point_to_point` once every argument is checked; ``limits`` are the torque,
    velocity and acceleration limits."""
    limit, velocity, acceleration = limits
    T_lo, T_hi = T_bounds
    check_holding(robot, q_start, limit, F, params, "the start q_start (--start)")
    check_holding(robot, q_goal, limit, F, params, "the goal q_goal (--goal)")

    t_build = time.perf_counter()
    if objective == "min_effort":
        T_guess = T
    else:
        T_guess = float(np.clip(_time_guess(robot, q_start, q_goal, limits, params), T_lo, T_hi))
    substeps, start = _prepare(
        robot, N, T_guess, substeps, opts, bool(np.isfinite(acceleration).any()), progress, t_call
    )
    interval = rk4_interval(robot, substeps)
    # Initial guess: the straight line at the matching constant rate (within the velocity
    # limits), the torques that hold it at rest (within the torque limits).
    Q0 = q_start[None, :] + np.linspace(0.0, 1.0, N + 1)[:, None] * (q_goal - q_start)[None, :]
    X0 = np.empty((robot.n_state, N + 1))
    X0[0::2] = Q0.T
    X0[1::2] = np.clip((q_goal - q_start) / T_guess, -0.99 * velocity, 0.99 * velocity)[:, None]
    U0 = np.clip(holding_torques(robot, Q0[:-1], F, params).T, -limit[:, None], limit[:, None])
    check_finite(
        interval.map(N)(X0[:, :-1], U0, T_guess / N, F, params),
        f"{interval.name()} (the dynamics at the initial guess)",
        ("q_start", "q_goal", "p"),
    )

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
    # simple bounds (detect_simple_bounds below makes them IPOPT's variable bounds)
    lim = ca.repmat(ca.DM(limit), 1, N)
    opti.subject_to(opti.bounded(-lim, U, lim))
    lo, hi = (ca.repmat(ca.DM(bounds[:, j]), 1, N + 1) for j in (0, 1))
    opti.subject_to(opti.bounded(lo, X[0::2, :], hi))
    rows = np.flatnonzero(np.isfinite(velocity))
    if rows.size:
        v = ca.repmat(ca.DM(velocity[rows]), 1, N + 1)
        opti.subject_to(opti.bounded(-v, X[(2 * rows + 1).tolist(), :], v))
    rows = np.flatnonzero(np.isfinite(acceleration))
    if rows.size:  # qdd at both ends of every interval, with the interval's torque
        qdd = _accelerations(robot, N, ca.horzcat(X[:, :-1], X[:, 1:]), ca.horzcat(U, U), F, params, True)
        a = ca.repmat(ca.DM(acceleration[rows]), 1, 2 * N)
        opti.subject_to(opti.bounded(-a, qdd[rows.tolist(), :], a))
    if objective == "min_time":
        opti.minimize(
            T_var
            + EFFORT_REGULARISATION * h * ca.sumsqr(U / lim)
            + PATH_REGULARISATION
            * h
            * ca.sumsqr(ca.DM(_off_line(q_start, q_goal)) @ (X[0::2, :] - ca.DM(q_start)))
        )
    else:
        opti.minimize(h * ca.sumsqr(U))
    opti.set_initial(X, X0)
    opti.set_initial(U, U0)
    value, stats, build_time, solve_time = _run_opti(opti, opts, progress, start, t_call, t_build)
    Tv = float(value(duration)) if objective == "min_time" else float(T)
    Xv = np.array(value(X)).reshape(robot.n_state, N + 1)
    Uv = np.array(value(U)).reshape(n, N)
    status = str(stats.get("return_status", "unknown"))
    finite = bool(np.all(np.isfinite(Xv)) and np.all(np.isfinite(Uv)) and np.isfinite(Tv))
    with np.errstate(invalid="ignore"):
        qdd_v = np.array(
            _accelerations(robot, N, np.hstack([Xv[:, :-1], Xv[:, 1:]]), np.hstack([Uv, Uv]), F, params)
        )
    res = PointToPointResult(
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
        velocity_limit=velocity,
        acceleration_limit=acceleration,
        peak_qdd=np.abs(qdd_v).max(axis=1),
        joint_units=tuple(joint_units(robot)),
        hessian=start.hessian,
        ipopt_status=status,
    )
    with np.errstate(invalid="ignore"):
        steps = np.array(interval.map(N)(Xv[:, :-1], Uv, Tv / N, F, params))
    res.violations = _violations(res) + _defects(Xv[:, 1:], steps)
    if res.success and res.violations:
        res.success, res.status = False, "Constraint_Violated"
    return res


#: The fields of :class:`PointToPointResult` whose ``inf`` or NaN mean "none" (no limit, goal or
#: bound): None in :meth:`~PointToPointResult.as_dict`.
_OPEN_FIELDS = ("torque_limit", "velocity_limit", "acceleration_limit", "q_goal", "joint_bounds")


def _listed(values: np.ndarray) -> list:
    """``values`` as nested lists of floats, None where not finite."""
    if values.ndim > 1:
        return [_listed(row) for row in values]
    return [float(v) if np.isfinite(v) else None for v in values]


def _prepare(
    robot,
    N: int,
    T_guess: float,
    substeps: int | None,
    opts: dict,
    accelerations: bool,
    progress: Callable[[SolverProgress], None] | None,
    t_call: float,
) -> tuple[int, SolverProgress]:
    """Before the problem is built: the substeps (unless given, the fewest that keep a step within
    :data:`MAX_SUBSTEP` of ``T_guess``), the memory checked (:func:`_check_size`) and the build
    reported to ``progress``; ``(substeps, the build's SolverProgress)``."""
    given = substeps is not None
    if substeps is None:
        substeps = int(np.clip(np.ceil(T_guess / N / MAX_SUBSTEP - 1e-9), 1, _MAX_SUBSTEPS))
    hessian = str(opts.get("hessian_approximation", "exact"))
    memory = _check_size(robot, N, substeps, given, T_guess, hessian, accelerations)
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
    return substeps, start


def _run_opti(
    opti: ca.Opti,
    opts: dict,
    progress: Callable[[SolverProgress], None] | None,
    start: SolverProgress,
    t_call: float,
    t_build: float,
) -> tuple[Callable, dict, float, float]:
    """IPOPT on the built ``opti``, solved (:func:`_solve`): ``(value, stats, build time, solve
    time)``, the build timed from ``t_build``."""
    # CasADi's own warnings of non-finite evaluations are explained after the solve (_explained_warnings),
    # from the main thread; another thread cannot swap sys.stderr safely, so there they are not shown
    shown = threading.current_thread() is threading.main_thread()
    nlpsol = {
        "print_time": False,
        "error_on_fail": False,
        "detect_simple_bounds": True,
        "show_eval_warnings": shown,
    }
    opti.solver("ipopt", nlpsol, opts)
    build_time = time.perf_counter() - t_build
    t0 = time.perf_counter()
    if progress is not None:
        opti.callback(_reporter(opti, progress, start, t_call))
    value, stats = _solve(opti)
    return value, stats, build_time, time.perf_counter() - t0


#: How :func:`_defects` starts its phrases.
_DYNAMICS = "the state at node"


def _defects(X_next: np.ndarray, steps: np.ndarray) -> tuple[str, ...]:
    """The nodes ``k + 1`` whose state is off the RK4 step from node ``k`` with the interval's
    torque by more than :data:`LIMIT_TOLERANCE` (relative, absolute below 1), worst first (at most 3)."""
    with np.errstate(invalid="ignore"):
        gap = np.abs(X_next - steps).max(axis=0) / np.maximum(1.0, np.abs(steps).max(axis=0))
    gap = np.where(np.isfinite(gap), gap, np.inf)
    worst = [int(k) for k in np.argsort(-gap)[:3] if gap[k] > LIMIT_TOLERANCE]
    return tuple(
        f"{_DYNAMICS} {k + 1} is {gap[k]:.3g} off the RK4 step of the dynamics from node {k} (IPOPT's tol, "
        "ipopt_options)"
        for k in worst
    )


def _off_line(q_start: np.ndarray, q_goal: np.ndarray) -> np.ndarray:
    """``(n, n)``: the projection of ``q - q_start`` onto the directions off the straight line
    from ``q_start`` to ``q_goal`` (``I - u u^T``, ``u`` the unit direction; ``I`` when they
    coincide)."""
    d = q_goal - q_start
    norm = float(np.linalg.norm(d))
    u = d / norm if norm > 0 else np.zeros_like(d)
    return np.eye(d.size) - np.outer(u, u)


def _accelerations(robot, N: int, X, U, F: np.ndarray, p: np.ndarray, threads: bool = False):
    """``(n, 2 N)``: ``qdd`` of the model at the ``2 N`` states ``X`` with the torques ``U``
    (``state_derivative``'s rate rows); symbolic for symbolic ``X`` and ``U``."""
    f = robot.functions["state_derivative"]
    mapped = f.map(2 * N, "thread", 2) if threads else f.map(2 * N)
    return mapped(X, U, ca.DM(F), ca.DM(p))[1::2, :]


def _violations(res: PointToPointResult) -> tuple[str, ...]:
    """The limits ``res`` exceeds by more than :data:`LIMIT_TOLERANCE` (relative, absolute
    below 1), worst first: one phrase each, naming the joint, the value, the limit and the
    argument."""
    names = list(res.joint_names) or [f"q{i}" for i in range(res.q.shape[1])]
    linear = (
        [u == "m" for u in res.joint_units] if len(res.joint_units) == len(names) else [False] * len(names)
    )
    peaks = {
        "torque": (np.abs(res.tau).max(axis=0), res.torque_limit, ("N m", "N")),
        "velocity": (np.abs(res.qd).max(axis=0), res.velocity_limit, ("rad/s", "m/s")),
        "acceleration": (res.peak_qdd, res.acceleration_limit, ("rad/s^2", "m/s^2")),
    }
    found: list[tuple[float, str]] = []
    for i, name in enumerate(names):
        for what, (peak, bound, units) in peaks.items():
            unit = units[linear[i]]
            if bound.size == len(names) and np.isfinite(bound[i]):
                text = (
                    f"joint {name}'s |{what}| reaches {peak[i]:.6g} {unit}, above its limit "
                    f"{bound[i]:.6g} {unit} ({what}_limit, --{what}-limit)"
                )
                found.append((_excess(peak[i] - bound[i], bound[i]), text))
        (lo, hi), unit = res.joint_bounds[i], ("rad", "m")[linear[i]]
        finite = [abs(float(b)) for b in (lo, hi) if np.isfinite(b)]
        if not finite:  # unbounded (a wheeled base's joints)
            continue
        low, high = float(res.q[:, i].min()), float(res.q[:, i].max())
        gap, reached = (lo - low, low) if lo - low > high - hi else (high - hi, high)
        text = (
            f"joint {name} reaches {reached:.6g} {unit}, outside its bounds "
            f"[{lo:.6g}, {hi:.6g}] {unit} (joint_bounds)"
        )
        found.append((_excess(gap, max(finite)), text))
    found.sort(key=lambda item: -item[0])
    return tuple(text for excess, text in found if excess > LIMIT_TOLERANCE)


def _excess(gap: float, scale: float) -> float:
    """``gap`` relative to ``scale`` (absolute below 1); ``inf`` for NaN."""
    value = float(gap) / max(1.0, abs(float(scale)))
    return value if np.isfinite(value) or value == -np.inf else np.inf


def _default_torque_limit(robot, q_start: np.ndarray, q_goal: np.ndarray, F: np.ndarray, p: np.ndarray):
    """:func:`default_torque_limit` for the move: raised where the robot's own limit cannot hold
    the start, the goal or the straight line between them at rest, with a :class:`LimitWarning`."""
    line = q_start[None, :] + np.linspace(0.0, 1.0, 11)[:, None] * (q_goal - q_start)[None, :]
    own = default_torque_limit(robot)
    limit = default_torque_limit(robot, hold=line, F=F, p=p)
    raised = np.flatnonzero(limit > own)
    if raised.size:
        names = torque_names(robot)
        shown = ", ".join(f"{names[i][0]} {own[i]:.4g} -> {limit[i]:.4g} {names[i][1]}" for i in raised[:4])
        more = f" and {raised.size - 4} more" if raised.size > 4 else ""
        warnings.warn(
            f"the robot's torque limits cannot hold the move at rest (gravity{' and the wrench' if np.any(F) else ''}"
            f"): planning with {HOLDING_MARGIN:g} times the holding torque at {shown}{more}; give torque_limit "
            "(--torque-limit) to choose",
            LimitWarning,
            stacklevel=_stacklevel(),
        )
    return limit


def _check_reachable(robot, distance, velocity, acceleration, objective: str, T, T_hi: float) -> None:
    """``ValueError`` if a joint's velocity and acceleration limits cannot move it from rest to
    rest within the duration (``min_effort``'s ``T``, ``min_time``'s upper ``T_bounds``); the
    arrays are over the joints the torques drive (:func:`~casadi_manip.optimal.limits.actuated_joints`)."""
    shortest = shortest_move(distance, velocity, acceleration)
    longest = T if objective == "min_effort" else T_hi
    i = int(np.argmax(shortest))
    if shortest[i] < longest:
        return
    joint = int(actuated_joints(robot)[i])
    unit = joint_units(robot)[joint]
    limits = []
    if np.isfinite(velocity[i]):
        limits.append(f"velocity limit {velocity[i]:g} {unit}/s (velocity_limit, --velocity-limit)")
    if np.isfinite(acceleration[i]):
        limits.append(
            f"acceleration limit {acceleration[i]:g} {unit}/s^2 (acceleration_limit, --acceleration-limit)"
        )
    if objective == "min_effort":
        within = f"the duration T = {T:g} s (T, --duration)"
    else:
        within = f"the longest T_bounds[1] = {T_hi:g} s"
    raise ValueError(
        f"moving joint {robot.joint_names[joint]} by {abs(distance[i]):.4g} {unit} from rest to rest takes at least "
        f"{shortest[i]:.4g} s within its {' and '.join(limits)}, not less than {within}: raise the limit or "
        "lengthen the move"
    )


def _join(items: list[str]) -> str:
    """``"a, b or c"``."""
    return ", ".join(items[:-1]) + (" or " if len(items) > 1 else "") + (items[-1] if items else "")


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


def _check_size(
    robot, N: int, substeps: int, given: bool, T_guess: float, hessian: str, accelerations: bool = False
) -> float:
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
    choices = ["a smaller N (--N)"]
    if substeps > 1:
        choices.append("fewer substeps (substeps=, --substeps)")
    if hessian != "limited-memory":
        choices.append(
            "the L-BFGS Hessian (ipopt_options={'hessian_approximation': 'limited-memory'}, "
            "--hessian limited-memory)"
        )
    needed = memory_needed(robot, N, substeps, hessian, accelerations)
    return check_memory(needed, argument, f"{why}choose {_join(choices)}")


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


class EvaluationWarning(UserWarning):
    """CasADi warned during the solve of :func:`point_to_point` (the dynamics not finite at
    some of IPOPT's trial points); the warning says how often and why."""


class _CasadiWarnings:
    """``sys.stderr`` while IPOPT runs: the lines of CasADi's own warnings (``CasADi - <date>
    WARNING("...")``, written in pieces) are kept in :attr:`messages`, everything else goes on
    to ``target`` as it comes (the progress bar)."""

    def __init__(self, target) -> None:
        self.target, self.messages, self._line = target, [], None

    def write(self, text: str) -> int:
        if self._line is None and text.startswith("CasADi - "):
            self._line = ""
        if self._line is None:
            return self.target.write(text)
        line, newline, rest = (self._line + text).partition("\n")
        self._line = line
        if newline:
            found = re.search(r'WARNING\("(.*)"\)', line)
            self.messages.append(found.group(1) if found else line)
            self._line = None
            if rest:
                self.write(rest)
        return len(text)

    def __getattr__(self, name: str):
        return getattr(self.target, name)


@contextlib.contextmanager
def _explained_warnings() -> Iterator[None]:
    """Keep CasADi's warnings off stderr during the solve; after it, one
    :class:`EvaluationWarning` that counts and explains them (in the main thread only: in another,
    ``sys.stderr`` is left alone and the solver is built with ``show_eval_warnings`` off)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    kept = _CasadiWarnings(sys.stderr)
    previous, sys.stderr = sys.stderr, kept
    try:
        yield
    finally:
        sys.stderr = previous
    if not kept.messages:
        return
    nan = [m for m in kept.messages if "NaN detected" in m or "Inf detected" in m]
    if nan:
        warnings.warn(
            f"point_to_point: the dynamics were not finite at {len(nan)} of the points IPOPT tried (CasADi: "
            f"{nan[0]!r}): trial steps far outside the move (huge velocities, on joints without a velocity "
            "limit); IPOPT steps back from such points, and the result is checked against every limit",
            EvaluationWarning,
            stacklevel=_stacklevel(),
        )
    other = [m for m in kept.messages if m not in nan]
    if other:
        warnings.warn(
            f"point_to_point: CasADi warned {len(other)} time(s) during the solve: {other[0]!r}",
            EvaluationWarning,
            stacklevel=_stacklevel(),
        )


def _stacklevel() -> int:
    """The ``stacklevel`` that makes a warning raised by the caller of this function point at the
    first frame outside :mod:`casadi_manip.optimal` (and :mod:`contextlib`): the user's call of
    :func:`point_to_point`, however deep in the package the warning is raised."""
    package = os.path.dirname(os.path.abspath(__file__)) + os.sep
    level, frame = 2, sys._getframe(2)  # 1 is the caller itself
    while frame is not None and (
        frame.f_code.co_filename.startswith(package) or frame.f_code.co_filename == contextlib.__file__
    ):
        level, frame = level + 1, frame.f_back
    return level


def _solve(opti: ca.Opti) -> tuple[Callable, dict]:
    """Run IPOPT: ``(value, stats)`` of the solution or the last iterate."""
    with _interrupts() as hits, _explained_warnings():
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


def _time_guess(robot, q_start: np.ndarray, q_goal: np.ndarray, limits, p: np.ndarray) -> float:
    """1.2 times the slowest joint's shortest rest-to-rest time (:func:`shortest_move`) with the
    acceleration ``tau_max / D_ii`` at the midpoint (or its acceleration limit, if lower) and its
    velocity limit (the Panda's default move: 0.256 s guessed, 0.209 s optimal)."""
    limit, velocity, acceleration = limits
    D = np.array(robot.functions["mass_matrix"]((q_start + q_goal) / 2, p))
    reach = np.minimum(limit / np.diag(D), acceleration)
    return 1.2 * float(np.max(shortest_move(q_goal - q_start, velocity, reach))) + 1e-3
