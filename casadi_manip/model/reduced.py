"""A wheeled robot's dynamics in the coordinates whose rates are its pseudo-velocities, for
identification from the logs of its wheels and arm.

A :class:`~casadi_manip.model.wheeled.WheeledRobot`'s pseudo-velocities ``nu`` are the rates of
joints it has: its independent wheels and its arm joints.  Their positions ``theta`` (wheel
angles, arm joint positions) are what its encoders log, and ``theta' = nu``.  On a level floor
(gravity along the yaw axis) the reduced dynamics do not depend on the base's pose ``x, y,
yaw``: a drive seen from the chassis is the same wherever it stands and however it is turned.
So they are a function of ``theta`` alone::

    Mr(q(theta)) nu' + hr(q(theta), nu) = u,        u = Br tau

with ``q(theta)`` the robot's joint positions at the origin of the floor, heading along its
``x`` (the base's pose zero), the independent wheels and the arm at ``theta`` and a dependent
wheel (the fourth of an :class:`~casadi_manip.model.wheeled.Omnidirectional` base) at the angle
its constant rolling relation gives (its rate is a fixed combination of the others').  They are
linear in the inertial parameters ``p``: ``u = Yr(theta, nu, nu') p + u_a``, with the reduced
regressor ``Yr = G^T Y(q, G nu, G nu' + G' nu)`` (``Y`` the robot's regressor, ``G`` the
velocity map, ``G' nu`` its derivative along the motion, by automatic differentiation) and
``u_a`` the rotors' constant armature, if any.

:class:`ReducedModel` is these dynamics as a dynamics model with a robot's names and
arguments, so that the identification (:func:`casadi_manip.analysis.identification.identify`),
the joint-space control laws and the payload study run on a wheeled robot unchanged: its
coordinates are ``theta`` and its "torques" the generalized forces ``u``.  For a
:class:`~casadi_manip.model.wheeled.DifferentialDrive` ``Br`` is the identity (``u`` are the
wheels' and the arm's torques); for an omnidirectional base ``u = Br tau`` folds the four wheel
torques onto the three independent wheels (:meth:`ReducedModel.generalized_forces`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._checks import as_instance, as_real_array, as_vector
from .dynamics import DynamicsModel
from .lagrangian import assemble
from .robot import fixed_parameter_indices

if TYPE_CHECKING:
    from .wheeled import WheeledRobot

__all__ = ["LEVEL_TOLERANCE", "ReducedModel"]

#: The largest sine of the angle between gravity and the yaw axis for which the floor is level
#: (and the reduced dynamics independent of the base's pose).
LEVEL_TOLERANCE = 1e-9

#: The robot's attributes that the reduced model shares: its inertial parameters and their names.
_SHARED = (
    "name",
    "bodies",
    "n_params",
    "parameter_names",
    "n_body_params",
    "joint_parameter_names",
    "nonnegative_joint_parameters",
    "joint_parameter_scales",
    "joint_model",
    "coulomb_eps",
    "joint_tables",
    "with_parameters",
)


class ReducedModel(DynamicsModel):
    """A wheeled robot's reduced dynamics in the coordinates ``theta`` whose rates are its
    pseudo-velocities (module docstring): a dynamics model of ``n_dof = wheeled.n_nu``
    coordinates, with every Function and numpy method of a robot's
    (:class:`~casadi_manip.model.dynamics.DynamicsModel`, ``q, qd, qdd, tau`` standing for
    ``theta, nu, nu', u``), so that the identification, the joint-space control laws and their
    simulations run on a wheeled robot unchanged.

    Build it with :attr:`WheeledRobot.reduced <casadi_manip.model.wheeled.WheeledRobot.reduced>`
    (once per wheeled robot).

    * ``mass_matrix`` is ``Mr``, ``gravity_vector`` ``G^T g``, ``joint_torque`` the joint
      model's ``G^T tau_f(G nu)``, ``coriolis_vector`` the rest of ``hr`` (``G^T (M G' nu + C
      G nu)``); ``inverse_dynamics`` is ``Mr nu' + hr + (J G)^T F`` and ``regressor`` its
      Jacobian in ``p``, the reduced regressor ``Yr = G^T Y(q, G nu, G nu' + G' nu)``.
    * The tool and its wrench are in the chassis frame (the base's pose zero):
      ``tool_position(theta)`` is where the tool is relative to the chassis, ``wrench_jacobian``
      ``J G`` with the robot's tool Jacobian ``J``.
    * ``joint_positions(q) -> q_robot`` is ``q(theta)``.

    Attributes
    ----------
    wheeled : WheeledRobot
    robot : Robot
        The wheeled robot's robot (whose parameters are identified).
    n_dof : int
        The number of coordinates, ``wheeled.n_nu``.
    joint_names : tuple of str
        The joints of ``theta``: ``wheeled.pseudo_velocity_names``.
    coordinate_joints : tuple of Joint
        Those joints of the robot.
    lower, upper : ndarray
        Their limits.
    wheel_coordinates : tuple of int
        The indices of the wheels in ``theta``.
    fixed_bodies : tuple of int
        The bodies whose parameters the identification keeps at the prior: the robot's
        (:attr:`Robot.fixed_bodies <casadi_manip.model.robot.Robot.fixed_bodies>`) and the
        links of the base's ``x`` and ``y`` joints where they are massless (a planar joint has
        none).
    chart_joint_parameters : tuple of int
        The indices in ``p`` of the joint model's terms on the base's pose joints (``x``, ``y``,
        ``yaw``, whose rates the wheels' determine) and the robot's
        (:attr:`~casadi_manip.model.robot.Robot.chart_joint_parameters`): kept at the prior.
    fixed_parameters : tuple of int
        The indices in ``p`` kept at the prior: those of ``fixed_bodies`` and
        ``chart_joint_parameters``.
    input_matrix : ndarray, shape (n_dof, wheeled.n_act)
        ``Br``: ``u = Br tau``.
    actuated_names : tuple of str
        The torques ``tau``: ``wheeled.actuated_names``.

    The parameters (``n_params``, ``parameter_names``, ``inertial_parameters()``, the joint
    model's attributes) and the tools are the robot's.

    Raises
    ------
    ValueError
        When gravity is not along the base's yaw axis (a tilted floor: the dynamics then depend on
        the base's pose, which the coordinates leave out).

    Examples
    --------
    ``wheeled.reduced.functions["regressor"]`` is the reduced regressor, and
    ``identify(wheeled, t, theta, u)`` (``casadi_manip.analysis.identification``) identifies
    the robot's parameters from logs of ``theta`` and ``u`` (docs/mobile.md).
    """

    def __init__(self, wheeled: WheeledRobot) -> None:
        from .wheeled import WheeledRobot

        self.wheeled = wheeled = as_instance(wheeled, WheeledRobot, "wheeled")
        self.robot = robot = wheeled.robot
        self._check_level()
        names = robot.joint_names
        self.joint_names = wheeled.pseudo_velocity_names
        self.actuated_names = wheeled.actuated_names
        self.input_matrix = wheeled.input_matrix
        index = [names.index(n) for n in self.joint_names]
        self.coordinate_joints = tuple(robot.coordinate_joints[i] for i in index)
        self.lower, self.upper = robot.lower[index], robot.upper[index]
        self.n_dof = n = len(index)
        # the links of the base's x and y joints, massless in a planar joint's chart, stay so
        tree = {j.name: k for k, j in enumerate(robot.joints)}
        p0 = robot.inertial_parameters()
        carried = [tree[b] for b in wheeled.base.base[:2]]
        massless = {k for k in carried if not np.any(p0[10 * k : 10 * k + 10])}
        self.fixed_bodies = tuple(sorted(set(robot.fixed_bodies) | massless))
        # the joint model's terms on the base's pose joints: the wheels' rates determine theirs
        on_base = robot.joint_parameter_indices(wheeled.base.base)
        self.chart_joint_parameters = tuple(sorted(set(robot.chart_joint_parameters) | set(on_base)))
        self.fixed_parameters = fixed_parameter_indices(self.fixed_bodies, self.chart_joint_parameters)
        self.wheel_coordinates = tuple(k for k, j in enumerate(self.joint_names) if j in wheeled.base.wheels)
        self._index = index
        # q(theta) = Q theta: the base's rows zero, the wheels' and the arm's those of G at the
        # pose zero (constant: a wheel's rate is a fixed combination of the independent ones).
        G0 = wheeled.velocity_map(np.zeros(robot.n_dof))
        Q = G0.copy()
        Q[[names.index(b) for b in wheeled.base.base], :] = 0.0
        theta, nu = ca.SX.sym("q", n), ca.SX.sym("qd", n)
        p = ca.SX.sym("p", robot.n_params)
        # built at a symbolic q (the derivative along the motion needs one), then q = Q theta
        qs, q = ca.SX.sym("q_robot", robot.n_dof), ca.DM(Q) @ theta
        wf, rf = wheeled.functions, robot.functions
        G = wf["velocity_map"](qs)
        rates = G @ nu
        F0 = ca.DM.zeros(robot.n_wrench)
        gravity = G.T @ rf["gravity_vector"](qs, p)
        joint = G.T @ rf["joint_torque"](rates, p)
        D = wf["mass_matrix"](qs, p)
        pieces = ca.substitute(
            [
                D,
                wf["bias"](qs, nu, F0, p) - gravity - joint,  # the reduced C nu (G^T M Gdot nu in it)
                gravity,
                joint,
                rf["wrench_jacobian"](qs) @ G,  # the tool wrench acts through J G
                rf["energy"](qs, rates, p)[1],
                rf["tool_position"](qs),
            ],
            [qs],
            [q],
        )
        D, Cqd, gravity, joint, J, U, tool = pieces
        self.n_dof = n
        self.model = robot.model
        self.name = robot.name
        self.parameter_names = robot.parameter_names
        self.tool, self.tools, self.tool_names = robot.tool, robot.tools, robot.tool_names
        self.controller_defaults = {}
        self._p0 = robot.inertial_parameters()
        self._arguments = {"wheeled": wheeled}
        self._build_dynamics(
            assemble(theta, nu, p, 0.5 * ca.dot(nu, D @ nu), U, D, Cqd, gravity, J, joint=joint),
            tool,
        )
        self.functions["joint_positions"] = ca.Function("joint_positions", [theta], [q], ["q"], ["q_robot"])

    @property
    def q_home(self) -> np.ndarray:
        """The robot's :attr:`~casadi_manip.model.robot.Robot.q_home` at the joints of ``theta``."""
        return self.robot.q_home[self._index]

    def _check_level(self) -> None:
        """``ValueError`` unless gravity lies along the yaw axis (``LEVEL_TOLERANCE``)."""
        robot, base = self.robot, self.wheeled.base
        joints = {j.name: j for j in robot.joints}
        jx, jy, jyaw = (joints[b] for b in base.base)
        R2, R3 = jy.origin[:3, :3], jyaw.origin[:3, :3]
        axis = robot.base[:3, :3] @ jx.origin[:3, :3] @ R2 @ R3 @ jyaw.axis
        g = np.asarray(robot.gravity, dtype=float)
        norm = float(np.linalg.norm(g))
        if norm > 0 and np.linalg.norm(np.cross(axis / np.linalg.norm(axis), g / norm)) > LEVEL_TOLERANCE:
            raise ValueError(
                f"wheeled: gravity {g.tolist()} is not along the yaw axis of {jyaw.name!r} "
                f"({np.round(axis, 12).tolist()}): on a tilted floor the reduced dynamics depend on the base's "
                "pose, which the wheel and arm coordinates leave out"
            )

    def __getattr__(self, name: str) -> Any:
        if name in _SHARED:
            return getattr(self.robot, name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def __repr__(self) -> str:
        return f"ReducedModel({self.wheeled!r})"

    def random_configuration(self, rng: np.random.Generator) -> np.ndarray:
        """The robot's :meth:`~casadi_manip.model.robot.Robot.random_configuration` at the
        joints of ``theta``.

        Parameters
        ----------
        rng : numpy.random.Generator
            The random generator.
        """
        return self.robot.random_configuration(rng)[self._index]

    def joint_positions(self, theta: ArrayLike) -> np.ndarray:
        """The robot's joint positions ``q(theta)`` (the base's pose zero), shape ``(robot.n_dof,)``.

        Parameters
        ----------
        theta : array_like, shape (n_dof,)
            The positions of the wheels and the arm (``joint_names``) [rad, m].
        """
        return np.array(self.functions["joint_positions"](as_vector(theta, self.n_dof, "theta"))).ravel()

    def generalized_forces(self, tau: ArrayLike) -> np.ndarray:
        """``u = Br tau`` of torques logged at the samples, shape ``(N, n_dof)``.

        Parameters
        ----------
        tau : array_like, shape (N, n_act)
            The torques of every wheel and arm joint (``actuated_names``), one row per sample.
        """
        arr = as_real_array(tau, "tau", f"a real array of shape (N, {len(self.actuated_names)})")
        if arr.ndim != 2 or arr.shape[1] != len(self.actuated_names):
            raise ValueError(
                f"tau must have shape (N, {len(self.actuated_names)}) (one column per wheel and arm joint: "
                f"{', '.join(self.actuated_names)}), got {arr.shape}"
            )
        return arr @ self.input_matrix.T
