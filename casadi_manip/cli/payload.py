"""``casadi-manip payload``: the parameter-adaptive laws against the wrench-only laws and
computed torque under a wrong or changing payload (scenarios and a Monte Carlo)."""

from __future__ import annotations

import sys

from .args import load_robot, robot_parent

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    m = sub.add_parser("payload", parents=[robot_parent()],
                       help="payload mass wrong by +-50 %% or changing during the run: the "
                            "parameter-adaptive laws (slotine_li_parameters, composite, combined) against "
                            "slotine_li, adaptive and feedback_linearization, with a Monte Carlo over the "
                            "payload error")
    m.add_argument("--out", default="payload", help="output folder (default payload/)")
    m.add_argument("--runs", type=int, default=300, help="Monte Carlo draws, each run with every controller "
                   "(default 300)")
    m.add_argument("--seed", type=int, default=0, help="random seed of the Monte Carlo (default 0)")
    m.add_argument("--payload-mass", type=float, metavar="KG",
                   help="a point payload of KG kg at the tool point, added to the nominal model (a --robot "
                        "only); default: the payload is the robot's last body itself")
    m.add_argument("--t-final", type=float, default=4.0, help="length of each run [s] (default 4)")
    m.add_argument("--t-switch", type=float, default=2.0,
                   help="when the part is picked up in the picked_up scenario [s] (default 2)")
    m.add_argument("--dt", type=float, default=1e-3,
                   help="fixed RK4 step, the control period [s] (default 1e-3)")
    m.set_defaults(func=run)


def _stderr(msg: str) -> None:
    sys.stderr.write(msg)
    sys.stderr.flush()


def run(args) -> int:
    from ..studies.payload import run_study

    if args.runs < 1:
        raise ValueError(f"--runs must be a positive integer, got {args.runs}")
    if args.seed < 0:
        raise ValueError(f"--seed must be a non-negative integer, got {args.seed}")
    robot = load_robot(args)
    summary = run_study(args.out, args.runs, args.seed, progress=_stderr, robot=robot,
                        payload_mass=args.payload_mass, t_final=args.t_final, t_switch=args.t_switch,
                        dt=args.dt)
    print(f"{'controller':24s} {'tool RMS p95 [mm]':>18s} {'tool max p95 [mm]':>18s}")
    for name, s in summary["monte_carlo"]["controllers"].items():
        print(f"{name:24s} {s['tool_rms_mm_p95']:18.4g} {s['tool_max_mm_p95']:18.4g}")
    print(f"wrote {args.out}/ (report.md, summary.json, figures)")
    return 0
