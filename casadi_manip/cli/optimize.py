"""``casadi-manip optimize``: a point-to-point move of any robot within its limits, as JSON, CSV and a figure.

Registered on the main parser by :func:`add_parser`; the robot comes from the shared options
(``--robot FILE.urdf --tool LINK`` or the paper's ``--model``, ``--params``;
:func:`casadi_manip.cli.args.robot_parent`).  The command calls
:func:`casadi_manip.optimal.point_to_point` and writes ``DIR/result.json``, ``DIR/joints.csv``
(the per-joint summary: start, goal, peak ``|qd|``, ``|tau|`` and ``|qdd|`` against their limits)
and ``DIR/optimal_trajectory.png``, and prints the summary as a table.  The limits are the
robot's (a URDF's ``effort``, ``velocity`` and ``drake:acceleration``) unless
``--torque-limit``, ``--velocity-limit`` or ``--acceleration-limit`` give others (one number for
every joint or one per joint, ``inf`` for none); ``--velocity-scale`` and
``--acceleration-scale`` multiply the velocity and acceleration limits (a cautious move at
``0.5``).  The default move, from rest to rest, is for the paper's robot

* from ``q = (0, 0.1, 0.1, 0.1)`` rad (the Eq. 62 arm angles, chassis at the origin)
* to ``q = (0.45, 1.0, 0.5, 0.3)`` rad (the rail at the 0.45 rad of Eq. 60, i.e. the chassis
  0.0675 m along the rail; the arm yawed by 0.9 rad, raised by 0.4 rad, the forearm by 0.2 rad);

and for any other robot from its home configuration ``robot.q_home`` (the middle of the joint
limits, 0 where there are none, or a nearby configuration where the tool Jacobian keeps its rank
if it loses it there) to home plus :data:`GOAL_STEP_REVOLUTE` (0.3 rad) on every
revolute joint and :data:`GOAL_STEP_PRISMATIC` (0.05 m) on every prismatic one, clipped into
the joint bounds.

A robot on a wheeled base (``--base diff-drive|omni --wheels ... --wheel-radius R`` and the base's
sizes, :func:`casadi_manip.cli.args.load_model`) is moved by its wheels and arm under the no-slip
constraints (:func:`casadi_manip.optimal.wheeled.wheeled_point_to_point`): ``--start`` and
``--goal`` give every joint of ``q = (root_x, root_y, root_yaw, wheels..., arm...)`` (the goal's
wheel angles are not imposed), ``--torque-limit``, ``--velocity-limit`` and
``--acceleration-limit`` one number or one per wheel and arm joint; the same files are written,
``result.json`` with the pseudo-velocities ``nu`` and the largest slip speed of the wheels'
contact points besides.

Every option is checked before any work (exit 2 with a message naming it): a torque limit
below the holding torque of the start or the goal, or an ``--N`` whose problem would not fit
in memory, is refused at once.  IPOPT stops after ``--max-iter`` iterations or
``--time-limit`` seconds; the progress goes to stderr (the problem's size and the first iterate as
lines, then a bar of the iterations when stderr is a terminal:
:class:`~casadi_manip.optimal.point_to_point.SolverBar`), and a solve that stops without converging
exits with status 1 and IPOPT's status (e.g. ``Maximum_Iterations_Exceeded``, or
``Constraint_Violated`` for a solution beyond a limit), after writing its last iterate with
``"success": false`` (``point_to_point(..., on_failure="return")``).  Every hint names only
options that exist and that would change something.  If
IPOPT cannot start at all, the :class:`~casadi_manip.SolverError` exits with status 1 and
nothing is written.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from .._checks import as_int
from .._output import output_folder
from ..codegen.encode import printable
from ..model.wheeled import WheeledRobot
from ..optimal.limits import (
    actuated_joints,
    as_rate_limit,
    default_acceleration_limit,
    default_velocity_limit,
)
from ..optimal.point_to_point import (
    DEFAULT_MAX_ITER,
    DEFAULT_N,
    DEFAULT_TIME_LIMIT,
    DEFAULT_TORQUE_LIMIT,
    MAX_SUBSTEP,
    OBJECTIVES,
    PointToPointResult,
    SolverBar,
    as_torque_limit,
    check_inside,
    default_joint_bounds,
    joint_units,
    point_to_point,
)
from ..optimal.wheeled import WheeledPointToPointResult
from .args import (
    check_out,
    integer,
    joint_vector,
    load_model,
    positive_float,
    positive_int,
    robot_parent,
    vector,
)

__all__ = [
    "DEFAULT_GOAL",
    "DEFAULT_START",
    "GOAL_STEP_PRISMATIC",
    "GOAL_STEP_REVOLUTE",
    "add_parser",
    "default_move",
    "plot_trajectory",
    "rate_vector",
    "run",
]

#: Start of the default move of the paper's robot [rad].
DEFAULT_START = (0.0, 0.1, 0.1, 0.1)
#: Goal of the default move of the paper's robot [rad].
DEFAULT_GOAL = (0.45, 1.0, 0.5, 0.3)
#: Another robot's default goal: its home plus this on every revolute joint [rad] ...
GOAL_STEP_REVOLUTE = 0.3
#: ... and this on every prismatic joint [m] (then clipped into the joint bounds).
GOAL_STEP_PRISMATIC = 0.05

#: Keys of ``result.json`` of a wheeled robot besides those of every robot.
WHEELED_KEYS = ("base", "pseudo_velocity_names", "actuated_names", "free_goal", "nu", "max_slip", "slip")
#: Keys of ``result.json`` besides the trajectory.
SUMMARY_KEYS = (
    "success",
    "status",
    "objective",
    "cost",
    "torque_limit",
    "max_abs_torque",
    "solve_time_s",
    "T",
    "iterations",
    "build_time_s",
    "wall_time_s",
    "max_iter",
    "time_limit",
    "substeps",
    "hessian",
    "velocity_limit",
    "acceleration_limit",
)


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``optimize`` on ``subparsers`` (from ``parser.add_subparsers()``); return its parser."""
    p = subparsers.add_parser(
        "optimize",
        parents=[robot_parent()],
        help="torque-limited point-to-point move (Opti + IPOPT, multiple shooting)",
        description="Minimum-time or minimum-effort move from rest at --start to rest at --goal within the "
        "torque, velocity, acceleration and position limits (the URDF's unless given); writes DIR/result.json, "
        "DIR/joints.csv (per joint: start, goal, peak |qd|, |tau| and |qdd| against their limits, also printed) "
        "and DIR/optimal_trajectory.png. Default move: for the paper's robot "
        f"{' '.join(map(str, DEFAULT_START))} -> {' '.join(map(str, DEFAULT_GOAL))} rad; for a "
        "--robot URDF from its home configuration robot.q_home (the middle of the joint limits, 0 where "
        "there are none, or a nearby configuration where the tool Jacobian keeps its rank if it loses it "
        f"there) to home + {GOAL_STEP_REVOLUTE:g} rad on every revolute joint and "
        f"+ {GOAL_STEP_PRISMATIC:g} m on every prismatic one, clipped into the joint bounds. "
        "Joint bounds: the URDF limits where given, else [-pi, pi] rad (revolute) and [-1, 1] m "
        "(prismatic); the paper's robot: rail [-2, 2] rad, arm [-pi, pi] rad. With --base (a wheeled "
        "base): the wheels and the arm move the robot without slipping, --start and --goal give every joint "
        "(root_x root_y root_yaw, the wheels, the arm; the goal's wheel angles are free), the limits one number "
        "or one per wheel and arm joint; the base and the wheels are unbounded.",
    )
    p.add_argument("--out", default="results/optimize", help="output folder")
    p.add_argument(
        "--objective",
        default="min_time",
        choices=list(OBJECTIVES),
        help="min_time: the shortest move within the limits (plus a small cost on the distance from the "
        "straight line, which keeps the joints the move does not need still); min_effort: the least integral of "
        "|tau|^2 over a fixed --duration",
    )
    p.add_argument(
        "--torque-limit",
        nargs="+",
        type=vector("--torque-limit"),
        default=None,
        help="|tau_i| bound [N m or N]: one number for every joint or one per joint (default: the "
        f"URDF effort limits where given, else {DEFAULT_TORQUE_LIMIT:g})",
    )
    p.add_argument(
        "--velocity-limit",
        nargs="+",
        type=rate_vector("--velocity-limit"),
        default=None,
        help="|qd_i| bound at every node [rad/s or m/s]: one number for every joint or one per joint, inf "
        "for none (default: the URDF velocity limits where given, else none)",
    )
    p.add_argument(
        "--velocity-scale",
        type=positive_float("--velocity-scale"),
        default=1.0,
        metavar="S",
        help="multiply the velocity limits by S (e.g. 0.5 for a cautious move)",
    )
    p.add_argument(
        "--acceleration-limit",
        nargs="+",
        type=rate_vector("--acceleration-limit"),
        default=None,
        help="|qdd_i| bound at both ends of every interval [rad/s^2 or m/s^2]: one number for every joint "
        "or one per joint, inf for none (default: the URDF's drake:acceleration where given, else none)",
    )
    p.add_argument(
        "--acceleration-scale",
        type=positive_float("--acceleration-scale"),
        default=1.0,
        metavar="S",
        help="multiply the acceleration limits by S",
    )
    p.add_argument(
        "--N",
        type=integer("--N"),
        default=DEFAULT_N,
        help="shooting intervals (>= 2; the memory of the problem is estimated and checked first)",
    )
    p.add_argument(
        "--substeps",
        type=positive_int("--substeps"),
        default=None,
        help="RK4 steps per shooting interval (default: the fewest that keep each step within "
        f"{MAX_SUBSTEP * 1e3:g} ms of the duration guessed or given)",
    )
    p.add_argument(
        "--duration",
        type=positive_float("--duration"),
        default=None,
        help="fixed duration of a min_effort move [s] (default: 1)",
    )
    p.add_argument(
        "--hessian",
        default="exact",
        choices=["exact", "limited-memory"],
        help="IPOPT's Hessian: exact or L-BFGS (cheaper iterations, more of them, and less memory)",
    )
    p.add_argument(
        "--max-iter",
        type=positive_int("--max-iter"),
        default=DEFAULT_MAX_ITER,
        help="IPOPT's iteration limit",
    )
    p.add_argument(
        "--time-limit",
        type=positive_float("--time-limit"),
        default=DEFAULT_TIME_LIMIT,
        metavar="SECONDS",
        help="wall-time limit of the IPOPT solve [s]",
    )
    p.add_argument(
        "--start",
        nargs="+",
        type=vector("--start"),
        help="start position of every joint [rad or m] (default: see above)",
    )
    p.add_argument(
        "--goal",
        nargs="+",
        type=vector("--goal"),
        help="goal position of every joint [rad or m] (default: see above)",
    )
    p.set_defaults(func=run)
    return p


