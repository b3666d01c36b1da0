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
    "JOINT_MODEL_CHOICES",
    "MAX_INT",
    "HelpFormatter",
    "Parser",
    "_floats",
    "add_gains_option",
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
    "read_gains",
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
        nargs="+",
        type=_name("--tool"),
        help="with --robot: the link where the tool and the wrench sit (default: the last link); "
        "several links make several tools, each with its own wrench (6 entries each, in this order)",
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
    group.add_argument(
        "--lock",
        metavar="JOINT=VALUE",
        action="append",
        type=_lock("--lock"),
        help="with --robot: make the joint fixed at VALUE [rad or m], within its limits; repeat it for "
        "more joints (locking a mimic joint's master locks the mimic too) (default: no joint locked)",
    )
    group.add_argument(
        "--joint-model",
        choices=JOINT_MODEL_CHOICES,
        default=None,
        help="with --robot: the joint model appended to the parameters: none, the armature Ia, viscous "
        "(fv qd, Ia), coulomb-viscous (fv qd + fc tanh(qd/eps) + f0, Ia) or sigmoid (fc tanh(qd/eps) + f0, "
        "Ia: no viscous term), each joint's nominal values from the URDF's <dynamics damping friction> "
        "(default: none, the URDF's damping and friction carried but not modelled)",
    )
    group.add_argument(
        "--coulomb-eps",
        metavar="EPS",
        type=positive_float("--coulomb-eps"),
        default=None,
        help="with a --joint-model with Coulomb friction: the velocity eps [rad/s or m/s] of its smooth "
        "sign tanh(qd/eps) (default: 0.01)",
    )
    group.add_argument(
        "--root-joint",
        choices=ROOT_JOINT_CHOICES,
        default=None,
        help="with --robot: a mobile base, a planar (x, y, yaw) or floating (x, y, z, yaw, pitch, roll; "
        "singular at pitch +-pi/2) joint between the world and the URDF's root link, its coordinates "
        "root_x, root_y, ... first (default: a fixed base)",
    )
    group.add_argument(
        "--base",
        choices=BASE_CHOICES,
        default=None,
        help="with --robot: wheels that roll without slipping on a planar root joint: diff-drive (two wheels "
        "on one axle) or omni (four mecanum wheels); the robot is then the reduced dynamics in the wheel "
        "and arm rates (docs/mobile.md) (default: none)",
    )
    group.add_argument(
        "--wheels",
        metavar="JOINT",
        nargs="+",
        type=_name("--wheels"),
        help="with --base: the wheel joints, LEFT RIGHT for diff-drive, FRONT_LEFT FRONT_RIGHT REAR_LEFT "
        "REAR_RIGHT for omni (default: none; --base needs them)",
    )
    group.add_argument(
        "--wheel-radius",
        metavar="R",
        type=positive_float("--wheel-radius"),
        help="with --base: the wheels' radius [m] (default: none; --base needs it)",
    )
    group.add_argument(
        "--track",
        metavar="W",
        type=positive_float("--track"),
        help="with --base diff-drive: the distance between the wheels' contact points [m] "
        "(default: none; --base diff-drive needs it)",
    )
    group.add_argument(
        "--half-length",
        metavar="A",
        type=positive_float("--half-length"),
        help="with --base omni: half the distance between the front and rear axles [m] "
        "(default: none; --base omni needs it)",
    )
    group.add_argument(
        "--half-width",
        metavar="B",
        type=positive_float("--half-width"),
        help="with --base omni: half the distance between the left and right wheels [m] "
        "(default: none; --base omni needs it)",
    )
    return parent


#: The values of ``--base``.
BASE_CHOICES = ("diff-drive", "omni")


_BASE_OPTIONS = ("wheels", "wheel_radius", "track", "half_length", "half_width")


