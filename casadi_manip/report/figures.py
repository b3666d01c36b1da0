"""Figures of Section 4 (Figs. 2-16): one generic plotting helper and thin wrappers around it.

Figures are drawn on :class:`matplotlib.figure.Figure` objects with the Agg canvas, not through
``pyplot``: no figure is registered with ``pyplot``, none is shown, and each figure is released
when its function returns, so these functions can be called any number of times.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d import Axes3D  # noqa: F401  (registers the "3d" projection)

from .._output import atomic_file
from ..simulate.result import SimulationResult

__all__ = [
    "DPI",
    "force_estimate",
    "joint_comparison",
    "kinematic_check",
    "plot_signals",
    "tool_comparison",
    "torque_comparison",
    "workspace_path",
]

#: Resolution of every PNG written here.
DPI = 110

#: Label of the reference line in every comparison figure.
DESIRED = "desired"

_STYLES: dict[str, dict] = {DESIRED: {"color": "black", "linestyle": "--", "linewidth": 1.3}}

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

#: One line: samples ``(N, k)`` on the figure's time axis, or ``(t_i, samples)`` on its own.
Line = np.ndarray | tuple[np.ndarray, np.ndarray]


def _save(fig: Figure, path: str | Path) -> Path:
    """Write ``fig`` as PNG at :data:`DPI` with the Agg canvas and return the path; the
    file replaces an old one whole (:func:`casadi_manip._output.atomic_file`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    with atomic_file(path) as tmp:
        fig.savefig(tmp, dpi=DPI, format="png")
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
        raise ValueError(f"line {label!r} must have shape ({t_i.size}, {k}) on a time vector (N,), "
                         f"got shape {y.shape} on time shape {t_i.shape}")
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
    return [f"{n} [{u}]" for n, u in zip(names, units)]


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
        ``y_i`` of shape ``(len(t_i), k)``; every line has the same ``k`` components.
    ylabel_units : str or sequence of str
        Unit of all components, or one unit per component (e.g. ``"rad"``, ``"N m"``).
    title : str
        Figure title.
    names : sequence of str, optional
        Component names for the y labels (default ``"component i"``).
    styles : Mapping, optional
        Extra line keyword arguments per label; the label ``"desired"`` is drawn dashed black
        unless overridden.
    ncols : int, optional
        Subplot columns (default 1 for up to 3 components, else 2).

    Returns
    -------
    Path
        The PNG written.

    Raises
    ------
    ValueError
        No lines, or a line, name list or unit list that does not match the components.
    """
    if not series:
        raise ValueError("series must hold at least one line")
    t = np.asarray(t, dtype=float)
    k = _components(next(iter(series.values())))
    lines = {label: _line(t, value, k, label) for label, value in series.items()}
    ylabels = _labels(k, names, ylabel_units)
    styles = {**_STYLES, **(styles or {})}
    ncols = ncols or (1 if k <= 3 else 2)
    nrows = math.ceil(k / ncols)
    fig = Figure(figsize=(6.0 * ncols, 2.2 * nrows + 0.8), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for i, (ax, ylabel) in enumerate(zip(axes, ylabels)):
        for label, (t_i, y) in lines.items():
            ax.plot(t_i, y[:, i], label=label, **styles.get(label, {}))
        ax.set(xlabel="time [s]", ylabel=ylabel)
        ax.grid(True, alpha=0.4)
        ax.legend(fontsize="small")
    for ax in axes[k:]:
        ax.set_visible(False)
    fig.suptitle(title)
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
    """``results[i].<signal>`` for every result, after the first result's ``<reference>`` if given."""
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
    return tuple(f"{symbol.replace('theta', 'q')} {n}" for n in names)


def joint_comparison(path: str | Path, results: Mapping[str, SimulationResult], title: str) -> Path:
    """Desired ``q_ref`` (of the first result) and each result's ``q``; Figs. 5, 7, 10, 13."""
    return _comparison(path, results, title, "q", "q_ref", "rad", joint_labels(_first(results)))


def tool_comparison(path: str | Path, results: Mapping[str, SimulationResult], title: str) -> Path:
    """Desired and actual tool position x, y, z [m]; Figs. 8, 11, 14."""
    return _comparison(path, results, title, "tool_position", "tool_position_ref", "m", POSITION)


def torque_comparison(path: str | Path, results: Mapping[str, SimulationResult], title: str) -> Path:
    """Joint torques ``tau`` of each result [N m]; Figs. 6, 9, 12, 15."""
    return _comparison(path, results, title, "tau", None, "N m", joint_labels(_first(results), "tau"))


def force_estimate(path: str | Path, result: SimulationResult, title: str) -> Path:
    """Wrench estimate ``F_hat`` of the adaptive law against the true wrench; Fig. 16."""
    series = {"true wrench F": result.wrench, r"estimate $\hat F$": result.F_hat}
    return plot_signals(path, result.t, series, WRENCH_UNITS, title, names=WRENCH)


def workspace_path(path: str | Path, results: Mapping[str, SimulationResult], title: str) -> Path:
    """3-D path of the desired (first result) and each actual tool position [m]; Figs. 8, 11, 14."""
    first = _first(results)
    paths = {DESIRED: first.tool_position_ref, **{label: r.tool_position for label, r in results.items()}}
    fig = Figure(figsize=(7.0, 6.0))
    ax = fig.add_subplot(projection="3d")
    for label, p in paths.items():
        _, p = _line(np.arange(len(p)), p, 3, label)
        ax.plot(p[:, 0], p[:, 1], p[:, 2], label=label, **_STYLES.get(label, {}))
    ax.set(xlabel="x [m]", ylabel="y [m]")
    ax.set_zlabel("z [m]", labelpad=14)
    ax.legend(fontsize="small")
    fig.suptitle(title)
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
        plot_signals(paths[0], t, {DESIRED: p_desired, "recovered (Eq. 11 + forward kinematics)": p_recovered},
                     "m", titles[0], names=POSITION),
        plot_signals(paths[1], t, {DESIRED: v_desired}, TOOL_VELOCITY_UNITS, titles[1], names=TOOL_VELOCITY),
        plot_signals(paths[2], t, {"generating": qd_generating, "Eq. 11 minimum-norm": qd_inverse},
                     "rad/s", titles[2], names=JOINT_RATES),
    )


def distributions(path: str | Path, samples: Mapping[str, np.ndarray], xlabel: str, title: str,
                  kind: str = "hist") -> Path:
    """One figure of the distribution of ``samples`` per controller: overlaid histograms
    (``kind="hist"``) or a box plot (``kind="box"``), e.g. the Monte-Carlo aim errors."""
    if kind not in ("hist", "box"):
        raise ValueError(f"kind must be 'hist' or 'box', got {kind!r}")
    if not samples:
        raise ValueError("no samples to plot")
    fig = Figure(figsize=(8.0, 4.5))
    ax = fig.add_subplot(1, 1, 1)
    names = list(samples)
    data = [np.asarray(samples[n], dtype=float).ravel() for n in names]
    if kind == "hist":
        edges = np.histogram_bin_edges(np.concatenate(data), bins=40)
        for name, d in zip(names, data):
            ax.hist(d, bins=edges, histtype="step", linewidth=1.5, label=name)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("count")
        ax.legend()
    else:
        ax.boxplot(data, whis=(5, 95), showfliers=False)
        ax.set_xticks(range(1, len(names) + 1), names, rotation=15)
        ax.set_ylabel(xlabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)
