"""Metrics, verdicts, figures and report.md of casadi_manip.report on synthetic runs with
closed-form metrics."""

import csv
import math
import re
import warnings

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.figure import Figure

from casadi_manip.report import (
    METRIC_NAMES,
    NOT_ASSESSED,
    NOT_REPRODUCED,
    QUALITATIVE,
    REPRODUCED,
    compare,
    compute_metrics,
    distributions,
    figure_book,
    force_estimate,
    improvement,
    joint_comparison,
    kinematic_check,
    plot_signals,
    relative_gap,
    style,
    sweep_heatmap,
    tool_comparison,
    torque_comparison,
    tracking_errors,
    verdict,
    workspace_path,
    write_report,
    write_sweep_csv,
)
from casadi_manip.report import figures as figures_module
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
    return SimulationResult(
        t=t,
        q=q_ref + err,
        qd=zeros,
        qdd=zeros,
        tau=-np.outer(np.cos(2 * np.pi * t), TORQUE_PEAKS),
        F_hat=F_hat,
        wrench=wrench,
        q_ref=q_ref,
        qd_ref=zeros,
        qdd_ref=zeros,
        tool_position=p,
        tool_position_ref=p_ref,
        controller=controller,
        model="test",
    )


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
    # after the transient (t >= 0.2 s) the envelope g is 1, not 3: the start no longer dominates the peak.
    assert m["joint_max_after_0.2s"] == pytest.approx(a, abs=1e-6)
    assert m["ee_max_mm_after_0.2s"] == pytest.approx(1000 * TOOL_AMPLITUDE, abs=1e-6)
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
    assert compute_metrics(r, transient=0.0)["joint_rms_after_0.2s"] == pytest.approx(
        a * math.sqrt(1.3), abs=1e-6
    )


def test_metrics_reject_short_or_non_finite_runs():
    r = synthetic_result(n=101)
    with pytest.raises(ValueError, match="2 samples"):
        compute_metrics(
            SimulationResult(
                **{
                    **vars(r),
                    **{
                        k: getattr(r, k)[:1]
                        for k in ("t", "q", "q_ref", "tau", "tool_position", "tool_position_ref")
                    },
                }
            )
        )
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


@pytest.mark.parametrize(
    ("a", "b"),
    [(0.0, 1.0), (1.0, 0.0), (-1.0, 1.0), (1.0, -2.0), (float("nan"), 1.0), (1.0, float("inf")), ("x", 1.0)],
)
def test_improvement_rejects_non_positive(a, b):
    with pytest.raises(ValueError, match="must be positive and finite"):
        improvement(a, b)


def test_compare_uses_every_metric_name():
    base = compute_metrics(synthetic_result(error_scale=2.0))
    better = compute_metrics(synthetic_result(error_scale=1.0))
    c = compare(base, better)
    assert set(c) == set(METRIC_NAMES)
    for name in ("joint_rms", "joint_iae", "joint_max", "joint_rms_after_0.2s", "joint_max_after_0.2s"):
        assert c[name]["reduction"] == pytest.approx(0.5, abs=1e-9)
        assert c[name]["ratio"] == pytest.approx(1.0, abs=1e-9)
    assert c["ee_rms_mm"] == pytest.approx({"reduction": 0.0, "ratio": 0.0})
    with pytest.raises(ValueError, match="joint_max"):
        compare({k: v for k, v in base.items() if k != "joint_max"}, better)


# ---------------------------------------------------------------- figures

LONG_TITLE = (
    "Eqs. 60-66: impedance with the constant guess of Eq. 66 vs the adaptive law starting from it "
    "(Figs. 13-16), a title longer than any figure is wide"
)


@pytest.fixture(scope="module")
def results():
    return {
        "feedforward": synthetic_result(n=501, controller="ff", error_scale=3.0),
        "feedback_linearization": synthetic_result(n=501, controller="fl"),
    }


@pytest.fixture
def drawn(monkeypatch):
    """Every figure saved while the test runs: its text overflow [px], legend texts, lines and y scales,
    recorded just before it is written (the figure is released after)."""
    record = []
    real = style.check_layout

    def spy(fig, what, draw=True):
        lines = [(line.get_label(), line.get_zorder()) for ax in fig.axes for line in ax.get_lines()]
        record.append(
            {
                "name": what,
                "overflow": style.text_overflow_px(fig, draw),
                "lines": lines,
                "legend": [t.get_text() for leg in fig.legends for t in leg.get_texts()]
                + [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()],
                "yscales": [
                    ax.get_yscale() for ax in fig.axes if ax.get_visible() and ax.get_label() != "<colorbar>"
                ],
            }
        )
        return real(fig, what, draw)

    monkeypatch.setattr(figures_module.style, "check_layout", spy)
    return record