def default_move(robot) -> tuple[np.ndarray, np.ndarray]:
    """``(start, goal)`` of the default move (see the module docstring); a wheeled robot's from its
    robot's home (the base at the origin)."""
    from ..paper import MobileManipulator

    if isinstance(robot, MobileManipulator):
        return np.array(DEFAULT_START, dtype=float), np.array(DEFAULT_GOAL, dtype=float)
    bounds = default_joint_bounds(robot)
    home = robot.robot.q_home if isinstance(robot, WheeledRobot) else robot.q_home
    start = np.clip(np.asarray(home, dtype=float), bounds[:, 0], bounds[:, 1])
    step = np.array([GOAL_STEP_PRISMATIC if u == "m" else GOAL_STEP_REVOLUTE for u in joint_units(robot)])
    return start, np.clip(start + step, bounds[:, 0], bounds[:, 1])


def rate_vector(name: str):
    """An argument type for ``nargs="+"`` rate limits: positive numbers or ``inf`` (no limit),
    each token may hold several separated by commas or spaces."""

    def parse(text: str) -> list[float]:
        parts = text.replace(",", " ").split()
        try:
            values = [float(part) for part in parts]
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{name} must be numbers (inf for no limit), got {text!r}"
            ) from None
        if not values or not all(v > 0 for v in values):  # NaN fails too
            raise argparse.ArgumentTypeError(
                f"{name} must be positive numbers (inf for no limit), got {text!r}"
            )
        # Only the word inf means "no limit": a number too large for a float (1e400) is refused.
        overflow = [
            p
            for p, v in zip(parts, values, strict=True)
            if math.isinf(v) and p.lower().lstrip("+") not in ("inf", "infinity")
        ]
        if overflow:
            raise argparse.ArgumentTypeError(
                f"{name}: {overflow[0][:40]!r} is too large for a floating-point number (write inf for no limit)"
            )
        return values

    return parse


