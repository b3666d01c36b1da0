"""``casadi-manip reproduce``: every simulation of Section 4, its figures, metrics and report."""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable, Sequence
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
from ..paper import MobileManipulator
from ..simulate.closed_loop import ClosedLoop
from .scenarios import CLAIMS, EQ61_ALTERNATIVE, EQ61_DEFAULT, EQ61_FORMULAS, section4_scenarios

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
    paper's robot), scaled by the sweep's factors. :meth:`run` keeps the result (the runs
    whose figures are drawn); :meth:`metrics` keeps only the metrics (the sweep).
    """

    def __init__(self, robot, dt: float, progress: Callable[[str], None]):
        self.robot, self.dt, self.progress = robot, dt, progress
        self._controllers: dict = {}
        self._results: dict = {}
        self._metrics: dict = {}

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

    @staticmethod
    def _key(scenario, name: str, lam_scale: float, gam_scale: float) -> tuple:
        if name != "adaptive":
            gam_scale = 1.0  # only the adaptive law has a Gamma: reuse its baselines' runs
        if name == "feedforward":
            lam_scale = 1.0
        return scenario.eq61, scenario.name, name, lam_scale, gam_scale

    def run(self, scenario, name: str, lam_scale: float = 1.0, gam_scale: float = 1.0):
        key = self._key(scenario, name, lam_scale, gam_scale)
        if key not in self._results:
            self._results[key] = self._simulate(scenario, *key[2:])
        return self._results[key]

    def metrics(self, scenario, name: str, lam_scale: float = 1.0, gam_scale: float = 1.0) -> dict:
        key = self._key(scenario, name, lam_scale, gam_scale)
        if key not in self._metrics:
            result = self._results[key] if key in self._results else self._simulate(scenario, *key[2:])
            self._metrics[key] = report.compute_metrics(result)
        return self._metrics[key]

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
        self.progress(
            f"  {scenario.eq61:12s} {scenario.name:24s} {name:24s} Lam x{lam_scale:<5g} "
            f"Gam x{gam_scale:<5g} {time.perf_counter() - start:5.2f} s"
        )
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
    sim = ca.integrator(
        "eq11_inverse_kinematics",
        "cvodes",
        {"t": t, "x": q7, "ode": ode},
        0.0,
        list(grid),
        {"abstol": 1e-12, "reltol": 1e-12},
    )
    ts = np.concatenate([[0.0], grid])
    path = ca.Function("desired", [t], [q7d, q7dot, pdot])
    Q7d, Q7dot, Pdot = (np.array(M) for M in path.map(ts.size)(ts[None, :]))
    Q7 = np.column_stack([Q7d[:, 0], np.array(sim(x0=Q7d[:, 0])["xf"])])
    T = robot.functions["tool_transform"].map(ts.size)
    p_des = np.array(T(Q7d))[0:3, 3::4].T
    p_rec = np.array(T(Q7))[0:3, 3::4].T
    qd_inv = np.array(robot.functions["inverse_velocity"].map(ts.size)(Q7, Pdot)).T
    report.kinematic_check(
        (
            out / "fig02_tool_position.png",
            out / "fig03_tool_velocity.png",
            out / "fig04_joint_velocities.png",
        ),
        ts,
        p_des,
        Pdot.T,
        Q7dot.T,
        qd_inv,
        p_rec,
    )
    return {
        "tool_position_recovery_max_mm": float(1000 * np.abs(p_rec - p_des).max()),
        "joint_rate_difference_max": float(np.abs(qd_inv - Q7dot.T).max()),
    }


def _count(k: int) -> str:
    return ("no", "one", "two", "three", "four", "five")[k] if 0 <= k <= 5 else str(k)


def _force_analysis(robot, result) -> dict:
    """How much of F̂ − F lies in the null space of Jᵀ over the adaptive run."""
    Ft = result.F_hat - result.wrench
    n_dof = robot.n_dof
    J = np.array(robot.functions["wrench_jacobian"].map(result.t.size)(result.q.T)).reshape(6, -1, n_dof)
    J = J.transpose(1, 0, 2)  # (N, 6, n)
    frac, visible = [], []
    for Jk, fk in zip(J, Ft, strict=False):
        P = Jk @ np.linalg.solve(Jk.T @ Jk, Jk.T)  # projector onto range(J) = complement of null(J^T)
        n = np.linalg.norm(fk)
        frac.append(np.linalg.norm(fk - P @ fk) / n if n > 0 else 0.0)
        visible.append(np.linalg.norm(P @ fk))
    init, final = float(np.linalg.norm(Ft[0])), float(np.linalg.norm(Ft[-1]))
    converges = final <= 0.1 * init
    return {
        "null_space_fraction": {"mean": float(np.mean(frac)), "final": float(frac[-1])},
        "initial_error_norm": init,
        "final_error_norm": final,
        "visible_error_final": float(visible[-1]),
        "converges": bool(converges),
        "comment": (
            f"Jᵀ is {n_dof}×6, so at least {_count(6 - n_dof)} wrench directions are invisible to the "
            f"joints. ‖F̂ − F‖ goes from {init:.3g} to {final:.3g}; at the end "
            f"{100 * frac[-1]:.1f} % of it lies in the null space of Jᵀ (run mean "
            f"{100 * np.mean(frac):.1f} %), and the visible part is {visible[-1]:.3g}. "
            + (
                "F̂ converges to F."
                if converges
                else "F̂ does not converge to the true wrench: Fig. 16's claim does not hold; "
                "only Jᵀ F̂ tracks Jᵀ F."
            )
        ),
    }


def _lyapunov(robot, controller, result) -> dict:
    L = evaluate_lyapunov(robot, controller, result)
    steady = (result.t < 0.6 - 1e-9) | (result.t > 0.8 + 1e-9)  # constant wrench there
    diff = np.abs(L["Vdot"] - L["Vdot_paper"])[steady]
    return {
        "max_abs_Vdot_minus_paper": float(diff.max()),
        "max_Vdot": float(L["Vdot"][steady].max()),
        "fraction_positive_Vdot": float(np.mean(L["Vdot"][steady] > 1e-12)),
        "max_abs_Vdot_minus_derived": float(np.abs(L["Vdot"] - L["Vdot_derived"]).max()),
        "comment": (
            "Eq. 56 writes sᵀ D D⁻¹ (Jᵀ F̃ − Λ s) = sᵀ Jᵀ F̃ − sᵀ Λ s, dropping the D in sᵀ D Λ s, "
            "and Eq. 53 drops ½ sᵀ Ḋ s from the derivative of ½ sᵀ D s. The true derivative for a "
            "constant wrench is −sᵀ D Λ s + ½ sᵀ Ḋ s (the run confirms it to "
            f"{np.abs(L['Vdot'] - L['Vdot_derived']).max():.2g}), not −sᵀ Λ s (largest gap "
            f"{diff.max():.3g}). Neither term has a sign in general (D Λ is not symmetric, Ḋ is "
            "indefinite), so Eq. 58 and the stability proof built on it do not follow. Along this "
            f"run V̇ is positive at {100 * np.mean(L['Vdot'][steady] > 1e-12):.1f} % of the samples "
            f"(max {L['Vdot'][steady].max():.3g}) while the wrench is constant; at the pulse edges "
            "(t = 0.6, 0.8) V jumps with F."
        ),
    }


def _readings(eq61: str, sweep: bool) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The Eq. 61 readings of the claims table (``eq61`` first, then every other one) and of
    the sweep (``eq61`` and the main other candidate)."""
    from ..paper import EQ61_REPAIRS

    every = (eq61, *(r for r in EQ61_REPAIRS if r != eq61))
    other = EQ61_ALTERNATIVE if eq61 == EQ61_DEFAULT else EQ61_DEFAULT
    return every, ((eq61, other) if sweep else ())


