"""``python -m benchmarks.rti_against``: the generated RTI step of the UR5 timed against another
build of it in one C program, call after call, so that a change of the machine's speed moves both.

The steps' inputs are recorded once with this tree (:class:`~casadi_manip.optimal.RTI`,
``R = 1e-2``, 100 Hz): a 1-s swing of 0.3 rad around home from 0.02 rad off (tracking: no
torque limit active) and 1 s holding home from 0.3 rad off on every joint (the first steps
saturated: the active-set iterations run).  Each build generates ``nmpc_rti_step`` for the
same problem and compiles it as a shared library; the C program loads both and, over
``--passes`` passes (after an untimed one), calls ours then theirs on every record.  It prints
the median over the steps of each step's median over the passes, for tracking and for the
saturated run, the slowest saturated step, and their ratios (theirs over ours), and the largest
difference between the torques the two apply.

``--against TREE`` is another source tree, e.g. an earlier commit: ``git worktree add
../before COMMIT`` (its public API builds the step: ``RTI(robot, horizon=H, R=1e-2)``);
without it, this tree against itself.  ``--flags`` and ``--against-flags`` are the compiler
flags of each (default :data:`~casadi_manip.optimal.rti.DEFAULT_COMPILE_FLAGS`' ``-O2``), to
measure flags: ``--against-flags "-O3 -march=native"``.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from casadi_manip.codegen.compiler import find_compiler

_REPO = Path(__file__).resolve().parents[1]
UR5_URDF = _REPO / "tests" / "data" / "robots" / "ur5_robot.urdf"
DEFAULT_FLAGS = "-O2"
TRACKING_OFFSET, SATURATING_OFFSET = 0.02, 0.3  # [rad]

# Run with PYTHONPATH=TREE: only the public API, so that an earlier tree builds its own step.
_GENERATE = r"""
import sys, casadi as ca, casadi_manip as cm
from casadi_manip.optimal import RTI
urdf, horizon, folder = sys.argv[1], int(sys.argv[2]), sys.argv[3]
robot = cm.Robot.from_urdf(urdf, tool="tool0")
cg = ca.CodeGenerator("rti_step.c", {"with_header": False})
cg.add(RTI(robot, horizon=horizon, R=1e-2).interpreted["step"])
cg.generate(folder + "/")
"""

_HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
typedef long long casadi_int;
typedef int (*step_t)(const double**, double**, casadi_int*, double*, int);
typedef int (*work_t)(casadi_int*, casadi_int*, casadi_int*, casadi_int*);
static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}
/* harness OURS THEIRS RECORDS NX NW NREF NF NP NU K PASSES TIMES */
int main(int argc, char** argv) {
  int NX = atoi(argv[4]), NW = atoi(argv[5]), NREF = atoi(argv[6]), NF = atoi(argv[7]);
  int NP = atoi(argv[8]), NU = atoi(argv[9]), K = atoi(argv[10]), PASSES = atoi(argv[11]);
  int rec = NX + NW + NREF + NF + NP, l, p, k;
  double *data = malloc(sizeof(double) * rec * K), *times = malloc(sizeof(double) * 2 * PASSES * K);
  double *u0 = malloc(sizeof(double) * 2 * NU * K), *w_next = malloc(sizeof(double) * NW), status, iterations;
  step_t step[2]; double* w[2]; casadi_int* iw[2]; const double** arg[2]; double** res[2];
  FILE* f = fopen(argv[3], "rb");
  if (argc != 13 || !f || fread(data, sizeof(double), rec * K, f) != (size_t)(rec * K)) return 2;
  fclose(f);
  for (l = 0; l < 2; ++l) {
    casadi_int sz_arg, sz_res, sz_iw, sz_w;
    void* lib = dlopen(argv[1 + l], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 3; }
    step[l] = (step_t)dlsym(lib, "nmpc_rti_step");
    ((work_t)dlsym(lib, "nmpc_rti_step_work"))(&sz_arg, &sz_res, &sz_iw, &sz_w);
    w[l] = malloc(sizeof(double) * (sz_w + 1));
    iw[l] = malloc(sizeof(casadi_int) * (sz_iw + 1));
    arg[l] = malloc(sizeof(double*) * (sz_arg + 5));
    res[l] = malloc(sizeof(double*) * (sz_res + 4));
  }
  for (p = 0; p <= PASSES; ++p)
    for (k = 0; k < K; ++k)
      for (l = 0; l < 2; ++l) {
        double* d = data + (size_t)rec * k;
        double t0;
        arg[l][0] = d; arg[l][1] = d + NX; arg[l][2] = d + NX + NW; arg[l][3] = d + NX + NW + NREF;
        arg[l][4] = d + NX + NW + NREF + NF;
        res[l][0] = u0 + ((size_t)l * K + k) * NU; res[l][1] = w_next; res[l][2] = &status; res[l][3] = &iterations;
        t0 = now();
        step[l](arg[l], res[l], iw[l], w[l], 0);
        if (p > 0) times[((size_t)l * PASSES + (p - 1)) * K + k] = now() - t0;
      }
  f = fopen(argv[12], "wb");
  fwrite(times, sizeof(double), 2 * PASSES * K, f);
  fwrite(u0, sizeof(double), 2 * NU * K, f);
  fclose(f);
  return 0;
}
"""


