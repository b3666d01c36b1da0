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

Each recursion is a sequence of per-joint steps, evaluated through a ``stage``: the default
:data:`INLINE` evaluates each step where it is used, giving one SX expression (what the
models' Functions are); a :class:`Calls` stage instead makes each step a call of a small SX
Function in an MX graph, one Function shared by every joint whose step has the same
structure, so that the generated C stays small for large robots (the same results to
rounding; :mod:`casadi_manip.codegen.compiled` uses it above a number of joints).
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from typing import Any, TypeAlias

import casadi as ca
import numpy as np

from .tree import N_BODY_PARAMETERS, Joint, snap

#: A CasADi expression of these algorithms: SX where it depends on the symbols, DM where it is a
#: constant (a fixed placement, numeric parameters).
Expr: TypeAlias = "ca.SX | ca.DM"

__all__ = [
    "INLINE",
    "Calls",
    "Inline",
    "aba",
    "body_inertia",
    "crba",
    "forward_kinematics",
    "kinetic_potential_energy",
    "link_placements",
    "rnea",
    "rnea_regressor",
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


# ------------------------------------------------------------------------------ stages
class Inline:
    """The default stage: each step evaluated where it is used, so that a recursion is one SX
    expression (CasADi folds the constants of every joint into it)."""

    split = False

    def __call__(self, step: Callable, *args):
        """``step(*args)``."""
        return step(*args)

    def vertcat(self, items: Sequence) -> ca.SX:
        """The column of ``items`` (scalars or columns)."""
        return ca.vertcat(*items)

    def matrix(self, shape: tuple[int, int], entries: dict) -> ca.SX:
        """A matrix of ``shape`` with ``entries`` ``{(i, k): block}`` (each block's first entry
        at ``(i, k)``), zeros elsewhere."""
        M = ca.SX.zeros(*shape)
        for (i, k), value in entries.items():
            rows, cols = value.shape if hasattr(value, "shape") else (1, 1)
            if (rows, cols) == (1, 1):
                M[i, k] = value
            else:
                M[i : i + rows, k : k + cols] = value
        return M

    def mx(self, value):
        """``value`` as it is (the MX form of a :class:`Calls` value)."""
        return value


#: The stage of the models' SX Functions: every step inline.
INLINE = Inline()

#: Constant entries that a step keeps in its code (every other constant is an input, so that
#: joints of different numbers share one Function): exact zeros and units.
_FOLDED = (0.0, 1.0, -1.0)


def _flatten(tree, leaves: list):
    """The structure of nested tuples and lists ``tree``, its other items appended to ``leaves``."""
    if isinstance(tree, (tuple, list)):
        return type(tree), tuple(_flatten(t, leaves) for t in tree)
    leaves.append(tree)
    return None


def _unflatten(shape, items):
    """Nested tuples and lists of ``shape`` (:func:`_flatten`) holding the next of ``items``."""
    if shape is None:
        return next(items)
    kind, parts = shape
    return kind(_unflatten(part, items) for part in parts)


class _Value:
    """A matrix that crosses from one step to another in a :class:`Calls` graph: its nonzeros,
    each a constant (``("c", x)``, kept in the code of the steps that read it) or an index into
    the MX (or DM) column ``values``.  The values of all the results of one call are one
    column (the call's one output), so that a step reading several of them takes one pointer;
    one entry may stand for several nonzeros (both triangles of a symmetric matrix)."""

    __slots__ = ("pattern", "sparsity", "values")

    def __init__(self, sparsity: ca.Sparsity, pattern: tuple, values) -> None:
        self.sparsity, self.pattern, self.values = sparsity, pattern, values

    @classmethod
    def of(cls, leaf) -> _Value | None:
        """``leaf`` as a value: an MX is all values; a DM keeps its zeros and units as constants;
        anything else (a Python number, None) is no value but static, part of the step's code."""
        if isinstance(leaf, _Value):
            return leaf
        if isinstance(leaf, ca.MX):
            column = ca.vec(leaf) if leaf.is_dense() else leaf.nz[:]
            return cls(leaf.sparsity(), tuple(range(leaf.nnz())), column if leaf.nnz() else None)
        if isinstance(leaf, ca.DM):
            pattern: list = []
            values: list[float] = []
            for x in leaf.nonzeros():
                if x in _FOLDED:
                    pattern.append(("c", float(x)))
                else:
                    pattern.append(len(values))
                    values.append(x)
            return cls(leaf.sparsity(), tuple(pattern), ca.MX(ca.DM(values)) if values else None)
        return None

    def key(self) -> tuple:
        sp = self.sparsity
        return sp.size1(), sp.size2(), sp.is_dense() or sp.serialize(), self.pattern

    def symbolic(self, symbols: ca.SX) -> ca.SX:
        """The matrix in ``symbols``, the SX column standing for :attr:`values` (empty without)."""
        nz = [ca.SX(k[1]) if isinstance(k, tuple) else symbols[k] for k in self.pattern]
        return ca.SX(self.sparsity, ca.vertcat(*nz)) if nz else ca.SX(self.sparsity)

    def mx(self) -> ca.MX:
        """The matrix as an MX."""
        if self.values is not None and self.pattern == tuple(range(int(self.values.numel()))):
            nz = self.values
        else:
            nz = _gather([(range(len(self.pattern)), self)], len(self.pattern))
        if self.sparsity.is_dense():
            return ca.reshape(nz, self.sparsity.size1(), self.sparsity.size2())
        out = ca.MX(self.sparsity, 0)
        out.nz[:] = nz
        return out


def _value(x) -> _Value:
    """``x`` (a value of the graph, an MX or a DM) as a :class:`_Value`."""
    v = _Value.of(x)
    if v is None:
        raise TypeError(
            f"a value of a Calls graph must be an MX, a DM or a step's result, got {type(x).__name__}"
        )
    return v


def _gather(items: list[tuple[Sequence[int], _Value]], size: int) -> ca.MX:
    """A column of ``size`` entries holding, for each ``(targets, value)`` of ``items``, the
    value's nonzeros at the entries ``targets``, zeros elsewhere: one concatenation of the
    values' columns and one gather."""
    columns: list = []
    offsets: dict[int, int] = {}  # a values column (by identity) -> its start in the concatenation
    constants: dict[float, int] = {0.0: 0}
    source: list = [("c", 0)] * size
    for targets, v in items:
        if v.values is not None and id(v.values) not in offsets:
            offsets[id(v.values)] = sum(int(c.numel()) for c in columns)
            columns.append(v.values)
        for at, t in zip(targets, v.pattern, strict=True):
            if isinstance(t, tuple):
                source[at] = ("c", constants.setdefault(t[1], len(constants)))
            else:
                source[at] = ("v", offsets[id(v.values)] + t)
    n_values = sum(int(c.numel()) for c in columns)
    everything = ca.vertcat(*columns, ca.MX(ca.DM(list(constants))))
    return everything[[x if kind == "v" else n_values + x for kind, x in source]]


class Calls:
    """A stage that makes each step of the recursions a call of a small SX Function in an MX
    graph (CasADi keeps a Function called with MX arguments a call), so that the C of a
    recursion holds each kind of step once instead of once per joint.

    The steps of joints with the same structure share one Function: the same step, the same
    static arguments (joint kind, axis, flags), and arguments of the same shape whose zeros and
    units sit at the same entries.  Every other number (a joint's offset, a general rotation
    entry, the armature) is an input of the call, and a step's results cross to the next as
    their non-constant entries only (one column per call), so that the zeros that make the
    inline expression cheap stay folded.  The results equal the inline ones to rounding.

    Parameters
    ----------
    prefix : str
        The start of the Functions' names (a C identifier).
    """

    split = True

    def __init__(self, prefix: str) -> None:
        self.prefix = prefix
        self.functions: dict = {}
        self._lock = threading.Lock()  # one Function per structure, from many threads too

    def __call__(self, step: Callable, *args):
        """The results of ``step(*args)``, each a value of the MX graph, through the Function of
        its structure (built on the first call of that structure)."""
        leaves: list = []
        shape = _flatten(args, leaves)
        values = [_Value.of(leaf) for leaf in leaves]
        # The inputs of the call: each values column once (the results of one call are one).
        slots: dict[int, int] = {}
        columns: list = []
        leaf_keys: list = []
        for v, leaf in zip(values, leaves, strict=True):
            if v is None:
                leaf_keys.append(("s", leaf))
                continue
            slot = None
            if v.values is not None:
                slot = slots.setdefault(id(v.values), len(columns))
                if slot == len(columns):
                    columns.append(v.values)
            leaf_keys.append((slot, v.key()))
        key = (step, shape, tuple(leaf_keys), tuple(int(c.numel()) for c in columns))
        with self._lock:
            entry = self.functions.get(key)
            if entry is None:
                entry = self.functions[key] = self._build(step, shape, leaves, values, leaf_keys, columns)
        fn, out_shape, template = entry
        packed = fn.call(columns)[0] if fn.n_out() else None
        out = [t[1] if t[0] == "static" else _Value(t[1], t[2], packed) for t in template]
        return _unflatten(out_shape, iter(out))

    def _build(
        self, step: Callable, shape, leaves: list, values: list, leaf_keys: list, columns: list
    ) -> tuple:
        symbols = [ca.SX.sym(f"i{k}", int(c.numel())) for k, c in enumerate(columns)]
        inputs = [
            leaf if v is None else v.symbolic(ca.SX() if k[0] is None else symbols[k[0]])
            for v, leaf, k in zip(values, leaves, leaf_keys, strict=True)
        ]
        out_leaves: list = []
        out_shape = _flatten(step(*_unflatten(shape, iter(inputs))), out_leaves)
        template: list = []
        distinct: list = []
        index: dict[int, int] = {}  # an expression node -> its entry in the one output
        for o in out_leaves:
            if not isinstance(o, (ca.SX, ca.DM)):
                template.append(("static", o))
                continue
            o = ca.SX(o)
            pattern: list = []
            for j in range(o.nnz()):
                e = o.nz[j]
                if e.is_constant():
                    pattern.append(("c", float(ca.DM(e))))
                    continue
                k = index.setdefault(e.element_hash(), len(distinct))
                if k == len(distinct):
                    distinct.append(e)
                pattern.append(k)
            template.append(("value", o.sparsity(), tuple(pattern)))
        name = f"{self.prefix}_{step.__name__.strip('_')}_{len(self.functions)}"
        outputs = [ca.vertcat(*distinct)] if distinct else []
        return ca.Function(name, symbols, outputs, {"cse": True}), out_shape, template

    def vertcat(self, items: Sequence) -> ca.MX:
        """The column of ``items`` (values of the graph, MX or DM, scalars or columns)."""
        parts: list[tuple[Sequence[int], _Value]] = []
        at = 0
        for x in items:
            v = _value(x)
            parts.append((range(at, at + len(v.pattern)), v))
            at += len(v.pattern)
        return _gather(parts, at)

    def matrix(self, shape: tuple[int, int], entries: dict) -> ca.MX:
        """A dense matrix of ``shape`` with ``entries`` ``{(i, k): block}`` (values of the graph,
        MX or DM, each block's first entry at ``(i, k)``), zeros elsewhere: one concatenation of
        the blocks' values and one gather."""
        parts: list[tuple[Sequence[int], _Value]] = []
        for (i, k), value in entries.items():
            v = _value(value)
            rows, cols = v.sparsity.get_triplet()
            parts.append(([(k + b) * shape[0] + i + a for a, b in zip(rows, cols, strict=True)], v))
        return ca.reshape(_gather(parts, shape[0] * shape[1]), shape[0], shape[1])

    def mx(self, value):
        """A value of the graph as an MX (an MX or DM as it is)."""
        return value.mx() if isinstance(value, _Value) else value


def _placement(kind: tuple, R0: Expr, p0: Expr, qi) -> tuple[Expr, Expr]:
    """``(R, r)`` of a joint of ``kind`` (:func:`_kind`) at ``qi``, placed at ``(R0, p0)``."""
    name, axis, scale = kind
    if name == "revolute":
        return R0 @ _rotation_about(axis, scale * qi), p0
    return R0, p0 + R0 @ (_snap(axis) * (scale * qi))


def _kind(j: Joint) -> tuple[str, tuple[float, ...], float]:
    """What shapes a joint's expressions: ``(kind, axis, scale)``."""
    return j.kind, tuple(float(a) for a in j.axis), float(j.scale)


def _placements(joints: Sequence[Joint], q, stage) -> list:
    """``(R_i, r_i)`` of each joint (:func:`link_placements`) through ``stage``."""
    return [
        stage(_placement, _kind(j), _snap(j.origin[:3, :3]), _snap(j.origin[:3, 3]), q[i])
        for i, j in enumerate(joints)
    ]


def link_placements(joints: Sequence[Joint], q: ca.SX) -> list[tuple[Expr, Expr]]:
    """``(R_i, r_i)`` of each joint frame in its parent's: ``R_i`` the rotation (parent
    axes of the child's), ``r_i`` the child origin in the parent's frame."""
    return _placements(joints, q, INLINE)


def _frame(T_parent: Expr, R: Expr, r: Expr) -> ca.SX:
    """The world transform of a joint frame from its parent's and its placement ``(R, r)``."""
    T = ca.SX.eye(4)
    T[0:3, 0:3], T[0:3, 3] = R, r
    return T_parent @ T


def forward_kinematics(joints: Sequence[Joint], q: ca.SX, base: np.ndarray, *, stage=INLINE) -> list[ca.SX]:
    """World transform (4x4 SX) of each joint frame (``stage``: see the module docstring)."""
    base_T = _snap(np.asarray(base, dtype=float))
    frames: list = []
    for (R, r), j in zip(_placements(joints, q, stage), joints, strict=False):
        frames.append(stage(_frame, base_T if j.parent < 0 else frames[j.parent], R, r))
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


def _motion_subspace(kind: tuple) -> tuple[ca.DM, ca.DM]:
    """``(Sw, Sv)``: the motion of a unit velocity of a joint of ``kind`` (:func:`_kind`)."""
    name, axis, scale = kind
    a = _snap(axis) * scale
    zero = ca.DM.zeros(3)
    return (a, zero) if name == "revolute" else (zero, a)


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


def _number(x):
    """A joint's number (an armature) as a DM, an input of a shared step; a symbol as it is."""
    return x if isinstance(x, (ca.SX, ca.MX)) else ca.DM(x)


def _rnea_down(kind: tuple, R: Expr, r: Expr, qdi, qddi, body, parent: tuple, loads: list) -> tuple:
    """One joint of the forward pass of :func:`rnea`: ``((w, dw, a), (n, f))`` of its body from its
    parent's ``(w, dw, a)`` and its own parameters ``body`` (10), with ``loads`` ``[(n, f), ...]``."""
    E = R.T
    pw, pdw, pa = parent
    Sw, Sv = _motion_subspace(kind)
    wi, dwi = E @ pw, E @ pdw
    ai = E @ (pa + ca.cross(pdw, r) + ca.cross(pw, ca.cross(pw, r)))
    if qdi is not None:
        wj = Sw * qdi
        dwi = dwi + ca.cross(wi, wj)
        if kind[0] != "revolute":  # the Coriolis term of a sliding origin
            ai = ai + 2 * ca.cross(wi, Sv * qdi)
        wi = wi + wj
    if qddi is not None:
        dwi, ai = dwi + Sw * qddi, ai + Sv * qddi
    m, h, I = body_inertia(body, 0)
    f_i = m * ai + ca.cross(dwi, h)
    n_i = I @ dwi + ca.cross(h, ai)
    if qdi is not None:
        f_i = f_i + ca.cross(wi, ca.cross(wi, h))
        n_i = n_i + ca.cross(wi, I @ wi)
    for n_k, f_k in loads:
        n_i, f_i = n_i + n_k, f_i + f_k
    return (wi, dwi, ai), (n_i, f_i)


def _rnea_up(kind: tuple, force: tuple, rotor, qddi, placement: tuple, parent_force: tuple | None) -> tuple:
    """One joint of the backward pass of :func:`rnea`: its torque from its body's net ``force``
    (its children's added), ``rotor * qddi`` added unless ``rotor`` is None, and its parent's
    force with this one added (None for a root)."""
    n_i, f_i = force
    Sw, Sv = _motion_subspace(kind)
    tau = ca.dot(Sw, n_i) + ca.dot(Sv, f_i)
    if rotor is not None:
        tau = tau + rotor * qddi
    if parent_force is None:
        return tau, None
    R, r = placement
    f_p = R @ f_i
    pn, pf = parent_force
    return tau, (pn + R @ n_i + ca.cross(r, f_p), pf + f_p)


def _base_motion(gravity: np.ndarray, base: np.ndarray) -> tuple[ca.DM, ca.DM, ca.DM]:
    """``(w, dw, a)`` of the base for :func:`rnea`: at rest, accelerating upwards at ``-g``
    (gravity through the recursion), in the base's axes."""
    g_base = np.asarray(base, dtype=float)[:3, :3].T @ np.asarray(gravity, dtype=float)
    zero = ca.DM.zeros(3)
    return zero, zero, _snap(-g_base)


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
    stage=INLINE,
) -> ca.SX:
    """Inverse dynamics ``tau = D(q) qdd + C(q, qd) qd + G(q)`` by the recursive
    Newton-Euler algorithm; ``qd = None`` or ``qdd = None`` stand for zeros, and a
    ``gravity`` of zeros drops ``G``.  The armature adds ``armature * qdd`` (``armature``:
    one per joint, replacing ``Joint.armature``; see the module docstring).

    ``load = (i, n, f)``: a wrench the motors bear at body ``i`` (moment ``n`` about its
    origin and force ``f``, in its frame), which adds ``J_i^T (n, f)`` without forming the
    Jacobian (:func:`tool_load`); a list of such loads (one per tool, ``None`` entries
    skipped) adds each.  ``stage``: see the module docstring.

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
    placements = _placements(joints, q, stage)
    base_motion = _base_motion(gravity, base)
    k = N_BODY_PARAMETERS
    # Each joint's entries are set before they are read (a parent comes before its children).
    motion: list[Any] = [None] * n
    force: list[Any] = [None] * n
    for i, j in enumerate(joints):
        motion[i], force[i] = stage(
            _rnea_down,
            _kind(j),
            *placements[i],
            None if qd is None else qd[i],
            None if qdd is None else qdd[i],
            p[k * i : k * i + k],
            base_motion if j.parent < 0 else motion[j.parent],
            [(n_k, f_k) for b, n_k, f_k in loads if b == i],
        )
    tau: list[Any] = [None] * n
    for i in reversed(range(n)):
        j = joints[i]
        moved = qdd is not None and (isinstance(rotor[i], (ca.SX, ca.MX)) or rotor[i])
        tau[i], pushed = stage(
            _rnea_up,
            _kind(j),
            force[i],
            _number(rotor[i]) if moved else None,
            qdd[i] if moved else None,
            placements[i],
            None if j.parent < 0 else force[j.parent],
        )
        if j.parent >= 0:
            force[j.parent] = pushed
    return stage.vertcat(tau)


def _rnea_body_regressor(kind: tuple, R: Expr, r: Expr, qdi, qddi, parent: tuple) -> tuple:
    """One joint of the forward pass of :func:`rnea_regressor`: ``(w, dw, a)`` of its body and
    the 6 x 10 matrix that maps the body's parameters to its net force ``(n, f)``."""
    body = ca.SX.sym("body", N_BODY_PARAMETERS)
    motion, (n_i, f_i) = _rnea_down(kind, R, r, qdi, qddi, body, parent, [])
    return motion, ca.jacobian(ca.vertcat(n_i, f_i), body)


def _regressor_start(kind: tuple, Y: ca.SX) -> tuple:
    """Body ``k``'s own entry of :func:`rnea_regressor`: joint ``k``'s motion ``S`` and ``S^T Y``."""
    S = ca.vertcat(*_motion_subspace(kind))
    return S, S.T @ Y


def _regressor_entries(placement: tuple, motions: list, Y: ca.SX) -> tuple:
    """The entries of a body below joints ``k`` in :func:`rnea_regressor`: their ``motions`` ``s``
    carried from the parent's frame into the body's (``X s``) and ``(X s)^T Y``."""
    R, r = placement
    out, rows = [], []
    for s in motions:
        s = _motion_in_child(R, r, s)
        out.append(s)
        rows.append(s.T @ Y)
    return out, rows


def rnea_regressor(
    joints: Sequence[Joint], q, qd, qdd, gravity: np.ndarray, base: np.ndarray, *, stage=INLINE
):
    """The regressor of :func:`rnea` in the bodies' parameters (no load): ``Y`` of shape
    ``(n, 10 n)`` with ``rnea(..., p) = Y p`` for the parameters ``p`` of the bodies (the
    armature, a constant, not included), computed without differentiating the recursion.

    Joint ``k`` feels body ``b`` of its subtree through ``tau_k = S_k^T X_kb^* f_b``, with
    ``f_b = Y_b p_b`` the body's net force, linear in its parameters (``Y_b``, 6 x 10, from
    the forward pass of :func:`rnea`), so that the entry ``(k, b)`` is ``(X_bk S_k)^T Y_b``:
    joint ``k``'s unit motion carried down to body ``b``, one motion transform per entry.
    ``stage``: see the module docstring."""
    n = len(joints)
    placements = _placements(joints, q, stage)
    base_motion = _base_motion(gravity, base)
    motion: list[Any] = [None] * n
    Y: list[Any] = [None] * n
    for i, j in enumerate(joints):
        motion[i], Y[i] = stage(
            _rnea_body_regressor,
            _kind(j),
            *placements[i],
            None if qd is None else qd[i],
            None if qdd is None else qdd[i],
            base_motion if j.parent < 0 else motion[j.parent],
        )
    k = N_BODY_PARAMETERS
    blocks = {}
    # The unit motions of the joints above each body (itself included), in its frame, by
    # batches of (joint, motion).
    motions: list[list[list]] = [[] for _ in range(n)]
    for b, j in enumerate(joints):
        if j.parent >= 0:
            for batch in motions[j.parent]:
                carried, rows = stage(_regressor_entries, placements[b], [s for _, s in batch], Y[b])
                for (i, _), row in zip(batch, rows, strict=True):
                    blocks[i, k * b] = row
                motions[b].append([(i, s) for (i, _), s in zip(batch, carried, strict=True)])
        own, blocks[b, k * b] = stage(_regressor_start, _kind(j), Y[b])
        _join(motions[b], (b, own))
    return stage.matrix((n, k * n), blocks)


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
    A, B, C = _rotated(R, A), R @ B @ R.T, _rotated(R, C)
    rx = ca.skew(r)
    rC = rx @ C
    out = ca.SX(6, 6)
    out[0:3, 0:3] = _symmetric(A + rx @ B.T - B @ rx - rC @ rx)
    out[0:3, 3:6] = B + rC
    out[3:6, 0:3] = (B + rC).T
    out[3:6, 3:6] = C
    return out


def _rotate_symmetric(R: Expr, S) -> ca.SX:
    """``R S R^T`` of a symmetric 3x3 ``S`` and a rotation ``R``, symmetric by construction, in
    about 60 operations instead of 90 (the decomposition of metapod's and Pinocchio's
    ``Symmetric3``).

    With ``s = S_22``, ``S = s 1 + L E^T + [w]x``, where ``E`` holds the first two columns of the
    identity, ``L = [[S_00 - s, S_01], [S_01, S_11 - s], [2 S_02, 2 S_12]]`` and ``w = (-S_12,
    S_02, 0)``.  A rotation keeps ``s 1``, carries ``[w]x`` to ``[R w]x`` and the trace: so the
    lower entries of rows 1 and 2 are ``(R L)_i . R_j,01`` plus those of ``[R w]x``, and the first
    diagonal entry is the trace less the other two.  It needs ``R`` orthonormal (joint origins
    are, to rounding: ``Joint`` refuses a rotation off by more than 1e-9)."""
    s = S[2, 2]
    a, c = S[0, 0] - s, S[1, 1] - s
    L = ca.vertcat(ca.horzcat(a, S[0, 1]), ca.horzcat(S[0, 1], c), ca.horzcat(2 * S[0, 2], 2 * S[1, 2]))
    Y = [R[i, :] @ L for i in (1, 2)]  # rows 1 and 2 of R L
    Rw = R[:, 1] * S[0, 2] - R[:, 0] * S[1, 2]

    def P(i: int, j: int):
        return Y[i - 1][0] * R[j, 0] + Y[i - 1][1] * R[j, 1]

    out = ca.SX(3, 3)
    p11, p22 = P(1, 1), P(2, 2)
    out[0, 0] = a + c - p11 - p22 + s
    out[1, 1], out[2, 2] = p11 + s, p22 + s
    out[1, 0] = out[0, 1] = P(1, 0) + Rw[2]
    out[2, 0] = out[0, 2] = P(2, 0) - Rw[1]
    out[2, 1] = out[1, 2] = P(2, 1) + Rw[0]
    return out


def _plain_rotation(R: Expr, S) -> ca.SX:
    """``R S R^T`` of a symmetric ``S`` by the product, its lower triangle mirrored."""
    return _symmetric(R @ S @ R.T)


#: The cheaper of the two rotations of :func:`_rotated` for each pattern of constant entries of a
#: rotation (the entry where constant, None where not), counted once per pattern.
_ROTATIONS: dict[tuple, Callable] = {}


def _rotated(R: Expr, S) -> ca.SX:
    """``R S R^T`` of a symmetric ``S``, symmetric by construction: by :func:`_rotate_symmetric`
    or the plain product, whichever takes fewer operations for a rotation with ``R``'s constant
    entries (counted on a general symmetric ``S``, once per pattern: :data:`_ROTATIONS`).  Where
    ``R`` has constant entries (an axis along one of the frame's), the plain product folds them,
    and may cost less."""
    R = ca.SX(R)
    entries = [R[i, k] for k in range(3) for i in range(3)]
    key = tuple(float(ca.DM(e)) if e.is_constant() else None for e in entries)
    if key not in _ROTATIONS:
        T = ca.tril2symm(ca.SX.sym("S", ca.Sparsity.lower(3)))
        x = ca.vertcat(*ca.symvar(R), *ca.symvar(T))

        def cost(rotate: Callable) -> int:
            return ca.Function("cost", [x], [ca.vec(rotate(R, T))], {"cse": True}).n_instructions()

        _ROTATIONS[key] = min((_rotate_symmetric, _plain_rotation), key=cost)
    return _ROTATIONS[key](R, S)


def _inertia_to_parent(m, h, I, R, r):
    """A body's ``(m, h, I)`` (mass, first moment, rotational inertia about the origin) in
    its parent's frame: ``h' = R h + m r``, ``I' = R I R^T - [r]x[R h]x - [R h]x[r]x -
    m [r]x^2``.  Kept in this compact form, the composite inertias stay exact sums of
    rigid-body terms, which CasADi folds better than a dense 6x6 product.  With ``c = R h + m r
    / 2`` the shift is ``2 (r . c) 1 - (r c^T + c r^T)``, symmetric by construction."""
    Rh = R @ h
    c = Rh + (m / 2) * r
    rc = ca.dot(r, c)
    out = _rotated(R, I)
    for i in range(3):
        for k in range(i, 3):
            e = out[i, k] - (r[i] * c[k] + c[i] * r[k]) + (2 * rc if i == k else 0)
            out[i, k] = out[k, i] = e
    return m, Rh + m * r, out


def _composite(inertia) -> tuple:
    """A composite inertia ``(m, h, I)`` of :func:`crba`: ``inertia`` itself, or a body's from its
    10 parameters (a body with no child yet)."""
    return inertia if isinstance(inertia, tuple) else body_inertia(inertia, 0)


def _crba_composite(inertia, placement: tuple, parent) -> tuple:
    """The parent's composite inertia ``(m, h, I)`` with a child's ``inertia`` added (:func:`crba`;
    either of them a body's 10 parameters, :func:`_composite`)."""
    pm, ph, pI = _inertia_to_parent(*_composite(inertia), *placement)
    m, h, I = _composite(parent)
    return m + pm, h + ph, I + pI


def _crba_diagonal(kind: tuple, inertia, rotor) -> tuple:
    """``((n, f), D_ii)``: the force of a unit motion of joint ``i`` of its composite ``inertia``
    (:func:`_composite`), and its diagonal entry (with the armature ``rotor``), for :func:`crba`."""
    Sw, Sv = _motion_subspace(kind)
    m, h, I = _composite(inertia)
    fn, ff = _apply_inertia(m, h, I, Sw, Sv)
    return (fn, ff), ca.dot(Sw, fn) + ca.dot(Sv, ff) + rotor


def _crba_transfer(kind: tuple, placement: tuple, forces: list) -> tuple:
    """``([(n, f), ...], [D_ik, ...])``: ``forces`` carried from a joint's frame to its parent's,
    joint ``k`` of ``kind``, and the entries of ``D`` they make there (:func:`crba`)."""
    R, r = placement
    Sw, Sv = _motion_subspace(kind)
    out, entries = [], []
    for fn, ff in forces:
        ff = R @ ff
        fn = R @ fn + ca.cross(r, ff)
        out.append((fn, ff))
        entries.append(ca.dot(Sw, fn) + ca.dot(Sv, ff))
    return out, entries


def _crba_last_transfer(kind: tuple, placement: tuple, forces: list) -> tuple:
    """``([], [D_ik, ...])``: the entries of ``D`` that ``forces`` make at a root joint ``k`` of
    ``kind`` (:func:`crba`), which carries them no further: ``S_k . (X^T f) = (X S_k) . f``, the
    joint's motion in the child's frame dotted with each force where it is, instead of each
    force carried up (one 6-vector dot product instead of a transform)."""
    R, r = placement
    m = _motion_in_child(R, r, ca.vertcat(*_motion_subspace(kind)))
    return [], [ca.dot(m[0:3], fn) + ca.dot(m[3:6], ff) for fn, ff in forces]


#: The most forces (:func:`crba`) or motions (:func:`rnea_regressor`) one step carries through
#: a joint: the calls of a :class:`Calls` graph are fewer, each a little larger.
_BATCH = 8


def _join(batches: list[list], item) -> list[list]:
    """``batches`` with ``item`` added to the last one, or to a new one where that is full."""
    if batches and len(batches[-1]) < _BATCH:
        batches[-1].append(item)
    else:
        batches.append([item])
    return batches


def crba(joints: Sequence[Joint], q: ca.SX, p: ca.SX, *, armature=None, stage=INLINE) -> ca.SX:
    """The joint-space inertia matrix ``D(q)`` by the composite-rigid-body algorithm
    (armature on the diagonal; ``armature`` as in :func:`rnea`), with the composite
    inertias in compact form ``(m, h, I)`` (as Pinocchio keeps them).  ``stage``: see the
    module docstring."""
    n = len(joints)
    rotor = _armatures(joints, armature)
    placements = _placements(joints, q, stage)
    k = N_BODY_PARAMETERS
    comp: list[Any] = [p[k * i : k * i + k] for i in range(n)]  # each body's parameters, then (m, h, I)
    entries = {}
    # The forces of unit motions of the joints below each joint, in its frame, by batches of
    # (joint, force): each is carried up to the root, making one entry of D per joint it passes.
    pending: list[list[list]] = [[] for _ in range(n)]
    for i in reversed(range(n)):
        j = joints[i]
        if j.parent >= 0:
            comp[j.parent] = stage(_crba_composite, comp[i], placements[i], comp[j.parent])
        force, entries[i, i] = stage(_crba_diagonal, _kind(j), comp[i], _number(rotor[i]))
        if j.parent < 0:
            continue
        # Into a root joint the forces go no further: its entries alone (_crba_last_transfer).
        last = joints[j.parent].parent < 0
        for batch in _join(pending[i], (i, force)):
            forces, made = stage(
                _crba_last_transfer if last else _crba_transfer,
                _kind(joints[j.parent]),
                placements[i],
                [f for _, f in batch],
            )
            for (b, _), d in zip(batch, made, strict=True):
                entries[b, j.parent] = entries[j.parent, b] = d
            if not last:
                pending[j.parent].append([(b, f) for (b, _), f in zip(batch, forces, strict=True)])
    return stage.matrix((n, n), entries)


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


def _aba_down(kind: tuple, placement: tuple, qdi, body, parent_v, loads: list) -> tuple:
    """One joint of the first pass of :func:`aba`: the velocity ``v``, the velocity-product
    acceleration ``c``, the spatial inertia and the bias force of its body (``loads`` added)."""
    S = ca.vertcat(*_motion_subspace(kind))
    vj = S * qdi
    v = vj if parent_v is None else _motion_in_child(placement[0], placement[1], parent_v) + vj
    pA = _velocity_product_force(body_inertia(body, 0), v)
    for n_k, f_k in loads:
        pA = pA + ca.vertcat(n_k, f_k)
    return v, _cross_motion(v, vj), _spatial_inertia(body, 0), pA


def _aba_up(kind: tuple, IA, pA, c, taui, rotor, placement: tuple, parent: tuple | None) -> tuple:
    """One joint of the second pass of :func:`aba`: ``U``, ``1/d`` and ``u`` of the joint and its
    parent's articulated inertia and bias force with this body's added (None for a root)."""
    S = ca.vertcat(*_motion_subspace(kind))
    U = IA @ S
    d_inv = 1 / (ca.dot(S, U) + rotor)
    u = taui - ca.dot(S, pA)
    if parent is None:
        return U, d_inv, u, None
    # U/d once per joint: CasADi writes x * (1/d) as x / d, one division per use.
    Ud = U * d_inv
    Ia = _symmetric(IA - Ud @ U.T)
    pa = pA + Ia @ c + Ud * u
    R, r = placement
    return (
        U,
        d_inv,
        u,
        (parent[0] + _articulated_to_parent(R, r, Ia), parent[1] + _force_in_parent(R, r, pa)),
    )


def _aba_accel(kind: tuple, placement: tuple, a_parent, c, U, d_inv, u) -> tuple:
    """One joint of the last pass of :func:`aba`: its acceleration and its body's."""
    S = ca.vertcat(*_motion_subspace(kind))
    a_in = _motion_in_child(placement[0], placement[1], a_parent) + c
    qdd = d_inv * (u - ca.dot(U, a_in))
    return qdd, a_in + S * qdd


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
    stage=INLINE,
) -> ca.SX:
    """Forward dynamics ``qdd = D^-1 (tau - C qd - G)`` by the articulated-body algorithm
    (Featherstone): three recursions, ``O(n)`` operations, no mass matrix and no
    factorization.  The armature adds to each joint's articulated inertia; ``load`` and
    ``armature`` as in :func:`rnea` (``load``: a wrench the motors bear, ``- J^T F`` on the
    right-hand side); ``stage``: see the module docstring.

    The transforms act on 3-vectors and 3x3 blocks, and the articulated inertias are kept
    symmetric (one expression per pair of entries), as Pinocchio does."""
    n = len(joints)
    loads = _loads(load)
    rotor = _armatures(joints, armature)
    placements = _placements(joints, q, stage)
    g_base = np.asarray(base, dtype=float)[:3, :3].T @ np.asarray(gravity, dtype=float)
    k = N_BODY_PARAMETERS
    # Each joint's entries are set before they are read (a parent comes before its children).
    v: list[Any] = [None] * n
    c: list[Any] = [None] * n
    IA: list[Any] = [None] * n
    pA: list[Any] = [None] * n
    for i, j in enumerate(joints):
        v[i], c[i], IA[i], pA[i] = stage(
            _aba_down,
            _kind(j),
            placements[i],
            qd[i],
            p[k * i : k * i + k],
            None if j.parent < 0 else v[j.parent],
            [(n_k, f_k) for b, n_k, f_k in loads if b == i],
        )
    U: list[Any] = [None] * n
    d_inv: list[Any] = [None] * n
    u: list[Any] = [None] * n
    for i in reversed(range(n)):
        j = joints[i]
        parent = None if j.parent < 0 else (IA[j.parent], pA[j.parent])
        U[i], d_inv[i], u[i], parent = stage(
            _aba_up, _kind(j), IA[i], pA[i], c[i], tau[i], _number(rotor[i]), placements[i], parent
        )
        if j.parent >= 0:
            IA[j.parent], pA[j.parent] = parent
    # The base accelerates upwards at -g: gravity through the recursion.
    a_base = ca.DM(np.r_[0.0, 0.0, 0.0, -g_base])
    a: list[Any] = [None] * n
    qdd: list[Any] = [None] * n
    for i, j in enumerate(joints):
        qdd[i], a[i] = stage(
            _aba_accel,
            _kind(j),
            placements[i],
            a_base if j.parent < 0 else a[j.parent],
            c[i],
            U[i],
            d_inv[i],
            u[i],
        )
    return stage.vertcat(qdd)


def _wrench_in_body(T: Expr, c: Expr, F) -> tuple:
    """``(n, f)`` of the wrench ``F`` (world axes, at the point ``c`` of the body whose world
    transform is ``T``) in the body's frame (:func:`tool_load`)."""
    R = T[0:3, 0:3]
    f_body, m_body = R.T @ F[0:3], R.T @ F[3:6]
    return m_body + ca.cross(c, f_body), f_body


def tool_load(frames: list[ca.SX], joint: int, placement: np.ndarray, F: ca.SX, *, stage=INLINE):
    """The wrench ``F = (f, m)`` (world axes, at the tool origin; the load the motors bear)
    as ``(joint, n, f)`` in the frame of the body that carries the tool, for :func:`rnea`
    and :func:`aba`; ``None`` for a tool on the base, which no joint feels.  ``stage``: see
    the module docstring."""
    if joint < 0:
        return None
    c = _snap(np.asarray(placement, dtype=float)[:3, 3])
    return (joint, *stage(_wrench_in_body, frames[joint], c, F))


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
