"""Real logs (issue 20): jittered timestamps, gaps, recordings of a subset of the joints and
recordings that look wrong (casadi_manip.analysis.identification.recording).

The recordings are made by the project's simulator: feedback linearization tracks an
exciting trajectory of the double pendulum, simulated at 0.1 ms; the jittered recording picks
from it the samples at steps drawn uniformly from 0.7 to 8.8 ms (7 to 88 simulation steps,
seeded), the uniform one every 4.8 ms (the jittered steps' median), so both are exact
samples of one run, at their own times.
"""

import math
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.analysis.excitation import exciting_trajectory
from casadi_manip.analysis.identification import (
    RecordingWarning,
    SavitzkyGolay,
    base_parameters,
    check_locked,
    check_positions,
    check_recording,
    check_torques,
    estimate,
    identify,
    match_joints,
    uniform_segments,
)
from casadi_manip.model.tree import Body, Joint

PENDULUM = Path(__file__).resolve().parents[1] / "data" / "robots" / "double_pendulum.urdf"
TORQUE_NOISE, POSITION_NOISE = 1e-3, 1e-6


@pytest.fixture(scope="module")
def pendulum():
    return cm.Robot.from_urdf(PENDULUM)


@pytest.fixture(scope="module")
def run(pendulum):
    """The simulated run (8 s, two periods, at 0.1 ms) and the true base parameters."""
    from casadi_manip.control import make_controller
    from casadi_manip.simulate import simulate

    ex = exciting_trajectory(pendulum, harmonics=3, period=4.0)
    res = simulate(
        pendulum, make_controller("feedback_linearization", pendulum), ex.reference, t_final=8.0, dt=1e-4
    )
    base = base_parameters(pendulum)
    return res, ex, base, base.beta(pendulum.inertial_parameters())


