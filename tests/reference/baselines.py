"""Baselines the benchmarks compare casadi-manip against: Pinocchio dynamics, SciPy integration.

Everything here needs the optional ``bench`` extra (Pinocchio, imported as
``pinocchio``); importing this module does not, so that callers can first ask
:func:`scipy_numpy_rhs_available`.

The Pinocchio model is built from :func:`casadi_manip.model.urdf.to_urdf`, whose rail
coordinate is the chassis position ``x = r * theta0``.  The callables below take
and return the project's coordinates ``q = (theta0, theta1, ...)`` (CONVENTIONS.md)
and convert at the boundary with ``s = (r, 1, ..., 1)``: ``q_x = s q``,
``qd_x = s qd``, ``tau_x = tau / s``, ``qdd = qdd_x / s``, ``D = S D_x S`` with
``S = diag(s)``.

Examples
--------
>>> from tests.reference.baselines import scipy_numpy_rhs_available
>>> isinstance(scipy_numpy_rhs_available(), bool)
True
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from casadi_manip.model.urdf import to_urdf, urdf_armature, urdf_coordinate_scale
from casadi_manip.paper import GAMMA_EQ65, LAMBDA_EQ65, Q0_EQ62

if TYPE_CHECKING:
    import pinocchio

    from casadi_manip import MobileManipulator

__all__ = [
    "PinocchioDynamics",
    "eq60_offset_reference",
    "pinocchio_forward_dynamics",
    "pinocchio_model",
    "pulse_eq64_wrench",
    "scipy_adaptive_simulation",
    "scipy_numpy_rhs_available",
]

WRIST_FRAME = "wrist_centre"
_EDGE = 1e-12  # [s] signals are read this far inside each segment, as in casadi_manip.simulate
_BREAKPOINTS = (0.5, 0.6, 0.8)  # Eq. 60-61 switch and the Eq. 64 pulse edges
_TWO_PI = 2.0 * np.pi


def scipy_numpy_rhs_available() -> bool:
    """Whether the baselines can run: ``True`` if ``pinocchio`` (and SciPy) import."""
    try:
        import pinocchio  # noqa: F401
        import scipy.integrate  # noqa: F401
    except ImportError:
        return False
    return True


def pinocchio_model(robot: MobileManipulator) -> tuple[pinocchio.Model, pinocchio.Data]:
    """A Pinocchio model and data of ``robot``'s rigid-body model, from its URDF.

    The rail armature of :func:`casadi_manip.model.urdf.urdf_armature` (the wheels'
    inertia) is set in ``model.armature`` and the gravity to
    ``robot.description.gravity`` along -Z; the model's coordinates are the URDF's
    (rail ``x = r * theta0``).

    Parameters
    ----------
    robot : MobileManipulator
        A robot with ``model="consistent"``.

    Returns
    -------
    model : pinocchio.Model
    data : pinocchio.Data
    """
    import pinocchio

    model = pinocchio.buildModelFromXML(to_urdf(robot))
    model.armature = urdf_armature(robot)
    model.gravity.linear = np.array([0.0, 0.0, -robot.description.gravity])
    return model, model.createData()


class PinocchioDynamics:
    """The terms of ``D qdd + C qd + G = tau - J^T F`` from Pinocchio, in theta coordinates.

    Parameters
    ----------
    model, data : pinocchio.Model, pinocchio.Data
        From :func:`pinocchio_model`.
    robot : MobileManipulator
        The robot the model was built from (for the wheel radius).
    """

    def __init__(self, model: pinocchio.Model, data: pinocchio.Data, robot: MobileManipulator) -> None:
        import pinocchio

        self._pin = pinocchio
        self.model, self.data = model, data
        self.scale = urdf_coordinate_scale(robot)
        if self.scale.size != model.nv:
            raise ValueError(f"the Pinocchio model has nv = {model.nv}, the robot n_dof = {self.scale.size}")
        self.frame_id = model.getFrameId(WRIST_FRAME)
        if self.frame_id >= model.nframes:
            raise ValueError(
                f"the Pinocchio model has no frame {WRIST_FRAME!r}; build it with pinocchio_model"
            )
        self._lwa = pinocchio.ReferenceFrame.LOCAL_WORLD_ALIGNED

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """``D(q)``, shape ``(n, n)``, from ``crba`` (which fills only the upper triangle)."""
        M = self._pin.crba(self.model, self.data, self.scale * q)
        M = np.triu(M) + np.triu(M, 1).T
        return self.scale[:, None] * M * self.scale[None, :]

    def nonlinear_effects(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """``C(q, qd) qd + G(q)``, shape ``(n,)``."""
        s = self.scale
        return s * self._pin.nonLinearEffects(self.model, self.data, s * q, s * qd)

    def wrench_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Geometric Jacobian ``[v; omega]`` of the wrist centre in world axes, shape ``(6, n)``."""
        return self._jacobian_x(self.scale * q) * self.scale[None, :]

    def _jacobian_x(self, q_x: np.ndarray) -> np.ndarray:
        return self._pin.computeFrameJacobian(self.model, self.data, q_x, self.frame_id, self._lwa)

    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, F: np.ndarray) -> np.ndarray:
        """``qdd = D^-1 (tau - C qd - G - J^T F)`` by ``aba``, shape ``(n,)``."""
        s = self.scale
        q_x = s * q
        tau_x = tau / s - self._jacobian_x(q_x).T @ F
        return self._pin.aba(self.model, self.data, q_x, s * qd, tau_x) / s


