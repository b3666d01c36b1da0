"""``report.md``: metric tables per scenario, the paper's claims, the gain sweep, Fig. 16 and Eqs. 52-58.

Numbers are printed with 4 significant digits, improvements as percentages with 1 decimal.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from .._output import atomic_file

__all__ = ["REPRODUCED_TOLERANCE", "is_reproduced", "write_report"]

#: Relative tolerance of "reproduced": ``|ours - paper| <= REPRODUCED_TOLERANCE * |paper|``.
REPRODUCED_TOLERANCE = 0.25

#: (metric key, column header) of the per-scenario tables.
METRIC_COLUMNS = (
    ("joint_rms", "joint_rms [rad]"),
    ("joint_rms_per_joint", "joint_rms per joint [rad]"),
    ("joint_rms_after_0.2s", "joint_rms_after_0.2s [rad]"),
    ("joint_iae", "joint_iae [rad s]"),
    ("joint_max", "joint_max [rad]"),
    ("ee_rms_mm", "ee_rms_mm"),
    ("ee_max_mm", "ee_max_mm"),
    ("torque_peak", "torque_peak [N m]"),
)

_FORCE_ITEMS = (
    ("initial_error_norm", "‖F̂ − F‖ at the first sample"),
    ("final_error_norm", "‖F̂ − F‖ at the last sample"),
    ("visible_error_final", "‖part of F̂ − F seen by Jᵀ‖ at the last sample"),
    ("converges", "converges"),
)

_LYAPUNOV_ITEMS = (
    ("max_abs_Vdot_minus_paper", "max |V̇ − V̇_paper|"),
    ("max_Vdot", "max V̇"),
    ("fraction_positive_Vdot", "fraction of samples with V̇ > 0"),
)


def is_reproduced(paper_value: float, reduction: float, ratio: float,
                  tolerance: float = REPRODUCED_TOLERANCE) -> bool:
    """Whether our reduction or our ratio lies within ``±tolerance`` (relative) of the paper's value.

    Parameters
    ----------
    paper_value : float
        The paper's improvement as a fraction (``2.89`` for "289 %").
    reduction, ratio : float
        Our ``(A - B)/A`` and ``A/B - 1``.
    tolerance : float, optional
        Relative tolerance (default 0.25).

    Returns
    -------
    bool
        ``|ours - paper| <= tolerance * |paper|`` for ``ours`` the reduction or the ratio.

    Examples
    --------
    >>> is_reproduced(2.89, 0.74, 2.8)
    True
    >>> is_reproduced(0.07, 0.01, 0.01)
    False
    """
    ours = [float(v) for v in (reduction, ratio) if math.isfinite(float(v))]
    return any(abs(v - paper_value) <= tolerance * abs(paper_value) for v in ours)


def _num(value: Any) -> str:
    """A number with 4 significant digits; a list as comma-separated numbers; a bool as yes/no."""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (list, tuple)):
        return ", ".join(_num(v) for v in value)
    if isinstance(value, (int, float)):
        return f"{float(value):.4g}"
    return str(value)


def _pct(value: float) -> str:
    """A fraction as a percentage with 1 decimal."""
    return f"{100.0 * float(value):.1f} %"


def _cell(value: Any) -> str:
    """Table cell text with ``|`` escaped."""
    return str(value).replace("|", "\\|")


def _table(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> list[str]:
    """Lines of a Markdown table."""
    lines = ["| " + " | ".join(_cell(h) for h in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
    return lines


def _require(mapping: Mapping[str, Any], keys: Iterable[str], what: str) -> None:
    """Raise ``ValueError`` naming the keys of ``keys`` missing from ``mapping``."""
    missing = [k for k in keys if k not in mapping]
    if missing:
        raise ValueError(f"{what} is missing the keys {missing}")


def _scenarios(metrics: Mapping[str, Any]) -> Mapping[str, Mapping[str, Mapping[str, Any]]]:
    """``metrics["scenarios"]``, checked to be a mapping."""
    scenarios = metrics.get("scenarios") if isinstance(metrics, Mapping) else None
    if not isinstance(scenarios, Mapping):
        raise ValueError('metrics must be {"scenarios": {scenario: {controller: {metric: value}}}}')
    return scenarios


def _intro(scenarios: Mapping[str, Mapping[str, Any]], summary: str | None) -> list[str]:
    """The paragraph saying what was run and how the numbers are defined."""
    runs = "; ".join(f"{s}: {', '.join(c)}" for s, c in scenarios.items()) or "none"
    text = (f"Scenarios and controllers run: {runs}. "
            "The joint error is e(t) = q(t) − q_d(t) and its norm is taken over the 4 joints; the tool "
            "error is the distance of the tool point from its reference in mm. RMS values are weighted "
            "by time with the trapezoidal rule, IAE is the trapezoidal integral of the error norm, "
            "joint_rms_after_0.2s uses the samples with t ≥ 0.2 s, and torque_peak is max |τ_i| of "
            "each joint. An improvement of controller B over baseline A is given as the reduction "
            "(A − B)/A and the ratio A/B − 1.")
    return [f"{summary} {text}" if summary else text, ""]


def _scenario_section(scenarios: Mapping[str, Mapping[str, Mapping[str, Any]]]) -> list[str]:
    """One metrics table per scenario, one row per controller."""
    lines = ["## Metrics per scenario", ""]
    for scenario, controllers in scenarios.items():
        header = ["controller", *(h for _, h in METRIC_COLUMNS)]
        rows = [[c, *(_num(m.get(k, "–")) for k, _ in METRIC_COLUMNS)] for c, m in controllers.items()]
        lines += [f"### {scenario}", "", *_table(header, rows), ""]
    return lines


def _claim_rows(claim: Mapping[str, Any]) -> list[list[str]]:
    """One table row per metric of one claim."""
    _require(claim, ("claim", "scenario", "baseline", "controller", "paper_value", "ours"), "a claim")
    paper = float(claim["paper_value"])
    rows = []
    for metric, ours in claim["ours"].items():
        ok = is_reproduced(paper, ours["reduction"], ours["ratio"])
        rows.append([claim["claim"], claim["scenario"], f"{claim['controller']} over {claim['baseline']}",
                     metric, _pct(paper), _pct(ours["reduction"]), _pct(ours["ratio"]), _num(ok)])
    return rows


def _claims_section(claims: Sequence[Mapping[str, Any]]) -> list[str]:
    """The table of the paper's claims against our numbers."""
    lines = ["## The paper's claims", ""]
    if not claims:
        return [*lines, "No claims were given.", ""]
    header = ["claim", "scenario", "B over A", "metric", "paper", "our reduction", "our ratio", "reproduced?"]
    rows = [row for claim in claims for row in _claim_rows(claim)]
    rule = (f'A row is "reproduced" (yes) when our reduction (A − B)/A or our ratio A/B − 1 lies within '
            f"±{_pct(REPRODUCED_TOLERANCE)} (relative) of the paper's value: "
            f"|ours − paper| ≤ {REPRODUCED_TOLERANCE} · |paper|.")
    return [*lines, *_table(header, rows), "", rule, ""]