def reproduce(
    out: str | Path = "results",
    model: str = "consistent",
    *,
    eq61: str = EQ61_DEFAULT,
    dt: float = 1e-3,
    sweep: bool = True,
    progress: Callable[[str], None] = print,
) -> dict:
    """Run Section 4 and write figures, ``figures.pdf``, ``sweep.csv``, ``metrics.json`` and
    ``report.md`` into ``out``.

    The figures, metrics and verdicts use the Eq. 61 reading ``eq61``; the claims are also
    evaluated under every other reading (the table "How much each claim depends on Eq. 61"),
    and the gain sweep runs under ``eq61`` and the other main candidate (``"coefficient"`` and
    ``"offset"``, docs/paper-errata.md).

    Everything is written into a temporary folder first and swapped in for ``out`` at
    the end (:func:`casadi_manip._output.output_folder`), so a failure leaves ``out`` as
    it was, and a success replaces it as a whole: what it held before is gone.  Every
    argument, the output folder and the memory (``dt`` sets the samples kept) are checked
    before any work (``ValueError``).

    Parameters
    ----------
    out : str or Path, optional
        Output folder (default ``results``).
    model : str, optional
        Model variant of the paper's robot (default ``"consistent"``).
    eq61 : str, optional
        Reading of Eq. 61, a key of ``EQ61_REPAIRS`` (default ``"coefficient"``).
    dt : float, optional
        Output step [s], at most :data:`MAX_DT`; verdicts need ``dt <= 0.01``.
    sweep : bool, optional
        Run the gain sweep (Λ and Γ scaled).
    progress : callable, optional
        Receives one line of text per step.

    Returns
    -------
    dict
        The metrics dictionary (the ``metrics.json`` schema).
    """
    from ..paper import EQ61_REPAIRS
    from ..paper.variants import resolve_variant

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
    readings, sweep_readings = _readings(eq61, sweep)
    scenarios = {r: {s.name: s for s in section4_scenarios(r)} for r in readings}
    kept = sum(len(s.controllers) for s in scenarios[eq61].values()) + 1  # the figures' runs and one more
    check_memory(
        kept * (1.0 / dt + 1) * _BYTES_PER_SAMPLE,
        f"dt={dt:g} (--dt)",
        f"{kept} runs of 1 s keep {1.0 / dt:.3g} samples each; use a larger dt",
    )
    with output_folder(out) as tmp:
        metrics = _reproduce_into(tmp, model, scenarios, sweep_readings, dt, progress)
    progress(f"moved the results into {out}/")
    return metrics


