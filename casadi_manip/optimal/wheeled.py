"""The optimal move of a robot on a wheeled base: :func:`~casadi_manip.optimal.point_to_point`
for a :class:`~casadi_manip.model.wheeled.WheeledRobot`.

The move goes from rest at ``q_start`` to rest at the goal's base pose ``(x, y, yaw)`` and arm
joints, ``q_goal`` without its wheel angles (the wheels' entries are not imposed: they end where the
path takes them).  A configuration goal is the analogue of the fixed-base move, with one optimum
for one goal; a tool-position goal would leave the split between the base and the arm to the
solver (the tracking law :func:`~casadi_manip.control.whole_body.whole_body_tracking` does that).

The transcription is :func:`~casadi_manip.optimal.point_to_point`'s (direct multiple shooting,
RK4 substeps, IPOPT through ``casadi.Opti``, the same objectives, options, memory check, progress,
solve, failure handling and result checks, shared with it) on the reduced dynamics: the state is
``x = (q, nu)`` (the pseudo-velocities: the independent wheel rates, then the arm's), the inputs
the torques of the wheels and the arm (``actuated_names``), and the defects are RK4 steps of
``state_derivative(x, tau, F, p)``.  The base moves only as ``qd = G(q) nu`` lets it, so the
wheels roll without slipping by construction: after the solve the slip speeds of the contact
points, ``constraint_violation(q, G(q) nu)`` at every node, are checked within
:data:`SLIP_TOLERANCE`.

Limits (:mod:`casadi_manip.optimal.limits`, which takes a wheeled robot): the torque, velocity and
acceleration limits are the actuated joints' (``n_act`` entries, in the order of
``actuated_names``; the URDF's ``effort``, ``velocity`` and ``drake:acceleration``, as for a
fixed-base robot), the velocity limits bound the actuated joints' rates ``S G nu`` at every node,
the acceleration limits their accelerations at both ends of every interval; the base's position
and heading and the wheels' angles are unbounded unless ``joint_bounds`` bounds them.  The
minimum-time cost's path term (:data:`~casadi_manip.optimal.point_to_point.PATH_REGULARISATION`)
keeps the *arm* near its straight line from start to goal: the base must leave its own (a
differential drive reaches a goal beside it only by turning).

The initial guess is a path the base can follow: straight to the goal for a base that moves in
every direction (four mecanum wheels); for one that cannot move sideways (a differential drive),
turn to face the goal, drive to it, turn to its heading (the guess for the duration is the sum of
the three at the wheels' torque-limited acceleration).  The straight line would not do there:
at rest the linearised dynamics cannot move the base sideways, and IPOPT finds the problem locally
infeasible.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from collections.abc import Callable
from typing import Any, cast

import casadi as ca
import numpy as np

from .._checks import as_instance, as_vector, check_finite
from ..model.wheeled import WheeledRobot
from ._guards import as_parameters
from .integrators import rk4_interval
from .limits import (
    actuated_joints,
    as_joint_bounds,
    as_rate_limit,
    as_torque_limit,
    check_holding,
    check_inside,
    default_acceleration_limit,
    default_joint_bounds,
    default_velocity_limit,
    holding_torques,
    joint_units,
    shortest_move,
)
from .point_to_point import (
    _SUCCESS,
    DEFAULT_N,
    DEFAULT_T_BOUNDS,
    EFFORT_REGULARISATION,
    PATH_REGULARISATION,
    PointToPointResult,
    SolverProgress,
    _check_reachable,
    _default_torque_limit,
    _defects,
    _off_line,
    _prepare,
    _run_opti,
    _solved,
    _solver_arguments,
    _violations,
)

__all__ = ["SLIP_TOLERANCE", "WheeledPointToPointResult", "wheeled_point_to_point"]

#: The largest slip speed of a contact point at a node of a solution [m/s]: more makes it no
#: success (``"Constraint_Violated"``).  The dynamics keep ``qd = G(q) nu``, so the slip is
#: rounding (measured below 1e-16).
SLIP_TOLERANCE = 1e-9


@dataclasses.dataclass
class WheeledPointToPointResult(PointToPointResult):
    """The solution of :func:`wheeled_point_to_point`: a :class:`PointToPointResult` over the
    robot's joints (``q`` and ``qd = G(q) nu`` at the nodes, ``n = n_q``; ``tau`` the torques on
    the joints, zero on the base's ``x, y, yaw``, whose ``torque_limit``, ``velocity_limit`` and
    ``acceleration_limit`` are ``inf``; ``q_goal`` NaN at the wheels, which have no goal), with
    the wheeled model's own variables.

    Attributes
    ----------
    nu : numpy.ndarray
        ``(N + 1, n_nu)`` the pseudo-velocities at the nodes (``pseudo_velocity_names``).
    tau_actuated : numpy.ndarray
        ``(N, n_act)`` the torques, in the order of ``actuated_names`` [N m or N].
    pseudo_velocity_names, actuated_names : tuple of str
        The model's names of ``nu`` and of the torques.
    free_goal : tuple of str
        The joints without a goal (the wheels).
    slip : numpy.ndarray
        ``(N + 1,)`` the largest slip speed of a contact point at each node,
        ``max |constraint_violation(q, G(q) nu)|`` [m/s].
    max_slip : float
        Its largest value [m/s]; beyond :data:`SLIP_TOLERANCE` the result is no success.
    base : str
        The base's kind: ``"DifferentialDrive"`` or ``"Omnidirectional"``.
    """

    nu: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 0)))
    tau_actuated: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 0)))
    pseudo_velocity_names: tuple[str, ...] = ()
    actuated_names: tuple[str, ...] = ()
    free_goal: tuple[str, ...] = ()
    slip: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    max_slip: float = 0.0
    base: str = ""


def wheeled_point_to_point(
    robot,
    q_start,
    q_goal,
    *,
    torque_limit=None,
    joint_bounds=None,
    objective: str = "min_time",
    N: int = DEFAULT_N,
    T: float | None = None,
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
) -> WheeledPointToPointResult:
    """A torque-, velocity- and acceleration-limited move of a wheeled robot from rest at
    ``q_start`` to rest at the goal's base pose and arm joints (the module docstring);
    ``point_to_point(model, ...)`` calls it for a
    :class:`~casadi_manip.model.wheeled.WheeledRobot`.

    The arguments are :func:`~casadi_manip.optimal.point_to_point`'s, with these sizes and
    meanings: ``q_start`` and ``q_goal`` are ``(n_q,)`` (``model.joint_names``; the wheels'
    entries of ``q_goal`` are not imposed); ``torque_limit``, ``velocity_limit`` and
    ``acceleration_limit`` are a scalar or ``(n_act,)`` (``model.actuated_names``: the wheels,
    then the arm), the velocity and acceleration limits on those joints' rates; ``joint_bounds``
    is ``(n_q, 2)`` and may hold ``-inf`` and ``inf`` (its default leaves the base and the
    wheels unbounded); ``wrench`` and ``p`` are the robot's (``model.robot``).

    Parameters
    ----------
    robot : WheeledRobot
        The model.
    q_start, q_goal : array_like
        ``(n_q,)`` joint positions [m, rad], inside ``joint_bounds``.
    torque_limit, joint_bounds, objective, N, T, substeps, wrench, T_bounds, ipopt_options, p, \
