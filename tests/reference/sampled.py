"""The reference of the sampled-data rollout (``ClosedLoop.rollout(sampling="zoh")``): the same
digital controller, with the plant integrated between the samples by cvodes instead of a
Runge-Kutta step.

At each sample ``t_k = k h`` the controller runs once on ``X_k`` (its signals read just inside
``[t_k, t_k + h]``, as the rollout reads them); its torque is held while cvodes integrates the
plant over ``[t_k, t_k + h]`` under the wrench ``F(t)``; the controller state advances by
``h zdot_k``.  What differs from the rollout is then the integration of the plant alone.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from casadi_manip.simulate.closed_loop import ClosedLoop, closed_loop_rhs, read_inside


def sampled_data_cvodes(
    loop: ClosedLoop, X0: np.ndarray, n_steps: int, h: float, rtol: float = 1e-12, atol: float = 1e-12
) -> np.ndarray:
    """The states ``(n_x, n_steps)`` after each sample of the sampled-data loop of ``loop``
    from ``X0`` at ``t = 0``, the plant integrated by cvodes at ``rtol``, ``atol``, with the
    nominal parameters."""
    plant, ns, n = loop.plant, loop.plant.n_state, loop.plant.n_dof
    t, X = ca.SX.sym("t"), ca.SX.sym("X", loop.n_x)
    tr = read_inside(t, t, t + h)
    Xdot, tau, _, _ = closed_loop_rhs(
        plant,
        loop.controller,
        tr,
        X,
        loop.p_plant,
        loop.p_controller,
        loop.reference.function(tr),
        loop.wrench.function(tr),
        loop.controller_wrench.function(tr),
    )
    sample = ca.Function("sample", [t, X], [tau, Xdot[ns:]])
    # The plant over [t0, t1] in the normalized time s in [0, 1], the torque held: P = (t0, t1, tau).
    s, x, P = ca.SX.sym("s"), ca.SX.sym("x", ns), ca.SX.sym("P", 2 + n)
    span = P[1] - P[0]
    F = loop.wrench.function(read_inside(P[0] + span * s, P[0], P[1]))
    xdot = ca.SX.zeros(ns)
    xdot[0::2], xdot[1::2] = (
        x[1::2],
        plant.functions["forward_dynamics"](x[0::2], x[1::2], P[2:], F, loop.p_plant),
    )
    cvodes = ca.integrator(
        "sampled_plant",
        "cvodes",
        {"t": s, "x": x, "p": P, "ode": span * xdot},
        0.0,
        1.0,
        {"abstol": atol, "reltol": rtol, "max_num_steps": 100000},
    )
    states, Xk = [], np.asarray(X0, dtype=float)
    for k in range(n_steps):
        tau_k, zdot_k = (np.array(v).ravel() for v in sample(k * h, Xk))
        x_next = np.array(cvodes(x0=Xk[:ns], p=np.concatenate([[k * h, (k + 1) * h], tau_k]))["xf"]).ravel()
        Xk = np.concatenate([x_next, Xk[ns:] + h * zdot_k])
        states.append(Xk)
    return np.array(states).T


def max_joint_error(X: np.ndarray, ref: np.ndarray, n_state: int) -> float:
    """Largest difference of the joint positions (the even rows of the plant state) [rad or m]."""
    return float(np.abs(np.asarray(X)[0:n_state:2] - np.asarray(ref)[0:n_state:2]).max())
