"""What every dynamic model offers: named CasADi Functions with the inertial parameters
``p`` as an input, and numpy methods that bind ``p`` to its nominal value.

:class:`DynamicsModel` is shared by :class:`~casadi_manip.model.robot.Robot` (any
kinematic tree, recursive algorithms) and
:class:`~casadi_manip.paper.robot.MobileManipulator` (the paper's robot and its
variants).  Its Functions (see :data:`FUNCTION_SIGNATURES`) are built once, from one
:class:`~casadi_manip.model.lagrangian.EquationsOfMotion`; the Christoffel
``coriolis_matrix`` and the ``regressor`` are built only on first use.

Every numpy method checks its result: finite inputs that produce NaN or inf (an
overflow) raise :class:`~casadi_manip.NumericalError` naming the Function and its inputs,
and the methods that solve with the mass matrix (``forward_dynamics``,
``state_derivative`` and the linearization) also raise it where ``D(q)`` is singular or
ill-conditioned: reciprocal condition number below :data:`RCOND_MIN`.

Threads and pickling: the Functions built on first use, and :meth:`DynamicsModel.compiled`,
are built once under a lock, so many threads may ask for them at once; a model pickles as
the arguments it is built from and is built again when unpickled (its CasADi SX cannot be
pickled), with identical results.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Protocol

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._checks import NumericalError, as_instance, as_vector, as_wrench, check_finite
from .lagrangian import EquationsOfMotion, _ldl_solve, ldl, spd_reciprocal_condition

__all__ = [
    "FUNCTION_SIGNATURES",
    "RCOND_MIN",
    "DynamicsModel",
    "FunctionTable",
    "Model",
    "as_model",
    "check_mass_matrix",
    "deinterleave",
    "interleave",
]

#: Smallest reciprocal condition number ``1 / (|D|_1 |D^-1|_1)`` of the mass matrix (0 where
#: ``D`` is not positive definite; :func:`~.lagrangian.spd_reciprocal_condition`) that the
#: methods solving with it accept, interpreted and compiled.  Below it, ``D^-1`` amplifies
#: the rounding of ``D`` (about ``1e-16`` of it) beyond ``1e-4`` of the result: a joint that
#: moves (almost) no inertia at this configuration, such as a link with no inertia about an
#: axis it turns about.
RCOND_MIN = 1e-12

#: name -> (inputs, outputs) of every dynamics Function of a model.
FUNCTION_SIGNATURES = {
    "mass_matrix": (["q", "p"], ["D"]),
    "coriolis_vector": (["q", "qd", "p"], ["Cqd"]),
    "gravity_vector": (["q", "p"], ["G"]),
    "wrench_jacobian": (["q"], ["J"]),
    "tool_position": (["q"], ["position"]),
    "forward_dynamics": (["q", "qd", "tau", "F", "p"], ["qdd"]),
    "inverse_dynamics": (["q", "qd", "qdd", "F", "p"], ["tau"]),
    "energy": (["q", "qd", "p"], ["T", "U", "E"]),
    "state_derivative": (["x", "u", "F", "p"], ["xdot"]),
    "linearization": (["x", "u", "F", "p"], ["A", "B"]),
    "coriolis_matrix": (["q", "qd", "p"], ["C"]),
    "regressor": (["q", "qd", "qdd"], ["Y"]),
    "joint_torque": (["qd", "p"], ["tau"]),
}


def interleave(q: ArrayLike, qd: ArrayLike) -> np.ndarray:
    """State of Eq. 37: ``x = (q1, qd1, q2, qd2, ...)`` from ``q`` and ``qd``.

    Parameters
    ----------
    q : array_like, shape (n,)
        Joint positions.
    qd : array_like, shape (n,)
        Joint velocities.
    """
    return np.column_stack([np.asarray(q, dtype=float), np.asarray(qd, dtype=float)]).ravel()


def deinterleave(x: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """``(q, qd)`` of an interleaved state.

    Parameters
    ----------
    x : array_like, shape (2 n,)
        An interleaved state ``(q1, qd1, q2, qd2, ...)``.
    """
    x = np.asarray(x)
    return x[0::2], x[1::2]


def check_mass_matrix(rcond: float, q: np.ndarray, function: str, inputs: tuple[str, ...] = ()) -> None:
    """Raise :class:`~casadi_manip.NumericalError` if ``rcond``, the reciprocal condition of
    the mass matrix at ``q`` (``mass_matrix_rcond``), is below :data:`RCOND_MIN`."""
    if not rcond >= RCOND_MIN:
        raise NumericalError(
            f"{function}: the mass matrix is singular or ill-conditioned at q={np.asarray(q).tolist()} "
            f"(reciprocal condition {rcond:.3g} < {RCOND_MIN:g}), so the accelerations are not defined there: "
            "a joint moves (almost) no inertia in this configuration; give the bodies it moves inertia "
            "about its axis",
            function,
            inputs,
        )


#: Up to this many degrees of freedom a model's Functions are built with CasADi's
#: common-subexpression elimination (the same results: equal subexpressions computed once).  The
#: linearization has 13 to 30 % fewer operations on the UR5, the paper's variants and a 7-joint
#: chain, for at most 0.1 s; from 12 joints on it gains under 5 % for 0.3 s and more (7.7 s at 40
#: joints), as the recursions already share their terms.
CSE_MAX_DOF = 7

#: The Functions that solve with the mass matrix.
_SOLVING = ("forward_dynamics", "state_derivative", "linearization")
#: Function input names that the numpy methods call otherwise.
_ARGUMENT_NAMES = {"F": "wrench"}


def _argument_names(fn: ca.Function) -> tuple[str, ...]:
    return tuple(_ARGUMENT_NAMES.get(n, n) for n in fn.name_in())


class FunctionTable(dict):
    """A dict of named Functions in which some entries are built on first access.

    Safe from many threads: an entry is built once, under a lock, by the first thread that
    asks for it; the others wait for it, and a name is always either built or buildable.
    """

    def __init__(self, lazy: dict[str, Callable[[], ca.Function]] | None = None) -> None:
        super().__init__()
        self._lazy = dict(lazy or {})
        # Re-entrant: building one entry may ask for another of the same table.
        self._lock = threading.RLock()

    def __missing__(self, key: str) -> ca.Function:
        with self._lock:
            if dict.__contains__(self, key):  # built by another thread while this one waited
                return dict.__getitem__(self, key)
            if key not in self._lazy:
                raise KeyError(key)
            fn = self._lazy[key]()
            self[key] = fn
            del self._lazy[key]
            return fn

    def available(self) -> list[str]:
        """Names of every Function, built or not."""
        with self._lock:
            return [*self, *self._lazy]


def _rebuild(cls: type, arguments: dict, state: dict) -> DynamicsModel:
    """Unpickle a model: build it from its constructor ``arguments``, then set ``state``."""
    model = cls(**arguments)
    model.__dict__.update(state)
    return model


def _inverse_linearization(e: EquationsOfMotion, x: ca.SX, qdd: ca.SX) -> tuple[ca.SX, ca.SX]:
    """``A, B`` of the interleaved state ``x`` from the inverse dynamics' derivatives: ``d qdd /
    d(q, qd) = -D^-1 d ID / d(q, qd)`` at ``qdd = FD`` (``qdd``, in ``x``), ``d qdd / d tau = D^-1``
    (:meth:`DynamicsModel._build_dynamics`).  ``d ID / d(q, qd)`` by reverse-mode AD, one adjoint
    sweep of the inverse dynamics per row (``n`` sweeps): 3.5 to 5.6 % fewer operations than
    ``ca.jacobian``'s choice on the UR5 and chains of 7 and 12 joints."""
    n = e.q.numel()
    q, qd = x[0::2], x[1::2]
    qqd, eye = ca.vertcat(e.q, e.qd), ca.DM.eye(n)
    rows = [ca.jtimes(e.inverse, qqd, eye[:, i], True).T for i in range(n)]
    dID = ca.substitute(ca.vertcat(*rows), ca.vertcat(e.q, e.qd, e.qdd), ca.vertcat(q, qd, qdd))
    L, inv_d = ldl(ca.substitute(e.D, e.q, q))
    A, B = ca.SX(2 * n, 2 * n), ca.SX(2 * n, n)
    for i in range(n):
        A[2 * i, 2 * i + 1] = 1
    for j in range(n):  # the columns of q_j and qd_j, then of tau_j
        A[1::2, 2 * j] = -_ldl_solve(L, inv_d, dID[:, j])
        A[1::2, 2 * j + 1] = -_ldl_solve(L, inv_d, dID[:, n + j])
        B[1::2, j] = _ldl_solve(L, inv_d, eye[:, j])
    return A, B