def _jittered_indices(n, seed=0):
    """Indices into the 0.1 ms run at steps of 7 to 88 samples (0.7 to 8.8 ms), uniform, seeded."""
    k = np.concatenate([[0], np.cumsum(np.random.default_rng(seed).integers(7, 89, size=n // 7))])
    return k[k < n]


def _noisy(res, idx, seed):
    rng = np.random.default_rng(seed)
    q, tau = res.q[idx], res.tau[idx]
    return (
        res.t[idx],
        q + rng.normal(0, POSITION_NOISE, q.shape),
        tau + rng.normal(0, TORQUE_NOISE, tau.shape),
    )


# ====================================================================== jitter
def test_a_jittered_recording_identifies_as_well_as_a_uniform_one(pendulum, run):
    """The jittered recording (1651 samples, steps 0.7 to 8.8 ms) and the uniform one (1667
    samples at 4.8 ms) of the same run, with the same noise: each base parameter within 4
    standard deviations of the truth (the tolerance of both), the torque noise estimated within
    5% of its 1e-3 N m (linear interpolation of the torques would average neighbouring
    samples and estimate it 20% low), and without noise the estimate within 1e-5 of the
    truth (relative to the largest; both reach 7e-7).  The jitter is reported."""
    res, _, base, beta = run
    cases = {"uniform": np.arange(0, res.t.size, 48), "jittered": _jittered_indices(res.t.size)}
    for label, idx in cases.items():
        out = identify(pendulum, *_noisy(res, idx, seed=5), base=base)
        z = (out.estimate.beta - beta) / out.estimate.std
        assert np.all(np.abs(z) <= 4), (label, z)
        assert np.all(np.abs(out.estimate.sigma / TORQUE_NOISE - 1) < 0.05), (label, out.estimate.sigma)
        exact = identify(pendulum, res.t[idx], res.q[idx], res.tau[idx], base=base, holdout=0.0)
        assert np.abs(exact.estimate.beta - beta).max() <= 1e-5 * np.abs(beta).max(), label
        assert out.recording.resampled == (label == "jittered")
        assert len(out.recording.segments) == 1 and not out.recording.gaps
    jitter = out.recording.jitter
    assert (jitter.min_step, jitter.max_step) == (
        pytest.approx(7e-4, rel=1e-9),
        pytest.approx(8.8e-3, rel=1e-9),
    )
    assert out.recording.dt == pytest.approx(jitter.median_step, rel=1e-12)
    assert 0.4 < jitter.spread < 0.6  # a uniform law on [0.7, 8.8] ms: std 2.34 ms, median 4.75 ms
    text = "\n".join(out.recording.describe())
    assert "steps min 0.7 ms, median 4.8 ms, max 8.8 ms" in text and "resampled to a uniform grid" in text


def test_the_resampling_error_on_a_sine_is_below_the_spline_bound():
    """sin(2 pi t) at steps drawn uniformly from 0.7 to 8.8 ms (2000 of them, seeded),
    resampled on the median step (4.7 ms): the cubic spline errs by at most 5/384 h^4 w^4
    (1.2e-7 at the largest step h = 8.8 ms; 3.6e-8 measured), a thousandth of what a linear
    interpolation errs (h^2 w^2 / 8: 3.7e-4 measured); and q, qd, qdd filtered on the grid and
    brought back to the recorded times are as accurate as the same filter on a uniform
    recording (1e-7, 5e-5 w, 5e-5 w^2; the filter's own error is 4e-8, 2.6e-5, 1.6e-5), also
    from measured rates."""
    rng = np.random.default_rng(0)
    w = 2 * math.pi
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.7e-3, 8.8e-3, 2000))])
    q = np.sin(w * t)[:, None]
    rec = uniform_segments(t, q, q)
    (seg,) = rec.segments
    h = np.diff(t).max()
    err = np.abs(seg.q_grid[:, 0] - np.sin(w * seg.grid)).max()
    linear = np.abs(np.interp(seg.grid, t, q[:, 0]) - np.sin(w * seg.grid)).max()
    assert err <= 5 / 384 * h**4 * w**4
    assert err <= 1e-3 * linear
    filt = SavitzkyGolay.default(rec.dt)
    tk, qf, qdf, qddf, tauk = seg.kinematics(filt)
    np.testing.assert_array_equal(tauk[:, 0], np.sin(w * tk))  # the "torques" are the recorded samples
    assert tk.size == t.size - 25  # the recorded samples within 11 grid steps of an end are dropped
    assert np.abs(qf[:, 0] - np.sin(w * tk)).max() <= 1e-7
    assert np.abs(qdf[:, 0] - w * np.cos(w * tk)).max() <= 5e-5 * w
    assert np.abs(qddf[:, 0] + w * w * np.sin(w * tk)).max() <= 5e-5 * w * w
    # measured rates: resampled like the positions, smoothed, and differentiated once for qdd
    qd = w * np.cos(w * t)[:, None]
    tk, _, qdf, qddf, _ = uniform_segments(t, q, q, qd).segments[0].kinematics(filt)
    assert np.abs(qdf[:, 0] - w * np.cos(w * tk)).max() <= 1e-6 * w
    assert np.abs(qddf[:, 0] + w * w * np.sin(w * tk)).max() <= 5e-5 * w * w


# ======================================================================== gaps
def _two_runs(ex, pendulum, gap=0.5, seed=1):
    """Two runs in one file: 3.5 s of the exciting trajectory at 5 ms, a pause of ``gap``,
    then 3.5 s of it from another phase (1.3 s on), so that the positions jump across the gap."""
    ta = np.arange(700) * 5e-3
    tb = ta[-1] + gap + ta
    parts = []
    for times, phase in ((ta, 0.0), (ta, 1.3)):
        q, qd, qdd = ex.trajectory.evaluate(times + phase)
        parts.append((q, np.array([pendulum.inverse_dynamics(*s) for s in zip(q, qd, qdd, strict=True)])))
    rng = np.random.default_rng(seed)
    q = np.concatenate([parts[0][0], parts[1][0]]) + rng.normal(0, POSITION_NOISE, (1400, 2))
    tau = np.concatenate([parts[0][1], parts[1][1]]) + rng.normal(0, TORQUE_NOISE, (1400, 2))
    return np.concatenate([ta, tb]), q, tau


