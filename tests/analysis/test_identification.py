"""Inertial-parameter identification (issue 11): regressor, base parameters, weighted least
squares and its covariance, the physically consistent fit, the Savitzky-Golay filter, the
exciting trajectory and ``casadi-manip identify`` end to end."""

import argparse
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import tomli_w

import casadi_manip as cm
from casadi_manip.analysis.excitation import FourierTrajectory, exciting_trajectory
from casadi_manip.analysis.identification import (
    SavitzkyGolay,
    armature_torque,
    base_parameters,
    estimate,
    is_physical,
    physically_consistent,
    pseudo_inertia_eigenvalues,
    savgol_coefficients,
    savgol_filter,
    stacked_regressor,
)
from casadi_manip.model.parameters import read_toml
from casadi_manip.model.tree import Body, Joint

DATA = Path(__file__).resolve().parents[1] / "data" / "robots"
UR5 = DATA / "ur5_robot.urdf"
PENDULUM = DATA / "double_pendulum.urdf"


def _box(name, mass, com, sides, rpy=(0.0, 0.0, 0.0)):
    """A box of uniform density: principal moments m (b^2 + c^2) / 12 ..., turned by ``rpy``."""
    a, b, c = sides
    I = mass / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    r, _p, y = rpy
    Rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    Rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    R = Rz @ Rx
    return Body(name, mass, np.array(com, dtype=float), R @ I @ R.T)


def dh_arm(masses_only=False):
    """A 3-joint DH arm: revolute, prismatic (limited), revolute; full inertia tensors."""
    rows = [
        {"a": 0.0, "alpha": -math.pi / 2, "d": 0.3},
        {"a": 0.4, "alpha": 0.0, "d": 0.0, "kind": "prismatic", "lower": -0.2, "upper": 0.3},
        {"a": 0.3, "alpha": 0.0, "d": 0.0},
    ]
    if masses_only:
        return cm.Robot.from_dh(rows, masses=[2.0, 1.5, 0.8], name="arm3")
    bodies = [
        _box("link1", 2.0, [0.0, 0.05, 0.0], [0.1, 0.3, 0.1], (0.3, 0, 0.2)),
        _box("link2", 1.5, [-0.2, 0.0, 0.01], [0.4, 0.08, 0.06], (0, 0, 0.1)),
        _box("link3", 0.8, [-0.15, 0.01, 0.0], [0.3, 0.05, 0.04], (0.2, 0, -0.3)),
    ]
    return cm.Robot.from_dh(rows, bodies=bodies, name="arm3")


def with_armature(robot, armature):
    joints = [dataclasses.replace(j, armature=a) for j, a in zip(robot.joints, armature, strict=False)]
    return cm.Robot(robot.name, joints, robot.bodies, robot.tool, robot.gravity, robot.base)


@pytest.fixture(scope="module")
def ur5():
    return cm.Robot.from_urdf(UR5)


@pytest.fixture(scope="module")
def pendulum():
    return cm.Robot.from_urdf(PENDULUM)


@pytest.fixture(scope="module")
def arm():
    return with_armature(dh_arm(), [0.05, 0.3, 0.02])


def _random_states(robot, rng, n):
    q = np.array([robot.random_configuration(rng) for _ in range(n)])
    return q, rng.normal(size=q.shape) * 2, rng.normal(size=q.shape) * 5


# =================================================================== the regressor
@pytest.mark.parametrize("which", ["ur5", "pendulum", "arm"])
def test_regressor_times_parameters_is_inverse_dynamics_less_armature(which, request):
    """``Y(q, qd, qdd) p = tau(q, qd, qdd; p) - armature qdd`` for the nominal AND for an
    arbitrary p (the inverse dynamics is linear in p; Y does not depend on it); to 1e-10 of
    the torque scale."""
    robot = request.getfixturevalue(which)
    rng = np.random.default_rng(1)
    arm_q = np.array([j.armature for j in robot.joints])
    q, qd, qdd = _random_states(robot, rng, 8)
    Y = stacked_regressor(robot, q, qd, qdd)
    for p in (robot.inertial_parameters(), rng.normal(size=robot.n_params)):
        tau = np.array([robot.inverse_dynamics(*s, p=p) for s in zip(q, qd, qdd, strict=False)])
        expected = tau - arm_q * qdd
        assert np.abs(Y @ p - expected.ravel()).max() <= 1e-10 * max(1.0, np.abs(tau).max())
    if which == "arm":  # the armature is really there, and armature_torque finds it
        assert np.abs(arm_q * qdd).max() > 0.1
        np.testing.assert_allclose(armature_torque(robot, q, qd, qdd), arm_q * qdd, rtol=0, atol=1e-12)


