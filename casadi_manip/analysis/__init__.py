"""Analysis of the model: linearization, controllability, the Eq. 39 operating-point fit,
inertial-parameter identification and exciting trajectories."""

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
from .operating_point import (
                              PRINTED_A,
                              PRINTED_B,
                              OperatingPointFit,
                              fit_operating_point,
                              reading_family,
                              search_readings,
)

__all__ = [
                              "PRINTED_A",
                              "PRINTED_B",
                              "BaseParameters",
                              "ControllabilityReport",
                              "Estimate",
                              "ExcitingTrajectory",
                              "FourierTrajectory",
                              "Identification",
                              "OperatingPointFit",
                              "PhysicalEstimate",
                              "SavitzkyGolay",
                              "base_parameters",
                              "controllability",
                              "controllability_matrix",
                              "estimate",
                              "exciting_trajectory",
                              "fit_operating_point",
                              "identify",
                              "linearize",
                              "physically_consistent",
                              "reading_family",
                              "search_readings",
                              "state_space",
]
