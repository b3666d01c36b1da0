"""``report.md``: the paper's claims with one verdict each, their dependence on the reading of
Eq. 61, the gain sweep, the metric tables, Fig. 16, Eqs. 52-58 and the list of figures.

The verdict rule is :mod:`casadi_manip.report.claims`; it is stated once, at the top of the
report. Numbers are printed with 4 significant digits, improvements as percentages with
1 decimal (3 significant digits above 10 000 %).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from .._output import atomic_file
from .claims import (
    CLAIM_METRIC,
    INFO_METRICS,
    NOT_ASSESSED,
    READING,
    REPRODUCED,
    TOLERANCE,
    VERDICT_MAX_DT,
    relative_gap,
    verdict,
)
from .style import words

__all__ = ["METRIC_COLUMNS", "percent", "verdict_rule", "write_report"]

#: (metric key, column header with its unit) of the per-scenario tables.
METRIC_COLUMNS = (
    ("joint_rms", "joint RMS [rad]"),
    ("joint_rms_after_0.2s", "joint RMS, t ≥ 0.2 s [rad]"),
    ("joint_iae", "joint IAE [rad s]"),
    ("joint_max", "joint max [rad]"),
    ("joint_max_after_0.2s", "joint max, t ≥ 0.2 s [rad]"),
    ("ee_rms_mm", "tool RMS [mm]"),
    ("ee_max_mm", "tool max [mm]"),
    ("ee_max_mm_after_0.2s", "tool max, t ≥ 0.2 s [mm]"),
    ("joint_rms_per_joint", "joint RMS per joint [rad]"),
    ("torque_peak", "torque peak per joint [N m]"),
)
_HEADERS = dict(METRIC_COLUMNS)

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


def verdict_rule() -> list[str]:
    """The verdict rule as Markdown bullets: metric, reading, tolerance, verdicts, peaks, output step."""
    tol = f"{100 * TOLERANCE:g} %"
    return [
        (
            f"- **Metric.** Every claim is judged on one metric, fixed before the numbers were seen: the joint RMS "
            f"error (`{CLAIM_METRIC}`), the time-weighted RMS of ‖q(t) − q_d(t)‖ over the whole 1-s run, in rad. The "
            "paper names no metric. Its claims comment on the joint-space Figs. 7, 10 and 13, and the RMS is the usual "
            "single number for tracking accuracy. The other metrics are shown as information only."
        ),
        (
            "- **Reading of the percentages.** A claim says that controller B is x % better than baseline A. We read x "
            "as the ratio A/B − 1 of the errors A and B. Two of the paper's phrasings decide it. First, \"289 % better "
            'than feed-forward" cannot be a reduction (A − B)/A, which never exceeds 100 %. Second, an "improvement '
            'in accuracy", where accuracy is the reciprocal of the error, is (1/B − 1/A)/(1/A) = A/B − 1. For 7 % and '
            "8.5 % the two readings differ by less than one percentage point. The reduction is shown beside the ratio, "
            "as information."
        ),
        (
            f"- **Tolerance.** A claim is reproduced when |ours − paper| ≤ {tol} of the paper's figure (edge "
            "included): 289 % ± 72 points, 7 % ± 1.75 points, 8.5 % ± 2.1 points. The paper gives its figures as "
            '"about" and "over", without a metric, a time window, its solver or its step. Its model can only '
            "partly be recovered (docs/paper-errata.md, Eqs. 24, 39 and 61). So agreement to the printed digits "
            'cannot be expected. A band of a quarter of the figure absorbs that, and still tells "about 7 %" from '
            '"a few percent" or "over 10 %". The column "gap" gives |ours − paper| / paper: the smallest '
            "tolerance at which the claim would pass, for a reader who prefers another tolerance."
        ),
        (
            "- **Verdicts.** *reproduced*: inside the band. *qualitatively only*: B is better than A, as the paper "
            "says, but by an amount outside the band. *not reproduced*: B is not better than A. *not assessed*: no "
            f"finite value, or an output step above {VERDICT_MAX_DT:g} s; the metrics integrate the output samples, "
            "and a coarser step under-samples the fastest closed-loop time constant (1/Λ = 1/80 s)."
        ),
        (
            "- **Peaks.** The whole-run maxima (joint max, tool max) are left out of the comparisons. The better "
            "controller's maximum is the 0.1-rad start offset of Eq. 62 in every scenario, and in the first scenario "
            "so is the baseline's, so that the ratio is 0 by construction. The maxima for t ≥ 0.2 s (after the "
            "transient) take their place in the information table."
        ),
    ]


def percent(value: Any) -> str:
    """A fraction as a percentage: 1 decimal, 3 significant digits above 10 000 %, ``n/a`` if not finite."""
    try:
        v = 100.0 * float(value)
    except (TypeError, ValueError):
        return "n/a"
    if not math.isfinite(v):
        return "n/a"
    return f"{v:.1f} %" if abs(v) < 1e4 else f"{v:.3g} %"


def _num(value: Any) -> str:
    """A number with 4 significant digits; a list as comma-separated numbers; a bool as yes/no."""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (list, tuple)):
        return ", ".join(_num(v) for v in value)
    if isinstance(value, (int, float)):
        return f"{float(value):.4g}"
    return str(value)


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


def _claim_verdict(claim: Mapping[str, Any], dt: float | None) -> str:
    """The claim's verdict: given, or computed from ``ours`` (not assessed for a coarse ``dt``)."""
    if "verdict" in claim:
        return str(claim["verdict"])
    if dt is not None and dt > VERDICT_MAX_DT * (1 + 1e-9):
        return NOT_ASSESSED
    return verdict(float(claim["paper_value"]), claim["ours"][CLAIM_METRIC][READING])


