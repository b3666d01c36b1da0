"""Reporting of Section 4: tracking metrics, the figures (Figs. 2-16) and ``report.md``."""

from .figures import (
    distributions,
    force_estimate,
    joint_comparison,
    kinematic_check,
    plot_signals,
    tool_comparison,
    torque_comparison,
    workspace_path,
)
from .markdown import is_reproduced, write_report
from .metrics import METRIC_NAMES, compare, compute_metrics, improvement

__all__ = [
    "METRIC_NAMES",
    "compare",
    "compute_metrics",
    "distributions",
    "force_estimate",
    "improvement",
    "is_reproduced",
    "joint_comparison",
    "kinematic_check",
    "plot_signals",
    "tool_comparison",
    "torque_comparison",
    "workspace_path",
    "write_report",
]
