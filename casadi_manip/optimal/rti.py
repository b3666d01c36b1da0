"""Real-time iteration (RTI) NMPC: one Gauss-Newton SQP step per sample, split into a
preparation and a feedback phase, code-generated as heap-free C.

:class:`RTI` poses the tracking problem of :class:`~casadi_manip.optimal.NMPC` (the same
:class:`~casadi_manip.optimal.problem.TrackingProblem`, ``RTI.from_problem(problem)``: same
weights, same torque reference ``tau^ref`` from ``inverse_dynamics`` with ``F_hat``, same
multiple-shooting grid of ``horizon`` RK4 intervals of ``dt`` on the model's
``state_derivative``, same box ``|u_k| <= torque_limit``) but, as Diehl's real-time
iteration, takes a single SQP step per sample from the previous solution shifted by one
sample, instead of iterating to convergence:

* **preparation** (before the new state is known): along the shifted trajectory
  ``w = (x_0..x_H, u_0..u_{H-1})``, linearise every interval,
  ``dx_{k+1} = A_k dx_k + B_k du_k + d_k`` (``d_k`` the shooting gap), and run the Riccati
  recursion of the Gauss-Newton QP backwards over the stages
  (:mod:`~casadi_manip.optimal.riccati`): the affine policy ``du_k = K_k dx_k + k_k`` of the
  unconstrained QP, ``O(H)`` stage operations;
* **feedback** (when the state ``x`` arrives): ``dx_0 = x - x_0``, roll the policy out (the
  unconstrained minimiser), solve the box QP if that violates a bound, apply ``u_0 + du_0``,
  expand the new trajectory and shift it for the next sample.

The Jacobians ``A_k, B_k`` are those of the RK4 map itself (internal numerical
differentiation: :func:`~casadi_manip.simulate.closed_loop.rk4_step` applied to the state
and its variational equation), with the continuous Jacobian the model's ``linearization``
(from ``inverse_dynamics``: ``d qdd / d(q, qd) = -M^-1 d ID / d(q, qd)`` at
``qdd = FD(q, qd, tau)`` and ``d qdd / d tau = M^-1``; :func:`interval_linearization`).  Exact,
and for the UR5 3.9e4 operations per interval against 2.5e5 when AD differentiates RK4 of
``forward_dynamics`` (whose C took 0.5 ms per interval and minutes to compile).

**A wheeled base** (:class:`~casadi_manip.model.wheeled.WheeledRobot`) is taken through the same
problem, as :class:`~casadi_manip.optimal.NMPC` takes it: the state ``x = (q, nu)`` (not
interleaved), the reference ``(q_ref, nu_ref)``, the torques of the wheels and the arm, the torque
reference :attr:`~casadi_manip.optimal.problem.TrackingProblem.torque_reference`; each interval is
an RK4 step of the reduced dynamics (the wheels roll without slipping by construction), its
Jacobians by AD of that step.  ``Q_terminal="lqr"`` is refused for it, and :func:`simulate_rti`
closes the loop of a fixed-base robot only.  Everything else, the generated C included, is the
same, sized by the problem (``2n`` is ``n_x = n_q + n_nu``, ``n`` is ``n_act``).

**The QP** has only box constraints on the torques.  It is kept on its stage structure and
solved in one of two ways, through a ``Function.conditional`` so that the generated C runs one
branch: the rollout of the Riccati policy is the solution whenever it respects the bounds -- the
usual case when tracking; only when it violates one, at most ``max_qp_iterations`` iterations of
an active-set method solve the box QP (:func:`~casadi_manip.optimal.riccati.box_qp`: block
principal pivoting, each iteration one Riccati sweep with the active torques fixed at their
bounds and two rollouts, warm started with the active set of the previous sample, the torques of
``w`` at a limit).  That bounds the work of a step (a real-time loop needs a worst case):
measured on the UR5 from 0.3 rad off, at most 4 iterations (``docs/nmpc.md``).  If the cap is
reached before the QP is solved, the step's status is ``"qp_capped"`` and the torques are the
**fallback**: of the iterates clipped to the box, the unconstrained minimiser's included, the one
of least QP cost -- within the bounds, never costlier than the projected unconstrained step, but
not the QP's solution (the class's Notes say what a step returns then).
The same QP condensed onto the torques (:meth:`RTI.condensed_qp`, dense ``n H x n H``) costs
``O(H^2)`` block products and a factorisation of ``(n H)^3``: the RTI used it before, 1.7 and 2.3
times slower per step on the UR5 at N = 10 and 20 (``docs/nmpc.md``); it stays as the reference the
tests check the Riccati recursion against, and for another QP solver.
CasADi's active-set ``qrqp``, used before that, has no cap in C (its generated code returns an
error at its iteration limit instead of the iterate).  HPIPM (``ca.conic(..., "hpipm")``, in the
CasADi 3.8.2 wheel) is the structure-exploiting solver of acados, but it is not used: its
generated C calls ``malloc`` five times per solve (``d_ocp_qp_*_memsize`` then ``malloc``), needs
``libhpipm`` and ``libblasfeo`` at link time, and called from an MX Function that does not request
every output it crashes (a null output pointer, CasADi 3.8.2).  The Riccati recursion here is
SX stage Functions called by ``mapaccum``: it uses only the work arrays, and the generated step
allocates nothing.

**A 1 kHz loop** is ``dt = 1e-3``: ten intervals of 1 ms cover only 10 ms, so the default
weights, set for the NMPC's 0.1 s, need a terminal cost for the rest:
``Q_terminal="lqr"`` is the cost-to-go of the discrete LQR of the model linearised at home
(:func:`lqr_terminal_weight`, the infinite-horizon tail of the same stage cost).

**Code generation.**  :meth:`RTI.codegen_functions` returns the named Functions

* ``nmpc_rti_step(x, w, ref, F_hat, p) -> (u0, w_next, qp_status, qp_iterations)`` -- the
  whole sample;
* ``nmpc_rti_preparation(w, ref, F_hat, p) -> qp`` and
  ``nmpc_rti_feedback(x, w, qp) -> (u0, w_next, qp_status, qp_iterations)`` -- the same sample in
  its two phases (``qp`` a packed vector, :attr:`RTI.n_qp` entries);
* ``nmpc_rti_initial_guess(x, ref, F_hat, p) -> w`` -- a cold start from the reference;

with ``x`` the measured interleaved state (``2n``; a wheeled robot's ``(q, nu)``), ``w`` the linearisation trajectory
(:attr:`RTI.n_w` entries: the states column by column, then the torques, as in
:class:`~casadi_manip.optimal.NMPC`; pass the previous ``w_next``), ``ref`` the reference
states ``(2n, H + 1)`` (interleaved, at ``t, t + dt, ..., t + H dt``), ``F_hat`` (6 per tool) and the
inertial parameters ``p`` of the prediction model last.  ``qp_status`` says which torques the
step and the feedback wrote: :data:`QP_UNCONSTRAINED` (0, the unconstrained minimiser),
:data:`QP_SOLVED` (1, the box QP solved by the active-set iterations) or :data:`QP_CAPPED` (2,
the cap reached: the fallback) -- a caller must look at it; ``qp_iterations`` is the count of
active-set iterations (at most ``max_qp_iterations``).  Each function returns 0 (the QP has no
failure of its own any more); NaN or inf in ``u0`` or ``w_next`` mean the linearisation
overflowed.
:meth:`RTI.compile` builds them with :func:`casadi_manip.codegen.compile_functions`.
``benchmarks/nmpc_rti.py`` times them in C on recorded closed loops (``docs/nmpc.md``).
"""