def _intro(
    scenarios: Mapping[str, Any], summary: str | None, dt: float | None, eq61: str | None
) -> list[str]:
    """What was run and the verdict rule."""
    runs = "; ".join(f"{s}: {', '.join(words(c) for c in ctrl)}" for s, ctrl in scenarios.items()) or "none"
    what = (
        f"Scenarios run (each 1 s) and their controllers: {runs}."
        + (f" Eq. 61 is read as `{eq61}` (see below)." if eq61 else "")
        + (f" Output step {dt:g} s." if dt is not None else "")
    )
    terms = (
        "Terms: the joint error is e(t) = q(t) − q_d(t) (4 joints, rad) and the tool error the distance of "
        "the tool point from its reference (mm). RMS values are weighted by time (trapezoidal rule), IAE is "
        "the integral of ‖e‖ over time, and “t ≥ 0.2 s” marks a metric taken after the initial transient. A "
        "claim compares a controller B with a baseline A; A/B − 1 is the improvement ratio and (A − B)/A the "
        "reduction. The numbers are ours unless marked “paper”."
    )
    dt_note = (
        [
            (
                f"**The output step {dt:g} s is coarser than {VERDICT_MAX_DT:g} s: the metrics are under-sampled, "
                "and no verdict is given (not assessed).**"
            ),
            "",
        ]
        if dt is not None and dt > VERDICT_MAX_DT * (1 + 1e-9)
        else []
    )
    return [
        *([summary, ""] if summary else []),
        what,
        "",
        terms,
        "",
        "## How to read the verdicts",
        "",
        *verdict_rule(),
        "",
        *dt_note,
    ]


def _claims_section(claims: Sequence[Mapping[str, Any]], dt: float | None) -> list[str]:
    """One row per claim: the paper's figure, ours on the paper's reading and the other, the verdict."""
    lines = ["## The paper's claims", ""]
    if not claims:
        return [*lines, "No claims were given.", ""]
    lines += [
        (
            "One row per claim of the paper: its figure, our improvement A/B − 1 of the joint RMS error (the "
            "reading the verdict uses), the reduction (A − B)/A beside it as information, our errors A and B, "
            "the gap |ours − paper| / paper and the verdict."
        ),
        "",
    ]
    header = [
        "claim",
        "B over A",
        "paper",
        "ours: A/B − 1",
        "ours: (A − B)/A (information)",
        "A, B [rad]",
        "gap",
        "verdict",
    ]
    rows, quotes = [], []
    for c in claims:
        _require(c, ("claim", "baseline", "controller", "paper_value", "ours"), "a claim")
        paper = float(c["paper_value"])
        ours = c["ours"][CLAIM_METRIC]
        first = next(iter(c.get("eq61", {}).values()), {})
        ab = (
            f"{_num(first['baseline_value'])}, {_num(first['controller_value'])}"
            if "baseline_value" in first
            else "–"
        )
        rows.append(
            [
                c["claim"],
                f"{words(c['controller'])} over {words(c['baseline'])}",
                percent(paper),
                percent(ours[READING]),
                percent(ours["reduction"]),
                ab,
                percent(relative_gap(paper, ours[READING])),
                f"**{_claim_verdict(c, dt)}**",
            ]
        )
        if c.get("quote"):
            quotes.append(f"- {c['claim']}: the paper writes {c['quote']}.")
    return [*lines, *_table(header, rows), "", *quotes, *([""] if quotes else [])]


