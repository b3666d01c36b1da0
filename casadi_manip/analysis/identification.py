"""Inertial-parameter identification from measured motion and torques.

The inverse dynamics of a rigid-body tree is linear in its inertial parameters ``p``
(10 per body, :mod:`casadi_manip.model.tree`): ``tau = Y(q, qd, qdd) p + tau_a``, with
the regressor ``Y`` (``model.functions["regressor"]``) and the rotor (armature) torques
``tau_a`` that do not depend on ``p``.  This module

* finds the **base parameters** ``beta = K p``: the linear combinations of ``p`` that the
  dynamics can tell apart (:func:`base_parameters`), so that ``Y p = Y_b beta`` with
  ``Y_b`` the columns of ``Y`` of the base parameters' lead parameters;
* **estimates** them from samples by two-step weighted least squares, with their
  covariance (:func:`estimate`);
* finds a **physically consistent** full parameter vector close to the estimate, every
  body's 4x4 pseudo-inertia positive definite, through the log-Cholesky
  parameterization of Rucker & Wensing (2022) solved with IPOPT
  (:func:`physically_consistent`);
* filters and differentiates recorded joint positions with a zero-phase
  Savitzky-Golay filter (:class:`SavitzkyGolay`) and runs the whole chain on a
  recording (:func:`identify`).

Exciting trajectories are in :mod:`casadi_manip.analysis.excitation`.  The method, the
filter and the file formats of ``casadi-manip identify`` are described in
``docs/identification.md``.

Examples
--------
A planar two-link arm (gravity in the plane of motion): 20 standard parameters, 6 base
parameters (Khalil & Kleinfinger's grouping: the second link's mass is seen only
through the first link's inertia and first moment).

>>> import casadi_manip as cm
>>> from casadi_manip.analysis.identification import base_parameters
>>> rows = [dict(a=0.5, alpha=0.0, d=0.0), dict(a=0.4, alpha=0.0, d=0.0)]
>>> arm = cm.Robot.from_dh(rows, masses=[2.0, 1.0], gravity=(0.0, -9.81, 0.0))
>>> base = base_parameters(arm)
>>> base.rank, arm.n_params
(6, 20)
>>> for line in base.describe().splitlines()[:3]:
...     print(line)
beta1 = mcx_link1 + 0.5 m_link2
beta2 = mcy_link1
beta3 = Izz_link1 + 0.25 m_link2
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._budget import check_memory, format_bytes
from .._checks import (
    NumericalError,
    SolverError,
    _real_array,
    as_float,
    as_instance,
    as_int,
    as_positive,
    as_vector,
    check_finite,
)
from .._progress import bar_for, ipopt_iterations, is_enabled
from ..model.tree import N_BODY_PARAMETERS

__all__ = [
    "BaseParameters",
    "Estimate",
    "Identification",
    "PhysicalEstimate",
    "SavitzkyGolay",
    "armature_torque",
    "base_from_regressor",
    "base_parameters",
    "check_recording",
    "estimate",
    "identify",
    "is_physical",
    "parameters_from_pseudo_inertia",
    "physically_consistent",
    "pseudo_inertia",
    "pseudo_inertia_eigenvalues",
    "savgol_coefficients",
    "savgol_filter",
    "stacked_regressor",
    "torque_rms",
]

#: Default relative tolerance of the structural rank (singular values of the column-normalized regressor).
RANK_TOL = 1e-8
#: Default relative tolerance below which a recording is said not to excite a base parameter.
EXCITATION_RCOND = 1e-6
#: The smallest ``rcond`` taken: below it the rounding of the SVD (1e-16 relative) decides the
#: rank, and a recording without motion would pass with standard deviations of 1e13 and more.
MIN_RCOND = 1e-12
#: The largest polynomial order of the Savitzky-Golay filter: up to it the weights reproduce
#: polynomials to 1e-10 (4e-11 at order 30, 6e-10 at 40); practical orders are 2 to 6.
MAX_FILTER_ORDER = 30
#: The most random states :func:`base_parameters` stacks: the rank needs a few times
#: ``n_params / n_dof`` (the default); 10^4 states of a 6-joint arm take seconds already.
MAX_BASE_SAMPLES = 100_000
_MAX_REWEIGHTING = 20  # re-estimations of the noise variances (they settle in a few)


# ================================================================= samples, regressor
def _check_robot(robot):
    """``robot`` if it is a rigid-body :class:`~casadi_manip.Robot`, else ``ValueError``."""
    from ..model.robot import Robot

    return as_instance(robot, Robot, "robot")


def _base_for(robot, base) -> BaseParameters:
    """``base``, checked to be the base parameters of ``robot``; ``None``: :func:`base_parameters`."""
    if base is None:
        return base_parameters(robot)
    as_instance(base, BaseParameters, "base")
    if base.parameter_names != tuple(robot.parameter_names):
        raise ValueError(f"base was computed for {base.n_params} parameters {list(base.parameter_names[:3])}..., "
                         f"not for this robot's {robot.n_params} {list(robot.parameter_names[:3])}...")
    return base


def _check_rcond(rcond) -> float:
    try:
        return as_float(rcond, "rcond", low=MIN_RCOND, high=1.0, high_open=True)
    except ValueError as exc:
        raise ValueError(f"{exc} (rcond, the relative singular value below which a base parameter counts as "
                         f"unexcited, must be in [{MIN_RCOND:g}, 1))") from None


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


def _regressor_bytes(robot, n_samples: int) -> float:
    """Bytes of the stacked regressor of ``n_samples`` samples and the copies made of it (the
    CasADi result, its numpy copy and reordering, the base columns and their weighting)."""
    return 8.0 * 5 * n_samples * robot.n_dof * robot.n_params


def _samples(robot, value: ArrayLike, name: str, n_rows: int | None = None) -> np.ndarray:
    """``value`` as a finite ``(N, n_dof)`` array (one row per sample)."""
    arr = _real_array(value, name, f"a real numeric array of shape (N, {robot.n_dof})")
    if arr.ndim == 1 and robot.n_dof == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[1] != robot.n_dof:
        raise ValueError(f"{name} must have shape (N, {robot.n_dof}) (one column per joint), got {arr.shape}")
    if n_rows is not None and arr.shape[0] != n_rows:
        raise ValueError(f"{name} must have {n_rows} rows (one per sample), got {arr.shape[0]}")
    if arr.shape[0] == 0:
        raise ValueError(f"{name} has no samples")
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        i, j = bad[0]
        raise ValueError(f"{name} must be finite: sample {i}, joint {robot.joint_names[j]!r} is {arr[i, j]}")
    return arr


def _states(robot, q, qd, qdd) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    q = _samples(robot, q, "q")
    return q, _samples(robot, qd, "qd", q.shape[0]), _samples(robot, qdd, "qdd", q.shape[0])


def stacked_regressor(robot, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> np.ndarray:
    """The regressors of ``N`` samples stacked, shape ``(N n_dof, n_params)``.

    Row ``k n_dof + i`` is joint ``i`` at sample ``k``, so that
    ``stacked_regressor(...) @ p == (tau - armature_torque(...)).ravel()``.

    Parameters
    ----------
    robot : Robot
    q, qd, qdd : array_like, shape (N, n_dof)
        Joint positions, rates and accelerations, one row per sample.
    """
    _check_robot(robot)
    q, qd, qdd = _states(robot, q, qd, qdd)
    N, n = q.shape
    check_memory(_regressor_bytes(robot, N), f"the regressor of {N} samples")
    out = np.array(robot.functions["regressor"].map(N)(q.T, qd.T, qdd.T))
    return out.reshape(n, N, -1).transpose(1, 0, 2).reshape(N * n, -1)


def armature_torque(robot, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> np.ndarray:
    """The part of the inverse dynamics that does not depend on ``p`` (the rotor torques
    ``armature * qdd``), shape ``(N, n_dof)``: the inverse dynamics with ``p = 0``."""
    _check_robot(robot)
    q, qd, qdd = _states(robot, q, qd, qdd)
    N = q.shape[0]
    f = robot.functions["inverse_dynamics"].map(N)
    return np.array(f(q.T, qd.T, qdd.T, np.zeros((6, N)), np.zeros((robot.n_params, N)))).T


def _random_states(robot, n_samples: int, rng: np.random.Generator):
    q = np.array([robot.random_configuration(rng) for _ in range(n_samples)])
    return q, rng.normal(size=q.shape), rng.normal(size=q.shape)


# ===================================================================== base parameters
def _fmt_term(coefficient: float, name: str, first: bool) -> str:
    sign = "-" if coefficient < 0 else "+"
    mag = abs(coefficient)
    body = name if math.isclose(mag, 1.0, rel_tol=1e-9) else f"{mag:.6g} {name}"
    if first:
        return body if sign == "+" else f"-{body}"
    return f" {sign} {body}"


@dataclasses.dataclass(frozen=True)
class BaseParameters:
    """The base parameters ``beta = K p`` of a robot: what its dynamics can identify.

    Attributes
    ----------
    names : tuple of str
        ``("beta1", "beta2", ...)``.
    K : ndarray, shape (rank, n_params)
        ``beta = K p``.  Column ``independent[i]`` of ``K`` is the unit vector ``e_i``
        (base parameter ``i`` is its lead parameter plus the parameters regrouped into it).
    rank : int
        The number of base parameters: the rank of the stacked regressor.
    independent : tuple of int
        The lead parameter of each base parameter (indices into ``parameter_names``):
        ``Y p = Y[:, independent] @ (K p)`` for every state.
    parameter_names : tuple of str
        The names of ``p`` (``robot.parameter_names``).
    singular_values : ndarray
        Singular values of the column-normalized stacked regressor the base was found
        from (its numerical rank is ``rank``).
    """

    names: tuple[str, ...]
    K: np.ndarray
    rank: int
    independent: tuple[int, ...]
    parameter_names: tuple[str, ...]
    singular_values: np.ndarray

    @property
    def n_params(self) -> int:
        return self.K.shape[1]

    @property
    def unidentifiable(self) -> tuple[str, ...]:
        """Parameters that appear in no base parameter (the dynamics do not depend on them)."""
        return tuple(n for n, col in zip(self.parameter_names, self.K.T) if not np.any(col))

    def beta(self, p: ArrayLike) -> np.ndarray:
        """``K p``: the base parameters of a full parameter vector.

        Parameters
        ----------
        p : array_like, shape (n_params,)
            A full inertial-parameter vector.
        """
        return self.K @ as_vector(p, self.n_params, "p")

    def regressor(self, Y: np.ndarray) -> np.ndarray:
        """The base regressor ``Y_b`` (the columns ``independent`` of ``Y``): ``Y p = Y_b K p``.

        Parameters
        ----------
        Y : ndarray, shape (rows, n_params)
            A regressor of the full parameters (stacked samples).
        """
        return np.asarray(Y)[:, list(self.independent)]

    def full_parameters(self, beta: ArrayLike, prior: ArrayLike) -> np.ndarray:
        """A full ``p`` with ``K p = beta``: ``prior`` for the parameters the data cannot see
        apart, each lead parameter adjusted.

        Parameters
        ----------
        beta : array_like, shape (rank,)
            The base parameters.
        prior : array_like, shape (n_params,)
            The full vector that gives what ``beta`` does not determine.
        """
        beta = as_vector(beta, self.rank, "beta")
        p = as_vector(prior, self.n_params, "prior").copy()
        lead = list(self.independent)
        p[lead] = 0.0
        p[lead] = beta - self.K @ p
        return p

    def expressions(self) -> tuple[str, ...]:
        """Each base parameter as text, e.g. ``"Izz_link1 + 0.25 m_link2"`` (6 digits)."""
        out = []
        for i, row in enumerate(self.K):
            lead = self.independent[i]
            order = [lead] + [j for j in np.flatnonzero(row) if j != lead]
            terms = (_fmt_term(row[j], self.parameter_names[j], k == 0) for k, j in enumerate(order))
            out.append("".join(terms))
        return tuple(out)

    def describe(self, values: ArrayLike | None = None) -> str:
        """One line per base parameter, ``beta3 = Izz_link2 + 0.04 m_link3 + ...``, with its
        value when ``values`` is given; then the parameters that appear in none.

        Parameters
        ----------
        values : array_like, shape (rank,), optional
            Values of the base parameters to print beside them.
        """
        lines = []
        for i, (name, text) in enumerate(zip(self.names, self.expressions())):
            lines.append(f"{name} = {text}" + ("" if values is None else f"  = {float(values[i]):.6g}"))
        if self.unidentifiable:
            lines.append("not in any base parameter (no effect on the dynamics): "
                         + ", ".join(self.unidentifiable))
        return "\n".join(lines)


def _independent_in_order(Wn: np.ndarray, tol: float) -> list[int]:
    """Columns of ``Wn`` (unit-norm or zero) independent of the ones before them: Gram-Schmidt
    in the given order (twice, for orthogonality), a column kept when its residual exceeds ``tol``
    (the ``|R_jj|`` of a QR of ``Wn``, Gautier's 1990 rule)."""
    basis = np.zeros((Wn.shape[0], 0))
    keep = []
    for j in range(Wn.shape[1]):
        v = Wn[:, j].copy()
        for _ in range(2):
            v -= basis @ (basis.T @ v)
        norm = np.linalg.norm(v)
        if norm > tol:
            keep.append(j)
            basis = np.column_stack([basis, v / norm])
    return keep


def _independent_pivoted(Wn: np.ndarray, rank: int) -> list[int]:
    """Businger-Golub pivoting: at each step the column with the largest residual norm."""
    R = Wn.copy()
    keep: list[int] = []
    for _ in range(rank):
        norms = np.linalg.norm(R, axis=0)
        norms[keep] = -1.0
        j = int(np.argmax(norms))
        keep.append(j)
        v = R[:, j] / norms[j]
        R -= np.outer(v, v @ R)
    return sorted(keep)


def base_from_regressor(W: np.ndarray, parameter_names: Sequence[str],
                        tol: float = RANK_TOL) -> BaseParameters:
    """The base parameters of a stacked regressor ``W`` (rows: samples, columns: parameters).

    The columns are normalized to unit length (so that units do not matter) and the rank
    ``r`` is the number of singular values above ``tol`` times the largest.  The lead
    parameters are chosen in the order of ``parameter_names`` (a QR without reordering:
    a parameter is a lead when its column is not a combination of the columns before it),
    so that a body's mass is regrouped into the inertia of the link before it, as in
    Khalil & Kleinfinger's rules; if rounding makes that selection disagree with the rank,
    the lead columns are chosen by column pivoting instead.  Then
    ``W_dep = W_lead R`` (least squares, exact to rounding) and ``K = [I, R]``, permuted back;
    coefficients below ``1e-9`` (in the normalized columns) are set to zero.
    """
    W = _real_array(W, "W", "a real numeric matrix (rows: samples, columns: parameters)")
    names = tuple(parameter_names)
    if not all(isinstance(n, str) for n in names):
        raise ValueError("parameter_names must be strings")
    if W.ndim != 2 or W.shape[1] != len(names) or W.shape[0] == 0:
        raise ValueError(f"W must have rows and one column per parameter ({len(names)}), got shape {W.shape}")
    if not np.all(np.isfinite(W)):
        raise ValueError("W must be finite")
    tol = _check_tol(tol)
    norms = np.linalg.norm(W, axis=0)
    if not np.any(norms > 0):
        raise ValueError("the regressor is zero: the samples do not move the robot at all")
    live = norms > 1e-12 * norms.max()
    scale = np.where(live, norms, 1.0)
    Wn = np.where(live, W / scale, 0.0)
    s = np.linalg.svd(Wn, compute_uv=False)
    rank = int(np.sum(s > tol * s[0]))
    lead = _independent_in_order(Wn, 100 * tol)
    if len(lead) != rank:
        lead = _independent_pivoted(Wn, rank)
    dep = [j for j in range(len(names)) if j not in lead]
    Rn = np.linalg.lstsq(Wn[:, lead], Wn[:, dep], rcond=None)[0] if dep else np.zeros((rank, 0))
    Rn[np.abs(Rn) < 1e-9] = 0.0
    K = np.zeros((rank, len(names)))
    K[:, lead] = np.eye(rank)
    K[:, dep] = Rn * scale[dep][None, :] / scale[lead][:, None]
    return BaseParameters(tuple(f"beta{i + 1}" for i in range(rank)), K, rank, tuple(lead), names, s)


def _check_tol(tol) -> float:
    return as_float(tol, "tol", low=0.0, high=1.0, low_open=True, high_open=True)


def base_parameters(robot, n_samples: int | None = None, rng: np.random.Generator | None = None,
                    tol: float = RANK_TOL) -> BaseParameters:
    """The base parameters of ``robot`` from its regressor stacked at random states.

    Parameters
    ----------
    robot : Robot
    n_samples : int, optional
        Number of random states (default: enough for four rows per parameter, at least 50;
        at most :data:`MAX_BASE_SAMPLES`, and as many as fit in memory).
        Positions are uniform within the joint limits (``robot.random_configuration``),
        rates and accelerations standard normal.
    rng : numpy.random.Generator, optional
        Default: a fixed seed, so that the base is reproducible.
    tol : float
        Relative rank tolerance (:func:`base_from_regressor`).

    Returns
    -------
    BaseParameters

    Raises
    ------
    ValueError
        For a bad argument, before any work: ``n_samples`` not an integer in
        ``[1, MAX_BASE_SAMPLES]`` or too many for the memory, ``tol`` not in (0, 1), ``rng``
        not a ``numpy.random.Generator``.
    """
    _check_robot(robot)
    rng = np.random.default_rng(0) if rng is None else as_instance(rng, np.random.Generator, "rng")
    tol = _check_tol(tol)
    default = max(50, math.ceil(4 * robot.n_params / robot.n_dof))
    n_samples = default if n_samples is None else as_int(n_samples, "n_samples", 1)
    if n_samples > MAX_BASE_SAMPLES:
        raise ValueError(f"n_samples must be an integer <= {MAX_BASE_SAMPLES}, got {n_samples}: the rank needs a "
                         f"few states per parameter (the default is {default}), more only cost time")
    check_memory(_regressor_bytes(robot, n_samples), f"n_samples={n_samples}")
    W = stacked_regressor(robot, *_random_states(robot, n_samples, rng))
    return base_from_regressor(W, robot.parameter_names, tol)


# ========================================================================== estimation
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
        for name, text, b, s, r in zip(self.base.names, self.base.expressions(), self.beta, self.std,
                                       self.relative_std):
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
    return (f"too little excitation: the recording's base regressor has rank {base.rank - weak.size} of "
            f"the {base.rank} structural base parameters (relative tolerance {rcond:g}), {weak.size} short; "
            f"the data cannot see the direction(s) {' | '.join(directions)}{more} of beta, with the largest "
            f"weights on {', '.join(heavy)} ({named}). Move every joint, with speed and acceleration, "
            "through more of its range (casadi_manip.analysis.excitation.exciting_trajectory)")


def estimate(robot, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, tau: ArrayLike,
             base: BaseParameters | None = None, rcond: float = EXCITATION_RCOND) -> Estimate:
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
    _check_robot(robot)
    rcond = _check_rcond(rcond)
    q, qd, qdd = _states(robot, q, qd, qdd)
    tau = _samples(robot, tau, "tau", q.shape[0])
    N, n = q.shape
    check_memory(_regressor_bytes(robot, N), f"q, qd, qdd and tau ({N} samples)")
    base = _base_for(robot, base)
    r = base.rank
    if N * n < 2 * r:
        raise ValueError(f"too few samples: {N} samples of {n} joints give {N * n} equations for {r} base "
                         f"parameters; at least {math.ceil(2 * r / n)} samples are needed")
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
    hint = (f"the torques reach {np.abs(tau).max():.3g}: the covariance of the estimate does not fit in a float; "
            "give them in other units")
    check_finite([beta, sigma, cov, info, rms], "estimate", ("tau",), hint=hint)
    if np.any((info == 0) & (info_n != 0)) or np.any((cov == 0) & (cov_n != 0)):
        raise NumericalError(f"estimate: the covariance or its inverse underflows; {hint}", "estimate", ("tau",))
    return Estimate(base, beta, 0.5 * (cov + cov.T), info, sigma, rms, cond, N, tuple(robot.joint_names))


def torque_rms(robot, beta_or_estimate, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, tau: ArrayLike,
               base: BaseParameters | None = None) -> np.ndarray:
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
    _check_robot(robot)
    if isinstance(beta_or_estimate, Estimate):
        _base_for(robot, beta_or_estimate.base)
        pred = beta_or_estimate.predict(robot, q, qd, qdd)
    else:
        base = _base_for(robot, base)
        beta = as_vector(beta_or_estimate, base.rank, "beta")
        W = base.regressor(stacked_regressor(robot, q, qd, qdd))
        pred = (W @ beta).reshape(-1, robot.n_dof)
        pred = pred + armature_torque(robot, q, qd, qdd)
    tau = _samples(robot, tau, "tau", pred.shape[0])
    return np.sqrt(np.mean((tau - pred) ** 2, axis=0))


# ================================================================ physical consistency
def _inertia(pi) -> np.ndarray:
    return np.array([[pi[4], pi[5], pi[7]], [pi[5], pi[6], pi[8]], [pi[7], pi[8], pi[9]]])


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
    I = _inertia(pi)
    J = np.zeros((4, 4))
    J[:3, :3] = 0.5 * np.trace(I) * np.eye(3) - I
    J[:3, 3] = J[3, :3] = pi[1:4]
    J[3, 3] = pi[0]
    return J


def parameters_from_pseudo_inertia(J: ArrayLike) -> np.ndarray:
    """The 10 parameters of a pseudo-inertia (inverse of :func:`pseudo_inertia`)."""
    J = np.asarray(J, dtype=float)
    S = 0.5 * (J[:3, :3] + J[:3, :3].T)
    I = np.trace(S) * np.eye(3) - S
    h = 0.5 * (J[:3, 3] + J[3, :3])
    return np.array([J[3, 3], *h, I[0, 0], I[0, 1], I[1, 1], I[0, 2], I[1, 2], I[2, 2]])


def pseudo_inertia_eigenvalues(p: ArrayLike) -> np.ndarray:
    """The eigenvalues of every body's pseudo-inertia, shape ``(n_bodies, 4)``, ascending."""
    p = np.asarray(p, dtype=float)
    if p.ndim != 1 or p.size % N_BODY_PARAMETERS:
        raise ValueError(f"p must hold {N_BODY_PARAMETERS} parameters per body, got shape {p.shape}")
    return np.array([np.linalg.eigvalsh(pseudo_inertia(pi)) for pi in p.reshape(-1, N_BODY_PARAMETERS)])


def is_physical(p: ArrayLike) -> bool:
    """Whether every body's pseudo-inertia is positive definite (its smallest eigenvalue
    above ``1e-12`` times its largest)."""
    eig = pseudo_inertia_eigenvalues(p)
    return bool(np.all(eig[:, 0] > 1e-12 * np.maximum(np.abs(eig[:, -1]), 1e-300)))


def _log_cholesky_symbolic(theta: ca.SX) -> ca.SX:
    """``J = U U^T`` (SX) of Rucker & Wensing's log-Cholesky coordinates
    ``theta = (alpha, d1, d2, d3, s12, s23, s13, t1, t2, t3)``."""
    a, d1, d2, d3, s12, s23, s13, t1, t2, t3 = (theta[i] for i in range(10))
    U = ca.exp(a) * ca.vertcat(ca.horzcat(ca.exp(d1), s12, s13, t1), ca.horzcat(0, ca.exp(d2), s23, t2),
                               ca.horzcat(0, 0, ca.exp(d3), t3), ca.horzcat(0, 0, 0, 1))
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
        Every body's pseudo-inertia is positive definite.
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


def physically_consistent(robot, est: Estimate, prior: ArrayLike | None = None, regularization: float = 1e-3,
                          max_iter: int = 500, progress=False) -> PhysicalEstimate:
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
    positive-definite pseudo-inertias (eigenvalues raised to 1e-6 of the largest).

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
    _check_robot(robot)
    as_instance(est, Estimate, "est")
    _base_for(robot, est.base)
    prior = _check_prior(robot, prior)
    regularization = as_positive(regularization, "regularization")
    max_iter = as_int(max_iter, "max_iter", 1)
    is_enabled(progress)
    nb = robot.n_params // N_BODY_PARAMETERS
    # The prior bodies with their pseudo-inertia's eigenvalues raised to 1% of its largest (a
    # massless link: to 1e-5 of the heaviest body's): the divergence stays well conditioned, and
    # a thin prior link does not turn into a stiff pull on the data's directions.
    J0 = [pseudo_inertia(pi) for pi in prior.reshape(nb, N_BODY_PARAMETERS)]
    heaviest = max(max(float(np.linalg.eigvalsh(J).max()) for J in J0), 1e-12)
    J0 = [_nearest_positive(J, 1e-2 * max(float(np.linalg.eigvalsh(J).max()), 1e-3 * heaviest)) for J in J0]
    start = est.base.full_parameters(est.beta, prior)
    theta0 = []
    for b, pi in enumerate(start.reshape(nb, N_BODY_PARAMETERS)):
        J = pseudo_inertia(pi)
        floor = 1e-6 * max(float(np.linalg.eigvalsh(J).max()), float(np.linalg.eigvalsh(J0[b]).max()))
        theta0.append(_log_cholesky(_nearest_positive(J, floor)))
    theta = ca.SX.sym("theta", 10 * nb)
    p_sym, divergence = [], 0
    for b in range(nb):
        th = theta[10 * b:10 * b + 10]
        J = _log_cholesky_symbolic(th)
        p_sym += [J[3, 3], J[0, 3], J[1, 3], J[2, 3]]
        tr = J[0, 0] + J[1, 1] + J[2, 2]
        I = tr * ca.DM.eye(3) - J[:3, :3]
        p_sym += [I[0, 0], I[0, 1], I[1, 1], I[0, 2], I[1, 2], I[2, 2]]
        J0inv = np.linalg.inv(J0[b])
        logdet = 8 * th[0] + 2 * (th[1] + th[2] + th[3]) - np.linalg.slogdet(J0[b])[1]
        divergence += ca.sum1(ca.sum2(ca.DM(J0inv) * J)) - logdet - 4
    p_expr = ca.vertcat(*p_sym)
    # The chi-square distance as e^T e with e = L (K p - beta_hat), L^T L = Cov^-1, and e a variable
    # tied by equality constraints: the stiff data term (weights 1/std^2) then sits in the constraint
    # Jacobian, which IPOPT scales, instead of in a badly conditioned objective.
    lam, Q = np.linalg.eigh(est.information)
    L = np.sqrt(np.maximum(lam, 0.0))[:, None] * Q.T
    r = est.base.rank
    e = ca.SX.sym("e", r)
    residual = ca.DM(L @ est.base.K) @ p_expr - ca.DM(L @ est.beta)
    theta0 = np.concatenate(theta0)
    e0 = np.array(ca.Function("e0", [theta], [residual])(theta0)).ravel()
    nlp = {"x": ca.vertcat(theta, e), "f": ca.dot(e, e) + regularization * divergence, "g": residual - e}
    opts = {"ipopt.print_level": 0, "ipopt.max_iter": int(max_iter), "ipopt.sb": "yes", "print_time": False,
            "ipopt.tol": 1e-10, "show_eval_warnings": False}
    with bar_for(progress, desc="physically consistent fit", unit="it") as bar:
        if is_enabled(progress):
            opts["iteration_callback"] = ipopt_iterations("physically_consistent_progress", nlp["x"].numel(),
                                                          nlp["g"].numel(), 0, bar)
        solver = ca.nlpsol("physically_consistent", "ipopt", nlp, opts)
        sol = solver(x0=np.concatenate([theta0, e0]), lbg=0, ubg=0)
    stats = solver.stats()
    status, iterations = str(stats.get("return_status", "")), int(stats.get("iter_count", 0))
    x = np.array(sol["x"]).ravel()
    p = np.array(ca.Function("p_of_theta", [theta], [p_expr])(x[:theta.numel()])).ravel()
    failure = None
    if not stats.get("success", False):
        failure = status
    elif not np.all(np.isfinite(p)):
        failure = "non-finite"
    elif not is_physical(p):
        failure = "not physical"
    if failure is not None:
        raise SolverError(f"the physically consistent fit did not succeed: IPOPT returned {status} after "
                          f"{iterations} iterations (max_iter={max_iter})"
                          + ("" if failure == status else f", with a point that is {failure}"),
                          solver="ipopt", status=failure, iteration=iterations,
                          inputs={"regularization": regularization, "max_iter": max_iter})
    beta = est.base.K @ p
    eig = pseudo_inertia_eigenvalues(p)
    return PhysicalEstimate(p, beta, est.chi2(beta), eig[:, 0], status, iterations)


# ======================================================================== the filter
def _check_filter(window, order) -> int:
    """``window`` (an odd integer >= 3) after checking ``order`` and the memory of the fit."""
    window = as_int(window, "window", 3)
    order = as_int(order, "order", 0, MAX_FILTER_ORDER)
    if window % 2 == 0:
        raise ValueError(f"the Savitzky-Golay window must be an odd number of samples >= 3, got {window}")
    if order >= window:
        raise ValueError(f"the Savitzky-Golay order must be in [0, window - 1] = [0, {window - 1}], got {order}")
    # the Vandermonde matrix, its pseudo-inverse and the SVD's factors: about 4 copies
    check_memory(4 * 8.0 * window * (order + 1), f"window={window} (order {order})",
                 hint="the filter window is a number of samples, far fewer than the recording's")
    return window


def savgol_coefficients(window: int, order: int, deriv: int = 0, dt: float = 1.0) -> np.ndarray:
    """Savitzky-Golay weights: ``c @ x[k - m : k + m + 1]`` is the ``deriv``-th derivative at
    sample ``k`` of the least-squares polynomial of degree ``order`` through the ``window =
    2 m + 1`` samples around it (spacing ``dt``).

    The window is symmetric, so the smoothing (``deriv`` even) is a symmetric and the
    derivative (``deriv`` odd) an antisymmetric FIR filter: zero phase (a pure ``pi/2``
    for odd derivatives) at every frequency.  It is exact for polynomials of degree at
    most ``order``.

    Examples
    --------
    >>> import numpy as np
    >>> c = savgol_coefficients(5, 2, deriv=1, dt=0.1)
    >>> t = np.arange(-2, 3) * 0.1
    >>> float(np.round(c @ t**2, 12)), float(np.round(c @ t, 12))  # d/dt t^2 and d/dt t at t = 0
    (0.0, 1.0)

    Raises
    ------
    ValueError
        Before any work: ``window`` not an odd integer >= 3, ``order`` not an integer in
        ``[0, min(window - 1, MAX_FILTER_ORDER)]``, ``deriv`` not in ``[0, order]``, ``dt``
        not positive and finite, or a window whose least-squares fit would not fit in memory.
    """
    window, order, deriv = _check_filter(window, order), int(order), as_int(deriv, "deriv", 0)
    if deriv > order:
        raise ValueError(f"the derivative order must be in [0, order] = [0, {order}], got {deriv}")
    dt = as_positive(dt, "dt")
    m = window // 2
    x = np.arange(-m, m + 1) / m
    V = x[:, None] ** np.arange(order + 1)[None, :]
    row = np.linalg.pinv(V)[deriv]
    return row * math.factorial(deriv) / (m * dt) ** deriv


def savgol_filter(x: ArrayLike, window: int, order: int, deriv: int = 0, dt: float = 1.0) -> np.ndarray:
    """The Savitzky-Golay estimate (:func:`savgol_coefficients`) at every sample whose window
    lies inside the record: ``len(x) - window + 1`` rows (``window // 2`` dropped at each
    end), along the first axis.

    Parameters
    ----------
    x : array_like, shape (N, ...)
        The samples (finite, real), along the first axis.
    window, order, deriv, dt
        As in :func:`savgol_coefficients`.
    """
    x = _real_array(x, "x", "a real numeric array with the samples along its first axis")
    if x.ndim == 0:
        raise ValueError("x must have the samples along its first axis, got a single number")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"x must be finite, got {x.ravel()[np.flatnonzero(~np.isfinite(x.ravel()))[0]]}")
    window = as_int(window, "window", 3)
    if x.shape[0] < window:
        raise ValueError(f"x has {x.shape[0]} samples, fewer than the filter window ({window})")
    c = savgol_coefficients(window, order, deriv, dt)
    views = np.lib.stride_tricks.sliding_window_view(x, window, axis=0)
    return views @ c


