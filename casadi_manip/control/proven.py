"""Adaptive laws with complete Lyapunov proofs (docs/controllers.md).

* :func:`adaptive_dinv` -- the paper's structure (Eq. 47) with the update
  ``F_hat' = -Gam^-1 J D^-1 s``; ``V = 1/2 s^T s + 1/2 F~^T Gam F~`` gives
  ``V' = -s^T Lam s`` exactly for a constant wrench.
* :func:`slotine_li` -- ``qd_r = qd_d - Lam e``, ``tau = D qdd_r + C qd_r + G - K s +
  J^T F_hat``, ``F_hat' = -Gam^-1 J s``; ``V = 1/2 s^T D s + 1/2 F~^T Gam F~`` and the
  skew symmetry of ``D' - 2C`` give ``V' = -s^T K s``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from ..model.lagrangian import spd_solve
from .base import Controller, as_robot, law_symbols, spd_gain
from .laws import _errors, eq47_law, gains

if TYPE_CHECKING:
    from ..model.dynamics import Model

__all__ = ["adaptive_dinv", "coriolis_product", "default_K", "slotine_li"]


def coriolis_product(robot: Model, q: ca.SX, a: ca.SX, b: ca.SX, p: ca.SX) -> ca.SX:
    """``C(q, a) b`` for the Christoffel matrix without forming it.

    The Christoffel symbols are symmetric in their velocity indices, so ``C(q, a) b =
    C(q, b) a`` and, with ``h(v) = C(q, v) v`` the Coriolis vector,
    ``C(q, a) b = (h(a + b) - h(a - b)) / 4``: two cheap evaluations instead of the
    ``n^3`` symbols.
    """
    h = as_robot(robot).functions["coriolis_vector"]
    return 0.25 * (h(q, a + b, p) - h(q, a - b, p))


def adaptive_dinv(
    robot: Model, Lam: ArrayLike | None = None, Gam: ArrayLike | None = None, F_hat0: ArrayLike | None = None
) -> Controller:
    """Eq. 47 with ``F_hat' = -Gam^-1 J(q) D(q)^-1 s``, ``s = e' + Lam e``.

    The closed loop is ``s' = -Lam s + D^-1 J^T F~`` (Eq. 51), so with
    ``V = 1/2 s^T s + 1/2 F~^T Gam F~`` and a constant wrench,
    ``V' = -s^T Lam s + s^T D^-1 J^T F~ - F~^T J D^-1 s = -s^T Lam s``.

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model.
    Lam : array_like, optional
        Lambda [1/s]: a number, ``n_dof`` diagonal entries or an ``(n_dof, n_dof)`` symmetric positive
        definite matrix; default the robot's (``robot.controller_defaults``; Eq. 65 for the paper's robot),
        else ``GENERIC_GAINS``.
    Gam : array_like, optional
        Gamma, the wrench adaptation gain of ``F_hat' = -Gam^-1 J s``: a number, 6 diagonal entries or a
        ``(6, 6)`` symmetric positive definite matrix; default as ``Lam``.
    F_hat0 : array_like, shape (6,), optional
        The initial wrench estimate ``z0`` [N, N m]; default as ``Lam``.
    """
    return eq47_law(
        robot,
        "adaptive_dinv",
        Lam,
        Gam,
        F_hat0,
        lambda robot, s, sliding: spd_solve(robot.functions["mass_matrix"](s.q, s.p), sliding),
    )


def default_K(robot: Model, Lam: ArrayLike | None = None) -> np.ndarray:
    """``K = Lam diag(D(q_home))`` at the robot's home configuration (Eq. 62 for the
    paper's), so that ``s`` decays at about the rates ``Lam`` of the other laws."""
    Lam, _, _ = gains(robot, Lam)
    return np.diag(np.diag(Lam) * np.diag(robot.mass_matrix(robot.q_home)))


def slotine_li(
    robot: Model,
    Lam: ArrayLike | None = None,
    K: ArrayLike | None = None,
    Gam: ArrayLike | None = None,
    F_hat0: ArrayLike | None = None,
) -> Controller:
    """Slotine-Li adaptive wrench compensation.

    ``qd_r = qd_d - Lam e``, ``s = qd - qd_r = e' + Lam e``,
    ``tau = D qdd_r + C qd_r + G - K s + J^T F_hat`` (C the Christoffel matrix),
    ``F_hat' = -Gam^-1 J s``.  The closed loop is ``D s' + C s + K s = J^T F~``; with
    ``V = 1/2 s^T D s + 1/2 F~^T Gam F~`` and ``s^T (D' - 2C) s = 0``,
    ``V' = -s^T K s`` for a constant wrench.  ``K`` defaults to :func:`default_K`.

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model.
    Lam : array_like, optional
        Lambda [1/s]: a number, ``n_dof`` diagonal entries or an ``(n_dof, n_dof)`` symmetric positive
        definite matrix; default the robot's (``robot.controller_defaults``; Eq. 65 for the paper's robot),
        else ``GENERIC_GAINS``.
    K : array_like, optional
        The damping gain of ``-K s`` (a number, ``n_dof`` entries or a matrix; symmetric positive definite);
        default :func:`~casadi_manip.control.proven.default_K`, ``Lam diag(D(q_home))``.
    Gam : array_like, optional
        Gamma, the wrench adaptation gain of ``F_hat' = -Gam^-1 J s``: a number, 6 diagonal entries or a
        ``(6, 6)`` symmetric positive definite matrix; default as ``Lam``.
    F_hat0 : array_like, shape (6,), optional
        The initial wrench estimate ``z0`` [N, N m]; default as ``Lam``.
    """
    Lam, Gam, F_hat0 = gains(robot, Lam, Gam, F_hat0)
    K = default_K(robot, Lam) if K is None else spd_gain(K, robot.n_dof, "K")
    s = law_symbols(robot)
    f = robot.functions
    e, ed, sliding = _errors(s, Lam)
    L = ca.DM(Lam)
    qd_r = s.qd_ref - L @ e
    qdd_r = s.qdd_ref - L @ ed
    J = f["wrench_jacobian"](s.q)
    tau = (
        f["mass_matrix"](s.q, s.p) @ qdd_r
        + coriolis_product(robot, s.q, s.qd, qd_r, s.p)
        + f["gravity_vector"](s.q, s.p)
        - ca.DM(K) @ sliding
        + J.T @ s.z
    )
    zdot = -ca.DM(np.linalg.inv(Gam)) @ J @ sliding
    fn = s.function("slotine_li", tau, zdot, s.z)
    return Controller(
        "slotine_li", fn, {"Lambda": Lam, "K": K, "Gamma": Gam}, F_hat0, robot.inertial_parameters()
    )
