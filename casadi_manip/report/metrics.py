"""Tracking metrics of one run and the improvement of one controller over another (Section 4).

Conventions (docs/conventions.md, "Scenarios and metrics"): the joint error is ``e(t) = q(t) - q_d(t)``,
the tool error is the tool-point position error in mm; RMS values are weighted by time with the
trapezoidal rule, ``sqrt(trapz(y**2, t) / (t[-1] - t[0]))``; an improvement of controller B over a
baseline A is given both as the reduction ``(A - B)/A`` and as the ratio ``A/B - 1``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from .._checks import as_float, as_instance, as_positive, as_real_array
from ..simulate.result import SimulationResult

__all__ = ["METRIC_NAMES", "compare", "compute_metrics", "improvement"]

#: The scalar metrics of :func:`compute_metrics` (smaller is better), in table order.
METRIC_NAMES: tuple[str, ...] = (
    "joint_rms",
    "joint_iae",
    "joint_max",
    "joint_rms_after_0.2s",
    "ee_rms_mm",
    "ee_max_mm",
    "joint_max_after_0.2s",
    "ee_max_mm_after_0.2s",
)

#: Width of each signal the metrics use; ``None``: one column per joint.
_WIDTHS = {"q": None, "q_ref": None, "tau": None, "tool_position": 3, "tool_position_ref": 3}


def _trapezoid(y: np.ndarray, t: np.ndarray) -> float:
    """Trapezoidal integral of the samples ``y`` (shape ``(N,)``) over the times ``t``."""
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def _rms(y: np.ndarray, t: np.ndarray) -> float:
    """Time-weighted RMS ``sqrt(trapz(y**2, t) / (t[-1] - t[0]))``."""
    return math.sqrt(_trapezoid(y**2, t) / (t[-1] - t[0]))


def _checked_time(result: SimulationResult) -> np.ndarray:
    """``result.t`` as a finite, strictly increasing float vector of at least 2 samples."""
    t = as_real_array(result.t, "result.t", "a real vector")
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"result.t must have shape (N,) with N >= 2 samples, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError("result.t contains non-finite values")
    if np.any(np.diff(t) <= 0):
        raise ValueError("result.t must be strictly increasing")
    return t


def _checked_signals(result: SimulationResult) -> dict[str, np.ndarray]:
    """The signals the metrics use, each checked for shape ``(N, width)`` and finiteness."""
    as_instance(result, SimulationResult, "result")
    t = _checked_time(result)
    signals = {"t": t}
    n_joints = np.shape(result.q)[1] if np.ndim(result.q) == 2 else -1
    for name, width in _WIDTHS.items():
        width = n_joints if width is None else width
        arr = as_real_array(getattr(result, name), f"result.{name}", "a real array")
        if arr.shape != (t.size, width):
            raise ValueError(f"result.{name} must have shape ({t.size}, {width}), got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"result.{name} contains non-finite values")
        signals[name] = arr
    return signals


def _after(t: np.ndarray, transient: float) -> np.ndarray:
    """Boolean mask of the samples with ``t >= transient``; at least 2 of them are required."""
    transient = as_float(transient, "transient")
    mask = t >= transient
    if np.count_nonzero(mask) < 2:
        raise ValueError(f"fewer than 2 samples with t >= transient = {transient} (t ends at {t[-1]})")
    return mask


def compute_metrics(result: SimulationResult, transient: float = 0.2) -> dict[str, Any]:
    """Tracking metrics of one closed-loop run.

    Parameters
    ----------
    result : SimulationResult
        The run; ``t`` strictly increasing with at least 2 samples, every used signal finite.
    transient : float, optional
        Start [s] of the window of the ``"..._after_0.2s"`` metrics (the keys keep their names).

    Returns
    -------
    dict
        Plain Python floats (JSON-serialisable), with ``e = ||q - q_d||_2`` per sample:
        ``"joint_rms"`` [rad] time-weighted RMS of ``e``; ``"joint_rms_per_joint"`` list of n RMS
        values of each joint's error; ``"joint_iae"`` [rad s] ``trapz(e, t)``; ``"joint_max"`` [rad]
        ``max e``; ``"joint_rms_after_0.2s"`` [rad] RMS of ``e`` over ``t >= transient``;
        ``"ee_rms_mm"``, ``"ee_max_mm"`` RMS and max of ``result.tool_error_mm``;
        ``"joint_max_after_0.2s"``, ``"ee_max_mm_after_0.2s"`` the two maxima over ``t >= transient``
        (the whole-run maxima are those of the start offset in Section 4); ``"torque_peak"``
        list of n values ``max |tau_i|``.

    Raises
    ------
    ValueError
        Fewer than 2 samples, a signal of the wrong shape, a non-finite value, or fewer than 2
        samples after ``transient``.
    """
    s = _checked_signals(result)
    t = s["t"]
    err = s["q"] - s["q_ref"]
    norm = np.linalg.norm(err, axis=1)
    late = _after(t, transient)
    ee = np.asarray(result.tool_error_mm, dtype=float)
    return {
        "joint_rms": _rms(norm, t),
        "joint_rms_per_joint": [_rms(e_i, t) for e_i in err.T],
        "joint_iae": _trapezoid(norm, t),
        "joint_max": float(norm.max()),
        "joint_rms_after_0.2s": _rms(norm[late], t[late]),
        "ee_rms_mm": _rms(ee, t),
        "ee_max_mm": float(ee.max()),
        "joint_max_after_0.2s": float(norm[late].max()),
        "ee_max_mm_after_0.2s": float(ee[late].max()),
        "torque_peak": [float(v) for v in np.abs(s["tau"]).max(axis=0)],
    }


def improvement(a: float, b: float) -> dict[str, float]:
    """Improvement of controller B over baseline A for a metric where smaller is better.

    Parameters
    ----------
    a, b : float
        The metric of the baseline A and of controller B; both positive and finite.

    Returns
    -------
    dict
        ``{"reduction": (a - b)/a, "ratio": a/b - 1}``.

    Raises
    ------
    ValueError
        ``a`` or ``b`` is not a positive finite number.

    Examples
    --------
    >>> improvement(2.0, 0.5)
    {'reduction': 0.75, 'ratio': 3.0}
    """
    a = as_positive(a, "a")
    b = as_positive(b, "b")
    return {"reduction": (a - b) / a, "ratio": a / b - 1.0}


def compare(metrics_a: Mapping[str, Any], metrics_b: Mapping[str, Any]) -> dict[str, dict[str, float]]:
    """:func:`improvement` of B over baseline A for every name in :data:`METRIC_NAMES`.

    Parameters
    ----------
    metrics_a, metrics_b : Mapping
        Outputs of :func:`compute_metrics` for the baseline A and for controller B.

    Returns
    -------
    dict
        ``{name: {"reduction": ..., "ratio": ...}}`` for each name in :data:`METRIC_NAMES`.

    Raises
    ------
    ValueError
        A metric is missing or not a positive finite number.
    """
    as_instance(metrics_a, Mapping, "metrics_a")
    as_instance(metrics_b, Mapping, "metrics_b")
    out = {}
    for name in METRIC_NAMES:
        if name not in metrics_a or name not in metrics_b:
            raise ValueError(f"metric {name!r} missing from metrics_a or metrics_b")
        try:
            out[name] = improvement(metrics_a[name], metrics_b[name])
        except ValueError as exc:
            raise ValueError(f"metric {name!r}: {exc}") from None
    return out
