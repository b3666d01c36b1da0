"""What every command shares: the robot options (``--robot``/``--tool`` or ``--model``,
``--params``), the argument types, the output-folder check and the help format.

Argument types (``type=`` of ``add_argument``) check a value when argparse reads it and
refuse it with a message naming the option, so a bad value never reaches the library:
argparse then prints ``casadi-manip <command>: error: argument --dt: --dt must be
positive and finite, got 'nan'`` and exits with status 2.

* reals: :func:`real` (any range), :func:`finite_float`, :func:`positive_float`,
  :func:`nonnegative_float`, :func:`fraction` (``[0, 1)``), :func:`probability` (``[0, 1]``);
  ``nan``, ``inf`` and overflowing values (``1e400``) are refused;
* integers: :func:`integer` (any range), :func:`positive_int`, :func:`nonnegative_int`;
  exact (``1e3`` is 1000, ``2.5`` is refused), and bounded by ``maximum`` (default
  :data:`MAX_INT`) before Python builds the number, so ``1e400`` or a 400-digit value gives
  a clean message;
* vectors: :func:`vector` (``nargs="+"``) and :func:`joint_vector`.

:func:`check_out` checks ``--out`` (:func:`casadi_manip._output.check_output_folder`)
first thing in a command that writes, before the robot is loaded.
:class:`HelpFormatter` shows each option's default in ``--help``.
"""

from __future__ import annotations

import argparse
import decimal
from pathlib import Path

import numpy as np

from .._checks import as_float

__all__ = [
    "MAX_INT",
    "HelpFormatter",
    "Parser",
    "_floats",
    "check_out",
    "finite_float",
    "fraction",
    "input_file",
    "integer",
    "joint_vector",
    "load_robot",
    "nonnegative_float",
    "nonnegative_int",
    "positive_float",
    "positive_int",
    "probability",
    "real",
    "robot_parent",
    "vector",
]

#: The largest integer an option takes unless it says otherwise: a C ``int64``.
MAX_INT = 2**63 - 1


# ============================================================= argument types
def _shown(text: str) -> str:
    """``text`` quoted for a message, cut to 40 characters."""
    return repr(text if len(text) <= 40 else f"{text[:37]}...")


def _bound(value: float) -> str:
    return f"{value:g}"


def real(
    option: str,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    what: str | None = None,
):
    """An argument type: a finite real number in the range given (ends open when asked),
    else ``argparse.ArgumentTypeError`` "``option`` must be ``what``, got 'text'"."""
    if what is None:
        lo = "" if low is None else f"{'>' if low_open else '>='} {_bound(low)}"
        hi = "" if high is None else f"{'<' if high_open else '<='} {_bound(high)}"
        what = (
            "a finite number"
            + (f" {lo}" if lo else "")
            + (" and" if lo and hi else "")
            + (f" {hi}" if hi else "")
        )

    def parse(text: str) -> float:
        try:  # the range check of the library's own arguments (_checks.as_float)
            return as_float(float(text), option, low, high, low_open, high_open)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{option} must be {what}, got {_shown(text)}") from None

    return parse


def finite_float(option: str):
    """An argument type: a finite real number."""
    return real(option, what="a finite number")


def positive_float(option: str):
    """An argument type: a positive finite real number."""
    return real(option, low=0.0, low_open=True, what="positive and finite")


def nonnegative_float(option: str):
    """An argument type: a finite real number >= 0."""
    return real(option, low=0.0, what="non-negative and finite")


def fraction(option: str):
    """An argument type: a fraction in ``[0, 1)``."""
    return real(option, low=0.0, high=1.0, high_open=True, what="a fraction in [0, 1)")


def probability(option: str):
    """An argument type: a probability in ``[0, 1]``."""
    return real(option, low=0.0, high=1.0, what="a probability in [0, 1]")


