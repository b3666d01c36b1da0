"""Default gains derived from the robot: a stated bandwidth and damping at its home
configuration, checked against the fixed-step (RK4) closed loop at the control period.

The rule (docs/controllers.md, "Default gains"), for a robot that brings no
``controller_defaults`` of its own, with ``D = D(q_home)`` its mass matrix at home (the
joint armatures, rotor inertias reflected through the gears, on its diagonal) and ``J``
the wrench Jacobian there:

* ``Lambda = omega_n I`` with the bandwidth ``omega_n =`` :data:`BANDWIDTH` (20 rad/s): Eq. 43
  gives ``e'' + 2 Lambda e' + Lambda^2 e = 0``, a double pole at ``-omega_n``: natural
  frequency ``omega_n``, damping 1.
* ``K = Lambda^1/2 D Lambda^1/2`` (:func:`damping_gain`; ``omega_n D`` for the default
  Lambda): the Slotine-Li sliding variable obeys ``D s' = -K s``, so ``s`` decays at exactly
  ``omega_n`` on every joint at home, a light wrist as fast as a heavy shoulder, and
  ``e`` again has a double pole at ``-omega_n``.  (``Lambda diag(D)``, the former rule,
  ignores the coupling of ``D``: on a 7-joint arm with a light wrist ``D^-1 K`` had modes up
  to 1550 rad/s.)
* ``Gamma = (A + delta I) / omega_F^2`` (:func:`wrench_gain`) with ``A = J D^-1 J^T`` for the
  updates ``F_hat' = -Gamma^-1 J s`` (``J D^-2 J^T`` for ``adaptive_dinv``'s
  ``-Gamma^-1 J D^-1 s``) and ``delta =`` :data:`REGULARIZATION` ``lambda_max(A)``: each
  wrench direction that ``J`` sees exchanges with ``s`` as ``mu^2 + omega_n mu + omega_F^2
  = 0`` with ``omega_F = omega_n / (2 zeta_F)`` at most, damping ``zeta_F =``
  :data:`ADAPTATION_DAMPING` (0.5: ``omega_F = 20`` rad/s).
* ``K_O = 5 omega_n`` (100 1/s), the observer's bandwidth; the parameter laws' ``omega_p``
  (200 rad/s, which sizes ``Gamma_p``), filter ``lambda_f`` (10 1/s) and rate cap ``nu``
  (100 1/s) of :data:`~casadi_manip.control.parameter_adaptive.PARAMETER_GAINS`.

Then the step: the closed loop linearised at rest at home (:func:`linearisation`) has the
eigenvalues ``lambda_i``; RK4 at the step ``h`` is stable when every ``h lambda_i`` lies in
its stability region, i.e. ``h |lambda_i| <= r(arg lambda_i)`` (:func:`rk4_radius`: 2.785 on
the negative real axis, 2.828 on the imaginary one, 2.62 to 2.96 between).  The defaults
must leave the margin :data:`STEP_MARGIN` (2): stable up to twice the control period ``dt``
(1 ms by default).
Every rate above scales with one factor ``c`` (``Lambda``, ``K``, ``K_O``, ``omega_p``,
``lambda_f``, ``nu`` as ``c``; ``Gamma`` as ``c^-2``: :func:`scale_gains`), and so does the
whole spectrum; if the margin is not met, ``c`` is the largest factor that meets it
(:func:`step_limit`), else 1.  With these rates the fastest designed mode is about 200 rad/s
(the parameter adaptation), whose step limit is about 14 ms: ``c = 1`` up to ``dt`` of about
7 ms, on every robot.

A robot that brings its own ``controller_defaults`` (the paper's: Eqs. 65-66) keeps them and
the former rules for the rest (``GENERIC_GAINS``, ``K = Lambda diag(D(q_home))``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from .._checks import as_choice, as_instance, as_positive, real_array
from ..model.dynamics import interleave
from .base import GENERIC_GAINS, as_robot, spd_gain

if TYPE_CHECKING:
    from ..model.dynamics import Model

__all__ = [
    "ADAPTATION_DAMPING",
    "BANDWIDTH",
    "CONTROL_PERIOD",
    "DERIVED",
    "GAIN_RATES",
    "OBSERVER_RATIO",
    "REGULARIZATION",
    "STEP_MARGIN",
    "damping_gain",
    "default_gains",
    "linearisation",
    "rk4_radius",
    "scale_gains",
    "step_limit",
    "wrench_gain",
]

#: ``omega_n`` [rad/s]: the natural frequency of the error dynamics of every default (damping 1).
BANDWIDTH = 20.0
#: ``zeta_F``: the damping of the wrench adaptation, ``omega_F = omega_n / (2 zeta_F)``.
ADAPTATION_DAMPING = 0.5
#: ``K_O = OBSERVER_RATIO omega_n``: the momentum observer's bandwidth [1/s].
OBSERVER_RATIO = 5.0
#: ``delta / lambda_max(A)`` of :func:`wrench_gain`: keeps ``Gamma`` positive definite where
#: ``J`` sees no wrench (fewer joints than 6, a tool on the base).
REGULARIZATION = 1e-3
#: The defaults keep the linearised fixed-step loop stable up to this many control periods.
STEP_MARGIN = 2.0
#: The control period [s] the defaults are checked at: the bundle's default ``--dt``.
CONTROL_PERIOD = 1e-3
#: How each gain (by the laws' keyword names) scales with the bandwidth factor ``c`` of
#: :func:`scale_gains`: ``gain * c**power``.  A rate scales as ``c``; an adaptation gain
#: ``Gamma`` as ``c^-2`` (its inverse times ``J D^-1 J^T`` is a squared frequency); ``R``, a
#: weight of ``K^-1``, as ``c^-1``.  Other gains (``F_hat0``, ``radius``, ...) do not scale.
GAIN_RATES = {
    "Lam": 1,
    "K": 1,
    "K_O": 1,
    "omega_p": 1,
    "lambda_f": 1,
    "nu": 1,
    "Gam": -2,
    "Gam_p": -2,
    "gamma_p": -2,
    "R": -1,
}
#: The gains :func:`default_gains` derives, by the names of ``robot.controller_defaults``
#: (and ``GENERIC_GAINS``), with their keyword names in the laws.
DERIVED = {
    "Lambda": "Lam",
    "Gamma": "Gam",
    "K_O": "K_O",
    "omega_p": "omega_p",
    "lambda_f": "lambda_f",
    "nu": "nu",
}
#: A mode whose eigenvalue is this small relative to the fastest is neutral (an unidentified
#: parameter or wrench direction): any step maps it to about 1, it sets no step limit.
_NEUTRAL = 1e-6
_LAWS_F = ("adaptive", "adaptive_dinv", "slotine_li", "combined")  # adapt a wrench estimate
_LAWS_P = ("slotine_li_parameters", "composite", "combined")  # adapt the parameters
_LAWS_SL = ("slotine_li", *_LAWS_P)  # the Slotine-Li structure: D s' = -K s + ...


def _laws() -> tuple[str, ...]:
    from .registry import CONTROLLERS  # the registry imports every law

    return tuple(CONTROLLERS)


def _home(robot: Model) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(q_home, D(q_home), J(q_home))``."""
    q = np.asarray(robot.q_home, dtype=float)
    return q, np.asarray(robot.mass_matrix(q), dtype=float), np.array(robot.functions["wrench_jacobian"](q))


