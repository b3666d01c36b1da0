"""Firing: recoil as a wrench along the barrel, shot schedules, and targeting accuracy.

The barrel is the tool's z axis (DH frame 6) with the wrist locked at zero, the
configuration of the 4-joint dynamic model.  A shot of impulse ``I`` over ``d``
seconds pushes the tool back along the barrel with ``I/d`` newtons.  In the wrench
convention of CONVENTIONS.md (``F`` is the load the motors bear, at the wrist centre)
that is ``F = (I/d) (b, (p_tool - p_wc) x b)``, where ``b`` is the unit barrel axis;
the moment vanishes here because the tool lies on the barrel axis through the wrist
centre.  The recoil direction of each shot is the barrel axis at the aim: the barrel
turns by well under a milliradian during a pulse of a few milliseconds.
"""

from __future__ import annotations

import dataclasses
import itertools
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._checks import as_vector
from ..simulate.signals import Signal, piecewise_constant_wrench

if TYPE_CHECKING:
    from ..model.paper import MobileManipulator

__all__ = [
    "Band",
    "RecoilDistribution",
    "Shot",
    "aim_errors",
    "barrel",
    "recoil_profile",
    "recoil_wrench",
    "shot_metrics",
]


@dataclasses.dataclass(frozen=True)
class Shot:
    """One round: it leaves at ``time`` [s]; its recoil has ``impulse`` [N s] over ``duration`` [s]."""

    time: float
    impulse: float
    duration: float

    def __post_init__(self) -> None:
        for name in ("time", "impulse", "duration"):
            v = getattr(self, name)
            if not np.isfinite(v):
                raise ValueError(f"Shot.{name} must be finite, got {v}")
        if self.time < 0 or self.impulse < 0 or self.duration <= 0:
            raise ValueError(f"a shot needs time >= 0, impulse >= 0 and duration > 0, got {self}")

    @property
    def force(self) -> float:
        """Recoil force during the pulse [N]."""
        return self.impulse / self.duration


def _wrist_locked(robot, q) -> np.ndarray:
    return np.concatenate([as_vector(q, robot.n_dof, "q"), np.zeros(robot.n_joints - robot.n_dof)])