def _heatmap(path):
    v = np.array([[0.55, 0.85, np.nan], [-0.2, 0.03, 1.4]])
    return sweep_heatmap(
        path,
        {"reading 'coefficient' (used)": v, "reading 'offset'": -v},
        ["FL over feedforward (289 %)", "adaptive over impedance (8.5 %), Γ×10"],
        ["Λ×0.25", "Λ×1", "Λ×4"],
        LONG_TITLE,
        "log₁₀(A/B)",
        annotations={"reading 'coefficient' (used)": [["a", "b", "n/a"], ["d", "e", "f"]]},
        marks={"reading 'offset'": v > 1},
        xlabel="Λ scaled by",
    )


def _kinematic(path):
    t = np.linspace(0, 1, 301)
    wave = np.sin(np.outer(t, np.arange(1, 8)))
    paths = tuple(path.with_name(f"{path.stem}_{i}.png") for i in (2, 3, 4))
    return kinematic_check(
        paths, t, wave[:, :3], wave[:, :6], wave, 1.01 * wave, 0.99 * wave[:, :3], titles=(LONG_TITLE,) * 3
    )


#: Every figure function, called with a title longer than the figure is wide.
FIGURES = {
    "joint_comparison": lambda p, r: joint_comparison(p, r, LONG_TITLE),
    "tool_comparison": lambda p, r: tool_comparison(p, r, LONG_TITLE),
    "torque_comparison": lambda p, r: torque_comparison(p, r, LONG_TITLE),
    "workspace_path": lambda p, r: workspace_path(p, r, LONG_TITLE),
    "tracking_errors": lambda p, r: tracking_errors(p, r, LONG_TITLE),
    "force_estimate": lambda p, r: force_estimate(p, r["feedforward"], LONG_TITLE),
    "kinematic_check": lambda p, r: _kinematic(p),
    "sweep_heatmap": lambda p, r: _heatmap(p),
    "distributions_hist": lambda p, r: distributions(
        p,
        {"feedback_linearization": np.arange(50.0), "adaptive": np.arange(50.0) / 2},
        "aim error [mm]",
        LONG_TITLE,
    ),
    "distributions_box": lambda p, r: distributions(
        p,
        {"feedback_linearization": np.arange(50.0), "adaptive": np.arange(50.0) / 2},
        "aim error [mm]",
        LONG_TITLE,
        kind="box",
    ),
}


