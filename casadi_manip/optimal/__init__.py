"""Optimal control: torque-limited point-to-point moves and nonlinear MPC tracking."""

from .nmpc import ADAPTIVE_GAMMA, DEFAULT_Q, DEFAULT_R, NMPC, NMPCResult, simulate_nmpc
from .point_to_point import (
    DEFAULT_JOINT_BOUNDS,
    DEFAULT_T_BOUNDS,
    DEFAULT_TORQUE_LIMIT,
    EFFORT_REGULARISATION,
    MAX_SUBSTEP,
    OBJECTIVES,
    PointToPointResult,
    point_to_point,
    rk4_interval,
)

__all__ = [
    "ADAPTIVE_GAMMA",
    "DEFAULT_JOINT_BOUNDS",
    "DEFAULT_Q",
    "DEFAULT_R",
    "DEFAULT_TORQUE_LIMIT",
    "DEFAULT_T_BOUNDS",
    "EFFORT_REGULARISATION",
    "MAX_SUBSTEP",
    "NMPC",
    "OBJECTIVES",
    "NMPCResult",
    "PointToPointResult",
    "point_to_point",
    "rk4_interval",
    "simulate_nmpc",
]
