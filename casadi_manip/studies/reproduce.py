"""``casadi-manip reproduce``: every simulation of Section 4, its figures, metrics and report."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path

import casadi as ca
import numpy as np

from .. import report
from .._budget import check_memory
from .._checks import as_choice, as_positive
from .._output import check_output_folder, output_folder
from ..analysis.lyapunov import evaluate_lyapunov
from ..control import make_controller
from ..control.base import default_gain
from ..model.paper import MobileManipulator
from ..simulate.closed_loop import ClosedLoop
from .scenarios import CLAIMS, section4_scenarios

__all__ = ["reproduce"]

LAMBDA_SCALES = (0.25, 0.5, 1.0, 2.0, 4.0)
GAMMA_SCALES = (0.1, 1.0, 10.0)
#: The largest output step: at least two samples of every 1-s run [s].
MAX_DT = 0.5
#: Bytes kept per output sample of one closed-loop run (t, q, qd, qdd, tau, the references,
#: the wrench, F_hat and the controller state: about 60 doubles), with a factor of 2 for the
#: figures and the metrics computed from them.
_BYTES_PER_SAMPLE = 2 * 8 * 64


class _Runner:
    """Runs closed loops of one plant, building each controller once per gain set.

    The gains are the robot's own (``robot.controller_defaults``: Eqs. 65-66 for the
    paper's robot), scaled by the sweep's factors.
    """

    def __init__(self, robot, dt: float, progress: Callable[[str], None]):
        self.robot, self.dt, self.progress = robot, dt, progress
        self._controllers: dict = {}
        self._results: dict = {}

    def controller(self, name: str, lam_scale: float = 1.0, gam_scale: float = 1.0):
        key = (name, lam_scale, gam_scale)
        if key not in self._controllers:
            gains = {}
            if name != "feedforward" and lam_scale != 1.0:
                gains["Lam"] = np.asarray(default_gain(self.robot, "Lambda")) * lam_scale
            if name == "adaptive" and gam_scale != 1.0:
                gains["Gam"] = np.asarray(default_gain(self.robot, "Gamma")) * gam_scale
            self._controllers[key] = make_controller(name, self.robot, **gains)
        return self._controllers[key]

    def run(self, scenario, name: str, lam_scale: float = 1.0, gam_scale: float = 1.0):
        if name != "adaptive":
            gam_scale = 1.0  # only the adaptive law has a Gamma: reuse its baselines' runs
        if name == "feedforward":
            lam_scale = 1.0
        key = (scenario.name, name, lam_scale, gam_scale)
        if key not in self._results:
            self._results[key] = self._simulate(scenario, name, lam_scale, gam_scale)
        return self._results[key]

    def _simulate(self, scenario, name: str, lam_scale: float, gam_scale: float):
        ctrl = self.controller(name, lam_scale, gam_scale)
        wrench_input = scenario.controllers[name]
        if isinstance(wrench_input, str):  # "exact": the controller knows the true profile
            wrench_input = scenario.wrench
        loop = ClosedLoop(self.robot, ctrl, scenario.reference, scenario.wrench, wrench_input)
        r0 = scenario.reference(0.0)
        q0 = r0[0] if scenario.q0 is None else scenario.q0
        qd0 = r0[1] if scenario.q0 is None else np.zeros(self.robot.n_dof)
        start = time.perf_counter()
        result = loop.run(q0, qd0, t_final=1.0, dt=self.dt)
        self.progress(f"  {scenario.name:24s} {name:24s} Lam x{lam_scale:<5g} Gam x{gam_scale:<5g} "
                      f"{time.perf_counter() - start:5.2f} s")
        return result


def _kinematic_check(robot, out: Path, dt: float) -> dict:
    """Section 4.1, Figs. 2-4: a tool path from Eq. 59 (wrist joints too), its joint rates
    recovered by Eq. 11, integrated back and mapped through the forward kinematics."""
    t = ca.SX.sym("t")
    base = 5.2360 * t**2 - 7.8540 * t**3 + 3.1416 * t**4
    q7d = ca.vertcat(*[base + 0.1 * k for k in range(robot.n_joints)])
    q7dot = ca.jacobian(q7d, t)
    pdot = robot.functions["tool_jacobian"](q7d) @ q7dot
    q7 = ca.SX.sym("q7", robot.n_joints)
    ode = robot.functions["inverse_velocity"](q7, pdot)
    grid = np.arange(1, round(1.0 / dt) + 1) * dt
    sim = ca.integrator("eq11_inverse_kinematics", "cvodes", {"t": t, "x": q7, "ode": ode}, 0.0, list(grid),
                        {"abstol": 1e-12, "reltol": 1e-12})
    ts = np.concatenate([[0.0], grid])
    path = ca.Function("desired", [t], [q7d, q7dot, pdot])
    Q7d, Q7dot, Pdot = (np.array(M) for M in path.map(ts.size)(ts[None, :]))
    Q7 = np.column_stack([Q7d[:, 0], np.array(sim(x0=Q7d[:, 0])["xf"])])
    T = robot.functions["tool_transform"].map(ts.size)
    p_des = np.array(T(Q7d))[0:3, 3::4].T
    p_rec = np.array(T(Q7))[0:3, 3::4].T
    qd_inv = np.array(robot.functions["inverse_velocity"].map(ts.size)(Q7, Pdot)).T
    report.kinematic_check((out / "fig02_tool_position.png", out / "fig03_tool_velocity.png",
                            out / "fig04_joint_velocities.png"), ts, p_des, Pdot.T, Q7dot.T, qd_inv, p_rec)
    return {"tool_position_recovery_max_mm": float(1000 * np.abs(p_rec - p_des).max()),
            "joint_rate_difference_max": float(np.abs(qd_inv - Q7dot.T).max())}


def _count(k: int) -> str:
    return ("no", "one", "two", "three", "four", "five")[k] if 0 <= k <= 5 else str(k)


def _force_analysis(robot, result) -> dict:
    """How much of F_hat - F lies in the null space of J^T over the adaptive run."""
    Ft = result.F_hat - result.wrench
    n_dof = robot.n_dof
    J = np.array(robot.functions["wrench_jacobian"].map(result.t.size)(result.q.T)).reshape(6, -1, n_dof)
    J = J.transpose(1, 0, 2)  # (N, 6, n)
    frac, visible = [], []
    for Jk, fk in zip(J, Ft):
        P = Jk @ np.linalg.solve(Jk.T @ Jk, Jk.T)  # projector onto range(J) = complement of null(J^T)
        n = np.linalg.norm(fk)
        frac.append(np.linalg.norm(fk - P @ fk) / n if n > 0 else 0.0)
        visible.append(np.linalg.norm(P @ fk))
    init, final = float(np.linalg.norm(Ft[0])), float(np.linalg.norm(Ft[-1]))
    converges = final <= 0.1 * init
    return {"null_space_fraction": {"mean": float(np.mean(frac)), "final": float(frac[-1])},
            "initial_error_norm": init, "final_error_norm": final, "visible_error_final": float(visible[-1]),
            "converges": bool(converges),
            "comment": (f"J^T is {n_dof}x6, so at least {_count(6 - n_dof)} wrench directions are invisible to the joints. "
                        f"||F_hat - F|| goes from {init:.3g} to {final:.3g}; at the end "
                        f"{100 * frac[-1]:.1f} % of it lies in the null space of J^T (run mean "
                        f"{100 * np.mean(frac):.1f} %), and the visible part is {visible[-1]:.3g}. "
                        + ("F_hat converges to F." if converges else
                           "F_hat does not converge to the true wrench: Fig. 16's claim does not hold; "
                           "only J^T F_hat tracks J^T F."))}


def _lyapunov(robot, controller, result) -> dict:
    L = evaluate_lyapunov(robot, controller, result)
    steady = (result.t < 0.6 - 1e-9) | (result.t > 0.8 + 1e-9)  # constant wrench there
    diff = np.abs(L["Vdot"] - L["Vdot_paper"])[steady]
    return {"max_abs_Vdot_minus_paper": float(diff.max()), "max_Vdot": float(L["Vdot"][steady].max()),
            "fraction_positive_Vdot": float(np.mean(L["Vdot"][steady] > 1e-12)),
            "max_abs_Vdot_minus_derived": float(np.abs(L["Vdot"] - L["Vdot_derived"]).max()),
            "comment": ("Eq. 56 writes s^T D D^-1 (J^T F~ - Lam s) = s^T J^T F~ - s^T Lam s, dropping the D in "
                        "s^T D Lam s, and Eq. 53 drops 1/2 s^T D' s from the derivative of 1/2 s^T D s. The "
                        "true derivative for a constant wrench is -s^T D Lam s + 1/2 s^T D' s (the run confirms "
                        f"it to {np.abs(L['Vdot'] - L['Vdot_derived']).max():.2g}), not -s^T Lam s (largest gap "
                        f"{diff.max():.3g}). Neither term has a sign in general (D Lam is not symmetric, D' is "
                        "indefinite), so Eq. 58 and the stability proof built on it do not follow. Along this "
                        f"run V' is positive at {100 * np.mean(L['Vdot'][steady] > 1e-12):.1f} % of the samples "
                        f"(max {L['Vdot'][steady].max():.3g}) while the wrench is constant; at the pulse edges "
                        "(t = 0.6, 0.8) V jumps with F.")}


def reproduce(out: str | Path = "results", model: str = "consistent", *, eq61: str = "offset",
              dt: float = 1e-3, sweep: bool = True, progress: Callable[[str], None] = print) -> dict:
    """Run Section 4 and write figures, ``metrics.json`` and ``report.md`` into ``out``.

    Everything is written into a temporary folder first and swapped in for ``out`` at
    the end (:func:`casadi_manip._output.output_folder`), so a failure leaves ``out`` as
    it was, and a success replaces it as a whole: what it held before is gone.  Every
    argument, the output folder and the memory (``dt`` sets the samples kept) are checked
    before any work (``ValueError``).  Returns the metrics dictionary (the
    ``metrics.json`` schema).
    """
    from ..model.variants import resolve_variant
    from ..simulate.signals import EQ61_REPAIRS

    check_output_folder(out, "out")
    resolve_variant(model)  # ValueError naming the variants
    eq61 = as_choice(eq61, "eq61", EQ61_REPAIRS)
    dt = as_positive(dt, "dt")
    if dt > MAX_DT:
        raise ValueError(f"dt (--dt) must be at most {MAX_DT:g} s (two samples of each 1-s run), got {dt:g}")
    if not isinstance(sweep, bool):
        raise ValueError(f"sweep must be True or False, got {sweep!r}")
    if not callable(progress):
        raise ValueError(f"progress must be a callable taking a str, got {type(progress).__name__}")
    runs = len(CLAIMS) * (len(LAMBDA_SCALES) * len(GAMMA_SCALES) * 2) if sweep else 0
    scenarios = {s.name: s for s in section4_scenarios(eq61)}
    runs += sum(len(s.controllers) for s in scenarios.values())
    check_memory(runs * (1.0 / dt + 1) * _BYTES_PER_SAMPLE, f"dt={dt:g} (--dt)",
                 f"{runs} runs of 1 s keep {1.0 / dt:.3g} samples each; use a larger dt")
    with output_folder(out) as tmp:
        metrics = _reproduce_into(tmp, model, eq61, scenarios, dt, sweep, progress)
    progress(f"moved the results into {out}/")
    return metrics


def _reproduce_into(out: Path, model: str, eq61: str, scenarios: dict, dt: float, sweep: bool,
                    progress: Callable[[str], None]) -> dict:
    start = time.perf_counter()
    robot = MobileManipulator(model)
    runner = _Runner(robot, dt, progress)
    progress(f"casadi-manip reproduce: model {robot.model}, Eq. 61 reading {eq61!r}, output every {dt:g} s")
    progress("Section 4.1 kinematics (Figs. 2-4)")
    kin = _kinematic_check(robot, out, dt)
    metrics: dict = {"scenarios": {}}
    results: dict = {}
    progress("Section 4 scenarios")
    for sc in scenarios.values():
        runs = {name: runner.run(sc, name) for name in sc.controllers}
        results[sc.name] = runs
        metrics["scenarios"][sc.name] = {name: report.compute_metrics(r) for name, r in runs.items()}
        fj, ft, fq = sc.figures
        report.joint_comparison(out / f"fig{fj:02d}_joints_{sc.name}.png", runs, sc.description)
        if ft:
            report.tool_comparison(out / f"fig{ft:02d}_tool_{sc.name}.png", runs, sc.description)
            report.workspace_path(out / f"fig{ft:02d}_workspace_{sc.name}.png", runs, sc.description)
        report.torque_comparison(out / f"fig{fq:02d}_torques_{sc.name}.png", runs, sc.description)
        for name, r in runs.items():
            r.to_npz(out / f"run_{sc.name}_{name}.npz")
    adaptive_run = results["impedance_vs_adaptive"]["adaptive"]
    report.force_estimate(out / "fig16_force_estimate.png", adaptive_run, "Eq. 57 estimate vs the wrench of Eq. 64")
    claims, sweep_rows = [], []
    for text, sc_name, base, ctrl, value in CLAIMS:
        m = metrics["scenarios"][sc_name]
        claims.append({"claim": text, "scenario": sc_name, "baseline": base, "controller": ctrl,
                       "paper_value": value, "ours": report.compare(m[base], m[ctrl])})
    if sweep:
        progress("gain sweep")
        for text, sc_name, base, ctrl, value in CLAIMS:
            sc = scenarios[sc_name]
            for ls in LAMBDA_SCALES:
                for gs in GAMMA_SCALES if ctrl == "adaptive" else (1.0,):
                    a = report.compute_metrics(runner.run(sc, base, ls, gs))
                    b = report.compute_metrics(runner.run(sc, ctrl, ls, gs))
                    for metric, imp in report.compare(a, b).items():
                        sweep_rows.append({"claim": text, "gains": f"Λ×{ls:g}, Γ×{gs:g}", "metric": metric,
                                           **imp, "reproduced": report.is_reproduced(value, imp["reduction"],
                                                                                       imp["ratio"])})
    force = _force_analysis(robot, adaptive_run)
    lyap = _lyapunov(robot, runner.controller("adaptive"), adaptive_run)
    notes = [
        (f"Model variant {robot.model!r}; Eq. 61 read as {eq61!r} (docs/paper-errata.md); gains of Eq. 65 for every "
        "law; impedance in the last scenario uses the constant guess of Eq. 66."),
        (f"Section 4.1: the tool path recovered through Eq. 11 stays within "
        f"{kin['tool_position_recovery_max_mm']:.3g} mm of the desired one; the minimum-norm joint rates differ "
        f"from the generating ones by up to {kin['joint_rate_difference_max']:.3g} rad/s (the robot is redundant)."),
        "Tool position: the tool point with the wrist joints locked at zero.",
    ]
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    report.write_report(out / "report.md", metrics, claims, sweep_rows, force, lyap, notes)
    progress(f"wrote metrics.json, report.md and the figures in {time.perf_counter() - start:.1f} s")
    return metrics
