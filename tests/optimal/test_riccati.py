"""The RTI's QP on its stage structure (casadi_manip.optimal.riccati): the Riccati recursion, the
rollouts and the adjoint against the same LQ problem condensed by hand with numpy (the states
eliminated, ``dX = S_x dx_0 + S_u dU + S_d``), and the box QP against qpOASES on that condensed
problem.  Random stages: ``A`` near the identity, ``B`` dense, ``Q`` positive semidefinite (a
zero weight included), ``Q_terminal`` positive definite, ``R`` positive definite.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from casadi_manip.optimal.riccati import QP_CAPPED, QP_SOLVED, Horizon, box_qp

N_X, N_U, H = 4, 2, 5
TOL = 1e-10  # relative, of the solution's magnitude


def _problem(seed: int):
    rng = np.random.default_rng(seed)
    A = [np.eye(N_X) + 0.2 * rng.standard_normal((N_X, N_X)) for _ in range(H)]
    B = [rng.standard_normal((N_X, N_U)) for _ in range(H)]
    d, r, E = rng.standard_normal((N_X, H)), rng.standard_normal((N_U, H)), rng.standard_normal((N_X, H))
    V = rng.standard_normal((N_X, N_X - 1))
    Q = V @ V.T  # rank N_X - 1: semidefinite
    QT = Q + np.eye(N_X)
    R = np.diag(rng.uniform(0.5, 2.0, N_U))
    dx0 = rng.standard_normal(N_X)
    return A, B, d, r, E, Q, QT, R, dx0


def _condensed(A, B, d, r, E, Q, QT, R, dx0):
    """``(Hc, g, c)``: ``cost(dU) = 1/2 du' Hc du + g' du + c`` with ``du = vec(dU)``, by hand."""
    Su = np.zeros((N_X * H, N_U * H))
    s = np.zeros(N_X * H)
    x = dx0
    for k in range(H):  # dx_{k+1} = A_k dx_k + B_k du_k + d_k
        x = A[k] @ x + d[:, k]
        s[k * N_X : (k + 1) * N_X] = x
        for j in range(k + 1):
            G = B[j]
            for i in range(j + 1, k + 1):
                G = A[i] @ G
            Su[k * N_X : (k + 1) * N_X, j * N_U : (j + 1) * N_U] = G
    W = np.zeros((N_X * H, N_X * H))
    for k in range(H):
        W[k * N_X : (k + 1) * N_X, k * N_X : (k + 1) * N_X] = QT if k == H - 1 else Q
    Rb = np.kron(np.eye(H), R)
    e = E.ravel(order="F") + s
    Hc = Su.T @ W @ Su + Rb
    g = Su.T @ W @ e + Rb @ r.ravel(order="F")
    c = 0.5 * e @ W @ e + 0.5 * r.ravel(order="F") @ Rb @ r.ravel(order="F")
    return Hc, g, c


def _functions(horizon: Horizon):
    """MX Functions of the horizon's operations, inputs ``(A, B, d, r, E, dx0, ...)``."""
    MX = ca.MX
    A, B = MX.sym("A", N_X, N_X * H), MX.sym("B", N_X, N_U * H)
    d, r, E, dx0 = MX.sym("d", N_X, H), MX.sym("r", N_U, H), MX.sym("E", N_X, H), MX.sym("dx0", N_X)
    free, z, dU = MX.sym("free", N_U, H), MX.sym("z", N_U, H), MX.sym("dU", N_U, H)
    data = [A, B, d, r, E]
    rev = horizon.reversed_data(*data)
    K, k, G = horizon.policy(rev, free, z)
    _, dU_pol, cost_pol = horizon.rollout(dx0, K, k, *data)
    dX, _, cost = horizon.open_loop(dx0, dU, *data)
    grad = horizon.gradient(rev, dX, dU)
    policy = ca.Function("policy", [*data, dx0, free, z], [dU_pol, cost_pol, G])
    open_loop = ca.Function("open_loop", [*data, dx0, dU], [dX, cost, grad])
    return policy, open_loop


def _stacked(A, B, d, r, E, dx0):
    return [np.hstack(A), np.hstack(B), d, r, E, dx0]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_riccati_policy_is_the_condensed_minimiser(seed):
    A, B, d, r, E, Q, QT, R, dx0 = _problem(seed)
    policy, _ = _functions(Horizon(H, N_X, N_U, Q, R, QT))
    Hc, g, c = _condensed(A, B, d, r, E, Q, QT, R, dx0)
    exact = -np.linalg.solve(Hc, g)
    dU, cost, G = (
        np.array(v) for v in policy(*_stacked(A, B, d, r, E, dx0), np.ones((N_U, H)), np.zeros((N_U, H)))
    )
    assert np.abs(dU.ravel(order="F") - exact).max() <= TOL * np.abs(exact).max()
    # the rollout's cost is the condensed cost, constant included
    assert abs(cost.item() - (0.5 * exact @ Hc @ exact + g @ exact + c)) <= TOL * abs(c)
    # G_diag is the curvature along u_k with the later torques optimal: between R_ii and H_ii
    Gd, Hd = G.ravel(order="F"), np.diag(Hc)
    assert np.all(Gd >= np.tile(np.diag(R), H) - 1e-12) and np.all(Gd <= Hd * (1 + 1e-12))
    assert Gd[-N_U:] == pytest.approx(Hd[-N_U:], rel=1e-12)  # the last stage has no later torques


