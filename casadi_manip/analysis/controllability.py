"""Controllability of a linear pair ``(A, B)``: Eq. 41, decided by the staircase form."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import ArrayLike

from .._checks import NumericalError, as_array, as_float, as_real_array, check_finite

__all__ = [
    "ControllabilityReport",
    "as_system",
    "controllability",
    "controllability_matrix",
    "controllable_dimension",
    "decision_units",
]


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
        hint=f"the powers of A (entries up to {np.abs(A).max():.3g}) overflow; check the operating point",
    )
    return M


@dataclasses.dataclass(frozen=True)
class ControllabilityReport:
    """What :func:`controllability` found.

    Attributes
    ----------
    matrix : ndarray, shape (n, n m)
        The controllability matrix of Eq. 41 of the unscaled ``(A, B)`` (information only).
    singular_values : ndarray, shape (n,)
        Its singular values, largest first (information only: they span too many orders
        of magnitude to decide the rank of a large system).
    rank : int
        Dimension of the controllable subspace, from the staircase form
        (:func:`controllable_dimension`), not from ``singular_values``.
    tol : float
        The relative tolerance of the staircase form used.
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


def _power_of_two(x: float) -> float:
    """The power of two ``2^k`` with ``x / 2^k`` in ``[1, 2)`` (``1`` for ``x = 0``): exact to divide by."""
    return math.ldexp(1.0, math.frexp(x)[1] - 1) if x > 0 else 1.0


def decision_units(A: np.ndarray, B: np.ndarray, tol: float) -> tuple[float, float, float]:
    """The units of the staircase decision of :func:`controllable_dimension`.

    ``a`` and ``b`` are the powers of two that bring the largest entries of ``A`` and ``B``
    into ``[1, 2)`` (``1`` for a zero matrix): dividing by them is exact, and makes the
    decision independent of the units of time and of the inputs.  In those units a singular
    value at or below ``threshold = tol * max(|A / a|_F, |B / b|_F)`` counts as zero.  The
    Lie-bracket test (:func:`casadi_manip.analysis.lie.lie_rank`) decides in the same units,
    with ``A = df/dx`` and ``B = G``.

    Parameters
    ----------
    A : ndarray, shape (n, n)
        The state matrix, finite.
    B : ndarray, shape (n, m)
        The input matrix, finite.
    tol : float
        The relative tolerance, positive.

    Returns
    -------
    a, b, threshold : float
    """
    a, b = _power_of_two(float(np.abs(A).max())), _power_of_two(float(np.abs(B).max()))
    # Now the largest entries of A / a (unless A = 0) and B / b are in [1, 2): no overflow, no denormals.
    return a, b, tol * max(float(np.linalg.norm(A / a)), float(np.linalg.norm(B / b)))


def controllable_dimension(A: np.ndarray, B: np.ndarray, tol: float) -> int:
    """Dimension of the controllable subspace of ``(A, B)`` by the staircase form.

    Successive orthogonal (SVD) projections as in Varga's Kalman decomposition (SLICOT
    ``AB01ND``): the range of the current input block is split off, ``A`` is transformed
    by the orthogonal basis, and the coupling block from the split-off states to the
    others is the next input block, until a block has no singular value above
    ``tol * max(|A|_F, |B|_F)`` or every state is reached.  The test works on orthogonal
    transformations of ``A`` and ``B`` only (no powers of ``A``), so it is as reliable at
    64 states as at 2.  ``A`` and ``B`` are first each divided by the power of two that
    brings their largest entry into ``[1, 2)`` (exact, and the controllable subspace does
    not depend on it), so that the rank depends neither on the units of the inputs nor on
    those of time (:func:`decision_units`).

    Parameters
    ----------
    A : ndarray, shape (n, n)
        The state matrix, finite.
    B : ndarray, shape (n, m)
        The input matrix, finite.
    tol : float
        The relative tolerance, positive.

    Returns
    -------
    int
        The dimension of the controllable subspace.
    """
    if float(np.abs(B).max()) == 0.0:
        return 0
    a, b, absolute = decision_units(A, B, tol)
    A, B = A / a, B / b
    n = A.shape[0]
    rank = 0
    Ak, Bk = A, B
    while True:
        try:
            U, s, _ = np.linalg.svd(Bk)
        except np.linalg.LinAlgError as exc:
            raise NumericalError(
                f"controllability: a singular value decomposition of the staircase form failed ({exc})",
                "controllability",
                ("A", "B"),
            ) from None
        r = int(np.sum(s > absolute))
        if r == 0:
            break
        rank += r
        if rank == n:
            break
        T = U.T @ Ak @ U
        Ak, Bk = T[r:, r:], T[r:, :r]
    return rank