def test_a_gap_splits_the_recording_and_is_not_interpolated(pendulum, run):
    """A 0.5 s pause between two runs (the positions jump across it): two segments of 700
    samples, each filtered on its own (the 10 samples at each end of each dropped: 1360 used);
    the estimate equals (1e-12) least squares on the two parts filtered separately and
    stacked, and is within 4 standard deviations of the truth.  Interpolating across the gap
    (max_gap = 1 s) makes one segment whose derivatives near the jump are wrong: the torque
    residuals are then 3 times the noise and some base parameter 5 standard deviations off."""
    _, ex, base, beta = run
    t, q, tau = _two_runs(ex, pendulum)
    out = identify(pendulum, t, q, tau, base=base, holdout=0.0)
    rec = out.recording
    assert [s.n_samples for s in rec.segments] == [700, 700] and not rec.resampled
    assert rec.gaps == ((t[699], t[700]),)
    filt = out.filter
    h = filt.half
    assert out.n_fit == 1400 - 4 * h
    parts = [(q[:700], tau[:700]), (q[700:], tau[700:])]
    stacked = [np.concatenate([filt(x, d) for x, _ in parts]) for d in range(3)]
    est = estimate(pendulum, *stacked, np.concatenate([y[h:-h] for _, y in parts]), base)
    assert np.abs(est.beta - out.estimate.beta).max() <= 1e-12 * np.abs(beta).max()
    assert np.all(np.abs(out.estimate.beta - beta) <= 4 * out.estimate.std)
    assert "2 (3.495 s, 3.495 s); 1 gap(s)" in "\n".join(rec.describe())

    across = identify(pendulum, t, q, tau, base=base, holdout=0.0, max_gap=1.0)
    assert len(across.recording.segments) == 1 and across.n_fit > out.n_fit
    assert np.all(across.estimate.sigma > 3 * TORQUE_NOISE)
    assert np.abs((across.estimate.beta - beta) / across.estimate.std).max() > 5


def test_a_segment_too_short_for_the_filter_is_dropped_with_a_warning(pendulum, run):
    """A third stretch of 12 samples after another gap: dropped with a RecordingWarning that
    says how many samples it had and the window it is shorter than; the fit is that of the two
    long segments."""
    _, ex, base, _ = run
    t, q, tau = _two_runs(ex, pendulum)
    t3 = t[-1] + 0.3 + np.arange(12) * 5e-3
    long = identify(pendulum, t, q, tau, base=base, holdout=0.0)
    with pytest.warns(
        RecordingWarning,
        match=r"1 segment\(s\) of the recording dropped: shorter than the filter window \(21 samples"
        r".*\(12 samples at t = ",
    ):
        out = identify(
            pendulum,
            np.concatenate([t, t3]),
            np.concatenate([q, q[:12]]),
            np.concatenate([tau, tau[:12]]),
            base=base,
            holdout=0.0,
        )
    assert [s.n_samples for s in out.recording.dropped] == [12]
    np.testing.assert_array_equal(out.estimate.beta, long.estimate.beta)
    assert "dropped: 1 segment(s)" in "\n".join(out.recording.describe())
    with pytest.raises(ValueError, match=r"longer than every segment of the recording \(the longest has 12"):
        identify(
            pendulum,
            np.concatenate([t3, t3 + 1.0]),
            np.concatenate([q[:12]] * 2),
            np.concatenate([tau[:12]] * 2),
        )