def _sweep_sentence(claim: str, entries: Sequence[Mapping[str, Any]]) -> str:
    """For which gains and metrics one claim is reproduced in the sweep."""
    hits: dict[str, list[str]] = {}
    for e in entries:
        if e["reproduced"]:
            hits.setdefault(e["gains"], []).append(e["metric"])
    if not hits:
        return f"- {claim}: not reproduced for any gain or metric in the sweep."
    where = "; ".join(f"{gains} ({', '.join(metrics)})" for gains, metrics in hits.items())
    return f"- {claim}: reproduced for {where}."


def _sweep_section(sweep: Sequence[Mapping[str, Any]]) -> list[str]:
    """The gain-sweep table and one sentence per claim."""
    lines = ["## Gain sweep", ""]
    if not sweep:
        return [*lines, "No gain sweep was run.", ""]
    by_claim: dict[str, list[Mapping[str, Any]]] = {}
    for e in sweep:
        _require(e, ("claim", "gains", "metric", "reduction", "ratio", "reproduced"), "a sweep entry")
        by_claim.setdefault(e["claim"], []).append(e)
    header = ["claim", "gains", "metric", "reduction", "ratio", "reproduced?"]
    rows = [[e["claim"], e["gains"], e["metric"], _pct(e["reduction"]), _pct(e["ratio"]), _num(bool(e["reproduced"]))]
            for e in sweep]
    sentences = [_sweep_sentence(c, entries) for c, entries in by_claim.items()]
    return [*lines, *_table(header, rows), "", *sentences, ""]


