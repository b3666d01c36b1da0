"""The shortcuts of the recursions' spatial algebra against the plain products they replace
(issue 22: the mass matrix in fewer operations than casadi_kin_dyn's ``crba``).

``_rotate_symmetric`` computes ``R S R^T`` of a symmetric ``S`` from a decomposition that holds
for a rotation only; ``_rotated`` picks it or the plain product by their operation counts;
``_crba_last_transfer`` makes the entries of a root joint without carrying the forces.  Each is
checked against the plain formula at random rotations, axes and forces (relative 1e-13); the
whole mass matrix is checked against Pinocchio in ``test_robot_pinocchio.py``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from casadi_manip.model import rnea

unit = st.floats(-1.0, 1.0, allow_nan=False)


def _rotation(quaternion) -> np.ndarray:
    w, x, y, z = np.asarray(quaternion) / np.linalg.norm(quaternion)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


quaternions = st.tuples(unit, unit, unit, unit).filter(lambda v: np.linalg.norm(v) > 0.1)
symmetric = st.tuples(*[st.floats(-10.0, 10.0, allow_nan=False)] * 6)


def _matrix(entries) -> np.ndarray:
    a, b, c, d, e, f = entries
    return np.array([[a, b, d], [b, c, e], [d, e, f]])


@settings(max_examples=200, deadline=None)
@given(quaternions, symmetric)
def test_the_symmetric_rotation_is_r_s_r_transposed(quaternion, entries):
    R, S = _rotation(quaternion), _matrix(entries)
    ours = np.array(ca.DM(rnea._rotate_symmetric(ca.DM(R), ca.DM(S))))
    expected = R @ S @ R.T
    np.testing.assert_allclose(ours, expected, rtol=0, atol=1e-13 * (1 + np.abs(S).max()))
    assert np.array_equal(ours, ours.T)


def test_the_cheaper_rotation_is_picked_and_right_for_both_kinds_of_axis():
    """An axis along z (constant entries: the plain product folds them) and an oblique one: the
    formula ``_rotated`` picks takes the fewer operations of the two, and all give ``R S R^T``."""
    q = ca.SX.sym("q")
    S = ca.tril2symm(ca.SX.sym("S", ca.Sparsity.lower(3)))
    x = ca.vertcat(q, *ca.symvar(S))
    rng = np.random.default_rng(3)
    x0 = ca.DM(rng.normal(size=7))
    cheaper = []
    for R0, axis in (
        (np.eye(3), np.array([0.0, 0.0, 1.0])),
        (_rotation(rng.normal(size=4)), rng.normal(size=3)),
    ):
        R = ca.DM(R0) @ rnea._rotation_about(axis / np.linalg.norm(axis), q)
        Rn, Sn = (np.array(ca.Function("f", [x], [M])(x0)) for M in (R, S))
        ops = {}
        for name, rotate in (
            ("picked", rnea._rotated),
            ("decomposed", rnea._rotate_symmetric),
            ("plain", lambda R, S: rnea._symmetric(R @ S @ R.T)),
        ):
            f = ca.Function("f", [x], [rotate(R, S)], {"cse": True})
            ops[name] = f.n_instructions()
            np.testing.assert_allclose(np.array(f(x0)), Rn @ Sn @ Rn.T, rtol=0, atol=1e-13 * np.abs(Sn).max())
        assert ops["picked"] == min(ops["decomposed"], ops["plain"])
        cheaper.append(min(("decomposed", "plain"), key=ops.get))
    assert cheaper == ["plain", "decomposed"]  # each formula is the cheaper one somewhere


@settings(max_examples=100, deadline=None)
@given(quaternions, st.tuples(unit, unit, unit), st.tuples(unit, unit, unit), st.booleans())
def test_the_entries_at_a_root_joint_are_those_of_the_forces_carried_there(quaternion, r, axis, revolute):
    """``S_k . (X^T f)`` (the forces carried up, ``_crba_transfer``) against ``(X S_k) . f``
    (``_crba_last_transfer``), for three random forces."""
    if np.linalg.norm(axis) < 0.1:
        axis = (0.0, 0.0, 1.0)
    kind = ("revolute" if revolute else "prismatic", tuple(np.asarray(axis) / np.linalg.norm(axis)), 1.3)
    placement = (ca.DM(_rotation(quaternion)), ca.DM(r))
    rng = np.random.default_rng(abs(hash((quaternion, r))) % 2**32)
    forces = [(ca.DM(rng.normal(size=3)), ca.DM(rng.normal(size=3))) for _ in range(3)]
    carried, entries = rnea._crba_transfer(kind, placement, forces)
    none, direct = rnea._crba_last_transfer(kind, placement, forces)
    assert none == [] and len(carried) == 3
    np.testing.assert_allclose(
        [float(d) for d in direct], [float(d) for d in entries], rtol=1e-13, atol=1e-13
    )
