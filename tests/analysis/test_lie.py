"""gh-21: nonlinear controllability by Lie brackets, against closed forms.

Conventions of the closed forms: ``[X, Y] = (dY/dx) X - (dX/dx) Y``; the degree of a bracket is
the number of fields in it (``g1`` has degree 1, ``[g1,g2]`` 2, ``[g1,[g1,g2]]`` 3).
"""

from __future__ import annotations

import json
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip import _budget
from casadi_manip.analysis import lie as lie_module
from casadi_manip.analysis.lie import (
    MAX_BRACKETS,
    hall_count,
    lie_rank,
    robot_lie_rank,
    robot_vector_fields,
)
from casadi_manip.cli.main import main
from casadi_manip.model.dh import DHRow

UR5 = Path(__file__).resolve().parent.parent / "data" / "robots" / "ur5_robot.urdf"
#: Closed forms against computed brackets: a few roundings of the trigonometric functions.
EXACT = 1e-13


def column(*entries) -> ca.SX:
    return ca.vertcat(*entries)


def unicycle():
    """``xdot = (cos th v, sin th v, w)``: drift-free, ``G = [g1 g2]``."""
    s = ca.SX.sym("s", 3)
    return s, ca.horzcat(column(ca.cos(s[2]), ca.sin(s[2]), 0), column(0, 0, 1))


def field(res, name: str) -> np.ndarray:
    return res.values[:, res.basis.index(name)]


# ------------------------------------------------------------------ drift-free kinematics
def test_the_unicycle_is_accessible_at_degree_2_where_its_linearization_is_not():
    s, G = unicycle()
    th = 0.7
    x0 = np.array([0.3, -1.2, th])
    res = lie_rank(None, G, x0, x=s)
    assert (res.rank, res.depth, res.n_states, res.full) == (3, 2, 3, True)
    assert res.basis == ("g1", "g2", "[g1,g2]") and res.growth == (2, 3)
    assert not res.drift and res.strong_rank == 3
    np.testing.assert_allclose(field(res, "[g1,g2]"), [np.sin(th), -np.cos(th), 0.0], atol=EXACT)
    np.testing.assert_allclose(field(res, "g1"), [np.cos(th), np.sin(th), 0.0], atol=EXACT)
    # Drift-free, at zero input: A = d(G u)/dx = 0 and B = G(x0), of rank 2.
    G0 = np.array(ca.Function("G", [s], [G])(x0))
    linear = cm.controllability(np.zeros((3, 3)), G0)
    assert linear.rank == 2 and not linear.controllable


def test_the_kinematic_car_needs_degree_3():
    """States (x, y, th, phi), inputs (v, steering rate): ``g1 = (cos th, sin th, tan phi / L, 0)``,
    ``g2 = e4``; ``[g1,g2] = -(0, 0, 1 / (L cos^2 phi), 0)`` and
    ``[g1,[g1,g2]] = (-sin th, cos th, 0, 0) / (L cos^2 phi)``."""
    s = ca.SX.sym("s", 4)
    L = 0.8
    G = ca.horzcat(column(ca.cos(s[2]), ca.sin(s[2]), ca.tan(s[3]) / L, 0), column(0, 0, 0, 1))
    th, phi = -0.4, 0.3
    res = lie_rank(None, G, [1.0, 2.0, th, phi], x=s)
    assert (res.rank, res.depth, res.growth) == (4, 3, (2, 3, 4))
    assert res.basis == ("g1", "g2", "[g1,g2]", "[g1,[g1,g2]]")
    sec2 = 1.0 / np.cos(phi) ** 2
    np.testing.assert_allclose(field(res, "[g1,g2]"), [0, 0, -sec2 / L, 0], atol=EXACT)
    np.testing.assert_allclose(
        field(res, "[g1,[g1,g2]]"), [-np.sin(th) * sec2 / L, np.cos(th) * sec2 / L, 0, 0], atol=EXACT
    )
    assert res.max_depth == 4  # the default: n