def integer(option: str, minimum: int | None = None, maximum: int = MAX_INT, what: str | None = None):
    """An argument type: an integer in ``[minimum, maximum]``, read exactly (``1e3`` is
    1000; ``2.5``, ``nan`` and ``0x10`` are refused) and compared with the bounds before
    it is built, so a huge value costs nothing; else ``argparse.ArgumentTypeError``
    naming ``option``."""
    if what is None:
        what = "an integer" if minimum is None else f"an integer >= {minimum}"

    def parse(text: str) -> int:
        try:
            d = decimal.Decimal(text.strip())
            integral = d.is_finite() and d == d.to_integral_value()
        except (decimal.InvalidOperation, ValueError):
            integral = False
        if not integral:
            raise argparse.ArgumentTypeError(f"{option} must be {what}, got {_shown(text)}")
        if minimum is not None and d < minimum:
            raise argparse.ArgumentTypeError(f"{option} must be {what}, got {_shown(text)}")
        if d > maximum:
            raise argparse.ArgumentTypeError(f"{option} must be at most {maximum}, got {_shown(text)}")
        return int(d)

    return parse


def positive_int(option: str, maximum: int = MAX_INT):
    """An argument type: an integer in ``[1, maximum]``."""
    return integer(option, 1, maximum, "a positive integer")


def nonnegative_int(option: str, maximum: int = MAX_INT):
    """An argument type: an integer in ``[0, maximum]``."""
    return integer(option, 0, maximum, "a non-negative integer")


def _numbers(text: str, name: str) -> list[float]:
    parts = text.replace(",", " ").split()
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name} must be numbers, got {text!r}") from None
    if not all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(f"{name} must be finite numbers, got {text!r}")
    return values


def _floats(n: int, name: str):
    """An argument type: exactly ``n`` finite numbers, separated by spaces or commas."""

    def parse(text: str) -> list[float]:
        values = _numbers(text, name)
        if len(values) != n:
            raise argparse.ArgumentTypeError(f"{name} must be {n} numbers, got {text!r}")
        return values

    return parse


def vector(name: str):
    """An argument type for ``nargs="+"``: finite numbers, each token may hold several
    separated by commas or spaces (``--q0 0 0.1``, ``--q0 '0 0.1'`` and ``--q0 0,0.1``)."""

    def parse(text: str) -> list[float]:
        return _numbers(text, name)

    return parse


def joint_vector(values, n: int, name: str, default=None) -> np.ndarray:
    """Flatten the tokens of a ``nargs="+"`` vector option and check it has ``n`` entries
    (one per joint); ``None`` gives ``default``."""
    if values is None:
        return np.array(default, dtype=float)
    flat = [v for chunk in values for v in (chunk if isinstance(chunk, list) else [chunk])]
    if len(flat) != n:
        raise ValueError(f"{name} must be {n} numbers (one per joint), got {len(flat)}")
    return np.array(flat, dtype=float)


def input_file(option: str):
    """An argument type: the path of a file to read, not empty (an empty string would
    otherwise read as "not given") and without a NUL character; whether it exists and can
    be read is for the reader to say."""

    def parse(text: str) -> str:
        if not text.strip() or "\0" in text:
            raise argparse.ArgumentTypeError(f"{option} must name a file, got {_shown(text)}")
        return text

    return parse


