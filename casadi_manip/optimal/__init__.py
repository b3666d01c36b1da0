"""Optimal control of any robot: torque-limited point-to-point moves (of a wheeled robot too,
:mod:`.wheeled`) and nonlinear MPC tracking (converged, :class:`NMPC`, or one real-time iteration
per sample, :class:`RTI`) of one :class:`TrackingProblem`; the RK4 intervals are
:mod:`.integrators`, the limits :mod:`.limits`."""

from ._guards import MAX_BUILD_SECONDS
from .integrators import rk4_interval
from .limits import (
    DEFAULT_TORQUE_LIMIT,
    HOLDING_MARGIN,
    PRISMATIC_BOUNDS,
    RAIL_BOUNDS,
    REVOLUTE_BOUNDS,
    LimitWarning,
    check_holding,
    default_acceleration_limit,
    default_joint_bounds,
    default_torque_limit,
    default_velocity_limit,
)
from .nmpc import (
    ADAPTIVE_GAMMA_FACTOR,
    NMPC,
    NMPCResult,
    StepStatus,
    adaptive_gamma,
    simulate_nmpc,
)
from .point_to_point import (
    DEFAULT_MAX_ITER,
    DEFAULT_N,
    DEFAULT_T_BOUNDS,
    DEFAULT_TIME_LIMIT,
    EFFORT_REGULARISATION,
    LIMIT_TOLERANCE,
    MAX_SUBSTEP,
    OBJECTIVES,
    PATH_REGULARISATION,
    EvaluationWarning,
    PointToPointResult,
    SolverProgress,
    memory_needed,
    point_to_point,
)
from .problem import DEFAULT_Q, DEFAULT_R, TrackingProblem
from .rti import RTI, simulate_rti
from .wheeled import SLIP_TOLERANCE, WheeledPointToPointResult, wheeled_point_to_point

__all__ = [
    "ADAPTIVE_GAMMA_FACTOR",
    "DEFAULT_MAX_ITER",
    "DEFAULT_N",
    "DEFAULT_Q",
    "DEFAULT_R",
    "DEFAULT_TIME_LIMIT",
    "DEFAULT_TORQUE_LIMIT",
    "DEFAULT_T_BOUNDS",
    "EFFORT_REGULARISATION",
    "HOLDING_MARGIN",
    "LIMIT_TOLERANCE",
    "MAX_BUILD_SECONDS",
    "MAX_SUBSTEP",
    "NMPC",
    "OBJECTIVES",
    "PATH_REGULARISATION",
    "PRISMATIC_BOUNDS",
    "RAIL_BOUNDS",
    "REVOLUTE_BOUNDS",
    "RTI",
    "SLIP_TOLERANCE",
    "EvaluationWarning",
    "LimitWarning",
    "NMPCResult",
    "PointToPointResult",
    "SolverProgress",
    "StepStatus",
    "TrackingProblem",
    "WheeledPointToPointResult",
    "adaptive_gamma",
    "check_holding",
    "default_acceleration_limit",
    "default_joint_bounds",
    "default_torque_limit",
    "default_velocity_limit",
    "memory_needed",
    "point_to_point",
    "rk4_interval",
    "simulate_nmpc",
    "simulate_rti",
    "wheeled_point_to_point",
]
