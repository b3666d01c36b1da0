"""``casadi-manip fit-operating-point``: recover the unprinted operating point of Eq. 39."""

from __future__ import annotations

import json

import numpy as np

from .args import positive_int
from .table import format_table

__all__ = ["MAX_STARTS", "add_parser", "run"]

#: The most starting points per reading (each is one IPOPT solve, about 0.1 s).
MAX_STARTS = 10_000


def add_parser(sub) -> None:
    f = sub.add_parser(
        "fit-operating-point", help="recover the unprinted operating point of Eq. 39 (paper only)"
    )
    f.add_argument(
        "--starts", type=positive_int("--starts", MAX_STARTS), default=8, help="starting points per reading"
    )
    f.add_argument("--json", action="store_true", help="print JSON instead of text")
    f.set_defaults(func=run)


def run(args) -> int:
    from ..paper import search_readings

    results = search_readings(n_starts=args.starts, progress=True)
    if args.json:
        print(json.dumps([{"reading": r.label(), **f.as_dict()} for r, f in results], indent=2))
        return 0
    print("Eq. 39 operating-point fit: least squares (IPOPT) on all 64 printed entries of A,")
    print(
        f"{args.starts} starts per reading, theta0 = 0 (cyclic), qd0 = 0; B checked on its legible entries."
    )
    rows = [
        (
            reading.label(),
            f"{f.max_abs_error_A:.2e}",
            f"{f.max_abs_error_B:.2e}",
            *_numbers(f.q0[1:]),
            *_numbers(f.u0),
        )
        for reading, f in results
    ]
    header = [
        "reading of Eqs. 22-31",
        "max|dA|",
        "max|dB|",
        *(f"q0 th{i}" for i in (1, 2, 3)),
        *(f"u0 th{i}" for i in range(4)),
    ]
    print(format_table(header, rows))
    best_reading, best = results[0]
    print(f"\nbest: {best_reading.label()} (model 'eq39' is this reading)")
    print(
        f"  operating point q0 = {np.round(best.q0, 4).tolist()}, qd0 = {best.qd0.tolist()}, "
        f"u0 = {(np.round(best.u0, 4) + 0.0).tolist()}"
    )
    print(
        f"  max |A - A_printed| = {best.max_abs_error_A:.2e} (printed to 4 decimals: 5e-05 is exact), "
        f"max |B - B_printed| = {best.max_abs_error_B:.2e}"
    )
    return 0


def _numbers(values) -> list[str]:
    """Each entry to 4 decimals, without ``-0.0000``."""
    return [f"{v + 0.0:.4f}" for v in np.round(values, 4)]
