"""The real-time iteration's Gauss-Newton QP on its stage structure: a Riccati recursion instead
of a condensed Hessian.

The QP of a sample is an LQ problem over the steps ``dx_k, du_k`` of the states and torques,

    min  sum_k 1/2 |r_k + du_k|_R^2 + 1/2 |E_{k+1} + dx_{k+1}|_{W_{k+1}}^2
    s.t. dx_{k+1} = A_k dx_k + B_k du_k + d_k,  dx_0 given,  lb_k <= du_k <= ub_k,

``k = 0 .. H-1`` (``W = Q`` at the inner nodes, ``Q_terminal`` at the last; ``E`` the state
errors and ``r`` the torque residuals of the linearisation trajectory).  Its stage Functions
(:func:`stage_functions`, SX, unrolled for the sizes of the problem) are called over the
horizon by ``mapaccum``:

* ``backward`` -- one step of the Riccati recursion with some torques fixed (the active set
  of the box QP): the cost-to-go ``1/2 dx' P dx + p' dx`` of node ``k`` from that of ``k + 1``,
  the affine policy ``du_k = K_k dx_k + k_k`` of the free torques and ``diag(G_k)``, the
  curvature ``R + B' P B`` of the torques (through :func:`~casadi_manip.model.lagrangian.ldl`
  of the masked ``G_k``);
* ``forward`` -- the policy and the dynamics: ``du_k`` and ``dx_{k+1}``, and the stage cost
  (with ``K = 0`` the open-loop rollout of given torques);
* ``adjoint`` -- the costates backwards along a rollout and the gradient of the cost in
  ``du_k``: the multipliers of the active bounds.

Per stage that is ``O(n_x^3)`` operations, so a sample costs ``O(H)`` of them where the
condensed QP costs ``O(H^2)`` block products and a dense ``(n H)^3`` factorisation.
:func:`box_qp` solves the box-constrained QP with these by block principal pivoting (each
iteration one masked backward sweep and two rollouts).
"""

from __future__ import annotations

import functools
from typing import Any, NamedTuple

import casadi as ca
import numpy as np

from ..model.lagrangian import _ldl_solve, ldl

__all__ = ["StageFunctions", "box_qp", "stage_functions"]

#: ``qp_status`` of the box QP: solved by the active-set iterations, or the cap reached (the
#: fallback applied).
QP_SOLVED, QP_CAPPED = 1, 2
#: A KKT condition of the box QP holds when it is violated by at most this times the bound's
#: span ``ub - lb`` (the primal ones), or ``G_ii`` times that span (the multipliers).
QP_TOL = 1e-10
#: Full exchanges of the block principal pivoting allowed while the count of infeasible
#: indices does not decrease, before single exchanges (Judice and Pires).
QP_EXCHANGES = 3


class StageFunctions(NamedTuple):
    """The SX stage Functions of :func:`stage_functions`."""

    backward: ca.Function
    forward: ca.Function
    adjoint: ca.Function


def _symmetric_product(X: ca.SX, Y: ca.SX) -> ca.SX:
    """``X^T Y`` known to be symmetric: the lower triangle computed, mirrored (half the products)."""
    m = X.size2()
    out = ca.SX(m, m)
    for i in range(m):
        for j in range(i + 1):
            out[i, j] = ca.dot(X[:, i], Y[:, j])
            if j != i:
                out[j, i] = out[i, j]
    return out


def _forward_substitution(L: list[list[Any]], Y: ca.SX) -> ca.SX:
    """``L^-1 Y`` for the unit lower triangular ``L`` of :func:`ldl` (every column of ``Y``)."""
    n = len(L)
    rows: list[Any] = []
    for i in range(n):
        row = Y[i, :]
        for k in range(i):
            row -= L[i][k] * rows[k]
        rows.append(row)
    return ca.vertcat(*rows)


def _back_substitution(L: list[list[Any]], Y: ca.SX) -> ca.SX:
    """``L^-T Y`` for the unit lower triangular ``L`` of :func:`ldl` (every column of ``Y``)."""
    n = len(L)
    rows: list[Any] = [None] * n
    for i in reversed(range(n)):
        row = Y[i, :]
        for k in range(i + 1, n):
            row -= L[k][i] * rows[k]
        rows[i] = row
    return ca.vertcat(*rows)


