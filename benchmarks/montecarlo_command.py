"""``python -m benchmarks.montecarlo_command``: the wall time of the whole command
``casadi-manip montecarlo --runs 2000`` (10,000 closed-loop 1-s runs), warm: imports,
building the rollouts, loading them from the compilation cache, the runs, the statistics,
the figures and the files, each run in a fresh process (issue 22's target: at most 8 s).

A first run fills the caches (the compiled rollouts in ``CASADI_MANIP_CACHE`` or the
default cache, and Python's bytecode, written even where ``PYTHONDONTWRITEBYTECODE`` is set)
and is not counted; then ``--repeats`` runs (default 5) give the median.  ``--against TREE`` also
times the command of another source tree (a copy of an earlier commit, for example
``git archive COMMIT | tar -x -C TREE``) in interleaved rounds, ours then theirs, so that a
change of the machine's load moves both, and checks that both write the same
``summary.json`` (bar ``simulation_seconds``, the only entry that is a time) and the same
``report.md`` (bar its timing sentence).  Each run prints its wall time, its CPU time (user
and system, all threads) and the load average: on shared cores the wall time moves with the
load, the CPU time less.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET = 8.0  #: seconds, at most (issue 22)
_REPO = Path(__file__).resolve().parents[1]
_TIMING = re.compile(r"[0-9.]+ s of simulation: [0-9]+ runs/s")


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def run_once(tree: Path, out: Path, runs: int, seed: int) -> tuple[float, float]:
    """``(wall, CPU)`` seconds of one ``python -m casadi_manip.cli montecarlo`` of source ``tree``
    into ``out``; CPU is the user and system time of the process, on all its threads."""
    # Warm means Python's bytecode cache too: a tree whose modules are compiled on every run
    # (PYTHONDONTWRITEBYTECODE) spends a few tenths of a second on that.
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPATH"] = str(tree)
    argv = [sys.executable, "-m", "casadi_manip.cli", "montecarlo", "--runs", str(runs), "--seed", str(seed)]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run([*argv, "--out", str(out)], env=env, cwd=tree, check=True, capture_output=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def outputs(out: Path) -> tuple[dict, str]:
    """``summary.json`` without its time and ``report.md`` without its timing sentence."""
    summary = json.loads((out / "summary.json").read_text())
    summary.pop("simulation_seconds")
    return summary, _TIMING.sub("", (out / "report.md").read_text())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.montecarlo_command", description=__doc__)
    parser.add_argument("--runs", type=int, default=2000, help="draws (each with every controller)")
    parser.add_argument("--seed", type=int, default=0, help="random seed")
    parser.add_argument("--repeats", type=int, default=5, help="timed runs of each tree")
    parser.add_argument("--against", type=Path, metavar="TREE", help="another source tree, timed interleaved")
    args = parser.parse_args(argv)
    trees = {"this tree": _REPO}
    if args.against is not None:
        trees["against"] = args.against.resolve()
    times: dict[str, list[tuple[float, float]]] = {label: [] for label in trees}
    with tempfile.TemporaryDirectory(prefix="mc-command-") as tmp:
        for label, tree in trees.items():
            wall, _ = run_once(tree, Path(tmp) / label.replace(" ", "_"), args.runs, args.seed)
            print(f"{label}: warm-up {wall:.2f} s (fills the cache), load {_load()}", flush=True)
        for k in range(args.repeats):
            for label, tree in trees.items():
                wall, cpu = run_once(tree, Path(tmp) / label.replace(" ", "_"), args.runs, args.seed)
                times[label].append((wall, cpu))
                print(f"{label}: run {k + 1} {wall:.2f} s ({cpu:.2f} s CPU), load {_load()}", flush=True)
        if args.against is not None and outputs(Path(tmp) / "this_tree") != outputs(Path(tmp) / "against"):
            print("the two trees wrote different summaries or reports")
            return 1
    for label, values in times.items():
        median = statistics.median(wall for wall, _ in values)
        cpu = statistics.median(cpu for _, cpu in values)
        met = "met" if median <= TARGET else "not met"
        print(
            f"{label}: median {median:.2f} s ({cpu:.2f} s CPU) of {len(values)} warm runs "
            f"[target <= {TARGET:g} s: {met}]"
        )
    if args.against is not None:
        print("same summary.json and report.md (bar the timing)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
