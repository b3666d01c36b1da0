"""Controllability of a linear pair ``(A, B)``: Eq. 41 and its numerical rank."""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import ArrayLike

from .._checks import as_array

__all__ = ["ControllabilityReport", "controllability", "controllability_matrix"]


def controllability_matrix(A: ArrayLike, B: ArrayLike) -> np.ndarray:
    """``[B, AB, ..., A^(n-1) B]`` of Eq. 41, shape ``(n, n m)``."""
    A = np.asarray(A, dtype=float)
    blocks = [np.asarray(B, dtype=float)]
    for _ in range(A.shape[0] - 1):
        blocks.append(A @ blocks[-1])
    return np.hstack(blocks)


@dataclasses.dataclass(frozen=True)
class ControllabilityReport:
    """What :func:`controllability` found.

    Attributes
    ----------
    matrix : ndarray, shape (n, n m)
        The controllability matrix of Eq. 41.
    singular_values : ndarray, shape (n,)
        Its singular values, largest first.
    rank : int
        Number of singular values above ``tol``.
    tol : float
        The rank tolerance used.
    condition_number : float
        ``sigma_max / sigma_min`` (``inf`` when ``sigma_min`` is zero).
    """

    matrix: np.ndarray
    singular_values: np.ndarray
    rank: int
    tol: float
    condition_number: float

    @property
    def n_states(self) -> int:
        return self.matrix.shape[0]

    @property
    def controllable(self) -> bool:
        """``rank == n``: the linearization is controllable."""
        return self.rank == self.n_states

    def as_dict(self) -> dict:
        return {"rank": self.rank, "n_states": self.n_states, "controllable": self.controllable,
                "tol": self.tol, "singular_values": self.singular_values.tolist(),
                "condition_number": self.condition_number}


def controllability(A: ArrayLike, B: ArrayLike, tol: float | None = None) -> ControllabilityReport:
    """Rank, singular values and condition number of the controllability matrix.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    tol : float, optional
        Singular values at or below ``tol`` count as zero.  Default (as
        ``numpy.linalg.matrix_rank``): ``sigma_max * max(n, n m) * eps``.

    Examples
    --------
    A double integrator driven through its acceleration is controllable; driven
    through nothing it is not:

    >>> import numpy as np, casadi_manip as cm
    >>> A = np.array([[0.0, 1.0], [0.0, 0.0]])
    >>> cm.controllability(A, [[0.0], [1.0]]).rank
    2
    >>> cm.controllability(A, [[0.0], [0.0]]).controllable
    False
    """
    A = np.asarray(A, dtype=float) if not isinstance(A, np.ndarray) else A
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f"A must be a square matrix, got shape {np.shape(A)}")
    n = A.shape[0]
    A = as_array(A, (n, n), "A")
    Bm = np.asarray(B, dtype=float)
    if Bm.ndim != 2 or Bm.shape[0] != n:
        raise ValueError(f"B must have shape ({n}, m), got shape {Bm.shape}")
    Bm = as_array(Bm, Bm.shape, "B")
    M = controllability_matrix(A, Bm)
    s = np.linalg.svd(M, compute_uv=False)
    if tol is None:
        tol = float(s[0] * max(M.shape) * np.finfo(float).eps) if s.size else 0.0
    elif not (np.isfinite(tol) and tol >= 0):
        raise ValueError(f"tol must be a non-negative finite number, got {tol}")
    rank = int(np.sum(s > tol))
    cond = float(s[0] / s[-1]) if s[-1] > 0 else float("inf")
    return ControllabilityReport(M, s, rank, float(tol), cond)
