"""Optimal control: point-to-point moves re-simulated independently, NMPC in closed loop, the CLI.

Measured on 2 cores (consistent model, default move, N = 20): min_time T = 0.1120 s at 10 N m and
0.0792 s at 20 N m; the cvodes replay of the optimal torques ends within 1e-6 rad and 1e-5 rad/s of
the goal (min_effort, N = 15: 2e-5 rad, 5e-5 rad/s).
NMPC (H = 5, dt = 0.01 s) on Eq. 59 under a constant wrench of 2 in every component: RMS joint
error for t >= 0.2 s 1.0e-1 rad with F_hat = 0 and 6.2e-3 rad with the adaptive estimate.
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
from casadi_manip.simulate.signals import eq59_reference

START, GOAL = np.array(DEFAULT_START), np.array(DEFAULT_GOAL)
GOAL_TOL_Q = 2e-3  # [rad] the replayed move ends this close to the goal ...
GOAL_TOL_QD = 2e-2  # [rad/s] ... and this close to rest
BOUND_TOL = 1e-6  # [N m], [rad] slack on the bounds (IPOPT's constraint tolerance)


@pytest.fixture(scope="module")
def consistent():
    return cm.MobileManipulator("consistent")


@pytest.fixture(scope="module")
def min_time(consistent):
    return point_to_point(consistent, START, GOAL, N=20)


def replay(robot, res, outputs_per_interval: int = 4) -> np.ndarray:
    """cvodes on ``robot.forward_dynamics`` with the optimal torques held on each interval.

    Returns the interleaved state at ``outputs_per_interval`` points of every interval, shape
    ``(N * outputs_per_interval + 1, 8)``; the rows ``::outputs_per_interval`` are the nodes.
    """
    x, u = ca.SX.sym("x", 8), ca.SX.sym("u", 4)
    xdot = ca.SX.zeros(8)
    xdot[0::2] = x[1::2]
    xdot[1::2] = robot.functions["forward_dynamics"](x[0::2], x[1::2], u, ca.DM.zeros(6))
    h = res.T / res.tau.shape[0]
    grid = list(h * np.arange(1, outputs_per_interval + 1) / outputs_per_interval)
    sim = ca.integrator("replay", "cvodes", {"x": x, "p": u, "ode": xdot}, 0.0, grid,
                        {"abstol": 1e-11, "reltol": 1e-11})
    xk = cm.interleave(START, np.zeros(4))
    rows = [xk]
    for tau in res.tau:
        out = np.array(sim(x0=xk, p=tau)["xf"]).T
        rows += list(out)
        xk = out[-1]
    return np.array(rows)


def test_min_time_replay_reaches_goal_within_bounds(consistent, min_time):
    res = min_time
    assert res.success and res.status == "Solve_Succeeded"
    assert res.t.shape == (21,) and res.q.shape == (21, 4) and res.qd.shape == (21, 4) and res.tau.shape == (20, 4)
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


def test_failed_solve_returns_the_last_iterate(consistent):
    res = point_to_point(consistent, START, GOAL, N=10, ipopt_options={"max_iter": 2})
    assert not res.success and res.status == "Maximum_Iterations_Exceeded"
    assert res.q.shape == (11, 4) and np.all(np.isfinite(res.tau))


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
    args = (x, q_ref.T, qd_ref.T, F_hat, w0, np.zeros(mpc.n_w), np.zeros(mpc.n_g))
    assert np.abs(np.array(fn(*args)[0]).ravel() - sol["tau"]).max() < 1e-6
    try:
        compiled = compile_functions([fn], "nmpc_test", flags=("-O0", "-fPIC"))["nmpc_step"]
    except CompilerNotFoundError:
        pytest.skip("no C compiler")
    assert np.abs(np.array(compiled(*args)[0]).ravel() - sol["tau"]).max() < 1e-6


# ------------------------------------------------------------------------ bad input
@pytest.mark.parametrize("kwargs,message", [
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
])
def test_point_to_point_rejects_bad_input(consistent, kwargs, message):
    args = {"q_start": START, "q_goal": GOAL, **kwargs}
    with pytest.raises(ValueError, match=message):
        point_to_point(consistent, args.pop("q_start"), args.pop("q_goal"), **args)


@pytest.mark.parametrize("kwargs,message", [
    ({"horizon": 0}, "horizon"),
    ({"dt": 0.0}, "dt"),
    ({"Q": -1.0}, "semidefinite"),
    ({"R": np.zeros(4)}, "positive definite"),
    ({"Q": np.ones(3)}, "Q must be"),
    ({"torque_limit": -1}, "positive"),
    ({"solver": "snopt"}, "solver"),
])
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


# ----------------------------------------------------------------------------- CLI
def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="casadi-manip")
    add_parser(parser.add_subparsers(dest="command", required=True))
    return parser


def test_cli_writes_result_json_and_figure(tmp_path, capsys):
    args = _parser().parse_args(["optimize", "--out", str(tmp_path / "opt"), "--N", "12", "--torque-limit", "12"])
    assert args.func(args) == 0
    data = json.loads((tmp_path / "opt" / "result.json").read_text())
    for key in ("success", "status", "cost", "torque_limit", "max_abs_torque", "solve_time_s", "t", "q", "qd", "tau"):
        assert key in data
    assert data["success"] is True and data["status"] == "Solve_Succeeded"
    assert data["torque_limit"] == [12.0] * 4 and data["max_abs_torque"] <= 12.0 + BOUND_TOL
    assert np.array(data["t"]).shape == (13,) and np.array(data["tau"]).shape == (12, 4)
    assert np.allclose(data["q"][0], START) and np.allclose(data["q"][-1], GOAL, atol=1e-6)
    assert data["cost"] == pytest.approx(data["T"], rel=1e-3)
    png = tmp_path / "opt" / "optimal_trajectory.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "wrote" in capsys.readouterr().out


@pytest.mark.parametrize("argv,message", [
    (["optimize", "--torque-limit", "-1"], "positive"),
    (["optimize", "--N", "1"], "N must be"),
    (["optimize", "--duration", "0.5"], "min_effort"),
    (["optimize", "--goal", "0 0 0 9"], "outside its joint bounds"),
])
def test_cli_bad_input_is_a_value_error(tmp_path, argv, message):
    args = _parser().parse_args([*argv, "--out", str(tmp_path)])
    with pytest.raises(ValueError, match=message):
        args.func(args)
