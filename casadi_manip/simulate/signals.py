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
)
from ..control.base import as_robot
from ..model.dynamics import Model

__all__ = [
    "Signal",
    "as_reference_signal",
    "as_wrench_signal",
    "constant_wrench",
    "home_reference",
    "piecewise_constant_wrench",
    "reference",
    "wrench_profile",
]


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


def as_wrench_signal(value, name: str = "wrench") -> Signal:
    """A wrench input as a :class:`Signal`: a Signal of 6 components (or an object with a casadi
    ``function`` of ``t`` and ``breakpoints``) as it is, ``None`` as no wrench (zeros), else a
    constant 6-vector (:func:`constant_wrench`); ``ValueError`` naming ``name`` for anything else.

    Parameters
    ----------
    value : Signal, array_like or None
        The wrench.
    name : str
        The argument's name, for the message.
    """
    signal = _as_signal(value, name)
    if signal is None:
        return constant_wrench(as_wrench(value, name))
    if signal.function.n_out() != 1 or signal.function.numel_out(0) != 6:
        raise ValueError(
            f"{name} must be a Signal of 6 components (a wrench), got outputs {signal.function.name_out()}"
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


def home_reference(robot: Model, amplitude: float = 0.1, period: float = 1.0) -> Signal:
    """The default reference of a robot that brings none: a smooth swing around its home
    configuration, ``q_home + amplitude (1 - cos(2 pi t / period)) / 2`` on every joint
    (``amplitude`` in rad, or in m for a prismatic joint; at rest at ``t = 0``).

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model (its ``q_home``).
    amplitude : float
        The swing [rad or m] (default 0.1).
    period : float
        Its period [s] (default 1).
    """
    as_robot(robot)
    amplitude = as_float(amplitude, "amplitude")
    period = as_positive(period, "period")
    home = ca.DM(np.asarray(robot.q_home, dtype=float))
    return reference("home_reference", lambda t: home + amplitude * (1 - ca.cos(2 * ca.pi * t / period)) / 2)


def wrench_profile(name: str, expr: Expression, breakpoints: Times = ()) -> Signal:
    """A wrench ``F(t)`` (6 components, docs/conventions.md) from an SX expression of ``t``.

    Parameters
    ----------
    name : str
        The Signal's name.
    expr : callable
        ``expr(t) -> F`` (6 entries) on an SX ``t``.
    breakpoints : sequence of float
        Times where ``expr`` switches piece [s].
    """
    t, F = _expression(name, expr, rows=6)
    return Signal(ca.Function(name, [t], [F], ["t"], ["F"]), breakpoints)


def piecewise_constant_wrench(times: Times, values) -> Signal:
    """``F(t) = values[k]`` for ``times[k] <= t < times[k+1]`` (zero before ``times[0]``).

    ``values`` has shape ``(len(times), 6)``; the last value holds after ``times[-1]``.

    Parameters
    ----------
    times : sequence of float
        Increasing switching times [s].
    values : array_like, shape (len(times), 6)
        The wrench from each time on [N, N m].
    """
    times = _times(times, "times")
    values = as_array(values, (times.size, 6), "values")
    if np.any(np.diff(times) <= 0):
        raise ValueError(f"times must be strictly increasing, got {times.tolist()}")

    def F(t):
        out = ca.DM.zeros(6)
        for tk, vk in zip(times, values, strict=False):
            out = ca.if_else(t >= tk, ca.DM(vk), out)
        return out

    return wrench_profile("piecewise_constant_wrench", F, times)


def constant_wrench(value) -> Signal:
    """A constant wrench (e.g. the guess of Eq. 66 given to the impedance law).

    Parameters
    ----------
    value : array_like, shape (6,)
        ``(Fx, Fy, Fz, Mx, My, Mz)`` [N, N m].
    """
    value = as_vector(value, 6, "value")
    return wrench_profile("constant_wrench", lambda t: ca.DM(value))
