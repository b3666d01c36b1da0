"""``model.compiled()``: a model's dynamics running generated C through the fast path."""

from __future__ import annotations

import re
import threading
from collections.abc import Callable, Iterable

import numpy as np
from numpy.typing import ArrayLike

from .._checks import as_choice
from ..model.dynamics import RCOND_MIN, as_model
from .fastcall import ConditionCheck, Method, build_fast_module

__all__ = ["BUILDS", "KINEMATICS", "METHODS", "SPLIT_FROM", "SPLIT_LINEARIZATION_FROM", "CompiledRobot"]

#: The methods every compiled model has (the numpy methods of ``DynamicsModel``).
METHODS = (
    "forward_dynamics",
    "inverse_dynamics",
    "mass_matrix",
    "coriolis_vector",
    "gravity_vector",
    "wrench_jacobian",
    "tool_position",
    "regressor",
)
#: Kinematics methods, compiled when the model has them: ``tool_transform(q)`` of a
#: ``Robot``; ``tool_transform``, ``tool_pose`` and ``tool_jacobian`` of ``q7`` for a
#: ``MobileManipulator``.
KINEMATICS = ("tool_transform", "tool_pose", "tool_jacobian")
#: Function inputs that may be omitted when they come last, and their Python names:
#: the wrench (zeros when omitted) and the inertial parameters (the nominal ones).
_OPTIONAL = {"F": "wrench", "p": "p"}
#: The Python names of the linearization's inputs: those of ``DynamicsModel.linearize``.
_LINEARIZE_ARGS = {"x": "x0", "u": "u0"}
#: How the C of a :class:`CompiledRobot` is built: ``"inline"`` each Function one SX expression
#: (one straight-line C function), ``"split"`` the recursions' Functions as calls of small
#: Functions shared by the joints (``Robot.split_functions``), ``"auto"`` split from
#: :data:`SPLIT_FROM` degrees of freedom on (the linearization from :data:`SPLIT_LINEARIZATION_FROM`).
BUILDS = ("auto", "inline", "split")
#: From this many degrees of freedom on, ``compiled()`` builds a robot tree's recursions split
#: (``build="auto"``).  Measured on the chains of ``benchmarks/build_size.py``
#: (``docs/benchmarks.md``): at 20 joints the inline build takes 41 s of gcc against 12 s, and
#: its calls run 1.15 to 1.7 times as fast as the split ones; at 30, 127 s and 1 GB against
#: 18 s and 0.3 GB, the split calls taking 1.1 to 1.6 times as long (the mass matrix the most);
#: at 40, 302 s and 1.6 GB against 18 s, 1.0 to 1.7 times as long.
SPLIT_FROM = 30
#: From this many degrees of freedom on, ``compiled().linearize`` is built split (``build="auto"``):
#: the inline linearization takes 69 s of gcc and 0.7 GB at 12 joints, and minutes from 16 on;
#: the split one 10 to 26 s and at most 0.35 GB up to 40 joints, its calls taking 3 to 5 times as
#: long as the inline ones where both are built (7 and 12 joints).
SPLIT_LINEARIZATION_FROM = 16


def _split(model, build: str, joints: int) -> bool:
    """Whether a model's C is built split: ``build`` (:data:`BUILDS`) for a model that has split
    Functions (a ``Robot``; other models are always inline), ``"auto"`` from ``joints`` degrees of
    freedom on."""
    if not hasattr(model, "split_functions"):
        if build == "split":
            raise ValueError(
                f"build='split' needs a robot tree (a casadi_manip Robot), got {type(model).__name__}; "
                "its C is built inline"
            )
        return False
    return build == "split" or (build == "auto" and model.n_dof >= joints)


def _method(model, name: str, rename: dict[str, str] | None = None, split: bool = False) -> Method:
    # The Functions that solve with D(q) (forward_dynamics, state_derivative, linearization):
    # their Function with the reciprocal condition of D as the last output, checked in C at
    # the same call, as the numpy methods do.  A split build takes the split Function of the
    # name where there is one (the recursions'), the inline one otherwise.
    solving = name in model.check_functions.available()
    functions, checks = model.functions, model.check_functions
    if split and name in model.split_functions.available():
        functions, checks = model.split_functions, model.split_check_functions
    fn = checks[name] if solving else functions[name]
    names_in = fn.name_in()
    n_optional = 0
    while n_optional < len(names_in) and names_in[len(names_in) - 1 - n_optional] in _OPTIONAL:
        n_optional += 1
    optional = names_in[len(names_in) - n_optional :]
    n_required, rename = len(names_in) - n_optional, rename or {}
    args = tuple(rename.get(n, _OPTIONAL.get(n, n) if i >= n_required else n) for i, n in enumerate(names_in))
    defaults = tuple(model.inertial_parameters() if n == "p" else None for n in optional)
    condition = None
    if solving:  # D at q, or at the q = x[0::2] of an interleaved state
        shown = names_in.index("x") if "x" in names_in else names_in.index("q")
        condition = ConditionCheck(RCOND_MIN, shown, 2 if names_in[shown] == "x" else 1)
    return Method(fn, args, n_optional, defaults, condition)


