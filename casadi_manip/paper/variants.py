"""The named model variants: which kinetic and potential energies the Lagrangian uses.

* ``consistent`` -- the rigid-body model of the :class:`~casadi_manip.paper.description.RobotDescription`
  (centres of mass at the link mid-points in both energies, inertia tensors that
  rotate with their links): its :class:`~casadi_manip.model.robot.Robot`.
* ``paper`` -- Eqs. 12-31 exactly as printed, inconsistencies included.
* ``eq39`` -- the printed energies read differently in one place (Eq. 24 with the
  link-3 point at the mid-point ``a3/2``), the reading that reproduces the printed
  A and B of Eq. 39 (see ``docs/paper-errata.md`` and
  :func:`casadi_manip.paper.fit_operating_point`).

The paper's printed energies belong to a family, :class:`PaperReading`; each of its
members is a valid ``model=`` argument too.  A variant is a function of the description and
the parameters: ``variant.equations(description, params)`` gives the :class:`VariantEquations`.
"""

from __future__ import annotations

import dataclasses
import types

import casadi as ca
import numpy as np

from .._checks import as_choice, as_float, as_int
from ..model.kinematics import geometric_jacobian
from ..model.lagrangian import EquationsOfMotion, equations_of_motion
from ..model.robot import Robot
from .description import RobotDescription, chain_frames
from .parameters import Parameters

__all__ = [
    "PAPER_INERTIAL_FIELDS",
    "VARIANTS",
    "PaperReading",
    "RigidBody",
    "SymbolicParameters",
    "VariantEquations",
    "resolve_variant",
    "symbolic_parameters",
    "variant_names",
]

#: The inertial fields of Table 2: the parameter vector ``p`` of the printed energies.
PAPER_INERTIAL_FIELDS = ("m_w", "m_b", "m1", "m2", "m3", "I_wy", "I_1z", "I_2y", "I_2z", "I_3y", "I_3z")

#: The type of :func:`symbolic_parameters`: every field of :class:`Parameters` as an attribute,
#: the lengths and ``g`` floats, the inertial fields (:data:`PAPER_INERTIAL_FIELDS`) ``casadi.SX``
#: symbols.  :meth:`PaperReading.energies` reads it, or a :class:`Parameters` (all floats).
SymbolicParameters = types.SimpleNamespace


def symbolic_parameters(params: Parameters, p: ca.SX) -> SymbolicParameters:
    """``params`` with its inertial fields replaced by the entries of ``p``.

    Parameters
    ----------
    params : Parameters
        The lengths and ``g`` (and nominal inertial values, replaced).
    p : casadi.SX, shape (len(PAPER_INERTIAL_FIELDS),)
        The symbols of :data:`PAPER_INERTIAL_FIELDS`, in that order.
    """
    values: dict[str, float | ca.SX] = dict(params.as_dict())
    values.update({name: p[k] for k, name in enumerate(PAPER_INERTIAL_FIELDS)})
    return SymbolicParameters(**values)


@dataclasses.dataclass(frozen=True)
class VariantEquations:
    """What a variant makes of a description and parameters.

    Attributes
    ----------
    eom : EquationsOfMotion
        The equations of motion, with the inertial parameters ``p`` as symbols.
    parameter_names : tuple of str
        The names of the entries of ``p``.
    nominal : numpy.ndarray
        The nominal value of ``p``.
    robot : Robot or None
        The rigid-body robot (``consistent``); ``None`` for the printed energies.
    """

    eom: EquationsOfMotion
    parameter_names: tuple[str, ...]
    nominal: np.ndarray
    robot: Robot | None = None


@dataclasses.dataclass(frozen=True)
class RigidBody:
    """The rigid-body model of the description: its :class:`~casadi_manip.model.robot.Robot`
    (recursive algorithms), with ``p`` the 10 standard parameters of each body."""

    rigid_body = True

    def label(self) -> str:
        return "consistent"

    def equations(self, description: RobotDescription, params: Parameters) -> VariantEquations:
        """The recursive algorithms of ``description.to_robot()``.

        Parameters
        ----------
        description : RobotDescription
            The robot.
        params : Parameters
            Unused: the description carries its own numbers.
        """
        robot = description.to_robot()
        return VariantEquations(robot.eom, robot.parameter_names, robot.inertial_parameters(), robot)


