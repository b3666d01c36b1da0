"""Optimal control of any robot: point-to-point moves re-simulated independently, NMPC in closed
loop, the CLI -- on the paper's robot and on a planar 2-link arm and a 2-joint URDF.

Measured on 2 cores (paper's robot, consistent model, default move, N = 20): min_time T = 0.1120 s
at 10 N m and 0.0792 s at 20 N m; the cvodes replay of the optimal torques ends within 1e-6 rad and
1e-5 rad/s of the goal (min_effort, N = 15: 2e-5 rad, 5e-5 rad/s).
NMPC (H = 5, dt = 0.01 s) on Eq. 59 under a constant wrench of 2 in every component: RMS joint
error for t >= 0.2 s 1.0e-1 rad with F_hat = 0 and 6.2e-3 rad with the adaptive estimate.
Planar arm (N = 20): min_time T = 0.4010 s, 0.4877 s with the payload doubled; NMPC RMS errors
below.
"""

from __future__ import annotations

import argparse
import json

import casadi as ca
import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.cli.optimize import DEFAULT_GOAL, DEFAULT_START, add_parser
from casadi_manip.optimal import NMPC, point_to_point, simulate_nmpc
from casadi_manip.paper import eq59_reference
from casadi_manip.simulate.signals import reference

START, GOAL = np.array(DEFAULT_START), np.array(DEFAULT_GOAL)
GOAL_TOL_Q = 2e-3  # [rad] the replayed move ends this close to the goal ...
GOAL_TOL_QD = 2e-2  # [rad/s] ... and this close to rest
BOUND_TOL = 1e-6  # [N m], [rad] slack on the bounds (IPOPT's constraint tolerance)


@pytest.fixture(scope="module")
def consistent():
    return cm.MobileManipulator("consistent")


@pytest.fixture(scope="module")
def min_time(consistent):
    # L-BFGS: the same T (0.112031 s) in about 80 cheap iterations; with the exact Hessian (the
    # default, exercised by the other tests) IPOPT needs 110 iterations of 0.1 s on this move
    return point_to_point(
        consistent, START, GOAL, N=20, ipopt_options={"hessian_approximation": "limited-memory"}
    )


def replay(robot, res, outputs_per_interval: int = 4, p=None) -> np.ndarray:
    """cvodes on ``robot.forward_dynamics`` (inertial parameters ``p``, default those planned
    with) with the optimal torques held on each interval, from rest at ``res.q_start``.

    Returns the interleaved state at ``outputs_per_interval`` points of every interval, shape
    ``(N * outputs_per_interval + 1, 2 n)``; the rows ``::outputs_per_interval`` are the nodes.
    """
    n = robot.n_dof
    x, u = ca.SX.sym("x", 2 * n), ca.SX.sym("u", n)
    xdot = ca.SX.zeros(2 * n)
    xdot[0::2] = x[1::2]
    xdot[1::2] = robot.functions["forward_dynamics"](
        x[0::2], x[1::2], u, ca.DM.zeros(6), res.p if p is None else p
    )
    h = res.T / res.tau.shape[0]
    grid = list(h * np.arange(1, outputs_per_interval + 1) / outputs_per_interval)
    sim = ca.integrator(
        "replay", "cvodes", {"x": x, "p": u, "ode": xdot}, 0.0, grid, {"abstol": 1e-11, "reltol": 1e-11}
    )
    xk = cm.interleave(res.q_start, np.zeros(n))
    rows = [xk]
    for tau in res.tau:
        out = np.array(sim(x0=xk, p=tau)["xf"]).T
        rows += list(out)
        xk = out[-1]
    return np.array(rows)