max_iter, time_limit, progress, on_failure, velocity_limit, acceleration_limit
        As :func:`~casadi_manip.optimal.point_to_point`'s (sizes above).

    Returns
    -------
    WheeledPointToPointResult
        The solution (``success`` True); with ``on_failure="return"`` also the last iterate of a
        solve that did not succeed.  It is no success when a limit, the dynamics (RK4 steps) or
        the no-slip constraint (:data:`SLIP_TOLERANCE`) is broken beyond the tolerance.

    Raises
    ------
    ValueError
        Before any work, naming the argument, as :func:`~casadi_manip.optimal.point_to_point`
        (a holding torque beyond the limit is the reduced dynamics' at rest,
        :func:`~casadi_manip.optimal.limits.holding_torques`).
    SolverError
        With ``on_failure="raise"``, when IPOPT does not succeed or the solution is not one.

    Examples
    --------
    >>> import casadi_manip as cm
    >>> from casadi_manip.optimal import point_to_point
    >>> cart = cm.WheeledRobot.from_urdf("cart.urdf", cm.DifferentialDrive(  # doctest: +SKIP
    ...     left="wheel_l", right="wheel_r", radius=0.1, track=0.5))
    >>> res = point_to_point(cart, [0, 0, 0, 0, 0], [0, 0.5, 0, 0, 0], N=20)  # doctest: +SKIP
    >>> res.T, res.max_slip  # doctest: +SKIP
    """
    t_call = time.perf_counter()
    model = as_instance(robot, WheeledRobot, "robot")
    n_q, n_act = model.n_q, model.n_act
    q_start = as_vector(q_start, n_q, "q_start")
    q_goal = as_vector(q_goal, n_q, "q_goal").copy()
    free = np.array([model.joint_names.index(name) for name in model.base.wheels])
    q_goal[free] = q_start[free]  # not imposed; held at the start for the checks and the holding torque
    limit = None if torque_limit is None else as_torque_limit(torque_limit, n_act)
    bounds = as_joint_bounds(
        default_joint_bounds(model) if joint_bounds is None else joint_bounds, n_q, unbounded=True
    )
    check_inside(model, q_start, bounds, "q_start")
    check_inside(model, q_goal, bounds, "q_goal")
    N, T, T_bounds, substeps, opts = _solver_arguments(
        objective, N, T, T_bounds, substeps, ipopt_options, max_iter, time_limit, progress, on_failure
    )
    F = model.robot.as_wrench(wrench)
    params = as_parameters(model.robot, p)
    velocity = as_rate_limit(
        default_velocity_limit(model) if velocity_limit is None else velocity_limit, n_act, "velocity_limit"
    )
    acceleration = as_rate_limit(
        default_acceleration_limit(model) if acceleration_limit is None else acceleration_limit,
        n_act,
        "acceleration_limit",
    )
    move = (q_goal - q_start)[actuated_joints(model)]  # the arm's; the wheels' is free
    _check_reachable(model, move, velocity, acceleration, objective, T, T_bounds[1])
    if limit is None:
        limit = _default_torque_limit(model, q_start, q_goal, F, params)
    limits = (limit, velocity, acceleration)
    res = _solved(
        progress,
        lambda shown: _wheeled_point_to_point(
            model,
            t_call,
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
    return cast(WheeledPointToPointResult, res)


def _wheeled_point_to_point(
    model: WheeledRobot,
    t_call: float,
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
) -> WheeledPointToPointResult:
    """:func:`wheeled_point_to_point` once every argument is checked."""
    limit, velocity, acceleration = limits
    n_q, n_nu = model.n_q, model.n_nu
    check_holding(model, q_start, limit, F, params, "the start q_start (--start)")
    check_holding(model, q_goal, limit, F, params, "the goal q_goal (--goal)")
    _, wheels, arm = _rows(model)
    goal = [i for i in range(n_q) if i not in wheels]
    rates = model.input_matrix.T  # the actuated joints' rates S G nu (constant)
    v_nu = velocity[[model.actuated_names.index(name) for name in model.pseudo_velocity_names]]

    t_build = time.perf_counter()
    guess = _guess(model, q_start, q_goal, limits, params)
    T_guess = float(np.clip(guess.T, *T_bounds)) if T is None else float(T)  # T: min_effort's
    accelerations = bool(np.isfinite(acceleration).any())
    substeps, start = _prepare(model, N, T_guess, substeps, opts, accelerations, progress, t_call)
    interval = rk4_interval(model, substeps)
    Q0, NU0 = _guess_nodes(model, q_start, guess, T_guess, N)
    X0 = np.vstack([Q0.T, np.clip(NU0, -0.99 * v_nu, 0.99 * v_nu).T])
    U0 = np.clip(holding_torques(model, Q0[:-1], F, params).T, -limit[:, None], limit[:, None])
    check_finite(
        interval.map(N)(X0[:, :-1], U0, T_guess / N, F, params),
        f"{interval.name()} (the dynamics at the initial guess)",
        ("q_start", "q_goal", "p"),
    )

    opti = ca.Opti()
    X = opti.variable(n_q + n_nu, N + 1)
    U = opti.variable(model.n_act, N)
    duration: Any = T
    if T is None:  # min_time
        T_var = opti.variable()
        opti.subject_to(opti.bounded(T_bounds[0], T_var, T_bounds[1]))
        opti.set_initial(T_var, T_guess)
        duration = T_var
    h = duration / N
    opti.subject_to(X[:, 1:] == interval.map(N, "thread", 2)(X[:, :-1], U, h, ca.DM(F), ca.DM(params)))
    opti.subject_to(X[:, 0] == ca.DM(np.concatenate([q_start, np.zeros(n_nu)])))
    opti.subject_to(X[goal, -1] == ca.DM(q_goal[goal]))
    opti.subject_to(X[n_q:, -1] == 0)
    lim = ca.repmat(ca.DM(limit), 1, N)
    opti.subject_to(opti.bounded(-lim, U, lim))
    for i in np.flatnonzero(np.isfinite(bounds).any(axis=1)).tolist():
        opti.subject_to(opti.bounded(float(bounds[i, 0]), X[i, :], float(bounds[i, 1])))
    for i in np.flatnonzero(np.isfinite(velocity)).tolist():  # the actuated joints' rates at every node
        opti.subject_to(opti.bounded(-velocity[i], _rate(rates[i], X[n_q:, :]), velocity[i]))
    rows = np.flatnonzero(np.isfinite(acceleration))
    if rows.size:  # the actuated joints' accelerations at both ends of every interval
        nudot = _nudot(model, N, ca.horzcat(X[:, :-1], X[:, 1:]), ca.horzcat(U, U), F, params, True)
        a = ca.repmat(ca.DM(acceleration[rows]), 1, 2 * N)
        opti.subject_to(opti.bounded(-a, ca.DM(rates[rows]) @ nudot, a))
    if objective == "min_time":
        path = (
            PATH_REGULARISATION
            * h
            * ca.sumsqr(ca.DM(_off_line(q_start[arm], q_goal[arm])) @ (X[arm, :] - ca.DM(q_start[arm])))
            if arm
            else 0
        )
        opti.minimize(T_var + EFFORT_REGULARISATION * h * ca.sumsqr(U / lim) + path)
    else:
        opti.minimize(h * ca.sumsqr(U))
    opti.set_initial(X, X0)
    opti.set_initial(U, U0)
    value, stats, build_time, solve_time = _run_opti(opti, opts, progress, start, t_call, t_build)

    Tv = float(value(duration)) if T is None else float(T)
    Xv = np.array(value(X)).reshape(n_q + n_nu, N + 1)
    Uv = np.array(value(U)).reshape(model.n_act, N)
    status = str(stats.get("return_status", "unknown"))
    finite = bool(np.all(np.isfinite(Xv)) and np.all(np.isfinite(Uv)) and np.isfinite(Tv))
    Q, NU = Xv[:n_q].T.copy(), Xv[n_q:].T.copy()
    with np.errstate(invalid="ignore"):
        qd = np.array(model.functions["joint_velocities"].map(N + 1)(Q.T, NU.T)).T
        ends = np.hstack([Xv[:, :-1], Xv[:, 1:]])
        qdd = np.array(
            _joint_accelerations(model).map(2 * N)(
                ends[:n_q], ends[n_q:], _nudot(model, N, ends, np.hstack([Uv, Uv]), F, params)
            )
        )
        slip = np.array(
            [
                np.abs(model.constraint_violation(q, v)).max() if np.all(np.isfinite([q, v])) else np.inf
                for q, v in zip(Q, qd, strict=True)
            ]
        )
    actuated = actuated_joints(model)

    def on_joints(values: np.ndarray, fill: float) -> np.ndarray:
        out = np.full(values.shape[:-1] + (n_q,), fill)
        out[..., actuated] = values
        return out

    q_shown = q_goal.copy()
    q_shown[wheels] = np.nan
    res = WheeledPointToPointResult(
        success=bool(stats.get("success", False)) and status in _SUCCESS and finite,
        status=status,
        objective=objective,
        cost=float(value(opti.f)),
        torque_limit=on_joints(limit, np.inf),
        max_abs_torque=float(np.abs(Uv).max()),
        solve_time_s=solve_time,
        T=Tv,
        t=np.linspace(0.0, Tv, N + 1),
        q=Q,
        qd=qd,
        tau=on_joints(Uv.T, 0.0),
        iterations=int(stats.get("iter_count", 0)),
        substeps=substeps,
        build_time_s=build_time,
        q_start=q_start,
        q_goal=q_shown,
        joint_bounds=bounds,
        joint_names=tuple(model.joint_names),
        p=params,
        wall_time_s=time.perf_counter() - t_call,
        max_iter=int(opts["max_iter"]),
        time_limit=float(opts["max_wall_time"]),
        velocity_limit=on_joints(velocity, np.inf),
        acceleration_limit=on_joints(acceleration, np.inf),
        peak_qdd=np.abs(qdd).max(axis=1),
        joint_units=tuple(joint_units(model)),
        hessian=start.hessian,
        ipopt_status=status,
        nu=NU,
        tau_actuated=Uv.T.copy(),
        pseudo_velocity_names=tuple(model.pseudo_velocity_names),
        actuated_names=tuple(model.actuated_names),
        free_goal=tuple(model.base.wheels),
        slip=slip,
        max_slip=float(slip.max()),
        base=type(model.base).__name__,
    )
    with np.errstate(invalid="ignore"):
        steps = np.array(interval.map(N)(Xv[:, :-1], Uv, Tv / N, F, params))
    slipping = [
        f"the contact points slip at node {k} at {slip[k]:.3g} m/s, beyond {SLIP_TOLERANCE:g} m/s"
        for k in np.argsort(-slip)[:3].tolist()
        if not slip[k] <= SLIP_TOLERANCE
    ]
    res.violations = _violations(res) + tuple(slipping) + _defects(Xv[:, 1:], steps)
    if res.success and res.violations:
        res.success, res.status = False, "Constraint_Violated"
    return res


def _rate(row: np.ndarray, NU):
    """``row @ NU``: an actuated joint's rate from the pseudo-velocities; the pseudo-velocity itself
    where ``row`` picks one (so that IPOPT takes its bound as a bound of the variable)."""
    nonzero = np.flatnonzero(row)
    if nonzero.size == 1 and abs(row[nonzero[0]]) == 1.0:
        return NU[int(nonzero[0]), :]
    return ca.DM(row).T @ NU


def _nudot(model: WheeledRobot, N: int, X, U, F: np.ndarray, p: np.ndarray, threads: bool = False):
    """``(n_nu, 2 N)``: ``nudot`` of the reduced dynamics at the ``2 N`` states ``X`` with the
    torques ``U``; symbolic for symbolic ``X`` and ``U``."""
    f = model.functions["state_derivative"]
    mapped = f.map(2 * N, "thread", 2) if threads else f.map(2 * N)
    return mapped(X, U, ca.DM(F), ca.DM(p))[model.n_q :, :]


def _joint_accelerations(model: WheeledRobot) -> ca.Function:
    """``qdd(q, nu, nudot) = G(q) nudot + Gdot(q, nu) nu``: the joints' accelerations."""
    q, nu, nudot = ca.SX.sym("q", model.n_q), ca.SX.sym("nu", model.n_nu), ca.SX.sym("nudot", model.n_nu)
    qd = model.functions["joint_velocities"](q, nu)
    return ca.Function(
        "joint_accelerations", [q, nu, nudot], [ca.jtimes(qd, q, qd) + ca.jtimes(qd, nu, nudot)]
    )


