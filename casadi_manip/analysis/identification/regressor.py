"""The samples of a recording and the regressor stacked over them: ``tau = Y p + tau_a``."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..._budget import check_memory
from ..._checks import as_real_array
from ._model import identification_model

__all__ = ["armature_torque", "stacked_regressor"]


def _regressor_bytes(robot, n_samples: int) -> float:
    """Bytes of the stacked regressor of ``n_samples`` samples and the copies made of it (the
    CasADi result, its numpy copy and reordering, the base columns and their weighting)."""
    return 8.0 * 5 * n_samples * robot.n_dof * robot.n_params


def _samples(robot, value: ArrayLike, name: str, n_rows: int | None = None) -> np.ndarray:
    """``value`` as a finite ``(N, n_dof)`` array (one row per sample)."""
    arr = as_real_array(value, name, f"a real numeric array of shape (N, {robot.n_dof})")
    if arr.ndim == 1 and robot.n_dof == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[1] != robot.n_dof:
        raise ValueError(f"{name} must have shape (N, {robot.n_dof}) (one column per joint), got {arr.shape}")
    if n_rows is not None and arr.shape[0] != n_rows:
        raise ValueError(f"{name} must have {n_rows} rows (one per sample), got {arr.shape[0]}")
    if arr.shape[0] == 0:
        raise ValueError(f"{name} has no samples")
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        i, j = bad[0]
        raise ValueError(f"{name} must be finite: sample {i}, joint {robot.joint_names[j]!r} is {arr[i, j]}")
    return arr


def _states(robot, q, qd, qdd) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    q = _samples(robot, q, "q")
    return q, _samples(robot, qd, "qd", q.shape[0]), _samples(robot, qdd, "qdd", q.shape[0])


def stacked_regressor(robot, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> np.ndarray:
    """The regressors of ``N`` samples stacked, shape ``(N n_dof, n_params)``.

    Row ``k n_dof + i`` is joint ``i`` at sample ``k``, so that
    ``stacked_regressor(...) @ p == (tau - armature_torque(...)).ravel()``.

    Parameters
    ----------
    robot : Robot
    q, qd, qdd : array_like, shape (N, n_dof)
        Joint positions, rates and accelerations, one row per sample.
    """
    robot = identification_model(robot)
    q, qd, qdd = _states(robot, q, qd, qdd)
    N, n = q.shape
    check_memory(_regressor_bytes(robot, N), f"the regressor of {N} samples")
    out = np.array(robot.functions["regressor"].map(N)(q.T, qd.T, qdd.T))
    return out.reshape(n, N, -1).transpose(1, 0, 2).reshape(N * n, -1)


def armature_torque(robot, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> np.ndarray:
    """The part of the inverse dynamics that does not depend on ``p`` (the rotor torques
    ``armature * qdd``), shape ``(N, n_dof)``: the inverse dynamics with ``p = 0``.  Zero for
    a robot with a joint model, whose armature (with the friction and offsets) is in ``p``."""
    robot = identification_model(robot)
    q, qd, qdd = _states(robot, q, qd, qdd)
    N = q.shape[0]
    f = robot.functions["inverse_dynamics"].map(N)
    return np.array(f(q.T, qd.T, qdd.T, np.zeros((robot.n_wrench, N)), np.zeros((robot.n_params, N)))).T


def _random_states(robot, n_samples: int, rng: np.random.Generator):
    q = np.array([robot.random_configuration(rng) for _ in range(n_samples)])
    return q, rng.normal(size=q.shape), rng.normal(size=q.shape)
