"""Timing helpers: medians over repeats, so that a shared, noisy machine still gives stable ratios."""

from __future__ import annotations

import os
import statistics
import time
from collections.abc import Callable


def per_call_seconds(fn: Callable[[], object], number: int, repeats: int = 7) -> float:
    """Median over ``repeats`` of the mean time of ``number`` calls of ``fn``."""
    fn()  # warm up (first-call work, caches)
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(number):
            fn()
        samples.append((time.perf_counter() - start) / number)
    return statistics.median(samples)


def once_seconds(fn: Callable[[], object], repeats: int = 5) -> float:
    """Median wall time of ``repeats`` single calls of ``fn`` (after one warm-up)."""
    return per_call_seconds(fn, 1, repeats)


def load_average() -> tuple[float, float, float] | None:
    """The machine's load averages (1, 5, 15 minutes), or ``None`` where the system has none."""
    return os.getloadavg() if hasattr(os, "getloadavg") else None


def print_load(start: tuple[float, float, float] | None) -> None:
    """Print the 1-minute load average at ``start`` (:func:`load_average`) and now, and the cores."""
    end = load_average()
    if start is not None and end is not None:
        print(f"load average: {start[0]:.2f} at the start, {end[0]:.2f} at the end; {os.cpu_count()} cpus")