def wheeled_base(args):
    """The ``DifferentialDrive`` or ``Omnidirectional`` of ``--base`` and its options, or None
    without ``--base``; ``ValueError`` naming the option for one missing, of the wrong count or
    given without ``--base`` (before any file is read)."""
    from ..model.wheeled import DifferentialDrive, Omnidirectional

    kind = getattr(args, "base", None)
    given = [o for o in _BASE_OPTIONS if getattr(args, o, None) is not None]
    if kind is None:
        if given:
            raise ValueError(f"--{given[0].replace('_', '-')} is for a wheeled --base")
        return None
    if getattr(args, "robot", None) is None:
        raise ValueError("--base is for a --robot URDF (its wheels roll on a planar root joint)")
    if getattr(args, "root_joint", None) not in (None, "planar"):
        raise ValueError(f"--base {kind} rolls on a planar root joint, not --root-joint {args.root_joint}")
    needed = (
        ("wheels", "wheel_radius", "track")
        if kind == "diff-drive"
        else ("wheels", "wheel_radius", "half_length", "half_width")
    )
    missing = [f"--{o.replace('_', '-')}" for o in needed if getattr(args, o, None) is None]
    if missing:
        raise ValueError(f"--base {kind} needs {' '.join(missing)}")
    extra = [f"--{o.replace('_', '-')}" for o in given if o not in needed]
    if extra:
        raise ValueError(f"{extra[0]} is not an option of --base {kind}")
    count = 2 if kind == "diff-drive" else 4
    if len(args.wheels) != count:
        raise ValueError(f"--wheels: --base {kind} has {count} wheels, got {len(args.wheels)}: {args.wheels}")
    if kind == "diff-drive":
        left, right = args.wheels
        return _reading(
            "--base", DifferentialDrive, left=left, right=right, radius=args.wheel_radius, track=args.track
        )
    return _reading(
        "--base",
        Omnidirectional,
        wheels=tuple(args.wheels),
        radius=args.wheel_radius,
        half_length=args.half_length,
        half_width=args.half_width,
    )


def load_model(args):
    """:func:`load_robot`, or with ``--base`` the :class:`~casadi_manip.model.wheeled.WheeledRobot`
    of the robot on its planar root joint under the wheels' constraints (its errors name
    ``--base``)."""
    from ..model.wheeled import WheeledRobot

    base = wheeled_base(args)
    if base is None:
        return load_robot(args)
    args.root_joint = "planar"
    robot = load_robot(args)
    return _reading("--base", lambda _: WheeledRobot(robot, base), None)