def test_a_differential_drive_base_with_a_two_joint_arm():
    """States (x, y, th, q1, q2), inputs (v, w, qd1, qd2): the arm's joints are driven directly,
    the base sideways only by ``[g1,g2] = (sin th, -cos th, 0, 0, 0)``."""
    s = ca.SX.sym("s", 5)
    e = np.eye(5)
    G = ca.horzcat(
        column(ca.cos(s[2]), ca.sin(s[2]), 0, 0, 0), ca.DM(e[:, 2]), ca.DM(e[:, 3]), ca.DM(e[:, 4])
    )
    th = 2.5
    x0 = np.array([0.0, 0.0, th, 0.4, -1.1])
    res = lie_rank(None, G, x0, x=s)
    assert (res.rank, res.depth, res.growth) == (5, 2, (4, 5))
    assert res.basis == ("g1", "g2", "g3", "g4", "[g1,g2]")
    np.testing.assert_allclose(field(res, "[g1,g2]"), [np.sin(th), -np.cos(th), 0, 0, 0], atol=EXACT)
    G0 = np.array(ca.Function("G", [s], [G])(x0))
    assert cm.controllability(np.zeros((5, 5)), G0).rank == 4


def test_a_degree_that_adds_nothing_does_not_end_the_search():
    """``g1 = e1``, ``g2 = x1^2 e2`` at ``x = 0``: ``g2`` and ``[g1,g2] = 2 x1 e2`` vanish there, but
    ``[g1,[g1,g2]] = 2 e2`` does not.  Keeping only the brackets that raise the rank at ``x0`` would
    never build it; the default depth (``n = 2``) does not reach it, and says so."""
    s = ca.SX.sym("s", 2)
    G = ca.horzcat(column(1, 0), column(0, s[0] ** 2))
    res = lie_rank(None, G, [0.0, 0.0], x=s, max_depth=3)
    assert (res.rank, res.depth, res.growth, res.stalled) == (2, 3, (1, 1, 2), (2,))
    np.testing.assert_allclose(field(res, "[g1,[g1,g2]]"), [0, 2], atol=EXACT)
    short = lie_rank(None, G, [0.0, 0.0], x=s)
    assert (short.rank, short.full, short.max_depth, short.searched_depth, short.stalled) == (
        1,
        False,
        2,
        2,
        (2,),
    )


def test_chained_form_against_every_right_nested_bracket():
    """The chained form ``g1 = (1, 0, z2, z3)``, ``g2 = e2`` (rank 4 at degree 3) in linearly mixed
    states and inputs, against the rank of all right-nested brackets ``[X1,[X2,[...]]]`` (which span
    the free Lie algebra) computed independently with ``ca.jacobian``."""
    rng = np.random.default_rng(21)
    P = rng.normal(size=(4, 4))
    T = rng.normal(size=(2, 2))
    s = ca.SX.sym("s", 4)
    z = ca.solve(ca.DM(P), s)  # s = P z
    G = ca.mtimes(ca.DM(P), ca.mtimes(ca.horzcat(column(1, 0, z[1], z[2]), column(0, 1, 0, 0)), ca.DM(T)))
    x0 = rng.uniform(-1, 1, 4)
    res = lie_rank(None, G, x0, x=s)

    def bracket(X, Y):
        return ca.mtimes(ca.jacobian(Y, s), X) - ca.mtimes(ca.jacobian(X, s), Y)

    gens = [G[:, 0], G[:, 1]]
    layers = [gens]
    for _ in range(2):
        layers.append([bracket(X, Y) for X in gens for Y in layers[-1]])
    ranks = []
    for k in range(1, 4):
        fields = [X for layer in layers[:k] for X in layer]
        V = np.array(ca.Function("v", [s], [ca.horzcat(*fields)])(x0))
        ranks.append(np.linalg.matrix_rank(V))
    assert ranks == [2, 3, 4]
    assert (res.rank, res.depth, res.growth) == (4, 3, tuple(ranks))


@pytest.mark.parametrize("r,counts", [(2, [2, 1, 2, 3, 6, 9, 18]), (3, [3, 3, 8, 18, 48]), (7, [7, 21, 112])])
def test_hall_counts_are_witts(r, counts):
    assert [hall_count(r, k) for k in range(1, len(counts) + 1)] == counts


