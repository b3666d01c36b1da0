"""Kinematics as CasADi SX expressions: the standard DH transform, Z-Y-X angles and poses,
angular velocities and geometric Jacobians.

Standard DH ``A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)`` (docs/conventions.md).
Jacobians come from automatic differentiation of these expressions, never from hand-typed
formulas.
"""

from __future__ import annotations

import casadi as ca

from .tree import cos_sin

__all__ = [
    "angular_velocity",
    "dh_matrix",
    "geometric_jacobian",
    "pose_from_transform",
    "zyx_angles",
]


def dh_matrix(a: float, alpha: float, d: float, theta: ca.SX) -> ca.SX:
    """Standard DH transform ``Rz(theta) Tz(d) Tx(a) Rx(alpha)`` as a 4x4 SX."""
    ct, st = ca.cos(theta), ca.sin(theta)
    cal, sal = cos_sin(float(alpha))  # cos(pi/2) is 6e-17: snapped so that zeros stay structural
    return ca.vertcat(
        ca.horzcat(ct, -st * cal, st * sal, a * ct),
        ca.horzcat(st, ct * cal, -ct * sal, a * st),
        ca.horzcat(0, sal, cal, d),
        ca.horzcat(0, 0, 0, 1),
    )


def zyx_angles(R: ca.SX) -> ca.SX:
    """Z-Y-X angles ``(psi, theta, phi)`` with ``R = Rz(phi) Ry(theta) Rx(psi)``.

    The standard two-argument form (Eqs. 4-6 as they should read):
    ``psi = atan2(R32, R33)``, ``theta = atan2(-R31, hypot(R11, R21))``,
    ``phi = atan2(R21, R11)``; ``theta`` lies in ``[-pi/2, pi/2]``.
    """
    psi = ca.atan2(R[2, 1], R[2, 2])
    theta = ca.atan2(-R[2, 0], ca.sqrt(R[0, 0] ** 2 + R[1, 0] ** 2))
    phi = ca.atan2(R[1, 0], R[0, 0])
    return ca.vertcat(psi, theta, phi)


def pose_from_transform(T: ca.SX) -> ca.SX:
    """``(x, y, z, psi, theta, phi)`` of a homogeneous transform (docs/conventions.md)."""
    return ca.vertcat(T[0:3, 3], zyx_angles(T[0:3, 0:3]))


def angular_velocity(R: ca.SX, q: ca.SX, qd: ca.SX) -> ca.SX:
    """World-frame angular velocity ``omega`` with ``skew(omega) = dR/dt R^T``."""
    Rdot = ca.reshape(ca.jtimes(ca.vec(R), q, qd), 3, 3)
    W = Rdot @ R.T
    return ca.vertcat(W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]) / 2


def geometric_jacobian(T: ca.SX, q: ca.SX) -> ca.SX:
    """The 6xn geometric Jacobian ``[v; omega] = J(q) qd`` of the frame ``T(q)``.

    Both blocks by automatic differentiation: ``v = d p / d q`` and ``omega`` from
    :func:`angular_velocity`, which is linear in ``qd``.
    """
    qd = ca.SX.sym("qd_aux", q.numel())
    omega = angular_velocity(T[0:3, 0:3], q, qd)
    return ca.vertcat(ca.jacobian(T[0:3, 3], q), ca.jacobian(omega, qd))
