"""The zero-phase Savitzky-Golay filter that smooths and differentiates recorded joint
positions (:class:`SavitzkyGolay`).

The weights are computed here, on the window's sample positions scaled to ``[-1, 1]``,
rather than with ``scipy.signal.savgol_coeffs``, which fits on the unscaled positions
``-m .. m``: its Vandermonde matrix is then ill-conditioned, and on the default window of
this package (101 samples, order 4) its smoothing weights are off by 4e-10 relative,
at 1001 samples by 1e-6, at 101 samples and order 10 entirely (the weights here
reproduce polynomials to 1e-14 in all three cases).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import ArrayLike

from ..._budget import check_memory, format_bytes
from ..._checks import as_int, as_positive, as_real_array

__all__ = ["MAX_FILTER_ORDER", "SavitzkyGolay", "savgol_coefficients", "savgol_filter"]

#: The largest polynomial order of the Savitzky-Golay filter: up to it the weights reproduce
#: polynomials to 1e-10 (4e-11 at order 30, 6e-10 at 40); practical orders are 2 to 6.
MAX_FILTER_ORDER = 30


def _check_filter(window, order) -> int:
    """``window`` (an odd integer >= 3) after checking ``order`` and the memory of the fit."""
    window = as_int(window, "window", 3)
    order = as_int(order, "order", 0, MAX_FILTER_ORDER)
    if window % 2 == 0:
        raise ValueError(f"the Savitzky-Golay window must be an odd number of samples >= 3, got {window}")
    if order >= window:
        raise ValueError(
            f"the Savitzky-Golay order must be in [0, window - 1] = [0, {window - 1}], got {order}"
        )
    # the Vandermonde matrix, its pseudo-inverse and the SVD's factors: about 4 copies
    check_memory(
        4 * 8.0 * window * (order + 1),
        f"window={window} (order {order})",
        hint="the filter window is a number of samples, far fewer than the recording's",
    )
    return window


def savgol_coefficients(window: int, order: int, deriv: int = 0, dt: float = 1.0) -> np.ndarray:
    """Savitzky-Golay weights: ``c @ x[k - m : k + m + 1]`` is the ``deriv``-th derivative at
    sample ``k`` of the least-squares polynomial of degree ``order`` through the ``window =
    2 m + 1`` samples around it (spacing ``dt``).

    The window is symmetric, so the smoothing (``deriv`` even) is a symmetric and the
    derivative (``deriv`` odd) an antisymmetric FIR filter: zero phase (a pure ``pi/2``
    for odd derivatives) at every frequency.  It is exact for polynomials of degree at
    most ``order``.

    Examples
    --------
    >>> import numpy as np
    >>> c = savgol_coefficients(5, 2, deriv=1, dt=0.1)
    >>> t = np.arange(-2, 3) * 0.1
    >>> float(np.round(c @ t**2, 12)), float(np.round(c @ t, 12))  # d/dt t^2 and d/dt t at t = 0
    (0.0, 1.0)

    Raises
    ------
    ValueError
        Before any work: ``window`` not an odd integer >= 3, ``order`` not an integer in
        ``[0, min(window - 1, MAX_FILTER_ORDER)]``, ``deriv`` not in ``[0, order]``, ``dt``
        not positive and finite, or a window whose least-squares fit would not fit in memory.
    """
    window, order, deriv = _check_filter(window, order), int(order), as_int(deriv, "deriv", 0)
    if deriv > order:
        raise ValueError(f"the derivative order must be in [0, order] = [0, {order}], got {deriv}")
    dt = as_positive(dt, "dt")
    m = window // 2
    x = np.arange(-m, m + 1) / m
    V = x[:, None] ** np.arange(order + 1)[None, :]
    row = np.linalg.pinv(V)[deriv]
    return row * math.factorial(deriv) / (m * dt) ** deriv


def savgol_filter(x: ArrayLike, window: int, order: int, deriv: int = 0, dt: float = 1.0) -> np.ndarray:
    """The Savitzky-Golay estimate (:func:`savgol_coefficients`) at every sample whose window
    lies inside the record: ``len(x) - window + 1`` rows (``window // 2`` dropped at each
    end), along the first axis.

    Parameters
    ----------
    x : array_like, shape (N, ...)
        The samples (finite, real), along the first axis.
    window, order, deriv, dt
        As in :func:`savgol_coefficients`.
    """
    x = as_real_array(x, "x", "a real numeric array with the samples along its first axis")
    if x.ndim == 0:
        raise ValueError("x must have the samples along its first axis, got a single number")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"x must be finite, got {x.ravel()[np.flatnonzero(~np.isfinite(x.ravel()))[0]]}")
    window = as_int(window, "window", 3)
    if x.shape[0] < window:
        raise ValueError(f"x has {x.shape[0]} samples, fewer than the filter window ({window})")
    c = savgol_coefficients(window, order, deriv, dt)
    views = np.lib.stride_tricks.sliding_window_view(x, window, axis=0)
    return views @ c


def _default_window(dt, order, span) -> int:
    """The window of :meth:`SavitzkyGolay.default`: the odd number of samples nearest
    ``span / dt``, at least ``order + 3`` (checked for the memory it needs)."""
    dt, span = as_positive(dt, "dt"), as_positive(span, "span")
    order = as_int(order, "order", 0, MAX_FILTER_ORDER)
    samples = span / dt
    if not samples < 1e15:
        raise ValueError(
            f"span={span:g} s at dt={dt:g} s would be a window of {samples:.3g} samples, which would "
            f"need about {format_bytes(4 * 8.0 * samples * (order + 1))} of memory; pass a window"
        )
    window = max(2 * round(samples / 2) + 1, order + 3 + (order % 2 == 1))
    check_memory(
        4 * 8.0 * window * (order + 1), f"span={span:g} s at dt={dt:g} s (a window of {window} samples)"
    )
    return window


@dataclasses.dataclass(frozen=True)
class SavitzkyGolay:
    """A Savitzky-Golay filter of ``window`` samples (odd), polynomial ``order``, at the
    sample interval ``dt`` [s]."""

    window: int
    order: int
    dt: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "window", _check_filter(self.window, self.order))
        object.__setattr__(self, "order", int(self.order))
        object.__setattr__(self, "dt", as_positive(self.dt, "dt"))

    @classmethod
    def default(cls, dt: float, order: int = 4, span: float = 0.1) -> SavitzkyGolay:
        """The default filter: ``order`` 4 over about ``span = 0.1`` s (the odd number of
        samples nearest ``span / dt``, at least ``order + 3``): a -3 dB cutoff of about
        16 Hz at 1 kHz sampling.

        Parameters
        ----------
        dt : float
            Sample interval [s].
        order : int
            Polynomial order (default 4).
        span : float
            The window's length in time [s] (default 0.1).
        """
        return cls(_default_window(dt, order, span), int(order), float(dt))

    @property
    def half(self) -> int:
        """Samples dropped at each end."""
        return self.window // 2

    def __call__(self, x: ArrayLike, deriv: int = 0) -> np.ndarray:
        return savgol_filter(x, self.window, self.order, deriv, self.dt)

    @property
    def cutoff(self) -> float:
        """The -3 dB frequency [Hz] of the smoothing filter (``deriv = 0``), on a grid of
        4001 frequencies from 0 to Nyquist (finer for windows over 8000 samples)."""
        c = savgol_coefficients(self.window, self.order, 0, self.dt)
        # |H(f)| of the symmetric weights: the magnitude of their DFT, zero-padded to M >= window
        M = 8000 * math.ceil(self.window / 8000)
        H = np.abs(np.fft.rfft(c, n=M))
        f = np.arange(H.size) / (M * self.dt)
        below = np.flatnonzero(H < 1 / math.sqrt(2))
        return float(f[below[0]]) if below.size else 0.5 / self.dt

    def describe(self) -> str:
        return (
            f"Savitzky-Golay, window {self.window} samples ({self.window * self.dt:.4g} s), polynomial "
            f"order {self.order}, sample interval {self.dt:.6g} s; smoothing -3 dB at "
            f"{self.cutoff:.3g} Hz; zero phase (symmetric window); {self.half} samples dropped at each "
            "end"
        )
