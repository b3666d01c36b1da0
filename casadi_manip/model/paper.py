"""MobileManipulator: numpy in and out over named CasADi Functions built once per robot."""

from __future__ import annotations

import warnings

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._checks import as_vector, as_wrench
from .description import RobotDescription, paper_robot
from .kinematics import chain_frames, geometric_jacobian, pose_from_transform
from .lagrangian import EquationsOfMotion, equations_of_motion, spd_solve
from .parameters import Parameters
from .projected_dynamics import projected_equations
from .variants import PaperReading, resolve_variant, variant_names

__all__ = [
    "MobileManipulator",
    "SingularConfigurationError",
    "SingularityWarning",
    "deinterleave",
    "interleave",
]


class SingularConfigurationError(ValueError):
    """Eq. 11 asked for at a configuration where ``J J^T`` is (numerically) singular."""


class SingularityWarning(UserWarning):
    """Damped least squares used close to a singular configuration."""


def interleave(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """State of Eq. 37: ``x = (th0, th0d, th1, th1d, ...)`` from ``q`` and ``qd``."""
    return np.column_stack([q, qd]).ravel()


def deinterleave(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(q, qd)`` of an interleaved state of Eq. 37."""
    x = np.asarray(x)
    return x[0::2], x[1::2]


class MobileManipulator:
    """The rail-guided mobile manipulator: kinematics of the full chain, dynamics of
    its first ``n_dof`` joints, all as named ``casadi.Function`` objects.

    Parameters
    ----------
    model : str or PaperReading, default "consistent"
        Which energies the Lagrangian uses; see :meth:`models`.
    params : Parameters, optional
        Table 2 values (default: the paper's).
    description : RobotDescription, optional
        Another robot; only the ``"consistent"`` model can use it.  Default:
        :func:`~casadi_manip.model.description.paper_robot` of ``params``.

    Attributes
    ----------
    functions : dict of str to casadi.Function
        ``forward_dynamics(q, qd, tau, F) -> qdd``, ``inverse_dynamics(q, qd, qdd, F)
        -> tau``, ``mass_matrix(q) -> D``, ``coriolis_matrix(q, qd) -> C``,
        ``coriolis_vector(q, qd) -> Cqd``, ``gravity_vector(q) -> G``,
        ``wrench_jacobian(q) -> J``, ``wrist_centre(q) -> p``, ``energy(q, qd) -> (T, U, E)``,
        ``state_derivative(x, u, F) -> xdot``, ``linearization(x, u, F) -> (A, B)``,
        ``tool_transform(q7) -> T``, ``tool_pose(q7) -> pose``,
        ``tool_jacobian(q7) -> J``, ``tool_geometric_jacobian(q7) -> J``,
        ``inverse_velocity(q7, pdot) -> q7d``, ``inverse_velocity_dls(q7, pdot,
        damping) -> q7d``.

    Examples
    --------
    >>> import numpy as np, casadi_manip as cm
    >>> robot = cm.MobileManipulator("consistent")
    >>> D = robot.mass_matrix([0.0, 0.1, 0.2, 0.3])
    >>> bool(np.allclose(D, D.T)), D.shape
    (True, (4, 4))
    >>> robot.functions["forward_dynamics"].name_in()
    ['q', 'qd', 'tau', 'F']
    """

    def __init__(self, model: str | PaperReading = "consistent", params: Parameters | None = None,
                 description: RobotDescription | None = None) -> None:
        if params is None:
            params = Parameters()
        if not isinstance(params, Parameters):
            raise ValueError(f"params must be a casadi_manip.Parameters, got {type(params).__name__}")
        self.model, energies = resolve_variant(model)
        if description is not None and self.model != "consistent":
            raise ValueError(f"a custom description needs model='consistent', got {self.model!r}")
        self.params = params
        self.description = description if description is not None else paper_robot(params)
        self.n_dof = self.description.n_dof
        self.n_joints = self.description.n_joints
        self.n_state = 2 * self.n_dof
        self.eom = self._build_equations(energies)
        self.functions: dict[str, ca.Function] = {}
        self._compiled = None
        self._build_dynamics_functions()
        self._build_kinematics_functions()

    @staticmethod
    def models() -> tuple[str, ...]:
        """Names of the model variants (``"consistent"``, ``"paper"``, ``"eq39"``)."""
        return variant_names()

    def __repr__(self) -> str:
        return f"MobileManipulator(model={self.model!r}, n_dof={self.n_dof}, n_joints={self.n_joints})"

    def to_urdf(self) -> str:
        """A URDF of the dynamic part (``consistent`` model only); see :mod:`casadi_manip.model.urdf`."""
        from .urdf import to_urdf

        return to_urdf(self)

    def compiled(self):
        """The dynamics and kinematics methods running generated, compiled C.

        Built on first use (a C compiler is needed; ``CompilerNotFoundError``
        otherwise) and cached on disk and on this robot.  See
        :class:`casadi_manip.codegen.CompiledRobot`.
        """
        if self._compiled is None:
            from ..codegen.compiled import CompiledRobot

            self._compiled = CompiledRobot(self)
        return self._compiled

    # ----------------------------------------------------------------- building
    def _build_equations(self, energies) -> EquationsOfMotion:
        n = self.n_dof
        q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
        if self.model == "consistent":
            # A rigid-body chain: the projected Newton-Euler form of its Lagrangian,
            # which generates to a fraction of the operations (projected_dynamics.py).
            return projected_equations(self.description, q, qd)
        T, U = energies(self.description, self.params, q, qd)
        frames = chain_frames(self.description, q)
        J = geometric_jacobian(frames[-1], q)
        return equations_of_motion(q, qd, T, U, J)

    def _add(self, name: str, inputs: list, outputs: list, names_in: list[str], names_out: list[str]):
        self.functions[name] = ca.Function(name, inputs, outputs, names_in, names_out)

    def _build_dynamics_functions(self) -> None:
        e = self.eom
        self._add("mass_matrix", [e.q], [e.D], ["q"], ["D"])
        self._add("coriolis_matrix", [e.q, e.qd], [e.C], ["q", "qd"], ["C"])
        self._add("coriolis_vector", [e.q, e.qd], [e.Cqd], ["q", "qd"], ["Cqd"])
        self._add("gravity_vector", [e.q], [e.G], ["q"], ["G"])
        self._add("wrench_jacobian", [e.q], [e.J], ["q"], ["J"])
        wc = chain_frames(self.description, e.q)[-1][0:3, 3]
        self._add("wrist_centre", [e.q], [wc], ["q"], ["p"])
        self._add("forward_dynamics", [e.q, e.qd, e.tau, e.F], [e.forward], ["q", "qd", "tau", "F"], ["qdd"])
        self._add("inverse_dynamics", [e.q, e.qd, e.qdd, e.F], [e.inverse], ["q", "qd", "qdd", "F"], ["tau"])
        self._add("energy", [e.q, e.qd], [e.T, e.U, e.T + e.U], ["q", "qd"], ["T", "U", "E"])
        # State space of Eq. 37 (interleaved) and its linearization, Eqs. 36-39.
        x = ca.SX.sym("x", self.n_state)
        q, qd = x[0::2], x[1::2]
        qdd = ca.substitute(e.forward, ca.vertcat(e.q, e.qd), ca.vertcat(q, qd))
        xdot = ca.SX.zeros(self.n_state)
        xdot[0::2] = qd
        xdot[1::2] = qdd
        self._add("state_derivative", [x, e.tau, e.F], [xdot], ["x", "u", "F"], ["xdot"])
        self._add("linearization", [x, e.tau, e.F], [ca.jacobian(xdot, x), ca.jacobian(xdot, e.tau)],
                  ["x", "u", "F"], ["A", "B"])

    def _build_kinematics_functions(self) -> None:
        q7 = ca.SX.sym("q7", self.n_joints)
        T = chain_frames(self.description, q7)[-1]
        pose = pose_from_transform(T)
        J = ca.jacobian(pose, q7)
        JJt = J @ J.T
        pdot = ca.SX.sym("pdot", 6)
        damping = ca.SX.sym("damping")
        self._add("tool_transform", [q7], [T], ["q7"], ["T"])
        self._add("tool_pose", [q7], [pose], ["q7"], ["pose"])
        self._add("tool_jacobian", [q7], [J], ["q7"], ["J"])
        self._add("tool_geometric_jacobian", [q7], [geometric_jacobian(T, q7)], ["q7"], ["J"])
        # Eq. 11, minimum-norm right inverse, and its damped least-squares form.
        self._add("inverse_velocity", [q7, pdot], [J.T @ spd_solve(JJt, pdot)], ["q7", "pdot"], ["q7d"])
        self._add("inverse_velocity_dls", [q7, pdot, damping],
                  [J.T @ spd_solve(JJt + damping**2 * ca.SX.eye(6), pdot)],
                  ["q7", "pdot", "damping"], ["q7d"])
        if self.description.name == "paper":
            from .kinematics_printed import printed_tool_pose

            self._add("tool_pose_printed", [q7], [printed_tool_pose(q7, self.params)], ["q7"], ["pose"])

    # ------------------------------------------------------------------ calling
    def _q(self, q, name: str = "q") -> np.ndarray:
        return as_vector(q, self.n_dof, name)

    def _q7(self, q7) -> np.ndarray:
        return as_vector(q7, self.n_joints, "q7")

    def _eval(self, name: str, *args) -> list[np.ndarray]:
        out = self.functions[name].call(list(args))
        return [np.array(o) for o in out]

    def mass_matrix(self, q: ArrayLike) -> np.ndarray:
        """Inertia matrix ``D(q)``, shape ``(n_dof, n_dof)``, symmetric positive definite."""
        return self._eval("mass_matrix", self._q(q))[0]

    def coriolis_matrix(self, q: ArrayLike, qd: ArrayLike) -> np.ndarray:
        """Christoffel-symbol ``C(q, qd)``, shape ``(n_dof, n_dof)``; ``Ddot - 2C`` is skew."""
        return self._eval("coriolis_matrix", self._q(q), self._q(qd, "qd"))[0]

    def coriolis_vector(self, q: ArrayLike, qd: ArrayLike) -> np.ndarray:
        """``C(q, qd) qd``, shape ``(n_dof,)``."""
        return self._eval("coriolis_vector", self._q(q), self._q(qd, "qd"))[0].ravel()

    def gravity_vector(self, q: ArrayLike) -> np.ndarray:
        """``G(q) = dU/dq``, shape ``(n_dof,)``."""
        return self._eval("gravity_vector", self._q(q))[0].ravel()

    def wrench_jacobian(self, q: ArrayLike) -> np.ndarray:
        """Geometric Jacobian ``[v; omega]`` of the wrist centre, shape ``(6, n_dof)``."""
        return self._eval("wrench_jacobian", self._q(q))[0]

    def wrist_centre(self, q: ArrayLike) -> np.ndarray:
        """World position of the point where the wrench acts (end of the dynamic chain), ``(3,)``."""
        return self._eval("wrist_centre", self._q(q))[0].ravel()

    def forward_dynamics(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike, wrench: ArrayLike | None = None) -> np.ndarray:
        """``qdd = D^-1 (tau - C qd - G - J^T F)``, shape ``(n_dof,)``.

        ``wrench`` is ``F = (Fx, Fy, Fz, Mx, My, Mz)`` in world axes at the wrist
        centre (CONVENTIONS.md), default none.
        """
        args = self._q(q), self._q(qd, "qd"), self._q(tau, "tau"), as_wrench(wrench)
        return self._eval("forward_dynamics", *args)[0].ravel()

    def inverse_dynamics(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, wrench: ArrayLike | None = None) -> np.ndarray:
        """``tau = D qdd + C qd + G + J^T F``, shape ``(n_dof,)``."""
        args = self._q(q), self._q(qd, "qd"), self._q(qdd, "qdd"), as_wrench(wrench)
        return self._eval("inverse_dynamics", *args)[0].ravel()

    def energy(self, q: ArrayLike, qd: ArrayLike) -> tuple[float, float]:
        """Kinetic and potential energy ``(T, U)`` [J]."""
        T, U, _ = self._eval("energy", self._q(q), self._q(qd, "qd"))
        return float(T.item()), float(U.item())

    def state_derivative(self, x: ArrayLike, u: ArrayLike, wrench: ArrayLike | None = None) -> np.ndarray:
        """``f(x, u)`` of Eq. 36 with the interleaved state of Eq. 37."""
        args = as_vector(x, self.n_state, "x"), self._q(u, "u"), as_wrench(wrench)
        return self._eval("state_derivative", *args)[0].ravel()

    def tool_transform(self, q7: ArrayLike) -> np.ndarray:
        """World transform of the tool (DH frame 6), shape ``(4, 4)``."""
        return self._eval("tool_transform", self._q7(q7))[0]

    def tool_pose(self, q7: ArrayLike, form: str = "standard") -> np.ndarray:
        """``(x, y, z, psi, theta, phi)`` of the tool, shape ``(6,)``.

        ``form="standard"`` uses two-argument arctangents (the default,
        CONVENTIONS.md); ``form="printed"`` evaluates the paper's Eqs. 1-6 as
        printed, repaired where the extraction garbled them (paper robot only).
        """
        if form == "standard":
            return self._eval("tool_pose", self._q7(q7))[0].ravel()
        if form == "printed":
            if "tool_pose_printed" not in self.functions:
                raise ValueError("form='printed' exists only for the paper's robot")
            return self._eval("tool_pose_printed", self._q7(q7))[0].ravel()
        raise ValueError(f"form must be 'standard' or 'printed', got {form!r}")

    def tool_jacobian(self, q7: ArrayLike) -> np.ndarray:
        """Analytical Jacobian of Eq. 7, ``d pose / d q7``, shape ``(6, n_joints)``."""
        return self._eval("tool_jacobian", self._q7(q7))[0]

    def geometric_jacobian(self, q7: ArrayLike) -> np.ndarray:
        """Geometric Jacobian ``[v; omega]`` of the tool, shape ``(6, n_joints)``."""
        return self._eval("tool_geometric_jacobian", self._q7(q7))[0]

    def manipulability(self, q7: ArrayLike) -> float:
        """Yoshikawa's measure ``sqrt(det(J J^T))`` of the analytical Jacobian."""
        sigma = np.linalg.svd(self.tool_jacobian(q7), compute_uv=False)
        return float(np.prod(sigma))

    def inverse_velocity(self, q7: ArrayLike, pdot: ArrayLike, method: str = "pinv", damping: float = 1e-2,
                         rcond: float = 1e-6) -> np.ndarray:
        """Joint rates for a tool-pose rate ``pdot`` (Eq. 11), shape ``(n_joints,)``.

        Parameters
        ----------
        method : {"pinv", "dls"}
            ``"pinv"``: the minimum-norm right inverse ``J^T (J J^T)^-1`` of Eq. 11.
            It raises :class:`SingularConfigurationError` (a ``ValueError``) where
            ``sigma_min(J) / sigma_max(J) < rcond``.  ``"dls"``: damped least
            squares ``J^T (J J^T + damping^2 I)^-1``; it warns with
            :class:`SingularityWarning` where ``sigma_min(J) < damping``, since the
            result there no longer achieves ``pdot`` exactly.
        """
        q7 = self._q7(q7)
        pdot = as_vector(pdot, 6, "pdot")
        sigma = np.linalg.svd(self.tool_jacobian(q7), compute_uv=False)
        if method == "pinv":
            if sigma[-1] < rcond * sigma[0]:
                raise SingularConfigurationError(
                    f"J J^T is singular at q7={q7.tolist()} (sigma_min/sigma_max = "
                    f"{sigma[-1] / sigma[0]:.2e} < rcond={rcond:g}); use method='dls'")
            return self._eval("inverse_velocity", q7, pdot)[0].ravel()
        if method == "dls":
            if not (np.isfinite(damping) and damping > 0):
                raise ValueError(f"damping must be positive and finite, got {damping}")
            if sigma[-1] < damping:
                warnings.warn(f"near a singular configuration (sigma_min(J) = {sigma[-1]:.2e} < "
                              f"damping = {damping:g}): the damped solution does not achieve pdot "
                              "exactly", SingularityWarning, stacklevel=2)
            return self._eval("inverse_velocity_dls", q7, pdot, float(damping))[0].ravel()
        raise ValueError(f"method must be 'pinv' or 'dls', got {method!r}")

