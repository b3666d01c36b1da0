"""Robot: any kinematic tree of rigid bodies, its dynamics by recursive algorithms.

A :class:`Robot` is built from a URDF (:meth:`Robot.from_urdf`), a DH table
(:meth:`Robot.from_dh`) or its joints and bodies directly.  Its dynamics come from
the recursive Newton-Euler algorithm (inverse dynamics, the bias terms), the
composite-rigid-body algorithm (the mass matrix) and, from :data:`ABA_FROM` joints on,
the articulated-body algorithm (forward dynamics; a robot with mimic joints solves with
its mass matrix instead, ``S^T D S`` of its tree) on CasADi SX, with the inertial
parameters ``p`` (10 per body, Pinocchio's order) as a symbolic input of every
dynamics Function; the numpy methods bind them to the nominal values.  A robot built
with a joint model (``joint_model=``, :data:`~casadi_manip.model.tree.JOINT_MODELS`)
appends to ``p`` the friction, torque offset and armature of each coordinate joint.

Building the Functions costs time and memory that grow as the square of the number of
joints (:func:`build_cost`), so a robot of more than :data:`MAX_JOINTS` joints is refused
before anything is built unless ``max_joints`` allows it, and the memory is checked up
front in every case.
"""

from __future__ import annotations

import dataclasses
import math
import threading
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, overload

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._budget import check_memory, format_bytes
from .._checks import (
    NumericalError,
    as_array,
    as_choice,
    as_float,
    as_int,
    as_positive,
    as_vector,
    check_finite,
)
from .dh import Rail, dh_tree
from .dynamics import FUNCTION_SIGNATURES, DynamicsModel, FunctionTable
from .kinematics import geometric_jacobian
from .lagrangian import _ldl_solve, assemble, ldl, reciprocal_condition, spd_solve
from .parameters import JOINT_FIELDS, parameter_table, read_joint_tables, read_toml
from .rnea import (
    INLINE,
    Calls,
    aba,
    crba,
    forward_kinematics,
    kinetic_potential_energy,
    rnea,
    rnea_regressor,
    tool_load,
)
from .tree import (
    COULOMB_EPS,
    JOINT_MODELS,
    N_BODY_PARAMETERS,
    PARAMETER_NAMES,
    Body,
    Joint,
    Tool,
    as_items,
    body_from_parameters,
    mimic_coupling,
)
from .urdf import parse_urdf, to_urdf

if TYPE_CHECKING:
    from .wheeled import DifferentialDrive, Omnidirectional, WheeledRobot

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
#: Directions of derivative that one call of the split linearization's inverse-dynamics derivative
#: carries (forward AD of its calls, one derivative Function of each step for this many).
_SPLIT_DIRECTIONS = 8
#: The block size of the split build's LDL^T factorization of the mass matrix (:func:`_ldl_blocks`).
_LDL_BLOCK = 8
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


def _as_tools(tool, n_joints: int) -> tuple[Tool, ...]:
    """``tool`` (a :class:`Tool` or a non-empty sequence of them, of distinct names, each on
    a joint of a robot of ``n_joints`` joints or the base) as a tuple, else ``ValueError``
    naming ``tool``."""
    if isinstance(tool, Tool):
        tools: tuple = (tool,)
    elif isinstance(tool, Sequence) and not isinstance(tool, (str, bytes)):
        tools = tuple(tool)
        if not tools:
            raise ValueError(
                "tool must be a casadi_manip Tool or a non-empty sequence of them, got an empty one"
            )
    else:
        raise ValueError(f"tool must be a casadi_manip Tool or a sequence of them, got {tool!r:.80}")
    for t in tools:
        if not isinstance(t, Tool) or not -1 <= t.joint < n_joints:
            raise ValueError(f"tool must be a casadi_manip Tool on a joint of this robot, got {t!r}")
    names = [t.name for t in tools]
    twice = sorted({name for name in names if names.count(name) > 1})
    if twice:
        raise ValueError(f"tool: the tools must have distinct names, got {twice} more than once")
    return tools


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


#: The ``Joint`` field of each joint-model parameter.
_FIELDS = {"fv": "damping", "fc": "friction", "f0": "torque_offset", "Ia": "armature"}


def _check_joint_model(joint_model, coulomb_eps) -> tuple[str | None, float]:
    """``(joint_model, coulomb_eps)`` checked: None or a name of
    :data:`~casadi_manip.model.tree.JOINT_MODELS`, and a positive velocity."""
    if joint_model is not None:
        joint_model = as_choice(joint_model, "joint_model", JOINT_MODELS)
    return joint_model, as_positive(coulomb_eps, "coulomb_eps")


def _ldl_factors(M: ca.SX) -> tuple[ca.SX, ca.SX]:
    """:func:`~.lagrangian.ldl` of ``M`` as matrices: ``L`` (strictly lower, zeros above) and the
    column of reciprocal pivots."""
    n = M.shape[0]
    L, inv_d = ldl(M)
    out = ca.SX(n, n)
    for i in range(n):
        for k in range(i):
            out[i, k] = L[i][k]
    return ca.densify(out), ca.vertcat(*inv_d)


def _schur(S: ca.SX, A: ca.SX, B: ca.SX) -> ca.SX:
    """``S - A B^T``: a block of :func:`_ldl_blocks` less the share of an earlier block column."""
    return S - A @ B.T


def _ldl_column_block(S: ca.SX, L: ca.SX, inv_d: ca.SX) -> tuple[ca.SX, ca.SX]:
    """``(L_IJ, U_IJ)`` of :func:`_ldl_blocks` below the diagonal block ``(L, 1/d)``: ``U = S L^-T``
    by forward substitution (``L`` unit lower) and ``L_IJ = U D^-1``."""
    b = S.shape[0]
    U = ca.SX(b, b)
    for r in range(b):
        for c in range(b):
            x = S[r, c]
            for k in range(c):
                x -= L[c, k] * U[r, k]
            U[r, c] = x
    return ca.horzcat(*(U[:, c] * inv_d[c] for c in range(b))), U


