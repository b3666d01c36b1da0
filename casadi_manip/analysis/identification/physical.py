"""Physically consistent inertial parameters: pseudo-inertias, and the fit closest to an
estimate in Rucker & Wensing's log-Cholesky coordinates (IPOPT)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from ..._checks import SolverError, as_instance, as_int, as_positive, as_vector
from ..._progress import bar_for, ipopt_iterations, is_enabled
from ...model.robot import Robot
from ...model.tree import N_BODY_PARAMETERS, _inertia_from
from ._model import identification_model
from .base import base_for
from .least_squares import Estimate

__all__ = [
    "PhysicalEstimate",
    "is_physical",
    "physically_consistent",
    "pseudo_inertia",
    "pseudo_inertia_eigenvalues",
]


def _check_prior(robot, prior) -> np.ndarray:
    """The prior parameters: the robot's own for ``None``, else a finite vector whose bodies
    are valid (non-negative masses, positive-semidefinite inertias)."""
    if prior is None:
        return robot.inertial_parameters()
    prior = as_vector(prior, robot.n_params, "prior")
    try:
        robot.with_parameters(prior)
    except ValueError as exc:
        raise ValueError(f"prior must be the parameters of a valid robot: {exc}") from None
    return prior


def pseudo_inertia(pi: ArrayLike) -> np.ndarray:
    """The 4x4 pseudo-inertia ``J = [[Sigma, h], [h^T, m]]`` of one body's 10 parameters.

    ``Sigma = tr(I)/2 1 - I`` is the second moment of the mass distribution about the frame
    origin and ``h = m c``.  A body is physical (a real, non-negative density gives it)
    exactly when ``J`` is positive semidefinite (Wensing, Kim & Slotine 2017).

    Examples
    --------
    >>> import numpy as np
    >>> from casadi_manip.model.tree import body_parameters
    >>> pi = body_parameters(2.0, [0.1, 0.0, 0.0], np.diag([0.01, 0.02, 0.02]))
    >>> bool(np.linalg.eigvalsh(pseudo_inertia(pi)).min() > 0)
    True
    """
    pi = np.asarray(pi, dtype=float)
    if pi.shape != (N_BODY_PARAMETERS,):
        raise ValueError(f"a body has {N_BODY_PARAMETERS} parameters, got shape {pi.shape}")
    I = _inertia_from(pi)
    J = np.zeros((4, 4))
    J[:3, :3] = 0.5 * np.trace(I) * np.eye(3) - I
    J[:3, 3] = J[3, :3] = pi[1:4]
    J[3, 3] = pi[0]
    return J


def pseudo_inertia_eigenvalues(p: ArrayLike) -> np.ndarray:
    """The eigenvalues of every body's pseudo-inertia, shape ``(n_bodies, 4)``, ascending."""
    p = np.asarray(p, dtype=float)
    if p.ndim != 1 or p.size % N_BODY_PARAMETERS:
        raise ValueError(f"p must hold {N_BODY_PARAMETERS} parameters per body, got shape {p.shape}")
    return np.array([np.linalg.eigvalsh(pseudo_inertia(pi)) for pi in p.reshape(-1, N_BODY_PARAMETERS)])


def is_physical(p: ArrayLike, robot: Robot | None = None) -> bool:
    """Whether every body's pseudo-inertia is positive definite (its smallest eigenvalue
    above ``1e-12`` times its largest).

    Parameters
    ----------
    p : array_like
        10 parameters per body; with ``robot``, that robot's whole ``p``.
    robot : Robot, optional
        Where ``p`` ends in the joint block of a joint model (``robot.n_body_params``
        on): its viscous and Coulomb friction and armature must also be >= 0.  Its
        ``fixed_bodies`` (the massless links of a root joint's chart) are not checked.
    """
    if robot is None:
        eig = pseudo_inertia_eigenvalues(p)
    else:
        p = as_vector(p, identification_model(robot).n_params, "p")
        if any(p[i] < 0 for i in robot.nonnegative_joint_parameters):
            return False
        eig = pseudo_inertia_eigenvalues(p[: robot.n_body_params])
        fixed = list(identification_model(robot).fixed_bodies)
        eig = np.delete(eig, fixed, axis=0)  # a chart's massless links, kept at the prior
    return bool(np.all(eig[:, 0] > 1e-12 * np.maximum(np.abs(eig[:, -1]), 1e-300)))


