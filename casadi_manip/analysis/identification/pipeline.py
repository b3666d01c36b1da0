"""The whole identification of a recording: filter, base parameters, least squares, the
physically consistent fit and the held-out prediction (:func:`identify`)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import ArrayLike

from ..._budget import check_memory
from ..._checks import as_float, as_instance, as_int, as_positive, as_real_array, check_finite
from ..._progress import bar_for, is_enabled
from ...model.robot import Robot
from .base import BaseParameters, base_for
from .filter import MAX_FILTER_ORDER, SavitzkyGolay, _default_window
from .least_squares import EXCITATION_RCOND, Estimate, _check_rcond, estimate, torque_rms
from .physical import PhysicalEstimate, _check_prior, is_physical, physically_consistent
from .regressor import _regressor_bytes, _samples

__all__ = ["Identification", "check_recording", "identify"]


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
        Samples used for the fit and held out (the last ones in time).
    holdout_rms, holdout_rms_physical : ndarray or None
        RMS torque-prediction error per joint on the held-out samples, of the estimate and of
        the physically consistent parameters (``None`` without held-out samples).
    torque_rms : ndarray
        RMS of the measured torques per joint on the held-out (or fitting) samples, for scale.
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
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None, SavitzkyGolay, int, int]:
    """Validate a recording before any work: ``(t, q, tau, qd, filter, n_fit, n_holdout)``.

    ``ValueError`` for NaN or infinite values (naming the sample and joint), masked or
    complex arrays, non-increasing or non-uniform time (the row), shapes that do not match
    the robot's joints, a filter ``order`` not in ``[2, MAX_FILTER_ORDER]``, a ``window``
    (given or the default) longer than the recording, a recording whose regressor would
    not fit in memory, and too few samples for the filter window and the base parameters.
    See :func:`identify` for the arguments.
    """
    t, q, tau, qd, filt, holdout = _recording(robot, t, q, tau, qd, window, order, holdout)
    n_fit, n_holdout = _split(robot, t.size, filt, holdout, base_for(robot, base))
    return t, q, tau, qd, filt, n_fit, n_holdout


def _recording(
    robot, t, q, tau, qd, window, order, holdout
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None, SavitzkyGolay, float]:
    """The checks of :func:`check_recording` that do not need the base parameters:
    ``(t, q, tau, qd, filter, holdout)``."""
    as_instance(robot, Robot, "robot")
    t = as_real_array(t, "t", "a vector of sample times")
    if t.ndim != 1 or t.size < 3:
        raise ValueError(f"t must be a vector of at least 3 sample times, got shape {t.shape}")
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise ValueError(f"t must be finite: sample {bad[0]} is {t[bad[0]]}")
    with np.errstate(over="ignore"):
        steps = np.diff(t)
    if not np.all(np.isfinite(steps)):
        raise ValueError(f"t must have finite steps, got t[0] = {t[0]!r} and t[-1] = {t[-1]!r}")
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0])
        raise ValueError(f"time must increase strictly: t[{k + 1}] = {t[k + 1]!r} follows t[{k}] = {t[k]!r}")
    dt = float(np.mean(steps))
    jitter = np.abs(steps - dt)
    if jitter.max() > 1e-6 * dt:
        k = int(np.argmax(jitter))
        raise ValueError(
            f"the sampling must be uniform (the filter assumes it): step {k} is "
            f"{steps[k]:.9g} s, the mean {dt:.9g} s; resample the recording to a uniform grid"
        )
    q = _samples(robot, q, "q", t.size)
    tau = _samples(robot, tau, "tau", t.size)
    qd = None if qd is None else _samples(robot, qd, "qd", t.size)
    try:
        holdout = as_float(holdout, "holdout", low=0.0, high=1.0, high_open=True)
    except ValueError:
        raise ValueError(f"holdout must be a fraction in [0, 1), got {holdout!r}") from None
    order = as_int(order, "order", 2, MAX_FILTER_ORDER)  # the filter differentiates q twice
    given = window is not None
    window = as_int(window, "window", 3) if given else _default_window(dt, order, 0.1)
    if window > t.size:
        what = "" if given else f", the default for 0.1 s at the step {dt:.6g} s"
        raise ValueError(
            f"the filter window ({window} samples{what}) is longer than the recording ({t.size} "
            "samples): pass a shorter window"
        )
    filt = SavitzkyGolay(window, order, dt)
    check_memory(_regressor_bytes(robot, t.size), f"the recording ({t.size} samples of {robot.n_dof} joints)")
    return t, q, tau, qd, filt, holdout


def _split(
    robot, n_samples: int, filt: SavitzkyGolay, holdout: float, base: BaseParameters
) -> tuple[int, int]:
    """``(n_fit, n_holdout)``, or ``ValueError`` when too few samples are left to fit ``base``."""
    kept = n_samples - 2 * filt.half
    n_holdout = round(holdout * kept) if kept > 0 else 0
    n_fit = kept - n_holdout
    need = math.ceil(2 * base.rank / robot.n_dof)
    if n_fit < need or (holdout > 0 and n_holdout < 1):
        least = need + 2 * filt.half + max(n_holdout, int(holdout > 0))
        raise ValueError(
            f"too few samples: {n_samples} samples less {2 * filt.half} at the ends of the filter "
            f"window ({filt.window}) and {n_holdout} held out leave {max(n_fit, 0)} to fit "
            f"{base.rank} base parameters; at least {least} are needed"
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
) -> Identification:
    """Identify the inertial parameters of ``robot`` from a recording.

    The positions ``q`` (and the rates ``qd``, when measured) are filtered and
    differentiated with a Savitzky-Golay filter (:class:`SavitzkyGolay`; zero phase):
    ``q`` smoothed, ``qd`` = the first derivative of ``q`` (or ``qd`` smoothed) and
    ``qdd`` = the second derivative of ``q`` (or the first of ``qd``); the torques are
    used as measured (so that their noise stays white and the covariance holds), and the
    ``window // 2`` samples at each end are dropped.  The last ``holdout`` of the samples
    (in time) are held out; on the others the base parameters are estimated
    (:func:`estimate`) and a physically consistent vector fitted to them
    (:func:`physically_consistent`).

    Parameters
    ----------
    robot : Robot
        Its nominal parameters are the prior (``prior`` overrides them).
    t : array_like, shape (N,)
        Sample times [s], strictly increasing and uniformly spaced.
    q, tau : array_like, shape (N, n_dof)
    qd : array_like, shape (N, n_dof), optional
    window : int, optional
        Filter window in samples (odd); default :meth:`SavitzkyGolay.default`.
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

    Returns
    -------
    Identification

    Raises
    ------
    ValueError
        For a bad argument, before any work (see :func:`check_recording`; ``rcond`` not in
        ``[MIN_RCOND, 1)``, ``prior`` not the parameters of a valid robot, ``regularization``
        not positive), and for too little excitation (:func:`estimate`).
    NumericalError
        When the finite recording gives a non-finite result (torques so large that the
        covariance overflows).
    SolverError
        When the physically consistent fit fails (:func:`physically_consistent`).
    """
    as_instance(robot, Robot, "robot")
    is_enabled(progress)
    rcond = _check_rcond(rcond)
    regularization = as_positive(regularization, "regularization")
    prior = _check_prior(robot, prior)
    if base is not None:
        base_for(robot, base)
    t, q, tau, qd, filt, holdout = _recording(robot, t, q, tau, qd, window, order, holdout)
    with bar_for(progress, len(_STAGES), desc="identify", unit="stage") as bar:
        stage = _stage_reporter(bar)
        stage("base parameters")
        base = base_for(robot, base)
        n_fit, n_holdout = _split(robot, t.size, filt, holdout, base)
        stage("filter")
        h = filt.half
        qf = filt(q)
        qdf = filt(q, 1) if qd is None else filt(qd)
        qddf = filt(q, 2) if qd is None else filt(qd, 1)
        tauf = tau[h : tau.shape[0] - h]
        fit = slice(0, n_fit)
        stage("least squares")
        est = estimate(robot, qf[fit], qdf[fit], qddf[fit], tauf[fit], base, rcond)
        stage("physically consistent fit")
        phys = physically_consistent(robot, est, prior, regularization)
        p_ls = base.full_parameters(est.beta, prior)
        ls_physical = is_physical(p_ls)
        p, chosen = (p_ls, "least squares") if ls_physical else (phys.p, "physically consistent")
        stage("held-out prediction")
        rms_ls: np.ndarray | None
        rms_phys: np.ndarray | None
        if n_holdout:
            test = slice(n_fit, n_fit + n_holdout)
            args = (qf[test], qdf[test], qddf[test], tauf[test])
            rms_ls = torque_rms(robot, est, *args)
            rms_phys = torque_rms(robot, phys.beta, *args, base=base)
            scale = np.sqrt(np.mean(tauf[test] ** 2, axis=0))
        else:
            rms_ls = rms_phys = None
            scale = np.sqrt(np.mean(tauf[fit] ** 2, axis=0))
        stage(None)
    check_finite([p_ls, scale] + ([] if rms_ls is None else [rms_ls, rms_phys]), "identify", ("tau",))
    return Identification(
        base, est, phys, p_ls, ls_physical, p, chosen, filt, n_fit, n_holdout, rms_ls, rms_phys, scale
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
