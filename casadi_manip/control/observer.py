"""A generalized-momentum observer of the external joint torque, fed forward in Eq. 43.

De Luca's residual: with ``p = D(q) qd`` and ``p' = tau + C^T qd - G - F_j(qd) + tau_ext``
(``D' = C + C^T``; ``F_j`` the friction and offset of a robot's joint model, zero without one:
:func:`~.base.joint_friction`), the observer state ``xi`` integrates
``xi' = tau + C^T qd - G - F_j(qd) + r`` from ``xi(0) = p(0)`` and the residual
``r = K_O (p - xi)`` obeys ``r' = K_O (tau_ext - r)``: a first-order filter of the
external torque, here ``tau_ext = -J^T F`` (docs/conventions.md), that needs no
acceleration measurement.  With ``F_j`` in its model, the observer does not report the
friction it knows as an external torque.  The law is Eq. 43 (with ``F_j`` at the measured
``qd``) minus ``r``; its wrench estimate is the
minimum-norm ``F_hat`` with ``J^T F_hat = -r``, i.e. the part of the wrench that
``J^T`` can see.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from ..model.lagrangian import spd_solve
from .base import Controller, default_gain, joint_friction, law_symbols, spd_gain
from .laws import _fl_torque, gains

if TYPE_CHECKING:
    from ..model.dynamics import Model

__all__ = ["K_O_DEFAULT", "momentum_observer"]

K_O_DEFAULT = 100.0  # [1/s]: the residual follows tau_ext with a 10 ms time constant


def momentum_observer(robot: Model, Lam: ArrayLike | None = None, K_O: ArrayLike | None = None) -> Controller:
    """Eq. 43 with the momentum-observer estimate of ``J^T F`` fed forward.

    The controller state is ``z = xi`` (``n_dof`` entries).  ``z0`` is zero, which is
    ``p(0)`` for a robot that starts at rest; otherwise pass ``z0 = D(q0) qd0``.

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model.
    Lam : array_like, optional
        Lambda [1/s]: a number, ``n_dof`` diagonal entries or an ``(n_dof, n_dof)`` symmetric positive
        definite matrix; default the robot's (``robot.controller_defaults``; Eq. 65 for the paper's robot),
        else derived from the robot (:func:`~casadi_manip.control.defaults.default_gains`).
    K_O : array_like, optional
        The observer gain [1/s] (a number, ``n_dof`` entries or a matrix); default the robot's, else
        ``5 omega_n = 100`` (a 10 ms time constant; :mod:`~casadi_manip.control.defaults`).
    """
    Lam, _, _ = gains(robot, Lam, law="momentum_observer")
    K_O = spd_gain(
        default_gain(robot, "K_O", "momentum_observer") if K_O is None else K_O, robot.n_dof, "K_O"
    )
    n = robot.n_dof
    s = law_symbols(robot, n_z=n)
    f = robot.functions
    D, G, J = f["mass_matrix"](s.q, s.p), f["gravity_vector"](s.q, s.p), f["wrench_jacobian"](s.q)
    momentum = D @ s.qd
    # C^T qd = D' qd - C qd (D' = C + C^T), without forming C.
    CT_qd = ca.jtimes(momentum, s.q, s.qd) - f["coriolis_vector"](s.q, s.qd, s.p)
    r = ca.DM(K_O) @ (momentum - s.z)
    tau_fl, _ = _fl_torque(robot, s, Lam)
    tau = tau_fl - r
    zdot = tau + CT_qd - G - joint_friction(robot, s.qd, s.p) + r
    F_hat = -J @ spd_solve(J.T @ J + 1e-12 * ca.SX.eye(n), r)
    fn = s.function("momentum_observer", tau, zdot, F_hat)
    return Controller(
        "momentum_observer", fn, {"Lambda": Lam, "K_O": K_O}, np.zeros(n), robot.inertial_parameters()
    )
