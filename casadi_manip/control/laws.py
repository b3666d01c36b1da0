"""The control laws of Section 3 (Eqs. 42-57) on the shared signature of :mod:`.base`.

* :func:`feedforward` -- Eq. 42, inverse dynamics along the reference.
* :func:`feedback_linearization` -- Eq. 43, error dynamics ``e'' + 2 Lam e' + Lam^2 e = 0``.
* :func:`impedance` -- Eq. 45, Eq. 43 plus ``J^T F`` with the wrench ``F`` given.
* :func:`adaptive` -- Eq. 47 with the update of Eq. 57, ``F_hat' = -Gam^-1 J s``,
  ``s = e' + Lam e``.

Each law adds the joint model's friction and offset ``F_j`` of a robot built with one
(``Robot(..., joint_model=...)``; :func:`~.base.joint_friction`, zero without one) to its
torque, at the measured ``qd`` (``feedforward``: along the reference), so that friction the
model knows is compensated rather than left as a disturbance.

Gains default to the robot's own (``robot.controller_defaults``), else to gains derived
from the robot (:mod:`casadi_manip.control.defaults`: ``Lam = 20 I`` and the rest from
``D(q_home)``, stable at the 1 ms step).  The paper's robot brings Eqs. 65-66
(:mod:`casadi_manip.paper.scenario`):
``Lam = diag(25, 35, 40, 80)``, ``Gam = diag(0.001, 0.002, 0.001, 1, 0.005, 0.005)``,
``F_hat(0) = 2.25 (1, ..., 1)``.  The paper gives no gain for Eqs. 43 and 45; they use
the same ``Lam`` (docs/conventions.md).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .base import Controller, LawSymbols, as_robot, default_gain, joint_friction, law_symbols, spd_gain

if TYPE_CHECKING:
    from ..model.dynamics import Model

__all__ = [
    "adaptive",
    "feedback_linearization",
    "feedforward",
    "gains",
    "impedance",
]


def _dynamics(robot: Model, q, qd, p):
    f = robot.functions
    return (
        f["mass_matrix"](q, p),
        f["coriolis_vector"](q, qd, p),
        f["gravity_vector"](q, p),
        f["wrench_jacobian"](q),
    )


def wrench_default(robot: Model, name: str, law: str | None = None):
    """:func:`default_gain` ``name`` of a wrench gain or estimate (``"Gamma"``, ``"F_hat0"``)
    of ``law`` for each tool of ``robot``: a default of one tool (6 entries, or a ``(6, 6)``
    matrix) is repeated for every tool (block diagonal), any other (a number, or one already of
    ``n_wrench`` entries) is returned as it is."""
    value = default_gain(robot, name, law)
    k = as_robot(robot).n_wrench // 6
    shape = np.shape(value)
    if k == 1 or shape not in ((6,), (6, 6)):
        return value
    return np.tile(value, k) if shape == (6,) else np.kron(np.eye(k), value)


def gains(
    robot: Model,
    Lam: ArrayLike | None = None,
    Gam: ArrayLike | None = None,
    F_hat0: ArrayLike | None = None,
    law: str | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(Lambda, Gamma, F_hat0)`` validated, each defaulting to :func:`default_gain` of ``law``
    (:func:`wrench_default` for ``Gamma`` and ``F_hat0``, of ``robot.n_wrench``: 6 per tool)."""
    as_robot(robot)
    n_w = robot.n_wrench
    Lam = spd_gain(default_gain(robot, "Lambda", law) if Lam is None else Lam, robot.n_dof, "Lambda")
    Gam = spd_gain(wrench_default(robot, "Gamma", law) if Gam is None else Gam, n_w, "Gamma")
    F_hat0 = as_robot(robot).as_wrench(
        wrench_default(robot, "F_hat0", law) if F_hat0 is None else F_hat0, "F_hat0"
    )
    return Lam, Gam, F_hat0


def _errors(s: LawSymbols, Lam: np.ndarray):
    e = s.q - s.q_ref
    ed = s.qd - s.qd_ref
    return e, ed, ed + ca.DM(Lam) @ e


def _fl_torque(robot: Model, s: LawSymbols, Lam: np.ndarray):
    """Eq. 43: ``D(q)(qdd_ref - 2 Lam e' - Lam^2 e) + C(q, qd) qd + G(q) + F_j(qd)``, and ``J(q)``.

    ``F_j`` is the joint model's friction and offset (:func:`~.base.joint_friction`; zero
    without one) at the measured ``qd``, where the plant's acts: it cancels exactly, and the
    error obeys ``e'' + 2 Lam e' + Lam^2 e = 0`` with a friction the model knows."""
    D, Cqd, G, J = _dynamics(robot, s.q, s.qd, s.p)
    e, ed, _ = _errors(s, Lam)
    L = ca.DM(Lam)
    return D @ (s.qdd_ref - 2 * L @ ed - L @ L @ e) + Cqd + G + joint_friction(robot, s.qd, s.p), J


