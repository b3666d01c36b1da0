"""The figure of one result: what :meth:`SimulationResult.plot` and :meth:`PointToPointResult.plot` draw.

One figure per result, one row of panels per joint, drawn in the report's style
(:mod:`casadi_manip.report.style`: the controller's colour, the reference thin, dashed and black
on top, names in words) on a :class:`~matplotlib.figure.Figure` with the Agg canvas, never
through ``pyplot``:

* a simulation (:func:`simulation_figure`): the joint against its reference, the tracking
  error ``q - q_d``, and the torque against the robot's effort limits ``+-effort_limit`` (dashed,
  where finite: the robot is needed for them);
* a point-to-point move (:func:`move_figure`): the joint with its goal, the joint rate against
  the robot's velocity limits (dashed, where finite: the robot is needed for them), and the
  torque, constant on each interval, against the torque limits the move was planned with.

``joints=`` picks the rows, by name or index; by default every joint of a robot with up to
:data:`DEFAULT_JOINTS` joints, else its first :data:`DEFAULT_JOINTS` (the title says so).  At
most :data:`MAX_JOINTS` rows fit one figure.  Names from the user's files are shown as plain
text (a ``$`` is not taken for mathtext).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .._checks import as_instance
from ..model.dynamics import as_model
from ..optimal.limits import joint_units
from ..optimal.point_to_point import PointToPointResult
from ..simulate.result import SimulationResult
from . import style
from .style import DESIRED, OKABE_ITO, plain

__all__ = ["DEFAULT_JOINTS", "MAX_JOINTS", "move_figure", "select_joints", "simulation_figure"]

#: Rows (joints) of a figure unless ``joints=`` says otherwise: the first 7 joints.
DEFAULT_JOINTS = 7
#: Most rows (joints) of one figure; draw more joints in several figures.
MAX_JOINTS = 24
#: The limit lines: dashed, dark grey, beneath the signals.
LIMIT_STYLE = {"color": "0.35", "linestyle": "--", "linewidth": 1.0, "zorder": 1}
#: Inches per row of panels, and of title and legend together.
_ROW_HEIGHT, _EXTRA_HEIGHT, _WIDTH = 1.7, 1.5, 11.0


def select_joints(names: Sequence[str], joints=None) -> list[int]:
    """The indices of the joints ``joints`` picks among ``names``.

    Parameters
    ----------
    names : sequence of str
        The joint names, in order.
    joints : str, int or sequence of str and int, optional
        Joints by name or index (from 0); default the first :data:`DEFAULT_JOINTS`.

    Returns
    -------
    list of int
        The indices, in the order given.

    Raises
    ------
    ValueError
        An unknown name, an index out of range, a joint given twice, none at all, or more than
        :data:`MAX_JOINTS`; the message names ``joints``.
    """
    n = len(names)
    if joints is None:
        return list(range(min(n, DEFAULT_JOINTS)))
    items = [joints] if isinstance(joints, (str, int, np.integer)) else joints
    if not isinstance(items, (list, tuple, range, np.ndarray)):
        raise ValueError(
            f"joints must be a joint name, an index or a sequence of them, got {type(joints).__name__}"
        )
    picked: list[int] = []
    for item in items:
        if isinstance(item, str):
            if item not in names:
                raise ValueError(f"joints: no joint is named {item!r}; the joints are {list(names)}")
            index = list(names).index(item)
        elif isinstance(item, (int, np.integer)) and not isinstance(item, (bool, np.bool_)):
            if not 0 <= item < n:
                raise ValueError(f"joints: index {int(item)} is out of range for {n} joints (0 to {n - 1})")
            index = int(item)
        else:
            raise ValueError(f"joints must hold joint names or indices, got {item!r}")
        if index in picked:
            raise ValueError(f"joints: joint {names[index]!r} is given twice")
        picked.append(index)
    if not picked:
        raise ValueError("joints must pick at least one joint")
    if len(picked) > MAX_JOINTS:
        raise ValueError(
            f"joints: {len(picked)} joints do not fit one figure (at most {MAX_JOINTS}); "
            "plot them in several figures"
        )
    return picked


def check_png_path(path) -> Path | None:
    """``path`` as a Path if a PNG can be written there (its folder exists and is writable, and
    it is not a folder), None for None; ``ValueError`` naming ``path`` otherwise.

    Parameters
    ----------
    path : str or os.PathLike, optional
        The PNG to write.
    """
    if path is None:
        return None
    if isinstance(path, bytes) or not isinstance(path, (str, os.PathLike)):
        raise ValueError(f"path must be a file path (str or Path), got {type(path).__name__}")
    text = os.fspath(path)
    if not isinstance(text, str) or not text.strip():
        raise ValueError(f"path must name a file, got {text!r}")
    if "\0" in text:
        raise ValueError(f"path must not contain a NUL character, got {text!r}")
    out = Path(text)
    folder = out.parent
    if out.is_dir():
        raise ValueError(f"path {text!r} is a folder, not a file")
    if not folder.is_dir():
        raise ValueError(f"path {text!r}: its folder {os.fspath(folder)!r} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK) or (out.exists() and not os.access(out, os.W_OK)):
        raise ValueError(f"path {text!r} cannot be written (no write permission)")
    return out


def _robot(robot, names: Sequence[str], what: str):
    """``robot`` checked to be a model with the joints ``names`` of the result, or None."""
    if robot is None:
        return None
    robot = as_model(robot)
    theirs = tuple(getattr(robot, "joint_names", ()))
    if robot.n_dof != len(names) or (theirs and theirs != tuple(names)):
        raise ValueError(
            f"robot: its joints {list(theirs) or robot.n_dof} are not the joints of the {what} {list(names)}"
        )
    return robot


def _limits(robot, attribute: str, n: int) -> np.ndarray:
    """The robot's ``attribute`` (``effort_limit``, ``velocity_limit``) where finite and positive,
    NaN elsewhere and for no robot."""
    values = getattr(robot, attribute, None) if robot is not None else None
    if values is None:
        return np.full(n, np.nan)
    values = np.asarray(values, dtype=float).reshape(n)
    return np.where(np.isfinite(values) & (values > 0), values, np.nan)


def _units(robot, n: int) -> list[tuple[str, str, str]]:
    """``(position, rate, torque)`` units of each joint; both kinds' for no robot."""
    if robot is None:
        return [("rad or m", "rad/s or m/s", "N m or N")] * n
    return [("m", "m/s", "N") if u == "m" else ("rad", "rad/s", "N m") for u in joint_units(robot)]


