"""Time signals: joint references and wrench profiles (the paper's Section 4 ones are in
:mod:`casadi_manip.paper.scenario`).

A :class:`Signal` is a casadi Function of time with the times where it is not
smooth; the simulator splits its integration there so that no step straddles one.
References give ``(q_ref, qd_ref, qdd_ref)``, derived by automatic differentiation.
"""

from __future__ import annotations

import dataclasses
import numbers
from collections.abc import Callable, Sequence
from typing import Any, TypeAlias

import casadi as ca
import numpy as np

from .._checks import (
    as_array,
    as_float,
    as_instance,
    as_positive,
    as_vector,
    as_wrench,
    check_finite,
    real_array,
)
from ..control.base import as_robot
from ..model.dynamics import Model

__all__ = [
    "HOME_SWING_FRACTION",
    "Signal",
    "as_reference_signal",
    "as_wrench_signal",
    "constant_wrench",
    "home_reference",
    "home_swing",
    "piecewise_constant_wrench",
    "reference",
    "wrench_profile",
]


#: The largest swing of :func:`home_reference` on a joint with a finite range, as a fraction of
#: the range (:func:`home_swing`).
HOME_SWING_FRACTION = 0.25

#: An expression of the time ``t`` (an SX symbol): an SX, a DM, a list of them, a real vector or a number.
Expression: TypeAlias = "Callable[[ca.SX], ca.SX | ca.DM | Sequence[Any] | np.ndarray | float]"
#: Times [s]: a sequence of real numbers.
Times: TypeAlias = "Sequence[float] | np.ndarray"


@dataclasses.dataclass(frozen=True)
class Signal:
    """A named casadi Function of ``t`` and its break points (sorted, in seconds)."""

    function: ca.Function
    breakpoints: Times = ()  # a sorted tuple once built

    def __post_init__(self) -> None:
        fn = as_instance(self.function, ca.Function, "function")
        if fn.n_in() != 1 or fn.numel_in(0) != 1:
            raise ValueError(f"function must take the time t alone, got the inputs {fn.name_in()}")
        object.__setattr__(
            self, "breakpoints", tuple(sorted(_times(self.breakpoints, "breakpoints").tolist()))
        )

    def __call__(self, t: float):
        """The outputs at the time ``t`` (a real number) as numpy vectors (a list of them for
        a Function with several outputs); a non-finite output raises
        :class:`~casadi_manip.NumericalError`."""
        out = [np.array(o).ravel() for o in self.function.call([as_float(t, "t")])]
        check_finite(out, self.function.name(), ("t",))
        return out if len(out) > 1 else out[0]


def _times(values, name: str) -> np.ndarray:
    """``values`` (a sequence of times [s]) as a finite float vector, else ``ValueError`` naming ``name``."""
    try:
        n = len(values)
    except TypeError:
        raise ValueError(f"{name} must be a sequence of times [s], got {values!r:.60}") from None
    return as_vector(values, n, name)


def _expression(name: str, expr: Expression, rows: int | None = None) -> tuple[ca.SX, ca.SX]:
    """``(t, expr(t))`` for a fresh symbol ``t``: ``name`` an identifier, ``expr`` a callable
    returning a column (SX, DM, a list of them, a real vector or a number; ``rows`` entries
    when given)."""
    if not (isinstance(name, str) and name.isidentifier()):
        raise ValueError(f"name must be an identifier (letters, digits, underscores), got {name!r:.60}")
    if not callable(expr):
        raise ValueError(f"expr must be a callable t -> expression, got {type(expr).__name__}")
    t = ca.SX.sym("t")
    out: Any = expr(t)  # a user's callable: its result is checked below
    if isinstance(out, (list, tuple)):
        out = ca.vertcat(*out)
    numeric = isinstance(out, np.ndarray) and out.dtype.kind in "fiu" and out.ndim <= 1
    if isinstance(out, (bool, np.bool_)) or not (numeric or isinstance(out, (ca.SX, ca.DM, numbers.Real))):
        raise ValueError(f"expr must return a casadi SX expression of t (a column), got {type(out).__name__}")
    value = ca.SX(out)
    if value.size2() != 1 or (rows is not None and value.numel() != rows):
        want = f"{rows} components" if rows is not None else "a column"
        raise ValueError(f"expr must return {want}, got shape {value.shape}")
    return t, value


def _as_signal(value, name: str) -> Signal | None:
    """``value`` as a :class:`Signal`: itself, or one made of the ``function`` and
    ``breakpoints`` of an object that has both (such as
    :class:`~casadi_manip.analysis.excitation.FourierTrajectory`); None for anything else."""
    if isinstance(value, Signal):
        return value
    function, breakpoints = getattr(value, "function", None), getattr(value, "breakpoints", None)
    if not isinstance(function, ca.Function) or breakpoints is None:
        return None
    try:
        return Signal(function, tuple(breakpoints))
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{name}: {exc}") from None


