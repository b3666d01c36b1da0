"""Input and output checks shared by the public API.

Every public function validates its arguments here before any work, so that bad input
raises a ``ValueError`` naming the argument and the problem (never an error from deep
inside CasADi or numpy), and every numeric result is checked so that finite inputs
never return NaN or inf silently (:class:`NumericalError`).
"""

from __future__ import annotations

import numbers
from collections.abc import Iterable, Sequence
from typing import Any, TypeVar, overload

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "NumericalError",
    "RunError",
    "SolverError",
    "as_array",
    "as_choice",
    "as_float",
    "as_instance",
    "as_int",
    "as_positive",
    "as_real_array",
    "as_vector",
    "as_wrench",
    "check_finite",
    "real_array",
]


_T = TypeVar("_T")


class NumericalError(ValueError):
    """A computation given finite inputs produced NaN or inf (an overflow, or a singular
    matrix).  ``function`` names the computation and ``inputs`` the inputs it had."""

    def __init__(self, message: str, function: str = "", inputs: tuple[str, ...] = ()) -> None:
        super().__init__(message)
        self.function = function
        self.inputs = tuple(inputs)


class RunError(RuntimeError):
    """A computation that did not succeed for a reason other than its input: a solver that
    failed (:class:`SolverError`), a lost Dask cluster.  The command line reports it in one
    line and exits with status 1; nothing is written."""


class SolverError(RunError):
    """A solver-backed step (NMPC, RTI, point-to-point, identification) did not succeed.

    Raised by default instead of returning a number the solver did not vouch for: never a
    stale or initial-guess torque.  ``solver`` names the solver, ``status`` is its own
    return status (IPOPT's ``return_status``, the QP's status, ``'non-finite'`` ...),
    ``iteration`` the iteration count it reached (``None`` when it has none), ``inputs``
    the names and values of the inputs the step was given (small arrays, for the log).
    A caller that wants a fallback asks for it explicitly (``on_failure="hold"``) and then
    looks at the status each step returns.
    """

    def __init__(
        self,
        message: str,
        *,
        solver: str = "",
        status: str = "",
        iteration: int | None = None,
        inputs: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(message)
        self.solver = solver
        self.status = status
        self.iteration = iteration
        self.inputs = dict(inputs or {})


def as_real_array(value: Any, name: str, what: str) -> np.ndarray:
    """``value`` as a real float ndarray (any shape, NaN and inf kept); refuse None, strings,
    complex, masked and non-numeric values with a message naming ``name``: "``name`` must be
    ``what``, got ...".  :func:`real_array` also refuses NaN and inf.

    Parameters
    ----------
    value : array_like
        The value to convert (a casadi DM gives its dense array).
    name : str
        The argument's name, for the messages.
    what : str
        What it must be, for the messages (``"a real vector"``).
    """
    if value is None:
        raise ValueError(f"{name} must be {what}, got None")
    if isinstance(value, (str, bytes)):
        raise ValueError(f"{name} must be {what}, got the string {value!r}")
    if np.ma.isMaskedArray(value):
        raise ValueError(f"{name} must be {what}, got a masked array (fill or drop the masked entries first)")
    if callable(getattr(value, "full", None)):  # a casadi DM: its dense numpy array
        value = value.full()
    try:
        complex_value = np.iscomplexobj(value)
    except (TypeError, ValueError):  # a ragged nesting: refused by the conversion below
        complex_value = False
    if complex_value:
        raise ValueError(f"{name} must be {what} with real entries, got a complex value")
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        shown = repr(value)
        raise ValueError(
            f"{name} must be {what}, got {shown[:80]}{'...' if len(shown) > 80 else ''}"
        ) from None


def as_array(value: Any, shape: tuple[int, ...], name: str) -> np.ndarray:
    """Return ``value`` as a float array of exactly ``shape`` or raise ``ValueError``.

    A vector of length ``n`` is also accepted as an ``(n, 1)`` or ``(1, n)`` array, so
    that casadi ``DM`` columns pass; every other shape, a string, a complex or masked
    array, a non-numeric entry, NaN or inf is refused with a message naming ``name`` and
    the expected shape.
    """
    expected = "x".join(str(s) for s in shape)
    arr = as_real_array(value, name, f"a real numeric array of shape ({expected})")
    if len(shape) == 1 and arr.ndim == 2 and shape[0] in arr.shape and 1 in arr.shape:
        arr = arr.reshape(shape)
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape ({expected}), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.isfinite(arr.ravel()))[0])
        raise ValueError(f"{name} must be finite, got {arr.ravel()[bad]} at entry {bad}")
    return arr


def real_array(value: ArrayLike, name: str) -> np.ndarray:
    """``value`` as a real, finite float array of its own shape (a scalar gives a 0-d array):
    the one conversion of a numeric argument of any shape (a gain, a weight, a signal) before its
    shape is checked.

    ``None``, a string, a bool, a ragged sequence, a complex or masked value, NaN or inf
    raise ``ValueError`` naming ``name``.

    Parameters
    ----------
    value : array_like
        The value (a casadi DM gives its dense array).
    name : str
        The argument's name, for the messages.
    """
    if isinstance(value, ca.DM):
        value = np.array(value)
    try:
        shape = np.shape(value)
    except ValueError:  # a ragged nested sequence
        shape = None
    if shape is None or value is None or isinstance(value, (str, bytes, bool, np.bool_)):
        raise ValueError(f"{name} must be numeric: a real scalar, vector or matrix, got {value!r:.60}")
    return np.asarray(as_float(value, name)) if shape == () else as_array(value, shape, name)


