"""``python -m benchmarks.bundle_make``: how long ``make`` of a deployment bundle takes, and what
its control step costs, with the closed-loop step as four calls of one stage Function (what
``casadi-manip codegen`` writes for a loop of more than ``ClosedLoop.INLINE_STEP_MAX``
operations) against the same step inlined (one expression of the four stages, the baseline).

The robots: Baxter (``tests/data/robots/baxter.urdf``, a 19-joint tree: 17 coordinates and two
mimic fingers; issue 22's target: ``make`` at most 60 s) and the UR5, with the default adaptive
law.  Each bundle is written into a fresh folder, ``make`` runs with the bundle's own flags
(``-O3``), timed (wall and the compiler's CPU time and peak memory, from its children's
resource usage), then ``./timing`` prints the median of 20,000 calls of the controller and of
one closed-loop step; the two bundles of a robot are built and timed in interleaved rounds.

Usage: ``python -m benchmarks.bundle_make [--robots baxter ur5] [--rounds 2]``.
"""

from __future__ import annotations

import argparse
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi_manip as cm
from casadi_manip.codegen.bundle import write_bundle
from casadi_manip.simulate.closed_loop import ClosedLoop

from .timing import load_average, print_load

_REPO = Path(__file__).resolve().parents[1]
ROBOTS = {
    "baxter": _REPO / "tests" / "data" / "robots" / "baxter.urdf",
    "ur5": _REPO / "tests" / "data" / "robots" / "ur5_robot.urdf",
}
TARGET = 60.0  #: seconds of make for the 19-joint tree, at most (issue 22)
_TIMING = re.compile(r"^(\w+)\s+median\s+([0-9.]+) us", re.MULTILINE)


def _bundle(robot, folder: Path, inline: bool) -> None:
    """Write the bundle of ``robot`` into ``folder``; ``inline``: the step as one expression."""
    saved = ClosedLoop.INLINE_STEP_MAX
    ClosedLoop.INLINE_STEP_MAX = 10**12 if inline else saved
    try:
        write_bundle(folder, robot)
    finally:
        ClosedLoop.INLINE_STEP_MAX = saved


def _make(folder: Path) -> dict:
    """``make`` then ``make timing`` in ``folder``: wall and compiler seconds, peak memory, the C
    size and the medians ``./timing`` prints [us]."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(["make", "-s", "-C", str(folder)], check=True, capture_output=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(["make", "-s", "-C", str(folder), "timing"], check=True, capture_output=True)
    out = subprocess.run([str(folder / "timing")], check=True, capture_output=True, text=True).stdout
    return {
        "make_s": wall,
        "cc_s": (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime),
        "cc_peak_mb": after.ru_maxrss / 1024,  # the largest child so far (this run's compiler or an earlier)
        "c_mb": (folder / "casadi_manip_bundle.c").stat().st_size / 1e6,
        "us": {name: float(v) for name, v in _TIMING.findall(out)},
    }


def run(robots: list[str], rounds: int) -> list[dict]:
    rows = []
    for name in robots:
        robot = cm.Robot.from_urdf(ROBOTS[name])
        samples: dict[str, list[dict]] = {"calls": [], "inline": []}
        with tempfile.TemporaryDirectory(prefix="bundle_make-") as tmp:
            for k in range(rounds):
                order = ("calls", "inline") if k % 2 == 0 else ("inline", "calls")
                for kind in order:
                    folder = Path(tmp) / f"{kind}{k}"
                    _bundle(robot, folder, inline=kind == "inline")
                    samples[kind].append(_make(folder))
        row = {"robot": name, "joints": len(robot.joints), "dof": robot.n_dof}
        for kind, runs in samples.items():
            row[kind] = {
                "make_s": statistics.median(r["make_s"] for r in runs),
                "cc_s": statistics.median(r["cc_s"] for r in runs),
                "c_mb": runs[0]["c_mb"],
                "us": {f: statistics.median(r["us"][f] for r in runs) for f in runs[0]["us"]},
            }
        rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", choices=sorted(ROBOTS), default=["baxter", "ur5"])
    parser.add_argument("--rounds", type=int, default=2, help="interleaved builds of each bundle (default 2)")
    args = parser.parse_args(argv)
    load = load_average()
    rows = run(args.robots, args.rounds)
    print(f"{'robot':8s} {'step':7s} {'C':>8s} {'make':>8s} {'cc CPU':>8s}  per call (median, ./timing)")
    for row in rows:
        for kind in ("calls", "inline"):
            r = row[kind]
            calls = ", ".join(f"{f} {v:.2f} us" for f, v in r["us"].items())
            print(
                f"{row['robot']:8s} {kind:7s} {r['c_mb']:6.2f}MB {r['make_s']:7.1f}s {r['cc_s']:7.1f}s  {calls}"
            )
        c, i = row["calls"], row["inline"]
        step = "closed_loop_step"
        verdict = ""
        if row["robot"] == "baxter":
            verdict = f"  [target make <= {TARGET:g} s: {'met' if c['make_s'] <= TARGET else 'MISSED'}]"
        print(
            f"{row['robot']:8s} calls / inline: make {c['make_s'] / i['make_s']:.2f}, "
            f"{step} {c['us'][step] / i['us'][step]:.2f}{verdict}"
        )
    print_load(load)
    return 0


if __name__ == "__main__":
    sys.exit(main())
