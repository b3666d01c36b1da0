"""The whole identification of a recording: its segments made uniform, the filter, base
parameters, least squares, the physically consistent fit and the held-out prediction
(:func:`identify`); the prediction of another recording by identified parameters
(:func:`filter_recording`, :func:`validate`)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike

from ..._budget import check_memory
from ..._checks import as_float, as_instance, as_int, as_positive, as_vector, check_finite
from ..._progress import bar_for, is_enabled
from ._model import identification_model
from .base import BaseParameters, base_for
from .filter import MAX_FILTER_ORDER, SavitzkyGolay, _default_window
from .least_squares import EXCITATION_RCOND, Estimate, _check_rcond, estimate, torque_rms
from .physical import PhysicalEstimate, _check_prior, is_physical, physically_consistent
from .recording import UniformSegments, _times, check_positions, check_torques, uniform_segments
from .regressor import _regressor_bytes, _samples, _states

__all__ = [
    "FRICTION_DOMINATED",
    "FilteredRecording",
    "Identification",
    "Validation",
    "check_recording",
    "filter_recording",
    "identify",
    "predicted_torques",
    "validate",
]

#: A joint is *friction-dominated* when the RMS of its friction torque (``fv qd + fc tanh(qd /
#: eps)`` of the identified joint model) over the fitting samples is at least this share of the
#: RMS of its measured torque: its rows then tell more about the friction than about the
#: bodies, and an error of the friction model (stiction, a Stribeck dip) shows in them first.
FRICTION_DOMINATED = 0.5


@dataclasses.dataclass(frozen=True)
class Identification:
    """What :func:`identify` found on a recording.

    Attributes
    ----------
    base : BaseParameters
    estimate : Estimate
        Weighted least squares on the fitting part.
    physical : PhysicalEstimate
    p_least_squares : ndarray
        The estimate as a full vector (:meth:`BaseParameters.full_parameters` with the prior).
    least_squares_is_physical : bool
        Whether ``p_least_squares`` has a positive-definite pseudo-inertia at every body.
    p : ndarray
        The parameters to use: ``p_least_squares`` if physical, else ``physical.p``.
    chosen : str
        ``"least squares"`` or ``"physically consistent"``.
    filter : SavitzkyGolay
    n_fit, n_holdout : int
        Recorded samples used for the fit and held out (the last ones in time).
    holdout_rms, holdout_rms_physical : ndarray or None
        RMS torque-prediction error per joint on the held-out samples, of the estimate and of
        the physically consistent parameters (``None`` without held-out samples).
    torque_rms : ndarray
        RMS of the measured torques per joint on the held-out (or fitting) samples, for scale.
    recording : UniformSegments
        How the recording was sampled (its jitter), split at its gaps and made uniform, and
        the segments dropped as too short for the filter.
    warnings : tuple of str
        What looked wrong in the recording (each also issued as a
        :class:`~casadi_manip.analysis.identification.RecordingWarning`).
    min_speed : float
        Samples where a joint moved slower than this [rad/s or m/s] were left out of the fit
        and of the held-out error (0: none).
    n_slow : int
        How many of the filtered samples that left out.
    friction_rms : ndarray or None
        With a joint model that has friction: the RMS per joint of the identified friction
        torque ``fv qd + fc tanh(qd / eps)`` (offsets not counted) over the fitting samples;
        else None.
    fit_torque_rms : ndarray
        The RMS of the measured torques per joint over the fitting samples.
    """

    base: BaseParameters
    estimate: Estimate
    physical: PhysicalEstimate
    p_least_squares: np.ndarray
    least_squares_is_physical: bool
    p: np.ndarray
    chosen: str
    filter: SavitzkyGolay
    n_fit: int
    n_holdout: int
    holdout_rms: np.ndarray | None
    holdout_rms_physical: np.ndarray | None
    torque_rms: np.ndarray
    recording: UniformSegments
    warnings: tuple[str, ...]
    min_speed: float = 0.0
    n_slow: int = 0
    friction_rms: np.ndarray | None = None
    fit_torque_rms: np.ndarray | None = None

    @property
    def friction_dominated(self) -> np.ndarray | None:
        """Per joint, whether its friction torque RMS is at least :data:`FRICTION_DOMINATED`
        of its measured torque RMS (None without friction in the joint model)."""
        if self.friction_rms is None or self.fit_torque_rms is None:
            return None
        return self.friction_rms >= FRICTION_DOMINATED * self.fit_torque_rms


def check_recording(
    robot,
    t: ArrayLike,
    q: ArrayLike,
    tau: ArrayLike,
    qd: ArrayLike | None = None,
    window: int | None = None,
    order: int = 4,
    holdout: float = 0.25,
    base: BaseParameters | None = None,
    dt: float | None = None,
    max_gap: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None, SavitzkyGolay, int, int]:
    """Validate a recording before any work: ``(t, q, tau, qd, filter, n_fit, n_holdout)``.

    ``ValueError`` for NaN or infinite values (naming the sample and joint), masked or
    complex arrays, time that does not increase strictly (naming the row), shapes that do
    not match the robot's joints, a filter ``order`` not in ``[2, MAX_FILTER_ORDER]``, a
    ``window`` (given or the default) longer than every segment of the recording, a bad
    ``dt`` or ``max_gap`` (:func:`uniform_segments`), a recording whose regressor would not
    fit in memory, and too few samples for the filter window and the base parameters.
    Warns (:class:`RecordingWarning`) about positions that look wrong and about segments
    too short for the filter.  ``n_fit`` and ``n_holdout`` count recorded samples over the
    segments; :func:`uniform_segments` gives the segments themselves.  See :func:`identify`
    for the arguments.
    """
    t, q, tau, qd, rec, filt, holdout, _ = _recording(
        robot, t, q, tau, qd, window, order, holdout, dt, max_gap
    )
    n_fit, n_holdout = _split(robot, rec, filt, holdout, base_for(robot, base))
    return t, q, tau, qd, filt, n_fit, n_holdout


def _recording(
    robot, t, q, tau, qd, window, order, holdout, dt, max_gap
) -> tuple[
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray | None,
    UniformSegments,
    SavitzkyGolay,
    float,
    tuple[str, ...],
]:
    """The checks of :func:`check_recording` that do not need the base parameters:
    ``(t, q, tau, qd, segments, filter, holdout, warnings)``."""
    robot = identification_model(robot)
    t = _times(t)
    q = _samples(robot, q, "q", t.size)
    tau = _samples(robot, tau, "tau", t.size)
    qd = None if qd is None else _samples(robot, qd, "qd", t.size)
    try:
        holdout = as_float(holdout, "holdout", low=0.0, high=1.0, high_open=True)
    except ValueError:
        raise ValueError(f"holdout must be a fraction in [0, 1), got {holdout!r}") from None
    order = as_int(order, "order", 2, MAX_FILTER_ORDER)  # the filter differentiates q twice
    given = window is not None
    if given:
        window = as_int(window, "window", 3)
    rec = uniform_segments(t, q, tau, qd, dt=dt, max_gap=max_gap)
    window = window if given else _default_window(rec.dt, order, 0.1)
    found = check_positions(robot, q)
    rec = rec.kept(window, given)  # before the filter is built: a window of 10**9 is "too long"
    filt = SavitzkyGolay(window, order, rec.dt)
    n = rec.n_kept(filt.half)
    check_memory(_regressor_bytes(robot, n), f"the recording ({n} samples of {robot.n_dof} joints)")
    return t, q, tau, qd, rec, filt, holdout, found


def _split(
    robot, rec: UniformSegments, filt: SavitzkyGolay, holdout: float, base: BaseParameters
) -> tuple[int, int]:
    """``(n_fit, n_holdout)``, or ``ValueError`` when too few samples are left to fit ``base``."""
    kept = rec.n_kept(filt.half)
    n_holdout = round(holdout * kept) if kept > 0 else 0
    n_fit = kept - n_holdout
    need = math.ceil(2 * base.rank / robot.n_dof)
    if n_fit < need or (holdout > 0 and n_holdout < 1):
        used = sum(s.n_samples for s in rec.segments)
        where = (
            "an end of the recording"
            if len(rec.segments) == 1
            else f"an end of its {len(rec.segments)} segments"
        )
        raise ValueError(
            f"too few samples: of the {used} samples, {used - kept} lie within {filt.half} steps of {where} "
            f"(half the filter window of {filt.window}) and {n_holdout} are held out, leaving {max(n_fit, 0)} "
            f"to fit {base.rank} base parameters; at least {need} are needed"
        )
    return n_fit, n_holdout


def identify(
    robot,
    t: ArrayLike,
    q: ArrayLike,
    tau: ArrayLike,
    qd: ArrayLike | None = None,
    *,
    window: int | None = None,
    order: int = 4,
    holdout: float = 0.25,
    prior: ArrayLike | None = None,
    base: BaseParameters | None = None,
    rcond: float = EXCITATION_RCOND,
    regularization: float = 1e-3,
    progress=False,
    dt: float | None = None,
    max_gap: float | None = None,
    min_speed: float = 0.0,
) -> Identification:
    """Identify the inertial parameters of ``robot`` from a recording.

    The recording is split at its gaps (steps longer than ``max_gap``) and each segment
    made uniform for the filter (:func:`uniform_segments`: used as it is when its steps
    are equal, else its positions resampled onto a grid of step ``dt`` by a cubic spline).
    In each segment the positions ``q`` (and the rates ``qd``, when measured) are filtered
    and differentiated with a Savitzky-Golay filter (:class:`SavitzkyGolay`; zero phase):
    ``q`` smoothed, ``qd`` = the first derivative of ``q`` (or ``qd`` smoothed) and
    ``qdd`` = the second derivative of ``q`` (or the first of ``qd``), brought back to the
    recorded times when resampled; the ``window // 2`` samples (of the grid) at each end of
    each segment are dropped.  The torques are used as measured, at their own times (so
    that their noise stays white and the covariance holds).  The segments' samples are
    stacked; the last ``holdout`` of them (in time) are held out; on the others the base
    parameters are estimated (:func:`estimate`) and a physically consistent vector fitted
    to them (:func:`physically_consistent`).  Positions and torques that look wrong
    (degrees, a joint that never moves, swapped or negated torque columns:
    :func:`check_positions`, :func:`check_torques`) are warned about
    (:class:`RecordingWarning`) and listed in the result.

    A robot with a joint model (``Robot(..., joint_model=...)``) has its friction, offsets
    and armature in ``p``: the regressor is linear in them, so they are identified jointly
    with the bodies' (an armature whose joint turns a body about a fixed axis, the first
    joint's, is one base parameter with that body's inertia about the axis), bounded
    (``fv``, ``fc``, ``Ia >= 0``) in the physically consistent fit.  Stiction and the
    Stribeck dip at low speed are in no joint model: ``min_speed`` leaves the samples where
    a joint moves slower out of the fit and the held-out error.

    Parameters
    ----------
    robot : Robot
        Its nominal parameters are the prior (``prior`` overrides them).
    t : array_like, shape (N,)
        Sample times [s], strictly increasing (jitter and gaps allowed).
    q, tau : array_like, shape (N, n_dof)
    qd : array_like, shape (N, n_dof), optional
    window : int, optional
        Filter window in samples (odd) of the grid; default :meth:`SavitzkyGolay.default`.
    order : int
        Polynomial order of the filter (>= 2; default 4).
    holdout : float
        Fraction of the samples held out for the torque-prediction error (default 0.25).
    prior : array_like, shape (n_params,), optional
        The prior parameters (default the robot's nominal ones).
    base : BaseParameters, optional
        Default :func:`base_parameters` of ``robot``.
    rcond : float
        The excitation threshold of :func:`estimate`.
    regularization : float
        Weight of the divergence to the prior (:func:`physically_consistent`).
    progress : bool or tqdm
        A progress bar over the stages (base parameters, filter, least squares, physically
        consistent fit, held-out prediction) on stderr (``casadi_manip._progress``): False
        (default) shows nothing, True a bar when stderr is a terminal.
    dt : float, optional
        The step [s] of the grid a jittered recording is resampled onto; default the median
        step.
    max_gap : float, optional
        Steps longer than this [s] split the recording into segments; default
        :data:`GAP_FACTOR` (10) times the median step.
    min_speed : float
        Leave out the samples where some joint's (filtered) speed is below this [rad/s or
        m/s] (default 0: none); ``ValueError`` when too few are left to fit.

    Returns
    -------
    Identification

    Raises
    ------
    ValueError
        For a bad argument, before any work (see :func:`check_recording` and
        :func:`uniform_segments`; ``rcond`` not in
        ``[MIN_RCOND, 1)``, ``prior`` not the parameters of a valid robot, ``regularization``
        not positive), and for too little excitation (:func:`estimate`).
    NumericalError
        When the finite recording gives a non-finite result (torques so large that the
        covariance overflows).
    SolverError
        When the physically consistent fit fails (:func:`physically_consistent`).
    """
    robot = identification_model(robot)
    is_enabled(progress)
    rcond = _check_rcond(rcond)
    regularization = as_positive(regularization, "regularization")
    min_speed = _check_min_speed(min_speed)
    prior = _check_prior(robot, prior)
    if base is not None:
        base_for(robot, base)
    *_, rec, filt, holdout, found = _recording(robot, t, q, tau, qd, window, order, holdout, dt, max_gap)
    with bar_for(progress, len(_STAGES), desc="identify", unit="stage") as bar:
        stage = _stage_reporter(bar)
        stage("base parameters")
        base = base_for(robot, base)
        n_fit, n_holdout = _split(robot, rec, filt, holdout, base)
        stage("filter")
        _, qf, qdf, qddf, tauf = _kinematics(rec, filt)
        found += check_torques(robot, qf, qdf, qddf, tauf, prior)
        moving = _moving(qdf, min_speed)
        fit = np.flatnonzero(moving[:n_fit])
        n_slow = int(np.sum(~moving))
        _check_moving(robot, fit.size, n_fit, min_speed, base)
        stage("least squares")
        est = estimate(robot, qf[fit], qdf[fit], qddf[fit], tauf[fit], base, rcond)
        stage("physically consistent fit")
        phys = physically_consistent(robot, est, prior, regularization)
        p_ls = base.full_parameters(est.beta, prior)
        ls_physical = is_physical(p_ls, robot)
        p, chosen = (p_ls, "least squares") if ls_physical else (phys.p, "physically consistent")
        stage("held-out prediction")
        rms_ls: np.ndarray | None
        rms_phys: np.ndarray | None
        test = n_fit + np.flatnonzero(moving[n_fit:])
        if n_holdout and test.size:
            args = (qf[test], qdf[test], qddf[test], tauf[test])
            rms_ls = torque_rms(robot, est, *args)
            rms_phys = torque_rms(robot, phys.beta, *args, base=base)
            scale = np.sqrt(np.mean(tauf[test] ** 2, axis=0))
        else:
            rms_ls = rms_phys = None
            scale = np.sqrt(np.mean(tauf[fit] ** 2, axis=0))
        fit_scale = np.sqrt(np.mean(tauf[fit] ** 2, axis=0))
        friction = _friction_rms(robot, p, qdf[fit])
        stage(None)
    check_finite([p_ls, scale] + ([] if rms_ls is None else [rms_ls, rms_phys]), "identify", ("tau",))
    return Identification(
        base,
        est,
        phys,
        p_ls,
        ls_physical,
        p,
        chosen,
        filt,
        n_fit,
        n_holdout,
        rms_ls,
        rms_phys,
        scale,
        rec,
        found,
        min_speed,
        n_slow,
        friction,
        fit_scale,
    )


#: The stages of :func:`identify`, for its progress bar.
_STAGES = ("base parameters", "filter", "least squares", "physically consistent fit", "held-out prediction")


def _stage_reporter(bar):
    """``stage(name)``: count the stage before as done and show ``name`` (None: the last is done)."""
    started = []

    def stage(name: str | None) -> None:
        if started:
            bar.update(1)
        started.append(name)
        if name is not None:
            bar.set_postfix_str(name)

    return stage


def _check_min_speed(min_speed) -> float:
    return as_float(min_speed, "min_speed", low=0.0)


def _kinematics(rec: UniformSegments, filt: SavitzkyGolay) -> tuple[np.ndarray, ...]:
    """``(t, q, qd, qdd, tau)`` of every segment (:meth:`Segment.kinematics`), stacked."""
    parts = [s.kinematics(filt) for s in rec.segments]
    return tuple(np.concatenate([part[k] for part in parts]) for k in range(5))


def _moving(qd: np.ndarray, min_speed: float) -> np.ndarray:
    """The samples where every joint moves at ``min_speed`` or faster (all of them for 0)."""
    return np.all(np.abs(qd) >= min_speed, axis=1)


def _check_moving(robot, n_moving: int, n_fit: int, min_speed: float, base: BaseParameters) -> None:
    """``ValueError`` when ``min_speed`` leaves too few of the ``n_fit`` samples to fit ``base``."""
    need = math.ceil(2 * base.rank / robot.n_dof)
    if n_moving < need:
        raise ValueError(
            f"min_speed: of the {n_fit} samples to fit, {n_moving} have every joint moving at {min_speed:g} rad/s "
            f"(or m/s) or faster, fewer than the {need} needed to fit {base.rank} base parameters; lower min_speed"
        )


def _friction_rms(robot, p: np.ndarray, qd: np.ndarray) -> np.ndarray | None:
    """RMS per joint of the friction torque ``fv qd + fc tanh(qd / eps)`` of ``p`` at the
    rates ``qd`` (the offsets ``f0`` left out); None when the joint model has no friction."""
    terms = [name.split("_", 1)[0] for name in robot.joint_parameter_names]
    if not {"fv", "fc"} & set(terms):
        return None
    p = p.copy()
    p[[robot.n_body_params + i for i, t in enumerate(terms) if t == "f0"]] = 0.0
    friction = np.array(robot.functions["joint_torque"].map(qd.shape[0])(qd.T, p)).T
    return np.sqrt(np.mean(friction**2, axis=0))


def predicted_torques(robot, p: ArrayLike, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> np.ndarray:
    """The torques the parameters ``p`` predict at the samples, shape ``(N, n_dof)``: the
    inverse dynamics without external wrench (the joint model's friction, offsets and
    armature included when the robot has one; a constant ``Joint.armature`` otherwise).

    Parameters
    ----------
    robot : Robot
    p : array_like, shape (n_params,)
    q, qd, qdd : array_like, shape (N, n_dof)
        The samples, one row each.
    """
    robot = identification_model(robot)
    p = as_vector(p, robot.n_params, "p")
    q, qd, qdd = _states(robot, q, qd, qdd)
    N = q.shape[0]
    check_memory(_regressor_bytes(robot, N) / robot.n_params, f"the torques of {N} samples")
    f = robot.functions["inverse_dynamics"].map(N)
    out = np.array(f(q.T, qd.T, qdd.T, np.zeros((robot.n_wrench, N)), np.tile(p[:, None], (1, N)))).T
    check_finite([out], "predicted_torques", ("q", "qd", "qdd", "p"))
    return out


@dataclasses.dataclass(frozen=True)
class FilteredRecording:
    """A recording made uniform, filtered and differentiated as :func:`identify` does
    (:func:`filter_recording`), at the recorded samples the filter reaches.

    Attributes
    ----------
    t : ndarray, shape (N,)
    q, qd, qdd, tau : ndarray, shape (N, n_dof)
        Smoothed positions, their derivatives, and the torques as measured.
    moving : ndarray of bool, shape (N,)
        The samples where every joint moves at ``min_speed`` or faster.
    min_speed : float
    recording : UniformSegments
    filter : SavitzkyGolay
    warnings : tuple of str
        What looked wrong in the positions (:func:`check_positions`).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    moving: np.ndarray
    min_speed: float
    recording: UniformSegments
    filter: SavitzkyGolay
    warnings: tuple[str, ...]