@functools.cache
def stage_functions(n_x: int, n_u: int) -> StageFunctions:
    """The SX stage Functions of the LQ problem (module docstring) for ``n_x`` states and ``n_u``
    torques, built once per size (cached).

    * ``backward(P, p, A, B, d, r, E, W, R, free, z) -> (P_prev, p_prev, K, k, G_diag)``: with
      ``P, p`` the cost-to-go of node ``k + 1`` (``P`` symmetric), ``E, W`` the error and weight of
      that node, ``free`` 1 for a free torque and 0 for a fixed one, ``z`` the values of the
      fixed ones (0 where free): ``P_bar = P + W``, ``G = R + B' P_bar B``, ``S = B' P_bar A``,
      ``s = R r + B' (P_bar d + p + W E)``; with ``G_m = f f' * G + diag(1 - f)`` (``ldl``),
      ``K = -G_m^-1 (f * S)``, ``k = G_m^-1 (z - f * (s + G z))``, ``P_prev = A' P_bar A -
      (f S)' G_m^-1 (f S)`` (symmetric) and ``p_prev = A' (P_bar d + p + W E) + S' k``.
    * ``forward(dx, K, k, A, B, d, r, E, W, R) -> (dx_next, du, cost)``: ``du = K dx + k``,
      ``dx_next = A dx + B du + d`` and ``1/2 |r + du|_R^2 + 1/2 |E + dx_next|_W^2``.
    * ``adjoint(nu, dx_next, du, A, B, r, E, W, R) -> (nu_prev, gradient)``: with ``nu`` the
      costate carried from the later nodes (0 after the last), ``mu = W (E + dx_next) + nu``,
      the gradient ``R (r + du) + B' mu`` of the cost in ``du_k`` and ``nu_prev = A' mu``.

    Parameters
    ----------
    n_x, n_u : int
        States and torques of a stage.

    Examples
    --------
    >>> from casadi_manip.optimal.riccati import stage_functions
    >>> stage_functions(4, 2).backward.name_out()
    ['P_prev', 'p_prev', 'K', 'k', 'G_diag']
    """
    SX = ca.SX
    P, A, W = SX.sym("P", n_x, n_x), SX.sym("A", n_x, n_x), SX.sym("W", n_x, n_x)
    B, R = SX.sym("B", n_x, n_u), SX.sym("R", n_u, n_u)
    p, d, E, dx = SX.sym("p", n_x), SX.sym("d", n_x), SX.sym("E", n_x), SX.sym("dx", n_x)
    r, free, z = SX.sym("r", n_u), SX.sym("free", n_u), SX.sym("z", n_u)
    P_bar = P + W
    h = P_bar @ d + p + W @ E  # the gradient of node k + 1's cost at dx_{k+1} = d
    PB = P_bar @ B
    G = _symmetric_product(B, PB) + R
    S = PB.T @ A
    s = R @ r + B.T @ h
    Gm = (free @ free.T) * G + ca.diag(1 - free)
    L, inv_d = ldl(Gm)
    Y = _forward_substitution(L, ca.diag(free) @ S)  # the rows of the fixed torques zeroed
    DY = ca.diag(ca.vertcat(*inv_d)) @ Y
    K = -_back_substitution(L, DY)
    k = _ldl_solve(L, inv_d, z - free * (s + G @ z))
    P_prev = _symmetric_product(A, P_bar @ A) - _symmetric_product(Y, DY)
    p_prev = A.T @ h + S.T @ k
    backward = ca.Function(
        "nmpc_rti_riccati_backward",
        [P, p, A, B, d, r, E, W, R, free, z],
        [P_prev, p_prev, K, k, ca.diag(G)],
        ["P", "p", "A", "B", "d", "r", "E", "W", "R", "free", "z"],
        ["P_prev", "p_prev", "K", "k", "G_diag"],
        {"cse": True},
    )
    Ks, ks = SX.sym("K", n_u, n_x), SX.sym("k", n_u)
    du = Ks @ dx + ks
    dx_next = A @ dx + B @ du + d
    e, ru = E + dx_next, r + du
    cost = 0.5 * ca.dot(ru, R @ ru) + 0.5 * ca.dot(e, W @ e)
    forward = ca.Function(
        "nmpc_rti_riccati_forward",
        [dx, Ks, ks, A, B, d, r, E, W, R],
        [dx_next, du, cost],
        ["dx", "K", "k", "A", "B", "d", "r", "E", "W", "R"],
        ["dx_next", "du", "cost"],
        {"cse": True},
    )
    nu, dxn, dus = SX.sym("nu", n_x), SX.sym("dx_next", n_x), SX.sym("du", n_u)
    mu = W @ (E + dxn) + nu
    adjoint = ca.Function(
        "nmpc_rti_riccati_adjoint",
        [nu, dxn, dus, A, B, r, E, W, R],
        [A.T @ mu, R @ (r + dus) + B.T @ mu],
        ["nu", "dx_next", "du", "A", "B", "r", "E", "W", "R"],
        ["nu_prev", "gradient"],
        {"cse": True},
    )
    return StageFunctions(backward, forward, adjoint)