def _per_joint(values, n: int, name: str, driven: str = "") -> float | list[float]:
    """The tokens of a per-joint option: one number for every joint, or ``n``; ``driven`` lists
    a wheeled robot's driven joints (wheels, then arm) for the message."""
    flat = [v for chunk in values for v in chunk]
    if len(flat) == 1:
        return flat[0]
    if len(flat) != n:
        every = "wheel and arm joint" if driven else "joint"
        raise ValueError(
            f"{name} must be 1 number (every {every}) or {n} numbers (one per {every}"
            f"{': ' + driven if driven else ''}), got {len(flat)}"
        )
    return flat


def _torque_limit(values, n: int, driven: str = ""):
    if values is None:
        return None
    flat = [v for chunk in values for v in chunk]
    if len(flat) == 1:
        limit = flat[0]
    elif not driven:
        limit = joint_vector(values, n, "--torque-limit")
    else:
        limit = _per_joint(values, n, "--torque-limit", driven)
    return as_torque_limit(limit, n, "--torque-limit")


def _rate_limit(values, scale: float, robot_default, n: int, name: str, driven: str = ""):
    """The velocity or acceleration limits of ``--X-limit`` (the robot's when not given), times
    ``--X-scale``; None (the robot's, unscaled) when neither is given."""
    if values is None and scale == 1.0:
        return None
    limit = robot_default if values is None else as_rate_limit(_per_joint(values, n, name, driven), n, name)
    return limit * scale