def filter_recording(
    robot,
    t: ArrayLike,
    q: ArrayLike,
    tau: ArrayLike,
    qd: ArrayLike | None = None,
    *,
    window: int | None = None,
    order: int = 4,
    dt: float | None = None,
    max_gap: float | None = None,
    min_speed: float = 0.0,
) -> FilteredRecording:
    """A recording split at its gaps, made uniform, filtered and differentiated exactly as
    :func:`identify` does its own, for :func:`validate`.

    Parameters
    ----------
    robot : Robot
    t : array_like, shape (N,)
        Sample times [s], strictly increasing (jitter and gaps allowed).
    q, tau : array_like, shape (N, n_dof)
    qd : array_like, shape (N, n_dof), optional
    window : int, optional
        Filter window in samples (odd) of the grid; default :meth:`SavitzkyGolay.default`.
    order : int
        Polynomial order of the filter.
    dt : float, optional
        The step [s] of the grid a jittered recording is resampled onto; default the median step.
    max_gap : float, optional
        Steps longer than this [s] split the recording; default :data:`GAP_FACTOR` median steps.
    min_speed : float
        The samples where every joint moves at least this fast [rad/s or m/s] are ``moving``.

    Returns
    -------
    FilteredRecording

    Raises
    ------
    ValueError
        For the bad recordings and arguments :func:`check_recording` refuses, and a
        ``min_speed`` that is negative or that leaves no sample.
    """
    min_speed = _check_min_speed(min_speed)
    *_, rec, filt, _, found = _recording(robot, t, q, tau, qd, window, order, 0.0, dt, max_gap)
    tf, qf, qdf, qddf, tauf = _kinematics(rec, filt)
    if tf.size == 0:
        raise ValueError(f"the recording has no sample farther than {filt.half} steps from a segment's end")
    moving = _moving(qdf, min_speed)
    if not np.any(moving):
        raise ValueError(
            f"min_speed: no sample of the recording has every joint moving at {min_speed:g} rad/s (or m/s) or "
            "faster; lower min_speed"
        )
    return FilteredRecording(tf, qf, qdf, qddf, tauf, moving, min_speed, rec, filt, found)


