"""Lean equations of motion of a rigid-body chain: Newton-Euler projected on the joints.

For each body with mass ``m``, centre of mass ``c(q)``, rotation ``R(q)`` and body
inertia ``I``, with ``Jv = dc/dq`` and ``Jw = d omega/d qd`` (automatic
differentiation of the DH chain) and world inertia ``I_w = R I R^T``:

    D    = sum  m Jv^T Jv + Jw^T I_w Jw
    C qd = sum  Jv^T m (Jv' qd) + Jw^T (I_w (Jw' qd) + omega x I_w omega)
    G    = sum  Jv^T m g e_z

(Kane's method).  It is the Lagrangian of :func:`~casadi_manip.model.variants.chain_energies`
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

__all__ = ["n_bodies", "projected_equations", "projected_terms"]


def n_bodies(desc: RobotDescription) -> int:
    """Bodies with inertial data: the rail (wheels and chassis) and each dynamic link."""
    return 1 + desc.n_dynamic_links


def projected_terms(desc: RobotDescription, q: ca.SX, qd: ca.SX, mass_scale=None, inertia_scale=None):
    """``(D, C qd, G, J)`` of ``desc`` by the projected Newton-Euler equations.

    ``mass_scale`` and ``inertia_scale`` (length :func:`n_bodies`, numbers or SX;
    default ones) multiply each body's mass and inertia: index 0 is the rail (wheel
    and chassis masses, wheel inertia), index ``i`` link ``i``.  The dynamics are
    linear in them, which is what a model-uncertainty study needs.
    """
    n = q.numel()
    nb = n_bodies(desc)
    ms = ca.DM.ones(nb) if mass_scale is None else mass_scale
    js = ca.DM.ones(nb) if inertia_scale is None else inertia_scale
    b = desc.base
    frames = chain_frames(desc, q)
    ez = ca.DM([0.0, 0.0, 1.0])
    # The rail: wheels and chassis translate with x = r q0; each wheel spins at qd0.
    m_rail = b.n_wheels * b.wheel_mass + b.chassis_mass
    D = ca.SX.zeros(n, n)
    D[0, 0] = ms[0] * m_rail * b.wheel_radius**2 + js[0] * b.n_wheels * b.wheel_inertia
    Cqd = ca.SX.zeros(n)
    G = ca.SX.zeros(n)
    omega = ca.SX.zeros(3)
    for i in range(desc.n_dynamic_links):
        link = desc.arm[i]
        omega = omega + frames[i][0:3, 2] * qd[i + 1]  # revolute joint i+1 turns about z of frame i
        R, p = frames[i + 1][0:3, 0:3], frames[i + 1][0:3, 3]
        com = p + R @ ca.DM(link.com)
        mass = ms[i + 1] * link.mass
        Jv = ca.jacobian(com, q)
        Jw = ca.jacobian(omega, qd)
        Iw = js[i + 1] * (R @ ca.DM(link.inertia) @ R.T)
        a_bias = ca.jtimes(Jv @ qd, q, qd)
        alpha_bias = ca.jtimes(omega, q, qd)
        D += mass * Jv.T @ Jv + Jw.T @ Iw @ Jw
        Cqd += Jv.T @ (mass * a_bias) + Jw.T @ (Iw @ alpha_bias + ca.cross(omega, Iw @ omega))
        G += Jv.T @ (mass * desc.gravity * ez)
    wrist = frames[desc.n_dynamic_links]
    J = ca.vertcat(ca.jacobian(wrist[0:3, 3], q), ca.jacobian(omega, qd))
    return D, Cqd, G, J


def projected_equations(desc: RobotDescription, q: ca.SX, qd: ca.SX) -> EquationsOfMotion:
    """The equations of motion of ``desc`` from :func:`projected_terms` (nominal inertia)."""
    D, Cqd, G, J = projected_terms(desc, q, qd)
    T, U = chain_energies(desc, q, qd)
    return assemble(q, qd, T, U, D, Cqd, G, J)
