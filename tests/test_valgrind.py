"""Generated C under valgrind memcheck on 100,000 random and extreme inputs (issue 6).

The harness feeds each generated function random inputs from a fixed LCG mixed with
extreme values (zero, +-1e300, denormals, NaN, inf): whatever the values, no invalid
read or write and no leak.
"""

import os
import shutil
import subprocess

import pytest

import casadi_manip as cm
from casadi_manip.codegen.bundle import bundle_closed_loop
from casadi_manip.codegen.compiler import STRICT_FLAGS
from casadi_manip.codegen.generate import generate_c, lean

pytestmark = pytest.mark.skipif(shutil.which("valgrind") is None or shutil.which(os.environ.get("CC", "cc")) is None,
                                reason="needs valgrind and a C compiler")

_MAIN = r"""
#include <math.h>
#include <stdio.h>
#include "vg_model.h"
static unsigned long long state = 88172645463325252ull;
static double next(void) {
  static const double extreme[8] = {0.0, 1e300, -1e300, 5e-324, -1e-310, 1e-8, -3.0e7, 12.5};
  state ^= state << 13; state ^= state >> 7; state ^= state << 17;
  if ((state & 31) == 0) return extreme[(state >> 5) & 7];
  if ((state & 1023) == 1) return NAN;
  if ((state & 1023) == 2) return INFINITY;
  return ((double)(state >> 11) / 9007199254740992.0 - 0.5) * 8.0;
}
#define RUN(F, CALLS)                                                        \
  {                                                                          \
    double in[F##_SZ_ARG][64], out[F##_SZ_RES][256], w[F##_SZ_W + 1];         \
    long long iw[F##_SZ_IW + 1];                                             \
    const double* arg[F##_SZ_ARG]; double* res[F##_SZ_RES];                  \
    long k; int i, j;                                                        \
    for (i = 0; i < F##_SZ_ARG; ++i) arg[i] = in[i];                         \
    for (i = 0; i < F##_SZ_RES; ++i) res[i] = out[i];                        \
    for (k = 0; k < CALLS; ++k) {                                            \
      for (i = 0; i < F##_SZ_ARG; ++i) for (j = 0; j < 64; ++j) in[i][j] = next(); \
      F(arg, res, iw, w, 0);                                                 \
      sink += out[0][0];                                                     \
    }                                                                        \
  }
int main(void) {
  double sink = 0;
  %RUNS%
  printf("%d\n", sink == sink);
  return 0;
}
"""


def test_generated_code_is_memory_clean_under_valgrind(tmp_path):
    robot = cm.MobileManipulator("consistent")
    _, loop = bundle_closed_loop("consistent", "adaptive")
    fns = [lean(f) for f in (robot.functions["forward_dynamics"], robot.functions["inverse_dynamics"],
                             robot.functions["tool_jacobian"], loop.controller.function, loop.rk4_step)]
    assert all(f.nnz_in(i) <= 64 for f in fns for i in range(f.n_in()))
    assert all(f.nnz_out(i) <= 256 for f in fns for i in range(f.n_out()))
    generate_c(fns, "vg_model", tmp_path)
    calls = {"forward_dynamics": 40000, "inverse_dynamics": 20000, "tool_jacobian": 20000, "adaptive": 15000,
             "closed_loop_step": 5000}
    assert sum(calls.values()) == 100000
    runs = "\n  ".join(f"RUN({f.name()}, {calls[f.name()]})" for f in fns)
    (tmp_path / "main.c").write_text(_MAIN.replace("%RUNS%", runs))
    exe = tmp_path / "vg"
    subprocess.run([os.environ.get("CC", "cc"), *STRICT_FLAGS, "-g", "-o", str(exe), str(tmp_path / "main.c"),
                    str(tmp_path / "vg_model.c"), "-lm"], check=True, capture_output=True, text=True)
    proc = subprocess.run(["valgrind", "--tool=memcheck", "--error-exitcode=3", "--leak-check=full",
                           "--errors-for-leak-kinds=all", str(exe)], capture_output=True, text=True, timeout=600,
                          check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "ERROR SUMMARY: 0 errors" in proc.stderr
    assert "All heap blocks were freed" in proc.stderr or "no leaks are possible" in proc.stderr