def controllability(
    A: ArrayLike,
    B: ArrayLike,
    tol: float | None = None,
    state_scale: ArrayLike | None = None,
    input_scale: ArrayLike | None = None,
) -> ControllabilityReport:
    """Whether ``(A, B)`` is controllable: the staircase form, and Eq. 41 for information.

    The rank is the dimension of the controllable subspace found by orthogonal
    transformations (:func:`controllable_dimension`) of the system in scaled variables
    ``x = S_x x~``, ``u = S_u u~`` (:func:`~casadi_manip.analysis.gramian.scale_system`, the
    units the Gramian uses); the singular values and the condition number are those of the
    controllability matrix ``[B AB ... A^(n-1) B]`` of the unscaled system, which span far
    too many orders of magnitude to decide the rank of a large system.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    tol : float, optional
        Relative tolerance of the staircase form: a singular value of a staircase block at or
        below ``tol * max(|A|_F, |B|_F)`` (of the scaled system, ``A`` and ``B`` each brought to
        largest entries in ``[1, 2)`` by a power of two) counts as zero.  Positive and finite; default
        ``n^2 * eps`` (SLICOT ``AB01ND``'s rule).  The command line's ``--tol``.
    state_scale : array_like, shape (n,), optional
        Positive unit of each state (the command line's ``--scale``: half the joint range,
        the speed limit); default none.
    input_scale : array_like, shape (m,), optional
        Positive unit of each input (the torque limit); default none.

    Raises
    ------
    ValueError
        For bad shapes, non-finite entries, bad scales or a ``tol`` that is not a positive number.
    NumericalError
        Where the controllability matrix or its singular values overflow, where a singular
        value decomposition fails, or where, at the default tolerance, the staircase form finds
        the system uncontrollable while ``[B AB ...]`` spans more orders of magnitude than
        floating point resolves (``A`` far too large, as at an absurd operating point): the
        verdict would then be decided by rounding.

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
    from .gramian import scale_system

    A, B = as_system(A, B)
    n, m = B.shape
    if tol is not None:
        try:
            tol = as_float(tol, "tol", low=0.0, low_open=True)
        except ValueError:
            raise ValueError(f"tol must be a positive finite number, got {tol!r:.60}") from None
    As, Bs = A, B
    if state_scale is not None or input_scale is not None:
        As, Bs = scale_system(
            A,
            B,
            np.ones(n) if state_scale is None else state_scale,
            np.ones(m) if input_scale is None else input_scale,
        )
    M = controllability_matrix(A, B)
    # The SVD of M scaled by a power of two (exact), so that denormal entries keep their
    # precision and huge ones do not overflow inside LAPACK.
    largest = float(np.abs(M).max())
    unit = _power_of_two(largest)
    try:
        s_unit = np.linalg.svd(M / unit, compute_uv=False)
    except np.linalg.LinAlgError as exc:
        raise NumericalError(
            f"controllability: the singular value decomposition of [B AB ...] failed ({exc}) at "
            f"these A, B (entries up to {np.abs(A).max():.3g} and {np.abs(B).max():.3g}); "
            "check the operating point",
            "controllability",
            ("A", "B"),
        ) from None
    with np.errstate(over="ignore", under="ignore"):
        s = s_unit * unit
    check_finite(
        s,
        "controllability",
        ("A", "B"),
        hint=f"the singular values of [B AB ...] (entries up to {largest:.3g}) overflow; check the operating point",
    )
    rel_tol = float(n * n * np.finfo(float).eps) if tol is None else tol
    rank = controllable_dimension(As, Bs, rel_tol)
    if tol is None and rank < n:
        sigma_b = float(np.linalg.norm(B / unit, 2))
        if sigma_b > 0 and s_unit[0] * max(M.shape) * np.finfo(float).eps >= sigma_b:
            raise NumericalError(
                f"controllability: controllability cannot be decided at these A, B: [B AB ...] spans from "
                f"sigma_max(B) = {sigma_b * unit:.3g} to {s[0]:.3g}, more than floating point resolves "
                f"(A has entries up to {np.abs(A).max():.3g}), and the staircase form finds rank {rank} of {n}; "
                "check the operating point (x0, qd0: --q0, --qd0), scale the system (state_scale, "
                "input_scale: --scale) or give the tolerance (tol: --tol)",
                "controllability",
                ("A", "B"),
            )
    cond = float(s_unit[0] / s_unit[-1]) if s_unit[-1] > 0 else float("inf")
    return ControllabilityReport(M, s, rank, rel_tol, cond)
