"""What a recording is and how it becomes uniform segments for the filter.

A real robot's log is sampled at times that jitter (a nominal 1 kHz with steps from 0.7
to 8.8 ms), pauses now and then, holds two runs in one file, records only some of the
URDF's joints, and is sometimes simply wrong (angles in degrees, a joint that never
moves, two torque columns swapped).  This module is the one place that turns such a
log into what the Savitzky-Golay filter needs, uniformly spaced samples:

* **Time** (:func:`uniform_segments`) must increase strictly: a time that goes back or
  repeats is refused, naming the row (two samples at one time cannot both be right, and
  dropping one would hide the logger's fault).
* **Gaps.**  A step longer than ``max_gap`` (default :data:`GAP_FACTOR` = 10 times the
  median step: the user's 1 kHz log with 8.8 ms outliers stays one segment, a pause of
  tens of milliseconds does not) splits the recording into segments.  Nothing is
  interpolated across a gap: each segment is resampled, filtered and differentiated on
  its own, and the regression stacks the segments' samples.  A segment shorter than the
  filter window is dropped with a :class:`RecordingWarning` saying how many samples it
  had and why (:meth:`UniformSegments.kept`).
* **Jitter.**  The steps inside the segments are measured (:class:`Jitter`: smallest,
  median, largest, standard deviation).  When they are all equal (to
  :data:`UNIFORM_RTOL` = 1e-6 relative) the samples are used as they are.  Otherwise the
  positions (and measured rates) of each segment are resampled onto a uniform grid of
  step ``dt`` (default the median step) from the segment's first sample, by a
  not-a-knot **cubic spline** (:class:`scipy.interpolate.CubicSpline`): twice
  continuously differentiable, as the filter's second derivative needs, with an error of
  order ``h^4 |q''''| / 384`` for a step ``h`` (a linear interpolation errs by ``h^2
  |q''| / 8`` and has a kink at every sample).  The filter runs on that grid, and its
  outputs (smooth, band-limited by the filter) are brought back to the recorded sample
  times by a cubic spline (:meth:`Segment.kinematics`).  The **torques are never
  interpolated**: they are used at their own times as measured, so that their noise stays
  white and the covariance of the least squares holds (interpolating them linearly would
  average neighbouring samples: on the double pendulum with 0.7-8.8 ms steps the noise
  was then estimated 20% low and the chi-square of the estimate averaged 8.4 for 6
  parameters, against 5.6 with the torques as measured and 5.4 on a uniform recording).
* **Plausibility** (warnings, the work goes on): angles that look like degrees, a joint
  that never moves (:func:`check_positions`), torque columns that look swapped or
  negated (:func:`check_torques`).
* **Subsets of joints** (:func:`match_joints`): a recording may name only some of the
  URDF's joints when the others are locked (``lock=`` of ``Robot.from_urdf``, ``--lock``
  of the command line); a joint neither recorded nor locked is refused, and so are the
  columns of a locked joint unless they hold its locked value (:func:`check_locked`).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike

from ..._budget import check_memory
from ..._checks import as_instance, as_positive, as_real_array, as_vector
from ._model import identification_model
from .filter import SavitzkyGolay

__all__ = [
    "GAP_FACTOR",
    "STILL_RANGE",
    "UNIFORM_RTOL",
    "Jitter",
    "RecordingWarning",
    "Segment",
    "UniformSegments",
    "check_locked",
    "check_positions",
    "check_torques",
    "match_joints",
    "uniform_segments",
]

#: A step longer than this many median steps is a gap (default of ``max_gap``).
GAP_FACTOR = 10.0
#: Steps equal to this relative tolerance are uniform: the samples are used as they are.
UNIFORM_RTOL = 1e-6
#: A joint whose positions span less than this [rad or m] never moves.
STILL_RANGE = 1e-3
#: A revolute joint without limits whose positions span more than this [rad] (two turns)
#: while they would span at most one turn read as degrees looks recorded in degrees.
_DEGREES_SPAN = 4 * math.pi
#: How far [fraction of the range] positions must leave a joint's limits to be suspicious.
_LIMIT_SLACK = 0.05
#: A torque column is suspicious when its correlation with another joint's predicted torque is
#: at least this, and exceeds that with its own by this margin.
_SWAP_CORRELATION, _SWAP_MARGIN = 0.5, 0.25
#: At most this many samples (evenly spread) for the torque check: correlations need no more.
_CHECK_SAMPLES = 2000


class RecordingWarning(UserWarning):
    """A recording that looks wrong, or a part of it that is not used (a segment too short
    for the filter): the work goes on."""


def _warn(message: str) -> str:
    warnings.warn(message, RecordingWarning, stacklevel=3)
    return message


def _duration(seconds: float) -> str:
    """``seconds`` readable: ``4.75 ms`` below a second, ``8.2 s`` above."""
    return f"{seconds * 1e3:.3g} ms" if abs(seconds) < 1 else f"{seconds:.4g} s"


# ============================================================================ time
def _times(t: ArrayLike) -> np.ndarray:
    """``t`` as a finite, strictly increasing vector of at least 3 sample times, else
    ``ValueError`` naming the sample (and its data row, counting from 1) at fault."""
    t = as_real_array(t, "t", "a vector of sample times")
    shown = t.tolist() if t.ndim == 1 else []  # Python floats: repr 0.1358, not np.float64(0.1358)
    if t.ndim != 1 or t.size < 3:
        raise ValueError(f"t must be a vector of at least 3 sample times, got shape {t.shape}")
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise ValueError(f"t must be finite: sample {bad[0]} (data row {bad[0] + 1}) is {t[bad[0]]}")
    with np.errstate(over="ignore"):
        steps = np.diff(t)
    if not np.all(np.isfinite(steps)):
        raise ValueError(f"t must have finite steps, got t[0] = {shown[0]!r} and t[-1] = {shown[-1]!r}")
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0]) + 1
        what = (
            f"data row {k + 1} repeats the time of row {k}; a log holds one sample per time: drop one"
            if steps[k - 1] == 0
            else f"data row {k + 1} goes back in time"
        )
        raise ValueError(
            f"time must increase strictly: t[{k}] = {shown[k]!r} follows t[{k - 1}] = {shown[k - 1]!r} ({what})"
        )
    return t


@dataclasses.dataclass(frozen=True)
class Jitter:
    """The sampling steps of a recording inside its segments (the gaps left out) [s].

    Attributes
    ----------
    n_steps : int
    min_step, median_step, max_step : float
    std : float
        Standard deviation of the steps.
    """

    n_steps: int
    min_step: float
    median_step: float
    max_step: float
    std: float

    @property
    def spread(self) -> float:
        """``std / median_step``: 0 for uniform sampling."""
        return self.std / self.median_step

    @property
    def uniform(self) -> bool:
        """Whether every step equals their mean to :data:`UNIFORM_RTOL` (relative)."""
        mean = 0.5 * (self.min_step + self.max_step)
        return self.max_step - self.min_step <= 2 * UNIFORM_RTOL * mean

    def describe(self) -> str:
        if self.uniform:
            return f"uniform steps of {_duration(self.median_step)} (equal to {UNIFORM_RTOL:g})"
        return (
            f"steps min {_duration(self.min_step)}, median {_duration(self.median_step)}, max "
            f"{_duration(self.max_step)} (std {_duration(self.std)}, {100 * self.spread:.3g}% of the median)"
        )


# ======================================================================== segments
def _spline(x: np.ndarray, y: np.ndarray, at: np.ndarray) -> np.ndarray:
    """The not-a-knot cubic spline through ``(x, y)`` (along the first axis) at ``at``; a
    single point is constant."""
    if x.size == 1:
        return np.repeat(y, at.size, axis=0)
    from scipy.interpolate import CubicSpline  # here: scipy.interpolate takes ~0.5 s to import

    return CubicSpline(x, y, axis=0)(at)


@dataclasses.dataclass(frozen=True)
class Segment:
    """A stretch of a recording without a gap.

    Attributes
    ----------
    t : ndarray, shape (N,)
        The recorded sample times [s].
    q, tau : ndarray, shape (N, n_dof)
        The recorded positions and torques.
    qd : ndarray, shape (N, n_dof), or None
        The recorded rates, when measured.
    first : int
        Index of the segment's first sample in the recording.
    grid : ndarray, shape (M,), or None
        The uniform times the positions are resampled at; ``None`` when ``t`` is uniform
        already (the samples are then used as they are).
    q_grid : ndarray, shape (M, n_dof)
        What the filter sees: ``q`` on the grid (cubic spline), or ``q`` itself without a grid.
    qd_grid : ndarray, shape (M, n_dof), or None
        The same of ``qd`` (``None`` when not measured).
    """

    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    qd: np.ndarray | None
    first: int
    grid: np.ndarray | None
    q_grid: np.ndarray
    qd_grid: np.ndarray | None

    @property
    def n_samples(self) -> int:
        """Recorded samples."""
        return int(self.t.size)

    @property
    def n_grid(self) -> int:
        """Samples the filter sees: on the grid, or the recorded ones."""
        return self.n_samples if self.grid is None else int(self.grid.size)

    @property
    def duration(self) -> float:
        """From the first sample to the last [s]."""
        return float(self.t[-1] - self.t[0])

    def kept(self, half: int) -> np.ndarray:
        """Which recorded samples lie within the filter's reach (boolean mask): all but the
        ``half`` at each end of the grid.

        Parameters
        ----------
        half : int
            Samples (of the grid) the filter drops at each end.
        """
        if self.grid is None:
            mask = np.zeros(self.n_samples, dtype=bool)
            mask[half : self.n_samples - half] = True
            return mask
        if self.grid.size <= 2 * half:
            return np.zeros(self.n_samples, dtype=bool)
        lo, hi = self.grid[half], self.grid[self.grid.size - 1 - half]
        eps = 1e-9 * (self.grid[1] - self.grid[0] if self.grid.size > 1 else 1.0)
        return (self.t >= lo - eps) & (self.t <= hi + eps)

    def kinematics(
        self, filt: SavitzkyGolay
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(t, q, qd, qdd, tau)`` at the recorded samples the filter reaches
        (:meth:`kept`): ``q`` smoothed, ``qd`` its first derivative (or the measured ``qd``
        smoothed), ``qdd`` its second (or the first of ``qd``), computed on the grid and
        brought back to the recorded times by a cubic spline; ``tau`` as recorded.

        Parameters
        ----------
        filt : SavitzkyGolay
            The filter, at the step of the grid.
        """
        as_instance(filt, SavitzkyGolay, "filt")
        q, qd = self.q_grid, self.qd_grid
        outputs = [filt(q), filt(q, 1) if qd is None else filt(qd), filt(q, 2) if qd is None else filt(qd, 1)]
        mask = self.kept(filt.half)
        if self.grid is not None:
            g = self.grid[filt.half : self.grid.size - filt.half]
            outputs = [_spline(g, x, self.t[mask]) for x in outputs]
        return self.t[mask], outputs[0], outputs[1], outputs[2], self.tau[mask]