@pytest.mark.parametrize("name", list(FIGURES))
def test_no_text_leaves_the_canvas(tmp_path, results, drawn, name):
    """The tight bounding box of every figure (titles, labels, ticks, legends) lies within the figure
    extent, to style.TEXT_TOLERANCE_PX = 2 px (anti-aliasing), even with a title longer than the figure."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", style.LayoutWarning)
        out = FIGURES[name](tmp_path / f"{name}.png", results)
    for path in out if isinstance(out, tuple) else (out,):
        assert_png(path)
    assert drawn, "no figure was checked"
    for fig in drawn:
        assert fig["overflow"] <= style.TEXT_TOLERANCE_PX, fig
    assert plt.get_fignums() == []


def test_overflow_is_measured_and_warned(tmp_path):
    """The check can fail: a figure without layout and with a title three times its width."""
    fig = Figure(figsize=(4.0, 3.0))
    fig.add_subplot().plot([0, 1])
    fig.suptitle("x" * 200)
    assert style.text_overflow_px(fig) > 100
    with pytest.warns(style.LayoutWarning, match="clipped.png: text reaches"):
        style.check_layout(fig, "clipped.png")
    fig.suptitle("short")
    assert style.text_overflow_px(fig) <= style.TEXT_TOLERANCE_PX


def test_a_clipped_title_is_caught_when_the_figure_is_saved(tmp_path, results, monkeypatch):
    """Without the wrapping of style.title, the long title of a 6-inch figure leaves the canvas, and
    saving it warns (the check measures the drawing just saved)."""
    monkeypatch.setattr(figures_module.style, "title", lambda fig, text: fig.suptitle(text))
    with pytest.warns(style.LayoutWarning, match="clipped.png"):
        tool_comparison(tmp_path / "clipped.png", results, LONG_TITLE * 2)
    assert_png(tmp_path / "clipped.png")


def test_legends_use_words_and_desired_is_drawn_on_top(tmp_path, results, drawn):
    joint_comparison(tmp_path / "j.png", results, "joints")
    (fig,) = drawn
    assert fig["legend"] == ["desired", "feedforward", "feedback linearization"]
    assert not any("_" in text for text in fig["legend"])
    desired = {z for label, z in fig["lines"] if label == "desired"}
    others = {z for label, z in fig["lines"] if label != "desired"}
    assert len(desired) == 1 and min(desired) > max(others)
    assert style.words("feedback_linearization") == "feedback linearization"
    assert style.words("slotine_li") == "Slotine–Li" and style.words("$\\hat F$") == "$\\hat F$"
    assert style.words("some_new_law") == "some new law"


def test_controllers_keep_their_colour_and_the_palette_is_okabe_ito():
    assert style.line_style("feedback_linearization") == style.line_style("feedback linearization")
    assert style.line_style("feedforward")["color"] != style.line_style("feedback_linearization")["color"]
    assert set(style.OKABE_ITO) <= {
        "#0072B2",
        "#D55E00",
        "#009E73",
        "#CC79A7",
        "#E69F00",
        "#56B4E9",
        "#F0E442",
    }
    assert style.line_style("desired")["color"] == "black"


def test_error_axes_are_logarithmic_where_errors_span_decades(tmp_path, drawn):
    t = np.linspace(0, 1, 201)
    decaying = np.column_stack([0.1 * np.exp(-20 * t), 0.5 + 0.1 * t])  # 9 decades, and a factor of 1.2
    plot_signals(tmp_path / "e.png", t, {"a": decaying}, "rad", "errors", yscale="auto")
    assert drawn[0]["yscales"] == ["log", "linear"]
    with pytest.raises(ValueError, match="yscale"):
        plot_signals(tmp_path / "e.png", t, {"a": decaying}, "rad", "errors", yscale="symlog")


def test_tracking_errors_panels(tmp_path, results, drawn):
    fast = synthetic_result(n=501)
    fast.q[:] = fast.q_ref + 0.1 * np.exp(-25 * fast.t)[:, None]  # decays over 10 decades
    tracking_errors(
        tmp_path / "err.png",
        {"feedforward": results["feedforward"], "feedback_linearization": fast},
        "errors",
    )
    (fig,) = drawn
    assert len(fig["yscales"]) == 5  # 4 joints and the tool
    assert fig["yscales"][:4] == ["log"] * 4


@pytest.mark.parametrize(
    "figure", [joint_comparison, tool_comparison, torque_comparison, workspace_path, tracking_errors]
)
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


def test_heatmap_rejects_mismatched_panels(tmp_path):
    with pytest.raises(ValueError, match=r"panels\['a'\] must have shape \(2, 3\)"):
        sweep_heatmap(tmp_path / "h.png", {"a": np.zeros((3, 2))}, ["r1", "r2"], ["c1", "c2", "c3"], "t", "c")
    with pytest.raises(ValueError, match="at least one"):
        sweep_heatmap(tmp_path / "h.png", {}, ["r1"], ["c1"], "t", "c")
    assert not (tmp_path / "h.png").exists()


def test_many_figures_leave_no_open_figure(tmp_path, results):
    t = results["feedforward"].t
    for i in range(12):
        plot_signals(
            tmp_path / "many.png",
            t,
            {"desired": results["feedforward"].q_ref, "actual": results["feedforward"].q},
            "rad",
            f"run {i}",
        )
    for i in range(3):
        workspace_path(tmp_path / "many3d.png", results, f"run {i}")
    assert plt.get_fignums() == []
    assert_png(tmp_path / "many.png")


def pdf_pages(path):
    """Pages of a PDF: its "/Type /Page" objects (not the "/Type /Pages" tree)."""
    return len(re.findall(rb"/Type\s*/Page(?![a-zA-Z])", path.read_bytes()))


def test_figure_book_has_one_page_per_figure(tmp_path, results):
    with figure_book(tmp_path / "all.pdf") as pdf:
        joint_comparison(tmp_path / "a.png", results, "a")
        workspace_path(tmp_path / "b.png", results, "b")
        _heatmap(tmp_path / "c.png")
        assert pdf.get_pagecount() == 3
    assert (tmp_path / "all.pdf").read_bytes()[:5] == b"%PDF-"
    assert pdf_pages(tmp_path / "all.pdf") == 3
    joint_comparison(tmp_path / "d.png", results, "outside the book")  # no book: no page anywhere
    assert pdf_pages(tmp_path / "all.pdf") == 3


def test_empty_figure_book_writes_nothing(tmp_path):
    with pytest.raises(ValueError, match="no figure"), figure_book(tmp_path / "empty.pdf"):
        pass
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------- verdicts


def test_verdict_at_the_tolerance_edge():
    # 25 % of 2.0 is 0.5: 1.5 and 2.5 lie exactly on the edge, which is included.
    assert verdict(2.0, 2.5) == REPRODUCED
    assert verdict(2.0, 1.5) == REPRODUCED
    assert verdict(2.0, 2.5 + 1e-9) == QUALITATIVE
    assert verdict(2.0, 1.5 - 1e-9) == QUALITATIVE
    # 0.10 - 0.08 is 0.020000000000000004 in floating point: the edge still counts.
    assert verdict(0.08, 0.10) == REPRODUCED
    assert verdict(0.08, 0.1001) == QUALITATIVE
    assert verdict(0.07, 0.07, tolerance=1e-9) == REPRODUCED


def test_verdict_classes():
    assert verdict(2.89, 3.472) == REPRODUCED  # 20.1 % off
    assert verdict(0.07, 0.777) == QUALITATIVE  # B better, but 11 times the paper's figure
    assert verdict(0.085, -0.017) == NOT_REPRODUCED  # B worse than A
    assert verdict(0.085, 0.0) == NOT_REPRODUCED
    assert verdict(0.07, float("nan")) == NOT_ASSESSED
    assert verdict(0.07, float("inf")) == NOT_ASSESSED
    assert relative_gap(2.89, 3.472) == pytest.approx(0.2014, abs=1e-4)
    with pytest.raises(ValueError, match="paper_value"):
        verdict(0.0, 0.1)
    with pytest.raises(ValueError, match="tolerance"):
        verdict(0.07, 0.07, tolerance=-0.1)


def test_the_two_readings_disagree_and_the_ratio_decides():
    """A = 1, B = 0.26: ratio A/B - 1 = 2.846 (1.5 % off 289 %), reduction (A - B)/A = 0.74 (74 %, far off).
    A = 1, B = 0.5 against a paper figure of 50 %: the reduction matches exactly, the ratio (100 %) does not."""
    fl = improvement(1.0, 0.26)
    assert verdict(2.89, fl["ratio"]) == REPRODUCED
    assert verdict(2.89, fl["reduction"]) == QUALITATIVE
    half = improvement(1.0, 0.5)
    assert verdict(0.5, half["reduction"]) == REPRODUCED
    assert verdict(0.5, half["ratio"]) == QUALITATIVE


# ---------------------------------------------------------------- sweep.csv


def _sweep_row(reading, claim, ls, gs, a, b):
    ma = {name: a for name in METRIC_NAMES}
    mb = {name: b for name in METRIC_NAMES}
    c = compare(ma, mb)
    return {
        "eq61": reading,
        "claim": claim,
        "baseline": "impedance",
        "controller": "adaptive",
        "lambda_scale": ls,
        "gamma_scale": gs,
        "paper_value": 0.085,
        "verdict": verdict(0.085, c["joint_rms"]["ratio"]),
        "metrics_a": ma,
        "metrics_b": mb,
        "compare": c,
    }


SWEEP = [
    _sweep_row("coefficient", "adaptive_over_impedance", 4.0, 10.0, 1.07, 1.0),
    _sweep_row("coefficient", "adaptive_over_impedance", 1.0, 1.0, 2.0, 1.0),
    _sweep_row("offset", "impedance_over_fl", 0.25, None, 1.0, 2.0),
]


def test_sweep_csv_rows_and_numbers(tmp_path):
    path = write_sweep_csv(tmp_path / "sweep.csv", SWEEP)
    with open(path, newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == len(SWEEP)
    assert rows[0]["verdict"] == REPRODUCED and rows[1]["verdict"] == QUALITATIVE
    assert rows[2]["verdict"] == NOT_REPRODUCED
    assert float(rows[0]["ratio_pct"]) == pytest.approx(7.0)
    assert float(rows[1]["reduction_pct"]) == pytest.approx(50.0)
    assert rows[2]["gamma_scale"] == "n/a" and float(rows[0]["gamma_scale"]) == 10.0
    numeric = [
        k for k in rows[0] if k not in ("eq61", "claim", "baseline", "controller", "metric", "verdict")
    ]
    assert {f"{name}_ratio_pct" for name in METRIC_NAMES} <= set(numeric)
    for row in rows:
        for key in numeric:
            assert row[key] == "n/a" or math.isfinite(float(row[key])), (key, row[key])


# ---------------------------------------------------------------- report.md


def _claim(text, paper_value, ratio, reduction, key="c", **extra):
    return {
        "key": key,
        "claim": text,
        "scenario": "s",
        "baseline": "feedforward",
        "controller": "feedback_linearization",
        "paper_value": paper_value,
        "ours": {name: {"reduction": reduction, "ratio": ratio} for name in METRIC_NAMES},
        **extra,
    }


def _report_text(tmp_path, claims, sweep, **options):
    base = compute_metrics(synthetic_result(n=201, error_scale=2.0))
    better = compute_metrics(synthetic_result(n=201))
    metrics = {
        "scenarios": {
            "eq60_no_force": {"feedforward": base, "feedback_linearization": better},
            "eq64_adaptive": {"impedance": base, "adaptive": better},
        },
        "eq61": "coefficient",
    }
    force = {
        "null_space_fraction": {"mean": 0.61, "final": 0.97},
        "initial_error_norm": 5.51,
        "final_error_norm": 1.23,
        "converges": False,
        "visible_error_final": 0.0042,
        "comment": "FORCE-COMMENT",
    }
    lyap = {
        "max_abs_Vdot_minus_paper": 1.5e-9,
        "max_Vdot": -0.002,
        "fraction_positive_Vdot": 0.0,
        "comment": "LYAPUNOV-COMMENT",
    }
    path = tmp_path / "out" / "report.md"
    write_report(path, metrics, claims, sweep, force, lyap, ["NOTE-ONE", "NOTE-TWO"], **options)
    return path.read_text(encoding="utf-8")


def _section(text, heading):
    """The text of the section ``## heading`` (up to the next ``## ``)."""
    return text.split(f"## {heading}\n")[1].split("\n## ")[0]


