"""gh-19: the controllability verdict by the staircase form, right at 2 to 64 states.

The rank came from numpy's default tolerance on ``[B AB ... A^(n-1) B]``, whose singular
values span more orders of magnitude than floating point resolves on a 7-joint arm: fully
actuated arms were "NOT controllable" (or the rank "cannot be decided") while their Gramian
was positive definite.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.analysis.gramian import gramian_report
from casadi_manip.cli.controllability import state_and_input_scales
from casadi_manip.cli.main import main
from casadi_manip.model.dh import DHRow

UR5 = Path(__file__).resolve().parent.parent / "data" / "robots" / "ur5_robot.urdf"


def chain(n: int, light_wrist: bool = True, gravity=(0.0, 0.0, -9.81)) -> cm.Robot:
    """A spatial DH chain of ``n`` revolute joints with limits; the last two links weigh
    1e-3 kg where ``light_wrist`` (and there are more than two), the others 0.5 to 3 kg."""
    rows = [
        DHRow(
            a=0.3, alpha=np.pi / 2 if i % 2 else 0.0, d=0.1, lower=-2.0, upper=2.0, velocity=2.0, effort=50.0
        )
        for i in range(n)
    ]
    masses = [
        1e-3 if light_wrist and n > 2 and i >= n - 2 else 0.5 + 2.5 * ((i * 7) % 5) / 4 for i in range(n)
    ]
    return cm.Robot.from_dh(rows, masses=masses, gravity=gravity)


def linearized(robot: cm.Robot, rng, moving: bool = True):
    n = robot.n_dof
    q = rng.uniform(-1.0, 1.0, n)
    qd = rng.uniform(-1.0, 1.0, n) if moving else np.zeros(n)
    return cm.linearize(robot, cm.interleave(q, qd), robot.gravity_vector(q))


def gramian(robot: cm.Robot, A, B, horizon: float = 1.0):
    xs, us = state_and_input_scales(robot)
    return gramian_report(A, B, horizon, [str(i) for i in range(A.shape[0])], xs, us)


def assert_no_contradiction(rep, gram):
    """A positive definite Gramian means rank n; a rank below n, a Gramian that is not."""
    if gram.positive_definite:
        assert rep.controllable
    if not rep.controllable:
        assert not gram.positive_definite


@pytest.mark.parametrize("n", [1, 2, 3, 5, 7, 12, 19, 32])
def test_fully_actuated_chains_are_controllable(n):
    robot = chain(n)
    A, B = linearized(robot, np.random.default_rng(n))
    xs, us = state_and_input_scales(robot)
    rep = cm.controllability(A, B, None, xs, us)
    assert rep.rank == 2 * n and rep.controllable
    assert rep.tol == pytest.approx((2 * n) ** 2 * np.finfo(float).eps)
    raw = cm.controllability(A, B)  # unscaled: the same verdict
    assert raw.rank == 2 * n
    gram = gramian(robot, A, B)
    assert_no_contradiction(rep, gram)
    if n <= 7:  # where the Gramian's condition is within floating point, it shows it too
        assert gram.positive_definite


def test_a_32_joint_chain_whose_krylov_matrix_cannot_decide():
    """The case of the report: numpy's rank of [B AB ...] is far below 64 here."""
    robot = chain(32)
    A, B = linearized(robot, np.random.default_rng(32))
    rep = cm.controllability(A, B)
    assert np.linalg.matrix_rank(rep.matrix) < 64  # the old decision
    assert rep.rank == 64


def test_a_tree_is_controllable():
    """Two chains on one base link (a URDF tree), every joint actuated."""
    joint = """
  <joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>
    <origin xyz="{xyz}" rpy="0 0 0"/><axis xyz="{axis}"/>
    <limit lower="-2" upper="2" velocity="3" effort="40"/></joint>"""
    link = """
  <link name="{name}"><inertial><origin xyz="0 0 0.1"/><mass value="{mass}"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>"""
    links = "".join(link.format(name=f"l{i}", mass=m) for i, m in enumerate([5.0, 2.0, 1.0, 2.0, 0.001]))
    joints = "".join(
        joint.format(name=f"j{i}", parent=p, child=f"l{i}", xyz=xyz, axis=ax)
        for i, (p, xyz, ax) in enumerate(
            [
                ("l0", "0.2 0 0.1", "0 1 0"),
                ("l1", "0 0 0.3", "1 0 0"),
                ("l0", "-0.2 0 0.1", "0 1 0"),
                ("l3", "0 0 0.3", "0 0 1"),
            ],
            start=1,
        )
    )
    robot = cm.Robot.from_urdf(f'<robot name="tree">{links}{joints}\n</robot>', tool="l4")
    A, B = linearized(robot, np.random.default_rng(4))
    xs, us = state_and_input_scales(robot)
    rep = cm.controllability(A, B, None, xs, us)
    assert rep.rank == 8
    assert_no_contradiction(rep, gramian(robot, A, B))


