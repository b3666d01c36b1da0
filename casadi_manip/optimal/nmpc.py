"""Nonlinear MPC tracking with a disturbance estimate in the prediction model.

:class:`NMPC` solves, at every sample, the tracking problem over ``horizon`` steps of ``dt``

.. math::

    \\min_{x, u} \\sum_{k=1}^{H-1} e_k^T Q e_k + e_H^T Q_H e_H
    + \\sum_{k=0}^{H-1} (u_k - \\tau^{ref}_k)^T R (u_k - \\tau^{ref}_k)

subject to ``x_0 = x`` (the measured, interleaved state of Eq. 37),
``x_{k+1} = RK4(x_k, u_k, dt; F_hat, p)`` (:func:`~casadi_manip.optimal.rk4_interval` on
``state_derivative``, i.e. ``forward_dynamics(q, qd, tau, F_hat, p)``) and
``|u_k| <= torque_limit``, with ``e_k = x_k - x^{ref}_k``.  The torque reference
``tau^ref_k = inverse_dynamics(q_ref_k, qd_ref_k, (qd_ref_{k+1} - qd_ref_k) / dt, F_hat, p)``
is what the model needs to follow the reference exactly with the wrench ``F_hat``; penalising
``u - tau^ref`` instead of ``u`` lets the loop hold a load without a steady offset, if
``F_hat`` is right.  The wrench ``F_hat`` (6 per tool) and the inertial parameters ``p`` of the
prediction model are parameters of the problem, held constant over the horizon; ``p``
defaults to the model's nominal ones, so a new payload needs no new build.

The robot is any model with the dynamics Functions of
:class:`~casadi_manip.model.dynamics.DynamicsModel` (a
:class:`~casadi_manip.model.robot.Robot` or the paper's
:class:`~casadi_manip.paper.robot.MobileManipulator`); the weights and the torque limits
are sized from its ``n_dof`` joints, the limits default to its effort limits
(:func:`~casadi_manip.optimal.limits.default_torque_limit`).  The problem is a
:class:`~casadi_manip.optimal.problem.TrackingProblem`, shared with the
:class:`~casadi_manip.optimal.RTI`: ``NMPC(robot, horizon=..., ...)`` makes it from its
arguments, ``NMPC.from_problem(problem)`` takes one made beforehand.

A :class:`~casadi_manip.model.wheeled.WheeledRobot` is taken too, through the same problem (its
module docstring): the state ``x = (q, nu)`` (not interleaved), the reference ``q_ref_traj``
``(H + 1, n_q)`` and ``qd_ref_traj`` the pseudo-velocities ``nu_ref`` ``(H + 1, n_nu)``, the
torques those of the wheels and the arm (``actuated_names``), the intervals RK4 steps of the
reduced dynamics (the wheels roll without slipping by construction), the torque reference
``Br^+ (Mr nudot_ref + hr)``; the default ``Q`` weighs the wheels' angles 0 (they are free).
:func:`simulate_nmpc` closes the loop of a fixed-base robot only.

The problem is one ``nlpsol`` built once per :class:`NMPC`; its parameters are the state, the
reference over the horizon, ``F_hat`` and ``p``.  The Hessian is the Gauss-Newton one (the cost is
linear least squares in the decision variables, so it is the constant ``2 blockdiag(Q, ..., R)``;
the curvature of the dynamics is left out), which needs first derivatives of the model only.
Every step is warm started from the previous solution shifted by one sample.  A solve that fails
never gives a torque as if it had succeeded: by default it raises :class:`~casadi_manip.SolverError`
(the solver's status, its iteration count, the step's inputs); ``NMPC(..., on_failure="hold")``
makes every step return ``(u, status)`` instead, ``u`` after a failure the torque of the last
successful step (zeros if none).

Code generation: CasADi generates C for ``nlpsol`` with ``sqpmethod`` and the ``qrqp`` QP
solver, not for IPOPT: IPOPT is an external C++ library that CasADi calls through a plugin,
while sqpmethod and qrqp are written in CasADi's own C runtime, which the generator emits.
:meth:`NMPC.codegen_function` returns the same problem on ``sqpmethod``/``qrqp`` as one
``casadi.Function`` (built on MX, so the generated C holds one RK4 interval and its Jacobian,
looped over the horizon) that :func:`casadi_manip.codegen.compile_functions` compiles; the tests
check that it returns the IPOPT torque.  Measured on 2 cores for the paper's robot, horizon 10:
about 11 s to compile at ``-O1`` (once; cached on disk), then about 2.3 ms per warm-started
solve, against about 15-20 ms for IPOPT and 9-14 ms for the interpreted ``sqpmethod``.

:func:`simulate_nmpc` closes the loop on the true plant with a zero-order hold between samples
and feeds the NMPC either nothing (``F_hat = 0``), the true wrench, or the estimate of a law of
:mod:`casadi_manip.control` (``"adaptive"``: ``F_hat' = -Gamma^-1 J s`` of Eq. 57, made by
:func:`~casadi_manip.control.make_controller` with the robot's gains and an adaptation
:data:`ADAPTIVE_GAMMA_FACTOR` times slower).  The plant and the estimator are integrated together
by :func:`~casadi_manip.simulate.closed_loop.closed_loop_rhs`, the one closed-loop builder.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import casadi as ca
import numpy as np
from scipy.linalg import block_diag

from .._budget import check_memory
from .._casadi_errors import casadi_reason
from .._checks import (
    SolverError,
    as_array,
    as_choice,
    as_float,
    as_instance,
    as_int,
    as_positive,
    as_vector,
)
from ..control.base import (
    Controller,
    LawSymbols,
    as_robot,
    check_keywords,
    real_array,
    spd_gain,
)
from ..control.laws import wrench_default
from ..simulate.closed_loop import EDGE, SimulationError, closed_loop_rhs, read_inside, rk4_step
from ..simulate.signals import Signal, as_reference_signal, as_wrench_signal
from ._guards import as_parameters, check_build
from .integrators import rk4_interval
from .problem import DEFAULT_Q, DEFAULT_R, TrackingProblem
from .solver_options import check_solver_options

__all__ = [
    "ADAPTIVE_GAMMA_FACTOR",
    "DEFAULT_Q",
    "DEFAULT_R",
    "NMPC",
    "NMPCResult",
    "adaptive_gamma",
    "run_mpc_loop",
    "simulate_nmpc",
]

#: The ``"adaptive"`` estimator of :func:`simulate_nmpc` uses this many times the robot's own
#: Gamma (an adaptation ten times slower).  With the paper's Eq. 65 Gamma itself the estimate,
#: updated in continuous time but acting through torques held for 10 ms, diverges
#: (|F_hat| ~ 1e4 within 1 s).
ADAPTIVE_GAMMA_FACTOR = 10.0

_IPOPT = {
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "print_time": False,
    "ipopt.max_iter": 100,
    "ipopt.tol": 1e-8,
    "ipopt.acceptable_tol": 1e-6,
    "ipopt.warm_start_init_point": "yes",
    "ipopt.mu_init": 1e-4,
}
_SQP = {
    "qpsol": "qrqp",
    "qpsol_options": {
        "print_iter": False,
        "print_header": False,
        "print_info": False,
        "error_on_fail": False,
    },
    "print_iteration": False,
    "print_header": False,
    "print_status": False,
    "print_time": False,
    "max_iter": 50,
    "tol_pr": 1e-8,
    "tol_du": 1e-6,
    "error_on_fail": False,
}
#: Bytes and build time per instruction of the NLP (``horizon`` RK4 intervals and torque
#: references), estimated before it is built as ``horizon (4 substeps n_sd + n_id)`` with
#: ``n_sd``, ``n_id`` the instructions of ``state_derivative`` and ``inverse_dynamics``.
#: Measured on the paper's robot (2 cores): 1.2 kB and 13 us per instruction at horizon 10,
#: 1.8 kB and 20 us with 32 substeps (0.7 M instructions, 1.25 GB, 14 s); rounded up.
_BYTES_PER_INSTRUCTION, _SECONDS_PER_INSTRUCTION = 2000, 2.5e-5
#: The names of the inputs of a solve, carried by a SolverError.
_SOLVE_INPUTS = ("x", "q_ref_traj", "qd_ref_traj", "F_hat", "p")


@dataclasses.dataclass(frozen=True)
class StepStatus:
    """How a step of an :class:`NMPC` or :class:`~casadi_manip.optimal.RTI` built with
    ``on_failure="hold"`` went; such a step returns ``(u, status)``.

    Attributes
    ----------
    success : bool
        The solver vouched for ``u`` (it converged, or for the RTI its QP was solved, with a
        finite result).  When False, ``u`` is the held torque: that of the last successful
        step since the controller was built or reset, zeros if there was none -- except for
        the RTI's ``"qp_capped"``, whose ``u`` is the QP's fallback (within the limits).
    status : str
        The solver's own status: IPOPT's or sqpmethod's ``return_status`` for the NMPC; for
        the RTI ``"solved"``, ``"qp_capped"`` (the QP reached ``max_qp_iterations`` unsolved),
        ``"qp_failed"`` (the compiled step raised) or ``"non_finite"`` (NaN or inf in the
        step's result: the linearisation overflowed).
    iteration : int or None
        The solver's iteration count (the RTI takes 1 SQP step), None if it never started.
    solver : str
        The name of the solver.
    """

    success: bool
    status: str
    iteration: int | None
    solver: str


def adaptive_gamma(robot) -> np.ndarray:
    """Gamma of the ``"adaptive"`` estimator of :func:`simulate_nmpc`: :data:`ADAPTIVE_GAMMA_FACTOR`
    times the default Gamma of the ``adaptive`` law (``robot.controller_defaults``, else derived
    from the robot, :func:`~casadi_manip.control.defaults.default_gains`; for each tool:
    :func:`~casadi_manip.control.laws.wrench_default`), ``(n_wrench, n_wrench)``.

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model.
    """
    gamma = wrench_default(as_robot(robot), "Gamma", "adaptive")
    return ADAPTIVE_GAMMA_FACTOR * spd_gain(gamma, robot.n_wrench, "Gamma")


def _nlp_size(robot, horizon: int, substeps: int, torque_reference: ca.Function | None = None) -> float:
    """The instructions of the NMPC's NLP, estimated from the model's Functions before anything is
    built: ``horizon`` RK4 intervals of ``substeps`` steps (4 state derivatives each) and torque
    references, ``horizon (4 substeps n_sd + n_id)`` (``n_id`` those of ``torque_reference``,
    default the robot's ``inverse_dynamics``)."""
    reference = robot.functions["inverse_dynamics"] if torque_reference is None else torque_reference
    return float(horizon) * (
        4.0 * substeps * robot.functions["state_derivative"].n_instructions() + reference.n_instructions()
    )


class NMPC:
    """Nonlinear MPC tracking controller on the model's dynamics, built once.

    Parameters
    ----------
    robot : Robot, MobileManipulator or WheeledRobot
        The prediction model, ``n = robot.n_dof`` joints; for a wheeled robot (the module
        docstring) the sizes ``2n`` and ``n`` below are ``n_q + n_nu`` (the state ``(q, nu)``)
        and ``n_act``.
    horizon : int, default 10
        Prediction steps ``H``.
    dt : float, default 0.01
        Sample time and prediction step [s].
    Q : array_like, optional
        State weight, positive semidefinite, in the interleaved order of Eq. 37: a scalar, a
        pair ``(angle, rate)`` for every joint, ``2n`` diagonal entries or ``(2n, 2n)``.
        Default :data:`DEFAULT_Q` on every joint.  A wheeled robot's is in the order
        ``(q, nu)``; its pair ``(position, rate)`` weighs the wheels' angles 0.
    R : array_like, optional
        Torque weight, positive definite: a scalar, ``n`` diagonal entries or ``(n, n)``.
        Default :data:`DEFAULT_R`, which suits joints of about 0.05 kg m^2 (the paper's robot).
        The error a torque buys over the horizon scales as ``1 / D_ii``, so for heavier joints
        lower ``R`` about as ``D_ii^-2`` (1e-2 for about 1 kg m^2) or lengthen the horizon.
    Q_terminal : array_like, optional
        Weight of the last predicted state (as ``Q``), default ``Q``.
    torque_limit : float or array_like, optional
        ``|tau_i| <= torque_limit_i`` [N m]; default
        :func:`~casadi_manip.optimal.limits.default_torque_limit` (the robot's effort
        limits where finite, else 10).
    substeps : int, default 1
        RK4 steps per prediction step.
    solver : {"ipopt", "sqpmethod"}
        NLP solver of :meth:`step`; ``"sqpmethod"`` uses the ``qrqp`` QP solver.
    solver_options : dict, optional
        Added to the nlpsol options.  They are tried first on a one-variable problem (built,
        and for IPOPT solved once), so that an option the solver does not know or a value it
        refuses raises ``ValueError`` naming it before the NLP is built.
    p : array_like, optional
        The inertial parameters of the prediction model, default the nominal ones; each
        :meth:`step` may give others.  They must describe a physical robot, as the model
        checks them (no negative mass, every inertia positive semidefinite, ...).
    on_failure : {"raise", "hold"}
        What :meth:`step` does when the solver fails (see Notes).

    Attributes
    ----------
    problem : TrackingProblem
        The problem, checked (:meth:`from_problem` builds an NMPC from one); its fields are
        also attributes: ``robot``, ``horizon``, ``dt``, ``Q``, ``R``, ``Q_terminal``,
        ``torque_limit``.
    solver : casadi.Function
        The ``nlpsol``.
    p : numpy.ndarray
        The default inertial parameters of the prediction.
    on_failure : str
        ``"raise"`` or ``"hold"``.
    solve_times : list of float
        Wall time of every :meth:`step` solve [s].
    successes : list of bool
        Whether each solve converged.
    last_status : StepStatus or None
        How the last solve went (None before the first).

    Raises
    ------
    ValueError
        Before anything is built, for a wrong type, shape or range of any argument, a ``p``
        that is not physical, or a problem whose estimated memory (more than half the memory
        available) or build time (more than ``casadi_manip.optimal.MAX_BUILD_SECONDS``, 60 s)
        is out of reach: about
        ``horizon (4 substeps n_sd + n_id)`` instructions, ``n_sd`` and ``n_id`` those of the
        model's ``state_derivative`` and ``inverse_dynamics``.

    Notes
    -----
    A failed solve (IPOPT or sqpmethod reports no success, or returns NaN or inf) never gives a
    torque as if it had succeeded.  With ``on_failure="raise"`` (the default) :meth:`step` and
    :meth:`solve` raise :class:`~casadi_manip.SolverError` (its ``status`` the solver's
    ``return_status``, ``iteration`` its iteration count, ``inputs`` the step's inputs).  With
    ``on_failure="hold"`` :meth:`step` returns ``(u, status)`` at every step, a
    :class:`StepStatus`; after a failure ``u`` is the torque of the last successful step (zeros
    if there was none since the controller was built or :meth:`reset`).  Either way a failure
    resets the warm start (the next step starts from the reference) and is recorded in
    :attr:`successes`.

    IPOPT cannot be code-generated; :meth:`codegen_function` gives the same NLP on
    ``sqpmethod`` + ``qrqp``, which can (see the module docstring for the measured speeds).

    Examples
    --------
    >>> import numpy as np, casadi_manip as cm
    >>> from casadi_manip.optimal import NMPC
    >>> robot = cm.MobileManipulator()
    >>> mpc = NMPC(robot, horizon=5)
    >>> q = np.array([0.0, 0.1, 0.1, 0.1])
    >>> tau = mpc.step(cm.interleave(q, np.zeros(4)), np.tile(q, (6, 1)), np.zeros((6, 4)), np.zeros(6))
    >>> bool(np.allclose(tau, robot.gravity_vector(q), atol=1e-6))
    True
    """

    def __init__(
        self,
        robot,
        horizon: int = 10,
        dt: float = 0.01,
        Q=None,
        R=None,
        Q_terminal=None,
        torque_limit=None,
        substeps: int = 1,
        solver: str = "ipopt",
        solver_options: dict[str, Any] | None = None,
        p=None,
        on_failure: str = "raise",
    ) -> None:
        self._setup(
            TrackingProblem(robot, horizon, dt, Q, R, Q_terminal, torque_limit, p, substeps, on_failure),
            solver,
            solver_options,
        )

    @classmethod
    def from_problem(
        cls, problem: TrackingProblem, solver: str = "ipopt", solver_options: dict[str, Any] | None = None
    ) -> NMPC:
        """The NMPC of a :class:`~casadi_manip.optimal.problem.TrackingProblem` (the same as
        ``NMPC(robot, horizon=..., ...)`` with the problem's fields).

        Parameters
        ----------
        problem : TrackingProblem
            The tracking problem (its ``Q_terminal`` a weight, not ``"lqr"``).
        solver : {"ipopt", "sqpmethod"}
            NLP solver of :meth:`step`.
        solver_options : dict, optional
            Added to the nlpsol options (as for the constructor).
        """
        controller = cls.__new__(cls)
        controller._setup(problem, solver, solver_options)
        return controller

    def _setup(self, problem: TrackingProblem, solver: str, solver_options: dict[str, Any] | None) -> None:
        """Check the solver's arguments and the problem's size, then build the nlpsol."""
        problem = as_instance(problem, TrackingProblem, "problem")
        solver = as_choice(solver, "solver", ("ipopt", "sqpmethod"))
        if isinstance(problem.Q_terminal, str):
            raise ValueError(
                "Q_terminal='lqr' (the LQR cost-to-go) is the RTI's; the NMPC takes a weight, as Q"
            )
        if solver_options is not None:
            as_instance(solver_options, dict, "solver_options")
        self.problem = problem
        self.robot, self.horizon, self.dt, self.on_failure = (
            problem.robot,
            problem.horizon,
            problem.dt,
            problem.on_failure,
        )
        self.Q, self.R, self.Q_terminal = problem.Q, problem.R, problem.Q_terminal
        self.torque_limit, self.p = problem.torque_limit, problem.p
        robot, substeps, ns = problem.robot, problem.substeps, problem.n_x
        self.n_x, self.n_u, self._rigid = ns, problem.n_u, problem.rigid
        size = _nlp_size(robot, problem.horizon, substeps, problem.torque_reference)
        check_build(
            size * _BYTES_PER_INSTRUCTION,
            size * _SECONDS_PER_INSTRUCTION,
            problem.argument,
            "use a shorter horizon (or a longer dt for the same time span)"
            + (" or fewer substeps" if substeps > 1 else ""),
        )
        opts = {
            **(_IPOPT if solver == "ipopt" else _SQP),
            **check_solver_options(solver, solver_options, _IPOPT if solver == "ipopt" else _SQP),
        }
        self.interval = rk4_interval(robot, substeps)
        self.solver_name = solver
        lim = np.tile(self.torque_limit, self.horizon)
        self.lbw = np.concatenate([np.full(ns * (self.horizon + 1), -np.inf), -lim])
        self.ubw = np.concatenate([np.full(ns * (self.horizon + 1), np.inf), lim])
        self.solver = self._nlpsol("nmpc_" + solver, solver, opts)
        self.solve_times: list[float] = []
        self.successes: list[bool] = []
        self.last_status: StepStatus | None = None
        self.reset()

    # ----------------------------------------------------------------- building
    def _build(self, S) -> tuple[dict, ca.Function]:
        """The NLP ``{x, p, f, g}`` and its Gauss-Newton ``hess_lag`` in ``S`` (``ca.SX`` or ``ca.MX``)."""
        H, n, ns, dt, problem = self.horizon, self.n_u, self.n_x, self.dt, self.problem
        x0 = S.sym("x0", ns)
        q_ref, qd_ref = S.sym("q_ref", problem.n_q, H + 1), S.sym("qd_ref", problem.n_rate, H + 1)
        F_hat = S.sym("F_hat", self._rigid.n_wrench)
        theta = S.sym("p", self._rigid.n_params)
        X, U = S.sym("X", ns, H + 1), S.sym("U", n, H)
        x_ref = ca.vertcat(q_ref, qd_ref)[problem.state_index.tolist(), :]
        qdd_ref = (qd_ref[:, 1:] - qd_ref[:, :-1]) / dt
        tau_ref = problem.torque_reference.map(H)(q_ref[:, :-1], qd_ref[:, :-1], qdd_ref, F_hat, theta)
        X_next = self.interval.map(H)(X[:, :-1], U, dt, F_hat, theta)
        g = ca.vertcat(X[:, 0] - x0, ca.vec(X[:, 1:] - X_next))
        E = X - x_ref
        dU = U - tau_ref
        f = (
            ca.sum1(ca.sum2(E[:, 1:H] * (ca.DM(self.Q) @ E[:, 1:H])))
            + ca.bilin(ca.DM(self.Q_terminal), E[:, H], E[:, H])
            + ca.sum1(ca.sum2(dU * (ca.DM(self.R) @ dU)))
        )
        w = ca.vertcat(ca.vec(X), ca.vec(U))
        p = ca.vertcat(x0, ca.vec(q_ref), ca.vec(qd_ref), F_hat, theta)
        # Gauss-Newton: the cost is linear least squares in w, so its Hessian is the constant
        # 2 blockdiag(0, Q, ..., Q, Q_terminal, R, ..., R); the constraint curvature is left out.
        blocks = [np.zeros((ns, ns))] + [self.Q] * (H - 1) + [self.Q_terminal] + [self.R] * H
        hess_f = ca.DM(ca.sparsify(ca.DM(2 * block_diag(*blocks))))
        lam_f, lam_g = S.sym("lam_f"), S.sym("lam_g", g.numel())
        hess = ca.Function(
            "nlp_hess_l",
            [w, p, lam_f, lam_g],
            [lam_f * ca.triu(hess_f)],
            ["x", "p", "lam_f", "lam_g"],
            ["triu_hess_gamma_x_x"],
        )
        self.n_w, self.n_g, self.n_p = w.numel(), g.numel(), p.numel()
        if S is ca.SX:
            self.tau_ref = ca.Function(
                "nmpc_tau_ref",
                [q_ref, qd_ref, F_hat, theta],
                [tau_ref],
                ["q_ref", "qd_ref", "F_hat", "p"],
                ["tau_ref"],
            )
        return {"x": w, "p": p, "f": f, "g": g}, hess

    def _nlpsol(self, name: str, plugin: str, opts: dict[str, Any], S=ca.SX) -> ca.Function:
        nlp, hess = self._build(S)
        return ca.nlpsol(name, plugin, nlp, {"hess_lag": hess, **opts})

    # ------------------------------------------------------------------ solving
    def reset(self) -> None:
        """Forget the warm start (the next :meth:`step` starts from the reference) and the held
        torque (until the next successful step it is zeros)."""
        self._cold_start()
        self._hold = np.zeros(self.n_u)

    def _cold_start(self) -> None:
        """Forget the warm start only (after a failed solve)."""
        self._w = None
        self._lam_w = np.zeros(self.n_w)
        self._lam_g = np.zeros(self.n_g)

    def parameters(self, x, q_ref_traj, qd_ref_traj, F_hat=None, p=None) -> np.ndarray:
        """The parameter vector ``(x, vec(q_ref^T), vec(qd_ref^T), F_hat, p)`` of the nlpsol;
        ``p`` (the inertial parameters) defaults to :attr:`p`.

        Parameters
        ----------
        x : array_like, shape (2 n,)
            The measured state, interleaved (Eq. 37); a wheeled robot's ``(q, nu)``.
        q_ref_traj, qd_ref_traj : array_like, shape (horizon + 1, n)
            The reference positions and velocities at ``t, t + dt, ..., t + H dt``; a wheeled
            robot's ``(horizon + 1, n_q)`` positions and ``(horizon + 1, n_nu)``
            pseudo-velocities.
        F_hat : array_like, shape (n_wrench,), optional
            The wrench estimate the prediction assumes [N, N m], 6 per tool; default zeros.
        p : array_like, optional
            The inertial parameters of the prediction (physical); default :attr:`p`.
        """
        H, problem = self.horizon, self.problem
        x = as_vector(x, self.n_x, "x")
        q_ref = as_array(q_ref_traj, (H + 1, problem.n_q), "q_ref_traj")
        qd_ref = as_array(qd_ref_traj, (H + 1, problem.n_rate), "qd_ref_traj")
        F_hat = self._rigid.as_wrench(F_hat, "F_hat")
        theta = self.p if p is None else as_parameters(self._rigid, p)
        return np.concatenate([x, q_ref.ravel(), qd_ref.ravel(), F_hat, theta])

    def initial_guess(self, params: np.ndarray) -> np.ndarray:
        """A cold start from the nlpsol parameters ``params`` (:meth:`parameters`): the
        reference states and the model's reference torques (clipped).

        Parameters
        ----------
        params : ndarray
            The nlpsol parameters of :meth:`parameters`.
        """
        H, ns, n_w = self.horizon, self.n_x, self._rigid.n_wrench
        n_q, n_v = self.problem.n_q, self.problem.n_rate
        params = as_vector(params, self.n_p, "params")
        k = ns + (n_q + n_v) * (H + 1)
        q_ref = params[ns : ns + n_q * (H + 1)].reshape(H + 1, n_q).T
        qd_ref = params[ns + n_q * (H + 1) : k].reshape(H + 1, n_v).T
        X = np.vstack([q_ref, qd_ref])[self.problem.state_index]
        X[:, 0] = params[:ns]
        U = np.clip(
            np.array(self.tau_ref(q_ref, qd_ref, params[k : k + n_w], params[k + n_w :])),
            -self.torque_limit[:, None],
            self.torque_limit[:, None],
        )
        return np.concatenate([X.T.ravel(), U.T.ravel()])

    def _shift(self, w: np.ndarray) -> np.ndarray:
        H, n, ns = self.horizon, self.n_u, self.n_x
        X = w[: ns * (H + 1)].reshape(H + 1, ns)
        U = w[ns * (H + 1) :].reshape(H, n)
        X = np.vstack([X[1:], X[-1:]])
        U = np.vstack([U[1:], U[-1:]])
        return np.concatenate([X.ravel(), U.ravel()])

    def solve(self, x, q_ref_traj, qd_ref_traj, F_hat=None, p=None) -> dict[str, np.ndarray]:
        """Solve once (warm started) and return ``tau`` (n,), ``X`` (H+1, 2n), ``U`` (H, n), ``cost``.

        The arrays ``q_ref_traj`` and ``qd_ref_traj`` have shape ``(horizon + 1, n)``: the
        reference at ``t, t + dt, ..., t + H dt``; ``p`` the inertial parameters of the
        prediction (default :attr:`p`).  A failed solve raises
        :class:`~casadi_manip.SolverError` whatever :attr:`on_failure` is (there is no plan to
        hold), after resetting the warm start.

        Parameters
        ----------
        x : array_like, shape (2 n,)
            The measured state, interleaved (Eq. 37); a wheeled robot's ``(q, nu)``.
        q_ref_traj, qd_ref_traj : array_like, shape (horizon + 1, n)
            The reference positions and velocities at ``t, t + dt, ..., t + H dt``; a wheeled
            robot's ``(horizon + 1, n_q)`` positions and ``(horizon + 1, n_nu)``
            pseudo-velocities.
        F_hat : array_like, shape (n_wrench,), optional
            The wrench estimate the prediction assumes [N, N m], 6 per tool; default zeros.
        p : array_like, optional
            The inertial parameters of the prediction; default :attr:`p`.
        """
        return self._solve(self.parameters(x, q_ref_traj, qd_ref_traj, F_hat, p), "NMPC.solve")

    def _solve(self, params: np.ndarray, caller: str) -> dict[str, np.ndarray]:
        """:meth:`solve` from the nlpsol parameters; sets :attr:`last_status`."""
        ns = self.n_x
        w0 = self.initial_guess(params) if self._w is None else self._shift(self._w)
        w0[:ns] = params[:ns]
        name = self.solver.name()
        t0 = time.perf_counter()
        try:
            out, why = (
                self.solver(
                    x0=w0,
                    p=params,
                    lbx=self.lbw,
                    ubx=self.ubw,
                    lbg=0,
                    ubg=0,
                    lam_x0=self._lam_w,
                    lam_g0=self._lam_g,
                ),
                "",
            )
        except RuntimeError as exc:  # a solver option such as error_on_fail=True makes the nlpsol raise
            out, why = None, casadi_reason(exc)
        self.solve_times.append(time.perf_counter() - t0)
        stats = self.solver.stats()
        status, iteration = str(stats.get("return_status", "unknown")), stats.get("iter_count")
        iteration = None if iteration is None else int(iteration)
        finite = False
        if out is not None:
            w, cost = np.array(out["x"]).ravel(), float(out["f"])
            finite = bool(np.all(np.isfinite(w)) and np.isfinite(cost))
            why = why or ("" if finite else "its solution is not finite")
        ok = finite and bool(stats.get("success", False))
        self.successes.append(ok)
        self.last_status = StepStatus(ok, status, iteration, name)
        if not ok:
            self._cold_start()
            steps = (
                "" if iteration is None else f" after {iteration} iteration{'s' if iteration != 1 else ''}"
            )
            raise SolverError(
                f"{caller}: {name} did not solve the tracking problem (status {status!r}{steps}"
                f"{'; ' + why if why else ''}) at the given {', '.join(_SOLVE_INPUTS)}: no torque is returned and "
                "the next step starts from the reference (NMPC(..., on_failure='hold') holds the last good torque "
                "and returns the status instead)",
                solver=name,
                status=status,
                iteration=iteration,
                inputs=self._inputs(params),
            )
        self._w = w
        self._lam_w = np.array(out["lam_x"]).ravel()
        self._lam_g = np.array(out["lam_g"]).ravel()
        return self._unpack(w, cost)

    def _inputs(self, params: np.ndarray) -> dict[str, np.ndarray]:
        """The step's inputs by name, from the nlpsol parameters (for a SolverError)."""
        H, n_q, n_v = self.horizon, self.problem.n_q, self.problem.n_rate
        cuts = np.cumsum([self.n_x, n_q * (H + 1), n_v * (H + 1), self._rigid.n_wrench])
        x, q_ref, qd_ref, F_hat, theta = np.split(params.copy(), cuts)
        return dict(
            zip(
                _SOLVE_INPUTS,
                (x, q_ref.reshape(H + 1, n_q), qd_ref.reshape(H + 1, n_v), F_hat, theta),
                strict=False,
            )
        )

    def _unpack(self, w: np.ndarray, cost: float) -> dict[str, np.ndarray]:
        H, n, ns = self.horizon, self.n_u, self.n_x
        U = np.clip(w[ns * (H + 1) :].reshape(H, n), -self.torque_limit, self.torque_limit)
        return {"tau": U[0].copy(), "X": w[: ns * (H + 1)].reshape(H + 1, ns), "U": U, "cost": cost}

    def step(self, x, q_ref_traj, qd_ref_traj, F_hat=None, p=None):
        """The torque to apply now (n,) [N m]: the first input of :meth:`solve`.

        With ``on_failure="raise"`` (the default) the torque alone; a failed solve raises
        :class:`~casadi_manip.SolverError`.  With ``on_failure="hold"`` the pair
        ``(u, status)`` at every step, ``status`` a :class:`StepStatus`: after a failed solve
        ``u`` is the torque of the last successful step (zeros if none since the controller was
        built or reset) and ``status.success`` is False.

        Parameters
        ----------
        x : array_like, shape (2 n,)
            The measured state, interleaved (Eq. 37); a wheeled robot's ``(q, nu)``.
        q_ref_traj, qd_ref_traj : array_like, shape (horizon + 1, n)
            The reference positions and velocities at ``t, t + dt, ..., t + H dt``; a wheeled
            robot's ``(horizon + 1, n_q)`` positions and ``(horizon + 1, n_nu)``
            pseudo-velocities.
        F_hat : array_like, shape (n_wrench,), optional
            The wrench estimate the prediction assumes [N, N m], 6 per tool; default zeros.
        p : array_like, optional
            The inertial parameters of the prediction; default :attr:`p`.
        """
        params = self.parameters(x, q_ref_traj, qd_ref_traj, F_hat, p)
        try:
            tau = self._solve(params, "NMPC.step")["tau"]
        except SolverError:
            if self.on_failure == "raise":
                raise
            return self._hold.copy(), self.last_status
        self._hold = tau.copy()
        return (tau, self.last_status) if self.on_failure == "hold" else tau

    # ------------------------------------------------------------ code generation
    def codegen_function(self, name: str = "nmpc_step") -> ca.Function:
        """The same problem on ``sqpmethod`` + ``qrqp`` as one code-generatable Function.

        ``nmpc_step(x, q_ref, qd_ref, F_hat, w0, lam_w0, lam_g0, p) -> (tau, w, lam_w, lam_g, cost)``
        with ``q_ref, qd_ref`` of shape ``(n, H + 1)`` (columns are time), the warm start
        ``w0`` (``n_w``), ``lam_w0`` (``n_w``), ``lam_g0`` (``n_g``) from the previous call
        (:meth:`shift` them) and the inertial parameters ``p`` last (:attr:`p` for the nominal
        model).  Generate and compile it with
        ``casadi_manip.codegen.compile_functions([fn], flags=("-O1", "-fPIC"))``: CasADi's
        generated solver code does not pass the project's ``-Wall -Wextra -Werror``.

        Parameters
        ----------
        name : str
            The Function's name (a C identifier).
        """
        if not (isinstance(name, str) and name.isidentifier()):
            raise ValueError(f"name must be an identifier (letters, digits, underscores), got {name!r:.60}")
        sqp = self._nlpsol(name + "_sqp", "sqpmethod", dict(_SQP), ca.MX)
        H, n, ns = self.horizon, self.n_u, self.n_x
        x0, F_hat = ca.MX.sym("x", ns), ca.MX.sym("F_hat", self._rigid.n_wrench)
        theta = ca.MX.sym("p", self._rigid.n_params)
        q_ref = ca.MX.sym("q_ref", self.problem.n_q, H + 1)
        qd_ref = ca.MX.sym("qd_ref", self.problem.n_rate, H + 1)
        w0, lam_w0, lam_g0 = (
            ca.MX.sym("w0", self.n_w),
            ca.MX.sym("lam_w0", self.n_w),
            ca.MX.sym("lam_g0", self.n_g),
        )
        p = ca.vertcat(x0, ca.vec(q_ref), ca.vec(qd_ref), F_hat, theta)
        out = sqp(x0=w0, p=p, lbx=self.lbw, ubx=self.ubw, lbg=0, ubg=0, lam_x0=lam_w0, lam_g0=lam_g0)
        w = out["x"]
        tau = ca.fmin(ca.fmax(w[ns * (H + 1) : ns * (H + 1) + n], -self.torque_limit), self.torque_limit)
        return ca.Function(
            name,
            [x0, q_ref, qd_ref, F_hat, w0, lam_w0, lam_g0, theta],
            [tau, w, out["lam_x"], out["lam_g"], out["f"]],
            ["x", "q_ref", "qd_ref", "F_hat", "w0", "lam_w0", "lam_g0", "p"],
            ["tau", "w", "lam_w", "lam_g", "cost"],
        )

    def shift(self, w) -> np.ndarray:
        """A solution ``w`` moved one sample ahead (the last state and input repeated): a warm start.

        Parameters
        ----------
        w : array_like, shape (n_w,)
            A solution of :meth:`solve`.
        """
        return self._shift(as_vector(w, self.n_w, "w"))


@dataclasses.dataclass
class NMPCResult:
    """A closed NMPC loop sampled every ``dt`` (SI units; rad or m per joint), ``n`` joints.

    ``t`` has shape ``(K + 1,)``; ``q, qd, q_ref, qd_ref`` ``(K + 1, n)``; ``F_hat`` (the
    estimate given to the NMPC) and ``wrench`` (the true one) ``(K + 1, 6)`` (``(K + 1, 6 k)``
    for ``k`` tools, as ``wrench`` has them); ``tau``
    ``(K, n)``, held on ``[t[k], t[k+1])``; ``solve_times`` and ``solver_success`` ``(K,)``.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray
    tau: np.ndarray
    F_hat: np.ndarray
    wrench: np.ndarray
    solve_times: np.ndarray
    solver_success: np.ndarray
    estimator: str = ""
    model: str = ""
    joint_names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        self.t = t = real_array(self.t, "t")
        q = real_array(self.q, "q")
        if t.ndim != 1 or t.size < 1 or q.ndim != 2:
            raise ValueError(
                f"t must have shape (K + 1,) and q (K + 1, n), got shapes {t.shape} and {q.shape}"
            )
        K, n = t.size - 1, q.shape[1]
        columns = np.shape(real_array(self.wrench, "wrench"))
        n_w = columns[1] if len(columns) == 2 and columns[1] > 0 and columns[1] % 6 == 0 else 6
        shapes = {
            "q": (K + 1, n),
            "qd": (K + 1, n),
            "q_ref": (K + 1, n),
            "qd_ref": (K + 1, n),
            "tau": (K, n),
            "F_hat": (K + 1, n_w),
            "wrench": (K + 1, n_w),
            "solve_times": (K,),
        }
        for key, shape in shapes.items():
            value = getattr(self, key)
            empty = shape[0] == 0 and isinstance(value, (np.ndarray, list, tuple)) and len(value) == 0
            setattr(self, key, np.zeros(shape) if empty else as_array(value, shape, key))
        success = np.asarray(as_instance(self.solver_success, (np.ndarray, list, tuple), "solver_success"))
        if success.shape != (K,) or (K and success.dtype != bool):
            raise ValueError(f"solver_success must be {K} booleans, got {success!r:.60}")
        self.solver_success = success.astype(bool)
        for key in ("estimator", "model"):
            as_instance(getattr(self, key), str, key)
        self.joint_names = tuple(str(j) for j in as_instance(self.joint_names, (tuple, list), "joint_names"))

    @property
    def joint_error(self) -> np.ndarray:
        """``e = q - q_ref``, shape ``(K + 1, n)``."""
        return self.q - self.q_ref

    def _after(self, t_from) -> np.ndarray:
        """The samples with ``t >= t_from`` (at least one, else ``ValueError`` naming ``t_from``)."""
        t_from = as_float(t_from, "t_from")
        mask = np.asarray(self.t) >= t_from - 1e-12
        if not mask.any():
            raise ValueError(f"t_from = {t_from:g} s is after the last sample ({np.asarray(self.t)[-1]:g} s)")
        return mask

    def rms_error(self, t_from: float = 0.0) -> float:
        """RMS over ``t >= t_from`` of the joint-error norm ``|e(t)|``.

        Parameters
        ----------
        t_from : float
            Start of the window [s] (default 0).
        """
        return float(np.sqrt(np.mean(np.sum(self.joint_error[self._after(t_from)] ** 2, axis=1))))

    def max_error(self, t_from: float = 0.0) -> float:
        """Largest ``|e(t)|`` over ``t >= t_from``.

        Parameters
        ----------
        t_from : float
            Start of the window [s] (default 0).
        """
        return float(np.linalg.norm(self.joint_error[self._after(t_from)], axis=1).max())

    def as_dict(self) -> dict[str, Any]:
        """Every field as JSON-serialisable Python."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            out[f.name] = (
                value.tolist()
                if isinstance(value, np.ndarray)
                else (list(value) if isinstance(value, tuple) else value)
            )
        return out


def _estimator(robot, estimator, gains: dict | None) -> tuple[str, Controller | None]:
    """The estimator's name and its law (``None`` for ``"none"`` and ``"true"``)."""
    gains = {} if gains is None else as_instance(gains, dict, "estimator_gains")
    if isinstance(estimator, Controller):
        name, law = estimator.name, estimator
    elif isinstance(estimator, str) and estimator in ("none", "true"):
        return estimator, None
    elif isinstance(estimator, str):
        from ..control import CONTROLLERS, make_controller

        if estimator not in CONTROLLERS:
            raise ValueError(
                f"estimator: unknown controller {estimator!r:.60}; expected 'none', 'true', a Controller "
                f"or one of {', '.join(map(repr, CONTROLLERS))}"
            )
        defaults = {"Gam": adaptive_gamma(robot)} if estimator == "adaptive" else {}
        name, law = estimator, make_controller(estimator, robot, **{**defaults, **gains})
    else:
        raise ValueError(
            f"estimator must be 'none', 'true', a controller name or a Controller, got {estimator!r}"
        )
    if name == "momentum_observer" or law.n_z != robot.n_wrench:
        raise ValueError(
            f"estimator {name!r}: its state must be a wrench estimate ({robot.n_wrench} entries, 6 per "
            "tool) updated without "
            "its own torque; the momentum observer integrates the torque it would apply, not the "
            "NMPC's"
        )
    if law.function.size1_in(1) != robot.n_dof:
        raise ValueError(
            f"the estimator was built for {law.function.size1_in(1)} joints, the robot has {robot.n_dof}"
        )
    return name, law


def _held_torque(robot, law: Controller | None) -> Controller:
    """The plant's input during one sample as a controller of the shared signature: the NMPC
    torque ``u`` held (zero-order hold), carried in its parameters ``p = (u, p_law)``, and the
    estimator's state ``z`` (its ``zdot`` and ``F_hat``; without a law ``z = F_hat`` is held)."""
    n, n_w = robot.n_dof, robot.n_wrench
    n_law = 0 if law is None else int(np.size(law.p0))
    sym = ca.SX.sym
    s = LawSymbols(
        sym("t"),
        sym("q", n),
        sym("qd", n),
        sym("z", n_w),
        sym("q_ref", n),
        sym("qd_ref", n),
        sym("qdd_ref", n),
        sym("F", n_w),
        sym("p", n + n_law),
    )
    u = s.p[:n]
    if law is None:
        zdot, F_hat = ca.SX.zeros(n_w), s.z
        p_law0 = np.zeros(0)
    else:
        _, zdot, F_hat = law.function(s.t, s.q, s.qd, s.z, s.q_ref, s.qd_ref, s.qdd_ref, s.F, s.p[n:])
        p_law0 = np.asarray(law.p0, dtype=float)
    fn = s.function("nmpc_held_torque", u, zdot, F_hat)
    return Controller("nmpc_held_torque", fn, {}, np.zeros(n_w), np.concatenate([np.zeros(n), p_law0]))


def simulate_nmpc(
    robot,
    reference: Signal,
    wrench=None,
    *,
    estimator="adaptive",
    t_final: float = 1.0,
    dt: float = 0.01,
    horizon: int = 10,
    q0=None,
    qd0=None,
    F_hat0=None,
    plant=None,
    plant_substeps: int = 10,
    nmpc: NMPC | None = None,
    estimator_gains: dict | None = None,
    p=None,
    p_plant=None,
    **nmpc_options,
) -> NMPCResult:
    """Close the loop of an :class:`NMPC` on the true plant.

    At every sample ``t_k = k dt`` the NMPC gets the measured state, the reference at
    ``t_k, ..., t_k + H dt`` and the current ``F_hat``; its torque is held over
    ``[t_k, t_k + dt)`` while the plant (and the estimator) are integrated by
    ``plant_substeps`` fixed RK4 steps of
    :func:`~casadi_manip.simulate.closed_loop.closed_loop_rhs`, with the true wrench acting.

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The NMPC's prediction model (and the plant, unless ``plant`` is given).
    reference : Signal
        ``t -> (q_ref, qd_ref, qdd_ref)`` of ``n`` joints, e.g.
        :func:`casadi_manip.paper.eq59_reference` for the paper's robot or
        :func:`casadi_manip.simulate.signals.reference` for any.
    wrench : Signal or array_like, optional
        The true wrench on the plant: a :class:`~casadi_manip.simulate.signals.Signal`
        (e.g. :func:`~casadi_manip.paper.pulse_eq64`) or a constant vector (6 entries per tool);
        default none.
    estimator : str or Controller, default "adaptive"
        Where ``F_hat`` comes from: ``"none"`` (held at ``F_hat0``, zeros by default),
        ``"true"`` (the true wrench at the sample, an oracle), or a control law whose state
        ``z`` is a wrench estimate -- a name for :func:`~casadi_manip.control.make_controller`
        (``"adaptive"``: Eq. 57, ``F_hat' = -Gamma^-1 J s``, with Gamma :func:`adaptive_gamma`
        unless ``estimator_gains`` gives ``Gam``) or a :class:`Controller`.  Only the law's
        ``zdot`` and ``F_hat`` outputs are used (integrated along the plant); its torque is not.
    t_final, dt : float
        Duration and sample time [s].
    horizon : int
        NMPC horizon (ignored when ``nmpc`` is given).
    q0, qd0 : array_like, optional
        Initial state, default the reference at ``t = 0``.
    F_hat0 : array_like, optional
        Initial estimate, default zeros (not the robot's ``F_hat0`` gain, so that ``"none"``
        and an estimator start alike).
    plant : Robot or MobileManipulator, optional
        The true robot, default ``robot``.
    plant_substeps : int, default 10
        RK4 steps of the plant per sample.
    nmpc : NMPC, optional
        A controller built beforehand (its ``dt`` must equal ``dt``); it is reset first.
    estimator_gains : dict, optional
        Gains of the estimator law (passed to ``make_controller``).
    p : array_like, optional
        The inertial parameters of the prediction model (and of the estimator's model, when
        it is a law of ``robot``); default the NMPC's :attr:`NMPC.p` (the nominal ones).
    p_plant : array_like, optional
        The inertial parameters of the plant, default its nominal ones.
    **nmpc_options
        Passed to :class:`NMPC` (``Q``, ``R``, ``torque_limit``, ``solver``, ``on_failure``, ...).

    Returns
    -------
    NMPCResult
        ``solver_success`` records every step's success.

    Raises
    ------
    SolverError
        When a step's solve fails and the NMPC's ``on_failure`` is ``"raise"`` (the default):
        the loop stops at that sample (its time is in the message).  With ``on_failure="hold"``
        the loop goes on with the held torque (:class:`NMPC`) and ``solver_success`` is False
        at that step.

    Examples
    --------
    >>> import casadi_manip as cm
    >>> from casadi_manip.optimal import simulate_nmpc
    >>> from casadi_manip.paper import eq59_reference
    >>> res = simulate_nmpc(cm.MobileManipulator(), eq59_reference(), [2, 2, 2, 2, 2, 2], t_final=0.05, horizon=3)
    >>> res.q.shape, res.tau.shape, res.F_hat.shape, res.solve_times.shape
    ((6, 4), (5, 4), (6, 6), (5,))
    """
    if nmpc is None:
        check_keywords(
            nmpc_options, NMPC, "option", "simulate_nmpc (for NMPC)", exclude=("robot", "horizon", "dt")
        )
        nmpc = NMPC(robot, horizon=horizon, dt=dt, **nmpc_options)
    else:
        as_instance(nmpc, NMPC, "nmpc")
    return run_mpc_loop(
        robot,
        reference,
        wrench,
        nmpc,
        estimator=estimator,
        t_final=t_final,
        dt=dt,
        q0=q0,
        qd0=qd0,
        F_hat0=F_hat0,
        plant=plant,
        plant_substeps=plant_substeps,
        estimator_gains=estimator_gains,
        p=p,
        p_plant=p_plant,
    )


def run_mpc_loop(
    robot,
    reference: Signal,
    wrench,
    controller,
    *,
    estimator="adaptive",
    t_final: float = 1.0,
    dt: float = 0.01,
    q0=None,
    qd0=None,
    F_hat0=None,
    plant=None,
    plant_substeps: int = 10,
    estimator_gains: dict | None = None,
    p=None,
    p_plant=None,
) -> NMPCResult:
    """The sampled loop of a predictive controller on the true plant, shared by
    :func:`simulate_nmpc` and :func:`~casadi_manip.optimal.rti.simulate_rti`.

    ``controller`` has ``dt`` (equal to ``dt``), ``horizon``, ``p``, ``reset()``,
    ``step(x, q_ref, qd_ref, F_hat, p) -> u`` (``(u, status)`` if its ``on_failure`` is
    ``"hold"``) and the lists ``solve_times`` and ``successes``; the other arguments are those
    of :func:`simulate_nmpc`.  A controller that raises :class:`~casadi_manip.SolverError`
    stops the loop with that error, the sample time added to its message and its ``inputs``;
    one that holds is recorded in ``solver_success``.
    """
    as_robot(robot)
    missing = [
        a
        for a in ("dt", "horizon", "p", "reset", "step", "solve_times", "successes")
        if not hasattr(controller, a)
    ]
    if missing:
        raise ValueError(
            f"controller must be an NMPC or an RTI (a predictive controller), got "
            f"{type(controller).__name__} without {', '.join(missing)}"
        )
    plant = robot if plant is None else as_robot(plant, "plant")
    t_final, dt = as_positive(t_final, "t_final"), as_positive(dt, "dt")
    if dt > t_final:
        raise ValueError(f"dt must be in (0, t_final], got dt={dt!r}, t_final={t_final!r}")
    if abs(controller.dt - dt) > 1e-12 * max(1.0, dt):
        raise ValueError(
            f"dt: the controller must have the same dt: its dt is {controller.dt}, the loop's {dt}"
        )
    if plant.n_dof != robot.n_dof:
        raise ValueError(f"plant: the plant has {plant.n_dof} joints, the prediction model {robot.n_dof}")
    if plant.n_wrench != robot.n_wrench:
        raise ValueError(
            f"plant: the plant's wrench has {plant.n_wrench} entries, the prediction model's {robot.n_wrench} "
            "(6 per tool)"
        )
    reference = as_reference_signal(reference, robot.n_dof)
    plant_substeps = as_int(plant_substeps, "plant_substeps")
    H, n, ns, n_w = controller.horizon, plant.n_dof, plant.n_state, plant.n_wrench
    K = max(1, round(t_final / dt))
    # per sample: the state (the list and the stacked copy), the torque, two wrenches, the two
    # references (CasADi's and numpy's copies), and about 600 bytes of Python objects
    check_memory(
        float(K + 1) * (8.0 * (2 * (ns + n_w) + 5 * n + 2 * n_w) + 600.0),
        f"dt={dt:g} with t_final={t_final:g}",
        "use a larger dt or a shorter t_final",
    )
    name, law = _estimator(robot, estimator, estimator_gains)
    F_true = as_wrench_signal(wrench, "wrench", plant)
    holding = getattr(controller, "on_failure", "raise") == "hold"
    controller.reset()
    p_model = controller.p if p is None else as_parameters(robot, p)
    pp = as_parameters(plant, p_plant, "p_plant")
    r0 = reference(0.0)
    q0 = as_vector(r0[0] if q0 is None else q0, n, "q0")
    qd0 = as_vector(r0[1] if qd0 is None else qd0, n, "qd0")
    z = robot.as_wrench(F_hat0, "F_hat0")

    # The sample step of plant and estimator, built once: plant_substeps RK4 steps of the one
    # closed-loop right-hand side, the "controller" being the held torque and the estimator.
    held = _held_torque(robot, law)
    if law is None:
        p_law = np.zeros(0)
    else:
        p_law = (
            p_model
            if (p is not None and np.size(law.p0) == p_model.size)
            else np.asarray(law.p0, dtype=float)
        )
    t, X = ca.SX.sym("t"), ca.SX.sym("X", ns + n_w)
    Pp, Pc = ca.SX.sym("p_plant", plant.n_params), ca.SX.sym("p_controller", held.p0.size)
    h = dt / plant_substeps

    def rhs(time_, state, lo, hi):
        inside = read_inside(time_, lo, hi)
        return closed_loop_rhs(
            plant,
            held,
            inside,
            state,
            Pp,
            Pc,
            reference.function(inside),
            F_true.function(inside),
            ca.DM.zeros(n_w),
        )[0]

    rk4 = ca.Function("mpc_plant_rk4", [X, t, Pp, Pc], [rk4_step(rhs, t, X, h)])
    sample = rk4.mapaccum("mpc_plant_sample", plant_substeps)
    q_r, qd_r, qdd_r = reference.function(t)
    F_hat_of = ca.Function(
        "mpc_estimate",
        [t, X, Pc],
        [held.function(t, X[0:ns:2], X[1:ns:2], X[ns:], q_r, qd_r, qdd_r, ca.DM.zeros(n_w), Pc)[2]],
    )
    ref_map = reference.function.map(H + 1)
    wrench_at = F_true.function

    state = np.concatenate([np.column_stack([q0, qd0]).ravel(), z])
    ts = dt * np.arange(K + 1)
    Xs, taus, F_hats, F_trues = [state], [], [], []
    n_times = len(controller.solve_times)
    times = h * np.arange(plant_substeps)[None, :]
    for k in range(K + 1):
        tk = ts[k]
        F_now = np.array(wrench_at(min(tk + EDGE, t_final))).ravel()
        F_trues.append(F_now)
        pc = np.concatenate([np.zeros(n), p_law])
        F_hats.append(F_now if name == "true" else np.array(F_hat_of(tk, state, pc)).ravel())
        if k == K:
            break
        q_r, qd_r, _ = (np.array(o).T for o in ref_map(tk + dt * np.arange(H + 1)[None, :]))
        try:
            u = controller.step(state[:ns], q_r, qd_r, F_hats[-1], p_model)
        except SolverError as exc:
            raise SolverError(
                f"the closed loop at the sample t = {tk:.6g} s: {exc}",
                solver=exc.solver,
                status=exc.status,
                iteration=exc.iteration,
                inputs={**exc.inputs, "t": tk},
            ) from None
        if holding:
            u, _ = u
        taus.append(u)
        pc = np.concatenate([u, p_law])
        out = np.array(sample(state, tk + times, pp, pc))
        state = out[:, -1]
        if not np.all(np.isfinite(state)) or np.abs(state).max() > 1e6:
            raise SimulationError(
                f"the predictive control loop diverged (a state non-finite or beyond 1e6) at "
                f"t = {ts[k + 1]:.4g} s; try a smaller dt, more plant_substeps or other weights",
                "mpc_plant_sample",
                ("t", "X"),
            )
        Xs.append(state)
    S = np.array(Xs)
    refs = [np.array(o).T for o in reference.function.map(K + 1)(ts[None, :])]
    return NMPCResult(
        t=ts,
        q=S[:, 0:ns:2],
        qd=S[:, 1:ns:2],
        q_ref=refs[0],
        qd_ref=refs[1],
        tau=np.array(taus),
        F_hat=np.array(F_hats),
        wrench=np.array(F_trues),
        solve_times=np.array(controller.solve_times[n_times:]),
        solver_success=np.array(controller.successes[n_times:]),
        estimator=name,
        model=plant.model,
        joint_names=tuple(plant.joint_names),
    )
