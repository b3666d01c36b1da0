"""Firing model, targeting metrics and the recoil Monte Carlo (issue 5)."""

import json

import casadi as ca
import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.simulate import ClosedLoop
from casadi_manip.simulate.signals import reference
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
from casadi_manip.studies.montecarlo import AIM_Q, MonteCarlo, summarize


@pytest.fixture(scope="module")
def robot():
    return cm.MobileManipulator("consistent")


def test_recoil_pushes_along_the_barrel(robot):
    _, b = barrel(robot, AIM_Q)
    W = recoil_wrench(robot, AIM_Q)
    assert abs(np.linalg.norm(b) - 1) < 1e-14
    np.testing.assert_allclose(W[:3], b, atol=1e-15)
    np.testing.assert_allclose(W[3:], 0.0, atol=1e-15)  # the tool lies on the barrel axis through the wrist centre
    assert b[2] > 0.1  # the aim points up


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


def test_aim_errors_closed_form(robot):
    """Turning the yaw joint by d moves the tool on a circle about the yaw axis and
    turns the barrel about Z: both errors have closed forms."""
    p, b = barrel(robot, AIM_Q)
    rho = np.hypot(p[0] - robot.params.r * AIM_Q[0], p[1])  # distance from the yaw axis
    d = np.array([0.0, 1e-3, 0.02, 0.3])
    q = np.tile(AIM_Q, (4, 1))
    q[:, 1] += d
    ee, point = aim_errors(robot, q, AIM_Q)
    np.testing.assert_allclose(ee, 1000 * 2 * rho * np.sin(d / 2), atol=1e-9)
    np.testing.assert_allclose(point, 1000 * np.arccos(np.clip(b[2] ** 2 + (1 - b[2] ** 2) * np.cos(d), -1, 1)),
                               atol=1e-5)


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


@pytest.fixture(scope="module")
def study():
    return MonteCarlo(distribution=RecoilDistribution(n_shots=2))


def test_compiled_rollout_equals_the_python_closed_loop(study, robot):
    """One draw, rebuilt independently: a plant with the drawn masses and inertias as
    Parameters, the recoil as a wrench profile, the nominal controller, RK4 at the same step."""
    P, _ = study.draw(3, seed=11)
    S, nb = study.distribution.n_shots, 4
    for name in ("adaptive", "momentum_observer"):
        E = np.array(study.compiled()[name](
            np.concatenate([np.column_stack([AIM_Q, np.zeros(4)]).ravel(), study._controller(name)[0].z0]),
            P[:, 0]))
        p = P[:, 0]
        ms, js = p[3 * S:3 * S + nb], p[3 * S + nb:]
        pr = robot.params
        plant = cm.MobileManipulator("consistent", cm.Parameters(
            m_w=pr.m_w * ms[0], m_b=pr.m_b * ms[0], I_wy=pr.I_wy * js[0], m1=pr.m1 * ms[1], I_1z=pr.I_1z * js[1],
            m2=pr.m2 * ms[2], I_2y=pr.I_2y * js[2], I_2z=pr.I_2z * js[2], m3=pr.m3 * ms[3], I_3y=pr.I_3y * js[3],
            I_3z=pr.I_3z * js[3]))
        shots = [Shot(p[k], p[S + k] * p[2 * S + k], p[2 * S + k]) for k in range(S)]
        ctrl, guess = study._controller(name)
        loop = ClosedLoop(plant, ctrl, reference("aim", lambda t: ca.DM(AIM_Q) + 0 * t),
                          recoil_profile(robot, AIM_Q, shots), guess)
        res = loop.run(AIM_Q, np.zeros(4), method="rk4", dt=1e-3)
        ee, point = aim_errors(robot, res.q[1:], AIM_Q)
        assert np.abs(ee - E[0]).max() < 1e-6 and np.abs(point - E[1]).max() < 1e-6
        assert E[0].max() > 0.1  # the recoil really knocks the tool


def test_same_seed_same_numbers(study):
    a = summarize(study.run(20, seed=5), 20, 5)
    b = summarize(study.run(20, seed=5), 20, 5)
    c = summarize(study.run(20, seed=6), 20, 6)
    a.pop("simulation_seconds"), b.pop("simulation_seconds"), c.pop("simulation_seconds")
    assert a == b and a != c
    for stats in a["controllers"].values():
        assert set(stats) >= {"ee_error_mm_mean", "ee_error_mm_p95", "pointing_error_mrad_mean",
                              "pointing_error_mrad_p95", "settling_time_s_p95"}


def test_bad_study_options():
    with pytest.raises(ValueError, match="consistent"):
        MonteCarlo(model="paper")
    with pytest.raises(ValueError, match="unknown controller"):
        MonteCarlo(controllers=("pid",))
    with pytest.raises(ValueError, match="uncertainty"):
        MonteCarlo(uncertainty=1.5)
    with pytest.raises(ValueError, match="runs"):
        MonteCarlo().draw(0, 1)


def test_montecarlo_cli_writes_summary(tmp_path, capsys):
    from casadi_manip.cli import main

    assert main(["montecarlo", "--runs", "10", "--seed", "2", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["runs"] == 10 and summary["seed"] == 2
    assert set(summary["controllers"]) == {"impedance", "adaptive", "adaptive_dinv", "slotine_li",
                                           "momentum_observer"}
    for name in ("hist_ee_error.png", "hist_pointing_error.png", "box_pointing_error.png", "report.md"):
        assert (tmp_path / name).stat().st_size > 0
    assert main(["montecarlo", "--runs", "0", "--out", str(tmp_path)]) == 2
