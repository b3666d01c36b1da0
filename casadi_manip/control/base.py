"""What every controller shares: one signature, gain validation, the symbols of the law.

Every law is a ``casadi.Function`` named after it with inputs
``(t, q, qd, z, q_ref, qd_ref, qdd_ref, F, p)`` and outputs ``(tau, zdot, F_hat)``: ``z``
is the controller state (the wrench estimate of the adaptive laws, the momentum
integral of the observer; ``robot.n_wrench`` entries, 6 per tool, unless a law says
otherwise, unused for the laws without state), ``F`` the known or guessed wrench
(``robot.n_wrench`` entries: one ``(Fx, Fy, Fz, Mx, My, Mz)`` per tool, stacked), ``p`` the inertial parameters
of the controller's model (so that generated C follows a new payload without being
generated again), and ``F_hat`` the wrench the law currently assumes (its estimate,
its input, or zero).  The simulator, the
generated C and the benchmarks treat all laws alike through it.
"""

from __future__ import annotations

import dataclasses
import inspect

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._checks import as_choice, as_float, as_instance, as_int, as_vector, check_finite, real_array
from ..model.dynamics import Model, as_model

__all__ = [
    "CONTROLLER_INPUTS",
    "CONTROLLER_OUTPUTS",
    "GAIN_BOUNDS",
    "GENERIC_GAINS",
    "N_STATE",
    "Controller",
    "LawSymbols",
    "as_robot",
    "check_keywords",
    "default_gain",
    "joint_friction",
    "law_symbols",
    "spd_gain",
]

CONTROLLER_INPUTS = ["t", "q", "qd", "z", "q_ref", "qd_ref", "qdd_ref", "F", "p"]
CONTROLLER_OUTPUTS = ["tau", "zdot", "F_hat"]
N_STATE = 6  # size of the controller state of a one-tool robot: a wrench estimate (robot.n_wrench in general)

#: The fixed gains a default falls back on (:func:`default_gain`): for a robot that brings
#: ``controller_defaults`` (the paper's: Eqs. 65-66), the gains it does not give, and ``F_hat(0)``
#: of every robot; a robot that brings none gets its gains derived from it instead
#: (:mod:`casadi_manip.control.defaults`, whose ``Lambda`` and ``K_O`` equal these).
#: ``Lambda = 20 I`` [1/s], error dynamics with a double pole at -20 rad/s; ``Gamma = 0.01 I``,
#: an adaptation rate ``Gamma^-1 = 100``; ``F_hat(0) = 0``; the observer's ``K_O = 100 I`` [1/s].
GENERIC_GAINS = {"Lambda": 20.0, "Gamma": 0.01, "F_hat0": np.zeros(6), "K_O": 100.0}

#: The range of the eigenvalues of every gain and weight (:func:`spd_gain`), in SI units: a
#: positive definite gain needs all of them in ``[1e-12, 1e12]``, a semidefinite one at most
#: ``1e12``.  The laws use a gain's inverse (``Gamma^-1``, ``K^-1``), its square (``Lambda^2``)
#: and its products with the model (``D``, ``J``: entries up to about 1e3 for the robots met),
#: so with these bounds every such term stays below about 1e30, far from the float overflow at
#: 1.8e308, and a gain too small to invert (``Gamma = 1e-320``, whose inverse is inf) or so
#: large that its square overflows (``Lambda = 1e200``) is refused when the law is made instead
#: of giving NaN along a run.  The bounds are 12 decades either side of 1, far beyond any gain
#: of the paper (Eq. 65: from 1e-3 to 80) or of the defaults.
GAIN_BOUNDS = (1e-12, 1e12)


#: ``robot`` if it is a model with dynamics Functions, else ``ValueError`` naming the argument:
#: :func:`casadi_manip.model.dynamics.as_model` under the name the control layer uses.
as_robot = as_model


def check_keywords(given: dict, function, what: str, owner: str, exclude: tuple[str, ...] = ()) -> None:
    """Refuse any key of ``given`` that ``function`` does not take as a keyword argument (less
    ``exclude``): ``ValueError`` "unknown <what> <names> of <owner>; it takes ..."."""
    as_instance(given, dict, "given")
    kinds = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    accepted = [
        name
        for name, par in inspect.signature(function).parameters.items()
        if par.kind in kinds and name not in exclude
    ]
    unknown = sorted(set(given) - set(accepted))
    if unknown:
        raise ValueError(
            f"unknown {what} {', '.join(unknown)} of {owner}; it takes "
            f"{', '.join(accepted) if accepted else 'none'}"
        )