# ================================================================ base parameters
@pytest.mark.parametrize("which", ["ur5", "pendulum", "arm"])
def test_base_parameters_keep_the_rank_and_the_torques(which, request):
    """At fresh random states (not those the base came from): the stacked regressor has rank
    n_base, so do its lead columns Y_b, Y = Y_b K (every column a combination of the leads), and
    Y p = Y_b (K p) for a random p; to 1e-9 relative."""
    robot = request.getfixturevalue(which)
    base = base_parameters(robot)
    rng = np.random.default_rng(7)
    W = stacked_regressor(robot, *_random_states(robot, rng, 60))
    Wb = base.regressor(W)
    Wn = W / np.maximum(np.linalg.norm(W, axis=0), 1e-300)  # units do not matter
    rank = np.linalg.matrix_rank(Wn, tol=1e-8 * np.sqrt(W.shape[1]))
    assert rank == base.rank == np.linalg.matrix_rank(Wb)
    assert np.abs(W - Wb @ base.K).max() <= 1e-9 * np.abs(W).max()
    p = rng.normal(size=robot.n_params)
    assert np.abs(W @ p - Wb @ base.beta(p)).max() <= 1e-9 * np.abs(W @ p).max()
    expected = {"ur5": 36, "pendulum": 6}  # 6R with three parallel axes; a vertical planar 2R
    if which in expected:
        assert base.rank == expected[which]


def test_base_parameters_regroup_as_the_textbook_says():
    """A planar 2R arm (links a1 = 0.5, a2 = 0.4, gravity in the plane): the second link's mass
    appears only as a1 m2 in the first moment and a1^2 m2 in the inertia of link 1 (Khalil &
    Kleinfinger); one revolute about gravity sees only Izz; one vertical slider only m."""
    rows = [{"a": 0.5, "alpha": 0.0, "d": 0.0}, {"a": 0.4, "alpha": 0.0, "d": 0.0}]
    arm2 = cm.Robot.from_dh(rows, masses=[2.0, 1.0], gravity=(0.0, -9.81, 0.0))
    base = base_parameters(arm2)
    names = arm2.parameter_names
    by_lead = {names[j]: row for j, row in zip(base.independent, base.K, strict=False)}
    assert by_lead["mcx_link1"][names.index("m_link2")] == pytest.approx(0.5, abs=1e-12)
    assert by_lead["Izz_link1"][names.index("m_link2")] == pytest.approx(0.25, abs=1e-12)
    assert "Izz_link1 + 0.25 m_link2" in base.describe()

    body = _box("rotor", 3.0, [0.1, 0.05, 0.2], [0.2, 0.1, 0.3], (0.4, 0, 0.3))
    spin = cm.Robot("spin", [Joint("z", "revolute", -1, np.eye(4), [0.0, 0.0, 1.0])], [body])
    b = base_parameters(spin)
    assert b.rank == 1 and b.expressions() == ("Izz_rotor",)
    slider = cm.Robot("lift", [Joint("z", "prismatic", -1, np.eye(4), [0.0, 0.0, 1.0])], [body])
    b = base_parameters(slider)
    assert b.rank == 1 and b.expressions() == ("m_rotor",)
    # tau = m (qdd + g) for the slider: the base parameter is the mass, 3 kg
    assert b.beta(slider.inertial_parameters()) == pytest.approx([3.0], rel=1e-12)