def _sqrtm(S: np.ndarray) -> np.ndarray:
    w, V = np.linalg.eigh(0.5 * (S + S.T))
    return (V * np.sqrt(np.maximum(w, 0.0))) @ V.T


def damping_gain(robot: Model, Lam: ArrayLike) -> np.ndarray:
    """The default ``K`` of the Slotine-Li laws for the gain ``Lam``.

    ``K = Lam^1/2 D(q_home) Lam^1/2`` (symmetric positive definite), so that for
    ``Lam = omega I`` the sliding variable of ``D s' = -K s`` decays at ``omega`` on every
    joint at home; for a robot that brings its own ``controller_defaults`` (the paper's),
    the former ``Lam diag(D(q_home))`` (Eq. 62's configuration for the paper's robot).

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model.
    Lam : array_like
        Lambda [1/s]: a number, ``n_dof`` diagonal entries or an ``(n_dof, n_dof)`` matrix.
    """
    as_robot(robot)
    Lam = spd_gain(Lam, robot.n_dof, "Lambda")
    _, D, _ = _home(robot)
    if getattr(robot, "controller_defaults", {}):
        return np.diag(np.diag(Lam) * np.diag(D))
    root = _sqrtm(Lam)
    K = root @ D @ root
    return 0.5 * (K + K.T)