@dataclasses.dataclass(frozen=True)
class Validation:
    """How well parameter vectors predict the torques of a recording (:func:`validate`).

    Attributes
    ----------
    recording : FilteredRecording
    predicted : dict of str to ndarray, shape (N, n_dof)
        The torques each parameter vector predicts at every sample.
    rms : dict of str to ndarray, shape (n_dof,)
        The RMS per joint of the measured minus the predicted torques, over the moving
        samples (``recording.moving``).
    relative_rms : dict of str to ndarray, shape (n_dof,)
        ``rms`` over the RMS of the measured torques of the same samples.
    torque_rms : ndarray, shape (n_dof,)
        The RMS of the measured torques over the moving samples.
    """

    recording: FilteredRecording
    predicted: dict[str, np.ndarray]
    rms: dict[str, np.ndarray]
    relative_rms: dict[str, np.ndarray]
    torque_rms: np.ndarray


def validate(robot, recording: FilteredRecording, parameters: Mapping[str, ArrayLike]) -> Validation:
    """The torque-prediction errors of parameter vectors on a recording.

    Parameters
    ----------
    robot : Robot
    recording : FilteredRecording
        From :func:`filter_recording`.
    parameters : mapping of str to array_like, shape (n_params,)
        The parameter vectors by name (``{"identified": result.p, "prior": p0}``).

    Returns
    -------
    Validation
    """
    robot = identification_model(robot)
    as_instance(recording, FilteredRecording, "recording")
    if not isinstance(parameters, Mapping) or not parameters:
        raise ValueError("parameters must be a non-empty mapping of names to parameter vectors")
    rec = recording
    m = rec.moving
    scale = np.sqrt(np.mean(rec.tau[m] ** 2, axis=0))
    predicted, rms, relative = {}, {}, {}
    for name, p in parameters.items():
        predicted[name] = predicted_torques(robot, p, rec.q, rec.qd, rec.qdd)
        rms[name] = np.sqrt(np.mean((rec.tau[m] - predicted[name][m]) ** 2, axis=0))
        with np.errstate(divide="ignore", invalid="ignore"):
            relative[name] = np.where(scale > 0, rms[name] / np.where(scale > 0, scale, 1.0), np.inf)
    return Validation(rec, predicted, rms, relative, scale)
