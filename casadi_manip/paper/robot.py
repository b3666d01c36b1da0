"""MobileManipulator: the paper's robot, its model variants and its 7-joint kinematics.

The dynamics are those of the variant (:mod:`.variants`): ``consistent`` is the
rigid-body :class:`~casadi_manip.model.robot.Robot` of the description (recursive
algorithms), ``paper`` and ``eq39`` the printed energies through the Lagrangian.  Every
dynamics Function takes the inertial parameters ``p`` of the variant as its last
input; the numpy methods bind the nominal ones (:meth:`inertial_parameters`).
"""

from __future__ import annotations

import warnings

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._checks import as_choice, as_float, as_instance, as_positive, as_vector
from ..model.dynamics import DynamicsModel, deinterleave, interleave
from ..model.kinematics import geometric_jacobian, pose_from_transform
from ..model.lagrangian import spd_solve
from ..model.urdf import to_urdf
from .description import RobotDescription, chain_frames, paper_robot
from .parameters import Parameters
from .printed_kinematics import printed_tool_pose
from .scenario import F_HAT0_EQ66, GAMMA_EQ65, LAMBDA_EQ65, Q0_EQ62
from .variants import PaperReading, resolve_variant, variant_names

__all__ = [
    "EULER_COS_MIN",
    "EULER_COS_WARN",
    "MobileManipulator",
    "SingularConfigurationError",
    "SingularityWarning",
    "deinterleave",
    "interleave",
    "is_paper_robot",
]

#: :meth:`MobileManipulator.tool_jacobian` warns (:class:`SingularityWarning`) where
#: ``cos(theta)`` of the tool's Z-Y-X angles is below this: the rows of ``psi`` and ``phi``
#: grow as ``1 / cos(theta)``, here more than ``1e4`` times the geometric Jacobian's.
EULER_COS_WARN = 1e-4
#: ... and raises :class:`SingularConfigurationError` below this: ``cos(theta)`` is computed
#: to about ``1e-16``, so its relative error, and that of the angle rows, exceeds ``1e-8``;
#: at ``cos(theta) = 0`` (``theta = +-pi/2``) ``psi`` and ``phi`` are not defined at all.
EULER_COS_MIN = 1e-8


def is_paper_robot(robot) -> bool:
    """Whether ``robot`` is the paper's robot: a :class:`MobileManipulator` (any model variant)
    of the paper's description, with its 4 dynamic joints.  It alone gets the paper's
    defaults (Eqs. 62, 65, 66 and the Section 4 scenarios)."""
    return isinstance(robot, MobileManipulator) and robot.description.name == "paper" and robot.n_dof == 4


class SingularConfigurationError(ValueError):
    """Eq. 11 asked for at a configuration where ``J J^T`` is (numerically) singular, or the
    analytical Jacobian at the Euler-angle singularity (``cos(theta) < EULER_COS_MIN``)."""


class SingularityWarning(UserWarning):
    """Close to a singular configuration: damped least squares, or an analytical Jacobian
    near the Euler-angle singularity."""