def default_gain(robot: Model, name: str, law: str | None = None):
    """The default of gain ``name`` of law ``law`` for ``robot``: the one rule of every law's
    defaults.

    The robot's own ``controller_defaults`` entry (the paper's robot: Eqs. 65-66); else, for a
    robot that brings none, the gain derived from the robot for ``law``
    (:func:`casadi_manip.control.defaults.default_gains`: a stated bandwidth and damping at
    ``q_home``, stable under RK4 at the 1 ms control period with a margin of 2); else (a gain
    not derived, no ``law``, or a robot that brings other gains) :data:`GENERIC_GAINS`, or
    :data:`~casadi_manip.control.parameter_adaptive.PARAMETER_GAINS` for the parameter laws'
    ``omega_p``, ``radius``, ``layer``, ``lambda_f``, ``kappa`` and ``nu``.

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model.
    name : str
        A key of :data:`GENERIC_GAINS` or of ``PARAMETER_GAINS``.
    law : str, optional
        The law (a name of the control registry) whose default is asked.
    """
    from .parameter_adaptive import PARAMETER_GAINS

    generic = {**GENERIC_GAINS, **PARAMETER_GAINS}
    name = as_choice(name, "name", generic)
    own = getattr(as_robot(robot), "controller_defaults", {})
    if name in own:
        return own[name]
    if law is not None and not own:
        from .defaults import DERIVED, default_gains

        derived = default_gains(robot, law)
        if DERIVED.get(name) in derived:
            return derived[DERIVED[name]]
    return generic[name]


def joint_friction(robot: Model, qd: ca.SX, p: ca.SX) -> ca.SX:
    """The friction and offset of the model's joint model at the velocity ``qd``, the torque
    the motors supply beyond ``D qdd + C qd + G``: ``F_j(qd, p) = fv qd + fc tanh(qd / eps) +
    f0`` (``robot.functions["joint_torque"]``, docs/conventions.md), the one term every law adds
    to compensate it.

    For a model without a joint model (or with the armature alone, which is in ``D``) it is
    constant zeros, so adding it leaves a law's expressions, and its Function, as they were.
    The laws evaluate it at the measured ``qd`` (the plant's friction acts at ``qd``, so the
    closed loops and the Lyapunov identities of docs/controllers.md keep their form), except
    ``feedforward``, which uses no measurement and evaluates it along the reference.

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The controller's model.
    qd : casadi.SX, shape (n_dof,)
        The joint velocities it is evaluated at [rad/s or m/s].
    p : casadi.SX, shape (n_params,)
        The model's parameters (the joint block after the bodies').
    """
    return as_robot(robot).functions["joint_torque"](qd, p)


@dataclasses.dataclass(frozen=True)
class Controller:
    """A control law: its named Function, its gains and its initial state."""

    name: str
    function: ca.Function
    gains: dict
    z0: np.ndarray
    p0: np.ndarray

    def __post_init__(self) -> None:
        as_instance(self.name, str, "name")
        as_instance(self.function, ca.Function, "function")
        if self.function.name_in() != CONTROLLER_INPUTS or self.function.name_out() != CONTROLLER_OUTPUTS:
            raise ValueError(
                f"function must have the inputs {CONTROLLER_INPUTS} and the outputs "
                f"{CONTROLLER_OUTPUTS}, got {self.function.name_in()} and {self.function.name_out()}"
            )
        as_instance(self.gains, dict, "gains")
        object.__setattr__(self, "z0", as_vector(self.z0, self.function.numel_in(3), "z0"))
        object.__setattr__(self, "p0", as_vector(self.p0, self.function.numel_in(8), "p0"))

    @property
    def n_z(self) -> int:
        """Size of the controller state ``z``."""
        return int(np.size(self.z0))

    def __call__(self, t, q, qd, z, q_ref, qd_ref, qdd_ref, F, p=None):
        """Evaluate ``(tau, zdot, F_hat)`` numerically (numpy in, numpy out); ``p``
        defaults to the nominal parameters of the controller's model.

        Every input is checked first (``t`` a real number, the others finite real vectors of
        the sizes of :attr:`function`), so a bad one raises ``ValueError`` naming it; a
        non-finite output raises :class:`~casadi_manip.NumericalError`.
        """
        values = (t, q, qd, z, q_ref, qd_ref, qdd_ref, F, self.p0 if p is None else p)
        args = [as_float(t, CONTROLLER_INPUTS[0])]
        args += [
            as_vector(v, self.function.numel_in(i), CONTROLLER_INPUTS[i]) for i, v in enumerate(values) if i
        ]
        out = [np.array(o).ravel() for o in self.function.call(args)]
        check_finite(out, self.function.name(), tuple(CONTROLLER_INPUTS))
        return tuple(out)