def test_every_hall_bracket_is_built_where_none_vanishes():
    """Dense fields, a tolerance no bracket passes: each degree builds exactly its Hall brackets."""
    rng = np.random.default_rng(3)
    s = ca.SX.sym("s", 4)

    def dense():
        return column(*[sum(rng.normal() * ca.sin(s[j] + rng.normal()) for j in range(4)) for _ in range(4)])

    f, G = dense(), ca.horzcat(dense(), dense())
    res = lie_rank(f, G, rng.uniform(-1, 1, 4), x=s, max_depth=4, tol=10.0)
    assert res.rank == 0 and res.growth == (0, 0, 0, 0)
    assert res.n_brackets == sum(hall_count(3, k) for k in range(1, 5))


def test_an_involutive_distribution_in_curved_coordinates_stays_rank_2():
    """``g_i = (dphi/dx)^-1 e_i`` for a nonlinear change of coordinates ``y = phi(x)``: their
    brackets vanish analytically but not in floating point; the tolerance must not take the
    rounding for a direction."""
    s = ca.SX.sym("s", 3)
    phi = column(s[0] + 0.5 * ca.sin(s[1] * s[2]), s[1] + 0.3 * s[0] ** 2, s[2] + ca.exp(0.4 * s[0]) * s[1])
    J = ca.jacobian(phi, s)
    G = ca.solve(J, ca.DM(np.eye(3)[:, :2]))
    for x0 in np.random.default_rng(5).uniform(-1, 1, (5, 3)):
        res = lie_rank(None, G, x0, x=s, max_depth=4)
        assert (res.rank, res.growth) == (2, (2, 2, 2, 2))


def curved_linear_system(seed: int, n: int = 5):
    """``y' = A y + B u`` with a controllable subspace of dimension 3, in the curved coordinates
    ``y = phi(x)``: every bracket lies analytically in the span of those of degree up to 2
    (``ad_f^k g = (-A)^k B`` in ``y``), and ``f`` adds one direction at a generic point."""
    rng = np.random.default_rng(seed)
    s = ca.SX.sym("s", n)
    c = rng.normal(size=(n, n))
    y = column(
        s[0],
        *[
            s[i] + 0.5 * ca.sin(ca.dot(c[i, :i], s[:i])) + 0.3 * ca.dot(c[i, :i], s[:i]) ** 2
            for i in range(1, n)
        ],
    )
    J = ca.jacobian(y, s)
    T = np.linalg.qr(rng.normal(size=(n, n)))[0]
    upper = np.block(
        [[rng.normal(size=(3, 3)), rng.normal(size=(3, 2))], [np.zeros((2, 3)), rng.normal(size=(2, 2))]]
    )
    A, B = T @ upper @ T.T, T @ np.vstack([rng.normal(size=(3, 2)), np.zeros((2, 2))])
    return s, ca.solve(J, ca.mtimes(ca.DM(A), y)), ca.solve(J, ca.DM(B)), rng.uniform(-1, 1, n)


@pytest.mark.parametrize("seed", [30, 45])
def test_rounding_is_not_taken_for_a_direction(seed):
    """At the linear test's tolerance ``n^2 eps`` the rounding of these brackets (some 1e-14 of
    the fields) passes for a fifth direction: "accessible", wrongly.  The default tolerance
    leaves it out."""
    s, f, G, x0 = curved_linear_system(seed)
    res = lie_rank(f, G, x0, x=s, max_depth=5)
    assert (res.rank, res.strong_rank, res.full) == (4, 3, False)
    assert res.growth[-1] == 4 and res.searched_depth == 5
    assert lie_rank(f, G, x0, x=s, max_depth=5, tol=25 * np.finfo(float).eps).rank == 5  # the trap


# ------------------------------------------------------------------ with drift
def unicycle_dynamics(m: float = 10.0, J: float = 0.1):
    """States (x, y, th, v, w), inputs (force, torque): ``f = (v cos th, v sin th, w, 0, 0)``,
    ``g1 = e4 / m``, ``g2 = e5 / J``."""
    s = ca.SX.sym("s", 5)
    f = column(s[3] * ca.cos(s[2]), s[3] * ca.sin(s[2]), s[4], 0, 0)
    G = ca.horzcat(column(0, 0, 0, 1 / m, 0), column(0, 0, 0, 0, 1 / J))
    return s, f, G


