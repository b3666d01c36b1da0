"""``python -m benchmarks``: every speed figure of casadi-manip, each as a ratio against a
baseline measured in the same run (medians over repeats; the machines are shared and noisy).

Suites: per call (forward and inverse dynamics, mass matrix, adaptive controller step:
interpreted, compiled through Python, compiled from a C loop, Pinocchio's Python
bindings), a 1-s closed-loop adaptive simulation at 1 kHz (compiled RK4 rollout vs
CasADi cvodes vs scipy solve_ivp with Pinocchio), batch forward dynamics over
100,000 states (Function.map serial and threaded, generated C on one thread and OpenMP),
the throughput of the firing Monte Carlo (10,000 closed-loop 1-s runs), the
per-step solve time of the NMPC, and the scaling with the number of joints against
casadi_kin_dyn and Pinocchio (:mod:`benchmarks.scaling`; its ratios are ours / baseline).

``--suite NAME`` (repeatable) runs some suites only; their results then go to
``benchmarks/results_<names>.json``, so that a partial run never replaces
``benchmarks/results.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
from pathlib import Path

import casadi as ca
import numpy as np

import casadi_manip as cm
from casadi_manip.codegen.fastcall import Method, build_fast_module
from casadi_manip.control import CONTROLLER_INPUTS, make_controller
from casadi_manip.paper import Q0_EQ62

from . import nmpc_rti as rti_suite
from . import scaling
from .batch import batch_seconds
from .c_loop import c_loop_seconds
from .scaling import Target
from .timing import once_seconds, per_call_seconds

TARGETS = {  # (suite, case) -> (bound, unit), from the issue: at most a time, at least a rate
    ("per_call", "forward_dynamics C loop"): (100e-9, "s"),
    ("per_call", "adaptive controller C loop"): (300e-9, "s"),
    ("per_call", "forward_dynamics compiled (Python)"): (1.5e-6, "s"),
    ("closed_loop_1s", "compiled RK4 rollout (C loop)"): (0.3e-3, "s"),
    **{
        ("closed_loop_1s", f"sampled-data rollout (zoh), {p} plant (C loop)"): (0.3e-3, "s")
        for p in ("RK4", "RK3", "midpoint")
    },
    ("closed_loop_1s", "chain 7: compiled RK4 rollout (C loop)"): (1e-3, "s"),
    **{
        ("closed_loop_1s", f"chain 7: sampled-data rollout (zoh), {p} plant (C loop)"): (1e-3, "s")
        for p in ("RK4", "RK3", "midpoint")
    },
    ("batch_100k", "generated C, OpenMP"): (20e6, "evaluations/s"),
    ("montecarlo", "10,000 closed-loop 1-s runs, compiled rollout, threads"): (10.0, "s"),
}
TARGETS.update(scaling.targets())  # (suite, case) -> Target: on the value or on the ratio
TARGETS.update(rti_suite.runner_targets())


def _pinocchio():
    try:
        from tests.reference import baselines

        if not baselines.scipy_numpy_rhs_available():
            return None
        return baselines
    except ImportError:
        return None


def pinocchio_agreement(pin, model, data, robot, n: int = 100) -> float:
    """Largest relative difference of forward dynamics (with a wrench) at random states."""
    fd = pin.pinocchio_forward_dynamics(model, data, robot)
    rng = np.random.default_rng(2)
    worst = 0.0
    for _ in range(n):
        q, qd, tau, F = rng.uniform(-3, 3, 4), rng.normal(size=4), rng.normal(size=4), rng.normal(size=6)
        ref = robot.forward_dynamics(q, qd, tau, F)
        worst = max(worst, float(np.abs(fd(q, qd, tau, F) - ref).max() / max(1.0, np.abs(ref).max())))
    return worst


def per_call(robot, rows, quick):
    n = 2000 if quick else 20000
    rng = np.random.default_rng(0)
    q, qd, tau, F = rng.normal(size=4), rng.normal(size=4), rng.normal(size=4), rng.normal(size=6)
    fast = robot.compiled()
    ctrl = make_controller("adaptive", robot)
    step = ca.Function(
        "adaptive_step",
        ctrl.function.sx_in(),
        [ca.vertcat(*ctrl.function.call(ctrl.function.sx_in()))],
        CONTROLLER_INPUTS,
        ["tau_zdot"],
    )
    fast_ctrl = build_fast_module(
        [Method(step, tuple(CONTROLLER_INPUTS), n_optional=1, defaults=(ctrl.p0,))], stem="bench_ctrl"
    )
    ctrl_args = [0.3, q, qd, np.full(6, 2.25), q * 0.9, qd * 0.9, tau, F]
    p0 = robot.inertial_parameters()
    cases = {
        "forward_dynamics": (
            robot.functions["forward_dynamics"],
            [q, qd, tau, F, p0],
            lambda: fast.forward_dynamics(q, qd, tau, F),
        ),
        "inverse_dynamics": (
            robot.functions["inverse_dynamics"],
            [q, qd, tau, F, p0],
            lambda: fast.inverse_dynamics(q, qd, tau, F),
        ),
        "mass_matrix": (robot.functions["mass_matrix"], [q, p0], lambda: fast.mass_matrix(q)),
        "adaptive controller": (step, [*ctrl_args, ctrl.p0], lambda: fast_ctrl.adaptive_step(*ctrl_args)),
    }
    c_loop = c_loop_seconds(
        [
            (fn, [np.atleast_1d(a) for a in args], 1_000_000 if not quick else 100_000)
            for fn, args, _ in cases.values()
        ]
    )
    pin = _pinocchio()
    if pin is not None:
        model, data = pin.pinocchio_model(robot)
        import pinocchio

        worst = pinocchio_agreement(pin, model, data, robot)
        rows.append(
            (
                "per_call",
                "Pinocchio vs casadi-manip forward dynamics, max relative difference",
                worst,
                "-",
                None,
                None,
            )
        )
        if worst > 1e-9:
            raise SystemExit(
                f"Pinocchio's model disagrees with casadi-manip by {worst:.3g} > 1e-9: not timing it"
            )
        xq, xv, xt = q * np.r_[robot.params.r, 1, 1, 1], qd * np.r_[robot.params.r, 1, 1, 1], tau
        pin_fd = per_call_seconds(lambda: pinocchio.aba(model, data, xq, xv, xt), n)
        pin_crba = per_call_seconds(lambda: pinocchio.crba(model, data, xq), n)
    for name, (fn, args, compiled_call) in cases.items():
        interp = per_call_seconds(lambda fn=fn, args=args: fn(*args), max(200, n // 20))
        comp = per_call_seconds(compiled_call, n)
        cl = c_loop[fn.name()]
        base = f"{name} interpreted"
        rows.append(("per_call", base, interp, "s", None, None))
        rows.append(("per_call", f"{name} compiled (Python)", comp, "s", base, interp / comp))
        rows.append(("per_call", f"{name} C loop", cl, "s", base, interp / cl))
        if pin is not None and name in ("forward_dynamics", "mass_matrix"):
            pt = pin_fd if name == "forward_dynamics" else pin_crba
            rows.append(("per_call", f"{name} Pinocchio (Python bindings)", pt, "s", base, interp / pt))
            rows.append(
                (
                    "per_call",
                    f"{name} compiled (Python) vs Pinocchio (Python)",
                    comp,
                    "s",
                    f"{name} Pinocchio (Python bindings)",
                    pt / comp,
                )
            )


#: The rollouts the closed-loop suite times: row label -> ClosedLoop.rollout keywords (parameters bound).
ROLLOUTS = {
    "compiled RK4 rollout": {},
    "sampled-data rollout (zoh), RK4 plant": {"sampling": "zoh"},
    "sampled-data rollout (zoh), RK3 plant": {"sampling": "zoh", "plant_scheme": "rk3"},
    "sampled-data rollout (zoh), midpoint plant": {"sampling": "zoh", "plant_scheme": "midpoint"},
}
CLOSED_LOOP_ROUNDS = 5  #: interleaved rounds of the rollouts' C loops (each a median of 15 repeats)


def _closed_loops() -> dict:
    """``key -> (ClosedLoop, X0, row prefix, C-loop calls per repeat)``: the adaptive law on the
    paper's robot (Section 4's last scenario) and on the 7-joint chain of the scaling suite (its
    home reference, no wrench)."""
    from casadi_manip.codegen.bundle import bundle_closed_loop

    _, paper = bundle_closed_loop(
        cm.MobileManipulator(), "adaptive", reference=cm.paper.eq60_reference(), wrench=cm.paper.pulse_eq64()
    )
    _, seven = bundle_closed_loop(scaling.chain(7), "adaptive")
    return {
        4: (paper, paper.initial_state(Q0_EQ62, np.zeros(4)), "", 60),
        7: (seven, seven.initial_state(seven.plant.q_home, np.zeros(7)), "chain 7: ", 15),
    }


def _plant_states(result) -> np.ndarray:
    """The interleaved plant states ``(n_state, samples)`` of a SimulationResult after t = 0."""
    n = result.q.shape[1]
    return np.stack([result.q[1:], result.qd[1:]], axis=2).reshape(-1, 2 * n).T


def _closed_loop_rows(rows: list, loop, X0: np.ndarray, prefix: str, timed: dict, repeats: int) -> None:
    """The rows of one closed loop: cvodes (rtol 1e-12, the baseline), each rollout's C-loop time
    (``timed``: label -> (seconds, Function)) and its largest joint error against cvodes of the
    same loop (the continuous one, or the sampled-data one for a zoh rollout), and the gap
    between the sampled-data and the continuous loop."""
    from tests.reference.sampled import max_joint_error, sampled_data_cvodes

    ns = loop.plant.n_state
    q0, qd0 = X0[0:ns:2], X0[1:ns:2]
    base = f"{prefix}CasADi cvodes (rtol 1e-12)"
    cv = once_seconds(lambda: loop.run(q0, qd0), repeats)
    rows.append(("closed_loop_1s", base, cv, "s", None, None))
    continuous, sampled = _plant_states(loop.run(q0, qd0)), sampled_data_cvodes(loop, X0, 1000, 1e-3)
    for label, (seconds, f) in timed.items():
        rows.append(("closed_loop_1s", f"{prefix}{label} (C loop)", seconds, "s", base, cv / seconds))
        ref, against = (
            (continuous, "cvodes")
            if label == "compiled RK4 rollout"
            else (sampled, "cvodes of the sampled-data loop")
        )
        rows.append(
            (
                "closed_loop_1s",
                f"{prefix}{label}: max joint error vs {against} [rad]",
                max_joint_error(np.array(f(X0, 0.0, 1e-3)), ref, ns),
                "-",
                None,
                None,
            )
        )
    gap = f"{prefix}sampled-data vs continuous loop (both cvodes): max joint error [rad]"
    rows.append(("closed_loop_1s", gap, max_joint_error(sampled, continuous, ns), "-", None, None))


def closed_loop(robot, rows, quick):
    """The 1-s closed loop at 1 kHz on the paper's robot (4 joints, Section 4's last scenario) and
    on the 7-joint chain: cvodes, the continuous RK4 rollout (the controller in every stage) and
    the sampled-data rollouts (the controller once per sample, its torque held), timed in C in
    interleaved rounds; the largest joint error of each against cvodes of the same loop."""
    loops = _closed_loops()
    repeats, rounds = (3, 2) if quick else (7, CLOSED_LOOP_ROUNDS)
    fns = {
        (dof, label): loop.rollout(1000, parameters="nominal", **options)
        for dof, (loop, *_) in loops.items()
        for label, options in ROLLOUTS.items()
    }
    names = {key: f"rollout{key[0]}_{i % len(ROLLOUTS)}" for i, key in enumerate(fns)}
    cases = [
        (
            ca.Function(f"{names[key]}_r{k}", f.mx_in(), f.call(f.mx_in())),
            [loops[key[0]][1], np.array([0.0]), np.array([1e-3])],
            max(2, loops[key[0]][3] // (4 if quick else 1)),
        )
        for k in range(rounds)
        for key, f in fns.items()
    ]
    by_round = c_loop_seconds(cases)
    c_loop = {
        key: statistics.median(by_round[f"{name}_r{k}"] for k in range(rounds)) for key, name in names.items()
    }
    for dof, (loop, X0, prefix, _) in loops.items():
        _closed_loop_rows(
            rows,
            loop,
            X0,
            prefix,
            {label: (c_loop[dof, label], fns[dof, label]) for label in ROLLOUTS},
            repeats,
        )
    loop, X0, _, _ = loops[4]
    base = "CasADi cvodes (rtol 1e-12)"
    cv = next(r[2] for r in rows if r[1] == base)
    q0, qd0 = X0[0 : loop.plant.n_state : 2], X0[1 : loop.plant.n_state : 2]
    cv8 = once_seconds(lambda: loop.run(q0, qd0, rtol=1e-8, atol=1e-8), repeats)
    rows.append(("closed_loop_1s", "CasADi cvodes (rtol 1e-8)", cv8, "s", base, cv / cv8))
    fast = build_fast_module(
        [Method(fns[4, "compiled RK4 rollout"], ("X0", "t0", "h"))], stem="bench_rollout"
    )
    py = per_call_seconds(lambda: fast.closed_loop_rollout(X0, 0.0, 1e-3), 5 if quick else 50)
    rows.append(("closed_loop_1s", "compiled RK4 rollout (Python)", py, "s", base, cv / py))
    pin = _pinocchio()
    if pin is not None:
        model, data = pin.pinocchio_model(robot)
        cl = c_loop[4, "compiled RK4 rollout"]
        sp = once_seconds(lambda: pin.scipy_adaptive_simulation(model, data, robot), 1 if quick else 3)
        rows.append(("closed_loop_1s", "scipy RK45 + Pinocchio (rtol 1e-8)", sp, "s", base, cv / sp))
        sp3 = once_seconds(
            lambda: pin.scipy_adaptive_simulation(model, data, robot, rtol=1e-3, atol=1e-6), 1 if quick else 3
        )
        rows.append(
            ("closed_loop_1s", "scipy RK45 + Pinocchio (scipy defaults, rtol 1e-3)", sp3, "s", base, cv / sp3)
        )
        rows.append(
            (
                "closed_loop_1s",
                "compiled RK4 rollout (C loop) vs scipy + Pinocchio (rtol 1e-3)",
                cl,
                "s",
                "scipy RK45 + Pinocchio (scipy defaults, rtol 1e-3)",
                sp3 / cl,
            )
        )


def batch(robot, rows, quick):
    n = 20_000 if quick else 100_000
    full = robot.functions["forward_dynamics"]
    ins = full.sx_in()[:4]  # the nominal parameters bound, as a deployed batch would
    fd = ca.Function(
        "forward_dynamics",
        ins,
        [full(*ins, robot.inertial_parameters())],
        full.name_in()[:4],
        full.name_out(),
    )
    rng = np.random.default_rng(1)
    args = [rng.uniform(-0.25, 0.25, (k, n)) for k in (4, 4, 4, 6)]
    serial = fd.map(n, "serial")
    threaded = fd.map(n, "thread", os.cpu_count() or 2)
    t_serial = once_seconds(lambda: serial(*args), 3)
    t_thread = once_seconds(lambda: threaded(*args), 3)
    c = batch_seconds(fd, n, os.cpu_count() or 2)
    base = "Function.map serial (interpreted)"
    rows.append(("batch_100k", base, n / t_serial, "evaluations/s", None, None))
    rows.append(
        (
            "batch_100k",
            "Function.map thread (interpreted)",
            n / t_thread,
            "evaluations/s",
            base,
            t_serial / t_thread,
        )
    )
    rows.append(
        (
            "batch_100k",
            "generated C, one thread",
            n / c["serial"],
            "evaluations/s",
            base,
            t_serial / c["serial"],
        )
    )
    rows.append(
        (
            "batch_100k",
            "generated C, OpenMP",
            n / c["openmp"],
            "evaluations/s",
            "generated C, one thread",
            c["serial"] / c["openmp"],
        )
    )


def montecarlo(robot, rows, quick):
    from casadi_manip.studies.montecarlo import MonteCarlo

    mc = MonteCarlo(model=robot.model)
    mc.compiled()  # compile (or load from the cache) before timing
    draws = 200 if quick else 2000
    runs = draws * len(mc.controllers)
    single = mc.run(20, seed=1, threads=1)["seconds"] / (20 * len(mc.controllers))
    rows.append(("montecarlo", "one run on one thread", single, "s", None, None))
    seconds = mc.run(draws, seed=1)["seconds"]
    name = "10,000 closed-loop 1-s runs, compiled rollout, threads" if not quick else f"{runs} runs"
    rows.append(("montecarlo", name, seconds, "s", None, None))
    rows.append(
        (
            "montecarlo",
            "runs/s on all cores",
            runs / seconds,
            "runs/s",
            "one run on one thread",
            single * runs / seconds,
        )
    )


def nmpc(robot, rows, quick):
    """Per-step solve time of the NMPC (horizon 10, 10 ms) in closed loop on Eq. 59 with
    the Eq. 64 pulse and the adaptive estimate: IPOPT, and SQP + qrqp."""
    from casadi_manip.optimal import simulate_nmpc
    from casadi_manip.paper import eq59_reference, pulse_eq64

    t_final = 0.2 if quick else 1.0
    med = {}
    for solver in ("ipopt", "sqpmethod"):
        res = simulate_nmpc(
            robot, eq59_reference(), pulse_eq64(), estimator="adaptive", t_final=t_final, solver=solver
        )
        med[solver] = float(np.median(res.solve_times))
    rows.append(("nmpc", "solve per step, IPOPT", med["ipopt"], "s", None, None))
    rows.append(
        (
            "nmpc",
            "solve per step, SQP + qrqp (interpreted)",
            med["sqpmethod"],
            "s",
            "solve per step, IPOPT",
            med["ipopt"] / med["sqpmethod"],
        )
    )


def _format(value, unit):
    if unit == "-":
        return f"{value:12.3g}"
    if unit == "ops":
        return f"{value:9.0f} ops"
    if unit == "s":
        for scale, name in ((1e-6, "ns"), (1e-3, "us"), (1.0, "ms")):
            if value < scale:
                return f"{value / scale * 1e3:9.3g} {name}"
        return f"{value:9.3g} s"
    if unit == "runs/s":
        return f"{value:9.4g} {unit}"
    return f"{value / 1e6:9.3g} M{unit}"


def _target(key, unit) -> Target | None:
    """The target of a row: a ``Target``, or the ``(bound, unit)`` of :data:`TARGETS` (a time at
    most, a rate at least)."""
    target = TARGETS.get(key)
    if target is None or isinstance(target, Target):
        return target
    bound, _ = target
    text = f"{'<=' if unit == 's' else '>='} {_format(bound, unit).strip()}"
    return Target(bound, "value", unit == "s", text)


def _ratio_is(suite: str, unit: str) -> str:
    """How a row's ratio is formed: the speed-up over the baseline (a time's inverse ratio, a
    rate's ratio), except in the scaling suite, where it is always ours / baseline."""
    return "value / baseline" if suite == scaling.SUITE or unit != "s" else "baseline / value"


