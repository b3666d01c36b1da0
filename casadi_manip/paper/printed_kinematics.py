"""The paper's printed forward kinematics, Eqs. 1-6, repaired but read literally.

This module transcribes the tool pose ``(x, y, z, psi, theta, phi)`` of Section 2.1
exactly as the paper prints it, after undoing the damage done by extracting the
text from the PDF (duplicated fragments, lost symbols, misplaced parentheses) and
the slips that may be in the original itself. It exists for reproducing the paper and
for testing; the default tool pose is the one computed from the DH chain in
``kinematics.py``.

What is deliberately *not* repaired: Eqs. 4 and 6 use a single-argument arctangent
of a ratio, and the ratios are the reciprocals of the standard Z-Y-X ones. With
``R = Rz(phi) Ry(theta) Rx(psi)`` and ``R`` the rotation of the DH chain,

- Eq. 4 is ``psi_p = atan(R33 / R32)`` where the standard angle is
  ``psi = atan2(R32, R33)``;
- Eq. 6 is ``phi_p = atan(R11 / R21)`` where the standard angle is
  ``phi = atan2(R21, R11)``.

Since ``atan(1/u) = pi/2 - atan(u) (mod pi)``, ``psi_p = pi/2 - psi (mod pi)`` and
``phi_p = pi/2 - phi (mod pi)``: they equal the standard angles only where those
are ``pi/4`` modulo ``pi/2``, and their joint-space derivatives are exactly the
negatives of the standard ones, wherever both are defined. With the ratios turned
over, ``atan(b/a)`` and ``atan((n s1 - d)/(n c1 + c))``, they would agree modulo
``pi``, and exactly where the denominator (``R33``, resp. ``R11``) is positive.
``psi_p`` divides by zero where ``R32 = 0``, ``phi_p`` where ``R21 = 0``; both
happen at ``q7 = 0``. There casadi evaluates ``atan(+-inf) = +-pi/2``, but the
derivatives by automatic differentiation are NaN, although the analytical ones
are finite. Eq. 5 agrees exactly: its ``asin`` has the range ``[-pi/2, pi/2]`` of
the standard ``theta = atan2(-R31, sqrt(R11**2 + R21**2))``; only within about
5e-4 rad of ``theta = +-pi/2`` does the conditioning of ``asin`` make the two
differ by more than 1e-12.

Notes
-----
``s_i``, ``c_i`` stand for ``sin(theta_i)``, ``cos(theta_i)``, and ``s23``, ``c23``
for ``sin(theta_2 + theta_3)``, ``cos(theta_2 + theta_3)``. The entries of
docs/paper-errata.md for Eqs. 1-6 give the extracted text and the evidence for
each repair.
"""

from typing import Protocol, TypeVar

import casadi as ca

__all__ = ["AGREES_WITH_DH", "COMPONENTS", "KinematicParameters", "printed_tool_pose"]

COMPONENTS: tuple[str, ...] = ("x", "y", "z", "psi", "theta", "phi")
"""The names of the components returned by `printed_tool_pose`, in order."""

AGREES_WITH_DH: tuple[str, ...] = ("x", "y", "z", "theta")
"""The components equal to the DH chain's (to 1e-12) at generic configurations.

``psi`` and ``phi`` do not: each is ``pi/2`` minus the standard angle, modulo ``pi``.
"""

Expr = TypeVar("Expr", ca.SX, ca.MX, ca.DM)


class KinematicParameters(Protocol):
    """Any object with the kinematic lengths of Table 2, in metres."""

    r: float
    d1: float
    a2: float
    a3: float
    d6: float
    l: float


