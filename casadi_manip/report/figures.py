"""Figures of Section 4 (Figs. 2-16), the tracking errors and the gain-sweep heat map.

Figures are drawn on :class:`matplotlib.figure.Figure` objects with the Agg canvas, not through
``pyplot``: no figure is registered with ``pyplot``, none is shown, and each figure is released
when its function returns, so these functions can be called any number of times.

Every figure is drawn in the one style of :mod:`casadi_manip.report.style` (colour-blind-safe
colours, constrained layout, titles wrapped to the width, controller names in words, the
reference drawn thin and dashed on top). Before a figure is saved its text is checked to lie on
the canvas (:func:`~casadi_manip.report.style.check_layout` warns otherwise); inside a
:func:`figure_book` every figure is also added as one page of a PDF.
"""

from __future__ import annotations

import contextlib
import contextvars
import math
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_pdf import PdfPages
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from mpl_toolkits.mplot3d import Axes3D  # noqa: F401  (registers the "3d" projection)

from .._output import atomic_file
from ..simulate.result import SimulationResult
from . import style
from .style import DESIRED, DPI

__all__ = [
    "DESIRED",
    "DPI",
    "distributions",
    "figure_book",
    "force_estimate",
    "joint_comparison",
    "kinematic_check",
    "plot_signals",
    "sweep_heatmap",
    "tool_comparison",
    "torque_comparison",
    "tracking_errors",
    "workspace_path",
]

JOINT_RATES = tuple(rf"$\dot\theta_{i}$" for i in range(7))
POSITION = ("x", "y", "z")
WRENCH = ("$F_x$", "$F_y$", "$F_z$", "$M_x$", "$M_y$", "$M_z$")
WRENCH_UNITS = ("N", "N", "N", "N m", "N m", "N m")
TOOL_VELOCITY = ("$v_x$", "$v_y$", "$v_z$", r"$\dot\psi$", r"$\dot\theta$", r"$\dot\phi$")
TOOL_VELOCITY_UNITS = ("m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s")

#: Default titles of :func:`kinematic_check` (Figs. 2-4).
KINEMATIC_TITLES = (
    "Fig. 2: desired tool position and the position recovered from the Eq. 11 joint rates",
    "Fig. 3: desired tool velocity",
    "Fig. 4: joint rates, generating vs Eq. 11 minimum-norm",
)

#: Diverging colour map of :func:`sweep_heatmap` (ColorBrewer PuOr: colour-blind safe), grey for n/a.
HEATMAP_CMAP = colormaps["PuOr"].with_extremes(bad="0.85")

#: One line: samples ``(N, k)`` on the figure's time axis, or ``(t_i, samples)`` on its own.
Line = np.ndarray | tuple[np.ndarray, np.ndarray]

#: The PDF of the enclosing :func:`figure_book`, if any.
_BOOK: contextvars.ContextVar[PdfPages | None] = contextvars.ContextVar("figure_book", default=None)


@contextlib.contextmanager
def figure_book(path: str | Path) -> Iterator[PdfPages]:
    """Gather every figure saved inside the ``with`` block into one PDF, one page per figure.

    Parameters
    ----------
    path : str or Path
        The PDF; written whole when the block ends (:func:`casadi_manip._output.atomic_file`).

    Raises
    ------
    ValueError
        No figure was saved inside the block (the PDF would be empty).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_file(path) as tmp, PdfPages(tmp, metadata={"Creator": "casadi-manip"}) as pdf:
        token = _BOOK.set(pdf)
        try:
            yield pdf
        finally:
            _BOOK.reset(token)
        if pdf.get_pagecount() == 0:
            raise ValueError(f"figure_book {path.name}: no figure was saved, the PDF would be empty")


def _save(fig: Figure, path: str | Path) -> Path:
    """Write ``fig`` as PNG at :data:`DPI` (replacing an old file whole), check that no text left
    the canvas, add it to the active :func:`figure_book`, release it and return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_file(path) as tmp:
        fig.savefig(tmp, dpi=DPI, format="png")
    style.check_layout(fig, path.name, draw=False)  # the layout of the drawing just saved
    book = _BOOK.get()
    if book is not None:
        book.savefig(fig)
    fig.clear()
    return path