def run(args) -> int:
    """Solve, write ``result.json`` and the figure; 0 if IPOPT succeeded, 1 if not."""
    check_out(args)
    if args.objective == "min_time" and args.duration is not None:
        raise ValueError("--duration fixes the length of a min_effort move; min_time chooses it")
    N = as_int(args.N, "--N", 2)
    robot = load_model(args)
    wheeled = isinstance(robot, WheeledRobot)
    n = len(robot.joint_names)
    driven = actuated_joints(robot)
    listed = " ".join(printable(robot.joint_names[i]) for i in driven) if wheeled else ""
    start0, goal0 = default_move(robot)
    start = joint_vector(args.start, n, "--start", start0)
    goal = joint_vector(args.goal, n, "--goal", goal0)
    bounds = default_joint_bounds(robot)
    check_inside(robot, start, bounds, "--start")
    if wheeled:  # the goal's wheel angles are free: checked at the start's
        free = [robot.joint_names.index(name) for name in robot.base.wheels]
        goal_shown = goal.copy()
        goal_shown[free] = start[free]
        check_inside(robot, goal_shown, bounds, "--goal")
    else:
        check_inside(robot, goal, bounds, "--goal")
    torque = _torque_limit(args.torque_limit, driven.size, listed)
    velocity = _rate_limit(
        args.velocity_limit,
        args.velocity_scale,
        default_velocity_limit(robot),
        driven.size,
        "--velocity-limit",
        listed,
    )
    acceleration = _rate_limit(
        args.acceleration_limit,
        args.acceleration_scale,
        default_acceleration_limit(robot),
        driven.size,
        "--acceleration-limit",
        listed,
    )
    with SolverBar("optimize") as progress:
        res = point_to_point(
            robot,
            start,
            goal,
            torque_limit=torque,
            velocity_limit=velocity,
            acceleration_limit=acceleration,
            joint_bounds=bounds,
            objective=args.objective,
            N=N,
            T=args.duration,
            substeps=args.substeps,
            ipopt_options={"hessian_approximation": args.hessian},
            max_iter=args.max_iter,
            time_limit=args.time_limit,
            progress=progress,
            on_failure="return",
        )
    out = Path(args.out)
    data = res.as_dict()
    payload = {k: data[k] for k in SUMMARY_KEYS}
    model = robot.robot.model if wheeled else robot.model
    payload.update(
        message=res.message,
        model=model,
        joint_names=data["joint_names"],
        N=N,
        q_start=data["q_start"],
        q_goal=data["q_goal"],
        joint_bounds=data["joint_bounds"],
        t=data["t"],
        q=data["q"],
        qd=data["qd"],
        tau=data["tau"],
        joints=res.joints(),
        violations=data["violations"],
        **{k: data[k] for k in WHEELED_KEYS if wheeled},
    )
    with output_folder(out) as tmp:  # all files or none
        (tmp / "result.json").write_text(json.dumps(payload, indent=2) + "\n")
        (tmp / "joints.csv").write_text(res.report("csv"))
        plot_trajectory(res, tmp / "optimal_trajectory.png")
    on = (
        f" on a {res.base} base, slip <= {res.max_slip:.1g} m/s"
        if isinstance(res, WheeledPointToPointResult)
        else ""
    )
    print(
        f"{printable(model)} ({n} joints{on}) {res.objective}: {res.status}, T = {res.T:.4f} s, "
        f"cost = {res.cost:.6g}, IPOPT {res.solve_time_s:.2f} s, {res.iterations} iterations, "
        f"{res.substeps} RK4 substep{'s' if res.substeps > 1 else ''} x N = {N}; wrote {printable(out)}/result.json, "
        f"joints.csv and optimal_trajectory.png"
    )
    print(res.report("text"), end="")
    if not res.success:
        print(f"casadi-manip: error: {res.message} (in {out}/result.json)", file=sys.stderr)
        return 1
    return 0