def _row(text, marker):
    rows = [line for line in text.splitlines() if marker in line and line.startswith("|")]
    assert len(rows) == 1, rows
    return [c.strip() for c in rows[0].strip("|").split("|")]


READINGS = {
    "coefficient": {
        "ratio": 0.777,
        "reduction": 0.437,
        "verdict": QUALITATIVE,
        "baseline_value": 0.0397,
        "controller_value": 0.0224,
    },
    "offset": {
        "ratio": 1.289,
        "reduction": 0.563,
        "verdict": QUALITATIVE,
        "baseline_value": 0.0512,
        "controller_value": 0.0224,
    },
}


def test_report_states_the_rule_once_and_gives_one_verdict_per_claim(tmp_path):
    claims = [
        _claim('FL "289%" better', 2.89, 2.846, 0.74, key="fl"),
        _claim(
            'impedance "7%" better',
            0.07,
            0.777,
            0.437,
            key="imp",
            eq61=READINGS,
            quote='"the improvement of tracking is about 7%"',
        ),
        _claim("half", 0.5, 1.0, 0.5, key="half"),
    ]
    text = _report_text(
        tmp_path,
        claims,
        SWEEP,
        readings={"coefficient": "0.125 cos(2πt) + 0.225", "offset": "cos(2πt) + 1.1"},
        figures=[("fig07_joints_ff_vs_fl.png", "Fig. 7")],
        heatmap="sweep_heatmap.png",
        dt=1e-3,
    )
    assert text.count("## How to read the verdicts") == 1
    assert text.count("≤ 25 % of the paper's figure") == 1
    for needle in (
        "A/B − 1",
        "(A − B)/A",
        "## The paper's claims",
        "## How much each claim depends on Eq. 61",
        "## Gain sweep",
        "## Force estimate (Fig. 16)",
        "## Lyapunov argument (Eqs. 52-58)",
        "FORCE-COMMENT",
        "LYAPUNOV-COMMENT",
        "- NOTE-ONE",
        "- NOTE-TWO",
        "![Gain sweep heat map]",
        "sweep.csv",
        "[fig07_joints_ff_vs_fl.png](fig07_joints_ff_vs_fl.png)",
        "figures.pdf",
        "about 7%",
        "feedback linearization",
    ):
        assert needle in text, needle
    claims_table = _section(text, "The paper's claims")
    header = _row(claims_table, "| claim | B over A |")
    assert header[-1] == "verdict"
    fl = _row(claims_table, 'FL "289%" better |')
    assert fl[2:5] == ["289.0 %", "284.6 %", "74.0 %"] and fl[-1] == "**reproduced**"
    # the reduction of "half" equals the paper's 50 %; the ratio, which the verdict uses, is 100 %.
    half = _row(claims_table, "| half |")
    assert half[2:5] == ["50.0 %", "100.0 %", "50.0 %"] and half[-1] == "**qualitatively only**"
    assert half[6] == "100.0 %"  # the gap |ours - paper| / paper