class MobileManipulator(DynamicsModel):
    """The rail-guided mobile manipulator: kinematics of the full chain, dynamics of
    its first ``n_dof`` joints, all as named ``casadi.Function`` objects.

    Parameters
    ----------
    model : str or PaperReading, default "consistent"
        Which energies the Lagrangian uses; see :meth:`models`.
    params : Parameters, optional
        Table 2 values (default: the paper's).
    description : RobotDescription, optional
        Another rail-guided DH robot; only the ``"consistent"`` model can use it, and
        it cannot be combined with ``params`` (the description carries its own numbers).

    Attributes
    ----------
    robot : Robot or None
        The rigid-body :class:`~casadi_manip.model.robot.Robot` of the dynamic part
        (``consistent``); ``None`` for the printed energies, which are not a rigid-body chain.
    functions : dict of str to casadi.Function
        ``forward_dynamics(q, qd, tau, F, p) -> qdd``, ``inverse_dynamics(q, qd, qdd, F, p)
        -> tau``, ``mass_matrix(q, p) -> D``, ``coriolis_matrix(q, qd, p) -> C`` (built on
        first use), ``coriolis_vector(q, qd, p) -> Cqd``, ``gravity_vector(q, p) -> G``,
        ``regressor(q, qd, qdd) -> Y`` (on first use), ``wrench_jacobian(q) -> J``,
        ``wrist_centre(q) -> position``, ``tool_position(q) -> position``,
        ``energy(q, qd, p) -> (T, U, E)``, ``state_derivative(x, u, F, p) -> xdot``,
        ``linearization(x, u, F, p) -> (A, B)``, ``tool_transform(q7) -> T``,
        ``tool_pose(q7) -> pose``, ``tool_jacobian(q7) -> J``,
        ``tool_geometric_jacobian(q7) -> J``, ``inverse_velocity(q7, pdot) -> q7d``,
        ``inverse_velocity_dls(q7, pdot, damping) -> q7d``.

    Examples
    --------
    >>> import numpy as np, casadi_manip as cm
    >>> robot = cm.MobileManipulator("consistent")
    >>> D = robot.mass_matrix([0.0, 0.1, 0.2, 0.3])
    >>> bool(np.allclose(D, D.T)), D.shape
    (True, (4, 4))
    >>> robot.functions["forward_dynamics"].name_in()
    ['q', 'qd', 'tau', 'F', 'p']
    """

    def __init__(
        self,
        model: str | PaperReading = "consistent",
        params: Parameters | None = None,
        description: RobotDescription | None = None,
    ) -> None:
        if params is not None:
            as_instance(params, Parameters, "params")
        if description is not None:
            as_instance(description, RobotDescription, "description")
        self._arguments = {"model": model, "params": params, "description": description}
        self.model, variant = resolve_variant(model)
        if description is not None and not variant.rigid_body:
            raise ValueError(f"a custom description needs model='consistent', got {self.model!r}")
        if description is not None and params is not None:
            raise ValueError(
                "give params or description, not both: a description carries its own masses and "
                "lengths (build it with paper_robot(params) to use Table 2 values)"
            )
        self.params = Parameters() if params is None else params
        self.description = description if description is not None else paper_robot(self.params)
        self.n_dof = self.description.n_dof
        self.n_joints = self.description.n_joints
        self.joint_names = tuple(f"th{i}" for i in range(self.n_dof))
        paper = is_paper_robot(self)
        self.q_home = Q0_EQ62.copy() if paper else np.zeros(self.n_dof)
        self.controller_defaults = (
            {"Lambda": LAMBDA_EQ65, "Gamma": GAMMA_EQ65, "F_hat0": F_HAT0_EQ66} if paper else {}
        )
        equations = variant.equations(self.description, self.params)
        self.robot = equations.robot
        eom, self.parameter_names, self._p0 = equations.eom, equations.parameter_names, equations.nominal
        wrist = ca.DM.zeros(self.n_joints - self.n_dof)
        # its forward dynamics solve its inverse dynamics (every variant: one Lagrangian), so A and
        # B come from the inverse dynamics' derivatives, as a robot tree's (with the elimination of
        # common subexpressions, 0.69 to 0.89 of the operations of the forward dynamics' Jacobian;
        # equal to 3e-14)
        self._build_dynamics(
            eom,
            chain_frames(self.description, ca.vertcat(eom.q, wrist))[-1][0:3, 3],
        )
        wc = chain_frames(self.description, eom.q)[-1][0:3, 3]
        self._add("wrist_centre", [eom.q], [wc], ["q"], ["position"])
        self._build_kinematics_functions()

    @staticmethod
    def models() -> tuple[str, ...]:
        """Names of the model variants (``"consistent"``, ``"paper"``, ``"eq39"``)."""
        return variant_names()

    def __repr__(self) -> str:
        return f"MobileManipulator(model={self.model!r}, n_dof={self.n_dof}, n_joints={self.n_joints})"

    def to_urdf(self, regularize: float | None = None) -> str:
        """A URDF of the dynamic part (``consistent`` model only); see :mod:`casadi_manip.model.urdf`.

        Parameters
        ----------
        regularize : float, optional
            Make every inertia acceptable to MuJoCo with this margin [kg m^2]
            (:func:`~casadi_manip.model.urdf.regularize_inertia`); default as written.
        """
        return to_urdf(self, regularize=regularize)

    # ----------------------------------------------------------------- building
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
        self._add(
            "inverse_velocity_dls",
            [q7, pdot, damping],
            [J.T @ spd_solve(JJt + damping**2 * ca.SX.eye(6), pdot)],
            ["q7", "pdot", "damping"],
            ["q7d"],
        )
        if self.description.name == "paper":
            self._add("tool_pose_printed", [q7], [printed_tool_pose(q7, self.params)], ["q7"], ["pose"])

    # ------------------------------------------------------------------ calling
    def _q7(self, q7) -> np.ndarray:
        return as_vector(q7, self.n_joints, "q7")

    def wrist_centre(self, q: ArrayLike) -> np.ndarray:
        """World position of the point where the wrench acts (end of the dynamic chain), ``(3,)``.

        Parameters
        ----------
        q : array_like, shape (n_dof,)
            The dynamic joints [rad].
        """
        return self._eval("wrist_centre", self._q(q))[0].ravel()

    def tool_transform(self, q7: ArrayLike) -> np.ndarray:
        """World transform of the tool (DH frame 6), shape ``(4, 4)``.

        Parameters
        ----------
        q7 : array_like, shape (n_joints,)
            Every joint of the chain [rad or m], the dynamic ones first.
        """
        return self._eval("tool_transform", self._q7(q7))[0]

    def tool_pose(self, q7: ArrayLike, form: str = "standard") -> np.ndarray:
        """``(x, y, z, psi, theta, phi)`` of the tool, shape ``(6,)``.

        ``form="standard"`` uses two-argument arctangents (the default,
        docs/conventions.md); ``form="printed"`` evaluates the paper's Eqs. 1-6 as
        printed, repaired where the extraction garbled them (paper robot only).

        Parameters
        ----------
        q7 : array_like, shape (n_joints,)
            Every joint of the chain [rad or m], the dynamic ones first.
        form : {"standard", "printed"}
            The angles by two-argument arctangents, or the paper's Eqs. 1-6 as printed.
        """
        as_choice(form, "form", ("standard", "printed"))
        if form == "standard":
            return self._eval("tool_pose", self._q7(q7))[0].ravel()
        if "tool_pose_printed" not in self.functions:
            raise ValueError("form='printed' exists only for the paper's robot")
        return self._eval("tool_pose_printed", self._q7(q7))[0].ravel()

    def tool_jacobian(self, q7: ArrayLike) -> np.ndarray:
        """Analytical Jacobian of Eq. 7, ``d pose / d q7``, shape ``(6, n_joints)``.

        Its ``psi`` and ``phi`` rows grow as ``1 / cos(theta)`` towards the Euler-angle
        singularity ``theta = +-pi/2`` (the tool's X axis vertical), a singularity of the
        angles, not of the arm: it warns with :class:`SingularityWarning` where ``cos(theta)
        < EULER_COS_WARN`` and raises :class:`SingularConfigurationError` where ``cos(theta)
        < EULER_COS_MIN``, whose rows would be rounding noise (``1e16`` at ``theta = pi/2``
        exactly).  :meth:`geometric_jacobian` has no such singularity.

        Parameters
        ----------
        q7 : array_like, shape (n_joints,)
            Every joint of the chain [rad or m], the dynamic ones first.
        """
        q7 = self._q7(q7)
        R = self._eval("tool_transform", q7)[0]
        cos_theta = float(np.hypot(R[0, 0], R[1, 0]))
        if cos_theta < EULER_COS_MIN:
            raise SingularConfigurationError(
                f"the analytical Jacobian is not defined at q7={q7.tolist()}: the tool is at the Euler-angle "
                f"singularity (cos(theta) = {cos_theta:.2e} < {EULER_COS_MIN:g}), where psi and phi are not "
                "defined; use geometric_jacobian, which has no such singularity"
            )
        if cos_theta < EULER_COS_WARN:
            warnings.warn(
                f"near the Euler-angle singularity (cos(theta) = {cos_theta:.2e} < {EULER_COS_WARN:g}): "
                f"the psi and phi rows of the analytical Jacobian are amplified {1 / cos_theta:.2g} times",
                SingularityWarning,
                stacklevel=2,
            )
        return self._eval("tool_jacobian", q7)[0]

    def geometric_jacobian(self, q7: ArrayLike) -> np.ndarray:
        """Geometric Jacobian ``[v; omega]`` of the tool, shape ``(6, n_joints)``.

        Parameters
        ----------
        q7 : array_like, shape (n_joints,)
            Every joint of the chain [rad or m], the dynamic ones first.
        """
        return self._eval("tool_geometric_jacobian", self._q7(q7))[0]

    def manipulability(self, q7: ArrayLike) -> float:
        """Yoshikawa's measure ``sqrt(det(J J^T))`` of the analytical Jacobian (the checks of
        :meth:`tool_jacobian`).

        Parameters
        ----------
        q7 : array_like, shape (n_joints,)
            Every joint of the chain [rad or m], the dynamic ones first.
        """
        sigma = np.linalg.svd(self.tool_jacobian(q7), compute_uv=False)
        return float(np.prod(sigma))

    def inverse_velocity(
        self, q7: ArrayLike, pdot: ArrayLike, method: str = "pinv", damping: float = 1e-2, rcond: float = 1e-6
    ) -> np.ndarray:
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
        damping : float
            Positive and finite (``"dls"``).
        rcond : float
            In ``(0, 1)`` (``"pinv"``).
        q7 : array_like, shape (n_joints,)
            Every joint of the chain [rad].
        pdot : array_like, shape (6,)
            The rate of the tool pose.

        Raises
        ------
        SingularConfigurationError
            Also at the Euler-angle singularity (:meth:`tool_jacobian`).
        """
        q7 = self._q7(q7)
        pdot = as_vector(pdot, 6, "pdot")
        as_choice(method, "method", ("pinv", "dls"))
        damping = as_positive(damping, "damping")
        rcond = as_float(rcond, "rcond", low=0.0, high=1.0, low_open=True, high_open=True)
        sigma = np.linalg.svd(self.tool_jacobian(q7), compute_uv=False)
        if method == "pinv":
            if sigma[-1] < rcond * sigma[0]:
                raise SingularConfigurationError(
                    f"J J^T is singular at q7={q7.tolist()} (sigma_min/sigma_max = "
                    f"{sigma[-1] / sigma[0]:.2e} < rcond={rcond:g}); use method='dls'"
                )
            return self._eval("inverse_velocity", q7, pdot)[0].ravel()
        if sigma[-1] < damping:
            warnings.warn(
                f"near a singular configuration (sigma_min(J) = {sigma[-1]:.2e} < "
                f"damping = {damping:g}): the damped solution does not achieve pdot "
                "exactly",
                SingularityWarning,
                stacklevel=2,
            )
        return self._eval("inverse_velocity_dls", q7, pdot, damping)[0].ravel()
