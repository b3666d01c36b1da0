"""Firing model, targeting metrics and the recoil Monte Carlo, on the paper's robot and on
a 3-joint arm built from a DH table."""

import json
import math
import subprocess
import sys
from fractions import Fraction

import casadi as ca
import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.model.dh import DHRow, dh_tree
from casadi_manip.model.tree import Body, Tool, body_from_parameters
from casadi_manip.simulate import ClosedLoop
from casadi_manip.simulate.signals import reference
from casadi_manip.studies import montecarlo
from casadi_manip.studies.firing import (
    Band,
    RecoilDistribution,
    Shot,
    aim_errors,
    barrel,
    recoil_profile,
    recoil_wrench,
    shot_metrics,
)
from casadi_manip.studies.montecarlo import AIM_Q, MonteCarlo, StreamingStats, run_study, summarize

TWO_SHOTS = RecoilDistribution(n_shots=2)


def _box(name, mass, com, a, b, c):
    """A solid box of sides a, b, c: its principal moments about the centre of mass."""
    moments = mass / 12 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    return Body(name, mass, np.array(com, dtype=float), np.diag(moments))


def _arm_parts() -> dict:
    """The parts of :func:`dh_arm` (``cm.Robot(**parts)``)."""
    rows = [
        DHRow(a=0.0, alpha=math.pi / 2, d=0.3, lower=-math.pi, upper=math.pi),
        DHRow(a=0.4, alpha=0.0, d=0.0, lower=0.0, upper=1.2),
        DHRow(a=0.3, alpha=0.0, d=0.0, lower=-1.6, upper=0.0),
    ]
    bodies = [
        _box("link1", 2.0, [0.0, -0.15, 0.0], 0.1, 0.3, 0.1),
        _box("link2", 1.5, [-0.2, 0.0, 0.0], 0.4, 0.06, 0.06),
        _box("link3", 1.0, [-0.15, 0.0, 0.0], 0.3, 0.05, 0.05),
    ]
    parts = dh_tree(rows, bodies=bodies, name="arm3", tool="muzzle")
    z_along_x = np.array(
        [[0.0, 0.0, 1.0, 0.0], [0.0, 1.0, 0.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
    )
    parts["tool"] = Tool("muzzle", parts["tool"].joint, parts["tool"].placement @ z_along_x)
    return parts


def dh_arm() -> cm.Robot:
    """Yaw, shoulder and elbow (standard DH) with box links; the tool frame at the elbow
    link's tip, turned so that its z axis (the barrel) runs along the link."""
    return cm.Robot(**_arm_parts())


@pytest.fixture(scope="module")
def robot():
    return cm.MobileManipulator("consistent")


@pytest.fixture(scope="module")
def arm():
    return dh_arm()


@pytest.fixture(scope="module")
def study(robot):
    return MonteCarlo(robot=robot, distribution=TWO_SHOTS)


@pytest.fixture(scope="module")
def arm_study(arm):
    return MonteCarlo(
        robot=arm, distribution=TWO_SHOTS, controllers=("impedance", "adaptive", "momentum_observer")
    )


@pytest.fixture(scope="module")
def studies(study, arm_study):
    return {"paper": study, "arm": arm_study}


# ------------------------------------------------------------------------ firing
def test_recoil_pushes_along_the_barrel(robot):
    _, b = barrel(robot, AIM_Q)
    W = recoil_wrench(robot, AIM_Q)
    assert abs(np.linalg.norm(b) - 1) < 1e-14
    np.testing.assert_allclose(W[:3], b, atol=1e-15)
    np.testing.assert_allclose(
        W[3:], 0.0, atol=1e-15
    )  # the tool lies on the barrel axis through the wrist centre
    assert b[2] > 0.1  # the aim points up


def test_recoil_on_a_robot_is_a_force_along_the_tool_z_at_the_tool_origin(arm):
    """The joint torques of 1 N of recoil are those of a force along the tool's z axis at
    its origin: by virtual work, J^T W = (d p_tool / d q)^T b (central differences)."""
    q = np.array([0.4, 0.7, -0.9])
    T = arm.tool_transform(q)
    p_tool, b = barrel(arm, q)
    np.testing.assert_allclose(p_tool, T[:3, 3], atol=1e-15)
    np.testing.assert_allclose(b, T[:3, 2], atol=1e-15)
    W = recoil_wrench(arm, q)
    np.testing.assert_allclose(W, np.concatenate([b, np.zeros(3)]), atol=1e-15)
    h = 1e-6
    dp = np.column_stack(
        [(arm.tool_position(q + h * e) - arm.tool_position(q - h * e)) / (2 * h) for e in np.eye(3)]
    )
    np.testing.assert_allclose(arm.wrench_jacobian(q).T @ W, dp.T @ b, atol=1e-8)
    # The barrel of this arm runs along the elbow link: from the elbow towards the tool.
    elbow = T[:3, 3] - 0.3 * b
    assert (
        abs(
            np.linalg.norm(
                elbow
                - np.array(
                    [
                        0.4 * math.cos(0.7) * math.cos(0.4),
                        0.4 * math.cos(0.7) * math.sin(0.4),
                        0.3 + 0.4 * math.sin(0.7),
                    ]
                )
            )
        )
        < 1e-12
    )


def test_recoil_profile_carries_the_impulse(robot):
    shots = [Shot(0.2, 0.4, 0.01), Shot(0.35, 0.3, 0.005)]
    prof = recoil_profile(robot, AIM_Q, shots)
    t = np.arange(0, 1, 1e-5) + 5e-6
    F = np.array([prof(tk) for tk in t])
    impulse = F.sum(axis=0) * 1e-5
    np.testing.assert_allclose(impulse, 0.7 * recoil_wrench(robot, AIM_Q), atol=1e-9)
    np.testing.assert_allclose(prof.breakpoints, [0.2, 0.21, 0.35, 0.355], atol=1e-15)


def test_overlapping_or_bad_shots_are_rejected(robot):
    with pytest.raises(ValueError, match="overlap"):
        recoil_profile(robot, AIM_Q, [Shot(0.2, 0.4, 0.05), Shot(0.22, 0.4, 0.01)])
    with pytest.raises(ValueError, match="duration"):
        Shot(0.2, 0.4, 0.0)
    with pytest.raises(ValueError, match="finite"):
        Shot(np.nan, 0.4, 0.01)


@pytest.mark.parametrize("which", ["paper", "arm"])
def test_aim_errors_closed_form(which, robot, arm):
    """Turning the yaw joint by d moves the tool on a circle about the (vertical) yaw axis
    and turns the barrel about Z: both errors have closed forms."""
    if which == "paper":
        rob, q_aim, yaw, axis_x = robot, AIM_Q, 1, robot.params.r * AIM_Q[0]  # the yaw axis rides on the rail
    else:
        rob, q_aim, yaw, axis_x = arm, arm.q_home + np.array([0.0, 0.1, -0.2]), 0, 0.0
    p, b = barrel(rob, q_aim)
    rho = np.hypot(p[0] - axis_x, p[1])  # distance from the yaw axis
    d = np.array([0.0, 1e-3, 0.02, 0.3])
    q = np.tile(q_aim, (4, 1))
    q[:, yaw] += d
    ee, point = aim_errors(rob, q, q_aim)
    np.testing.assert_allclose(ee, 1000 * 2 * rho * np.sin(d / 2), atol=1e-9)
    np.testing.assert_allclose(
        point, 1000 * np.arccos(np.clip(b[2] ** 2 + (1 - b[2] ** 2) * np.cos(d), -1, 1)), atol=1e-5
    )


def test_shot_metrics_on_a_synthetic_signal():
    t = np.arange(1, 1001) * 1e-3
    ee = np.zeros_like(t)
    pt = np.zeros_like(t)
    ee[(t >= 0.3) & (t < 0.35)] = 2.0  # out of the band for 50 ms after the shot at 0.3
    pt[(t >= 0.6) & (t <= 1.0)] = 5.0  # never settles after the shot at 0.6
    m = shot_metrics(t, ee, pt, np.array([0.1, 0.3, 0.6]), Band(0.5, 1.0))
    np.testing.assert_allclose(m["settling_s"][0], [0.0, 0.05, 0.4], atol=1e-12)
    np.testing.assert_array_equal(m["censored"][0], [False, False, True])
    np.testing.assert_allclose(m["ee_mm"][0], [0.0, 2.0, 0.0])


# ------------------------------------------------------------------- the draw
def test_drawn_plants_are_physical_and_scaled_as_documented(arm_study, arm):
    """Each body: m' = a m, c' = c, I_c' = a b I_c with a, b independent U(0.8, 1.2)."""
    P, a, b = arm_study.draw_scales(2000, seed=4)
    S = arm_study.distribution.n_shots
    assert P.shape == (3 * S + 30, 2000) and a.shape == b.shape == (2000, 3)
    for f in (a, b):
        assert f.min() >= 0.8 and f.max() <= 1.2
        assert abs(f.mean() - 1) < 0.01 and abs(f.std() - 0.4 / math.sqrt(12)) < 0.01
    assert abs(np.corrcoef(a.ravel(), b.ravel())[0, 1]) < 0.05
    for r in range(0, 2000, 97):
        for i, nominal in enumerate(arm.bodies):
            body = body_from_parameters(nominal.name, P[3 * S + 10 * i : 3 * S + 10 * i + 10, r])
            assert body.is_physical()
            assert body.mass == pytest.approx(a[r, i] * nominal.mass, rel=1e-14)
            np.testing.assert_allclose(body.com, nominal.com, atol=1e-14)
            np.testing.assert_allclose(body.inertia, a[r, i] * b[r, i] * nominal.inertia, atol=1e-14)
        arm.with_parameters(P[3 * S :, r])  # refuses a non-physical body


def test_the_wheel_spin_inertia_is_not_drawn(study, robot):
    """On the rail D[0, 0] = r^2 (total mass) + the wheels' spin inertia (the rail's
    armature, not in p): only the masses move with the draw."""
    P, a, _ = study.draw_scales(5, seed=2)
    S, pr = study.distribution.n_shots, robot.params
    masses = np.array([b.mass for b in robot.robot.bodies])
    for r in range(5):
        D = robot.mass_matrix(AIM_Q, P[3 * S :, r])
        assert D[0, 0] == pytest.approx(pr.r**2 * a[r] @ masses + 4 * pr.I_wy, rel=1e-12)


def test_no_uncertainty_draws_the_nominal_plant(robot, arm):
    for rob in (robot, arm):
        mc = MonteCarlo(robot=rob, distribution=TWO_SHOTS, uncertainty=0.0)
        P, _ = mc.draw(4, seed=9)
        np.testing.assert_array_equal(P[6:], np.tile(rob.inertial_parameters()[:, None], (1, 4)))


def test_draws_come_chunk_by_chunk(arm_study):
    """Chunk i draws from SeedSequence(seed, spawn_key=(i,)), the i-th child of
    SeedSequence(seed).spawn(...): a run's draw depends on the seed, the chunk size and
    its place only, not on how many runs there are; each chunk's stream is its own."""
    c = arm_study.chunk
    P, a, b = arm_study.draw_scales(2 * c + 7, seed=8)
    P_long, a_long, _ = arm_study.draw_scales(4 * c, seed=8)
    np.testing.assert_array_equal(P, P_long[:, : 2 * c + 7])
    np.testing.assert_array_equal(a, a_long[: 2 * c + 7])
    for i in range(3):
        Pi, ai, bi = arm_study.draw_chunk(i, seed=8, runs=min(c, 2 * c + 7 - i * c))
        np.testing.assert_array_equal(Pi, P[:, i * c : i * c + Pi.shape[1]])
        np.testing.assert_array_equal(ai, a[i * c : i * c + Pi.shape[1]])
        np.testing.assert_array_equal(bi, b[i * c : i * c + Pi.shape[1]])
    # Run 0 of chunk 1 draws from the generator of the spawned child 1: the first shot's
    # time, then per shot a duration, an impulse and an interval; then the factors a, b.
    S = arm_study.distribution.n_shots
    child = np.random.SeedSequence(8).spawn(2)[1]
    u = np.random.default_rng(child).uniform(1 - arm_study.uncertainty, 1 + arm_study.uncertainty, 3 * S + 2)
    assert a[c, 0] == u[3 * S + 1]
    assert not np.array_equal(P[:, :7], P[:, c : c + 7])
    with pytest.raises(ValueError, match="at most"):
        arm_study.draw_chunk(0, seed=8, runs=c + 1)


def test_streaming_stats_mean_is_exact_and_percentiles_within_their_bound():
    """Chunks of positive values over 12 decades, zeros, a value above the histogram:
    the mean is the correctly rounded exact mean, each percentile lies within its bound
    of np.percentile and the bound within the stated one, and the state is the same bit
    for bit whatever the chunks and their order."""
    rng = np.random.default_rng(3)
    x = np.concatenate(
        [
            np.exp(rng.uniform(-16, 13, 20000)),
            np.zeros(500),
            rng.uniform(0.0, 1e-6, 300),
            [2e6, 5e-324, 1e-300],
        ]
    )
    rng.shuffle(x)
    chunks = np.array_split(x, 37)
    a, b = StreamingStats(), StreamingStats()
    for c in chunks:
        a.add(c)
    for k in rng.permutation(len(chunks)):
        b.add(chunks[k])
    exact = sum((Fraction(v) for v in x), Fraction(0)) / x.size
    assert a.mean() == float(exact) == b.mean()
    assert a.n == x.size and a.minimum == 0.0 and a.maximum == 2e6
    np.testing.assert_array_equal(a.counts, b.counts)
    assert a.percentile(0.1) == (0.0, 0.0)  # exact zeros have a bin of their own
    for q in (2, 5, 25, 50, 75, 95, 99.5):
        est, bound = a.percentile(q)
        assert (est, bound) == b.percentile(q)
        p = np.percentile(x, q)
        assert abs(est - p) <= bound, q
        assert bound <= (montecarlo.PERCENTILE_RELATIVE_ERROR * p + montecarlo.PERCENTILE_ABSOLUTE_ERROR) * (
            1 + 1e-11
        )
    assert a.percentile(100) == (2e6, 4 * np.finfo(float).eps * 2e6)  # the top bin is cut at the maximum
    # Equal values: exact percentiles.
    s = StreamingStats()
    s.add(np.full(10, 0.123))
    assert s.percentile(95) == (0.123, 4 * np.finfo(float).eps * 0.123)
    assert montecarlo.PERCENTILE_RELATIVE_ERROR == pytest.approx((montecarlo.HIST_RATIO - 1) / 2, rel=1e-9)
    with pytest.raises(ValueError, match="non-negative"):
        s.add([1.0, -1.0])


def test_memory_is_checked_up_front(study, monkeypatch):
    """Streaming bookkeeping does not grow with the runs; keeping every run does, and a
    run count whose per-run bookkeeping would not fit is refused before anything runs."""
    assert study.memory_needed(100) == study.memory_needed(10**9) < 50e6
    per_run = (study.memory_needed(2000, keep_runs=True) - study.memory_needed(1000, keep_runs=True)) / 1000
    assert per_run > 8 * (study.n_params + len(study.controllers) * 3 * study.distribution.n_shots)
    from casadi_manip import _budget  # gh-12: one memory check, _budget's

    monkeypatch.setattr(_budget, "available_memory", lambda: 2 * 10**9)
    study.check_memory(10**9)
    with pytest.raises(
        ValueError, match=r"runs=10000000 \(--runs\) in chunks of 200 would need about .* GB .* keep_runs"
    ):
        study.run(10**7, seed=1, keep_runs=True)
    with pytest.raises(ValueError, match="--runs"):
        MonteCarlo(robot=study.robot, distribution=TWO_SHOTS).run(10**7, keep_runs=True)


# -------------------------------------------------------------- the rollouts
def _closed_loop_errors(mc, name, P, plant):
    """One draw through the Python ClosedLoop: the recoil as a wrench profile, the nominal
    controller, RK4 at the same step; ``plant`` is the robot simulated."""
    S = mc.distribution.n_shots
    shots = [Shot(P[k], P[S + k] * P[2 * S + k], P[2 * S + k]) for k in range(S)]
    ctrl, guess = mc._controller(name)
    q_aim = mc.q_aim
    loop = ClosedLoop(
        plant,
        ctrl,
        reference("aim", lambda t: ca.DM(q_aim) + 0 * t),
        recoil_profile(mc.robot, q_aim, shots),
        guess,
    )
    return loop, shots


@pytest.mark.parametrize(
    "which,names",
    [("paper", ("adaptive", "momentum_observer")), ("arm", ("impedance", "adaptive", "momentum_observer"))],
)
def test_compiled_rollout_equals_the_python_closed_loop(which, names, studies):
    """A drawn plant and the nominal one: the compiled rollout against ClosedLoop.run with
    the same p_plant, and against ClosedLoop on the plant rebuilt from the drawn bodies."""
    mc = studies[which]
    rigid = mc.robot if isinstance(mc.robot, cm.Robot) else mc.robot.robot
    S = mc.distribution.n_shots
    P, _ = mc.draw(3, seed=11)
    nominal = np.concatenate([P[: 3 * S, 1], mc.robot.inertial_parameters()])
    for name in names:
        for p in (P[:, 0], nominal):
            E = np.array(mc.compiled()[name](mc.initial_state(name), p))
            loop, _ = _closed_loop_errors(mc, name, p, mc.robot)
            res = loop.run(mc.q_aim, np.zeros(mc.robot.n_dof), method="rk4", dt=mc.dt, p_plant=p[3 * S :])
            ee, point = aim_errors(mc.robot, res.q[1:], mc.q_aim)
            assert np.abs(ee - E[0]).max() < 1e-9 and np.abs(point - E[1]).max() < 1e-9
            rebuilt, _ = _closed_loop_errors(mc, name, p, rigid.with_parameters(p[3 * S :]))
            res = rebuilt.run(mc.q_aim, np.zeros(mc.robot.n_dof), method="rk4", dt=mc.dt)
            ee, point = aim_errors(mc.robot, res.q[1:], mc.q_aim)
            assert np.abs(ee - E[0]).max() < 1e-9 and np.abs(point - E[1]).max() < 1e-9
            assert E[0].max() > 0.1  # the recoil really knocks the tool


@pytest.mark.parametrize("which,name", [("paper", "adaptive"), ("arm", "impedance")])
def test_the_drawn_plant_reaches_the_rollout(which, name, studies):
    """The same burst in every run: on the nominal plant every run is identical and the
    aim holds exactly until the first shot (the controller's model is the plant's); on
    drawn plants the runs differ and the arm sags before the first shot (the controller
    compensates a gravity it does not feel)."""
    mc = studies[which]
    S = mc.distribution.n_shots
    P, _ = mc.draw(4, seed=3)
    P[: 3 * S] = P[: 3 * S, :1]  # one burst for all
    first = round(P[0, 0] / mc.dt)  # E[:, k] is the state at (k + 1) dt: steps before the shot
    nominal = P.copy()
    nominal[3 * S :] = mc.robot.inertial_parameters()[:, None]
    X0 = np.repeat(mc.initial_state(name)[:, None], 4, axis=1)
    rollout = mc.compiled()[name].map(4)
    E_nom = np.array(rollout(X0, nominal)).reshape(2, 4, -1)
    E = np.array(rollout(X0, P)).reshape(2, 4, -1)
    assert np.all(E_nom == E_nom[:, :1])
    assert np.abs(E_nom[:, :, : first - 1]).max() < 1e-9
    assert np.all(np.abs(P[3 * S :] - nominal[3 * S :]).max(axis=0) > 0)
    for r in range(1, 4):
        assert np.abs(E[0, r] - E[0, 0]).max() > 1e-3
    assert np.all(E[0, :, first - 2] > 1e-4)  # sagged by more than 0.1 um before the shot


def test_a_robot_with_joint_friction_runs_with_its_friction_in_every_plant(arm):
    """A joint model (viscous and Coulomb friction, armature): the draws scale the bodies only,
    the plant of every run carries the robot's nominal friction, and the compiled rollout
    equals ClosedLoop on that plant, friction included (1e-9 mm), and differs from the
    frictionless arm's (the friction reaches the rollout)."""
    base = cm.Robot(**{**_arm_parts(), "joint_model": "coulomb-viscous"})
    p = base.inertial_parameters()
    block = {"fv": 2.0, "fc": 0.8, "f0": 0.1, "Ia": 0.05}
    for i, name in enumerate(base.parameter_names):
        if i >= base.n_body_params:
            p[i] = block[name.split("_")[0]]
    rough = base.with_parameters(p)
    mc = MonteCarlo(robot=rough, distribution=TWO_SHOTS, controllers=("impedance",))
    S = mc.distribution.n_shots
    assert mc.n_params == 3 * S + rough.n_body_params
    P, _ = mc.draw(2, seed=5)
    assert P.shape == (mc.n_params, 2)
    full = mc.plant_parameters(np.ones(mc.n_bodies), np.ones(mc.n_bodies))
    np.testing.assert_array_equal(full, rough.inertial_parameters())
    E = np.array(mc.compiled()["impedance"](mc.initial_state("impedance"), P[:, 0]))
    p_plant = np.concatenate([P[3 * S :, 0], p[rough.n_body_params :]])
    loop, _ = _closed_loop_errors(mc, "impedance", P[:, 0], rough)
    res = loop.run(mc.q_aim, np.zeros(rough.n_dof), method="rk4", dt=mc.dt, p_plant=p_plant)
    ee, point = aim_errors(rough, res.q[1:], mc.q_aim)
    assert np.abs(ee - E[0]).max() < 1e-9 and np.abs(point - E[1]).max() < 1e-9
    smooth = MonteCarlo(robot=arm, distribution=TWO_SHOTS, controllers=("impedance",))
    E0 = np.array(smooth.compiled()["impedance"](smooth.initial_state("impedance"), P[:, 0]))
    assert np.abs(E0[0] - E[0]).max() > 1e-3


def test_same_seed_same_numbers(study):
    a = summarize(study.run(20, seed=5), 20, 5)
    b = summarize(study.run(20, seed=5), 20, 5)
    c = summarize(study.run(20, seed=6), 20, 6)
    a.pop("simulation_seconds"), b.pop("simulation_seconds"), c.pop("simulation_seconds")
    assert a == b and a != c
    for stats in a["controllers"].values():
        assert set(stats) >= {
            "ee_error_mm_mean",
            "ee_error_mm_p95",
            "pointing_error_mrad_mean",
            "pointing_error_mrad_p95",
            "settling_time_s_p95",
        }


def test_montecarlo_on_a_dh_arm(arm_study, arm):
    """The study on a non-paper robot: aim at the middle of the joint limits, every run
    finite, the recoil knocks the tool, and the momentum observer, which estimates the
    model error as well as the recoil, holds the aim best."""
    np.testing.assert_allclose(arm_study.q_aim, [0.0, 0.6, -0.8])
    raw = arm_study.run(30, seed=1)
    s = summarize(raw, 30, 1)
    assert s["robot"].startswith("robot 'arm3'") and s["q_aim"] == [0.0, 0.6, -0.8]
    for name, stats in s["controllers"].items():
        assert all(np.isfinite(v) for v in stats.values()), name
        assert stats["ee_max_mm_p95"] > 0.1
    ee = {n: st["ee_error_mm_p95"] for n, st in s["controllers"].items()}
    assert ee["momentum_observer"] < ee["impedance"]


def test_bad_study_options(robot):
    with pytest.raises(ValueError, match="consistent"):
        MonteCarlo(model="paper")
    with pytest.raises(ValueError, match="consistent"):
        MonteCarlo(robot=cm.MobileManipulator("eq39"))
    with pytest.raises(ValueError, match="robot must be"):
        MonteCarlo(robot="ur5.urdf")
    with pytest.raises(ValueError, match="not both"):
        MonteCarlo(robot=robot, model="consistent")
    with pytest.raises(ValueError, match="unknown controller"):
        MonteCarlo(robot=robot, controllers=("pid",))
    with pytest.raises(ValueError, match="uncertainty"):
        MonteCarlo(robot=robot, uncertainty=1.5)
    with pytest.raises(ValueError, match="uncertainty"):
        MonteCarlo(robot=robot, uncertainty=float("nan"))
    with pytest.raises(ValueError, match="q_aim"):
        MonteCarlo(robot=robot, q_aim=np.zeros(3))
    with pytest.raises(ValueError, match="multiple of dt"):
        MonteCarlo(robot=robot, t_final=0.0105)
    with pytest.raises(ValueError, match=r"last shot of a burst may come at 0.66 s: t_final \(0.5 s\)"):
        MonteCarlo(robot=robot, t_final=0.5)  # 0.30 + 2 x 0.18
    with pytest.raises(ValueError, match="chunk"):
        MonteCarlo(robot=robot, chunk=0)
    mc = MonteCarlo(robot=robot)
    with pytest.raises(ValueError, match="runs"):
        mc.draw(0, 1)
    with pytest.raises(ValueError, match="seed"):
        mc.draw(2, -1)
    with pytest.raises(ValueError, match="positive"):
        mc.plant_parameters(np.ones(4), [1.0, 1.0, 0.0, 1.0])


def test_run_study_checks_everything_before_compiling(tmp_path, robot, monkeypatch):
    def no_compiling(self):
        raise AssertionError("compiled before the arguments were checked")

    monkeypatch.setattr(MonteCarlo, "compiled", no_compiling)
    blocker = tmp_path / "file"
    blocker.write_text("")
    cases = [
        ((blocker / "sub", 5, 0), {"robot": robot}, "cannot write"),
        ((tmp_path / "a", 0, 0), {"robot": robot}, "runs"),
        ((tmp_path / "b", 5, -2), {"robot": robot}, "seed"),
        ((tmp_path / "c", 5, 0), {"robot": robot, "uncertainty": 2.0}, "uncertainty"),
        ((tmp_path / "d", 5, 0), {"robot": cm.MobileManipulator("paper")}, "consistent"),
        ((tmp_path / "e", 5, 0), {"robot": robot, "threads": 4}, "unknown Monte Carlo option"),
        ((tmp_path / "f", 5, 0), {"robot": robot, "workers": 2}, "--scheduler local"),
        ((tmp_path / "g", 5, 0), {"robot": robot, "scheduler": "tcp://h:8786", "workers": 2}, "remote"),
        ((tmp_path / "h", 5, 0), {"robot": robot, "scheduler": "local", "workers": 0}, "workers"),
        ((tmp_path / "i", 5, 0), {"robot": robot, "scheduler": " "}, "scheduler"),
        (
            (tmp_path / "j", 10**9, 0),
            {"robot": robot, "chunk": 10**9},
            r"--runs\) in chunks of 1000000000 would need",
        ),
    ]
    for args, options, message in cases:
        with pytest.raises(ValueError, match=message):
            run_study(*args, progress=None, **options)
    monkeypatch.setitem(sys.modules, "distributed", None)  # Dask not installed
    with pytest.raises(ValueError, match=r"'dask' extra, pip install 'casadi-manip\[dask\]'"):
        run_study(tmp_path / "k", 5, 0, progress=None, robot=robot, scheduler="local")
    assert not any((tmp_path / n).exists() for n in "abcdefghijk")


def test_the_default_run_does_not_import_dask(tmp_path):
    code = (
        "import sys; from casadi_manip.cli import main; "
        f"assert main(['montecarlo', '--runs', '2', '--out', {str(tmp_path)!r}]) == 0; "
        "assert not {'dask', 'distributed'} & set(sys.modules), 'dask imported'"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=False
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert json.loads((tmp_path / "summary.json").read_text())["runs"] == 2


def test_montecarlo_cli_writes_summary(tmp_path, capsys):
    from casadi_manip.cli import main

    assert main(["montecarlo", "--runs", "10", "--seed", "2", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["runs"] == 10 and summary["seed"] == 2
    assert summary["q_aim"] == AIM_Q.tolist()
    assert set(summary["controllers"]) == set(montecarlo.MC_CONTROLLERS)
    for name in ("hist_ee_error.png", "hist_pointing_error.png", "box_pointing_error.png", "report.md"):
        assert (tmp_path / name).stat().st_size > 0
    assert main(["montecarlo", "--runs", "0", "--out", str(tmp_path)]) == 2


def test_montecarlo_cli_on_a_urdf(tmp_path, arm, capsys):
    from casadi_manip.cli import main

    urdf = tmp_path / "arm3.urdf"
    urdf.write_text(arm.to_urdf())
    out = tmp_path / "mc"
    argv = ["montecarlo", "--robot", str(urdf), "--tool", "muzzle", "--runs", "4", "--out", str(out)]
    assert main([*argv, "--aim", "0.1", "0.5,-0.7"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["robot"].startswith("robot 'arm3' (3 joints, tool 'muzzle')")
    assert summary["q_aim"] == [0.1, 0.5, -0.7]
    assert "arm3" in (out / "report.md").read_text()
    capsys.readouterr()
    assert main([*argv, "--aim", "0.1", "0.5"]) == 2
    assert "--aim must be 3 numbers" in capsys.readouterr().err
    assert main([*argv, "--model", "paper"]) == 2


def test_the_figures_are_drawn_in_the_style_of_every_figure(tmp_path, recwarn, monkeypatch):
    """The histograms and box plots of the streamed statistics are PNGs drawn through
    report.style (issue 18): each controller in its colour of every figure, its name in
    words, the layout checked (no LayoutWarning)."""
    import matplotlib.colors
    import matplotlib.image

    from casadi_manip.report import style
    from casadi_manip.studies.montecarlo import figures

    rng = np.random.default_rng(1)
    stats = {}
    for name in ("impedance", "adaptive_dinv", "slotine_li"):
        stats[name] = StreamingStats()
        stats[name].add(rng.gamma(2.0, 1.0, 500))
    drawn = []
    original = style.write_png

    def spy(fig, path):
        ax = fig.axes[0]
        legend = ax.get_legend()
        colors = (
            {
                t.get_text(): matplotlib.colors.to_rgba(h.get_color())
                for t, h in zip(legend.get_texts(), legend.legend_handles, strict=False)
            }
            if legend
            else None
        )
        drawn.append((fig.get_suptitle(), colors, [t.get_text() for t in ax.get_xticklabels()]))
        return original(fig, path)

    monkeypatch.setattr(figures.style, "write_png", spy)
    figures.histograms(tmp_path / "hist.png", stats, "error [mm]", "Tool error when each round leaves")
    figures.boxes(tmp_path / "box.png", stats, "error [mm]", "Tool error at the shots")
    (hist_title, colors, _), (box_title, _, ticks) = drawn
    assert (hist_title, box_title) == ("Tool error when each round leaves", "Tool error at the shots")
    assert set(colors) == {"impedance", "adaptive (D⁻¹ form)", "Slotine–Li"}
    for name in stats:
        assert colors[style.words(name)] == pytest.approx(
            matplotlib.colors.to_rgba(style.line_style(name)["color"])
        )
    assert ticks == ["impedance", "adaptive (D⁻¹ form)", "Slotine–Li"]
    for path in (tmp_path / "hist.png", tmp_path / "box.png"):
        image = matplotlib.image.imread(path)
        assert image.shape[:2] == (round(4.5 * style.DPI), round(8.0 * style.DPI))
    assert not [w for w in recwarn if issubclass(w.category, style.LayoutWarning)]