# ============================================================ exciting trajectory
def test_fourier_trajectory_is_a_consistent_periodic_reference():
    """qd and qdd are the derivatives of q (central differences, 1e-6), the series is periodic,
    and the Signal made by simulate.signals.reference from its expression agrees (1e-12)."""
    from casadi_manip.simulate.signals import reference

    rng = np.random.default_rng(3)
    traj = FourierTrajectory(3.0, rng.normal(size=2), rng.normal(size=(2, 4)), rng.normal(size=(2, 4)))
    t = np.linspace(0.0, 3.0, 31)
    h = 1e-5
    q, qd, qdd = traj.evaluate(t)
    np.testing.assert_allclose((traj.evaluate(t + h)[0] - traj.evaluate(t - h)[0]) / (2 * h), qd, atol=1e-6)
    np.testing.assert_allclose((traj.evaluate(t + h)[1] - traj.evaluate(t - h)[1]) / (2 * h), qdd, atol=1e-5)
    np.testing.assert_allclose(q[-1], q[0], atol=1e-12)
    signal = reference("excitation", traj.expression)
    for k in (0, 7, 19):
        for mine, theirs, exact in zip(traj(t[k]), signal(t[k]), (q[k], qd[k], qdd[k]), strict=False):
            np.testing.assert_allclose(mine, exact, atol=1e-12)
            np.testing.assert_allclose(theirs, exact, atol=1e-12)


def test_exciting_trajectory_is_well_conditioned_and_within_the_limits():
    """On the 3-joint arm with torque limits that bind (3 N m, 8 N, 1.6 N m): the condition
    number drops far below the random start's, and on a fine grid (10x the samples) positions,
    speeds and torques stay within the limits (the optimizer keeps a 5% margin at its samples);
    limits that cannot hold the arm against gravity are refused."""
    robot = dh_arm()
    effort = np.array([3.0, 8.0, 1.6])
    ex = exciting_trajectory(robot, harmonics=4, period=5.0, torque_limits=effort)
    assert ex.condition_number < 0.05 * ex.initial_condition_number
    assert ex.condition_number < 10
    t = np.linspace(0.0, 5.0, 10 * ex.times.size + 1)
    q, qd, qdd = ex.trajectory.evaluate(t)
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.inf)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.inf)
    assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)
    assert np.ptp(q[:, 1]) > 0.1  # the prismatic joint moves
    assert np.all(np.abs(qd) <= np.array([2.0, 0.5, 2.0]))  # the documented default speed limits
    tau = np.array([robot.inverse_dynamics(*s) for s in zip(q, qd, qdd, strict=False)])
    assert np.all(np.abs(tau) <= effort)
    assert np.all(np.abs(tau).max(axis=0)[:2] > 0.9 * effort[:2])  # the torque limits are active
    # the condition number reported is the one of the samples' base regressor
    W = ex.base.regressor(stacked_regressor(robot, *ex.trajectory.evaluate(ex.times)))
    assert np.linalg.cond(W) == pytest.approx(ex.condition_number, rel=1e-9)
    with pytest.raises(ValueError, match="no exciting trajectory within the limits"):
        exciting_trajectory(robot, harmonics=4, period=5.0, torque_limits=[2.5, 6.0, 0.8])


# ===================================================================== estimation
@pytest.fixture(scope="module")
def arm_excitation():
    robot = dh_arm()
    return robot, exciting_trajectory(robot, harmonics=4, period=5.0)


def _true_parameters(robot, rng):
    """A physical parameter vector other than the nominal: masses, centres and inertias changed."""
    bodies = []
    for b in robot.bodies:
        bodies.append(
            Body(
                b.name,
                b.mass * rng.uniform(0.7, 1.4),
                b.com + rng.normal(0, 0.02, 3),
                b.inertia * rng.uniform(0.7, 1.4),
            )
        )
    return np.concatenate([b.parameters() for b in bodies])


def _samples(robot, ex, p, n=500, periods=1):
    t = np.arange(n) * periods * ex.trajectory.period / n
    q, qd, qdd = ex.trajectory.evaluate(t)
    tau = np.array([robot.inverse_dynamics(*s, p=p) for s in zip(q, qd, qdd, strict=False)])
    return q, qd, qdd, tau