def _grid(rows: int, columns: Sequence[str]) -> tuple[Figure, np.ndarray]:
    """A figure of ``rows`` x ``len(columns)`` panels sharing the time axis, column titles on top."""
    fig = style.new_figure(_WIDTH, _ROW_HEIGHT * rows + _EXTRA_HEIGHT)
    axes = fig.subplots(rows, len(columns), sharex=True, squeeze=False)
    for ax, column in zip(axes[0], columns, strict=True):
        ax.set_title(column)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    return fig, axes


def _limit_lines(ax, limit: float, label: str) -> None:
    """``+-limit`` as dashed lines (none for NaN, no limit)."""
    if np.isfinite(limit):
        ax.axhline(limit, label=label, **LIMIT_STYLE)
        ax.axhline(-limit, **LIMIT_STYLE)


def _finish(
    fig: Figure, axes: np.ndarray, heading: str, shown: list[int], n: int, path: Path | None
) -> Figure:
    """Title (with the joints left out, if any), one legend below the panels, the PNG."""
    if len(shown) < n:
        heading += f" (joints {', '.join(str(i) for i in shown)} of {n}; joints= picks others)"
    style.title(fig, heading)
    legend: dict = {}
    for ax in axes.ravel():
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            legend.setdefault(label, handle)
    if legend:
        fig.legend(list(legend.values()), list(legend), loc="outside lower center", ncols=min(len(legend), 4))
    if path is not None:
        try:
            style.write_png(fig, path)
        except OSError as exc:
            raise ValueError(f"path {os.fspath(path)!r}: cannot write it: {exc.strerror or exc}") from None
    return fig


