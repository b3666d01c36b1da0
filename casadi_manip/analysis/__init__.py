"""Analysis of the model: linearization, controllability, inertial-parameter identification
and exciting trajectories (the paper's Eq. 39 operating-point fit is in :mod:`casadi_manip.paper`)."""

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
from .linearization import linearize, state_space

__all__ = [
    "BaseParameters",
    "ControllabilityReport",
    "Estimate",
    "ExcitingTrajectory",
    "FourierTrajectory",
    "Identification",
    "PhysicalEstimate",
    "SavitzkyGolay",
    "base_parameters",
    "controllability",
    "controllability_matrix",
    "estimate",
    "exciting_trajectory",
    "identify",
    "linearize",
    "physically_consistent",
    "state_space",
]