def _line(t: np.ndarray, value: Line, k: int, label: str) -> tuple[np.ndarray, np.ndarray]:
    """``(t_i, y)`` of one line, with ``y`` checked to be ``(len(t_i), k)``."""
    t_i, y = value if isinstance(value, tuple) else (t, value)
    t_i = np.asarray(t_i, dtype=float)
    y = np.asarray(y, dtype=float)
    if y.ndim == 1 and k == 1:
        y = y[:, None]
    if t_i.ndim != 1 or y.shape != (t_i.size, k):
        raise ValueError(
            f"line {label!r} must have shape ({t_i.size}, {k}) on a time vector (N,), "
            f"got shape {y.shape} on time shape {t_i.shape}"
        )
    return t_i, y


def _components(value: Line) -> int:
    """Number of components ``k`` of one line (1 for a vector)."""
    shape = np.shape(value[1] if isinstance(value, tuple) else value)
    return shape[1] if len(shape) == 2 else 1


def _labels(k: int, names: Sequence[str] | None, units: str | Sequence[str]) -> list[str]:
    """The ``k`` y-axis labels ``"name [unit]"``."""
    names = [f"component {i}" for i in range(k)] if names is None else list(names)
    units = [units] * k if isinstance(units, str) else list(units)
    if len(names) != k or len(units) != k:
        raise ValueError(f"need {k} component names and units, got {len(names)} and {len(units)}")
    return [f"{n} [{u}]" for n, u in zip(names, units, strict=False)]


def _set_yscale(ax, ys: Sequence[np.ndarray], yscale: str) -> None:
    """A log axis for ``yscale="log"``, or for ``"auto"`` where the values span more than two decades."""
    if yscale == "log" or (yscale == "auto" and style.spans_decades(ys)):
        limits = style.log_limits(ys)
        if limits is not None:
            ax.set_yscale("log", nonpositive="mask")
            ax.set_ylim(*limits)


