"""Adaptive laws with complete Lyapunov proofs (docs/controllers.md).

* :func:`adaptive_dinv` -- the paper's structure (Eq. 47) with the update
  ``F_hat' = -Gam^-1 J D^-1 s``; ``V = 1/2 s^T s + 1/2 F~^T Gam F~`` gives
  ``V' = -s^T Lam s`` exactly for a constant wrench.
* :func:`slotine_li` -- ``qd_r = qd_d - Lam e``, ``tau = D qdd_r + C qd_r + G - K s +
  J^T F_hat``, ``F_hat' = -Gam^-1 J s``; ``V = 1/2 s^T D s + 1/2 F~^T Gam F~`` and the
  skew symmetry of ``D' - 2C`` give ``V' = -s^T K s``.

Both add the joint model's friction and offset ``F_j(qd)`` at the measured ``qd``
(:func:`~.base.joint_friction`, zero without a joint model): the plant's friction acts at
``qd``, so it cancels exactly and the closed loops, and the identities above, keep their form
on a plant ``D qdd + C qd + G + F_j(qd) = tau - J^T F``.  (At ``qd_r`` the difference
``F_j(qd) - F_j(qd_r)`` would remain in the closed loop: dissipative, each joint's friction
being non-decreasing in its velocity and ``s = qd - qd_r``, so ``V' <= -s^T K s`` would hold,
but no longer the identity.)
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from ..model.lagrangian import spd_solve
from .base import Controller, as_robot, joint_friction, law_symbols, spd_gain
from .defaults import damping_gain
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
        else derived from the robot (:func:`~casadi_manip.control.defaults.default_gains`).
    Gam : array_like, optional
        Gamma, the wrench adaptation gain of ``F_hat' = -Gam^-1 J s``: a number, ``n_wrench`` (6 per tool)
        diagonal entries or an ``(n_wrench, n_wrench)`` symmetric positive definite matrix; default as ``Lam``.
    F_hat0 : array_like, shape (n_wrench,), optional
        The initial wrench estimate ``z0`` [N, N m], 6 per tool; default as ``Lam``.
    """
    return eq47_law(
        robot,
        "adaptive_dinv",
        Lam,
        Gam,
        F_hat0,
        lambda robot, s, sliding: spd_solve(robot.functions["mass_matrix"](s.q, s.p), sliding),
    )


def default_K(robot: Model, Lam: ArrayLike | None = None, law: str = "slotine_li") -> np.ndarray:
    """The default damping gain ``K`` for ``Lam`` (default: the default Lambda of ``law``):
    ``K = Lam^1/2 D(q_home) Lam^1/2``, so that ``s`` of ``D s' = -K s`` decays at the rate
    ``omega`` of ``Lam = omega I`` on every joint at home; ``Lam diag(D(q_home))`` for a robot
    that brings its own ``controller_defaults`` (the paper's, at Eq. 62's configuration)
    (:func:`~casadi_manip.control.defaults.damping_gain`)."""
    Lam, _, _ = gains(robot, Lam, law=law)
    return damping_gain(robot, Lam)


def slotine_li(
    robot: Model,
    Lam: ArrayLike | None = None,
    K: ArrayLike | None = None,
    Gam: ArrayLike | None = None,
    F_hat0: ArrayLike | None = None,
) -> Controller:
    """Slotine-Li adaptive wrench compensation.

    ``qd_r = qd_d - Lam e``, ``s = qd - qd_r = e' + Lam e``,
    ``tau = D qdd_r + C qd_r + G + F_j(qd) - K s + J^T F_hat`` (C the Christoffel matrix,
    ``F_j`` the joint model's friction and offset at the measured ``qd``, zero without one:
    :func:`~.base.joint_friction`), ``F_hat' = -Gam^-1 J s``.  The closed loop is
    ``D s' + C s + K s = J^T F~``; with
    ``V = 1/2 s^T D s + 1/2 F~^T Gam F~`` and ``s^T (D' - 2C) s = 0``,
    ``V' = -s^T K s`` for a constant wrench.  ``K`` defaults to :func:`default_K`.

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model.
    Lam : array_like, optional
        Lambda [1/s]: a number, ``n_dof`` diagonal entries or an ``(n_dof, n_dof)`` symmetric positive
        definite matrix; default the robot's (``robot.controller_defaults``; Eq. 65 for the paper's robot),
        else derived from the robot (:func:`~casadi_manip.control.defaults.default_gains`).
    K : array_like, optional
        The damping gain of ``-K s`` (a number, ``n_dof`` entries or a matrix; symmetric positive definite);
        default :func:`~casadi_manip.control.proven.default_K`, ``Lam^1/2 D(q_home) Lam^1/2``.
    Gam : array_like, optional
        Gamma, the wrench adaptation gain of ``F_hat' = -Gam^-1 J s``: a number, ``n_wrench`` (6 per tool)
        diagonal entries or an ``(n_wrench, n_wrench)`` symmetric positive definite matrix; default as ``Lam``.
    F_hat0 : array_like, shape (n_wrench,), optional
        The initial wrench estimate ``z0`` [N, N m], 6 per tool; default as ``Lam``.
    """
    Lam, Gam, F_hat0 = gains(robot, Lam, Gam, F_hat0, law="slotine_li")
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
        + joint_friction(robot, s.qd, s.p)
        - ca.DM(K) @ sliding
        + J.T @ s.z
    )
    zdot = -ca.DM(np.linalg.inv(Gam)) @ J @ sliding
    fn = s.function("slotine_li", tau, zdot, s.z)
    return Controller(
        "slotine_li", fn, {"Lambda": Lam, "K": K, "Gamma": Gam}, F_hat0, robot.inertial_parameters()
    )
