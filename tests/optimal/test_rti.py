"""The real-time-iteration NMPC: exact linearisation, convergence to the NMPC optimum, closed-loop
tracking against the converged SQP, generated C (equal to the interpreted step, no heap
allocation), torque bounds, a non-paper robot, bad input.

Measured on 2 cores (paper's robot, consistent model, N = 10, dt = 10 ms): on Eq. 59 from an
offset of 0.05 rad per joint (no wrench, F_hat = 0) the RMS joint error over 0.5 s is 2.6359e-2
rad for the RTI and 2.6385e-2 rad for the converged SQP (ratio 0.999); from 0.3 rad (torques
saturated for 2 samples) 0.16343 and 0.16356 rad.  Iterated at one sample the RTI reaches the
IPOPT solution to 5e-12 N m in 5 Gauss-Newton steps (3e-8 N m with saturated torques).
"""

from __future__ import annotations

import os
import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.codegen import CompilerNotFoundError, generate_c
from casadi_manip.codegen.bundle import allocation_counter_c
from casadi_manip.codegen.compiler import find_compiler
from casadi_manip.optimal import NMPC, RTI, rk4_interval, simulate_nmpc, simulate_rti
from casadi_manip.optimal.rti import interval_linearization, lqr_terminal_weight
from casadi_manip.paper import eq59_reference
from casadi_manip.simulate.signals import reference

TRACKING_FACTOR = 1.02  # the RTI's RMS error is at most this times the converged SQP's (measured 0.999)
BOUND_TOL = 1e-9  # [N m]
HAS_CC = shutil.which(os.environ.get("CC", "cc")) is not None


@pytest.fixture(scope="module")
def robot():
    return cm.MobileManipulator("consistent")


@pytest.fixture(scope="module")
def arm():
    """A planar 2-link arm in a vertical plane (point masses of 1 kg at the link ends)."""
    rows = [{"a": 0.5, "alpha": 0.0, "d": 0.0}, {"a": 0.4, "alpha": 0.0, "d": 0.0}]
    return cm.Robot.from_dh(rows, masses=[1.0, 1.0], gravity=(0, -9.81, 0))


@pytest.fixture(scope="module")
def rti(robot):
    return RTI(robot, horizon=10, dt=0.01)


def _horizon_reference(ref, t0: float, H: int, dt: float = 0.01):
    ts = t0 + dt * np.arange(H + 1)
    return np.array([ref(t)[0] for t in ts]), np.array([ref(t)[1] for t in ts])


