"""The finite-horizon controllability Gramian, minimum energy and scaling, against closed
forms, python-control (where it answers) and quadrature (issue 13)."""

import json

import control
import numpy as np
import pytest
from scipy.linalg import expm

import casadi_manip as cm
from casadi_manip.analysis.gramian import (
    controllability_gramian,
    describe_direction,
    gramian_report,
    minimum_energy,
    scale_system,
)
from casadi_manip.cli import main


def quadrature_gramian(A, B, T, n=4001):
    t = np.linspace(0.0, T, n)
    vals = np.array([expm(A * s) @ B @ B.T @ expm(A.T * s) for s in t])
    return np.trapezoid(vals, t, axis=0)


def test_double_integrator_closed_form():
    for T in (0.5, 1.0, 3.0):
        W = controllability_gramian([[0, 1], [0, 0]], [[0], [1]], T)
        np.testing.assert_allclose(W, [[T**3 / 3, T**2 / 2], [T**2 / 2, T]], rtol=1e-13)


def test_stable_system_converges_to_python_control():
    """For a stable A, W(T) tends to the infinite-horizon Gramian, which python-control
    gives as the solution of A W + W A^T + B B^T = 0 (``control.lyap``; ``control.gram``
    needs slycot, which is not installed)."""
    rng = np.random.default_rng(0)
    A = rng.normal(size=(4, 4)) - 4 * np.eye(4)
    assert np.linalg.eigvals(A).real.max() < 0
    B = rng.normal(size=(4, 2))
    W_inf = control.lyap(A, B @ B.T, method="scipy")
    np.testing.assert_allclose(controllability_gramian(A, B, 40.0), W_inf, rtol=1e-9, atol=1e-12)


def test_unstable_linearization_of_the_paper(robots):
    """The paper's A has an eigenvalue near +3 (control.gram refuses it); W(T) satisfies
    A W + W A^T + B B^T = e^{AT} B B^T e^{A^T T} and equals the quadrature."""
    robot = robots["eq39"]
    A, B = cm.linearize(robot, cm.interleave([0, 0.45, 0.45, 0.45], np.zeros(4)), np.zeros(4))
    assert np.linalg.eigvals(A).real.max() > 1
    T = 0.5
    W = controllability_gramian(A, B, T)
    E = expm(A * T)
    lhs, rhs = A @ W + W @ A.T + B @ B.T, E @ B @ B.T @ E.T
    np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-9 * np.abs(rhs).max())
    np.testing.assert_allclose(W, quadrature_gramian(A, B, T), rtol=1e-5, atol=1e-6 * np.abs(W).max())
    assert np.linalg.eigvalsh(W).min() > 0


def test_minimum_energy_control_reaches_the_target_with_that_energy():
    """u*(t) = B^T e^{A^T (T - t)} W^-1 d steers x' = Ax + Bu to x_T with energy d^T W^-1 d."""
    rng = np.random.default_rng(1)
    A, B = rng.normal(size=(3, 3)), rng.normal(size=(3, 1))
    T, x0, xT = 1.5, rng.normal(size=3), rng.normal(size=3)
    W = controllability_gramian(A, B, T)
    d = xT - expm(A * T) @ x0
    lam = np.linalg.solve(W, d)
    t = np.linspace(0, T, 6001)
    u = np.array([(B.T @ expm(A.T * (T - s)) @ lam).item() for s in t])
    # x(T) = e^{AT} x0 + int e^{A (T - s)} B u(s) ds
    xs = expm(A * T) @ x0 + np.trapezoid(
        np.array([expm(A * (T - s)) @ B[:, 0] * us for s, us in zip(t, u, strict=False)]), t, axis=0
    )
    np.testing.assert_allclose(xs, xT, atol=1e-6)
    assert minimum_energy(A, B, T, xT, x0) == pytest.approx(np.trapezoid(u**2, t), rel=1e-6)


def test_uncontrollable_target_and_bad_input_raise():
    A, B = np.zeros((2, 2)), np.array([[1.0], [0.0]])  # the second state cannot move
    assert minimum_energy(A, B, 1.0, [2.0, 0.0]) == pytest.approx(4.0)
    with pytest.raises(ValueError, match="uncontrollable"):
        minimum_energy(A, B, 1.0, [0.0, 1.0])
    with pytest.raises(ValueError, match="horizon"):
        controllability_gramian(A, B, 0.0)
    with pytest.raises(ValueError, match="too long"):
        controllability_gramian(np.diag([100.0, -1.0]), np.ones((2, 1)), 10.0)
    with pytest.raises(ValueError, match="B must have shape"):
        controllability_gramian(A, np.ones((3, 1)), 1.0)


def test_scaling_and_directions():
    rng = np.random.default_rng(2)
    A, B = rng.normal(size=(4, 4)), rng.normal(size=(4, 2))
    sx, su = np.array([1.0, 2.0, 0.5, 3.0]), np.array([10.0, 0.1])
    As, Bs = scale_system(A, B, sx, su)
    W = controllability_gramian(A, B * su, 1.0)
    np.testing.assert_allclose(controllability_gramian(As, Bs, 1.0), W / np.outer(sx, sx), rtol=1e-10)
    names = ["a", "b", "c", "d"]
    assert describe_direction([0, 0, -1.0, 0], names) == "mostly c (1.00)"
    assert describe_direction([0.6, 0.0, 0.0, 0.8], names) == "mostly d (0.80) and a (0.60)"
    rep = gramian_report(
        np.zeros((2, 2)), np.diag([1.0, 10.0]), 1.0, ["slow", "fast"], [1.0, 1.0], [1.0, 1.0]
    )
    assert rep.weakest == "mostly slow (1.00)" and rep.strongest == "mostly fast (1.00)"
    assert rep.condition_number == pytest.approx(100.0) and rep.worst_energy == pytest.approx(1.0)


def test_cli_reports_the_scaled_gramian(capsys):
    assert main(["controllability", "--model", "eq39", "--json", "--horizon", "0.5"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["horizon"] == 0.5 and len(out["gramian_eigenvalues"]) == 8
    assert out["weakest_direction"].startswith("mostly th")
    assert main(["controllability", "--model", "eq39"]) == 0
    text = capsys.readouterr().out
    assert "weakest direction: mostly" in text and "finite-horizon Gramian" in text
