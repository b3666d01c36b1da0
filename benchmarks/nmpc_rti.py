"""The real-time-iteration NMPC (issue 10, item 3): its step timed in C, against IPOPT and SQP.

For the paper's robot (``MobileManipulator("consistent")``, Eq. 59 with the Eq. 64 pulse and
the adaptive estimate, 1 s) and the UR5 (``tests/data/robots/ur5_robot.urdf``, tool ``tool0``,
a swing of 0.3 rad around home from 0.02 rad off, no wrench, ``R = 1e-2``), horizon N = 10:

* today's NMPC in :func:`~casadi_manip.optimal.simulate_nmpc` with IPOPT and with SQP + qrqp
  (interpreted, converged), at 100 Hz: the per-step solve times measured there (Python side)
  and the RMS tracking error;
* the RTI in :func:`~casadi_manip.optimal.simulate_rti` on the same problem at 100 Hz (one SQP
  step per sample instead of a converged solve), and at 1 kHz (10 intervals of 1 ms, the LQR
  cost-to-go as terminal weight): RMS error, every step's inputs recorded; and at 100 Hz from
  0.3 rad off, a transient that saturates the torques (the qrqp branch);
* those recorded steps replayed in a C program that times each call of the generated
  ``nmpc_rti_step`` (and of ``nmpc_rti_preparation`` and ``nmpc_rti_feedback``) with
  ``clock_gettime`` -- after an untimed pass, ``repeats`` passes; the median of all calls, the
  99th percentile and the maximum over the steps of each step's median (the cost of the
  inputs, without the preemptions of a shared machine), and the 99th percentile of all calls
  -- and counts heap allocations (``-Wl,--wrap=malloc,calloc,realloc``) during them;
* the bounded worst case (issue 22, :func:`measure_cap`): the UR5 at N = 10 and N = 20 from
  0.3 rad off (1 s, the first steps saturated), with the default ``max_qp_iterations`` and with
  a cap never reached (:data:`UNCAPPED`): the median and the maximum step time in C over the run
  and their ratio (the issue's target: at most 3), the most QP iterations of a step and the
  capped steps; and, to show what the cap bounds, the slowest step from 0.6 rad off with
  alternating signs (0.3 s), where the QP needs more iterations than the default cap.

``python -m benchmarks.nmpc_rti --cap-only`` runs only the last.

``python -m benchmarks.nmpc_rti [--quick] [--robot paper|ur5|both] [--out FILE]`` prints the
table; the runner calls :func:`nmpc_rti` ``(robot, rows, quick)`` like its other suites, and
:func:`runner_targets` gives the entries of its ``TARGETS``.
Rows are ``(suite, case, value, unit, baseline, ratio)``; ratios are ``baseline / value`` (how
many times faster, or for errors how many times smaller).  The RMS errors are over the
samples of each loop (every 10 ms, or every 1 ms).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

import casadi_manip as cm
from casadi_manip.codegen.bundle import allocation_counter_c
from casadi_manip.codegen.compiler import find_compiler
from casadi_manip.codegen.generate import generate_c
from casadi_manip.optimal import RTI, simulate_nmpc, simulate_rti
from casadi_manip.optimal.rti import DEFAULT_COMPILE_FLAGS, DEFAULT_MAX_QP_ITERATIONS, QP_CAPPED
from casadi_manip.paper import eq59_reference, pulse_eq64
from casadi_manip.simulate.signals import home_reference

UR5_URDF = Path(__file__).resolve().parent.parent / "tests" / "data" / "robots" / "ur5_robot.urdf"
HORIZON = 10
#: [rad] the start offset on every joint of the saturating transient
STRESS_OFFSET = 0.3
#: Targets of the issue, per step of the RTI timed in C at N = 10; and the slowest step of a run
#: from STRESS_OFFSET rad off over its median, with the default cap (issue 22).
TARGETS = {"median": 0.5e-3, "p99": 1e-3, "max_over_median": 3.0}
#: The horizons of :func:`measure_cap`, and its cap that is never reached (at most 4 iterations
#: are needed from STRESS_OFFSET; from HARSH_OFFSET, 16 at N = 10 and 15 at N = 20).
CAP_HORIZONS = (10, 20)
UNCAPPED = 100
#: [rad] the start offset of the harsh transient of :func:`measure_cap`, signs alternating by joint
HARSH_OFFSET = 0.6

_MAIN = r"""
#define _POSIX_C_SOURCE 199309L
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "rti_bench.h"
#define NX @NX@
#define NW @NW@
#define NREF @NREF@
#define NP @NP@
#define NU @NU@
#define NQP @NQP@
#define NREC (NX + NW + NREF + 6 + NP)
#define K @K@
#define REPEATS @REPEATS@
@allocation_counter@
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }
static double rec[K][NREC], times[3][REPEATS][K], u_out[K][NU], u_split[K][NU], qp_out[K][2];
static double u0[NU], w_next[NW], qp[NQP], qp_status, qp_iterations;
static double ws[nmpc_rti_step_SZ_W + 1], wp[nmpc_rti_preparation_SZ_W + 1], wf[nmpc_rti_feedback_SZ_W + 1];
static long long iws[nmpc_rti_step_SZ_IW + 1], iwp[nmpc_rti_preparation_SZ_IW + 1], iwf[nmpc_rti_feedback_SZ_IW + 1];
int main(int argc, char** argv) {
  FILE* f;
  long before;
  int r, k, i;
  const double *as[nmpc_rti_step_SZ_ARG + 1], *ap[nmpc_rti_preparation_SZ_ARG + 1], *af[nmpc_rti_feedback_SZ_ARG + 1];
  double *rs[nmpc_rti_step_SZ_RES + 1], *rp[nmpc_rti_preparation_SZ_RES + 1], *rf[nmpc_rti_feedback_SZ_RES + 1];
  if (argc != 3) return 2;
  f = fopen(argv[1], "rb");
  if (!f || fread(rec, sizeof(double), (size_t)K * NREC, f) != (size_t)K * NREC) return 2;
  fclose(f);
  rs[0] = u0; rs[1] = w_next; rs[2] = &qp_status; rs[3] = &qp_iterations;
  rp[0] = qp; rf[0] = u0; rf[1] = w_next; rf[2] = &qp_status; rf[3] = &qp_iterations;
  before = allocations;
  for (r = -1; r < REPEATS; ++r) {  /* pass -1 warms the caches and touches the work arrays, untimed */
    for (k = 0; k < K; ++k) {
      const double *x = rec[k], *w = x + NX, *ref = w + NW, *F = ref + NREF, *p = F + 6;
      double t0;
      as[0] = x; as[1] = w; as[2] = ref; as[3] = F; as[4] = p;
      t0 = now();
      if (nmpc_rti_step(as, rs, iws, ws, 0)) return 3;
      if (r >= 0) times[0][r][k] = now() - t0;
      for (i = 0; i < NU; ++i) u_out[k][i] = u0[i];
      qp_out[k][0] = qp_status; qp_out[k][1] = qp_iterations;
      ap[0] = w; ap[1] = ref; ap[2] = F; ap[3] = p;
      af[0] = x; af[1] = w; af[2] = qp;
      t0 = now();
      if (nmpc_rti_preparation(ap, rp, iwp, wp, 0)) return 3;
      if (r >= 0) times[1][r][k] = now() - t0;
      t0 = now();
      if (nmpc_rti_feedback(af, rf, iwf, wf, 0)) return 3;
      if (r >= 0) times[2][r][k] = now() - t0;
      for (i = 0; i < NU; ++i) u_split[k][i] = u0[i];
    }
  }
  printf("%ld\n", allocations - before);
  f = fopen(argv[2], "wb");
  if (!f) return 2;
  fwrite(times, sizeof(double), 3 * (size_t)REPEATS * K, f);
  fwrite(u_out, sizeof(double), (size_t)K * NU, f);
  fwrite(u_split, sizeof(double), (size_t)K * NU, f);
  fwrite(qp_out, sizeof(double), (size_t)K * 2, f);
  fclose(f);
  return 0;
}
"""


def replay_c(
    rti: RTI,
    records: list[tuple],
    repeats: int = 5,
    flags: tuple[str, ...] = DEFAULT_COMPILE_FLAGS,
    folder: str | Path | None = None,
) -> dict:
    """Time the generated step, preparation and feedback on ``records`` (inputs
    ``(x, w, ref, F_hat, p)`` of :attr:`RTI.records`) in C, ``repeats`` passes.

    Returns ``{"step", "preparation", "feedback"}`` -> seconds ``(repeats, K)``, ``"u0"`` and
    ``"u0_split"`` (the torques of the last pass, ``(K, n)``), ``"qp_status"`` and
    ``"qp_iterations"`` of each step ``(K,)``, ``"allocations"`` (heap allocations counted during
    the calls) and ``"compile_seconds"``.
    """
    K, n = len(records), rti.n_u
    values = {
        "NX": rti.n_x,
        "NW": rti.n_w,
        "NREF": rti.n_x * (rti.horizon + 1),
        "NP": rti.robot.n_params,
        "NU": n,
        "NQP": rti.n_qp,
        "K": K,
        "REPEATS": repeats,
        "allocation_counter": allocation_counter_c(),
    }
    main = _MAIN
    for key, value in values.items():
        main = main.replace(f"@{key}@", str(value))
    data = np.concatenate(
        [np.concatenate([x, w, np.asarray(ref).ravel(order="F"), F, p]) for x, w, ref, F, p in records]
    )
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(folder) if folder is not None else Path(tmp)
        tmp.mkdir(parents=True, exist_ok=True)
        c_file, _ = generate_c(rti.codegen_functions(), "rti_bench", tmp)
        (tmp / "main.c").write_text(main)
        exe = tmp / "rti_bench"
        t0 = time.perf_counter()
        cmd = [
            find_compiler(),
            "-std=c99",
            *flags,
            "-Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc",
            "-o",
            str(exe),
            str(tmp / "main.c"),
            str(c_file),
            "-lm",
        ]
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{proc.stderr[-4000:]}")
        compile_seconds = time.perf_counter() - t0
        data.tofile(tmp / "records.bin")
        out = subprocess.run(
            [str(exe), str(tmp / "records.bin"), str(tmp / "times.bin")],
            check=True,
            capture_output=True,
            text=True,
        ).stdout
        raw = np.fromfile(tmp / "times.bin")
    times = raw[: 3 * repeats * K].reshape(3, repeats, K)
    rest = raw[3 * repeats * K :]
    return {
        "step": times[0],
        "preparation": times[1],
        "feedback": times[2],
        "u0": rest[: K * n].reshape(K, n),
        "u0_split": rest[K * n : 2 * K * n].reshape(K, n),
        "qp_status": rest[2 * K * n :][0::2],
        "qp_iterations": rest[2 * K * n :][1::2],
        "allocations": int(out.split()[0]),
        "compile_seconds": compile_seconds,
    }


def _scenario(name: str):
    """(robot, reference, wrench, estimator, q0 offset, NMPC options) of a benchmark case."""
    if name == "paper":
        return cm.MobileManipulator("consistent"), eq59_reference(), pulse_eq64(), "adaptive", 0.0, {}
    robot = cm.Robot.from_urdf(UR5_URDF, tool="tool0")
    # joints of about 1-4 kg m^2: R lowered as the NMPC documents (about D_ii^-2)
    return robot, home_reference(robot, 0.3, 1.0), None, "none", 0.02, {"R": 1e-2}


def _stats(seconds: np.ndarray) -> dict[str, float]:
    """``seconds`` ``(repeats, K)``: the median of every call; the 99th percentile and the
    maximum over the K steps of each step's median over the passes (what the inputs cost,
    without the preemptions of a shared machine); the 99th percentile of every call (with them)."""
    per_step = np.median(seconds, axis=0)
    return {
        "median": float(np.median(seconds)),
        "p99": float(np.percentile(per_step, 99)),
        "max": float(per_step.max()),
        "p99_all_calls": float(np.percentile(seconds, 99)),
    }


#: (label, RTI options, loop sample time): the SQP's problem (10 intervals of 10 ms) solved with
#: one iteration per 10-ms sample; and a 1 kHz loop, 10 intervals of 1 ms, whose 10-ms horizon
#: ends on the LQR cost-to-go (``Q_terminal="lqr"``).
CONFIGS = (("rti_10ms", {"dt": 0.01}, 0.01), ("rti_1kHz", {"dt": 0.001, "Q_terminal": "lqr"}, 0.001))


def measure(name: str, quick: bool = False, repeats: int | None = None) -> dict:
    """Everything :func:`nmpc_rti` reports for the robot ``name`` ("paper" or "ur5")."""
    robot, reference, wrench, estimator, offset, options = _scenario(name)
    t_final = 0.3 if quick else 1.0
    repeats = repeats or (2 if quick else 5)
    q0 = reference(0.0)[0] + offset
    common = {"estimator": estimator, "t_final": t_final, "q0": q0}
    out: dict = {"robot": name, "n_dof": robot.n_dof, "t_final": t_final, "horizon": HORIZON}
    for solver in ("ipopt", "sqpmethod"):
        # hold: a step that does not converge is counted in "converged" instead of stopping the loop
        res = simulate_nmpc(
            robot,
            reference,
            wrench,
            dt=0.01,
            horizon=HORIZON,
            solver=solver,
            on_failure="hold",
            **common,
            **options,
        )
        out[solver] = {
            "median": float(np.median(res.solve_times)),
            "p99": float(np.percentile(res.solve_times, 99)),
            "rms": res.rms_error(),
            "rms_after_0.2": res.rms_error(0.2),
            "converged": float(np.mean(res.solver_success)),
        }
    for label, config, sample in CONFIGS:
        rti = RTI(robot, horizon=HORIZON, record=True, **options, **config)
        t0 = time.perf_counter()
        rti.compile(stem=f"bench_{label}_{name}")
        build = time.perf_counter() - t0
        res = simulate_rti(robot, reference, wrench, dt=sample, rti=rti, **common)
        c = replay_c(rti, rti.records, repeats)
        every = max(1, len(rti.records) // 30)
        interpreted = np.array(
            [np.array(rti.interpreted["step"](*r)[0]).ravel() for r in rti.records[::every]]
        )
        out[label] = {
            "dt": rti.dt,
            "rms": res.rms_error(),
            "rms_after_0.2": res.rms_error(0.2),
            "python_median": float(np.median(res.solve_times)),
            "compile_seconds": build,
            "step": _stats(c["step"]),
            "preparation": _stats(c["preparation"]),
            "feedback": _stats(c["feedback"]),
            "allocations": c["allocations"],
            "saturated_steps": int(np.sum(np.any(np.abs(res.tau) >= rti.torque_limit - 1e-9, axis=1))),
            "steps": len(rti.records),
            "calls": 3 * (repeats + 1) * len(rti.records),
            "c_vs_interpreted": float(np.abs(c["u0"][::every] - interpreted).max()),
            "split_vs_step": float(np.abs(c["u0_split"] - c["u0"]).max()),
        }
        if label == "rti_10ms":  # a transient that saturates the torques: the qrqp branch's cost
            rti.records = []
            res = simulate_rti(
                robot,
                reference,
                wrench,
                dt=sample,
                rti=rti,
                estimator=estimator,
                t_final=0.3,
                q0=reference(0.0)[0] + STRESS_OFFSET,
            )
            c = replay_c(rti, rti.records, repeats)
            out["saturated"] = {
                "offset": STRESS_OFFSET,
                "step": _stats(c["step"]),
                "allocations": c["allocations"],
                "saturated_steps": int(np.sum(np.any(np.abs(res.tau) >= rti.torque_limit - 1e-9, axis=1))),
                "steps": len(rti.records),
            }
    return out


def measure_cap(quick: bool = False, repeats: int | None = None) -> list[dict]:
    """The bounded worst case on the UR5 (issue 22): for each horizon of :data:`CAP_HORIZONS` and
    each cap (``DEFAULT_MAX_QP_ITERATIONS`` and :data:`UNCAPPED`), the closed loop of the RTI
    (``on_failure="hold"``: a capped step applies the fallback) from STRESS_OFFSET rad off (1 s,
    0.3 s if ``quick``) and from HARSH_OFFSET rad off with alternating signs (0.3 s), its steps
    replayed in C (``repeats`` passes, default 15: the maximum over the steps of each step's
    median needs more passes than the median on a shared machine).

    Returns one dict per (horizon, cap): ``median``, ``max`` [s] of the steps from
    STRESS_OFFSET, ``iterations`` (the most QP iterations of a step, from the C), ``capped``
    (steps), ``steps``; ``harsh_max``, ``harsh_iterations``, ``harsh_capped``, ``harsh_steps``
    likewise from HARSH_OFFSET; ``allocations`` in all the calls.
    """
    robot, reference, wrench, estimator, _, options = _scenario("ur5")
    repeats = repeats or (3 if quick else 15)
    home = reference(0.0)[0]
    signs = (-1.0) ** np.arange(robot.n_dof)
    runs = (
        ("offset", home + STRESS_OFFSET, 0.3 if quick else 1.0),
        ("harsh", home + HARSH_OFFSET * signs, 0.3),
    )
    out = []
    for horizon in CAP_HORIZONS:
        for cap in (DEFAULT_MAX_QP_ITERATIONS, UNCAPPED):
            rti = RTI(
                robot, horizon=horizon, record=True, on_failure="hold", max_qp_iterations=cap, **options
            )
            records = {}
            for label, q0, t_final in runs:
                rti.records = []
                simulate_rti(
                    robot, reference, wrench, dt=0.01, rti=rti, estimator=estimator, t_final=t_final, q0=q0
                )
                records[label] = rti.records
            K = len(records["offset"])
            c = replay_c(rti, records["offset"] + records["harsh"], repeats)
            per_step = np.median(c["step"], axis=0)
            entry = {"horizon": horizon, "cap": cap, "allocations": c["allocations"]}
            for label, part in (("", slice(0, K)), ("harsh_", slice(K, None))):
                entry[f"{label}max"] = float(per_step[part].max())
                entry[f"{label}iterations"] = int(c["qp_iterations"][part].max())
                entry[f"{label}capped"] = int(np.sum(c["qp_status"][part] == QP_CAPPED))
                entry[f"{label}steps"] = len(per_step[part])
            entry["median"] = float(np.median(c["step"][:, :K]))
            out.append(entry)
    return out


def _cap_tag(horizon: int, cap: int) -> str:
    what = "the default" if cap == DEFAULT_MAX_QP_ITERATIONS else "never reached"
    return f"ur5: RTI 100 Hz, N = {horizon}, max_qp_iterations = {cap} ({what})"


def rows_of_cap(entries: list[dict]) -> list[tuple]:
    """The runner's rows of :func:`measure_cap`."""
    s, rows = "nmpc_rti", []
    for e in entries:
        tag, off = _cap_tag(e["horizon"], e["cap"]), f"from {STRESS_OFFSET:g} rad off"
        harsh = f"from {HARSH_OFFSET:g} rad off (alternating)"
        rows += [
            (s, f"{tag}, {off}: step median (C)", e["median"], "s", None, None),
            (s, f"{tag}, {off}: step max (C)", e["max"], "s", None, None),
            (s, f"{tag}, {off}: step max / median", e["max"] / e["median"], "-", None, None),
            (s, f"{tag}, {off}: most QP iterations of a step", e["iterations"], "-", None, None),
            (s, f"{tag}, {off}: capped steps of {e['steps']}", e["capped"], "-", None, None),
            (s, f"{tag}, {harsh}: step max (C)", e["harsh_max"], "s", None, None),
            (s, f"{tag}, {harsh}: step max / median {off}", e["harsh_max"] / e["median"], "-", None, None),
            (s, f"{tag}, {harsh}: most QP iterations of a step", e["harsh_iterations"], "-", None, None),
            (s, f"{tag}, {harsh}: capped steps of {e['harsh_steps']}", e["harsh_capped"], "-", None, None),
            (s, f"{tag}: heap allocations", e["allocations"], "-", None, None),
        ]
    return rows


