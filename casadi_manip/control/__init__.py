"""Control laws as named casadi Functions of one shared signature (see :mod:`.base`)."""

from .base import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, Controller, spd_gain
from .laws import (
                   CONTROLLERS,
                   F_HAT0_EQ66,
                   GAMMA_EQ65,
                   LAMBDA_EQ65,
                   adaptive,
                   feedback_linearization,
                   feedforward,
                   impedance,
                   make_controller,
)

__all__ = [
                   "CONTROLLERS",
                   "CONTROLLER_INPUTS",
                   "CONTROLLER_OUTPUTS",
                   "F_HAT0_EQ66",
                   "GAMMA_EQ65",
                   "LAMBDA_EQ65",
                   "Controller",
                   "adaptive",
                   "feedback_linearization",
                   "feedforward",
                   "impedance",
                   "make_controller",
                   "spd_gain",
]