def test_report_shows_each_claim_under_both_readings_of_eq61(tmp_path):
    claims = [_claim('impedance "7%" better', 0.07, 0.777, 0.437, key="imp", eq61=READINGS)]
    text = _report_text(
        tmp_path, claims, [], readings={"coefficient": "0.125 cos(2πt) + 0.225", "offset": "cos(2πt) + 1.1"}
    )
    row = _row(_section(text, "How much each claim depends on Eq. 61"), 'impedance "7%" better')
    assert row[1:] == ["7.0 %", "77.7 %, qualitatively only", "128.9 %, qualitatively only"]
    assert "`coefficient` (used)" in text and "0.125 cos(2πt) + 0.225" in text and "cos(2πt) + 1.1" in text
    assert "from 77.7 % to 128.9 % across the readings" in text


def test_report_sweep_lists_the_gains_that_reproduce(tmp_path):
    claims = [
        _claim("adaptive 8.5%", 0.085, 2.93, 0.746, key="adaptive_over_impedance"),
        _claim("impedance 7%", 0.07, 1.289, 0.563, key="impedance_over_fl"),
    ]
    text = _report_text(tmp_path, claims, SWEEP)
    row = _row(text, "| adaptive 8.5% | `coefficient` |")
    assert row[2] == "Λ×4, Γ×10 (7.0 %)"
    row = _row(text, "| impedance 7% | `offset` |")
    assert row[2] == "none in the range (A/B − 1 from -50.0 % to -50.0 %)"


