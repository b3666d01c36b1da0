"""Reference derivations of the paper robot's dynamics, for the tests of the package's.

* :func:`rnea` -- recursive Newton-Euler for the paper's robot as a rigid-body chain
  (variant ``consistent``), world-frame recursion with the wheels as rail inertia.
* :func:`paper_energies` and :func:`lagrange_terms` -- the printed energies of
  Eqs. 12-31 hand-coded in numpy, and ``D, C qd, G`` from them: ``D`` exactly by
  polarization of the quadratic form ``T``, ``G`` and ``dD/dq`` by central differences.
* :func:`chain_energies` -- the rigid-body energies written on the DH chain (the first
  edition's construction), for the Lagrangian check of the recursive algorithms.

What is independent of what: :func:`rnea`, :func:`paper_energies` and
:func:`lagrange_terms` are plain numpy, with their own DH product; they share only the
values of Table 2 (:class:`casadi_manip.Parameters`) with the package.
:func:`chain_energies` is not independent of the package's kinematics: it takes the
frames from the package's ``chain_frames`` and ``angular_velocity`` and differentiates
them with CasADi's automatic differentiation (``casadi.jtimes``).  It is independent of
the package's dynamics only (the recursive algorithms and the Lagrangian of
:mod:`casadi_manip.model`), which is what it checks; the kinematics themselves are checked
against a numpy DH product in ``tests/paper/test_kinematics.py``.
"""

import casadi as ca
import numpy as np

import casadi_manip as cm
from casadi_manip.model.kinematics import angular_velocity
from casadi_manip.paper.description import chain_frames

P = cm.Parameters()


def _dh(a, alpha, d, theta):
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]]
    )


def rnea(q, qd, qdd, F=None, gravity=True):
    """``tau = D qdd + C qd + G + J^T F`` by Newton-Euler (consistent variant)."""
    F = np.zeros(6) if F is None else np.asarray(F, dtype=float)
    p = P
    links = [(0.0, np.pi / 2, p.d1), (p.a2, 0.0, 0.0), (p.a3, np.pi / 2, 0.0)]
    masses = [p.m1, p.m2, p.m3]
    I_w = [np.diag([0, 0, p.I_1z]), np.diag([0, p.I_2y, p.I_2z]), np.diag([0, p.I_3y, p.I_3z])]
    com_w = [np.array([0, 0, -p.d1 / 2]), np.array([-p.a2 / 2, 0, 0]), np.array([-p.a3 / 2, 0, 0])]
    g = np.array([0, 0, p.g if gravity else 0.0])
    T = np.eye(4)
    T[0, 3], T[2, 3] = p.r * q[0], p.l
    T0 = [np.eye(3)]  # rotations at q = 0, to place COMs and inertias (world-aligned there)
    frames = [T]
    for i, (a, al, d) in enumerate(links):
        frames.append(frames[-1] @ _dh(a, al, d, q[i + 1]))
        T0.append(T0[-1] @ _dh(a, al, d, 0.0)[:3, :3])
    # Forward recursion: omega, alpha, acceleration of each frame origin (gravity as base lift).
    w, al_, a_o = np.zeros(3), np.zeros(3), np.array([p.r * qdd[0], 0, 0]) + g
    out = []
    for i in range(3):
        z = frames[i][:3, 2]
        o_prev, o = frames[i][:3, 3], frames[i + 1][:3, 3]
        al_ = al_ + z * qdd[i + 1] + np.cross(w, z * qd[i + 1])
        w = w + z * qd[i + 1]
        r = o - o_prev
        a_o = a_o + np.cross(al_, r) + np.cross(w, np.cross(w, r))
        R = frames[i + 1][:3, :3]
        c = o + R @ (T0[i + 1].T @ com_w[i])
        a_c = a_o + np.cross(al_, c - o) + np.cross(w, np.cross(w, c - o))
        Rb = R @ T0[i + 1].T  # link frame aligned with the world at q = 0
        I = Rb @ I_w[i] @ Rb.T
        out.append((z, o_prev, o, c, masses[i] * a_c, I @ al_ + np.cross(w, I @ w)))
    # Backward recursion, moments about each joint's origin; F acts on the wrist centre.
    f, n = F[:3].copy(), F[3:].copy()
    o_next = frames[3][:3, 3]
    tau = np.zeros(4)
    for i in reversed(range(3)):
        z, o_prev, o, c, ma, Ia = out[i]
        n = n + np.cross(o_next - o_prev, f) + np.cross(c - o_prev, ma) + Ia
        f = f + ma
        o_next = o_prev
        tau[i + 1] = z @ n
    m_base = 4 * p.m_w + p.m_b
    tau[0] = p.r * (f[0] + m_base * p.r * qdd[0]) + 4 * p.I_wy * qdd[0]
    return tau


