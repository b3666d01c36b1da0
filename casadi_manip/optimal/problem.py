"""The tracking problem that :class:`~casadi_manip.optimal.NMPC` and
:class:`~casadi_manip.optimal.RTI` both pose, stated and checked once.

Over ``horizon`` steps of ``dt``

.. math::

    \\min_{x, u} \\sum_{k=1}^{H-1} e_k^T Q e_k + e_H^T Q_H e_H
    + \\sum_{k=0}^{H-1} (u_k - \\tau^{ref}_k)^T R (u_k - \\tau^{ref}_k)

subject to ``x_0 = x`` (the measured, interleaved state of Eq. 37),
``x_{k+1} = RK4(x_k, u_k, dt; F_hat, p)`` with ``substeps`` RK4 steps per interval
(:mod:`casadi_manip.optimal.integrators`) and ``|u_k| <= torque_limit``
(:mod:`casadi_manip.optimal.limits`), ``e_k = x_k - x^{ref}_k``.

The robot may be a :class:`~casadi_manip.model.wheeled.WheeledRobot` (the NMPC and the RTI): its state
is then ``x = (q, nu)``, not interleaved (``n_q`` joint positions, then the ``n_nu``
pseudo-velocities), the reference ``(q_ref, nu_ref)`` over the horizon, the inputs the ``n_act``
torques of the wheels and the arm (``actuated_names``), the intervals RK4 steps of the reduced
dynamics (so the wheels roll without slipping by construction) and the torque reference
``Br^+ (Mr nudot_ref + hr(q_ref, nu_ref, F_hat))``, the least-norm torques that follow the
reference (:attr:`TrackingProblem.torque_reference`).

A :class:`TrackingProblem`
holds the robot, the horizon, the step, the weights, the limits, the inertial parameters, the
integrator's substeps and what a controller does when its solver fails, every one validated
when the problem is made; ``NMPC.from_problem(problem)`` and ``RTI.from_problem(problem)``
build a controller on it (``NMPC(robot, horizon=..., ...)`` and ``RTI(robot, ...)`` make the
problem from their arguments).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any

import casadi as ca
import numpy as np

from .._checks import as_choice, as_int, as_positive
from ..control.base import as_robot, real_array, spd_gain
from ..model.wheeled import WheeledRobot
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


def state_weight(value, n: int, name: str, wheeled: WheeledRobot | None = None) -> np.ndarray:
    """A state weight as a symmetric ``(2n, 2n)`` matrix, positive semidefinite: a scalar, one
    ``(angle, rate)`` pair for every joint, ``2n`` diagonal entries or a matrix; ``ValueError``
    naming ``name`` otherwise.

    For a :class:`~casadi_manip.model.wheeled.WheeledRobot` ``wheeled`` (``n`` ignored) the state
    ``(q, nu)`` has ``n_x = n_q + n_nu`` entries: a pair ``(position, rate)`` weighs every joint's
    position but the wheels' (0: their angles are free) and every pseudo-velocity's rate; else
    a scalar, ``n_x`` diagonal entries or ``(n_x, n_x)``.

    Parameters
    ----------
    value : float or array_like
        The weight.
    n : int
        The number of joints.
    name : str
        The argument's name, for the messages.
    wheeled : WheeledRobot, optional
        The wheeled model whose state ``(q, nu)`` is weighed.
    """
    arr = real_array(value, name)
    if wheeled is None:
        size, pair = 2 * n, "2 weights (angle, rate) for every joint"
    else:
        size, pair = (
            wheeled.n_q + wheeled.n_nu,
            "2 weights (position of every joint but the wheels, rate of every nu)",
        )
    if arr.shape == (2,) and wheeled is not None:
        free = np.isin(wheeled.joint_names, wheeled.base.wheels)
        arr = np.concatenate([np.where(free, 0.0, arr[0]), np.full(wheeled.n_nu, arr[1])])
    elif arr.shape == (2,):
        arr = np.tile(arr, n)
    elif arr.ndim > 0 and arr.shape not in ((size,), (size, size)):
        raise ValueError(
            f"{name} must be a scalar, {pair}, {size} diagonal entries or a {size}x{size} matrix, "
            f"got shape {arr.shape}"
        )
    return spd_gain(arr, size, name, definite=False)


@dataclasses.dataclass(frozen=True, eq=False)
class TrackingProblem:
    """The tracking problem of :class:`~casadi_manip.optimal.NMPC` and
    :class:`~casadi_manip.optimal.RTI`, validated when it is made (frozen: a controller built
    on it cannot see it change).  The fields given as ``None`` are replaced by their defaults,
    the others by their checked form (arrays of floats).

    Parameters
    ----------
    robot : Robot, MobileManipulator or WheeledRobot
        The prediction model, ``n = robot.n_dof`` joints (a wheeled robot: the module docstring;
        its sizes below are ``n_x = n_q + n_nu`` and ``n_act`` for ``2n`` and ``n``).
    horizon : int, default 10
        Prediction steps ``H`` (at least 1).
    dt : float, default 0.01
        Sample time and prediction step [s].
    Q : array_like, optional
        State weight, positive semidefinite, in the interleaved order of Eq. 37: a scalar, a
        pair ``(angle, rate)`` for every joint, ``2n`` diagonal entries or ``(2n, 2n)``.
        Default :data:`DEFAULT_Q` on every joint.  A wheeled robot's is in the order
        ``(q, nu)``, its pair weighing the wheels' angles 0 (:func:`state_weight`).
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
        wheeled = self.robot if isinstance(self.robot, WheeledRobot) else None
        robot = self.robot if wheeled else as_robot(self.robot)
        n = self.n_u
        checked = {
            "horizon": as_int(self.horizon, "horizon", maximum=MAX_HORIZON),
            "dt": as_positive(self.dt, "dt"),
            "substeps": as_int(self.substeps, "substeps", maximum=MAX_SUBSTEPS),
            "on_failure": as_choice(self.on_failure, "on_failure", ON_FAILURE),
        }
        checked["Q"] = Q = state_weight(DEFAULT_Q if self.Q is None else self.Q, n, "Q", wheeled)
        checked["R"] = spd_gain(DEFAULT_R if self.R is None else self.R, n, "R", definite=True)
        terminal = self.Q_terminal
        if isinstance(terminal, str) and terminal != "lqr":
            raise ValueError(f"Q_terminal must be a weight or 'lqr', got {terminal!r:.60}")
        checked["Q_terminal"] = (
            Q
            if terminal is None
            else terminal
            if isinstance(terminal, str)
            else state_weight(terminal, n, "Q_terminal", wheeled)
        )
        checked["torque_limit"] = as_torque_limit(
            default_torque_limit(robot) if self.torque_limit is None else self.torque_limit, n
        )
        checked["p"] = as_parameters(self.rigid, self.p)
        for key, value in checked.items():
            object.__setattr__(self, key, value)

    @property
    def argument(self) -> str:
        """The arguments that size the problem, for a refusal: ``"horizon=H"`` (and the substeps if
        more than one)."""
        return f"horizon={self.horizon}" + (f" with substeps={self.substeps}" if self.substeps > 1 else "")

    # ------------------------------------------------- the state's layout, by model
    @property
    def wheeled(self) -> bool:
        """Whether the robot is a :class:`~casadi_manip.model.wheeled.WheeledRobot`."""
        return isinstance(self.robot, WheeledRobot)

    @property
    def rigid(self):
        """The model of the inertial parameters ``p`` and the wrench ``F_hat``: a wheeled robot's
        ``robot``, else the robot itself."""
        return self.robot.robot if self.wheeled else self.robot

    @property
    def n_q(self) -> int:
        """Joint positions in the state and the reference."""
        return self.robot.n_q if self.wheeled else self.robot.n_dof

    @property
    def n_rate(self) -> int:
        """Rates in the state and the reference: ``n`` joint rates, or a wheeled robot's ``n_nu``."""
        return self.robot.n_nu if self.wheeled else self.robot.n_dof

    @property
    def n_x(self) -> int:
        """Entries of the state, ``n_q + n_rate``."""
        return self.n_q + self.n_rate

    @property
    def n_u(self) -> int:
        """Torques: ``n``, or a wheeled robot's ``n_act``."""
        return self.robot.n_act if self.wheeled else self.robot.n_dof

    @property
    def state_index(self) -> np.ndarray:
        """``x = vertcat(q, rates)[state_index]``: interleaved (Eq. 37) for a fixed-base robot,
        ``(q, nu)`` as they are for a wheeled one."""
        if self.wheeled:
            return np.arange(self.n_x)
        n = self.n_q
        return np.column_stack([np.arange(n), n + np.arange(n)]).ravel()

    @functools.cached_property
    def torque_reference(self) -> ca.Function:
        """``(q, v, vdot, F, p) -> tau``: the torques that give the rates' derivative ``vdot``:
        ``inverse_dynamics``, or for a wheeled robot the least-norm
        ``Br^+ (Mr(q) nudot + hr(q, nu, F))``."""
        if not self.wheeled:
            return self.robot.functions["inverse_dynamics"]
        model, rigid = self.robot, self.rigid
        f = model.functions
        q, nu, nudot = ca.SX.sym("q", model.n_q), ca.SX.sym("nu", model.n_nu), ca.SX.sym("nudot", model.n_nu)
        F, p = ca.SX.sym("F", rigid.n_wrench), ca.SX.sym("p", rigid.n_params)
        tau = ca.DM(np.linalg.pinv(model.input_matrix)) @ (
            f["mass_matrix"](q, p) @ nudot + f["bias"](q, nu, F, p)
        )
        return ca.Function(
            "wheeled_torque_reference", [q, nu, nudot, F, p], [tau], ["q", "nu", "nudot", "F", "p"], ["tau"]
        )
