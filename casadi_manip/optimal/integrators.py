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
    stage the state derivative, the continuous linearization (the model's ``linearization``:
    ``n`` reverse sweeps of the inverse dynamics and the mass matrix's solves, estimated from the
    inverse dynamics and the mass matrix as it is not built yet) and about ``15 n^3`` for the
    solves and the sensitivity product (within 1.4 times the built size on the paper's robot, 5 %
    on chains of 7 and 20 joints); 0 once it is cached.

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
    (the RK4 step of the variational equation is the derivative of the RK4 step), with the
    continuous Jacobians ``J_x, J_u`` the model's own ``linearization`` Function (for a robot
    tree and the paper's variants ``d qdd / d(q, qd) = -M^-1 d ID / d(q, qd)`` at ``qdd`` of the
    forward dynamics, ``n`` reverse sweeps of the RNEA, and ``d qdd / d tau = M^-1``).  Its
    structural zeros and ones (the angle rows select ``qd``) stay out of the product.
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
    n, ns = robot.n_dof, robot.n_state
    sd, lin = robot.functions["state_derivative"], robot.functions["linearization"]
    x, u, h = ca.SX.sym("x", ns), ca.SX.sym("u", n), ca.SX.sym("h")
    F, p = ca.SX.sym("F", robot.n_wrench), ca.SX.sym("p", robot.n_params)

    def variational(_t, Z, _lo, _hi):
        xs, S = Z[:ns], ca.reshape(Z[ns:], ns, ns + n)
        J_x, J_u = lin(xs, u, F, p)
        S_dot = J_x @ S
        S_dot[:, ns:] += J_u
        return ca.vertcat(sd(xs, u, F, p), ca.vec(S_dot))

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
