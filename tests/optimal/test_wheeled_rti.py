"""The real-time iteration of a robot on a wheeled base (issue 21): ``RTI(model, ...)`` of a
``WheeledRobot`` through the same ``TrackingProblem`` as the NMPC of
``tests/optimal/test_wheeled_nmpc.py`` (state ``(q, nu)``, reference ``(q_ref, nu_ref)``, RK4
intervals of the reduced dynamics), on the same differential-drive chassis and reference: the
closed loop, its agreement with the converged NMPC, the two phases, the generated C, the refusals.

Measured on 2 cores: an interpreted step about 1.5 ms (median, from Python), a compiled one about
0.3 ms (the Python call included); compiling takes about 11 s (cached on disk).
"""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.codegen import CompilerNotFoundError
from casadi_manip.optimal import NMPC, RTI, TrackingProblem, simulate_rti
from casadi_manip.paper import eq59_reference
from tests.model.test_wheeled import DRIVE, diff_drive_robot
from tests.optimal.test_wheeled_nmpc import (
    LIMIT,
    SLIP,
    assert_tracks_drive_then_arc,
    closed_loop,
    drive_then_arc,
)

DT, HORIZON, STEPS = 0.05, 10, 80
Q = (1e4, 1.0)  # the pair of the NMPC's test: position, rate (the wheel angles weighted 0)
HAS_CC = shutil.which(os.environ.get("CC", "cc")) is not None


@pytest.fixture(scope="module")
def cart():
    return cm.WheeledRobot(diff_drive_robot(with_arm=False), DRIVE)


def _rti(cart, **kwargs) -> RTI:
    return RTI(cart, horizon=HORIZON, dt=DT, Q=Q, torque_limit=LIMIT, **kwargs)


def _start() -> np.ndarray:
    x0 = np.zeros(7)
    x0[0] = -0.1  # 0.1 m behind the reference, at rest
    return x0


@pytest.fixture(scope="module")
def loop(cart):
    """The interpreted RTI's closed loop on the drive then the arc, its inputs recorded."""
    rti = _rti(cart, record=True)
    return rti, closed_loop(cart, rti, _start(), drive_then_arc, STEPS)


def test_rti_tracks_a_drive_then_an_arc(loop):
    """The NMPC test's case, one SQP step a sample: the position error falls from 0.1 m to
    3.3e-4 m or less after 1 s (measured; the NMPC 2.9e-4 m) and 6.5e-5 m at 4 s (the NMPC
    6e-5 m), the heading error below 1.2e-4 rad from 0.5 s after the corner; slip 1.5e-16 m/s
    at most; the start saturates the torques (the qrqp branch), within the limits."""
    rti, (X, U, slip, _) = loop
    assert len(U) == STEPS
    assert_tracks_drive_then_arc(rti, X, U, slip, DT)


@pytest.mark.parametrize("t0, ahead, rates", [(0.0, 0.0, 0.0), (0.9, 0.4, 4.0)])
def test_iterated_rti_reaches_the_nmpc_optimum(cart, t0, ahead, rates):
    """Iterated at one sample the RTI solves the NMPC's problem (the same torque reference,
    weights and RK4 intervals): from the start (saturated) and near the corner (free), the
    torques and the predicted states agree to 1e-6 (measured 6e-8)."""
    q_ref, nu_ref = drive_then_arc(t0 + DT * np.arange(HORIZON + 1))
    x = _start()
    x[0] += ahead
    x[5:] = rates
    expected = NMPC(cart, horizon=HORIZON, dt=DT, Q=Q, torque_limit=LIMIT).solve(x, q_ref, nu_ref)
    got = _rti(cart).iterate(x, q_ref, nu_ref, iterations=10)
    assert np.abs(got["tau"] - expected["tau"]).max() <= 1e-6
    assert np.abs(got["X"] - expected["X"]).max() <= 1e-6
    assert got["X"].shape == (HORIZON + 1, 7) and got["U"].shape == (HORIZON, 2)


