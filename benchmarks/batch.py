"""Batch forward dynamics in generated C: one thread, and OpenMP over chunks."""

from __future__ import annotations

import os
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

from casadi_manip.codegen.compiler import STRICT_FLAGS, find_compiler
from casadi_manip.codegen.generate import generate_c, lean

CHUNK = 1000  #: states per chunk

_MAIN = r"""
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "batch_model.h"
#define REPEATS 21
#define N %N%
#define THREADS %THREADS%
#define CHUNK %CHUNK%
#define CHUNKS (N / CHUNK)
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }
static int cmp(const void* a, const void* b) {
  double x = *(const double*)a, y = *(const double*)b;
  return (x > y) - (x < y);
}
/* One chunk of CHUNK states on one thread, with its own cache-line-aligned work array:
 * work arrays of neighbouring threads must not share a cache line. */
static void chunk(double* const* in, double* out, int c) {
  static const long sizes[4] = {4, 4, 4, 6};
  double w[%CHUNKFN%_SZ_W + 8] __attribute__((aligned(64)));
  long long iw[%CHUNKFN%_SZ_IW + 1];
  const double* arg[%CHUNKFN%_SZ_ARG + 1];
  double* res[%CHUNKFN%_SZ_RES + 1];
  int j;
  for (j = 0; j < 4; ++j) arg[j] = in[j] + (long)c * CHUNK * sizes[j];
  res[0] = out + (long)c * CHUNK * 4;
  %CHUNKFN%(arg, res, iw, w, 0);
}
int main(void) {
  static const long sizes[4] = {4, 4, 4, 6};
  double* in[4]; double* out = malloc(sizeof(double) * 4 * N); double serial[REPEATS], parallel[REPEATS];
  long i; int j, r, c;
  for (j = 0; j < 4; ++j) {
    in[j] = malloc(sizeof(double) * sizes[j] * N);
    for (i = 0; i < sizes[j] * N; ++i) in[j][i] = 0.5 * ((i * 2654435761u) %% 1000) / 1000.0 - 0.25;
  }
  memset(out, 0, sizeof(double) * 4 * N);
  for (r = 0; r < REPEATS; ++r) {
    double t0 = now();
    for (c = 0; c < CHUNKS; ++c) chunk(in, out, c);
    serial[r] = now() - t0;
    t0 = now();
#pragma omp parallel for schedule(dynamic, 1) num_threads(THREADS)
    for (c = 0; c < CHUNKS; ++c) chunk(in, out, c);
    parallel[r] = now() - t0;
  }
  qsort(serial, REPEATS, sizeof(double), cmp);
  qsort(parallel, REPEATS, sizeof(double), cmp);
  printf("serial %.6e\nopenmp %.6e\n", serial[REPEATS / 2], parallel[REPEATS / 2]);
  return out[4 * N - 1] != out[4 * N - 1];  /* NaN check keeps the results alive */
}
"""


def batch_seconds(fd: ca.Function, n: int, threads: int, chunk_size: int = CHUNK) -> dict[str, float]:
    """Median seconds to evaluate ``fd`` on ``n`` states in generated C: chunks of
    ``chunk_size`` states one after the other, and the same chunks handed out to
    ``threads`` OpenMP threads one at a time (``schedule(dynamic, 1)``).

    Each chunk is one ``Function.map(chunk_size, "serial")`` call: one call per item, as
    the map itself, would give every item its own work array and not scale.  Small
    chunks dealt out dynamically keep both cores busy when one of them is shared with
    another process; a chunk of 1000 states (about 0.1 ms) makes the handing out
    negligible.
    """
    if n % chunk_size:
        raise ValueError("n must be a multiple of chunk_size")
    chunk = lean(fd).map(chunk_size, "serial")
    with tempfile.TemporaryDirectory() as tmp:
        c_file, _ = generate_c([chunk], "batch_model", tmp)
        src = Path(tmp, "main.c")
        src.write_text(
            _MAIN.replace("%N%", str(n))
            .replace("%THREADS%", str(threads))
            .replace("%CHUNK%", str(chunk_size))
            .replace("%CHUNKFN%", chunk.name())
            .replace("%%", "%")
        )
        exe = Path(tmp, "batch")
        subprocess.run(
            [find_compiler(), *STRICT_FLAGS, "-fopenmp", "-o", str(exe), str(src), str(c_file), "-lm"],
            check=True,
            capture_output=True,
            text=True,
        )
        # A thread done with its chunks sleeps instead of spinning at the end of the parallel loop:
        # on a shared machine a spinning thread takes the core from the one still working.
        env = dict(os.environ, OMP_WAIT_POLICY="PASSIVE")
        out = subprocess.run([str(exe)], check=True, capture_output=True, text=True, env=env).stdout
    return {label: float(seconds) for label, seconds in (line.split() for line in out.strip().splitlines())}