def _default_window(dt, order, span) -> int:
    """The window of :meth:`SavitzkyGolay.default`: the odd number of samples nearest
    ``span / dt``, at least ``order + 3`` (checked for the memory it needs)."""
    dt, span = as_positive(dt, "dt"), as_positive(span, "span")
    order = as_int(order, "order", 0, MAX_FILTER_ORDER)
    samples = span / dt
    if not samples < 1e15:
        raise ValueError(f"span={span:g} s at dt={dt:g} s would be a window of {samples:.3g} samples, which would "
                         f"need about {format_bytes(4 * 8.0 * samples * (order + 1))} of memory; pass a window")
    window = max(2 * round(samples / 2) + 1, order + 3 + (order % 2 == 1))
    check_memory(4 * 8.0 * window * (order + 1), f"span={span:g} s at dt={dt:g} s (a window of {window} samples)")
    return window


@dataclasses.dataclass(frozen=True)
class SavitzkyGolay:
    """A Savitzky-Golay filter of ``window`` samples (odd), polynomial ``order``, at the
    sample interval ``dt`` [s]."""

    window: int
    order: int
    dt: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "window", _check_filter(self.window, self.order))
        object.__setattr__(self, "order", int(self.order))
        object.__setattr__(self, "dt", as_positive(self.dt, "dt"))

    @classmethod
    def default(cls, dt: float, order: int = 4, span: float = 0.1) -> SavitzkyGolay:
        """The default filter: ``order`` 4 over about ``span = 0.1`` s (the odd number of
        samples nearest ``span / dt``, at least ``order + 3``): a -3 dB cutoff of about
        16 Hz at 1 kHz sampling.

        Parameters
        ----------
        dt : float
            Sample interval [s].
        order : int
            Polynomial order (default 4).
        span : float
            The window's length in time [s] (default 0.1).
        """
        return cls(_default_window(dt, order, span), int(order), float(dt))

    @property
    def half(self) -> int:
        """Samples dropped at each end."""
        return self.window // 2

    def __call__(self, x: ArrayLike, deriv: int = 0) -> np.ndarray:
        return savgol_filter(x, self.window, self.order, deriv, self.dt)

    @property
    def cutoff(self) -> float:
        """The -3 dB frequency [Hz] of the smoothing filter (``deriv = 0``), on a grid of
        4001 frequencies from 0 to Nyquist (finer for windows over 8000 samples)."""
        c = savgol_coefficients(self.window, self.order, 0, self.dt)
        # |H(f)| of the symmetric weights: the magnitude of their DFT, zero-padded to M >= window
        M = 8000 * math.ceil(self.window / 8000)
        H = np.abs(np.fft.rfft(c, n=M))
        f = np.arange(H.size) / (M * self.dt)
        below = np.flatnonzero(H < 1 / math.sqrt(2))
        return float(f[below[0]]) if below.size else 0.5 / self.dt

    def describe(self) -> str:
        return (f"Savitzky-Golay, window {self.window} samples ({self.window * self.dt:.4g} s), polynomial "
                f"order {self.order}, sample interval {self.dt:.6g} s; smoothing -3 dB at "
                f"{self.cutoff:.3g} Hz; zero phase (symmetric window); {self.half} samples dropped at each "
                "end")