def test_min_time_replay_reaches_goal_within_bounds(consistent, min_time):
    res = min_time
    assert res.success and res.status == "Solve_Succeeded"
    assert (
        res.t.shape == (21,)
        and res.q.shape == (21, 4)
        and res.qd.shape == (21, 4)
        and res.tau.shape == (20, 4)
    )
    assert 0.05 < res.T < 1.0 and res.t[-1] == pytest.approx(res.T)
    X = replay(consistent, res)
    q_end, qd_end = X[-1, 0::2], X[-1, 1::2]
    assert np.abs(q_end - GOAL).max() < GOAL_TOL_Q
    assert np.abs(qd_end).max() < GOAL_TOL_QD
    assert np.abs(X[::4, 0::2] - res.q).max() < GOAL_TOL_Q  # the nodes agree with the replay
    # every bound: torques, and the joints at the nodes and between them
    assert np.abs(res.tau).max() <= 10.0 + BOUND_TOL
    assert res.max_abs_torque == pytest.approx(np.abs(res.tau).max())
    bounds = res.joint_bounds
    assert np.all(X[:, 0::2] >= bounds[:, 0] - BOUND_TOL) and np.all(X[:, 0::2] <= bounds[:, 1] + BOUND_TOL)
    # minimum time saturates the torque (bang-bang) on at least one joint
    assert res.max_abs_torque > 10.0 - 1e-3


def test_larger_torque_limit_gives_shorter_time(consistent, min_time):
    fast = point_to_point(consistent, START, GOAL, N=20, torque_limit=20.0)
    assert fast.success and np.abs(fast.tau).max() <= 20.0 + BOUND_TOL
    # for a pure inertia T scales as 1/sqrt(limit) (ratio 0.707); gravity shifts it a little
    assert 0.6 * min_time.T < fast.T < 0.8 * min_time.T


def test_min_effort_cost_decreases_with_duration(consistent):
    # Short moves: the inertial cost (~ 1/T^3) dominates the cost of holding gravity (~ T).
    short = point_to_point(consistent, START, GOAL, objective="min_effort", T=0.2, N=15)
    longer = point_to_point(consistent, START, GOAL, objective="min_effort", T=0.3, N=15)
    assert short.success and longer.success
    assert short.T == 0.2 and longer.T == 0.3
    assert longer.cost < short.cost
    h = 0.3 / 15
    assert longer.cost == pytest.approx(h * np.sum(longer.tau**2), rel=1e-9)
    X = replay(consistent, longer)
    assert np.abs(X[-1, 0::2] - GOAL).max() < GOAL_TOL_Q and np.abs(X[-1, 1::2]).max() < GOAL_TOL_QD


def test_failed_solve_raises_or_returns_the_last_iterate_flagged(consistent):  # gh-17
    with pytest.raises(
        cm.SolverError, match="point_to_point: IPOPT Maximum_Iterations_Exceeded after 2 iterations"
    ) as info:
        point_to_point(consistent, START, GOAL, N=10, ipopt_options={"max_iter": 2})
    assert info.value.status == "Maximum_Iterations_Exceeded" and info.value.iteration == 2
    assert "no trajectory is returned" in str(info.value) and np.array_equal(
        info.value.inputs["q_goal"], GOAL
    )
    res = point_to_point(consistent, START, GOAL, N=10, ipopt_options={"max_iter": 2}, on_failure="return")
    assert not res.success and res.status == "Maximum_Iterations_Exceeded"
    assert res.q.shape == (11, 4) and np.all(np.isfinite(res.tau))
    assert res.message.endswith("; the result holds the last iterate")


def test_result_is_json_serialisable(min_time):
    data = json.loads(json.dumps(min_time.as_dict()))
    assert data["success"] is True and data["objective"] == "min_time"
    assert np.array(data["q"]).shape == (21, 4) and data["torque_limit"] == [10.0] * 4


# ---------------------------------------------------------------------------- NMPC
@pytest.fixture(scope="module")
def mpc(consistent):
    return NMPC(consistent, horizon=5, dt=0.01)


def test_nmpc_tracks_from_an_offset(consistent, mpc):
    ref = eq59_reference()
    q0 = ref(0.0)[0] + 0.05
    res = simulate_nmpc(consistent, ref, None, estimator="none", nmpc=mpc, t_final=0.5, q0=q0)
    assert res.q.shape == (51, 4) and res.tau.shape == (50, 4) and res.solve_times.shape == (50,)
    assert np.linalg.norm(res.joint_error[0]) == pytest.approx(0.1)
    # the offset decays with a time constant of about 40 ms: measured 7.2e-4 rad for t >= 0.2 s,
    # 1.3e-4 rad for t >= 0.3 s and 3.1e-5 rad for t >= 0.4 s
    assert res.max_error(t_from=0.3) < 5e-4
    assert res.max_error(t_from=0.4) < 1e-4
    assert res.solver_success.all()
    assert np.abs(res.tau).max() <= 10.0 + BOUND_TOL


