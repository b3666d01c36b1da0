"""Every control law by name."""

from __future__ import annotations

import inspect
from typing import TYPE_CHECKING

import numpy as np

from .._checks import as_choice, as_instance
from .base import Controller, as_robot, check_keywords
from .laws import adaptive, feedback_linearization, feedforward, impedance
from .observer import momentum_observer
from .parameter_adaptive import combined, composite, slotine_li_parameters
from .proven import adaptive_dinv, slotine_li

if TYPE_CHECKING:
    from ..model.dynamics import Model

__all__ = ["CONTROLLERS", "GAIN_NAMES", "accepted_gains", "controller_gains", "make_controller"]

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


#: The name a gain has in a :class:`~casadi_manip.control.base.Controller`'s ``gains`` (and in
#: ``robot.controller_defaults``) -> its keyword name in the laws (and in a ``--gains`` file).
GAIN_NAMES = {
    "Lambda": "Lam",
    "K": "K",
    "Gamma": "Gam",
    "Gamma_p": "Gam_p",
    "K_O": "K_O",
    "R": "R",
    "lambda_f": "lambda_f",
    "nu": "nu",
    "radius": "radius",
    "layer": "layer",
    "projection": "projection",
}


def accepted_gains(name: str) -> tuple[str, ...]:
    """The gains the law ``name`` takes: its keyword arguments after ``robot``.

    Parameters
    ----------
    name : str
        A key of :data:`CONTROLLERS`.
    """
    law = CONTROLLERS[as_choice(name, "name", CONTROLLERS)]
    kinds = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    return tuple(
        n for n, par in inspect.signature(law).parameters.items() if par.kind in kinds and n != "robot"
    )


def controller_gains(controller: Controller) -> dict:
    """The gains ``controller`` was made with, by the keyword names of its law, such that
    ``make_controller(controller.name, robot, **controller_gains(controller))`` makes it again:
    ``Lam``, ``K``, ``Gam``, ``Gam_p``, ... as arrays (``projection`` a bool) and ``F_hat0``, the
    initial wrench estimate (the end of ``z0``), for the laws that take it.  What the law
    derives from them (the projection's ``scales``) is left out; ``Gam_p`` stands for the
    ``gamma_p`` or ``omega_p`` that sized it, ``R`` for ``kappa``.

    Parameters
    ----------
    controller : Controller
        A controller of the registry.
    """
    as_instance(controller, Controller, "controller")
    taken = accepted_gains(controller.name)
    out = {GAIN_NAMES[k]: v for k, v in controller.gains.items() if GAIN_NAMES.get(k) in taken}
    if "F_hat0" in taken:
        out["F_hat0"] = np.asarray(controller.z0[-controller.function.size1_out(2) :], dtype=float)
    if out.get("projection") is False:  # radius and layer need the projection
        out = {k: v for k, v in out.items() if k not in ("radius", "layer")}
    return {
        k: (bool(v) if isinstance(v, (bool, np.bool_)) else np.asarray(v, dtype=float))
        for k, v in out.items()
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
