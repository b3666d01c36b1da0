"""One style for every figure: colour-blind-safe colours, sizes, layout, words for code names.

Every figure function of :mod:`casadi_manip.report.figures` draws inside :func:`styled`, so
all figures share the same fonts, line widths, grid and colours. The colours are the
Okabe-Ito palette (Okabe & Ito, "Color Universal Design", 2008), distinguishable with every
common colour-vision deficiency; each controller keeps its colour in every figure, and the
reference ("desired") is a thin dashed black line drawn on top of the tracking curves.
:func:`text_overflow_px` measures how far text (titles, labels, legends) leaves the canvas.
"""

from __future__ import annotations

import functools
import re
import textwrap
import warnings
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TypeVar

import matplotlib as mpl
import numpy as np
from cycler import cycler
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .._output import atomic_file

__all__ = [
    "DESIRED",
    "DPI",
    "OKABE_ITO",
    "RC",
    "TEXT_TOLERANCE_PX",
    "WORDS",
    "LayoutWarning",
    "check_layout",
    "line_style",
    "log_limits",
    "new_figure",
    "plain",
    "spans_decades",
    "styled",
    "text_overflow_px",
    "title",
    "words",
    "write_png",
]

#: Resolution of every PNG [dots per inch].
DPI = 110

#: Okabe-Ito colours (blue, vermillion, bluish green, reddish purple, orange, sky blue);
#: yellow is left out (too pale on white) and black is the reference line's.
OKABE_ITO = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9")

#: Label of the reference line in every comparison figure.
DESIRED = "desired"

#: How far [px] text may leave the canvas before :func:`check_layout` warns: the one or two
#: pixels of anti-aliasing and rounding at the edge of a glyph.
TEXT_TOLERANCE_PX = 2.0

#: The Matplotlib settings of every figure.
RC = {
    "axes.prop_cycle": cycler(color=OKABE_ITO),
    "font.size": 10.0,
    "axes.titlesize": "medium",
    "axes.labelsize": "medium",
    "figure.titlesize": "large",
    "legend.fontsize": "small",
    "legend.framealpha": 0.9,
    "lines.linewidth": 1.8,
    "axes.grid": True,
    "axes.axisbelow": True,
    "grid.alpha": 0.35,
    "grid.linewidth": 0.6,
    "figure.constrained_layout.use": True,
    "savefig.dpi": DPI,
}

#: Words for the code names of the controllers and the reference.
WORDS = {
    "feedforward": "feedforward",
    "feedback_linearization": "feedback linearization",
    "impedance": "impedance",
    "adaptive": "adaptive",
    "adaptive_dinv": "adaptive (D⁻¹ form)",
    "slotine_li": "Slotine–Li",
    "momentum_observer": "momentum observer",
    "slotine_li_parameters": "Slotine–Li, parameter adaptation",
    "composite": "composite adaptation",
    "combined": "combined adaptation",
}

#: A colour per controller, the same in every figure.
_COLORS = {
    "feedforward": OKABE_ITO[4],
    "feedback_linearization": OKABE_ITO[0],
    "impedance": OKABE_ITO[1],
    "adaptive": OKABE_ITO[2],
    "adaptive_dinv": OKABE_ITO[3],
    "slotine_li": OKABE_ITO[5],
}
_COLORS.update({WORDS[name]: color for name, color in list(_COLORS.items())})

#: The reference line: thin, dashed, black, above the tracking curves (zorder 2).
DESIRED_STYLE = {"color": "black", "linestyle": (0, (4, 2)), "linewidth": 1.0, "zorder": 5}

_CODE_NAME = re.compile(r"[a-z][a-z0-9]*(_[a-z0-9]+)+")

F = TypeVar("F", bound=Callable)


class LayoutWarning(UserWarning):
    """Text of a figure leaves its canvas by more than :data:`TEXT_TOLERANCE_PX`."""


def styled(function: F) -> F:
    """Decorator: run ``function`` (which draws and saves a figure) inside :data:`RC`."""

    @functools.wraps(function)
    def wrapper(*args, **kwargs):
        with mpl.rc_context(RC):
            return function(*args, **kwargs)

    return wrapper  # type: ignore[return-value]