from __future__ import annotations

import time
import weakref
from typing import Any

import casadi as ca
import numpy as np

from .._checks import (
    SolverError,
    as_array,
    as_instance,
    as_int,
    as_positive,
    as_vector,
    check_finite,
)
from ..control.base import as_robot, check_keywords, spd_gain
from ..simulate.signals import Signal
from ._guards import as_parameters, check_build
from .integrators import (
    BYTES_PER_INSTRUCTION,
    SECONDS_PER_INSTRUCTION,
    interval_linearization,
    linearization_size,
    rk4_interval,
)
from .nmpc import NMPCResult, StepStatus, run_mpc_loop
from .problem import TrackingProblem, state_weight
from .riccati import QP_CAPPED, QP_SOLVED, Horizon, box_qp  # noqa: F401 (QP_SOLVED: a qp_status, re-exported)

__all__ = ["DEFAULT_COMPILE_FLAGS", "RTI", "interval_linearization", "lqr_terminal_weight", "simulate_rti"]

#: Flags of :meth:`RTI.compile`: the project's strict warnings
#: (:data:`~casadi_manip.codegen.compiler.STRICT_FLAGS`) at ``-O2``.
DEFAULT_COMPILE_FLAGS = ("-O2", "-fPIC", "-Wall", "-Wextra", "-Werror", "-Wno-unused-parameter")

#: The default of ``max_qp_iterations``: the most active-set iterations of a step's QP (each one
#: masked Riccati sweep and two rollouts).  Measured on the UR5 (``benchmarks/nmpc_rti.py``,
#: ``docs/nmpc.md``): from 0.3 rad off at most 4 are needed at N = 10 and N = 20; a step that uses
#: all 10 costs about 3.6 times the median step at N = 10, 5.5 times at N = 20 (8 would give 3 times
#: at N = 10, but the 2-link arm of the tests needs 9 from 0.4 rad off).
DEFAULT_MAX_QP_ITERATIONS = 10
#: The largest ``max_qp_iterations`` accepted: the iterations are unrolled in the generated C.
MAX_QP_ITERATIONS = 1000
#: ``qp_status``, the third output of the generated step and feedback: the unconstrained
#: minimiser is within the bounds (0); the active-set iterations solved the QP
#: (:data:`~casadi_manip.optimal.riccati.QP_SOLVED`, 1) or the cap was reached and the fallback
#: applied (:data:`~casadi_manip.optimal.riccati.QP_CAPPED`, 2).
QP_UNCONSTRAINED = 0
_QP_OUTPUTS = ("qp_status", "qp_iterations")
#: Bytes of the problem's graph per stage of the horizon, plus per entry of a stage's data, and the
#: time to build one stage (measured on 2 cores, the paper's robot: 40 kB and 1.4 ms a stage from
#: H = 100 to 1000, 1.5 s for H = 1000); rounded up.
_BYTES_PER_STAGE, _BYTES_PER_STAGE_ENTRY, _SECONDS_PER_STAGE = 30000, 64, 2e-3
#: The inputs of :meth:`RTI.step`, carried by a SolverError.
_INPUT_NAMES = ("x", "q_ref_traj", "qd_ref_traj", "F_hat", "p")

_WHEELED_LINEARIZATIONS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _wheeled_linearization_size(model) -> float:
    """The instructions of :func:`_wheeled_linearization`, estimated before it is built: the RK4
    step and one forward sweep of it per column of ``(A, B)``; 0 once it is cached."""
    if model in _WHEELED_LINEARIZATIONS:
        return 0.0
    n_x, n_u = model.n_q + model.n_nu, model.n_act
    return 4.0 * (1 + n_x + n_u) * model.functions["state_derivative"].n_instructions()


def _wheeled_linearization(model) -> ca.Function:
    """``rti_interval(x, u, h, F, p) -> (x_next, A, B)`` of a
    :class:`~casadi_manip.model.wheeled.WheeledRobot`, as
    :func:`~casadi_manip.optimal.integrators.interval_linearization` of a fixed-base robot: one RK4
    step of the reduced dynamics (:func:`~casadi_manip.optimal.integrators.rk4_interval`, one
    substep) and the exact Jacobians of that step, here by AD of it (an SX Function, cached per
    model)."""
    if model not in _WHEELED_LINEARIZATIONS:
        step = rk4_interval(model, 1)
        x, u, h = ca.SX.sym("x", step.numel_in(0)), ca.SX.sym("u", step.numel_in(1)), ca.SX.sym("h")
        F, p = ca.SX.sym("F", step.numel_in(3)), ca.SX.sym("p", step.numel_in(4))
        x_next = step(x, u, h, F, p)
        _WHEELED_LINEARIZATIONS[model] = ca.Function(
            "rti_interval",
            [x, u, h, F, p],
            [x_next, ca.densify(ca.jacobian(x_next, x)), ca.densify(ca.jacobian(x_next, u))],
            ["x", "u", "h", "F", "p"],
            ["x_next", "A", "B"],
            {"cse": True},
        )
    return _WHEELED_LINEARIZATIONS[model]