class DynamicsModel:
    """Named dynamics Functions of one model and numpy methods over them.

    Subclasses set ``self.n_dof``, ``self.model``, ``self.parameter_names`` and the
    nominal ``self._p0``, then call :meth:`_build_dynamics` with the equations of motion
    and the SX of the tool point (the tools' points stacked, for several tools).

    The wrench input ``F`` of every dynamics Function has :attr:`n_wrench` entries: one
    ``(Fx, Fy, Fz, Mx, My, Mz)`` per tool, stacked in the order of :attr:`tool_names`
    (6 for a model with one tool, such as the paper's robot).

    ``check_functions`` holds ``mass_matrix_rcond(q, p) -> rcond``, the reciprocal
    condition of ``D`` that the methods solving with it compare with :data:`RCOND_MIN`,
    and those Functions with ``rcond`` as one more output (built on first use).

    A model pickles as ``self._arguments``, the keyword arguments of its constructor that
    subclasses record, and ``controller_defaults``.
    """

    n_dof: int
    model: str
    joint_names: tuple[str, ...]
    parameter_names: tuple[str, ...]
    controller_defaults: dict
    _p0: np.ndarray
    _arguments: dict
    #: Entries of the wrench input ``F``: 6 per tool (set from the equations of motion).
    n_wrench: int = 6
    #: The tools' names, in the order their wrenches stack in ``F`` (empty: one unnamed tool).
    tool_names: tuple[str, ...] = ()

    def __reduce__(self):
        # The SX Functions cannot be pickled: the model is built again from its arguments,
        # the same expressions in the same order, so its results are bitwise the same.
        return _rebuild, (type(self), self._arguments, {"controller_defaults": self.controller_defaults})

    # ----------------------------------------------------------------- building
    def _build_dynamics(self, e: EquationsOfMotion, tool_point: ca.SX) -> None:
        """Build the Function table from the equations of motion ``e`` and the tool point.

        The ``linearization`` comes the way the fastest rigid-body libraries get it, which needs
        ``e.forward`` to solve ``e.inverse`` (``inverse(q, qd, forward(q, qd, tau)) = tau``: a
        robot tree and its reduced models, the paper's Lagrangian variants;
        ``tests/analysis/test_analysis.py`` and ``tests/optimal/test_rti.py`` check A and B
        against the Jacobian of the forward dynamics): ``d qdd / d(q, qd) = -D^-1 d ID / d(q,
        qd)`` at ``qdd = FD`` and ``d qdd / d tau = D^-1``, the inverse dynamics differentiated
        (:func:`_inverse_linearization`) and ``D^-1`` applied through its ``LDL^T`` factors,
        column by column (0.66 to 0.93 of the operations of the forward dynamics' Jacobian on
        chains of 7 to 40 joints, ``docs/benchmarks.md``).
        """
        self.n_state = 2 * self.n_dof
        self.n_wrench = e.F.numel()
        self.eom = e
        self._compiled = None
        self._compile_lock = threading.Lock()
        self.functions = FunctionTable(
            {
                "coriolis_matrix": lambda: self._function(
                    "coriolis_matrix", [e.q, e.qd, e.p], [e.christoffel()]
                ),
                "regressor": lambda: self._function(
                    "regressor",
                    [e.q, e.qd, e.qdd],
                    [ca.jacobian(ca.substitute(e.inverse, e.F, ca.DM.zeros(e.F.numel())), e.p)],
                ),
            }
        )
        add = self._add
        add("mass_matrix", [e.q, e.p], [e.D])
        add("coriolis_vector", [e.q, e.qd, e.p], [e.Cqd])
        add("gravity_vector", [e.q, e.p], [e.G])
        add("wrench_jacobian", [e.q], [e.J])
        add("tool_position", [e.q], [tool_point])
        add("forward_dynamics", [e.q, e.qd, e.tau, e.F, e.p], [e.forward])
        add("inverse_dynamics", [e.q, e.qd, e.qdd, e.F, e.p], [e.inverse])
        add("energy", [e.q, e.qd, e.p], [e.T, e.U, e.T + e.U])
        add("joint_torque", [e.qd, e.p], [ca.SX.zeros(self.n_dof) if e.joint is None else e.joint])
        # State space of Eq. 37 (interleaved) and its linearization, Eqs. 36-39.
        x = ca.SX.sym("x", self.n_state)
        q, qd = x[0::2], x[1::2]
        qdd = ca.substitute(e.forward, ca.vertcat(e.q, e.qd), ca.vertcat(q, qd))
        xdot = ca.SX.zeros(self.n_state)
        xdot[0::2] = qd
        xdot[1::2] = qdd
        add("state_derivative", [x, e.tau, e.F, e.p], [xdot])
        A, B = _inverse_linearization(e, x, qdd)
        add("linearization", [x, e.tau, e.F, e.p], [A, B])
        # The reciprocal condition of D, and the Functions that solve with D with it as one
        # more output (one call for the numpy methods' check); built on first use.
        rcond = {
            "mass_matrix_rcond": lambda: ca.Function(
                "mass_matrix_rcond", [e.q, e.p], [spd_reciprocal_condition(e.D)], ["q", "p"], ["rcond"]
            )
        }
        self.check_functions = FunctionTable(
            {**rcond, **{name: (lambda name=name: self._append_rcond(name)) for name in _SOLVING}}
        )

    def _append_rcond(self, name: str) -> ca.Function:
        fn = self.functions[name]
        ins = fn.sx_in() if fn.is_a("SXFunction") else fn.mx_in()
        q = ins[0][0::2] if fn.name_in(0) == "x" else ins[0]
        rcond = self.check_functions["mass_matrix_rcond"](q, ins[-1])
        return ca.Function(name, ins, [*fn.call(ins), rcond], fn.name_in(), [*fn.name_out(), "rcond"])

    def _function(self, name: str, inputs: list, outputs: list, names_in=None, names_out=None) -> ca.Function:
        """The SX Function ``name`` (its names from :data:`FUNCTION_SIGNATURES` unless given), with
        common-subexpression elimination up to :data:`CSE_MAX_DOF` degrees of freedom."""
        if names_in is None:
            names_in, names_out = FUNCTION_SIGNATURES[name]  # (a name without an entry: no Function either)
        return ca.Function(name, inputs, outputs, names_in, names_out, {"cse": self.n_dof <= CSE_MAX_DOF})

    def _add(self, name: str, inputs: list, outputs: list, names_in=None, names_out=None) -> None:
        self.functions[name] = self._function(name, inputs, outputs, names_in, names_out)

    def compiled(self):
        """The dynamics methods running generated, compiled C.

        Built on first use (a C compiler is needed; ``CompilerNotFoundError``
        otherwise) and cached on disk and on this model.  Safe from many threads: the
        first builds it under a lock, the others wait and get the same one.  See
        :class:`casadi_manip.codegen.CompiledRobot`.
        """
        with self._compile_lock:
            if self._compiled is None:
                from ..codegen.compiled import CompiledRobot

                self._compiled = CompiledRobot(self)
            return self._compiled

    # ------------------------------------------------------------------ wrench
    @property
    def n_tools(self) -> int:
        """Number of tools, each with its own wrench (``n_wrench // 6``)."""
        return self.n_wrench // 6

    def as_wrench(self, value: ArrayLike | None, name: str = "wrench") -> np.ndarray:
        """``value`` as this model's wrench input ``F``, shape ``(n_wrench,)``: one
        ``(Fx, Fy, Fz, Mx, My, Mz)`` per tool, stacked in the order of :attr:`tool_names`;
        ``None`` means none (zeros).

        Parameters
        ----------
        value : array_like, shape (n_wrench,), or None
            The wrench [N, N m].
        name : str
            The argument's name, for the message.

        Raises
        ------
        ValueError
            Naming ``name`` and the entries expected (6 per tool, the tools named) for any
            other length, and for an entry that is not a finite real number.
        """
        return as_wrench(value, name, self.n_wrench, self.tool_names)

    # -------------------------------------------------------------- parameters
    @property
    def n_params(self) -> int:
        """Length of the inertial-parameter vector ``p``."""
        return len(self._p0)

    def inertial_parameters(self) -> np.ndarray:
        """The nominal inertial parameters ``p`` (a copy), shape ``(n_params,)``."""
        return self._p0.copy()

    def _params(self, p) -> np.ndarray:
        return self._p0 if p is None else as_vector(p, self.n_params, "p")

    # ------------------------------------------------------------------ calling
    def _q(self, q, name: str = "q") -> np.ndarray:
        return as_vector(q, self.n_dof, name)

    def _eval(self, name: str, *args, inputs: tuple[str, ...] | None = None) -> list[np.ndarray]:
        """The outputs of Function ``name`` at ``args``; NumericalError if one is not finite,
        naming the ``inputs`` (default: the method arguments, ``wrench`` for ``F``)."""
        fn = self.functions[name]
        out = [np.array(o) for o in fn.call(list(args))]
        check_finite(out, name, inputs or _argument_names(fn))
        return out

    def _eval_solving(self, name: str, *args, inputs: tuple[str, ...] | None = None) -> list[np.ndarray]:
        """:meth:`_eval` of a Function that solves with ``D(q)`` (``forward_dynamics``,
        ``state_derivative``, ``linearization``), after checking ``D`` with
        :func:`check_mass_matrix` at the same call."""
        fn = self.check_functions[name]
        *out, rcond = (np.array(o) for o in fn.call(list(args)))
        inputs = inputs or _argument_names(fn)
        q = args[0][0::2] if fn.name_in(0) == "x" else args[0]
        check_mass_matrix(float(rcond.item()), q, name, inputs)
        check_finite(out, name, inputs)
        return out

    def mass_matrix(self, q: ArrayLike, p: ArrayLike | None = None) -> np.ndarray:
        """Inertia matrix ``D(q)``, shape ``(n_dof, n_dof)``, symmetric positive definite.

        Parameters
        ----------
        q : array_like, shape (n_dof,)
            Joint positions [rad or m].
        p : array_like, shape (n_params,), optional
            Inertial parameters (10 per body, ``parameter_names`` order); default the nominal ones.
        """
        return self._eval("mass_matrix", self._q(q), self._params(p))[0]

    def coriolis_matrix(self, q: ArrayLike, qd: ArrayLike, p: ArrayLike | None = None) -> np.ndarray:
        """Christoffel-symbol ``C(q, qd)``, shape ``(n_dof, n_dof)``; ``Ddot - 2C`` is skew.

        Parameters
        ----------
        q : array_like, shape (n_dof,)
            Joint positions [rad or m].
        qd : array_like, shape (n_dof,)
            Joint velocities [rad/s or m/s].
        p : array_like, shape (n_params,), optional
            Inertial parameters (10 per body, ``parameter_names`` order); default the nominal ones.
        """
        return self._eval("coriolis_matrix", self._q(q), self._q(qd, "qd"), self._params(p))[0]

    def coriolis_vector(self, q: ArrayLike, qd: ArrayLike, p: ArrayLike | None = None) -> np.ndarray:
        """``C(q, qd) qd``, shape ``(n_dof,)``.

        Parameters
        ----------
        q : array_like, shape (n_dof,)
            Joint positions [rad or m].
        qd : array_like, shape (n_dof,)
            Joint velocities [rad/s or m/s].
        p : array_like, shape (n_params,), optional
            Inertial parameters (10 per body, ``parameter_names`` order); default the nominal ones.
        """
        return self._eval("coriolis_vector", self._q(q), self._q(qd, "qd"), self._params(p))[0].ravel()

    def gravity_vector(self, q: ArrayLike, p: ArrayLike | None = None) -> np.ndarray:
        """``G(q) = dU/dq``, shape ``(n_dof,)``.

        Parameters
        ----------
        q : array_like, shape (n_dof,)
            Joint positions [rad or m].
        p : array_like, shape (n_params,), optional
            Inertial parameters (10 per body, ``parameter_names`` order); default the nominal ones.
        """
        return self._eval("gravity_vector", self._q(q), self._params(p))[0].ravel()

    def wrench_jacobian(self, q: ArrayLike) -> np.ndarray:
        """Geometric Jacobian ``[v; omega]`` (world axes) of the point where the wrench acts,
        shape ``(n_wrench, n_dof)``: for several tools their ``(6, n_dof)`` Jacobians
        stacked in the order of :attr:`tool_names`, so that ``J^T F`` sums the tools'.

        Parameters
        ----------
        q : array_like, shape (n_dof,)
            Joint positions [rad or m].
        """
        return self._eval("wrench_jacobian", self._q(q))[0]

    def tool_position(self, q: ArrayLike) -> np.ndarray:
        """World position of the tool point, shape ``(3,)``; for several tools their
        positions stacked in the order of :attr:`tool_names`, shape ``(3 n_tools,)``.

        Parameters
        ----------
        q : array_like, shape (n_dof,)
            Joint positions [rad or m].
        """
        return self._eval("tool_position", self._q(q))[0].ravel()

    def forward_dynamics(
        self,
        q: ArrayLike,
        qd: ArrayLike,
        tau: ArrayLike,
        wrench: ArrayLike | None = None,
        p: ArrayLike | None = None,
    ) -> np.ndarray:
        """``qdd = D^-1 (tau - C qd - G - J^T F)``, shape ``(n_dof,)``; ``tau`` less the
        joint model's friction and offset (:meth:`joint_torque`) where the model has one.

        ``wrench`` is ``F = (Fx, Fy, Fz, Mx, My, Mz)`` in world axes at the wrench point,
        the load the motors bear (default none); one such 6-vector per tool, stacked.  Raises
        :class:`~casadi_manip.NumericalError` where ``D(q)`` is singular or ill-conditioned
        (:data:`RCOND_MIN`) or the result overflows.

        Parameters
        ----------
        q : array_like, shape (n_dof,)
            Joint positions [rad or m].
        qd : array_like, shape (n_dof,)
            Joint velocities [rad/s or m/s].
        tau : array_like, shape (n_dof,)
            Joint torques or forces [N m or N].
        wrench : array_like, shape (n_wrench,), optional
            ``F = (Fx, Fy, Fz, Mx, My, Mz)`` [N, N m] in world axes at the wrench point, one per
            tool (stacked); default none.
        p : array_like, shape (n_params,), optional
            Inertial parameters (10 per body, ``parameter_names`` order); default the nominal ones.
        """
        args = self._q(q), self._q(qd, "qd"), self._q(tau, "tau"), self.as_wrench(wrench), self._params(p)
        return self._eval_solving("forward_dynamics", *args)[0].ravel()

    def inverse_dynamics(
        self,
        q: ArrayLike,
        qd: ArrayLike,
        qdd: ArrayLike,
        wrench: ArrayLike | None = None,
        p: ArrayLike | None = None,
    ) -> np.ndarray:
        """``tau = D qdd + C qd + G + J^T F``, shape ``(n_dof,)``, plus the joint model's
        friction and offset (:meth:`joint_torque`) where the model has one.

        Parameters
        ----------
        q : array_like, shape (n_dof,)
            Joint positions [rad or m].
        qd : array_like, shape (n_dof,)
            Joint velocities [rad/s or m/s].
        qdd : array_like, shape (n_dof,)
            Joint accelerations [rad/s^2 or m/s^2].
        wrench : array_like, shape (n_wrench,), optional
            ``F = (Fx, Fy, Fz, Mx, My, Mz)`` [N, N m] in world axes at the wrench point, one per
            tool (stacked); default none.
        p : array_like, shape (n_params,), optional
            Inertial parameters (10 per body, ``parameter_names`` order); default the nominal ones.
        """
        args = self._q(q), self._q(qd, "qd"), self._q(qdd, "qdd"), self.as_wrench(wrench), self._params(p)
        return self._eval("inverse_dynamics", *args)[0].ravel()

    def joint_torque(self, qd: ArrayLike, p: ArrayLike | None = None) -> np.ndarray:
        """The joint model's friction and offset, ``fv qd + fc tanh(qd / eps) + f0``, shape
        ``(n_dof,)``: the torque the motors supply beyond the rigid bodies' and the
        armature's (zeros for a model without a joint model; see
        :class:`~casadi_manip.model.robot.Robot`).

        Parameters
        ----------
        qd : array_like, shape (n_dof,)
            Joint velocities [rad/s or m/s].
        p : array_like, shape (n_params,), optional
            The parameters; default the nominal ones.
        """
        return self._eval("joint_torque", self._q(qd, "qd"), self._params(p))[0].ravel()

    def regressor(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> np.ndarray:
        """``Y(q, qd, qdd)``, shape ``(n_dof, n_params)``, with ``Y p = tau`` less the rotor
        (armature) torques where they are not in ``p`` (no joint model: they do not depend
        on ``p``); by automatic differentiation.  With a joint model ``Y p`` is the whole
        ``tau``, friction, offset and armature included.

        Parameters
        ----------
        q : array_like, shape (n_dof,)
            Joint positions [rad or m].
        qd : array_like, shape (n_dof,)
            Joint velocities [rad/s or m/s].
        qdd : array_like, shape (n_dof,)
            Joint accelerations [rad/s^2 or m/s^2].
        """
        return self._eval("regressor", self._q(q), self._q(qd, "qd"), self._q(qdd, "qdd"))[0]

    def energy(self, q: ArrayLike, qd: ArrayLike, p: ArrayLike | None = None) -> tuple[float, float]:
        """Kinetic and potential energy ``(T, U)`` [J].

        Parameters
        ----------
        q : array_like, shape (n_dof,)
            Joint positions [rad or m].
        qd : array_like, shape (n_dof,)
            Joint velocities [rad/s or m/s].
        p : array_like, shape (n_params,), optional
            Inertial parameters (10 per body, ``parameter_names`` order); default the nominal ones.
        """
        T, U, _ = self._eval("energy", self._q(q), self._q(qd, "qd"), self._params(p))
        return float(T.item()), float(U.item())

    def state_derivative(
        self, x: ArrayLike, u: ArrayLike, wrench: ArrayLike | None = None, p: ArrayLike | None = None
    ) -> np.ndarray:
        """``f(x, u)`` of Eq. 36 with the interleaved state ``x = (q1, qd1, ...)``; the checks of
        :meth:`forward_dynamics`.

        Parameters
        ----------
        x : array_like, shape (2 n_dof,)
            The state ``(q1, qd1, q2, qd2, ...)``.
        u : array_like, shape (n_dof,)
            Joint torques or forces [N m or N].
        wrench : array_like, shape (n_wrench,), optional
            ``F = (Fx, Fy, Fz, Mx, My, Mz)`` [N, N m] in world axes at the wrench point, one per
            tool (stacked); default none.
        p : array_like, shape (n_params,), optional
            Inertial parameters (10 per body, ``parameter_names`` order); default the nominal ones.
        """
        args = as_vector(x, self.n_state, "x"), self._q(u, "u"), self.as_wrench(wrench), self._params(p)
        return self._eval_solving("state_derivative", *args)[0].ravel()

    def linearize(
        self, x0: ArrayLike, u0: ArrayLike, wrench: ArrayLike | None = None, p: ArrayLike | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """``A = df/dx`` and ``B = df/du`` of :meth:`state_derivative` at ``(x0, u0)`` (Eqs.
        38-39); the checks of :meth:`forward_dynamics`.

        Parameters
        ----------
        x0 : array_like, shape (2 n_dof,)
            The operating state, interleaved as in Eq. 37.
        u0 : array_like, shape (n_dof,)
            The operating torques or forces [N m or N].
        wrench : array_like, shape (n_wrench,), optional
            A constant wrench at the wrench point [N, N m] (6 per tool, stacked); default none.
        p : array_like, shape (n_params,), optional
            Inertial parameters (10 per body, ``parameter_names`` order); default the nominal ones.

        Returns
        -------
        A : ndarray, shape (2 n_dof, 2 n_dof)
        B : ndarray, shape (2 n_dof, n_dof)
        """
        args = as_vector(x0, self.n_state, "x0"), self._q(u0, "u0"), self.as_wrench(wrench), self._params(p)
        A, B = self._eval_solving("linearization", *args, inputs=("x0", "u0", "wrench", "p"))
        return A, B


class Model(Protocol):
    """What the analyses, control laws, simulations and code generation take as "a model",
    their ``robot`` (or ``plant``) argument: the protocol of their type hints.

    Every :class:`DynamicsModel` (a :class:`~casadi_manip.model.robot.Robot` or a
    :class:`~casadi_manip.paper.robot.MobileManipulator`) is one.  This is the one
    definition of the idea for the whole package (``casadi_manip.model.dynamics.Model``);
    at run time the functions that take a model check it with :func:`as_model`.

    Attributes
    ----------
    n_dof : int
        Number of joints (length of ``q``, ``qd``, ``tau``).
    n_state : int
        Length of the interleaved state ``x`` (``2 n_dof``).
    n_params : int
        Length of the inertial-parameter vector ``p``.
    n_wrench : int
        Length of the wrench input ``F``: 6 per tool.
    n_tools : int
        Number of tools (``n_wrench // 6``).
    tool_names : tuple of str
        The tools' names, in the order of their wrenches (may be empty for one tool).
    model : str
        The model's name.
    joint_names : tuple of str
    parameter_names : tuple of str
    controller_defaults : dict
        The model's own default controller gains (may be empty).
    q_home : ndarray, shape (n_dof,)
        A home configuration.
    functions : FunctionTable
        The named dynamics Functions (:data:`FUNCTION_SIGNATURES`).
    """

    @property
    def n_dof(self) -> int: ...
    @property
    def n_state(self) -> int: ...
    @property
    def n_params(self) -> int: ...
    @property
    def n_wrench(self) -> int: ...
    @property
    def n_tools(self) -> int: ...
    @property
    def tool_names(self) -> tuple[str, ...]: ...
    @property
    def model(self) -> str: ...
    @property
    def joint_names(self) -> tuple[str, ...]: ...
    @property
    def parameter_names(self) -> tuple[str, ...]: ...
    @property
    def controller_defaults(self) -> dict: ...
    @property
    def q_home(self) -> np.ndarray: ...
    @property
    def functions(self) -> FunctionTable: ...

    def inertial_parameters(self) -> np.ndarray: ...
    def mass_matrix(self, q: ArrayLike, p: ArrayLike | None = None) -> np.ndarray: ...
    def coriolis_vector(self, q: ArrayLike, qd: ArrayLike, p: ArrayLike | None = None) -> np.ndarray: ...
    def gravity_vector(self, q: ArrayLike, p: ArrayLike | None = None) -> np.ndarray: ...
    def wrench_jacobian(self, q: ArrayLike) -> np.ndarray: ...
    def tool_position(self, q: ArrayLike) -> np.ndarray: ...
    def forward_dynamics(
        self,
        q: ArrayLike,
        qd: ArrayLike,
        tau: ArrayLike,
        wrench: ArrayLike | None = None,
        p: ArrayLike | None = None,
    ) -> np.ndarray: ...
    def inverse_dynamics(
        self,
        q: ArrayLike,
        qd: ArrayLike,
        qdd: ArrayLike,
        wrench: ArrayLike | None = None,
        p: ArrayLike | None = None,
    ) -> np.ndarray: ...
    def regressor(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> np.ndarray: ...
    def state_derivative(
        self, x: ArrayLike, u: ArrayLike, wrench: ArrayLike | None = None, p: ArrayLike | None = None
    ) -> np.ndarray: ...
    def linearize(
        self, x0: ArrayLike, u0: ArrayLike, wrench: ArrayLike | None = None, p: ArrayLike | None = None
    ) -> tuple[np.ndarray, np.ndarray]: ...


def as_model(robot, name: str = "robot") -> DynamicsModel:
    """``robot`` if it is a model: a :class:`DynamicsModel` (``Robot`` or
    ``MobileManipulator``, with its ``functions`` and ``n_dof``), else ``ValueError``
    naming ``name``."""
    return as_instance(robot, DynamicsModel, name)