def test_noise_free_data_recover_the_base_parameters(arm_excitation):
    """Exact samples of a robot whose parameters differ from the nominal: beta to 1e-8 (relative
    to max |beta|), and the torques reproduced."""
    robot, ex = arm_excitation
    p_true = _true_parameters(robot, np.random.default_rng(11))
    q, qd, qdd, tau = _samples(robot, ex, p_true)
    est = estimate(robot, q, qd, qdd, tau, ex.base)
    beta = ex.base.beta(p_true)
    assert np.abs(est.beta - beta).max() <= 1e-8 * np.abs(beta).max()
    assert np.abs(est.predict(robot, q, qd, qdd) - tau).max() <= 1e-8 * np.abs(tau).max()


def test_the_covariance_is_calibrated_chi_square_over_30_seeds(arm_excitation):
    """Torque noise of known sigma (different per joint, 10x apart): the per-joint sigma
    estimated from 500 samples is within 15% every time and within 3% on average over 30
    seeds (sampling spread 3% and 0.6%), and chi2 = (beta_hat - beta)^T Cov^-1 (beta_hat -
    beta) is chi-square with n_base degrees of freedom: its mean over the 30 seeds lies within
    4 standard errors (4 sqrt(2 n_base / 30)) of n_base."""
    robot, ex = arm_excitation
    p_true = robot.inertial_parameters()
    q, qd, qdd, tau = _samples(robot, ex, p_true)
    sigma = np.array([0.05, 0.2, 0.02])
    beta = ex.base.beta(p_true)
    r = ex.base.rank
    chi2, ratio = [], []
    for seed in range(30):
        noise = np.random.default_rng(100 + seed).normal(size=tau.shape) * sigma
        est = estimate(robot, q, qd, qdd, tau + noise, ex.base)
        ratio.append(est.sigma / sigma)
        chi2.append(est.chi2(beta))
    assert np.all(np.abs(np.array(ratio) - 1) < 0.15)
    assert np.all(np.abs(np.mean(ratio, axis=0) - 1) < 0.03)
    band = 4 * math.sqrt(2 * r / 30)
    assert abs(np.mean(chi2) - r) < band, (np.mean(chi2), r, band)


def test_too_little_excitation_names_the_directions(pendulum):
    """The double pendulum with its shoulder held at 0.4 rad, the elbow swinging: link 1 is
    never accelerated (beta3 = Ixx_link1 + 0.01 m_link2 unseen) and its gravity torque is
    constant (only one combination of beta1 and beta2 seen): rank 4 of 6, and the error says
    so and names the directions and the parameters."""
    rng = np.random.default_rng(0)
    t = np.linspace(0, 4, 400)
    q = np.column_stack([np.full_like(t, 0.4), np.sin(1.3 * t) + 0.3 * np.sin(3.1 * t)])
    qd = np.gradient(q, t, axis=0)
    qdd = np.gradient(qd, t, axis=0)
    tau = np.array([pendulum.inverse_dynamics(*s) for s in zip(q, qd, qdd, strict=False)]) + rng.normal(
        0, 1e-3, q.shape
    )
    with pytest.raises(ValueError, match="too little excitation") as err:
        estimate(pendulum, q, qd, qdd, tau)
    msg = str(err.value)
    assert "rank 4 of the 6" in msg and "+1 beta3 |" in msg
    # the gravity torque of link 1 at q1 = 0.4 sees one combination of its first moments: the
    # other leaves it unchanged, beta2 + tan(0.4) beta1 (tan 0.4 = 0.423)
    assert f"+1 beta2 +{math.tan(0.4):.3g} beta1" in msg
    for name in ("Ixx_link1", "mcy_link1", "mcz_link1"):
        assert name in msg