def _eq61_section(claims: Sequence[Mapping[str, Any]], readings: Mapping[str, str] | None) -> list[str]:
    """Each claim's value and verdict under every reading of Eq. 61."""
    names = list(dict.fromkeys(r for c in claims for r in c.get("eq61", {})))
    if not names:
        return []
    readings = readings or {}
    lines = [
        "## How much each claim depends on Eq. 61",
        "",
        (
            "Eq. 61 (the arm joints after t = 0.5 s) is garbled in the paper (docs/paper-errata.md, Eq. 61), so "
            "every claim was also run under each reading of it. Each cell is our A/B − 1 of the joint RMS error "
            "and its verdict; the first column is the reading used everywhere else in this report."
        ),
        "",
        *(f"- `{n}`: θ1 = θ2 = θ3 = {readings[n]} for t > 0.5 s" for n in names if n in readings),
        "",
    ]
    header = ["claim", "paper", *(f"`{n}`" + (" (used)" if i == 0 else "") for i, n in enumerate(names))]
    rows = []
    for c in claims:
        cells = [
            f"{percent(v[READING])}, {v.get('verdict', '–')}" if (v := c.get("eq61", {}).get(n)) else "–"
            for n in names
        ]
        rows.append([c["claim"], percent(c["paper_value"]), *cells])
    spread = []
    for c in claims:
        values = [v[READING] for v in c.get("eq61", {}).values()]
        if len(values) > 1:
            spread.append(
                f"- {c['claim']}: from {percent(min(values))} to {percent(max(values))} across the readings."
            )
    return [*lines, *_table(header, rows), "", *spread, ""]


def _metrics_section(claims: Sequence[Mapping[str, Any]]) -> list[str]:
    """Each claim's A/B − 1 on every information metric (the verdict uses the first only)."""
    if not claims:
        return []
    lines = [
        "## Each claim on every metric (information)",
        "",
        (
            "Our A/B − 1 of each claim on other metrics, under the reading of Eq. 61 used above. The verdict "
            "rests on the joint RMS error alone; a ✓ marks a value that would lie inside the tolerance band. The "
            "spread shows how much the paper's unnamed metric matters."
        ),
        "",
    ]
    header = ["claim", "paper", *(_HEADERS.get(m, m).split(" [")[0] for m in INFO_METRICS)]
    rows = []
    for c in claims:
        paper = float(c["paper_value"])
        cells = []
        for m in INFO_METRICS:
            v = c["ours"].get(m, {}).get(READING)
            mark = " ✓" if v is not None and verdict(paper, v) == REPRODUCED else ""
            cells.append(percent(v) + mark if v is not None else "–")
        rows.append([c["claim"], percent(paper), *cells])
    return [*lines, *_table(header, rows), ""]


def _sweep_hits(entries: Sequence[Mapping[str, Any]]) -> str:
    """The gain sets of ``entries`` (one claim, one reading) that reproduce it, or "none in the range"."""
    hits = [e for e in entries if e["verdict"] == REPRODUCED]
    values = [e["compare"][CLAIM_METRIC][READING] for e in entries]
    if not hits:
        return f"none in the range (A/B − 1 from {percent(min(values))} to {percent(max(values))})"
    return "; ".join(f"{_gains(e)} ({percent(e['compare'][CLAIM_METRIC][READING])})" for e in hits)


def _gains(entry: Mapping[str, Any]) -> str:
    """``Λ×s`` or ``Λ×s, Γ×g`` of one sweep entry."""
    gamma = entry.get("gamma_scale")
    return f"Λ×{entry['lambda_scale']:g}" + ("" if gamma is None else f", Γ×{gamma:g}")


