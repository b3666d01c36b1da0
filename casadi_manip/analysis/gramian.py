"""Controllability beyond the rank test: the finite-horizon Gramian, minimum input energy,
scaling by physical limits, and the weak directions in the robot's own terms.

The rank of ``[B AB ...]`` says whether a linearization is controllable, but its singular
values depend on units and say nothing about effort.  The finite-horizon Gramian

    W(T) = integral_0^T e^{A t} B B^T e^{A^T t} dt

works for unstable ``A`` too (python-control's ``gram`` needs a stable one), and
``d^T W(T)^-1 d`` is the least input energy ``integral |u|^2 dt`` that moves the state
by ``d = x_T - e^{A T} x_0`` in ``T`` seconds.  It is computed from one matrix
exponential of a block matrix (Van Loan, 1978).  Scaled by the torque limits and by
the joint ranges and speeds, its eigenvectors are the directions of state space that are
hard or easy to reach, reported by name ("the weakest direction is mostly th3d").
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg import expm

from .._checks import NumericalError, as_array, as_float, as_positive, as_real_array, check_finite
from ..model.tree import as_items
from .controllability import as_system

__all__ = [
    "GramianReport",
    "controllability_gramian",
    "describe_direction",
    "gramian_report",
    "minimum_energy",
    "scale_system",
]


def controllability_gramian(A: ArrayLike, B: ArrayLike, horizon: float) -> np.ndarray:
    """``W(T)`` by Van Loan's method on a short interval, then doubling.

    On ``h = T / 2^k``, short enough that ``|A| h <= 1/2``, ``M = [[-A, B B^T], [0, A^T]]``
    and ``e^{M h} = [[F11, F12], [0, F22]]`` give ``W(h) = F22^T F12`` (Van Loan, 1978).
    Then ``W(2h) = W(h) + e^{A h} W(h) e^{A^T h}`` and ``e^{2 A h} = (e^{A h})^2``, ``k``
    times: every term is positive semidefinite, so nothing cancels, for stable and
    unstable ``A`` alike (Van Loan's formula over a long horizon subtracts numbers of
    size ``e^{|A| T}``).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    horizon : float
        ``T`` [s], positive.

    Returns
    -------
    ndarray, shape (n, n)
        Symmetric positive semidefinite; positive definite exactly when ``(A, B)`` is
        controllable.

    Raises
    ------
    ValueError
        For bad shapes or a horizon over which ``e^{A T}`` would overflow.
    NumericalError
        Where ``|A| T``, the eigenvalues of ``A`` or the Gramian overflow (an ``A`` of
        absurd size: scale the system).

    Examples
    --------
    A double integrator ``x'' = u`` over 1 s: ``W = [[1/3, 1/2], [1/2, 1]]``.

    >>> import numpy as np
    >>> from casadi_manip.analysis.gramian import controllability_gramian
    >>> W = controllability_gramian([[0, 1], [0, 0]], [[0], [1]], 1.0)
    >>> np.round(W, 12).tolist()
    [[0.333333333333, 0.5], [0.5, 1.0]]
    """
    A, B = as_system(A, B)
    T = as_positive(horizon, "horizon")
    n = A.shape[0]
    with np.errstate(over="ignore", invalid="ignore"):
        norm = float(np.abs(A).sum(axis=1).max())
        steps = norm * T / 0.5
    if not math.isfinite(steps):
        raise NumericalError(
            f"the Gramian over {T} s cannot be computed: |A| T overflows (A has entries up to "
            f"{np.abs(A).max():.3g}); use a shorter horizon (--horizon) or check the operating point",
            "controllability_gramian",
            ("A", "B", "horizon"),
        )
    try:
        growth = float(np.linalg.eigvals(A).real.max()) * T
    except np.linalg.LinAlgError as exc:
        raise NumericalError(
            f"the eigenvalues of A did not converge ({exc}; entries up to {np.abs(A).max():.3g}): "
            "check the operating point",
            "controllability_gramian",
            ("A", "B", "horizon"),
        ) from None
    if not growth <= 300:
        raise ValueError(
            f"horizon {T} s is too long for this A: e^(A T) overflows (max Re lambda * T = "
            f"{growth:.3g} > 300); use a shorter horizon (--horizon)"
        )
    k = max(0, int(np.ceil(np.log2(max(steps, 1.0)))))
    h = math.ldexp(T, -k)  # T / 2^k, also where 2^k is beyond the floats
    with np.errstate(over="ignore", invalid="ignore"):
        M = np.zeros((2 * n, 2 * n))
        M[:n, :n], M[:n, n:], M[n:, n:] = -A, B @ B.T, A.T
        E = expm(M * h) if np.all(np.isfinite(M)) else M
        W = E[n:, n:].T @ E[:n, n:]
        Phi = E[n:, n:].T  # e^{A h}
        for _ in range(k):
            W = W + Phi @ W @ Phi.T
            Phi = Phi @ Phi
    if not np.all(np.isfinite(W)):
        raise NumericalError(
            f"the Gramian over {T} s overflows (A has entries up to {np.abs(A).max():.3g}, B up "
            f"to {np.abs(B).max():.3g}): use a shorter horizon (--horizon) or check the operating point",
            "controllability_gramian",
            ("A", "B", "horizon"),
        )
    return 0.5 * (W + W.T)


def minimum_energy(
    A: ArrayLike, B: ArrayLike, horizon: float, x_target: ArrayLike, x_start: ArrayLike | None = None
) -> float:
    """Least ``integral_0^T |u|^2 dt`` that steers ``x' = A x + B u`` from ``x_start``
    (default 0) to ``x_target`` in ``T``: ``d^T W(T)^-1 d``, ``d = x_T - e^{A T} x_0``.

    Raises ``ValueError`` if ``d`` has a component the Gramian cannot reach.
    """
    A, B = as_system(A, B)
    n = A.shape[0]
    xT = as_array(x_target, (n,), "x_target")
    x0 = np.zeros(n) if x_start is None else as_array(x_start, (n,), "x_start")
    W = controllability_gramian(A, B, horizon)
    d = xT - expm(A * horizon) @ x0
    lam, V = np.linalg.eigh(W)
    tol = max(lam.max(), 0.0) * n * np.finfo(float).eps
    reach = V[:, lam > tol]
    if np.linalg.norm(d - reach @ (reach.T @ d)) > 1e-9 * max(1.0, float(np.linalg.norm(d))):
        raise ValueError("x_target cannot be reached: it has a component in an uncontrollable direction")
    coeff = reach.T @ d
    return float(np.sum(coeff**2 / lam[lam > tol]))


def scale_system(
    A: ArrayLike, B: ArrayLike, state_scale: ArrayLike, input_scale: ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` in scaled variables ``x = S_x x~``, ``u = S_u u~``: ``A~ = S_x^-1 A S_x``,
    ``B~ = S_x^-1 B S_u`` (``S = diag(scale)``), so that a unit of every state and every
    input is equally large (a joint range, a speed limit, a torque limit)."""
    A, B = as_system(A, B)
    n, m = B.shape
    sx = as_array(state_scale, (n,), "state_scale")
    su = as_array(input_scale, (m,), "input_scale")
    if np.any(sx <= 0) or np.any(su <= 0):
        raise ValueError("state_scale and input_scale must be positive")
    with np.errstate(over="ignore", invalid="ignore"):
        scaled = (A * sx[None, :]) / sx[:, None], (B * su[None, :]) / sx[:, None]
    check_finite(
        list(scaled),
        "scale_system",
        ("A", "B", "state_scale", "input_scale"),
        hint=f"the scales are too far apart for A (state_scale from {sx.min():.3g} to {sx.max():.3g}, "
        f"input_scale up to {su.max():.3g}, A up to {np.abs(A).max():.3g})",
    )
    return scaled


