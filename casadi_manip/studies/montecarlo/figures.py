"""The Monte Carlo's figures, from the streamed statistics, in the style of every figure
(:mod:`casadi_manip.report.style`): overlaid histograms and box plots per controller."""

from __future__ import annotations

import matplotlib as mpl
import numpy as np

from ...report import style
from .stats import StreamingStats

__all__ = ["boxes", "histograms"]


def _write_png(fig, path) -> None:
    """:func:`~casadi_manip.report.style.write_png` with the constrained layout run once.

    ``savefig`` draws a figure that has a layout engine twice: once (not rendered) to lay it
    out, then to render it.  The layout is run here at the PNG's resolution and kept; the
    engine is then removed, so ``savefig`` draws once, the same pixels."""
    fig.set_dpi(style.DPI)
    fig.get_layout_engine().execute(fig)
    with mpl.rc_context({"figure.autolayout": False, "figure.constrained_layout.use": False}):
        fig.set_layout_engine(None)  # with both settings off: no engine
    style.write_png(fig, path)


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
    _write_png(fig, path)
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
    _write_png(fig, path)
    fig.clear()