SUITES = ("per_call", "closed_loop", "batch", "montecarlo", "nmpc", "nmpc_rti", "scaling")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out",
        default=None,
        help="JSON output file (default benchmarks/results.json for "
        "every suite, benchmarks/results_<suites>.json for some)",
    )
    parser.add_argument("--quick", action="store_true", help="fewer repeats (a smoke run)")
    parser.add_argument("--model", default="consistent", choices=cm.MobileManipulator.models())
    parser.add_argument(
        "--suite", action="append", choices=SUITES, help="run this suite only (repeatable; default: all)"
    )
    parser.add_argument(
        "--ckd-python",
        default=None,
        help="python of the environment with casadi_kin_dyn "
        "(default $CKD_PYTHON; without it the scaling suite skips casadi_kin_dyn)",
    )
    args = parser.parse_args(argv)
    chosen = [s for s in SUITES if s in (args.suite or SUITES)]
    out = args.out or (
        "benchmarks/results.json"
        if len(chosen) == len(SUITES)
        else f"benchmarks/results_{'_'.join(chosen)}.json"
    )
    load_start = list(os.getloadavg()) if hasattr(os, "getloadavg") else None
    robot = cm.MobileManipulator(args.model)
    rows: list = []
    notes: list[str] = []
    ckd = scaling.ckd_python(args.ckd_python)
    suites = {
        "per_call": per_call,
        "closed_loop": closed_loop,
        "batch": batch,
        "montecarlo": montecarlo,
        "nmpc_rti": rti_suite.nmpc_rti,
        "nmpc": nmpc,
        "scaling": lambda robot, rows, quick: scaling.run(rows, quick, ckd, notes),
    }
    for name in chosen:
        print(f"running {name} ...", file=sys.stderr)
        suites[name](robot, rows, args.quick)
    print(f"{'suite':15s} {'case':55s} {'median':>13s}  {'ratio':>8s}  baseline")
    out_rows = []
    for suite, case, value, unit, base, ratio in rows:
        target = _target((suite, case), unit)
        met = None if target is None else target.met(value, ratio)
        verdict = "no baseline" if met is None else ("met" if met else "MISSED")
        flag = "" if target is None else f"  [target {target.describe()}: {verdict}]"
        ratio_txt = f"{ratio:8.3g}x" if ratio is not None else " " * 9
        print(f"{suite:15s} {case:55s} {_format(value, unit)}  {ratio_txt}  {base or '(baseline)'}{flag}")
        out_rows.append(
            {
                "suite": suite,
                "case": case,
                "median": value,
                "unit": unit,
                "baseline": base,
                "ratio": ratio,
                "ratio_is": _ratio_is(suite, unit),
                "target": None if target is None else target.bound,
                "target_on": None if target is None else target.on,
                "target_text": None if target is None else target.describe(),
                "target_met": met,
            }
        )
    if "scaling" in chosen:
        print(scaling.ops_table(rows))
    for note in notes:
        print(f"note: {note}")
    meta = {
        "model": args.model,
        "machine": platform.machine(),
        "python": platform.python_version(),
        "casadi": ca.__version__,
        "cpus": os.cpu_count(),
        "quick": args.quick,
        "suites": chosen,
        "load_average_start": load_start,
        "load_average_end": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        "notes": notes,
    }
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    Path(out).write_text(json.dumps({"meta": meta, "results": out_rows}, indent=2) + "\n")
    print(f"wrote {out}", file=sys.stderr)
    return 0
