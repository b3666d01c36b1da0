"""``casadi-manip optimize``: a torque-limited point-to-point move, as JSON and a figure.

Registered on the main parser by :func:`add_parser`; the command calls
:func:`casadi_manip.optimal.point_to_point` and writes ``DIR/result.json`` and
``DIR/optimal_trajectory.png``.  The default move, from rest to rest, is

* from ``q = (0, 0.1, 0.1, 0.1)`` rad (the Eq. 62 arm angles, chassis at the origin)
* to ``q = (0.45, 1.0, 0.5, 0.3)`` rad (the rail at the 0.45 rad of Eq. 60, i.e. the chassis
  0.0675 m along the rail; the arm yawed by 0.9 rad, raised by 0.4 rad, the forearm by 0.2 rad).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from .._output import output_folder
from ..optimal.point_to_point import DEFAULT_TORQUE_LIMIT, OBJECTIVES, PointToPointResult, point_to_point
from .args import _floats

__all__ = ["DEFAULT_GOAL", "DEFAULT_START", "add_parser", "cmd_optimize", "plot_trajectory"]

#: Start of the default move [rad].
DEFAULT_START = (0.0, 0.1, 0.1, 0.1)
#: Goal of the default move [rad].
DEFAULT_GOAL = (0.45, 1.0, 0.5, 0.3)

#: Keys of ``result.json`` besides the trajectory.
SUMMARY_KEYS = ("success", "status", "objective", "cost", "torque_limit", "max_abs_torque", "solve_time_s", "T",
                "iterations")


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``optimize`` on ``subparsers`` (from ``parser.add_subparsers()``); return its parser."""
    from ..model.variants import variant_names

    p = subparsers.add_parser(
        "optimize", help="torque-limited point-to-point move (Opti + IPOPT, multiple shooting)",
        description="Minimum-time or minimum-effort move from rest at --start to rest at --goal "
                    f"(default {' '.join(map(str, DEFAULT_START))} -> {' '.join(map(str, DEFAULT_GOAL))} rad); "
                    "writes DIR/result.json and DIR/optimal_trajectory.png.")
    p.add_argument("--out", default="results/optimize", help="output folder (default results/optimize)")
    p.add_argument("--objective", default="min_time", choices=list(OBJECTIVES))
    p.add_argument("--torque-limit", type=float, default=DEFAULT_TORQUE_LIMIT,
                   help=f"|tau_i| bound on every joint [N m] (default {DEFAULT_TORQUE_LIMIT:g})")
    p.add_argument("--N", type=int, default=50, help="shooting intervals (default 50)")
    p.add_argument("--duration", type=float, default=None,
                   help="fixed duration of a min_effort move [s] (default 1)")
    p.add_argument("--start", type=_floats(4, "--start"), default=list(DEFAULT_START), help="start angles [rad]")
    p.add_argument("--goal", type=_floats(4, "--goal"), default=list(DEFAULT_GOAL), help="goal angles [rad]")
    p.add_argument("--model", default="consistent", choices=variant_names())
    p.set_defaults(func=cmd_optimize)
    return p


def cmd_optimize(args) -> int:
    """Solve, write ``result.json`` and the figure; 0 if IPOPT succeeded, 1 if not."""
    from ..model.paper import MobileManipulator

    if args.objective == "min_time" and args.duration is not None:
        raise ValueError("--duration fixes the length of a min_effort move; min_time chooses it")
    robot = MobileManipulator(args.model)
    res = point_to_point(robot, args.start, args.goal, torque_limit=args.torque_limit, objective=args.objective,
                         N=args.N, T=args.duration)
    out = Path(args.out)
    data = res.as_dict()
    payload = {k: data[k] for k in SUMMARY_KEYS}
    payload.update(model=robot.model, N=args.N, q_start=data["q_start"], q_goal=data["q_goal"],
                   joint_bounds=data["joint_bounds"], t=data["t"], q=data["q"], qd=data["qd"], tau=data["tau"])
    with output_folder(out) as tmp:  # both files or neither
        (tmp / "result.json").write_text(json.dumps(payload, indent=2) + "\n")
        plot_trajectory(res, tmp / "optimal_trajectory.png")
    print(f"{res.objective}: {res.status}, T = {res.T:.4f} s, cost = {res.cost:.6g}, max |tau| = "
          f"{res.max_abs_torque:.4g} N m (limit {args.torque_limit:g}), IPOPT {res.solve_time_s:.2f} s, "
          f"{res.iterations} iterations; wrote {out}/result.json and {out}/optimal_trajectory.png")
    if not res.success:
        print(f"casadi-manip: IPOPT did not converge ({res.status})", file=sys.stderr)
        return 1
    return 0


def plot_trajectory(res: PointToPointResult, path: str | Path) -> Path:
    """Joint angles with their bounds and torques with their limits, against time, as a PNG."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 6.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax_q, ax_tau = fig.subplots(2, 1, sharex=True)
    colors = [f"C{i}" for i in range(res.q.shape[1])]
    for i, c in enumerate(colors):
        ax_q.plot(res.t, res.q[:, i], color=c, marker=".", label=rf"$\theta_{i}$")
        ax_q.plot(res.t[-1], res.q_goal[i], color=c, marker="x", markersize=9, linestyle="none")
        ax_tau.step(res.t, np.append(res.tau[:, i], res.tau[-1, i]), where="post", color=c, label=rf"$\tau_{i}$")
    lo, hi = res.joint_bounds[:, 0], res.joint_bounds[:, 1]
    span = max(float(res.q.max() - res.q.min()), 0.1)
    labelled = False
    for i, c in enumerate(colors):  # the bounds within view
        for b in (lo[i], hi[i]):
            if res.q.min() - 0.5 * span <= b <= res.q.max() + 0.5 * span:
                ax_q.axhline(b, color=c, linestyle=":", linewidth=1.2,
                             label=None if labelled else "joint bounds (joint colour)")
                labelled = True
    for i, c in enumerate(colors):
        for sign in (-1, 1):
            ax_tau.axhline(sign * res.torque_limit[i], color=c if np.ptp(res.torque_limit) else "black",
                           linestyle="--", linewidth=1, label="torque limit" if (i == 0 and sign == 1) else None)
    ax_q.set_ylabel("joint angle [rad]")
    ax_q.plot([], [], color="gray", marker="x", linestyle="none", label="goal")
    ax_q.set_title(f"{res.objective}: T = {res.T:.4f} s, cost = {res.cost:.4g}, max |tau| = {res.max_abs_torque:.3g} N m, "
                   f"{res.status}")
    ax_q.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax_tau.set_ylabel("torque [N m]")
    ax_tau.set_xlabel("time [s]")
    ax_tau.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    for ax in (ax_q, ax_tau):
        ax.grid(True, alpha=0.3)
    path = Path(path)
    fig.savefig(path, dpi=110)
    return path