@dataclasses.dataclass(frozen=True)
class _Guess:
    """The initial guess's path (:func:`_guess`): its duration ``T`` [s], the legs of the base's
    path (``(pose from, pose to, the independent wheel rates' change, duration)``) and the arm's
    move."""

    T: float
    legs: tuple[tuple[np.ndarray, np.ndarray, np.ndarray, float], ...]
    arm_move: np.ndarray


def _guess(
    model: WheeledRobot,
    q_start: np.ndarray,
    q_goal: np.ndarray,
    limits: tuple[np.ndarray, np.ndarray, np.ndarray],
    p: np.ndarray,
) -> _Guess:
    """A path the base can follow from ``q_start`` to ``q_goal`` (the module docstring), timed.

    Each leg of the base's path (a turn or a drive, or one straight move) and the arm's move take
    the shortest rest-to-rest time of their pseudo-velocities
    (:func:`~casadi_manip.optimal.limits.shortest_move`) at the acceleration their torque limits
    give them alone, ``(|Br| tau_max)_i / Mr_ii`` at the start (or the acceleration limit, if
    lower), within their velocity limits; the base's legs follow one another, the arm moves
    along all of them, and ``T`` is 1.2 times the longer of the two (the guess of
    :func:`~casadi_manip.optimal.point_to_point` for a fixed-base robot)."""
    limit, velocity, acceleration = limits
    n_i = model.base.n_independent
    pick = [model.actuated_names.index(name) for name in model.pseudo_velocity_names]
    Mr = np.array(model.functions["mass_matrix"](q_start, p))
    reach = np.minimum(np.abs(model.input_matrix) @ limit / np.diag(Mr), acceleration[pick])
    v_max = velocity[pick]
    base, _, arm = _rows(model)
    legs = []
    for a, b in itertools.pairwise(_base_path(model, q_start, q_start[base], q_goal[base])):
        q = q_start.copy()
        q[base] = (a + b) / 2
        change = np.linalg.lstsq(model.velocity_map(q)[base][:, :n_i], b - a, rcond=None)[0]
        legs.append((a, b, change, float(np.max(shortest_move(change, v_max[:n_i], reach[:n_i])))))
    arm_move = (q_goal - q_start)[arm]
    arm_time = float(np.max(shortest_move(arm_move, v_max[n_i:], reach[n_i:]), initial=0.0))
    T = 1.2 * max(sum(leg[3] for leg in legs), arm_time) + 1e-3
    return _Guess(T, tuple(legs), arm_move)


