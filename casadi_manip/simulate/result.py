"""The result of a closed-loop simulation: every signal on one time grid, with CSV and NPZ export."""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import os
import zipfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .._checks import as_array, as_instance, real_array
from .._output import atomic_file

__all__ = ["SimulationResult"]

#: signal -> (per-joint suffix, or the fixed component labels); the joint signals get one
#: column per joint, named after the joint (``q_<joint>``, ``qd_<joint>``, ...).
_SIGNALS = {
    "q": "q_{}",
    "qd": "qd_{}",
    "qdd": "qdd_{}",
    "tau": "tau_{}",
    "F_hat": ["Fx_hat", "Fy_hat", "Fz_hat", "Mx_hat", "My_hat", "Mz_hat"],
    "wrench": ["Fx", "Fy", "Fz", "Mx", "My", "Mz"],
    "q_ref": "q_ref_{}",
    "qd_ref": "qd_ref_{}",
    "qdd_ref": "qdd_ref_{}",
    "tool_position": ["x", "y", "z"],
    "tool_position_ref": ["x_ref", "y_ref", "z_ref"],
}


@dataclasses.dataclass
class SimulationResult:
    """Signals of one closed-loop run, sampled at the times ``t`` (shape ``(N,)``).

    ``q, qd, qdd, tau, q_ref, qd_ref, qdd_ref`` have shape ``(N, n)`` for ``n`` joints,
    named ``joint_names`` (default ``th0, th1, ...``); ``F_hat``
    (the wrench the controller assumes: the adaptive or observer estimate, the
    impedance law's input, zero for the others) and ``wrench`` (the true wrench
    acting, docs/conventions.md) ``(N, 6)``;
    ``tool_position`` and ``tool_position_ref`` ``(N, 3)`` [m] -- the tool point with
    the wrist joints locked at zero.  For a robot of several tools, named ``tool_names``,
    the wrenches are ``(N, 6 k)`` and the positions ``(N, 3 k)`` for ``k`` tools, stacked
    in that order, and their CSV columns end in ``_<tool>``.

    Every signal is checked when the result is made: ``t`` finite and strictly increasing
    with ``N >= 2`` samples (a run from 0 to ``t_final``), the others finite real arrays of
    the shapes above; ``ValueError`` naming the field otherwise.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    F_hat: np.ndarray
    wrench: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray
    qdd_ref: np.ndarray
    tool_position: np.ndarray
    tool_position_ref: np.ndarray
    controller: str = ""
    model: str = ""
    joint_names: tuple[str, ...] = ()
    tool_names: tuple[str, ...] = ()  # several tools only; empty for one

    def __post_init__(self) -> None:
        self.t = t = real_array(self.t, "t")
        if t.ndim != 1 or t.size < 2:
            raise ValueError(
                f"t must have shape (N,) with N >= 2 samples (a run from 0 to t_final), got shape {t.shape}"
            )
        if np.any(np.diff(t) <= 0):
            raise ValueError("t must be strictly increasing")
        q = real_array(self.q, "q")
        if q.ndim != 2:
            raise ValueError(f"q must have shape (N, n), got shape {q.shape}")
        n = q.shape[1]
        tools = as_instance(self.tool_names, (tuple, list, np.ndarray), "tool_names")
        self.tool_names = tuple(str(name) for name in tools)
        for key, labels in _SIGNALS.items():
            width = n if isinstance(labels, str) else len(self._labels(labels))
            setattr(self, key, as_array(getattr(self, key), (t.size, width), key))
        self.controller = as_instance(self.controller, str, "controller")
        self.model = as_instance(self.model, str, "model")
        names = as_instance(self.joint_names, (tuple, list, np.ndarray), "joint_names")
        self.joint_names = tuple(str(j) for j in names) if len(names) else tuple(f"th{i}" for i in range(n))
        if len(self.joint_names) != n:
            raise ValueError(f"joint_names must have {n} entries, got {len(self.joint_names)}")

    def _labels(self, labels: Sequence[str]) -> list[str]:
        """The column labels of a wrench or position signal: ``labels`` for one tool, each
        suffixed with ``_<tool>`` for each of several tools."""
        if len(self.tool_names) < 2:
            return list(labels)
        return [f"{label}_{tool}" for tool in self.tool_names for label in labels]

    @property
    def joint_error(self) -> np.ndarray:
        """``e(t) = q(t) - q_d(t)``, shape ``(N, n)``."""
        return self.q - self.q_ref

    @property
    def tool_error_mm(self) -> np.ndarray:
        """``|p(t) - p_d(t)|`` of the tool point in mm, shape ``(N,)`` (for several tools, of
        their positions stacked)."""
        return 1000.0 * np.linalg.norm(self.tool_position - self.tool_position_ref, axis=1)

    def columns(self) -> tuple[list[str], np.ndarray]:
        """CSV header and the ``(N, 1 + 7 n + 18 k)`` table of every signal (``n`` joints, ``k`` tools)."""
        names, blocks = ["t"], [self.t[:, None]]
        for key, labels in _SIGNALS.items():
            names += (
                [labels.format(j) for j in self.joint_names]
                if isinstance(labels, str)
                else self._labels(labels)
            )
            blocks.append(getattr(self, key))
        return names, np.hstack(blocks)

    def to_csv(self, path: str | Path) -> None:
        """Write every signal as CSV with a header line (names quoted as RFC 4180 says when
        they hold a comma, a quote or a line break), complete or not at all.

        Parameters
        ----------
        path : str or Path
            The file to write.
        """
        names, table = self.columns()
        with (
            _file_errors(path, "write"),
            atomic_file(path) as tmp,
            open(tmp, "w", newline="", encoding="utf-8") as f,
        ):
            # The header through the csv module: a joint name holding a comma, a quote or a
            # line break is quoted (RFC 4180), so the columns still line up.
            csv.writer(f, lineterminator="\n").writerow(names)
            np.savetxt(f, table, delimiter=",", fmt="%.17g")

    def to_npz(self, path: str | Path) -> None:
        """Write every signal (and the controller and model names) to a ``.npz`` file.

        Parameters
        ----------
        path : str or Path
            The file to write.
        """
        arrays = {k: getattr(self, k) for k in ["t", *_SIGNALS]}
        if self.tool_names:
            arrays["tool_names"] = np.array(self.tool_names)
        with _file_errors(path, "write"):
            np.savez(
                path,
                controller=self.controller,
                model=self.model,
                joint_names=np.array(self.joint_names),
                **arrays,
            )

    @classmethod
    def from_npz(cls, path: str | Path) -> SimulationResult:
        """Read a result written by :meth:`to_npz`; ``ValueError`` naming ``path`` if it cannot
        be read or holds no result.

        Parameters
        ----------
        path : str or Path
            A file written by :meth:`to_npz`.
        """
        with _file_errors(path, "read"):
            data = np.load(path, allow_pickle=False)
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise ValueError(f"path {os.fspath(path)!r} is not a .npz archive of a SimulationResult")
        with data:
            missing = [k for k in ["t", *_SIGNALS, "controller", "model"] if k not in data]
            if missing:
                raise ValueError(
                    f"path {os.fspath(path)!r} holds no SimulationResult: it lacks {', '.join(missing)}"
                )
            kw = {k: data[k] for k in ["t", *_SIGNALS]}
            names = tuple(str(j) for j in data["joint_names"]) if "joint_names" in data else ()
            tools = tuple(str(j) for j in data["tool_names"]) if "tool_names" in data else ()
            return cls(
                **kw,
                controller=str(data["controller"]),
                model=str(data["model"]),
                joint_names=names,
                tool_names=tools,
            )

    def plot(self, robot=None, *, joints=None, path=None):
        """One figure of the run: per joint, ``q`` against the reference ``q_ref``, the tracking
        error ``q - q_ref`` and ``tau`` against the robot's effort limits (dashed, where finite),
        in the report's style (:func:`casadi_manip.report.plots.simulation_figure`).

        Parameters
        ----------
        robot : Robot or MobileManipulator, optional
            The robot simulated (the same joints): its effort limits and joint units; without
            it no limit is drawn.
        joints : str, int or sequence of str and int, optional
            The joints to show, by name or index; default every joint of a robot with up to 7,
            else the first 7 (at most 24 in one figure).
        path : str or os.PathLike, optional
            A PNG to write, replaced whole.

        Returns
        -------
        matplotlib.figure.Figure
            Three panels per joint shown (not registered with ``pyplot``).

        Raises
        ------
        ValueError
            An unknown joint name, an index out of range, a robot with other joints, or a
            ``path`` that cannot be written, before anything is drawn.
        """
        from ..report.plots import simulation_figure  # lazy: matplotlib only when a figure is drawn

        return simulation_figure(self, robot, joints=joints, path=path)


@contextlib.contextmanager
def _file_errors(path, what: str):
    """``path`` must be a string or a path; an ``OSError`` or a damaged file while reading or
    writing it becomes a ``ValueError`` naming it."""
    shown = os.fspath(as_instance(path, (str, os.PathLike), "path"))
    try:
        yield
    except (OSError, EOFError, zipfile.BadZipFile, ValueError) as exc:
        raise ValueError(
            f"path {shown!r}: cannot {what} it: {getattr(exc, 'strerror', None) or exc}"
        ) from None