# ============================================================================ pipeline
@dataclasses.dataclass(frozen=True)
class Identification:
    """What :func:`identify` found on a recording.

    Attributes
    ----------
    base : BaseParameters
    estimate : Estimate
        Weighted least squares on the fitting part.
    physical : PhysicalEstimate
    p_least_squares : ndarray
        The estimate as a full vector (:meth:`BaseParameters.full_parameters` with the prior).
    least_squares_is_physical : bool
        Whether ``p_least_squares`` has a positive-definite pseudo-inertia at every body.
    p : ndarray
        The parameters to use: ``p_least_squares`` if physical, else ``physical.p``.
    chosen : str
        ``"least squares"`` or ``"physically consistent"``.
    filter : SavitzkyGolay
    n_fit, n_holdout : int
        Samples used for the fit and held out (the last ones in time).
    holdout_rms, holdout_rms_physical : ndarray or None
        RMS torque-prediction error per joint on the held-out samples, of the estimate and of
        the physically consistent parameters (``None`` without held-out samples).
    torque_rms : ndarray
        RMS of the measured torques per joint on the held-out (or fitting) samples, for scale.
    """

    base: BaseParameters
    estimate: Estimate
    physical: PhysicalEstimate
    p_least_squares: np.ndarray
    least_squares_is_physical: bool
    p: np.ndarray
    chosen: str
    filter: SavitzkyGolay
    n_fit: int
    n_holdout: int
    holdout_rms: np.ndarray | None
    holdout_rms_physical: np.ndarray | None
    torque_rms: np.ndarray


