"""The ``casadi-manip`` command line: argument parsing only; every command calls the library.

Each command is a module of this package with ``add_parser(subparsers)`` and ``run(args)``;
the robot options come from one parent parser (:func:`casadi_manip.cli.args.robot_parent`),
the argument types and the ``--out`` check from :mod:`casadi_manip.cli.args`.

Errors take one path, :func:`main`:

* a bad option value or usage: argparse's message (``casadi-manip <command>: error:
  argument --dt: ...``), status 2;
* ``ValueError`` (bad input found by the library, a ``NumericalError``, no C compiler):
  ``casadi-manip: error: <message>``, status 2;
* ``OSError`` (a full disk, a permission refused): ``casadi-manip: error: <file>: <reason>``,
  status 2;
* a :class:`~casadi_manip._checks.RunError` (a solver that failed, ``SolverError``; a Dask
  cluster lost mid-run): ``casadi-manip: error: <message>``, status 1, nothing written;
* Ctrl-C (SIGINT): ``casadi-manip: interrupted``, status 130; an output folder is then
  left as it was (:func:`casadi_manip._output.output_folder`);
* a closed standard output (``casadi-manip ... | head``): silent, status 141.

Warnings (an inertia that is not physical, a step near a singularity) print as one line,
``casadi-manip: warning: <message>``, and the command goes on.

Any other exception is a bug and is deliberately not caught: it shows its traceback.
"""

from __future__ import annotations

import os
import sys
import warnings

from .._checks import RunError
from . import codegen, controllability, fit, identify, montecarlo, optimize, payload, reproduce
from .args import Parser

__all__ = ["EXIT_ERROR", "EXIT_FAILED", "EXIT_INTERRUPTED", "PROG", "build_parser", "error", "main"]

COMMANDS = (reproduce, controllability, fit, identify, codegen, montecarlo, payload, optimize)

PROG = "casadi-manip"
#: Exit status of a usage or input error (argparse's), and of Ctrl-C (128 + SIGINT).
EXIT_ERROR, EXIT_INTERRUPTED = 2, 130
#: Exit status of a run that did not succeed although its input was valid (a RunError).
EXIT_FAILED = 1
_EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, what a shell reports for a pipe closed early

DESCRIPTION = (
    "casadi-manip: model, analyse, control and deploy mobile manipulators with CasADi -- the paper's "
    "rail-guided robot or your own URDF (--robot)."
)


def build_parser() -> Parser:
    from .. import __version__

    parser = Parser(prog=PROG, description=DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for command in COMMANDS:
        command.add_parser(sub)
    return parser


def error(message: str, status: int = EXIT_ERROR) -> int:
    """Print ``casadi-manip: error: <message>`` (one line per line of ``message``) on
    stderr and return ``status``."""
    print(f"{PROG}: error: {message}", file=sys.stderr)
    return status


def _os_error(exc: OSError) -> str:
    reason = exc.strerror or str(exc)
    names = [os.fspath(f) for f in (exc.filename, exc.filename2) if f is not None]
    return f"{' -> '.join(map(str, names))}: {reason}" if names else reason


def _caused_by_interrupt(exc: BaseException) -> bool:
    """Whether ``exc`` was caused, directly or through its chain, by a KeyboardInterrupt."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def _silence_stdout() -> None:
    """After a broken pipe: send the rest of stdout nowhere (no second error at exit)."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # stdout is not a file (captured)
        pass


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning as one line of the command line's own: ``casadi-manip: warning: <message>``
    (not Python's ``file:line: Category: message``)."""
    print(f"{PROG}: warning: {message}", file=sys.stderr if file is None else file)


def main(argv: list[str] | None = None) -> int:
    """Run the command line on ``argv`` (default ``sys.argv[1:]``) and return the exit
    status (see the module docstring).  A usage error is returned as status 2 after
    argparse's message; ``--help`` and ``--version`` exit through ``SystemExit(0)`` as
    argparse does.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after the program's name; default ``sys.argv[1:]``.
    """
    with warnings.catch_warnings():
        warnings.showwarning = _show_warning
        return _main(argv)


def _main(argv: list[str] | None) -> int:
    try:
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # argparse printed its message
            if exc.code in (0, None):
                raise
            return exc.code if isinstance(exc.code, int) else EXIT_ERROR
        return args.func(args)
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        _silence_stdout()
        return _EXIT_BROKEN_PIPE
    except ValueError as exc:
        return error(str(exc))
    except OSError as exc:
        return error(_os_error(exc))
    except RunError as exc:
        return error(str(exc), EXIT_FAILED)
    except SystemError as exc:
        # Ctrl-C that lands inside a C extension's callback (a CasADi DM converted to numpy)
        # comes back as "returned a result with an exception set", caused by the interrupt.
        if not _caused_by_interrupt(exc):
            raise
        print(f"{PROG}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