@dataclasses.dataclass(frozen=True)
class UniformSegments:
    """A recording split at its gaps, each segment uniform for the filter
    (:func:`uniform_segments`).

    Attributes
    ----------
    segments : tuple of Segment
        The segments used, in time order.
    dt : float
        The step of the filter [s]: of the grid, or of the uniform recording.
    resampled : bool
        Whether the positions were resampled onto a grid (False: the recording is uniform).
    jitter : Jitter
        The steps inside the segments.
    max_gap : float
        Steps longer than this [s] split the recording.
    gaps : tuple of (float, float)
        The time before and after each gap [s].
    n_samples : int
        Samples of the whole recording.
    dropped : tuple of Segment
        Segments too short for the filter (:meth:`kept`), not used.
    """

    segments: tuple[Segment, ...]
    dt: float
    resampled: bool
    jitter: Jitter
    max_gap: float
    gaps: tuple[tuple[float, float], ...]
    n_samples: int
    dropped: tuple[Segment, ...] = ()

    def n_kept(self, half: int) -> int:
        """Recorded samples within the filter's reach, over the segments.

        Parameters
        ----------
        half : int
            Samples (of the grid) the filter drops at each end of each segment.
        """
        return int(sum(np.count_nonzero(s.kept(half)) for s in self.segments))

    def kept(self, window: int, given: bool = True) -> UniformSegments:
        """Without the segments that have fewer samples (on the grid) than the filter
        ``window``: a :class:`RecordingWarning` says which and how many samples each had;
        ``ValueError`` when none is left.

        Parameters
        ----------
        window : int
            The filter window [samples].
        given : bool
            Whether the window was given (for the message), or the default.
        """
        short = [s for s in self.segments if s.n_grid < window]
        what = "" if given else f", the default for 0.1 s at the step {self.dt:.6g} s"
        grid = f" on the uniform grid of {self.dt:.6g} s" if self.resampled else ""
        if len(short) == len(self.segments):
            if len(short) == 1:
                of = f"the recording ({short[0].n_grid} samples{grid})"
            else:
                of = f"every segment of the recording (the longest has {max(s.n_grid for s in short)} samples{grid})"
            raise ValueError(
                f"the filter window ({window} samples{what}) is longer than {of}: pass a shorter window"
            )
        if short:
            listed = ", ".join(
                f"{s.n_grid} samples at t = {s.t[0]:.6g} .. {s.t[-1]:.6g} s" for s in short[:5]
            )
            more = f" and {len(short) - 5} more" if len(short) > 5 else ""
            _warn(
                f"{len(short)} segment(s) of the recording dropped: shorter than the filter window "
                f"({window} samples{what}), they cannot be filtered ({listed}{more}); the gaps that cut them "
                f"are steps longer than max_gap = {self.max_gap:.6g} s"
            )
        kept = tuple(s for s in self.segments if s.n_grid >= window)
        return dataclasses.replace(self, segments=kept, dropped=self.dropped + tuple(short))

    def describe(self) -> list[str]:
        """Lines that say how the recording was sampled and split, for a report."""
        durations = ", ".join(_duration(s.duration) for s in self.segments[:10])
        more = ", ..." if len(self.segments) > 10 else ""
        how = (
            f"resampled to a uniform grid of {_duration(self.dt)} for the filter (positions by cubic "
            "spline; the filter's outputs brought back to the recorded times; torques as recorded)"
            if self.resampled
            else "used as recorded"
        )
        lines = [f"sampling: {self.n_samples} samples, {self.jitter.describe()}: {how}"]
        gaps = "no gap" if not self.gaps else f"{len(self.gaps)} gap(s)"
        lines.append(
            f"segments: {len(self.segments)} ({durations}{more}); {gaps} (steps longer than "
            f"{_duration(self.max_gap)} split the recording, never interpolated across)"
        )
        if self.gaps:
            shown = ", ".join(f"{_duration(b - a)} at t = {a:.6g} s" for a, b in self.gaps[:5])
            lines.append(f"gaps: {shown}{', ...' if len(self.gaps) > 5 else ''}")
        if self.dropped:
            lines.append(
                f"dropped: {len(self.dropped)} segment(s) shorter than the filter window "
                f"({sum(s.n_samples for s in self.dropped)} samples)"
            )
        return lines