def lqr_terminal_weight(robot, dt: float, Q, R, q=None, p=None) -> np.ndarray:
    """The cost-to-go ``P`` (``2n x 2n``) of the discrete LQR of the RK4 step of ``dt``
    linearised at rest at ``q`` (default ``robot.q_home``) holding gravity:
    ``P = Q + A^T P A - A^T P B (R + B^T P B)^-1 B^T P A`` (the structure-preserving doubling
    algorithm), the stage cost ``x^T Q x + u^T R u`` summed over an infinite horizon -- a
    terminal weight for a horizon shorter than the motion (``Q_terminal="lqr"`` of :class:`RTI`).

    Examples
    --------
    >>> import numpy as np, casadi_manip as cm
    >>> from casadi_manip.optimal.rti import lqr_terminal_weight
    >>> P = lqr_terminal_weight(cm.MobileManipulator(), 1e-3, np.eye(8), np.eye(4))
    >>> P.shape, bool(np.all(np.linalg.eigvalsh(P) >= 1 - 1e-9))
    ((8, 8), True)
    """
    n = as_robot(robot).n_dof
    dt = as_positive(dt, "dt")
    Q, R = state_weight(Q, n, "Q"), spd_gain(R, n, "R")
    q = np.asarray(robot.q_home, dtype=float) if q is None else as_vector(q, n, "q")
    p = as_parameters(robot, p)
    x = np.zeros(2 * n)
    x[0::2] = q
    u = np.array(robot.functions["gravity_vector"](q, p)).ravel()
    _, A, B = (np.array(v) for v in interval_linearization(robot)(x, u, dt, np.zeros(robot.n_wrench), p))
    Ak, G, Hk, eye = A, B @ np.linalg.solve(R, B.T), Q.copy(), np.eye(2 * n)
    for _ in range(100):
        W = np.linalg.solve(eye + G @ Hk, eye)
        Ak, G, H_next = Ak @ W @ Ak, G + Ak @ W @ G @ Ak.T, Hk + Ak.T @ Hk @ W @ Ak
        done = np.abs(H_next - Hk).max() <= 1e-12 * max(1.0, np.abs(H_next).max())
        Hk = (H_next + H_next.T) / 2
        if done:
            break
    else:
        raise ValueError(
            "Q_terminal='lqr': the Riccati equation of the linearised model did not converge "
            "(is Q positive definite?)"
        )
    if not np.all(np.isfinite(Hk)):
        raise ValueError(
            "Q_terminal='lqr': the Riccati equation of the linearised model has no finite solution"
        )
    return Hk


def _rti_options(record, max_qp_iterations) -> tuple[bool, int]:
    """``record`` and ``max_qp_iterations`` of :class:`RTI`, checked."""
    if not isinstance(record, (bool, np.bool_)):
        raise ValueError(f"record must be True or False, got {record!r:.60}")
    return bool(record), as_int(max_qp_iterations, "max_qp_iterations", maximum=MAX_QP_ITERATIONS)


def _status(u0: np.ndarray, w: np.ndarray, qp_status: np.ndarray) -> str:
    """The status of a step from its outputs: ``"non_finite"``, ``"qp_capped"`` or ``"solved"``."""
    if not (np.all(np.isfinite(u0)) and np.all(np.isfinite(w)) and np.all(np.isfinite(qp_status))):
        return "non_finite"
    return "qp_capped" if qp_status[0] == QP_CAPPED else "solved"


