"""The verdict on a claim of the paper, and the gain sweep as CSV.

The rule (stated once in ``report.md`` and in docs/paper-errata.md, "The claims"):

- **Reading.** The paper's percentages are read as the ratio ``A/B - 1`` of the baseline's error
  A to the controller's error B (:data:`READING`). "289 % better" cannot be a reduction
  ``(A - B)/A``, which never exceeds 100 % for errors that are not negative; "improvement in
  accuracy", with accuracy the reciprocal of the error, is ``(1/B - 1/A)/(1/A) = A/B - 1``. The
  reduction is given beside it, as information.
- **Metric.** One metric for every claim, :data:`CLAIM_METRIC`, the RMS of the joint-error norm
  over the whole run.
- **Tolerance.** Reproduced when ``|ours - paper| <= TOLERANCE * |paper|`` (inclusive, with a
  relative slack of 1e-12 for rounding): a quarter of the paper's figure.
- **Verdicts.** :data:`REPRODUCED`; :data:`QUALITATIVE` (same sign as the paper, B better than A,
  but outside the band); :data:`NOT_REPRODUCED` (B not better than A); :data:`NOT_ASSESSED`
  (no finite value, or an output step too coarse for the metric: :data:`VERDICT_MAX_DT`).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .._checks import as_float, as_positive
from .._output import atomic_file
from .metrics import METRIC_NAMES

__all__ = [
    "CLAIM_METRIC",
    "INFO_METRICS",
    "NOT_ASSESSED",
    "NOT_REPRODUCED",
    "QUALITATIVE",
    "READING",
    "REPRODUCED",
    "SWEEP_COLUMNS",
    "TOLERANCE",
    "VERDICT_MAX_DT",
    "relative_gap",
    "verdict",
    "write_sweep_csv",
]

#: The quantity the paper's percentages are read as: ``A/B - 1`` (key of :func:`~.metrics.improvement`).
READING = "ratio"
#: Relative tolerance on the paper's figure: a quarter of it.
TOLERANCE = 0.25
#: The one metric of the verdicts: RMS of the joint-error norm over the whole run [rad].
CLAIM_METRIC = "joint_rms"
#: The metrics shown beside the verdict, as information. The whole-run maxima ``joint_max``
#: and ``ee_max_mm`` are left out: in Section 4 both equal the 0.1-rad start offset of Eq. 62
#: for every controller, so their ratio is 0 by construction; their values after the
#: transient take their place.
INFO_METRICS = (
    "joint_rms",
    "joint_rms_after_0.2s",
    "joint_iae",
    "joint_max_after_0.2s",
    "ee_rms_mm",
    "ee_max_mm_after_0.2s",
)
#: The coarsest output step [s] at which a verdict is given. The metrics integrate the output
#: samples; the fastest closed-loop time constant of the gains of Eq. 65 is 1/80 s = 12.5 ms.
#: For the continuous readings of Eq. 61 the claim values at 0.01 s and at 0.001 s agree to
#: 0.1 %; the printed reading jumps at t = 0.5 s, and there the metrics converge only in
#: proportion to the step.
VERDICT_MAX_DT = 0.01

REPRODUCED = "reproduced"
QUALITATIVE = "qualitatively only"
NOT_REPRODUCED = "not reproduced"
NOT_ASSESSED = "not assessed"

#: Slack of the tolerance edge, relative, for the rounding of the two numbers compared.
_EDGE = 1e-12


def relative_gap(paper_value: float, ours: float) -> float:
    """``|ours - paper| / |paper|``: the smallest relative tolerance at which ``ours`` counts.

    Parameters
    ----------
    paper_value : float
        The paper's figure as a fraction (``2.89`` for "289 %"), not zero.
    ours : float
        Our value of the same quantity (``inf`` or ``nan`` give ``nan``).

    Returns
    -------
    float
        The relative gap, ``nan`` where ``ours`` is not finite.

    Examples
    --------
    >>> round(relative_gap(2.89, 3.472), 3)
    0.201
    """
    paper = as_float(paper_value, "paper_value")
    if paper == 0.0:
        raise ValueError("paper_value must not be 0 (a relative tolerance needs a scale)")
    ours = float(ours)
    return abs(ours - paper) / abs(paper) if math.isfinite(ours) else math.nan


def verdict(paper_value: float, ours: float, tolerance: float = TOLERANCE) -> str:
    """The verdict on one claim: ``ours`` (the ratio ``A/B - 1``) against the paper's figure.

    Parameters
    ----------
    paper_value : float
        The paper's improvement as a fraction (``2.89`` for "289 %"), not zero.
    ours : float
        Our value on the paper's reading (:data:`READING`).
    tolerance : float, optional
        Relative tolerance (default :data:`TOLERANCE`).

    Returns
    -------
    str
        :data:`REPRODUCED` when ``|ours - paper| <= tolerance * |paper|``; else
        :data:`QUALITATIVE` when ``ours`` has the paper's sign; else :data:`NOT_REPRODUCED`;
        :data:`NOT_ASSESSED` when ``ours`` is not finite.

    Examples
    --------
    >>> verdict(2.89, 3.472)
    'reproduced'
    >>> verdict(0.07, 0.777)
    'qualitatively only'
    >>> verdict(0.085, -0.017)
    'not reproduced'
    """
    tolerance = as_positive(tolerance, "tolerance")
    gap = relative_gap(paper_value, ours)
    if math.isnan(gap):
        return NOT_ASSESSED
    if gap <= tolerance * (1.0 + _EDGE):
        return REPRODUCED
    return QUALITATIVE if float(ours) * float(paper_value) > 0 else NOT_REPRODUCED


#: Columns of ``sweep.csv`` before the per-metric ones.
SWEEP_COLUMNS = (
    "eq61",
    "claim",
    "baseline",
    "controller",
    "lambda_scale",
    "gamma_scale",
    "paper_pct",
    "metric",
    "ratio_pct",
    "reduction_pct",
    "verdict",
)


def _csv_number(value: Any) -> str:
    """A finite number in full precision, ``n/a`` for anything else (None, nan, inf)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
        return repr(float(value))
    return "n/a"