@pytest.mark.parametrize("which", ["paper", "arm"])
def test_interval_jacobians_are_those_of_the_rk4_step(which, robot, arm):
    model = robot if which == "paper" else arm
    lin = interval_linearization(model)
    rk4 = rk4_interval(model, 1)  # the NMPC's interval, differentiated by AD
    x, u = ca.SX.sym("x", model.n_state), ca.SX.sym("u", model.n_dof)
    F, p = ca.SX.sym("F", 6), ca.SX.sym("p", model.n_params)
    x_next = rk4(x, u, 0.01, F, p)
    ad = ca.Function("ad", [x, u, F, p], [x_next, ca.jacobian(x_next, x), ca.jacobian(x_next, u)])
    rng = np.random.default_rng(3)
    p0 = model.inertial_parameters()
    for _ in range(5):
        args = [
            rng.uniform(-1, 1, model.n_state),
            rng.uniform(-3, 3, model.n_dof),
            rng.normal(size=6),
            p0 * np.repeat(rng.uniform(0.7, 1.3, p0.size // 10), 10),
        ]
        for got, ref in zip(lin(args[0], args[1], 0.01, *args[2:]), ad(*args), strict=False):
            ref = np.array(ref)
            assert np.abs(np.array(got) - ref).max() <= 1e-12 * max(1.0, np.abs(ref).max())


@pytest.mark.parametrize("offset,saturated", [(0.02, False), (0.3, True)])
def test_iterated_rti_reaches_the_nmpc_optimum(robot, offset, saturated):
    # one sample, Gauss-Newton steps without shift: the fixed point is the NMPC's solution
    # (IPOPT); from 0.3 rad the torques saturate and the box QP is solved by the active-set iterations
    H = 5
    rti, mpc = RTI(robot, horizon=H), NMPC(robot, horizon=H)
    q_ref, qd_ref = _horizon_reference(eq59_reference(), 0.3, H)
    x = cm.interleave(q_ref[0] + offset, qd_ref[0])
    F_hat = np.full(6, 1.0)
    sol = mpc.solve(x, q_ref, qd_ref, F_hat)
    assert mpc.successes[-1]
    it = rti.iterate(x, q_ref, qd_ref, F_hat, iterations=8)
    assert np.allclose(it["X"][0], x, atol=1e-12)
    # measured 5e-12 N m and, saturated, 3e-8 N m (IPOPT's tolerance on the active bounds)
    assert np.abs(it["tau"] - sol["tau"]).max() < (1e-6 if saturated else 1e-9)
    assert np.abs(it["U"]).max() <= 10.0 + 1e-7
    assert (np.abs(sol["tau"]).max() > 10.0 - 1e-6) == saturated
    # one step from the cold start (the reference): measured 3.3e-3 N m off, 1.6 N m saturated
    rti.reset()
    one = rti.iterate(x, q_ref, qd_ref, F_hat, iterations=1)["tau"]
    assert np.abs(one - sol["tau"]).max() < (3.0 if saturated else 2e-2)


def test_rti_tracks_eq59_as_well_as_the_converged_sqp(robot, rti):
    ref = eq59_reference()
    q0 = ref(0.0)[0] + 0.05
    sqp = simulate_nmpc(
        robot, ref, None, estimator="none", t_final=0.5, q0=q0, horizon=10, solver="sqpmethod"
    )
    res = simulate_rti(robot, ref, None, estimator="none", t_final=0.5, q0=q0, rti=rti)
    assert res.q.shape == (51, 4) and res.tau.shape == (50, 4) and res.solver_success.all()
    assert sqp.solver_success.all()
    # measured: 2.6359e-2 rad against 2.6385e-2 rad; after 0.3 s both 1.8e-5 rad
    assert res.rms_error() <= TRACKING_FACTOR * sqp.rms_error()
    assert res.max_error(0.3) < 5e-5
    # the torques differ most at the first sample (one step from the cold start): measured 4.8e-2 N m,
    # then 3e-2, 1.7e-2, ...; over the last 0.1 s 5e-7 N m
    assert np.abs(res.tau - sqp.tau).max() < 0.1
    assert np.abs(res.tau[-10:] - sqp.tau[-10:]).max() < 1e-5


def test_torque_bounds_hold_when_saturated(robot, rti):
    ref = eq59_reference()
    q0 = ref(0.0)[0] + 0.3
    res = simulate_rti(robot, ref, None, estimator="none", t_final=0.3, q0=q0, rti=rti)
    assert np.abs(res.tau).max() <= 10.0 + BOUND_TOL
    # measured: the first 2 samples at the limit (5 torques); |e| 0.6 rad at 0, 6.5e-4 rad for t >= 0.25 s
    assert (np.abs(res.tau) >= 10.0 - 1e-6).any(axis=1).sum() >= 2
    assert res.max_error(0.25) < 2e-3
    tight = RTI(robot, horizon=5, torque_limit=[4.0, 3.0, 2.0, 1.0])
    res = simulate_rti(robot, ref, None, estimator="none", t_final=0.1, q0=q0, rti=tight)
    assert np.all(np.abs(res.tau) <= np.array([4.0, 3.0, 2.0, 1.0]) + BOUND_TOL)
    assert np.all(np.abs(res.tau).max(axis=0) >= np.array([4.0, 3.0, 2.0, 1.0]) - 1e-6)


def test_arm_set_point_is_stabilised(arm):
    q_set = np.array([-np.pi / 2 + 0.3, 0.2])
    hold = reference("hold", lambda t: ca.DM(q_set) + 0 * t)
    rti = RTI(arm, horizon=10, dt=0.01, R=1e-2)  # ~1 kg m^2 joints: R about D_ii^-2 (see NMPC)
    res = simulate_rti(arm, hold, None, estimator="none", t_final=1.5, q0=q_set + [0.4, -0.4], rti=rti)
    assert res.joint_names == arm.joint_names and res.solver_success.all()
    assert np.abs(res.tau).max() <= 10.0 + BOUND_TOL and np.abs(res.tau).max() >= 10.0 - 1e-6
    # measured: |e| 0.57 rad at 0, 8e-6 rad at 1 s, 4e-11 rad at 1.5 s, holding gravity
    assert res.max_error(1.0) < 1e-4
    assert np.abs(res.qd[-1]).max() < 1e-6
    assert np.allclose(res.tau[-1], arm.gravity_vector(q_set), atol=1e-6)


def test_lqr_terminal_weight_solves_the_riccati_equation(robot):
    Q, R = np.diag(np.tile([1e4, 10.0], 4)), np.eye(4)
    P = lqr_terminal_weight(robot, 1e-3, Q, R)
    x = np.zeros(8)
    x[0::2] = robot.q_home
    _, A, B = (
        np.array(v)
        for v in interval_linearization(robot)(
            x, robot.gravity_vector(robot.q_home), 1e-3, np.zeros(6), robot.inertial_parameters()
        )
    )
    residual = Q + A.T @ P @ A - A.T @ P @ B @ np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A) - P
    assert np.abs(residual).max() <= 1e-10 * np.abs(P).max()
    assert np.allclose(P, P.T) and np.linalg.eigvalsh(P - Q).min() >= -1e-6 * np.abs(P).max()
    # the tail of the stage costs: measured 5 to 60 times Q on the diagonal
    assert np.all(np.diag(P) > 2 * np.diag(Q))


def test_1khz_loop_with_the_lqr_terminal_weight(robot):
    # 10 intervals of 1 ms: a 10-ms horizon, the LQR cost-to-go standing for the rest
    rti = RTI(robot, horizon=10, dt=0.001, Q_terminal="lqr")
    assert np.allclose(rti.grid, 0.001 * np.arange(11))
    ref = eq59_reference()
    q0 = ref(0.0)[0] + 0.05
    res = simulate_rti(
        robot, ref, None, estimator="none", t_final=0.2, dt=0.001, q0=q0, rti=rti, plant_substeps=1
    )
    assert res.tau.shape == (200, 4) and res.solver_success.all()
    assert np.abs(res.tau).max() <= 10.0 + BOUND_TOL
    # measured: |e| 0.1 rad at 0, 8.3e-3 rad at 0.1 s, 2.9e-4 rad at 0.2 s (at 100 Hz: 7.8e-3, 2.3e-4 rad)
    assert np.linalg.norm(res.joint_error[100]) < 1.2e-2 and np.linalg.norm(res.joint_error[-1]) < 6e-4
    # without it the same horizon hardly acts: measured 7.2e-2 rad at 0.1 s
    short = simulate_rti(
        robot, ref, None, estimator="none", t_final=0.1, dt=0.001, q0=q0, horizon=10, plant_substeps=1
    )
    assert np.linalg.norm(short.joint_error[-1]) > 5 * np.linalg.norm(res.joint_error[100])


def test_prepare_then_feedback_equals_the_step(robot):
    one, two = RTI(robot, horizon=5), RTI(robot, horizon=5)
    q_ref, qd_ref = _horizon_reference(eq59_reference(), 0.2, 5)
    x = cm.interleave(q_ref[0] + 0.01, qd_ref[0])
    assert np.array_equal(one.step(x, q_ref, qd_ref), two.step(x, q_ref, qd_ref))  # a trajectory to follow
    x = x + 1e-3
    u_step = one.step(x, q_ref, qd_ref)
    two.prepare(q_ref, qd_ref)  # before x is known
    u_split = two.feedback(x)
    assert np.abs(u_split - u_step).max() < 1e-10 and np.abs(two.w - one.w).max() < 1e-10
    with pytest.raises(ValueError, match="prepare"):
        two.feedback(x)


def _records(robot, rti: RTI) -> list[tuple]:
    """Step inputs of a short closed loop from a large offset: saturated samples (the box QP
    branch) and free ones."""
    rti.record, rti.records = True, []
    ref = eq59_reference()
    simulate_rti(robot, ref, None, estimator="adaptive", t_final=0.15, q0=ref(0.0)[0] + 0.3, rti=rti)
    records, rti.records = rti.records, None
    return records


@pytest.fixture(scope="module")
def records(robot):
    rti = RTI(robot, horizon=10, dt=0.01)
    recs = _records(robot, rti)
    saturated = [np.abs(np.array(rti.interpreted["step"](*r)[0])).max() >= 10 - 1e-9 for r in recs]
    assert any(saturated) and not all(saturated)
    return recs


@pytest.mark.skipif(not HAS_CC, reason="no C compiler")
def test_compiled_step_equals_interpreted(robot, records):
    rti = RTI(robot, horizon=10, dt=0.01)
    try:
        rti.compile(stem="test_rti")
    except CompilerNotFoundError:
        pytest.skip("no C compiler")
    assert rti.compiled
    for rec in records:
        ref_u, ref_w = (np.array(v) for v in rti.interpreted["step"](*rec)[:2])
        got_u, got_w = (np.array(v) for v in rti.functions["step"](*rec)[:2])
        assert np.abs(got_u - ref_u).max() <= 1e-10 and np.abs(got_w - ref_w).max() <= 1e-10
        qp = rti.functions["preparation"](*rec[1:])
        assert np.abs(np.array(qp) - np.array(rti.interpreted["preparation"](*rec[1:]))).max() <= 1e-10 * max(
            1.0, float(np.abs(np.array(qp)).max())
        )
        split_u, split_w = (np.array(v) for v in rti.functions["feedback"](rec[0], rec[1], qp)[:2])
        assert np.abs(split_u - ref_u).max() <= 1e-10 and np.abs(split_w - ref_w).max() <= 1e-10
    # the compiled controller in closed loop: the same torques as the interpreted one
    ref = eq59_reference()
    a = simulate_rti(robot, ref, None, estimator="none", t_final=0.1, rti=rti)
    b = simulate_rti(robot, ref, None, estimator="none", t_final=0.1, horizon=10)
    assert np.abs(a.tau - b.tau).max() <= 1e-10


_NOALLOC = r"""
#include <stddef.h>
#include <stdio.h>
#include "rti_noalloc.h"
@allocation_counter@
static const double REC[@K@][@NREC@] = {@RECORDS@};
static double u0[@NU@], w_next[@NW@], qp[@NQP@], qp_status, qp_iterations;
static double ws[nmpc_rti_step_SZ_W + 1], wp[nmpc_rti_preparation_SZ_W + 1], wf[nmpc_rti_feedback_SZ_W + 1];
static long long iws[nmpc_rti_step_SZ_IW + 1], iwp[nmpc_rti_preparation_SZ_IW + 1], iwf[nmpc_rti_feedback_SZ_IW + 1];
int main(void) {
  const double *as[nmpc_rti_step_SZ_ARG + 1], *ap[nmpc_rti_preparation_SZ_ARG + 1], *af[nmpc_rti_feedback_SZ_ARG + 1];
  double *rs[nmpc_rti_step_SZ_RES + 1], *rp[nmpc_rti_preparation_SZ_RES + 1], *rf[nmpc_rti_feedback_SZ_RES + 1];
  long before = allocations;
  int k, i;
  rs[0] = u0; rs[1] = w_next; rs[2] = &qp_status; rs[3] = &qp_iterations;
  rp[0] = qp; rf[0] = u0; rf[1] = w_next; rf[2] = &qp_status; rf[3] = &qp_iterations;
  for (k = 0; k < @K@; ++k) {
    const double *x = REC[k], *w = x + @NX@, *ref = w + @NW@, *F = ref + @NREF@, *p = F + 6;
    as[0] = x; as[1] = w; as[2] = ref; as[3] = F; as[4] = p;
    if (nmpc_rti_step(as, rs, iws, ws, 0)) return 2;
    for (i = 0; i < @NU@; ++i) printf("%.17g ", u0[i]);
    ap[0] = w; ap[1] = ref; ap[2] = F; ap[3] = p;
    if (nmpc_rti_preparation(ap, rp, iwp, wp, 0)) return 2;
    af[0] = x; af[1] = w; af[2] = qp;
    if (nmpc_rti_feedback(af, rf, iwf, wf, 0)) return 2;
    for (i = 0; i < @NU@; ++i) printf("%.17g ", u0[i]);
    printf("\n");
  }
  printf("allocations %ld\n", allocations - before);
  return allocations == before ? 0 : 1;
}
"""


@pytest.mark.skipif(not HAS_CC, reason="no C compiler")
def test_generated_c_allocates_nothing(robot, records, tmp_path):
    """The generated step, preparation and feedback (both QP branches), called from plain C
    with static work arrays of the header's sizes: no malloc, calloc or realloc (GNU ld's
    --wrap counts them, as the deployment bundle's check_noalloc does)."""
    rti = RTI(robot, horizon=10, dt=0.01)
    recs = records[:12]
    rows = [np.concatenate([x, w, np.asarray(ref).ravel(order="F"), F, p]) for x, w, ref, F, p in recs]
    values = {
        "K": len(rows),
        "NREC": rows[0].size,
        "NU": rti.n_u,
        "NW": rti.n_w,
        "NQP": rti.n_qp,
        "NX": rti.n_x,
        "NREF": rti.n_x * (rti.horizon + 1),
        "RECORDS": ",\n".join("{" + ", ".join(repr(float(v)) for v in row) + "}" for row in rows),
        "allocation_counter": allocation_counter_c(),
    }
    main = _NOALLOC
    for key, value in values.items():
        main = main.replace(f"@{key}@", str(value))
    c_file, _ = generate_c(rti.codegen_functions(), "rti_noalloc", tmp_path)
    (tmp_path / "main.c").write_text(main)
    exe = tmp_path / "check_noalloc"
    cmd = [
        find_compiler(),
        "-std=c99",
        "-O1",
        "-Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc",
        "-o",
        str(exe),
        str(tmp_path / "main.c"),
        str(c_file),
        "-lm",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0 and "wrap" in proc.stderr:
        pytest.skip(f"the linker does not support --wrap: {proc.stderr[-300:]}")
    assert proc.returncode == 0, proc.stderr[-2000:]
    run = subprocess.run([str(exe)], capture_output=True, text=True, check=False, timeout=120)
    lines = run.stdout.strip().splitlines()
    assert lines[-1] == "allocations 0" and run.returncode == 0, run.stdout[-500:]
    got = np.array([[float(v) for v in line.split()] for line in lines[:-1]])
    expected = np.array([np.array(rti.interpreted["step"](*r)[0]).ravel() for r in recs])
    assert np.abs(got[:, : rti.n_u] - expected).max() <= 1e-10
    assert np.abs(got[:, rti.n_u :] - expected).max() <= 1e-10
    assert any(np.abs(expected).max(axis=1) >= 10 - 1e-9)  # the box QP branch ran too


# ------------------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"horizon": 0}, "horizon must be an integer >= 1"),
        ({"horizon": 2.5}, "horizon must be an integer"),
        ({"dt": 0.0}, "dt must be positive"),
        ({"Q_terminal": "infinite"}, "Q_terminal must be a weight or 'lqr'"),
        ({"R": 0.0}, "R must be positive definite"),
        ({"R": [1.0, -1.0, 1.0, 1.0]}, "R must be positive definite"),
        ({"R": np.ones((3, 3))}, "R must be a scalar, 4 diagonal entries"),
        ({"Q": -1.0}, "Q must be positive semidefinite"),
        ({"Q": np.ones(5)}, "Q must be a scalar, 2 weights"),
        ({"Q_terminal": [[1.0, 2.0], [3.0, 4.0]]}, "Q_terminal must be a scalar"),
        ({"torque_limit": [1.0, 2.0]}, "torque_limit must be a scalar or have shape"),
        ({"torque_limit": -1.0}, "torque_limit must be positive"),
        ({"p": np.zeros(3)}, "p must have shape"),
        ({"p": -np.ones(40)}, "p does not describe a valid robot"),  # gh-17
        ({"on_failure": "zero"}, "on_failure must be one of 'raise', 'hold'"),  # gh-17
    ],
)
def test_bad_construction_is_a_value_error(robot, kwargs, message):
    with pytest.raises(ValueError, match=message):
        RTI(robot, **kwargs)


