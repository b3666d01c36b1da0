"""Metrics, figures and report.md of casadi_manip.report on synthetic runs with closed-form metrics."""

import math

import matplotlib.pyplot as plt
import numpy as np
import pytest

from casadi_manip.report import (
    METRIC_NAMES,
    compare,
    compute_metrics,
    force_estimate,
    improvement,
    is_reproduced,
    joint_comparison,
    kinematic_check,
    plot_signals,
    tool_comparison,
    torque_comparison,
    workspace_path,
    write_report,
)
from casadi_manip.simulate.result import SimulationResult

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
AMPLITUDES = np.array([0.01, 0.02, 0.03, 0.04])  # rad, per joint
TOOL_AMPLITUDE = 0.003  # m
TORQUE_PEAKS = np.array([1.0, 2.0, 3.0, 4.0])  # N m


def _shape(t):
    """``s(t) = g(t) sin(10 pi t)``, ``g = 3`` for ``t < 0.2`` else 1: continuous, period 0.2 s."""
    return np.where(t < 0.2, 3.0, 1.0) * np.sin(10 * np.pi * t)


def synthetic_result(n=10001, controller="synthetic", error_scale=1.0):
    """A run on [0, 1] s with ``q - q_ref = error_scale * AMPLITUDES * s(t)``.

    The tool error is ``TOOL_AMPLITUDE * |sin(10 pi t)|`` along x, the torques
    ``-TORQUE_PEAKS * cos(2 pi t)``; the wrench steps to 2 on [0.6, 0.8) and the
    estimate decays from 2.25 towards it.
    """
    t = np.linspace(0.0, 1.0, n)
    q_ref = np.column_stack([0.1 * j + 0.5 * (1 - np.cos(2 * np.pi * t)) for j in range(4)])
    err = error_scale * np.outer(_shape(t), AMPLITUDES)
    p_ref = np.column_stack([0.3 + 0.1 * t, 0.05 * np.sin(2 * np.pi * t), 0.5 + 0.02 * t])
    p = p_ref + np.column_stack([TOOL_AMPLITUDE * np.sin(10 * np.pi * t), 0 * t, 0 * t])
    wrench = np.outer(((t >= 0.6) & (t < 0.8)) * 2.0, np.ones(6))
    F_hat = wrench + 2.25 * np.exp(-5 * t)[:, None]
    zeros = np.zeros((n, 4))
    return SimulationResult(t=t, q=q_ref + err, qd=zeros, qdd=zeros, tau=-np.outer(np.cos(2 * np.pi * t), TORQUE_PEAKS),
                            F_hat=F_hat, wrench=wrench, q_ref=q_ref, qd_ref=zeros, qdd_ref=zeros,
                            tool_position=p, tool_position_ref=p_ref, controller=controller, model="test")


def assert_png(path):
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    assert len(data) > 5000


# ---------------------------------------------------------------- metrics


def test_metrics_match_closed_forms():
    m = compute_metrics(synthetic_result())
    a = np.linalg.norm(AMPLITUDES)
    # ||e|| = a |s(t)|: mean of s^2 is (9 * 0.2 + 0.8) / 2 = 1.3 over [0, 1], 1/2 over [0.2, 1].
    assert m["joint_rms"] == pytest.approx(a * math.sqrt(1.3), abs=1e-6)
    assert m["joint_rms_after_0.2s"] == pytest.approx(a * math.sqrt(0.5), abs=1e-6)
    np.testing.assert_allclose(m["joint_rms_per_joint"], AMPLITUDES * math.sqrt(1.3), atol=1e-6)
    # integral of |sin(10 pi t)| over one period 0.2 s is 0.4 / pi.
    assert m["joint_iae"] == pytest.approx(a * (3 * 0.4 / math.pi + 4 * 0.4 / math.pi), abs=1e-6)
    assert m["joint_max"] == pytest.approx(3 * a, abs=1e-6)
    assert m["ee_rms_mm"] == pytest.approx(1000 * TOOL_AMPLITUDE / math.sqrt(2), abs=1e-6)
    assert m["ee_max_mm"] == pytest.approx(1000 * TOOL_AMPLITUDE, abs=1e-6)
    np.testing.assert_allclose(m["torque_peak"], TORQUE_PEAKS, atol=1e-12)


def test_metrics_keys_and_plain_floats():
    m = compute_metrics(synthetic_result(n=201))
    assert set(m) == {*METRIC_NAMES, "joint_rms_per_joint", "torque_peak"}
    assert all(type(m[k]) is float for k in METRIC_NAMES)
    assert all(type(v) is float for v in m["joint_rms_per_joint"] + m["torque_peak"])
    assert len(m["joint_rms_per_joint"]) == 4 and len(m["torque_peak"]) == 4


