"""``casadi-manip codegen``: a self-contained C bundle of the model, a controller and the closed loop.

With a wheeled ``--base`` the bundle is the whole-body law's
(:func:`~casadi_manip.codegen.wheeled_bundle.write_wheeled_bundle`): the joint-space
``--controller`` and its ``--gains`` are refused, ``--bandwidth`` sets the law's bandwidth.
"""

from __future__ import annotations

from .args import (
    add_gains_option,
    check_out,
    load_model,
    load_robot,
    positive_float,
    read_gains,
    robot_parent,
)
from .table import format_table

__all__ = ["add_parser", "run"]

#: The joint-space controller of a bundle when ``--controller`` is not given.
DEFAULT_CONTROLLER = "adaptive"


def add_parser(sub) -> None:
    from ..control import CONTROLLERS

    g = sub.add_parser(
        "codegen",
        parents=[robot_parent()],
        help="write a self-contained C bundle: model, controller, closed-loop step",
    )
    g.add_argument(
        "--out",
        required=True,
        help="output folder, replaced as a whole when the bundle is complete (what it held is gone)",
    )
    g.add_argument(
        "--controller",
        choices=list(CONTROLLERS),
        help=f"joint-space control law (default: {DEFAULT_CONTROLLER}); not with --base, whose bundle runs "
        "the whole-body law",
    )
    g.add_argument(
        "--dt",
        type=positive_float("--dt"),
        default=1e-3,
        help="fixed step of the example and period of control_loop.c [s]; its 1 s run (2 s with --base) "
        "takes 1/dt steps, and the memory to generate them is checked first; a step at which the example's "
        "closed loop is unstable is refused (without --base, with the gains scaled to be stable at it)",
    )
    add_gains_option(g, "the --controller (not with --base)")
    g.add_argument(
        "--bandwidth",
        metavar="W",
        type=positive_float("--bandwidth"),
        help="with --base: the whole-body law's bandwidth [rad/s], the tool's error obeying "
        "e'' + 2 w e' + w^2 e = 0 (default: 10)",
    )
    g.set_defaults(func=run)


def run(args) -> int:
    from ..codegen.bundle import write_bundle
    from ..codegen.encode import printable
    from ..control import make_controller
    from ..paper import bundle_scenario, is_paper_robot

    check_out(args, args.gains)
    if getattr(args, "base", None) is not None:
        return _run_wheeled(args)
    if args.bandwidth is not None:
        raise ValueError(
            "--bandwidth is the whole-body law's, for a wheeled --base; a joint-space --controller takes --gains"
        )
    name = args.controller or DEFAULT_CONTROLLER
    gains = None if args.gains is None else read_gains(args.gains, [name])[name]
    robot = load_robot(args)
    controller = name
    if gains is not None:  # the shapes, by the law's own checks, before any work
        try:
            controller = make_controller(name, robot, **gains)
        except ValueError as exc:
            raise ValueError(f"--gains {args.gains}: {exc}") from None
    # The paper's robot runs Section 4's last scenario; any other robot the bundle's default.
    scenario = bundle_scenario(name) if is_paper_robot(robot) else {}
    bundle = write_bundle(args.out, robot, controller, dt=args.dt, **scenario)
    _report(bundle, "gains.toml", f"controller {bundle.controller}")
    if robot.n_tools > 1:  # names from the URDF: shown printable
        tools = ", ".join(printable(name) for name in robot.tool_names)
        print(f"tools {tools}: the wrenches F and F_hat stack 6 entries per tool, in this order")
    _work_table(bundle)
    return 0


def _run_wheeled(args) -> int:
    """The whole-body bundle of a wheeled ``--base``: the joint-space options refused first."""
    from ..codegen.wheeled_bundle import DEFAULT_T_FINAL, write_wheeled_bundle
    from ..control.whole_body import whole_body_tracking

    refused = [
        option for option, value in (("--controller", args.controller), ("--gains", args.gains)) if value
    ]
    if refused:
        raise ValueError(
            f"{' and '.join(refused)}: with --base the bundle runs the whole-body law (whole_body_tracking), "
            "which takes no joint-space controller or its gains; its gain on the command line is --bandwidth"
        )
    model = load_model(args)
    law = whole_body_tracking(model, **({} if args.bandwidth is None else {"bandwidth": args.bandwidth}))
    # The example's run: DEFAULT_T_FINAL, rounded to a whole number of periods.
    t_final = args.dt * max(1, round(DEFAULT_T_FINAL / args.dt))
    bundle = write_wheeled_bundle(law, args.out, dt=args.dt, t_final=t_final)
    _report(bundle, "", f"whole-body law (bandwidth {law.bandwidth:g} rad/s) on {args.base}")
    print(
        f"state (q, nu), not interleaved: {model.n_q} joint positions, then {model.n_nu} pseudo-velocities; "
        f"{model.n_act} torques"
    )
    _work_table(bundle)
    return 0


def _report(bundle, extra: str, what: str) -> None:
    """The files written and how to build them (the folder and the model's name shown printable,
    the command line quoted for a shell)."""
    from ..codegen.encode import printable, shell_word

    folder = bundle.folder
    files = "casadi_manip_bundle.c/.h, example.c, check_noalloc.c, timing.c, control_loop.c, Makefile, "
    files += "CMakeLists.txt, README.md, work_sizes.json" + (f", {extra}" if extra else "")
    print(f"wrote {printable(folder)}/: {files}")
    print(
        f"model {printable(bundle.model)}, {what}, fixed step {bundle.dt:g} s, {bundle.n_steps} steps; "
        f"build with: make -C {shell_word(folder)} && {shell_word(folder / 'example')}"
    )


def _work_table(bundle) -> None:
    print("work arrays (the *_SZ_* macros of casadi_manip_bundle.h, in entries):")
    rows = [
        (name, *(str(w[k]) for k in ("sz_arg", "sz_res", "sz_iw", "sz_w"))) for name, w in bundle.work.items()
    ]
    print(format_table(["function", "sz_arg", "sz_res", "sz_iw", "sz_w"], rows, indent="  "))
