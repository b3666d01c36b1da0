"""Recursive rigid-body algorithms on CasADi SX: kinematics, RNEA, CRBA, energies.

Spatial algebra after Featherstone, written with 3-vectors so that CasADi folds the
constant structure (joint axes along coordinate axes, zero inertia entries) away.
A motion vector is ``(w, v)`` (angular, linear), a force ``(n, f)`` (moment about
the frame origin, force), both in the body's joint frame (:func:`rnea` propagates the
classical linear acceleration of the origin instead of the spatial one: fewer
operations for the same forces).  The inertial parameters
``p`` are SX symbols (or numbers), 10 per body in Pinocchio's order, so every
expression is linear in them.

The functions take the tree as a sequence of :class:`~casadi_manip.model.tree.Joint`
and the joint coordinates as SX columns; a joint moves ``scale * q`` and adds
``armature * qdd`` to its torque.  ``armature=`` (one entry per joint: numbers or SX
symbols, such as the rotor inertias of a robot's joint model in ``p``) replaces the joints'
own ``Joint.armature``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, TypeAlias

import casadi as ca
import numpy as np

from .tree import N_BODY_PARAMETERS, Joint, snap

#: A CasADi expression of these algorithms: SX where it depends on the symbols, DM where it is a
#: constant (a fixed placement, numeric parameters).
Expr: TypeAlias = "ca.SX | ca.DM"

__all__ = [
    "aba",
    "body_inertia",
    "crba",
    "forward_kinematics",
    "kinetic_potential_energy",
    "link_placements",
    "rnea",
    "tool_load",
]


def _rotation_about(axis: np.ndarray, angle) -> ca.SX:
    """Rodrigues' rotation by ``angle`` about a constant unit ``axis`` (exact zeros kept)."""
    c, s = ca.cos(angle), ca.sin(angle)
    x, y, z = (float(a) for a in axis)
    K = ca.DM([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return ca.DM.eye(3) + s * K + (1 - c) * (K @ K)


def _snap(M: np.ndarray) -> ca.DM:
    """A constant matrix with round-off zeros made exact zeros (:func:`~.tree.snap`), as a DM."""
    return ca.DM(snap(M))


def link_placements(joints: Sequence[Joint], q: ca.SX) -> list[tuple[Expr, Expr]]:
    """``(R_i, r_i)`` of each joint frame in its parent's: ``R_i`` the rotation (parent
    axes of the child's), ``r_i`` the child origin in the parent's frame."""
    out: list[tuple[Expr, Expr]] = []
    for i, j in enumerate(joints):
        R0, p0 = _snap(j.origin[:3, :3]), _snap(j.origin[:3, 3])
        R: Expr
        r: Expr
        if j.kind == "revolute":
            R = R0 @ _rotation_about(j.axis, j.scale * q[i])
            r = p0
        else:
            R = R0
            r = p0 + R0 @ (_snap(j.axis) * (j.scale * q[i]))
        out.append((R, r))
    return out


def forward_kinematics(joints: Sequence[Joint], q: ca.SX, base: np.ndarray) -> list[ca.SX]:
    """World transform (4x4 SX) of each joint frame."""
    base_T = _snap(np.asarray(base, dtype=float))
    frames: list[ca.SX] = []
    for (R, r), j in zip(link_placements(joints, q), joints, strict=False):
        T = ca.SX.eye(4)
        T[0:3, 0:3], T[0:3, 3] = R, r
        frames.append((base_T if j.parent < 0 else frames[j.parent]) @ T)
    return frames


def body_inertia(p: ca.SX, i: int) -> tuple[ca.SX, ca.SX, ca.SX]:
    """``(m, h, I)`` of body ``i``: mass, first moment ``m c`` and the rotational inertia
    about the joint-frame origin, from the 10 parameters at ``p[10 i : 10 i + 10]``."""
    k = N_BODY_PARAMETERS * i
    m, h = p[k], p[k + 1 : k + 4]
    Ixx, Ixy, Iyy, Ixz, Iyz, Izz = (p[k + 4 + j] for j in range(6))
    I = ca.vertcat(ca.horzcat(Ixx, Ixy, Ixz), ca.horzcat(Ixy, Iyy, Iyz), ca.horzcat(Ixz, Iyz, Izz))
    return m, h, I


def _apply_inertia(m, h, I, w, v):
    """Spatial inertia times the motion ``(w, v)``: the momentum ``(n, f)``."""
    return I @ w + ca.cross(h, v), m * v - ca.cross(h, w)


def _motion_subspace(j: Joint) -> tuple[ca.DM, ca.DM]:
    a = _snap(j.axis) * j.scale
    zero = ca.DM.zeros(3)
    return (a, zero) if j.kind == "revolute" else (zero, a)


def _armatures(joints: Sequence[Joint], armature) -> list:
    """The armature of each joint: ``armature`` (one number or SX per joint) when given,
    else each ``Joint.armature``."""
    return [j.armature for j in joints] if armature is None else list(armature)


def _loads(load) -> list[tuple]:
    """The loads of :func:`rnea` and :func:`aba` as a list of ``(i, n, f)``: ``load`` one
    such tuple, ``None`` or a list of them (its ``None`` entries, tools on the base, dropped)."""
    if load is None:
        return []
    if isinstance(load, tuple):
        return [load]
    return [item for item in load if item is not None]


def rnea(
    joints: Sequence[Joint],
    q: ca.SX,
    qd,
    qdd,
    p: ca.SX,
    gravity: np.ndarray,
    base: np.ndarray,
    load=None,
    *,
    armature=None,
) -> ca.SX:
    """Inverse dynamics ``tau = D(q) qdd + C(q, qd) qd + G(q)`` by the recursive
    Newton-Euler algorithm; ``qd = None`` or ``qdd = None`` stand for zeros, and a
    ``gravity`` of zeros drops ``G``.  The armature adds ``armature * qdd`` (``armature``:
    one per joint, replacing ``Joint.armature``; see the module docstring).

    ``load = (i, n, f)``: a wrench the motors bear at body ``i`` (moment ``n`` about its
    origin and force ``f``, in its frame), which adds ``J_i^T (n, f)`` without forming the
    Jacobian (:func:`tool_load`); a list of such loads (one per tool, ``None`` entries
    skipped) adds each.

    The forward pass propagates the angular velocity ``w``, the angular acceleration
    ``dw`` and the classical (not the spatial) linear acceleration ``a`` of each joint
    frame's origin, in the body's frame, as in Luh, Walker and Paul's formulation:

        a = E (a_p + dw_p x r + w_p x (w_p x r))  [+ 2 w x (S qd) + S qdd for a prismatic joint]

    so that the linear velocity of the origin is never needed, and the net force and
    moment about the origin of a body of mass ``m``, first moment ``h`` and inertia ``I``
    about its origin are ``f = m a + dw x h + w x (w x h)``, ``n = I dw + w x (I w) +
    h x a``.  This is the same spatial force as Featherstone's ``I a_s + v x* I v`` (with
    the spatial acceleration ``a_s = a - w x v``) in about 15 % fewer operations.  The
    base accelerates upwards at ``-g``: gravity through the recursion."""
    n = len(joints)
    loads = _loads(load)
    rotor = _armatures(joints, armature)
    placements = link_placements(joints, q)
    g_base = np.asarray(base, dtype=float)[:3, :3].T @ np.asarray(gravity, dtype=float)
    zero = ca.DM.zeros(3)
    # Each joint's entries are set before they are read (a parent comes before its children).
    w: list[Any] = [None] * n
    dw: list[Any] = [None] * n
    a: list[Any] = [None] * n
    fn: list[Any] = [None] * n
    ff: list[Any] = [None] * n
    for i, j in enumerate(joints):
        R, r = placements[i]
        E = R.T
        pw, pdw, pa = (
            (zero, zero, _snap(-g_base)) if j.parent < 0 else (w[j.parent], dw[j.parent], a[j.parent])
        )
        Sw, Sv = _motion_subspace(j)
        wi, dwi = E @ pw, E @ pdw
        ai = E @ (pa + ca.cross(pdw, r) + ca.cross(pw, ca.cross(pw, r)))
        if qd is not None:
            wj = Sw * qd[i]
            dwi = dwi + ca.cross(wi, wj)
            if j.kind != "revolute":  # the Coriolis term of a sliding origin
                ai = ai + 2 * ca.cross(wi, Sv * qd[i])
            wi = wi + wj
        if qdd is not None:
            dwi, ai = dwi + Sw * qdd[i], ai + Sv * qdd[i]
        m, h, I = body_inertia(p, i)
        f_i = m * ai + ca.cross(dwi, h)
        n_i = I @ dwi + ca.cross(h, ai)
        if qd is not None:
            f_i = f_i + ca.cross(wi, ca.cross(wi, h))
            n_i = n_i + ca.cross(wi, I @ wi)
        for k, n_k, f_k in loads:
            if k == i:
                n_i, f_i = n_i + n_k, f_i + f_k
        w[i], dw[i], a[i], fn[i], ff[i] = wi, dwi, ai, n_i, f_i
    tau: list[Any] = [None] * n
    for i in reversed(range(n)):
        j = joints[i]
        Sw, Sv = _motion_subspace(j)
        tau[i] = ca.dot(Sw, fn[i]) + ca.dot(Sv, ff[i])
        if qdd is not None and (isinstance(rotor[i], ca.SX) or rotor[i]):
            tau[i] = tau[i] + rotor[i] * qdd[i]
        if j.parent >= 0:
            R, r = placements[i]
            f_p = R @ ff[i]
            fn[j.parent] = fn[j.parent] + R @ fn[i] + ca.cross(r, f_p)
            ff[j.parent] = ff[j.parent] + f_p
    return ca.vertcat(*tau)


def _motion_in_child(R: Expr, r: Expr, m: Expr) -> ca.SX:
    """``X m``: a motion ``m = (w, v)`` of the parent's frame in the child's, ``(E w, E (v - r x w))``
    with ``E = R^T`` (the 6x6 Plucker transform, applied with 3-vectors)."""
    E = R.T
    return ca.vertcat(E @ m[0:3], E @ (m[3:6] - ca.cross(r, m[0:3])))


def _force_in_parent(R: Expr, r: Expr, f: ca.SX) -> ca.SX:
    """``X^T f``: a force ``f = (n, f)`` of the child's frame in the parent's, ``(R n + r x R f, R f)``."""
    Rf = R @ f[3:6]
    return ca.vertcat(R @ f[0:3] + ca.cross(r, Rf), Rf)


def _symmetric(M: ca.SX) -> ca.SX:
    """``M`` with its lower triangle the mirror of its upper one: for a matrix symmetric by
    construction, whose two triangles CasADi would compute as different expressions."""
    n = M.shape[0]
    out = ca.SX(n, n)
    for i in range(n):
        for k in range(i, n):
            out[i, k] = out[k, i] = M[i, k]
    return out


def _articulated_to_parent(R: Expr, r: Expr, M: ca.SX) -> ca.SX:
    """``X^T M X``: a symmetric 6x6 inertia ``M = [[A, B], [B^T, C]]`` of the child's frame in the
    parent's, rotated by ``R`` block by block, then shifted by ``r``: ``C' = R C R^T``, ``B' = R B
    R^T + [r]x C'``, ``A' = R A R^T + [r]x (R B R^T)^T - (R B R^T) [r]x - [r]x C' [r]x`` (each
    symmetric block computed once)."""
    A, B, C = (M[0:3, 0:3], M[0:3, 3:6], M[3:6, 3:6])
    A, B, C = _symmetric(R @ A @ R.T), R @ B @ R.T, _symmetric(R @ C @ R.T)
    rx = ca.skew(r)
    rC = rx @ C
    out = ca.SX(6, 6)
    out[0:3, 0:3] = _symmetric(A + rx @ B.T - B @ rx - rC @ rx)
    out[0:3, 3:6] = B + rC
    out[3:6, 0:3] = (B + rC).T
    out[3:6, 3:6] = C
    return out


def _inertia_to_parent(m, h, I, R, r):
    """A body's ``(m, h, I)`` (mass, first moment, rotational inertia about the origin) in
    its parent's frame: ``h' = R h + m r``, ``I' = R I R^T - [r]x[R h]x - [R h]x[r]x -
    m [r]x^2``.  Kept in this compact form, the composite inertias stay exact sums of
    rigid-body terms, which CasADi folds better than a dense 6x6 product."""
    Rh = R @ h
    rx, Rhx = ca.skew(r), ca.skew(Rh)
    return m, Rh + m * r, R @ I @ R.T - rx @ Rhx - Rhx @ rx - m * (rx @ rx)


def crba(joints: Sequence[Joint], q: ca.SX, p: ca.SX, *, armature=None) -> ca.SX:
    """The joint-space inertia matrix ``D(q)`` by the composite-rigid-body algorithm
    (armature on the diagonal; ``armature`` as in :func:`rnea`), with the composite
    inertias in compact form ``(m, h, I)`` (as Pinocchio keeps them)."""
    n = len(joints)
    rotor = _armatures(joints, armature)
    placements = link_placements(joints, q)
    comp = [list(body_inertia(p, i)) for i in range(n)]
    D = ca.SX.zeros(n, n)
    for i in reversed(range(n)):
        j = joints[i]
        m, h, I = comp[i]
        if j.parent >= 0:
            pm, ph, pI = _inertia_to_parent(m, h, I, *placements[i])
            comp[j.parent][0] = comp[j.parent][0] + pm
            comp[j.parent][1] = comp[j.parent][1] + ph
            comp[j.parent][2] = comp[j.parent][2] + pI
        Sw, Sv = _motion_subspace(j)
        fn, ff = _apply_inertia(m, h, I, Sw, Sv)  # the force of a unit motion of joint i
        D[i, i] = ca.dot(Sw, fn) + ca.dot(Sv, ff) + rotor[i]
        k = i
        while joints[k].parent >= 0:
            R, r = placements[k]
            ff = R @ ff
            fn = R @ fn + ca.cross(r, ff)
            k = joints[k].parent
            Sw, Sv = _motion_subspace(joints[k])
            D[i, k] = D[k, i] = ca.dot(Sw, fn) + ca.dot(Sv, ff)
    return D


def _spatial_inertia(p: ca.SX, i: int) -> ca.SX:
    """The 6x6 spatial inertia of body ``i`` (motion ``(w, v)``, force ``(n, f)``)."""
    m, h, I = body_inertia(p, i)
    M = ca.SX.zeros(6, 6)
    hx = ca.skew(h)
    M[0:3, 0:3], M[0:3, 3:6], M[3:6, 0:3], M[3:6, 3:6] = I, hx, -hx, m * ca.SX.eye(3)
    return M


def _cross_motion(v: ca.SX, m: ca.SX) -> ca.SX:
    """``v x m`` of two motion vectors."""
    w, u = v[0:3], v[3:6]
    return ca.vertcat(ca.cross(w, m[0:3]), ca.cross(w, m[3:6]) + ca.cross(u, m[0:3]))


def _velocity_product_force(inertia, v: ca.SX) -> ca.SX:
    """``v x* (I v)`` of a body's ``inertia = (m, h, I)`` (about its origin) and the motion
    ``v = (w, u)``, without the 6x6 product: ``(w x (I w) + h x (w x u), w x (m u - h x w))``
    (``u x (m u) = 0``, and the Jacobi identity turns ``w x (h x u) - u x (h x w)`` into
    ``h x (w x u)``)."""
    m, h, I = inertia
    w, u = v[0:3], v[3:6]
    return ca.vertcat(ca.cross(w, I @ w) + ca.cross(h, ca.cross(w, u)), ca.cross(w, m * u - ca.cross(h, w)))


def aba(
    joints: Sequence[Joint],
    q: ca.SX,
    qd: ca.SX,
    tau: ca.SX,
    p: ca.SX,
    gravity: np.ndarray,
    base: np.ndarray,
    load=None,
    *,
    armature=None,
) -> ca.SX:
    """Forward dynamics ``qdd = D^-1 (tau - C qd - G)`` by the articulated-body algorithm
    (Featherstone): three recursions, ``O(n)`` operations, no mass matrix and no
    factorization.  The armature adds to each joint's articulated inertia; ``load`` and
    ``armature`` as in :func:`rnea` (``load``: a wrench the motors bear, ``- J^T F`` on the
    right-hand side).

    The transforms act on 3-vectors and 3x3 blocks, and the articulated inertias are kept
    symmetric (one expression per pair of entries), as Pinocchio does."""
    n = len(joints)
    loads = _loads(load)
    rotor = _armatures(joints, armature)
    placements = link_placements(joints, q)
    S = [ca.vertcat(*_motion_subspace(j)) for j in joints]
    g_base = np.asarray(base, dtype=float)[:3, :3].T @ np.asarray(gravity, dtype=float)
    # Each joint's entries are set before they are read (a parent comes before its children).
    v: list[Any] = [None] * n
    c: list[Any] = [None] * n
    IA: list[Any] = [None] * n
    pA: list[Any] = [None] * n
    for i, j in enumerate(joints):
        vj = S[i] * qd[i]
        v[i] = vj if j.parent < 0 else _motion_in_child(*placements[i], v[j.parent]) + vj
        c[i] = _cross_motion(v[i], vj)
        IA[i] = _spatial_inertia(p, i)
        pA[i] = _velocity_product_force(body_inertia(p, i), v[i])
        for k, n_k, f_k in loads:
            if k == i:
                pA[i] = pA[i] + ca.vertcat(n_k, f_k)
    U: list[Any] = [None] * n
    d_inv: list[Any] = [None] * n
    u: list[Any] = [None] * n
    for i in reversed(range(n)):
        j = joints[i]
        U[i] = IA[i] @ S[i]
        d_inv[i] = 1 / (ca.dot(S[i], U[i]) + rotor[i])
        u[i] = tau[i] - ca.dot(S[i], pA[i])
        if j.parent >= 0:
            # U/d once per joint: CasADi writes x * (1/d) as x / d, one division per use.
            Ud = U[i] * d_inv[i]
            Ia = _symmetric(IA[i] - Ud @ U[i].T)
            pa = pA[i] + Ia @ c[i] + Ud * u[i]
            IA[j.parent] = IA[j.parent] + _articulated_to_parent(*placements[i], Ia)
            pA[j.parent] = pA[j.parent] + _force_in_parent(*placements[i], pa)
    # The base accelerates upwards at -g: gravity through the recursion.
    a_base = ca.DM(np.r_[0.0, 0.0, 0.0, -g_base])
    a: list[Any] = [None] * n
    qdd: list[Any] = [None] * n
    for i, j in enumerate(joints):
        a_in = _motion_in_child(*placements[i], a_base if j.parent < 0 else a[j.parent]) + c[i]
        qdd[i] = d_inv[i] * (u[i] - ca.dot(U[i], a_in))
        a[i] = a_in + S[i] * qdd[i]
    return ca.vertcat(*qdd)


def tool_load(frames: list[ca.SX], joint: int, placement: np.ndarray, F: ca.SX):
    """The wrench ``F = (f, m)`` (world axes, at the tool origin; the load the motors bear)
    as ``(joint, n, f)`` in the frame of the body that carries the tool, for :func:`rnea`
    and :func:`aba`; ``None`` for a tool on the base, which no joint feels."""
    if joint < 0:
        return None
    R = frames[joint][0:3, 0:3]
    f_body, m_body = R.T @ F[0:3], R.T @ F[3:6]
    c = _snap(np.asarray(placement, dtype=float)[:3, 3])
    return joint, m_body + ca.cross(c, f_body), f_body


def kinetic_potential_energy(
    joints: Sequence[Joint],
    q: ca.SX,
    qd: ca.SX,
    p: ca.SX,
    gravity: np.ndarray,
    base: np.ndarray,
    *,
    armature=None,
) -> tuple[ca.SX, ca.SX]:
    """``(T, U)``: kinetic energy ``1/2 sum v_i^T I_i v_i + 1/2 armature qd^2`` and
    potential energy ``-sum g^T (m_i p_i + R_i h_i)`` (world positions, by forward
    kinematics).  The independent, Lagrangian route to the same dynamics; ``armature``
    as in :func:`rnea`."""
    frames = forward_kinematics(joints, q, base)
    rotor = _armatures(joints, armature)
    g = ca.DM(np.asarray(gravity, dtype=float))
    T: Any = 0  # an SX from the first joint on
    U: Any = 0
    for i in range(len(joints)):
        R, pos = frames[i][0:3, 0:3], frames[i][0:3, 3]
        # Body velocity in its own frame: v = R^T d(pos)/dt, w from R^T dR/dt.
        Rdot = ca.reshape(ca.jtimes(ca.vec(R), q, qd), 3, 3)
        W = R.T @ Rdot
        w = ca.vertcat(W[2, 1], W[0, 2], W[1, 0])
        v = R.T @ ca.jtimes(pos, q, qd)
        m, h, I = body_inertia(p, i)
        n_i, f_i = _apply_inertia(m, h, I, w, v)
        T = T + 0.5 * (ca.dot(w, n_i) + ca.dot(v, f_i)) + 0.5 * rotor[i] * qd[i] ** 2
        U = U - ca.dot(g, m * pos + R @ h)
    return T, U