# ================================================================== the parsers
class HelpFormatter(argparse.HelpFormatter):
    """Appends "(default: X)" to the help of every option that has a default (not None,
    not False), so that ``--help`` states the true default; an option whose default is
    None says in its own words what it then does."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            action.option_strings
            and "%(default)" not in text
            and default is not None
            and default is not False
            and default is not argparse.SUPPRESS
        ):
            text += " (default: %(default)s)"
        return text


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` with :class:`HelpFormatter` (used for every command)."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)


def check_out(args, *inputs, option: str = "--out") -> Path:
    """Check the output folder of a command (``args.out``) before any work: not empty, not
    a file, writable, and not holding what the run reads (``args.robot``, ``args.params``
    and ``inputs``); see :func:`casadi_manip._output.check_output_folder`.  Returns it
    resolved; ``ValueError`` naming ``option``."""
    from .._output import check_output_folder

    reads = (getattr(args, "robot", None), getattr(args, "params", None), *inputs)
    return check_output_folder(getattr(args, option.lstrip("-").replace("-", "_")), option, reads)


def robot_parent() -> argparse.ArgumentParser:
    """The options that choose the robot, shared by every command that takes one."""
    from ..model.robot import MAX_JOINTS
    from ..paper.variants import variant_names

    parent = Parser(add_help=False)
    group = parent.add_argument_group("robot")
    group.add_argument(
        "--robot",
        metavar="FILE.urdf",
        type=input_file("--robot"),
        help="a URDF of your robot (default: the paper's robot)",
    )
    group.add_argument(
        "--tool",
        metavar="LINK",
        type=_name("--tool"),
        help="with --robot: the link where the tool and the wrench sit (default: the last link)",
    )
    group.add_argument(
        "--model",
        default="consistent",
        choices=variant_names(),
        help="the paper's robot: which model variant",
    )
    group.add_argument(
        "--params",
        metavar="FILE.toml",
        type=input_file("--params"),
        help="TOML parameters: Table 2 fields for the paper's robot, or the inertial parameters "
        "named as in robot.parameter_names for --robot; at top level or in a [parameters] "
        "table, not both (default: the robot's own)",
    )
    group.add_argument(
        "--max-joints",
        metavar="N",
        type=positive_int("--max-joints"),
        help="with --robot: the most movable joints accepted; building the dynamics takes time and "
        f"memory growing as the square of the joints (default: {MAX_JOINTS})",
    )
    group.add_argument(
        "--regularize",
        metavar="EPS",
        type=positive_float("--regularize"),
        help="with --robot: replace each link inertia no rigid body has (a negative principal "
        "moment, a broken triangle inequality) by a physical one with margin EPS [kg m^2] "
        "(default: keep it as it is, with a warning)",
    )
    return parent


def load_robot(args):
    """The robot the options name: ``Robot.from_urdf`` for ``--robot``, else the paper's
    ``MobileManipulator`` of ``--model``; ``--params`` applied.  A ``ValueError`` of a
    reader is given the option it comes from (``--robot: URDF file ... does not exist``)."""
    from ..model.robot import MAX_JOINTS, Robot
    from ..paper import MobileManipulator, Parameters
    from ..paper.variants import resolve_variant

    robot_file, params = getattr(args, "robot", None), getattr(args, "params", None)
    if robot_file is not None:
        if not resolve_variant(args.model)[1].rigid_body:
            raise ValueError(
                "--model chooses a variant of the paper's robot; a --robot URDF is a rigid-body model"
            )
        max_joints = getattr(args, "max_joints", None) or MAX_JOINTS
        robot = _reading(
            "--robot --tool" if args.tool else "--robot",
            Robot.from_urdf,
            robot_file,
            tool=args.tool,
            max_joints=max_joints,
            regularize=getattr(args, "regularize", None),
        )
        if params is not None:
            robot = _reading(
                "--params", lambda path: robot.with_parameters(robot.parameters_from_toml(path)), params
            )
        return robot
    if getattr(args, "tool", None) is not None:
        raise ValueError("--tool names a link of a --robot URDF")
    if getattr(args, "max_joints", None) is not None:
        raise ValueError("--max-joints is for a --robot URDF")
    if getattr(args, "regularize", None) is not None:
        raise ValueError("--regularize is for a --robot URDF")
    return MobileManipulator(
        args.model, None if params is None else _reading("--params", Parameters.from_toml, params)
    )


def _reading(option: str, reader, *args, **kwargs):
    """``reader(*args, **kwargs)``, its ``ValueError`` or ``OSError`` (a name too long, a
    folder refused) as a ``ValueError`` prefixed with ``option``."""
    try:
        return reader(*args, **kwargs)
    except ValueError as exc:
        raise ValueError(f"{option}: {exc}") from exc
    except OSError as exc:
        where = exc.filename if exc.filename is not None else args[0]
        raise ValueError(f"{option}: cannot read {str(where)[:80]}: {exc.strerror or exc}") from exc


def _name(option: str):
    """An argument type: a non-empty name without NUL or line breaks (a link, a joint)."""

    def parse(text: str) -> str:
        if not text.strip() or any(c in text for c in "\0\n\r"):
            raise argparse.ArgumentTypeError(f"{option} must be a name, got {_shown(text)}")
        return text

    return parse