class Horizon:
    """The stage Functions of :func:`stage_functions` over a horizon of ``H`` stages (``mapaccum``),
    with the weights ``W_{k+1}`` (``Q`` at the inner nodes, ``Q_terminal`` at the last) and ``R``.

    The data of a sample are MX: ``A`` ``(n_x, n_x H)``, ``B`` ``(n_x, n_u H)``, ``d``
    ``(n_x, H)``, ``r`` ``(n_u, H)`` and ``E`` ``(n_x, H)`` (the errors of nodes ``1 .. H``),
    stage after stage; ``backward`` sweeps run on the stages in reverse order
    (:meth:`reverse`).

    Parameters
    ----------
    horizon : int
        The stages ``H``.
    n_x, n_u : int
        States and torques of a stage.
    Q, R, Q_terminal : numpy.ndarray
        The weights of the inner nodes' states, of the torques and of the last node's state.
    """

    def __init__(
        self, horizon: int, n_x: int, n_u: int, Q: np.ndarray, R: np.ndarray, Q_terminal: np.ndarray
    ):
        self.H, self.n_x, self.n_u = horizon, n_x, n_u
        self.stages = stage_functions(n_x, n_u)
        self.backward = self.stages.backward.mapaccum("nmpc_rti_riccati_backwards", horizon, 2, {})
        self.forward = self.stages.forward.mapaccum("nmpc_rti_riccati_forwards", horizon, 1, {})
        self.adjoint = self.stages.adjoint.mapaccum("nmpc_rti_riccati_adjoints", horizon, 1, {})
        weights = [np.asarray(Q, dtype=float)] * (horizon - 1) + [np.asarray(Q_terminal, dtype=float)]
        self.W = ca.DM(np.hstack(weights))
        self.W_reversed = ca.DM(np.hstack(weights[::-1]))
        self.R = ca.DM(np.asarray(R, dtype=float))

    def reverse(self, X: Any, width: int) -> Any:
        """The blocks of ``width`` columns of ``X`` in reverse order (the stages backwards).

        Parameters
        ----------
        X : casadi.MX
            Stages side by side.
        width : int
            The columns of a stage.
        """
        H = X.size2() // width
        return ca.horzcat(*[X[:, k * width : (k + 1) * width] for k in reversed(range(H))])

    def reversed_data(self, A, B, d, r, E) -> tuple:
        """``(A, B, d, r, E)`` with the stages in reverse order, for the backward sweeps.

        Parameters
        ----------
        A, B, d, r, E : casadi.MX
            The data of the stages (the class docstring).
        """
        return (
            self.reverse(A, self.n_x),
            self.reverse(B, self.n_u),
            self.reverse(d, 1),
            self.reverse(r, 1),
            self.reverse(E, 1),
        )

    def policy(self, reversed_data: tuple, free: Any, z: Any) -> tuple:
        """``(K, k, G_diag)`` of the stages in order, ``K`` ``(n_u, n_x H)``: the Riccati recursion
        with the torques where ``free`` (``(n_u, H)``) is 0 fixed at ``z``.

        Parameters
        ----------
        reversed_data : tuple of casadi.MX
            :meth:`reversed_data` of the stages' data.
        free, z : casadi.MX or casadi.DM
            ``(n_u, H)``: 1 for a free torque, 0 for a fixed one; the values of the fixed ones.
        """
        A_r, B_r, d_r, r_r, E_r = reversed_data
        n_x = self.n_x
        out = self.backward(
            ca.MX(n_x, n_x),
            ca.MX(n_x, 1),
            A_r,
            B_r,
            d_r,
            r_r,
            E_r,
            self.W_reversed,
            self.R,
            self.reverse(free, 1),
            self.reverse(z, 1),
        )
        # mapaccum's accumulated outputs are the cost-to-go of every node; only the policy is wanted
        return self.reverse(out[2], n_x), self.reverse(out[3], 1), self.reverse(out[4], 1)

    def rollout(self, dx0: Any, K: Any, k: Any, A, B, d, r, E) -> tuple:
        """``(dX, dU, cost)``: the states ``dx_1 .. dx_H`` ``(n_x, H)``, the torques ``(n_u, H)`` and
        the QP's cost (up to a constant) of the policy ``du_k = K_k dx_k + k_k`` from ``dx0``
        (``K`` = 0: the open-loop torques ``k``).

        Parameters
        ----------
        dx0 : casadi.MX
            The first state step.
        K, k : casadi.MX
            The policy, ``(n_u, n_x H)`` and ``(n_u, H)``.
        A, B, d, r, E : casadi.MX
            The data of the stages.
        """
        dX, dU, cost = self.forward(dx0, K, k, A, B, d, r, E, self.W, self.R)
        return dX, dU, ca.sum2(cost)

    def open_loop(self, dx0: Any, dU: Any, A, B, d, r, E) -> tuple:
        """:meth:`rollout` of the torques ``dU`` ``(n_u, H)``.

        Parameters
        ----------
        dx0 : casadi.MX
            The first state step.
        dU : casadi.MX
            The torque steps.
        A, B, d, r, E : casadi.MX
            The data of the stages.
        """
        return self.rollout(dx0, ca.MX(self.n_u, self.n_x * self.H), dU, A, B, d, r, E)

    def gradient(self, reversed_data: tuple, dX: Any, dU: Any) -> Any:
        """The gradient of the QP's cost in the torques ``(n_u, H)`` along the rollout ``dX, dU``.

        Parameters
        ----------
        reversed_data : tuple of casadi.MX
            :meth:`reversed_data` of the stages' data.
        dX, dU : casadi.MX
            The rollout: the states ``dx_1 .. dx_H`` and the torques.
        """
        A_r, B_r, _d, r_r, E_r = reversed_data
        _nu, grad = self.adjoint(
            ca.MX(self.n_x, 1),
            self.reverse(dX, 1),
            self.reverse(dU, 1),
            A_r,
            B_r,
            r_r,
            E_r,
            self.W_reversed,
            self.R,
        )
        return self.reverse(grad, 1)