def _log_cholesky_symbolic(theta: ca.SX) -> ca.SX:
    """``J = U U^T`` (SX) of Rucker & Wensing's log-Cholesky coordinates
    ``theta = (alpha, d1, d2, d3, s12, s23, s13, t1, t2, t3)``."""
    a, d1, d2, d3, s12, s23, s13, t1, t2, t3 = (theta[i] for i in range(10))
    U = ca.exp(a) * ca.vertcat(
        ca.horzcat(ca.exp(d1), s12, s13, t1),
        ca.horzcat(0, ca.exp(d2), s23, t2),
        ca.horzcat(0, 0, ca.exp(d3), t3),
        ca.horzcat(0, 0, 0, 1),
    )
    return U @ U.T


def _log_cholesky(J: np.ndarray) -> np.ndarray:
    """The log-Cholesky coordinates of a positive-definite pseudo-inertia."""
    P = np.eye(4)[::-1]
    U = P @ np.linalg.cholesky(P @ J @ P) @ P  # upper triangular, J = U U^T
    e = U[3, 3]
    V = U / e
    return np.array([math.log(e), *np.log(np.diag(V)[:3]), V[0, 1], V[1, 2], V[0, 2], *V[:3, 3]])


def _nearest_positive(J: np.ndarray, floor: float) -> np.ndarray:
    lam, V = np.linalg.eigh(0.5 * (J + J.T))
    return (V * np.maximum(lam, floor)) @ V.T


@dataclasses.dataclass(frozen=True)
class PhysicalEstimate:
    """A physically consistent full parameter vector fitted to an :class:`Estimate`.

    Attributes
    ----------
    p : ndarray, shape (n_params,)
        Every body's pseudo-inertia is positive definite (and a joint model's ``fv``,
        ``fc`` and ``Ia`` are not negative).
    beta : ndarray, shape (rank,)
        Its base parameters ``K p``.
    fit : float
        ``(K p - beta_hat)^T Cov^-1 (K p - beta_hat)``: how far, in the estimate's own
        statistics, it is from the least-squares estimate (0 when that one is physical
        and the regularization negligible; compare with a chi-square of ``rank`` degrees
        of freedom).
    min_eigenvalues : ndarray, shape (n_bodies,)
        The smallest eigenvalue of each body's pseudo-inertia (all positive).
    status : str
        IPOPT's return status.
    iterations : int
    """

    p: np.ndarray
    beta: np.ndarray
    fit: float
    min_eigenvalues: np.ndarray
    status: str
    iterations: int


