"""What a robot is and what its equations are: description, parameters, kinematics,
dynamics formulations and the paper's model variants.  Imports nothing above it."""

from .description import DHLink, RailBase, RobotDescription, paper_robot
from .paper import MobileManipulator, SingularConfigurationError, SingularityWarning, deinterleave, interleave
from .parameters import Parameters
from .variants import PaperReading

__all__ = ["DHLink", "MobileManipulator", "PaperReading", "Parameters", "RailBase", "RobotDescription",
           "SingularConfigurationError", "SingularityWarning", "deinterleave", "interleave", "paper_robot"]
