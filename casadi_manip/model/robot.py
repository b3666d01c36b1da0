"""Robot: any kinematic tree of rigid bodies, its dynamics by recursive algorithms.

A :class:`Robot` is built from a URDF (:meth:`Robot.from_urdf`), a DH table
(:meth:`Robot.from_dh`) or its joints and bodies directly.  Its dynamics come from
the recursive Newton-Euler algorithm (inverse dynamics, the bias terms), the
composite-rigid-body algorithm (the mass matrix) and, from :data:`ABA_FROM` joints on,
the articulated-body algorithm (forward dynamics) on CasADi SX, with the inertial
parameters ``p`` (10 per body, Pinocchio's order) as a symbolic input of every
dynamics Function; the numpy methods bind them to the nominal values.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._checks import NumericalError, as_array, as_vector
from .dh import dh_tree
from .dynamics import DynamicsModel
from .lagrangian import assemble, spd_solve
from .parameters import read_toml
from .rnea import aba, crba, forward_kinematics, kinetic_potential_energy, rnea, tool_load
from .tree import N_BODY_PARAMETERS, PARAMETER_NAMES, Body, Joint, Tool, as_items, body_from_parameters
from .urdf import parse_urdf, to_urdf

__all__ = ["Robot"]

_GRAVITY = (0.0, 0.0, -9.81)
#: From this many joints on, forward dynamics use the articulated-body algorithm (O(n));
#: below, the mass matrix (compact CRBA) and its LDL^T solve with the bias of one RNEA
#: pass, which generate fewer operations there.  Measured on the serial chains of
#: ``benchmarks/scaling.py`` with the parameters bound and no wrench, CRBA + LDL^T against
#: ABA: 735 / 933 at 4 joints, 1921 / 2148 at 7, 2898 / 2958 at 9, 3448 / 3363 at 10,
#: 4683 / 4173 at 12.
ABA_FROM = 10


def _geometric_jacobian(T: ca.SX, q: ca.SX) -> ca.SX:
    """``[v; omega]`` (world axes) of the frame ``T(q)`` with respect to ``q``, by AD."""
    qd = ca.SX.sym("qd_aux", q.numel())
    R = T[0:3, 0:3]
    W = ca.reshape(ca.jtimes(ca.vec(R), q, qd), 3, 3) @ R.T
    omega = ca.vertcat(W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]) / 2
    return ca.vertcat(ca.jacobian(T[0:3, 3], q), ca.jacobian(omega, qd))


class Robot(DynamicsModel):
    """A robot: a kinematic tree of joints and rigid bodies, with its dynamics as named
    CasADi Functions of the inertial parameters.

    Parameters
    ----------
    name : str
    joints : sequence of Joint
        The movable joints in Pinocchio's order: every parent before its children.
    bodies : sequence of Body
        One per joint: the rigid body it moves (fixed children already merged).
    tool : Tool, optional
        Where the tool frame and the external wrench sit (default: the last joint's frame).
    gravity : array_like, shape (3,)
        Gravitational acceleration in world axes (default ``(0, 0, -9.81)``).
    base : array_like, shape (4, 4), optional
        World placement of the base (default identity).

    Raises
    ------
    ValueError
        For a malformed tree (parent after child, duplicate names, bodies and joints of
        different counts) or a mass matrix that is singular, naming the joints that move
        no inertia.

    Examples
    --------
    >>> import numpy as np, casadi_manip as cm
    >>> robot = cm.Robot.from_dh([dict(a=1.0, alpha=0.0, d=0.0), dict(a=1.0, alpha=0.0, d=0.0)],
    ...                          masses=[1.0, 1.0])
    >>> robot.n_dof, robot.n_params
    (2, 20)
    >>> D = robot.mass_matrix([0.0, 0.0])
    >>> bool(np.allclose(D, D.T)), robot.functions["mass_matrix"].name_in()
    (True, ['q', 'p'])
    """

    def __init__(self, name: str, joints: Sequence[Joint], bodies: Sequence[Body], tool: Tool | None = None,
                 gravity: ArrayLike = _GRAVITY, base: ArrayLike | None = None) -> None:
        if not isinstance(name, str) or not name:
            raise ValueError(f"name must be a non-empty string, got {name!r}")
        joints, bodies = as_items(joints, "joints"), as_items(bodies, "bodies")
        if not joints:
            raise ValueError("a robot needs at least one movable joint")
        for i, j in enumerate(joints):
            if not isinstance(j, Joint):
                raise ValueError(f"joints[{i}] must be a casadi_manip Joint, got {type(j).__name__}")
            if j.parent >= i:
                raise ValueError(f"joint {j.name!r}: its parent ({j.parent}) must come before it (index {i}); "
                                 "joints are in depth-first order")
        names = [j.name for j in joints]
        if len(set(names)) != len(names):
            raise ValueError(f"joint names must be unique, got {names}")
        if len(bodies) != len(joints) or not all(isinstance(b, Body) for b in bodies):
            raise ValueError(f"bodies must be {len(joints)} casadi_manip Body objects, one per joint")
        if tool is None:
            tool = Tool(bodies[-1].name, len(joints) - 1)
        if not isinstance(tool, Tool) or not -1 <= tool.joint < len(joints):
            raise ValueError(f"tool must be a casadi_manip Tool on a joint of this robot, got {tool!r}")
        self.name = name
        self.model = name
        self.joints, self.bodies, self.tool = joints, bodies, tool
        self.gravity = as_vector(gravity, 3, "gravity")
        self.base = np.eye(4) if base is None else np.array(as_array(base, (4, 4), "base"))
        self.n_dof = len(joints)
        self.joint_names = tuple(names)
        self.parameter_names = tuple(f"{n}_{b.name}" for b in bodies for n in PARAMETER_NAMES)
        self._p0 = np.concatenate([b.parameters() for b in bodies])
        self.lower = np.array([j.lower for j in joints])
        self.upper = np.array([j.upper for j in joints])
        self.velocity_limit = np.array([j.velocity for j in joints])
        self.effort_limit = np.array([j.effort for j in joints])
        self.controller_defaults: dict = {}
        self._compiled = None
        self._build()
        self._check_mass_matrix()

    # ----------------------------------------------------------------- building
    def _build(self) -> None:
        n = self.n_dof
        q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
        p = ca.SX.sym("p", N_BODY_PARAMETERS * n)
        js, g, base = self.joints, self.gravity, self.base
        frames = forward_kinematics(js, q, base)
        tool_T = (ca.DM(base) if self.tool.joint < 0 else frames[self.tool.joint]) @ ca.DM(self.tool.placement)
        if self.tool.joint < 0:
            tool_T = ca.SX(tool_T)
        D = crba(js, q, p)
        G = rnea(js, q, None, None, p, g, base)
        Cqd = rnea(js, q, qd, None, p, np.zeros(3), base)
        T, U = kinetic_potential_energy(js, q, qd, p, g, base)
        J = _geometric_jacobian(tool_T, q)

        def recursive(qdd, tau, F):
            """Inverse dynamics in one RNEA pass, forward by ABA (or CRBA + LDL^T when small);
            the wrench enters the recursions as a load on the tool's body, not through J^T."""
            load = tool_load(frames, self.tool.joint, self.tool.placement, F)
            inverse = rnea(js, q, qd, qdd, p, g, base, load)
            if n >= ABA_FROM:
                forward = aba(js, q, qd, tau, p, g, base, load)
            else:
                # The bias C qd + G + J^T F in one RNEA pass with the wrench as a load:
                # cheaper than the three terms apart (357 against 513 operations on the
                # paper's robot, 1003 against 1738 on the UR5).
                forward = spd_solve(D, tau - rnea(js, q, qd, None, p, g, base, load))
            return forward, inverse

        self._tool_T = tool_T
        self._frames = frames
        self._build_dynamics(assemble(q, qd, p, T, U, D, Cqd, G, J, recursive), tool_T[0:3, 3])
        self._add("tool_transform", [q], [tool_T], ["q"], ["T"])

    def _check_mass_matrix(self) -> None:
        """Refuse a robot whose mass matrix is singular (a joint that moves no inertia)."""
        rng = np.random.default_rng(0)
        for q in (self.q_home, self.random_configuration(rng)):
            D = self.mass_matrix(q)
            scale = max(1e-300, float(np.abs(D).max()))
            eig = np.linalg.eigvalsh(D)
            if eig.min() > 1e-12 * scale:
                continue
            idle = [self.joint_names[i] for i in range(self.n_dof) if D[i, i] <= 1e-12 * scale]
            if idle:
                raise ValueError(f"the mass matrix is singular: joint(s) {idle} move no mass or inertia about "
                                 "their axis; give the bodies they move inertial data")
            raise ValueError(f"the mass matrix is singular at q = {np.round(q, 6).tolist()} (smallest eigenvalue "
                             f"{eig.min():.3g} of {eig.max():.3g}): two joints move the same inertia only")

    # --------------------------------------------------------------- defaults
    @property
    def q_home(self) -> np.ndarray:
        """A home configuration: the middle of each finite joint range, else 0 (clipped)."""
        finite = np.isfinite(self.lower) & np.isfinite(self.upper)
        mid = np.zeros(self.n_dof)
        mid[finite] = 0.5 * (self.lower[finite] + self.upper[finite])
        return np.clip(mid, self.lower, self.upper)

    def random_configuration(self, rng: np.random.Generator) -> np.ndarray:
        """A configuration drawn uniformly within the joint limits (``[-pi, pi]`` where a
        revolute joint has none, ``[-1, 1]`` m for a prismatic one).

        Parameters
        ----------
        rng : numpy.random.Generator
            The random generator.
        """
        default = np.array([math.pi if j.kind == "revolute" else 1.0 for j in self.joints])
        lo = np.where(np.isfinite(self.lower), self.lower, -default)
        hi = np.where(np.isfinite(self.upper), self.upper, default)
        return rng.uniform(lo, hi)

    # ---------------------------------------------------------- constructors
    @classmethod
    def from_urdf(cls, source: str | Path, tool: str | None = None) -> Robot:
        """The robot of a URDF file or XML string; see :func:`casadi_manip.model.urdf.parse_urdf`.

        ``tool`` names the link where the tool frame and the external wrench sit.

        Parameters
        ----------
        source : str or Path
            A URDF file or its XML text.
        tool : str, optional
            The link of the tool; default the last link.
        """
        return cls(**parse_urdf(source, tool=tool))

    @classmethod
    def from_dh(cls, rows, convention: str = "standard", *, name: str = "dh_robot", masses=None, bodies=None,
                base=None, gravity: ArrayLike = _GRAVITY, tool: str = "tool") -> Robot:
        """The robot of a DH table; see :func:`casadi_manip.model.dh.dh_tree`.

        Parameters
        ----------
        rows : sequence of DHRow
            The DH table, one row per joint.
        convention : {"standard", "modified"}
            The DH convention of the rows.
        name : str
            The robot's name.
        masses : sequence of float, optional
            A mass per link [kg] (uniform rods); or give ``bodies``.
        bodies : sequence of Body, optional
            The links' inertial data.
        base : Rail, optional
            A rail the chain rides on; default a fixed base.
        gravity : array_like, shape (3,)
            Gravity in world axes [m/s^2].
        tool : str
            Name of the tool frame.
        """
        return cls(**dh_tree(rows, convention, name=name, masses=masses, bodies=bodies, base=base, tool=tool),
                   gravity=gravity)

    def with_parameters(self, p: ArrayLike) -> Robot:
        """The same robot with other inertial parameters ``p`` (10 per body); ``ValueError``
        if a body's parameters are not physical (negative mass, inertia not positive
        semidefinite).

        Parameters
        ----------
        p : array_like, shape (n_params,)
            The new inertial parameters.
        """
        p = as_vector(p, self.n_params, "p")
        k = N_BODY_PARAMETERS
        try:
            bodies = [body_from_parameters(b.name, p[k * i:k * i + k]) for i, b in enumerate(self.bodies)]
            return Robot(self.name, self.joints, bodies, self.tool, self.gravity, self.base)
        except NumericalError as exc:
            raise NumericalError(f"p does not describe a valid robot: {exc}", exc.function, exc.inputs) from None
        except ValueError as exc:
            raise ValueError(f"p does not describe a valid robot: {exc}") from None

    def parameters_from_toml(self, path: str | Path) -> np.ndarray:
        """The nominal ``p`` with the entries of a TOML file's ``[parameters]`` table
        replaced; the keys are :attr:`parameter_names` (``m_<body>``, ``mcx_<body>``, ...).

        Parameters
        ----------
        path : str or Path
            The TOML file.
        """
        data = read_toml(path)
        table = data.get("parameters", data)
        if not isinstance(table, dict):
            raise ValueError(f"{path}: [parameters] must be a table of name = value")
        unknown = sorted(set(table) - set(self.parameter_names))
        if unknown:
            raise ValueError(f"{path}: unknown parameter(s) {unknown}; this robot's are "
                             f"{list(self.parameter_names)}")
        p = self.inertial_parameters()
        for name, value in table.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{path}: parameter {name} must be a number, got {value!r}")
            p[self.parameter_names.index(name)] = float(value)
        return p

    def to_urdf(self, regularize: float | None = None) -> str:
        """A URDF of this robot; see :func:`casadi_manip.model.urdf.to_urdf`.

        Parameters
        ----------
        regularize : float, optional
            Make every inertia acceptable to MuJoCo with this margin [kg m^2]; default as they are.
        """
        return to_urdf(self, regularize=regularize)

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, n_dof={self.n_dof}, joints={list(self.joint_names)})"

    # ------------------------------------------------------------------ calling
    def tool_transform(self, q: ArrayLike) -> np.ndarray:
        """World transform of the tool frame, shape ``(4, 4)``.

        Parameters
        ----------
        q : array_like, shape (n_dof,)
            Joint positions [rad or m].
        """
        return self._eval("tool_transform", self._q(q))[0]