def _tag(name: str, r: dict) -> str:
    terminal = ", LQR terminal weight" if r["dt"] < 0.01 else ""
    return f"{name}: RTI {1 / r['dt']:g} Hz, {HORIZON} x {r['dt'] * 1e3:g} ms{terminal}"


def rows_of(m: dict) -> list[tuple]:
    """The runner's rows of one :func:`measure`."""
    s, name = "nmpc_rti", m["robot"]
    ipopt, sqp = m["ipopt"]["median"], m["sqpmethod"]["median"]
    base_i, base_s = f"{name}: IPOPT solve per step", f"{name}: SQP + qrqp solve per step (interpreted)"
    rows = [(s, base_i, ipopt, "s", None, None), (s, base_s, sqp, "s", base_i, ipopt / sqp)]
    for label, _, _ in CONFIGS:
        r = m[label]
        tag = _tag(name, r)
        st = r["step"]
        rows += [
            (s, f"{tag}, step median (C)", st["median"], "s", base_i, ipopt / st["median"]),
            (s, f"{tag}, step median (C) vs SQP", st["median"], "s", base_s, sqp / st["median"]),
            (s, f"{tag}, step p99 (C)", st["p99"], "s", None, None),
            (s, f"{tag}, step max (C)", st["max"], "s", None, None),
            (s, f"{tag}, step p99 of all calls (C, with preemptions)", st["p99_all_calls"], "s", None, None),
            (s, f"{tag}, preparation median (C)", r["preparation"]["median"], "s", None, None),
            (s, f"{tag}, feedback median (C)", r["feedback"]["median"], "s", None, None),
            (s, f"{tag}, feedback p99 (C)", r["feedback"]["p99"], "s", None, None),
            (
                s,
                f"{tag}, step from Python (compiled)",
                r["python_median"],
                "s",
                base_i,
                ipopt / r["python_median"],
            ),
            (s, f"{tag}, heap allocations in {r['calls']} calls", r["allocations"], "-", None, None),
            (s, f"{tag}, saturated steps of {r['steps']}", r["saturated_steps"], "-", None, None),
        ]
    sat = m["saturated"]
    tag = (
        f"{name}: RTI 100 Hz from {sat['offset']:g} rad off "
        f"({sat['saturated_steps']} of {sat['steps']} steps saturated)"
    )
    rows += [
        (s, f"{tag}, step median (C)", sat["step"]["median"], "s", None, None),
        (s, f"{tag}, step max (C)", sat["step"]["max"], "s", None, None),
        (s, f"{tag}, heap allocations", sat["allocations"], "-", None, None),
    ]
    base_e = f"{name}: SQP RMS joint error [rad]"
    rows.append((s, base_e, m["sqpmethod"]["rms"], "-", None, None))
    for label, _, _ in CONFIGS:
        r = m[label]
        rows.append(
            (
                s,
                f"{_tag(name, r)}, RMS joint error [rad]",
                r["rms"],
                "-",
                base_e,
                m["sqpmethod"]["rms"] / r["rms"],
            )
        )
    return rows


