"""``python -m benchmarks.build_size``: what a split build saves and costs (issue 22).

``robot.compiled()`` generates the C of a robot's Functions and compiles it.  Built *inline*
(each Function one SX expression, one straight-line C function), gcc's time and memory grow
with the joints; built *split* (``Robot.split_functions``: the recursions as calls of small
Functions, one per kind of joint step, shared by the joints) the C stays small.  For chains of
joints (:func:`benchmarks.scaling.chain`) this measures, inline against split:

* the cold build of ``compiled()`` (its forward and inverse dynamics, mass matrix, bias terms,
  regressor, kinematics) and of its linearization (``compiled().linearize``): the seconds of the
  build, gcc's CPU seconds and peak memory, and the size of the generated C.  Each build runs in
  a fresh process on an empty cache (``$CASADI_MANIP_CACHE`` a new folder), so that its gcc's
  peak memory is its own;
* the run time per call through the fast path, from Python: forward dynamics, inverse dynamics,
  mass matrix, regressor and linearization, split / inline, in interleaved rounds (each a
  median of repeats, :func:`benchmarks.timing.per_call_seconds`): a value is the median over the
  rounds, a ratio the median of the ratios within each round;
* one alternative that was not taken: the inline forward dynamics compiled with ``-O1``
  instead of ``-O3`` (gcc's time, and the run time against ``-O3``).

The inline linearization is built at 7 and 12 joints only (it takes a minute at 12 and many from
16 on), and the inline ``compiled()`` of 40 joints takes about five: a build that takes longer
than ``--timeout`` seconds (default 600) is stopped and reported as such, and its run times are
left out.  Before anything is timed, the split results must equal the inline ones to 1e-12
(relative to the largest entry).  ``docs/benchmarks.md`` has the numbers of one run.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import casadi_manip as cm
from casadi_manip.codegen.compiled import CompiledRobot
from casadi_manip.codegen.compiled import _method as method_of  # a name's Method, as compiled() has it
from casadi_manip.codegen.compiler import STRICT_FLAGS
from casadi_manip.codegen.fastcall import Method, build_fast_module
from casadi_manip.codegen.generate import generate_c, lean

from .scaling import chain
from .timing import load_average, per_call_seconds, print_load

SIZES = (7, 20, 30, 40)  #: joints of the chains whose compiled() is built both ways
LINEARIZE_INLINE = (7, 12)  #: chains whose inline linearization is built (larger ones take too long)
O1_SIZE = 20  #: the chain of the -O1 alternative
ROUNDS = 5  #: interleaved rounds of the run times
AGREEMENT = 1e-12  #: largest relative difference of split to inline before anything is timed
_REPO = Path(__file__).resolve().parents[1]


# ------------------------------------------------------------------------- the children
def _gcc() -> dict:
    """gcc's CPU seconds and peak memory [bytes] so far (this process's finished children)."""
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    scale = 1 if sys.platform == "darwin" else 1024  # ru_maxrss: bytes on macOS, kB on Linux
    return {"gcc_seconds": ru.ru_utime + ru.ru_stime, "gcc_bytes": ru.ru_maxrss * scale}


def _c_bytes(methods) -> int:
    """The size of the generated C of the Functions of ``methods`` (as the fast path generates it)."""
    with tempfile.TemporaryDirectory() as folder:
        generate_c([lean(m.function) for m in methods], "model", folder)
        return sum(p.stat().st_size for p in Path(folder).glob("*.c"))


def _o1_method(robot) -> Method:
    """The forward dynamics of the inline build (with its check of the mass matrix)."""
    return method_of(robot, "forward_dynamics")


def child(what: str, n: int, build: str) -> dict:
    """One cold build in this (fresh) process, on the cache ``$CASADI_MANIP_CACHE``: ``compiled``
    (``CompiledRobot(chain(n), build=build)``), ``linearize`` (its first ``linearize`` call, the
    module of ``compiled()`` loaded from the cache) or ``o1`` (the inline forward dynamics
    compiled with the optimization flag ``build``)."""
    robot = chain(n)
    start = time.perf_counter()
    if what == "o1":  # build: "O3" or "O1"
        flags = tuple(f"-{build}" if f == "-O3" else f for f in STRICT_FLAGS)
        build_fast_module([_o1_method(robot)], stem=f"o1_{build}", flags=flags)
        return {"seconds": time.perf_counter() - start, **_gcc(), "c_bytes": _c_bytes([_o1_method(robot)])}
    if what == "compiled":
        fast = CompiledRobot(robot, build=build)
        seconds = time.perf_counter() - start
        methods = [method_of(robot, m, split=fast.split) for m in fast.methods]
        return {"seconds": seconds, **_gcc(), "c_bytes": _c_bytes(methods)}
    fast = CompiledRobot(robot, build=build)
    before = _gcc()["gcc_seconds"]
    rng = np.random.default_rng(0)
    x = cm.interleave(robot.random_configuration(rng), rng.normal(size=n))
    start = time.perf_counter()
    fast.linearize(x, rng.normal(size=n))
    seconds = time.perf_counter() - start
    gcc = _gcc()  # compiled() comes from the cache: the peak is the linearization's build
    method = method_of(robot, "linearization", split=fast.split_linearization)
    return {
        "seconds": seconds,
        "gcc_seconds": gcc["gcc_seconds"] - before,
        "gcc_bytes": gcc["gcc_bytes"],
        "c_bytes": _c_bytes([method]),
    }


def cold(what: str, n: int, build: str, cache: Path, timeout: float) -> dict | None:
    """:func:`child` in a fresh process on the cache folder ``cache``; None if it took longer
    than ``timeout`` seconds (then stopped)."""
    env = {**os.environ, "CASADI_MANIP_CACHE": str(cache)}
    cmd = [sys.executable, "-m", "benchmarks.build_size", "--child", what, str(n), build]
    # A session of its own, so that a build stopped at the timeout stops its compiler too.
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=_REPO,
        start_new_session=True,
    )
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        return None
    if proc.returncode:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{err.strip()[-3000:]}")
    return json.loads(out.strip().splitlines()[-1])


def _loaded(cache: Path, make):
    """``make()`` (a compiled module, which loads on first use) with ``cache`` as the cache."""
    saved = os.environ.get("CASADI_MANIP_CACHE")
    os.environ["CASADI_MANIP_CACHE"] = str(cache)
    try:
        return make()
    finally:
        if saved is None:
            os.environ.pop("CASADI_MANIP_CACHE")
        else:
            os.environ["CASADI_MANIP_CACHE"] = saved


def _compiled(n: int, build: str, linearized: bool) -> CompiledRobot:
    """The CompiledRobot of chain ``n`` (from the cache), its linearization loaded if ``linearized``."""
    compiled = CompiledRobot(chain(n), build=build)
    if linearized:
        robot = compiled.robot
        compiled.linearize(cm.interleave(robot.q_home, np.zeros(n)), np.zeros(n))
    return compiled


# ------------------------------------------------------------------------- run times
def _relative(a, b) -> float:
    a, b = (np.concatenate([np.ravel(x) for x in v]) if isinstance(v, tuple) else np.ravel(v) for v in (a, b))
    return float(np.abs(a - b).max() / max(1e-300, np.abs(b).max()))


def _timed(calls: dict, number: int, rounds: int) -> dict:
    """``label -> seconds`` per call of each of ``calls`` (``label -> callable``), and the
    ratios of each to the first, in interleaved rounds: medians over the rounds."""
    samples: dict = {label: [] for label in calls}
    for _ in range(rounds):
        for label, call in calls.items():
            samples[label].append(per_call_seconds(call, number))
    first = next(iter(calls))
    out = {label: statistics.median(v) for label, v in samples.items()}
    for label in list(calls)[1:]:
        out[f"{label} / {first}"] = statistics.median(
            s / f for s, f in zip(samples[label], samples[first], strict=True)
        )
    return out


def run_times(n: int, fast: dict, linearized: set, rounds: int, number: int) -> list[dict]:
    """Per-call seconds of the fast path (``fast``: build -> CompiledRobot of chain ``n``; the
    builds in ``linearized`` have their linearization loaded), inline first, in interleaved rounds."""
    robot = next(iter(fast.values())).robot
    rng = np.random.default_rng(1)
    q, qd, tau = robot.random_configuration(rng), rng.normal(size=n), rng.normal(size=n)
    x = cm.interleave(q, qd)
    cases = {
        "forward_dynamics": lambda c: c.forward_dynamics(q, qd, tau),
        "inverse_dynamics": lambda c: c.inverse_dynamics(q, qd, tau),
        "mass_matrix": lambda c: c.mass_matrix(q),
        "regressor": lambda c: c.regressor(q, qd, tau),
        "linearization": lambda c: c.linearize(x, tau),
    }
    rows = []
    for name, call in cases.items():
        builds = [
            b for b in ("inline", "split") if b in fast and (name != "linearization" or b in linearized)
        ]
        if not builds:
            continue
        if len(builds) == 2:
            worst = _relative(call(fast["split"]), call(fast["inline"]))
            if worst > AGREEMENT:
                raise SystemExit(
                    f"chain {n}: split {name} differs from inline by {worst:.3g} > {AGREEMENT:g}"
                )
        calls = {b: (lambda c=fast[b], call=call: call(c)) for b in builds}
        times = _timed(calls, max(20, number // (20 if name == "linearization" else 1)), rounds)
        rows.append({"n": n, "function": name, **times})
    return rows


# ------------------------------------------------------------------------- the whole run
def run(sizes, timeout: float, quick: bool, folder: Path) -> dict:
    rounds, number = (2, 200) if quick else (ROUNDS, 2000)
    builds, linearize, times = [], [], []
    for n in sorted(set(sizes) | set(LINEARIZE_INLINE)):
        fast, linearized = {}, set()
        for build in ("split", "inline"):
            cache = folder / f"{n}-{build}"
            result = cold("compiled", n, build, cache, timeout)
            if n in sizes:
                builds.append({"n": n, "build": build, **(result or {"timeout": timeout})})
                print(f"  compiled() chain {n} {build}: {_describe(result, timeout)}", flush=True)
            if result is None:
                continue
            if build == "split" or n in LINEARIZE_INLINE:
                lin = cold("linearize", n, build, cache, timeout)
                linearize.append({"n": n, "build": build, **(lin or {"timeout": timeout})})
                print(f"  linearize chain {n} {build}: {_describe(lin, timeout)}", flush=True)
                if lin is not None:
                    linearized.add(build)

            with_lin = build in linearized
            fast[build] = _loaded(
                cache, lambda n=n, build=build, with_lin=with_lin: _compiled(n, build, with_lin)
            )
        rows = run_times(n, fast, linearized, rounds, number) if fast else []
        times += rows if n in sizes else [r for r in rows if r["function"] == "linearization"]
    o1: dict = {}
    modules = {}
    for flag in ("-O3", "-O1"):
        cache = folder / f"o1{flag}"
        o1[flag] = cold("o1", O1_SIZE, flag.strip("-"), cache, timeout)
        if o1[flag] is None:
            return {"compiled": builds, "linearize": linearize, "run_times": times, "o1": None}
        flags = tuple(flag if f == "-O3" else f for f in STRICT_FLAGS)
        robot = chain(O1_SIZE)
        modules[flag] = _loaded(
            cache,
            lambda robot=robot, flags=flags, flag=flag: build_fast_module(
                [_o1_method(robot)], stem=f"o1_{flag.strip('-')}", flags=flags
            ),
        )
    rng = np.random.default_rng(2)
    robot = chain(O1_SIZE)
    q, qd, tau = robot.random_configuration(rng), rng.normal(size=O1_SIZE), rng.normal(size=O1_SIZE)
    o1["run"] = _timed(
        {flag: (lambda m=m: m.forward_dynamics(q, qd, tau)) for flag, m in modules.items()}, number, rounds
    )
    return {"compiled": builds, "linearize": linearize, "run_times": times, "o1": o1}


def _describe(result: dict | None, timeout: float) -> str:
    if result is None:
        return f"stopped after {timeout:.0f} s"
    return (
        f"{result['seconds']:.1f} s, gcc {result['gcc_seconds']:.1f} s CPU, "
        f"{result['gcc_bytes'] / 1e6:.0f} MB, C {result['c_bytes'] / 1e6:.2f} MB"
    )


def _table(title: str, rows: list[dict], timeout: float) -> None:
    print(f"\n{title}")
    print(f"{'joints':>6s} {'build':>7s} {'seconds':>9s} {'gcc CPU s':>10s} {'gcc peak':>9s} {'C size':>8s}")
    for r in rows:
        if "timeout" in r:
            print(f"{r['n']:6d} {r['build']:>7s}   stopped after {timeout:.0f} s")
            continue
        print(
            f"{r['n']:6d} {r['build']:>7s} {r['seconds']:9.1f} {r['gcc_seconds']:10.1f} "
            f"{r['gcc_bytes'] / 1e6:6.0f} MB {r['c_bytes'] / 1e6:5.2f} MB"
        )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.build_size", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--sizes", type=int, nargs="+", default=list(SIZES), help="joints of the chains")
    parser.add_argument("--timeout", type=float, default=600.0, help="seconds after which a build is stopped")
    parser.add_argument("--quick", action="store_true", help="fewer repeats of the run times")
    parser.add_argument("--child", nargs=3, metavar=("WHAT", "N", "BUILD"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        what, n, build = args.child
        print(json.dumps(child(what, int(n), build)))
        return 0
    load = load_average()
    with tempfile.TemporaryDirectory(prefix="build_size-") as folder:
        results = run(args.sizes, args.timeout, args.quick, Path(folder))
    _table(
        "cold robot.compiled() (forward and inverse dynamics, mass matrix, bias, regressor, kinematics)",
        results["compiled"],
        args.timeout,
    )
    _table("cold compiled().linearize (A and B)", results["linearize"], args.timeout)
    print("\nrun time per call through the fast path (Python), median of rounds")
    print(f"{'joints':>6s} {'function':>17s} {'inline':>11s} {'split':>11s} {'split/inline':>13s}")
    for r in results["run_times"]:
        inline = f"{r['inline'] * 1e6:8.2f} us" if "inline" in r else f"{'-':>11s}"
        ratio = f"{r['split / inline']:12.2f}x" if "split / inline" in r else f"{'-':>13s}"
        print(f"{r['n']:6d} {r['function']:>17s} {inline} {r['split'] * 1e6:8.2f} us {ratio}")
    if results["o1"] is None:
        print(f"\nthe -O1 alternative: a build was stopped after {args.timeout:.0f} s")
    else:
        o3, o1, times = results["o1"]["-O3"], results["o1"]["-O1"], results["o1"]["run"]
        print(
            f"\nthe alternative not taken: the inline forward dynamics of chain {O1_SIZE} with -O1 instead of "
            f"-O3: built in {o1['seconds']:.1f} s against {o3['seconds']:.1f} s (gcc {o1['gcc_seconds']:.1f} s "
            f"against {o3['gcc_seconds']:.1f} s CPU, {o1['gcc_bytes'] / 1e6:.0f} MB against "
            f"{o3['gcc_bytes'] / 1e6:.0f} MB), {times['-O1'] * 1e6:.2f} us a call against "
            f"{times['-O3'] * 1e6:.2f} us ({times['-O1 / -O3']:.2f}x)"
        )
    print_load(load)
    return 0


if __name__ == "__main__":
    sys.exit(main())