def _guess_nodes(
    model: WheeledRobot, q_start: np.ndarray, guess: _Guess, T: float, N: int
) -> tuple[np.ndarray, np.ndarray]:
    """``(Q, NU)``: the joint positions ``(N + 1, n_q)`` and pseudo-velocities ``(N + 1, n_nu)``
    (zero at both ends) of ``guess`` at ``N + 1`` nodes over the duration ``T``, its legs
    stretched in proportion to fill it; the pseudo-velocities constant on each leg."""
    n_i = model.base.n_independent
    base, wheels, arm = _rows(model)
    base_time = sum(leg[3] for leg in guess.legs)
    share = [leg[3] / base_time * T if base_time > 0 else 0.0 for leg in guess.legs]
    edges = np.concatenate([[0.0], np.cumsum(share)])
    done = np.vstack([np.zeros(n_i), np.cumsum([leg[2] for leg in guess.legs], axis=0)])
    roll = model.velocity_map(q_start)[wheels][:, :n_i]  # the wheels' rates (constant rows of G)
    Q = np.tile(q_start, (N + 1, 1))
    NU = np.zeros((N + 1, model.n_nu))
    NU[:, n_i:] = guess.arm_move / T
    Q[:, arm] = q_start[arm] + np.linspace(0.0, 1.0, N + 1)[:, None] * guess.arm_move
    for k, t in enumerate(np.linspace(0.0, T, N + 1)):
        j = min(int(np.searchsorted(edges, t, side="right")) - 1, len(share) - 1)  # the leg under way
        a, b, change, _ = guess.legs[j]
        f = min((t - edges[j]) / share[j], 1.0) if share[j] > 0 else 1.0
        Q[k, base] = a + f * (b - a)
        Q[k, wheels] = q_start[wheels] + roll @ (done[j] + f * change)
        NU[k, :n_i] = change / share[j] if share[j] > 0 else 0.0
    NU[0] = NU[-1] = 0.0
    return Q, NU


