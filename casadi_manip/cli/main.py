"""The ``casadi-manip`` command line: argument parsing only; every command calls the library."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from .args import _floats

__all__ = ["main"]


def _matrix_text(M: np.ndarray) -> str:
    M = np.where(np.abs(M) < 5e-5, 0.0, M)  # no "-0.0000"
    return "\n".join("  " + " ".join(f"{v:10.4f}" for v in row) for row in M)


def _robot(args):
    from ..model.paper import MobileManipulator
    from ..model.parameters import Parameters

    params = Parameters.from_toml(args.params) if args.params else Parameters()
    return MobileManipulator(args.model, params)


def cmd_controllability(args) -> int:
    from ..analysis import controllability, linearize
    from ..model.paper import interleave

    robot = _robot(args)
    x0 = interleave(np.asarray(args.q0), np.asarray(args.qd0))
    A, B = linearize(robot, x0, args.u0)
    rep = controllability(A, B, tol=args.tol)
    if args.json:
        print(json.dumps({"model": robot.model, "q0": args.q0, "qd0": args.qd0, "u0": args.u0,
                          "A": A.tolist(), "B": B.tolist(), **rep.as_dict()}, indent=2))
        return 0
    print(f"model {robot.model}: linearization at q0 = {args.q0}, qd0 = {args.qd0}, u0 = {args.u0}")
    print("state x = (th0, th0d, th1, th1d, th2, th2d, th3, th3d)  (Eq. 37)")
    print("A =")
    print(_matrix_text(A))
    print("B =")
    print(_matrix_text(B))
    rows, cols = rep.matrix.shape
    print(f"rank of the controllability matrix [B AB ... A^{rows - 1} B] ({rows}x{cols}, Eq. 41): "
          f"{rep.rank} of {rep.n_states} (tolerance {rep.tol:.3g})")
    print("singular values: " + " ".join(f"{s:.6g}" for s in rep.singular_values))
    print(f"condition number: {rep.condition_number:.6g}")
    print("controllable" if rep.controllable else "NOT controllable")
    return 0


def cmd_fit(args) -> int:
    from ..analysis import search_readings

    results = search_readings(n_starts=args.starts)
    if args.json:
        print(json.dumps([{"reading": r.label(), **f.as_dict()} for r, f in results], indent=2))
        return 0
    print("Eq. 39 operating-point fit: least squares (IPOPT) on all 64 printed entries of A,")
    print(f"{args.starts} starts per reading, theta0 = 0 (cyclic), qd0 = 0; B checked on its legible entries.")
    print(f"{'reading of Eqs. 22-31':70s} {'max|dA|':>9s} {'max|dB|':>9s}  q0 (th1, th2, th3)      u0")
    for reading, f in results:
        print(f"{reading.label():70s} {f.max_abs_error_A:9.2e} {f.max_abs_error_B:9.2e}  "
              f"{np.array2string(f.q0[1:], precision=4)} {np.array2string(f.u0, precision=4)}")
    best_reading, best = results[0]
    print(f"\nbest: {best_reading.label()} (model 'eq39' is this reading)")
    print(f"  operating point q0 = {np.round(best.q0, 4).tolist()}, qd0 = {best.qd0.tolist()}, "
          f"u0 = {(np.round(best.u0, 4) + 0.0).tolist()}")
    print(f"  max |A - A_printed| = {best.max_abs_error_A:.2e} (printed to 4 decimals: 5e-05 is exact), "
          f"max |B - B_printed| = {best.max_abs_error_B:.2e}")
    return 0


def cmd_reproduce(args) -> int:
    from ..studies.reproduce import reproduce

    reproduce(args.out, args.model, eq61=args.eq61, dt=args.dt, sweep=not args.no_sweep)
    return 0


def cmd_codegen(args) -> int:
    from ..codegen.bundle import write_bundle

    bundle = write_bundle(args.out, args.model, args.controller, dt=args.dt)
    print(f"wrote {bundle.folder}/: casadi_manip_bundle.c/.h, example.c, check_noalloc.c, Makefile, "
          "CMakeLists.txt, README.md, work_sizes.json")
    print(f"model {bundle.model}, controller {bundle.controller}, fixed step {bundle.dt:g} s, "
          f"{bundle.n_steps} steps; build with: make -C {bundle.folder} && {bundle.folder}/example")
    print("work arrays (sz_arg sz_res sz_iw sz_w):")
    for name, w in bundle.work.items():
        print(f"  {name:22s} {w['sz_arg']:4d} {w['sz_res']:4d} {w['sz_iw']:4d} {w['sz_w']:6d}")
    return 0


def cmd_montecarlo(args) -> int:
    from ..studies.montecarlo import run_study

    if args.runs < 1:
        raise ValueError(f"--runs must be a positive integer, got {args.runs}")
    summary = run_study(args.out, args.runs, args.seed, initial_guess=args.initial_guess,
                        uncertainty=args.uncertainty)
    print(f"{'controller':20s} {'ee p95 [mm]':>12s} {'pointing p95 [mrad]':>20s} {'settling p95 [s]':>17s}")
    for name, s in summary["controllers"].items():
        print(f"{name:20s} {s['ee_error_mm_p95']:12.4g} {s['pointing_error_mrad_p95']:20.4g} "
              f"{s['settling_time_s_p95']:17.3g}")
    print(f"wrote {args.out}/ (summary.json, report.md, histograms, box plots)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from .. import EQ39_OPERATING_POINT
    from ..model.variants import variant_names

    parser = argparse.ArgumentParser(prog="casadi-manip", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    c = sub.add_parser("controllability", help="linearize at an operating point; rank of Eq. 41")
    c.add_argument("--model", default="consistent", choices=variant_names())
    c.add_argument("--params", help="TOML file of Table 2 parameters (default: the paper's)")
    point = {k: list(v) for k, v in EQ39_OPERATING_POINT.items()}
    c.add_argument("--q0", type=_floats(4, "--q0"), default=point["q0"],
                   help="joint angles [rad] (default: the recovered Eq. 39 point 0 0.45 0.45 0.45)")
    c.add_argument("--qd0", type=_floats(4, "--qd0"), default=point["qd0"], help="joint rates [rad/s]")
    c.add_argument("--u0", type=_floats(4, "--u0"), default=point["u0"], help="torques [N m]")
    c.add_argument("--tol", type=float, default=None, help="rank tolerance (default sigma_max*n*eps)")
    c.add_argument("--json", action="store_true", help="print JSON instead of text")
    c.set_defaults(func=cmd_controllability)
    f = sub.add_parser("fit-operating-point", help="recover the unprinted operating point of Eq. 39")
    f.add_argument("--starts", type=int, default=8, help="starting points per reading")
    f.add_argument("--json", action="store_true", help="print JSON instead of text")
    f.set_defaults(func=cmd_fit)
    r = sub.add_parser("reproduce", help="run every simulation of Section 4; figures, metrics.json, report.md")
    r.add_argument("--out", default="results", help="output folder (default results/)")
    r.add_argument("--model", default="consistent", choices=variant_names())
    r.add_argument("--eq61", default="offset", choices=["offset", "printed", "eq60_shape"],
                   help="reading of Eq. 61 (docs/paper-errata.md)")
    r.add_argument("--dt", type=float, default=1e-3, help="output step [s]")
    r.add_argument("--no-sweep", action="store_true", help="skip the gain sweep")
    r.set_defaults(func=cmd_reproduce)
    g = sub.add_parser("codegen", help="write a self-contained C bundle: model, controller, closed-loop step")
    g.add_argument("--out", required=True, help="output folder")
    g.add_argument("--model", default="consistent", choices=variant_names())
    g.add_argument("--controller", default="adaptive",
                   choices=["feedforward", "feedback_linearization", "impedance", "adaptive"])
    g.add_argument("--dt", type=float, default=1e-3, help="fixed step of the example [s]")
    g.set_defaults(func=cmd_codegen)
    m = sub.add_parser("montecarlo", help="firing-recoil Monte Carlo of the controllers under model error")
    m.add_argument("--runs", type=int, default=1000, help="number of draws (each run with every controller)")
    m.add_argument("--seed", type=int, default=0, help="random seed (same seed, same numbers)")
    m.add_argument("--out", default="montecarlo", help="output folder (default montecarlo/)")
    m.add_argument("--initial-guess", type=float, default=0.0,
                   help="constant wrench guess and F_hat(0) on every component (Eq. 66: 2.25)")
    m.add_argument("--uncertainty", type=float, default=0.2, help="relative mass and inertia error (0.2: +-20%%)")
    m.set_defaults(func=cmd_montecarlo)
    from .optimize import add_parser as add_optimize_parser

    add_optimize_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ValueError as exc:
        print(f"casadi-manip: error: {exc}", file=sys.stderr)
        return 2


