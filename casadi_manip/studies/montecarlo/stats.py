"""Streaming statistics of the Monte Carlo in bounded memory: exact means and histogram
percentiles with error bounds, the same bit for bit whatever order the chunks merge in."""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "HIST_HIGH",
    "HIST_LOW",
    "HIST_RATIO",
    "METRICS",
    "PERCENTILE_ABSOLUTE_ERROR",
    "PERCENTILE_RELATIVE_ERROR",
    "ControllerStats",
    "StreamingStats",
]

#: The per-run metrics streamed for each controller: the errors at the shots, the settling
#: times after them, and the worst errors of each run.
METRICS = ("ee_mm", "pointing_mrad", "settling_s", "ee_max_mm", "pointing_max_mrad")

#: The percentile histogram: a bin for exact zeros, ``(0, HIST_LOW)``, then log-spaced bins
#: of ratio ``HIST_RATIO`` up to at least ``HIST_HIGH``, then ``[HIST_HIGH, inf)``, in the
#: metric's unit (mm, mrad, s).
HIST_LOW, HIST_HIGH, HIST_RATIO = 1e-6, 1e6, 1.001
_N_LOG = math.ceil(math.log(HIST_HIGH / HIST_LOW) / math.log(HIST_RATIO))
_EDGES = np.concatenate(
    [[0.0], HIST_LOW * HIST_RATIO ** np.arange(_N_LOG + 1)]
)  # bin k + 1 = [_EDGES[k], _EDGES[k+1])
#: ``|p_hat - p| <= PERCENTILE_RELATIVE_ERROR |p|`` for a percentile ``p`` (of the values,
#: as ``np.percentile`` computes it) in ``[HIST_LOW, HIST_HIGH]``: half the widest relative bin.
PERCENTILE_RELATIVE_ERROR = float(np.max(np.diff(_EDGES[1:]) / _EDGES[1:-1])) / 2
#: ... and ``|p_hat - p| <= PERCENTILE_ABSOLUTE_ERROR`` below ``HIST_LOW``.
PERCENTILE_ABSOLUTE_ERROR = HIST_LOW / 2
_SUM_SHIFT = 1126  # a float64 is m 2**(e - 53) with |m| < 2**53 and e - 53 >= -1126


def _exact_sum(x: np.ndarray) -> int:
    """``sum(x) * 2**_SUM_SHIFT`` as an exact integer (no rounding at all)."""
    f, e = np.frexp(x)
    m = (f * 2.0**53).astype(np.int64)  # exact: x = m 2**(e - 53)
    hi, lo = m >> 26, m & ((1 << 26) - 1)  # m = hi 2**26 + lo: the int64 sums below cannot overflow
    total = 0
    for u in np.unique(e):
        sel = e == u
        total += ((int(hi[sel].sum()) << 26) + int(lo[sel].sum())) << (int(u) - 53 + _SUM_SHIFT)
    return total


