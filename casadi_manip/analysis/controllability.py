"""Controllability of a linear pair ``(A, B)``: Eq. 41 and its numerical rank."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import ArrayLike

from .._checks import NumericalError, as_array, as_float, as_real_array, check_finite

__all__ = ["ControllabilityReport", "as_system", "controllability", "controllability_matrix"]


def as_system(A: ArrayLike, B: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` as finite float arrays of shapes ``(n, n)`` and ``(n, m)``, ``n, m >= 1``,
    else ``ValueError`` naming ``A`` or ``B``."""
    A = as_real_array(A, "A", "a real square matrix")
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
        raise ValueError(f"A must be a non-empty square matrix, got shape {A.shape}")
    n = A.shape[0]
    A = as_array(A, (n, n), "A")
    B = as_real_array(B, "B", f"a real ({n}, m) matrix")
    if B.ndim != 2 or B.shape[0] != n or B.shape[1] == 0:
        raise ValueError(f"B must have shape ({n}, m) with m >= 1, got shape {B.shape}")
    return A, as_array(B, B.shape, "B")


def controllability_matrix(A: ArrayLike, B: ArrayLike) -> np.ndarray:
    """``[B, AB, ..., A^(n-1) B]`` of Eq. 41, shape ``(n, n m)``.

    Raises ``ValueError`` for bad shapes (:func:`as_system`) and
    :class:`~casadi_manip.NumericalError` where the powers of ``A`` overflow.

    Parameters
    ----------
    A : array_like, shape (n, n)
        The state matrix.
    B : array_like, shape (n, m)
        The input matrix.
    """
    A, B = as_system(A, B)
    blocks = [B]
    with np.errstate(over="ignore", invalid="ignore"):
        for _ in range(A.shape[0] - 1):
            blocks.append(A @ blocks[-1])
    M = np.hstack(blocks)
    check_finite(
        M,
        "controllability_matrix",
        ("A", "B"),
        hint=f"the powers of A (entries up to {np.abs(A).max():.3g}) overflow; scale the system "
        "(scale_system) or check the operating point",
    )
    return M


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
        return {
            "rank": self.rank,
            "n_states": self.n_states,
            "controllable": self.controllable,
            "tol": self.tol,
            "singular_values": self.singular_values.tolist(),
            "condition_number": self.condition_number,
        }


def controllability(A: ArrayLike, B: ArrayLike, tol: float | None = None) -> ControllabilityReport:
    """Rank, singular values and condition number of the controllability matrix.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    tol : float, optional
        Singular values at or below ``tol`` count as zero: positive and finite.  Default
        (as ``numpy.linalg.matrix_rank``): ``sigma_max * max(n, n m) * eps``.

    Raises
    ------
    ValueError
        For bad shapes, non-finite entries or a ``tol`` that is not a positive number.
    NumericalError
        Where the controllability matrix or its singular values overflow, where the singular
        value decomposition fails, or where the default tolerance is at
        least ``sigma_max(B)``: the matrix then spans more orders of magnitude than floating
        point resolves (``A`` far too large, as at an absurd operating point), ``B`` itself
        counts as zero and the rank would be decided by rounding.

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
    A, B = as_system(A, B)
    if tol is not None:
        try:
            tol = as_float(tol, "tol", low=0.0, low_open=True)
        except ValueError:
            raise ValueError(f"tol must be a positive finite number, got {tol!r:.60}") from None
    M = controllability_matrix(A, B)
    # The SVD of M scaled by a power of two (exact), so that denormal entries keep their
    # precision and huge ones do not overflow inside LAPACK; the rank is decided in those units.
    largest = float(np.abs(M).max())
    unit = math.ldexp(1.0, math.frexp(largest)[1] - 1) if largest > 0 else 1.0  # M / unit in [1, 2)
    try:
        s_unit = np.linalg.svd(M / unit, compute_uv=False)
    except np.linalg.LinAlgError as exc:
        raise NumericalError(
            f"controllability: the singular value decomposition of [B AB ...] failed ({exc}) at "
            f"these A, B (entries up to {np.abs(A).max():.3g} and {np.abs(B).max():.3g}); "
            "scale the system (scale_system) or check the operating point",
            "controllability",
            ("A", "B"),
        ) from None
    with np.errstate(over="ignore", under="ignore"):
        s = s_unit * unit
    check_finite(
        s,
        "controllability",
        ("A", "B"),
        hint=f"the singular values of [B AB ...] (entries up to "
        f"{largest:.3g}) overflow; scale the system (scale_system) or check the operating point",
    )
    if tol is None:
        tol_unit = float(s_unit[0] * (max(M.shape) * np.finfo(float).eps))
        with np.errstate(over="ignore", under="ignore"):
            tol = tol_unit * unit
        sigma_b = float(np.linalg.norm(B / unit, 2))
        if sigma_b > 0 and tol_unit >= sigma_b:
            raise NumericalError(
                f"controllability: the rank of [B AB ...] cannot be decided at these A, B: its largest singular "
                f"value {s[0]:.3g} is so far above sigma_max(B) = {sigma_b * unit:.3g} that the default tolerance "
                f"{tol:.3g} counts B itself as zero (A has entries up to {np.abs(A).max():.3g}); check the "
                "operating point (x0, qd0) or scale the system (scale_system)",
                "controllability",
                ("A", "B"),
            )
        rank = int(np.sum(s_unit > tol_unit))
    else:
        rank = int(np.sum(s > tol))
    cond = float(s_unit[0] / s_unit[-1]) if s_unit[-1] > 0 else float("inf")
    return ControllabilityReport(M, s, rank, float(tol), cond)
