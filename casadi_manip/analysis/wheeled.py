"""Controllability of a robot on a wheeled base (:class:`~casadi_manip.model.wheeled.WheeledRobot`):
the linear test and the Lie-bracket ranks side by side.

A wheeled base's own question is the classic one the linear test cannot answer: at rest, the
linearization of a differential drive cannot move the base sideways (its ``A`` and ``B`` only
reach the directions the wheels roll in), yet the robot reaches every pose (a bracket of the
"drive" and "turn" fields is the sideways direction).  Three answers are computed:

* **linear**: the rank of the controllability matrix of the reduced dynamics' linearization at
  ``(q0, nu0, tau0)`` (:func:`~casadi_manip.analysis.controllability.controllability`);
* **kinematic Lie rank**: the drift-free system ``qdot = G(q) nu``, the pseudo-velocities as
  inputs (:func:`~casadi_manip.analysis.lie.lie_rank`): does the base and arm reach every
  configuration near ``q0``;
* **dynamic Lie rank**: the reduced dynamics ``(q, nu)' = (G nu, nudot(q, nu, 0)) + (0, Mr^-1 Br)
  tau`` with drift: local accessibility of the mechanical system.

The state they use is ``(q, nu)`` without the wheel angles wherever nothing depends on them
(``G``, ``Mr`` and ``hr`` do not, for wheels balanced about their axles; a vendor file's
rounding of a wheel's inertia, below :data:`WHEEL_IMBALANCE`, is taken for balance): a wheel's angle is
tied to the others and to the yaw by the rolling (for a differential drive
``yaw - r (phi_R - phi_L) / w`` is constant, an integrable constraint), so with them in the state
no test could reach full rank, and the question asked is of the base's pose and the arm.  The
input fields of the dynamic test are taken per unit pseudo-acceleration at ``q0``, as
:func:`~casadi_manip.analysis.lie.robot_lie_rank` does for a robot.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._checks import as_vector
from ..model.wheeled import WheeledRobot
from .controllability import ControllabilityReport, controllability
from .lie import LieRankResult, lie_rank

__all__ = ["WheeledControllability", "wheeled_controllability"]


@dataclasses.dataclass(frozen=True)
class WheeledControllability:
    """The three answers of :func:`wheeled_controllability`.

    Attributes
    ----------
    states : tuple of str
        The state of the tests: the kept joints' positions, then the pseudo-velocities (``<name> rate``).
    kept : tuple of str
        The joints of ``q`` kept (the wheels' angles are left out when nothing depends on them).
    wheel_imbalance : dict of str to float
        Per wheel, how much the state derivative depends on its angle (relative); the angle is
        left out at or below :data:`WHEEL_IMBALANCE`, the dynamics then taken at its ``q0``.
    A, B : ndarray
        The linearization in ``states`` and the torques (``model.actuated_names``).
    linear : ControllabilityReport
    kinematic : LieRankResult
        Of ``q_kept' = G_kept(q) nu`` (``kept`` states, ``n_nu`` inputs).
    dynamic : LieRankResult
        Of the reduced dynamics with drift (``len(states)`` states).
    """

    states: tuple[str, ...]
    kept: tuple[str, ...]
    wheel_imbalance: dict
    A: np.ndarray
    B: np.ndarray
    linear: ControllabilityReport
    kinematic: LieRankResult
    dynamic: LieRankResult

    def as_dict(self) -> dict[str, Any]:
        """The JSON of the command line: ``rank`` (linear), ``lie_rank`` and ``lie_depth``
        (dynamic), ``kinematic_lie_rank`` and ``kinematic_lie_depth``, the state's names."""
        return {
            **self.linear.as_dict(),
            "states": list(self.states),
            "kept_joints": list(self.kept),
            "wheel_imbalance": dict(self.wheel_imbalance),
            **{f"lie_{k}": v for k, v in self.dynamic.as_dict().items()},
            **{f"kinematic_lie_{k}": v for k, v in self.kinematic.as_dict().items()},
        }


#: A wheel angle is left out of the tests' state where the derivative of ``(qd, nudot)`` by it is
#: at most this, relative to the largest entry of ``(qd, nudot)``, at three random states: a wheel
#: balanced about its axle up to a vendor file's rounding (the TurtleBot3's: 3e-6).
WHEEL_IMBALANCE = 1e-4


def _kept_joints(
    model: WheeledRobot, q: ca.SX, nu: ca.SX, tau: ca.SX, rates: ca.SX
) -> tuple[list[int], dict]:
    """``(indices of q kept, {wheel: its imbalance})``: every joint but the wheels whose angle
    ``rates`` (the state derivative) depends on by at most :data:`WHEEL_IMBALANCE`, relative, at
    three random states (numerically: a balanced wheel's ``cos^2 + sin^2`` leaves a symbolic
    dependence that is not one)."""
    wheels = [model.joint_names.index(w) for w in model.base.wheels]
    check = ca.Function("wheel_dependence", [q, nu, tau], [ca.jacobian(rates, q[wheels]), rates])
    rng = np.random.default_rng(0)
    imbalance = np.zeros(len(wheels))
    for _ in range(3):
        d, r = (
            np.array(v, dtype=float) for v in check(*(rng.uniform(-2, 2, v.numel()) for v in (q, nu, tau)))
        )
        imbalance = np.maximum(
            imbalance, np.abs(d).max(axis=0, initial=0.0) / max(1e-300, float(np.abs(r).max()))
        )
    drop = {w for w, x in zip(wheels, imbalance, strict=True) if x <= WHEEL_IMBALANCE}
    measured = {model.joint_names[w]: float(x) for w, x in zip(wheels, imbalance, strict=True)}
    return [i for i in range(model.n_q) if i not in drop], measured


def wheeled_controllability(
    model: WheeledRobot,
    q0: ArrayLike,
    nu0: ArrayLike | None = None,
    tau0: ArrayLike | None = None,
    *,
    p: ArrayLike | None = None,
    tol: float | None = None,
    max_depth: int | None = None,
) -> WheeledControllability:
    """The linear and the two Lie-bracket answers of ``model`` at ``(q0, nu0, tau0)``.

    Parameters
    ----------
    model : WheeledRobot
    q0 : array_like, shape (n_q,)
        The configuration (the robot's joints, the base's ``x, y, yaw`` and the wheels included).
    nu0 : array_like, shape (n_nu,), optional
        The pseudo-velocities; default at rest.
    tau0 : array_like, shape (n_act,), optional
        The torques; default those that hold ``q0`` at rest against gravity,
        ``Br^+ hr(q0, 0)``.
    p : array_like, optional
        The robot's inertial parameters; default the nominal ones.
    tol, max_depth
        As for :func:`~casadi_manip.analysis.lie.lie_rank` (``tol`` also the linear test's).

    Returns
    -------
    WheeledControllability

    Raises
    ------
    ValueError
        A model that is not a WheeledRobot, inputs of the wrong size or not finite.

    Examples
    --------
    See ``docs/mobile.md``: a differential drive at rest has linear rank ``n - 1`` (no
    sideways motion) and full Lie ranks at depth 2.
    """
    if not isinstance(model, WheeledRobot):
        raise ValueError(f"model must be a casadi_manip WheeledRobot, got {type(model).__name__}")
    robot = model.robot
    q0 = as_vector(q0, model.n_q, "q0")
    nu0 = np.zeros(model.n_nu) if nu0 is None else as_vector(nu0, model.n_nu, "nu0")
    params = robot.inertial_parameters() if p is None else as_vector(p, robot.n_params, "p")
    f = model.functions
    Br = np.asarray(model.input_matrix, dtype=float)
    if tau0 is None:
        tau0 = (
            np.linalg.pinv(Br)
            @ np.array(f["bias"](q0, np.zeros(model.n_nu), np.zeros(robot.n_wrench), params)).ravel()
        )
    tau0 = as_vector(tau0, model.n_act, "tau0")

    q, nu, tau = ca.SX.sym("q", model.n_q), ca.SX.sym("nu", model.n_nu), ca.SX.sym("tau", model.n_act)
    F0, P = ca.DM.zeros(robot.n_wrench), ca.DM(params)
    qd = f["joint_velocities"](q, nu)
    nudot = f["forward_dynamics"](q, nu, tau, F0, P)
    kept, imbalance = _kept_joints(model, q, nu, tau, ca.vertcat(qd, nudot))
    # the state without the wheel angles nothing depends on: those entries of q fixed at q0
    s = ca.SX.sym("s", len(kept))
    q_of_s = ca.SX(ca.DM(q0))
    for k, i in enumerate(kept):
        q_of_s[i] = s[k]
    x = ca.vertcat(s, nu)
    xdot = ca.substitute(ca.vertcat(qd[kept], nudot), q, q_of_s)
    x0 = np.concatenate([q0[kept], nu0])
    jac = ca.Function("wheeled_linearization", [x, tau], [ca.jacobian(xdot, x), ca.jacobian(xdot, tau)])
    A, B = (np.array(m, dtype=float) for m in jac(x0, tau0))
    linear = controllability(A, B, tol)

    G_kept = ca.substitute(ca.jacobian(qd, nu)[kept, :], q, q_of_s)
    kinematic = lie_rank(None, G_kept, q0[kept], x=s, max_depth=max_depth, tol=tol)
    drift = ca.substitute(xdot, tau, ca.DM.zeros(model.n_act))
    inputs = ca.jacobian(xdot, tau)
    # per unit pseudo-acceleration at x0: the fields (0, e_i) there (Br^+ Mr(q0) ...)
    to_unit = np.linalg.pinv(np.array(ca.Function("B0", [x], [inputs[len(kept) :, :]])(x0), dtype=float))
    dynamic = lie_rank(drift, inputs @ ca.DM(to_unit), x0, x=x, max_depth=max_depth, tol=tol)
    names = tuple(model.joint_names[i] for i in kept) + tuple(
        f"{n} rate" for n in model.pseudo_velocity_names
    )
    return WheeledControllability(
        names, tuple(model.joint_names[i] for i in kept), imbalance, A, B, linear, kinematic, dynamic
    )