def _rows(model: WheeledRobot) -> tuple[list[int], list[int], list[int]]:
    """The indices in ``q`` of the base's ``x, y, yaw``, of the wheels and of the arm's joints."""
    names = list(model.joint_names)
    base = [names.index(name) for name in model.base.base]
    wheels = [names.index(name) for name in model.base.wheels]
    return base, wheels, [i for i in range(model.n_q) if i not in base and i not in wheels]


def _base_path(model: WheeledRobot, q: np.ndarray, start: np.ndarray, goal: np.ndarray) -> list[np.ndarray]:
    """The base's poses ``(x, y, yaw)`` at the ends of the legs of the initial guess: the start and
    the goal for a base that moves in every direction; else turn to face the goal (forwards or
    backwards, whichever turns less), drive, turn to the goal's heading."""
    G = model.velocity_map(q)[[model.joint_names.index(name) for name in model.base.base]]
    offset = goal[:2] - start[:2]
    if np.linalg.matrix_rank(G[:, : model.base.n_independent]) == 3 or np.hypot(*offset) < 1e-9:
        return [start, goal]
    ahead = math.atan2(offset[1], offset[0])
    turns = [math.remainder(h - start[2], 2 * math.pi) for h in (ahead, ahead + math.pi)]
    turn = min(turns, key=lambda t: abs(t) + abs(goal[2] - start[2] - t))
    heading = start[2] + turn
    return [start, np.array([*start[:2], heading]), np.array([*goal[:2], heading]), goal]