def test_bad_step_input_is_a_value_error(robot):
    rti = RTI(robot, horizon=3)
    q = np.zeros((4, 4))
    x = np.zeros(8)
    with pytest.raises(ValueError, match=r"x must have shape \(8\)"):
        rti.step(np.zeros(7), q, q)
    with pytest.raises(ValueError, match=r"q_ref_traj must have shape \(4x4\)"):
        rti.step(x, np.zeros((3, 4)), q)
    with pytest.raises(ValueError, match="qd_ref_traj must be finite"):
        rti.step(x, q, np.full((4, 4), np.nan))
    with pytest.raises(ValueError, match=r"F_hat must have shape \(6\)"):
        rti.step(x, q, q, F_hat=np.zeros(3))
    with pytest.raises(ValueError, match=r"p must have shape \(40\)"):
        rti.step(x, q, q, p=np.zeros(4))
    with pytest.raises(ValueError, match="iterations must be an integer >= 1"):
        rti.iterate(x, q, q, iterations=0)
    with pytest.raises(ValueError, match="the same dt"):
        simulate_rti(robot, eq59_reference(), rti=rti, dt=0.02, t_final=0.1)
    with pytest.raises(ValueError, match="the reference has 4 joints, the robot 2"):
        arm = cm.Robot.from_dh([{"a": 0.5, "alpha": 0.0, "d": 0.0}] * 2, masses=[1.0, 1.0])
        simulate_rti(arm, eq59_reference(), t_final=0.05, horizon=2)


