"""Input checks shared by the public API: array-likes of a documented shape, finite reals."""

from __future__ import annotations

from typing import Any

import numpy as np


def as_array(value: Any, shape: tuple[int, ...], name: str) -> np.ndarray:
    """Return ``value`` as a float array of exactly ``shape`` or raise ``ValueError``.

    A vector of length ``n`` is also accepted as an ``(n, 1)`` or ``(1, n)`` array, so
    that casadi ``DM`` columns pass; every other shape, a string, a non-numeric entry,
    NaN or inf is refused with a message naming ``name`` and the expected shape.
    """
    expected = "x".join(str(s) for s in shape)
    if value is None:
        raise ValueError(f"{name} must be a numeric array of shape ({expected}), got None")
    if isinstance(value, (str, bytes)):
        raise ValueError(f"{name} must be a numeric array of shape ({expected}), got a string")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be a numeric array of shape ({expected}), got {value!r}"
        ) from None
    if len(shape) == 1 and arr.ndim == 2 and shape[0] in arr.shape and 1 in arr.shape:
        arr = arr.reshape(shape)
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape ({expected}), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def as_vector(value: Any, n: int, name: str) -> np.ndarray:
    """``as_array(value, (n,), name)``: a finite float vector of length ``n``."""
    return as_array(value, (n,), name)


def as_wrench(value: Any, name: str = "wrench") -> np.ndarray:
    """A wrench ``(Fx, Fy, Fz, Mx, My, Mz)``; ``None`` means no wrench (zeros)."""
    if value is None:
        return np.zeros(6)
    return as_vector(value, 6, name)


def as_positive(value: Any, name: str) -> float:
    """``value`` as a positive finite float, else ``ValueError`` naming ``name``."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be positive and finite, got {value!r}") from None
    if not (np.isfinite(x) and x > 0):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return x


def as_int(value: Any, name: str, minimum: int = 1) -> int:
    """``value`` as an integer ``>= minimum`` (not a bool), else ``ValueError`` naming ``name``."""
    if not (isinstance(value, (int, np.integer)) and not isinstance(value, bool) and value >= minimum):
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)
