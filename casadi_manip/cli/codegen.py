"""``casadi-manip codegen``: a self-contained C bundle of the model, a controller and the closed loop."""

from __future__ import annotations

from .args import add_gains_option, check_out, load_robot, positive_float, read_gains, robot_parent
from .table import format_table

__all__ = ["add_parser", "run"]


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
    g.add_argument("--controller", default="adaptive", choices=list(CONTROLLERS), help="control law")
    g.add_argument(
        "--dt",
        type=positive_float("--dt"),
        default=1e-3,
        help="fixed step of the example and period of control_loop.c [s]; its 1 s run takes 1/dt "
        "steps, and the memory to generate them is checked first; a step at which the example's "
        "closed loop is unstable is refused, with the gains scaled to be stable at it",
    )
    add_gains_option(g, "the --controller")
    g.set_defaults(func=run)


def run(args) -> int:
    from ..codegen.bundle import write_bundle
    from ..codegen.encode import printable, shell_word
    from ..control import make_controller
    from ..paper import bundle_scenario, is_paper_robot

    check_out(args, args.gains)
    gains = None if args.gains is None else read_gains(args.gains, [args.controller])[args.controller]
    robot = load_robot(args)
    controller = args.controller
    if gains is not None:  # the shapes, by the law's own checks, before any work
        try:
            controller = make_controller(args.controller, robot, **gains)
        except ValueError as exc:
            raise ValueError(f"--gains {args.gains}: {exc}") from None
    # The paper's robot runs Section 4's last scenario; any other robot the bundle's default.
    scenario = bundle_scenario(args.controller) if is_paper_robot(robot) else {}
    bundle = write_bundle(args.out, robot, controller, dt=args.dt, **scenario)
    folder = bundle.folder
    print(
        f"wrote {printable(folder)}/: casadi_manip_bundle.c/.h, example.c, check_noalloc.c, timing.c, "
        "control_loop.c, Makefile, CMakeLists.txt, README.md, work_sizes.json, gains.toml"
    )
    # The model's name comes from the URDF: shown printable; the command line is quoted for a shell.
    print(
        f"model {printable(bundle.model)}, controller {bundle.controller}, fixed step {bundle.dt:g} s, "
        f"{bundle.n_steps} steps; build with: make -C {shell_word(folder)} && {shell_word(folder / 'example')}"
    )
    if robot.n_tools > 1:  # names from the URDF: shown printable
        tools = ", ".join(printable(name) for name in robot.tool_names)
        print(f"tools {tools}: the wrenches F and F_hat stack 6 entries per tool, in this order")
    print("work arrays (the *_SZ_* macros of casadi_manip_bundle.h, in entries):")
    rows = [
        (name, *(str(w[k]) for k in ("sz_arg", "sz_res", "sz_iw", "sz_w"))) for name, w in bundle.work.items()
    ]
    print(format_table(["function", "sz_arg", "sz_res", "sz_iw", "sz_w"], rows, indent="  "))
    return 0