def feedforward(robot: Model) -> Controller:
    """Eq. 42: ``tau = D(q_d) qdd_d + C(q_d, qd_d) qd_d + G(q_d) + F_j(qd_d)`` (no feedback, no
    wrench): the model's inverse dynamics along the reference.

    ``F_j`` is the joint model's friction and offset (:func:`~.base.joint_friction`; zero
    without one), at the reference velocity ``qd_d`` rather than the measured one: the law
    uses no measurement, and a Coulomb term at the measured ``qd`` would be feedback (a sign
    of ``qd`` switching near rest).

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model.
    """
    s = law_symbols(robot)
    D, Cqd, G, _ = _dynamics(robot, s.q_ref, s.qd_ref, s.p)
    tau = D @ s.qdd_ref + Cqd + G + joint_friction(robot, s.qd_ref, s.p)
    return Controller(
        "feedforward",
        s.function("feedforward", tau),
        {},
        np.zeros(robot.n_wrench),
        robot.inertial_parameters(),
    )


def feedback_linearization(robot: Model, Lam: ArrayLike | None = None) -> Controller:
    """Eq. 43 with gain ``Lam`` (symmetric positive definite; default: the robot's, Eq. 65
    for the paper's), plus the joint model's friction and offset ``F_j(qd)`` at the measured
    ``qd`` (zero without a joint model): the error obeys ``e'' + 2 Lam e' + Lam^2 e = 0``.

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model.
    Lam : array_like, optional
        Lambda [1/s]: a number, ``n_dof`` diagonal entries or an ``(n_dof, n_dof)`` symmetric positive
        definite matrix; default the robot's (``robot.controller_defaults``; Eq. 65 for the paper's robot),
        else derived from the robot (:func:`~casadi_manip.control.defaults.default_gains`).
    """
    Lam, _, _ = gains(robot, Lam, law="feedback_linearization")
    s = law_symbols(robot)
    tau, _ = _fl_torque(robot, s, Lam)
    fn = s.function("feedback_linearization", tau)
    return Controller(
        "feedback_linearization", fn, {"Lambda": Lam}, np.zeros(robot.n_wrench), robot.inertial_parameters()
    )


def impedance(robot: Model, Lam: ArrayLike | None = None) -> Controller:
    """Eq. 45: Eq. 43 plus ``J(q)^T F`` for the wrench ``F`` given at the input.

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model.
    Lam : array_like, optional
        Lambda [1/s]: a number, ``n_dof`` diagonal entries or an ``(n_dof, n_dof)`` symmetric positive
        definite matrix; default the robot's (``robot.controller_defaults``; Eq. 65 for the paper's robot),
        else derived from the robot (:func:`~casadi_manip.control.defaults.default_gains`).
    """
    Lam, _, _ = gains(robot, Lam, law="impedance")
    s = law_symbols(robot)
    tau, J = _fl_torque(robot, s, Lam)
    return Controller(
        "impedance",
        s.function("impedance", tau + J.T @ s.F, F_hat=s.F),
        {"Lambda": Lam},
        np.zeros(robot.n_wrench),
        robot.inertial_parameters(),
    )


def eq47_law(
    robot: Model,
    name: str,
    Lam: ArrayLike | None,
    Gam: ArrayLike | None,
    F_hat0: ArrayLike | None,
    update_direction=None,
) -> Controller:
    """Eq. 47, ``tau = Eq. 43 + J^T F_hat``, with ``F_hat' = -Gam^-1 J w``.

    ``w = update_direction(robot, symbols, s)``; the default ``w = s`` is the paper's
    Eq. 57.  ``F_hat`` is the controller state ``z``; the wrench input ``F`` is unused.
    """
    Lam, Gam, F_hat0 = gains(robot, Lam, Gam, F_hat0, law=name)
    s = law_symbols(robot)
    tau, J = _fl_torque(robot, s, Lam)
    _, _, sliding = _errors(s, Lam)
    w = sliding if update_direction is None else update_direction(robot, s, sliding)
    zdot = -ca.DM(np.linalg.inv(Gam)) @ J @ w
    fn = s.function(name, tau + J.T @ s.z, zdot, s.z)
    return Controller(name, fn, {"Lambda": Lam, "Gamma": Gam}, F_hat0, robot.inertial_parameters())


def adaptive(
    robot: Model, Lam: ArrayLike | None = None, Gam: ArrayLike | None = None, F_hat0: ArrayLike | None = None
) -> Controller:
    """Eqs. 47 and 57: Eq. 43 plus ``J^T F_hat`` with ``F_hat' = -Gam^-1 J s``.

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
    return eq47_law(robot, "adaptive", Lam, Gam, F_hat0)