# ===================================================================== refusals
@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            lambda t: np.concatenate([t[:41], [t[39]], t[42:]]),
            r"t\[41\] = .* follows t\[40\] .*data row 42 goes back in time",
        ),
        (
            lambda t: np.concatenate([t[:41], [t[40]], t[42:]]),
            r"t\[41\] = .* follows t\[40\] .*data row 42 repeats the time of row 41",
        ),
    ],
    ids=["backwards", "repeated"],
)
def test_time_that_goes_back_or_repeats_is_refused_naming_the_row(change, message):
    t = np.arange(100) * 1e-3
    q = np.sin(t)[:, None]
    with pytest.raises(ValueError, match="time must increase strictly: " + message):
        uniform_segments(change(t), q, q)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"dt": 0.0}, "dt must be positive"),
        ({"dt": math.nan}, "dt must be positive"),
        ({"max_gap": -1.0}, "max_gap must be positive"),
        ({"max_gap": 5e-4}, r"max_gap \(0.0005 s\) must be at least the grid step dt \(0.00108"),
        ({"dt": 1e-13}, r"dt=1e-13 s \(a grid of .* would need about"),
    ],
)
def test_bad_grid_options_are_refused_before_any_work(options, message):
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 100))
    q = np.sin(t)[:, None]
    with pytest.raises(ValueError, match=message):
        uniform_segments(t, q, q, **options)


def test_a_uniform_recording_is_used_as_it_is():
    """Steps equal to 1e-6: no grid (the samples are the filter's), the step their mean; a
    dt that is not that step resamples."""
    t = 0.3 + np.arange(500) * 2e-3
    q = np.sin(t)[:, None]
    rec = uniform_segments(t, q, q)
    assert not rec.resampled and rec.segments[0].grid is None and rec.dt == pytest.approx(2e-3, rel=1e-12)
    assert rec.segments[0].q_grid is rec.segments[0].q
    assert uniform_segments(t, q, q, dt=2e-3).resampled is False
    assert uniform_segments(t, q, q, dt=1e-3).resampled is True


def test_joints_of_the_robot_the_recording_lacks_must_be_locked():
    """A recording of joint1 and joint2 of a 3-joint robot: refused, naming joint3 and
    suggesting --lock; accepted when joint3 is locked (the robot then has joints 1 and 2);
    columns of a joint neither the robot's nor locked are refused."""
    with pytest.raises(
        ValueError, match=r"no positions of the robot's joint\(s\) \['joint3'\] .*--lock joint3=VALUE"
    ):
        match_joints(["joint1", "joint2"], ["joint1", "joint2", "joint3"])
    assert match_joints(["joint1", "joint2"], ["joint1", "joint2"], {"joint3": 0.2}) == ()
    assert match_joints(["joint1", "joint2", "joint3"], ["joint1", "joint2"], {"joint3": 0.2}) == ("joint3",)
    with pytest.raises(ValueError, match=r"wrong joint count: .* 3 joints .*\['other'\] are not the robot's"):
        match_joints(["joint1", "joint2", "other"], ["joint1", "joint2"])


def test_columns_of_a_locked_joint_must_hold_its_value():
    """The positions of a locked joint are accepted when they hold the locked value (within
    1e-3), refused when the joint moved."""
    check_locked("joint3", np.full(50, 0.2) + 1e-4, 0.2)
    with pytest.raises(ValueError, match=r"joint 'joint3', locked at 0.2, but they range from 0.2 to 0.7"):
        check_locked("joint3", np.linspace(0.2, 0.7, 50), 0.2)


