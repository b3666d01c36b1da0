"""The closed loop: one builder of plant + controller dynamics, CasADi integrators, signals, results."""

from .closed_loop import EDGE, ClosedLoop, SimulationError, read_inside, rk4_step, simulate
from .result import SimulationResult

__all__ = ["EDGE", "ClosedLoop", "SimulationError", "SimulationResult", "read_inside", "rk4_step", "simulate"]
