"""Inertial-parameter identification from measured motion and torques.

The inverse dynamics of a rigid-body tree is linear in its inertial parameters ``p``
(10 per body, :mod:`casadi_manip.model.tree`): ``tau = Y(q, qd, qdd) p + tau_a``, with
the regressor ``Y`` (``model.functions["regressor"]``) and the rotor (armature) torques
``tau_a`` that do not depend on ``p``.  This module

* finds the **base parameters** ``beta = K p``: the linear combinations of ``p`` that the
  dynamics can tell apart (:func:`base_parameters`), so that ``Y p = Y_b beta`` with
  ``Y_b`` the columns of ``Y`` of the base parameters' lead parameters;
* **estimates** them from samples by two-step weighted least squares, with their
  covariance (:func:`estimate`);
* finds a **physically consistent** full parameter vector close to the estimate, every
  body's 4x4 pseudo-inertia positive definite, through the log-Cholesky
  parameterization of Rucker & Wensing (2022) solved with IPOPT
  (:func:`physically_consistent`);
* splits a real log at its gaps and makes each segment uniform for the filter
  (:func:`uniform_segments`: the jitter measured, the positions resampled by a cubic
  spline, the torques used as measured), and warns about recordings that look wrong
  (degrees, a joint that never moves, swapped torque columns);
* filters and differentiates recorded joint positions with a zero-phase
  Savitzky-Golay filter (:class:`SavitzkyGolay`) and runs the whole chain on a
  recording (:func:`identify`).

The package, one module per step: :mod:`.regressor` (the samples and the stacked
regressor), :mod:`.base` (base parameters), :mod:`.least_squares` (the weighted least
squares), :mod:`.physical` (pseudo-inertias and the physically consistent fit),
:mod:`.filter` (the Savitzky-Golay filter), :mod:`.recording` (what a recording is and how
it becomes uniform segments) and :mod:`.pipeline` (:func:`identify`).
Exciting trajectories are in :mod:`casadi_manip.analysis.excitation`.  The method, the
filter and the file formats of ``casadi-manip identify`` are described in
``docs/identification.md``.

Examples
--------
A planar two-link arm (gravity in the plane of motion): 20 standard parameters, 6 base
parameters (Khalil & Kleinfinger's grouping: the second link's mass is seen only
through the first link's inertia and first moment).

>>> import casadi_manip as cm
>>> from casadi_manip.analysis.identification import base_parameters
>>> rows = [dict(a=0.5, alpha=0.0, d=0.0), dict(a=0.4, alpha=0.0, d=0.0)]
>>> arm = cm.Robot.from_dh(rows, masses=[2.0, 1.0], gravity=(0.0, -9.81, 0.0))
>>> base = base_parameters(arm)
>>> base.rank, arm.n_params
(6, 20)
>>> for line in base.describe().splitlines()[:3]:
...     print(line)
beta1 = mcx_link1 + 0.5 m_link2
beta2 = mcy_link1
beta3 = Izz_link1 + 0.25 m_link2
"""

from .base import MAX_BASE_SAMPLES, RANK_TOL, BaseParameters, base_from_regressor, base_parameters
from .filter import MAX_FILTER_ORDER, SavitzkyGolay, savgol_coefficients, savgol_filter
from .least_squares import EXCITATION_RCOND, MIN_RCOND, Estimate, estimate, torque_rms
from .physical import (
    PhysicalEstimate,
    is_physical,
    physically_consistent,
    pseudo_inertia,
    pseudo_inertia_eigenvalues,
)
from .pipeline import (
    FRICTION_DOMINATED,
    FilteredRecording,
    Identification,
    Validation,
    check_recording,
    filter_recording,
    identify,
    predicted_torques,
    validate,
)
from .recording import (
    GAP_FACTOR,
    STILL_RANGE,
    UNIFORM_RTOL,
    Jitter,
    RecordingWarning,
    Segment,
    UniformSegments,
    check_locked,
    check_positions,
    check_torques,
    match_joints,
    uniform_segments,
)
from .regressor import armature_torque, stacked_regressor

__all__ = [
    "EXCITATION_RCOND",
    "FRICTION_DOMINATED",
    "GAP_FACTOR",
    "MAX_BASE_SAMPLES",
    "MAX_FILTER_ORDER",
    "MIN_RCOND",
    "RANK_TOL",
    "STILL_RANGE",
    "UNIFORM_RTOL",
    "BaseParameters",
    "Estimate",
    "FilteredRecording",
    "Identification",
    "Jitter",
    "PhysicalEstimate",
    "RecordingWarning",
    "SavitzkyGolay",
    "Segment",
    "UniformSegments",
    "Validation",
    "armature_torque",
    "base_from_regressor",
    "base_parameters",
    "check_locked",
    "check_positions",
    "check_recording",
    "check_torques",
    "estimate",
    "filter_recording",
    "identify",
    "is_physical",
    "match_joints",
    "physically_consistent",
    "predicted_torques",
    "pseudo_inertia",
    "pseudo_inertia_eigenvalues",
    "savgol_coefficients",
    "savgol_filter",
    "stacked_regressor",
    "torque_rms",
    "uniform_segments",
    "validate",
]
