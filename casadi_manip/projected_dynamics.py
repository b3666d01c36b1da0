"""Lean equations of motion of a rigid-body chain: Newton-Euler projected on the joints.

For each body with mass ``m``, centre of mass ``c(q)``, rotation ``R(q)`` and body
inertia ``I``, with ``Jv = dc/dq`` and ``Jw = d omega/d qd`` (automatic
differentiation of the DH chain) and world inertia ``I_w = R I R^T``:

    D    = sum  m Jv^T Jv + Jw^T I_w Jw
    C qd = sum  Jv^T m (Jv' qd) + Jw^T (I_w (Jw' qd) + omega x I_w omega)
    G    = sum  Jv^T m g e_z

(Kane's method).  It is the Lagrangian of :func:`~casadi_manip.variants.chain_energies`
written so that no second derivative of the kinetic energy is formed: the generated
forward dynamics needs a fraction of the operations (tests check the two agree to
1e-12, and against an independent Newton-Euler recursion).
"""

from __future__ import annotations

import casadi as ca

from .description import RobotDescription
from .kinematics import chain_frames
from .lagrangian import EquationsOfMotion, assemble
from .variants import chain_energies

__all__ = ["projected_equations"]


def projected_equations(desc: RobotDescription, q: ca.SX, qd: ca.SX) -> EquationsOfMotion:
    """``D, C qd, G, J`` of ``desc`` by the projected Newton-Euler equations."""
    n = q.numel()
    b = desc.base
    frames = chain_frames(desc, q)
    ez = ca.DM([0.0, 0.0, 1.0])
    # The rail: wheels and chassis translate with x = r q0; each wheel spins at qd0.
    m_rail = b.n_wheels * b.wheel_mass + b.chassis_mass
    D = ca.SX.zeros(n, n)
    D[0, 0] = m_rail * b.wheel_radius**2 + b.n_wheels * b.wheel_inertia
    Cqd = ca.SX.zeros(n)
    G = ca.SX.zeros(n)
    omega = ca.SX.zeros(3)
    for i in range(desc.n_dynamic_links):
        link = desc.arm[i]
        omega = omega + frames[i][0:3, 2] * qd[i + 1]  # revolute joint i+1 turns about z of frame i
        R, p = frames[i + 1][0:3, 0:3], frames[i + 1][0:3, 3]
        com = p + R @ ca.DM(link.com)
        Jv = ca.jacobian(com, q)
        Jw = ca.jacobian(omega, qd)
        Iw = R @ ca.DM(link.inertia) @ R.T
        a_bias = ca.jtimes(Jv @ qd, q, qd)
        alpha_bias = ca.jtimes(omega, q, qd)
        D += link.mass * Jv.T @ Jv + Jw.T @ Iw @ Jw
        Cqd += Jv.T @ (link.mass * a_bias) + Jw.T @ (Iw @ alpha_bias + ca.cross(omega, Iw @ omega))
        G += Jv.T @ (link.mass * desc.gravity * ez)
    wrist = frames[desc.n_dynamic_links]
    J = ca.vertcat(ca.jacobian(wrist[0:3, 3], q), ca.jacobian(omega, qd))
    T, U = chain_energies(desc, q, qd)
    return assemble(q, qd, T, U, D, Cqd, G, J)