def check_recording(robot, t: ArrayLike, q: ArrayLike, tau: ArrayLike, qd: ArrayLike | None = None,
                    window: int | None = None, order: int = 4, holdout: float = 0.25,
                    base: BaseParameters | None = None) -> tuple:
    """Validate a recording before any work: ``(t, q, tau, qd, filter, n_fit, n_holdout)``.

    ``ValueError`` for NaN or infinite values (naming the sample and joint), masked or
    complex arrays, non-increasing or non-uniform time (the row), shapes that do not match
    the robot's joints, a filter ``order`` not in ``[2, MAX_FILTER_ORDER]``, a ``window``
    (given or the default) longer than the recording, a recording whose regressor would
    not fit in memory, and too few samples for the filter window and the base parameters.
    See :func:`identify` for the arguments.
    """
    t, q, tau, qd, filt, holdout = _recording(robot, t, q, tau, qd, window, order, holdout)
    n_fit, n_holdout = _split(robot, t.size, filt, holdout, _base_for(robot, base))
    return t, q, tau, qd, filt, n_fit, n_holdout


def _recording(robot, t, q, tau, qd, window, order, holdout) -> tuple:
    """The checks of :func:`check_recording` that do not need the base parameters:
    ``(t, q, tau, qd, filter, holdout)``."""
    _check_robot(robot)
    t = _real_array(t, "t", "a vector of sample times")
    if t.ndim != 1 or t.size < 3:
        raise ValueError(f"t must be a vector of at least 3 sample times, got shape {t.shape}")
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise ValueError(f"t must be finite: sample {bad[0]} is {t[bad[0]]}")
    with np.errstate(over="ignore"):
        steps = np.diff(t)
    if not np.all(np.isfinite(steps)):
        raise ValueError(f"t must have finite steps, got t[0] = {t[0]!r} and t[-1] = {t[-1]!r}")
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0])
        raise ValueError(f"time must increase strictly: t[{k + 1}] = {t[k + 1]!r} follows t[{k}] = {t[k]!r}")
    dt = float(np.mean(steps))
    jitter = np.abs(steps - dt)
    if jitter.max() > 1e-6 * dt:
        k = int(np.argmax(jitter))
        raise ValueError(f"the sampling must be uniform (the filter assumes it): step {k} is "
                         f"{steps[k]:.9g} s, the mean {dt:.9g} s; resample the recording to a uniform grid")
    q = _samples(robot, q, "q", t.size)
    tau = _samples(robot, tau, "tau", t.size)
    qd = None if qd is None else _samples(robot, qd, "qd", t.size)
    try:
        holdout = as_float(holdout, "holdout", low=0.0, high=1.0, high_open=True)
    except ValueError:
        raise ValueError(f"holdout must be a fraction in [0, 1), got {holdout!r}") from None
    order = as_int(order, "order", 2, MAX_FILTER_ORDER)  # the filter differentiates q twice
    given = window is not None
    window = as_int(window, "window", 3) if given else _default_window(dt, order, 0.1)
    if window > t.size:
        what = "" if given else f", the default for 0.1 s at the step {dt:.6g} s"
        raise ValueError(f"the filter window ({window} samples{what}) is longer than the recording ({t.size} "
                         "samples): pass a shorter window")
    filt = SavitzkyGolay(window, order, dt)
    check_memory(_regressor_bytes(robot, t.size), f"the recording ({t.size} samples of {robot.n_dof} joints)")
    return t, q, tau, qd, filt, holdout