@style.styled
def simulation_figure(result, robot=None, *, joints=None, path=None) -> Figure:
    """The joints against their reference, the tracking errors and the torques of a simulation.

    One row per joint: ``q`` with the reference ``q_ref`` (thin, dashed, black), the error
    ``q - q_ref``, and ``tau`` with ``+-effort_limit`` dashed where the robot's limit is finite;
    the run in its controller's colour.

    Parameters
    ----------
    result : SimulationResult
        The run.
    robot : Robot or MobileManipulator, optional
        The robot simulated, with the same joints: its effort limits and its joints' units.
    joints : str, int or sequence of str and int, optional
        The joints to show, by name or index (:func:`select_joints`).
    path : str or os.PathLike, optional
        A PNG to write (replaced whole, :func:`~casadi_manip.report.style.write_png`).

    Returns
    -------
    matplotlib.figure.Figure
        The figure, ``3 * len(joints)`` panels.

    Raises
    ------
    ValueError
        ``robot``, ``joints`` or ``path`` is bad (checked before anything is drawn), or the PNG
        cannot be written.
    """
    result = as_instance(result, SimulationResult, "result")
    names = result.joint_names
    robot = _robot(robot, names, "result")
    shown = select_joints(names, joints)
    out = check_png_path(path)
    units = _units(robot, len(names))
    effort = _limits(robot, "effort_limit", len(names))
    run = {"color": OKABE_ITO[0], **style.line_style(result.controller)}
    label = plain(style.words(result.controller)) if result.controller else "simulation"
    fig, axes = _grid(len(shown), ("joint position", "tracking error q − q_d", "torque"))
    for row, i in zip(axes, shown, strict=True):
        name, (unit, _, force) = plain(names[i]), units[i]
        row[0].plot(result.t, result.q[:, i], label=label, **run)
        row[0].plot(result.t, result.q_ref[:, i], label=DESIRED, **style.line_style(DESIRED))
        row[1].plot(result.t, result.joint_error[:, i], label=label, **run)
        row[2].plot(result.t, result.tau[:, i], label=label, **run)
        _limit_lines(row[2], effort[i], "effort limit")
        row[0].set_ylabel(f"{name} [{unit}]")
        row[1].set_ylabel(f"{name} [{unit}]")
        row[2].set_ylabel(f"{name} [{force}]")
    heading = f"{label}, {plain(result.model)}" if result.model else label
    return _finish(fig, axes, heading, shown, len(names), out)


@style.styled
def move_figure(result, robot=None, *, joints=None, path=None) -> Figure:
    """The joints, joint rates and torques of a point-to-point move.

    One row per joint: ``q`` with its goal (a cross at the end), ``qd`` with ``+-velocity_limit``
    dashed where the robot's limit is finite, and ``tau`` (constant on each interval) with the
    torque limits of the move ``+-torque_limit`` dashed.

    Parameters
    ----------
    result : PointToPointResult
        The move.
    robot : Robot or MobileManipulator, optional
        The robot, with the same joints: its velocity limits and its joints' units.
    joints : str, int or sequence of str and int, optional
        The joints to show, by name or index (:func:`select_joints`).
    path : str or os.PathLike, optional
        A PNG to write (replaced whole, :func:`~casadi_manip.report.style.write_png`).

    Returns
    -------
    matplotlib.figure.Figure
        The figure, ``3 * len(joints)`` panels.

    Raises
    ------
    ValueError
        ``robot``, ``joints`` or ``path`` is bad (checked before anything is drawn), or the PNG
        cannot be written.
    """
    result = as_instance(result, PointToPointResult, "result")
    n = result.q.shape[1]
    names = tuple(result.joint_names) or tuple(f"q{i}" for i in range(n))
    robot = _robot(robot, names, "move")
    shown = select_joints(names, joints)
    out = check_png_path(path)
    units = _units(robot, n)
    velocity = _limits(robot, "velocity_limit", n)
    torque = np.asarray(result.torque_limit, dtype=float)
    torque = torque if torque.shape == (n,) else np.full(n, np.nan)
    move = {"color": OKABE_ITO[0]}
    label = plain(style.words(result.objective))
    fig, axes = _grid(len(shown), ("joint position", "joint rate", "torque"))
    for row, i in zip(axes, shown, strict=True):
        name, (unit, rate, force) = plain(names[i]), units[i]
        row[0].plot(result.t, result.q[:, i], label=label, **move)
        if result.q_goal.size == n:
            row[0].plot(
                result.t[-1], result.q_goal[i], marker="x", linestyle="none", label="goal", color="black"
            )
        row[1].plot(result.t, result.qd[:, i], label=label, **move)
        _limit_lines(row[1], velocity[i], "limit")
        row[2].step(
            result.t, np.append(result.tau[:, i], result.tau[-1, i]), where="post", label=label, **move
        )
        _limit_lines(row[2], torque[i], "limit")
        row[0].set_ylabel(f"{name} [{unit}]")
        row[1].set_ylabel(f"{name} [{rate}]")
        row[2].set_ylabel(f"{name} [{force}]")
    heading = (
        f"{label}: T = {result.T:.4g} s, max |tau| = {result.max_abs_torque:.3g}, {plain(result.status)}"
    )
    return _finish(fig, axes, heading, shown, n, out)