def test_adaptive_estimate_improves_nmpc_under_constant_wrench(consistent, mpc):
    ref, wrench = eq59_reference(), np.full(6, 2.0)
    blind = simulate_nmpc(consistent, ref, wrench, estimator="none", nmpc=mpc, t_final=1.0)
    adaptive = simulate_nmpc(consistent, ref, wrench, estimator="adaptive", nmpc=mpc, t_final=1.0)
    e_blind, e_adaptive = blind.rms_error(0.2), adaptive.rms_error(0.2)
    # measured: 1.0e-1 rad and 6.2e-3 rad
    assert e_blind > 0.05
    assert e_adaptive < 0.2 * e_blind
    assert np.allclose(blind.F_hat, 0.0) and not np.allclose(adaptive.F_hat[-1], 0.0)


def test_nmpc_step_and_codegen_agree_with_ipopt(consistent):
    from casadi_manip.codegen import CompilerNotFoundError, compile_functions

    mpc = NMPC(consistent, horizon=3, dt=0.01)
    ref = eq59_reference()
    ts = 0.3 + 0.01 * np.arange(4)
    q_ref = np.array([ref(t)[0] for t in ts])
    qd_ref = np.array([ref(t)[1] for t in ts])
    x = cm.interleave(q_ref[0] + 0.02, qd_ref[0])
    F_hat = np.full(6, 1.0)
    sol = mpc.solve(x, q_ref, qd_ref, F_hat)
    assert mpc.successes[-1] and sol["X"].shape == (4, 8) and sol["U"].shape == (3, 4)
    assert np.allclose(sol["X"][0], x)
    fn = mpc.codegen_function()
    w0 = mpc.initial_guess(mpc.parameters(x, q_ref, qd_ref, F_hat))
    args = (x, q_ref.T, qd_ref.T, F_hat, w0, np.zeros(mpc.n_w), np.zeros(mpc.n_g), mpc.p)
    assert np.abs(np.array(fn(*args)[0]).ravel() - sol["tau"]).max() < 1e-6
    try:
        compiled = compile_functions([fn], "nmpc_test", flags=("-O0", "-fPIC"))["nmpc_step"]
    except CompilerNotFoundError:
        pytest.skip("no C compiler")
    assert np.abs(np.array(compiled(*args)[0]).ravel() - sol["tau"]).max() < 1e-6


# ------------------------------------------------------------- any robot: a planar arm
# A 2-link arm in a vertical plane (gravity along -y), point masses of 1 kg at the link ends,
# no joint or effort limits: bounds [-pi, pi], torque limit 10 N m.  It starts and ends near
# hanging down, where 10 N m holds it (13.7 N m would be needed stretched out horizontally).
ARM_START = np.array([-np.pi / 2 - 0.3, 0.0])
ARM_GOAL = np.array([-np.pi / 2 + 0.3, 0.4])
ARM_R = [1e-2, 1e-2]  # per joint; DEFAULT_R = 1 suits the paper's ~0.05 kg m^2 joints, not ~1 kg m^2


@pytest.fixture(scope="module")
def arm():
    rows = [{"a": 0.5, "alpha": 0.0, "d": 0.0}, {"a": 0.4, "alpha": 0.0, "d": 0.0}]
    return cm.Robot.from_dh(rows, masses=[1.0, 1.0], gravity=(0, -9.81, 0))


def heavier(robot, factor: float) -> np.ndarray:
    """The inertial parameters with the last body ``factor`` times heavier (mass, first moment
    and inertia scaled together: the same centre of mass, still physical)."""
    p = robot.inertial_parameters()
    p[-10:] *= factor
    return p


@pytest.fixture(scope="module")
def arm_min_time(arm):
    return point_to_point(arm, ARM_START, ARM_GOAL, N=20)


