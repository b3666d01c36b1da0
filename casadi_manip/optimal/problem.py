"""The tracking problem that :class:`~casadi_manip.optimal.NMPC` and
:class:`~casadi_manip.optimal.RTI` both pose, stated and checked once.

Over ``horizon`` steps of ``dt``

.. math::

    \\min_{x, u} \\sum_{k=1}^{H-1} e_k^T Q e_k + e_H^T Q_H e_H
    + \\sum_{k=0}^{H-1} (u_k - \\tau^{ref}_k)^T R (u_k - \\tau^{ref}_k)

subject to ``x_0 = x`` (the measured, interleaved state of Eq. 37),
``x_{k+1} = RK4(x_k, u_k, dt; F_hat, p)`` with ``substeps`` RK4 steps per interval
(:mod:`casadi_manip.optimal.integrators`) and ``|u_k| <= torque_limit``
(:mod:`casadi_manip.optimal.limits`), ``e_k = x_k - x^{ref}_k``.  A :class:`TrackingProblem`
holds the robot, the horizon, the step, the weights, the limits, the inertial parameters, the
integrator's substeps and what a controller does when its solver fails, every one validated
when the problem is made; ``NMPC.from_problem(problem)`` and ``RTI.from_problem(problem)``
build a controller on it (``NMPC(robot, horizon=..., ...)`` and ``RTI(robot, ...)`` make the
problem from their arguments).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from .._checks import as_choice, as_int, as_positive
from ..control.base import as_robot, real_array, spd_gain
from ._guards import as_parameters
from .limits import as_torque_limit, default_torque_limit

__all__ = [
    "DEFAULT_Q",
    "DEFAULT_R",
    "MAX_HORIZON",
    "MAX_SUBSTEPS",
    "ON_FAILURE",
    "TrackingProblem",
    "state_weight",
]

#: Default state weight of every joint, ``(angle, rate)``: 1e4 per rad^2 (or m^2) of position
#: error, 10 per (rad/s)^2 of rate error; tiled over the joints in the interleaved order of Eq. 37.
DEFAULT_Q = (1e4, 10.0)
#: Default torque weight of every joint: 1 per (N m)^2 of departure from the model's reference torque.
DEFAULT_R = 1.0
#: Largest ``horizon`` and ``substeps`` taken (far beyond any memory: they bound the size estimates' arithmetic).
MAX_HORIZON = MAX_SUBSTEPS = 2**31
#: What a step does when its solver fails: ``"raise"`` a :class:`~casadi_manip.SolverError`
#: (the default), or ``"hold"``: return the torque of the last successful step (zeros if there
#: was none since the controller was built or reset) together with a failed
#: :class:`~casadi_manip.optimal.StepStatus`.
ON_FAILURE = ("raise", "hold")


def state_weight(value, n: int, name: str) -> np.ndarray:
    """A state weight as a symmetric ``(2n, 2n)`` matrix, positive semidefinite: a scalar, one
    ``(angle, rate)`` pair for every joint, ``2n`` diagonal entries or a matrix; ``ValueError``
    naming ``name`` otherwise.

    Parameters
    ----------
    value : float or array_like
        The weight.
    n : int
        The number of joints.
    name : str
        The argument's name, for the messages.
    """
    arr = real_array(value, name)
    if arr.shape == (2,):
        arr = np.tile(arr, n)
    elif arr.ndim > 0 and arr.shape not in ((2 * n,), (2 * n, 2 * n)):
        raise ValueError(
            f"{name} must be a scalar, 2 weights (angle, rate) for every joint, {2 * n} diagonal "
            f"entries or a {2 * n}x{2 * n} matrix, got shape {arr.shape}"
        )
    return spd_gain(arr, 2 * n, name, definite=False)


@dataclasses.dataclass(frozen=True, eq=False)
class TrackingProblem:
    """The tracking problem of :class:`~casadi_manip.optimal.NMPC` and
    :class:`~casadi_manip.optimal.RTI`, validated when it is made (frozen: a controller built
    on it cannot see it change).  The fields given as ``None`` are replaced by their defaults,
    the others by their checked form (arrays of floats).

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The prediction model, ``n = robot.n_dof`` joints.
    horizon : int, default 10
        Prediction steps ``H`` (at least 1).
    dt : float, default 0.01
        Sample time and prediction step [s].
    Q : array_like, optional
        State weight, positive semidefinite, in the interleaved order of Eq. 37: a scalar, a
        pair ``(angle, rate)`` for every joint, ``2n`` diagonal entries or ``(2n, 2n)``.
        Default :data:`DEFAULT_Q` on every joint.
    R : array_like, optional
        Torque weight, positive definite: a scalar, ``n`` diagonal entries or ``(n, n)``.
        Default :data:`DEFAULT_R`.
    Q_terminal : array_like or "lqr", optional
        Weight of the last predicted state (as ``Q``), default ``Q``; ``"lqr"`` (the RTI only)
        the cost-to-go of the discrete LQR (:func:`~casadi_manip.optimal.rti.lqr_terminal_weight`).
    torque_limit : float or array_like, optional
        ``|tau_i| <= torque_limit_i`` [N m]; default
        :func:`~casadi_manip.optimal.limits.default_torque_limit`.
    p : array_like, optional
        The inertial parameters of the prediction model, default the nominal ones; checked
        physical (:func:`~casadi_manip.optimal._guards.as_parameters`).
    substeps : int, default 1
        RK4 steps per prediction step (the RTI takes 1).
    on_failure : {"raise", "hold"}
        What a step does when its solver fails (:data:`ON_FAILURE`).

    Raises
    ------
    ValueError
        For a wrong type, shape or range of any field, or a ``p`` that is not physical.

    Examples
    --------
    >>> import casadi_manip as cm
    >>> from casadi_manip.optimal import NMPC, TrackingProblem
    >>> problem = TrackingProblem(cm.MobileManipulator(), horizon=5)
    >>> problem.Q.shape, problem.torque_limit.tolist()
    ((8, 8), [10.0, 10.0, 10.0, 10.0])
    >>> NMPC.from_problem(problem).horizon
    5
    """

    robot: Any
    horizon: int = 10
    dt: float = 0.01
    Q: Any = None
    R: Any = None
    Q_terminal: Any = None
    torque_limit: Any = None
    p: Any = None
    substeps: int = 1
    on_failure: str = "raise"

    def __post_init__(self) -> None:
        robot = as_robot(self.robot)
        n = robot.n_dof
        checked = {
            "horizon": as_int(self.horizon, "horizon", maximum=MAX_HORIZON),
            "dt": as_positive(self.dt, "dt"),
            "substeps": as_int(self.substeps, "substeps", maximum=MAX_SUBSTEPS),
            "on_failure": as_choice(self.on_failure, "on_failure", ON_FAILURE),
        }
        checked["Q"] = Q = state_weight(DEFAULT_Q if self.Q is None else self.Q, n, "Q")
        checked["R"] = spd_gain(DEFAULT_R if self.R is None else self.R, n, "R", definite=True)
        terminal = self.Q_terminal
        if isinstance(terminal, str) and terminal != "lqr":
            raise ValueError(f"Q_terminal must be a weight or 'lqr', got {terminal!r:.60}")
        checked["Q_terminal"] = (
            Q
            if terminal is None
            else terminal
            if isinstance(terminal, str)
            else state_weight(terminal, n, "Q_terminal")
        )
        checked["torque_limit"] = as_torque_limit(
            default_torque_limit(robot) if self.torque_limit is None else self.torque_limit, n
        )
        checked["p"] = as_parameters(robot, self.p)
        for key, value in checked.items():
            object.__setattr__(self, key, value)

    @property
    def argument(self) -> str:
        """The arguments that size the problem, for a refusal: ``"horizon=H"`` (and the substeps if
        more than one)."""
        return f"horizon={self.horizon}" + (f" with substeps={self.substeps}" if self.substeps > 1 else "")
