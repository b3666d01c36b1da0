"""The integrators of the optimal-control problems: one RK4 interval of the model's
``state_derivative`` (:func:`rk4_interval`, with substeps) and the same interval with its exact
Jacobians (:func:`interval_linearization`, the real-time iteration's linearisation), both built on
:func:`casadi_manip.simulate.closed_loop.rk4_step` and cached per robot."""

from __future__ import annotations

import weakref

import casadi as ca
import numpy as np

from .._checks import as_int
from ..control.base import as_robot
from ..model.lagrangian import spd_solve
from ..simulate.closed_loop import rk4_step
from ._guards import check_build

__all__ = ["interval_linearization", "linearization_size", "rk4_interval"]

#: Bytes and build time per instruction of :func:`interval_linearization` (built once per robot),
#: estimated by :func:`linearization_size` (measured on 2 cores: 540 B and 13 us an instruction,
#: 0.08 M instructions and 1 s for 7 joints, 0.97 M and 12 s for 20); rounded up.
BYTES_PER_INSTRUCTION, SECONDS_PER_INSTRUCTION = 800, 2e-5

_INTERVALS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_LINEARIZATIONS: dict = {}


def rk4_interval(robot, substeps: int = 2) -> ca.Function:
    """``rk4_interval(x, u, h, F, p) -> x_next``: ``substeps`` RK4 steps of the plant alone,
    ``robot.functions["state_derivative"](x, u, F, p)``, over an interval of length ``h``
    with the torque ``u``, the wrench ``F`` and the inertial parameters ``p`` held constant.

    Built once per robot and ``substeps`` (cached), an SX Function on
    :func:`casadi_manip.simulate.closed_loop.rk4_step`; the sizes of ``x``, ``u``, ``F`` and ``p``
    are those of ``state_derivative``'s inputs (a :class:`~casadi_manip.model.wheeled.WheeledRobot`'s
    ``x = (q, nu)`` and ``tau`` of ``n_act``).

    Parameters
    ----------
    robot : Robot, MobileManipulator or WheeledRobot
        The model.
    substeps : int
        RK4 steps per interval (default 2).

    Examples
    --------
    >>> import casadi_manip as cm
    >>> from casadi_manip.optimal import rk4_interval
    >>> rk4_interval(cm.MobileManipulator(), 2).name_in()
    ['x', 'u', 'h', 'F', 'p']
    """
    substeps = as_int(substeps, "substeps")
    cache = _INTERVALS.setdefault(robot, {})
    if substeps not in cache:
        f = robot.functions["state_derivative"]
        x, u, F, p = (ca.SX.sym(name, f.numel_in(i)) for i, name in enumerate("xuFp"))
        h = ca.SX.sym("h")
        dt = h / substeps
        xk = x
        for _ in range(substeps):  # the project's RK4 step; the dynamics are autonomous here
            xk = rk4_step(lambda _t, state, _lo, _hi: f(state, u, F, p), 0.0, xk, dt)
        cache[substeps] = ca.Function(
            f"rk4_interval_{substeps}", [x, u, h, F, p], [xk], ["x", "u", "h", "F", "p"], ["x_next"]
        )
    return cache[substeps]


def linearization_size(robot) -> float:
    """The instructions of :func:`interval_linearization`, estimated before it is built: per RK4
    stage the state derivative, ``n`` reverse sweeps of the inverse dynamics, the mass matrix and
    about ``15 n^3`` for its Cholesky solve and the sensitivity product (within 1.4 times the
    built size on the paper's robot, 5 % on chains of 7 and 20 joints); 0 once it is cached.

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model.
    """
    if robot in _LINEARIZATIONS:
        return 0.0
    n = robot.n_dof
    sd, ID, MM = (
        robot.functions[k].n_instructions() for k in ("state_derivative", "inverse_dynamics", "mass_matrix")
    )
    return 4.0 * (sd + n * ID + MM + 15.0 * n**3)