def barrel(robot: MobileManipulator, q: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Tool point [m] and unit barrel axis (tool z axis) at ``q``, wrist locked at zero."""
    T = robot.tool_transform(_wrist_locked(robot, q))
    return T[:3, 3], T[:3, 2]


def recoil_wrench(robot: MobileManipulator, q: ArrayLike) -> np.ndarray:
    """The wrench of CONVENTIONS.md for 1 N of recoil at configuration ``q``, shape ``(6,)``."""
    p_tool, b = barrel(robot, q)
    return np.concatenate([b, np.cross(p_tool - robot.wrist_centre(q), b)])


def _check_schedule(shots: list[Shot]) -> list[Shot]:
    shots = sorted(shots, key=lambda s: s.time)
    for a, b in itertools.pairwise(shots):
        if b.time < a.time + a.duration - 1e-12:
            raise ValueError(f"recoil pulses overlap: {a} and {b}")
    return shots


def recoil_profile(robot: MobileManipulator, q_aim: ArrayLike, shots: list[Shot]) -> Signal:
    """The recoil of ``shots`` as a piecewise-constant wrench (a :class:`Signal`).

    Each pulse pushes along the barrel axis at the aim ``q_aim``; pulses may not overlap.
    """
    shots = _check_schedule(list(shots))
    if not shots:
        raise ValueError("give at least one shot")
    W = recoil_wrench(robot, q_aim)
    times, values = [], []
    for s in shots:
        times += [s.time, s.time + s.duration]
        values += [s.force * W, np.zeros(6)]
    return piecewise_constant_wrench(times, values)


@dataclasses.dataclass(frozen=True)
class RecoilDistribution:
    """Random bursts: ``n_shots`` rounds; the first at ``U(first_shot)`` s, then every
    ``U(interval)`` s; each with impulse ``U(impulse)`` N s over ``U(duration)`` s.

    Times and durations are rounded to the control period ``dt`` when drawn: the fire
    control releases rounds on its clock, and a fixed-step simulation then never
    straddles a pulse edge.
    """

    n_shots: int = 3
    first_shot: tuple[float, float] = (0.20, 0.30)
    interval: tuple[float, float] = (0.12, 0.18)
    impulse: tuple[float, float] = (0.2, 0.6)
    duration: tuple[float, float] = (0.005, 0.015)

    def draw(self, rng: np.random.Generator, dt: float) -> list[Shot]:
        """One burst, quantized to ``dt``."""
        t = rng.uniform(*self.first_shot)
        shots = []
        for _ in range(self.n_shots):
            d = max(dt, dt * round(rng.uniform(*self.duration) / dt))
            shots.append(Shot(dt * round(t / dt), rng.uniform(*self.impulse), d))
            t += rng.uniform(*self.interval)
        return shots


def aim_errors(robot: MobileManipulator, q: ArrayLike, q_aim: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Tool position error [mm] and pointing error [mrad] of each row of ``q`` (N, n_dof).

    The pointing error is the angle between the actual and the aimed barrel axes.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    p_aim, b_aim = barrel(robot, q_aim)
    T = np.array(robot.functions["tool_transform"].map(q.shape[0])(
        np.vstack([q.T, np.zeros((robot.n_joints - robot.n_dof, q.shape[0]))])))
    p, b = T[0:3, 3::4].T, T[0:3, 2::4].T
    ee = 1000 * np.linalg.norm(p - p_aim, axis=1)
    angle = np.arctan2(np.linalg.norm(np.cross(b, b_aim), axis=1), b @ b_aim)
    return ee, 1000 * angle


@dataclasses.dataclass(frozen=True)
class Band:
    """The tolerance band the aim must settle back into after a shot."""

    ee_mm: float = 0.5
    pointing_mrad: float = 1.0


def shot_metrics(t, ee_mm, pointing_mrad, shot_times, band: Band = Band()) -> dict[str, np.ndarray]:
    """Errors at each shot instant and the settling time after it.

    ``t, ee_mm, pointing_mrad`` have shape ``(N,)`` or ``(runs, N)`` (same ``t`` for all),
    ``shot_times`` ``(n_shots,)`` or ``(runs, n_shots)``.  The settling time of a shot is
    the time from the shot until both errors stay inside ``band`` up to the next shot
    (or the end of the run); when they never do, it is the whole window (and counted
    in ``censored``).
    """
    t = np.asarray(t, dtype=float)
    ee = np.atleast_2d(ee_mm)
    pt = np.atleast_2d(pointing_mrad)
    st = np.atleast_2d(shot_times)
    runs, n_shots = st.shape
    ee_at = np.empty((runs, n_shots))
    pt_at = np.empty((runs, n_shots))
    settle = np.empty((runs, n_shots))
    censored = np.zeros((runs, n_shots), dtype=bool)
    outside = (ee > band.ee_mm) | (pt > band.pointing_mrad)
    for r in range(runs):
        idx = np.searchsorted(t, st[r] - 1e-9)
        ends = list(idx[1:]) + [t.size]
        for k, (i0, i1) in enumerate(zip(idx, ends)):
            ee_at[r, k], pt_at[r, k] = ee[r, i0], pt[r, i0]
            out = np.nonzero(outside[r, i0:i1])[0]
            if out.size == 0:
                settle[r, k] = 0.0
            elif out[-1] == i1 - i0 - 1:
                settle[r, k], censored[r, k] = t[i1 - 1] - t[i0], True
            else:
                settle[r, k] = t[i0 + out[-1] + 1] - t[i0]
    return {"ee_mm": ee_at, "pointing_mrad": pt_at, "settling_s": settle, "censored": censored}