def runner_targets() -> dict[tuple[str, str], tuple[float, str]]:
    """The issue's targets as entries of the runner's ``TARGETS``: ``(suite, case) -> (bound, unit)``."""
    from .scaling import Target

    out: dict = {}
    for name in ("paper", "ur5"):
        for _, config, _ in CONFIGS:
            tag = _tag(name, {"dt": config["dt"]})
            out[("nmpc_rti", f"{tag}, step median (C)")] = (TARGETS["median"], "s")
            out[("nmpc_rti", f"{tag}, step p99 (C)")] = (TARGETS["p99"], "s")
    bound = TARGETS["max_over_median"]
    for horizon in CAP_HORIZONS:
        case = f"{_cap_tag(horizon, DEFAULT_MAX_QP_ITERATIONS)}, from {STRESS_OFFSET:g} rad off: step max / median"
        out[("nmpc_rti", case)] = Target(bound, "value", True, f"<= {bound:g}")
    return out


def nmpc_rti(robot, rows: list, quick: bool) -> None:
    """The runner's suite: both robots (``robot`` is ignored: the paper's robot and the UR5
    are fixed by the issue)."""
    for name in ("paper", "ur5"):
        rows += rows_of(measure(name, quick))
    rows += rows_of_cap(measure_cap(quick))