def printed_tool_pose(q7: Expr, p: KinematicParameters) -> Expr:
    """Tool pose of the repaired printed Eqs. 1-6.

    Parameters
    ----------
    q7 : casadi.SX, casadi.MX or casadi.DM, shape (7, 1)
        Joint angles ``(theta_0, ..., theta_6)`` in radians.
    p : KinematicParameters
        Object with float attributes ``r``, ``d1``, ``a2``, ``a3``, ``d6``, ``l``.

    Returns
    -------
    casadi.SX, casadi.MX or casadi.DM, shape (6, 1)
        ``vertcat(x, y, z, psi, theta, phi)``, of the same casadi type as `q7`.
        ``psi`` and ``phi`` are the paper's single-argument arctangents, see the
        module docstring; ``x``, ``y``, ``z`` and ``theta`` equal the DH chain's.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> p = SimpleNamespace(r=0.15, d1=0.1, a2=0.2, a3=0.2, d6=0.06, l=0.23)
    >>> pose = printed_tool_pose(ca.DM([0, 0, 0.3, 0, 0, 0.2, 0]), p)
    >>> [round(float(pose[i]), 6) for i in range(3)]
    [0.388125, 0.0, 0.388508]
    """
    t0, t1, t2, t3, t4, t5, t6 = (q7[i] for i in range(7))
    s1, s2, s3, s4, s5, s6 = (ca.sin(t) for t in (t1, t2, t3, t4, t5, t6))
    c1, c2, c3, c4, c5, c6 = (ca.cos(t) for t in (t1, t2, t3, t4, t5, t6))
    s23 = ca.sin(t2 + t3)
    c23 = ca.cos(t2 + t3)

    # Eq. 1 (x). Extraction moved a parenthesis: the bracket d6(...) closed after
    # "c1 c4 s5 c23", leaving "- c1 c5 s23" outside without its length d6, and two
    # unmatched ")" behind. Repair: close the bracket after "c1 c5 s23", drop the
    # trailing ")". Agrees with the DH chain.
    x = (
        p.r * t0
        - p.d6 * (s1 * s4 * s5 + c1 * c4 * s5 * c23 - c1 * c5 * s23)
        + p.a2 * c1 * c2
        + p.a3 * c1 * c23
    )

    # Eq. 2 (y). Extraction duplicated the fragment "c5 (c2 s1 s3 +", which also
    # unbalanced the parentheses. Repair: delete one copy. The bracket is
    # c5 s1 s23. Agrees with the DH chain.
    y = p.d6 * (s5 * c1 * s4 - s5 * c4 * s1 * c23 + c5 * (c2 * s1 * s3 + c3 * s1 * s2)) + s1 * (
        p.a2 * c2 + p.a3 * c23
    )

    # Eq. 3 (z). Only broken over lines by the extraction; nothing to repair.
    # The two half-d6 terms add up to -d6 c4 s5 s23. Agrees with the DH chain.
    z = (
        p.l
        + p.d1
        + p.a3 * s23
        + p.a2 * s2
        - 0.5 * p.d6 * s23 * ca.sin(t4 + t5)
        - p.d6 * c5 * c23
        + 0.5 * p.d6 * ca.sin(t4 - t5) * s23
    )

    # Eq. 4 (psi). The second term of b lost its factor s6 (equivalently the
    # bracket s6 (s5 c23 - c4 c5 s23)). Repaired, a = R33 and b = R32. Kept as
    # printed: atan(a/b), the reciprocal of the standard ratio R32/R33, so
    # psi = pi/2 - psi_DH (mod pi). Does NOT agree with the DH chain.
    a = -c5 * c23 - c4 * s5 * s23
    b = s6 * s5 * c23 - s6 * c4 * c5 * s23 - c6 * s4 * s23
    psi = ca.atan(a / b)

    # Eq. 5 (theta). Extraction moved the parenthesis closing the argument of
    # asin to after "c6 s5 c23" and left an unmatched ")" at the end. Repair: the
    # whole expression (= -R31) is the argument. Agrees with the DH chain.
    theta = ca.asin(c6 * s5 * c23 - s23 * (c6 * c4 * c5 - s4 * s6))

    # Eq. 6 (phi). In n the printed term "c2 c6 s2 s5" is what is left of the two
    # terms "c2 c6 s3 s5 + c3 c6 s2 s5" (= c6 s5 s23) after the middle
    # "s3 s5 + c3 c6" was skipped; in d the second term lost its factor c1 (compare
    # c, where s1 multiplies both terms). Repaired, n c1 + c = R11 and
    # n s1 - d = R21. Kept as printed: atan(R11/R21), the reciprocal of the
    # standard ratio, so phi = pi/2 - phi_DH (mod pi). Does NOT agree with the DH
    # chain.
    n = (
        -c2 * c3 * s4 * s6
        + c2 * c6 * s3 * s5
        + c3 * c6 * s2 * s5
        + s2 * s3 * s4 * s6
        + c2 * c3 * c4 * c5 * c6
        - c4 * c5 * c6 * s2 * s3
    )
    c = s1 * c4 * s6 + s1 * c5 * c6 * s4
    d = c1 * c4 * s6 + c1 * c5 * c6 * s4
    phi = ca.atan((n * c1 + c) / (n * s1 - d))

    return ca.vertcat(x, y, z, psi, theta, phi)