def _split(robot, n_samples: int, filt: SavitzkyGolay, holdout: float, base: BaseParameters) -> tuple[int, int]:
    """``(n_fit, n_holdout)``, or ``ValueError`` when too few samples are left to fit ``base``."""
    kept = n_samples - 2 * filt.half
    n_holdout = round(holdout * kept) if kept > 0 else 0
    n_fit = kept - n_holdout
    need = math.ceil(2 * base.rank / robot.n_dof)
    if n_fit < need or (holdout > 0 and n_holdout < 1):
        least = need + 2 * filt.half + max(n_holdout, int(holdout > 0))
        raise ValueError(f"too few samples: {n_samples} samples less {2 * filt.half} at the ends of the filter "
                         f"window ({filt.window}) and {n_holdout} held out leave {max(n_fit, 0)} to fit "
                         f"{base.rank} base parameters; at least {least} are needed")
    return n_fit, n_holdout


def identify(robot, t: ArrayLike, q: ArrayLike, tau: ArrayLike, qd: ArrayLike | None = None, *,
             window: int | None = None, order: int = 4, holdout: float = 0.25, prior: ArrayLike | None = None,
             base: BaseParameters | None = None, rcond: float = EXCITATION_RCOND,
             regularization: float = 1e-3, progress=False) -> Identification:
    """Identify the inertial parameters of ``robot`` from a recording.

    The positions ``q`` (and the rates ``qd``, when measured) are filtered and
    differentiated with a Savitzky-Golay filter (:class:`SavitzkyGolay`; zero phase):
    ``q`` smoothed, ``qd`` = the first derivative of ``q`` (or ``qd`` smoothed) and
    ``qdd`` = the second derivative of ``q`` (or the first of ``qd``); the torques are
    used as measured (so that their noise stays white and the covariance holds), and the
    ``window // 2`` samples at each end are dropped.  The last ``holdout`` of the samples
    (in time) are held out; on the others the base parameters are estimated
    (:func:`estimate`) and a physically consistent vector fitted to them
    (:func:`physically_consistent`).

    Parameters
    ----------
    robot : Robot
        Its nominal parameters are the prior (``prior`` overrides them).
    t : array_like, shape (N,)
        Sample times [s], strictly increasing and uniformly spaced.
    q, tau : array_like, shape (N, n_dof)
    qd : array_like, shape (N, n_dof), optional
    window : int, optional
        Filter window in samples (odd); default :meth:`SavitzkyGolay.default`.
    order : int
        Polynomial order of the filter (>= 2; default 4).
    holdout : float
        Fraction of the samples held out for the torque-prediction error (default 0.25).
    prior : array_like, shape (n_params,), optional
        The prior parameters (default the robot's nominal ones).
    base : BaseParameters, optional
        Default :func:`base_parameters` of ``robot``.
    rcond : float
        The excitation threshold of :func:`estimate`.
    regularization : float
        Weight of the divergence to the prior (:func:`physically_consistent`).
    progress : bool or tqdm
        A progress bar over the stages (base parameters, filter, least squares, physically
        consistent fit, held-out prediction) on stderr (``casadi_manip._progress``): False
        (default) shows nothing, True a bar when stderr is a terminal.

    Returns
    -------
    Identification

    Raises
    ------
    ValueError
        For a bad argument, before any work (see :func:`check_recording`; ``rcond`` not in
        ``[MIN_RCOND, 1)``, ``prior`` not the parameters of a valid robot, ``regularization``
        not positive), and for too little excitation (:func:`estimate`).
    NumericalError
        When the finite recording gives a non-finite result (torques so large that the
        covariance overflows).
    SolverError
        When the physically consistent fit fails (:func:`physically_consistent`).
    """
    _check_robot(robot)
    is_enabled(progress)
    rcond = _check_rcond(rcond)
    regularization = as_positive(regularization, "regularization")
    prior = _check_prior(robot, prior)
    if base is not None:
        _base_for(robot, base)
    t, q, tau, qd, filt, holdout = _recording(robot, t, q, tau, qd, window, order, holdout)
    with bar_for(progress, len(_STAGES), desc="identify", unit="stage") as bar:
        stage = _stage_reporter(bar)
        stage("base parameters")
        base = _base_for(robot, base)
        n_fit, n_holdout = _split(robot, t.size, filt, holdout, base)
        stage("filter")
        h = filt.half
        qf = filt(q)
        qdf = filt(q, 1) if qd is None else filt(qd)
        qddf = filt(q, 2) if qd is None else filt(qd, 1)
        tauf = tau[h:tau.shape[0] - h]
        fit = slice(0, n_fit)
        stage("least squares")
        est = estimate(robot, qf[fit], qdf[fit], qddf[fit], tauf[fit], base, rcond)
        stage("physically consistent fit")
        phys = physically_consistent(robot, est, prior, regularization)
        p_ls = base.full_parameters(est.beta, prior)
        ls_physical = is_physical(p_ls)
        p, chosen = (p_ls, "least squares") if ls_physical else (phys.p, "physically consistent")
        stage("held-out prediction")
        if n_holdout:
            test = slice(n_fit, n_fit + n_holdout)
            args = (qf[test], qdf[test], qddf[test], tauf[test])
            rms_ls = torque_rms(robot, est, *args)
            rms_phys = torque_rms(robot, phys.beta, *args, base=base)
            scale = np.sqrt(np.mean(tauf[test] ** 2, axis=0))
        else:
            rms_ls = rms_phys = None
            scale = np.sqrt(np.mean(tauf[fit] ** 2, axis=0))
        stage(None)
    check_finite([p_ls, scale] + ([] if rms_ls is None else [rms_ls, rms_phys]), "identify", ("tau",))
    return Identification(base, est, phys, p_ls, ls_physical, p, chosen, filt, n_fit, n_holdout, rms_ls,
                          rms_phys, scale)


#: The stages of :func:`identify`, for its progress bar.
_STAGES = ("base parameters", "filter", "least squares", "physically consistent fit", "held-out prediction")


def _stage_reporter(bar):
    """``stage(name)``: count the stage before as done and show ``name`` (None: the last is done)."""
    started = []

    def stage(name: str | None) -> None:
        if started:
            bar.update(1)
        started.append(name)
        if name is not None:
            bar.set_postfix_str(name)

    return stage