def _compare(runner: _Runner, scenario, claim, lam_scale: float = 1.0, gam_scale: float = 1.0) -> dict:
    """The metrics of the claim's baseline A and controller B in ``scenario`` and their comparison."""
    a = runner.metrics(scenario, claim.baseline, lam_scale, gam_scale)
    b = runner.metrics(scenario, claim.controller, lam_scale, gam_scale)
    return {"metrics_a": a, "metrics_b": b, "compare": report.compare(a, b)}


def _verdict(claim, compared: dict, dt: float) -> str:
    """The verdict on the claim's metric and reading; not assessed when ``dt`` is too coarse."""
    if dt > report.VERDICT_MAX_DT * (1 + 1e-9):
        return report.NOT_ASSESSED
    return report.verdict(claim.paper_value, compared["compare"][report.CLAIM_METRIC][report.READING])


def _claims(runner: _Runner, scenarios: dict, dt: float) -> list[dict]:
    """Every claim under the first reading of ``scenarios`` and, beside it, under every reading."""
    out = []
    for claim in CLAIMS:
        compared = {
            reading: _compare(runner, by_name[claim.scenario], claim)
            for reading, by_name in scenarios.items()
        }
        by_reading = {
            reading: {
                **c["compare"][report.CLAIM_METRIC],
                "verdict": _verdict(claim, c, dt),
                "baseline_value": c["metrics_a"][report.CLAIM_METRIC],
                "controller_value": c["metrics_b"][report.CLAIM_METRIC],
            }
            for reading, c in compared.items()
        }
        first = next(iter(compared.values()))
        out.append(
            {
                **dataclasses.asdict(claim),
                "claim": claim.text,
                "metric": report.CLAIM_METRIC,
                "ours": first["compare"],
                "verdict": _verdict(claim, first, dt),
                "eq61": by_reading,
            }
        )
    return out


def _sweep(runner: _Runner, scenarios: dict, readings: Sequence[str], dt: float) -> list[dict]:
    """One row per reading, claim and gain set (Λ scaled for every law, Γ for the adaptive one)."""
    rows = []
    for reading in readings:
        for claim in CLAIMS:
            sc = scenarios[reading][claim.scenario]
            adaptive = "adaptive" in (claim.baseline, claim.controller)
            for ls in LAMBDA_SCALES:
                for gs in GAMMA_SCALES if adaptive else (None,):
                    c = _compare(runner, sc, claim, ls, 1.0 if gs is None else gs)
                    rows.append(
                        {
                            "eq61": reading,
                            "claim": claim.key,
                            "baseline": claim.baseline,
                            "controller": claim.controller,
                            "lambda_scale": ls,
                            "gamma_scale": gs,
                            "paper_value": claim.paper_value,
                            "verdict": _verdict(claim, c, dt),
                            **c,
                        }
                    )
    return rows