def _sweep_section(
    sweep: Sequence[Mapping[str, Any]], claims: Sequence[Mapping[str, Any]], heatmap: str | None
) -> list[str]:
    """For each claim and reading, the gains that would reproduce it; the heat map; sweep.csv."""
    lines = ["## Gain sweep", ""]
    if not sweep:
        return [*lines, "No gain sweep was run.", ""]
    for e in sweep:
        _require(e, ("eq61", "claim", "lambda_scale", "compare", "verdict"), "a sweep entry")
    texts = {c.get("key", c["claim"]): c["claim"] for c in claims}
    groups: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for e in sweep:
        groups.setdefault((e["claim"], e["eq61"]), []).append(e)
    scales = sorted({e["lambda_scale"] for e in sweep})
    gammas = sorted({e["gamma_scale"] for e in sweep if e.get("gamma_scale") is not None})
    lines += [
        f"The gains Λ of Eq. 65 (every law) were scaled by {', '.join(f'{s:g}' for s in scales)}, and the "
        + (f"adaptation gain Γ by {', '.join(f'{g:g}' for g in gammas)}; " if gammas else "")
        + "the claims were evaluated with the rule above at each gain set. A reviewer may ask whether the "
        "paper's figures follow for some other tuning: the gain sets that would reproduce each claim are "
        "listed below, under each reading of Eq. 61 swept.",
        "",
    ]
    header = ["claim", "Eq. 61", "gains that reproduce it (our A/B − 1)"]
    rows = [[texts.get(k, k), f"`{r}`", _sweep_hits(entries)] for (k, r), entries in groups.items()]
    lines += [*_table(header, rows), ""]
    if heatmap:
        lines += [
            f"![Gain sweep heat map]({heatmap})",
            "",
            (
                f"`{heatmap}`: colour = log₁₀(A/B) of the joint RMS error (0: no improvement, +1: B ten times "
                "smaller, negative: B worse), with A/B − 1 written in each cell; framed cells are reproduced."
            ),
            "",
        ]
    lines += [
        (
            "`sweep.csv` holds every row of the sweep (one per reading of Eq. 61, claim and gain set): the gains, "
            "the verdict, and A, B, A/B − 1 and (A − B)/A on every metric; `n/a` where a value does not apply "
            "(Γ of a law without one)."
        ),
        "",
    ]
    return lines


def _scenario_section(
    scenarios: Mapping[str, Mapping[str, Mapping[str, Any]]], descriptions: Mapping[str, str]
) -> list[str]:
    """One metrics table per scenario, one row per controller."""
    lines = [
        "## Metrics per scenario",
        "",
        (
            "Every metric of every run, in the units of the column header (lists: one value per joint, θ0 to θ3). "
            "These are the numbers behind the claims."
        ),
        "",
    ]
    for scenario, controllers in scenarios.items():
        header = ["controller", *(h for _, h in METRIC_COLUMNS)]
        rows = [[words(c), *(_num(m.get(k, "–")) for k, _ in METRIC_COLUMNS)] for c, m in controllers.items()]
        title = f"### {scenario}" + (f": {descriptions[scenario]}" if scenario in descriptions else "")
        lines += [title, "", *_table(header, rows), ""]
    return lines


def _items(data: Mapping[str, Any], items: Sequence[tuple[str, str]], what: str) -> list[str]:
    """A bullet list of the labelled values ``data[key]`` followed by ``data["comment"]``."""
    _require(data, [k for k, _ in items] + ["comment"], what)
    return [*(f"- {label}: {_num(data[key])}" for key, label in items), "", str(data["comment"]), ""]


def _force_section(force: Mapping[str, Any]) -> list[str]:
    """Fig. 16: where the error of the wrench estimate lies and whether it converges."""
    _require(force, ["null_space_fraction"], "force_analysis")
    frac = force["null_space_fraction"]
    _require(frac, ["mean", "final"], "force_analysis['null_space_fraction']")
    first = (
        f"- fraction of ‖F̂ − F‖ in the null space of Jᵀ: mean {_num(frac['mean'])}, "
        f"last sample {_num(frac['final'])}"
    )
    intro = (
        "The adaptive law's estimate F̂ of the wrench F (N, N m) along its run, and how much of the "
        "estimation error ‖F̂ − F‖ the joints cannot see (the null space of Jᵀ)."
    )
    return [
        "## Force estimate (Fig. 16)",
        "",
        intro,
        "",
        first,
        *_items(force, _FORCE_ITEMS, "force_analysis"),
    ]