def test_prepare_then_feedback_equals_the_step(cart):
    q_ref, nu_ref = drive_then_arc(0.5 + DT * np.arange(HORIZON + 1))
    one, two = _rti(cart), _rti(cart)
    x = np.concatenate([q_ref[0], nu_ref[0]])
    assert np.array_equal(one.step(x, q_ref, nu_ref), two.step(x, q_ref, nu_ref))
    x[0] += 1e-3
    u_step = one.step(x, q_ref, nu_ref)
    two.prepare(q_ref, nu_ref)
    u_split = two.feedback(x)
    assert np.abs(u_split - u_step).max() < 1e-10 and np.abs(two.w - one.w).max() < 1e-10


@pytest.mark.skipif(not HAS_CC, reason="no C compiler")
def test_compiled_step_equals_interpreted(cart, loop):
    """On every recorded sample of the closed loop (saturated and free) the generated step, and
    the preparation then the feedback, give the interpreted step's torques and trajectory to
    1e-12 (measured 3e-17); the compiled controller's closed loop the same torques."""
    rti, (_, U, _, _) = loop
    compiled = _rti(cart)
    try:
        compiled.compile(stem="test_wheeled_rti")
    except CompilerNotFoundError:
        pytest.skip("no C compiler")
    assert compiled.compiled
    saturated = [np.abs(u).max() >= LIMIT - 1e-9 for u in U]
    assert any(saturated) and not all(saturated)  # both branches of the QP
    for rec in rti.records:
        ref_u, ref_w = (np.array(v) for v in compiled.interpreted["step"](*rec)[:2])
        got_u, got_w = (np.array(v) for v in compiled.functions["step"](*rec)[:2])
        assert np.abs(got_u - ref_u).max() <= 1e-12 and np.abs(got_w - ref_w).max() <= 1e-12
        qp = compiled.functions["preparation"](*rec[1:])
        split_u, split_w = (np.array(v) for v in compiled.functions["feedback"](rec[0], rec[1], qp)[:2])
        assert np.abs(split_u - ref_u).max() <= 1e-12 and np.abs(split_w - ref_w).max() <= 1e-12
    _, U_c, slip, _ = closed_loop(cart, compiled, _start(), drive_then_arc, 40)
    assert np.abs(U_c - U[:40]).max() <= 1e-12 and slip.max() <= SLIP


def test_refusals(cart):
    with pytest.raises(ValueError, match="Q_terminal='lqr'"):
        RTI(cart, horizon=3, dt=DT, Q_terminal="lqr")
    with pytest.raises(ValueError, match="substeps"):
        RTI.from_problem(TrackingProblem(cart, horizon=3, dt=DT, substeps=2))
    rti = RTI(cart, horizon=3, dt=DT)
    q_ref, nu_ref = drive_then_arc(DT * np.arange(4))
    x = np.zeros(7)
    with pytest.raises(ValueError, match="x"):
        rti.step(np.zeros(10), q_ref, nu_ref)  # an interleaved fixed-base state's size
    with pytest.raises(ValueError, match="q_ref_traj"):
        rti.step(x, q_ref[:, :3], nu_ref)
    with pytest.raises(ValueError, match="qd_ref_traj"):
        rti.step(x, q_ref, np.zeros((4, 5)))  # joint rates, not pseudo-velocities
    with pytest.raises(ValueError, match="F_hat"):
        rti.step(x, q_ref, nu_ref, F_hat=np.zeros(3))
    with pytest.raises(ValueError, match="p must have shape"):
        rti.step(x, q_ref, nu_ref, p=np.zeros(3))
    with pytest.raises(ValueError, match="rti: simulate_rti closes the loop of a fixed-base robot"):
        simulate_rti(cm.MobileManipulator(), eq59_reference(), t_final=0.1, dt=DT, rti=rti)
    with pytest.raises(ValueError, match="robot must be a DynamicsModel"):
        simulate_rti(cart, eq59_reference(), t_final=0.1, dt=DT, horizon=3)
    assert rti.successes == []  # nothing ran
