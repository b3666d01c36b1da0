"""What every controller shares: one signature, gain validation, the symbols of the law.

Every law is a ``casadi.Function`` named after it with inputs
``(t, q, qd, z, q_ref, qd_ref, qdd_ref, F, p)`` and outputs ``(tau, zdot, F_hat)``: ``z``
is the controller state (the wrench estimate of the adaptive laws, the momentum
integral of the observer; 6 entries unless a law says otherwise, unused for the
laws without state), ``F`` the known or guessed wrench, ``p`` the inertial parameters
of the controller's model (so that generated C follows a new payload without being
generated again), and ``F_hat`` the wrench the law currently assumes (its estimate,
its input, or zero).  The simulator, the
generated C and the benchmarks treat all laws alike through it.
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "CONTROLLER_INPUTS",
    "CONTROLLER_OUTPUTS",
    "GENERIC_GAINS",
    "N_STATE",
    "Controller",
    "LawSymbols",
    "default_gain",
    "law_symbols",
    "spd_gain",
]

CONTROLLER_INPUTS = ["t", "q", "qd", "z", "q_ref", "qd_ref", "qdd_ref", "F", "p"]
CONTROLLER_OUTPUTS = ["tau", "zdot", "F_hat"]
N_STATE = 6  # default size of the controller state: a wrench estimate

#: Gains of every law for a robot that brings none (``robot.controller_defaults``
#: overrides them; the paper's robot brings Eqs. 65-66): ``Lambda = 20 I`` [1/s], error
#: dynamics with a double pole at -20 rad/s; ``Gamma = 0.01 I``, an adaptation rate
#: ``Gamma^-1 = 100``; ``F_hat(0) = 0``; the observer's ``K_O = 100 I`` [1/s].
GENERIC_GAINS = {"Lambda": 20.0, "Gamma": 0.01, "F_hat0": np.zeros(6), "K_O": 100.0}


def default_gain(robot, name: str):
    """The default of gain ``name`` for ``robot``: its own ``controller_defaults`` entry, else
    :data:`GENERIC_GAINS`."""
    return getattr(robot, "controller_defaults", {}).get(name, GENERIC_GAINS[name])


@dataclasses.dataclass(frozen=True)
class Controller:
    """A control law: its named Function, its gains and its initial state."""

    name: str
    function: ca.Function
    gains: dict
    z0: np.ndarray
    p0: np.ndarray

    @property
    def n_z(self) -> int:
        """Size of the controller state ``z``."""
        return int(np.size(self.z0))

    def __call__(self, t, q, qd, z, q_ref, qd_ref, qdd_ref, F, p=None):
        """Evaluate ``(tau, zdot, F_hat)`` numerically (numpy in, numpy out); ``p``
        defaults to the nominal parameters of the controller's model."""
        out = self.function(t, q, qd, z, q_ref, qd_ref, qdd_ref, F, self.p0 if p is None else p)
        return tuple(np.array(o).ravel() for o in out)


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

    def inputs(self) -> list[ca.SX]:
        return [getattr(self, n) for n in CONTROLLER_INPUTS]

    def function(self, name: str, tau: ca.SX, zdot: ca.SX | None = None, F_hat: ca.SX | None = None) -> ca.Function:
        """The law as a named Function of the shared signature (missing outputs are zero)."""
        zdot = ca.SX.zeros(self.z.numel()) if zdot is None else zdot
        F_hat = ca.SX.zeros(6) if F_hat is None else F_hat
        return ca.Function(name, self.inputs(), [tau, zdot, F_hat], CONTROLLER_INPUTS, CONTROLLER_OUTPUTS)


def law_symbols(robot, n_z: int = N_STATE) -> LawSymbols:
    """Fresh SX symbols for a law of ``robot`` (its ``n_dof`` joints and ``n_params``
    inertial parameters) with ``n_z`` controller states."""
    n_dof = robot.n_dof
    s = lambda name, n: ca.SX.sym(name, n)
    return LawSymbols(s("t", 1), s("q", n_dof), s("qd", n_dof), s("z", n_z), s("q_ref", n_dof),
                      s("qd_ref", n_dof), s("qdd_ref", n_dof), s("F", 6), s("p", robot.n_params))


def spd_gain(value: ArrayLike, n: int, name: str, definite: bool = True) -> np.ndarray:
    """A gain (or weight) as a symmetric ``(n, n)`` matrix, positive definite
    (``definite=True``) or semidefinite.

    Accepts a scalar (times the identity), ``n`` diagonal entries, or an ``(n, n)``
    matrix; raises ``ValueError`` naming ``name`` for any other shape, a non-finite
    entry, an asymmetric matrix or one that is not positive (semi)definite.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numeric, got {value!r}") from None
    if arr.ndim == 0:
        arr = arr * np.eye(n)
    elif arr.shape == (n,):
        arr = np.diag(arr)
    elif arr.shape != (n, n):
        raise ValueError(f"{name} must be a scalar, {n} diagonal entries or a {n}x{n} matrix, "
                         f"got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    if not np.allclose(arr, arr.T, rtol=0, atol=1e-12 * max(1.0, np.abs(arr).max())):
        raise ValueError(f"{name} must be symmetric")
    low = np.linalg.eigvalsh(arr).min()
    if low < 0 or (definite and low <= 0):
        kind = "positive definite" if definite else "positive semidefinite"
        raise ValueError(f"{name} must be {kind}, eigenvalues {np.linalg.eigvalsh(arr).tolist()}")
    return arr
