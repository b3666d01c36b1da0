"""The runner of the hostile-input campaign: each case in a child process whose memory is capped
(restarted after a crash), its outcome (:data:`OUTCOMES`) and the table of counts."""

from __future__ import annotations

import atexit
import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import warnings
from collections import Counter
from typing import Any

import numpy as np

from .cases import AREAS_VARIABLE, ROOT, Case, all_cases

OUTCOMES = ("clear", "valid", "unclear", "silent", "crash")
#: Memory cap of the child process [bytes]: an unchecked allocation fails fast.
MEMORY_CAP = 6 * 2**30


# ------------------------------------------------------------------------- the runner
def _finite(value: Any) -> bool:
    if value is None or isinstance(value, (str, bool)):
        return True
    if isinstance(value, dict):
        return all(_finite(v) for v in value.values())
    if isinstance(value, (list, tuple)):
        return all(_finite(v) for v in value)
    if dataclasses.is_dataclass(value):
        return all(_finite(getattr(value, f.name)) for f in dataclasses.fields(value))
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return True
    return bool(np.all(np.isfinite(arr)))


def classify(case: Case) -> tuple[str, str]:
    """Run one case in this process: ``(outcome, detail)``."""
    from casadi_manip import RunError

    def alarm(signum, frame):
        raise TimeoutError(f"no answer in {case.timeout} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(case.timeout)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = case.call()
    except (ValueError, RunError) as exc:  # RunError: a solver that failed, a lost cluster
        text = str(exc)
        if case.expect == "valid":
            return "unclear", f"valid input refused: {text[:200]}"
        if "Traceback" in text:
            return "unclear", text[-200:]
        if case.names and not any(n in text for n in case.names):
            return "unclear", f"message does not name {case.names}: {text[:200]}"
        return "clear", text[:200]
    except Exception as exc:  # noqa: BLE001 -- any other exception is what the campaign counts
        return "unclear", f"{type(exc).__name__}: {str(exc)[:200]}"
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    if case.expect == "error":
        return "silent", f"returned instead of refusing: {repr(result)[:120]}"
    if not _finite(result):
        return "silent", "returned NaN or inf"
    return "valid", ""


def _child(start: int) -> None:
    """Run the cases from ``start`` on, one JSON line each (flushed before the next)."""
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP, MEMORY_CAP))
    # A command that wrongly accepts its input writes its outputs into a scratch folder.
    scratch = tempfile.mkdtemp(prefix="hostile-campaign-")
    atexit.register(shutil.rmtree, scratch, True)
    os.chdir(scratch)
    cases = all_cases()
    for i in range(start, len(cases)):
        print(json.dumps({"i": i, "started": True}), flush=True)
        t0 = time.perf_counter()
        outcome, detail = classify(cases[i])
        print(
            json.dumps({"i": i, "outcome": outcome, "detail": detail, "seconds": time.perf_counter() - t0}),
            flush=True,
        )


def run_campaign() -> list[dict]:
    """Every case, each in a child process that is restarted after a crash; one record
    per case: ``id``, ``area``, ``outcome``, ``detail``."""
    cases = all_cases()
    records: dict[int, dict] = {}
    start = 0
    while start < len(cases):
        proc = subprocess.run(
            [sys.executable, "-m", "tools.hostile_campaign", "--child", str(start)],
            capture_output=True,
            text=True,
            check=False,
            cwd=ROOT,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
        )
        started = None
        for line in proc.stdout.splitlines():
            try:
                msg = json.loads(line)
            except json.JSONDecodeError:
                continue
            if msg.get("started"):
                started = msg["i"]
            else:
                records[msg["i"]] = {k: msg[k] for k in ("outcome", "detail", "seconds")}
        if started is None or (started in records and len(records) == len(cases)):
            if started is None:
                raise RuntimeError(
                    f"the campaign's child process failed before its first case:\n{proc.stderr}"
                )
            break
        if started not in records:
            records[started] = {
                "outcome": "crash",
                "detail": f"exit {proc.returncode}: {proc.stderr[-200:]}",
                "seconds": float("nan"),
            }
        start = started + 1
    return [{"id": c.id, "area": c.area, **records[i]} for i, c in enumerate(cases)]


def summary(records: list[dict]) -> str:
    """A table of counts: one row per area, one column per outcome, and the totals."""
    areas = sorted({r["area"] for r in records})
    counts = Counter((r["area"], r["outcome"]) for r in records)
    head = f"{'area':20s}" + "".join(f"{o:>9s}" for o in OUTCOMES) + f"{'total':>9s}"
    lines = [head]
    for area in areas:
        row = [counts[(area, o)] for o in OUTCOMES]
        lines.append(f"{area:20s}" + "".join(f"{c:9d}" for c in row) + f"{sum(row):9d}")
    total = [sum(counts[(a, o)] for a in areas) for o in OUTCOMES]
    lines.append(f"{'all':20s}" + "".join(f"{c:9d}" for c in total) + f"{sum(total):9d}")
    errors = total[0] + total[2]
    if errors:
        lines.append(f"clear errors: {total[0]} of {errors} refused inputs ({100 * total[0] / errors:.1f} %)")
    return "\n".join(lines)


#: Where the counts of the last campaign run inside the test suite are printed.
_REPORTED: list[str] = []


def report(records: list[dict]) -> None:
    """Keep the summary of ``records`` for the end of the test session (tests/conftest.py
    prints it after the test results)."""
    _REPORTED.append(summary(records))


def main(argv: list[str]) -> int:
    if argv[:1] == ["--child"]:
        _child(int(argv[1]))
        return 0
    if "--area" in argv:
        os.environ[AREAS_VARIABLE] = argv[argv.index("--area") + 1]
    t0 = time.perf_counter()
    records = run_campaign()
    print(summary(records))
    print(f"{len(records)} cases in {time.perf_counter() - t0:.0f} s")
    if "--list" in argv:
        for r in records:
            if r["outcome"] not in ("clear", "valid"):
                print(f"{r['outcome']:8s} {r['id']}: {r['detail']}")
    return 0
