"""Exciting trajectories for inertial-parameter identification.

Each joint follows a finite Fourier series of base pulsation ``w_f = 2 pi / period``
(Swevers, Ganseman, Tukel, De Schutter & Van Brussel 1997):

``q_i(t) = q0_i + sum_k (a_ik / (w_f k)) sin(w_f k t) - (b_ik / (w_f k)) cos(w_f k t)``,
``qd_i(t) = sum_k a_ik cos(w_f k t) + b_ik sin(w_f k t)``,

periodic, band-limited to ``K w_f`` and smooth, so that recordings can be averaged over
periods and filtered without touching the excitation.  :func:`exciting_trajectory`
chooses the coefficients with IPOPT so that the base regressor stacked at sample points
over one period is well conditioned, within the joint, velocity and torque limits.

Examples
--------
>>> import numpy as np
>>> from casadi_manip.analysis.excitation import FourierTrajectory
>>> traj = FourierTrajectory(2.0, q0=[0.1], a=[[0.3, 0.0]], b=[[0.0, 0.2]])
>>> q, qd, qdd = traj.evaluate([0.0, 0.5])
>>> bool(np.allclose(traj.evaluate(2.0)[0], traj.evaluate(0.0)[0]))  # periodic
True
>>> q_ref, qd_ref, qdd_ref = traj(0.5)  # as a reference Signal
>>> bool(np.allclose(qd_ref, qd[1]))
True
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._budget import check_memory
from .._checks import as_array, as_float, as_instance, as_int, as_positive, as_real_array
from .._progress import bar_for, ipopt_iterations, is_enabled
from ..model.robot import Robot
from .identification.base import BaseParameters, base_for
from .identification.regressor import stacked_regressor

__all__ = [
    "DEFAULT_POSITION_RANGE",
    "DEFAULT_VELOCITY_LIMIT",
    "ExcitingTrajectory",
    "FourierTrajectory",
    "exciting_trajectory",
]

#: Half-range of a joint without position limits, about its home position: pi rad for a
#: revolute joint, 0.5 m for a prismatic one.
DEFAULT_POSITION_RANGE = {"revolute": math.pi, "prismatic": 0.5}
#: Speed limit of a joint without one: 2 rad/s (revolute), 0.5 m/s (prismatic).
DEFAULT_VELOCITY_LIMIT = {"revolute": 2.0, "prismatic": 0.5}


@dataclasses.dataclass(frozen=True)
class FourierTrajectory:
    """A finite Fourier series per joint (Swevers' parameterization, module docstring).

    It is also a reference signal: like a :class:`casadi_manip.simulate.signals.Signal`
    it has a casadi ``function`` of ``t`` returning ``(q_ref, qd_ref, qdd_ref)``, no
    ``breakpoints``, and calling it at ``t`` gives the three arrays, so that it can be
    handed to :func:`casadi_manip.simulate.simulate` as the reference.  Its
    :meth:`expression` gives ``q(t)`` as SX, for
    ``casadi_manip.simulate.signals.reference(name, traj.expression)``.

    Parameters
    ----------
    period : float
        ``2 pi / w_f`` [s].
    q0 : array_like, shape (n,)
    a, b : array_like, shape (n, K)
        Coefficients [rad/s or m/s]: harmonic ``k`` of joint ``i`` is ``a[i, k-1]``, ``b[i, k-1]``.
    """

    period: float
    q0: np.ndarray
    a: np.ndarray
    b: np.ndarray

    def __post_init__(self) -> None:
        period = as_positive(self.period, "period")
        q0 = as_real_array(self.q0, "q0", "a vector of joint positions").ravel()
        a, b = (
            as_real_array(v, name, "a real array (n_joints, n_harmonics)").copy()
            for v, name in ((self.a, "a"), (self.b, "b"))
        )
        if a.ndim != 2 or a.shape != b.shape or a.shape[0] != q0.size or a.shape[1] < 1:
            raise ValueError(
                f"a and b must have shape (n_joints, n_harmonics) = ({q0.size}, K >= 1), got "
                f"{a.shape} and {b.shape}"
            )
        if not (np.all(np.isfinite(q0)) and np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
            raise ValueError("q0, a and b must be finite")
        for name, value in (("q0", q0.copy()), ("a", a), ("b", b)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "period", period)

    @property
    def w_f(self) -> float:
        """Base pulsation ``2 pi / period`` [rad/s]."""
        return 2 * math.pi / self.period

    @property
    def n_harmonics(self) -> int:
        return self.a.shape[1]

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """None: the series is smooth."""
        return ()

    def _basis(self, t: np.ndarray):
        wk = self.w_f * np.arange(1, self.n_harmonics + 1)
        arg = np.outer(t, wk)
        return wk, np.sin(arg), np.cos(arg)

    def evaluate(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q, qd, qdd)`` at the times ``t``, each of shape ``(len(t), n)``.

        Parameters
        ----------
        t : array_like, shape (N,)
            Times [s].
        """
        t = np.atleast_1d(as_real_array(t, "t", "a vector of times"))
        if t.ndim != 1 or not np.all(np.isfinite(t)):
            raise ValueError(f"t must be a finite vector of times, got shape {t.shape}")
        check_memory(8.0 * 6 * t.size * max(self.n_harmonics, self.q0.size), f"t ({t.size} times)")
        wk, S, C = self._basis(t)
        q = self.q0 + (S / wk) @ self.a.T - (C / wk) @ self.b.T
        qd = C @ self.a.T + S @ self.b.T
        qdd = -(S * wk) @ self.a.T + (C * wk) @ self.b.T
        return q, qd, qdd

    def expression(self, t: ca.SX) -> ca.SX:
        """``q(t)`` as a casadi expression (column of ``n``).

        Parameters
        ----------
        t : casadi.SX
            The time symbol [s].
        """
        out = []
        for i in range(self.q0.size):
            qi = self.q0[i]
            for k in range(1, self.n_harmonics + 1):
                wk = self.w_f * k
                qi = qi + self.a[i, k - 1] / wk * ca.sin(wk * t) - self.b[i, k - 1] / wk * ca.cos(wk * t)
            out.append(qi)
        return ca.vertcat(*out)

    @functools.cached_property
    def function(self) -> ca.Function:
        """``exciting_trajectory(t) -> (q_ref, qd_ref, qdd_ref)``, as a reference Signal's."""
        t = ca.SX.sym("t")
        q = self.expression(t)
        qd = ca.jacobian(q, t)
        return ca.Function(
            "exciting_trajectory", [t], [q, qd, ca.jacobian(qd, t)], ["t"], ["q_ref", "qd_ref", "qdd_ref"]
        )

    def __call__(self, t: float) -> list[np.ndarray]:
        return [np.array(o).ravel() for o in self.function(t)]


@dataclasses.dataclass(frozen=True)
class ExcitingTrajectory:
    """What :func:`exciting_trajectory` found.

    Attributes
    ----------
    trajectory : FourierTrajectory
        The coefficients (``q0``, ``a``, ``b``, ``period``).
    reference : FourierTrajectory
        The same, used as a reference signal (``reference(t) -> (q_ref, qd_ref, qdd_ref)``).
    condition_number : float
        Condition number of the base regressor stacked at ``times``, at the optimum.
    initial_condition_number : float
        The same at the (random) starting point.
    times : ndarray
        The sample times of one period where regressor and limits were evaluated.
    base : BaseParameters
    limits : dict
        The limits used: ``lower``, ``upper``, ``velocity``, ``effort`` (per joint; ``inf``
        for no torque limit), already scaled by ``limit_scale``.
    max_violation : float
        Largest violation of a limit at the sample points, relative to the limit (0 inside).
    status : str
        IPOPT's return status.
    """

    trajectory: FourierTrajectory
    condition_number: float
    initial_condition_number: float
    times: np.ndarray
    base: BaseParameters
    limits: dict
    max_violation: float
    status: str

    @property
    def reference(self) -> FourierTrajectory:
        return self.trajectory


def _per_joint(value, n: int, name: str, finite: bool) -> np.ndarray:
    """A positive limit per joint from a number or ``n`` numbers (``inf`` taken unless ``finite``)."""
    arr = as_real_array(value, name, f"a number or {n} numbers (one per joint)")
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name} must be a number or {n} numbers (one per joint), got shape {arr.shape}")
    if np.any(np.isnan(arr)) or (finite and not np.all(np.isfinite(arr))):
        raise ValueError(f"{name} must be {'finite' if finite else 'numbers, not NaN'}, got {arr.tolist()}")
    if np.any(arr <= 0):
        raise ValueError(f"{name} must be positive, got {arr.tolist()}")
    return arr


