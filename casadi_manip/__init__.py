"""casadi-manip: model, analyse, control and deploy mobile manipulators with CasADi.

A robot is a kinematic tree (:class:`Robot`: from a URDF, a DH table, or joints and
bodies), with its inertial parameters as an input of every dynamics Function.  The
first robot is the rail-guided firing manipulator of Tourajizadeh & Afshari
(:class:`MobileManipulator`, with the paper's model variants, in :mod:`casadi_manip.paper`); see ``docs/`` for the
conventions and ``docs/paper-errata.md`` for every place where the implementation
departs from the printed paper.
"""

from ._checks import NumericalError, RunError, SolverError
from .analysis import (
    ControllabilityReport,
    controllability,
    controllability_matrix,
    linearize,
    state_space,
)
from .control.whole_body import whole_body_tracking
from .model.dh import DHRow, Rail
from .model.dynamics import deinterleave, interleave
from .model.robot import Robot
from .model.tree import Body, Joint, Mimic, Tool
from .model.wheeled import DifferentialDrive, Omnidirectional, WheeledRobot
from .paper import (
    EQ39_OPERATING_POINT,
    MobileManipulator,
    PaperReading,
    Parameters,
    SingularConfigurationError,
    SingularityWarning,
    fit_operating_point,
    paper_robot,
    search_readings,
)

__version__ = "0.1.0"

__all__ = [
    "EQ39_OPERATING_POINT",
    "Body",
    "ControllabilityReport",
    "DHRow",
    "DifferentialDrive",
    "Joint",
    "Mimic",
    "MobileManipulator",
    "NumericalError",
    "Omnidirectional",
    "PaperReading",
    "Parameters",
    "Rail",
    "Robot",
    "RunError",
    "SingularConfigurationError",
    "SingularityWarning",
    "SolverError",
    "Tool",
    "WheeledRobot",
    "controllability",
    "controllability_matrix",
    "deinterleave",
    "fit_operating_point",
    "interleave",
    "linearize",
    "paper_robot",
    "search_readings",
    "state_space",
    "whole_body_tracking",
]
