"""``casadi-manip optimize`` from a cold start (issue 19, item 3): the default 0.3 rad move of a
robot of ``tests/data/robots``, timed as a user runs it.

Each run is a fresh process ``python -m casadi_manip.cli optimize --robot FILE [--tool LINK]``
with the command's defaults (Python start, URDF, the model's Functions, the problem's
derivatives and the IPOPT solve all count).  For each robot: the wall time, IPOPT's status and
iterations, ``T``, and the peak ``|qd|`` of each joint against its URDF velocity limit.
``--baseline DIR`` runs the same command a second time with ``DIR`` first on ``PYTHONPATH``: a
folder holding another version of the package (``git archive <commit> casadi_manip | tar -x -C
DIR``), to compare against.  ``python -m benchmarks.optimize [--robot panda|ur5|kinova]
[--baseline DIR] [--out FILE]``; not part of :mod:`benchmarks.runner` (a run takes minutes).

Measured on 2 shared cores (Panda, ``--tool panda_hand``): 10.3 s on a quiet machine and 17.9 s
under a load of 2, 25 iterations, T = 0.2058 s with every arm joint at its velocity limit
(2.175 or 2.61 rad/s); the version before gh-19 (N = 50, 5 ms substeps, IPOPT's ``tol`` 1e-8,
no velocity limits) 74 s quiet and 110 s under the same load, 60 iterations, T = 0.1748 s with
peaks of 6.8 to 78.7 rad/s.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROBOTS = Path(__file__).resolve().parent.parent / "tests" / "data" / "robots"
#: name -> (URDF, tool link or None)
CASES = {
    "panda": (ROBOTS / "panda.urdf", "panda_hand"),
    "ur5": (ROBOTS / "ur5_robot.urdf", "tool0"),
    "kinova": (ROBOTS / "kinova.urdf", None),
}


def run(urdf: Path, tool: str | None, baseline: Path | None = None) -> dict:
    """One cold run of ``casadi-manip optimize`` on ``urdf``: wall time, status, iterations, ``T``,
    peak ``|qd|`` per joint and the velocity limits (``inf`` for none); ``baseline`` puts another
    package first on ``PYTHONPATH``."""
    env = dict(os.environ)
    if baseline is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(baseline), env.get("PYTHONPATH", "")])
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "opt"
        argv = [sys.executable, "-m", "casadi_manip.cli", "optimize", "--robot", str(urdf), "--out", str(out)]
        argv += ["--tool", tool] if tool else []
        start = time.perf_counter()
        subprocess.run(argv, check=False, capture_output=True, text=True, timeout=3600, env=env, cwd=tmp)
        wall = time.perf_counter() - start
        data = json.loads((out / "result.json").read_text())
    limit = data.get("velocity_limit") or [None] * len(data["joint_names"])
    return {
        "wall_s": wall,
        "status": data["status"],
        "iterations": data["iterations"],
        "T": data["T"],
        "peak_qd": np.abs(data["qd"]).max(axis=0).tolist(),
        "velocity_limit": [np.inf if v is None else v for v in limit],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.optimize", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--robot", choices=sorted(CASES), action="append", help="default: panda")
    parser.add_argument(
        "--baseline", metavar="DIR", help="a folder with another casadi_manip package to compare"
    )
    parser.add_argument("--out", help="JSON file for the measurements")
    args = parser.parse_args(argv)
    results = []
    for name in args.robot or ["panda"]:
        urdf, tool = CASES[name]
        m = {"robot": name, "now": run(urdf, tool)}
        if args.baseline:
            m["baseline"] = run(urdf, tool, Path(args.baseline).resolve())
        results.append(m)
        for when in [k for k in ("now", "baseline") if k in m]:
            r = m[when]
            ratio = ", ".join(
                f"{p:.3g}/{v:g}" for p, v in zip(r["peak_qd"], r["velocity_limit"], strict=True)
            )
            print(
                f"{name:7s} {when:6s} {r['wall_s']:6.1f} s  {r['status']}, {r['iterations']} iterations, "
                f"T = {r['T']:.4f} s; peak |qd| / limit [rad/s or m/s]: {ratio}"
            )
    if args.out:
        Path(args.out).write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
