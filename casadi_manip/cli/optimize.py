"""``casadi-manip optimize``: a torque-limited point-to-point move of any robot, as JSON and a figure.

Registered on the main parser by :func:`add_parser`; the robot comes from the shared options
(``--robot FILE.urdf --tool LINK`` or the paper's ``--model``, ``--params``;
:func:`casadi_manip.cli.args.robot_parent`).  The command calls
:func:`casadi_manip.optimal.point_to_point` and writes ``DIR/result.json`` and
``DIR/optimal_trajectory.png``.  The default move, from rest to rest, is for the paper's robot

* from ``q = (0, 0.1, 0.1, 0.1)`` rad (the Eq. 62 arm angles, chassis at the origin)
* to ``q = (0.45, 1.0, 0.5, 0.3)`` rad (the rail at the 0.45 rad of Eq. 60, i.e. the chassis
  0.0675 m along the rail; the arm yawed by 0.9 rad, raised by 0.4 rad, the forearm by 0.2 rad);

and for any other robot from its home configuration ``robot.q_home`` (the middle of the joint
limits, 0 where there are none) to home plus :data:`GOAL_STEP_REVOLUTE` (0.3 rad) on every
revolute joint and :data:`GOAL_STEP_PRISMATIC` (0.05 m) on every prismatic one, clipped into
the joint bounds.

Every option is checked before any work (exit 2 with a message naming it): a torque limit
below the holding torque of the start or the goal, or an ``--N`` whose problem would not fit
in memory, is refused at once.  IPOPT stops after ``--max-iter`` iterations or
``--time-limit`` seconds; the progress goes to stderr (the problem's size and the first iterate as
lines, then a bar of the iterations when stderr is a terminal:
:class:`~casadi_manip.optimal.point_to_point.SolverBar`), and a solve that stops without converging
exits with status 1 and IPOPT's status (e.g. ``Maximum_Iterations_Exceeded``), after writing
its last iterate with ``"success": false`` (``point_to_point(..., on_failure="return")``).  If
IPOPT cannot start at all, the :class:`~casadi_manip.SolverError` exits with status 1 and
nothing is written.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from .._checks import as_int
from .._output import output_folder
from ..optimal.point_to_point import (
    DEFAULT_MAX_ITER,
    DEFAULT_TIME_LIMIT,
    DEFAULT_TORQUE_LIMIT,
    OBJECTIVES,
    PointToPointResult,
    SolverBar,
    as_torque_limit,
    check_inside,
    default_joint_bounds,
    joint_units,
    point_to_point,
)
from .args import (
    check_out,
    integer,
    joint_vector,
    load_robot,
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
)


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``optimize`` on ``subparsers`` (from ``parser.add_subparsers()``); return its parser."""
    p = subparsers.add_parser(
        "optimize",
        parents=[robot_parent()],
        help="torque-limited point-to-point move (Opti + IPOPT, multiple shooting)",
        description="Minimum-time or minimum-effort move from rest at --start to rest at --goal; writes "
        "DIR/result.json and DIR/optimal_trajectory.png. Default move: for the paper's robot "
        f"{' '.join(map(str, DEFAULT_START))} -> {' '.join(map(str, DEFAULT_GOAL))} rad; for a "
        "--robot URDF from its home configuration (the middle of the joint limits, 0 where there "
        f"are none) to home + {GOAL_STEP_REVOLUTE:g} rad on every revolute joint and "
        f"+ {GOAL_STEP_PRISMATIC:g} m on every prismatic one, clipped into the joint bounds. "
        "Joint bounds: the URDF limits where given, else [-pi, pi] rad (revolute) and [-1, 1] m "
        "(prismatic); the paper's robot: rail [-2, 2] rad, arm [-pi, pi] rad.",
    )
    p.add_argument("--out", default="results/optimize", help="output folder")
    p.add_argument(
        "--objective",
        default="min_time",
        choices=list(OBJECTIVES),
        help="min_time: the shortest move within the torque limit; min_effort: the least integral of "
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
        "--N",
        type=integer("--N"),
        default=50,
        help="shooting intervals (>= 2; the memory of the problem is estimated and checked first)",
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
        help="IPOPT's Hessian: exact or L-BFGS (cheaper iterations and less memory, often faster for "
        "many joints)",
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
    """``(start, goal)`` of the default move (see the module docstring)."""
    from ..paper import MobileManipulator

    if isinstance(robot, MobileManipulator):
        return np.array(DEFAULT_START, dtype=float), np.array(DEFAULT_GOAL, dtype=float)
    bounds = default_joint_bounds(robot)
    start = np.clip(np.asarray(robot.q_home, dtype=float), bounds[:, 0], bounds[:, 1])
    step = np.array([GOAL_STEP_PRISMATIC if u == "m" else GOAL_STEP_REVOLUTE for u in joint_units(robot)])
    return start, np.clip(start + step, bounds[:, 0], bounds[:, 1])


def _torque_limit(values, n: int):
    if values is None:
        return None
    flat = [v for chunk in values for v in chunk]
    limit = flat[0] if len(flat) == 1 else joint_vector(values, n, "--torque-limit")
    return as_torque_limit(limit, n, "--torque-limit")


def run(args) -> int:
    """Solve, write ``result.json`` and the figure; 0 if IPOPT succeeded, 1 if not."""
    check_out(args)
    if args.objective == "min_time" and args.duration is not None:
        raise ValueError("--duration fixes the length of a min_effort move; min_time chooses it")
    N = as_int(args.N, "--N", 2)
    robot = load_robot(args)
    n = robot.n_dof
    start0, goal0 = default_move(robot)
    start = joint_vector(args.start, n, "--start", start0)
    goal = joint_vector(args.goal, n, "--goal", goal0)
    bounds = default_joint_bounds(robot)
    check_inside(robot, start, bounds, "--start")
    check_inside(robot, goal, bounds, "--goal")
    with SolverBar("optimize") as progress:
        res = point_to_point(
            robot,
            start,
            goal,
            torque_limit=_torque_limit(args.torque_limit, n),
            joint_bounds=bounds,
            objective=args.objective,
            N=N,
            T=args.duration,
            ipopt_options={"hessian_approximation": args.hessian},
            max_iter=args.max_iter,
            time_limit=args.time_limit,
            progress=progress,
            on_failure="return",
        )
    out = Path(args.out)
    data = res.as_dict()
    payload = {k: data[k] for k in SUMMARY_KEYS}
    payload.update(
        message=res.message,
        model=robot.model,
        joint_names=data["joint_names"],
        N=N,
        q_start=data["q_start"],
        q_goal=data["q_goal"],
        joint_bounds=data["joint_bounds"],
        t=data["t"],
        q=data["q"],
        qd=data["qd"],
        tau=data["tau"],
    )
    with output_folder(out) as tmp:  # both files or neither
        (tmp / "result.json").write_text(json.dumps(payload, indent=2) + "\n")
        plot_trajectory(res, tmp / "optimal_trajectory.png")
    limits = " ".join(f"{v:g}" for v in np.unique(res.torque_limit))
    print(
        f"{robot.model} ({n} joints) {res.objective}: {res.status}, T = {res.T:.4f} s, cost = {res.cost:.6g}, "
        f"max |tau| = {res.max_abs_torque:.4g} N m (limit {limits}), IPOPT {res.solve_time_s:.2f} s, "
        f"{res.iterations} iterations; wrote {out}/result.json and {out}/optimal_trajectory.png"
    )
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
    for i, c in enumerate(colors):
        ax_q.plot(res.t, res.q[:, i], color=c, marker=".", label=names[i])
        ax_q.plot(res.t[-1], res.q_goal[i], color=c, marker="x", markersize=9, linestyle="none")
        ax_tau.step(
            res.t, np.append(res.tau[:, i], res.tau[-1, i]), where="post", color=c, label=f"tau {names[i]}"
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
    for i, c in enumerate(colors):
        for sign in (-1, 1):
            ax_tau.axhline(
                sign * res.torque_limit[i],
                color=c if np.ptp(res.torque_limit) else "black",
                linestyle="--",
                linewidth=1,
                label="torque limit" if (i == 0 and sign == 1) else None,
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