def paper_energies(q, qd, link3_a3=1.0):
    """Eqs. 12-31 as printed (``link3_a3=0.5``: the eq39 reading), plain numpy."""
    p = P
    _, t1, t2, t3 = q
    d0, d1, d2, d3 = qd
    vb = p.r * d0
    # Link 2 point of Eq. 23: ((a2/2) c2 c1 + r t0, (a2/2) c2 s1, d1 + a2 s2), differentiated by hand.
    v2 = np.array(
        [
            -p.a2 / 2 * np.sin(t2) * d2 * np.cos(t1) - p.a2 / 2 * np.cos(t2) * np.sin(t1) * d1 + vb,
            -p.a2 / 2 * np.sin(t2) * d2 * np.sin(t1) + p.a2 / 2 * np.cos(t2) * np.cos(t1) * d1,
            p.a2 * np.cos(t2) * d2,
        ]
    )
    a3 = link3_a3 * p.a3
    rho = p.a2 * np.cos(t2) + a3 * np.cos(t2 + t3)
    rho_d = -p.a2 * np.sin(t2) * d2 - a3 * np.sin(t2 + t3) * (d2 + d3)
    v3 = np.array(
        [
            rho_d * np.cos(t1) - rho * np.sin(t1) * d1 + vb,
            rho_d * np.sin(t1) + rho * np.cos(t1) * d1,
            p.a2 * np.cos(t2) * d2 + a3 * np.cos(t2 + t3) * (d2 + d3),
        ]
    )
    T = 4 * (0.5 * p.m_w * vb**2 + 0.5 * p.I_wy * d0**2) + 0.5 * p.m_b * vb**2
    T += 0.5 * p.m1 * vb**2 + 0.5 * p.I_1z * d1**2
    T += 0.5 * p.m2 * v2 @ v2 + 0.5 * (p.I_2y * d2**2 + p.I_2z * d1**2)
    T += 0.5 * p.m3 * v3 @ v3 + 0.5 * (p.I_3y * (d2 + d3) ** 2 + p.I_3z * d1**2)
    U = p.g * (
        (4 * p.m_w + p.m_b) * p.l / 2
        + p.m1 * (p.l + p.d1 / 2)
        + p.m2 * (p.l + p.d1 + p.a2 / 2 * np.sin(t2))
        + p.m3 * (p.l + p.d1 + p.a2 * np.sin(t2) + p.a3 / 2 * np.sin(t2 + t3))
    )
    return T, U


def lagrange_terms(energies, q, qd, h=1e-5):
    """``D, C qd, G`` of the Lagrangian of ``energies(q, qd) -> (T, U)``, numerically."""
    n = len(q)
    E = np.eye(n)

    def D_of(qq):
        def T(v):
            return energies(qq, v)[0]

        D = np.empty((n, n))
        for i in range(n):
            for j in range(n):
                D[i, j] = T(E[i] + E[j]) - T(E[i]) - T(E[j]) if i != j else 2 * T(E[i])
        return D

    D = D_of(q)
    dD = np.array([(D_of(q + h * E[k]) - D_of(q - h * E[k])) / (2 * h) for k in range(n)])  # dD[k] = dD/dq_k
    G = np.array(
        [(energies(q + h * E[k], qd)[1] - energies(q - h * E[k], qd)[1]) / (2 * h) for k in range(n)]
    )
    # (C qd)_k = sum_ij (dD_kj/dq_i - 1/2 dD_ij/dq_k) qd_i qd_j
    Cqd = np.array([qd @ (dD[:, k, :] - 0.5 * dD[k]) @ qd for k in range(n)])
    return D, Cqd, G


def chain_energies(desc, q, qd):
    """Kinetic and potential energy of the description's wheels, chassis and links.

    Each dynamic link contributes ``1/2 m v^T v + 1/2 w_b^T I w_b`` with ``v`` the
    velocity of its centre of mass and ``w_b = R^T omega`` its angular velocity in
    its own DH frame, both by automatic differentiation of the DH chain.
    """
    rail, g = desc.rail, desc.gravity
    v_base = rail.wheel_radius * qd[0]
    T = 0.5 * rail.mass * v_base**2 + 0.5 * rail.armature * qd[0] ** 2
    U = rail.mass * g * rail.com_height
    frames = chain_frames(desc, q)
    for i, link in enumerate(desc.bodies):
        R, p = frames[i + 1][0:3, 0:3], frames[i + 1][0:3, 3]
        com = p + R @ ca.DM(link.com)
        v = ca.jtimes(com, q, qd)
        w_b = R.T @ angular_velocity(R, q, qd)
        T += 0.5 * link.mass * ca.dot(v, v) + 0.5 * w_b.T @ ca.DM(link.inertia) @ w_b
        U += link.mass * g * com[2]
    return T, U