# ========================================================== physical consistency
def test_physically_consistent_estimate_is_physical_at_every_body():
    """Thin links (a near-singular pseudo-inertia, as real links are) and torque noise: the
    least-squares estimate made full is not physical, the log-Cholesky fit is at every body
    (pseudo-inertia eigenvalues > 0, principal moments obeying the triangle inequality), and it
    is no farther from the estimate than the true parameters are (the truth is a physical
    candidate: the fit is at most its chi-square plus the regularization's share, 1e-3 times
    a divergence of order 0.1 here), far inside the noise (a chi-square of 15 degrees of freedom)."""
    rows = [
        {"a": 0.0, "alpha": -math.pi / 2, "d": 0.3},
        {"a": 0.4, "alpha": 0.0, "d": 0.0},
        {"a": 0.3, "alpha": 0.0, "d": 0.0},
    ]
    bodies = [
        _box("link1", 2.0, [0.0, 0.0, 0.0], [0.05, 0.05, 0.3]),
        _box("link2", 1.5, [-0.2, 0.0, 0.0], [0.4, 0.01, 0.01]),
        _box("link3", 0.8, [-0.15, 0.0, 0.0], [0.3, 0.005, 0.005]),
    ]
    robot = cm.Robot.from_dh(rows, bodies=bodies, name="thin")
    ex = exciting_trajectory(robot, harmonics=4, period=5.0)
    p_true = robot.inertial_parameters()
    q, qd, qdd, tau = _samples(robot, ex, p_true, n=300)
    prior = p_true * 1.2
    rng = np.random.default_rng(5)
    est = estimate(robot, q, qd, qdd, tau + rng.normal(0, 0.05, tau.shape), ex.base)
    p_ls = ex.base.full_parameters(est.beta, prior)
    assert not is_physical(p_ls)
    phys = physically_consistent(robot, est, prior)
    assert phys.status == "Solve_Succeeded"
    assert np.all(pseudo_inertia_eigenvalues(phys.p)[:, 0] > 0) and is_physical(phys.p)
    assert all(b.is_physical() for b in robot.with_parameters(phys.p).bodies)
    chi2_true = est.chi2(ex.base.beta(p_true))
    assert phys.fit <= chi2_true + 1e-2
    assert phys.fit < 0.2 * ex.base.rank
    np.testing.assert_allclose(phys.beta, ex.base.K @ phys.p)


# ========================================================================= filter
@pytest.mark.parametrize("order", [2, 3, 4, 5])
def test_savitzky_golay_is_exact_for_polynomials(order):
    """A polynomial of degree <= order and its derivatives 0..2, exactly (1e-9 relative), on a
    window of 21 samples at dt = 0.01; the ends (window // 2 each) are dropped."""
    rng = np.random.default_rng(order)
    t = np.arange(200) * 0.01
    coef = rng.normal(size=order + 1)
    x = np.polyval(coef, t - 1.0)
    for deriv in range(3):
        y = savgol_filter(x, 21, order, deriv, 0.01)
        exact = np.polyval(np.polyder(coef, deriv), t - 1.0)[10:-10]
        assert y.shape == exact.shape
        assert np.abs(y - exact).max() <= 1e-9 * max(1.0, np.abs(exact).max())


def test_savitzky_golay_of_a_sinusoid_and_its_phase():
    """The default filter at 1 kHz (101 samples, order 4) on a 1 Hz sinusoid: value, first and
    second derivative within 1e-4 relative; symmetric weights (zero phase) for the smoothing and
    second derivative, antisymmetric for the first; cutoff about 16 Hz."""
    filt = SavitzkyGolay.default(1e-3)
    assert (filt.window, filt.order) == (101, 4)
    w = 2 * math.pi
    t = np.arange(3000) * 1e-3
    h = filt.half
    for deriv, exact in enumerate([np.sin(w * t), w * np.cos(w * t), -w * w * np.sin(w * t)]):
        err = np.abs(filt(np.sin(w * t), deriv) - exact[h:-h]).max()
        assert err <= 1e-4 * w**deriv
        c = savgol_coefficients(101, 4, deriv, 1e-3)
        np.testing.assert_allclose(c[::-1], c if deriv % 2 == 0 else -c, rtol=0, atol=1e-9 * np.abs(c).max())
    assert 14 < filt.cutoff < 19
    with pytest.raises(ValueError, match="odd"):
        savgol_coefficients(10, 2)