def pinocchio_forward_dynamics(
    model: pinocchio.Model, data: pinocchio.Data, robot: MobileManipulator
) -> Callable[..., np.ndarray]:
    """Forward dynamics ``fd(q, qd, tau, F) -> qdd`` by Pinocchio's ABA, in theta coordinates.

    Parameters
    ----------
    model, data : pinocchio.Model, pinocchio.Data
        From :func:`pinocchio_model`.
    robot : MobileManipulator
        The robot the model was built from; it supplies the wheel radius that
        converts the URDF's rail coordinate ``x = r * theta0``.

    Returns
    -------
    callable
        ``fd(q, qd, tau, F)`` with ``q, qd, tau`` of shape ``(n_dof,)`` and the wrench
        ``F`` (6,) in world axes at the wrist centre, returning ``qdd`` (n_dof,) of
        ``D qdd + C qd + G = tau - J^T F``.  The wrench enters as ``tau - J^T F`` with
        ``J`` the frame Jacobian of ``wrist_centre`` in ``LOCAL_WORLD_ALIGNED``.
    """
    return PinocchioDynamics(model, data, robot).forward_dynamics


def eq60_offset_reference(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eqs. 60-61 in the ``"offset"`` reading, by hand: ``(q_ref, qd_ref, qdd_ref)``, each (4,).

    ``theta0 = 0.225 (1 - cos 2 pi t)`` for ``t <= 0.5``, then 0.45; the arm joints
    0.1 for ``t <= 0.5``, then ``cos(2 pi t) + 1.1``.  Equal to
    ``casadi_manip.paper.eq60_reference("offset")``.
    """
    w = _TWO_PI
    c, s = np.cos(w * t), np.sin(w * t)
    if t <= 0.5:
        th0 = (0.225 - 0.225 * c, 0.225 * w * s, 0.225 * w * w * c)
        arm = (0.1, 0.0, 0.0)
    else:
        th0 = (0.45, 0.0, 0.0)
        arm = (c + 1.1, -w * s, -w * w * c)
    return tuple(np.array([th0[i], arm[i], arm[i], arm[i]]) for i in range(3))


def pulse_eq64_wrench(t: float, amplitude: float = 2.0, t_on: float = 0.6, t_off: float = 0.8) -> np.ndarray:
    """Eqs. 63-64: every wrench component ``amplitude`` on ``[t_on, t_off)``, else 0; shape (6,)."""
    return np.full(6, amplitude if t_on <= t < t_off else 0.0)


def _output_times(t_final: float, dt: float) -> list[tuple[float, float, np.ndarray]]:
    """Segments between break points and their output times, as in ``ClosedLoop.segments``."""
    edges = [0.0] + [b for b in _BREAKPOINTS if 0.0 < b < t_final] + [t_final]
    out = []
    for a, b in itertools.pairwise(edges):
        K = max(1, round((b - a) / dt))
        times = np.minimum(a + (b - a) * np.arange(1, K + 1) / K, b)
        times[-1] = b
        out.append((a, b, times))
    return out


def scipy_adaptive_simulation(
    model: pinocchio.Model,
    data: pinocchio.Data,
    robot: MobileManipulator,
    t_final: float = 1.0,
    dt: float = 1e-3,
    rtol: float = 1e-8,
    atol: float = 1e-10,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The Section 4 adaptive run (Eqs. 47, 57, 60-66) on SciPy's RK45 with a numpy + Pinocchio RHS.

    Reference: Eqs. 60-61, ``"offset"`` reading (:func:`eq60_offset_reference`);
    true wrench: the pulse of Eq. 64 (:func:`pulse_eq64_wrench`); ``q(0)`` of Eq. 62,
    ``qd(0) = 0``, ``F_hat(0) = 2.25 (1, ..., 1)``; gains ``Lambda`` and ``Gamma`` of
    Eq. 65.  The controller is
    ``tau = D (qdd_ref - 2 Lam e' - Lam^2 e) + C qd + G + J^T F_hat`` with
    ``F_hat' = -Gam^-1 J (e' + Lam e)``, the plant Pinocchio's ABA.  The run is
    split at 0.5, 0.6 and 0.8 s and every signal is read strictly inside its segment,
    as :func:`casadi_manip.simulate.simulate` does; ``solve_ivp`` uses RK45 with
    ``rtol=1e-8``, ``atol=1e-10`` by default.

    Parameters
    ----------
    model, data : pinocchio.Model, pinocchio.Data
        From :func:`pinocchio_model`.
    robot : MobileManipulator
        The robot the model was built from (4 degrees of freedom).
    t_final, dt : float
        Duration and output step [s].

    Returns
    -------
    t : numpy.ndarray
        Output times, shape ``(N,)``: 0, every ``dt``, and each break point.
    q : numpy.ndarray
        Joint angles, shape ``(N, 4)``.
    F_hat : numpy.ndarray
        Wrench estimate, shape ``(N, 6)``.
    """
    from scipy.integrate import solve_ivp

    if not (np.isfinite(t_final) and t_final > 0):
        raise ValueError(f"t_final must be positive, got {t_final}")
    if not (np.isfinite(dt) and 0 < dt <= t_final):
        raise ValueError(f"dt must be in (0, t_final], got {dt}")
    dyn = PinocchioDynamics(model, data, robot)
    n = dyn.scale.size
    if n != LAMBDA_EQ65.size:
        raise ValueError(f"the adaptive scenario needs a 4-joint model, got n_dof = {n}")
    Lam = np.diag(LAMBDA_EQ65)
    Lam2 = Lam @ Lam
    Gam_inv = 1.0 / GAMMA_EQ65

    def rhs(t: float, X: np.ndarray, lo: float, hi: float) -> np.ndarray:
        tc = min(max(t, lo + _EDGE), hi - _EDGE)
        q, qd, F_hat = X[:n], X[n : 2 * n], X[2 * n :]
        q_ref, qd_ref, qdd_ref = eq60_offset_reference(tc)
        e, ed = q - q_ref, qd - qd_ref
        J = dyn.wrench_jacobian(q)
        tau = (
            dyn.mass_matrix(q) @ (qdd_ref - 2.0 * Lam @ ed - Lam2 @ e)
            + dyn.nonlinear_effects(q, qd)
            + J.T @ F_hat
        )
        qdd = dyn.forward_dynamics(q, qd, tau, pulse_eq64_wrench(tc))
        return np.concatenate([qd, qdd, -Gam_inv * (J @ (ed + Lam @ e))])

    X = np.concatenate([Q0_EQ62, np.zeros(n), np.full(6, 2.25)])
    times, states = [np.zeros(1)], [X[None, :]]
    for lo, hi, t_eval in _output_times(t_final, dt):
        sol = solve_ivp(rhs, (lo, hi), X, method="RK45", t_eval=t_eval, args=(lo, hi), rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed in [{lo:g}, {hi:g}] s: {sol.message}")
        times.append(sol.t)
        states.append(sol.y.T)
        X = sol.y[:, -1]
    t = np.concatenate(times)
    S = np.concatenate(states)
    return t, S[:, :n], S[:, 2 * n :]