def wrench_gain(A: ArrayLike, omega: float) -> np.ndarray:
    """``Gamma = (A + delta I) / omega^2`` with ``delta = REGULARIZATION lambda_max(A)`` (1 if
    ``A = 0``), so that ``Gamma^-1 A`` has its eigenvalues in ``[0, omega^2)``.

    Parameters
    ----------
    A : array_like, shape (m, m)
        The symmetric positive semidefinite coupling, ``J D^-1 J^T`` or ``J D^-2 J^T``.
    omega : float
        The adaptation frequency ``omega_F`` [rad/s].
    """
    M = np.asarray(real_array(A, "A"), dtype=float)
    if M.ndim != 2 or M.shape[0] != M.shape[1]:
        raise ValueError(f"A must be a square matrix, got shape {M.shape}")
    omega = as_positive(omega, "omega")
    M = 0.5 * (M + M.T)
    top = float(np.linalg.eigvalsh(M).max()) if M.size else 0.0
    delta = REGULARIZATION * top if top > 0 else 1.0
    return (M + delta * np.eye(M.shape[0])) / omega**2


def _coupling(robot: Model, law: str) -> np.ndarray:
    """``A`` of the law's wrench update at home: ``J D^-1 J^T``, or ``J D^-2 J^T`` for
    ``adaptive_dinv``."""
    _, D, J = _home(robot)
    X = np.linalg.solve(D, J.T)  # D^-1 J^T
    return X.T @ X if law == "adaptive_dinv" else J @ X


def _derived_names(law: str) -> tuple[str, ...]:
    """The keyword names of the gains :func:`default_gains` derives for ``law``."""
    if law == "feedforward":
        return ()
    return (
        "Lam",
        *(("Gam",) if law in _LAWS_F else ()),
        *(("K_O",) if law == "momentum_observer" else ()),
        *(("omega_p",) if law in _LAWS_P else ()),
        *(("lambda_f", "nu") if law == "composite" else ()),
    )


def _design(robot: Model, law: str) -> dict:
    """The derived gains before the step check, by keyword name."""
    from .parameter_adaptive import PARAMETER_GAINS

    n = robot.n_dof
    value = {
        "Lam": lambda: BANDWIDTH * np.eye(n),
        "Gam": lambda: wrench_gain(_coupling(robot, law), BANDWIDTH / (2 * ADAPTATION_DAMPING)),
        "K_O": lambda: OBSERVER_RATIO * BANDWIDTH * np.eye(n),
        "omega_p": lambda: PARAMETER_GAINS["omega_p"],
        "lambda_f": lambda: PARAMETER_GAINS["lambda_f"],
        "nu": lambda: PARAMETER_GAINS["nu"],
    }
    return {name: value[name]() for name in _derived_names(law)}


def scale_gains(gains: dict, c: float) -> dict:
    """``gains`` (keyword names of the laws) with every rate scaled by ``c``: each entry times
    ``c ** GAIN_RATES[name]`` (:data:`GAIN_RATES`; other entries unchanged).  The spectrum of
    the linearised closed loop scales with ``c``, so the stable step scales with ``1 / c``.

    Parameters
    ----------
    gains : dict
        Gains by keyword name (``Lam``, ``K``, ``Gam``, ...).
    c : float
        The factor, positive.
    """
    as_instance(gains, dict, "gains")
    c = as_positive(c, "c")
    out = {}
    for name, value in gains.items():
        power = GAIN_RATES.get(name, 0)
        if power == 0 or isinstance(value, bool):
            out[name] = value
            continue
        scaled = np.asarray(value, dtype=float) * c**power
        out[name] = float(scaled) if scaled.ndim == 0 else scaled
    return out