class CompiledRobot:
    """The dynamics and kinematics methods of a model (``Robot`` or
    ``MobileManipulator``), compiled.

    Same names, arguments and results as the model's numpy methods (:data:`METHODS`,
    and the :data:`KINEMATICS` the model has): ``forward_dynamics(q, qd, tau,
    wrench=None, p=None)``, ``inverse_dynamics(q, qd, qdd, wrench=None, p=None)``,
    ``mass_matrix(q, p=None)``, ``coriolis_vector(q, qd, p=None)``,
    ``gravity_vector(q, p=None)``, ``wrench_jacobian(q)``, ``tool_position(q)``,
    ``regressor(q, qd, qdd)``.  An omitted ``wrench`` is zero; an omitted ``p`` is the
    model's nominal :meth:`inertial_parameters`, stored in the generated C.  Each is a C
    function (about a microsecond a call, against tens of microseconds interpreted).

    Arguments may be any array-like; a wrong shape, NaN, inf or a non-numeric value
    raises ``ValueError``.  A result with NaN or inf (finite arguments that overflowed)
    raises :class:`~casadi_manip.NumericalError`, and so does ``forward_dynamics`` where the
    mass matrix is singular or ill-conditioned (reciprocal condition below
    :data:`~casadi_manip.model.dynamics.RCOND_MIN`), checked in C at the same call, as the
    numpy methods do.  The compiled ``tool_jacobian`` does not check the Euler-angle
    singularity (``MobileManipulator.tool_jacobian`` does).  Built on first use and cached
    on disk, so a second process loads it in milliseconds.

    :meth:`linearize` gives ``A`` and ``B`` of the model's ``linearization`` Function in C;
    its module is built on its first call, not with the others (its C grows faster with the
    joints and takes longer to compile).

    The C of a robot tree of :data:`SPLIT_FROM` or more degrees of freedom is built *split*
    (``build="auto"``; the linearization's from :data:`SPLIT_LINEARIZATION_FROM` on): the
    recursions' Functions (forward and inverse dynamics, mass matrix, bias terms, regressor,
    linearization) as calls of small Functions, one per kind of joint step, shared by the joints
    (``Robot.split_functions``), instead of one straight-line C function each, whose compile time
    and memory grow with the joints; the results equal the inline ones to rounding.  At 40 joints
    a cold ``compiled()`` takes about 20 s instead of 5 minutes, and its calls take 1.0 to 1.7
    times as long; the linearization's 26 s, where the inline one does not compile in minutes
    (``docs/benchmarks.md``, ``benchmarks/build_size.py``).

    Parameters
    ----------
    model : Robot or MobileManipulator
    extra : iterable of str
        More of ``model.functions`` to compile, e.g. ``("coriolis_matrix",)`` (not built by
        default: its cost grows as ``n^3``).  A Function with several outputs (``energy``)
        returns a tuple of arrays; those that solve with the mass matrix
        (``state_derivative``, ``linearization``) check its condition as ``forward_dynamics``
        does.
    build : {"auto", "inline", "split"}
        How the C is built (:data:`BUILDS`): ``"auto"`` (default) split from :data:`SPLIT_FROM`
        degrees of freedom on (the linearization from :data:`SPLIT_LINEARIZATION_FROM`),
        ``"inline"`` or ``"split"`` (a ``Robot`` only) to force either.

    Examples
    --------
    >>> import numpy as np, casadi_manip as cm
    >>> robot = cm.MobileManipulator("consistent")
    >>> fast = robot.compiled()
    >>> q = np.array([0.0, 0.1, 0.2, 0.3])
    >>> bool(np.allclose(fast.mass_matrix(q), robot.mass_matrix(q), rtol=1e-14, atol=0))
    True
    >>> p = 1.1 * robot.inertial_parameters()
    >>> bool(np.allclose(fast.mass_matrix(q, p), robot.mass_matrix(q, p), rtol=1e-14, atol=0))
    True

    Notes
    -----
    It pickles as its model, ``extra`` and ``build``: unpickling builds the model again and
    loads the compiled module from the disk cache (compiling it only where the cache lacks
    it), the same machine code, so the results are bitwise the same.  Without ``extra`` and
    with the default ``build`` it is the unpickled model's own
    :meth:`~casadi_manip.model.dynamics.DynamicsModel.compiled`.

    Attributes
    ----------
    split : bool
        Whether the recursions' C is built split (see ``build``).
    split_linearization : bool
        Whether the C of :meth:`linearize` is built split.
    """

    def __init__(self, model, extra: Iterable[str] = (), build: str = "auto") -> None:
        self.robot = as_model(model, "model")
        self.build = as_choice(build, "build", BUILDS)
        self.split = _split(model, self.build, SPLIT_FROM)
        self.split_linearization = _split(model, self.build, SPLIT_LINEARIZATION_FROM)
        if isinstance(extra, str):
            extra = (extra,)
        extra = tuple(extra) if isinstance(extra, Iterable) else extra
        if not isinstance(extra, tuple) or not all(isinstance(name, str) for name in extra):
            raise ValueError(
                f"extra must be a Function name or an iterable of Function names, got {extra!r:.60}"
            )
        available = model.functions.available()
        names = [*METHODS, *(k for k in KINEMATICS if k in available)]
        for name in extra:
            if name not in available:
                raise ValueError(
                    f"{name!r} is not a Function of {model!r}; expected one of {sorted(available)}"
                )
            if name not in names:
                names.append(name)
        self.methods = tuple(names)
        self._extra = extra
        methods = [_method(model, name, split=self.split) for name in names]
        self._stem = re.sub(r"\W+", "_", model.model)[:16]
        self.module = build_fast_module(methods, stem=self._stem)
        for name in names:
            setattr(self, name, getattr(self.module, name))
        self._linearization: Callable | None = None  # the C function of linearize(), built on its first call
        self._linearization_lock = threading.Lock()

    def linearize(
        self, x0: ArrayLike, u0: ArrayLike, wrench: ArrayLike | None = None, p: ArrayLike | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """``A = df/dx`` and ``B = df/du`` at ``(x0, u0)`` in generated C: the model's
        :meth:`~casadi_manip.model.dynamics.DynamicsModel.linearize` (its ``linearization``
        Function, the same arguments, interleaved state, checks and errors).

        The first call builds the C under a lock (from a cold cache about 6 s for the UR5 and
        11 s for a 7-joint chain; cached on disk, so later processes load it); the next ones
        call it directly.  From Python a call takes about as long as Pinocchio's
        ``computeABADerivatives`` through its bindings (``benchmarks/linearize_compiled.py``).

        Parameters
        ----------
        x0 : array_like, shape (2 n_dof,)
            The operating state, interleaved ``(q1, qd1, q2, qd2, ...)``.
        u0 : array_like, shape (n_dof,)
            The operating torques or forces [N m or N].
        wrench : array_like, shape (n_wrench,), optional
            A constant wrench at the wrench point [N, N m] (6 per tool, stacked); default none.
        p : array_like, shape (n_params,), optional
            Inertial parameters; default the model's nominal ones (stored in the C).

        Returns
        -------
        A : ndarray, shape (2 n_dof, 2 n_dof)
        B : ndarray, shape (2 n_dof, n_dof)

        Raises
        ------
        ValueError
            For a bad ``x0``, ``u0``, ``wrench`` or ``p`` (shape, NaN, inf, not numeric), naming it.
        NumericalError
            Where the mass matrix is singular or ill-conditioned at ``q = x0[0::2]``
            (reciprocal condition below :data:`~casadi_manip.model.dynamics.RCOND_MIN`) or
            ``A``, ``B`` overflow.
        """
        fn = self._linearization
        if fn is None:
            with self._linearization_lock:
                if self._linearization is None:
                    method = _method(self.robot, "linearization", _LINEARIZE_ARGS, self.split_linearization)
                    module = build_fast_module([method], stem=f"{self._stem}_lin")
                    self._linearization = module.linearization
                fn = self._linearization
        return fn(x0, u0, wrench, p)

    def __reduce__(self):
        # The loaded extension module cannot be pickled: the model, the Function names and the
        # build are.
        return _unpickle, (self.robot, self._extra, self.build)

    def __repr__(self) -> str:
        return f"CompiledRobot({self.robot!r}, module={self.module.__name__!r}, split={self.split})"


def _unpickle(model, extra: tuple[str, ...], build: str = "auto") -> CompiledRobot:
    """A pickled :class:`CompiledRobot`: ``model.compiled()``, or one with ``extra`` Functions or
    another ``build``."""
    return CompiledRobot(model, extra, build) if extra or build != "auto" else model.compiled()