def _limits(robot: Robot, position_limits, velocity_limits, torque_limits, scale: float) -> dict:
    n = robot.n_dof
    kinds = [j.kind for j in robot.coordinate_joints]
    home = np.asarray(robot.q_home, dtype=float)
    half = np.array([DEFAULT_POSITION_RANGE[k] for k in kinds])
    lower = np.where(np.isfinite(robot.lower), robot.lower, home - half)
    upper = np.where(np.isfinite(robot.upper), robot.upper, home + half)
    if position_limits is not None:
        lim = as_array(position_limits, (n, 2), "position_limits")
        bad = np.flatnonzero(lim[:, 0] >= lim[:, 1])
        if bad.size:
            i = int(bad[0])
            raise ValueError(
                f"position_limits must be {n} rows (lower, upper) with lower < upper; joint "
                f"{robot.joint_names[i]!r} has {lim[i].tolist()}"
            )
        lower, upper = lim[:, 0], lim[:, 1]
    velocity = np.where(
        np.isfinite(robot.velocity_limit), robot.velocity_limit, [DEFAULT_VELOCITY_LIMIT[k] for k in kinds]
    )
    if velocity_limits is not None:
        velocity = _per_joint(velocity_limits, n, "velocity_limits", finite=True)
    effort = np.array(robot.effort_limit, dtype=float)
    if torque_limits is not None:
        effort = _per_joint(torque_limits, n, "torque_limits", finite=False)
    if not (np.all(velocity > 0) and np.all(effort > 0) and np.all(np.isfinite(velocity))):
        raise ValueError(
            "the robot's velocity limits must be positive and finite, its torque limits positive"
        )
    mid, rng = 0.5 * (lower + upper), 0.5 * (upper - lower)
    return {
        "lower": mid - scale * rng,
        "upper": mid + scale * rng,
        "velocity": scale * velocity,
        "effort": scale * effort,
    }