def test_arm_min_time_move_is_bang_bang_and_ends_at_rest(arm, arm_min_time):
    res = arm_min_time
    assert res.success and res.q.shape == (21, 2) and res.tau.shape == (20, 2)
    assert res.torque_limit.tolist() == [10.0, 10.0] and res.joint_names == arm.joint_names
    assert np.allclose(res.joint_bounds, [[-np.pi, np.pi]] * 2)
    assert np.abs(res.tau).max() <= 10.0 + BOUND_TOL
    X = replay(arm, res)
    # measured: the replay ends 2e-8 rad from the goal, at 2e-8 rad/s
    assert np.abs(X[-1, 0::2] - ARM_GOAL).max() < GOAL_TOL_Q and np.abs(X[-1, 1::2]).max() < GOAL_TOL_QD
    assert np.all(np.abs(X[:, 0::2]) <= np.pi + BOUND_TOL)
    # bang-bang: on every interval some joint is at its limit (measured 20 of 20); the shoulder
    # accelerates at +10 N m and brakes at -10 N m
    saturated = np.abs(res.tau) > 10.0 - 1e-3
    assert saturated.any(axis=1).mean() >= 0.9
    assert res.tau[0, 0] > 10.0 - 1e-3 and res.tau[-1, 0] < -10.0 + 1e-3
    # measured T = 0.4010 s; a move of 0.6 rad on a 1.06 kg m^2 shoulder at 10 N m takes at least
    # 2 sqrt(0.6 * 1.06 / 10) = 0.50 s without gravity, which here helps on the way down
    assert 0.3 < res.T < 0.6


def test_planning_with_a_heavier_payload_takes_longer(arm, arm_min_time):
    p = heavier(arm, 2.0)
    heavy = point_to_point(arm, ARM_START, ARM_GOAL, N=20, p=p)
    assert heavy.success and np.array_equal(heavy.p, p)
    assert np.abs(heavy.tau).max() <= 10.0 + BOUND_TOL
    # measured: 0.4877 s against 0.4010 s
    assert heavy.T > 1.1 * arm_min_time.T
    # planning with p is planning on the robot with those parameters
    same = point_to_point(arm.with_parameters(p), ARM_START, ARM_GOAL, N=20)
    assert same.T == pytest.approx(heavy.T, rel=1e-6)
    # the plan reaches the goal on the heavy arm, not on the nominal one (measured miss 0.96 rad)
    X = replay(arm, heavy)
    assert np.abs(X[-1, 0::2] - ARM_GOAL).max() < GOAL_TOL_Q and np.abs(X[-1, 1::2]).max() < GOAL_TOL_QD
    X_nominal = replay(arm, heavy, p=arm.inertial_parameters())
    assert np.abs(X_nominal[-1, 0::2] - ARM_GOAL).max() > 50 * GOAL_TOL_Q


@pytest.fixture(scope="module")
def arm_reference():
    return reference(
        "arm_reference", lambda t: ca.vertcat(-np.pi / 2 + 0.3 * ca.sin(2 * t), 0.2 * ca.sin(3 * t))
    )


@pytest.fixture(scope="module")
def arm_mpc(arm):
    return NMPC(arm, horizon=5, dt=0.01, Q=(1e4, 10.0), R=ARM_R)


def test_arm_nmpc_tracks_from_an_offset_within_the_torque_limit(arm, arm_mpc, arm_reference):
    q0 = arm_reference(0.0)[0] + 0.05
    res = simulate_nmpc(arm, arm_reference, None, estimator="none", nmpc=arm_mpc, t_final=0.5, q0=q0)
    assert res.q.shape == (51, 2) and res.tau.shape == (50, 2) and res.joint_names == arm.joint_names
    assert res.solver_success.all()
    # measured: the shoulder saturates for the first 5 samples; max error 1.7e-3 rad for
    # t >= 0.2 s and 7.1e-4 rad for t >= 0.3 s, from 7.1e-2 rad at t = 0
    assert np.abs(res.tau).max() <= 10.0 + BOUND_TOL
    assert np.abs(res.tau[0, 0]) > 10.0 - 1e-6
    assert res.max_error(t_from=0.2) < 5e-3
    assert res.max_error(t_from=0.3) < 2e-3