def physically_consistent(
    robot,
    est: Estimate,
    prior: ArrayLike | None = None,
    regularization: float = 1e-3,
    max_iter: int = 500,
    progress=False,
) -> PhysicalEstimate:
    """The physically consistent parameters closest to an estimate.

    Each body's pseudo-inertia is ``J = U U^T`` with ``U`` upper triangular with a
    positive diagonal, in the log-Cholesky coordinates of Rucker & Wensing (2022),
    ``U = e^alpha [[e^d1, s12, s13, t1], [0, e^d2, s23, t2], [0, 0, e^d3, t3], [0, 0, 0, 1]]``:
    every real ``theta`` gives a positive-definite ``J`` (a physical body) and the
    problem is unconstrained.  IPOPT minimizes

    ``(K p(theta) - beta_hat)^T Cov^-1 (K p(theta) - beta_hat)
    + regularization * sum_b [tr(J0_b^-1 J_b) - log det(J0_b^-1 J_b) - 4]``,

    the estimate's chi-square distance plus a small entropic (log-det) divergence to the
    prior bodies ``J0_b``, which fixes what the data cannot see and keeps every body away
    from the boundary of the physical set (Lee, Wensing & Park 2020).  ``J0_b`` is the
    prior body's pseudo-inertia with its eigenvalues raised to at least 1% of its largest,
    so that a thin or massless prior link does not make the divergence stiff.  The
    chi-square term is written ``e^T e`` with ``e = L (K p - beta_hat)``, ``L^T L =
    Cov^-1``, and ``e`` an extra variable tied by equality constraints, so that the large
    weights sit in the constraint Jacobian, which IPOPT scales.  The start is the
    least-squares estimate made full with the prior
    (:meth:`BaseParameters.full_parameters`) and projected body by body onto the
    positive-definite pseudo-inertias (eigenvalues raised to 1e-6 of the largest).  The
    robot's ``fixed_bodies`` (the massless links of a root joint's chart) are not fitted:
    they keep the prior's parameters; so do the joint model's entries on the chart's joints
    (``chart_joint_parameters``).

    A robot with a joint model (``Robot(..., joint_model=...)``) has its joint block ``w``
    as further variables, bounded: each viscous friction ``fv``, Coulomb friction ``fc`` and
    armature ``Ia`` at least 0 (IPOPT's bounds; the offsets ``f0`` are free), started at
    the least-squares values clipped to the bounds, and regularized by
    ``regularization * |(w - w0) / s|^2`` towards the prior ``w0`` with the scales ``s`` of
    :meth:`~casadi_manip.model.robot.Robot.joint_parameter_scales` (an armature and the
    inertia of the body it turns are one base parameter where the data cannot tell them
    apart).

    Parameters
    ----------
    robot : Robot
    est : Estimate
    prior : array_like, shape (n_params,), optional
        Default: the robot's nominal parameters.
    regularization : float
        Weight of the divergence to the prior (default ``1e-3``: a shift of one standard
        deviation of the estimate costs 1000 times more than a unit of divergence).
    max_iter : int
        IPOPT's iteration limit.
    progress : bool or tqdm
        A progress bar of the IPOPT iterations on stderr (``casadi_manip._progress``):
        False (default) shows nothing, True a bar when stderr is a terminal.

    Returns
    -------
    PhysicalEstimate

    Raises
    ------
    ValueError
        For a bad argument, before any work: ``est`` not an :class:`Estimate` of this robot,
        ``prior`` not the parameters of a valid robot (a negative mass, an inertia that is
        not positive semidefinite), ``regularization`` not positive and finite, ``max_iter``
        not a positive integer.
    SolverError
        When IPOPT does not succeed (its ``status``, e.g. ``Maximum_Iterations_Exceeded``,
        and ``iteration``), or hands back a point that is not finite or not physical.
    """
    robot = identification_model(robot)
    as_instance(est, Estimate, "est")
    base_for(robot, est.base)
    prior = _check_prior(robot, prior)
    regularization = as_positive(regularization, "regularization")
    max_iter = as_int(max_iter, "max_iter", 1)
    is_enabled(progress)
    n_body = robot.n_body_params
    nb = n_body // N_BODY_PARAMETERS
    # The bodies fitted: all but the fixed ones (a chart's massless links), kept at the prior.
    # Their prior with its pseudo-inertia's eigenvalues raised to 1% of its largest (a massless
    # link: to 1e-5 of the heaviest body's): the divergence stays well conditioned, and a thin
    # prior link does not turn into a stiff pull on the data's directions.
    fixed = set(robot.fixed_bodies)
    free = [b for b in range(nb) if b not in fixed]
    bodies = prior[:n_body].reshape(nb, N_BODY_PARAMETERS)
    J0 = {b: pseudo_inertia(bodies[b]) for b in free}
    heaviest = max([float(np.linalg.eigvalsh(J).max()) for J in J0.values()] + [1e-12])
    J0 = {
        b: _nearest_positive(J, 1e-2 * max(float(np.linalg.eigvalsh(J).max()), 1e-3 * heaviest))
        for b, J in J0.items()
    }
    start = est.base.full_parameters(est.beta, prior)
    theta0_bodies = []
    for b in free:
        J = pseudo_inertia(start[N_BODY_PARAMETERS * b : N_BODY_PARAMETERS * (b + 1)])
        floor = 1e-6 * max(float(np.linalg.eigvalsh(J).max()), float(np.linalg.eigvalsh(J0[b]).max()))
        theta0_bodies.append(_log_cholesky(_nearest_positive(J, floor)))
    theta = ca.SX.sym("theta", 10 * len(free))
    p_sym: list = []
    divergence: Any = 0
    for b in range(nb):
        if b in fixed:
            p_sym += [ca.DM(v) for v in bodies[b]]
            continue
        k = free.index(b)
        th = theta[10 * k : 10 * k + 10]
        Jb = _log_cholesky_symbolic(th)
        p_sym += [Jb[3, 3], Jb[0, 3], Jb[1, 3], Jb[2, 3]]
        tr = Jb[0, 0] + Jb[1, 1] + Jb[2, 2]
        I = tr * ca.DM.eye(3) - Jb[:3, :3]
        p_sym += [I[0, 0], I[0, 1], I[1, 1], I[0, 2], I[1, 2], I[2, 2]]
        J0inv = np.linalg.inv(J0[b])
        logdet = 8 * th[0] + 2 * (th[1] + th[2] + th[3]) - np.linalg.slogdet(J0[b])[1]
        divergence += ca.sum1(ca.sum2(ca.DM(J0inv) * Jb)) - logdet - 4
    # A joint model's block: bounded variables (fv, fc, Ia >= 0), a quadratic pull to the prior.
    w = ca.SX.sym("w", robot.n_params - n_body)
    lbw = np.full(w.numel(), -np.inf)
    lbw[[i - n_body for i in robot.nonnegative_joint_parameters]] = 0.0
    ubw = np.full(w.numel(), np.inf)
    chart = [i - n_body for i in robot.chart_joint_parameters]  # kept at the prior, as the fixed bodies
    lbw[chart] = ubw[chart] = prior[n_body:][chart]
    w0 = np.clip(start[n_body:], lbw, ubw)
    if w.numel():
        divergence += ca.sumsqr((w - ca.DM(prior[n_body:])) / ca.DM(robot.joint_parameter_scales()))
    p_expr = ca.vertcat(*p_sym, w)
    # The chi-square distance as e^T e with e = L (K p - beta_hat), L^T L = Cov^-1, and e a variable
    # tied by equality constraints: the stiff data term (weights 1/std^2) then sits in the constraint
    # Jacobian, which IPOPT scales, instead of in a badly conditioned objective.
    lam, Q = np.linalg.eigh(est.information)
    L = np.sqrt(np.maximum(lam, 0.0))[:, None] * Q.T
    r = est.base.rank
    e = ca.SX.sym("e", r)
    residual = ca.DM(L @ est.base.K) @ p_expr - ca.DM(L @ est.beta)
    theta0 = np.concatenate(theta0_bodies)
    e0 = np.array(ca.Function("e0", [theta, w], [residual])(theta0, w0)).ravel()
    nlp = {"x": ca.vertcat(theta, w, e), "f": ca.dot(e, e) + regularization * divergence, "g": residual - e}
    opts: dict[str, Any] = {
        "ipopt.print_level": 0,
        "ipopt.max_iter": int(max_iter),
        "ipopt.sb": "yes",
        "print_time": False,
        "ipopt.tol": 1e-10,
        "show_eval_warnings": False,
    }
    with bar_for(progress, desc="physically consistent fit", unit="it") as bar:
        if is_enabled(progress):
            opts["iteration_callback"] = ipopt_iterations(
                "physically_consistent_progress", nlp["x"].numel(), nlp["g"].numel(), 0, bar
            )
        if w.numel():  # IPOPT relaxes bounds by 1e-8 unless told to honour them in its result
            opts["ipopt.honor_original_bounds"] = "yes"
        solver = ca.nlpsol("physically_consistent", "ipopt", nlp, opts)
        free_theta, free_e = np.full(theta.numel(), np.inf), np.full(r, np.inf)
        bounds = {
            "lbx": np.concatenate([-free_theta, lbw, -free_e]),
            "ubx": np.concatenate([free_theta, ubw, free_e]),
        }
        sol = solver(x0=np.concatenate([theta0, w0, e0]), lbg=0, ubg=0, **(bounds if w.numel() else {}))
    stats = solver.stats()
    status, iterations = str(stats.get("return_status", "")), int(stats.get("iter_count", 0))
    x = np.array(sol["x"]).ravel()
    nt = theta.numel()
    p = np.array(ca.Function("p_of_theta", [theta, w], [p_expr])(x[:nt], x[nt : nt + w.numel()])).ravel()
    failure = None
    if not stats.get("success", False):
        failure = status
    elif not np.all(np.isfinite(p)):
        failure = "non-finite"
    elif not is_physical(p, robot):
        failure = "not physical"
    if failure is not None:
        raise SolverError(
            f"the physically consistent fit did not succeed: IPOPT returned {status} after "
            f"{iterations} iterations (max_iter={max_iter})"
            + ("" if failure == status else f", with a point that is {failure}"),
            solver="ipopt",
            status=failure,
            iteration=iterations,
            inputs={"regularization": regularization, "max_iter": max_iter},
        )
    beta = est.base.K @ p
    eig = pseudo_inertia_eigenvalues(p[:n_body])
    return PhysicalEstimate(p, beta, est.chi2(beta), eig[:, 0], status, iterations)