def _ldl_logdet(n: int) -> ca.Function:
    """``log det M`` of a symmetric positive-definite ``n x n`` SX matrix by an LDL^T factorization."""
    M = ca.SX.sym("M", n, n)
    # Only the entries the loop sets are read (L[i][k] with i > k, D[k] with k < j).
    L: list[list[Any]] = [[None] * n for _ in range(n)]
    D: list[Any] = [None] * n
    logdet: Any = 0  # an SX from the first pivot on
    for j in range(n):
        D[j] = M[j, j] - sum((L[j][k] ** 2 * D[k] for k in range(j)), ca.SX(0))
        logdet += ca.log(D[j])
        for i in range(j + 1, n):
            L[i][j] = (M[i, j] - sum((L[i][k] * L[j][k] * D[k] for k in range(j)), ca.SX(0))) / D[j]
    return ca.Function("logdet", [M], [logdet])


def _check_problem_memory(n: int, K: int, N: int, n_samples, r: int) -> None:
    """Refuse an exciting-trajectory problem whose matrices would not fit in memory: the
    six ``N x K`` Fourier bases (numpy and CasADi copies), the constraint Jacobian (``3 n N``
    rows of up to ``n (2 K + 1)`` entries, values and indices, kept a few times by IPOPT and
    its linear solver) and the ``r x r`` information matrices of the ``N`` samples."""
    nbytes = 8.0 * 12 * N * K + 16.0 * 4 * 3 * n * N * n * (2 * K + 1) + 8.0 * 2 * N * r * r
    given = "" if n_samples is not None else " (the default)"
    check_memory(
        nbytes, f"harmonics={K}, n_samples={N}{given}", hint="use fewer harmonics or samples per period"
    )


def _condition(robot: Robot, base: BaseParameters, traj: FourierTrajectory, times: np.ndarray) -> float:
    W = base.regressor(stacked_regressor(robot, *traj.evaluate(times)))
    return float(np.linalg.cond(W))


