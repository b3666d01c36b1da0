"""Every control law by name."""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._checks import as_choice
from .base import Controller, as_robot, check_keywords
from .laws import adaptive, feedback_linearization, feedforward, impedance
from .observer import momentum_observer
from .parameter_adaptive import combined, composite, slotine_li_parameters
from .proven import adaptive_dinv, slotine_li

if TYPE_CHECKING:
    from ..model.dynamics import Model

__all__ = ["CONTROLLERS", "make_controller"]

CONTROLLERS = {
    "feedforward": feedforward,
    "feedback_linearization": feedback_linearization,
    "impedance": impedance,
    "adaptive": adaptive,
    "adaptive_dinv": adaptive_dinv,
    "slotine_li": slotine_li,
    "momentum_observer": momentum_observer,
    "slotine_li_parameters": slotine_li_parameters,
    "composite": composite,
    "combined": combined,
}


def make_controller(name: str, robot: Model, **gains) -> Controller:
    """The controller called ``name`` for ``robot``, with optional gains.

    ``name`` must be a key of :data:`CONTROLLERS`, ``robot`` a model
    (:func:`~casadi_manip.control.base.as_robot`) and every gain one that law takes (its
    keyword arguments); otherwise ``ValueError`` naming the argument.

    Parameters
    ----------
    name : str
        A key of :data:`CONTROLLERS`.
    robot : Robot or MobileManipulator
        The controller's model.
    **gains
        The law's gains, by the names of its keyword arguments (``Lam``, ``Gam``, ...).

    Examples
    --------
    >>> import casadi_manip as cm
    >>> from casadi_manip.control import make_controller
    >>> make_controller("slotine_li", cm.MobileManipulator()).function.name_out()
    ['tau', 'zdot', 'F_hat']
    """
    try:
        as_choice(name, "name", CONTROLLERS)
    except ValueError as exc:
        raise ValueError(f"unknown controller {name!r:.60}: {exc}") from None
    as_robot(robot)
    check_keywords(gains, CONTROLLERS[name], "gain", f"controller {name!r}", exclude=("robot",))
    return CONTROLLERS[name](robot, **gains)