def test_report_gives_no_verdict_for_a_coarse_output_step(tmp_path):
    claims = [_claim('FL "289%" better', 2.89, 2.846, 0.74)]
    text = _report_text(tmp_path, claims, [], dt=0.3)
    assert _row(_section(text, "The paper's claims"), 'FL "289%" better |')[-1] == "**not assessed**"
    assert "coarser than 0.01 s" in text


def test_report_metric_table_has_four_significant_digits(tmp_path):
    text = _report_text(tmp_path, [], [])
    m = compute_metrics(synthetic_result(n=201))
    row = _row(text.split("### eq60_no_force")[1].split("###")[0], "| feedback linearization |")
    assert row[1] == f"{m['joint_rms']:.4g}"
    assert row[-1] == ", ".join(f"{v:.4g}" for v in m["torque_peak"])
    assert "joint RMS [rad]" in text and "tool max, t ≥ 0.2 s [mm]" in text
    assert "No claims were given." in text and "No gain sweep was run." in text


def test_report_uses_one_notation_for_the_wrench_error(tmp_path):
    text = _report_text(tmp_path, [], [])
    assert "‖F̂ − F‖" in text
    assert "F_hat" not in text and "||" not in text


def test_report_rejects_missing_keys(tmp_path):
    with pytest.raises(ValueError, match="scenarios"):
        write_report(tmp_path / "r.md", {}, [], [], {}, {}, [])
    with pytest.raises(ValueError, match="paper_value"):
        _report_text(tmp_path, [{"claim": "x", "baseline": "a", "controller": "b", "ours": {}}], [])