def test_nmpc_predicts_with_the_parameters_given(arm, arm_mpc, arm_reference):
    # at rest on a resting reference the NMPC holds gravity -- that of the parameters it predicts with
    q = np.array([-np.pi / 2 + 0.3, 0.2])
    x, q_ref, qd_ref = cm.interleave(q, np.zeros(2)), np.tile(q, (6, 1)), np.zeros((6, 2))
    p = heavier(arm, 1.5)
    arm_mpc.reset()
    assert np.allclose(arm_mpc.step(x, q_ref, qd_ref), arm.gravity_vector(q), atol=1e-6)
    arm_mpc.reset()
    tau_heavy = arm_mpc.step(x, q_ref, qd_ref, p=p)
    assert np.allclose(tau_heavy, arm.gravity_vector(q, p), atol=1e-6)
    assert np.abs(tau_heavy - arm.gravity_vector(q)).max() > 1.0
    # closed loop on a plant with a 1.5 times heavier payload: measured RMS error for t >= 0.2 s
    # 2.6e-3 rad predicting with the nominal parameters, 6.1e-5 rad with the plant's
    blind = simulate_nmpc(arm, arm_reference, None, estimator="none", nmpc=arm_mpc, t_final=0.5, p_plant=p)
    informed = simulate_nmpc(
        arm, arm_reference, None, estimator="none", nmpc=arm_mpc, t_final=0.5, p=p, p_plant=p
    )
    assert informed.rms_error(0.2) < 0.1 * blind.rms_error(0.2)


def test_adaptive_estimate_with_generic_gains_helps_the_arm(arm, arm_mpc, arm_reference):
    wrench = np.array([0.0, 3.0, 0.0, 0.0, 0.0, 0.0])
    runs = {
        est: simulate_nmpc(arm, arm_reference, wrench, estimator=est, nmpc=arm_mpc, t_final=1.0)
        for est in ("none", "adaptive", "true")
    }
    e = {est: r.rms_error(0.2) for est, r in runs.items()}
    # measured: 2.6e-3 rad blind, 1.0e-3 rad adaptive (Gamma = 10 x the adaptive law's default derived
    # from the arm; 1.4e-3 rad with 10 x the generic 0.01), 1.9e-5 rad oracle
    assert e["adaptive"] < 0.75 * e["none"]
    assert e["true"] < 0.1 * e["adaptive"]
    assert not np.allclose(runs["adaptive"].F_hat[-1], 0.0)
    assert all(np.abs(r.tau).max() <= 10.0 + BOUND_TOL for r in runs.values())


# ------------------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"q_start": [0, 0, 0]}, "q_start must have shape"),
        ({"q_goal": [0, np.nan, 0, 0]}, "finite"),
        ({"torque_limit": 0.0}, "positive"),
        ({"torque_limit": [1, 2, 3]}, "shape"),
        ({"torque_limit": "big"}, "torque_limit"),
        ({"q_goal": [2.5, 0, 0, 0]}, "outside its joint bounds"),
        ({"q_start": [0, 4.0, 0, 0]}, "outside its joint bounds"),
        ({"joint_bounds": np.zeros((4, 3))}, "joint_bounds must have shape"),
        ({"joint_bounds": [[1, -1]] * 4}, "lower < upper"),
        ({"objective": "fastest"}, "objective"),
        ({"method": "collocation"}, "method"),
        ({"N": 1}, "N must be"),
        ({"N": 2.5}, "N must be"),
        ({"T": 1.0}, "min_effort"),
        ({"objective": "min_effort", "T": -1.0}, "T must be positive"),
        ({"T_bounds": (1.0, 0.5)}, "T_bounds"),
        ({"substeps": 0}, "substeps"),
        ({"wrench": [1, 2]}, "wrench"),
        ({"p": np.ones(3)}, r"p must have shape \(40\)"),
    ],
)
def test_point_to_point_rejects_bad_input(consistent, kwargs, message):
    args = {"q_start": START, "q_goal": GOAL, **kwargs}
    with pytest.raises(ValueError, match=message):
        point_to_point(consistent, args.pop("q_start"), args.pop("q_goal"), **args)


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"horizon": 0}, "horizon"),
        ({"dt": 0.0}, "dt"),
        ({"Q": -1.0}, "semidefinite"),
        ({"R": np.zeros(4)}, "positive definite"),
        ({"Q": np.ones(3)}, "Q must be"),
        ({"torque_limit": -1}, "positive"),
        ({"solver": "snopt"}, "solver"),
        ({"Q": "big"}, "Q must be numeric"),
        ({"R": np.ones(3)}, "R must be"),
        ({"p": np.ones(3)}, r"p must have shape \(40\)"),
        ({"p": -np.ones(40)}, "p does not describe a valid robot"),  # gh-17
        ({"on_failure": "ignore"}, "on_failure must be one of 'raise', 'hold'"),  # gh-17
        ({"substeps": 10**6}, "substeps=1000000 would need about"),  # gh-17
    ],
)
def test_nmpc_rejects_bad_input(consistent, kwargs, message):
    with pytest.raises(ValueError, match=message):
        NMPC(consistent, **kwargs)