def _records(horizon: int, path: Path) -> dict:
    """Record the steps' inputs with this tree into ``path``; their sizes."""
    import casadi_manip as cm
    from casadi_manip.optimal import RTI, simulate_rti
    from casadi_manip.simulate.signals import home_reference

    robot = cm.Robot.from_urdf(UR5_URDF, tool="tool0")
    rti = RTI(robot, horizon=horizon, R=1e-2, record=True)
    swing = home_reference(robot, 0.3, 1.0)
    simulate_rti(
        robot, swing, None, estimator="none", t_final=1.0, q0=robot.q_home + TRACKING_OFFSET, rti=rti
    )
    tracking = len(rti.records)
    rti.reset()
    hold = home_reference(robot, 0.0)
    simulate_rti(
        robot, hold, None, estimator="none", t_final=1.0, q0=robot.q_home + SATURATING_OFFSET, rti=rti
    )
    records = rti.records
    np.concatenate(
        [np.concatenate([x, w, ref.ravel(order="F"), F, p]) for x, w, ref, F, p in records]
    ).tofile(path)
    return {
        "NX": rti.n_x,
        "NW": rti.n_w,
        "NREF": rti.n_x * (horizon + 1),
        "NF": robot.n_wrench,
        "NP": robot.n_params,
        "NU": rti.n_u,
        "K": len(records),
        "tracking": tracking,
    }


def _library(tree: Path, horizon: int, flags: str, folder: Path) -> Path:
    """The step of ``tree`` generated and compiled with ``flags`` into ``folder``."""
    folder.mkdir(parents=True)
    env = {**os.environ, "PYTHONPATH": str(tree)}
    subprocess.run(
        [sys.executable, "-c", _GENERATE, str(UR5_URDF), str(horizon), str(folder)],
        env=env,
        cwd=tree,
        check=True,
        capture_output=True,
    )
    lib = folder / "rti_step.so"
    cmd = [
        find_compiler(),
        *shlex.split(flags),
        "-fPIC",
        "-shared",
        "-o",
        str(lib),
        str(folder / "rti_step.c"),
        "-lm",
    ]
    subprocess.run(cmd, check=True, capture_output=True)
    return lib


def measure(horizon: int, against: Path, flags: str, against_flags: str, passes: int) -> dict:
    """Per-step medians [s] of ours and theirs, ``{"ours", "theirs"}`` -> ``(K,)``, and the sizes."""
    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp)
        sizes = _records(horizon, tmp_path / "records.bin")
        ours = _library(_REPO, horizon, flags, tmp_path / "ours")
        theirs = _library(against, horizon, against_flags, tmp_path / "theirs")
        (tmp_path / "harness.c").write_text(_HARNESS)
        exe = tmp_path / "harness"
        subprocess.run(
            [find_compiler(), "-O2", "-std=c99", "-o", str(exe), str(tmp_path / "harness.c"), "-ldl"],
            check=True,
            capture_output=True,
        )
        keys = ("NX", "NW", "NREF", "NF", "NP", "NU", "K")
        argv = [str(exe), str(ours), str(theirs), str(tmp_path / "records.bin")]
        argv += [str(sizes[k]) for k in keys] + [str(passes), str(tmp_path / "times.bin")]
        subprocess.run(argv, check=True)
        raw = np.fromfile(tmp_path / "times.bin")
    n_times = 2 * passes * sizes["K"]
    per_step = np.median(raw[:n_times].reshape(2, passes, sizes["K"]), axis=1)
    u0 = raw[n_times:].reshape(2, sizes["K"], sizes["NU"])
    return {
        "ours": per_step[0],
        "theirs": per_step[1],
        "tracking": sizes["tracking"],
        "torque_difference": float(np.abs(u0[0] - u0[1]).max()),
    }


def summary(m: dict) -> dict:
    """Medians and the slowest saturated step [s], ours and theirs."""
    out: dict = {"torque_difference": m["torque_difference"]}
    for who in ("ours", "theirs"):
        track, sat = m[who][: m["tracking"]], m[who][m["tracking"] :]
        out[who] = {
            "tracking_median": float(np.median(track)),
            "saturated_median": float(np.median(sat)),
            "saturated_max": float(sat.max()),
        }
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.rti_against", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--against", type=Path, default=_REPO, metavar="TREE", help="the other source tree")
    parser.add_argument(
        "--flags", default=DEFAULT_FLAGS, help=f"our compiler flags (default {DEFAULT_FLAGS!r})"
    )
    parser.add_argument("--against-flags", default=DEFAULT_FLAGS, help="theirs (default the same)")
    parser.add_argument("--horizons", type=int, nargs="+", default=[10, 20])
    parser.add_argument("--passes", type=int, default=7)
    parser.add_argument("--out", type=Path, help="JSON file for the medians")
    args = parser.parse_args(argv)
    print(f"ours: this tree, {args.flags!r}; theirs: {args.against}, {args.against_flags!r}")
    print(f"load average at the start: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    results = {}
    for horizon in args.horizons:
        s = summary(measure(horizon, args.against.resolve(), args.flags, args.against_flags, args.passes))
        results[horizon] = s
        for key, label in (
            ("tracking_median", "tracking, median step"),
            ("saturated_median", f"from {SATURATING_OFFSET} rad off, median step"),
            ("saturated_max", f"from {SATURATING_OFFSET} rad off, slowest step"),
        ):
            ours, theirs = s["ours"][key], s["theirs"][key]
            print(
                f"N = {horizon:2d}, {label:32s} ours {1e6 * ours:8.1f} us  theirs {1e6 * theirs:8.1f} us"
                f"  theirs / ours {theirs / ours:5.2f}"
            )
        print(
            f"N = {horizon:2d}, the largest difference of the applied torques: {s['torque_difference']:.2e} N m"
        )
        worst = s["ours"]["saturated_max"] / s["ours"]["tracking_median"]
        print(f"N = {horizon:2d}, ours: slowest saturated step / tracking median {worst:.2f}")
    print(f"load average at the end: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    if args.out:
        args.out.write_text(json.dumps({str(k): v for k, v in results.items()}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
