"""What a robot is and what its equations are: the kinematic tree, parameters,
kinematics, dynamics formulations (recursive and Lagrangian) and the paper's model
variants.  Imports nothing above it."""

from .description import DHLink, RailBase, RobotDescription, paper_robot
from .dh import DHRow, Rail
from .dynamics import DynamicsModel, deinterleave, interleave
from .paper import MobileManipulator, SingularConfigurationError, SingularityWarning
from .parameters import Parameters
from .robot import Robot
from .tree import Body, Joint, Tool
from .variants import PaperReading

__all__ = ["Body", "DHLink", "DHRow", "DynamicsModel", "Joint", "MobileManipulator", "PaperReading", "Parameters",
           "Rail", "RailBase", "Robot", "RobotDescription", "SingularConfigurationError", "SingularityWarning", "Tool",
           "deinterleave", "interleave", "paper_robot"]
