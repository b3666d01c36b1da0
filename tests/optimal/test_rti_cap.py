"""The RTI's bounded QP (issue 22): ``max_qp_iterations`` caps the active-set iterations of a step;
a step that reaches the cap unsolved has the status ``"qp_capped"`` and applies the documented
fallback (the clipped iterate of least QP cost, within the bounds) only when asked to
(``on_failure="hold"``), in Python and in the generated C (its ``qp_status`` output).

Measured on 2 cores (UR5 holding home from 0.3 rad off on every joint, N = 10, R = 1e-2): the QP
needs 4, 3, 3, 2, 2, 1, 2, 1 iterations at the first samples; with the cap at 1 the first 7
steps are capped, and after 1 s the joint error is 5.06e-4 rad against 5.02e-4 rad uncapped.
The 2-link arm's set point (needing up to 9 iterations) with the cap at 1: 62 of 150 steps
capped, |e| 8.8e-6 rad after 1 s against 8.0e-6 rad.  The solved QP equals qpOASES' solution to
4.1e-12 N m (the Riccati recursion; 5.5e-12 with the condensed QP before).
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.codegen import CompilerNotFoundError
from casadi_manip.optimal import RTI, TrackingProblem, simulate_rti
from casadi_manip.optimal.rti import MAX_QP_ITERATIONS, QP_CAPPED, QP_SOLVED, QP_UNCONSTRAINED
from casadi_manip.paper import eq59_reference
from casadi_manip.simulate.signals import home_reference, reference

rti_module = sys.modules["casadi_manip.optimal.rti"]
UR5 = Path(__file__).resolve().parents[1] / "data" / "robots" / "ur5_robot.urdf"
HAS_CC = shutil.which(os.environ.get("CC", "cc")) is not None
BOUND_TOL = 1e-9  # [N m]
OFFSET = 0.3  # [rad] the start off the reference, on every joint: the first steps saturate


@pytest.fixture(scope="module")
def ur5():
    return cm.Robot.from_urdf(UR5, tool="tool0")


@pytest.fixture(scope="module")
def paper():
    return cm.MobileManipulator("consistent")


def _first_sample(robot, H: int):
    """``(x, q_ref, qd_ref)``: holding home, the state OFFSET off."""
    q_ref = np.tile(robot.q_home, (H + 1, 1))
    return cm.interleave(robot.q_home + OFFSET, np.zeros(robot.n_dof)), q_ref, np.zeros_like(q_ref)


def _qp(rti: RTI, x, w, ref, F_hat, p):
    """The condensed QP of a step, ``(H, g, lb, ub)`` over the torque steps ``du``
    (:meth:`RTI.condensed_qp`: the state steps eliminated, the independent formulation the
    RTI's Riccati recursion is checked against)."""
    return rti.condensed_qp(x, w, ref, F_hat, p)


def _du(rti: RTI, w, u0, w_next):
    """The torque steps a step applied: ``u0 - U_0`` and, from the shifted plan, ``U_k`` for k >= 1."""
    H, n, nx = rti.horizon, rti.n_u, rti.n_x
    U, U_next = w[nx * (H + 1) :].reshape(H, n), w_next[nx * (H + 1) :].reshape(H, n)
    return np.concatenate([u0 - U[0], (U_next[:-1] - U[1:]).ravel()])


def _cost(Hc, g, z):
    return 0.5 * z @ Hc @ z + g @ z


# ------------------------------------------------------------------ a capped step
def test_a_capped_step_applies_the_fallback_and_says_so(ur5):
    H = 10
    x, q_ref, qd_ref = _first_sample(ur5, H)
    rti = RTI(ur5, horizon=H, R=1e-2, max_qp_iterations=1, on_failure="hold", record=True)
    u, status = rti.step(x, q_ref, qd_ref)
    assert status.status == "qp_capped" and not status.success and rti.successes == [False]
    assert rti.qp_iterations == [1]
    assert np.all(np.abs(u) <= rti.torque_limit + BOUND_TOL)
    rec = rti.records[0]
    u0, w_next, qp_status, qp_iterations = (np.array(v).ravel() for v in rti.interpreted["step"](*rec))
    assert qp_status[0] == QP_CAPPED and qp_iterations[0] == 1 and np.array_equal(u, u0)
    assert np.array_equal(rti.w, w_next)  # the next sample goes on from the fallback's plan
    # the fallback is in the box, no costlier than the projected unconstrained step, and it is
    # not the QP's solution (which a large cap reaches)
    Hc, g, lb, ub = _qp(rti, *rec)
    du = _du(rti, rec[1], u0, w_next)
    assert np.all(du >= lb - 1e-9) and np.all(du <= ub + 1e-9)
    projected = np.clip(-np.linalg.solve(Hc, g), lb, ub)
    solved = RTI(ur5, horizon=H, R=1e-2, max_qp_iterations=MAX_QP_ITERATIONS)
    s_u0, s_w, s_status, s_iterations = (np.array(v).ravel() for v in solved.interpreted["step"](*rec))
    assert s_status[0] == QP_SOLVED and s_iterations[0] == 4  # measured: 4 iterations
    optimum = _cost(Hc, g, _du(solved, rec[1], s_u0, s_w))
    assert optimum < _cost(Hc, g, du) <= _cost(Hc, g, projected) + 1e-9 * abs(optimum)


def test_a_capped_step_raises_by_default(ur5):
    x, q_ref, qd_ref = _first_sample(ur5, 10)
    rti = RTI(ur5, horizon=10, R=1e-2, max_qp_iterations=2)
    with pytest.raises(
        cm.SolverError, match=r"status 'qp_capped': the QP was not solved in max_qp_iterations=2"
    ) as info:
        rti.step(x, q_ref, qd_ref)
    assert info.value.status == "qp_capped" and rti.successes == [False] and rti.w is None
    assert rti.qp_iterations == [2]
    with pytest.raises(cm.SolverError, match="RTI.iterate: SQP step 1 of 3 returned a QP not solved") as info:
        rti.iterate(x, q_ref, qd_ref, iterations=3)
    assert info.value.status == "qp_capped" and info.value.iteration == 1


def test_the_closed_loop_converges_with_a_small_cap(ur5):
    hold = home_reference(ur5, 0.0)
    rti = RTI(ur5, horizon=10, R=1e-2, max_qp_iterations=1, on_failure="hold")
    res = simulate_rti(ur5, hold, None, estimator="none", t_final=1.0, q0=ur5.q_home + OFFSET, rti=rti)
    assert res.tau.shape == (100, 6)
    # measured: the first 7 steps capped, then solved (1 iteration) or unconstrained (0)
    assert not res.solver_success[:7].any() and res.solver_success[7:].all()
    assert max(rti.qp_iterations) == 1 and len(rti.qp_iterations) == 100
    assert np.all(np.abs(res.tau) <= rti.torque_limit + BOUND_TOL)
    assert (np.abs(res.tau) >= rti.torque_limit - 1e-6).any()  # saturated
    # measured: |e| 0.73 rad at 0, 5.06e-4 rad after 1 s (5.02e-4 rad uncapped)
    assert np.linalg.norm(res.joint_error[-1]) < 1e-3


def test_the_arm_set_point_is_stabilised_with_capped_steps():
    rows = [{"a": 0.5, "alpha": 0.0, "d": 0.0}, {"a": 0.4, "alpha": 0.0, "d": 0.0}]
    arm = cm.Robot.from_dh(rows, masses=[1.0, 1.0], gravity=(0, -9.81, 0))
    q_set = np.array([-np.pi / 2 + 0.3, 0.2])
    hold = reference("hold", lambda t: ca.DM(q_set) + 0 * t)
    rti = RTI(arm, horizon=10, R=1e-2, max_qp_iterations=1, on_failure="hold")
    res = simulate_rti(arm, hold, None, estimator="none", t_final=1.5, q0=q_set + [0.4, -0.4], rti=rti)
    # measured: 62 of 150 steps capped (the QP needs up to 9 iterations here)
    assert (~res.solver_success).sum() >= 30 and max(rti.qp_iterations) == 1
    assert np.all(np.abs(res.tau) <= 10.0 + BOUND_TOL)
    # measured: 8.8e-6 rad after 1 s (8.0e-6 rad uncapped), at rest holding gravity at 1.5 s
    assert res.max_error(1.0) < 1e-4 and np.abs(res.qd[-1]).max() < 1e-6


# ------------------------------------------------------------ a large cap solves the QP
def test_a_large_cap_solves_the_qp_exactly(ur5):
    hold = home_reference(ur5, 0.0)
    rti = RTI(ur5, horizon=10, R=1e-2, max_qp_iterations=50, record=True)
    res = simulate_rti(ur5, hold, None, estimator="none", t_final=0.1, q0=ur5.q_home + OFFSET, rti=rti)
    assert res.solver_success.all() and 1 <= max(rti.qp_iterations) <= 50
    nU = rti.n_u * rti.horizon
    qpoases = ca.conic(
        "reference_qp",
        "qpoases",
        {"h": ca.Sparsity.dense(nU, nU), "a": ca.Sparsity(0, nU)},
        {"printLevel": "none", "error_on_fail": True},
    )
    constrained = 0
    for rec in rti.records:
        u0, w_next, qp_status, qp_iterations = (np.array(v).ravel() for v in rti.interpreted["step"](*rec))
        if qp_status[0] == QP_UNCONSTRAINED:
            assert qp_iterations[0] == 0
            continue
        constrained += 1
        assert qp_status[0] == QP_SOLVED
        Hc, g, lb, ub = _qp(rti, *rec)
        exact = np.array(qpoases(h=Hc, g=g, lbx=lb, ubx=ub)["x"]).ravel()
        # measured: 4.1e-12 N m at most, on steps of up to 150 N m
        assert np.abs(_du(rti, rec[1], u0, w_next) - exact).max() <= 1e-10 * max(1.0, np.abs(exact).max())
    assert constrained >= 5  # measured: the first 7 steps
    # and the default cap does not bind here: the same torques
    default = simulate_rti(
        ur5, hold, None, estimator="none", t_final=0.1, q0=ur5.q_home + OFFSET, horizon=10, R=1e-2
    )
    assert np.abs(default.tau - res.tau).max() <= 1e-10


# ------------------------------------------------------------------ the generated C
@pytest.mark.skipif(not HAS_CC, reason="no C compiler")
def test_the_compiled_capped_step_equals_the_interpreted_one(paper):
    # the paper's robot from 0.3 rad off needs 2 iterations at the first sample: capped at 1
    rti = RTI(paper, horizon=10, max_qp_iterations=1, on_failure="hold", record=True)
    ref = eq59_reference()
    simulate_rti(paper, ref, None, estimator="none", t_final=0.05, q0=ref(0.0)[0] + OFFSET, rti=rti)
    records = rti.records
    statuses = [float(rti.interpreted["step"](*r)[2]) for r in records]
    assert statuses[0] == QP_CAPPED and QP_UNCONSTRAINED in statuses
    try:
        rti.compile(stem="test_rti_cap")  # with the strict warnings (-Wall -Wextra -Werror)
    except CompilerNotFoundError:
        pytest.skip("no C compiler")
    for rec in records:
        want = [np.array(v).ravel() for v in rti.interpreted["step"](*rec)]
        got = [np.array(v).ravel() for v in rti.functions["step"](*rec)]
        qp = rti.functions["preparation"](*rec[1:])
        split = [np.array(v).ravel() for v in rti.functions["feedback"](rec[0], rec[1], qp)]
        for a, b, c in zip(want, got, split, strict=True):
            assert np.abs(a - b).max() <= 1e-10 and np.abs(a - c).max() <= 1e-10
        assert got[3][0] <= 1  # qp_iterations, bounded by the cap
    # the compiled controller: the same capped first step, its fallback applied
    rti.reset()
    ts = rti.grid
    u, status = rti.step(records[0][0], np.array([ref(t)[0] for t in ts]), np.array([ref(t)[1] for t in ts]))
    assert status.status == "qp_capped" and rti.qp_iterations[-1] == 1
    assert np.abs(u - np.array(rti.interpreted["step"](*records[0])[0]).ravel()).max() <= 1e-10


# ------------------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    "value,message",
    [
        (0, "max_qp_iterations must be an integer >= 1, got 0"),
        (-3, "max_qp_iterations must be an integer >= 1, got -3"),
        (2.5, "max_qp_iterations must be an integer >= 1, got 2.5"),
        (True, "max_qp_iterations must be an integer >= 1, got True"),
        ("4", "max_qp_iterations must be an integer >= 1, got '4'"),
        (None, "max_qp_iterations must be an integer >= 1, got None"),
        (MAX_QP_ITERATIONS + 1, f"max_qp_iterations must be an integer <= {MAX_QP_ITERATIONS}"),
    ],
)
def test_a_bad_cap_is_a_value_error_before_any_work(paper, monkeypatch, value, message):
    def boom(*args, **kwargs):
        raise AssertionError("the interval was built: the refusal must come before any work")

    monkeypatch.setattr(rti_module, "interval_linearization", boom)
    with pytest.raises(ValueError, match=f"^{message}"):
        RTI(paper, horizon=3, max_qp_iterations=value)
    with pytest.raises(ValueError, match=f"^{message}"):
        RTI.from_problem(TrackingProblem(paper, horizon=3), max_qp_iterations=value)
    with pytest.raises(ValueError, match=f"^{message}"):
        simulate_rti(paper, eq59_reference(), t_final=0.05, horizon=3, max_qp_iterations=value)
