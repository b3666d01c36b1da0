"""The Monte Carlo's figures, from the streamed statistics, in the style of every figure
(:mod:`casadi_manip.report.style`): overlaid histograms and box plots per controller."""

from __future__ import annotations

import numpy as np

from ...report import style
from .stats import StreamingStats

__all__ = ["boxes", "histograms"]


@style.styled
def histograms(path, stats: dict[str, StreamingStats], xlabel: str, title: str) -> None:
    """Overlaid histograms (40 bins over the range of all values) from the streamed ones."""
    lo = min(s.minimum for s in stats.values())
    hi = max(s.maximum for s in stats.values())
    edges = np.linspace(lo, hi if hi > lo else lo + 1.0, 41)
    fig = style.new_figure(8.0, 4.5)
    ax = fig.add_subplot(1, 1, 1)
    for name, s in stats.items():
        ax.stairs(s.coarse(edges), edges, linewidth=1.5, label=style.words(name), **style.line_style(name))
    ax.set_xlabel(xlabel)
    ax.set_ylabel("count")
    ax.legend()
    style.title(fig, title)
    style.write_png(fig, path)
    fig.clear()


@style.styled
def boxes(path, stats: dict[str, StreamingStats], ylabel: str, title: str) -> None:
    """Box plots (whiskers 5-95 %, quartiles, median) from the streamed percentiles."""
    boxes = []
    for name, s in stats.items():
        q = [s.percentile(v)[0] for v in (5, 25, 50, 75, 95)]
        boxes.append(
            {"label": style.words(name), "whislo": q[0], "q1": q[1], "med": q[2], "q3": q[3], "whishi": q[4]}
        )
    fig = style.new_figure(8.0, 4.5)
    ax = fig.add_subplot(1, 1, 1)
    ax.bxp(boxes, showfliers=False)
    ax.set_xticks(range(1, len(boxes) + 1), [style.words(name) for name in stats], rotation=15)
    ax.set_ylabel(ylabel)
    style.title(fig, title)
    style.write_png(fig, path)
    fig.clear()