def _heatmap(out: Path, rows: Sequence[dict]) -> str:
    """The gain-sweep heat map: per reading, claims (the adaptive one per Γ) x Λ scales."""
    readings = list(dict.fromkeys(r["eq61"] for r in rows))
    row_keys = list(dict.fromkeys((r["claim"], r["gamma_scale"]) for r in rows))
    claims = {c.key: c for c in CLAIMS}
    row_labels = [
        f"{claims[k].short} ({100 * claims[k].paper_value:.3g} %)" + ("" if g is None else f", Γ×{g:g}")
        for k, g in row_keys
    ]
    shape = (len(row_keys), len(LAMBDA_SCALES))
    panels, texts, marks = {}, {}, {}
    for reading in readings:
        v, t, m = np.full(shape, np.nan), np.full(shape, "n/a", dtype=object), np.zeros(shape, dtype=bool)
        for r in rows:
            if r["eq61"] != reading:
                continue
            i, j = row_keys.index((r["claim"], r["gamma_scale"])), LAMBDA_SCALES.index(r["lambda_scale"])
            ratio = r["compare"][report.CLAIM_METRIC][report.READING]
            v[i, j] = np.log10(1.0 + ratio) if ratio > -1.0 else np.nan
            t[i, j] = report.markdown.percent(ratio)
            m[i, j] = r["verdict"] == report.REPRODUCED
        name = f"Eq. 61 {reading!r}" + (" (used)" if reading == readings[0] else "")
        panels[name], texts[name], marks[name] = v, t, m
    report.sweep_heatmap(
        out / "sweep_heatmap.png",
        panels,
        row_labels,
        [f"Λ×{s:g}" for s in LAMBDA_SCALES],
        "Gain sweep: improvement A/B − 1 of the joint RMS error (framed: reproduced)",
        "log₁₀(A/B)  (0: no improvement, 1: B ten times smaller)",
        annotations=texts,
        marks=marks,
        xlabel="Λ of Eq. 65 scaled by",
    )
    return "sweep_heatmap.png"


def _scenario_figures(out: Path, sc, runs: dict) -> list[tuple[str, str]]:
    """Figures of one scenario; returns ``(file, caption)`` of each."""
    fj, ft, fq = sc.figures
    done = [
        (
            report.joint_comparison(
                out / f"fig{fj:02d}_joints_{sc.name}.png", runs, f"Fig. {fj}: joint angles. {sc.description}"
            ),
            f"Fig. {fj}: joint angles, desired and actual",
        )
    ]
    if ft:
        done += [
            (
                report.tool_comparison(
                    out / f"fig{ft:02d}_tool_{sc.name}.png",
                    runs,
                    f"Fig. {ft}: tool position. {sc.description}",
                ),
                f"Fig. {ft}: tool position x, y, z, desired and actual",
            ),
            (
                report.workspace_path(
                    out / f"fig{ft:02d}_workspace_{sc.name}.png",
                    runs,
                    f"Fig. {ft}: tool path in space. {sc.description}",
                ),
                f"Fig. {ft}: the same tool path in 3-D",
            ),
        ]
    done += [
        (
            report.torque_comparison(
                out / f"fig{fq:02d}_torques_{sc.name}.png",
                runs,
                f"Fig. {fq}: joint torques. {sc.description}",
            ),
            f"Fig. {fq}: joint torques",
        ),
        (
            report.tracking_errors(
                out / f"fig{fj:02d}_errors_{sc.name}.png",
                runs,
                f"Tracking errors (companion of Fig. {fj}). {sc.description}",
            ),
            f"tracking errors |θᵢ − θᵢ,d| [rad] and tool error [mm] (companion of Fig. {fj})",
        ),
    ]
    return [(Path(p).name, f"{caption} — {sc.description}") for p, caption in done]


