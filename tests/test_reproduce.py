"""`casadi-manip reproduce` end to end on a shortened setting (coarse output, no gain sweep)."""

import json

import numpy as np
import pytest

from casadi_manip.cli import main

SCHEMA = {"joint_rms": float, "joint_rms_per_joint": list, "joint_iae": float, "joint_max": float,
          "joint_rms_after_0.2s": float, "ee_rms_mm": float, "ee_max_mm": float, "torque_peak": list}
SCENARIOS = {"eq59_open_loop": {"feedforward"}, "ff_vs_fl": {"feedforward", "feedback_linearization"},
             "fl_vs_impedance": {"feedback_linearization", "impedance"},
             "impedance_vs_adaptive": {"impedance", "adaptive"}}


@pytest.fixture(scope="module")
def outdir(tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    assert main(["reproduce", "--out", str(out), "--dt", "0.01", "--no-sweep"]) == 0
    return out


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


def test_physics_in_the_metrics(outdir):
    m = json.loads((outdir / "metrics.json").read_text())["scenarios"]
    assert m["eq59_open_loop"]["feedforward"]["joint_max"] < 1e-8
    # Impedance with the exact wrench has the unforced feedback-linearization response.
    assert m["fl_vs_impedance"]["impedance"]["joint_rms"] == pytest.approx(m["ff_vs_fl"]["feedback_linearization"]["joint_rms"], rel=1e-6)


def test_figures_and_report_written(outdir):
    for k in range(2, 17):
        assert list(outdir.glob(f"fig{k:02d}_*.png")), f"Fig. {k} missing"
    text = (outdir / "report.md").read_text()
    assert "289%" in text and "8.5%" in text and "null space" in text


def test_unwritable_output_folder(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["reproduce", "--out", str(blocker / "sub"), "--no-sweep"]) == 2
    assert "cannot write" in capsys.readouterr().err
