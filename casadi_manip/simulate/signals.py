"""Time signals of Section 4: joint references (Eqs. 59-61) and wrench profiles (Eqs. 63-64).

A :class:`Signal` is a casadi Function of time with the times where it is not
smooth; the simulator splits its integration there so that no step straddles one.
References give ``(q_ref, qd_ref, qdd_ref)``, derived by automatic differentiation.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import casadi as ca
import numpy as np

from ..model.paper import Q0_EQ62  # re-exported: the start of the Section 4 scenarios

__all__ = [
    "EQ61_REPAIRS",
    "Q0_EQ62",
    "Signal",
    "constant_wrench",
    "eq59_reference",
    "eq60_reference",
    "home_reference",
    "piecewise_constant_wrench",
    "pulse_eq64",
    "reference",
    "wrench_profile",
]



@dataclasses.dataclass(frozen=True)
class Signal:
    """A named casadi Function of ``t`` and its break points (sorted, in seconds)."""

    function: ca.Function
    breakpoints: tuple[float, ...] = ()

    def __call__(self, t: float):
        out = self.function(t)
        return [np.array(o).ravel() for o in out] if isinstance(out, tuple) else np.array(out).ravel()


def reference(name: str, expr: Callable[[ca.SX], ca.SX], breakpoints: Sequence[float] = ()) -> Signal:
    """A joint reference from ``expr(t) -> q_ref`` (SX, piecewise via ``if_else``).

    Velocity and acceleration come from automatic differentiation in ``t``.
    """
    t = ca.SX.sym("t")
    q = expr(t)
    qd = ca.jacobian(q, t)
    qdd = ca.jacobian(qd, t)
    fn = ca.Function(name, [t], [q, qd, qdd], ["t"], ["q_ref", "qd_ref", "qdd_ref"])
    return Signal(fn, tuple(sorted(float(b) for b in breakpoints)))


def eq59_reference() -> Signal:
    """Eq. 59: ``theta_i = 5.2360 t^2 - 7.8540 t^3 + 3.1416 t^4 + (0, 0.1, 0.2, 0.3)_i``."""
    def q(t):
        base = 5.2360 * t**2 - 7.8540 * t**3 + 3.1416 * t**4
        return ca.vertcat(base, base + 0.1, base + 0.2, base + 0.3)

    return reference("eq59_reference", q)


#: Readings of Eq. 61 (theta_1 = theta_2 = theta_3 for t > 0.5).  "offset", the default,
#: keeps the printed cos(2 pi t) and shifts the constant so that the reference is
#: continuous (and, since sin(pi) = 0, continuously differentiable) at t = 0.5.
EQ61_REPAIRS: dict[str, Callable[[ca.SX], ca.SX]] = {
    "offset": lambda t: ca.cos(2 * ca.pi * t) + 1.1,
    "printed": lambda t: ca.cos(2 * ca.pi * t) + 0.225,  # jumps from 0.1 to -0.775 at t = 0.5
    "eq60_shape": lambda t: -0.225 * ca.cos(2 * ca.pi * t) - 0.125,  # Eq. 60's amplitude, continuous
}


def eq60_reference(eq61: str = "offset") -> Signal:
    """Eqs. 60-61: the rail regulates to 0.45 in 0.5 s, then the arm joints track.

    Parameters
    ----------
    eq61 : {"offset", "printed", "eq60_shape"}
        The reading of Eq. 61 (docs/paper-errata.md); ``"printed"`` jumps at 0.5.
    """
    if eq61 not in EQ61_REPAIRS:
        raise ValueError(f"unknown reading of Eq. 61 {eq61!r}; expected one of {list(EQ61_REPAIRS)}")
    late = EQ61_REPAIRS[eq61]

    def q(t):
        th0 = ca.if_else(t <= 0.5, -0.225 * ca.cos(2 * ca.pi * t) + 0.225, 0.45)
        arm = ca.if_else(t <= 0.5, 0.1, late(t))
        return ca.vertcat(th0, arm, arm, arm)

    return reference(f"eq60_reference_{eq61}", q, breakpoints=[0.5])


def home_reference(robot, amplitude: float = 0.1, period: float = 1.0) -> Signal:
    """The default reference of a robot that brings none: a smooth swing around its home
    configuration, ``q_home + amplitude (1 - cos(2 pi t / period)) / 2`` on every joint
    (``amplitude`` in rad, or in m for a prismatic joint; at rest at ``t = 0``).
    """
    from .._checks import as_positive

    amplitude = float(amplitude)
    if not np.isfinite(amplitude):
        raise ValueError(f"amplitude must be finite, got {amplitude}")
    period = as_positive(period, "period")
    home = ca.DM(np.asarray(robot.q_home, dtype=float))
    return reference("home_reference", lambda t: home + amplitude * (1 - ca.cos(2 * ca.pi * t / period)) / 2)


def wrench_profile(name: str, expr: Callable[[ca.SX], ca.SX], breakpoints: Sequence[float] = ()) -> Signal:
    """A wrench ``F(t)`` (6 components, docs/conventions.md) from an SX expression of ``t``."""
    t = ca.SX.sym("t")
    F = ca.vertcat(expr(t))
    if F.shape != (6, 1):
        raise ValueError(f"a wrench profile must have 6 components, got shape {F.shape}")
    return Signal(ca.Function(name, [t], [F], ["t"], ["F"]), tuple(sorted(float(b) for b in breakpoints)))


def piecewise_constant_wrench(times: Sequence[float], values) -> Signal:
    """``F(t) = values[k]`` for ``times[k] <= t < times[k+1]`` (zero before ``times[0]``).

    ``values`` has shape ``(len(times), 6)``; the last value holds after ``times[-1]``.
    """
    times = np.asarray(times, dtype=float)
    values = np.asarray(values, dtype=float)
    if times.ndim != 1 or values.shape != (times.size, 6):
        raise ValueError(f"values must have shape ({times.size}, 6), got {values.shape}")
    if np.any(np.diff(times) <= 0) or not np.all(np.isfinite(times)) or not np.all(np.isfinite(values)):
        raise ValueError("times must be finite and strictly increasing, values finite")

    def F(t):
        out = ca.DM.zeros(6)
        for tk, vk in zip(times, values):
            out = ca.if_else(t >= tk, ca.DM(vk), out)
        return out

    return wrench_profile("piecewise_constant_wrench", F, times)


def pulse_eq64(amplitude: float = 2.0, t_on: float = 0.6, t_off: float = 0.8) -> Signal:
    """Eqs. 63-64: every force and moment component ``amplitude`` on ``[t_on, t_off)``."""
    return piecewise_constant_wrench([t_on, t_off], [np.full(6, amplitude), np.zeros(6)])


def constant_wrench(value) -> Signal:
    """A constant wrench (e.g. the guess of Eq. 66 given to the impedance law)."""
    value = np.asarray(value, dtype=float)
    if value.shape != (6,) or not np.all(np.isfinite(value)):
        raise ValueError(f"a constant wrench must be 6 finite numbers, got {value!r}")
    return wrench_profile("constant_wrench", lambda t: ca.DM(value))