def _format(value: float, unit: str) -> str:
    if unit == "s":
        return f"{value * 1e3:10.4f} ms"
    return f"{value:13.6g}"


def _print_rows(rows: list[tuple], targets: dict) -> None:
    """Print ``rows``, each with its target, if it has one, met or missed."""
    for suite, case, value, unit, base, ratio in rows:
        target, flag = targets.get((suite, case)), ""
        if isinstance(target, tuple):
            flag = "  target met" if value <= target[0] else "  TARGET MISSED"
        elif target is not None:
            flag = "  target met" if target.met(value, ratio) else "  TARGET MISSED"
        ratio_txt = f"{ratio:9.3g}x vs {base}" if ratio is not None else ""
        print(f"{case:70s} {_format(value, unit)}  {ratio_txt}{flag}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.nmpc_rti", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--quick", action="store_true", help="0.3-s runs, 2 passes")
    parser.add_argument("--robot", choices=("paper", "ur5", "both"), default="both")
    parser.add_argument("--out", help="JSON file for the measurements")
    parser.add_argument(
        "--cap-only",
        action="store_true",
        help="only the bounded worst case: the UR5 at N = 10 and 20, with and without the QP cap",
    )
    args = parser.parse_args(argv)
    names = () if args.cap_only else ("paper", "ur5") if args.robot == "both" else (args.robot,)
    results: list = []
    targets = runner_targets()
    for name in names:
        print(f"measuring {name} ...", file=sys.stderr)
        m = measure(name, args.quick)
        results.append(m)
        _print_rows(rows_of(m), targets)
        print(json.dumps({k: v for k, v in m.items() if k.startswith("rti")}, indent=1), file=sys.stderr)
    if args.cap_only or args.robot in ("ur5", "both"):
        print("measuring the bounded worst case (ur5) ...", file=sys.stderr)
        cap = measure_cap(args.quick)
        results.append({"robot": "ur5", "cap": cap})
        _print_rows(rows_of_cap(cap), targets)
    if args.out:
        meta = {
            "machine": platform.machine(),
            "python": platform.python_version(),
            "casadi": ca.__version__,
            "cpus": os.cpu_count(),
            "quick": args.quick,
        }
        Path(args.out).write_text(json.dumps({"meta": meta, "results": results}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