def test_the_unicycle_with_dynamics_at_rest():
    """At rest (v = w = 0): ``[f,g1] = -(cos th, sin th, 0, 0, 0) / m`` and ``[f,g2] = -e3 / J`` give
    rank 4 at degree 2; every bracket of degree 3 vanishes at rest (``[f,[f,g2]] = (-v sin th,
    v cos th, 0, 0, 0) / J``, the others identically); at degree 4
    ``[g1,[f,[f,g2]]] = (-sin th, cos th, 0, 0, 0) / (m J)``: rank 5.  The linearization there
    has rank 4: ``A^2 B = 0``."""
    m, J, th = 10.0, 0.1, 0.6
    s, f, G = unicycle_dynamics(m, J)
    x0 = np.array([1.0, -2.0, th, 0.0, 0.0])
    res = lie_rank(f, G, x0, x=s)
    assert (res.rank, res.depth, res.growth, res.stalled) == (5, 4, (2, 4, 4, 5), (3,))
    assert res.basis == ("g1", "g2", "[f,g1]", "[f,g2]", "[g1,[f,[f,g2]]]")
    assert res.drift and res.strong_rank == 5
    np.testing.assert_allclose(field(res, "[f,g1]"), [-np.cos(th) / m, -np.sin(th) / m, 0, 0, 0], atol=EXACT)
    np.testing.assert_allclose(field(res, "[f,g2]"), [0, 0, -1 / J, 0, 0], atol=EXACT)
    np.testing.assert_allclose(
        field(res, "[g1,[f,[f,g2]]]"), [-np.sin(th) / (m * J), np.cos(th) / (m * J), 0, 0, 0], atol=EXACT
    )
    jac = ca.Function("AB", [s], [ca.jacobian(f, s), G])
    A, B = (np.array(v) for v in jac(x0))
    assert cm.controllability(A, B).rank == 4


def test_the_unicycle_with_dynamics_moving_needs_degree_3():
    """At v != 0, ``f`` itself points along the heading and ``[f,[f,g2]] = v (-sin th, cos th, 0, 0, 0) / J``
    sideways."""
    m, J, th, v = 10.0, 0.1, 0.6, 0.5
    s, f, G = unicycle_dynamics(m, J)
    res = lie_rank(f, G, [0.0, 0.0, th, v, 0.0], x=s)
    assert (res.rank, res.depth, res.growth) == (5, 3, (3, 4, 5))
    np.testing.assert_allclose(
        field(res, "[f,[f,g2]]"), [-v * np.sin(th) / J, v * np.cos(th) / J, 0, 0, 0], atol=EXACT
    )


@pytest.mark.parametrize("unit", [1e-4, 1.0, 1e4])
@pytest.mark.parametrize("time_unit", [1e-4, 1.0, 1e3])
def test_the_rank_depends_neither_on_the_unit_of_the_inputs_nor_on_that_of_time(unit, time_unit):
    """Mass and inertia in other units (``m = 10 unit``, ``J = 0.1 unit``) and time in other units
    (``f`` and ``G`` divided by ``time_unit``): the bracket of degree 4 is ``1 / (m J time_unit^4)``
    in size, from 1e-20 to 1e+16."""
    s, f, G = unicycle_dynamics(10.0 * unit, 0.1 * unit)
    res = lie_rank(f / time_unit, G / time_unit, [0.0, 0.0, 0.3, 0.0, 0.0], x=s)
    assert (res.rank, res.depth) == (5, 4)


def test_inputs_of_unequal_units_are_compared_in_the_units_given():
    """A force on 1 g and a torque on 1e5 kg m^2: the torque's fields are 1e8 times weaker than the
    force's, beyond the default tolerance, until ``input_scale`` gives each input its unit."""
    m, J = 1e-3, 1e5
    s, f, G = unicycle_dynamics(m, J)
    x0 = [0.0, 0.0, 0.3, 0.0, 0.0]
    assert lie_rank(f, G, x0, x=s).rank < 5
    res = lie_rank(f, G, x0, x=s, input_scale=[m, J])
    assert (res.rank, res.depth) == (5, 4)