def _legend(fig: Figure, ax) -> None:
    """One legend for the whole figure, below the panels."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncols=min(len(handles), 4))


@style.styled
def plot_signals(
    path: str | Path,
    t: np.ndarray,
    series: Mapping[str, Line],
    ylabel_units: str | Sequence[str],
    title: str,
    *,
    names: Sequence[str] | None = None,
    styles: Mapping[str, dict] | None = None,
    ncols: int | None = None,
    yscale: str = "linear",
) -> Path:
    """Draw one figure with one subplot per signal component and save it as PNG.

    Parameters
    ----------
    path : str or Path
        Output PNG (parent folders are created).
    t : ndarray, shape (N,)
        Time [s] of the lines given without their own time vector.
    series : Mapping
        ``{label: y}`` with ``y`` of shape ``(N, k)``, or ``{label: (t_i, y_i)}`` with
        ``y_i`` of shape ``(len(t_i), k)``; every line has the same ``k`` components. Code
        names such as ``"feedback_linearization"`` are written in words in the legend.
    ylabel_units : str or sequence of str
        Unit of all components, or one unit per component (e.g. ``"rad"``, ``"N m"``).
    title : str
        Figure title (wrapped to the figure's width).
    names : sequence of str, optional
        Component names for the y labels (default ``"component i"``).
    styles : Mapping, optional
        Extra line keyword arguments per label; the label ``"desired"`` is drawn thin, dashed and
        black on top of the others, and each known controller in its own colour, unless overridden.
    ncols : int, optional
        Subplot columns (default 1 for up to 3 components, else 2).
    yscale : {"linear", "log", "auto"}, optional
        The y axes; ``"auto"`` makes a panel logarithmic where its positive values span more than
        two decades (non-positive values are not drawn on a log axis).

    Returns
    -------
    Path
        The PNG written.

    Raises
    ------
    ValueError
        No lines, or a line, name list or unit list that does not match the components, or an
        unknown ``yscale``.
    """
    if not series:
        raise ValueError("series must hold at least one line")
    if yscale not in ("linear", "log", "auto"):
        raise ValueError(f"yscale must be 'linear', 'log' or 'auto', got {yscale!r}")
    t = np.asarray(t, dtype=float)
    k = _components(next(iter(series.values())))
    lines = {label: _line(t, value, k, label) for label, value in series.items()}
    ylabels = _labels(k, names, ylabel_units)
    styles = styles or {}
    ncols = ncols or (1 if k <= 3 else 2)
    nrows = math.ceil(k / ncols)
    fig = style.new_figure(6.0 * ncols, 2.2 * nrows + 1.4)
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for i, (ax, ylabel) in enumerate(zip(axes, ylabels, strict=False)):
        for label, (t_i, y) in lines.items():
            ax.plot(
                t_i, y[:, i], label=style.words(label), **{**style.line_style(label), **styles.get(label, {})}
            )
        ax.set(xlabel="time [s]", ylabel=ylabel)
        _set_yscale(ax, [y[:, i] for _, y in lines.values()], yscale)
    for ax in axes[k:]:
        ax.set_visible(False)
    style.title(fig, title)
    _legend(fig, axes[0])
    return _save(fig, path)


def _first(results: Mapping[str, SimulationResult]) -> SimulationResult:
    """The first result (its reference is the "desired" line); labels must not clash with it."""
    if not results:
        raise ValueError("results must hold at least one SimulationResult")
    if DESIRED in results:
        raise ValueError(f"{DESIRED!r} is reserved for the reference line; rename that result")
    return next(iter(results.values()))


def _comparison(
    path: str | Path,
    results: Mapping[str, SimulationResult],
    title: str,
    signal: str,
    reference: str | None,
    units: str | Sequence[str],
    names: Sequence[str],
) -> Path:
    """``results[i].<signal>`` for every result, with the first result's ``<reference>`` if given."""
    first = _first(results)
    series: dict[str, Line] = {DESIRED: (first.t, getattr(first, reference))} if reference else {}
    series.update({label: (r.t, getattr(r, signal)) for label, r in results.items()})
    return plot_signals(path, first.t, series, units, title, names=names)


def joint_labels(result: SimulationResult, symbol: str = "theta") -> tuple[str, ...]:
    """Panel labels of the joint signals: ``theta_0 ...`` for the paper's joints
    (named ``th0, th1, ...``), the joint names otherwise."""
    names = result.joint_names
    if all(n == f"th{i}" for i, n in enumerate(names)):
        return tuple(rf"$\{symbol}_{i}$" for i in range(len(names)))
    return tuple(f"{symbol.replace('theta', 'q')} {style.plain(n)}" for n in names)


def joint_comparison(path: str | Path, results: Mapping[str, SimulationResult], title: str) -> Path:
    """Desired ``q_ref`` (of the first result) and each result's ``q``; Figs. 5, 7, 10, 13.

    Parameters
    ----------
    path : str or Path
        The PNG to write.
    results : mapping of str to SimulationResult
        The runs to compare, by the label of their legend.
    title : str
        The figure's title.
    """
    return _comparison(path, results, title, "q", "q_ref", "rad", joint_labels(_first(results)))


def tool_comparison(path: str | Path, results: Mapping[str, SimulationResult], title: str) -> Path:
    """Desired and actual tool position x, y, z [m]; Figs. 8, 11, 14.

    Parameters
    ----------
    path : str or Path
        The PNG to write.
    results : mapping of str to SimulationResult
        The runs to compare, by the label of their legend.
    title : str
        The figure's title.
    """
    return _comparison(path, results, title, "tool_position", "tool_position_ref", "m", POSITION)


def torque_comparison(path: str | Path, results: Mapping[str, SimulationResult], title: str) -> Path:
    """Joint torques ``tau`` of each result [N m]; Figs. 6, 9, 12, 15.

    Parameters
    ----------
    path : str or Path
        The PNG to write.
    results : mapping of str to SimulationResult
        The runs to compare, by the label of their legend.
    title : str
        The figure's title.
    """
    return _comparison(path, results, title, "tau", None, "N m", joint_labels(_first(results), "tau"))


def tracking_errors(path: str | Path, results: Mapping[str, SimulationResult], title: str) -> Path:
    """The tracking errors of each result: ``|q_i - q_d,i|`` per joint [rad] and the tool-position
    error [mm], on log axes where they span more than two decades (companions of Figs. 5-14).

    Parameters
    ----------
    path : str or Path
        The PNG to write.
    results : mapping of str to SimulationResult
        The runs to compare, by the label of their legend.
    title : str
        The figure's title.
    """
    first = _first(results)
    names = [f"|{label} error|" for label in joint_labels(first)] + ["tool error"]
    units = ["rad"] * len(first.joint_names) + ["mm"]
    series = {
        label: (r.t, np.column_stack([np.abs(r.joint_error), r.tool_error_mm]))
        for label, r in results.items()
    }
    return plot_signals(path, first.t, series, units, title, names=names, yscale="auto")


def force_estimate(path: str | Path, result: SimulationResult, title: str) -> Path:
    """Wrench estimate ``F_hat`` of the adaptive law against the true wrench; Fig. 16.

    Parameters
    ----------
    path : str or Path
        The PNG to write.
    result : SimulationResult
        A run of an adaptive law.
    title : str
        The figure's title.
    """
    series = {"true wrench $F$": result.wrench, r"estimate $\hat{F}$": result.F_hat}
    return plot_signals(
        path,
        result.t,
        series,
        WRENCH_UNITS,
        title,
        names=WRENCH,
        styles={"true wrench $F$": style.line_style(DESIRED)},
    )  # the reference of the estimate


@style.styled
def workspace_path(path: str | Path, results: Mapping[str, SimulationResult], title: str) -> Path:
    """3-D path of the desired (first result) and each actual tool position [m]; Figs. 8, 11, 14.

    Parameters
    ----------
    path : str or Path
        The PNG to write.
    results : mapping of str to SimulationResult
        The runs to compare, by the label of their legend.
    title : str
        The figure's title.
    """
    first = _first(results)
    paths = {DESIRED: first.tool_position_ref, **{label: r.tool_position for label, r in results.items()}}
    fig = style.new_figure(7.0, 6.5)
    ax = fig.add_subplot(projection="3d")
    for label, p in paths.items():
        _, p = _line(np.arange(len(p)), p, 3, label)
        ax.plot(p[:, 0], p[:, 1], p[:, 2], label=style.words(label), **style.line_style(label))
    ax.set(xlabel="x [m]", ylabel="y [m]")
    ax.set_zlabel("z [m]", labelpad=12)  # clear of the tick labels
    ax.set_box_aspect(None, zoom=0.85)  # room for the z label inside the canvas
    style.title(fig, title)
    _legend(fig, ax)
    return _save(fig, path)


def kinematic_check(
    paths: tuple[str | Path, str | Path, str | Path],
    t: np.ndarray,
    p_desired: np.ndarray,
    v_desired: np.ndarray,
    qd_generating: np.ndarray,
    qd_inverse: np.ndarray,
    p_recovered: np.ndarray,
    *,
    titles: Sequence[str] = KINEMATIC_TITLES,
) -> tuple[Path, Path, Path]:
    """Figs. 2-4 of the kinematic verification (Section 4.1).

    Parameters
    ----------
    paths : tuple of 3 paths
        PNGs of Fig. 2, Fig. 3 and Fig. 4.
    t : ndarray, shape (N,)
        Time [s].
    p_desired, p_recovered : ndarray, shape (N, 3)
        Desired tool position and the position obtained by integrating the Eq. 11 joint rates and
        applying forward kinematics [m] (Fig. 2).
    v_desired : ndarray, shape (N, 6)
        Desired tool velocity ``(vx, vy, vz)`` [m/s], ``(psi_dot, theta_dot, phi_dot)`` [rad/s] (Fig. 3).
    qd_generating, qd_inverse : ndarray, shape (N, 7)
        Joint rates that generated the path and the Eq. 11 minimum-norm rates [rad/s] (Fig. 4).
    titles : sequence of 3 str, optional
        Figure titles.

    Returns
    -------
    tuple of Path
        The three PNGs written.
    """
    if len(paths) != 3 or len(titles) != 3:
        raise ValueError(f"need 3 paths and 3 titles, got {len(paths)} and {len(titles)}")
    return (
        plot_signals(
            paths[0],
            t,
            {DESIRED: p_desired, "recovered (Eq. 11 + forward kinematics)": p_recovered},
            "m",
            titles[0],
            names=POSITION,
        ),
        plot_signals(paths[1], t, {DESIRED: v_desired}, TOOL_VELOCITY_UNITS, titles[1], names=TOOL_VELOCITY),
        plot_signals(
            paths[2],
            t,
            {"generating": qd_generating, "Eq. 11 minimum-norm": qd_inverse},
            "rad/s",
            titles[2],
            names=JOINT_RATES,
        ),
    )


def _heatmap_values(
    panels: Mapping[str, np.ndarray], shape: tuple[int, int], what: str
) -> dict[str, np.ndarray]:
    """The arrays of ``panels``, each checked to have ``shape``."""
    out = {}
    for name, value in panels.items():
        arr = np.asarray(value, dtype=float if what == "panels" else object)
        if arr.shape != shape:
            raise ValueError(f"{what}[{name!r}] must have shape {shape} (rows x columns), got {arr.shape}")
        out[name] = arr
    return out


@style.styled
def sweep_heatmap(
    path: str | Path,
    panels: Mapping[str, np.ndarray],
    row_labels: Sequence[str],
    col_labels: Sequence[str],
    title: str,
    colorbar_label: str,
    *,
    annotations: Mapping[str, Sequence[Sequence[str]]] | None = None,
    marks: Mapping[str, np.ndarray] | None = None,
    xlabel: str = "",
) -> Path:
    """Heat maps side by side (one per panel) on one symmetric colour scale centred on 0.

    Parameters
    ----------
    path : str or Path
        Output PNG.
    panels : Mapping
        ``{panel title: values}``, each of shape ``(len(row_labels), len(col_labels))``; NaN
        cells (n/a) are grey. The colour scale runs from ``-m`` to ``m``, ``m`` the largest
        finite ``|value|`` (use a log quantity, e.g. ``log10`` of a ratio, for values that span
        decades).
    row_labels, col_labels : sequence of str
        Labels of the rows and the columns.
    title, colorbar_label : str
        Figure title and colour-bar label.
    annotations : Mapping, optional
        ``{panel title: rows of cell texts}`` written in the cells.
    marks : Mapping, optional
        ``{panel title: boolean array}``: cells framed in black.
    xlabel : str, optional
        Label under the columns.

    Returns
    -------
    Path
        The PNG written.

    Raises
    ------
    ValueError
        No panel, or a panel, annotation or mark array of the wrong shape.
    """
    if not panels:
        raise ValueError("panels must hold at least one heat map")
    shape = (len(row_labels), len(col_labels))
    values = _heatmap_values(panels, shape, "panels")
    texts = _heatmap_values(annotations or {}, shape, "annotations")
    framed = {k: v.astype(bool) for k, v in _heatmap_values(marks or {}, shape, "marks").items()}
    finite = np.concatenate([v[np.isfinite(v)] for v in values.values()])
    top = float(np.abs(finite).max()) if finite.size and np.abs(finite).max() > 0 else 1.0
    norm = Normalize(-top, top)
    fig = style.new_figure(1.8 + 0.9 * shape[1] * len(values) + 1.2, 1.9 + 0.45 * shape[0])
    axes = fig.subplots(1, len(values), sharey=True, squeeze=False)[0]
    for ax, (name, v) in zip(axes, values.items(), strict=False):
        image = ax.imshow(np.ma.masked_invalid(v), cmap=HEATMAP_CMAP, norm=norm, aspect="auto")
        ax.set_xticks(range(shape[1]), col_labels)
        ax.set_yticks(range(shape[0]), row_labels)
        ax.set(title=name, xlabel=xlabel)
        ax.grid(False)
        for (i, j), text in np.ndenumerate(texts.get(name, np.full(shape, "", dtype=object))):
            dark = np.isfinite(v[i, j]) and abs(v[i, j]) > 0.6 * top
            ax.text(
                j,
                i,
                str(text),
                ha="center",
                va="center",
                fontsize="x-small",
                color="white" if dark else "black",
            )
        for i, j in zip(*np.nonzero(framed.get(name, np.zeros(shape, dtype=bool))), strict=False):
            ax.add_patch(
                Rectangle((j - 0.5, i - 0.5), 1.0, 1.0, fill=False, edgecolor="black", linewidth=2.2)
            )
    fig.colorbar(image, ax=list(axes), label=colorbar_label, shrink=0.9)
    style.title(fig, title)
    return _save(fig, path)


@style.styled
def distributions(
    path: str | Path, samples: Mapping[str, np.ndarray], xlabel: str, title: str, kind: str = "hist"
) -> Path:
    """One figure of the distribution of ``samples`` per controller: overlaid histograms
    (``kind="hist"``) or a box plot (``kind="box"``), e.g. the Monte-Carlo aim errors.

    Parameters
    ----------
    path : str or Path
        The PNG to write.
    samples : mapping of str to ndarray
        The values of each controller.
    xlabel : str
        The label of the values' axis.
    title : str
        The figure's title.
    kind : {"hist", "box"}
        Histograms or a box plot (default "hist").
    """
    if kind not in ("hist", "box"):
        raise ValueError(f"kind must be 'hist' or 'box', got {kind!r}")
    if not samples:
        raise ValueError("no samples to plot")
    fig = style.new_figure(8.0, 4.5)
    ax = fig.add_subplot(1, 1, 1)
    names = list(samples)
    data = [np.asarray(samples[n], dtype=float).ravel() for n in names]
    if kind == "hist":
        edges = np.histogram_bin_edges(np.concatenate(data), bins=40)
        for name, d in zip(names, data, strict=False):
            ax.hist(
                d,
                bins=edges,
                histtype="step",
                linewidth=1.5,
                label=style.words(name),
                **style.line_style(name),
            )
        ax.set_xlabel(xlabel)
        ax.set_ylabel("count")
        ax.legend()
    else:
        ax.boxplot(data, whis=(5, 95), showfliers=False)
        ax.set_xticks(range(1, len(names) + 1), [style.words(n) for n in names], rotation=15)
        ax.set_ylabel(xlabel)
    style.title(fig, title)
    return _save(fig, path)
