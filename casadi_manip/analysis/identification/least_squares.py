"""Two-step weighted least squares of the base parameters from measured torques, with
their covariance."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import ArrayLike

from ..._budget import check_memory
from ..._checks import NumericalError, as_float, as_vector, check_finite
from ._model import identification_model
from .base import BaseParameters, base_for
from .regressor import _regressor_bytes, _samples, _states, armature_torque, stacked_regressor

__all__ = ["EXCITATION_RCOND", "MIN_RCOND", "Estimate", "estimate", "torque_rms"]

#: Default relative tolerance below which a recording is said not to excite a base parameter.
EXCITATION_RCOND = 1e-6
#: The smallest ``rcond`` taken: below it the rounding of the SVD (1e-16 relative) decides the
#: rank, and a recording without motion would pass with standard deviations of 1e13 and more.
MIN_RCOND = 1e-12
_MAX_REWEIGHTING = 20  # re-estimations of the noise variances (they settle in a few)


def _check_rcond(rcond) -> float:
    try:
        return as_float(rcond, "rcond", low=MIN_RCOND, high=1.0, high_open=True)
    except ValueError as exc:
        raise ValueError(
            f"{exc} (rcond, the relative singular value below which a base parameter counts as "
            f"unexcited, must be in [{MIN_RCOND:g}, 1))"
        ) from None


@dataclasses.dataclass(frozen=True)
class Estimate:
    """A weighted least-squares estimate of the base parameters.

    Attributes
    ----------
    base : BaseParameters
    beta : ndarray, shape (rank,)
        The estimate.
    covariance : ndarray, shape (rank, rank)
        Its covariance ``(W_b^T S^-1 W_b)^-1``, ``S`` the per-joint noise variances.
    information : ndarray, shape (rank, rank)
        ``W_b^T S^-1 W_b`` (the inverse of ``covariance``).
    sigma : ndarray, shape (n_dof,)
        The torque-noise standard deviation of each joint, estimated from the residuals
        of the ordinary least-squares fit (first step).
    residual_rms : ndarray, shape (n_dof,)
        RMS of the weighted fit's residuals on each joint.
    condition_number : float
        Condition number of the data's base regressor ``W_b`` (as is, SI units).
    n_samples : int
    joint_names : tuple of str
    """

    base: BaseParameters
    beta: np.ndarray
    covariance: np.ndarray
    information: np.ndarray
    sigma: np.ndarray
    residual_rms: np.ndarray
    condition_number: float
    n_samples: int
    joint_names: tuple[str, ...]

    @property
    def std(self) -> np.ndarray:
        """Standard deviations of ``beta``."""
        return np.sqrt(np.diag(self.covariance))

    @property
    def relative_std(self) -> np.ndarray:
        """``100 std / |beta|`` [%] (``inf`` for an estimate of exactly zero)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.beta != 0, 100 * self.std / np.abs(self.beta), np.inf)

    @property
    def covariance_condition(self) -> float:
        """Condition number of the covariance (of ``W_b^T S^-1 W_b``)."""
        return float(np.linalg.cond(self.information))

    def chi2(self, beta_true: ArrayLike) -> float:
        """``(beta - beta_true)^T Cov^-1 (beta - beta_true)``: chi-square with ``rank``
        degrees of freedom when the model holds and the noise is white.

        Parameters
        ----------
        beta_true : array_like, shape (rank,)
            The true base parameters.
        """
        e = self.beta - np.asarray(beta_true, dtype=float)
        return float(e @ self.information @ e)

    def predict(self, robot, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> np.ndarray:
        """Joint torques ``Y_b beta + tau_a`` at the samples, shape ``(N, n_dof)``.

        Parameters
        ----------
        robot : Robot
            The robot the estimate is of.
        q, qd, qdd : array_like, shape (N, n_dof)
            The samples, one row each.
        """
        W = stacked_regressor(robot, q, qd, qdd)
        tau = (self.base.regressor(W) @ self.beta).reshape(-1, robot.n_dof)
        return tau + armature_torque(robot, q, qd, qdd)

    def table(self) -> str:
        """A Markdown table: name, expression, estimate, standard deviation, relative std."""
        rows = ["| base parameter | = | estimate | std | rel. std [%] |", "|---|---|---:|---:|---:|"]
        for name, text, b, s, r in zip(
            self.base.names, self.base.expressions(), self.beta, self.std, self.relative_std, strict=False
        ):
            rows.append(f"| {name} | {text} | {b:.6g} | {s:.3g} | {r:.3g} |")
        return "\n".join(rows)


def _unexcited(base: BaseParameters, Wb: np.ndarray, rcond: float) -> str | None:
    """``None`` if the data's base regressor has full rank at ``rcond``, else a message that
    names the directions it cannot see."""
    norms = np.linalg.norm(Wb, axis=0)
    scale = np.where(norms > 0, norms, 1.0)
    _, s, Vt = np.linalg.svd(Wb / scale, full_matrices=False)
    weak = np.flatnonzero(s < rcond * max(float(s[0]), 1e-300))
    if weak.size == 0:
        return None
    exprs = base.expressions()
    # The directions of beta that leave W_b beta (almost) unchanged, in reduced echelon form
    # (Gauss-Jordan with full pivoting): each has a 1 on its own base parameter, 0 on the others'.
    V = Vt[weak] / scale
    free = np.ones(V.shape[1], dtype=bool)
    for row in range(V.shape[0]):
        sub = np.abs(V[row:]) * free
        i, j = np.unravel_index(int(np.argmax(sub)), sub.shape)
        V[[row, row + i]] = V[[row + i, row]]
        V[row] /= V[row, j]
        others = np.arange(V.shape[0]) != row
        V[others] -= np.outer(V[others, j], V[row])
        free[j] = False
    directions, involved, heavy = [], [], []
    for v in V[:6]:
        v = v / np.abs(v).max()
        top = [i for i in np.argsort(-np.abs(v))[:4] if abs(v[i]) > 1e-3]
        directions.append(" ".join(f"{v[i]:+.3g} {base.names[i]}" for i in top))
        for i in top:
            if i not in involved:
                involved.append(i)
            lead = base.parameter_names[base.independent[i]]
            if lead not in heavy:
                heavy.append(lead)
    more = " | ..." if weak.size > 6 else ""
    named = "; ".join(f"{base.names[i]} = {exprs[i]}" for i in sorted(involved))
    return (
        f"too little excitation: the recording's base regressor has rank {base.rank - weak.size} of "
        f"the {base.rank} structural base parameters (relative tolerance {rcond:g}), {weak.size} short; "
        f"the data cannot see the direction(s) {' | '.join(directions)}{more} of beta, with the largest "
        f"weights on {', '.join(heavy)} ({named}). Move every joint, with speed and acceleration, "
        "through more of its range (casadi_manip.analysis.excitation.exciting_trajectory)"
    )


def estimate(
    robot,
    q: ArrayLike,
    qd: ArrayLike,
    qdd: ArrayLike,
    tau: ArrayLike,
    base: BaseParameters | None = None,
    rcond: float = EXCITATION_RCOND,
) -> Estimate:
    """Two-step weighted least squares of the base parameters from measured torques.

    1. Ordinary least squares of ``W_b beta = y`` with ``y = tau - tau_a`` stacked;
       the noise variance of joint ``i`` is ``sigma_i^2 = |r_i|^2 / (N - rank / n_dof)``
       from its residuals ``r_i`` (the ``N n_dof - rank`` degrees of freedom shared
       evenly between the joints).
    2. Least squares with each joint's rows divided by ``sigma_i``; the covariance of the
       estimate is ``(W_b^T S^-1 W_b)^-1``, ``S = diag(sigma_i^2)``.

    Step 2 is repeated with ``sigma_i`` from its own residuals until they settle (relative
    change below 1e-4, at most 20 times): with very different noise levels the residuals
    of the unweighted first step carry the noisy joints' noise into the quiet joints'
    variances (an overestimate of order ``rank / N`` times the noisy variance).

    Parameters
    ----------
    robot : Robot
    q, qd, qdd, tau : array_like, shape (N, n_dof)
        One row per sample.
    base : BaseParameters, optional
        Default :func:`base_parameters` of ``robot``.
    rcond : float
        A recording whose column-normalized base regressor has a singular value below
        ``rcond`` times the largest does not excite every base parameter: ``ValueError``.
        In ``[MIN_RCOND, 1)`` = ``[1e-12, 1)`` (default ``1e-6``): below, the rounding of the
        SVD would decide, and a recording without motion would pass.

    Raises
    ------
    ValueError
        For a bad argument or malformed samples (before any work), too few samples (fewer
        rows than twice the number of base parameters), or too little excitation, naming the
        directions of ``beta`` the data cannot see and the parameters with the largest
        weights in them.
    NumericalError
        When the finite torques still give a non-finite estimate or covariance (torques so
        large, ``1e300``, that their squares overflow).
    """
    robot = identification_model(robot)
    rcond = _check_rcond(rcond)
    q, qd, qdd = _states(robot, q, qd, qdd)
    tau = _samples(robot, tau, "tau", q.shape[0])
    N, n = q.shape
    check_memory(_regressor_bytes(robot, N), f"q, qd, qdd and tau ({N} samples)")
    base = base_for(robot, base)
    r = base.rank
    if N * n < 2 * r:
        raise ValueError(
            f"too few samples: {N} samples of {n} joints give {N * n} equations for {r} base "
            f"parameters; at least {math.ceil(2 * r / n)} samples are needed"
        )
    Wb = base.regressor(stacked_regressor(robot, q, qd, qdd))
    y = (tau - armature_torque(robot, q, qd, qdd)).ravel()
    problem = _unexcited(base, Wb, rcond)
    if problem:
        raise ValueError(problem)
    cond = float(np.linalg.cond(Wb))
    # Least squares on the torques scaled to a largest magnitude of 1 (the weighting does not
    # depend on their scale), scaled back at the end: torques of 1e200 do not overflow on the way,
    # and a result that does not fit in a float (a covariance of 1e600) is refused.
    check_finite(y, "estimate", ("tau",), hint="the torques less the rotor torques overflow")
    scale = np.float64(np.abs(y).max() or 1.0)  # numpy: an overflow gives inf, not an OverflowError
    yn = y / scale
    dof = max(N - r / n, 1.0)
    floor = 1e-12 * (float(np.sqrt(np.mean(yn**2))) or 1.0)  # noise-free data: any weights will do
    beta = np.linalg.lstsq(Wb, yn, rcond=None)[0]
    sigma = np.zeros(n)
    for _ in range(_MAX_REWEIGHTING):
        res = (yn - Wb @ beta).reshape(N, n)
        new_sigma = np.maximum(np.sqrt(np.sum(res**2, axis=0) / dof), floor)
        settled = np.all(np.abs(new_sigma - sigma) <= 1e-4 * new_sigma)
        sigma = new_sigma
        w = np.tile(1.0 / sigma, N)
        A = Wb * w[:, None]
        beta = np.linalg.lstsq(A, yn * w, rcond=None)[0]
        if settled:
            break
    _, sv, Vt = np.linalg.svd(A, full_matrices=False)
    res = (yn - Wb @ beta).reshape(N, n)
    info_n, cov_n = A.T @ A, (Vt.T / sv**2) @ Vt
    with np.errstate(over="ignore", under="ignore"):
        cov = cov_n * scale**2
        info = info_n / scale**2
        beta, sigma = beta * scale, sigma * scale
        rms = np.sqrt(np.mean(res**2, axis=0)) * scale
    hint = (
        f"the torques reach {np.abs(tau).max():.3g}: the covariance of the estimate does not fit in a float; "
        "give them in other units"
    )
    check_finite([beta, sigma, cov, info, rms], "estimate", ("tau",), hint=hint)
    if np.any((info == 0) & (info_n != 0)) or np.any((cov == 0) & (cov_n != 0)):
        raise NumericalError(
            f"estimate: the covariance or its inverse underflows; {hint}", "estimate", ("tau",)
        )
    return Estimate(base, beta, 0.5 * (cov + cov.T), info, sigma, rms, cond, N, tuple(robot.joint_names))


def torque_rms(
    robot,
    beta_or_estimate,
    q: ArrayLike,
    qd: ArrayLike,
    qdd: ArrayLike,
    tau: ArrayLike,
    base: BaseParameters | None = None,
) -> np.ndarray:
    """RMS per joint of the measured ``tau`` minus the torques the parameters predict.

    Parameters
    ----------
    robot : Robot
    beta_or_estimate : Estimate or array_like, shape (rank,)
        An estimate, or base-parameter values of ``base``.
    q, qd, qdd, tau : array_like, shape (N, n_dof)
        The samples, one row each.
    base : BaseParameters, optional
        The base of ``beta`` (default :func:`base_parameters` of ``robot``).
    """
    robot = identification_model(robot)
    if isinstance(beta_or_estimate, Estimate):
        base_for(robot, beta_or_estimate.base)
        pred = beta_or_estimate.predict(robot, q, qd, qdd)
    else:
        base = base_for(robot, base)
        beta = as_vector(beta_or_estimate, base.rank, "beta")
        W = base.regressor(stacked_regressor(robot, q, qd, qdd))
        pred = (W @ beta).reshape(-1, robot.n_dof)
        pred = pred + armature_torque(robot, q, qd, qdd)
    tau = _samples(robot, tau, "tau", pred.shape[0])
    return np.sqrt(np.mean((tau - pred) ** 2, axis=0))
