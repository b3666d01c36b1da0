"""Analysis of the model: linearization, controllability (linear, and by Lie brackets),
inertial-parameter identification and exciting trajectories (the paper's Eq. 39
operating-point fit is in :mod:`casadi_manip.paper`)."""

from .controllability import ControllabilityReport, controllability, controllability_matrix
from .excitation import ExcitingTrajectory, FourierTrajectory, exciting_trajectory
from .identification import (
    BaseParameters,
    Estimate,
    Identification,
    PhysicalEstimate,
    SavitzkyGolay,
    base_parameters,
    estimate,
    identify,
    physically_consistent,
)
from .lie import LieRankResult, lie_rank, robot_lie_rank, robot_vector_fields
from .linearization import linearize, state_space

__all__ = [
    "BaseParameters",
    "ControllabilityReport",
    "Estimate",
    "ExcitingTrajectory",
    "FourierTrajectory",
    "Identification",
    "LieRankResult",
    "PhysicalEstimate",
    "SavitzkyGolay",
    "base_parameters",
    "controllability",
    "controllability_matrix",
    "estimate",
    "exciting_trajectory",
    "identify",
    "lie_rank",
    "linearize",
    "physically_consistent",
    "robot_lie_rank",
    "robot_vector_fields",
    "state_space",
]
