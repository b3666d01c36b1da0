"""From kinetic and potential energy to the equations of motion, by automatic differentiation.

``D(q) qdd + C(q, qd) qd + G(q) = tau - J(q)^T F`` (docs/conventions.md) with
``D`` the Hessian of ``T`` in ``qd``, ``C`` the Christoffel-symbol factorisation
(so that ``Ddot - 2C`` is skew-symmetric) and ``G`` the gradient of ``U``.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import casadi as ca

__all__ = [
    "EquationsOfMotion",
    "christoffel_matrix",
    "equations_of_motion",
    "ldl",
    "reciprocal_condition",
    "spd_reciprocal_condition",
    "spd_solve",
]


def christoffel_matrix(D: ca.SX, q: ca.SX, qd: ca.SX) -> ca.SX:
    """``C[k, j] = sum_i 1/2 (dD_kj/dq_i + dD_ki/dq_j - dD_ij/dq_k) qd_i``."""
    n = q.numel()
    dD = [ca.jacobian(D[:, j], q) for j in range(n)]  # dD[j][k, i] = dD_kj / dq_i
    C = ca.SX.zeros(n, n)
    for k in range(n):
        for j in range(n):
            acc: Any = 0  # an SX from the first term on
            for i in range(n):
                acc += 0.5 * (dD[j][k, i] + dD[i][k, j] - dD[j][i, k]) * qd[i]
            C[k, j] = acc
    return C


def ldl(M: ca.SX) -> tuple[list[list[ca.SX]], list[ca.SX]]:
    """LDL^T factorisation of a symmetric positive definite SX matrix, written out.

    Returns the strictly lower entries ``L[i][j]`` (``i > j``) and the reciprocals
    ``1/d`` of the diagonal (one division per row, multiplications elsewhere); no
    pivoting and no square root, so the generated code stays branch-free.
    """
    n = M.shape[0]
    # Only the entries the loops set are ever read (L[i][k] and U[i][k] with i > k).
    L: list[list[Any]] = [[None] * n for _ in range(n)]
    inv_d: list[Any] = [None] * n
    # With U[i][k] = L[i][k] d[k] kept, each entry needs one multiply-add per term.
    U: list[list[Any]] = [[None] * n for _ in range(n)]
    for j in range(n):
        dj = M[j, j]
        for k in range(j):
            dj -= L[j][k] * U[j][k]
        inv_d[j] = 1 / dj
        for i in range(j + 1, n):
            uij = M[i, j]
            for k in range(j):
                uij -= L[i][k] * U[j][k]
            U[i][j] = uij
            L[i][j] = uij * inv_d[j]
    return L, inv_d


def spd_solve(M: ca.SX, b: ca.SX) -> ca.SX:
    """Solve ``M x = b`` for symmetric positive definite ``M`` through :func:`ldl`.

    Never forms ``M^-1`` (docs/conventions.md).
    """
    return _ldl_solve(*ldl(M), b)


def _ldl_solve(L: list[list[ca.SX]], inv_d: list[ca.SX], b: ca.SX | ca.DM) -> ca.SX:
    """``x`` with ``L D L^T x = b`` (a vector ``b``), from the factors of :func:`ldl`."""
    n = len(inv_d)
    y: list[Any] = [None] * n  # y[k] is set before it is read, as x[k] below
    for i in range(n):
        yi = b[i]
        for k in range(i):
            yi -= L[i][k] * y[k]
        y[i] = yi
    x: list[Any] = [None] * n
    for i in reversed(range(n)):
        xi = y[i] * inv_d[i]
        for k in range(i + 1, n):
            xi -= L[k][i] * x[k]
        x[i] = xi
    return ca.vertcat(*x)


def spd_reciprocal_condition(M: ca.SX) -> ca.SX:
    """``1 / (|M|_1 |M^-1|_1)`` of a symmetric SX matrix, through :func:`ldl` (``M^-1`` column
    by column); 0 where a pivot is not positive, that is where ``M`` is not (numerically)
    positive definite, and where the product overflows."""
    n = M.shape[0]
    L, inv_d = ldl(M)
    inverse = ca.horzcat(*(_ldl_solve(L, inv_d, ca.DM.eye(n)[:, j]) for j in range(n)))
    return reciprocal_condition(M, inv_d, inverse)


def reciprocal_condition(M: Any, inv_d: list, inverse: Any) -> Any:
    """:func:`spd_reciprocal_condition` of ``M`` from the reciprocal pivots ``inv_d`` of its
    :func:`ldl` factors and its ``inverse`` (SX, or MX: the split build's, ``Robot.split_functions``)."""
    norm = ca.mmax(ca.sum1(ca.fabs(M))) * ca.mmax(ca.sum1(ca.fabs(inverse)))
    positive = inv_d[0] > 0
    for v in inv_d[1:]:
        positive = ca.logic_and(positive, v > 0)
    return ca.if_else(ca.logic_and(positive, norm < ca.inf), 1 / norm, 0)


@dataclasses.dataclass(frozen=True)
class EquationsOfMotion:
    """SX expressions of the dynamics in the symbols ``q, qd, qdd, tau, F`` and the
    inertial parameters ``p``.

    ``D, Cqd, G`` are ``D(q, p)``, ``C(q, qd, p) qd`` and ``G(q, p)``; ``J`` is the 6k x n
    Jacobian through which the wrench ``F`` (6 entries per tool, ``k`` tools) acts;
    ``forward`` and ``inverse`` the forward and inverse dynamics.  The Christoffel matrix ``C`` is built only on request
    (:meth:`christoffel`): it costs ``n^3`` symbols.  ``joint`` is the torque of a robot's
    joint model beyond its armature (which is in ``D``), ``fv qd + fc tanh(qd / eps) + f0``
    in ``qd`` and ``p``, part of ``forward`` and ``inverse``; None for a model without one.
    """

    q: ca.SX
    qd: ca.SX
    qdd: ca.SX
    tau: ca.SX
    F: ca.SX
    p: ca.SX
    T: ca.SX
    U: ca.SX
    D: ca.SX
    Cqd: ca.SX
    G: ca.SX
    J: ca.SX
    forward: ca.SX
    inverse: ca.SX
    joint: ca.SX | None = None

    def christoffel(self) -> ca.SX:
        """The Christoffel-symbol ``C(q, qd, p)`` (:func:`christoffel_matrix` of ``D``)."""
        return christoffel_matrix(self.D, self.q, self.qd)


def assemble(
    q: ca.SX,
    qd: ca.SX,
    p: ca.SX,
    T: ca.SX,
    U: ca.SX,
    D: ca.SX,
    Cqd: ca.SX,
    G: ca.SX,
    J: ca.SX,
    recursive=None,
    *,
    joint: ca.SX | None = None,
) -> EquationsOfMotion:
    """Complete ``D, C qd, G, J`` into forward and inverse dynamics.

    By default ``forward = D^-1 (tau - C qd - G - J^T F)`` through :func:`spd_solve` and
    ``inverse = D qdd + C qd + G + J^T F``.  ``recursive(qdd, tau, F) -> (forward,
    inverse)`` gives them another way (the recursive algorithms of a robot tree) in the
    symbols it is handed.  The wrench ``F`` has as many entries as ``J`` has rows: 6 per
    tool (``J`` stacks the tools' 6 x n Jacobians, ``F`` their wrenches in the same order).
    ``joint`` (the joint model's friction and offset, :class:`EquationsOfMotion`) is added
    to the default ``inverse`` and taken from ``tau`` in the default ``forward``; a
    ``recursive`` that is given includes it itself.
    """
    n = q.numel()
    qdd = ca.SX.sym("qdd", n)
    tau = ca.SX.sym("tau", n)
    F = ca.SX.sym("F", J.shape[0])
    if recursive is None:
        drive = tau if joint is None else tau - joint
        forward = spd_solve(D, drive - Cqd - G - J.T @ F)
        inverse = D @ qdd + Cqd + G + J.T @ F
        if joint is not None:
            inverse = inverse + joint
    else:
        forward, inverse = recursive(qdd, tau, F)
    return EquationsOfMotion(q, qd, qdd, tau, F, p, T, U, D, Cqd, G, J, forward, inverse, joint)


def equations_of_motion(q: ca.SX, qd: ca.SX, T: ca.SX, U: ca.SX, J: ca.SX, p: ca.SX) -> EquationsOfMotion:
    """The equations of motion of the Lagrangian ``T - U``, by automatic differentiation.

    Parameters
    ----------
    q, qd : casadi.SX
        Joint positions and velocities (n x 1 symbols).
    T, U : casadi.SX
        Kinetic and potential energy as scalar expressions of ``q, qd`` (and ``p``).
    J : casadi.SX
        The 6xn Jacobian through which the wrench ``F`` acts (``J^T F``); 6k x n for ``k``
        tools, stacked.
    p : casadi.SX
        The parameter symbols the energies depend on.
    """
    D, dT_dqd = ca.hessian(T, qd)
    # C(q, qd) qd = d/dt(dT/dqd) - dT/dq without the D qdd part.
    Cqd = ca.jtimes(dT_dqd, q, qd) - ca.gradient(T, q)
    return assemble(q, qd, p, T, U, D, Cqd, ca.gradient(U, q), J)
