"""What a robot is and what its equations are: the kinematic tree, parameter files,
kinematics and dynamics formulations (recursive and Lagrangian).  Imports nothing above
it, and nothing of the paper (:mod:`casadi_manip.paper`)."""

from .dh import DHRow, Rail
from .dynamics import DynamicsModel, deinterleave, interleave
from .robot import Robot
from .tree import Body, Joint, Mimic, Tool
from .wheeled import DifferentialDrive, Omnidirectional, WheeledRobot

__all__ = [
    "Body",
    "DHRow",
    "DifferentialDrive",
    "DynamicsModel",
    "Joint",
    "Mimic",
    "Omnidirectional",
    "Rail",
    "Robot",
    "Tool",
    "WheeledRobot",
    "deinterleave",
    "interleave",
]
