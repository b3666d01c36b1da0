"""``casadi-manip montecarlo``: the firing-recoil Monte Carlo of the controllers under model error."""

from __future__ import annotations

from .args import (
    add_gains_option,
    check_out,
    finite_float,
    fraction,
    joint_vector,
    load_model,
    nonnegative_int,
    positive_int,
    read_gains,
    robot_parent,
    vector,
)
from .table import format_table

__all__ = ["MAX_RUNS", "add_parser", "run"]

#: The most draws one command takes (the memory does not grow with them, the time does:
#: the progress bar shows the time left, measured as the runs go).
MAX_RUNS = 10**9


def add_parser(sub) -> None:
    m = sub.add_parser(
        "montecarlo",
        parents=[robot_parent()],
        help="firing-recoil Monte Carlo of the controllers under model error (any rigid-body robot: "
        "the paper's, or --robot FILE.urdf --tool LINK with the barrel along the tool's z axis)",
    )
    m.add_argument(
        "--runs",
        type=positive_int("--runs", MAX_RUNS),
        default=1000,
        help="number of draws, each run with every controller",
    )
    m.add_argument(
        "--seed", type=nonnegative_int("--seed"), default=0, help="random seed: same seed, same numbers"
    )
    m.add_argument(
        "--out",
        default="montecarlo",
        help="output folder, replaced as a whole when the run succeeds (what it held is gone)",
    )
    m.add_argument(
        "--initial-guess",
        type=finite_float("--initial-guess"),
        default=0.0,
        help="constant wrench guess and F_hat(0) on every component (Eq. 66 uses 2.25)",
    )
    m.add_argument(
        "--uncertainty",
        type=fraction("--uncertainty"),
        default=0.2,
        help="half-width u of the plant's two scale factors per body, U(1-u, 1+u): one for the whole "
        "body (mass and inertia), one more for its rotational inertia (0.2: +-20%%)",
    )
    m.add_argument(
        "--aim",
        nargs="+",
        type=vector("--aim"),
        metavar="Q",
        help="the joint angles held (one per joint; default: the paper's aim, or robot.q_home for a "
        "--robot: the middle of the joint limits, or a nearby configuration where the tool Jacobian "
        "keeps its rank if it loses it there)",
    )
    m.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run the runs on a Dask cluster: the address of its scheduler (tcp://host:8786), or "
        "'local' for a local cluster of --workers processes (needs the 'dask' extra: pip install "
        "'casadi-manip[dask]'); default: in this process, over all cores. Same seed, same summary",
    )
    m.add_argument(
        "--workers",
        type=positive_int("--workers"),
        metavar="N",
        help="worker processes of --scheduler local (default: the CPU count)",
    )
    add_gains_option(m, "the Monte Carlo's laws")
    m.set_defaults(func=run)


def run(args) -> int:
    from ..control import make_controller
    from ..model.wheeled import WheeledRobot
    from ..studies.montecarlo import run_study
    from ..studies.montecarlo.study import MC_CONTROLLERS

    check_out(args, args.gains)
    if args.gains is not None and getattr(args, "base", None) is not None:
        raise ValueError("--gains: the whole-body law of a wheeled --base takes its default gains here")
    gains = None if args.gains is None else read_gains(args.gains, MC_CONTROLLERS)
    robot = load_model(args)  # run_study checks the rest (memory, scheduler) before compiling
    for name, given in (gains or {}).items():  # the shapes, by each law's own checks, before any work
        try:
            make_controller(name, robot, **given)
        except ValueError as exc:
            raise ValueError(f"--gains {args.gains}: [{name}] {exc}") from None
    n_q = robot.n_q if isinstance(robot, WheeledRobot) else robot.n_dof
    q_aim = None if args.aim is None else joint_vector(args.aim, n_q, "--aim")
    summary = run_study(
        args.out,
        args.runs,
        args.seed,
        robot=robot,
        initial_guess=args.initial_guess,
        uncertainty=args.uncertainty,
        q_aim=q_aim,
        scheduler=args.scheduler,
        workers=args.workers,
        progress=True,
        gains={name: given for name, given in (gains or {}).items() if given},
    )
    rows = [
        (
            name,
            f"{s['ee_error_mm_p95']:.4g}",
            f"{s['pointing_error_mrad_p95']:.4g}",
            f"{s['settling_time_s_p95']:.3g}",
        )
        for name, s in summary["controllers"].items()
    ]
    print(format_table(["controller", "ee p95 [mm]", "pointing p95 [mrad]", "settling p95 [s]"], rows))
    print(f"wrote {args.out}/ (summary.json, report.md, histograms, box plots)")
    return 0
