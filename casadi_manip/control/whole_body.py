"""Whole-body tool tracking: a wheeled base and its arm moved together (issue 21).

The task is the tool's position ``x(q)`` (world frame, 3 entries) following a reference
``x_ref(t)``.  The robot is described by its pseudo-velocities ``nu``: for a
:class:`~casadi_manip.model.wheeled.WheeledRobot` the independent wheel rates and the arm's
joint rates, ``qd = G(q) nu``; for a fixed-base or holonomic :class:`~casadi_manip.model.robot.Robot`
``nu = qd`` and ``G = I``.  With the task Jacobian ``J_nu = (dx/dq) G`` the law is

* the task acceleration ``a = xdd_ref + Kd (xd_ref - J_nu nu) + Kp (x_ref - x)``, with
  ``Kp = w^2``, ``Kd = 2 zeta w`` (``w = bandwidth``): the error obeys
  ``e'' + 2 zeta w e' + w^2 e = 0`` wherever the task Jacobian has full rank;
* a posture acceleration ``nudot_0 = -Kv nu - Kq (q_arm - q_arm_0)`` (``Kv = 2 w0``,
  ``Kq = w0^2`` on the arm's joints, damping alone on the wheels), ``w0 = posture_bandwidth``;
* redundancy resolved by the **weighted, damped pseudo-inverse**: ``nudot`` minimizes
  ``(nudot - nudot_0)^T W (nudot - nudot_0)`` subject to ``J_nu nudot + Jdot_nu nu = a``,

      nudot = nudot_0 + W^-1 J_nu^T (J_nu W^-1 J_nu^T + lambda^2 I)^-1 (a - Jdot_nu nu - J_nu nudot_0),

  ``W = diag(weights)``: a pseudo-velocity with a larger weight is used less (weight the wheels
  up to make the arm do the fine work), ``lambda`` (``singular_damping``) keeps the solve bounded
  near a singularity of the task;
* the torques from the reduced dynamics, ``tau = Br^+ (Mr nudot + hr(q, nu, F))``, with ``F`` the
  known tool wrench (compensated) and ``Br^+`` the minimum-norm distribution over the wheels
  (exact for a differential drive, whose ``Br`` is square; four mecanum wheels share three
  directions).

``Jdot_nu nu`` is the derivative of ``J_nu(q) nu`` along ``qd = G nu`` by automatic
differentiation; the law is one named ``casadi.Function``,
``whole_body(q, nu, x_ref, xd_ref, xdd_ref, F, p) -> (tau, e)``, that generates C.
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._checks import as_float, as_positive, as_vector
from ..model.robot import Robot
from ..model.wheeled import WheeledRobot

__all__ = ["WholeBodyController", "whole_body_tracking"]


@dataclasses.dataclass(frozen=True, eq=False)
class WholeBodyController:
    """A whole-body tool-tracking law (:func:`whole_body_tracking`).

    Attributes
    ----------
    model : Robot or WheeledRobot
        The model the law was built for.
    function : casadi.Function
        ``whole_body(q, nu, x_ref, xd_ref, xdd_ref, F, p) -> (tau, e)``: the torques of the
        actuated joints (``model.actuated_names``, or the robot's joints) and the task error
        ``e = x_ref - x`` [m].
    weights : ndarray
        ``W``, one per pseudo-velocity.
    bandwidth, damping_ratio, posture_bandwidth, singular_damping : float
        The gains (module docstring).
    posture : ndarray
        ``q_arm_0``, the posture of the arm's joints the law draws them to.
    """

    model: Robot | WheeledRobot
    function: ca.Function
    weights: np.ndarray
    bandwidth: float
    damping_ratio: float
    posture_bandwidth: float
    singular_damping: float
    posture: np.ndarray

    def __call__(self, q, nu, x_ref, xd_ref, xdd_ref, F=None, p=None) -> tuple[np.ndarray, np.ndarray]:
        """``(tau, e)`` at one state (numpy in, numpy out); ``F`` defaults to no wrench, ``p`` to
        the nominal parameters."""
        m = self.model
        robot = m.robot if isinstance(m, WheeledRobot) else m
        n_nu = m.n_nu if isinstance(m, WheeledRobot) else robot.n_dof
        args = [
            as_vector(q, robot.n_dof, "q"),
            as_vector(nu, n_nu, "nu"),
            as_vector(x_ref, 3, "x_ref"),
            as_vector(xd_ref, 3, "xd_ref"),
            as_vector(xdd_ref, 3, "xdd_ref"),
            np.zeros(robot.n_wrench) if F is None else as_vector(F, robot.n_wrench, "F"),
            robot.inertial_parameters() if p is None else as_vector(p, robot.n_params, "p"),
        ]
        tau, e = self.function(*args)
        return np.array(tau, dtype=float).ravel(), np.array(e, dtype=float).ravel()


def _view(model):
    """``(robot, G(q), Mr(q, p), hr(q, nu, F, p), Br, arm indices of nu, arm indices of q)`` in
    the symbols of the returned builders."""
    if isinstance(model, WheeledRobot):
        f, n_i = model.functions, model.base.n_independent
        arm_q = [model.joint_names.index(name) for name in model.pseudo_velocity_names[n_i:]]
        return (
            model.robot,
            f["velocity_map"],
            f["mass_matrix"],
            f["bias"],
            np.asarray(model.input_matrix, dtype=float),
            list(range(n_i, model.n_nu)),
            arm_q,
        )
    if isinstance(model, Robot):
        f, n = model.functions, model.n_dof
        q, qd, F, p = (
            ca.SX.sym(s, k) for s, k in (("q", n), ("qd", n), ("F", model.n_wrench), ("p", model.n_params))
        )
        G = ca.Function("velocity_map", [q], [ca.SX.eye(n)])
        bias = ca.Function("bias", [q, qd, F, p], [f["inverse_dynamics"](q, qd, ca.SX.zeros(n), F, p)])
        chart = [i for i, j in enumerate(model.coordinate_joints) if not j.chart]
        return model, G, f["mass_matrix"], bias, np.eye(n), chart, chart
    raise ValueError(f"model must be a casadi_manip Robot or WheeledRobot, got {type(model).__name__}")


def whole_body_tracking(
    model: Robot | WheeledRobot,
    *,
    bandwidth: float = 10.0,
    damping_ratio: float = 1.0,
    weights: ArrayLike | None = None,
    posture: ArrayLike | None = None,
    posture_bandwidth: float | None = None,
    singular_damping: float = 1e-3,
) -> WholeBodyController:
    """The whole-body tool-position tracking law of ``model`` (module docstring), built once.

    Parameters
    ----------
    model : Robot or WheeledRobot
        The robot: a wheeled base with its arm (pseudo-velocities ``nu``), or a robot whose
        every joint is driven (``nu = qd``; a planar or floating root is then a holonomic base).
    bandwidth : float
        ``w`` [rad/s] of the task error (default 10).
    damping_ratio : float
        ``zeta`` of the task error (default 1, critically damped).
    weights : array_like, shape (n_nu,), optional
        ``W``, positive: the cost of each pseudo-velocity's acceleration (default all 1).
    posture : array_like, optional
        The arm's posture ``q_arm_0`` (one entry per arm joint: the joints of ``nu`` past the
        wheels, or the robot's joints off a base chart); default the robot's ``q_home`` there.
    posture_bandwidth : float, optional
        ``w0`` [rad/s] of the posture (default ``bandwidth / 4``); it acts only in the task's
        null space.
    singular_damping : float
        ``lambda`` [m/s^2 per unit of nudot] of the damped pseudo-inverse (default 1e-3), >= 0.

    Returns
    -------
    WholeBodyController

    Raises
    ------
    ValueError
        A model of another type, a non-positive or non-finite gain, weights of the wrong size or
        not positive, a posture of the wrong size.

    Examples
    --------
    >>> import casadi_manip as cm
    >>> robot = cm.Robot.from_urdf("tests/data/robots/ur5_robot.urdf", root_joint="planar")
    >>> law = cm.whole_body_tracking(robot)
    >>> law.function.name(), law.function.name_in()
    ('whole_body', ['q', 'nu', 'x_ref', 'xd_ref', 'xdd_ref', 'F', 'p'])
    """
    robot, G_f, M_f, h_f, Br, arm_nu, arm_q = _view(model)
    w = as_positive(bandwidth, "bandwidth")
    zeta = as_positive(damping_ratio, "damping_ratio")
    w0 = w / 4 if posture_bandwidth is None else as_positive(posture_bandwidth, "posture_bandwidth")
    lam = as_float(singular_damping, "singular_damping", low=0.0)
    n, n_nu = robot.n_dof, Br.shape[0]
    W = np.ones(n_nu) if weights is None else as_vector(weights, n_nu, "weights")
    if np.any(W <= 0):
        raise ValueError(f"weights must be positive, got {W.tolist()}")
    q0 = robot.q_home[arm_q] if posture is None else as_vector(posture, len(arm_q), "posture")

    q, nu = ca.SX.sym("q", n), ca.SX.sym("nu", n_nu)
    x_ref, xd_ref, xdd_ref = (ca.SX.sym(s, 3) for s in ("x_ref", "xd_ref", "xdd_ref"))
    F, p = ca.SX.sym("F", robot.n_wrench), ca.SX.sym("p", robot.n_params)
    x = robot.functions["tool_transform"](q)[0:3, 3]
    G = G_f(q)
    qd = G @ nu
    J = ca.jacobian(x, q) @ G
    Jdot_nu = ca.jtimes(J @ nu, q, qd)
    a = xdd_ref + 2 * zeta * w * (xd_ref - J @ nu) + w * w * (x_ref - x)
    posture_acc = -2 * w0 * nu
    for k, (i_nu, i_q) in enumerate(zip(arm_nu, arm_q, strict=True)):
        posture_acc[i_nu] -= w0 * w0 * (q[i_q] - float(q0[k]))
    Winv = ca.diag(ca.DM(1.0 / W))
    JW = J @ Winv
    nudot = posture_acc + JW.T @ ca.solve(JW @ J.T + lam * lam * ca.SX.eye(3), a - Jdot_nu - J @ posture_acc)
    tau = ca.DM(np.linalg.pinv(Br)) @ (M_f(q, p) @ nudot + h_f(q, nu, F, p))
    function = ca.Function(
        "whole_body",
        [q, nu, x_ref, xd_ref, xdd_ref, F, p],
        [tau, x_ref - x],
        ["q", "nu", "x_ref", "xd_ref", "xdd_ref", "F", "p"],
        ["tau", "e"],
        {"cse": True},
    )
    return WholeBodyController(model, function, W, w, zeta, w0, lam, np.asarray(q0, dtype=float))