def test_accessible_but_not_strongly():
    """``f = e1``, ``g = e2``: ``[f,g] = 0``, so the strong accessibility distribution is ``span{g}``
    while ``f`` adds the second direction."""
    s = ca.SX.sym("s", 2)
    res = lie_rank(column(1, 0), column(0, 1), [0.0, 0.0], x=s)
    assert (res.rank, res.strong_rank, res.full, res.strongly_accessible) == (2, 1, True, False)
    assert res.basis == ("g1", "f") and res.depth == 1
    np.testing.assert_allclose(res.values, np.eye(2)[:, [1, 0]])
    strong = lie_rank(column(1, 0), column(0, 1), [0.0, 0.0], x=s, strong=True)
    assert (strong.rank, strong.strong_rank, strong.searched_depth) == (2, 1, 2)


def test_functions_and_expressions_give_the_same_result():
    s, f, G = unicycle_dynamics()
    x0 = [0.0, 0.0, 0.3, 0.0, 0.0]
    a = lie_rank(f, G, x0, x=s)
    b = lie_rank(ca.Function("f", [s], [f]), ca.Function("g", [s], [G]), x0)
    fs, gs = ca.Function("f", [s], [f]), ca.Function("g", [s], [G])
    sm = ca.MX.sym("s", 5)  # MX Functions that expand to SX
    c = lie_rank(ca.Function("f", [sm], [fs(sm)]), ca.Function("g", [sm], [gs(sm)]), x0)
    assert a.basis == b.basis == c.basis and a.growth == b.growth == c.growth
    np.testing.assert_array_equal(a.values, b.values)