def _lyapunov_section(lyapunov: Mapping[str, Any]) -> list[str]:
    """Eqs. 52-58: V̇ along the simulated run against the paper's expression."""
    intro = (
        "The paper's stability argument evaluated along the adaptive run: V̇ as the paper writes it (Eq. 58) "
        "against its true value."
    )
    return [
        "## Lyapunov argument (Eqs. 52-58)",
        "",
        intro,
        "",
        *_items(lyapunov, _LYAPUNOV_ITEMS, "lyapunov"),
    ]


def _figures_section(figures: Sequence[tuple[str, str]]) -> list[str]:
    """Links to the figures with one line each; all of them are also in figures.pdf."""
    if not figures:
        return []
    return [
        "## Figures",
        "",
        (
            "Every figure is a PNG in this folder; `figures.pdf` holds all of them, one per page, "
            "in this order. Figure numbers are the paper's."
        ),
        "",
        *(f"- [{name}]({name}): {caption}" for name, caption in figures),
        "",
    ]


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
    readings: Mapping[str, str] | None = None,
    descriptions: Mapping[str, str] | None = None,
    figures: Sequence[tuple[str, str]] = (),
    heatmap: str | None = None,
    dt: float | None = None,
    title: str = "casadi-manip: reproduction of Section 4 (simulation study)",
    summary: str | None = None,
) -> None:
    """Write ``report.md``.

    Parameters
    ----------
    path : str or Path
        Output file (parent folders are created).
    metrics : Mapping
        ``{"scenarios": {scenario: {controller: compute_metrics(...)}}}``, optionally with
        ``"eq61"`` (the reading used).
    claims : sequence of Mapping
        Each with ``"claim"`` (text), ``"baseline"``, ``"controller"``, ``"paper_value"`` (a
        fraction, 2.89 for 289 %) and ``"ours"``: ``{metric: {"reduction": float, "ratio": float}}``;
        optionally ``"key"``, ``"quote"`` (the paper's words), ``"verdict"`` (computed from ``ours``
        when missing) and ``"eq61"``: ``{reading: {"ratio", "reduction", "verdict",
        "baseline_value", "controller_value"}}``, the reading used first.
    sweep : sequence of Mapping
        Each with ``"eq61"``, ``"claim"`` (the claim's key), ``"lambda_scale"``, ``"gamma_scale"``
        (None for a law without Γ), ``"compare"`` (``{metric: {"ratio", "reduction"}}``) and
        ``"verdict"``.
    force_analysis : Mapping
        ``"null_space_fraction"`` (``{"mean", "final"}``), ``"initial_error_norm"``,
        ``"final_error_norm"``, ``"visible_error_final"``, ``"converges"`` (bool), ``"comment"``.
    lyapunov : Mapping
        ``"max_abs_Vdot_minus_paper"``, ``"max_Vdot"``, ``"fraction_positive_Vdot"``, ``"comment"``.
    notes : sequence of str
        Bullet points of the "Notes" section.
    readings : Mapping, optional
        ``{reading: formula}`` of Eq. 61, for the table of the readings.
    descriptions : Mapping, optional
        ``{scenario: description}`` for the headings of the metric tables.
    figures : sequence of (str, str), optional
        ``(file name, caption)`` of every figure written.
    heatmap : str, optional
        File name of the gain-sweep heat map.
    dt : float, optional
        Output step [s] of the runs; above 0.01 s no verdict is given.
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
    lines = [
        f"# {title}",
        "",
        *_intro(scenarios, summary, dt, metrics.get("eq61")),
        *_claims_section(claims, dt),
        *_eq61_section(claims, readings),
        *_metrics_section(claims),
        *_sweep_section(sweep, claims, heatmap),
        *_scenario_section(scenarios, descriptions or {}),
        *_force_section(force_analysis),
        *_lyapunov_section(lyapunov),
        *_figures_section(figures),
        *_notes_section(notes),
    ]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_file(path) as tmp:  # never seen half written
        tmp.write_text("\n".join(lines), encoding="utf-8")