def test_nmpc_step_and_loop_reject_bad_input(consistent, mpc):
    x = np.zeros(8)
    with pytest.raises(ValueError, match=r"q_ref_traj must have shape \(6x4\)"):
        mpc.step(x, np.zeros((5, 4)), np.zeros((6, 4)), np.zeros(6))
    with pytest.raises(ValueError, match="F_hat"):
        mpc.step(x, np.zeros((6, 4)), np.zeros((6, 4)), np.zeros(5))
    with pytest.raises(ValueError, match="unknown controller"):
        simulate_nmpc(consistent, eq59_reference(), estimator="oracle", nmpc=mpc)
    with pytest.raises(ValueError, match="dt"):
        simulate_nmpc(consistent, eq59_reference(), estimator="none", nmpc=mpc, t_final=0.01, dt=0.1)
    with pytest.raises(ValueError, match="Signal"):
        simulate_nmpc(consistent, lambda t: t, estimator="none", nmpc=mpc)
    with pytest.raises(ValueError, match="momentum observer"):
        simulate_nmpc(consistent, eq59_reference(), estimator="momentum_observer", nmpc=mpc)
    with pytest.raises(ValueError, match="the reference has 1 joints"):
        simulate_nmpc(consistent, reference("one", lambda t: t), estimator="none", nmpc=mpc)
    with pytest.raises(ValueError, match="p_plant must have shape"):
        simulate_nmpc(consistent, eq59_reference(), estimator="none", nmpc=mpc, p_plant=np.ones(2))


# ----------------------------------------------------------------------------- CLI
def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="casadi-manip")
    add_parser(parser.add_subparsers(dest="command", required=True))
    return parser


def test_cli_writes_result_json_and_figure(tmp_path, capsys):
    args = _parser().parse_args(
        ["optimize", "--out", str(tmp_path / "opt"), "--N", "12", "--torque-limit", "12"]
    )
    assert args.func(args) == 0
    data = json.loads((tmp_path / "opt" / "result.json").read_text())
    for key in (
        "success",
        "status",
        "cost",
        "torque_limit",
        "max_abs_torque",
        "solve_time_s",
        "t",
        "q",
        "qd",
        "tau",
    ):
        assert key in data
    assert data["success"] is True and data["status"] == "Solve_Succeeded"
    assert data["torque_limit"] == [12.0] * 4 and data["max_abs_torque"] <= 12.0 + BOUND_TOL
    assert np.array(data["t"]).shape == (13,) and np.array(data["tau"]).shape == (12, 4)
    assert np.allclose(data["q"][0], START) and np.allclose(data["q"][-1], GOAL, atol=1e-6)
    assert data["T"] <= data["cost"] <= 1.02 * data["T"]  # T and the small regularisations (gh-19: the path)
    png = tmp_path / "opt" / "optimal_trajectory.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "wrote" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv,message",
    [
        (["optimize", "--torque-limit", "-1"], "positive"),
        (["optimize", "--N", "1"], "N must be"),
        (["optimize", "--duration", "0.5"], "min_effort"),
        (["optimize", "--goal", "0 0 0 9"], "outside its joint bounds"),
    ],
)
def test_cli_bad_input_is_a_value_error(tmp_path, argv, message):
    args = _parser().parse_args([*argv, "--out", str(tmp_path)])
    with pytest.raises(ValueError, match=message):
        args.func(args)


# ------------------------------------------------------------------ CLI: any robot (URDF)
def _urdf(slide_limits: tuple[float, float] = (0.0, 0.08), slide_effort: float = 0.0) -> str:
    """A 2-joint URDF: a shoulder about y (limits [-1, 1.2] rad, effort 30 N m) swinging a 1 kg
    arm that hangs along -z, and a 0.5 kg slider along the arm (prismatic)."""
    lo, hi = slide_limits
    return f"""<?xml version="1.0"?>
<robot name="swing_slider">
  <link name="base"/>
  <link name="arm">
    <inertial><origin xyz="0 0 -0.25"/><mass value="1.0"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.001"/></inertial>
  </link>
  <link name="slider">
    <inertial><origin xyz="0 0 -0.05"/><mass value="0.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.0005"/></inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="arm"/><origin xyz="0 0 1"/><axis xyz="0 1 0"/>
    <limit lower="-1.0" upper="1.2" effort="30" velocity="5"/>
  </joint>
  <joint name="slide" type="prismatic">
    <parent link="arm"/><child link="slider"/><origin xyz="0 0 -0.5"/><axis xyz="0 0 -1"/>
    <limit lower="{lo}" upper="{hi}" effort="{slide_effort}" velocity="1"/>
  </joint>
</robot>
"""