# ------------------------------------------------------------------ robots
def test_the_vector_fields_of_a_robot_are_its_state_derivative():
    robot = cm.MobileManipulator("consistent")
    f, g = robot_vector_fields(robot)
    rng = np.random.default_rng(0)
    x0, tau = rng.uniform(-1, 1, 8), rng.uniform(-5, 5, 4)
    F0, G0 = np.array(f(x0)).ravel(), np.array(g(x0))
    np.testing.assert_allclose(F0 + G0 @ tau, robot.state_derivative(x0, tau), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(G0[0::2], 0.0)  # the rates do not depend on the torques
    np.testing.assert_allclose(G0[1::2], np.linalg.inv(robot.mass_matrix(x0[0::2])), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(F0[0::2], x0[1::2])


@pytest.mark.parametrize("moving", [False, True])
@pytest.mark.parametrize("which", ["ur5", "consistent"])
def test_a_fully_actuated_robot_is_accessible_at_degree_2_like_its_linearization(which, moving):
    """The ``g_i`` span the rates, ``[f,g_i]`` the positions: rank ``2 n`` at degree 2 (one bracket
    ``[f,g_i]`` fewer where ``f`` itself adds a direction, qd0 != 0), as the linear test."""
    robot = cm.Robot.from_urdf(UR5, tool="tool0") if which == "ur5" else cm.MobileManipulator(which)
    n = robot.n_dof
    rng = np.random.default_rng(n)
    q0 = rng.uniform(-1, 1, n)
    x0 = cm.interleave(q0, rng.uniform(-1, 1, n) if moving else np.zeros(n))
    res = robot_lie_rank(robot, x0)
    assert (res.rank, res.depth, res.n_states, res.full) == (2 * n, 2, 2 * n, True)
    assert res.growth == ((n + 1, 2 * n) if moving else (n, 2 * n))
    assert res.basis[:n] == tuple(f"g{i + 1}" for i in range(n)) and ("f" in res.basis) == moving
    assert res.n_brackets == 2 * n + 1  # f, the g_i and [f,g_i]: no other bracket is built
    # g_i is joint i's acceleration at x0, [f,g_i] moves its position.
    np.testing.assert_allclose(res.values[:, :n], np.eye(2 * n)[:, 1::2], atol=1e-10)
    np.testing.assert_allclose(res.values[0::2, n : 2 * n - moving], -np.eye(n)[:, : n - moving], atol=1e-10)
    A, B = cm.linearize(robot, x0, robot.gravity_vector(q0))
    assert cm.controllability(A, B).rank == res.rank
    torques = lie_rank(*robot_vector_fields(robot), x0)  # the torques as inputs: the same here
    assert (torques.rank, torques.depth) == (2 * n, 2)


def test_a_chain_with_a_light_wrist_is_accessible_with_accelerations_as_inputs():
    """Two links of 1e-7 kg: cond D(q0) ~ 4e8.  With the torques as inputs the fields spread over
    that, and the default tolerance loses two directions; as accelerations at x0 they do not."""
    rows = [DHRow(a=0.3, alpha=np.pi / 2 if i % 2 else 0.0, d=0.1) for i in range(4)]
    robot = cm.Robot.from_dh(rows, masses=[2.0, 2.0, 1e-7, 1e-7])
    rng = np.random.default_rng(4)
    q0, qd0 = rng.uniform(-1, 1, 4), rng.uniform(-1, 1, 4)
    x0 = cm.interleave(q0, qd0)
    assert np.linalg.cond(robot.mass_matrix(q0)) > 1e8
    assert lie_rank(*robot_vector_fields(robot), x0, max_depth=2).rank < 8
    res = robot_lie_rank(robot, x0)
    assert (res.rank, res.depth) == (8, 2) and res.singular_values[-1] > 1e-3


def test_a_singular_mass_matrix_is_refused_before_the_brackets():
    """The consistent robot without link inertias, arm stretched up: D(q0) is singular."""
    names = ("I_wy", "I_1z", "I_2y", "I_2z", "I_3y", "I_3z")
    flat = cm.MobileManipulator("consistent", cm.Parameters(**dict.fromkeys(names, 0.0)))
    x0 = cm.interleave([0.0, 0.0, np.pi / 2, 0.0], np.zeros(4))
    with pytest.raises(
        cm.NumericalError, match=r"robot_lie_rank: the mass matrix is singular or ill-conditioned"
    ):
        robot_lie_rank(flat, x0)
    with pytest.raises(ValueError, match=r"x0 must have shape \(8\)"):
        robot_lie_rank(flat, np.zeros(6))
    with pytest.raises(ValueError, match="robot must be"):
        robot_vector_fields("ur5")


def test_the_command_line_prints_both_ranks(capsys):
    assert main(["controllability", "--robot", str(UR5), "--tool", "tool0", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out["rank"], out["lie_rank"], out["lie_depth"], out["lie_full"]) == (12, 12, 2, True)
    assert out["controllable"] and out["lie_growth"] == [6, 12] and len(out["lie_basis"]) == 12
    assert main(["controllability", "--model", "eq39", "--u0", "0", "0", "0", "0", "--lie-depth", "1"]) == 0
    text = capsys.readouterr().out
    assert "8 of 8" in text and "controllable" in text
    assert "linear rank    8 of 8: is the linearization at x0 controllable" in text
    assert "Lie rank       4 of 8: is the nonlinear system locally accessible at x0" in text
    assert "not shown by the brackets up to degree 1" in text


def test_the_command_line_refuses_a_bad_lie_depth(capsys):
    assert main(["controllability", "--lie-depth", "0"]) == 2
    assert "--lie-depth must be a positive integer, got '0'" in capsys.readouterr().err


# ------------------------------------------------------------------ bad input
def test_bad_fields_are_refused_naming_them():
    s, G = unicycle()
    x0 = [0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match=r"f must give an \(3, 1\) vector, got shape \(3, 2\)"):
        lie_rank(ca.horzcat(G[:, 0], G[:, 0]), G, x0, x=s)
    with pytest.raises(ValueError, match=r"g must give an \(3, m\) matrix"):
        lie_rank(None, G[:2, :], x0, x=s)
    with pytest.raises(ValueError, match=r"f must be a casadi.Function of one input x of shape \(3, 1\)"):
        lie_rank(ca.Function("f", [s, ca.SX.sym("y")], [G[:, 0]]), ca.Function("g", [s], [G]), x0)
    with pytest.raises(ValueError, match=r"f must be a casadi.Function of one input x of shape \(3, 1\)"):
        lie_rank(ca.Function("f", [s[:2]], [s[:2]]), ca.Function("g", [s], [G]), x0)
    with pytest.raises(ValueError, match=r"g must be a casadi.Function x -> G\(x\) or an SX expression"):
        lie_rank(None, np.eye(3), x0)
    with pytest.raises(ValueError, match="f must be None or a Function like g"):
        lie_rank(G[:, 0], ca.Function("g", [s], [G]), x0)
    with pytest.raises(ValueError, match="x must be a column of distinct casadi.SX symbols"):
        lie_rank(None, G, x0)
    with pytest.raises(ValueError, match="x must be a column of distinct casadi.SX symbols"):
        lie_rank(None, G, x0, x=2 * s)
    with pytest.raises(ValueError, match="x must be None where f and g are casadi.Functions"):
        lie_rank(None, ca.Function("g", [s], [G]), x0, x=s)
    y = ca.SX.sym("y")
    with pytest.raises(ValueError, match="f and g must depend on x alone"):
        lie_rank(None, G * y, x0, x=s)
    xm = ca.MX.sym("x", 3)
    with pytest.raises(ValueError, match="g must be an SX Function or an MX Function that expands"):
        lie_rank(None, ca.Function("g", [xm], [ca.solve(ca.MX.eye(3) + xm @ xm.T, ca.MX.eye(3))]), x0)


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"x0": [0.0, 0.0]}, r"x0 must have shape \(3\)"),
        ({"x0": [0.0, np.nan, 0.0]}, "x0 must be finite"),
        ({"x0": "0 0 0"}, "x0 must be"),
        ({"max_depth": 0}, "max_depth must be an integer >= 1"),
        ({"max_depth": -2}, "max_depth must be an integer >= 1"),
        ({"max_depth": 2.0}, "max_depth must be an integer >= 1"),
        ({"max_depth": True}, "max_depth must be an integer >= 1"),
        ({"tol": 0.0}, "tol must be positive"),
        ({"tol": float("nan")}, "tol must be positive"),
        ({"state_scale": [1.0, -1.0, 1.0]}, "state_scale must be positive"),
        ({"state_scale": [1.0, 1.0]}, r"state_scale must have shape \(3\)"),
        ({"input_scale": [1.0, 0.0]}, "input_scale must be positive"),
    ],
)
def test_bad_arguments_are_refused_naming_them(kwargs, message):
    s, G = unicycle()
    args = {"x0": [0.0, 0.0, 0.0], **kwargs}
    with pytest.raises(ValueError, match=message):
        lie_rank(None, G, args.pop("x0"), x=s, **args)