def words(name: str) -> str:
    """A code name in words: ``"feedback_linearization"`` -> ``"feedback linearization"``.

    Known controller names use :data:`WORDS`; any other ``snake_case`` identifier has its
    underscores replaced by spaces; every other text (``"desired"``, mathtext such as
    ``"$\\hat F$"``) is returned unchanged.
    """
    if name in WORDS:
        return WORDS[name]
    return name.replace("_", " ") if _CODE_NAME.fullmatch(name) else name


def line_style(label: str) -> dict:
    """Line keyword arguments of ``label``: the reference's, a controller's colour, or none."""
    if label == DESIRED:
        return dict(DESIRED_STYLE)
    return {"color": _COLORS[label]} if label in _COLORS else {}


def new_figure(width: float, height: float) -> Figure:
    """A figure of ``width`` x ``height`` inches with constrained layout, on the Agg canvas."""
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def title(fig: Figure, text: str, fontsize: float | None = None) -> None:
    """Set the figure title, wrapped to the figure's width so that it is never clipped."""
    size = (
        fontsize
        or mpl.font_manager.FontProperties(size=mpl.rcParams["figure.titlesize"]).get_size_in_points()
    )
    # an average glyph of DejaVu Sans is about 0.6 em wide; keep a margin of 10 %
    chars = max(20, int(0.9 * fig.get_figwidth() * 72.0 / (0.6 * size)))
    fig.suptitle(textwrap.fill(text, chars), fontsize=size)


def text_overflow_px(fig: Figure, draw: bool = True) -> float:
    """How far [px, at the figure's dpi] the tight bounding box of ``fig`` (every title, label,
    tick label and legend) reaches beyond the figure's extent; 0 when everything is inside.

    ``draw=False`` measures the layout of the last drawing (e.g. right after ``savefig``)
    instead of drawing the figure again."""
    if fig.canvas is None or not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)
        draw = True
    if draw:
        fig.canvas.draw()  # runs the layout engine
    tight = fig.get_tightbbox(fig.canvas.get_renderer())  # inches
    extent = fig.bbox_inches
    excess = max(extent.x0 - tight.x0, extent.y0 - tight.y0, tight.x1 - extent.x1, tight.y1 - extent.y1, 0.0)
    return float(excess * fig.dpi)


def check_layout(fig: Figure, what: str, draw: bool = True) -> float:
    """:func:`text_overflow_px` of ``fig``, with a :class:`LayoutWarning` naming ``what``
    when it exceeds :data:`TEXT_TOLERANCE_PX`."""
    excess = text_overflow_px(fig, draw)
    if excess > TEXT_TOLERANCE_PX:
        warnings.warn(f"{what}: text reaches {excess:.1f} px beyond the canvas", LayoutWarning, stacklevel=3)
    return excess


def write_png(fig: Figure, path: str | Path) -> Path:
    """Write ``fig`` as a PNG at :data:`DPI` (replacing an old file whole) and check that no
    text left the canvas (:func:`check_layout`, on the drawing just saved).

    Parameters
    ----------
    fig : Figure
        The figure, drawn.
    path : str or Path
        The PNG to write.

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    with atomic_file(path) as tmp:
        fig.savefig(tmp, dpi=DPI, format="png")
    check_layout(fig, path.name, draw=False)
    return path


def log_limits(values: Iterable[np.ndarray], decades: float = 8.0) -> tuple[float, float] | None:
    """Limits of a log axis for the positive finite entries of the arrays ``values``: from the
    smallest (but at most ``decades`` below the largest) to 1.5 times the largest; None if
    no entry is positive."""
    flat = np.concatenate([np.ravel(np.asarray(v, dtype=float)) for v in values] or [np.zeros(0)])
    positive = flat[np.isfinite(flat) & (flat > 0.0)]
    if positive.size == 0:
        return None
    top = float(positive.max())
    return max(float(positive.min()), top * 10.0**-decades) / 1.5, 1.5 * top


def spans_decades(values: Iterable[np.ndarray], decades: float = 2.0) -> bool:
    """Whether the positive entries of ``values`` span more than ``decades`` decades."""
    limits = log_limits(values)
    return limits is not None and limits[1] / limits[0] > 1.5**2 * 10.0**decades


def plain(text: str) -> str:
    """``text`` shown as written by Matplotlib: every ``$`` escaped (no mathtext)."""
    return str(text).replace("$", r"\$")