def _full_gains(robot: Model, law: str, gains: dict) -> dict:
    """Every gain the linearisation needs (``Lam``, ``K``, ``Gam``, ``Gam_p``, ``K_O``,
    ``lambda_f``, ``nu``, ``R``), from ``gains`` (keyword names) and the laws' own defaults."""
    from .parameter_adaptive import PARAMETER_GAINS, default_gamma_p, parameter_scales

    n = robot.n_dof
    g = dict(gains)
    Lam = spd_gain(g.get("Lam", GENERIC_GAINS["Lambda"]), n, "Lambda")
    out: dict[str, Any] = {"Lam": Lam}
    if law in _LAWS_SL:
        out["K"] = spd_gain(g["K"], n, "K") if "K" in g else damping_gain(robot, Lam)
    if law in _LAWS_F:
        out["Gam"] = spd_gain(g.get("Gam", GENERIC_GAINS["Gamma"]), robot.n_wrench, "Gamma")
    if law == "momentum_observer":
        out["K_O"] = spd_gain(g.get("K_O", GENERIC_GAINS["K_O"]), n, "K_O")
    if law in _LAWS_P:
        if "Gam_p" in g:
            out["Gam_p"] = spd_gain(g["Gam_p"], robot.n_params, "Gamma_p")
        else:
            gamma_p = g.get("gamma_p")
            if gamma_p is None:
                gamma_p = default_gamma_p(robot, g.get("omega_p", PARAMETER_GAINS["omega_p"]))
            out["Gam_p"] = np.diag(gamma_p / parameter_scales(robot) ** 2)
    if law == "composite":
        out["lambda_f"] = float(g.get("lambda_f", PARAMETER_GAINS["lambda_f"]))
        out["nu"] = float(g.get("nu", PARAMETER_GAINS["nu"]))
        out["R"] = (
            spd_gain(g["R"], n, "R")
            if "R" in g
            else float(g.get("kappa", PARAMETER_GAINS["kappa"])) * np.linalg.inv(out["K"])
        )
    return out