def as_reference_signal(value, n_dof: int, name: str = "reference") -> Signal:
    """``value`` as a joint reference of ``n_dof`` joints: a :class:`Signal` (or an object with a
    casadi ``function`` of ``t`` and ``breakpoints``) with the outputs ``(q_ref, qd_ref, qdd_ref)``
    of ``n_dof`` entries each, else ``ValueError`` naming ``name``.

    Parameters
    ----------
    value : Signal
        The reference.
    n_dof : int
        Joints of the robot.
    name : str
        The argument's name, for the message.
    """
    signal = _as_signal(value, name)
    if signal is None:
        raise ValueError(
            f"{name} must be a Signal (or have a casadi function of t and breakpoints), got "
            f"{type(value).__name__} {value!r:.60}"
        )
    fn = signal.function
    sizes = [fn.numel_out(i) for i in range(fn.n_out())]
    if len(sizes) != 3 or len(set(sizes)) != 1:
        raise ValueError(
            f"{name} must give (q_ref, qd_ref, qdd_ref) of one size each, got outputs of sizes {sizes}"
        )
    if sizes[0] != n_dof:
        raise ValueError(f"{name} does not fit: the reference has {sizes[0]} joints, the robot {n_dof}")
    return signal


def as_wrench_signal(value, name: str = "wrench", robot: Model | None = None) -> Signal:
    """A wrench input as a :class:`Signal`: a Signal of ``n_wrench`` components (or an object
    with a casadi ``function`` of ``t`` and ``breakpoints``) as it is, ``None`` as no wrench
    (zeros), else a constant vector of ``n_wrench`` entries (:func:`constant_wrench`);
    ``ValueError`` naming ``name`` and the size for anything else.

    Parameters
    ----------
    value : Signal, array_like or None
        The wrench.
    name : str
        The argument's name, for the message.
    robot : Robot or MobileManipulator, optional
        The model the wrench acts on: ``n_wrench = robot.n_wrench``, 6 per tool, stacked in
        the order of ``robot.tool_names``; default one tool (6).
    """
    n, tools = (6, ()) if robot is None else (as_robot(robot).n_wrench, robot.tool_names)
    signal = _as_signal(value, name)
    if signal is None:
        return constant_wrench(as_wrench(value, name, n, tools))
    if signal.function.n_out() != 1 or signal.function.numel_out(0) != n:
        per = f" (6 per tool: {', '.join(tools)})" if n != 6 else ""
        raise ValueError(
            f"{name} must be a Signal of {n} components (a wrench{per}), got outputs "
            f"{signal.function.name_out()} of {[signal.function.numel_out(i) for i in range(signal.function.n_out())]} "
            "entries"
        )
    return signal


def reference(name: str, expr: Expression, breakpoints: Times = ()) -> Signal:
    """A joint reference from ``expr(t) -> q_ref`` (SX, piecewise via ``if_else``).

    Velocity and acceleration come from automatic differentiation in ``t``.

    Parameters
    ----------
    name : str
        The Signal's name.
    expr : callable
        ``expr(t) -> q_ref`` on an SX ``t``.
    breakpoints : sequence of float
        Times where ``expr`` switches piece [s].
    """
    t, q = _expression(name, expr)
    qd = ca.jacobian(q, t)
    qdd = ca.jacobian(qd, t)
    fn = ca.Function(name, [t], [q, qd, qdd], ["t"], ["q_ref", "qd_ref", "qdd_ref"])
    return Signal(fn, breakpoints)


def home_swing(robot: Model, amplitude: float = 0.1) -> np.ndarray:
    """The swing ``a_j`` of :func:`home_reference` on each joint, shape ``(n_dof,)``: ``amplitude``
    [rad or m], its size bounded on a joint with limits (``robot.lower``, ``robot.upper``; none for
    a model without them) by :data:`HOME_SWING_FRACTION` of the joint's range and by the room from
    ``q_home`` to the limit it swings towards (the upper one for a positive ``amplitude``, the
    lower one for a negative), so that ``q_home + a_j`` stays within the limits.

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model (its ``q_home`` and limits).
    amplitude : float
        The swing where nothing bounds it [rad or m] (default 0.1).
    """
    as_robot(robot)
    amplitude = as_float(amplitude, "amplitude")
    home = np.asarray(robot.q_home, dtype=float)
    unlimited = np.full(home.shape, np.inf)
    lower = np.asarray(getattr(robot, "lower", -unlimited), dtype=float)
    upper = np.asarray(getattr(robot, "upper", unlimited), dtype=float)
    with np.errstate(over="ignore", invalid="ignore"):  # limits of +-1e308 or none: an inf span
        span = np.where(np.isfinite(lower) & np.isfinite(upper), upper - lower, np.inf)
        room = upper - home if amplitude >= 0 else home - lower
    bound = np.maximum(np.minimum(HOME_SWING_FRACTION * span, room), 0.0)
    return np.copysign(np.minimum(abs(amplitude), bound), amplitude)


