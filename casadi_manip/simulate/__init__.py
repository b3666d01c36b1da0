"""The closed loop: one builder of plant + controller dynamics, CasADi integrators, signals, results."""

from .closed_loop import EDGE, ClosedLoop, SimulationError, read_inside, rk4_step, simulate
from .result import SimulationResult
from .whole_body import WholeBodyRun, simulate_whole_body

__all__ = [
    "EDGE",
    "ClosedLoop",
    "SimulationError",
    "SimulationResult",
    "WholeBodyRun",
    "read_inside",
    "rk4_step",
    "simulate",
    "simulate_whole_body",
]