def linearisation(robot: Model, law: str, gains: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The closed loop of ``law`` linearised at rest at ``q_home``, on a constant reference there,
    with no wrench and the plant equal to the model: ``(A, extra)``, ``x' = A x`` and the
    eigenvalues ``extra`` of the states that do not couple (the composite law's filters).

    The state is ``x = (e, e', F~, y, r)`` (the parts the law has), ``y = Y p~`` the torque of
    the parameter error (its other directions, ``Y p~ = 0``, are neutral: they set no step):

    * Eq. 43 (``feedback_linearization``, ``impedance``, ``adaptive``, ``adaptive_dinv``,
      ``momentum_observer``): ``e'' = -2 Lam e' - Lam^2 e + D^-1 J^T F~ - D^-1 r``;
    * Slotine-Li (``slotine_li`` and the parameter laws), ``s = e' + Lam e``:
      ``e'' = -Lam e' + D^-1 (-K s + J^T F~ + Y p~)``;
    * ``F~' = -Gam^-1 J s`` (``-Gam^-1 J D^-1 s`` for ``adaptive_dinv``);
    * ``p~' = -Gam_p^-1 (Y^T s + W^T R W p~ / m^2)`` (the prediction term for ``composite``
      only, with ``W = Y`` and ``m^2 = 1 + tr(R W Gam_p^-1 W^T) / nu``), so
      ``y' = -Y Gam_p^-1 Y^T (s + R y / m^2)``, with ``Y`` the regressor that sizes
      ``Gamma_p``, at rest under the joint acceleration ``A_REF`` (gravity and inertia,
      larger than at rest: the check is conservative);
    * ``r' = -K_O r`` (the observer's residual);
    * ``feedforward``: ``e'' = -D^-1 dG/dq e``, the plant itself.

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model.
    law : str
        A name of the control registry.
    gains : dict, optional
        Gains by the law's keyword names; the others are the law's defaults
        (:func:`default_gains` at :data:`CONTROL_PERIOD`).
    """
    as_robot(robot)
    law = as_choice(law, "law", _laws())
    if gains is not None and not isinstance(gains, dict):
        raise ValueError(f"gains must be a dict of gains by keyword name, got {type(gains).__name__}")
    return _linearisation(robot, law, {**default_gains(robot, law), **(gains or {})})


def _linearisation(robot: Model, law: str, given: dict) -> tuple[np.ndarray, np.ndarray]:
    q, D, J = _home(robot)
    n, m = robot.n_dof, J.shape[0]
    Dinv = np.linalg.inv(D)
    blocks = ["e", "v"]
    if law in _LAWS_F:
        blocks.append("f")
    if law in _LAWS_P:
        blocks.append("p")
    if law == "momentum_observer":
        blocks.append("r")
    sizes = {"e": n, "v": n, "f": m, "p": n, "r": n}
    start = np.cumsum([0] + [sizes[b] for b in blocks])
    at = {b: slice(int(start[i]), int(start[i + 1])) for i, b in enumerate(blocks)}
    A = np.zeros((int(start[-1]), int(start[-1])))
    e, v = at["e"], at["v"]
    A[e, v] = np.eye(n)
    extra = np.zeros(0)
    if law == "feedforward":
        # the plant at rest at q, held by its inverse dynamics there: qdd = -D^-1 dG/dq e, the
        # model's own linearization
        zero = np.zeros(n)
        A[v, e] = robot.linearize(interleave(q, zero), robot.inverse_dynamics(q, zero, zero))[0][1::2, 0::2]
        return A, extra
    g = _full_gains(robot, law, given)
    Lam = g["Lam"]
    # s = S x with S = [Lam, I, 0, ...]
    S = np.zeros((n, A.shape[0]))
    S[:, e], S[:, v] = Lam, np.eye(n)
    if law in _LAWS_SL:
        A[v, v] += -Lam
        A[v, :] += -Dinv @ g["K"] @ S
    else:
        A[v, e] += -Lam @ Lam
        A[v, v] += -2 * Lam
    if "f" in at:
        A[v, at["f"]] = Dinv @ J.T
        w = Dinv @ S if law == "adaptive_dinv" else S
        A[at["f"], :] = -np.linalg.solve(g["Gam"], J @ w)
    if "r" in at:
        A[v, at["r"]] = -Dinv
        A[at["r"], at["r"]] = -g["K_O"]
    if "p" in at:
        # y = Y p~ carries every mode of p~ that is not neutral (p~ in the null space of Y):
        # y' = -M (s + R y / m^2), M = Y Gam_p^-1 Y^T, the prediction term for composite only.
        Y = _sizing_regressor(robot, q)
        M = Y @ np.linalg.solve(g["Gam_p"], Y.T)
        A[v, at["p"]] = Dinv
        A[at["p"], :] = -M @ S
        if law == "composite":
            m2 = 1 + np.trace(g["R"] @ M) / g["nu"]
            A[at["p"], at["p"]] += -M @ g["R"] / m2
            extra = np.full(2, -g["lambda_f"])
    return A, extra


def _sizing_regressor(robot: Model, q: np.ndarray) -> np.ndarray:
    from .parameter_adaptive import A_REF

    n = robot.n_dof
    return np.asarray(robot.regressor(q, np.zeros(n), np.full(n, A_REF)), dtype=float)


def _rk4_amplification(z: np.ndarray) -> np.ndarray:
    return np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)


def rk4_radius(angle: ArrayLike) -> np.ndarray:
    """``r(theta)``: how far the stability region of classical RK4 reaches from the origin along
    the ray of angle ``theta`` (the first ``r`` with ``|R(r e^{i theta})| = 1``, ``R(z) = 1 + z +
    z^2/2 + z^3/6 + z^4/24``), for ``|theta|`` in ``[pi/2, pi]`` (the left half-plane; a smaller
    one is taken as ``pi/2``, the imaginary axis): 2.785 on the negative real axis, 2.828 on
    the imaginary one, from 2.62 to 2.96 between them.  To about 1e-12.

    Parameters
    ----------
    angle : array_like
        The angles [rad].
    """
    theta = np.clip(np.abs(real_array(angle, "angle")), np.pi / 2, np.pi).ravel()
    direction = np.exp(1j * theta)
    grid = np.linspace(0.0, 3.5, 701)[1:]  # the region lies within |z| < 3.5
    outside = _rk4_amplification(direction[:, None] * grid[None, :]) > 1 + 1e-12
    first = np.argmax(outside, axis=1)  # the first grid point outside
    hi = grid[first]
    lo = np.where(first > 0, grid[np.maximum(first - 1, 0)], 0.0)
    for _ in range(45):
        mid = 0.5 * (lo + hi)
        good = _rk4_amplification(direction * mid) <= 1 + 1e-12
        lo, hi = np.where(good, mid, lo), np.where(good, hi, mid)
    return lo.reshape(np.shape(angle))


def step_limit(eigenvalues: ArrayLike) -> float:
    """The largest step ``h`` at which RK4 keeps every mode of a linear system: ``min_i
    r(arg lambda_i) / |lambda_i|`` (:func:`rk4_radius`) over its eigenvalues ``lambda_i``, the
    neutral ones (``|lambda_i|`` at most 1e-6 of the largest: unidentified directions, which
    any step maps to about 1) left out; ``inf`` if none is left.  An unstable mode
    (``Re lambda > 0``, an unstable plant) counts with the radius of the imaginary axis: the
    step then resolves it, the instability being the loop's own.

    Parameters
    ----------
    eigenvalues : array_like
        The eigenvalues of the continuous linearisation (complex).
    """
    kind = None if isinstance(eigenvalues, np.ma.MaskedArray) else np.asarray(eigenvalues).dtype.kind
    if kind is None or kind not in "biufc":
        raise ValueError(f"eigenvalues must be numbers (complex or real), got {eigenvalues!r:.60}")
    lam = np.asarray(eigenvalues, dtype=complex).ravel()
    if not np.all(np.isfinite(lam)):
        raise ValueError("eigenvalues must be finite")
    size = np.abs(lam)
    keep = size > _NEUTRAL * max(size.max(initial=0.0), 1e-300)
    if not np.any(keep):
        return float("inf")
    return float(np.min(rk4_radius(np.angle(lam[keep])) / size[keep]))


def default_gains(robot: Model, law: str, dt: float = CONTROL_PERIOD) -> dict:
    """The default rate gains of ``law`` for ``robot``, by the law's keyword names (``Lam``,
    ``Gam``, ``K_O``, ``omega_p``, ``lambda_f``, ``nu``; ``K`` and ``Gam_p`` follow from them).

    For a robot without ``controller_defaults``: the gains of the module's rule at the stated
    bandwidth, scaled by the largest ``c <= 1`` (:func:`scale_gains`) for which the closed loop
    linearised at home (:func:`linearisation`) stays stable under RK4 up to ``STEP_MARGIN dt``
    (:func:`step_limit`).  For a robot with them (the paper's): its own, and ``GENERIC_GAINS``
    and ``PARAMETER_GAINS`` for the rest, not scaled.

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model.
    law : str
        A name of the control registry.
    dt : float
        The control period [s] (default :data:`CONTROL_PERIOD`, 1 ms).

    Returns
    -------
    dict
        The gains by keyword name; ``{}`` for ``feedforward``, which has none.

    Examples
    --------
    >>> import casadi_manip as cm
    >>> robot = cm.Robot.from_dh([dict(a=0.5, alpha=0.0, d=0.0)] * 2, masses=[1.0, 1.0])
    >>> sorted(default_gains(robot, "slotine_li"))
    ['Gam', 'Lam']
    """
    as_robot(robot)
    law = as_choice(law, "law", _laws())
    dt = as_positive(dt, "dt")
    own = getattr(robot, "controller_defaults", {})
    if own:
        from .parameter_adaptive import PARAMETER_GAINS

        names = {k: n for n, k in DERIVED.items()}
        return {
            k: own.get(names[k], {**GENERIC_GAINS, **PARAMETER_GAINS}[names[k]]) for k in _derived_names(law)
        }
    design = _design(robot, law)
    if not design:
        return design
    A, extra = _linearisation(robot, law, design)
    limit = step_limit(np.concatenate([np.linalg.eigvals(A), extra]))
    c = min(1.0, limit / (STEP_MARGIN * dt))
    return design if c == 1.0 else scale_gains(design, c)