def load_robot(args):
    """The robot the options name: ``Robot.from_urdf`` for ``--robot``, else the paper's
    ``MobileManipulator`` of ``--model``; ``--params`` applied.  A ``ValueError`` of a
    reader is given the option it comes from (``--robot: URDF file ... does not exist``).
    A command that takes a wheeled ``--base`` calls :func:`load_model`."""
    from ..model.robot import MAX_JOINTS
    from ..paper import MobileManipulator, Parameters
    from ..paper.variants import resolve_variant

    wheeled_base(args)  # the wheel options checked before any file is read
    robot_file, params = getattr(args, "robot", None), getattr(args, "params", None)
    if robot_file is not None:
        if not resolve_variant(args.model)[1].rigid_body:
            raise ValueError(
                "--model chooses a variant of the paper's robot; a --robot URDF is a rigid-body model"
            )
        max_joints = getattr(args, "max_joints", None) or MAX_JOINTS
        robot = _reading(
            "--robot --tool" if args.tool else "--robot",
            _from_urdf,
            robot_file,
            tool=args.tool[0] if args.tool and len(args.tool) == 1 else args.tool,
            max_joints=max_joints,
            regularize=getattr(args, "regularize", None),
            lock=_lock_table(getattr(args, "lock", None)),
            root_joint=getattr(args, "root_joint", None),
            **_joint_model(args),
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
    if getattr(args, "lock", None) is not None:
        raise ValueError("--lock is for a --robot URDF: it locks one of its joints")
    if getattr(args, "root_joint", None) is not None:
        raise ValueError("--root-joint is for a --robot URDF (the paper's robot has its own base)")
    if (
        getattr(args, "joint_model", None) not in (None, "none")
        or getattr(args, "coulomb_eps", None) is not None
    ):
        raise ValueError(
            "--joint-model and --coulomb-eps are for a --robot URDF (the paper's robot has none)"
        )
    return MobileManipulator(
        args.model, None if params is None else _reading("--params", Parameters.from_toml, params)
    )


#: The values of ``--joint-model``: ``none`` and the joint models of
#: :data:`casadi_manip.model.tree.JOINT_MODELS`.
JOINT_MODEL_CHOICES = ("none", "armature", "viscous", "coulomb-viscous", "sigmoid")
#: The values of ``--root-joint``: the keys of :data:`casadi_manip.model.tree.CHARTS`.
ROOT_JOINT_CHOICES = ("planar", "floating")


def _joint_model(args) -> dict:
    """``joint_model=`` and ``coulomb_eps=`` of ``Robot.from_urdf`` from ``--joint-model`` and
    ``--coulomb-eps``; ``ValueError`` for a ``--coulomb-eps`` without Coulomb friction to apply to."""
    from ..model.tree import COULOMB_EPS, JOINT_MODELS

    name = getattr(args, "joint_model", None)
    model = None if name in (None, "none") else name
    eps = getattr(args, "coulomb_eps", None)
    if eps is not None and "fc" not in JOINT_MODELS.get(model or "", ()):
        raise ValueError(
            f"--coulomb-eps is the width of the Coulomb friction's smooth sign, and --joint-model {name or 'none'} "
            "has no Coulomb friction (give --joint-model coulomb-viscous or sigmoid)"
        )
    return {"joint_model": model, "coulomb_eps": COULOMB_EPS if eps is None else eps}


def _lock_table(pairs) -> dict[str, float] | None:
    """The ``(joint, value)`` pairs of the ``--lock`` options as ``lock=`` of ``Robot.from_urdf``
    (None for none); ``ValueError`` for a joint given twice."""
    if pairs is None:
        return None
    table: dict[str, float] = {}
    for name, value in pairs:
        if name in table:
            raise ValueError(f"--lock: joint {name!r} is given twice ({table[name]:g} and {value:g})")
        table[name] = value
    return table


def _from_urdf(source, **kwargs):
    """``Robot.from_urdf(source, **kwargs)``; its messages about ``lock=`` (they start with
    ``lock:``) name the option ``--lock`` instead."""
    from ..model.robot import Robot

    try:
        return Robot.from_urdf(source, **kwargs)
    except ValueError as exc:
        if str(exc).startswith("lock: "):
            raise ValueError(f"--lock: {str(exc).removeprefix('lock: ')}") from exc
        raise


def _reading(option: str, reader, *args, **kwargs):
    """``reader(*args, **kwargs)``, its ``ValueError`` or ``OSError`` (a name too long, a
    folder refused) as a ``ValueError`` prefixed with ``option``, unless the message is one
    of ``--lock`` already (:func:`_from_urdf`)."""
    try:
        return reader(*args, **kwargs)
    except ValueError as exc:
        raise ValueError(str(exc) if str(exc).startswith("--lock: ") else f"{option}: {exc}") from exc
    except OSError as exc:
        where = exc.filename if exc.filename is not None else args[0]
        raise ValueError(f"{option}: cannot read {str(where)[:80]}: {exc.strerror or exc}") from exc


def _lock(option: str):
    """An argument type: ``JOINT=VALUE``, a joint's name and a finite number (split at the last
    ``=``, so a name may hold one), as ``(name, value)``."""

    def parse(text: str) -> tuple[str, float]:
        name, equals, value = text.rpartition("=")
        if not equals or not name.strip() or any(c in name for c in "\0\n\r"):
            raise argparse.ArgumentTypeError(
                f"{option} must be JOINT=VALUE (a joint's name, '=', its value), got {_shown(text)}"
            )
        try:
            return name, as_float(float(value), option)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{option} {_shown(name)}: the value must be a finite number [rad or m], got {_shown(value)}"
            ) from None

    return parse


def _name(option: str):
    """An argument type: a non-empty name without NUL or line breaks (a link, a joint)."""

    def parse(text: str) -> str:
        if not text.strip() or any(c in text for c in "\0\n\r"):
            raise argparse.ArgumentTypeError(f"{option} must be a name, got {_shown(text)}")
        return text

    return parse