# ------------------------------------------------------------------ one tracking problem (gh-18)
def test_nmpc_and_rti_built_from_one_problem_equal_their_constructors(robot):  # gh-18
    from casadi_manip.optimal import TrackingProblem

    args = {"horizon": 3, "Q": (1e3, 1.0), "R": 0.5, "torque_limit": 8.0}
    problem = TrackingProblem(robot, **args)
    q = np.array([0.0, 0.1, 0.1, 0.1])
    x, q_ref, qd_ref = cm.interleave(q, np.zeros(4)), np.tile(q + 0.02, (4, 1)), np.zeros((4, 4))
    for cls in (NMPC, RTI):
        shared, own = cls.from_problem(problem), cls(robot, **args)
        assert shared.problem is problem
        assert np.array_equal(shared.Q, own.Q) and np.array_equal(shared.torque_limit, own.torque_limit)
        assert np.allclose(shared.step(x, q_ref, qd_ref), own.step(x, q_ref, qd_ref), rtol=0, atol=1e-12)


def test_a_tracking_problem_is_checked_once_and_frozen(robot):  # gh-18
    import dataclasses

    from casadi_manip.optimal import TrackingProblem

    problem = TrackingProblem(robot, horizon=2, Q=(1.0, 2.0))
    assert problem.Q.shape == (8, 8) and np.allclose(np.diag(problem.Q), [1.0, 2.0] * 4)
    assert problem.Q_terminal is problem.Q and problem.torque_limit.tolist() == [10.0] * 4
    with pytest.raises(dataclasses.FrozenInstanceError):
        problem.horizon = 5
    with pytest.raises(ValueError, match="^horizon"):
        TrackingProblem(robot, horizon=0)
    with pytest.raises(ValueError, match="^Q_terminal must be a weight or 'lqr'"):
        TrackingProblem(robot, Q_terminal="infinite")
    # what one controller cannot take is refused before anything is built
    with pytest.raises(ValueError, match="^substeps=2: the RTI linearises one RK4 step"):
        RTI.from_problem(TrackingProblem(robot, horizon=2, substeps=2))
    with pytest.raises(ValueError, match="^Q_terminal='lqr'.*the NMPC takes a weight"):
        NMPC.from_problem(TrackingProblem(robot, horizon=2, Q_terminal="lqr"))
    with pytest.raises(ValueError, match="^problem must be"):
        NMPC.from_problem("horizon=2")