def as_vector(value: Any, n: int, name: str) -> np.ndarray:
    """``as_array(value, (n,), name)``: a finite float vector of length ``n``."""
    return as_array(value, (n,), name)


def as_wrench(value: Any, name: str = "wrench", n: int = 6, tools: Sequence[str] = ()) -> np.ndarray:
    """A wrench ``(Fx, Fy, Fz, Mx, My, Mz)``, or ``n`` entries: one such 6-vector per tool,
    stacked in the order of ``tools`` (their names, for the message); ``None`` means no wrench
    (zeros).  A vector of another length raises ``ValueError`` naming ``name``, the entries
    expected and, for several tools, the tools ("wrench must have 12 entries (6 per tool:
    left_gripper, right_gripper)")."""
    if value is None:
        return np.zeros(n)
    if n != 6:
        arr = as_real_array(value, name, f"a real vector of {n} entries")
        if arr.size != n or arr.ndim > 2 or (arr.ndim == 2 and 1 not in arr.shape):
            per = f"6 per tool: {', '.join(tools)}" if tools else "6 per tool"
            raise ValueError(f"{name} must have {n} entries ({per}), got shape {arr.shape}")
    return as_vector(value, n, name)


def _shown(value: Any) -> str:
    """``repr(value)``, cut to 60 characters (a 400-digit integer stays readable)."""
    text = repr(value)
    return text if len(text) <= 60 else f"{text[:57]}..."


def as_float(
    value: Any,
    name: str,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    finite: bool = True,
) -> float:
    """``value`` as a finite real float in ``[low, high]`` (ends open when asked), else
    ``ValueError`` naming ``name``.  A bool, a string, a complex number, an array or
    ``None`` is refused, even when Python could convert it.  ``finite=False`` also takes
    ±inf (a joint without a limit), never NaN."""
    real_0d = isinstance(value, np.ndarray) and value.shape == () and value.dtype.kind in "fiu"
    if (isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real)) and not real_0d:
        raise ValueError(f"{name} must be a real number, got {_shown(value)}")
    try:
        x = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(
            f"{name} must be a real number within the float range, got {_shown(value)}"
        ) from None
    if np.isnan(x) or (finite and not np.isfinite(x)):
        raise ValueError(f"{name} must be {'finite' if finite else 'a number, not NaN'}, got {_shown(value)}")
    if low is not None and (x < low or (low_open and x == low)):
        raise ValueError(f"{name} must be {'>' if low_open else '>='} {low:g}, got {_shown(value)}")
    if high is not None and (x > high or (high_open and x == high)):
        raise ValueError(f"{name} must be {'<' if high_open else '<='} {high:g}, got {_shown(value)}")
    return x


def as_positive(value: Any, name: str) -> float:
    """``value`` as a positive finite float, else ``ValueError`` naming ``name``."""
    try:
        return as_float(value, name, low=0.0, low_open=True)
    except ValueError:
        raise ValueError(f"{name} must be positive and finite, got {value!r}") from None


def as_int(value: Any, name: str, minimum: int = 1, maximum: int | None = None) -> int:
    """``value`` as an integer in ``[minimum, maximum]`` (not a bool), else ``ValueError``
    naming ``name``."""
    if not (
        isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_)) and value >= minimum
    ):
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    if maximum is not None and value > maximum:
        raise ValueError(f"{name} must be an integer <= {maximum}, got {value!r}")
    return int(value)


def as_choice(value: Any, name: str, choices: Iterable[str]) -> str:
    """``value`` if it is one of the strings ``choices``, else ``ValueError`` listing them."""
    choices = tuple(choices)
    if not isinstance(value, str) or value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, choices))}; got {value!r}")
    return value


@overload
def as_instance(value: Any, cls: type[_T], name: str) -> _T: ...
@overload
def as_instance(value: Any, cls: tuple[type, ...], name: str) -> Any: ...
def as_instance(value: Any, cls: type | tuple[type, ...], name: str) -> Any:
    """``value`` if it is an instance of ``cls`` (a class or tuple of classes), else
    ``ValueError`` naming ``name``, the expected type and the type it got."""
    if not isinstance(value, cls):
        names = " or ".join(c.__name__ for c in (cls if isinstance(cls, tuple) else (cls,)))
        raise ValueError(f"{name} must be a {names}, got {type(value).__name__} {value!r:.60}")
    return value


def check_finite(outputs: Any, function: str, inputs: tuple[str, ...] = (), hint: str = "") -> None:
    """Raise :class:`NumericalError` if any array of ``outputs`` holds NaN or inf.

    Called on the results of a computation whose inputs were checked finite, so a
    non-finite result means an overflow or a singular matrix; the message names
    ``function`` and its ``inputs`` (and adds ``hint``).
    """
    for k, out in enumerate(outputs if isinstance(outputs, (list, tuple)) else [outputs]):
        arr = np.asarray(out, dtype=float)
        if not np.all(np.isfinite(arr)):
            which = f" (output {k})" if isinstance(outputs, (list, tuple)) and len(outputs) > 1 else ""
            args = f" at the given {', '.join(inputs)}" if inputs else ""
            raise NumericalError(
                f"{function} returned a non-finite result{which}{args}: the inputs are finite, so the "
                f"computation overflowed or met a singular matrix{'; ' + hint if hint else ''}",
                function,
                inputs,
            )
