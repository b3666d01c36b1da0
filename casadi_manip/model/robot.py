"""Robot: any kinematic tree of rigid bodies, its dynamics by recursive algorithms.

A :class:`Robot` is built from a URDF (:meth:`Robot.from_urdf`), a DH table
(:meth:`Robot.from_dh`) or its joints and bodies directly.  Its dynamics come from
the recursive Newton-Euler algorithm (inverse dynamics, the bias terms), the
composite-rigid-body algorithm (the mass matrix) and, from :data:`ABA_FROM` joints on,
the articulated-body algorithm (forward dynamics) on CasADi SX, with the inertial
parameters ``p`` (10 per body, Pinocchio's order) as a symbolic input of every
dynamics Function; the numpy methods bind them to the nominal values.

Building the Functions costs time and memory that grow as the square of the number of
joints (:func:`build_cost`), so a robot of more than :data:`MAX_JOINTS` joints is refused
before anything is built unless ``max_joints`` allows it, and the memory is checked up
front in every case.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._budget import check_memory, format_bytes
from .._checks import NumericalError, as_array, as_float, as_int, as_vector
from .dh import Rail, dh_tree
from .dynamics import DynamicsModel
from .kinematics import geometric_jacobian
from .lagrangian import assemble, spd_solve
from .parameters import parameter_table, read_toml
from .rnea import aba, crba, forward_kinematics, kinetic_potential_energy, rnea, tool_load
from .tree import N_BODY_PARAMETERS, PARAMETER_NAMES, Body, Joint, Tool, as_items, body_from_parameters
from .urdf import parse_urdf, to_urdf

__all__ = ["MAX_JOINTS", "PhysicalReport", "Robot", "build_cost"]

_GRAVITY = (0.0, 0.0, -9.81)
#: From this many joints on, forward dynamics use the articulated-body algorithm (O(n));
#: below, the mass matrix (compact CRBA) and its LDL^T solve with the bias of one RNEA
#: pass, which generate fewer operations there.  Measured on the serial chains of
#: ``benchmarks/scaling.py`` with the parameters bound and no wrench, CRBA + LDL^T against
#: ABA: 735 / 933 at 4 joints, 1921 / 2148 at 7, 2898 / 2958 at 9, 3448 / 3363 at 10,
#: 4683 / 4173 at 12.
ABA_FROM = 10
#: Most joints a :class:`Robot` is built with unless its ``max_joints`` says otherwise.  The
#: cost of building its Functions grows as the square of the joints (:func:`build_cost`):
#: about 2.5 million expression nodes and 0.3 GB at 60 joints, which take 10 to 30 s to
#: build; 28 million nodes, 3.6 GB and many minutes at 200.
MAX_JOINTS = 64
#: Expression nodes of a robot's Functions per squared joint: 590 to 650 measured on serial
#: chains of 30 to 90 joints (the linearization is nearly all of it), rounded up; a tree of
#: the same joints has fewer.
_NODES_PER_SQUARED_JOINT = 700
#: Memory per expression node while the Functions are built [bytes]: about 105 measured,
#: rounded up.
_BYTES_PER_NODE = 128
#: A mass matrix whose smallest eigenvalue is at most this share of its largest entry is
#: refused when the robot is built (singular or ill-conditioned).
_SINGULAR = 1e-12


def build_cost(n_joints: int) -> tuple[int, int]:
    """``(nodes, bytes)``: an upper estimate of the expression nodes of a robot's Functions and
    of the memory that building them takes, for ``n_joints`` joints (a serial chain; a
    tree has fewer nodes).  Both grow as ``n_joints**2``.

    Parameters
    ----------
    n_joints : int
        The number of movable joints.
    """
    n = as_int(n_joints, "n_joints")
    nodes = _NODES_PER_SQUARED_JOINT * n * n
    return nodes, nodes * _BYTES_PER_NODE


def _check_build_size(n: int, max_joints: int) -> None:
    """Refuse a robot of ``n`` joints beyond ``max_joints``, or whose build would not fit in memory."""
    nodes, nbytes = build_cost(n)
    if n > max_joints:
        raise ValueError(
            f"a robot of {n} joints is more than max_joints={max_joints} (MAX_JOINTS is {MAX_JOINTS}): building "
            f"its dynamics would create about {nodes / 1e6:.3g} million expression nodes and need about "
            f"{format_bytes(nbytes)} of memory, growing as the square of the number of joints (60 joints take "
            f"10 to 30 s); pass max_joints={n} (--max-joints {n} on the command line) to build it anyway, or "
            "model fewer joints (a fixed joint for each that does not move)"
        )
    check_memory(
        nbytes,
        f"a robot of {n} joints",
        hint="its dynamics grow as the square of the number of joints; model fewer joints",
    )


@dataclasses.dataclass(frozen=True)
class PhysicalReport:
    """Whether every body of a robot is a real rigid body (:meth:`Robot.is_physical`).

    Attributes
    ----------
    physical : bool
        True when no body's inertia has a violation; the report's truth value.
    violations : tuple of (str, str)
        ``(body name, violation)`` pairs, from
        :func:`~casadi_manip.model.tree.inertia_violations`.
    """

    physical: bool
    violations: tuple[tuple[str, str], ...]

    def __bool__(self) -> bool:
        return self.physical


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
    max_joints : int
        The most joints accepted (default :data:`MAX_JOINTS`): the cost of building the
        dynamics grows as the square of the joints (:func:`build_cost`).

    Raises
    ------
    ValueError
        For a malformed tree (parent after child, duplicate names, bodies and joints of
        different counts), more joints than ``max_joints`` or than the memory holds
        (before anything is built), or a mass matrix that is singular or ill-conditioned:
        naming the joints that move no inertia where that is the cause, else giving its
        reciprocal condition.

    Notes
    -----
    A robot pickles (to Dask workers, to a file) as its joints, bodies, tool, gravity and
    base, and is built again from them when unpickled: bitwise the same results.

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

    def __init__(
        self,
        name: str,
        joints: Sequence[Joint],
        bodies: Sequence[Body],
        tool: Tool | None = None,
        gravity: ArrayLike = _GRAVITY,
        base: ArrayLike | None = None,
        *,
        max_joints: int = MAX_JOINTS,
    ) -> None:
        if not isinstance(name, str) or not name:
            raise ValueError(f"name must be a non-empty string, got {name!r}")
        max_joints = as_int(max_joints, "max_joints")
        joints, bodies = as_items(joints, "joints"), as_items(bodies, "bodies")
        if not joints:
            raise ValueError("a robot needs at least one movable joint")
        _check_build_size(len(joints), max_joints)
        for i, j in enumerate(joints):
            if not isinstance(j, Joint):
                raise ValueError(f"joints[{i}] must be a casadi_manip Joint, got {type(j).__name__}")
            if j.parent >= i:
                raise ValueError(
                    f"joint {j.name!r}: its parent ({j.parent}) must come before it (index {i}); "
                    "joints are in depth-first order"
                )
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
        self._arguments = {
            "name": name,
            "joints": joints,
            "bodies": bodies,
            "tool": tool,
            "gravity": self.gravity.copy(),
            "base": self.base.copy(),
            "max_joints": max_joints,
        }
        self._build()
        self._check_mass_matrix()

    # ----------------------------------------------------------------- building
    def _build(self) -> None:
        n = self.n_dof
        q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
        p = ca.SX.sym("p", N_BODY_PARAMETERS * n)
        js, g, base = self.joints, self.gravity, self.base
        frames = forward_kinematics(js, q, base)
        tool_T: ca.SX = (
            ca.SX(ca.DM(base) @ ca.DM(self.tool.placement))
            if self.tool.joint < 0
            else frames[self.tool.joint] @ ca.DM(self.tool.placement)
        )
        D = crba(js, q, p)
        G = rnea(js, q, None, None, p, g, base)
        Cqd = rnea(js, q, qd, None, p, np.zeros(3), base)
        T, U = kinetic_potential_energy(js, q, qd, p, g, base)
        J = geometric_jacobian(tool_T, q)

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
        """Refuse a robot whose mass matrix is singular or ill-conditioned at the home
        configuration or a random one (smallest eigenvalue at most :data:`_SINGULAR` of the
        largest entry), saying why (:meth:`_why_singular`)."""
        rng = np.random.default_rng(0)
        for q in (self.q_home, self.random_configuration(rng)):
            try:
                D = self.mass_matrix(q)
            except NumericalError:
                raise ValueError(
                    f"the mass matrix overflows at q = {q.tolist()}, a configuration within the joint "
                    "limits: the limits or the inertial data are too large"
                ) from None
            eig = np.linalg.eigvalsh(D)
            if eig.min() <= _SINGULAR * max(1e-300, float(np.abs(D).max())):
                raise ValueError(self._why_singular(q, D, eig))

    def _why_singular(self, q: np.ndarray, D: np.ndarray, eig: np.ndarray) -> str:
        """Why ``D = D(q)`` (eigenvalues ``eig``) is refused, saying only what is true: the
        joints that move no mass or inertia about their axis (their ``D_ii`` is zero up to the
        rounding of the terms it sums), or inertias too far apart in size (``D`` scaled to a
        unit diagonal is well-conditioned), else the reciprocal condition alone."""
        e = self.eom
        Y = np.array(ca.Function("diagonal_terms", [e.q, e.p], [ca.jacobian(ca.diag(e.D), e.p)])(q, self._p0))
        d, terms = np.diag(D), np.abs(Y) @ np.abs(self._p0)
        at = f"at q = {np.round(q, 6).tolist()}"
        idle = [self.joint_names[i] for i in range(self.n_dof) if d[i] <= _SINGULAR * terms[i]]
        if idle:
            return (
                f"the mass matrix is singular {at}: joint(s) {idle} move no mass or inertia about their axis; "
                "give the bodies they move inertial data"
            )
        rcond = max(float(eig.min()), 0.0) / float(eig.max()) if eig.max() > 0 else 0.0
        condition = f"(reciprocal condition {rcond:.3g}, at most {_SINGULAR:g})"
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            s = 1.0 / np.sqrt(d)
            unit = np.linalg.eigvalsh(D * s[:, None] * s[None, :]) if np.all(np.isfinite(s)) else np.zeros(1)
        if unit.min() > _SINGULAR * unit.max():
            lo, hi = int(np.argmin(d)), int(np.argmax(d))
            return (
                f"the mass matrix is ill-conditioned {at} {condition}: the inertia joint "
                f"{self.joint_names[lo]!r} moves (D = {d[lo]:.3g}) is {d[lo] / d[hi]:.3g} of the inertia joint "
                f"{self.joint_names[hi]!r} moves (D = {d[hi]:.3g}), more orders of magnitude apart than floating "
                "point resolves; give the bodies inertial data of comparable size, or make the joint of the "
                "smaller a fixed one"
            )
        return (
            f"the mass matrix is singular or ill-conditioned {at} {condition}: some joints move (nearly) the "
            "same inertia only, such as parallel joints carrying the same bodies"
        )

    # --------------------------------------------------------------- defaults
    @property
    def q_home(self) -> np.ndarray:
        """A home configuration: the middle of each finite joint range, else 0 (clipped)."""
        finite = np.isfinite(self.lower) & np.isfinite(self.upper)
        mid = np.zeros(self.n_dof)
        mid[finite] = 0.5 * self.lower[finite] + 0.5 * self.upper[finite]  # no overflow at +-1e308
        return np.clip(mid, self.lower, self.upper)

    def random_configuration(self, rng: np.random.Generator) -> np.ndarray:
        """A configuration drawn uniformly within the joint limits (``[-pi, pi]`` where a
        revolute joint has none, ``[-1, 1]`` m for a prismatic one; also where the range is
        wider than the largest float, such as ``+-1e308``, an exporter's "no limit").

        Parameters
        ----------
        rng : numpy.random.Generator
            The random generator.
        """
        default = np.array([math.pi if j.kind == "revolute" else 1.0 for j in self.joints])
        lo = np.where(np.isfinite(self.lower), self.lower, -default)
        hi = np.where(np.isfinite(self.upper), self.upper, default)
        with np.errstate(over="ignore"):
            unbounded = ~np.isfinite(hi - lo)
        return rng.uniform(np.where(unbounded, -default, lo), np.where(unbounded, default, hi))

    # ---------------------------------------------------------- constructors
    @classmethod
    def from_urdf(
        cls,
        source: str | Path,
        tool: str | None = None,
        *,
        max_joints: int = MAX_JOINTS,
        regularize: float | None = None,
    ) -> Robot:
        """The robot of a URDF file or XML string; see :func:`casadi_manip.model.urdf.parse_urdf`.

        ``tool`` names the link where the tool frame and the external wrench sit.  A
        link's inertia that no rigid body has loads as it is with an
        :class:`~casadi_manip.model.tree.InertiaWarning` (:meth:`is_physical` reports
        it), or regularized with ``regularize``.

        Parameters
        ----------
        source : str or Path
            A URDF file or its XML text.
        tool : str, optional
            The link of the tool; default the last link.
        max_joints : int
            The most movable joints accepted (default :data:`MAX_JOINTS`).
        regularize : float, optional
            ``eps`` [kg m^2]: replace each non-physical link inertia by the nearest one
            of :func:`~casadi_manip.model.urdf.regularize_inertia` (the rule of
            :func:`~casadi_manip.model.urdf.parse_urdf`).  Default: keep them.
        """
        return cls(**parse_urdf(source, tool=tool, regularize=regularize), max_joints=max_joints)

    def is_physical(self) -> PhysicalReport:
        """Which bodies have an inertia no rigid body has: a negative principal moment or
        a break of the triangle inequality, beyond rounding
        (:func:`~casadi_manip.model.tree.inertia_violations`).

        Returns
        -------
        PhysicalReport
            True (as a bool) when there is none; the bodies and violations otherwise.
        """
        violations = tuple((b.name, v) for b in self.bodies for v in b.violations())
        return PhysicalReport(not violations, violations)

    @classmethod
    def from_dh(
        cls,
        rows,
        convention: str = "standard",
        *,
        name: str = "dh_robot",
        masses=None,
        bodies=None,
        base=None,
        gravity: ArrayLike = _GRAVITY,
        tool: str = "tool",
        max_joints: int = MAX_JOINTS,
    ) -> Robot:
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
        max_joints : int
            The most joints accepted, a rail included (default :data:`MAX_JOINTS`).
        """
        if isinstance(rows, Sequence) and not isinstance(rows, (str, bytes)):  # before the tree is made
            _check_build_size(len(rows) + isinstance(base, Rail), as_int(max_joints, "max_joints"))
        return cls(
            **dh_tree(rows, convention, name=name, masses=masses, bodies=bodies, base=base, tool=tool),
            gravity=gravity,
            max_joints=max_joints,
        )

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
            bodies = [body_from_parameters(b.name, p[k * i : k * i + k]) for i, b in enumerate(self.bodies)]
            return Robot(
                self.name,
                self.joints,
                bodies,
                self.tool,
                self.gravity,
                self.base,
                max_joints=self._arguments["max_joints"],
            )
        except NumericalError as exc:
            raise NumericalError(
                f"p does not describe a valid robot: {exc}", exc.function, exc.inputs
            ) from None
        except ValueError as exc:
            raise ValueError(f"p does not describe a valid robot: {exc}") from None

    def parameters_from_toml(self, path: str | Path) -> np.ndarray:
        """The nominal ``p`` with the entries of a TOML file replaced: ``name = value`` pairs
        in a ``[parameters]`` table or at top level (not both; :func:`.parameters.parameter_table`),
        named as :attr:`parameter_names` (``m_<body>``, ``mcx_<body>``, ...).

        Parameters
        ----------
        path : str or Path
            The TOML file.
        """
        table = parameter_table(read_toml(path), path)
        unknown = sorted(set(table) - set(self.parameter_names))
        if unknown:
            raise ValueError(
                f"{path}: unknown parameter(s) {unknown}; this robot's are {list(self.parameter_names)}"
            )
        p = self.inertial_parameters()
        for name, value in table.items():
            p[self.parameter_names.index(name)] = as_float(value, f"{path}: parameter {name}")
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