def home_reference(robot: Model, amplitude: float = 0.1, period: float = 1.0) -> Signal:
    """The default reference of a robot that brings none: a smooth swing around its home
    configuration, ``q_home + a_j (1 - cos(2 pi t / period)) / 2`` on joint ``j``, at rest at
    ``t = 0``, with ``a_j = amplitude`` [rad, or m for a prismatic joint] bounded to stay within
    the joint's limits and to at most :data:`HOME_SWING_FRACTION` (a quarter) of its range
    (:func:`home_swing`; the Panda's fingers, 0 to 0.04 m, swing 0.01 m).

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model (its ``q_home`` and limits).
    amplitude : float
        The swing where the limits do not bound it [rad or m] (default 0.1).
    period : float
        Its period [s] (default 1).
    """
    as_robot(robot)
    period = as_positive(period, "period")
    swing = home_swing(robot, amplitude)
    home, a = ca.DM(np.asarray(robot.q_home, dtype=float)), ca.DM(swing)
    return reference("home_reference", lambda t: home + a * (1 - ca.cos(2 * ca.pi * t / period)) / 2)


def wrench_profile(name: str, expr: Expression, breakpoints: Times = ()) -> Signal:
    """A wrench ``F(t)`` (6 components, docs/conventions.md; for several tools 6 per tool,
    stacked) from an SX expression of ``t``.

    Parameters
    ----------
    name : str
        The Signal's name.
    expr : callable
        ``expr(t) -> F`` (6 entries, or a positive multiple of 6) on an SX ``t``.
    breakpoints : sequence of float
        Times where ``expr`` switches piece [s].
    """
    t, F = _expression(name, expr)
    if F.numel() == 0 or F.numel() % 6:
        raise ValueError(
            f"expr must return a wrench: 6 components per tool (6, 12, ...), got shape {F.shape}"
        )
    return Signal(ca.Function(name, [t], [F], ["t"], ["F"]), breakpoints)


def piecewise_constant_wrench(times: Times, values) -> Signal:
    """``F(t) = values[k]`` for ``times[k] <= t < times[k+1]`` (zero before ``times[0]``).

    ``values`` has shape ``(len(times), 6)`` (``(len(times), 6 k)`` for ``k`` tools); the last
    value holds after ``times[-1]``.

    Parameters
    ----------
    times : sequence of float
        Increasing switching times [s].
    values : array_like, shape (len(times), n_wrench)
        The wrench from each time on [N, N m]: 6 columns per tool.
    """
    times = _times(times, "times")
    values = as_array(values, (times.size, _wrench_size(values, "values", times.size)), "values")
    if np.any(np.diff(times) <= 0):
        raise ValueError(f"times must be strictly increasing, got {times.tolist()}")

    def F(t):
        out = ca.DM.zeros(values.shape[1])
        for tk, vk in zip(times, values, strict=False):
            out = ca.if_else(t >= tk, ca.DM(vk), out)
        return out

    return wrench_profile("piecewise_constant_wrench", F, times)


def constant_wrench(value) -> Signal:
    """A constant wrench (e.g. the guess of Eq. 66 given to the impedance law).

    Parameters
    ----------
    value : array_like, shape (n_wrench,)
        ``(Fx, Fy, Fz, Mx, My, Mz)`` [N, N m]; for several tools one such 6-vector per tool,
        stacked (12 entries for two).
    """
    value = as_vector(value, _wrench_size(value, "value"), "value")
    return wrench_profile("constant_wrench", lambda t: ca.DM(value))


def _wrench_size(value, name: str, rows: int | None = None) -> int:
    """The wrench size of ``value``: a vector (``rows=None``; a column passes) or a
    ``(rows, n)`` table of ``n`` wrench entries, ``n`` a positive multiple of 6 (6 per
    tool); else ``ValueError`` naming ``name`` (finite real entries are checked by the
    conversion that follows)."""
    shape = real_array(value, name).shape
    if rows is None:
        size = shape[0] if len(shape) == 1 else max(shape) if len(shape) == 2 and min(shape) == 1 else 0
    else:
        size = shape[1] if len(shape) == 2 and shape[0] == rows else 0
    if size == 0 or size % 6:
        what = "a vector" if rows is None else f"a table of {rows} rows"
        raise ValueError(
            f"{name} must be {what} of 6 wrench entries per tool (6, 12, ...), got shape {shape}"
        )
    return size
