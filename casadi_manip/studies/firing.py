"""Firing: recoil as a wrench along the barrel, shot schedules, and targeting accuracy.

The barrel is the z axis of a frame that the robot carries:

* the paper's robot (:class:`~casadi_manip.paper.robot.MobileManipulator`): the tool's
  z axis (DH frame 6) with the wrist locked at zero, the configuration of the 4-joint
  dynamic model; the wrench acts at the wrist centre;
* any other robot (:class:`~casadi_manip.model.robot.Robot`): the z axis of its tool
  frame, ``robot.tool_transform(q)[:3, 2]``, at the tool origin, where the wrench acts.

A shot of impulse ``I`` over ``d`` seconds pushes the tool back along the barrel with
``I/d`` newtons.  In the wrench convention of docs/conventions.md (``F`` is the load the
motors bear, at the wrench point ``p_w``) that is ``F = (I/d) (b, (p_tool - p_w) x b)``,
where ``b`` is the unit barrel axis; the moment vanishes for both kinds of robot,
because the paper's tool lies on the barrel axis through the wrist centre and a
``Robot``'s wrench point is the tool origin.  The recoil direction of each shot is the
barrel axis at the aim: the barrel turns by well under a milliradian during a pulse of
a few milliseconds.
"""

from __future__ import annotations

import dataclasses
import itertools
import weakref
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._checks import as_vector
from ..paper import MobileManipulator
from ..simulate.signals import Signal, piecewise_constant_wrench

if TYPE_CHECKING:
    from ..model.robot import Robot

__all__ = [
    "Band",
    "RecoilDistribution",
    "Shot",
    "aim_errors",
    "barrel",
    "barrel_function",
    "recoil_profile",
    "recoil_wrench",
    "shot_metrics",
    "wrench_point",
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


_BARRELS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # robot -> its barrel_frame Function


def barrel_function(robot: Robot | MobileManipulator) -> ca.Function:
    """``barrel_frame(q) -> T``: the world transform (4x4) of the frame whose origin is the
    tool point and whose z axis is the barrel, as a Function of the ``n_dof`` joint
    coordinates of the dynamic model (called with SX it goes into generated rollouts)."""
    if robot not in _BARRELS:
        q = ca.SX.sym("q", robot.n_dof)
        if isinstance(robot, MobileManipulator):
            T = robot.functions["tool_transform"](ca.vertcat(q, ca.DM.zeros(robot.n_joints - robot.n_dof)))
        else:
            T = robot.functions["tool_transform"](q)
        _BARRELS[robot] = ca.Function("barrel_frame", [q], [T], ["q"], ["T"])
    return _BARRELS[robot]


def barrel(robot: Robot | MobileManipulator, q: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Tool point [m] and unit barrel axis at ``q`` (``n_dof`` joints; for the paper's
    robot the wrist is locked at zero)."""
    T = np.array(barrel_function(robot)(as_vector(q, robot.n_dof, "q")))
    return T[:3, 3], T[:3, 2]


def wrench_point(robot: Robot | MobileManipulator, q: ArrayLike) -> np.ndarray:
    """World position [m] of the point where the wrench acts: the paper's wrist centre, a
    ``Robot``'s tool origin."""
    if isinstance(robot, MobileManipulator):
        return robot.wrist_centre(q)
    return robot.tool_position(q)


def recoil_wrench(robot: Robot | MobileManipulator, q: ArrayLike) -> np.ndarray:
    """The wrench of docs/conventions.md for 1 N of recoil at configuration ``q``, shape ``(6,)``."""
    p_tool, b = barrel(robot, q)
    return np.concatenate([b, np.cross(p_tool - wrench_point(robot, q), b)])


def _check_schedule(shots: list[Shot]) -> list[Shot]:
    shots = sorted(shots, key=lambda s: s.time)
    for a, b in itertools.pairwise(shots):
        if b.time < a.time + a.duration - 1e-12:
            raise ValueError(f"recoil pulses overlap: {a} and {b}")
    return shots


def recoil_profile(robot: Robot | MobileManipulator, q_aim: ArrayLike, shots: list[Shot]) -> Signal:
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


def aim_errors(
    robot: Robot | MobileManipulator, q: ArrayLike, q_aim: ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """Tool position error [mm] and pointing error [mrad] of each row of ``q`` (N, n_dof).

    The pointing error is the angle between the actual and the aimed barrel axes.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if q.ndim != 2 or q.shape[1] != robot.n_dof:
        raise ValueError(f"q must have shape (N, {robot.n_dof}), got {q.shape}")
    p_aim, b_aim = barrel(robot, q_aim)
    T = np.array(barrel_function(robot).map(q.shape[0])(q.T))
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
        for k, (i0, i1) in enumerate(zip(idx, ends, strict=False)):
            ee_at[r, k], pt_at[r, k] = ee[r, i0], pt[r, i0]
            out = np.nonzero(outside[r, i0:i1])[0]
            if out.size == 0:
                settle[r, k] = 0.0
            elif out[-1] == i1 - i0 - 1:
                settle[r, k], censored[r, k] = t[i1 - 1] - t[i0], True
            else:
                settle[r, k] = t[i0 + out[-1] + 1] - t[i0]
    return {"ee_mm": ee_at, "pointing_mrad": pt_at, "settling_s": settle, "censored": censored}