def _columns(value, name: str, n_rows: int | None = None, n_cols: int | None = None) -> np.ndarray:
    """``value`` as a finite ``(n_rows, n_cols)`` array (a vector is one column; ``None``:
    any number)."""
    arr = as_real_array(value, name, "a real numeric array with one row per sample")
    if arr.ndim == 1:
        arr = arr[:, None]
    if (
        arr.ndim != 2
        or arr.shape[0] == 0
        or (n_rows is not None and arr.shape[0] != n_rows)
        or (n_cols is not None and arr.shape[1] != n_cols)
    ):
        shape = f"({'N' if n_rows is None else n_rows}, {'n' if n_cols is None else n_cols})"
        raise ValueError(f"{name} must have shape {shape} (one row per sample), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        i, j = np.argwhere(~np.isfinite(arr))[0]
        raise ValueError(f"{name} must be finite: sample {i}, column {j} is {arr[i, j]}")
    return arr


def uniform_segments(
    t: ArrayLike,
    q: ArrayLike,
    tau: ArrayLike,
    qd: ArrayLike | None = None,
    *,
    dt: float | None = None,
    max_gap: float | None = None,
) -> UniformSegments:
    """Split a recording at its gaps and make each segment uniform for the filter.

    A step longer than ``max_gap`` is a gap; the segments between the gaps are resampled
    (positions and rates by a not-a-knot cubic spline onto a grid of step ``dt`` from the
    segment's first sample) unless every step inside them is the same (to
    :data:`UNIFORM_RTOL`, and ``dt`` is not given otherwise).  Nothing is interpolated
    across a gap, and the torques never (see the module docstring).

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times [s], strictly increasing.
    q, tau : array_like, shape (N, n)
        Positions and torques, one row per sample.
    qd : array_like, shape (N, n), optional
        Measured rates.
    dt : float, optional
        The grid step [s]; default the median step.
    max_gap : float, optional
        Steps longer than this [s] split the recording; default :data:`GAP_FACTOR` times the
        median step.  At least ``dt``.

    Returns
    -------
    UniformSegments

    Raises
    ------
    ValueError
        Before any work: ``t`` not finite or not strictly increasing (naming the row),
        ``q``, ``tau`` or ``qd`` not finite or of another shape, ``dt`` or ``max_gap`` not
        positive and finite, ``max_gap`` shorter than the grid step, every step a gap, or a
        grid that would not fit in memory.
    """
    t = _times(t)
    q = _columns(q, "q", t.size)
    tau = _columns(tau, "tau", t.size, q.shape[1])
    qd = None if qd is None else _columns(qd, "qd", t.size, q.shape[1])
    steps = np.diff(t)
    median = float(np.median(steps))
    given = dt is not None
    dt = median if dt is None else as_positive(dt, "dt")
    max_gap = GAP_FACTOR * median if max_gap is None else as_positive(max_gap, "max_gap")
    if max_gap < dt:
        raise ValueError(
            f"max_gap ({max_gap:.6g} s) must be at least the grid step dt ({dt:.6g} s"
            f"{'' if given else ', the median step'}): a step no longer than the grid's is never a gap"
        )
    gap = steps > max_gap
    inner = steps[~gap]
    if inner.size == 0:
        raise ValueError(
            f"every step of the recording is longer than max_gap = {max_gap:.6g} s: no two samples form a segment"
        )
    jitter = Jitter(
        int(inner.size), float(inner.min()), float(np.median(inner)), float(inner.max()), float(np.std(inner))
    )
    mean = float(np.mean(inner))
    uniform = jitter.uniform and (not given or abs(dt - mean) <= UNIFORM_RTOL * mean)
    cuts = np.flatnonzero(gap) + 1
    bounds = list(zip([0, *cuts.tolist()], [*cuts.tolist(), t.size], strict=True))
    gaps = tuple((float(t[k - 1]), float(t[k])) for k in cuts)
    if not uniform:
        with np.errstate(over="ignore"):
            spans = np.array([(t[b - 1] - t[a]) / dt for a, b in bounds])
        total = float(np.sum(np.floor(spans * (1 + 1e-12)) + 1))
        columns = q.shape[1] * (1 if qd is None else 2)
        # the spline's coefficients (4 per recorded sample), the grid's samples and the filter's outputs
        need = 8.0 * columns * (5 * t.size + 6 * total) if total < 1e15 else math.inf
        check_memory(
            need, f"dt={dt:g} s (a grid of {total:.3g} samples over the recording)", hint="pass a larger dt"
        )
    segments = []
    for a, b in bounds:
        ts, qs, qds = t[a:b], q[a:b], None if qd is None else qd[a:b]
        if uniform:
            segments.append(Segment(ts, qs, tau[a:b], qds, a, None, qs, qds))
            continue
        grid = ts[0] + np.arange(math.floor((ts[-1] - ts[0]) / dt * (1 + 1e-12)) + 1) * dt
        q_grid, qd_grid = _spline(ts, qs, grid), None if qds is None else _spline(ts, qds, grid)
        segments.append(Segment(ts, qs, tau[a:b], qds, a, grid, q_grid, qd_grid))
    step = mean if uniform else float(dt)
    return UniformSegments(tuple(segments), step, not uniform, jitter, max_gap, gaps, int(t.size))


# ==================================================================== plausibility
def check_positions(robot, q: ArrayLike) -> tuple[str, ...]:
    """Warn (:class:`RecordingWarning`) about positions that look wrong; return the messages.

    * **Degrees**: a revolute joint whose positions span more than two turns while, read
      as degrees, they would span at most one; or a revolute joint with limits whose
      positions leave them (by more than 5% of the range) while, read as degrees, they lie
      within them (not of a wheeled base's wheels, which roll any number of turns).
    * **Still**: a joint whose positions span less than :data:`STILL_RANGE` never moves,
      and the parameters only its motion reveals are not identifiable.

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (N, n_dof)
        The recorded positions.
    """
    robot = identification_model(robot)
    q = _columns(q, "q", n_cols=robot.n_dof)
    lo, hi = q.min(axis=0), q.max(axis=0)
    span = hi - lo
    out = []
    still = [i for i in range(robot.n_dof) if span[i] < STILL_RANGE]
    if still:
        names = ", ".join(f"{robot.joint_names[i]!r} ({span[i]:.3g})" for i in still)
        locks = " ".join(f"--lock {robot.joint_names[i]}={np.mean(q[:, i]):.6g}" for i in still)
        advice = (
            "no joint moves: nothing can be identified from this recording"
            if len(still) == robot.n_dof
            else f"lock them at their values ({locks}; lock= of Robot.from_urdf) to identify the others"
        )
        out.append(
            _warn(
                f"joint(s) {names} never move: their positions span less than {STILL_RANGE:g} rad or m, so "
                f"the parameters only their motion reveals are not identifiable; {advice}"
            )
        )
    rolling = getattr(robot, "wheel_coordinates", ())  # a wheel rolls any number of turns
    for i, joint in enumerate(robot.coordinate_joints):
        if joint.kind != "revolute" or i in still or i in rolling:
            continue
        lower, upper = robot.lower[i], robot.upper[i]
        limited = bool(np.isfinite(lower) and np.isfinite(upper))
        if limited:
            slack = _LIMIT_SLACK * (upper - lower)
            outside = lo[i] < lower - slack or hi[i] > upper + slack
            fits = np.radians(lo[i]) >= lower - slack and np.radians(hi[i]) <= upper + slack
            suspicious = outside and fits
            why = f"they leave its limits [{lower:.4g}, {upper:.4g}] rad, and would lie within them read as degrees"
        else:
            suspicious = span[i] > _DEGREES_SPAN and np.radians(span[i]) <= 2 * math.pi
            why = f"they span {span[i] / (2 * math.pi):.3g} turns, at most one read as degrees"
        if suspicious:
            out.append(
                _warn(
                    f"joint {joint.name!r}: the positions look like degrees (from {lo[i]:.4g} to {hi[i]:.4g}: "
                    f"{why}); the recording must give angles in radians"
                )
            )
    return tuple(out)


def _unit_columns(x: np.ndarray) -> np.ndarray:
    """The columns of ``x`` centred and of unit norm (scaled first, so that no magnitude
    overflows); a column that does not vary (by 1e-9 of its magnitude) is zero."""
    peak = np.abs(x).max(axis=0)
    x = x / np.where(peak > 0, peak, 1.0)
    x = x - x.mean(axis=0)
    norm = np.linalg.norm(x, axis=0)
    live = norm > 1e-9 * math.sqrt(x.shape[0])
    return np.where(live, x / np.where(live, norm, 1.0), 0.0)


def check_torques(
    robot, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, tau: ArrayLike, p: ArrayLike
) -> tuple[str, ...]:
    """Warn (:class:`RecordingWarning`) about torque columns that look swapped or negated;
    return the messages.

    The torques the parameters ``p`` predict (the prior: no fit is made, since a fit to
    swapped columns is itself corrupted) are correlated with the measured ones, column by
    column, on at most 2000 samples.  Correlation does not depend on scale, so a prior off
    by tens of percent serves.  Joint ``i``'s column is suspicious when it correlates with
    joint ``j``'s prediction at least 0.5, and by 0.25 more than with its own; it looks
    negated when its correlation with its own prediction is -0.5 or less.  Joints whose
    torques are alike (the parallel joints of a planar arm, with correlations of 0.98 to
    0.999 among all) cannot be told apart, and are not flagged.

    Parameters
    ----------
    robot : Robot
    q, qd, qdd, tau : array_like, shape (N, n_dof)
        Filtered states and the measured torques, one row per sample.
    p : array_like, shape (n_params,)
        The parameters whose prediction is the reference.
    """
    robot = identification_model(robot)
    q = _columns(q, "q", n_cols=robot.n_dof)
    qd, qdd, tau = (_columns(x, n, *q.shape) for x, n in ((qd, "qd"), (qdd, "qdd"), (tau, "tau")))
    p = as_vector(p, robot.n_params, "p")
    pick = np.unique(np.linspace(0, q.shape[0] - 1, min(q.shape[0], _CHECK_SAMPLES)).round().astype(int))
    N = pick.size
    f = robot.functions["inverse_dynamics"].map(N)
    pred = np.array(
        f(q[pick].T, qd[pick].T, qdd[pick].T, np.zeros((robot.n_wrench, N)), np.tile(p[:, None], (1, N)))
    ).T
    if not np.all(np.isfinite(pred)):
        return ()
    corr = _unit_columns(tau[pick]).T @ _unit_columns(pred)
    names = robot.joint_names
    out = []
    for i in range(robot.n_dof):
        own = corr[i, i]
        j = int(np.argmax(np.where(np.arange(robot.n_dof) == i, -np.inf, corr[i])))
        if robot.n_dof > 1 and corr[i, j] >= _SWAP_CORRELATION and corr[i, j] >= own + _SWAP_MARGIN:
            out.append(
                _warn(
                    f"the torque column of joint {names[i]!r} correlates with the torque predicted for joint "
                    f"{names[j]!r} ({corr[i, j]:.3f}) far better than with its own ({own:.3f}): are the torque "
                    "columns swapped?"
                )
            )
        elif own <= -_SWAP_CORRELATION:
            out.append(
                _warn(
                    f"the torque column of joint {names[i]!r} correlates negatively ({own:.3f}) with the torque "
                    "predicted for it: is its sign flipped?"
                )
            )
    return tuple(out)


# ========================================================================== joints
def match_joints(
    recorded: Sequence[str],
    joints: Sequence[str],
    locked: Mapping[str, float] | None = None,
    source: str = "the recording",
) -> tuple[str, ...]:
    """Check that a recording of the joints ``recorded`` fits a robot with the joints
    ``joints`` and the locked joints ``locked``; return the recorded joints that are locked
    (their positions to check with :func:`check_locked`).

    Parameters
    ----------
    recorded : sequence of str
        The joints the recording has positions of.
    joints : sequence of str
        The robot's (unlocked) joints.
    locked : mapping of str to float, optional
        The joints locked, with their values.
    source : str
        What the recording is, for the messages.

    Raises
    ------
    ValueError
        A joint of the robot the recording lacks (the message lists them and suggests
        locking them), or a recorded joint that is neither the robot's nor locked.
    """
    recorded, joints, locked = list(recorded), list(joints), dict(locked or {})
    unknown = [j for j in recorded if j not in joints and j not in locked]
    absent = [j for j in joints if j not in recorded]
    if unknown:
        ours = [j for j in recorded if j not in locked]
        if len(ours) != len(joints):
            raise ValueError(
                f"wrong joint count: {source} has the positions of {len(ours)} joints {ours}, the robot has "
                f"{len(joints)} {joints}; {unknown} are not the robot's"
            )
        raise ValueError(f"{source}'s joints {ours} are not the robot's {joints}")
    if absent:
        example = " ".join(f"--lock {j}=VALUE" for j in absent[:3])
        raise ValueError(
            f"{source} has no positions of the robot's joint(s) {absent} (it records {recorded}): a joint that "
            f"is not recorded must be locked at the value it held ({example}; lock= of Robot.from_urdf), or "
            "recorded"
        )
    return tuple(j for j in recorded if j in locked)


def check_locked(name: str, q: ArrayLike, value: float, source: str = "the recording") -> None:
    """Refuse the recorded positions ``q`` of the locked joint ``name`` unless they hold its
    locked ``value`` (within :data:`STILL_RANGE`): a joint that moved, or sat elsewhere,
    cannot be locked.

    Parameters
    ----------
    name : str
        The joint.
    q : array_like, shape (N,)
        Its recorded positions.
    value : float
        The value it is locked at.
    source : str
        What the recording is, for the messages.
    """
    q = np.asarray(q, dtype=float).ravel()
    if q.size and np.abs(q - value).max() > STILL_RANGE:
        raise ValueError(
            f"{source} has the positions of joint {name!r}, locked at {value:g}, but they range from "
            f"{q.min():.6g} to {q.max():.6g}: a locked joint's columns must hold its locked value (within "
            f"{STILL_RANGE:g}); drop the columns, or do not lock the joint"
        )
