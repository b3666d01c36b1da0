"""Time generated functions from a C loop: the cost of a call on an embedded computer."""

from __future__ import annotations

import subprocess
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np

from casadi_manip.codegen.compiler import STRICT_FLAGS, find_compiler
from casadi_manip.codegen.generate import generate_c, lean

_HEAD = r"""
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "bench_model.h"
#define REPEATS 15
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }
static int cmp(const void* a, const void* b) {
  double x = *(const double*)a, y = *(const double*)b;
  return (x > y) - (x < y);
}
static double sink = 0;
"""


def _bench_c(f: ca.Function, inputs: list[np.ndarray], calls: int) -> str:
    name = f.name()
    lines = [f"static void bench_{name}(void) {{"]
    for i, x in enumerate(inputs):
        values = ", ".join(repr(float(v)) for v in np.asarray(x, dtype=float).ravel(order="F")) or "0"
        lines.append(f"  static double in{i}[] = {{{values}}};")
    for i in range(f.n_out()):
        lines.append(f"  static double out{i}[{max(1, f.nnz_out(i))}];")
    lines += [
        f"  static double w[{name}_SZ_W + 1], samples[REPEATS];",
        f"  static long long iw[{name}_SZ_IW + 1];",
        f"  const double* arg[{name}_SZ_ARG + 1] = {{{', '.join(f'in{i}' for i in range(f.n_in()))}}};",
        f"  double* res[{name}_SZ_RES + 1] = {{{', '.join(f'out{i}' for i in range(f.n_out()))}}};",
        "  double base = in0[0];",
        "  int r; long k;",
        "  for (r = 0; r < REPEATS; ++r) {",
        "    double t0 = now();",
        (
            f"    for (k = 0; k < {calls}; ++k) {{ in0[0] = base + 1e-12 * k; {name}(arg, res, iw, w, 0); "
            "sink += out0[0]; }"
        ),
        f"    samples[r] = (now() - t0) / {calls};",
        "  }",
        "  qsort(samples, REPEATS, sizeof(double), cmp);",
        f'  printf("{name} %.6e\\n", samples[REPEATS / 2]);',
        "}",
    ]
    return "\n".join(lines)


def c_loop_seconds(cases: list[tuple[ca.Function, list[np.ndarray], int]]) -> dict[str, float]:
    """Median seconds per call of each ``(Function, inputs, calls)``, timed in a C loop.

    The first input entry changes every call, so that nothing is hoisted out of the
    loop; the code is compiled with the project's strict flags.
    """
    lean_fns = [lean(f) for f, _, _ in cases]
    body = [_bench_c(f, inputs, calls) for f, (_, inputs, calls) in zip(lean_fns, cases, strict=False)]
    main = "int main(void) {\n" + "\n".join(f"  bench_{f.name()}();" for f in lean_fns)
    main += '\n  fprintf(stderr, "%g\\n", sink);\n  return 0;\n}\n'
    with tempfile.TemporaryDirectory() as tmp:
        c_file, _ = generate_c(lean_fns, "bench_model", tmp)
        src = Path(tmp, "main.c")
        src.write_text(_HEAD + "\n".join(body) + "\n" + main)
        exe = Path(tmp, "bench")
        subprocess.run(
            [find_compiler(), *STRICT_FLAGS, "-o", str(exe), str(src), str(c_file), "-lm"],
            check=True,
            capture_output=True,
        )
        out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
    return {name: float(value) for name, value in (line.split() for line in out.strip().splitlines())}
