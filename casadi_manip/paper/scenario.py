"""The paper's Section 4 scenario as data: the initial state (Eq. 62), the joint references
(Eqs. 59-61), the wrench pulse (Eqs. 63-64) and the controllers' gains and wrench guess
(Eqs. 65-66).  Generic code receives them as arguments (a reference, a wrench, gains); the
paper's robot carries its gains as ``controller_defaults``."""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np

from .._checks import as_choice, as_float
from ..simulate.signals import Signal, piecewise_constant_wrench, reference

__all__ = [
    "EQ61_ALTERNATIVE",
    "EQ61_DEFAULT",
    "EQ61_FORMULAS",
    "EQ61_REPAIRS",
    "F_HAT0_EQ66",
    "GAMMA_EQ65",
    "LAMBDA_EQ65",
    "Q0_EQ62",
    "bundle_scenario",
    "eq59_reference",
    "eq60_reference",
    "pulse_eq64",
]

#: Eq. 65: the gain Lambda of the paper's controllers.
LAMBDA_EQ65 = np.array([25.0, 35.0, 40.0, 80.0])
#: Eq. 65: the adaptation gain Gamma of the wrench estimate.
GAMMA_EQ65 = np.array([0.001, 0.002, 0.001, 1.0, 0.005, 0.005])
#: Eq. 66: the initial wrench estimate (and the impedance law's guess).
F_HAT0_EQ66 = np.full(6, 2.25)
#: Eq. 62: initial joint angles of the Section 4.2 scenarios.
Q0_EQ62 = np.full(4, 0.1)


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
    "coefficient": lambda t: 0.125 * ca.cos(2 * ca.pi * t) + 0.225,  # a lost 0.125 restored: continuous, C1
}


#: The reading of Eq. 61 used by default, by ``eq60_reference`` and by ``reproduce``
#: (docs/paper-errata.md, Eq. 61): the printed ``cos(2 pi t) + 0.225`` with its lost
#: coefficient 0.125 restored.
EQ61_DEFAULT = "coefficient"


def eq60_reference(eq61: str = EQ61_DEFAULT) -> Signal:
    """Eqs. 60-61: the rail regulates to 0.45 in 0.5 s, then the arm joints track.

    Parameters
    ----------
    eq61 : {"coefficient", "offset", "printed", "eq60_shape"}
        The reading of Eq. 61 (docs/paper-errata.md; default :data:`EQ61_DEFAULT`,
        ``"coefficient"``); ``"printed"`` jumps at 0.5.
    """
    late = EQ61_REPAIRS[as_choice(eq61, "eq61", EQ61_REPAIRS)]

    def q(t):
        th0 = ca.if_else(t <= 0.5, -0.225 * ca.cos(2 * ca.pi * t) + 0.225, 0.45)
        arm = ca.if_else(t <= 0.5, 0.1, late(t))
        return ca.vertcat(th0, arm, arm, arm)

    return reference(f"eq60_reference_{eq61}", q, breakpoints=[0.5])


#: The other continuous reading that keeps the printed ``cos(2 pi t)``: the constant changed to 1.1.
EQ61_ALTERNATIVE = "offset"
#: Every reading of Eq. 61 as a formula for ``t > 0.5`` (``EQ61_REPAIRS`` holds their code).
EQ61_FORMULAS = {
    "coefficient": "0.125 cos(2πt) + 0.225 (a lost coefficient 0.125 restored; continuous at t = 0.5)",
    "offset": "cos(2πt) + 1.1 (the constant changed so that it is continuous at t = 0.5)",
    "printed": "cos(2πt) + 0.225 (as printed: jumps from 0.1 to −0.775 rad at t = 0.5)",
    "eq60_shape": "−0.225 cos(2πt) − 0.125 (the amplitude of Eq. 60; continuous at t = 0.5)",
}


def pulse_eq64(amplitude: float = 2.0, t_on: float = 0.6, t_off: float = 0.8) -> Signal:
    """Eqs. 63-64: every force and moment component ``amplitude`` on ``[t_on, t_off)``.

    Parameters
    ----------
    amplitude : float
        Every component of the pulse [N, N m] (default 2).
    t_on, t_off : float
        Start and end of the pulse [s].
    """
    amplitude, t_on = as_float(amplitude, "amplitude"), as_float(t_on, "t_on")
    t_off = as_float(t_off, "t_off", low=t_on, low_open=True)
    return piecewise_constant_wrench([t_on, t_off], [np.full(6, amplitude), np.zeros(6)])


def bundle_scenario(controller: str) -> dict:
    """The scenario of the paper robot's C bundle, Section 4's last one, as the keyword arguments
    of :func:`casadi_manip.codegen.bundle.write_bundle`: the reference of Eqs. 60-61, the wrench
    pulse of Eqs. 63-64, the constant guess of Eq. 66 for the impedance law's wrench input, and
    the summary the bundle's comments and README give.

    Parameters
    ----------
    controller : str
        The bundle's controller, a name of the registry (only ``"impedance"`` receives the
        guess of Eq. 66).
    """
    from ..control.registry import CONTROLLERS

    controller = as_choice(controller, "controller", tuple(CONTROLLERS))
    return {
        "reference": eq60_reference(),
        "wrench": pulse_eq64(),
        "controller_wrench": F_HAT0_EQ66 if controller == "impedance" else None,
        "summary": (
            "Section 4's last scenario",
            (
                "the closed loop of Section 4's last scenario (Eqs. 60-66: the reference of Eqs. 60-61, "
                "the wrench pulse of Eqs. 63-64)"
            ),
        ),
    }