def test_transient_window_moves():
    r = synthetic_result()
    a = np.linalg.norm(AMPLITUDES)
    # from t = 0 the window holds the whole run.
    assert compute_metrics(r, transient=0.0)["joint_rms_after_0.2s"] == pytest.approx(a * math.sqrt(1.3), abs=1e-6)


def test_metrics_reject_short_or_non_finite_runs():
    r = synthetic_result(n=101)
    with pytest.raises(ValueError, match="2 samples"):
        compute_metrics(SimulationResult(**{**vars(r), **{k: getattr(r, k)[:1] for k in
                                                          ("t", "q", "q_ref", "tau", "tool_position",
                                                           "tool_position_ref")}}))
    bad = synthetic_result(n=101)
    bad.q[10, 2] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        compute_metrics(bad)
    bad = synthetic_result(n=101)
    bad.tool_position[3, 0] = np.inf
    with pytest.raises(ValueError, match="non-finite"):
        compute_metrics(bad)
    with pytest.raises(ValueError, match="transient"):
        compute_metrics(r, transient=1.5)


def test_improvement_by_hand():
    assert improvement(2.0, 0.5) == pytest.approx({"reduction": 0.75, "ratio": 3.0})
    assert improvement(1.0, 1.0) == {"reduction": 0.0, "ratio": 0.0}
    worse = improvement(1.0, 4.0)
    assert worse["reduction"] == pytest.approx(-3.0) and worse["ratio"] == pytest.approx(-0.75)


@pytest.mark.parametrize(("a", "b"), [(0.0, 1.0), (1.0, 0.0), (-1.0, 1.0), (1.0, -2.0),
                                      (float("nan"), 1.0), (1.0, float("inf")), ("x", 1.0)])
def test_improvement_rejects_non_positive(a, b):
    with pytest.raises(ValueError, match="must be positive and finite"):
        improvement(a, b)


def test_compare_uses_every_metric_name():
    base = compute_metrics(synthetic_result(error_scale=2.0))
    better = compute_metrics(synthetic_result(error_scale=1.0))
    c = compare(base, better)
    assert set(c) == set(METRIC_NAMES)
    for name in ("joint_rms", "joint_iae", "joint_max", "joint_rms_after_0.2s"):
        assert c[name]["reduction"] == pytest.approx(0.5, abs=1e-9)
        assert c[name]["ratio"] == pytest.approx(1.0, abs=1e-9)
    assert c["ee_rms_mm"] == pytest.approx({"reduction": 0.0, "ratio": 0.0})
    with pytest.raises(ValueError, match="joint_max"):
        compare({k: v for k, v in base.items() if k != "joint_max"}, better)


# ---------------------------------------------------------------- figures


@pytest.fixture(scope="module")
def results():
    return {"feedforward": synthetic_result(n=501, controller="ff", error_scale=3.0),
            "feedback linearization": synthetic_result(n=501, controller="fl")}


@pytest.mark.parametrize("figure", [joint_comparison, tool_comparison, torque_comparison, workspace_path])
def test_comparison_figures_write_png(tmp_path, results, figure):
    out = figure(tmp_path / f"{figure.__name__}.png", results, "test figure")
    assert out == tmp_path / f"{figure.__name__}.png"
    assert_png(out)
    assert plt.get_fignums() == []


def test_force_estimate_writes_png(tmp_path, results):
    assert_png(force_estimate(tmp_path / "fig16.png", results["feedforward"], "Fig. 16"))


def test_kinematic_check_writes_three_pngs(tmp_path):
    t = np.linspace(0, 1, 301)
    wave = np.sin(np.outer(t, np.arange(1, 8)))
    paths = tuple(tmp_path / f"fig0{i}.png" for i in (2, 3, 4))
    out = kinematic_check(paths, t, wave[:, :3], wave[:, :6], wave, 1.01 * wave, 0.99 * wave[:, :3])
    assert out == paths
    for p in out:
        assert_png(p)


def test_plot_signals_rejects_mismatched_lines(tmp_path):
    t = np.linspace(0, 1, 50)
    with pytest.raises(ValueError, match="shape"):
        plot_signals(tmp_path / "x.png", t, {"a": np.zeros((50, 4)), "b": np.zeros((50, 3))}, "rad", "x")
    with pytest.raises(ValueError, match="names"):
        plot_signals(tmp_path / "x.png", t, {"a": np.zeros((50, 4))}, "rad", "x", names=["a", "b"])
    with pytest.raises(ValueError, match="at least one"):
        joint_comparison(tmp_path / "x.png", {}, "x")
    assert not (tmp_path / "x.png").exists()


