"""``casadi-manip payload``: the parameter-adaptive laws against the wrench-only laws and
computed torque under a wrong or changing payload (scenarios and a Monte Carlo)."""

from __future__ import annotations

from .args import (
    add_gains_option,
    check_out,
    load_model,
    nonnegative_int,
    positive_float,
    positive_int,
    read_gains,
    robot_parent,
)
from .table import format_table

__all__ = ["MAX_RUNS", "add_parser", "run"]

#: The most payload draws one command takes (every run is kept: the memory is checked too).
MAX_RUNS = 10**7


def add_parser(sub) -> None:
    m = sub.add_parser(
        "payload",
        parents=[robot_parent()],
        help="payload mass wrong by +-50 %% or changing during the run: the "
        "parameter-adaptive laws (slotine_li_parameters, composite, combined) against "
        "slotine_li, adaptive and feedback_linearization, with a Monte Carlo over the "
        "payload error",
    )
    m.add_argument(
        "--out",
        default="payload",
        help="output folder, replaced as a whole when the run succeeds (what it held is gone)",
    )
    m.add_argument(
        "--runs",
        type=positive_int("--runs", MAX_RUNS),
        default=300,
        help="Monte Carlo draws, each run with every controller",
    )
    m.add_argument("--seed", type=nonnegative_int("--seed"), default=0, help="random seed of the Monte Carlo")
    m.add_argument(
        "--payload-mass",
        type=positive_float("--payload-mass"),
        metavar="KG",
        help="a point payload of KG kg at the tool point, added to the nominal model (a --robot "
        "only); default: the payload is the robot's last body itself",
    )
    m.add_argument("--t-final", type=positive_float("--t-final"), default=4.0, help="length of each run [s]")
    m.add_argument(
        "--t-switch",
        type=positive_float("--t-switch"),
        default=2.0,
        help="when the part is picked up in the picked_up scenario [s]",
    )
    m.add_argument(
        "--dt", type=positive_float("--dt"), default=1e-3, help="fixed RK4 step, the control period [s]"
    )
    add_gains_option(m, "the study's laws")
    m.set_defaults(func=run)


def run(args) -> int:
    from ..control import make_controller
    from ..studies.payload import PAYLOAD_CONTROLLERS, run_study

    check_out(args, args.gains)
    gains = None if args.gains is None else read_gains(args.gains, PAYLOAD_CONTROLLERS)
    robot = load_model(args)
    if hasattr(robot, "reduced"):  # a wheeled base: the laws act on the wheel and arm coordinates
        robot = robot.reduced
    for name, given in (gains or {}).items():  # the shapes, by each law's own checks, before any work
        try:
            make_controller(name, robot, **given)
        except ValueError as exc:
            raise ValueError(f"--gains {args.gains}: [{name}] {exc}") from None
    summary = run_study(
        args.out,
        args.runs,
        args.seed,
        progress=True,
        robot=robot,
        payload_mass=args.payload_mass,
        t_final=args.t_final,
        t_switch=args.t_switch,
        dt=args.dt,
        gains={name: given for name, given in (gains or {}).items() if given},
    )
    rows = [
        (name, f"{s['tool_rms_mm_p95']:.4g}", f"{s['tool_max_mm_p95']:.4g}")
        for name, s in summary["monte_carlo"]["controllers"].items()
    ]
    print(format_table(["controller", "tool RMS p95 [mm]", "tool max p95 [mm]"], rows))
    print(f"wrote {args.out}/ (report.md, summary.json, figures)")
    return 0
