"""`casadi-manip reproduce` end to end on a shortened setting (output every 0.01 s, with the sweep),
one run for the whole module."""

import csv
import json
import math
import re

import numpy as np
import pytest

from casadi_manip.cli import main
from casadi_manip.paper import EQ61_REPAIRS, eq60_reference
from casadi_manip.report import NOT_ASSESSED, NOT_REPRODUCED, QUALITATIVE, REPRODUCED
from casadi_manip.studies.reproduce import GAMMA_SCALES, LAMBDA_SCALES
from casadi_manip.studies.scenarios import CLAIMS, EQ61_ALTERNATIVE, EQ61_DEFAULT

SCHEMA = {
    "joint_rms": float,
    "joint_rms_per_joint": list,
    "joint_iae": float,
    "joint_max": float,
    "joint_rms_after_0.2s": float,
    "ee_rms_mm": float,
    "ee_max_mm": float,
    "joint_max_after_0.2s": float,
    "ee_max_mm_after_0.2s": float,
    "torque_peak": list,
}
SCENARIOS = {
    "eq59_open_loop": {"feedforward"},
    "ff_vs_fl": {"feedforward", "feedback_linearization"},
    "fl_vs_impedance": {"feedback_linearization", "impedance"},
    "impedance_vs_adaptive": {"impedance", "adaptive"},
}
VERDICTS = {REPRODUCED, QUALITATIVE, NOT_REPRODUCED, NOT_ASSESSED}