def _items(data: Mapping[str, Any], items: Sequence[tuple[str, str]], what: str) -> list[str]:
    """A bullet list of the labelled values ``data[key]`` followed by ``data["comment"]``."""
    _require(data, [k for k, _ in items] + ["comment"], what)
    return [*(f"- {label}: {_num(data[key])}" for key, label in items), "", str(data["comment"]), ""]


def _force_section(force: Mapping[str, Any]) -> list[str]:
    """Fig. 16: where the error of the wrench estimate lies and whether it converges."""
    _require(force, ["null_space_fraction"], "force_analysis")
    frac = force["null_space_fraction"]
    _require(frac, ["mean", "final"], "force_analysis['null_space_fraction']")
    first = (f"- fraction of ‖F̂ − F‖ in the null space of Jᵀ: mean {_num(frac['mean'])}, "
             f"last sample {_num(frac['final'])}")
    return ["## Force estimate (Fig. 16)", "", first, *_items(force, _FORCE_ITEMS, "force_analysis")]


def _lyapunov_section(lyapunov: Mapping[str, Any]) -> list[str]:
    """Eqs. 52-58: V̇ along the simulated run against the paper's expression."""
    return ["## Lyapunov argument (Eqs. 52-58)", "", *_items(lyapunov, _LYAPUNOV_ITEMS, "lyapunov")]


def _notes_section(notes: Sequence[str]) -> list[str]:
    """The notes as a bullet list."""
    return ["## Notes", "", *([f"- {n}" for n in notes] or ["None."]), ""]


def write_report(
    path: str | Path,
    metrics: Mapping[str, Any],
    claims: Sequence[Mapping[str, Any]],
    sweep: Sequence[Mapping[str, Any]],
    force_analysis: Mapping[str, Any],
    lyapunov: Mapping[str, Any],
    notes: Sequence[str],
    *,
    title: str = "casadi-manip: reproduction of Section 4 (simulation study)",
    summary: str | None = None,
) -> None:
    """Write ``report.md``.

    Parameters
    ----------
    path : str or Path
        Output file (parent folders are created).
    metrics : Mapping
        ``{"scenarios": {scenario: {controller: compute_metrics(...)}}}``.
    claims : sequence of Mapping
        Each with ``"claim"`` (text), ``"scenario"``, ``"baseline"``, ``"controller"``,
        ``"paper_value"`` (a fraction, 2.89 for 289 %) and ``"ours"``:
        ``{metric: {"reduction": float, "ratio": float}}``.
    sweep : sequence of Mapping
        Each with ``"claim"``, ``"gains"`` (short text), ``"metric"``, ``"reduction"``, ``"ratio"``
        and ``"reproduced"`` (bool).
    force_analysis : Mapping
        ``"null_space_fraction"`` (``{"mean", "final"}``), ``"initial_error_norm"``,
        ``"final_error_norm"``, ``"visible_error_final"``, ``"converges"`` (bool), ``"comment"``.
    lyapunov : Mapping
        ``"max_abs_Vdot_minus_paper"``, ``"max_Vdot"``, ``"fraction_positive_Vdot"``, ``"comment"``.
    notes : sequence of str
        Bullet points of the "Notes" section.
    title : str, optional
        First heading.
    summary : str, optional
        Text put before the generated description of what was run.

    Raises
    ------
    ValueError
        A required key is missing.
    """
    scenarios = _scenarios(metrics)
    lines = [f"# {title}", "", *_intro(scenarios, summary), *_scenario_section(scenarios),
             *_claims_section(claims), *_sweep_section(sweep), *_force_section(force_analysis),
             *_lyapunov_section(lyapunov), *_notes_section(notes)]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_file(path) as tmp:  # never seen half written
        tmp.write_text("\n".join(lines), encoding="utf-8")
