"""The ``casadi-manip`` command line: argument parsing only; every command calls the library.

Each command is a module of this package with ``add_parser(subparsers)`` and ``run(args)``;
the robot options come from one parent parser (:func:`casadi_manip.cli.args.robot_parent`).
"""

from __future__ import annotations

import argparse
import sys

from . import codegen, controllability, fit, identify, montecarlo, optimize, payload, reproduce

__all__ = ["build_parser", "main"]

COMMANDS = (reproduce, controllability, fit, identify, codegen, montecarlo, payload, optimize)

DESCRIPTION = ("casadi-manip: model, analyse, control and deploy mobile manipulators with CasADi -- the paper's "
               "rail-guided robot or your own URDF (--robot).")


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = argparse.ArgumentParser(prog="casadi-manip", description=DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"casadi-manip {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ValueError as exc:
        print(f"casadi-manip: error: {exc}", file=sys.stderr)
        return 2
