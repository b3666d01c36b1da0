"""Control laws as named casadi Functions of one shared signature (see :mod:`.base`)."""

from .base import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, Controller, spd_gain
from .laws import adaptive, feedback_linearization, feedforward, impedance
from .observer import momentum_observer
from .parameter_adaptive import PARAMETER_LAWS, combined, composite, slotine_li_parameters
from .proven import adaptive_dinv, slotine_li
from .registry import CONTROLLERS, make_controller
from .whole_body import WholeBodyController, whole_body_tracking

__all__ = [
    "CONTROLLERS",
    "CONTROLLER_INPUTS",
    "CONTROLLER_OUTPUTS",
    "PARAMETER_LAWS",
    "Controller",
    "WholeBodyController",
    "adaptive",
    "adaptive_dinv",
    "combined",
    "composite",
    "feedback_linearization",
    "feedforward",
    "impedance",
    "make_controller",
    "momentum_observer",
    "slotine_li",
    "slotine_li_parameters",
    "spd_gain",
    "whole_body_tracking",
]