def test_the_ur5_is_controllable(capsys):
    assert main(["controllability", "--robot", str(UR5), "--tool", "tool0", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["rank"] == 12 and out["controllable"] and out["gramian_positive_definite"]
    assert main(["controllability", "--robot", str(UR5), "--tool", "tool0", "--no-scale"]) == 0
    assert "12 of 12 by the staircase form (unscaled" in capsys.readouterr().out


def test_a_double_integrator_with_a_decoupled_unactuated_mode():
    """x1'' = u, x3' = -x3: the third state is reached by nothing, rank 2 of 3."""
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    B = np.array([[0.0], [1.0], [0.0]])
    rep = cm.controllability(A, B)
    assert rep.rank == 2 and not rep.controllable
    # an input that reaches no state adds nothing; one that reaches x3 makes it controllable
    assert cm.controllability(A, np.column_stack([B[:, 0], np.zeros(3)])).rank == 2
    assert cm.controllability(A, np.column_stack([B[:, 0], [0.0, 0.0, 1e-6]])).rank == 3
    assert cm.controllability(A, np.zeros((3, 2))).rank == 0


@pytest.mark.parametrize("n, passive", [(2, 0), (4, 1), (8, 7), (16, 3), (32, 20)])
def test_a_chain_with_a_passive_joint_without_gravity_at_rest(n, passive):
    """Without gravity and at rest, x = (q, qd) linearizes to q' = qd, qd' = M^-1 u: with
    joint ``passive`` unactuated, [B AB] = [[0, M^-1 S], [M^-1 S, 0]] and A^2 = 0, so the
    rank is 2 (n - 1) exactly, whatever the pose and the masses."""
    robot = chain(n, gravity=(0.0, 0.0, 0.0))
    A, B = linearized(robot, np.random.default_rng(n), moving=False)
    Bp = np.delete(B, passive, axis=1)
    rep = cm.controllability(A, Bp)
    assert rep.rank == 2 * (n - 1) and not rep.controllable
    xs, us = state_and_input_scales(robot)
    scaled = cm.controllability(A, Bp, None, xs, np.delete(us, passive))
    assert scaled.rank == 2 * (n - 1)
    full = cm.controllability(A, B, None, xs, us)
    assert full.rank == 2 * n
    gram = gramian_report(A, Bp, 1.0, [str(i) for i in range(2 * n)], xs, np.delete(us, passive))
    assert not gram.positive_definite
    assert_no_contradiction(scaled, gram)


def test_the_tolerance_decides_a_weak_input():
    """An input of relative size 1e-10 counts at the default tolerance, not at tol = 1e-8."""
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    B = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1e-10]])
    assert cm.controllability(A, B).rank == 3
    assert cm.controllability(A, B, tol=1e-8).rank == 2


def test_the_cli_offers_the_remedies_its_message_names(capsys):
    """An absurd operating point: the message names --qd0, --scale and --tol, not a function."""
    code = main(["controllability", "--qd0", "1e40", "1e40", "1e40", "1e40"])
    err = capsys.readouterr().err
    assert code == 2 and "cannot be decided" in err
    assert "--qd0" in err and "--scale" in err and "--tol" in err and "scale_system" not in err
    # --tol decides the rank; the Gramian over 1 s then overflows, and its message names --horizon
    assert main(["controllability", "--qd0", "1e40", "1e40", "1e40", "1e40", "--tol", "1e-3"]) == 2
    err = capsys.readouterr().err
    assert "cannot be decided" not in err and "--horizon" in err