def test_savitzky_golay_weights_are_exact_where_scipys_are_not():
    """The weights reproduce x^k (k <= order) at the window's centre to 1e-12 on windows where
    ``scipy.signal.savgol_coeffs`` (a fit on the unscaled sample positions) is off by 4e-10
    (101 samples, order 4, smoothing) and entirely wrong (101 samples, order 10): the
    reason the filter computes its own weights (issue 18); and they agree with scipy's to
    1e-12 relative where scipy's fit is well conditioned (11 samples, order 4)."""
    signal = pytest.importorskip("scipy.signal")
    for window, order in [(101, 4), (101, 10), (1001, 4)]:
        m = window // 2
        s = np.arange(-m, m + 1) / m  # the sample positions over the half window
        for deriv in range(3):
            c = savgol_coefficients(window, order, deriv, 1.0) * m**deriv  # per unit of s
            for k in range(order + 1):
                exact = math.factorial(k) if k == deriv else 0.0
                assert abs(c @ s**k - exact) <= 1e-12 * math.factorial(k), (window, order, deriv, k)
    ours = savgol_coefficients(101, 10, 0, 1.0)
    assert np.abs(signal.savgol_coeffs(101, 10, use="dot") - ours).max() > 0.1 * np.abs(ours).max()
    for deriv in range(5):
        ours = savgol_coefficients(11, 4, deriv, 1e-3)
        theirs = signal.savgol_coeffs(11, 4, deriv, delta=1e-3, use="dot")
        np.testing.assert_allclose(theirs, ours, rtol=0, atol=1e-12 * np.abs(ours).max())


# ============================================================================ CLI
def _parser():
    from casadi_manip.cli.identify import add_parser

    parser = argparse.ArgumentParser(prog="casadi-manip")
    add_parser(parser.add_subparsers(dest="command", required=True))
    return parser


def _run(argv):
    from casadi_manip.cli.identify import run

    return run(_parser().parse_args(["identify", *argv]))


@pytest.fixture(scope="module")
def recording(tmp_path_factory, pendulum):
    """A simulated run: feedback linearization tracks the exciting trajectory of the double
    pendulum for two periods (500 Hz); torque noise 1e-3 N m, position noise 1e-6 rad."""
    from casadi_manip.control import make_controller
    from casadi_manip.simulate import simulate

    folder = tmp_path_factory.mktemp("identify")
    ex = exciting_trajectory(pendulum, harmonics=3, period=4.0)
    res = simulate(
        pendulum, make_controller("feedback_linearization", pendulum), ex.reference, t_final=8.0, dt=2e-3
    )
    rng = np.random.default_rng(2)
    res.tau = res.tau + rng.normal(0, 1e-3, res.tau.shape)
    res.q = res.q + rng.normal(0, 1e-6, res.q.shape)
    csv = folder / "run.csv"
    res.to_csv(csv)
    prior = pendulum.inertial_parameters() * 1.3
    toml = folder / "prior.toml"
    toml.write_text(
        tomli_w.dumps({"parameters": dict(zip(pendulum.parameter_names, prior.tolist(), strict=False))})
    )
    return folder, csv, toml, res