def exciting_trajectory(
    robot: Robot,
    *,
    harmonics: int = 5,
    period: float = 10.0,
    n_samples: int | None = None,
    base: BaseParameters | None = None,
    position_limits: ArrayLike | None = None,
    velocity_limits: ArrayLike | None = None,
    torque_limits: ArrayLike | None = None,
    limit_scale: float = 0.95,
    seed: int = 0,
    max_iter: int = 200,
    progress=False,
) -> ExcitingTrajectory:
    """An exciting trajectory: Fourier coefficients that make the base regressor well conditioned.

    The variables are ``q0`` and the coefficients ``a``, ``b`` of every joint
    (:class:`FourierTrajectory`).  At ``n_samples`` times evenly spread over one period
    the base regressors are stacked into ``W`` and IPOPT minimizes the smooth surrogate of
    its condition number ``log(mean(lambda)) - mean(log(lambda))`` over the eigenvalues
    ``lambda`` of ``W^T W`` (the log of their arithmetic over their geometric mean: zero
    exactly when all are equal, i.e. condition number 1, and invariant to the scale of
    ``W``; ``log det`` by an LDL^T factorization), subject at every sample to

    * ``lower <= q <= upper`` (the robot's limits; for a joint without, ``q_home +-``
      :data:`DEFAULT_POSITION_RANGE`),
    * ``|qd| <= velocity`` (the robot's; else :data:`DEFAULT_VELOCITY_LIMIT`),
    * ``|tau| <= effort`` with ``tau`` the inverse dynamics at the nominal parameters
      (the robot's effort limits; a joint without one has no torque constraint),

    every limit scaled about its middle by ``limit_scale`` (default 0.95) as a margin for
    what happens between the samples.  The start is random (``seed``), scaled to half the
    velocity limits and inside the position range.  The achieved condition number of ``W``
    is reported; IPOPT uses a limited-memory Hessian and stops after ``max_iter``
    iterations (the best feasible point so far counts).

    Parameters
    ----------
    robot : Robot
    harmonics : int
        ``K``, the number of harmonics (default 5).
    period : float
        [s] (default 10).
    n_samples : int, optional
        Sample points per period (default ``max(40, 8 K, 3 rank / n_dof)``).
    base : BaseParameters, optional
        Default :func:`base_parameters` of ``robot``.
    position_limits : array_like, shape (n, 2), optional
        Override the position limits (rows ``lower, upper``).
    velocity_limits, torque_limits : array_like, optional
        Override the speed and torque limits (a number or one per joint).
    limit_scale : float
        Every limit scaled about its middle by this, in (0, 1] (default 0.95).
    seed : int
        Seed of the random start.
    max_iter : int
        IPOPT's iteration limit (default 200).
    progress : bool or tqdm
        A progress bar of the IPOPT iterations on stderr (``casadi_manip._progress``):
        False (default) shows nothing, True a bar when stderr is a terminal.

    Returns
    -------
    ExcitingTrajectory

    Raises
    ------
    ValueError
        For a bad argument, before any work (``harmonics``, ``n_samples``, ``max_iter`` not
        positive integers, ``n_samples`` fewer than ``2 harmonics + 1`` or too few rows for
        the base parameters, ``period`` not positive and finite, ``limit_scale`` not in
        (0, 1], ``seed`` not an integer >= 0, limits that are not finite positive numbers,
        ``base`` not of this robot, a problem whose matrices would not fit in memory), and
        when no trajectory within the limits is found (e.g. torque limits below what gravity
        needs).
    """
    as_instance(robot, Robot, "robot")
    K = as_int(harmonics, "harmonics", 1)
    period = as_positive(period, "period")
    limit_scale = as_float(limit_scale, "limit_scale", low=0.0, high=1.0, low_open=True)
    seed = as_int(seed, "seed", 0)
    max_iter = as_int(max_iter, "max_iter", 1)
    is_enabled(progress)
    n = robot.n_dof
    if n_samples is not None:
        n_samples = as_int(n_samples, "n_samples", 1)
        if n_samples < 2 * K + 1:
            raise ValueError(
                f"n_samples = {n_samples} samples per period cannot resolve {K} harmonics: it must be "
                f"at least 2 harmonics + 1 = {2 * K + 1} (the Nyquist rate)"
            )
    lim = _limits(robot, position_limits, velocity_limits, torque_limits, limit_scale)

    def samples_per_period(rank: int) -> int:
        return max(40, 8 * K, math.ceil(3 * rank / n)) if n_samples is None else n_samples

    if base is None:  # before the base is computed: with the bound n_params of its rank
        _check_problem_memory(n, K, samples_per_period(robot.n_params), n_samples, robot.n_params)
    base = base_for(robot, base)
    r = base.rank
    N = samples_per_period(r)
    if N * n < r:
        raise ValueError(f"n_samples = {N} gives {N * n} rows for {r} base parameters")
    _check_problem_memory(n, K, N, n_samples, r)
    times = np.arange(N) * period / N
    proto = FourierTrajectory(period, np.zeros(n), np.zeros((n, K)), np.zeros((n, K)))
    wk, S, C = proto._basis(times)

    # Decision variables x = (q0, vec(a), vec(b)); q, qd, qdd are linear in x.
    q0, a, b = ca.MX.sym("q0", n), ca.MX.sym("a", n, K), ca.MX.sym("b", n, K)
    x = ca.vertcat(q0, ca.vec(a), ca.vec(b))
    Q = ca.repmat(q0, 1, N) + a @ ca.DM((S / wk).T) - b @ ca.DM((C / wk).T)
    QD = a @ ca.DM(C.T) + b @ ca.DM(S.T)
    QDD = -a @ ca.DM((S * wk).T) + b @ ca.DM((C * wk).T)

    qs, qds, qdds = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n)
    Yb = robot.functions["regressor"](qs, qds, qdds)[:, list(base.independent)]
    info = ca.Function("information", [qs, qds, qdds], [Yb.T @ Yb])
    info = info.map("information_sum", "serial", N, [], [0])  # the sum over the samples
    M = info(Q, QD, QDD)
    objective = ca.log(ca.trace(M) / r) - _ldl_logdet(r)(M) / r

    g_parts, lbg_parts, ubg_parts = (
        [ca.vec(Q), ca.vec(QD)],
        [np.tile(lim["lower"], N), np.tile(-lim["velocity"], N)],
        [np.tile(lim["upper"], N), np.tile(lim["velocity"], N)],
    )
    limited = np.flatnonzero(np.isfinite(lim["effort"]))
    if limited.size:
        tau = robot.functions["inverse_dynamics"].map(N)(
            Q, QD, QDD, ca.DM.zeros(robot.n_wrench, N), ca.repmat(ca.DM(robot.inertial_parameters()), 1, N)
        )
        g_parts.append(ca.vec(tau[list(limited), :]))
        e = lim["effort"][limited]
        lbg_parts.append(np.tile(-e, N))
        ubg_parts.append(np.tile(e, N))
    g = ca.vertcat(*g_parts)
    lbg, ubg = np.concatenate(lbg_parts), np.concatenate(ubg_parts)

    # A random start: half the velocity limit, shrunk into the position range.
    rng = np.random.default_rng(seed)
    mid = 0.5 * (lim["lower"] + lim["upper"])
    half = 0.5 * (lim["upper"] - lim["lower"])
    a0 = rng.uniform(-1, 1, (n, K))
    b0 = rng.uniform(-1, 1, (n, K))
    speed = np.abs(a0).sum(axis=1) + np.abs(b0).sum(axis=1)
    f = 0.5 * lim["velocity"] / speed
    reach = (np.abs(a0) + np.abs(b0)) @ (1 / wk)
    f = np.minimum(f, 0.5 * half / reach)
    a0, b0 = a0 * f[:, None], b0 * f[:, None]
    x0 = np.concatenate([mid, a0.ravel(order="F"), b0.ravel(order="F")])
    start = FourierTrajectory(period, mid, a0, b0)

    opts: dict[str, Any] = {
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "print_time": False,
        "ipopt.max_iter": int(max_iter),
        "ipopt.hessian_approximation": "limited-memory",
        "ipopt.tol": 1e-6,
        "ipopt.acceptable_tol": 1e-4,
        "show_eval_warnings": False,
    }
    with bar_for(progress, int(max_iter), desc="exciting trajectory", unit="it") as bar:
        if is_enabled(progress):
            opts["iteration_callback"] = ipopt_iterations(
                "exciting_trajectory_progress", x.numel(), g.numel(), 0, bar
            )
        solver = ca.nlpsol("exciting_trajectory", "ipopt", {"x": x, "f": objective, "g": g}, opts)
        sol = solver(x0=x0, lbg=lbg, ubg=ubg)
    status = str(solver.stats().get("return_status", ""))
    xs = np.array(sol["x"]).ravel()
    traj = FourierTrajectory(
        period,
        xs[:n],
        xs[n : n + n * K].reshape((n, K), order="F"),
        xs[n + n * K :].reshape((n, K), order="F"),
    )
    g_fn = ca.Function("limits", [x], [g])
    scale = np.where(np.isfinite(ubg), np.maximum(np.abs(ubg), 1e-12), 1.0)

    def violation(xv) -> float:
        gv = np.array(g_fn(xv)).ravel()
        return float(np.max(np.maximum(np.maximum(gv - ubg, lbg - gv), 0.0) / scale, initial=0.0))

    cond0 = _condition(robot, base, start, times)
    viol, viol0 = violation(xs), violation(x0)
    cond = _condition(robot, base, traj, times) if np.all(np.isfinite(xs)) else math.inf
    if not (viol <= 1e-6 and math.isfinite(cond)) or (viol0 <= 1e-6 and cond0 < cond):
        if viol0 <= 1e-6:
            traj, cond, viol = start, cond0, viol0
        else:
            raise ValueError(
                f"no exciting trajectory within the limits was found (IPOPT: {status}; largest "
                f"violation {100 * viol:.3g}% of a limit); check that the torque limits "
                f"{lim['effort'].tolist()} can hold the robot against gravity"
            )
    return ExcitingTrajectory(traj, cond, cond0, times, base, lim, viol, status)