def test_defaults_come_from_the_robot():
    from casadi_manip.optimal import default_joint_bounds, default_torque_limit

    limited = cm.Robot.from_urdf(_urdf())
    assert np.allclose(default_joint_bounds(limited), [[-1.0, 1.2], [0.0, 0.08]])
    assert default_torque_limit(limited).tolist() == [30.0, 10.0]  # effort 0 in a URDF: no limit
    free = cm.Robot.from_urdf(_urdf(slide_limits=(0.0, 0.0), slide_effort=4.0))  # 0, 0: no limits
    assert np.allclose(default_joint_bounds(free), [[-1.0, 1.2], [-1.0, 1.0]])
    assert default_torque_limit(free).tolist() == [30.0, 4.0]
    paper = default_joint_bounds(cm.MobileManipulator())
    assert np.allclose(paper, [[-2.0, 2.0]] + [[-np.pi, np.pi]] * 3)
    assert default_torque_limit(cm.MobileManipulator()).tolist() == [10.0] * 4


def test_cli_optimizes_a_urdf_robot(tmp_path, capsys):
    urdf = tmp_path / "swing_slider.urdf"
    urdf.write_text(_urdf())
    out = tmp_path / "opt"
    args = _parser().parse_args(
        [
            "optimize",
            "--robot",
            str(urdf),
            "--tool",
            "slider",
            "--out",
            str(out),
            "--N",
            "12",
            "--hessian",
            "limited-memory",
        ]
    )
    assert args.func(args) == 0
    data = json.loads((out / "result.json").read_text())
    assert data["success"] is True and data["model"] == "swing_slider"
    assert data["joint_names"] == ["shoulder", "slide"]
    # the default move: home (the middle of the limits) to home + 0.3 rad and + 0.05 m, clipped
    assert np.allclose(data["q_start"], [0.1, 0.04]) and np.allclose(data["q_goal"], [0.4, 0.08])
    assert np.allclose(data["joint_bounds"], [[-1.0, 1.2], [0.0, 0.08]])
    # the torque limits are the URDF's effort (30 N m) and the default 10 N where it gives 0
    assert data["torque_limit"] == [30.0, 10.0]
    tau = np.array(data["tau"])
    assert tau.shape == (12, 2) and np.all(np.abs(tau) <= np.array([30.0, 10.0]) + BOUND_TOL)
    q = np.array(data["q"])
    assert np.allclose(q[0], data["q_start"]) and np.allclose(q[-1], data["q_goal"], atol=1e-6)
    assert np.allclose(np.array(data["qd"])[[0, -1]], 0.0, atol=1e-6)
    assert np.all(q[:, 1] >= -BOUND_TOL) and np.all(q[:, 1] <= 0.08 + BOUND_TOL)
    assert (out / "optimal_trajectory.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "swing_slider (2 joints)" in capsys.readouterr().out


@pytest.mark.parametrize(
    "extra,message",
    [
        (
            ["--goal", "0.5", "0.09"],
            r"--goal\[1\] \(joint slide\) = 0.09 m lies outside its joint bounds \[0, 0.08\] m",
        ),
        (["--start", "0.1 0.04 0.0"], "--start must be 2 numbers"),
        (["--torque-limit", "1", "2", "3"], "--torque-limit must be 2 numbers"),
        (["--model", "paper"], "--model"),
    ],
)
def test_cli_urdf_bad_input_is_a_value_error(tmp_path, extra, message):
    urdf = tmp_path / "swing_slider.urdf"
    urdf.write_text(_urdf())
    args = _parser().parse_args(["optimize", "--robot", str(urdf), "--out", str(tmp_path / "opt"), *extra])
    with pytest.raises(ValueError, match=message):
        args.func(args)