def plot_trajectory(res: PointToPointResult, path: str | Path) -> Path:
    """Joint angles with their bounds and torques with their limits, against time, as a PNG
    in the report's style (:mod:`casadi_manip.report.style`)."""
    from ..report import style  # matplotlib only when a figure is drawn

    return style.styled(_draw_trajectory)(res, Path(path))


def _draw_trajectory(res: PointToPointResult, path: Path) -> Path:
    from ..report import style

    fig = style.new_figure(11, 6.5)
    ax_q, ax_tau = fig.subplots(2, 1, sharex=True)
    colors = [f"C{i % 10}" for i in range(res.q.shape[1])]
    names = list(res.joint_names) or [f"q{i}" for i in range(res.q.shape[1])]
    driven = np.isfinite(res.torque_limit)  # a wheeled base's x, y, yaw take no torque
    for i, c in enumerate(colors):
        ax_q.plot(res.t, res.q[:, i], color=c, marker=".", label=names[i])
        if np.isfinite(res.q_goal[i]):  # a wheel has no goal
            ax_q.plot(res.t[-1], res.q_goal[i], color=c, marker="x", markersize=9, linestyle="none")
        if driven[i]:
            ax_tau.step(
                res.t,
                np.append(res.tau[:, i], res.tau[-1, i]),
                where="post",
                color=c,
                label=f"tau {names[i]}",
            )
    lo, hi = res.joint_bounds[:, 0], res.joint_bounds[:, 1]
    span = max(float(res.q.max() - res.q.min()), 0.1)
    labelled = False
    for i, c in enumerate(colors):  # the bounds within view
        for b in (lo[i], hi[i]):
            if res.q.min() - 0.5 * span <= b <= res.q.max() + 0.5 * span:
                ax_q.axhline(
                    b,
                    color=c,
                    linestyle=":",
                    linewidth=1.2,
                    label=None if labelled else "joint bounds (joint colour)",
                )
                labelled = True
    shown = np.flatnonzero(driven)
    for i in shown.tolist():
        for sign in (-1, 1):
            ax_tau.axhline(
                sign * res.torque_limit[i],
                color=colors[i] if np.ptp(res.torque_limit[shown]) else "black",
                linestyle="--",
                linewidth=1,
                label="torque limit" if (i == shown[0] and sign == 1) else None,
            )
    ax_q.set_ylabel("joint position [rad or m]")
    ax_q.plot([], [], color="gray", marker="x", linestyle="none", label="goal")
    style.title(
        fig,
        f"{style.words(res.objective)}: T = {res.T:.4f} s, cost = {res.cost:.4g}, "
        f"max |tau| = {res.max_abs_torque:.3g} N m, {res.status}",
    )
    ax_q.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax_tau.set_ylabel("torque [N m or N]")
    ax_tau.set_xlabel("time [s]")
    ax_tau.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    for ax in (ax_q, ax_tau):
        ax.grid(True, alpha=0.3)
    style.write_png(fig, path)
    fig.clear()
    return path