@pytest.mark.parametrize("seed", [3, 4])
def test_a_masked_sweep_fixes_the_active_torques_and_minimises_over_the_rest(seed):
    A, B, d, r, E, Q, QT, R, dx0 = _problem(seed)
    policy, _ = _functions(Horizon(H, N_X, N_U, Q, R, QT))
    Hc, g, _ = _condensed(A, B, d, r, E, Q, QT, R, dx0)
    rng = np.random.default_rng(seed)
    free = (rng.uniform(size=(N_U, H)) < 0.5).astype(float)
    free[0, 0], free[1, 1] = 1.0, 0.0  # at least one of each
    z = (1 - free) * rng.standard_normal((N_U, H))
    F = free.ravel(order="F").astype(bool)
    fixed = z.ravel(order="F")[~F]
    exact = np.zeros(N_U * H)
    exact[~F] = fixed
    exact[F] = -np.linalg.solve(Hc[np.ix_(F, F)], g[F] + Hc[np.ix_(F, ~F)] @ fixed)
    dU = np.array(policy(*_stacked(A, B, d, r, E, dx0), free, z)[0]).ravel(order="F")
    assert np.array_equal(dU[~F], fixed)  # the fixed torques exactly
    assert np.abs(dU - exact).max() <= TOL * np.abs(exact).max()


def test_the_adjoint_gives_the_condensed_gradient():
    A, B, d, r, E, Q, QT, R, dx0 = _problem(5)
    _, open_loop = _functions(Horizon(H, N_X, N_U, Q, R, QT))
    Hc, g, c = _condensed(A, B, d, r, E, Q, QT, R, dx0)
    dU = np.random.default_rng(5).standard_normal((N_U, H))
    du = dU.ravel(order="F")
    _, cost, grad = (np.array(v) for v in open_loop(*_stacked(A, B, d, r, E, dx0), dU))
    expected = Hc @ du + g
    assert np.abs(grad.ravel(order="F") - expected).max() <= TOL * np.abs(expected).max()
    assert abs(cost.item() - (0.5 * du @ Hc @ du + g @ du + c)) <= TOL * abs(c)


@pytest.mark.parametrize("seed", range(6, 12))
def test_the_box_qp_equals_qpoases_on_the_condensed_problem(seed):
    A, B, d, r, E, Q, QT, R, dx0 = _problem(seed)
    horizon = Horizon(H, N_X, N_U, Q, R, QT)
    Hc, g, _ = _condensed(A, B, d, r, E, Q, QT, R, dx0)
    free_min = -np.linalg.solve(Hc, g)
    # bounds that cut the unconstrained minimiser: about half the torques active
    span = np.abs(free_min).max()
    lb, ub = np.full(N_U * H, -0.3 * span), np.full(N_U * H, 0.2 * span)
    solver = ca.conic(
        "reference",
        "qpoases",
        {"h": ca.Sparsity.dense(N_U * H, N_U * H), "a": ca.Sparsity(0, N_U * H)},
        {"printLevel": "none", "error_on_fail": True},
    )
    exact = np.array(solver(h=Hc, g=g, lbx=lb, ubx=ub)["x"]).ravel()
    assert np.sum((exact <= lb + 1e-9) | (exact >= ub - 1e-9)) >= 2
    qp = box_qp(horizon, 100, np.zeros(N_U * H))
    G = np.array(
        _functions(horizon)[0](*_stacked(A, B, d, r, E, dx0), np.ones((N_U, H)), np.zeros((N_U, H)))[2]
    )
    du, status, iterations = qp(*_stacked(A, B, d, r, E, dx0), G.ravel(order="F"), lb, ub, free_min)
    assert float(status) == QP_SOLVED and 1 <= float(iterations) <= 100
    assert np.abs(np.array(du).ravel() - exact).max() <= 1e-9 * span


def test_a_capped_box_qp_returns_the_best_clipped_iterate():
    A, B, d, r, E, Q, QT, R, dx0 = _problem(6)
    horizon = Horizon(H, N_X, N_U, Q, R, QT)
    Hc, g, _ = _condensed(A, B, d, r, E, Q, QT, R, dx0)
    free_min = -np.linalg.solve(Hc, g)
    span = np.abs(free_min).max()
    lb, ub = np.full(N_U * H, -0.3 * span), np.full(N_U * H, 0.2 * span)
    G = np.ones(N_U * H)
    solved = np.array(
        box_qp(horizon, 100, np.zeros(N_U * H))(*_stacked(A, B, d, r, E, dx0), G, lb, ub, free_min)[2]
    )
    assert solved.item() >= 2  # so that a cap of 1 binds
    du, status, iterations = box_qp(horizon, 1, np.zeros(N_U * H))(
        *_stacked(A, B, d, r, E, dx0), G, lb, ub, free_min
    )
    du = np.array(du).ravel()
    assert float(status) == QP_CAPPED and float(iterations) == 1
    assert np.all(du >= lb) and np.all(du <= ub)
    projected = np.clip(free_min, lb, ub)

    def cost(v):
        return 0.5 * v @ Hc @ v + g @ v

    assert cost(du) <= cost(projected) + 1e-12 * abs(cost(projected))