class StreamingStats:
    """Streaming statistics of one non-negative metric in bounded memory: the count, the
    exact sum (so an exact mean), the minimum, the maximum and a fixed histogram
    (``_EDGES.size + 1`` int64 counts, whatever the number of values).

    :meth:`partial` turns a chunk of values into a small sparse partial; :meth:`merge`
    adds one in.  Every field is an integer sum, a minimum or a maximum, so the result is
    the same bit for bit whatever the chunks and the order they are merged in.
    """

    __slots__ = ("counts", "maximum", "minimum", "n", "total")

    def __init__(self) -> None:
        self.counts = np.zeros(_EDGES.size + 1, dtype=np.int64)
        self.n, self.total, self.minimum, self.maximum = 0, 0, math.inf, -math.inf

    @staticmethod
    def partial(values) -> tuple:
        """``(bins, counts, n, exact sum, min, max)`` of a chunk of finite values >= 0.

        Parameters
        ----------
        values : array_like
            Finite values >= 0.
        """
        x = np.asarray(values, dtype=float).ravel()
        if x.size == 0:
            return np.zeros(0, np.int64), np.zeros(0, np.int64), 0, 0, math.inf, -math.inf
        if not np.all(np.isfinite(x)) or x.min() < 0:
            raise ValueError("streamed metrics must be finite and non-negative")
        bins, counts = np.unique(
            np.where(x > 0, np.searchsorted(_EDGES, x, side="right"), 0), return_counts=True
        )
        return (
            bins.astype(np.int64),
            counts.astype(np.int64),
            x.size,
            _exact_sum(x),
            float(x.min()),
            float(x.max()),
        )

    def merge(self, part: tuple) -> None:
        """Add the partial statistics of a chunk (:meth:`partial`).

        Parameters
        ----------
        part : tuple
            The output of :meth:`partial`.
        """
        bins, counts, n, total, lo, hi = part
        self.counts[bins] += counts
        self.n += n
        self.total += total
        self.minimum, self.maximum = min(self.minimum, lo), max(self.maximum, hi)

    def add(self, values) -> None:
        """Add finite values >= 0 to the statistics.

        Parameters
        ----------
        values : array_like
            The values of one chunk.
        """
        self.merge(self.partial(values))

    @property
    def nbytes(self) -> int:
        """Bytes held: the histogram, and the exact sum (at most 2213 bits)."""
        return self.counts.nbytes + 8 * (self.total.bit_length() // 64 + 1) + 24

    def mean(self) -> float:
        """The mean, correctly rounded (int / int is)."""
        if self.n == 0:
            raise ValueError("no values streamed")
        return self.total / (self.n << _SUM_SHIFT)

    def _order_statistic(self, cum: np.ndarray, r: int) -> tuple[float, float]:
        """Estimate and error bound of the ``r``-th smallest value (0-based): the middle of
        its bin, cut to ``[minimum, maximum]`` (the smallest and largest: exact)."""
        if r in (0, self.n - 1):
            return (self.minimum, 0.0) if r == 0 else (self.maximum, 0.0)
        j = int(np.searchsorted(cum, r, side="right"))
        if j == 0:
            return 0.0, 0.0
        a = max(float(_EDGES[j - 1]), self.minimum)
        b = min(float(_EDGES[j]) if j < _EDGES.size else math.inf, self.maximum)
        return (a + b) / 2, (b - a) / 2

    def percentile(self, q: float) -> tuple[float, float]:
        """``(estimate, bound)`` of ``np.percentile(values, q)`` (linear interpolation
        between order statistics): ``|estimate - np.percentile(values, q)| <= bound``, and
        ``bound <= PERCENTILE_RELATIVE_ERROR * |value| + PERCENTILE_ABSOLUTE_ERROR``
        (up to rounding) while the value is below :data:`HIST_HIGH`.

        Parameters
        ----------
        q : float
            The percentile, in [0, 100].
        """
        if self.n == 0:
            raise ValueError("no values streamed")
        h = (self.n - 1) * (q / 100)
        k = math.floor(h)
        frac = h - k
        cum = np.cumsum(self.counts)
        est, bound = self._order_statistic(cum, k)
        if frac > 0:
            est2, bound2 = self._order_statistic(cum, k + 1)
            est, bound = est + frac * (est2 - est), (1 - frac) * bound + frac * bound2
        return est, bound + 4 * np.finfo(float).eps * abs(est)

    def coarse(self, edges: np.ndarray) -> np.ndarray:
        """The counts re-binned onto ``edges`` (for a figure): each histogram bin goes
        whole to the display bin of its middle (cut to ``[minimum, maximum]``).

        Parameters
        ----------
        edges : ndarray
            The display bins' edges.
        """
        nz = np.nonzero(self.counts)[0]
        lower, upper = (
            np.concatenate([[0.0], _EDGES])[nz],
            np.concatenate([[0.0], _EDGES[1:], [math.inf]])[nz],
        )
        mid = (np.maximum(lower, self.minimum) + np.minimum(upper, self.maximum)) / 2
        idx = np.clip(np.searchsorted(edges, mid, side="right") - 1, 0, len(edges) - 2)
        return np.bincount(idx, weights=self.counts[nz], minlength=len(edges) - 1)


class ControllerStats:
    """The streamed aggregate of one controller: a :class:`StreamingStats` per metric of
    :data:`METRICS` and the count of censored settlings."""

    def __init__(self) -> None:
        self.metrics = {k: StreamingStats() for k in METRICS}
        self.censored = 0
        self.shots = 0

    def merge(self, part: dict) -> None:
        """Add the aggregates of one chunk (``part``: metric -> partial of :meth:`StreamingStats.partial`).

        Parameters
        ----------
        part : dict
            The chunk's partial aggregates, by metric.
        """
        for k in METRICS:
            self.metrics[k].merge(part[k])
        self.censored += part["censored"][0]
        self.shots += part["censored"][1]

    @property
    def nbytes(self) -> int:
        return sum(m.nbytes for m in self.metrics.values()) + 16