def test_a_max_depth_beyond_the_budget_is_refused_up_front(monkeypatch):
    s, G = unicycle()
    depth = next(k for k in range(1, 40) if sum(hall_count(2, j) for j in range(1, k + 1)) > MAX_BRACKETS)
    with pytest.raises(
        ValueError,
        match=rf"max_depth={depth} may need \d+ brackets of 2 fields, more than {MAX_BRACKETS}: give max_depth <= \d+",
    ):
        lie_rank(None, G, [0.0, 0.0, 0.0], x=s, max_depth=depth)
    nodes = lie_module.MAX_NODES
    monkeypatch.setattr(lie_module, "MAX_NODES", 100)
    with pytest.raises(ValueError, match=r"max_depth=6 may need brackets of .* SX nodes"):
        lie_rank(None, G, [0.0, 0.0, 0.0], x=s, max_depth=6)
    monkeypatch.setattr(lie_module, "MAX_NODES", nodes)
    monkeypatch.setattr(_budget, "available_memory", lambda: 10**3)
    with pytest.raises(ValueError, match=r"max_depth=6 would need about .* of memory.*max_depth <= "):
        lie_rank(None, G, [0.0, 0.0, 0.0], x=s, max_depth=6)
    # The default depth is cut to what fits, and says so.
    assert lie_rank(None, G, [0.0, 0.0, 0.0], x=s).max_depth < 3


def test_a_field_that_is_not_finite_at_x0_raises_numerical_error():
    s = ca.SX.sym("s", 2)
    with pytest.raises(cm.NumericalError, match="lie_rank returned a non-finite result"):
        lie_rank(None, ca.horzcat(column(1 / s[0], 0), column(0, 1)), [0.0, 1.0], x=s)
    with pytest.raises(cm.NumericalError, match="lie_rank returned a non-finite result"):
        lie_rank(
            None, ca.horzcat(column(1, 0), column(0, ca.exp(1e3 * s[0]))), [0.709, 0.0], x=s, max_depth=2
        )
