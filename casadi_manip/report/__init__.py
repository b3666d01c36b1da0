"""Reporting of Section 4: tracking metrics, the verdicts on the paper's claims, the figures
(Figs. 2-16, tracking errors, the gain-sweep heat map, all of them in one PDF) and ``report.md``."""

from . import markdown, plots, style
from .claims import (
    CLAIM_METRIC,
    NOT_ASSESSED,
    NOT_REPRODUCED,
    QUALITATIVE,
    READING,
    REPRODUCED,
    TOLERANCE,
    VERDICT_MAX_DT,
    relative_gap,
    verdict,
    write_sweep_csv,
)
from .figures import (
    distributions,
    figure_book,
    force_estimate,
    joint_comparison,
    kinematic_check,
    plot_signals,
    sweep_heatmap,
    tool_comparison,
    torque_comparison,
    tracking_errors,
    workspace_path,
)
from .markdown import write_report
from .metrics import METRIC_NAMES, compare, compute_metrics, improvement
from .plots import move_figure, simulation_figure

__all__ = [
    "CLAIM_METRIC",
    "METRIC_NAMES",
    "NOT_ASSESSED",
    "NOT_REPRODUCED",
    "QUALITATIVE",
    "READING",
    "REPRODUCED",
    "TOLERANCE",
    "VERDICT_MAX_DT",
    "compare",
    "compute_metrics",
    "distributions",
    "figure_book",
    "force_estimate",
    "improvement",
    "joint_comparison",
    "kinematic_check",
    "markdown",
    "move_figure",
    "plot_signals",
    "plots",
    "relative_gap",
    "simulation_figure",
    "style",
    "sweep_heatmap",
    "tool_comparison",
    "torque_comparison",
    "tracking_errors",
    "verdict",
    "workspace_path",
    "write_report",
    "write_sweep_csv",
]
