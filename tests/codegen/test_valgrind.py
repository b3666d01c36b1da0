"""Generated C under valgrind memcheck on 100,000 random and extreme inputs (issue 6).

The harness feeds each generated function random inputs from a fixed xorshift generator
mixed with extreme values (zero, +-1e300, denormals, NaN, inf), inertial parameters
included.  Every buffer (inputs, outputs, ``arg``, ``res``, ``iw``, ``w``) is a heap
block of exactly the size the Function and the header's ``*_SZ_*`` macros give, so a
read or write one entry beyond any of them is an error: whatever the values, no invalid
read or write and no leak.  Both forms of the generated code are checked: the
deployment bundle's (``avoid_stack``, every intermediate in ``w``) for the paper's
robot, and the default one (intermediates in local variables) for a 3-joint ``Robot``.
"""

import os
import shutil
import subprocess

import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.codegen.bundle import bundle_closed_loop
from casadi_manip.codegen.compiler import STRICT_FLAGS
from casadi_manip.codegen.generate import generate_c, lean
from casadi_manip.model import DHRow, Robot

pytestmark = pytest.mark.skipif(
    shutil.which("valgrind") is None or shutil.which(os.environ.get("CC", "cc")) is None,
    reason="needs valgrind and a C compiler",
)

_MAIN = r"""
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include "vg_model.h"
static unsigned long long state = 88172645463325252ull;
static double sink = 0;
static double next(void) {
  static const double extreme[8] = {0.0, 1e300, -1e300, 5e-324, -1e-310, 1e-8, -3.0e7, 12.5};
  state ^= state << 13; state ^= state >> 7; state ^= state << 17;
  if ((state & 31) == 0) return extreme[(state >> 5) & 7];
  if ((state & 1023) == 1) return NAN;
  if ((state & 1023) == 2) return INFINITY;
  return ((double)(state >> 11) / 9007199254740992.0 - 0.5) * 8.0;
}
/* F with N_IN inputs of sizes NNZ_IN and N_OUT outputs of sizes NNZ_OUT (parenthesized
 * lists), CALLS times. */
#define UNPAREN(...) __VA_ARGS__
#define RUN(F, N_IN, NNZ_IN, N_OUT, NNZ_OUT, CALLS)                                      \
  {                                                                                      \
    static const long nnz_in[N_IN] = {UNPAREN NNZ_IN}, nnz_out[N_OUT] = {UNPAREN NNZ_OUT}; \
    const double** arg = malloc(sizeof(double*) * F##_SZ_ARG);                           \
    double** res = malloc(sizeof(double*) * F##_SZ_RES);                                 \
    double* in[N_IN]; double* out[N_OUT];                                                \
    long long* iw = malloc(sizeof(long long) * F##_SZ_IW);                               \
    double* w = malloc(sizeof(double) * F##_SZ_W);                                       \
    long k, j; int i;                                                                    \
    for (i = 0; i < N_IN; ++i) { in[i] = malloc(sizeof(double) * nnz_in[i]); arg[i] = in[i]; } \
    for (i = 0; i < N_OUT; ++i) { out[i] = malloc(sizeof(double) * nnz_out[i]); res[i] = out[i]; } \
    for (k = 0; k < CALLS; ++k) {                                                        \
      for (i = 0; i < N_IN; ++i) for (j = 0; j < nnz_in[i]; ++j) in[i][j] = next();      \
      F(arg, res, iw, w, 0);                                                             \
      sink += out[0][0];                                                                 \
    }                                                                                    \
    for (i = 0; i < N_IN; ++i) free(in[i]);                                              \
    for (i = 0; i < N_OUT; ++i) free(out[i]);                                            \
    free(arg); free(res); free(iw); free(w);                                             \
  }
int main(void) {
  %RUNS%
  printf("%d\n", sink == sink);
  return 0;
}
"""


def _arm3() -> Robot:
    rows = [
        DHRow(a=0.0, alpha=-np.pi / 2, d=0.3),
        DHRow(a=0.4, alpha=0.0, d=0.0),
        DHRow(a=0.0, alpha=0.0, d=0.1, kind="prismatic", lower=-0.2, upper=0.3),
    ]
    return Robot.from_dh(rows, masses=[2.0, 1.5, 0.8], name="arm3")


def _run_line(f, calls: int) -> str:
    nnz_in = ", ".join(str(f.nnz_in(i)) for i in range(f.n_in()))
    nnz_out = ", ".join(str(f.nnz_out(i)) for i in range(f.n_out()))
    return f"RUN({f.name()}, {f.n_in()}, ({nnz_in}), {f.n_out()}, ({nnz_out}), {calls})"


@pytest.mark.parametrize(("model", "avoid_stack"), [("consistent", True), ("arm3", False)])
def test_generated_code_is_memory_clean_under_valgrind(tmp_path, model, avoid_stack):
    robot = cm.MobileManipulator(model) if model != "arm3" else _arm3()
    scenario = (
        {"reference": cm.paper.eq60_reference(), "wrench": cm.paper.pulse_eq64()} if model != "arm3" else {}
    )
    _, loop = bundle_closed_loop(robot, "adaptive", **scenario)
    kinematics = "tool_jacobian" if "tool_jacobian" in robot.functions.available() else "tool_transform"
    calls = {
        "forward_dynamics": 40000,
        "inverse_dynamics": 20000,
        kinematics: 20000,
        "adaptive": 15000,
        "closed_loop_step": 5000,
    }
    assert sum(calls.values()) == 100000
    fns = [
        lean(f)
        for f in (
            robot.functions["forward_dynamics"],
            robot.functions["inverse_dynamics"],
            robot.functions[kinematics],
            loop.controller.function,
            loop.rk4_step,
        )
    ]
    assert any(f.name_in(i) in ("p", "p_plant") for f in fns for i in range(f.n_in()))
    generate_c(fns, "vg_model", tmp_path, avoid_stack=avoid_stack)
    runs = "\n  ".join(_run_line(f, calls[f.name()]) for f in fns)
    (tmp_path / "main.c").write_text(_MAIN.replace("%RUNS%", runs))
    exe = tmp_path / "vg"
    proc = subprocess.run(
        [
            os.environ.get("CC", "cc"),
            *STRICT_FLAGS,
            "-g",
            "-o",
            str(exe),
            str(tmp_path / "main.c"),
            str(tmp_path / "vg_model.c"),
            "-lm",
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    proc = subprocess.run(
        [
            "valgrind",
            "--tool=memcheck",
            "--error-exitcode=3",
            "--leak-check=full",
            "--errors-for-leak-kinds=all",
            str(exe),
        ],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "ERROR SUMMARY: 0 errors" in proc.stderr
    assert "All heap blocks were freed" in proc.stderr