def describe_direction(v: ArrayLike, names, share: float = 0.8) -> str:
    """The states that make up most of the unit vector ``v``, by name, largest first:
    ``"mostly th3d (0.93) and th2d (0.31)"``, until their squares sum to ``share``."""
    v = as_real_array(v, "v", "a real vector")
    v = as_array(v, (v.size,), "v")
    names = as_items(names, "names")
    if len(names) != v.size or v.size == 0:
        raise ValueError(f"names must have one entry per entry of v ({v.size}), got {len(names)}")
    share = as_float(share, "share", low=0.0, high=1.0, low_open=True)
    norm = float(np.linalg.norm(v))
    if not 0 < norm < np.inf:
        raise ValueError(f"v must be a non-zero vector, got norm {norm:g}")
    v = v / norm
    order = np.argsort(-np.abs(v))
    parts, total = [], 0.0
    for k in order:
        parts.append(f"{names[k]} ({abs(v[k]):.2f})")
        total += v[k] ** 2
        if total >= share:
            break
    return "mostly " + (parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1])


@dataclasses.dataclass(frozen=True)
class GramianReport:
    """The scaled finite-horizon Gramian and what it says.

    Attributes
    ----------
    horizon : float
        ``T`` [s].
    gramian : ndarray, shape (n, n)
        ``W(T)`` of the scaled system (states in units of ``state_scale``, inputs in
        units of ``input_scale``).
    eigenvalues : ndarray, shape (n,)
        Of ``W(T)``, smallest first: the least energy to reach a unit state along the
        ``k``-th eigenvector is ``1 / eigenvalues[k]``.
    eigenvectors : ndarray, shape (n, n)
        Columns, in the same order.
    weakest, strongest : str
        The directions in words (:func:`describe_direction`).
    state_scale, input_scale : ndarray
    """

    horizon: float
    gramian: np.ndarray
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    weakest: str
    strongest: str
    state_scale: np.ndarray
    input_scale: np.ndarray

    @property
    def positive_definite(self) -> bool:
        """``lambda_min > n * eps * lambda_max``: positive definite beyond rounding.

        A smallest eigenvalue below that is not resolved by floating point (the eigenvalues
        of ``W`` are accurate to about ``eps * lambda_max``): the Gramian then does not show
        controllability over this horizon, whatever the rank says; a shorter horizon may.
        """
        lam = self.eigenvalues
        return bool(lam[0] > lam.size * np.finfo(float).eps * lam[-1])

    @property
    def condition_number(self) -> float:
        """``lambda_max / lambda_min`` of the scaled Gramian (``inf`` unless :attr:`positive_definite`)."""
        return float(self.eigenvalues[-1] / self.eigenvalues[0]) if self.positive_definite else float("inf")

    @property
    def worst_energy(self) -> float:
        """The largest least energy to reach a unit scaled state: ``1 / lambda_min``
        (``inf`` unless :attr:`positive_definite`)."""
        return float(1.0 / self.eigenvalues[0]) if self.positive_definite else float("inf")

    def as_dict(self) -> dict:
        return {
            "horizon": self.horizon,
            "gramian_eigenvalues": self.eigenvalues.tolist(),
            "gramian_positive_definite": self.positive_definite,
            "gramian_condition_number": self.condition_number,
            "worst_unit_energy": self.worst_energy,
            "weakest_direction": self.weakest,
            "strongest_direction": self.strongest,
            "state_scale": self.state_scale.tolist(),
            "input_scale": self.input_scale.tolist(),
        }


def gramian_report(
    A: ArrayLike, B: ArrayLike, horizon: float, state_names, state_scale: ArrayLike, input_scale: ArrayLike
) -> GramianReport:
    """The scaled Gramian over ``horizon`` with its eigen-directions named."""
    names = list(as_items(state_names, "state_names"))
    As, Bs = scale_system(A, B, state_scale, input_scale)
    if len(names) != As.shape[0]:
        raise ValueError(f"state_names must have {As.shape[0]} entries, got {len(names)}")
    W = controllability_gramian(As, Bs, horizon)
    lam, V = np.linalg.eigh(W)
    return GramianReport(
        float(horizon),
        W,
        lam,
        V,
        describe_direction(V[:, 0], names),
        describe_direction(V[:, -1], names),
        np.asarray(state_scale, dtype=float),
        np.asarray(input_scale, dtype=float),
    )
