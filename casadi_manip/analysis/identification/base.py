"""The base parameters ``beta = K p`` of a robot: the combinations of its inertial
parameters that its dynamics can tell apart."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from ..._budget import check_memory
from ..._checks import as_float, as_instance, as_int, as_real_array, as_vector
from ._model import identification_model
from .regressor import _random_states, _regressor_bytes, stacked_regressor

__all__ = [
    "MAX_BASE_SAMPLES",
    "RANK_TOL",
    "BaseParameters",
    "base_for",
    "base_from_regressor",
    "base_parameters",
]

#: Default relative tolerance of the structural rank (singular values of the column-normalized regressor).
RANK_TOL = 1e-8
#: The most random states :func:`base_parameters` stacks: the rank needs a few times
#: ``n_params / n_dof`` (the default); 10^4 states of a 6-joint arm take seconds already.
MAX_BASE_SAMPLES = 100_000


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
        return tuple(n for n, col in zip(self.parameter_names, self.K.T, strict=False) if not np.any(col))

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

    def describe(self, values: Sequence[float] | np.ndarray | None = None) -> str:
        """One line per base parameter, ``beta3 = Izz_link2 + 0.04 m_link3 + ...``, with its
        value when ``values`` is given; then the parameters that appear in none.

        Parameters
        ----------
        values : array_like, shape (rank,), optional
            Values of the base parameters to print beside them.
        """
        lines = []
        for i, (name, text) in enumerate(zip(self.names, self.expressions(), strict=False)):
            lines.append(f"{name} = {text}" + ("" if values is None else f"  = {float(values[i]):.6g}"))
        if self.unidentifiable:
            lines.append(
                "not in any base parameter (no effect on the torques, or fixed: the prior's values are kept): "
                + ", ".join(self.unidentifiable)
            )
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


def base_from_regressor(
    W: np.ndarray, parameter_names: Sequence[str], tol: float = RANK_TOL
) -> BaseParameters:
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
    W = as_real_array(W, "W", "a real numeric matrix (rows: samples, columns: parameters)")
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


def base_parameters(
    robot, n_samples: int | None = None, rng: np.random.Generator | None = None, tol: float = RANK_TOL
) -> BaseParameters:
    """The base parameters of ``robot`` from its regressor stacked at random states.

    The parameters ``robot.fixed_parameters`` (those of the massless links of a root joint's
    chart, and the joint model's on the chart's joints) are in no base parameter: they keep
    the prior's values.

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
    robot = identification_model(robot)
    rng = np.random.default_rng(0) if rng is None else as_instance(rng, np.random.Generator, "rng")
    tol = _check_tol(tol)
    default = max(50, math.ceil(4 * robot.n_params / robot.n_dof))
    n_samples = default if n_samples is None else as_int(n_samples, "n_samples", 1)
    if n_samples > MAX_BASE_SAMPLES:
        raise ValueError(
            f"n_samples must be an integer <= {MAX_BASE_SAMPLES}, got {n_samples}: the rank needs a "
            f"few states per parameter (the default is {default}), more only cost time"
        )
    check_memory(_regressor_bytes(robot, n_samples), f"n_samples={n_samples}")
    W = stacked_regressor(robot, *_random_states(robot, n_samples, rng))
    W[:, list(robot.fixed_parameters)] = 0.0  # kept at the prior: in no base parameter
    return base_from_regressor(W, robot.parameter_names, tol)


def base_for(robot, base) -> BaseParameters:
    """``base``, checked to be the base parameters of ``robot``; ``None``: :func:`base_parameters`.

    Parameters
    ----------
    robot : Robot
        The robot.
    base : BaseParameters or None
        Base parameters computed for it, or None to compute them.
    """
    if base is None:
        return base_parameters(robot)
    as_instance(base, BaseParameters, "base")
    if base.parameter_names != tuple(robot.parameter_names):
        raise ValueError(
            f"base was computed for {base.n_params} parameters {list(base.parameter_names[:3])}..., "
            f"not for this robot's {robot.n_params} {list(robot.parameter_names[:3])}..."
        )
    return base
