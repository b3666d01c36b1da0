"""Optimal control of any robot: torque-limited point-to-point moves and nonlinear MPC tracking
(converged, :class:`NMPC`, or one real-time iteration per sample, :class:`RTI`)."""

from .nmpc import ADAPTIVE_GAMMA_FACTOR, DEFAULT_Q, DEFAULT_R, NMPC, NMPCResult, adaptive_gamma, simulate_nmpc
from .point_to_point import (
    DEFAULT_T_BOUNDS,
    DEFAULT_TORQUE_LIMIT,
    EFFORT_REGULARISATION,
    MAX_SUBSTEP,
    OBJECTIVES,
    PRISMATIC_BOUNDS,
    RAIL_BOUNDS,
    REVOLUTE_BOUNDS,
    PointToPointResult,
    default_joint_bounds,
    default_torque_limit,
    point_to_point,
    rk4_interval,
)
from .rti import RTI, simulate_rti

__all__ = [
    "ADAPTIVE_GAMMA_FACTOR",
    "DEFAULT_Q",
    "DEFAULT_R",
    "DEFAULT_TORQUE_LIMIT",
    "DEFAULT_T_BOUNDS",
    "EFFORT_REGULARISATION",
    "MAX_SUBSTEP",
    "NMPC",
    "OBJECTIVES",
    "PRISMATIC_BOUNDS",
    "RAIL_BOUNDS",
    "REVOLUTE_BOUNDS",
    "RTI",
    "NMPCResult",
    "PointToPointResult",
    "adaptive_gamma",
    "default_joint_bounds",
    "default_torque_limit",
    "point_to_point",
    "rk4_interval",
    "simulate_nmpc",
    "simulate_rti",
]