def interval_linearization(robot) -> ca.Function:
    """``rti_interval(x, u, h, F, p) -> (x_next, A, B)``: one RK4 step of length ``h`` of the
    model's ``state_derivative`` (as :func:`rk4_interval` with one substep) and its exact
    Jacobians ``A = dx_next/dx`` (``2n x 2n``) and ``B = dx_next/du`` (``2n x n``), an SX
    Function (cached per robot).

    The Jacobians come from :func:`~casadi_manip.simulate.closed_loop.rk4_step` applied to the
    state together with its sensitivity ``S = d x / d(x_0, u)``, ``S' = J_x S + [0, J_u]``
    (the RK4 step of the variational equation is the derivative of the RK4 step); the
    continuous Jacobian is ``qd``'s selector on the angle rows and, on the rate rows,
    ``d qdd / d(q, qd) = -M^-1 d ID / d(q, qd)`` (``ID = inverse_dynamics`` at ``qdd`` of the
    forward dynamics, by reverse-mode AD: ``n`` sweeps of the RNEA) and ``d qdd / d tau = M^-1``.
    Refused (``ValueError``) before it is built when its estimated memory or build time
    (:func:`linearization_size`) is out of reach.

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model.

    Examples
    --------
    >>> import casadi_manip as cm
    >>> from casadi_manip.optimal.rti import interval_linearization
    >>> f = interval_linearization(cm.MobileManipulator())
    >>> f.name_in(), f.name_out()
    (['x', 'u', 'h', 'F', 'p'], ['x_next', 'A', 'B'])
    """
    if as_robot(robot) in _LINEARIZATIONS:
        return _LINEARIZATIONS[robot]
    size = linearization_size(robot)
    check_build(
        size * BYTES_PER_INSTRUCTION,
        size * SECONDS_PER_INSTRUCTION,
        f"the linearisation of a robot of {robot.n_dof} joints",
        "the RTI needs a shorter chain",
    )
    n, ns, n_p = robot.n_dof, robot.n_state, robot.n_params
    sd, ID, MM = (robot.functions[k] for k in ("state_derivative", "inverse_dynamics", "mass_matrix"))
    x, u, h = ca.SX.sym("x", ns), ca.SX.sym("u", n), ca.SX.sym("h")
    F, p = ca.SX.sym("F", robot.n_wrench), ca.SX.sym("p", n_p)
    qdd_s = ca.SX.sym("qdd", n)
    tau_id = ID(x[0::2], x[1::2], qdd_s, F, p)
    # reverse mode: n adjoint sweeps of the RNEA give d ID / dx (n x 2n) with qdd held
    dID = ca.Function(
        "rti_dID",
        [x, qdd_s, F, p],
        [ca.vertcat(*[ca.jtimes(tau_id, x, ca.DM.eye(n)[:, i], True).T for i in range(n)])],
    )

    def variational(_t, Z, _lo, _hi):
        xs, S = Z[:ns], ca.reshape(Z[ns:], ns, ns + n)
        xdot = sd(xs, u, F, p)
        Z_n = _spd_solve(
            MM(xs[0::2], p), ca.horzcat(-dID(xs, xdot[1::2], F, p), ca.SX.eye(n))
        )  # [dqdd/dx, M^-1]
        J = ca.SX(ns, ns + n)
        for i in range(n):
            J[2 * i, 2 * i + 1] = 1
        J[1::2, :] = Z_n
        Sdot = J[:, :ns] @ S
        Sdot[:, ns:] += J[:, ns:]
        return ca.vertcat(xdot, ca.vec(Sdot))

    S0 = ca.densify(ca.DM(np.eye(ns, ns + n)))  # d x / d(x, u) at the start of the interval
    Z_next = rk4_step(variational, 0.0, ca.vertcat(x, ca.vec(S0)), h)
    S_next = ca.reshape(Z_next[ns:], ns, ns + n)
    fn = ca.Function(
        "rti_interval",
        [x, u, h, F, p],
        [Z_next[:ns], S_next[:, :ns], S_next[:, ns:]],
        ["x", "u", "h", "F", "p"],
        ["x_next", "A", "B"],
        {"cse": True},
    )
    _LINEARIZATIONS[robot] = fn
    return fn


def _spd_solve(M: ca.SX, B: ca.SX) -> ca.SX:
    """``M^-1 B`` for a symmetric positive definite SX ``M`` (small), column by column with
    :func:`casadi_manip.model.lagrangian.spd_solve`."""
    return ca.horzcat(*[spd_solve(M, B[:, j]) for j in range(B.size2())])