class RTI:
    """Real-time-iteration NMPC on the model's dynamics: the problem of
    :class:`~casadi_manip.optimal.NMPC`, one Gauss-Newton SQP step per sample.

    Parameters
    ----------
    robot : Robot, MobileManipulator or WheeledRobot
        The prediction model, ``n = robot.n_dof`` joints; for a wheeled robot (the module
        docstring) the sizes ``2n`` and ``n`` below are ``n_q + n_nu`` (the state ``(q, nu)``)
        and ``n_act``.
    horizon : int, default 10
        Prediction steps ``H`` (at least 1).
    dt : float, default 0.01
        Prediction step [s]: the length of each of the ``horizon`` RK4 intervals.
    Q, R, Q_terminal, torque_limit, p
        As :class:`~casadi_manip.optimal.NMPC`: ``Q`` and ``Q_terminal`` positive
        semidefinite, ``R`` positive definite (it makes every stage of the Riccati recursion definite).
        ``Q_terminal="lqr"``: :func:`lqr_terminal_weight` of ``dt``, ``Q``, ``R`` and ``p``
        (for a horizon shorter than the motion, such as 10 x 1 ms; a fixed-base robot only).
    record : bool, default False
        Keep the inputs of every :meth:`step` in :attr:`records` (to replay them in C).
    on_failure : {"raise", "hold"}
        What :meth:`step` and :meth:`feedback` do when the step fails or its QP is capped (see
        Notes).
    max_qp_iterations : int, default 10
        The cap on the QP's active-set iterations per step, 1 to :data:`MAX_QP_ITERATIONS`
        (each iteration one masked Riccati sweep over the ``H`` stages and two rollouts, about
        a quarter of a median step for the UR5 at N = 10 and at N = 20): it bounds the work of a step
        (``docs/nmpc.md`` measures the slowest step against the median one).

    Attributes
    ----------
    problem : TrackingProblem
        The problem, checked (:meth:`from_problem` builds an RTI from one; ``substeps`` 1);
        its fields are also attributes, ``Q_terminal`` resolved (``"lqr"``: the LQR weight).
    functions : dict of casadi.Function
        ``"step"``, ``"preparation"``, ``"feedback"``, ``"initial_guess"``: interpreted, or
        compiled after :meth:`compile`.
    n_w, n_qp : int
        Sizes of the trajectory ``w`` and of the packed QP ``qp``.
    grid : numpy.ndarray
        The node times ``k dt`` ``(H + 1,)`` relative to the sample [s], where the reference is wanted.
    solve_times : list of float
        Wall time of every :meth:`step` or :meth:`feedback` [s] (the call from Python,
        overhead included; ``benchmarks/nmpc_rti.py`` times the C itself).
    successes : list of bool
        Whether each step succeeded (a capped QP is not a success).
    qp_iterations : list of int
        The QP's active-set iterations of each step: 0 when the unconstrained minimiser was
        within the bounds, ``max_qp_iterations`` at most (-1 when the compiled step raised).
    max_qp_iterations : int
        The cap.
    last_status : StepStatus or None
        How the last step went (None before the first).
    on_failure : str
        ``"raise"`` or ``"hold"``.
    records : list of tuple or None
        With ``record=True``, the inputs ``(x, w, ref, F_hat, p)`` of every :meth:`step`.

    Raises
    ------
    ValueError
        Before anything is built, for a wrong type, shape or range of any argument, a ``p``
        that is not physical, or a problem whose estimated memory (more than half the memory
        available) or build time (more than ``casadi_manip.optimal.MAX_BUILD_SECONDS``, 60 s)
        is out of reach: the problem grows as ``horizon``, the linearisation of the interval
        (built once per robot) about as ``n^3``.

    Notes
    -----
    A step fails when the compiled step raises (status ``"qp_failed"``) or the step's result
    holds NaN or inf (``"non_finite"``: the linearisation overflowed, e.g. at a state of
    1e150).  It never gives a torque as if it had succeeded: with ``on_failure="raise"`` (the
    default) :meth:`step` and :meth:`feedback` raise :class:`~casadi_manip.SolverError`; with
    ``on_failure="hold"`` they return ``(u, status)`` at every step (a
    :class:`~casadi_manip.optimal.nmpc.StepStatus`), ``u`` after a failure the torque of the
    last successful step (zeros if there was none since the controller was built or
    :meth:`reset`).  Either way the next sample starts from the reference, and the failure is
    recorded in :attr:`successes`.

    A step whose QP reached ``max_qp_iterations`` unsolved has the status ``"qp_capped"``
    (``success`` False): with ``on_failure="raise"`` it raises ``SolverError`` (status
    ``"qp_capped"``) like a failure; with ``on_failure="hold"`` it returns ``(u, status)`` with
    ``u`` the **fallback** -- the clipped QP iterate of least cost (the module docstring),
    within the torque limits -- and the next sample goes on from the plan of that ``u``; the
    held torque of later failures stays that of the last solved step.  :attr:`qp_iterations`
    counts the iterations of every step.  :meth:`iterate` raises on a capped QP whatever
    ``on_failure`` is.

    A successful step is one Gauss-Newton step on the model
    linearised along the previous plan: the RTI does not iterate to convergence, so a state far
    from that plan gets the answer of the linearisation (typically saturated torques).

    Examples
    --------
    >>> import numpy as np, casadi_manip as cm
    >>> from casadi_manip.optimal import RTI
    >>> robot = cm.MobileManipulator()
    >>> rti = RTI(robot, horizon=5)
    >>> q = np.array([0.0, 0.1, 0.1, 0.1])
    >>> tau = rti.step(cm.interleave(q, np.zeros(4)), np.tile(q, (6, 1)), np.zeros((6, 4)))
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
        p=None,
        record: bool = False,
        on_failure: str = "raise",
        max_qp_iterations: int = DEFAULT_MAX_QP_ITERATIONS,
    ) -> None:
        record, max_qp_iterations = _rti_options(record, max_qp_iterations)
        self._setup(
            TrackingProblem(robot, horizon, dt, Q, R, Q_terminal, torque_limit, p, on_failure=on_failure),
            record,
            max_qp_iterations,
        )

    @classmethod
    def from_problem(
        cls,
        problem: TrackingProblem,
        record: bool = False,
        max_qp_iterations: int = DEFAULT_MAX_QP_ITERATIONS,
    ) -> RTI:
        """The RTI of a :class:`~casadi_manip.optimal.problem.TrackingProblem` (the same as
        ``RTI(robot, horizon=..., ...)`` with the problem's fields).

        Parameters
        ----------
        problem : TrackingProblem
            The tracking problem, with one RK4 step per interval (``substeps=1``);
            ``Q_terminal="lqr"`` is resolved here (:func:`lqr_terminal_weight`).
        record : bool
            Keep the inputs of every :meth:`step` (default False).
        max_qp_iterations : int
            The cap on the QP's active-set iterations per step (as :class:`RTI`).
        """
        record, max_qp_iterations = _rti_options(record, max_qp_iterations)
        controller = cls.__new__(cls)
        controller._setup(problem, record, max_qp_iterations)
        return controller

    def _setup(self, problem: TrackingProblem, record: bool, max_qp_iterations: int) -> None:
        """Check the problem's size, then build the RTI's Functions."""
        problem = as_instance(problem, TrackingProblem, "problem")
        if problem.substeps != 1:
            raise ValueError(
                f"substeps={problem.substeps}: the RTI linearises one RK4 step per interval "
                "(substeps=1); use a smaller dt instead"
            )
        lqr = isinstance(problem.Q_terminal, str)
        if lqr and problem.wheeled:
            raise ValueError(
                "Q_terminal='lqr' is the LQR of a fixed-base robot held at rest; a WheeledRobot's "
                "linearisation at rest does not reach every pose (a differential drive cannot move "
                "sideways): give Q_terminal as a weight"
            )
        self.problem, self.max_qp_iterations = problem, max_qp_iterations
        robot, horizon, dt, n = problem.robot, problem.horizon, problem.dt, problem.n_u
        self.on_failure = problem.on_failure
        self.robot, self.horizon, self.dt, self._rigid = robot, horizon, dt, problem.rigid
        self.Q, self.R, self.torque_limit, self.p = problem.Q, problem.R, problem.torque_limit, problem.p
        self.Q_terminal = self.Q if lqr else problem.Q_terminal
        # the size of the problem before anything is built: the stages' data and calls (linear in
        # the horizon) and the interval's linearisation (once per robot)
        stages = float(horizon)
        n_x = problem.n_x
        lin = _wheeled_linearization_size(robot) if problem.wheeled else linearization_size(robot)
        check_build(
            stages * (_BYTES_PER_STAGE + _BYTES_PER_STAGE_ENTRY * n_x * (2 * n_x + 2 * n))
            + lin * BYTES_PER_INSTRUCTION,
            stages * _SECONDS_PER_STAGE + lin * SECONDS_PER_INSTRUCTION,
            problem.argument,
            "the problem grows as the horizon (use a shorter horizon, or a longer dt)"
            + (
                f"; the linearisation of an interval, built once per robot, as about joints^3 "
                f"({lin:.3g} instructions for {n} joints)"
                if lin
                else ""
            ),
        )
        if lqr:
            self.Q_terminal = lqr_terminal_weight(robot, dt, self.Q, self.R, p=self.p)
        self.interval = _wheeled_linearization(robot) if problem.wheeled else interval_linearization(robot)
        self.grid = dt * np.arange(horizon + 1)
        self.n_x, self.n_u = problem.n_x, n
        # ref = vertcat(q_ref, rate_ref)[state_index]: the rows of q_ref and of the rates in ref
        order = np.argsort(problem.state_index)
        self._q_rows, self._rate_rows = order[: problem.n_q], order[problem.n_q :]
        self.n_w = self.n_x * (horizon + 1) + n * horizon
        self.interpreted = self._build()
        self._condensed: ca.Function | None = None
        self.functions = dict(self.interpreted)
        self.n_qp = self.functions["preparation"].numel_out(0)
        self.compiled = False
        self.record = bool(record)
        self.solve_times: list[float] = []
        self.successes: list[bool] = []
        self.qp_iterations: list[int] = []
        self.last_status: StepStatus | None = None
        self.records: list[tuple] | None = [] if record else None
        self.reset()

    # ----------------------------------------------------------------- building
    def _linearized(self, w, ref, F_hat, p) -> tuple:
        """MX ``(X, U, A, B, d, r, E)`` of the trajectory ``w``: its states ``(2n, H + 1)`` and
        torques ``(n, H)``, the intervals' Jacobians and gaps, the torque residuals ``U - tau_ref``
        and the state errors ``X - ref`` of the nodes ``1 .. H``."""
        H, n, ns, dt = self.horizon, self.n_u, self.n_x, self.dt
        nX = ns * (H + 1)
        X, U = ca.reshape(w[:nX], ns, H + 1), ca.reshape(w[nX:], n, H)
        X_next, A, B = self.interval.map(H)(X[:, :H], U, dt, F_hat, p)
        return X, U, A, B, X_next - X[:, 1:], U - self._torque_reference(ref, F_hat, p), (X - ref)[:, 1:]

    def _torque_reference(self, ref, F_hat, p):
        """MX ``tau_ref`` ``(n, H)`` of the reference ``ref`` ``(2n, H + 1)`` (its accelerations by
        differences of the rates)."""
        q_ref, qd_ref = ref[self._q_rows.tolist(), :], ref[self._rate_rows.tolist(), :]
        qdd_ref = (qd_ref[:, 1:] - qd_ref[:, :-1]) / self.dt
        return self.problem.torque_reference.map(self.horizon)(
            q_ref[:, :-1], qd_ref[:, :-1], qdd_ref, F_hat, p
        )

    def _symbols(self) -> tuple:
        """The MX inputs ``(w, ref, F_hat, p, x)``."""
        MX = ca.MX
        return (
            MX.sym("w", self.n_w),
            MX.sym("ref", self.n_x, self.horizon + 1),
            MX.sym("F_hat", self._rigid.n_wrench),
            MX.sym("p", self._rigid.n_params),
            MX.sym("x", self.n_x),
        )

    def _build(self) -> dict[str, ca.Function]:
        H, n, ns = self.horizon, self.n_u, self.n_x
        nX = ns * (H + 1)
        lim = ca.DM(np.tile(self.torque_limit, H))
        MX = ca.MX
        horizon = Horizon(H, ns, n, self.Q, self.R, self.Q_terminal)
        w, ref, F_hat, p, x = self._symbols()

        # ---- preparation: linearise along w, the Riccati recursion of the unconstrained QP
        _, U, A, B, d, r, E = self._linearized(w, ref, F_hat, p)
        K, k, G_diag = horizon.policy(
            horizon.reversed_data(A, B, d, r, E), ca.DM.ones(n, H), ca.DM.zeros(n, H)
        )
        lb, ub = -lim - ca.vec(U), lim - ca.vec(U)
        qp_parts = [K, k, ca.vec(G_diag), lb, ub, A, B, d, r, E]
        qp = ca.vertcat(*[ca.vec(v) for v in qp_parts])
        sizes = [v.numel() for v in qp_parts]
        preparation = ca.Function(
            "nmpc_rti_preparation", [w, ref, F_hat, p], [qp], ["w", "ref", "F_hat", "p"], ["qp"]
        )

        # ---- feedback: fix x_0, solve the QP, expand and shift
        # the box QP: the unconstrained minimiser if it is within the bounds (status 0), else the
        # capped active-set iterations (status 1 solved, 2 capped); C runs only one of the two
        boxed = box_qp(horizon, self.max_qp_iterations, 1e-9 * np.tile(self.torque_limit, H))
        args = [MX.sym(name, boxed.sparsity_in(name)) for name in boxed.name_in()]
        free = ca.Function(
            "nmpc_rti_unconstrained", args, [args[-1], MX(0), MX(0)], boxed.name_in(), boxed.name_out()
        )
        branch = ca.Function.conditional("nmpc_rti_branch", [free], boxed)

        def feedback_graph(x_, w_, parts):
            Xl, Ul = ca.reshape(w_[:nX], ns, H + 1), ca.reshape(w_[nX:], n, H)
            Kq, kq, Gq, lbq, ubq, *data = parts
            dx0 = x_ - Xl[:, 0]
            du_free = ca.vec(horizon.rollout(dx0, Kq, kq, *data)[1])
            # the unconstrained minimiser is the QP's solution if it is within the bounds
            violated = ca.mmax(ca.vertcat(lbq - du_free, du_free - ubq)) > 0
            du, qp_status, qp_iterations = branch(violated, *data, dx0, Gq, lbq, ubq, du_free)
            du = ca.reshape(du, n, H)
            dX = horizon.open_loop(dx0, du, *data)[0]
            X_new, U_new = Xl + ca.horzcat(dx0, dX), Ul + du
            lim0 = ca.DM(self.torque_limit)
            u0 = ca.fmin(ca.fmax(U_new[:, 0], -lim0), lim0)
            w_sol = ca.vertcat(ca.vec(X_new), ca.vec(U_new))
            w_next = ca.vertcat(
                ca.vec(ca.horzcat(X_new[:, 1:], X_new[:, H])),
                ca.vec(ca.horzcat(U_new[:, 1:], U_new[:, H - 1])),
            )
            return u0, w_next, w_sol, qp_status, qp_iterations

        qp_in = MX.sym("qp", qp.numel())
        offsets = np.cumsum([0, *sizes])
        parts_in = [
            ca.reshape(qp_in[offsets[i] : offsets[i + 1]], v.size1(), v.size2())
            for i, v in enumerate(qp_parts)
        ]
        u0_f, w_next_f, _, status_f, iterations_f = feedback_graph(x, w, parts_in)
        feedback = ca.Function(
            "nmpc_rti_feedback",
            [x, w, qp_in],
            [u0_f, w_next_f, status_f, iterations_f],
            ["x", "w", "qp"],
            ["u0", "w_next", *_QP_OUTPUTS],
        )
        u0, w_next, w_sol, qp_status, qp_iterations = feedback_graph(x, w, qp_parts)
        step = ca.Function(
            "nmpc_rti_step",
            [x, w, ref, F_hat, p],
            [u0, w_next, qp_status, qp_iterations],
            ["x", "w", "ref", "F_hat", "p"],
            ["u0", "w_next", *_QP_OUTPUTS],
        )
        sqp_step = ca.Function(
            "nmpc_rti_sqp_step",
            [x, w, ref, F_hat, p],
            [u0, w_sol, qp_status, qp_iterations],
            ["x", "w", "ref", "F_hat", "p"],
            ["u0", "w_solution", *_QP_OUTPUTS],
        )

        # ---- cold start: the reference states (x_0 = x), the clipped reference torques
        X0 = ca.horzcat(x, ref[:, 1:])
        lim_nH = ca.reshape(lim, n, H)
        U0 = ca.fmin(ca.fmax(self._torque_reference(ref, F_hat, p), -lim_nH), lim_nH)
        guess = ca.Function(
            "nmpc_rti_initial_guess",
            [x, ref, F_hat, p],
            [ca.vertcat(ca.vec(X0), ca.vec(U0))],
            ["x", "ref", "F_hat", "p"],
            ["w"],
        )
        return {
            "step": step,
            "preparation": preparation,
            "feedback": feedback,
            "initial_guess": guess,
            "sqp_step": sqp_step,
        }

    def condensed_qp(self, x, w, ref, F_hat=None, p=None) -> tuple[np.ndarray, ...]:
        """The QP of the step from ``x`` along ``w`` condensed onto the torque steps ``du``
        (``n H``, stage after stage): ``(H, g, lb, ub)`` of ``min 1/2 du' H du + g' du`` on
        ``lb <= du <= ub``, equal to the RTI's QP up to a constant -- to hand it to another QP
        solver, or to check the RTI's.  The arguments are those of the generated step (and of
        :attr:`records`): ``ref`` the reference ``(2n, H + 1)`` (:meth:`reference` builds it),
        ``F_hat`` default zeros, ``p`` default :attr:`p`.  Built the first time it is called
        (``O(H^2)`` block products, interpreted).

        Parameters
        ----------
        x : array_like, shape (2 n,)
            The measured state (a wheeled robot's ``(q, nu)``).
        w : array_like, shape (n_w,)
            The linearisation trajectory (:attr:`w`, or a record's).
        ref : array_like, shape (2 n, horizon + 1)
            The reference states at the nodes.
        F_hat : array_like, shape (n_wrench,), optional
            The wrench estimate [N, N m]; default zeros.
        p : array_like, optional
            The inertial parameters of the prediction; default :attr:`p`.

        Returns
        -------
        H : numpy.ndarray, shape (n H, n H)
            The Hessian, symmetric positive definite.
        g, lb, ub : numpy.ndarray, shape (n H,)
            The gradient at ``du = 0`` and the bounds of ``du``.

        Examples
        --------
        >>> import numpy as np, casadi_manip as cm
        >>> from casadi_manip.optimal import RTI
        >>> rti = RTI(cm.MobileManipulator(), horizon=3)
        >>> x = cm.interleave(np.array([0.0, 0.1, 0.1, 0.1]), np.zeros(4))
        >>> ref = rti.reference(np.tile(x[0::2], (4, 1)), np.zeros((4, 4)))
        >>> H, g, lb, ub = rti.condensed_qp(x, rti.initial_guess(x, ref[0::2].T, ref[1::2].T), ref)
        >>> H.shape, bool(np.all(np.linalg.eigvalsh(H) > 0))
        ((12, 12), True)
        """
        x, w = as_vector(x, self.n_x, "x"), as_vector(w, self.n_w, "w")
        ref = as_array(ref, (self.n_x, self.horizon + 1), "ref")
        F_hat, theta = self._wrench_and_parameters(F_hat, p)
        if self._condensed is None:
            self._condensed = self._condensed_function()
        out = self._condensed(x, w, ref, F_hat, theta)
        return tuple(np.array(v) if i == 0 else np.array(v).ravel() for i, v in enumerate(out))

    def _condensed_function(self) -> ca.Function:
        """``(x, w, ref, F_hat, p) -> (H, g, lb, ub)`` of :meth:`condensed_qp`: the state steps
        eliminated by ``dx_k = Phi_k dx_0 + sum_j G_kj du_j + c_k``."""
        H, n, ns = self.horizon, self.n_u, self.n_x
        lim = ca.DM(np.tile(self.torque_limit, H))
        Qm, Rm, QT = (ca.sparsify(ca.DM(m)) for m in (self.Q, self.R, self.Q_terminal))
        w, ref, F_hat, p, x = self._symbols()
        X, U, A, B, d, r, E = self._linearized(w, ref, F_hat, p)
        E = ca.horzcat(X[:, 0] - ref[:, 0], E)
        Ak = [A[:, k * ns : (k + 1) * ns] for k in range(H)]
        Bk = [B[:, k * n : (k + 1) * n] for k in range(H)]
        # free response c_k (dx_0 = 0, du = 0) and transition Phi_k = A_{k-1} ... A_0
        c, Phi = [ca.MX.zeros(ns)], [ca.MX.eye(ns)]
        for k in range(H):
            c.append(Ak[k] @ c[k] + d[:, k])
            Phi.append(Ak[k] @ Phi[k])
        # P_k = sum_{m >= k} Phi(m, k)^T Q_m Phi(m, k) and lambda_k likewise for the residuals
        P, lam = [None] * (H + 1), [None] * (H + 1)
        P[H], lam[H] = QT, QT @ (E[:, H] + c[H])
        for k in range(H - 1, 0, -1):
            P[k] = Qm + Ak[k].T @ P[k + 1] @ Ak[k]
            lam[k] = Qm @ (E[:, k] + c[k]) + Ak[k].T @ lam[k + 1]
        BP = [Bk[j].T @ P[j + 1] for j in range(H)]
        g0 = ca.vertcat(*[Bk[j].T @ lam[j + 1] + Rm @ r[:, j] for j in range(H)])
        M = ca.vertcat(*[BP[j] @ Phi[j + 1] for j in range(H)])
        blocks: list[list[Any]] = [[None] * H for _ in range(H)]
        for j in range(H):
            blocks[j][j] = BP[j] @ Bk[j] + Rm
            G = Bk[j]  # d x_{i+1} / d u_j
            for i in range(j + 1, H):
                G = Ak[i] @ G
                blocks[i][j] = BP[i] @ G
                blocks[j][i] = blocks[i][j].T
        Hc = ca.blockcat(blocks)
        return ca.Function(
            "nmpc_rti_condensed_qp",
            [x, w, ref, F_hat, p],
            [(Hc + Hc.T) / 2, g0 + M @ (x - X[:, 0]), -lim - ca.vec(U), lim - ca.vec(U)],
            ["x", "w", "ref", "F_hat", "p"],
            ["H", "g", "lb", "ub"],
        )

    def codegen_functions(self) -> list[ca.Function]:
        """The Functions to generate C from (interpreted): step, preparation, feedback, initial guess."""
        return [self.interpreted[k] for k in ("step", "preparation", "feedback", "initial_guess")]

    def compile(self, stem: str | None = None, flags: tuple[str, ...] = DEFAULT_COMPILE_FLAGS) -> RTI:
        """Generate C for :meth:`codegen_functions`, compile it with
        :func:`casadi_manip.codegen.compile_functions` (cached on disk) and use it from now on;
        returns ``self``.  Raises :class:`~casadi_manip.codegen.CompilerNotFoundError` without a
        C compiler.

        Parameters
        ----------
        stem : str, optional
            Part of the library's name; default from the problem.
        flags : tuple of str
            Compiler flags (default :data:`DEFAULT_COMPILE_FLAGS`: ``-O2 -fPIC`` and the strict
            warnings).
        """
        from ..codegen import compile_functions

        if stem is not None and not (isinstance(stem, str) and stem.isidentifier()):
            raise ValueError(
                f"stem must be an identifier (letters, digits, underscores) or None, got {stem!r:.60}"
            )
        if not (isinstance(flags, (tuple, list)) and all(isinstance(f, str) for f in flags)):
            raise ValueError(f"flags must be a tuple of compiler flags (strings), got {flags!r:.60}")
        wheeled = "wheeled_" if self.problem.wheeled else ""
        stem = stem or f"rti_{wheeled}{self._rigid.model}_{self.horizon}".replace("-", "_")
        compiled = compile_functions(self.codegen_functions(), stem, flags)
        self.functions = {
            **self.functions,
            "step": compiled["nmpc_rti_step"],
            "preparation": compiled["nmpc_rti_preparation"],
            "feedback": compiled["nmpc_rti_feedback"],
            "initial_guess": compiled["nmpc_rti_initial_guess"],
        }
        self.compiled = True
        return self

    # ------------------------------------------------------------------ solving
    def reset(self) -> None:
        """Forget the trajectory (the next sample starts from the reference) and the held
        torque (until the next successful step it is zeros)."""
        self._w: np.ndarray | None = None
        self._qp: np.ndarray | None = None
        self._prepared: dict[str, np.ndarray] = {}
        self._hold = np.zeros(self.n_u)

    @property
    def w(self) -> np.ndarray | None:
        """The current linearisation trajectory (``None`` after :meth:`reset`)."""
        return None if self._w is None else self._w.copy()

    def reference(self, q_ref_traj, qd_ref_traj) -> np.ndarray:
        """The ``ref`` input ``(2n, H + 1)`` from ``q_ref_traj`` and ``qd_ref_traj`` of shape
        ``(H + 1, n)``: the reference states in the state's layout (a wheeled robot's ``(q, nu)``).

        Parameters
        ----------
        q_ref_traj, qd_ref_traj : array_like, shape (horizon + 1, n)
            The reference positions and velocities at ``t, t + dt, ..., t + H dt`` (a wheeled
            robot's: as in :meth:`step`).
        """
        H = self.horizon
        q_ref = as_array(q_ref_traj, (H + 1, self.problem.n_q), "q_ref_traj")
        qd_ref = as_array(qd_ref_traj, (H + 1, self.problem.n_rate), "qd_ref_traj")
        return np.vstack([q_ref.T, qd_ref.T])[self.problem.state_index]

    def _split(self, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(q_ref_traj, qd_ref_traj)`` of a ``ref`` (the inverse of :meth:`reference`)."""
        return ref[self._q_rows].T, ref[self._rate_rows].T

    def _inputs(self, q_ref_traj, qd_ref_traj, F_hat, p):
        return (self.reference(q_ref_traj, qd_ref_traj), *self._wrench_and_parameters(F_hat, p))

    def _wrench_and_parameters(self, F_hat, p) -> tuple[np.ndarray, np.ndarray]:
        """``F_hat`` (default zeros) and ``p`` (default :attr:`p`), checked."""
        return self._rigid.as_wrench(F_hat, "F_hat"), self.p if p is None else as_parameters(self._rigid, p)

    def initial_guess(self, x, q_ref_traj, qd_ref_traj, F_hat=None, p=None) -> np.ndarray:
        """A cold start ``w``: the reference states (the first one ``x``), the clipped reference torques.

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
        ref, F_hat, theta = self._inputs(q_ref_traj, qd_ref_traj, F_hat, p)
        x = as_vector(x, self.n_x, "x")
        return np.array(self.functions["initial_guess"](x, ref, F_hat, theta)).ravel()

    def step(self, x, q_ref_traj, qd_ref_traj, F_hat=None, p=None):
        """One real-time iteration, both phases at once: the torque to apply now (n,) [N m].

        ``q_ref_traj, qd_ref_traj`` have shape ``(horizon + 1, n)`` (the reference at
        ``t, t + dt, ..., t + H dt``), ``F_hat`` (``n_wrench``, 6 per tool) the wrench estimate, ``p`` the inertial
        parameters of the prediction (default :attr:`p`).  With ``on_failure="raise"`` (the
        default) the torque alone, and a failed step raises :class:`~casadi_manip.SolverError`;
        with ``on_failure="hold"`` the pair ``(u, status)`` (see the class's Notes).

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
        x = as_vector(x, self.n_x, "x")
        ref, F_hat, theta = self._inputs(q_ref_traj, qd_ref_traj, F_hat, p)
        if self._w is None:
            self._w = self._initial(x, ref, F_hat, theta)
        if self.records is not None:
            self.records.append((x.copy(), self._w.copy(), ref.copy(), F_hat.copy(), theta.copy()))
        inputs = dict(zip(_INPUT_NAMES, (x, *self._split(ref), F_hat, theta), strict=False))
        return self._call("step", "RTI.step", inputs, x, self._w, ref, F_hat, theta)

    def _initial(self, x, ref, F_hat, theta) -> np.ndarray:
        """The cold start from the reference, checked finite."""
        w = np.array(self.functions["initial_guess"](x, ref, F_hat, theta)).ravel()
        check_finite(w, "nmpc_rti_initial_guess", ("x", "q_ref_traj", "qd_ref_traj", "F_hat", "p"))
        return w

    def _call(self, which: str, caller: str, inputs: dict[str, np.ndarray], *args):
        """Run the step or the feedback and apply :attr:`on_failure` to a failure (the QP
        returns an error, or the result is not finite); a failure starts the next sample from
        the reference."""
        t0 = time.perf_counter()
        try:
            u0, w_next, qp_status, qp_iterations = (np.array(v).ravel() for v in self.functions[which](*args))
            status = _status(u0, w_next, qp_status)
            self.qp_iterations.append(int(qp_iterations[0]))
        except RuntimeError:  # the compiled step returned an error
            status = "qp_failed"
            self.qp_iterations.append(-1)
        self.solve_times.append(time.perf_counter() - t0)
        ok = status == "solved"
        self.successes.append(ok)
        self.last_status = StepStatus(ok, status, 1, "nmpc_rti")
        capped = status == "qp_capped"
        if ok or (capped and self.on_failure == "hold"):
            # a capped step applies its fallback and goes on from its plan; the held torque stays
            # that of the last solved step
            self._w = w_next
            u = np.clip(u0, -self.torque_limit, self.torque_limit)
            if ok:
                self._hold = u.copy()
            return (u, self.last_status) if self.on_failure == "hold" else u
        self._w = None
        if self.on_failure == "hold":
            return self._hold.copy(), self.last_status
        what = {
            "qp_failed": "the QP returned an error",
            "non_finite": "its result is not finite: the linearisation overflowed",
            "qp_capped": f"the QP was not solved in max_qp_iterations={self.max_qp_iterations} iterations",
        }[status]
        fallback = (
            "applies the fallback (the best clipped QP iterate) and returns the status"
            if capped
            else "holds the last good torque and returns the status instead"
        )
        raise SolverError(
            f"{caller}: the real-time iteration failed (status {status!r}: {what}) at the given "
            f"{', '.join(inputs)}: no torque is returned and the next sample starts from the reference "
            f"(RTI(..., on_failure='hold') {fallback})",
            solver="nmpc_rti",
            status=status,
            iteration=1,
            inputs={k: np.array(v, dtype=float) for k, v in inputs.items()},
        )

    def prepare(self, q_ref_traj, qd_ref_traj, F_hat=None, p=None) -> None:
        """The preparation phase for the next sample (before its state is known): linearise
        along the current trajectory and run the Riccati recursion of its QP.  After a :meth:`reset` the
        trajectory is the cold start from the reference (its first state the reference's).

        Parameters
        ----------
        q_ref_traj, qd_ref_traj : array_like, shape (horizon + 1, n)
            The reference positions and velocities at ``t, t + dt, ..., t + H dt`` (a wheeled
            robot's: as in :meth:`step`).
        F_hat : array_like, shape (n_wrench,), optional
            The wrench estimate the prediction assumes [N, N m], 6 per tool; default zeros.
        p : array_like, optional
            The inertial parameters of the prediction; default :attr:`p`.
        """
        ref, F_hat, theta = self._inputs(q_ref_traj, qd_ref_traj, F_hat, p)
        if self._w is None:
            self._w = self._initial(ref[:, 0], ref, F_hat, theta)
        self._qp = np.array(self.functions["preparation"](self._w, ref, F_hat, theta)).ravel()
        self._prepared = dict(zip(_INPUT_NAMES[1:], (*self._split(ref), F_hat, theta), strict=False))

    def feedback(self, x):
        """The feedback phase: the QP of the last :meth:`prepare` with the measured state ``x``;
        returns the torque to apply now (n,) and shifts the trajectory for the next sample.
        A failure is handled as in :meth:`step`: ``SolverError``, or with
        ``on_failure="hold"`` the pair ``(u, status)``.

        Parameters
        ----------
        x : array_like, shape (2 n,)
            The measured state, interleaved (Eq. 37); a wheeled robot's ``(q, nu)``.
        """
        if self._qp is None:
            raise ValueError("call prepare() before feedback()")
        x = as_vector(x, self.n_x, "x")
        qp, self._qp = self._qp, None
        return self._call("feedback", "RTI.feedback", {"x": x, **self._prepared}, x, self._w, qp)

    def iterate(self, x, q_ref_traj, qd_ref_traj, F_hat=None, p=None, iterations: int = 1) -> dict[str, Any]:
        """``iterations`` full Gauss-Newton SQP steps at the same sample (no shift), from the
        current trajectory (or the cold start): at convergence the solution of the NMPC problem.
        Returns ``tau`` (n,), ``X`` (H+1, 2n), ``U`` (H, n) and ``w``; the trajectory is kept.
        A step whose result is not finite, or whose QP reached ``max_qp_iterations`` unsolved,
        raises :class:`~casadi_manip.SolverError` (status ``"non_finite"`` or ``"qp_capped"``)
        whatever :attr:`on_failure` is, and resets the trajectory.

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
        iterations : int
            SQP steps (default 1).
        """
        iterations = as_int(iterations, "iterations")
        x = as_vector(x, self.n_x, "x")
        ref, F_hat, theta = self._inputs(q_ref_traj, qd_ref_traj, F_hat, p)
        w = self._w if self._w is not None else self._initial(x, ref, F_hat, theta)
        for k in range(iterations):
            u0, w, qp_status, _ = (
                np.array(v).ravel() for v in self.interpreted["sqp_step"](x, w, ref, F_hat, theta)
            )
            status = _status(u0, w, qp_status)
            if status != "solved":
                self._w = None
                what = (
                    "a non-finite result (the linearisation overflowed)"
                    if status == "non_finite"
                    else f"a QP not solved in max_qp_iterations={self.max_qp_iterations} iterations"
                )
                raise SolverError(
                    f"RTI.iterate: SQP step {k + 1} of {iterations} returned {what} at the given "
                    f"{', '.join(_INPUT_NAMES)}; the trajectory is reset",
                    solver="nmpc_rti_sqp_step",
                    status=status,
                    iteration=k + 1,
                    inputs=dict(zip(_INPUT_NAMES, (x, *self._split(ref), F_hat, theta), strict=False)),
                )
        self._w = w
        H, n, ns = self.horizon, self.n_u, self.n_x
        return {
            "tau": u0,
            "X": w[: ns * (H + 1)].reshape(H + 1, ns),
            "U": w[ns * (H + 1) :].reshape(H, n),
            "w": w,
        }


def simulate_rti(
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
    rti: RTI | None = None,
    estimator_gains: dict | None = None,
    p=None,
    p_plant=None,
    **rti_options,
) -> NMPCResult:
    """Close the loop of an :class:`RTI` on the true plant: the loop of
    :func:`~casadi_manip.optimal.simulate_nmpc` (same plant integration by
    :func:`~casadi_manip.simulate.closed_loop.closed_loop_rhs`, zero-order hold over the sample
    ``dt``, estimators ``"none"``, ``"true"``, ``"adaptive"`` or a law), one real-time iteration
    per sample.

    ``rti`` is a controller built beforehand (its ``dt`` must equal ``dt``; it is reset first,
    and it may be compiled); else one is built from ``horizon`` and ``rti_options``
    (``Q``, ``R``, ``Q_terminal``, ``torque_limit``, ``on_failure``,
    ``max_qp_iterations``).
    ``solve_times`` of the result are the Python-side step times.

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The prediction model (and the plant, unless ``plant`` is given).
    reference : Signal
        ``t -> (q_ref, qd_ref, qdd_ref)`` of ``n`` joints.
    wrench : Signal or array_like, optional
        The true wrench on the plant; default none.
    estimator : str or Controller
        Where ``F_hat`` comes from, as in :func:`~casadi_manip.optimal.simulate_nmpc` (default "adaptive").
    t_final, dt : float
        Duration and sample time [s].
    horizon : int
        Horizon of the RTI built here (not with ``rti``).
    q0, qd0 : array_like, optional
        Initial state, default the reference at ``t = 0``.
    F_hat0 : array_like, optional
        Initial estimate, default zeros.
    plant : Robot or MobileManipulator, optional
        The true robot, default ``robot``.
    plant_substeps : int
        RK4 steps of the plant per sample (default 10).
    rti : RTI, optional
        A controller built beforehand (see above).
    estimator_gains : dict, optional
        Gains of the estimator law.
    p : array_like, optional
        Inertial parameters of the prediction model; default the nominal ones.
    p_plant : array_like, optional
        Inertial parameters of the plant; default its nominal ones.
    **rti_options
        Passed to :class:`RTI` (``Q``, ``R``, ``Q_terminal``, ``torque_limit``, ``on_failure``,
        ``max_qp_iterations``).

    Returns
    -------
    NMPCResult
        ``solver_success`` records every step's success.

    Raises
    ------
    SolverError
        When a step fails or its QP is capped and the RTI's ``on_failure`` is ``"raise"`` (the
        default): the loop stops at that sample (its time is in the message).  With
        ``on_failure="hold"`` the loop goes on with the held torque (a capped step: the
        fallback) and ``solver_success`` is False at that step.

    Examples
    --------
    >>> import casadi_manip as cm
    >>> from casadi_manip.optimal import simulate_rti
    >>> from casadi_manip.paper import eq59_reference
    >>> res = simulate_rti(cm.MobileManipulator(), eq59_reference(), t_final=0.05, horizon=3)
    >>> res.q.shape, res.tau.shape
    ((6, 4), (5, 4))
    """
    as_robot(robot)
    if rti is None:
        check_keywords(
            rti_options, RTI, "option", "simulate_rti (for RTI)", exclude=("robot", "horizon", "dt")
        )
        rti = RTI(robot, horizon=horizon, dt=dt, **rti_options)
    elif as_instance(rti, RTI, "rti").problem.wheeled:
        raise ValueError(
            "rti: simulate_rti closes the loop of a fixed-base robot; an RTI of a WheeledRobot is "
            "stepped by the caller (rti.step(x, q_ref_traj, nu_ref_traj))"
        )
    return run_mpc_loop(
        robot,
        reference,
        wrench,
        rti,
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