# ================================================================== gains
def add_gains_option(parser: argparse.ArgumentParser, laws: str) -> None:
    """Add ``--gains FILE.toml`` to the parser of a command that makes controllers (``laws``
    says which, for the help): read by :func:`read_gains`."""
    parser.add_argument(
        "--gains",
        metavar="FILE.toml",
        type=input_file("--gains"),
        help=f"TOML gains of {laws}, by the keyword names of the law (Lam, K, Gam, ...; SI units): "
        "name = a number (times the identity), a list (diagonal entries) or a list of lists (a "
        "matrix), at top level for every law that takes it or in a [law] table for one; a bundle's "
        "gains.toml is such a file (default: the laws' defaults, derived from the robot)",
    )


def _gain_value(value, where: str):
    """A value of a ``--gains`` file as the laws take it: a bool (``projection``), a float, or
    an array of floats of 1 or 2 dimensions (not ragged); else ``ValueError`` naming ``where``."""

    def numbers(v) -> bool:
        if isinstance(v, list):
            return all(numbers(x) for x in v)
        return isinstance(v, (int, float)) and not isinstance(v, bool)

    if isinstance(value, bool):
        return value
    try:
        if numbers(value):
            arr = np.array(value, dtype=float)
            if arr.ndim <= 2:
                return float(arr) if arr.ndim == 0 else arr
    except (ValueError, OverflowError):  # a ragged list, an integer beyond the floats
        pass
    raise ValueError(
        f"{where} must be a number, a list of numbers (diagonal entries) or a list of lists of "
        f"numbers (a matrix), got {value!r:.60}"
    )


def read_gains(path: str, laws, option: str = "--gains") -> dict[str, dict]:
    """The gains of a ``--gains`` file for the controllers ``laws`` a command makes:
    ``{law: {gain: value}}``, by the keyword names of each law.

    The file holds ``name = value`` pairs at top level, for every law of ``laws`` that takes
    ``name``, and ``[law]`` tables, for that law alone (over the top level).  A value is a
    number, a list (diagonal entries) or a list of lists (a matrix); ``projection`` a bool.
    ``ValueError`` "``option`` ``path``: ..." for a file that cannot be read or is not TOML, a
    table that is not one of ``laws``, a gain no law of ``laws`` takes (naming the gains they
    take) and a value of another kind; the shapes are the laws' to check
    (``make_controller``: ``spd_gain``).

    Parameters
    ----------
    path : str
        The TOML file.
    laws : sequence of str
        Names of the control registry.
    option : str
        The option, for the messages.
    """
    from ..control.registry import accepted_gains
    from ..model.parameters import read_toml

    laws = tuple(laws)
    where = f"{option} {path}"
    try:
        data = read_toml(path)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None
    taken = {law: accepted_gains(law) for law in laws}
    tables = {k: v for k, v in data.items() if isinstance(v, dict)}
    top = {k: v for k, v in data.items() if not isinstance(v, dict)}
    stray = sorted(set(tables) - set(laws))
    if stray:
        raise ValueError(
            f"{where}: [{stray[0]}] is not a table of a controller this command makes "
            f"({', '.join(laws)}); a table names a law"
        )

    def refuse(names, law=None):
        if law is not None or len(laws) == 1:
            law = laws[0] if law is None else law
            raise ValueError(
                f"{where}: unknown gain(s) {', '.join(names)} of controller {law!r}; it takes "
                f"{', '.join(taken[law]) or 'none'}"
            )
        every = sorted({g for names_ in taken.values() for g in names_})
        raise ValueError(
            f"{where}: unknown gain(s) {', '.join(names)}: none of the controllers {', '.join(laws)} "
            f"takes them; they take {', '.join(every)}"
        )

    unknown = sorted(k for k in top if not any(k in names for names in taken.values()))
    if unknown:
        refuse(unknown)
    out = {}
    for law in laws:
        own = tables.get(law, {})
        unknown = sorted(k for k in own if k not in taken[law])
        if unknown:
            refuse(unknown, law)
        chosen = {**{k: v for k, v in top.items() if k in taken[law]}, **own}
        prefix = f"{where}: [{law}] " if law in tables else f"{where}: "
        out[law] = {k: _gain_value(v, f"{prefix}{k}") for k, v in chosen.items()}
    return out