@pytest.fixture(scope="module")
def outdir(tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    assert main(["reproduce", "--out", str(out), "--dt", "0.01"]) == 0
    return out


@pytest.fixture(scope="module")
def report_text(outdir):
    return (outdir / "report.md").read_text(encoding="utf-8")


def _section(text, heading):
    return text.split(f"## {heading}\n")[1].split("\n## ")[0]


def test_metrics_json_schema(outdir):
    metrics = json.loads((outdir / "metrics.json").read_text())
    assert set(metrics["scenarios"]) == set(SCENARIOS)
    for scenario, controllers in SCENARIOS.items():
        assert set(metrics["scenarios"][scenario]) == controllers
        for values in metrics["scenarios"][scenario].values():
            assert set(values) == set(SCHEMA)
            for key, kind in SCHEMA.items():
                assert isinstance(values[key], kind)
                if kind is list:
                    assert len(values[key]) == 4 and all(np.isfinite(values[key]))
                else:
                    assert np.isfinite(values[key]) and values[key] >= 0
    assert metrics["eq61"] == EQ61_DEFAULT
    assert [c["key"] for c in metrics["claims"]] == [c.key for c in CLAIMS]
    for c in metrics["claims"]:
        assert c["verdict"] in VERDICTS and c["metric"] == "joint_rms"
        assert set(c["eq61"]) == set(EQ61_REPAIRS)


def test_physics_in_the_metrics(outdir):
    m = json.loads((outdir / "metrics.json").read_text())["scenarios"]
    assert m["eq59_open_loop"]["feedforward"]["joint_max"] < 1e-8
    # Impedance with the exact wrench has the unforced feedback-linearization response.
    assert m["fl_vs_impedance"]["impedance"]["joint_rms"] == pytest.approx(
        m["ff_vs_fl"]["feedback_linearization"]["joint_rms"], rel=1e-6
    )
    # The start offset of Eq. 62 is the whole-run peak of feedback linearization; after 0.2 s it has decayed
    # as 0.1 (1 + 25 t) exp(-25 t) (critically damped, Lambda_0 = 25), 6 % of it at t = 0.2 s.
    fl = m["ff_vs_fl"]["feedback_linearization"]
    assert fl["joint_max"] == pytest.approx(0.1, rel=1e-9)
    assert fl["joint_max_after_0.2s"] == pytest.approx(0.1 * 6 * math.exp(-5), rel=1e-3)


def test_claim_one_follows_from_the_rail_gain(outdir):
    """Feedforward keeps the 0.1-rad rail offset; feedback linearization removes it as
    0.1 (1 + 25 t) exp(-25 t), whose RMS over 1 s is 0.1 sqrt(5 / (4 * 25)): A/B = sqrt(20)."""
    claim = json.loads((outdir / "metrics.json").read_text())["claims"][0]
    assert claim["eq61"][EQ61_DEFAULT]["ratio"] == pytest.approx(math.sqrt(20) - 1, rel=1e-3)
    assert claim["verdict"] == REPRODUCED  # 347 % against 289 %: 20 % off, inside the 25 % band


def test_figures_report_and_pdf_written(outdir, report_text):
    for k in range(2, 17):
        assert list(outdir.glob(f"fig{k:02d}_*.png")), f"Fig. {k} missing"
    for k in (5, 7, 10, 13):
        assert list(outdir.glob(f"fig{k:02d}_errors_*.png")), f"tracking errors of Fig. {k} missing"
    assert (outdir / "sweep_heatmap.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    pngs = list(outdir.glob("*.png"))
    pages = re.findall(rb"/Type\s*/Page(?![a-zA-Z])", (outdir / "figures.pdf").read_bytes())
    assert len(pages) == len(pngs) == 23  # Figs. 2-16 (8, 11, 14 twice), 4 error plots, the heat map
    assert "289%" in report_text and "8.5%" in report_text and "null space" in report_text
    for png in pngs:  # every figure is listed in the report
        assert f"[{png.name}]({png.name})" in report_text


def test_one_verdict_per_claim_and_the_rule_once(report_text):
    assert report_text.count("## How to read the verdicts") == 1
    rows = [
        line
        for line in _section(report_text, "The paper's claims").splitlines()
        if line.startswith("| ") and "B over A" not in line
    ]
    assert len(rows) == len(CLAIMS)
    for row in rows:
        assert row.rstrip(" |").rsplit("**", 2)[1] in VERDICTS


def test_both_eq61_readings_in_the_report(report_text):
    table = _section(report_text, "How much each claim depends on Eq. 61")
    assert f"`{EQ61_DEFAULT}` (used)" in table and f"`{EQ61_ALTERNATIVE}`" in table
    assert "0.125 cos(2πt) + 0.225" in table and "cos(2πt) + 1.1" in table
    sweep = _section(report_text, "Gain sweep")
    assert f"| `{EQ61_DEFAULT}` |" in sweep and f"| `{EQ61_ALTERNATIVE}` |" in sweep


def test_sweep_csv(outdir):
    with open(outdir / "sweep.csv", newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    gain_sets = sum(
        len(LAMBDA_SCALES) * (len(GAMMA_SCALES) if "adaptive" in (c.baseline, c.controller) else 1)
        for c in CLAIMS
    )
    assert len(rows) == 2 * gain_sets  # two readings of Eq. 61 x gain sets x claims
    assert {r["eq61"] for r in rows} == {EQ61_DEFAULT, EQ61_ALTERNATIVE}
    assert {r["claim"] for r in rows} == {c.key for c in CLAIMS}
    text = {"eq61", "claim", "baseline", "controller", "metric", "verdict"}
    for row in rows:
        assert row["verdict"] in VERDICTS
        for key, value in row.items():
            if key not in text:
                assert value == "n/a" or math.isfinite(float(value)), (key, value)
        assert (row["gamma_scale"] == "n/a") == (row["controller"] != "adaptive")


def test_one_notation_for_the_wrench_error(report_text):
    assert "‖F̂ − F‖" in report_text
    assert "F_hat" not in report_text and "||" not in report_text


def test_coefficient_reading_is_continuous_at_half_a_second():
    ref = eq60_reference("coefficient")
    before, after = ref(0.5 - 1e-9), ref(0.5 + 1e-9)
    np.testing.assert_allclose(after[0][1:], before[0][1:], atol=1e-8)  # 0.225 - 0.125 = 0.1 rad
    np.testing.assert_allclose(after[1][1:], 0.0, atol=1e-8)  # and at rest: -0.125 * 2 pi sin(pi) = 0
    np.testing.assert_allclose(ref(1.0)[0][1:], 0.35, atol=1e-12)


def test_unwritable_output_folder(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["reproduce", "--out", str(blocker / "sub"), "--no-sweep"]) == 2
    assert "cannot write" in capsys.readouterr().err
