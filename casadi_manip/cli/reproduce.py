"""``casadi-manip reproduce``: every simulation of Section 4, figures, metrics, report."""

from __future__ import annotations

from .args import check_out, positive_float

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    from ..paper import EQ61_REPAIRS
    from ..paper.variants import variant_names
    from ..studies.scenarios import EQ61_DEFAULT

    r = sub.add_parser(
        "reproduce", help="run every simulation of Section 4; figures, metrics.json, report.md"
    )
    r.add_argument(
        "--out",
        default="results",
        help="output folder, replaced as a whole when the run succeeds (what it held is gone)",
    )
    r.add_argument(
        "--model", default="consistent", choices=variant_names(), help="model variant of the paper's robot"
    )
    r.add_argument(
        "--eq61",
        default=EQ61_DEFAULT,
        choices=list(EQ61_REPAIRS),
        help="reading of Eq. 61 (docs/paper-errata.md)",
    )
    r.add_argument("--dt", type=positive_float("--dt"), default=1e-3, help="output step [s]")
    r.add_argument("--no-sweep", action="store_true", help="skip the gain sweep")
    r.set_defaults(func=run)


def run(args) -> int:
    from ..studies.reproduce import reproduce

    check_out(args)
    reproduce(args.out, args.model, eq61=args.eq61, dt=args.dt, sweep=not args.no_sweep)
    return 0