def _sweep_record(row: Mapping[str, Any]) -> list[str]:
    """One CSV record of one sweep row (see :func:`write_sweep_csv`)."""
    primary = row["compare"][CLAIM_METRIC]
    head = [
        row["eq61"],
        row["claim"],
        row["baseline"],
        row["controller"],
        _csv_number(row["lambda_scale"]),
        _csv_number(row.get("gamma_scale")),
        _csv_number(round(100.0 * row["paper_value"], 9)),
        CLAIM_METRIC,
        _csv_number(100.0 * primary[READING]),
        _csv_number(100.0 * primary["reduction"]),
        row["verdict"],
    ]
    tail = []
    for name in METRIC_NAMES:
        c = row["compare"].get(name, {})
        tail += [
            _csv_number(row["metrics_a"].get(name)),
            _csv_number(row["metrics_b"].get(name)),
            _csv_number(100.0 * c["ratio"] if "ratio" in c else None),
            _csv_number(100.0 * c["reduction"] if "reduction" in c else None),
        ]
    return head + tail


def write_sweep_csv(path: str | Path, rows: Sequence[Mapping[str, Any]]) -> Path:
    """Write the gain sweep as CSV: one record per Eq. 61 reading, claim and gain set.

    Parameters
    ----------
    path : str or Path
        Output file, replaced whole.
    rows : sequence of Mapping
        Each with ``"eq61"``, ``"claim"`` (its key), ``"baseline"``, ``"controller"``,
        ``"lambda_scale"``, ``"gamma_scale"`` (None where the law has no Γ), ``"paper_value"``
        (a fraction), ``"verdict"``, ``"metrics_a"`` and ``"metrics_b"`` (``{metric: value}`` of A
        and B) and ``"compare"`` (``{metric: {"ratio", "reduction"}}``).

    Returns
    -------
    Path
        The file: the columns :data:`SWEEP_COLUMNS`, then ``<metric>_A``, ``<metric>_B``,
        ``<metric>_ratio_pct`` and ``<metric>_reduction_pct`` for every metric of
        :data:`~casadi_manip.report.metrics.METRIC_NAMES` (A, B in the metric's unit, percentages
        in %); every number is finite or ``n/a``.
    """
    header = list(SWEEP_COLUMNS)
    for name in METRIC_NAMES:
        header += [f"{name}_A", f"{name}_B", f"{name}_ratio_pct", f"{name}_reduction_pct"]
    path = Path(path)
    with atomic_file(path) as tmp, open(tmp, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        writer.writerows(_sweep_record(row) for row in rows)
    return path