def box_qp(horizon: Horizon, max_iterations: int, eps: np.ndarray) -> ca.Function:
    """``nmpc_rti_qp(A, B, d, r, E, dx0, G_diag, lb, ub, du_free) -> (du, qp_status,
    qp_iterations)``: the box-constrained LQ problem of :class:`Horizon` (its data, ``dx0`` and the
    bounds ``lb <= du <= ub`` on ``du = vec(dU)``, ``n_u H``), ``du_free`` its unconstrained
    minimiser (which violates a bound), by at most ``max_iterations`` iterations of block
    principal pivoting (the primal-dual active-set method of Hintermueller, Ito and Kunisch, with
    Judice and Pires' single exchanges when the infeasible count stops decreasing).

    Each iteration fixes the active torques at their bounds and solves for the free ones (one
    masked Riccati sweep, :meth:`Horizon.policy`, and its rollout), then moves the indices that
    violate a KKT condition: a free torque beyond a bound becomes active at it, an active one
    whose multiplier (the gradient of the cost, :meth:`Horizon.gradient`) has the wrong sign
    becomes free.  The first active set is the bounds ``du_free`` violates and those the previous
    sample's torques sat at (``ub <= eps`` or ``lb >= -eps``: a warm start).  When no index
    violates a condition the iterate is the QP's solution (``qp_status`` :data:`QP_SOLVED`,
    clipped to the box to the last bit); else, after ``max_iterations``, ``qp_status`` is
    :data:`QP_CAPPED` and ``du`` the fallback: of the iterates clipped to the box, ``du_free``'s
    included, the one of least cost -- within the bounds and never costlier than the projected
    unconstrained step.  The multipliers' tolerance and the single exchange's choice scale by
    ``G_diag``, the curvature of the cost in each torque.  Each iteration is a
    ``Function.conditional``: the C skips those after convergence.

    Parameters
    ----------
    horizon : Horizon
        The stages and weights.
    max_iterations : int
        The cap on the iterations.
    eps : numpy.ndarray
        ``(n_u H,)``: a torque within ``eps`` of a bound sat at it (the warm start).
    """
    MX = ca.MX
    H, n_x, n_u = horizon.H, horizon.n_x, horizon.n_u
    n_z = n_u * H
    A, B = MX.sym("A", n_x, n_x * H), MX.sym("B", n_x, n_u * H)
    d, r, E, dx0 = MX.sym("d", n_x, H), MX.sym("r", n_u, H), MX.sym("E", n_x, H), MX.sym("dx0", n_x)
    scale, lbs, ubs, du_free = (MX.sym(name, n_z) for name in ("G_diag", "lb", "ub", "du_free"))
    data = [A, B, d, r, E]
    reversed_data = [MX.sym(f"{v.name()}_reversed", v.sparsity()) for v in data]
    span = ubs - lbs
    tol_z, tol_lam = QP_TOL * span, QP_TOL * scale * span
    at_bound = ca.DM(eps)

    def cost(z):
        return horizon.open_loop(dx0, ca.reshape(z, n_u, H), *data)[2]

    def clip(z):  # as fmin(fmax(z, lb), ub), but a NaN stays a NaN
        return ca.if_else(z < lbs, lbs, ca.if_else(z > ubs, ubs, z))

    # the state of the iterations: the active sets (0/1), the iterate, the best clipped iterate
    # and its cost, the least infeasible count met, the full exchanges left, done, iterations
    names = ["upper", "lower", "z", "best", "best_cost", "least", "exchanges", "done", "iterations"]
    state = [MX.sym(k, n_z if k in ("upper", "lower", "z", "best") else 1) for k in names]
    upper, lower, _, best, best_cost, least, exchanges, _, iterations = state
    active = upper + lower
    free_ = 1 - active
    z_act = upper * ubs + lower * lbs
    K, k, _G = horizon.policy(reversed_data, ca.reshape(free_, n_u, H), ca.reshape(z_act, n_u, H))
    dX, dU, _ = horizon.rollout(dx0, K, k, *data)
    z = ca.vec(dU)
    lam = active * -ca.vec(horizon.gradient(reversed_data, dX, dU))  # > 0 at an upper bound
    candidate = clip(z)
    c_cost = cost(candidate)
    better = c_cost < best_cost
    up, low = free_ * (z > ubs + tol_z), free_ * (z < lbs - tol_z)
    wrong = upper * (lam < -tol_lam) + lower * (lam > tol_lam)
    bad = up + low + wrong
    count = ca.sum1(bad)
    decreased = count < least
    full = ca.logic_or(decreased, exchanges > 0)
    # the single exchange: the index of the largest violation, scaled to a step of du
    violation = (up * (z - ubs) + low * (lbs - z) + wrong * ca.fabs(lam) / scale) / span
    move = ca.if_else(full, bad, bad * (violation >= ca.mmax(violation)))
    inputs = [*data, *reversed_data, dx0, scale, lbs, ubs]
    input_names = [v.name() for v in inputs]
    iteration = ca.Function(
        "nmpc_rti_qp_iteration",
        [*inputs, *state],
        [
            upper * (1 - move * wrong) + move * up,
            lower * (1 - move * wrong) + move * low,
            z,
            ca.if_else(better, candidate, best),
            ca.if_else(better, c_cost, best_cost),
            ca.fmin(count, least),
            ca.if_else(decreased, QP_EXCHANGES, ca.fmax(exchanges - 1, 0)),
            count == 0,
            iterations + 1,
        ],
        [*input_names, *names],
        [f"{k}_next" for k in names],
    )
    skip = ca.Function(
        "nmpc_rti_qp_done", [*inputs, *state], state, iteration.name_in(), iteration.name_out()
    )
    body = ca.Function.conditional("nmpc_rti_qp_step", [iteration], skip)  # done = 0: iterate

    above, below = du_free > ubs, du_free < lbs
    start = clip(du_free)
    current = [
        ca.logic_or(above, ca.logic_and(ubs <= at_bound, 1 - below)),  # warm: the previous active set
        ca.logic_or(below, ca.logic_and(lbs >= -at_bound, 1 - above)),
        du_free,
        start,
        cost(start),
        MX(n_z + 1),
        MX(QP_EXCHANGES),
        MX(0),
        MX(0),
    ]
    values = [*data, *horizon.reversed_data(*data), dx0, scale, lbs, ubs]
    for _ in range(max_iterations):
        current = list(body(current[7], *values, *current))
    done = current[7]
    return ca.Function(
        "nmpc_rti_qp",
        [*data, dx0, scale, lbs, ubs, du_free],
        [ca.if_else(done, clip(current[2]), current[3]), ca.if_else(done, QP_SOLVED, QP_CAPPED), current[8]],
        ["A", "B", "d", "r", "E", "dx0", "G_diag", "lb", "ub", "du_free"],
        ["du", "qp_status", "qp_iterations"],
    )
