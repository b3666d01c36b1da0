"""The control laws of Section 3 (Eqs. 42-57) on the shared signature of :mod:`.base`.

* :func:`feedforward` -- Eq. 42, inverse dynamics along the reference.
* :func:`feedback_linearization` -- Eq. 43, error dynamics ``e'' + 2 Lam e' + Lam^2 e = 0``.
* :func:`impedance` -- Eq. 45, Eq. 43 plus ``J^T F`` with the wrench ``F`` given.
* :func:`adaptive` -- Eq. 47 with the update of Eq. 57, ``F_hat' = -Gam^-1 J s``,
  ``s = e' + Lam e``.

Gains default to Eqs. 65-66: ``Lam = diag(25, 35, 40, 80)``, ``Gam = diag(0.001,
0.002, 0.001, 1, 0.005, 0.005)``, ``F_hat(0) = 2.25 (1, ..., 1)``.  The paper gives no
gain for Eqs. 43 and 45; they use the same ``Lam`` (CONVENTIONS.md).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._checks import as_vector
from .base import N_STATE, Controller, LawSymbols, law_symbols, spd_gain

if TYPE_CHECKING:
    from ..model.paper import MobileManipulator

__all__ = [
    "F_HAT0_EQ66",
    "GAMMA_EQ65",
    "LAMBDA_EQ65",
    "adaptive",
    "feedback_linearization",
    "feedforward",
    "impedance",
]

LAMBDA_EQ65 = np.array([25.0, 35.0, 40.0, 80.0])
GAMMA_EQ65 = np.array([0.001, 0.002, 0.001, 1.0, 0.005, 0.005])
F_HAT0_EQ66 = np.full(6, 2.25)


def _dynamics(robot, q, qd):
    f = robot.functions
    return f["mass_matrix"](q), f["coriolis_vector"](q, qd), f["gravity_vector"](q), f["wrench_jacobian"](q)


def _errors(s: LawSymbols, Lam: np.ndarray):
    e = s.q - s.q_ref
    ed = s.qd - s.qd_ref
    return e, ed, ed + ca.DM(Lam) @ e


def _fl_torque(robot, s: LawSymbols, Lam: np.ndarray):
    """Eq. 43: ``D(q)(qdd_ref - 2 Lam e' - Lam^2 e) + C(q, qd) qd + G(q)``, and ``J(q)``."""
    D, Cqd, G, J = _dynamics(robot, s.q, s.qd)
    e, ed, _ = _errors(s, Lam)
    L = ca.DM(Lam)
    return D @ (s.qdd_ref - 2 * L @ ed - L @ L @ e) + Cqd + G, J


def feedforward(robot: MobileManipulator) -> Controller:
    """Eq. 42: ``tau = D(q_d) qdd_d + C(q_d, qd_d) qd_d + G(q_d)`` (no feedback, no wrench)."""
    s = law_symbols(robot.n_dof)
    D, Cqd, G, _ = _dynamics(robot, s.q_ref, s.qd_ref)
    return Controller("feedforward", s.function("feedforward", D @ s.qdd_ref + Cqd + G), {}, np.zeros(N_STATE))


def feedback_linearization(robot: MobileManipulator, Lam: ArrayLike = LAMBDA_EQ65) -> Controller:
    """Eq. 43 with gain ``Lam`` (symmetric positive definite; default Eq. 65)."""
    Lam = spd_gain(Lam, robot.n_dof, "Lambda")
    s = law_symbols(robot.n_dof)
    tau, _ = _fl_torque(robot, s, Lam)
    fn = s.function("feedback_linearization", tau)
    return Controller("feedback_linearization", fn, {"Lambda": Lam}, np.zeros(N_STATE))


def impedance(robot: MobileManipulator, Lam: ArrayLike = LAMBDA_EQ65) -> Controller:
    """Eq. 45: Eq. 43 plus ``J(q)^T F`` for the wrench ``F`` given at the input."""
    Lam = spd_gain(Lam, robot.n_dof, "Lambda")
    s = law_symbols(robot.n_dof)
    tau, J = _fl_torque(robot, s, Lam)
    return Controller("impedance", s.function("impedance", tau + J.T @ s.F, F_hat=s.F), {"Lambda": Lam},
                      np.zeros(N_STATE))


def eq47_law(robot: MobileManipulator, name: str, Lam: ArrayLike, Gam: ArrayLike, F_hat0: ArrayLike,
             update_direction=None) -> Controller:
    """Eq. 47, ``tau = Eq. 43 + J^T F_hat``, with ``F_hat' = -Gam^-1 J w``.

    ``w = update_direction(robot, symbols, s)``; the default ``w = s`` is the paper's
    Eq. 57.  ``F_hat`` is the controller state ``z``; the wrench input ``F`` is unused.
    """
    Lam = spd_gain(Lam, robot.n_dof, "Lambda")
    Gam = spd_gain(Gam, 6, "Gamma")
    F_hat0 = as_vector(F_hat0, 6, "F_hat0")
    s = law_symbols(robot.n_dof)
    tau, J = _fl_torque(robot, s, Lam)
    _, _, sliding = _errors(s, Lam)
    w = sliding if update_direction is None else update_direction(robot, s, sliding)
    zdot = -ca.DM(np.linalg.inv(Gam)) @ J @ w
    fn = s.function(name, tau + J.T @ s.z, zdot, s.z)
    return Controller(name, fn, {"Lambda": Lam, "Gamma": Gam}, F_hat0)


def adaptive(robot: MobileManipulator, Lam: ArrayLike = LAMBDA_EQ65, Gam: ArrayLike = GAMMA_EQ65,
             F_hat0: ArrayLike = F_HAT0_EQ66) -> Controller:
    """Eqs. 47 and 57: Eq. 43 plus ``J^T F_hat`` with ``F_hat' = -Gam^-1 J s``."""
    return eq47_law(robot, "adaptive", Lam, Gam, F_hat0)