@dataclasses.dataclass(frozen=True)
class LawSymbols:
    """The SX inputs of a law, in the order of :data:`CONTROLLER_INPUTS`."""

    t: ca.SX
    q: ca.SX
    qd: ca.SX
    z: ca.SX
    q_ref: ca.SX
    qd_ref: ca.SX
    qdd_ref: ca.SX
    F: ca.SX
    p: ca.SX

    def __post_init__(self) -> None:
        for name in CONTROLLER_INPUTS:
            as_instance(getattr(self, name), ca.SX, name)

    def inputs(self) -> list[ca.SX]:
        return [getattr(self, n) for n in CONTROLLER_INPUTS]

    def function(
        self, name: str, tau: ca.SX, zdot: ca.SX | None = None, F_hat: ca.SX | None = None
    ) -> ca.Function:
        """The law as a named Function of the shared signature (missing outputs are zero).

        ``tau`` has the size of ``q``, ``zdot`` that of ``z``, ``F_hat`` that of the wrench
        ``F`` (6 per tool; SX); ``name`` is a valid identifier."""
        if not (isinstance(name, str) and name.isidentifier()):
            raise ValueError(f"name must be an identifier (letters, digits, underscores), got {name!r:.60}")
        zdot = ca.SX.zeros(self.z.numel()) if zdot is None else zdot
        F_hat = ca.SX.zeros(self.F.numel()) if F_hat is None else F_hat
        for label, expr, size in (
            ("tau", tau, self.q.numel()),
            ("zdot", zdot, self.z.numel()),
            ("F_hat", F_hat, self.F.numel()),
        ):
            if as_instance(expr, (ca.SX, ca.DM), label).numel() != size:
                raise ValueError(f"{label} must have {size} entries, got shape {expr.shape}")
        return ca.Function(name, self.inputs(), [tau, zdot, F_hat], CONTROLLER_INPUTS, CONTROLLER_OUTPUTS)


def law_symbols(robot: Model, n_z: int | None = None) -> LawSymbols:
    """Fresh SX symbols for a law of ``robot`` (its ``n_dof`` joints, ``n_params``
    inertial parameters and ``n_wrench`` wrench entries) with ``n_z`` controller states
    (default ``n_wrench``: a wrench estimate)."""
    n_dof = as_robot(robot).n_dof
    n_z = as_int(robot.n_wrench if n_z is None else n_z, "n_z", minimum=0)

    def s(name, n):
        return ca.SX.sym(name, n)

    return LawSymbols(
        s("t", 1),
        s("q", n_dof),
        s("qd", n_dof),
        s("z", n_z),
        s("q_ref", n_dof),
        s("qd_ref", n_dof),
        s("qdd_ref", n_dof),
        s("F", robot.n_wrench),
        s("p", robot.n_params),
    )


def spd_gain(value: ArrayLike, n: int, name: str, definite: bool = True) -> np.ndarray:
    """A gain (or weight) as a symmetric ``(n, n)`` matrix, positive definite
    (``definite=True``) or semidefinite, within :data:`GAIN_BOUNDS`.

    Accepts a scalar (times the identity), ``n`` diagonal entries, or an ``(n, n)``
    matrix; raises ``ValueError`` naming ``name`` for anything else (:func:`real_array`), any
    other shape, an asymmetric matrix, one that is not positive (semi)definite, or one out of
    range: a definite gain needs every eigenvalue in ``[1e-12, 1e12]`` (so that its inverse is
    finite too), a semidefinite one every eigenvalue at most ``1e12``.

    Parameters
    ----------
    value : array_like
        A number, ``n`` diagonal entries or an ``(n, n)`` matrix.
    n : int
        The size of the gain.
    name : str
        The gain's name, for the messages.
    definite : bool
        Positive definite (default) rather than semidefinite.
    """
    arr = real_array(value, name)
    if arr.ndim == 0:
        arr = arr * np.eye(n)
    elif arr.shape == (n,):
        arr = np.diag(arr)
    elif arr.shape != (n, n):
        raise ValueError(
            f"{name} must be a scalar, {n} diagonal entries or a {n}x{n} matrix, got shape {arr.shape}"
        )
    low, high = GAIN_BOUNDS
    # A positive semidefinite matrix has |a_ij| <= lambda_max: larger entries are out of range
    # (checked first, so that the tests below cannot overflow).
    if np.abs(arr).max(initial=0.0) > high:
        raise ValueError(
            f"{name} is out of range: its entries reach {np.abs(arr).max():g}, and a gain's "
            f"eigenvalues must be at most {high:g} (GAIN_BOUNDS)"
        )
    if not np.allclose(arr, arr.T, rtol=0, atol=1e-12 * max(1.0, np.abs(arr).max(initial=0.0))):
        raise ValueError(f"{name} must be symmetric")
    eig = np.linalg.eigvalsh(arr)
    if eig.min() < 0 or (definite and eig.min() <= 0):
        kind = "positive definite" if definite else "positive semidefinite"
        raise ValueError(f"{name} must be {kind}, eigenvalues {eig.tolist()}")
    if (definite and eig.min() < low) or eig.max() > high:
        bounds = f"in [{low:g}, {high:g}]" if definite else f"at most {high:g}"
        raise ValueError(
            f"{name} is out of range: its eigenvalues must be {bounds} (GAIN_BOUNDS) so that its "
            f"inverse and products stay finite, got {eig.min():g} to {eig.max():g}"
        )
    return arr
