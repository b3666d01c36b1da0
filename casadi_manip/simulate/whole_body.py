"""Closed-loop runs of a whole-body law (:mod:`casadi_manip.control.whole_body`) on its model.

The controller runs at a fixed period ``dt`` and holds its torques over the period (a zero-order
hold, as the generated C does in a control loop); the plant is integrated over each period by
``substeps`` classical RK4 steps of its reduced dynamics ``(q, nu)' = (G(q) nu, nudot)``.  The
reference is a function of the time, ``x_ref(t)`` (3 entries, CasADi expressions), whose
velocity and acceleration come from automatic differentiation.  The whole run is one CasADi
``mapaccum``, built once per call.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._budget import check_memory
from .._checks import NumericalError, as_instance, as_int, as_positive, as_vector
from ..control.whole_body import WholeBodyController
from ..model.robot import Robot
from ..model.wheeled import WheeledRobot
from .closed_loop import rk4_step

__all__ = ["WholeBodyRun", "reference_function", "simulate_whole_body"]


@dataclasses.dataclass(frozen=True)
class WholeBodyRun:
    """A closed-loop run: ``t`` (N+1), ``q`` (N+1, n_q), ``nu`` (N+1, n_nu), ``qd = G nu``
    (N+1, n_q), the torques ``tau`` held over each period (N, n_act) and the task error
    ``e = x_ref - x`` [m] at each sample (N+1, 3)."""

    t: np.ndarray
    q: np.ndarray
    nu: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    e: np.ndarray


def reference_function(reference: Callable[[ca.SX], object]) -> ca.Function:
    """``tool_reference(t) -> (x_ref, xd_ref, xdd_ref)``: ``reference(t)`` (3 CasADi expressions
    of an SX time, a list or a column, as :func:`~casadi_manip.simulate.simulate_whole_body`
    takes it) and its first two derivatives by automatic differentiation.

    Parameters
    ----------
    reference : callable
        ``reference(t) -> x_ref`` [m, world axes] of an SX time ``t``.

    Raises
    ------
    ValueError
        ``reference`` not callable, failing on an SX time or not giving 3 expressions.
    """
    if not callable(reference):
        raise ValueError(f"reference must be a callable reference(t) -> 3 expressions, got {reference!r:.60}")
    t = ca.SX.sym("t")
    try:
        value = reference(t)
        x_ref = ca.vertcat(*value) if isinstance(value, (list, tuple)) else ca.SX(value)  # type: ignore[call-overload]
    except (TypeError, ValueError, RuntimeError, NotImplementedError) as exc:  # named, not deep
        raise ValueError(f"reference(t) failed on an SX time: {exc}") from None
    if x_ref.shape != (3, 1):
        raise ValueError(f"reference(t) must give 3 expressions, got shape {x_ref.shape}")
    xd_ref = ca.jacobian(x_ref, t)
    return ca.Function(
        "tool_reference",
        [t],
        [x_ref, xd_ref, ca.jacobian(xd_ref, t)],
        ["t"],
        ["x_ref", "xd_ref", "xdd_ref"],
    )


def simulate_whole_body(
    controller: WholeBodyController,
    reference: Callable[[ca.SX], object],
    q0: ArrayLike,
    nu0: ArrayLike | None = None,
    *,
    t_final: float = 2.0,
    dt: float = 1e-3,
    substeps: int = 1,
    p_plant: ArrayLike | None = None,
    F: ArrayLike | None = None,
) -> WholeBodyRun:
    """Run ``controller`` on its model from ``(q0, nu0)`` tracking ``reference``.

    Parameters
    ----------
    controller : WholeBodyController
    reference : callable
        ``reference(t) -> x_ref`` for an SX time ``t``: 3 expressions (a list or a column).
    q0 : array_like, shape (n_q,)
    nu0 : array_like, shape (n_nu,), optional
        Default at rest.
    t_final, dt : float
        Duration and control period [s]; ``t_final`` a multiple of ``dt``.
    substeps : int
        RK4 steps of the plant per period (default 1).
    p_plant : array_like, optional
        The plant's parameters (default the nominal ones; the controller keeps the nominal).
    F : array_like, optional
        A constant tool wrench acting on the plant and known to the controller (default none).

    Returns
    -------
    WholeBodyRun

    Raises
    ------
    ValueError
        Before any work, naming the argument (shapes, a ``t_final`` that is not a multiple of
        ``dt``, a run that would not fit in memory, a reference that is not 3 expressions of
        ``t``).
    NumericalError
        The run left the finite numbers.
    """
    as_instance(controller, WholeBodyController, "controller")
    model = controller.model
    wheeled = isinstance(model, WheeledRobot)
    robot: Robot
    if isinstance(model, WheeledRobot):
        robot, n_nu = model.robot, model.n_nu
    else:
        robot, n_nu = model, model.n_dof
    n_q = robot.n_dof
    q0 = as_vector(q0, n_q, "q0")
    nu0 = np.zeros(n_nu) if nu0 is None else as_vector(nu0, n_nu, "nu0")
    t_final, dt = as_positive(t_final, "t_final"), as_positive(dt, "dt")
    substeps = as_int(substeps, "substeps", minimum=1)
    steps = round(t_final / dt)
    if steps < 1 or abs(steps * dt - t_final) > 1e-9 * max(1.0, t_final):
        raise ValueError(f"t_final ({t_final:g} s) must be a positive multiple of dt ({dt:g} s)")
    check_memory(
        8.0 * (steps + 1) * (2 * n_q + n_nu + 3) * 4 + 8.0 * steps * (n_q + n_nu) * 8,
        f"dt={dt:g} with t_final={t_final:g} ({steps} steps)",
        "use a larger dt or a shorter t_final",
    )
    p_plant = (
        robot.inertial_parameters() if p_plant is None else as_vector(p_plant, robot.n_params, "p_plant")
    )
    F = np.zeros(robot.n_wrench) if F is None else as_vector(F, robot.n_wrench, "F")
    ref = reference_function(reference)

    if wheeled:
        G, fd = model.functions["velocity_map"], model.functions["forward_dynamics"]
    else:
        G, fd = None, robot.functions["forward_dynamics"]
    X, tk, h, P = ca.SX.sym("X", n_q + n_nu), ca.SX.sym("tk"), ca.SX.sym("h"), ca.SX.sym("P", robot.n_params)
    Fs = ca.DM(F)
    q, nu = X[:n_q], X[n_q:]
    r, rd, rdd = ref(tk)
    tau, e = controller.function(q, nu, r, rd, rdd, Fs, ca.DM(robot.inertial_parameters()))

    def rhs(_time, state, _lo, _hi):
        qs, vs = state[:n_q], state[n_q:]
        qd = G(qs) @ vs if wheeled else vs
        return ca.vertcat(qd, fd(qs, vs, tau, Fs, P))

    X_next = X
    for k in range(substeps):
        X_next = rk4_step(rhs, tk + k * h / substeps, X_next, h / substeps)
    step = ca.Function("whole_body_step", [X, tk, h, P], [X_next, tau, e], {"cse": True})
    acc = step.mapaccum("whole_body_run", steps)
    times = dt * np.arange(steps)
    Xs, taus, es = acc(
        ca.DM(np.concatenate([q0, nu0])),
        times[None, :],
        dt * np.ones((1, steps)),
        ca.repmat(ca.DM(p_plant), 1, steps),
    )
    Xs = np.hstack([np.concatenate([q0, nu0])[:, None], np.array(Xs)])
    taus, es = np.array(taus).T, np.array(es).T
    if not (np.all(np.isfinite(Xs)) and np.all(np.isfinite(taus))):
        bad = int(np.argmax(~np.all(np.isfinite(Xs), axis=0)))
        raise NumericalError(f"the whole-body run left the finite numbers near t = {bad * dt:g} s")
    qs, nus = Xs[:n_q].T, Xs[n_q:].T
    last = (
        np.array(ref(t_final)[0]).ravel()
        - np.array(robot.functions["tool_transform"](qs[-1])[0:3, 3]).ravel()
    )
    return WholeBodyRun(
        dt * np.arange(steps + 1), qs, nus, _joint_rates(model, qs, nus), taus, np.vstack([es, last])
    )


def _joint_rates(model, q: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """``qd = G(q) nu`` at every sample."""
    if not isinstance(model, WheeledRobot):
        return nu.copy()
    return np.array(model.functions["joint_velocities"].map(q.shape[0])(q.T, nu.T)).T
