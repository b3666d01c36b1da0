"""Analysis of the model: linearization, controllability, the Eq. 39 operating-point fit."""

from .controllability import ControllabilityReport, controllability, controllability_matrix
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
                              "ControllabilityReport",
                              "OperatingPointFit",
                              "controllability",
                              "controllability_matrix",
                              "fit_operating_point",
                              "linearize",
                              "reading_family",
                              "search_readings",
                              "state_space",
]