def _ldl_blocks(D: ca.MX, stage) -> tuple[ca.MX, ca.MX]:
    """``(L, 1/d)`` of ``D = L diag(d) L^T`` (an MX, symmetric) by blocks of :data:`_LDL_BLOCK`
    (``D`` padded with the identity): a few shared Functions of one block each, called
    ``O((n / b)^3)`` times, instead of one expression of ``n^3 / 6`` terms.  The same
    factors as :func:`~.lagrangian.ldl` to rounding (the same, for ``n <= b``)."""
    n, b = D.shape[0], _LDL_BLOCK
    if n <= b:
        factors, pivots = stage(_ldl_factors, D)
        return stage.mx(factors), stage.mx(pivots)
    nb = -(-n // b)
    M = ca.diagcat(D, ca.MX(ca.DM.eye(nb * b - n))) if nb * b > n else D

    def block(I: int, J: int) -> ca.MX:
        return M[I * b : I * b + b, J * b : J * b + b]

    L: dict = {}
    U: dict = {}
    inv_d: list = []
    for J in range(nb):
        S = block(J, J)
        for K in range(J):
            S = stage(_schur, S, L[J, K], U[J, K])
        L[J, J], d_J = stage(_ldl_factors, S)
        inv_d.append(d_J)
        for I in range(J + 1, nb):
            S = block(I, J)
            for K in range(J):
                S = stage(_schur, S, L[I, K], U[J, K])
            L[I, J], U[I, J] = stage(_ldl_column_block, S, L[J, J], d_J)
    full = stage.matrix((nb * b, nb * b), {(I * b, J * b): value for (I, J), value in L.items()})
    return full[:n, :n], stage.vertcat(inv_d)[:n]


def _ldl_solver(n: int) -> ca.Function:
    """``x = M^-1 b`` from the factors of :func:`_ldl_factors` (one column), for any ``b``."""
    L, inv_d, b = ca.SX.sym("L", n, n), ca.SX.sym("inv_d", n), ca.SX.sym("b", n)
    rows = [[L[i, k] for k in range(n)] for i in range(n)]
    x = _ldl_solve(rows, [inv_d[i] for i in range(n)], b)
    return ca.Function("step_ldl_solve", [L, inv_d, b], [x], {"cse": True})


def fixed_parameter_indices(bodies: Sequence[int], joint_entries: Sequence[int]) -> tuple[int, ...]:
    """The sorted indices in ``p`` of the ``N_BODY_PARAMETERS`` entries of each of ``bodies`` and
    of ``joint_entries`` (``fixed_parameters`` of a robot and of a reduced model)."""
    entries = {N_BODY_PARAMETERS * b + k for b in bodies for k in range(N_BODY_PARAMETERS)}
    return tuple(sorted(entries | set(joint_entries)))


class _Coordinates:
    """How every joint of a tree follows the robot's coordinates: ``q_all = S q + c``,
    ``qd_all = S qd``, and generalized forces back as ``S^T tau_all``
    (:func:`~.tree.mimic_coupling`; mimic joints).  Without mimic joints ``S`` is the
    identity and the expressions pass unchanged."""

    def __init__(self, joints: Sequence[Joint]) -> None:
        self.indices, S, self._c = mimic_coupling(joints)
        self.identity = len(self.indices) == len(joints)
        (n_joints, n), (rows, cols) = S.shape, np.nonzero(S)
        self._S = ca.DM(ca.Sparsity.triplet(n_joints, n, rows.tolist(), cols.tolist()), S[rows, cols])

    def expand(self, x, offset: bool = False):
        """``S x`` (``+ c`` with ``offset``): every joint's value from the coordinates' ``x``."""
        if self.identity:
            return x
        return self._S @ x + ca.DM(self._c) if offset else self._S @ x

    def reduce(self, v):
        """``S^T v``: the generalized forces on the coordinates of the joints' ``v``."""
        return v if self.identity else self._S.T @ v

    def energies(self, joints: Sequence[Joint], q, qd, p, gravity, base, armature=None) -> tuple:
        """``(T, U)`` of :func:`~.rnea.kinetic_potential_energy` in the coordinates ``q, qd``
        (symbols): it differentiates in its own joint symbols, substituted by ``S q + c``
        and ``S qd`` after."""
        if self.identity:
            return kinetic_potential_energy(joints, q, qd, p, gravity, base, armature=armature)
        qs, qds = ca.SX.sym("q_joints", len(joints)), ca.SX.sym("qd_joints", len(joints))
        T, U = kinetic_potential_energy(joints, qs, qds, p, gravity, base, armature=armature)
        return tuple(ca.substitute([T, U], [qs, qds], [self.expand(q, offset=True), self.expand(qd)]))

    def reduce_matrix(self, M):
        """``S^T M S`` of a symmetric ``M``, its lower triangle the mirror of its upper one."""
        if self.identity:
            return M
        R = self._S.T @ M @ self._S
        if isinstance(R, ca.MX):
            return ca.densify(ca.triu(R) + ca.triu(R, False).T)
        out = ca.SX(*R.shape)
        for i in range(R.shape[0]):
            for k in range(i, R.shape[0]):
                out[i, k] = out[k, i] = R[i, k]
        return out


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
        The movable joints in Pinocchio's order: every parent before its children.  A
        joint with a :class:`~casadi_manip.model.tree.Mimic` moves with its master
        (``q = multiplier * q_master + offset``) and is no coordinate: ``q`` holds the
        other joints only (:attr:`coordinate_joints`).
    bodies : sequence of Body
        One per joint: the rigid body it moves (fixed children already merged).
    tool : Tool or sequence of Tool, optional
        Where the tool frame and the external wrench sit (default: the last joint's frame).
        Several tools (Baxter's two grippers) each bring a wrench of their own: the wrench
        input ``F`` of every dynamics Function stacks one ``(Fx, Fy, Fz, Mx, My, Mz)`` per
        tool in the order given, ``wrench_jacobian`` their ``(6, n)`` Jacobians and
        ``tool_position`` their positions; each tool's wrench loads its own body.
    gravity : array_like, shape (3,)
        Gravitational acceleration in world axes (default ``(0, 0, -9.81)``).
    base : array_like, shape (4, 4), optional
        World placement of the base (default identity).
    max_joints : int
        The most joints accepted (default :data:`MAX_JOINTS`): the cost of building the
        dynamics grows as the square of the joints (:func:`build_cost`).
    joint_model : {None, "armature", "viscous", "coulomb-viscous", "sigmoid"}
        Which joint parameters ``p`` carries beyond the bodies'
        (:data:`~casadi_manip.model.tree.JOINT_MODELS`): ``None`` (default) none, the
        armature being each ``Joint.armature``, a constant, and the joints' ``damping``,
        ``friction`` and ``torque_offset`` not modelled (as in Pinocchio's algorithms);
        ``"armature"`` the armature ``Ia`` of each coordinate joint; ``"viscous"`` also the
        viscous friction ``fv``; ``"coulomb-viscous"`` ``(fv, fc, f0, Ia)``, with the
        Coulomb friction ``fc`` and a torque offset ``f0``; ``"sigmoid"`` ``(fc, f0, Ia)``,
        without the viscous term.  Each coordinate joint then
        needs ``tau = ID_rigid + Ia qdd + fv qd + fc tanh(qd / coulomb_eps) + f0`` (the
        terms of the model; friction opposes the motion, so it is torque the motor
        supplies).  The nominal values are the joints' (``armature``, ``damping``,
        ``friction``, ``torque_offset``), a mimic joint's added to its master's
        (:meth:`joint_parameters`).
    coulomb_eps : float
        The velocity ``eps`` [rad/s or m/s] of the smooth sign ``tanh(qd / eps)`` of the
        Coulomb friction (default :data:`~casadi_manip.model.tree.COULOMB_EPS`, 0.01).

    Attributes
    ----------
    joints : tuple of Joint
        Every movable joint of the tree, mimic joints included; ``bodies`` and the
        parameters ``p`` have one entry per joint.
    joint_model : str or None
        The joint model (the argument).
    n_body_params : int
        The bodies' share of ``p``, its first ``10 len(bodies)`` entries; the joint block
        follows (``n_params - n_body_params`` entries, named in
        :attr:`joint_parameter_names`).
    joint_parameter_names : tuple of str
        The names of the joint block: ``fv_<joint>``, ``fc_<joint>``, ``f0_<joint>``,
        ``Ia_<joint>`` (those of the joint model) per coordinate joint, in joint order.
    nonnegative_joint_parameters : tuple of int
        The indices in ``p`` of the joint block's entries that are physical only when not
        negative, every ``fv``, ``fc`` and ``Ia`` (not the offsets ``f0``):
        :meth:`with_parameters` refuses them negative, the adaptive laws' projection and the
        physically consistent fit of the identification keep them so.
    chart_joint_parameters : tuple of int
        The indices in ``p`` of the joint block's entries on the joints of a root joint's chart
        (``root_x``, ``root_y``, ``root_yaw`` of a planar base, ...; ``Joint.chart``): the chart
        is coordinates, not driven joints, so the identification keeps them at the prior
        (:attr:`fixed_parameters`).  On a wheeled base they would otherwise be collinear with the
        wheels' friction, which the chassis's rates are combinations of.
    coordinate_joints : tuple of Joint
        The joints that are coordinates (not mimic joints), in tree order: ``q``,
        ``joint_names``, ``lower``, ``upper``, ``velocity_limit``, ``effort_limit`` and
        ``acceleration_limit`` (a URDF's ``drake:acceleration``, ``inf`` for none) have
        one entry per coordinate joint, and ``n_dof`` is their number.  A mimic joint's
        own limits are not coordinate limits.
    tool : Tool
        The first tool.
    tools : tuple of Tool
        Every tool, in the order their wrenches stack in ``F``.
    tool_names : tuple of str
        Their names.
    n_tools, n_wrench : int
        The number of tools and the length of ``F`` (``6 n_tools``).

    Raises
    ------
    ValueError
        For a malformed tree (parent after child, duplicate names, bodies and joints of
        different counts, a mimic of a joint that is missing, itself or a mimic), a ``tool``
        that is not a Tool on a joint of the robot (or an empty
        sequence, or two tools of one name), more joints than ``max_joints`` or than the memory holds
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
        tool: Tool | Sequence[Tool] | None = None,
        gravity: ArrayLike = _GRAVITY,
        base: ArrayLike | None = None,
        *,
        max_joints: int = MAX_JOINTS,
        joint_model: str | None = None,
        coulomb_eps: float = COULOMB_EPS,
    ) -> None:
        if not isinstance(name, str) or not name:
            raise ValueError(f"name must be a non-empty string, got {name!r}")
        max_joints = as_int(max_joints, "max_joints")
        joint_model, coulomb_eps = _check_joint_model(joint_model, coulomb_eps)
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
        self._coordinates = _Coordinates(joints)
        self.coordinate_joints = tuple(joints[i] for i in self._coordinates.indices)
        if len(bodies) != len(joints) or not all(isinstance(b, Body) for b in bodies):
            raise ValueError(f"bodies must be {len(joints)} casadi_manip Body objects, one per joint")
        if tool is None:
            tool = Tool(bodies[-1].name, len(joints) - 1)
        tools = _as_tools(tool, len(joints))
        self.name = name
        self.model = name
        self.joints, self.bodies, self.tool, self.tools = joints, bodies, tools[0], tools
        self.tool_names = tuple(t.name for t in tools)
        self.gravity = as_vector(gravity, 3, "gravity")
        self.base = np.eye(4) if base is None else np.array(as_array(base, (4, 4), "base"))
        coordinates = self.coordinate_joints
        self.n_dof = len(coordinates)
        self.joint_names = tuple(j.name for j in coordinates)
        self.joint_model, self.coulomb_eps = joint_model, coulomb_eps
        self._joint_terms = JOINT_MODELS[joint_model] if joint_model else ()
        self.n_body_params = N_BODY_PARAMETERS * len(bodies)
        self.joint_parameter_names = tuple(f"{t}_{j.name}" for j in coordinates for t in self._joint_terms)
        body_names = tuple(f"{n}_{b.name}" for b in bodies for n in PARAMETER_NAMES)
        self.parameter_names = body_names + self.joint_parameter_names
        self.nonnegative_joint_parameters = tuple(
            i for i, n in enumerate(self.parameter_names) if i >= self.n_body_params and n[:3] != "f0_"
        )
        self.chart_joint_parameters = self.joint_parameter_indices(j.name for j in coordinates if j.chart)
        self._p0 = np.concatenate([*(b.parameters() for b in bodies), self._nominal_joint_parameters()])
        self.lower = np.array([j.lower for j in coordinates])
        self.upper = np.array([j.upper for j in coordinates])
        self.velocity_limit = np.array([j.velocity for j in coordinates])
        self.effort_limit = np.array([j.effort for j in coordinates])
        self.acceleration_limit = np.array([j.acceleration for j in coordinates])
        self.controller_defaults: dict = {}
        self._arguments = {
            "name": name,
            "joints": joints,
            "bodies": bodies,
            "tool": tools[0] if len(tools) == 1 else tools,
            "gravity": self.gravity.copy(),
            "base": self.base.copy(),
            "max_joints": max_joints,
            "joint_model": joint_model,
            "coulomb_eps": coulomb_eps,
        }
        self._split: tuple[FunctionTable, FunctionTable] | None = None
        self._split_lock = threading.Lock()
        self._build()
        self._check_mass_matrix()

    # ----------------------------------------------------------------- building
    def _build(self) -> None:
        n = self.n_dof
        q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
        p = ca.SX.sym("p", self.n_params)
        js, g, base = self.joints, self.gravity, self.base
        armature, friction = self._joint_model(p, qd)
        cs = self._coordinates
        frames, D, G, Cqd, recursive = self._recursions(q, qd, p, INLINE)
        tool_Ts: list[ca.SX] = [
            ca.SX(ca.DM(base) @ ca.DM(t.placement)) if t.joint < 0 else frames[t.joint] @ ca.DM(t.placement)
            for t in self.tools
        ]
        T, U = cs.energies(js, q, qd, p, g, base, armature)
        J = ca.vertcat(*(geometric_jacobian(tool_T, q) for tool_T in tool_Ts))

        self._tool_T = tool_Ts[0]
        self._frames = frames
        points = ca.vertcat(*(tool_T[0:3, 3] for tool_T in tool_Ts))
        self._build_dynamics(
            assemble(q, qd, p, T, U, D, Cqd, G, J, recursive, joint=friction),
            points,
        )
        self._add("tool_transform", [q], [tool_Ts[0]], ["q"], ["T"])
        # Every tool's transform (the first is functions["tool_transform"]), for tool_transform(q, tool=).
        self._tool_transforms = (self.functions["tool_transform"],) + tuple(
            ca.Function(f"tool_transform_{k}", [q], [tool_T], ["q"], ["T"])
            for k, tool_T in enumerate(tool_Ts[1:], start=1)
        )

    def _recursions(self, q, qd, p, stage) -> tuple:
        """``(frames, D, G, Cqd, recursive)`` in the symbols ``q, qd, p``: SX with the
        :data:`~.rnea.INLINE` stage (the Functions of :attr:`functions`), MX calls with a
        :class:`~.rnea.Calls` stage (:attr:`split_functions`).

        ``recursive(qdd, tau, F) -> (forward, inverse)``: inverse dynamics in one RNEA pass,
        forward by ABA (or CRBA + LDL^T when small); each tool's wrench (its 6 entries of ``F``)
        enters the recursions as a load on the tool's body, not through J^T.  The joint
        model's friction and offset add to the inverse dynamics and are taken from ``tau``
        before solving."""
        n = self.n_dof
        js, g, base = self.joints, self.gravity, self.base
        armature, friction = self._joint_model(p, qd)
        # The recursions run on every joint of the tree, qt = S q + c and qdt = S qd (mimic
        # joints; q and qd themselves without), and their forces come back as S^T tau.
        cs = self._coordinates
        qt, qdt = cs.expand(q, offset=True), cs.expand(qd)
        frames = forward_kinematics(js, qt, base, stage=stage)
        D = cs.reduce_matrix(crba(js, qt, p, armature=armature, stage=stage))
        G = cs.reduce(rnea(js, qt, None, None, p, g, base, stage=stage))
        Cqd = cs.reduce(rnea(js, qt, qdt, None, p, np.zeros(3), base, stage=stage))

        def recursive(qdd, tau, F):
            load = [
                tool_load(frames, t.joint, t.placement, F[6 * k : 6 * k + 6], stage=stage)
                for k, t in enumerate(self.tools)
            ]
            inverse = cs.reduce(
                rnea(js, qt, qdt, cs.expand(qdd), p, g, base, load, armature=armature, stage=stage)
            )
            if friction is not None:
                inverse, tau = inverse + friction, tau - friction
            if n >= ABA_FROM and cs.identity:  # (ABA has no mimic joints: S^T D S with them)
                forward = aba(js, q, qd, tau, p, g, base, load, armature=armature, stage=stage)
            else:
                # The bias C qd + G + J^T F in one RNEA pass with the wrench as a load:
                # cheaper than the three terms apart (357 against 513 operations on the
                # paper's robot, 1003 against 1738 on the UR5).
                bias = cs.reduce(rnea(js, qt, qdt, None, p, g, base, load, stage=stage))
                forward = stage.mx(stage(spd_solve, D, tau - bias))
            return forward, inverse

        return frames, D, G, Cqd, recursive

    def _split_build(self) -> tuple[FunctionTable, FunctionTable]:
        """:attr:`split_functions` and :attr:`split_check_functions`, their entries built on first use."""
        n, cs = self.n_dof, self._coordinates
        stage = Calls("step")
        q, qd, qdd, tau = (ca.MX.sym(name, n) for name in ("q", "qd", "qdd", "tau"))
        F, p = ca.MX.sym("F", self.n_wrench), ca.MX.sym("p", self.n_params)
        _, D, G, Cqd, recursive = self._recursions(q, qd, p, stage)
        forward, inverse = recursive(qdd, tau, F)

        def function(name: str, inputs: list, outputs: list, names_out=None) -> ca.Function:
            # never_inline: a call of it stays a call (in the symbols it was built in too).
            names_in, default_out = FUNCTION_SIGNATURES[name]
            options = {"cse": True, "never_inline": True}
            return ca.Function(name, inputs, outputs, names_in, names_out or default_out, options)

        # The mass matrix one Function, called where the others need D (its C once).
        mass_matrix = function("mass_matrix", [q, p], [D])
        D = mass_matrix(q, p)
        # D^-1 through its LDL^T factors (by blocks), one solve Function called for each column
        # (of the identity for the reciprocal condition and B, of dID for A).
        L, inv_d = _ldl_blocks(D, stage)
        solve = _ldl_solver(n)

        def solve_columns(B) -> ca.MX:
            return ca.horzcat(*(solve(L, inv_d, B[:, j]) for j in range(B.shape[1])))

        D_inv = solve_columns(ca.DM.eye(n))
        # The formula in MX: loops over the entries instead of one expression per entry.
        rcond = reciprocal_condition(D, [inv_d[i] for i in range(n)], D_inv)

        def linearization(with_rcond: bool) -> ca.Function:
            # d qdd/d(q, qd) = -D^-1 dID/d(q, qd) at qdd = FD, B = D^-1 (the SX linearization's
            # algorithm), dID by forward AD of the calls, a block of directions at a time through
            # one Function whose input is the block's seeds (columns of the identity): its C, and
            # that of one derivative of each step, once.
            qqd = ca.MX.sym("qqd", 2 * n)
            inverse_qqd = self._recursions(qqd[:n], qqd[n:], p, stage)[-1](qdd, tau, F)[1]
            seed = ca.MX.sym("seed", 2 * n, _SPLIT_DIRECTIONS)
            block = ca.Function(
                "inverse_derivatives",
                [qqd, qdd, F, p, seed],
                [ca.jtimes(inverse_qqd, qqd, seed)],
                {"cse": True, "never_inline": True},
            )
            columns = -(-2 * n // _SPLIT_DIRECTIONS) * _SPLIT_DIRECTIONS
            units = ca.horzcat(ca.DM.eye(2 * n), ca.DM.zeros(2 * n, columns - 2 * n))
            blocks = [
                block(ca.vertcat(q, qd), forward, F, p, units[:, j : j + _SPLIT_DIRECTIONS])
                for j in range(0, columns, _SPLIT_DIRECTIONS)
            ]
            dqdd = -solve_columns(ca.horzcat(*blocks)[:, : 2 * n])
            A = ca.MX(2 * n, 2 * n)
            A[0::2, 1::2] = ca.MX(ca.DM.eye(n))
            A[1::2, 0::2], A[1::2, 1::2] = dqdd[:, :n], dqdd[:, n:]
            B = ca.MX(2 * n, n)
            B[1::2, :] = D_inv
            outputs: list[ca.MX] = [ca.densify(A), ca.densify(B), *([rcond] if with_rcond else [])]
            inner = ca.Function(
                "linearization_qqd", [q, qd, tau, F, p], outputs, {"cse": True, "never_inline": True}
            )
            x = ca.MX.sym("x", 2 * n)
            names_out = [*FUNCTION_SIGNATURES["linearization"][1], *(["rcond"] if with_rcond else [])]
            lin = inner.call([x[0::2], x[1::2], tau, F, p])
            return function("linearization", [x, tau, F, p], lin, names_out)

        def regressor() -> ca.Function:
            qt, qdt, qddt = cs.expand(q, offset=True), cs.expand(qd), cs.expand(qdd)
            Y = cs.reduce(rnea_regressor(self.joints, qt, qdt, qddt, self.gravity, self.base, stage=stage))
            if self._joint_terms:
                Y = ca.horzcat(Y, stage.mx(stage(self._joint_regressor, qd, qdd)))
            return function("regressor", [q, qd, qdd], [Y])

        functions = FunctionTable(
            {
                "forward_dynamics": lambda: function("forward_dynamics", [q, qd, tau, F, p], [forward]),
                "inverse_dynamics": lambda: function("inverse_dynamics", [q, qd, qdd, F, p], [inverse]),
                "mass_matrix": lambda: mass_matrix,
                "coriolis_vector": lambda: function("coriolis_vector", [q, qd, p], [Cqd]),
                "gravity_vector": lambda: function("gravity_vector", [q, p], [G]),
                "regressor": regressor,
                "linearization": lambda: linearization(False),
            }
        )
        checks = FunctionTable(
            {
                "forward_dynamics": lambda: function(
                    "forward_dynamics", [q, qd, tau, F, p], [forward, rcond], ["qdd", "rcond"]
                ),
                "linearization": lambda: linearization(True),
            }
        )
        return functions, checks

    @property
    def split_functions(self) -> FunctionTable:
        """The dynamics Functions of :attr:`functions` that a split build of the C takes
        (``forward_dynamics``, ``inverse_dynamics``, ``mass_matrix``, ``coriolis_vector``,
        ``gravity_vector``, ``regressor``, ``linearization``), the same inputs and outputs, as
        MX graphs of calls of small Functions, one per kind of joint step (a
        :class:`~.rnea.Calls` stage): their C grows with the kinds of joints, not their number.
        The results equal those of :attr:`functions` to rounding.  Built on first use."""
        return self._split_tables()[0]

    @property
    def split_check_functions(self) -> FunctionTable:
        """``forward_dynamics`` and ``linearization`` of :attr:`split_functions` with the
        reciprocal condition of the mass matrix as one more output, as in
        :attr:`check_functions`."""
        return self._split_tables()[1]

    def _split_tables(self) -> tuple[FunctionTable, FunctionTable]:
        with self._split_lock:
            if self._split is None:
                self._split = self._split_build()
            return self._split

    def _joint_regressor(self, qd: ca.SX, qdd: ca.SX) -> ca.SX:
        """The columns of the joint block of ``p`` in the regressor: the derivatives of the
        joint model's torques (friction, offset, ``Ia qdd``) in its parameters."""
        p = ca.SX.sym("p", self.n_params)
        armature, friction = self._joint_model(p, qd)
        cs = self._coordinates
        terms = ca.SX.zeros(self.n_dof) if friction is None else friction
        if armature is not None:
            qddt = cs.expand(qdd)
            terms = terms + cs.reduce(ca.vertcat(*(a * qddt[i] for i, a in enumerate(armature))))
        return ca.jacobian(terms, p)[:, self.n_body_params :]

    def _joint_model(self, p: ca.SX, qd: ca.SX) -> tuple[list | None, ca.SX | None]:
        """``(armature, friction)`` of the joint model in the symbols ``p`` and ``qd``.

        ``armature``: one entry per joint of the tree for the recursions, the ``Ia`` of ``p``
        on a coordinate joint and 0 on a mimic joint (its rotor is in its master's ``Ia``,
        :meth:`joint_parameters`); None when ``Ia`` is not in ``p`` (each
        ``Joint.armature``).  ``friction``: ``fv qd + fc tanh(qd / eps) + f0`` per
        coordinate (the terms of the model), None when the model has none of them.
        """
        terms = self._joint_terms
        if not terms:
            return None, None
        k, first = len(terms), self.n_body_params

        def entry(term: str, c: int) -> ca.SX:
            return p[first + k * c + terms.index(term)]

        armature = None
        if "Ia" in terms:
            column = {i: c for c, i in enumerate(self._coordinates.indices)}
            armature = [entry("Ia", column[i]) if i in column else 0.0 for i in range(len(self.joints))]
        if not set(terms) - {"Ia"}:
            return armature, None
        rows = []
        for c in range(self.n_dof):
            row: ca.SX | float = 0.0
            if "fv" in terms:
                row = row + entry("fv", c) * qd[c]
            if "fc" in terms:
                row = row + entry("fc", c) * ca.tanh(qd[c] / self.coulomb_eps)
            if "f0" in terms:
                row = row + entry("f0", c)
            rows.append(row)
        return armature, ca.vertcat(*rows)

    def _nominal_joint_parameters(self) -> np.ndarray:
        """The joint block of the nominal ``p``: :meth:`joint_parameters` of the joints."""
        values = self.joint_parameters()
        return np.array([values[j.name][t] for j in self.coordinate_joints for t in self._joint_terms])

    def joint_parameters(self) -> dict[str, dict[str, float]]:
        """The nominal joint-model values of each coordinate joint, by joint name:
        ``{"fv": damping, "fc": friction, "f0": torque_offset, "Ia": armature}`` [SI units].

        A mimic joint's rotor and friction act on its master's coordinate
        (``q = k q_master + c``): its share is added to the master's, ``k^2`` times its
        armature and damping, ``|k|`` times its Coulomb friction and ``k`` times its
        offset.  That is exact for the armature, the damping and the offset (the
        generalized force on the master of ``d (k qd)`` is ``k^2 d qd``) and for the
        Coulomb friction away from rest; near rest the master's ``tanh(qd / eps)`` stands
        for the mimic's ``tanh(k qd / eps)``.  Whatever the joint model, all four are
        given (the joint block of ``p`` holds those of :attr:`joint_model`).
        """
        out = {
            j.name: {"fv": j.damping, "fc": j.friction, "f0": j.torque_offset, "Ia": j.armature}
            for j in self.coordinate_joints
        }
        for j in self.joints:
            if j.mimic is not None:
                k, master = j.mimic.multiplier, out[self.joints[j.mimic.joint].name]
                master["fv"] += k * k * j.damping
                master["fc"] += abs(k) * j.friction
                master["f0"] += k * j.torque_offset
                master["Ia"] += k * k * j.armature
        return out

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

    def joint_parameter_indices(self, joints: Iterable[str]) -> tuple[int, ...]:
        """The indices in ``p`` of the joint block's entries (the joint model's terms) of the
        coordinate joints named ``joints``, in ``p``'s order; none without a joint model.

        Parameters
        ----------
        joints : iterable of str
            Names of coordinate joints (:attr:`joint_names`).
        """
        names = [as_choice(name, "joints", self.joint_names) for name in joints]
        k = len(self._joint_terms)
        columns = sorted(self.joint_names.index(name) for name in set(names))
        return tuple(self.n_body_params + k * c + t for c in columns for t in range(k))

    @property
    def fixed_parameters(self) -> tuple[int, ...]:
        """The indices in ``p`` that the identification keeps at the prior (in no base
        parameter, not fitted): the entries of :attr:`fixed_bodies` and
        :attr:`chart_joint_parameters`."""
        return fixed_parameter_indices(self.fixed_bodies, self.chart_joint_parameters)

    @property
    def fixed_bodies(self) -> tuple[int, ...]:
        """The bodies whose parameters the identification keeps at the prior: the massless links
        inside a root joint's chart (every chart joint's but the last's,
        :func:`~casadi_manip.model.tree.chart_joints`), which a planar or floating joint does
        not have."""
        js = self.joints
        return tuple(
            k
            for k, j in enumerate(js)
            if j.chart is not None
            and k + 1 < len(js)
            and js[k + 1].chart == j.chart
            and js[k + 1].parent == k
        )

    # --------------------------------------------------------------- defaults
    @property
    def q_home(self) -> np.ndarray:
        """A home configuration that is not singular: the middle of each finite joint range (0
        where there is none, clipped), unless the tool Jacobian loses rank there; then the first
        nearby configuration, of a fixed list, where it does not.

        The Jacobian (``wrench_jacobian``: of every tool) loses rank at ``q`` when fewer of its
        singular values reach 0.01 of its largest than at a fixed random configuration
        (``random_configuration(numpy.random.default_rng(0))``): the robot's generic rank,
        ``min(6, n)`` for an arm whose every joint moves its tool, less for a tool on the base or
        joints that do not move it.  A symmetric range makes the middle 0, often the arm
        stretched straight (the iiwa straight up, the UR5 arm horizontal).  The candidates offset
        joint ``i`` (from 0) by ``(-1)^i f s_i``, then by ``-(-1)^i f s_i``, for ``f = 0.05, 0.10,
        0.15, 0.20, 0.25``, ``s_i`` the joint's range, at most a turn (2 pi) for a revolute joint
        and 2 m for a prismatic one (those where there is no range), clipped into the limits.  If
        none is better than 0.01, the middle.  The joints of a planar or floating base
        (``Joint.chart``) are not offset (they move the tool rigidly) nor counted in ``i``.  Deterministic, computed
        once per set of limits.
        """
        fraction, steps = 0.01, (0.05, 0.10, 0.15, 0.20, 0.25)
        key = (self.lower.tobytes(), self.upper.tobytes())
        cached = self.__dict__.get("_q_home_cache")
        if cached is not None and cached[0] == key:
            return cached[1].copy()
        finite = np.isfinite(self.lower) & np.isfinite(self.upper)
        mid = np.zeros(self.n_dof)
        mid[finite] = 0.5 * self.lower[finite] + 0.5 * self.upper[finite]  # no overflow at +-1e308
        mid = np.clip(mid, self.lower, self.upper)

        def rank(q: np.ndarray) -> int:
            sv = np.linalg.svd(np.array(self.functions["wrench_jacobian"](q), dtype=float), compute_uv=False)
            top = sv.max(initial=0.0)
            return int(np.sum(sv >= fraction * top)) if np.isfinite(top) and top > 0 else 0

        home = mid
        generic = rank(self.random_configuration(np.random.default_rng(0)))
        if rank(mid) < generic:
            turn = np.array([2 * math.pi if j.kind == "revolute" else 2.0 for j in self.coordinate_joints])
            with np.errstate(over="ignore", invalid="ignore"):
                span = np.where(finite, np.minimum(self.upper - self.lower, turn), turn)
            span = np.where(np.isfinite(span), span, turn)
            # a base's chart (planar, floating) stays at its middle: it moves the tool rigidly
            arm = np.array([not j.chart for j in self.coordinate_joints])
            signs = np.zeros(self.n_dof)
            signs[arm] = (-1.0) ** np.arange(int(arm.sum()))  # i counts the joints off the chart
            candidates = (
                np.clip(mid + f * sign * signs * span, self.lower, self.upper)
                for f in steps
                for sign in (1, -1)
            )
            home = next((q for q in candidates if rank(q) >= generic), mid)
        self.__dict__["_q_home_cache"] = (key, home)
        return home.copy()

    def random_configuration(self, rng: np.random.Generator) -> np.ndarray:
        """A configuration drawn uniformly within the joint limits (``[-pi, pi]`` where a
        revolute joint has none, ``[-1, 1]`` m for a prismatic one; also where the range is
        wider than the largest float, such as ``+-1e308``, an exporter's "no limit").

        Parameters
        ----------
        rng : numpy.random.Generator
            The random generator.
        """
        default = np.array([math.pi if j.kind == "revolute" else 1.0 for j in self.coordinate_joints])
        lo = np.where(np.isfinite(self.lower), self.lower, -default)
        hi = np.where(np.isfinite(self.upper), self.upper, default)
        with np.errstate(over="ignore"):
            unbounded = ~np.isfinite(hi - lo)
        return rng.uniform(np.where(unbounded, -default, lo), np.where(unbounded, default, hi))

    # ---------------------------------------------------------- constructors
    @overload
    @classmethod
    def from_urdf(
        cls,
        source: str | Path,
        tool: str | Sequence[str] | None = None,
        *,
        max_joints: int = ...,
        regularize: float | None = ...,
        lock: Mapping[str, float] | None = ...,
        joint_model: str | None = ...,
        coulomb_eps: float = ...,
        root_joint: str | None = ...,
        base: None = None,
    ) -> Robot: ...

    @overload
    @classmethod
    def from_urdf(
        cls,
        source: str | Path,
        tool: str | Sequence[str] | None = None,
        *,
        max_joints: int = ...,
        regularize: float | None = ...,
        lock: Mapping[str, float] | None = ...,
        joint_model: str | None = ...,
        coulomb_eps: float = ...,
        root_joint: str | None = ...,
        base: DifferentialDrive | Omnidirectional,
    ) -> WheeledRobot: ...

    @classmethod
    def from_urdf(
        cls,
        source: str | Path,
        tool: str | Sequence[str] | None = None,
        *,
        max_joints: int = MAX_JOINTS,
        regularize: float | None = None,
        lock: Mapping[str, float] | None = None,
        joint_model: str | None = None,
        coulomb_eps: float = COULOMB_EPS,
        root_joint: str | None = None,
        base: DifferentialDrive | Omnidirectional | None = None,
    ) -> Robot | WheeledRobot:
        """The robot of a URDF file or XML string; see :func:`casadi_manip.model.urdf.parse_urdf`.

        ``tool`` names the link where the tool frame and the external wrench sit, or
        several links, each a tool with its own wrench (``tool=["left_gripper",
        "right_gripper"]`` for Baxter; the wrenches stack in that order).  A
        link's inertia that no rigid body has loads as it is with an
        :class:`~casadi_manip.model.tree.InertiaWarning` (:meth:`is_physical` reports
        it), or regularized with ``regularize``.

        Parameters
        ----------
        source : str or Path
            A URDF file or its XML text.
        tool : str or sequence of str, optional
            The link of the tool, or the links of several; default the last link.
        max_joints : int
            The most movable joints accepted (default :data:`MAX_JOINTS`).
        regularize : float, optional
            ``eps`` [kg m^2]: replace each non-physical link inertia by the nearest one
            of :func:`~casadi_manip.model.urdf.regularize_inertia` (the rule of
            :func:`~casadi_manip.model.urdf.parse_urdf`).  Default: keep them.
        lock : mapping of str to float, optional
            Joints made fixed at a value [rad or m] within their limits, as Pinocchio's
            ``buildReducedModel`` (``{"panda_finger_joint1": 0.02}``); locking a mimic
            joint's master locks the mimic too, at ``multiplier * value + offset``.
            Checked before anything is built (the rules of
            :func:`~casadi_manip.model.urdf.parse_urdf`).  Default: none.
        joint_model : {None, "armature", "viscous", "coulomb-viscous", "sigmoid"}
            The joint parameters appended to ``p`` (see :class:`Robot`), with the nominal
            values of the URDF's ``<dynamics damping friction>`` and the
            ``<casadi_manip:armature>`` and ``<casadi_manip:offset>`` elements.  Default
            None: none, as for a URDF without them (the damping and friction are then read
            and written back but not modelled, as in Pinocchio's algorithms).
        coulomb_eps : float
            The velocity of the smooth sign of the Coulomb friction [rad/s or m/s].
        root_joint : {None, "planar", "floating"}
            A mobile base: a planar or floating joint ``root`` between the world and the
            URDF's root link, as Pinocchio's ``buildModelFromUrdf(path,
            JointModelPlanar())`` or ``JointModelFreeFlyer()``, modelled by its chart of
            1-DoF joints, first in ``q``: ``root_x, root_y, root_yaw`` (positions in the
            world, the yaw about z), or ``root_x, root_y, root_z`` and the Z-Y-X angles
            ``root_yaw, root_pitch, root_roll`` (singular at ``pitch = +-pi/2``, where the mass
            matrix is; a base that tumbles through it is out of this chart's scope); see
            :func:`~casadi_manip.model.tree.chart_joints`.  Default None: a fixed base.
        base : DifferentialDrive or Omnidirectional, optional
            Wheels that roll without slipping: the robot is then returned as a
            :class:`~casadi_manip.model.wheeled.WheeledRobot` (its reduced dynamics in the
            pseudo-velocities) on a planar root joint (``root_joint`` None or ``"planar"``).
            Default None: a :class:`Robot`.
        """
        joint_model, coulomb_eps = _check_joint_model(joint_model, coulomb_eps)
        if base is not None:
            from .wheeled import WheeledRobot

            if root_joint not in (None, "planar"):
                raise ValueError(
                    f"root_joint: a wheeled base rolls on a planar root joint, not {root_joint!r}"
                )
            if not hasattr(base, "wheel_arguments"):
                raise ValueError(f"base must be a DifferentialDrive or an Omnidirectional, got {base!r:.60}")
            root_joint = "planar"
        parts = parse_urdf(source, tool=tool, regularize=regularize, lock=lock, root_joint=root_joint)
        robot = cls(**parts, max_joints=max_joints, joint_model=joint_model, coulomb_eps=coulomb_eps)
        return robot if base is None else WheeledRobot(robot, base)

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
        joint_model: str | None = None,
        coulomb_eps: float = COULOMB_EPS,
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
        joint_model : {None, "armature", "viscous", "coulomb-viscous", "sigmoid"}
            The joint parameters appended to ``p`` (see :class:`Robot`; a DH table gives no
            friction, so their nominal values are 0, the armature a rail's).
        coulomb_eps : float
            The velocity of the smooth sign of the Coulomb friction [rad/s or m/s].
        """
        if isinstance(rows, Sequence) and not isinstance(rows, (str, bytes)):  # before the tree is made
            _check_build_size(len(rows) + isinstance(base, Rail), as_int(max_joints, "max_joints"))
        joint_model, coulomb_eps = _check_joint_model(joint_model, coulomb_eps)
        return cls(
            **dh_tree(rows, convention, name=name, masses=masses, bodies=bodies, base=base, tool=tool),
            gravity=gravity,
            max_joints=max_joints,
            joint_model=joint_model,
            coulomb_eps=coulomb_eps,
        )

    def with_parameters(self, p: ArrayLike) -> Robot:
        """The same robot with other parameters ``p`` (10 per body, then the joint block of
        the joint model); ``ValueError`` if a body's parameters are not physical (negative
        mass, inertia not positive semidefinite) or a viscous friction ``fv``, Coulomb
        friction ``fc`` or armature ``Ia`` is negative.

        The joint block sets each coordinate joint's ``damping``, ``friction``,
        ``torque_offset`` and ``armature`` (those of the joint model); a mimic joint's
        become 0, its share being in its master's (:meth:`joint_parameters`), so that the
        new robot's nominal ``p`` is ``p``.

        Parameters
        ----------
        p : array_like, shape (n_params,)
            The new parameters.
        """
        p = as_vector(p, self.n_params, "p")
        k, nb = N_BODY_PARAMETERS, self.n_body_params
        negative = [i for i in self.nonnegative_joint_parameters if p[i] < 0]
        if negative:
            i = negative[0]
            raise ValueError(
                f"p does not describe a valid robot: p[{i}] ({self.parameter_names[i]}) = {p[i]:g} is negative; "
                "viscous friction (fv), Coulomb friction (fc) and armature (Ia) must be >= 0"
            )
        try:
            bodies = [body_from_parameters(b.name, p[k * i : k * i + k]) for i, b in enumerate(self.bodies)]
            return Robot(
                self.name,
                self._joints_with(p[nb:]),
                bodies,
                self._arguments["tool"],
                self.gravity,
                self.base,
                max_joints=self._arguments["max_joints"],
                joint_model=self.joint_model,
                coulomb_eps=self.coulomb_eps,
            )
        except NumericalError as exc:
            raise NumericalError(
                f"p does not describe a valid robot: {exc}", exc.function, exc.inputs
            ) from None
        except ValueError as exc:
            raise ValueError(f"p does not describe a valid robot: {exc}") from None

    def _joints_with(self, values: np.ndarray) -> tuple[Joint, ...]:
        """The joints with the joint block ``values`` of ``p`` (:meth:`with_parameters`)."""
        terms = self._joint_terms
        if not terms:
            return self.joints
        column = {i: c for c, i in enumerate(self._coordinates.indices)}
        out = []
        for i, j in enumerate(self.joints):
            row = values[len(terms) * column[i] :] if i in column else np.zeros(len(terms))
            out.append(dataclasses.replace(j, **{_FIELDS[t]: float(row[m]) for m, t in enumerate(terms)}))
        return tuple(out)

    def joint_tables(self, p: ArrayLike | None = None) -> dict[str, dict[str, float]]:
        """The joint block of ``p`` as ``[joints.<name>]`` tables, ``{joint: {"viscous": fv,
        "coulomb": fc, "offset": f0, "armature": Ia}}`` (the keys of the joint model;
        :data:`~casadi_manip.model.parameters.JOINT_FIELDS`); write them with
        :func:`~casadi_manip.model.parameters.write_joint_tables`, read them back with
        :meth:`parameters_from_toml`.  Empty without a joint model.

        Parameters
        ----------
        p : array_like, shape (n_params,), optional
            The parameters; default the nominal ones.
        """
        p = self._params(p)
        key = {term: field for field, term in JOINT_FIELDS.items()}
        out: dict[str, dict[str, float]] = {}
        for name, value in zip(self.joint_parameter_names, p[self.n_body_params :], strict=True):
            term, joint = name.split("_", 1)
            out.setdefault(joint, {})[key[term]] = float(value)
        return out

    def joint_parameter_scales(self) -> np.ndarray:
        """The size of each entry of the joint block of ``p``, shape ``(n_params -
        n_body_params,)``: its nominal magnitude, and at least a tenth of the torque that
        accelerates the joint alone at 10 rad/s^2 (m/s^2), ``0.1 d 10`` with ``d = D_ii(q_home)``:
        ``Ia >= 0.1 d``, ``fv >= d`` [per s], ``fc, f0 >= d`` [per s^2] (SI units; ``fv``
        gives that torque at 1 rad/s).  The scale the adaptive laws and the physically
        consistent fit weigh the joint parameters with.
        """
        d = np.diag(self.mass_matrix(self.q_home))
        floor = {"fv": 1.0, "fc": 1.0, "f0": 1.0, "Ia": 0.1}
        nominal = self._p0[self.n_body_params :]
        least = [floor[t] * d[c] for c in range(self.n_dof) for t in self._joint_terms]
        return np.maximum(np.abs(nominal), least)

    def parameters_from_toml(self, path: str | Path) -> np.ndarray:
        """The nominal ``p`` with the entries of a TOML file replaced: ``name = value`` pairs
        in a ``[parameters]`` table or at top level (not both; :func:`.parameters.parameter_table`),
        named as :attr:`parameter_names` (``m_<body>``, ``mcx_<body>``, ..., ``fv_<joint>``,
        ...), and ``[joints.<name>]`` tables of a coordinate joint's ``viscous``,
        ``coulomb``, ``offset`` and ``armature`` (:func:`.parameters.read_joint_tables`;
        those of the joint model).

        Parameters
        ----------
        path : str or Path
            The TOML file.

        Raises
        ------
        ValueError
            Naming the file and the entry: an unknown parameter, a joint table of a joint
            that is not a coordinate joint (the message lists them), a key the joint model
            does not have, an entry given both by name and in a joint table, a value that is
            not a finite number.
        """
        data = read_toml(path)
        joints = read_joint_tables(data, path)
        table = parameter_table({k: v for k, v in data.items() if k != "joints"}, path)
        unknown = sorted(set(table) - set(self.parameter_names))
        if unknown:
            raise ValueError(
                f"{path}: unknown parameter(s) {unknown}; this robot's are {list(self.parameter_names)}"
            )
        p = self.inertial_parameters()
        for name, value in table.items():
            p[self.parameter_names.index(name)] = as_float(value, f"{path}: parameter {name}")
        for joint, values in joints.items():
            what = f"{path}: [joints] table of {joint!r}"
            if joint not in self.joint_names:
                raise ValueError(
                    f"{what}: no coordinate joint of this robot has that name (a mimic joint has no "
                    f"parameters of its own: give its master's); its joints are {list(self.joint_names)}"
                )
            for key, value in values.items():
                name = f"{JOINT_FIELDS[key]}_{joint}"
                if name not in self.parameter_names:
                    raise ValueError(
                        f"{what}: {key}: this robot's joint model {self.joint_model!r} has no such parameter "
                        f"(it has {list(JOINT_MODELS.get(self.joint_model or '', ()))}); build the robot with "
                        "joint_model='coulomb-viscous' for all four"
                    )
                if name in table:
                    raise ValueError(f"{what}: {key} is given twice, also as {name}")
                p[self.parameter_names.index(name)] = value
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
    def tool_transform(self, q: ArrayLike, tool: int | str | None = None) -> np.ndarray:
        """World transform of a tool frame, shape ``(4, 4)``: the first tool's by default.

        Parameters
        ----------
        q : array_like, shape (n_dof,)
            Joint positions [rad or m].
        tool : int or str, optional
            The tool: its index in :attr:`tools` or its name; default the first.

        Raises
        ------
        ValueError
            For a ``tool`` that is neither the index nor the name of a tool of this robot.
        """
        k = self._tool_index(tool)
        if k == 0:
            return self._eval("tool_transform", self._q(q))[0]
        fn = self._tool_transforms[k]
        out = [np.array(o) for o in fn.call([self._q(q)])]
        check_finite(out, fn.name(), ("q",))
        return out[0]

    def _tool_index(self, tool: int | str | None) -> int:
        """The index in :attr:`tools` of ``tool`` (an index or a name; None: 0), else ``ValueError``."""
        if tool is None:
            return 0
        if isinstance(tool, str):
            if tool not in self.tool_names:
                raise ValueError(
                    f"tool {tool!r} is not a tool of this robot; its tools are {list(self.tool_names)}"
                )
            return self.tool_names.index(tool)
        k = as_int(tool, "tool", minimum=0)
        if k >= self.n_tools:
            raise ValueError(
                f"tool {k} is not a tool index of this robot: it has {self.n_tools} tool(s), {list(self.tool_names)}"
            )
        return k
