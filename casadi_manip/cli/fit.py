"""``casadi-manip fit-operating-point``: recover the unprinted operating point of Eq. 39."""

from __future__ import annotations

import json

import numpy as np

from .args import positive_int

__all__ = ["MAX_STARTS", "add_parser", "run"]

#: The most starting points per reading (each is one IPOPT solve, about 0.1 s).
MAX_STARTS = 10_000


def add_parser(sub) -> None:
    f = sub.add_parser("fit-operating-point", help="recover the unprinted operating point of Eq. 39 (paper only)")
    f.add_argument("--starts", type=positive_int("--starts", MAX_STARTS), default=8,
                   help="starting points per reading")
    f.add_argument("--json", action="store_true", help="print JSON instead of text")
    f.set_defaults(func=run)


def run(args) -> int:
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