@dataclasses.dataclass(frozen=True)
class PaperReading:
    """One reading of the printed energies, Eqs. 12-31 (4 joints, Table 2).

    Parameters
    ----------
    link2_z : float
        Coefficient of ``a2`` in the z component of the link-2 point of Eq. 23
        (printed: 1, although x and y use ``a2/2``; the mid-point is 0.5).
    link3_a3 : float
        Coefficient of ``a3`` in the link-3 point of Eq. 24 (printed: 1, the link's
        tip, although Eq. 17 puts its mass at ``a3/2``; the mid-point is 0.5).
    inertia_frame : {"world", "link"}
        ``"world"``: the diagonal tensors of Eqs. 26-29 used with the angular
        velocities of Eq. 25 as printed (fixed tensors, ``1/2 (I_2y th2d^2 + I_2z
        th1d^2)``).  ``"link"``: the tensors rotate with their links.
    n_wheels : int
        Wheels carrying ``T_w`` and ``U_w`` (Eq. 31 prints 4; two are driven).
    """

    link2_z: float = 1.0
    link3_a3: float = 1.0
    inertia_frame: str = "world"
    n_wheels: int = 4

    rigid_body = False

    def __post_init__(self) -> None:
        for name in ("link2_z", "link3_a3"):
            object.__setattr__(self, name, as_float(getattr(self, name), name))
        as_choice(self.inertia_frame, "inertia_frame", ("world", "link"))
        as_int(self.n_wheels, "n_wheels", minimum=1)

    def label(self) -> str:
        """A short description of how this reading differs from the printed text."""
        diffs = []
        if self.link2_z != 1.0:
            diffs.append(f"Eq. 23 z uses {self.link2_z:g}*a2")
        if self.link3_a3 != 1.0:
            diffs.append(f"Eq. 24 uses {self.link3_a3:g}*a3")
        if self.inertia_frame != "world":
            diffs.append("Eqs. 26-29 tensors rotate with the links")
        if self.n_wheels != 4:
            diffs.append(f"Eq. 31 with {self.n_wheels} wheels")
        return "; ".join(diffs) if diffs else "as printed"

    def equations(self, description: RobotDescription, params: Parameters) -> VariantEquations:
        """The Lagrangian of the printed energies, with ``p`` the Table 2 inertial fields
        (:data:`PAPER_INERTIAL_FIELDS`) as symbols and the lengths as numbers.

        Parameters
        ----------
        description : RobotDescription
            The paper's robot (``paper_robot(params)``), whose DH chain gives the wrench Jacobian.
        params : Parameters
            Table 2's values.
        """
        desc = description
        if desc.name != "paper" or desc.n_dof != 4:
            raise ValueError(
                "the paper's printed energies exist only for the paper's 4-joint robot; "
                "use model='consistent' for another description"
            )
        n = desc.n_dof
        q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
        p = ca.SX.sym("p", len(PAPER_INERTIAL_FIELDS))
        T, U = self.energies(symbolic_parameters(params, p), q, qd)
        J = geometric_jacobian(chain_frames(desc, q)[-1], q)
        p0 = np.array([getattr(params, name) for name in PAPER_INERTIAL_FIELDS])
        return VariantEquations(equations_of_motion(q, qd, T, U, J, p), PAPER_INERTIAL_FIELDS, p0)

    def energies(self, p: Parameters | SymbolicParameters, q: ca.SX, qd: ca.SX) -> tuple[ca.SX, ca.SX]:
        """``(T, U)`` of Eqs. 12-31 under this reading.

        Parameters
        ----------
        p : Parameters or SymbolicParameters
            The paper's parameters, numbers or (:func:`symbolic_parameters`) with SX masses
            and inertias.
        q, qd : casadi.SX
            Joint positions and velocities.
        """
        th1, th2, th3 = q[1], q[2], q[3]
        c1, s1 = ca.cos(th1), ca.sin(th1)
        rho2 = p.a2 / 2 * ca.cos(th2)  # Eq. 23, x and y
        pos2 = ca.vertcat(rho2 * c1 + p.r * q[0], rho2 * s1, p.d1 + self.link2_z * p.a2 * ca.sin(th2))
        rho3 = p.a2 * ca.cos(th2) + self.link3_a3 * p.a3 * ca.cos(th2 + th3)  # Eq. 24
        pos3 = ca.vertcat(
            rho3 * c1 + p.r * q[0],
            rho3 * s1,
            p.d1 + p.a2 * ca.sin(th2) + self.link3_a3 * p.a3 * ca.sin(th2 + th3),
        )
        V2, V3 = ca.jtimes(pos2, q, qd), ca.jtimes(pos3, q, qd)
        vb = p.r * qd[0]  # Eq. 22
        # Eq. 25 angular velocities (in the frame turned by theta1 about Z).
        w2 = ca.vertcat(0, -qd[2], qd[1])
        w3 = ca.vertcat(0, -(qd[2] + qd[3]), qd[1])
        if self.inertia_frame == "link":
            w2 = _ry(th2) @ w2
            w3 = _ry(th2 + th3) @ w3
        I2 = ca.diag(ca.vertcat(0.0, p.I_2y, p.I_2z))
        I3 = ca.diag(ca.vertcat(0.0, p.I_3y, p.I_3z))
        T_w = 0.5 * p.m_w * vb**2 + 0.5 * p.I_wy * qd[0] ** 2  # Eq. 12 with Eq. 26
        T_b = 0.5 * p.m_b * vb**2  # Eq. 18
        T_1 = 0.5 * p.m1 * vb**2 + 0.5 * p.I_1z * qd[1] ** 2  # Eq. 19 with Eq. 27
        T_2 = 0.5 * p.m2 * ca.dot(V2, V2) + 0.5 * w2.T @ I2 @ w2  # Eq. 20
        T_3 = 0.5 * p.m3 * ca.dot(V3, V3) + 0.5 * w3.T @ I3 @ w3  # Eq. 21
        U_w = p.m_w * p.g * p.l / 2  # Eq. 13
        U_b = p.m_b * p.g * p.l / 2  # Eq. 14
        U_1 = p.m1 * p.g * (p.l + p.d1 / 2)  # Eq. 15
        U_2 = p.m2 * p.g * (p.l + p.d1 + p.a2 / 2 * ca.sin(th2))  # Eq. 16
        U_3 = p.m3 * p.g * (p.l + p.d1 + p.a2 * ca.sin(th2) + p.a3 / 2 * ca.sin(th2 + th3))  # Eq. 17
        n = self.n_wheels
        return n * T_w + T_b + T_1 + T_2 + T_3, n * U_w + U_b + U_1 + U_2 + U_3  # Eq. 31


def _ry(angle: ca.SX) -> ca.SX:
    """``Ry(angle)``: maps the yaw-frame angular velocity into the link frame."""
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))


#: name -> (one-line description, variant)
VARIANTS: dict[str, tuple[str, RigidBody | PaperReading]] = {
    "consistent": (
        "rigid-body model of the description (mid-point COMs, rotating inertia tensors)",
        RigidBody(),
    ),
    "paper": ("Eqs. 12-31 exactly as printed", PaperReading()),
    "eq39": (
        "the printed energies with Eq. 24 at the link-3 mid-point (a3/2): reproduces Eq. 39",
        PaperReading(link3_a3=0.5),
    ),
}


def variant_names() -> tuple[str, ...]:
    """Names accepted as ``model=``."""
    return tuple(VARIANTS)


def resolve_variant(model: str | PaperReading) -> tuple[str, RigidBody | PaperReading]:
    """``(name, variant)`` of a variant name or a :class:`PaperReading`."""
    if isinstance(model, PaperReading):
        return f"paper[{model.label()}]", model
    if not isinstance(model, str) or model not in VARIANTS:
        raise ValueError(f"unknown model {model!r}; expected one of {list(VARIANTS)} or a PaperReading")
    return model, VARIANTS[model][1]