def _reproduce_into(
    out: Path,
    model: str,
    scenarios: dict,
    sweep_readings: Sequence[str],
    dt: float,
    progress: Callable[[str], None],
) -> dict:
    start = time.perf_counter()
    robot = MobileManipulator(model)
    runner = _Runner(robot, dt, progress)
    eq61 = next(iter(scenarios))
    progress(f"casadi-manip reproduce: model {robot.model}, Eq. 61 reading {eq61!r}, output every {dt:g} s")
    metrics: dict = {"scenarios": {}}
    results: dict = {}
    with report.figure_book(out / "figures.pdf"):
        progress("Section 4.1 kinematics (Figs. 2-4)")
        kin = _kinematic_check(robot, out, dt)
        figures = [
            ("fig02_tool_position.png", "Fig. 2: desired tool position and the one recovered through Eq. 11"),
            ("fig03_tool_velocity.png", "Fig. 3: desired tool velocity"),
            ("fig04_joint_velocities.png", "Fig. 4: generating and Eq. 11 minimum-norm joint rates"),
        ]
        progress("Section 4 scenarios")
        for sc in scenarios[eq61].values():
            runs = {name: runner.run(sc, name) for name in sc.controllers}
            results[sc.name] = runs
            metrics["scenarios"][sc.name] = {name: runner.metrics(sc, name) for name in runs}
            figures += _scenario_figures(out, sc, runs)
            for name, r in runs.items():
                r.to_npz(out / f"run_{sc.name}_{name}.npz")
        adaptive_run = results["impedance_vs_adaptive"]["adaptive"]
        report.force_estimate(
            out / "fig16_force_estimate.png",
            adaptive_run,
            r"Fig. 16: the estimate $\hat{F}$ of Eq. 57 against the wrench $F$ of Eq. 64",
        )
        figures.append(
            (
                "fig16_force_estimate.png",
                ("Fig. 16: the wrench estimate F̂ of the adaptive law and the true wrench F"),
            )
        )
        progress("the claims under every reading of Eq. 61")
        claims = _claims(runner, scenarios, dt)
        sweep_rows = []
        if sweep_readings:
            progress("gain sweep")
            sweep_rows = _sweep(runner, scenarios, sweep_readings, dt)
            figures.append(
                (
                    _heatmap(out, sweep_rows),
                    (
                        "the gain sweep: A/B − 1 of the joint RMS error per claim "
                        "and gain set, under two readings of Eq. 61"
                    ),
                )
            )
    if sweep_rows:
        report.write_sweep_csv(out / "sweep.csv", sweep_rows)
    force = _force_analysis(robot, adaptive_run)
    lyap = _lyapunov(robot, runner.controller("adaptive"), adaptive_run)
    notes = [
        (
            f"Model variant {robot.model!r}; gains of Eq. 65 for every law; impedance in the last scenario uses the "
            "constant guess of Eq. 66."
        ),
        (
            f"Section 4.1: the tool path recovered through Eq. 11 stays within "
            f"{kin['tool_position_recovery_max_mm']:.3g} mm of the desired one; the minimum-norm joint rates differ "
            f"from the generating ones by up to {kin['joint_rate_difference_max']:.3g} rad/s (the robot is redundant)."
        ),
        "Tool position: the tool point with the wrist joints locked at zero.",
        (
            "The printed reading of Eq. 61 jumps at t = 0.5 s. The metrics integrate the output samples, and across "
            "a jump they converge only in proportion to the output step, so the values of that reading depend on "
            "--dt more than the others do (docs/paper-errata.md, Eq. 61)."
        ),
    ]
    metrics["eq61"] = eq61
    metrics["claims"] = [
        {k: c[k] for k in ("key", "claim", "paper_value", "metric", "verdict", "eq61")} for c in claims
    ]
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    report.write_report(
        out / "report.md",
        metrics,
        claims,
        sweep_rows,
        force,
        lyap,
        notes,
        dt=dt,
        readings=EQ61_FORMULAS,
        descriptions={s.name: s.description for s in scenarios[eq61].values()},
        figures=figures,
        heatmap="sweep_heatmap.png" if sweep_rows else None,
    )
    progress(
        f"wrote metrics.json, report.md, figures.pdf and the figures in {time.perf_counter() - start:.1f} s"
    )
    return metrics