def test_cli_identifies_a_simulated_run(recording, pendulum, capsys):
    """Four files written; identified.toml reads back with parameters_from_toml; the base
    parameters of the written parameters are the truth's within 5 standard deviations (those
    of base_parameters.toml); the held-out RMS torque error is the noise (1e-3 N m) within
    20%; the URDF written has the same base parameters."""
    folder, csv, toml, _ = recording
    out = folder / "out"
    assert _run(["--robot", str(PENDULUM), "--params", str(toml), "--data", str(csv), "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "base_parameters.toml",
        "identified.toml",
        "identified.urdf",
        "report.md",
    ]
    p = pendulum.parameters_from_toml(out / "identified.toml")
    base = base_parameters(pendulum)
    beta_true = base.beta(pendulum.inertial_parameters())
    data = read_toml(out / "base_parameters.toml")
    std = np.array([data["base_parameters_std"][n] for n in base.names])
    assert np.all(np.abs(base.beta(p) - beta_true) <= 5 * std + 1e-9 * np.abs(beta_true).max())
    assert is_physical(p)
    urdf_robot = cm.Robot.from_urdf(out / "identified.urdf")
    np.testing.assert_allclose(
        base.beta(urdf_robot.inertial_parameters()), base.beta(p), rtol=1e-9, atol=1e-12
    )
    report = (out / "report.md").read_text()
    for needle in (
        "Savitzky-Golay, window 51 samples",
        "polynomial order 4",
        "beta3 = Ixx_link1 + 0.01 m_link2",
        "rel. std",
        "condition number of the covariance",
        "Held-out",
        "physically consistent",
    ):
        assert needle in report
    rms = [
        float(line.split("|")[2])
        for line in report.splitlines()
        if line.startswith("| joint") and line.count("|") == 5 and "least squares" not in line
    ]
    assert len(rms) == 2 and all(0.8e-3 < v < 1.2e-3 for v in rms)
    assert "wrote identified.toml" in capsys.readouterr().out


def _table(csv):
    lines = Path(csv).read_text().splitlines()
    return lines[0].split(","), np.loadtxt(csv, delimiter=",", skiprows=1)


def _write(path, names, table):
    np.savetxt(path, table, delimiter=",", header=",".join(names), comments="", fmt="%.17g")
    return path


def _bad_missing(names, table):
    k = names.index("tau_joint2")
    return names[:k] + names[k + 1 :], np.delete(table, k, axis=1)


def _bad_nan(names, table):
    table = table.copy()
    table[17, names.index("q_joint1")] = np.nan
    return names, table


def _bad_time(names, table):
    table = table.copy()
    table[[40, 41]] = table[[41, 40]]
    return names, table


def _bad_short(names, table):
    return names, table[:55]


def _bad_joints(names, table):
    extra = ["q_joint3", "tau_joint3"]
    copies = table[:, [names.index("q_joint1"), names.index("tau_joint1")]]
    return names + extra, np.column_stack([table, copies])


def _bad_still(names, table):
    table = table.copy()
    for prefix in ("q_", "qd_"):
        for j in ("joint1", "joint2"):
            table[:, names.index(prefix + j)] = 0.3 if prefix == "q_" else 0.0
    return names, table


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (_bad_missing, r"lacks the column\(s\) \['tau_joint2'\]"),
        (_bad_nan, r"column q_joint1, data row 18, is nan"),
        (_bad_time, r"time must increase strictly"),
        (_bad_short, r"too few samples"),
        (_bad_joints, r"wrong joint count: .* 3 joints"),
        (_bad_still, r"too little excitation: .* rank 2 of the 6"),
    ],
)
def test_cli_bad_recordings_write_nothing(recording, tmp_path, mutate, message):
    _, csv, _, _ = recording
    bad = _write(tmp_path / "bad.csv", *mutate(*_table(csv)))
    out = tmp_path / "out"
    with pytest.raises(ValueError, match=message):
        _run(["--robot", str(PENDULUM), "--data", str(bad), "--out", str(out)])
    assert not out.exists() or not any(out.iterdir())
    assert not any(p.name.startswith(".out-") for p in tmp_path.iterdir())


def test_cli_bad_paths_and_options(recording, tmp_path):
    _, csv, _, _ = recording
    blocker = tmp_path / "file"
    blocker.write_text("")
    cases = [
        (["--data", str(csv), "--out", str(tmp_path / "o")], "needs --robot"),
        (
            ["--robot", str(PENDULUM), "--data", str(tmp_path / "none.csv"), "--out", str(tmp_path / "o")],
            "cannot read the recording",
        ),
        (
            ["--robot", str(tmp_path / "none.urdf"), "--data", str(csv), "--out", str(tmp_path / "o")],
            "does not exist",
        ),
        (["--robot", str(PENDULUM), "--data", str(csv), "--out", str(blocker)], "not a folder"),
        (["--robot", str(PENDULUM), "--data", str(csv), "--out", str(blocker / "sub")], "cannot write"),
        (
            ["--robot", str(PENDULUM), "--data", str(csv), "--out", str(tmp_path / "o"), "--window", "50"],
            "odd",
        ),
        (
            ["--robot", str(PENDULUM), "--data", str(csv), "--out", str(tmp_path / "o"), "--holdout", "1.5"],
            "holdout",
        ),
    ]
    for argv, message in cases:
        with pytest.raises(ValueError, match=message):
            _run(argv)
    assert not (tmp_path / "o").exists()
