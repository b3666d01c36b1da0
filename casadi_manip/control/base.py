"""What every controller shares: one signature, gain validation, the symbols of the law.

Every law is a ``casadi.Function`` named after it with inputs
``(t, q, qd, z, q_ref, qd_ref, qdd_ref, F)`` and outputs ``(tau, zdot, F_hat)``: ``z``
is the controller state (the wrench estimate of the adaptive laws, the momentum
integral of the observer; 6 entries unless a law says otherwise, unused for the
laws without state), ``F`` the known or guessed wrench, and ``F_hat`` the wrench the
law currently assumes (its estimate, its input, or zero).  The simulator, the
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
    "N_STATE",
    "Controller",
    "LawSymbols",
    "law_symbols",
    "spd_gain",
]

CONTROLLER_INPUTS = ["t", "q", "qd", "z", "q_ref", "qd_ref", "qdd_ref", "F"]
CONTROLLER_OUTPUTS = ["tau", "zdot", "F_hat"]
N_STATE = 6  # default size of the controller state: a wrench estimate


@dataclasses.dataclass(frozen=True)
class Controller:
    """A control law: its named Function, its gains and its initial state."""

    name: str
    function: ca.Function
    gains: dict
    z0: np.ndarray

    @property
    def n_z(self) -> int:
        """Size of the controller state ``z``."""
        return int(np.size(self.z0))

    def __call__(self, t, q, qd, z, q_ref, qd_ref, qdd_ref, F):
        """Evaluate ``(tau, zdot, F_hat)`` numerically (numpy in, numpy out)."""
        out = self.function(t, q, qd, z, q_ref, qd_ref, qdd_ref, F)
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

    def inputs(self) -> list[ca.SX]:
        return [getattr(self, n) for n in CONTROLLER_INPUTS]

    def function(self, name: str, tau: ca.SX, zdot: ca.SX | None = None, F_hat: ca.SX | None = None) -> ca.Function:
        """The law as a named Function of the shared signature (missing outputs are zero)."""
        zdot = ca.SX.zeros(self.z.numel()) if zdot is None else zdot
        F_hat = ca.SX.zeros(6) if F_hat is None else F_hat
        return ca.Function(name, self.inputs(), [tau, zdot, F_hat], CONTROLLER_INPUTS, CONTROLLER_OUTPUTS)


def law_symbols(n_dof: int, n_z: int = N_STATE) -> LawSymbols:
    """Fresh SX symbols for a law of a robot with ``n_dof`` joints and ``n_z`` states."""
    s = lambda name, n: ca.SX.sym(name, n)
    return LawSymbols(s("t", 1), s("q", n_dof), s("qd", n_dof), s("z", n_z), s("q_ref", n_dof),
                      s("qd_ref", n_dof), s("qdd_ref", n_dof), s("F", 6))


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