def test_the_rail_bounds_come_from_the_robots_description(robot):  # gh-18
    from casadi_manip.optimal import RAIL_BOUNDS, REVOLUTE_BOUNDS, default_joint_bounds
    from casadi_manip.optimal.limits import PRISMATIC_BOUNDS

    for model in ("paper", "eq39", "consistent"):
        assert (
            default_joint_bounds(cm.MobileManipulator(model)).tolist()
            == [list(RAIL_BOUNDS)] + [list(REVOLUTE_BOUNDS)] * 3
        )
    # the same robot as a Robot with joint data: the rail is a prismatic joint without limits
    assert (
        default_joint_bounds(robot.robot).tolist() == [list(PRISMATIC_BOUNDS)] + [list(REVOLUTE_BOUNDS)] * 3
    )


def test_casadi_reason_has_one_home():  # gh-18
    from casadi_manip._casadi_errors import casadi_reason
    from casadi_manip.optimal import solver_options
    from casadi_manip.simulate import closed_loop

    assert closed_loop.casadi_reason is casadi_reason and solver_options.casadi_reason is casadi_reason
    assert (
        casadi_reason('.../casadi/core/x.cpp:12: Error in Function\nnlpsol: unknown option "foo"')
        == 'nlpsol: unknown option "foo"'
    )