def test_many_figures_leave_no_open_figure(tmp_path, results):
    t = results["feedforward"].t
    for i in range(12):
        plot_signals(tmp_path / "many.png", t, {"desired": results["feedforward"].q_ref,
                                                "actual": results["feedforward"].q}, "rad", f"run {i}")
    for i in range(3):
        workspace_path(tmp_path / "many3d.png", results, f"run {i}")
    assert plt.get_fignums() == []
    assert_png(tmp_path / "many.png")


# ---------------------------------------------------------------- report.md


def _claim(text, scenario, paper_value, reduction, ratio):
    return {"claim": text, "scenario": scenario, "baseline": "A", "controller": "B", "paper_value": paper_value,
            "ours": {"joint_rms": {"reduction": reduction, "ratio": ratio}}}


def test_is_reproduced_tolerance_edges():
    assert is_reproduced(2.0, 0.1, 2.49)
    assert not is_reproduced(2.0, 0.1, 2.51)
    assert is_reproduced(0.08, 0.061, 5.0)  # the reduction alone is within 25 %
    assert not is_reproduced(0.085, 0.06, 0.11)
    assert not is_reproduced(0.07, float("nan"), float("inf"))


def _report_text(tmp_path, claims, sweep):
    base = compute_metrics(synthetic_result(n=201, error_scale=2.0))
    better = compute_metrics(synthetic_result(n=201))
    metrics = {"scenarios": {"eq60_no_force": {"feedforward": base, "feedback linearization": better},
                             "eq64_adaptive": {"impedance": base, "adaptive": better}}}
    force = {"null_space_fraction": {"mean": 0.61, "final": 0.97}, "initial_error_norm": 5.51,
             "final_error_norm": 1.23, "converges": False, "visible_error_final": 0.0042, "comment": "FORCE-COMMENT"}
    lyap = {"max_abs_Vdot_minus_paper": 1.5e-9, "max_Vdot": -0.002, "fraction_positive_Vdot": 0.0,
            "comment": "LYAPUNOV-COMMENT"}
    path = tmp_path / "out" / "report.md"
    write_report(path, metrics, claims, sweep, force, lyap, ["NOTE-ONE", "NOTE-TWO"])
    return path.read_text(encoding="utf-8")


def _row(text, marker):
    rows = [line for line in text.splitlines() if marker in line and line.startswith("|")]
    assert len(rows) == 1, rows
    return [c.strip() for c in rows[0].strip("|").split("|")]


def test_report_contents_and_reproduced_column(tmp_path):
    claims = [_claim('FL "289%" better than feedforward', "eq60_no_force", 2.89, 0.74, 2.80),
              _claim('impedance "7%" better than FL', "eq64_adaptive", 0.07, 0.02, 0.0204)]
    sweep = [{"claim": "adaptive 8.5%", "gains": "Λ×2, Γ×1", "metric": "joint_rms", "reduction": 0.09,
              "ratio": 0.099, "reproduced": True},
             {"claim": "adaptive 8.5%", "gains": "Λ×1, Γ×10", "metric": "ee_rms_mm", "reduction": 0.01,
              "ratio": 0.0101, "reproduced": False},
             {"claim": "impedance 7%", "gains": "Λ×1, Γ×1", "metric": "joint_rms", "reduction": 0.5,
              "ratio": 1.0, "reproduced": False}]
    text = _report_text(tmp_path, claims, sweep)
    for needle in ("eq60_no_force", "eq64_adaptive", "feedback linearization", "## The paper's claims",
                   "## Gain sweep", "## Force estimate (Fig. 16)", "## Lyapunov argument (Eqs. 52-58)",
                   "FORCE-COMMENT", "LYAPUNOV-COMMENT", "- NOTE-ONE", "- NOTE-TWO", "±25.0 %"):
        assert needle in text, needle
    fl = _row(text, "289%")
    assert fl[4:] == ["289.0 %", "74.0 %", "280.0 %", "yes"]
    imp = _row(text, 'impedance "7%"')
    assert imp[4:] == ["7.0 %", "2.0 %", "2.0 %", "no"]
    assert "- adaptive 8.5%: reproduced for Λ×2, Γ×1 (joint_rms)." in text
    assert "- impedance 7%: not reproduced for any gain or metric in the sweep." in text


def test_report_metric_table_has_four_significant_digits(tmp_path):
    text = _report_text(tmp_path, [], [])
    m = compute_metrics(synthetic_result(n=201))
    row = _row(text.split("### eq60_no_force")[1].split("###")[0], "| feedback linearization |")
    assert row[1] == f"{m['joint_rms']:.4g}"
    assert row[-1] == ", ".join(f"{v:.4g}" for v in m["torque_peak"])
    assert "No claims were given." in text and "No gain sweep was run." in text


def test_report_rejects_missing_keys(tmp_path):
    with pytest.raises(ValueError, match="scenarios"):
        write_report(tmp_path / "r.md", {}, [], [], {}, {}, [])