# ===================================================================== warnings
def _quiet(call):
    """``call()`` with RecordingWarning an error: a good recording warns of nothing."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", RecordingWarning)
        return call()


def limited_arm():
    """A planar 2R arm in the vertical plane with limits [-2, 2] rad."""
    T = np.eye(4)
    T[0, 3] = 0.4
    joints = [
        Joint("shoulder", "revolute", -1, np.eye(4), [0.0, 1.0, 0.0], lower=-2.0, upper=2.0),
        Joint("elbow", "revolute", 0, T, [0.0, 1.0, 0.0], lower=-2.0, upper=2.0),
    ]
    bodies = [Body(f"link{i}", 1.0, np.array([0.2, 0.0, 0.0]), np.diag([0.01, 0.02, 0.015])) for i in (1, 2)]
    return cm.Robot("arm", joints, bodies)


def test_angles_that_look_like_degrees_are_warned_about(pendulum, run):
    """The pendulum (no limits) recorded in degrees: its positions span 2.7 turns, less than one
    read as degrees; an arm with limits [-2, 2] rad whose positions reach 69 (beyond them, and
    within them read as degrees).  The same in radians: no warning."""
    res = run[0]
    q = res.q[::40]
    _quiet(lambda: check_positions(pendulum, q))
    with pytest.warns(RecordingWarning, match=r"the positions look like degrees .*turns") as caught:
        check_positions(pendulum, np.degrees(q))
    assert [str(w.message).split(":")[0] for w in caught] == ["joint 'joint1'", "joint 'joint2'"]
    arm = limited_arm()
    q = np.column_stack([np.linspace(-1.2, 1.2, 100), np.linspace(0.5, 1.9, 100)])
    _quiet(lambda: check_positions(arm, q))
    with pytest.warns(RecordingWarning) as caught:
        check_positions(arm, np.degrees(q))
    assert [str(w.message).split(":")[0] for w in caught] == ["joint 'shoulder'", "joint 'elbow'"]
    assert "leave its limits [-2, 2] rad, and would lie within them read as degrees" in str(caught[0].message)


def test_a_joint_that_never_moves_is_warned_about(pendulum, run):
    """The pendulum's elbow held at 0.3 rad (positions within 1e-4): a warning that names it,
    says the parameters only its motion reveals are not identifiable and suggests locking it at
    its value; check_recording (and so identify) warns likewise."""
    res = run[0]
    q = res.q[::40].copy()
    q[:, 1] = 0.3 + 1e-4 * np.sin(np.arange(q.shape[0]))
    message = r"joint\(s\) 'joint2' \(0.0002\) never move.*not identifiable; lock them at"
    with pytest.warns(RecordingWarning, match=message + r" their values \(--lock joint2=0.3"):
        check_positions(pendulum, q)
    with pytest.warns(RecordingWarning, match=message):
        check_recording(pendulum, res.t[::40], q, res.tau[::40])
    _quiet(lambda: check_positions(pendulum, res.q[::40]))


def test_torque_columns_that_look_swapped_or_negated_are_warned_about(pendulum, run):
    """Measured torques against the prior's prediction: as recorded no warning; the two
    columns swapped, a warning for each (the shoulder's column correlates 0.99 and more with the
    elbow's prediction, 0.4 something with its own); one negated, a warning for it.  identify warns
    too, and lists the warnings in its result."""
    res, _, base, _ = run
    idx = np.arange(0, res.t.size, 40)
    q, qd, qdd, tau = res.q[idx], res.qd[idx], res.qdd[idx], res.tau[idx]
    p = pendulum.inertial_parameters() * 1.3
    assert _quiet(lambda: check_torques(pendulum, q, qd, qdd, tau, p)) == ()
    with pytest.warns(RecordingWarning, match="swapped") as caught:
        found = check_torques(pendulum, q, qd, qdd, tau[:, ::-1], p)
    assert len(found) == len(caught) == 2
    other, own = re.search(
        r"joint 'joint1' .* joint 'joint2' \((\S+)\) .* its own \((\S+)\)", found[0]
    ).groups()
    assert float(other) > 0.99 and float(own) < 0.5
    flipped = tau * [1.0, -1.0]
    with pytest.warns(RecordingWarning, match=r"joint 'joint2' correlates negatively .* sign flipped"):
        check_torques(pendulum, q, qd, qdd, flipped, p)
    # The swapped columns are the dynamics of no robot: with the default pull to the prior (1e-3)
    # IPOPT's physically consistent fit of them may or may not converge in 500 iterations (it
    # turns on rounding-level changes of the model); pulled hard to the prior it does.  The
    # point here is the warnings.
    with pytest.warns(RecordingWarning, match="swapped"):
        out = identify(pendulum, res.t[idx], q, tau[:, ::-1], base=base, regularization=100.0)
    assert sum("swapped" in w for w in out.warnings) == 2
