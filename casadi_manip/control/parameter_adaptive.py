"""Adaptive control on the inertial parameters: Slotine-Li, composite and combined laws
(issue 11; proofs in docs/controllers.md).

The estimate ``p_hat`` of the inertial parameters (10 per body, the model's ``p``) is
the first ``n_params`` entries of the controller state ``z`` and starts at the model's
nominal ``p`` (``z0``).  The ``p`` input of the shared signature is the *centre* of the
projection: the prior the estimate may not stray far from (pass the nominal ``p``, as
:func:`~casadi_manip.simulate.closed_loop.closed_loop_rhs` does with ``p_controller``).

* :func:`slotine_li_parameters` -- ``qd_r = qd_d - Lam e``, ``s = qd - qd_r``,
  ``tau = Y(q, qd, qd_r, qdd_r) p_hat + A qdd_r - K s + J^T F``,
  ``p_hat' = Proj(-Gam_p^-1 Y^T s)``.
* :func:`composite` -- adds the prediction error ``eps = W p_hat + lambda_f m_a - T`` of
  the filtered torque: ``p_hat' = Proj(-Gam_p^-1 (Y^T s + W^T R eps / m^2))``.
* :func:`combined` -- payload and wrench together: ``tau = Y p_hat + A qdd_r - K s +
  J^T F_hat``, ``p_hat' = Proj(-Gam_p^-1 Y^T s)``, ``F_hat' = -Gam^-1 J s``.

``Y p = D(q, p) qdd_r + C(q, qd, p) qd_r + G(q, p) + F_j(qd, p) - A qdd_r`` is built by
automatic differentiation in ``p`` (:func:`slotine_li_regressor`); ``A qdd_r``, the torque of
the joint armatures where they are not in ``p``, is a known term.  ``F_j`` is the friction
and offset of a robot's joint model (``Robot(..., joint_model=...)``; ``joint_torque``, at
the measured ``qd``, which keeps ``D s' + C s + K s = Y p~``): with one, ``p_hat`` holds its
joint block too, adapted like the bodies' parameters.  ``F`` is the known
wrench input (zeros when none): the first two laws feed it forward as the impedance law
does.

Gains default to ``robot.controller_defaults``, else to the rule of
:mod:`casadi_manip.control.defaults` (:func:`~casadi_manip.control.base.default_gain`) with
:data:`PARAMETER_GAINS`:

* ``Lambda``, ``K``: as for :func:`~casadi_manip.control.proven.slotine_li`
  (``K = Lam^1/2 D(q_home) Lam^1/2``; ``Lam diag(D(q_home))`` for the paper's robot).
* ``Gamma_p = gamma_p S^-2``: ``S`` the scale of each parameter by its type
  (:func:`parameter_scales`: a body's mass ``m``, first moments ``m l``, inertias
  ``m l^2``), so that ``1/2 p~^T Gamma_p p~ = 1/2 gamma_p |S^-1 p~|^2`` weighs relative
  errors alike; ``gamma_p`` [J] from the robot (:func:`default_gamma_p`: the adaptation
  loop at ``q_home`` has the frequency ``omega_p = 200`` rad/s).
* the projection set: ``radius = 2`` (relative units of ``S``), boundary layer
  ``layer = 0.1`` (:class:`ParameterSet`).
* composite: filter bandwidth ``lambda_f = 10`` 1/s, prediction weight ``R = kappa K^-1``
  with ``kappa = 1``, rate cap ``nu = 100`` 1/s.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._checks import as_float, as_instance, as_positive, as_vector, real_array
from .base import Controller, LawSymbols, as_robot, default_gain, joint_friction, law_symbols, spd_gain
from .laws import gains
from .proven import coriolis_product, default_K

if TYPE_CHECKING:
    from ..model.dynamics import Model

__all__ = [
    "A_REF",
    "PARAMETER_GAINS",
    "PARAMETER_LAWS",
    "ParameterSet",
    "combined",
    "composite",
    "composite_z0",
    "default_gamma_p",
    "momentum_regressors",
    "parameter_gain",
    "parameter_scales",
    "slotine_li_parameters",
    "slotine_li_regressor",
]

#: Generic defaults of the parameter-adaptive laws (``robot.controller_defaults``
#: overrides each, and may also give ``gamma_p`` [J] directly): ``omega_p`` [rad/s], the
#: frequency that sizes ``gamma_p`` (:func:`default_gamma_p`); ``radius`` and ``layer`` of
#: the projection set (relative units); the composite law's filter bandwidth ``lambda_f``
#: [1/s], prediction weight ``kappa`` (``R = kappa K^-1``) and rate cap ``nu`` [1/s].
PARAMETER_GAINS = {"omega_p": 200.0, "radius": 2.0, "layer": 0.1, "lambda_f": 10.0, "kappa": 1.0, "nu": 100.0}
#: The joint acceleration [rad/s^2 or m/s^2] of the reference regressor that sizes ``gamma_p``.
A_REF = 10.0
#: The laws of this module, by name.
PARAMETER_LAWS = ("slotine_li_parameters", "composite", "combined")

_N_BODY = 10  # standard parameters per body: m, m c (3), I about the joint origin (6)
_MASS, _FIRST, _INERTIA = 0, (1, 2, 3), (4, 5, 6, 7, 8, 9)


def _default(robot: Model, name: str, value, law: str | None = None):
    """``value``, else :func:`~casadi_manip.control.base.default_gain` ``name`` of ``law``."""
    return default_gain(robot, name, law) if value is None else value


def _check_rigid(robot: Model) -> None:
    n_p = getattr(as_robot(robot), "n_body_params", robot.n_params)  # without a joint block
    if n_p % _N_BODY or n_p == 0:
        raise ValueError(
            f"parameter adaptation needs the 10 standard inertial parameters of each body "
            f"(a Robot or MobileManipulator('consistent')); model {robot.model!r} has {n_p} "
            "parameters"
        )


def parameter_scales(robot: Model) -> np.ndarray:
    """``S``: the scale of each inertial parameter, by its type, from the nominal ``p``.

    For body ``i`` with nominal mass ``m_i`` and rotational inertia ``I_i`` about its
    joint origin, ``l_i = sqrt(tr(I_i) / (2 m_i))`` is its radius of gyration about
    that origin; the scales are ``m_i`` (mass), ``m_i l_i`` (the three first moments) and
    ``m_i l_i^2`` (the six inertias).  A massless body gets ``m_i = 1e-3 max_j m_j``, a
    body without inertia ``l_i = 0.01 max_j l_j`` (1 kg and 1 m if the robot has none).
    The joint block of a robot's joint model follows, scaled by
    :meth:`~casadi_manip.model.robot.Robot.joint_parameter_scales`.
    """
    _check_rigid(robot)
    n_body = getattr(robot, "n_body_params", robot.n_params)
    blocks = robot.inertial_parameters()[:n_body].reshape(-1, _N_BODY)
    m = blocks[:, 0].copy()
    m_top = m.max() if m.max() > 0 else 1.0
    m = np.maximum(m, 1e-3 * m_top)
    trace = blocks[:, 4] + blocks[:, 6] + blocks[:, 9]
    ell = np.sqrt(np.maximum(trace, 0.0) / (2 * m))
    ell = np.maximum(ell, 0.01 * ell.max()) if ell.max() > 0 else np.ones_like(ell)
    S = np.empty_like(blocks)
    S[:, _MASS] = m
    S[:, list(_FIRST)] = (m * ell)[:, None]
    S[:, list(_INERTIA)] = (m * ell**2)[:, None]
    if n_body == robot.n_params:
        return S.ravel()
    from ..model.robot import Robot  # (only a Robot has a joint model)

    return np.concatenate([S.ravel(), as_instance(robot, Robot, "robot").joint_parameter_scales()])


def _bounded(robot: Model) -> np.ndarray:
    """The entries of ``p`` the projection keeps non-negative: every body's mass, and a joint
    model's viscous and Coulomb friction and armature (``fv_``, ``fc_``, ``Ia_``; not the
    offsets ``f0_``)."""
    n_body = getattr(robot, "n_body_params", robot.n_params)
    joints = getattr(robot, "nonnegative_joint_parameters", ())
    return np.concatenate([np.arange(0, n_body, _N_BODY), joints]).astype(int)


def default_gamma_p(robot: Model, omega_p: float | None = None) -> float:
    """``gamma_p = lambda_max(D^-1 Y S^2 Y^T) / omega_p^2`` at ``q_home``, with ``Y`` the
    regressor at rest under the joint acceleration :data:`A_REF` on every joint (gravity
    and inertia): the fastest exchange between ``s`` and ``p~`` of the Slotine-Li loop
    ``D s' = -K s + Y p~``, ``p~' = -Gam_p^-1 Y^T s`` there has the frequency ``omega_p``
    (default 200 rad/s, a fifth of a 1 kHz control rate)."""
    _check_rigid(robot)
    omega_p = as_positive(_default(robot, "omega_p", omega_p), "omega_p")
    q, n = np.asarray(robot.q_home, dtype=float), robot.n_dof
    YS = robot.regressor(q, np.zeros(n), np.full(n, A_REF)) * parameter_scales(robot)
    M = np.linalg.solve(np.linalg.cholesky(robot.mass_matrix(q)), YS)
    return float(np.linalg.norm(M, 2) ** 2 / omega_p**2)


def parameter_gain(
    robot: Model,
    Gam_p: ArrayLike | None = None,
    gamma_p: float | None = None,
    omega_p: float | None = None,
    law: str | None = None,
) -> np.ndarray:
    """``Gamma_p`` (``n_params x n_params``, symmetric positive definite): the given one
    (a scalar, ``n_params`` diagonal entries or a matrix, in the parameters' own units),
    else ``gamma_p S^-2`` (:func:`parameter_scales`) with ``gamma_p`` [J] given, the
    robot's, or :func:`default_gamma_p` (at ``omega_p`` given, else the default of ``law``:
    :func:`~casadi_manip.control.base.default_gain`)."""
    _check_rigid(robot)
    if sum(v is not None for v in (Gam_p, gamma_p, omega_p)) > 1:
        raise ValueError("give one of Gam_p, gamma_p and omega_p")
    if Gam_p is not None:
        return spd_gain(Gam_p, robot.n_params, "Gamma_p")
    if gamma_p is None and omega_p is None:
        gamma_p = getattr(robot, "controller_defaults", {}).get("gamma_p")
        if gamma_p is None:
            omega_p = _default(robot, "omega_p", None, law)
    gamma_p = default_gamma_p(robot, omega_p) if gamma_p is None else as_positive(gamma_p, "gamma_p")
    return np.diag(gamma_p / parameter_scales(robot) ** 2)


@dataclasses.dataclass(frozen=True)
class ParameterSet:
    """The convex set the projection keeps ``p_hat`` in, around a centre ``p_c``.

    ``Omega_0 = {p : |S^-1 (p - p_c)| <= radius and p_i >= layer s_i for every bounded i}``
    (``s_i`` the scale of entry ``i``) is where the true ``p`` is assumed to lie;
    ``Omega_1 = {p : |S^-1 (p - p_c)| <= radius sqrt(1 + layer) and p_i >= 0}`` is where
    ``p_hat`` stays.  Each bound is ``P_j(p) <= 0`` (on ``Omega_0``) or ``<= layer`` (on
    ``Omega_1``) for the convex functions ``P_ball = |S^-1 (p - p_c)|^2 / radius^2 - 1``
    and ``P_i = layer - p_i / s_i``.  The bounded entries (``bounded``) are by default
    the masses, the first of each body's 10; the laws also bound a joint model's viscous
    and Coulomb friction and armature (``fv_``, ``fc_``, ``Ia_`` of ``parameter_names``).
    """

    scales: np.ndarray
    radius: float
    layer: float
    bounded: np.ndarray | None = None

    def __post_init__(self) -> None:
        scales = real_array(self.scales, "scales")
        by_body = self.bounded is None
        if scales.ndim != 1 or scales.size == 0 or (by_body and scales.size % _N_BODY) or np.any(scales <= 0):
            raise ValueError(
                f"scales must be a vector of positive entries, {_N_BODY} per body, got shape {scales.shape}"
            )
        if self.bounded is None:
            bounded = np.arange(0, scales.size, _N_BODY)
        else:
            bounded = real_array(self.bounded, "bounded")
            if bounded.ndim != 1 or np.any(bounded != np.round(bounded)) or np.any(bounded < 0):
                raise ValueError("bounded must be a vector of indices of scales")
            bounded = bounded.astype(int)
            if np.any(bounded >= scales.size) or np.unique(bounded).size != bounded.size:
                raise ValueError(
                    f"bounded must be distinct indices below {scales.size}, got {bounded.tolist()}"
                )
        object.__setattr__(self, "bounded", bounded)
        object.__setattr__(self, "scales", scales)
        object.__setattr__(self, "radius", as_positive(self.radius, "radius"))
        object.__setattr__(self, "layer", as_float(self.layer, "layer", low=0.0, high=1.0, low_open=True))

    def constraints(self, p, centre):
        """``[(P_j, grad P_j)]`` at ``p`` (SX or DM)."""
        S = ca.DM(self.scales)
        d = (p - centre) / S
        out = [(ca.sumsqr(d) / self.radius**2 - 1, 2 * d / S / self.radius**2)]
        for i in self.bounded:
            i, grad = int(i), ca.DM.zeros(S.numel())
            grad[i] = -1.0 / self.scales[i]
            out.append((self.layer - p[i] / self.scales[i], grad))
        return out

    def contains(self, p: ArrayLike, centre: ArrayLike, layer: float = 0.0) -> bool:
        """Whether ``p`` is in ``Omega_0`` (``layer=0``) or in the set ``P_j <= layer``."""
        p, centre = as_vector(p, self.scales.size, "p"), as_vector(centre, self.scales.size, "centre")
        layer = as_float(layer, "layer", low=0.0)
        return all(float(P) <= layer + 1e-12 for P, _ in self.constraints(ca.DM(p), ca.DM(centre)))

    def project(self, p_hat: ca.SX, centre: ca.SX, u: ca.SX, Gam_inv: np.ndarray) -> ca.SX:
        """The projected rate ``Proj(u) = u - sum_j c_j max(0, g_j^T u) Gam^-1 g_j /
        (g_j^T Gam^-1 g_j)``, ``g_j = grad P_j(p_hat)``, ``c_j = min(1, max(0, P_j / layer))``
        (Lipschitz continuous; equal to ``u`` inside ``Omega_0``)."""
        Gi = ca.DM(Gam_inv)
        out = u
        for P, g in self.constraints(p_hat, centre):
            Gg = Gi @ g
            active = P > 0
            c = ca.fmin(1, ca.fmax(0, P / self.layer))
            # The denominator only matters where the bound is active (g != 0 there).
            out = out - c * ca.fmax(0, ca.dot(g, u)) * Gg / (ca.dot(g, Gg) + (1 - active))
        return out


def slotine_li_regressor(robot: Model, q: ca.SX, qd: ca.SX, qd_r: ca.SX, qdd_r: ca.SX) -> tuple[ca.SX, ca.SX]:
    """``(Y, tau_a)`` with ``Y p + tau_a = D(q, p) qdd_r + C(q, qd, p) qd_r + G(q, p) + F_j(qd, p)``
    for every ``p`` (C the Christoffel matrix, ``F_j`` the joint model's friction and offset
    at the measured ``qd``, ``joint_torque``): ``Y`` is the Jacobian in ``p`` of the
    right-hand side (automatic differentiation), ``tau_a`` the right-hand side at ``p = 0``,
    the armature torque ``A qdd_r`` (where the armature is not in ``p``).  ``ValueError``
    if the model is not linear in ``p``."""
    p = ca.SX.sym("p", as_robot(robot).n_params)
    f = robot.functions
    rhs = f["mass_matrix"](q, p) @ qdd_r + coriolis_product(robot, q, qd, qd_r, p) + f["gravity_vector"](q, p)
    rhs = rhs + joint_friction(robot, qd, p)
    Y = ca.jacobian(rhs, p)
    if ca.depends_on(Y, p):
        raise ValueError(f"the dynamics of model {robot.model!r} are not linear in its parameters p")
    return Y, ca.substitute(rhs, p, ca.DM.zeros(robot.n_params))


def momentum_regressors(robot: Model, q: ca.SX, qd: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """``(Y_M, m_a, Y_h, h_a)`` with ``D(q, p) qd = Y_M p + m_a`` (the momentum) and
    ``-C(q, qd, p)^T qd + G(q, p) + F_j(qd, p) = Y_h p + h_a``, so that ``D qdd + C qd + G +
    F_j = d/dt(Y_M p + m_a) + Y_h p + h_a`` (``D' = C + C^T``; ``F_j`` the joint model's
    friction and offset, ``joint_torque``): the dynamics without ``qdd``."""
    p = ca.SX.sym("p", as_robot(robot).n_params)
    f = robot.functions
    momentum = f["mass_matrix"](q, p) @ qd
    # -C^T qd = C qd - D' qd, without forming C.
    h = f["coriolis_vector"](q, qd, p) - ca.jtimes(momentum, q, qd) + f["gravity_vector"](q, p)
    h = h + joint_friction(robot, qd, p)
    zero = ca.DM.zeros(robot.n_params)
    Y_M, Y_h = ca.jacobian(momentum, p), ca.jacobian(h, p)
    if ca.depends_on(ca.vertcat(Y_M, Y_h), p):
        raise ValueError(f"the dynamics of model {robot.model!r} are not linear in its parameters p")
    return Y_M, ca.substitute(momentum, p, zero), Y_h, ca.substitute(h, p, zero)


@dataclasses.dataclass(frozen=True)
class _Common:
    Lam: np.ndarray
    K: np.ndarray
    Gam_p: np.ndarray
    pset: ParameterSet | None

    def gains(self) -> dict:
        g = {"Lambda": self.Lam, "K": self.K, "Gamma_p": self.Gam_p, "projection": self.pset is not None}
        if self.pset is not None:
            g.update(scales=self.pset.scales, radius=self.pset.radius, layer=self.pset.layer)
        return g


def _common(robot: Model, law: str, Lam, K, Gam_p, gamma_p, omega_p, radius, layer, projection) -> _Common:
    _check_rigid(robot)
    Lam, _, _ = gains(robot, Lam, law=law)
    K = default_K(robot, Lam) if K is None else spd_gain(K, robot.n_dof, "K")
    Gam_p = parameter_gain(robot, Gam_p, gamma_p, omega_p, law)
    if not isinstance(projection, (bool, np.bool_)):
        raise ValueError(f"projection must be True or False, got {projection!r}")
    pset = None
    if projection:
        radius = as_positive(_default(robot, "radius", radius), "radius")
        layer = as_positive(_default(robot, "layer", layer), "layer")
        if layer > 1:
            raise ValueError(f"layer must be in (0, 1], got {layer}")
        idx = _bounded(robot)
        off = Gam_p[idx].copy()
        off[np.arange(idx.size), idx] = 0.0
        if np.any(off != 0):
            raise ValueError(
                "Gamma_p must not couple a mass (or a joint's friction or armature) to another parameter "
                "(its rows of those must be diagonal) for the projection to keep them non-negative"
            )
        pset = ParameterSet(parameter_scales(robot), radius, layer, idx)
    elif radius is not None or layer is not None:
        raise ValueError("radius and layer set the projection; they need projection=True")
    return _Common(Lam, K, Gam_p, pset)


def _sliding(s: LawSymbols, Lam: np.ndarray):
    """``(s, qd_r, qdd_r)`` of the Slotine-Li reference velocity ``qd_r = qd_d - Lam e``."""
    L = ca.DM(Lam)
    e, ed = s.q - s.q_ref, s.qd - s.qd_ref
    return ed + L @ e, s.qd_ref - L @ e, s.qdd_ref - L @ ed


def _rate(c: _Common, p_hat, centre, w) -> ca.SX:
    """``Proj(-Gam_p^-1 w)`` (no projection: ``-Gam_p^-1 w``)."""
    Gam_inv = np.linalg.inv(c.Gam_p)
    u = -ca.DM(Gam_inv) @ w
    return u if c.pset is None else c.pset.project(p_hat, centre, u, Gam_inv)


def slotine_li_parameters(
    robot: Model,
    Lam: ArrayLike | None = None,
    K: ArrayLike | None = None,
    Gam_p: ArrayLike | None = None,
    *,
    gamma_p: float | None = None,
    omega_p: float | None = None,
    radius: float | None = None,
    layer: float | None = None,
    projection: bool = True,
) -> Controller:
    """Slotine-Li adaptive control of the inertial parameters.

    ``tau = Y(q, qd, qd_r, qdd_r) p_hat + A qdd_r - K s + J^T F`` and
    ``p_hat' = Proj(-Gam_p^-1 Y^T s)``; ``z = p_hat`` (``n_params``), ``z0`` the nominal
    ``p``; the ``p`` input is the projection centre.  The closed loop is
    ``D s' + C s + K s = Y p~`` and ``V = 1/2 s^T D s + 1/2 p~^T Gam_p p~`` gives
    ``V' = -s^T K s`` (``<=`` with the projection active) for constant ``p``.

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model.
    Lam : array_like, optional
        Lambda [1/s]: a number, ``n_dof`` diagonal entries or an ``(n_dof, n_dof)`` symmetric positive
        definite matrix; default the robot's (``robot.controller_defaults``; Eq. 65 for the paper's robot),
        else derived from the robot (:func:`~casadi_manip.control.defaults.default_gains`).
    K : array_like, optional
        The damping gain of ``-K s`` (a number, ``n_dof`` entries or a matrix; symmetric positive definite);
        default :func:`~casadi_manip.control.proven.default_K`, ``Lam^1/2 D(q_home) Lam^1/2``.
    Gam_p : array_like, optional
        Gamma_p, the parameter adaptation gain ``(n_params, n_params)``; default ``gamma_p S^-2``
        (:func:`parameter_gain`).
    gamma_p : float, optional
        The scale of the default ``Gam_p`` [J]; default :func:`default_gamma_p`.
    omega_p : float, optional
        The adaptation frequency [rad/s] that sizes the default ``gamma_p`` (``PARAMETER_GAINS``: 200).
    radius : float, optional
        Radius of the projection set of ``p_hat`` (relative units of ``S``; default 2).
    layer : float, optional
        Boundary layer of the projection, in (0, 1] (default 0.1).
    projection : bool
        Keep ``p_hat`` in the projection set (default True); ``radius`` and ``layer`` need it.
    """
    c = _common(robot, "slotine_li_parameters", Lam, K, Gam_p, gamma_p, omega_p, radius, layer, projection)
    s = law_symbols(robot, n_z=robot.n_params)
    sliding, qd_r, qdd_r = _sliding(s, c.Lam)
    Y, tau_a = slotine_li_regressor(robot, s.q, s.qd, qd_r, qdd_r)
    J = robot.functions["wrench_jacobian"](s.q)
    tau = Y @ s.z + tau_a - ca.DM(c.K) @ sliding + J.T @ s.F
    fn = s.function("slotine_li_parameters", tau, _rate(c, s.z, s.p, Y.T @ sliding), s.F)
    return Controller(
        "slotine_li_parameters", fn, c.gains(), robot.inertial_parameters(), robot.inertial_parameters()
    )


def composite(
    robot: Model,
    Lam: ArrayLike | None = None,
    K: ArrayLike | None = None,
    Gam_p: ArrayLike | None = None,
    *,
    gamma_p: float | None = None,
    omega_p: float | None = None,
    lambda_f: float | None = None,
    R: ArrayLike | None = None,
    kappa: float | None = None,
    nu: float | None = None,
    radius: float | None = None,
    layer: float | None = None,
    projection: bool = True,
) -> Controller:
    """Composite adaptation: the tracking error and the filtered-torque prediction error.

    With the first-order filter ``x_f' = lambda_f (x - x_f)`` the controller keeps
    ``Phi' = lambda_f (lambda_f Y_M - Y_h - Phi)`` (``n x n_params``) and
    ``T' = lambda_f (tau - J^T F + lambda_f m_a - h_a - T)`` (``n``)
    (:func:`momentum_regressors`), so that the filtered regressor ``W = lambda_f Y_M - Phi``
    obeys ``W p = T - lambda_f m_a`` along every run: ``eps = W p_hat + lambda_f m_a - T =
    W p~`` is the prediction error of the filtered torque, measured without ``qdd``.
    ``tau`` is that of :func:`slotine_li_parameters`;
    ``p_hat' = Proj(-Gam_p^-1 (Y^T s + W^T R eps / m^2))`` with
    ``m^2 = 1 + tr(R W Gam_p^-1 W^T) / nu`` (the prediction term's rates stay below ``nu``),
    and ``V' = -s^T K s - eps^T R eps / m^2`` for constant ``p``.  ``R`` defaults to
    ``kappa K^-1``.

    ``z = (p_hat, vec(Phi), T)`` (``Phi`` column-major).  ``z0 = (p, 0, 0)`` is exact for
    a robot that starts at rest; otherwise use :func:`composite_z0`.

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model.
    Lam : array_like, optional
        Lambda [1/s]: a number, ``n_dof`` diagonal entries or an ``(n_dof, n_dof)`` symmetric positive
        definite matrix; default the robot's (``robot.controller_defaults``; Eq. 65 for the paper's robot),
        else derived from the robot (:func:`~casadi_manip.control.defaults.default_gains`).
    K : array_like, optional
        The damping gain of ``-K s`` (a number, ``n_dof`` entries or a matrix; symmetric positive definite);
        default :func:`~casadi_manip.control.proven.default_K`, ``Lam^1/2 D(q_home) Lam^1/2``.
    Gam_p : array_like, optional
        Gamma_p, the parameter adaptation gain ``(n_params, n_params)``; default ``gamma_p S^-2``
        (:func:`parameter_gain`).
    gamma_p : float, optional
        The scale of the default ``Gam_p`` [J]; default :func:`default_gamma_p`.
    omega_p : float, optional
        The adaptation frequency [rad/s] that sizes the default ``gamma_p`` (``PARAMETER_GAINS``: 200).
    lambda_f : float, optional
        Bandwidth of the first-order filters [1/s] (default 10).
    R : array_like, optional
        Weight of the prediction error (``n_dof x n_dof``); default ``kappa K^-1``.
    kappa : float, optional
        Scale of the default ``R`` (default 1; not with ``R``).
    nu : float, optional
        Cap on the rates of the prediction term [1/s] (default 100).
    radius : float, optional
        Radius of the projection set of ``p_hat`` (relative units of ``S``; default 2).
    layer : float, optional
        Boundary layer of the projection, in (0, 1] (default 0.1).
    projection : bool
        Keep ``p_hat`` in the projection set (default True); ``radius`` and ``layer`` need it.
    """
    c = _common(robot, "composite", Lam, K, Gam_p, gamma_p, omega_p, radius, layer, projection)
    lam_f = as_positive(_default(robot, "lambda_f", lambda_f, "composite"), "lambda_f")
    if R is not None and kappa is not None:
        raise ValueError("give R or kappa, not both")
    R = (
        as_positive(_default(robot, "kappa", kappa), "kappa") * np.linalg.inv(c.K)
        if R is None
        else spd_gain(R, robot.n_dof, "R")
    )
    nu = as_positive(_default(robot, "nu", nu, "composite"), "nu")
    n, n_p = robot.n_dof, robot.n_params
    s = law_symbols(robot, n_z=n_p + n * n_p + n)
    p_hat, Phi, T = s.z[:n_p], ca.reshape(s.z[n_p : n_p + n * n_p], n, n_p), s.z[n_p + n * n_p :]
    sliding, qd_r, qdd_r = _sliding(s, c.Lam)
    Y, tau_a = slotine_li_regressor(robot, s.q, s.qd, qd_r, qdd_r)
    Y_M, m_a, Y_h, h_a = momentum_regressors(robot, s.q, s.qd)
    JtF = robot.functions["wrench_jacobian"](s.q).T @ s.F
    tau_p = Y @ p_hat + tau_a - ca.DM(c.K) @ sliding  # tau - J^T F
    W = lam_f * Y_M - Phi
    eps = W @ p_hat + lam_f * m_a - T
    # m^2 = 1 + tr(R W Gam_p^-1 W^T) / nu bounds the rates of the prediction term by nu.
    m2 = 1 + ca.trace(ca.DM(R) @ W @ ca.DM(np.linalg.inv(c.Gam_p)) @ W.T) / nu
    p_dot = _rate(c, p_hat, s.p, Y.T @ sliding + W.T @ ca.DM(R) @ eps / m2)
    Phi_dot = lam_f * (lam_f * Y_M - Y_h - Phi)
    T_dot = lam_f * (tau_p + lam_f * m_a - h_a - T)
    zdot = ca.vertcat(p_dot, ca.vec(Phi_dot), T_dot)
    fn = s.function("composite", tau_p + JtF, zdot, s.F)
    p0 = robot.inertial_parameters()
    return Controller(
        "composite",
        fn,
        {**c.gains(), "lambda_f": lam_f, "R": R, "nu": nu},
        np.concatenate([p0, np.zeros(n * n_p + n)]),
        p0,
    )


def composite_z0(
    robot: Model, ctrl: Controller, q0: ArrayLike, qd0: ArrayLike, p_hat0: ArrayLike | None = None
) -> np.ndarray:
    """The composite law's initial state for a start at ``(q0, qd0)``: ``Phi(0) =
    lambda_f Y_M(q0, qd0)``, ``T(0) = lambda_f m_a(q0, qd0)``, which make ``W(0) = 0``
    and ``eps = W p~`` hold from ``t = 0``; ``p_hat(0)`` defaults to the nominal ``p``."""
    as_robot(robot)
    if as_instance(ctrl, Controller, "ctrl").name != "composite":
        raise ValueError(f"composite_z0 is for the composite law, got {ctrl.name!r}")
    n = robot.n_dof
    q0, qd0 = as_vector(q0, n, "q0"), as_vector(qd0, n, "qd0")
    p_hat0 = ctrl.z0[: robot.n_params] if p_hat0 is None else as_vector(p_hat0, robot.n_params, "p_hat0")
    q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
    Y_M, m_a, _, _ = momentum_regressors(robot, q, qd)
    Y_M0, m_a0 = (np.array(v) for v in ca.Function("m", [q, qd], [Y_M, m_a])(q0, qd0))
    lam_f = ctrl.gains["lambda_f"]
    return np.concatenate([p_hat0, (lam_f * Y_M0).ravel(order="F"), lam_f * m_a0.ravel()])


def combined(
    robot: Model,
    Lam: ArrayLike | None = None,
    K: ArrayLike | None = None,
    Gam_p: ArrayLike | None = None,
    Gam: ArrayLike | None = None,
    F_hat0: ArrayLike | None = None,
    *,
    gamma_p: float | None = None,
    omega_p: float | None = None,
    radius: float | None = None,
    layer: float | None = None,
    projection: bool = True,
) -> Controller:
    """Payload and wrench adapted together.

    ``tau = Y p_hat + A qdd_r - K s + J^T F_hat``, ``p_hat' = Proj(-Gam_p^-1 Y^T s)``,
    ``F_hat' = -Gam^-1 J s``; ``z = (p_hat, F_hat)``, ``z0 = (p, F_hat0)``; the wrench input
    ``F`` is unused.  The closed loop is ``D s' + C s + K s = Y p~ + J^T F~`` and
    ``V = 1/2 s^T D s + 1/2 p~^T Gam_p p~ + 1/2 F~^T Gam F~`` gives ``V' = -s^T K s``
    for constant ``p`` and ``F``.  ``Gam`` and ``F_hat0`` default as for
    :func:`~casadi_manip.control.proven.slotine_li`.

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model.
    Lam : array_like, optional
        Lambda [1/s]: a number, ``n_dof`` diagonal entries or an ``(n_dof, n_dof)`` symmetric positive
        definite matrix; default the robot's (``robot.controller_defaults``; Eq. 65 for the paper's robot),
        else derived from the robot (:func:`~casadi_manip.control.defaults.default_gains`).
    K : array_like, optional
        The damping gain of ``-K s`` (a number, ``n_dof`` entries or a matrix; symmetric positive definite);
        default :func:`~casadi_manip.control.proven.default_K`, ``Lam^1/2 D(q_home) Lam^1/2``.
    Gam_p : array_like, optional
        Gamma_p, the parameter adaptation gain ``(n_params, n_params)``; default ``gamma_p S^-2``
        (:func:`parameter_gain`).
    Gam : array_like, optional
        Gamma, the wrench adaptation gain of ``F_hat' = -Gam^-1 J s``: a number, ``n_wrench`` (6 per tool)
        diagonal entries or an ``(n_wrench, n_wrench)`` symmetric positive definite matrix; default as ``Lam``.
    F_hat0 : array_like, shape (n_wrench,), optional
        The initial wrench estimate ``z0`` [N, N m], 6 per tool; default as ``Lam``.
    gamma_p : float, optional
        The scale of the default ``Gam_p`` [J]; default :func:`default_gamma_p`.
    omega_p : float, optional
        The adaptation frequency [rad/s] that sizes the default ``gamma_p`` (``PARAMETER_GAINS``: 200).
    radius : float, optional
        Radius of the projection set of ``p_hat`` (relative units of ``S``; default 2).
    layer : float, optional
        Boundary layer of the projection, in (0, 1] (default 0.1).
    projection : bool
        Keep ``p_hat`` in the projection set (default True); ``radius`` and ``layer`` need it.
    """
    c = _common(robot, "combined", Lam, K, Gam_p, gamma_p, omega_p, radius, layer, projection)
    _, Gam, F_hat0 = gains(robot, c.Lam, Gam, F_hat0, law="combined")
    n_p = robot.n_params
    s = law_symbols(robot, n_z=n_p + robot.n_wrench)
    p_hat, F_hat = s.z[:n_p], s.z[n_p:]
    sliding, qd_r, qdd_r = _sliding(s, c.Lam)
    Y, tau_a = slotine_li_regressor(robot, s.q, s.qd, qd_r, qdd_r)
    J = robot.functions["wrench_jacobian"](s.q)
    tau = Y @ p_hat + tau_a - ca.DM(c.K) @ sliding + J.T @ F_hat
    zdot = ca.vertcat(_rate(c, p_hat, s.p, Y.T @ sliding), -ca.DM(np.linalg.inv(Gam)) @ J @ sliding)
    fn = s.function("combined", tau, zdot, F_hat)
    p0 = robot.inertial_parameters()
    return Controller("combined", fn, {**c.gains(), "Gamma": Gam}, np.concatenate([p0, F_hat0]), p0)
