"""The Lyapunov function of the paper's adaptive law (Eqs. 52-58), evaluated along a run.

``V = 1/2 (s^T D s + F~^T Gam F~)`` with ``s = e' + Lam e`` and ``F~ = F_hat - F``.
Its true derivative is ``V' = s^T D s' + 1/2 s^T D' s + F~^T Gam (F_hat' - F')``; with
the law of Eq. 57 and a constant wrench this is ``-s^T D Lam s + 1/2 s^T D' s``.  The
paper's Eq. 56 drops ``1/2 s^T D' s`` and the ``D`` in ``s^T D Lam s`` and states
``V' = -s^T Lam s`` (Eq. 58).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._checks import as_array
from ..model.dynamics import as_model

if TYPE_CHECKING:
    from ..model.dynamics import Model

__all__ = ["adaptive_lyapunov", "evaluate_lyapunov"]


def adaptive_lyapunov(robot: Model, Lam: ArrayLike, Gam: ArrayLike) -> ca.Function:
    """``(q, qd, qdd, q_ref, qd_ref, qdd_ref, F_hat, F_hat_dot, F) -> (V, Vdot, Vdot_paper, Vdot_derived)``.

    ``Vdot`` is the exact time derivative for a wrench that is constant at that
    instant; ``Vdot_paper = -s^T Lam s`` (Eq. 58); ``Vdot_derived = -s^T D Lam s +
    1/2 s^T D' s + s^T J^T F~ + F~^T Gam F_hat'``, which equals ``Vdot`` identically.
    ``Lam`` is ``(n_dof, n_dof)`` and ``Gam`` ``(n_wrench, n_wrench)`` (6 per tool), the
    controller's gain matrices; the wrenches have ``n_wrench`` entries.
    """
    as_model(robot)
    n, n_w = robot.n_dof, robot.n_wrench
    Lam, Gam = as_array(Lam, (n, n), "Lam"), as_array(Gam, (n_w, n_w), "Gam")
    q, qd, qdd = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n)
    qr, qdr, qddr = ca.SX.sym("q_ref", n), ca.SX.sym("qd_ref", n), ca.SX.sym("qdd_ref", n)
    Fh, Fhd, F = ca.SX.sym("F_hat", n_w), ca.SX.sym("F_hat_dot", n_w), ca.SX.sym("F", n_w)
    L, Gm = ca.DM(Lam), ca.DM(Gam)
    D = robot.functions["mass_matrix"](q, robot.inertial_parameters())
    J = robot.functions["wrench_jacobian"](q)
    Ddot = ca.reshape(ca.jtimes(ca.vec(D), q, qd), n, n)
    e, ed, edd = q - qr, qd - qdr, qdd - qddr
    s, sd = ed + L @ e, edd + L @ ed
    Ft = Fh - F
    V = 0.5 * (s.T @ D @ s + Ft.T @ Gm @ Ft)
    Vdot = s.T @ D @ sd + 0.5 * s.T @ Ddot @ s + Ft.T @ Gm @ Fhd
    paper = -s.T @ L @ s
    derived = -s.T @ D @ L @ s + 0.5 * s.T @ Ddot @ s + s.T @ J.T @ Ft + Ft.T @ Gm @ Fhd
    return ca.Function(
        "adaptive_lyapunov",
        [q, qd, qdd, qr, qdr, qddr, Fh, Fhd, F],
        [V, Vdot, paper, derived],
        ["q", "qd", "qdd", "q_ref", "qd_ref", "qdd_ref", "F_hat", "F_hat_dot", "F"],
        ["V", "Vdot", "Vdot_paper", "Vdot_derived"],
    )


def evaluate_lyapunov(robot: Model, controller, result) -> dict[str, np.ndarray]:
    """V and its derivatives along an adaptive run (arrays of shape ``(N,)``)."""
    fn = adaptive_lyapunov(robot, controller.gains["Lambda"], controller.gains["Gamma"])
    N = result.t.size
    zdot = np.array(
        [
            controller(t, q, qd, z, qr, qdr, qddr, np.zeros(robot.n_wrench))[1]
            for t, q, qd, z, qr, qdr, qddr in zip(
                result.t,
                result.q,
                result.qd,
                result.F_hat,
                result.q_ref,
                result.qd_ref,
                result.qdd_ref,
                strict=False,
            )
        ]
    )
    out = fn.map(N)(
        result.q.T,
        result.qd.T,
        result.qdd.T,
        result.q_ref.T,
        result.qd_ref.T,
        result.qdd_ref.T,
        result.F_hat.T,
        zdot.T,
        result.wrench.T,
    )
    return dict(
        zip(["V", "Vdot", "Vdot_paper", "Vdot_derived"], (np.array(o).ravel() for o in out), strict=False)
    )
