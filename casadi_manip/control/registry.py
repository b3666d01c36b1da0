"""Every control law by name."""

from __future__ import annotations

from typing import TYPE_CHECKING

from .base import Controller
from .laws import adaptive, feedback_linearization, feedforward, impedance
from .observer import momentum_observer
from .parameter_adaptive import combined, composite, slotine_li_parameters
from .proven import adaptive_dinv, slotine_li

if TYPE_CHECKING:
    from ..model.paper import MobileManipulator

__all__ = ["CONTROLLERS", "make_controller"]

CONTROLLERS = {"feedforward": feedforward, "feedback_linearization": feedback_linearization,
               "impedance": impedance, "adaptive": adaptive, "adaptive_dinv": adaptive_dinv,
               "slotine_li": slotine_li, "momentum_observer": momentum_observer,
               "slotine_li_parameters": slotine_li_parameters, "composite": composite, "combined": combined}


def make_controller(name: str, robot: MobileManipulator, **gains) -> Controller:
    """The controller called ``name`` for ``robot``, with optional gains.

    Examples
    --------
    >>> import casadi_manip as cm
    >>> from casadi_manip.control import make_controller
    >>> make_controller("slotine_li", cm.MobileManipulator()).function.name_out()
    ['tau', 'zdot', 'F_hat']
    """
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; expected one of {list(CONTROLLERS)}")
    return CONTROLLERS[name](robot, **gains)
