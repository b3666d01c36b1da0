"""Firing-recoil Monte Carlo: many 1-s runs of each controller under random bursts and
model error, through a compiled RK4 rollout mapped over threads.

Every draw is one burst of recoil (:class:`~casadi_manip.studies.firing.RecoilDistribution`) and
one plant whose body masses and inertias are scaled by independent ``U(1 - u, 1 + u)``
factors; the controllers keep the nominal model.  All controllers see the same draws.
A draw starts at rest at the aim; the aim is held (the reference is constant).  The
rollout of each controller is one generated C function; ``Function.map(..., "thread")``
spreads a chunk of runs over the cores.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import time
from collections.abc import Callable

import casadi as ca
import numpy as np

from .._checks import as_int, as_vector
from ..codegen import compile_functions
from ..control import make_controller
from ..model.kinematics import chain_frames
from ..model.lagrangian import spd_solve
from ..model.paper import MobileManipulator
from ..model.projected_dynamics import n_bodies, projected_terms
from ..simulate.closed_loop import read_inside, rk4_step
from .firing import Band, RecoilDistribution, barrel, recoil_wrench, shot_metrics

__all__ = ["AIM_Q", "MC_CONTROLLERS", "MonteCarlo", "summarize"]

#: The aim held in the Monte Carlo: barrel 10.3 degrees up, 0.3 rad to the left.
AIM_Q = np.array([0.2, 0.3, 0.8, 0.95])
MC_CONTROLLERS = ("impedance", "adaptive", "adaptive_dinv", "slotine_li", "momentum_observer")


@dataclasses.dataclass
class MonteCarlo:
    """The Monte Carlo study: builds and compiles one rollout per controller (once).

    Parameters
    ----------
    model : str
        The model variant of the nominal robot (``consistent``: a rigid-body model is
        needed for the mass and inertia scaling).
    controllers : tuple of str
    distribution : RecoilDistribution
    uncertainty : float
        Relative half-width ``u`` of the mass and inertia scale factors (0.2: +-20 %).
    initial_guess : float
        The constant wrench guess of ``impedance`` and the ``F_hat(0)`` of the adaptive
        laws, on every component (0: no load between shots; the paper's Eq. 66 uses 2.25).
    dt, t_final : float
        Fixed RK4 step (the control period) and run length [s].
    """

    model: str = "consistent"
    controllers: tuple[str, ...] = MC_CONTROLLERS
    distribution: RecoilDistribution = dataclasses.field(default_factory=RecoilDistribution)
    uncertainty: float = 0.2
    initial_guess: float = 0.0
    dt: float = 1e-3
    t_final: float = 1.0
    q_aim: np.ndarray = dataclasses.field(default_factory=lambda: AIM_Q.copy())
    band: Band = dataclasses.field(default_factory=Band)

    def __post_init__(self) -> None:
        if self.model != "consistent":
            raise ValueError("the Monte Carlo scales body masses and inertias: it needs model='consistent'")
        unknown = [c for c in self.controllers if c not in MC_CONTROLLERS + ("feedback_linearization",)]
        if unknown or not self.controllers:
            raise ValueError(f"unknown controller(s) {unknown}; expected a subset of {list(MC_CONTROLLERS)}")
        if not (0 <= self.uncertainty < 1):
            raise ValueError(f"uncertainty must be in [0, 1), got {self.uncertainty}")
        if not np.isfinite(self.initial_guess):
            raise ValueError("initial_guess must be finite")
        self.q_aim = as_vector(self.q_aim, 4, "q_aim")
        self.n_steps = round(self.t_final / self.dt)
        if self.n_steps < 1 or abs(self.n_steps * self.dt - self.t_final) > 1e-9:
            raise ValueError("t_final must be a positive multiple of dt")
        self.robot = MobileManipulator(self.model)
        self._rollouts: dict[str, ca.Function] | None = None
        self._controllers: dict[str, tuple] = {}

    # ------------------------------------------------------------------ building
    @property
    def n_params(self) -> int:
        return 3 * self.distribution.n_shots + 2 * n_bodies(self.robot.description)

    def _controller(self, name: str):
        """``(controller, constant wrench input)`` of ``name``, built once per study."""
        if name not in self._controllers:
            guess = np.full(6, self.initial_guess)
            if name in ("adaptive", "adaptive_dinv", "slotine_li"):
                self._controllers[name] = make_controller(name, self.robot, F_hat0=guess), np.zeros(6)
            else:
                self._controllers[name] = make_controller(name, self.robot), guess
        return self._controllers[name]

    def rollout(self, name: str) -> ca.Function:
        """``mc_<name>(X0, P) -> E``: ``E`` (2 x n_steps) the tool error [mm] and the
        pointing error [mrad] after each step; ``P`` the shots' times, forces and
        durations, then the mass and inertia scales."""
        robot, desc = self.robot, self.robot.description
        ctrl, F_guess = self._controller(name)
        S, nb, n = self.distribution.n_shots, n_bodies(desc), robot.n_dof
        nx = robot.n_state + ctrl.n_z
        t, X, h, P = ca.SX.sym("t"), ca.SX.sym("X", nx), ca.SX.sym("h"), ca.SX.sym("P", self.n_params)
        t_k, f_k, d_k = P[0:S], P[S:2 * S], P[2 * S:3 * S]
        ms, js = P[3 * S:3 * S + nb], P[3 * S + nb:3 * S + 2 * nb]
        W = ca.DM(recoil_wrench(robot, self.q_aim))
        q_s, qd_s = ca.SX.sym("q", n), ca.SX.sym("qd", n)
        D, Cqd, G, J = projected_terms(desc, q_s, qd_s, ms, js)
        q_aim = ca.DM(self.q_aim)

        def f(time, state, lo, hi):
            tr = read_inside(time, lo, hi)
            q, qd, z = state[0:2 * n:2], state[1:2 * n:2], state[2 * n:]
            on = ca.SX(0)
            for k in range(S):
                on = on + f_k[k] * (tr >= t_k[k]) * (tr < t_k[k] + d_k[k])
            tau, zdot, _ = ctrl.function(tr, q, qd, z, q_aim, ca.DM.zeros(n), ca.DM.zeros(n), ca.DM(F_guess))
            Dq, Cq, Gq, Jq = (ca.substitute(M, ca.vertcat(q_s, qd_s), ca.vertcat(q, qd)) for M in (D, Cqd, G, J))
            qdd = spd_solve(Dq, tau - Cq - Gq - Jq.T @ (on * W))
            xdot = ca.SX.zeros(2 * n)
            xdot[0::2], xdot[1::2] = qd, qdd
            return ca.vertcat(xdot, zdot)

        X_next = rk4_step(f, t, X, h)
        q_next = X_next[0:2 * n:2]
        T = chain_frames(desc, ca.vertcat(q_next, ca.DM.zeros(robot.n_joints - n)))[-1]
        p_aim, b_aim = (ca.DM(v) for v in barrel(robot, self.q_aim))
        ee = 1000 * ca.norm_2(T[0:3, 3] - p_aim)
        b = T[0:3, 2]
        point = 1000 * ca.atan2(ca.norm_2(ca.cross(b, b_aim)), ca.dot(b, b_aim))
        step = ca.Function(f"mc_step_{name}", [X, t, h, P], [X_next, ca.vertcat(ee, point)], {"cse": True})
        acc = step.mapaccum(f"mc_steps_{name}", self.n_steps)
        X0, Pm = ca.MX.sym("X0", nx), ca.MX.sym("P", self.n_params)
        times = self.dt * ca.DM(list(range(self.n_steps))).T
        _, E = acc(X0, times, ca.DM.ones(1, self.n_steps) * self.dt, ca.repmat(Pm, 1, self.n_steps))
        return ca.Function(f"mc_{name}", [X0, Pm], [E], ["X0", "P"], ["E"])

    def compiled(self) -> dict[str, ca.Function]:
        """The compiled rollouts (generated, compiled and cached on first use)."""
        if self._rollouts is None:
            fns = [self.rollout(c) for c in self.controllers]
            lib = compile_functions(fns, "montecarlo")
            self._rollouts = {c: lib[f"mc_{c}"] for c in self.controllers}
        return self._rollouts

    # ------------------------------------------------------------------- drawing
    def draw(self, runs: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """``(P, shot_times)``: parameters ``(n_params, runs)`` and shot times ``(runs, n_shots)``."""
        runs = as_int(runs, "runs")
        rng = np.random.default_rng(seed)
        nb, S = n_bodies(self.robot.description), self.distribution.n_shots
        P = np.empty((self.n_params, runs))
        times = np.empty((runs, S))
        u = self.uncertainty
        for r in range(runs):
            shots = self.distribution.draw(rng, self.dt)
            times[r] = [s.time for s in shots]
            P[0:S, r] = times[r]
            P[S:2 * S, r] = [s.force for s in shots]
            P[2 * S:3 * S, r] = [s.duration for s in shots]
            P[3 * S:, r] = rng.uniform(1 - u, 1 + u, 2 * nb)
        return P, times

    # ------------------------------------------------------------------- running
    def run(self, runs: int, seed: int = 0, *, threads: int | None = None, chunk: int = 200,
            progress: Callable[[str], None] | None = None) -> dict:
        """Simulate ``runs`` draws with every controller; returns raw per-shot metrics.

        Returns ``{"P": ..., "shot_times": ..., "controllers": {name: shot_metrics}}``
        and the wall time of the simulations in ``"seconds"``.
        """
        threads = threads or os.cpu_count() or 1
        rollouts = self.compiled()
        P, shot_times = self.draw(runs, seed)
        t_grid = self.dt * np.arange(1, self.n_steps + 1)
        out = {"P": P, "shot_times": shot_times, "controllers": {}}
        start = time.perf_counter()
        total, done = runs * len(self.controllers), 0
        for name in self.controllers:
            ctrl, _ = self._controller(name)
            X0 = np.concatenate([np.column_stack([self.q_aim, np.zeros(4)]).ravel(), ctrl.z0])
            ee = np.empty((runs, self.n_steps))
            pt = np.empty((runs, self.n_steps))
            mapped: dict[int, ca.Function] = {}
            for a in range(0, runs, chunk):
                b = min(runs, a + chunk)
                m = b - a
                if m not in mapped:
                    mapped[m] = rollouts[name].map(m, "thread", threads)
                E = np.array(mapped[m](np.repeat(X0[:, None], m, axis=1), P[:, a:b])).reshape(2, m, self.n_steps)
                ee[a:b], pt[a:b] = E[0], E[1]
                done += m
                if progress:
                    progress(_bar(done, total, name, time.perf_counter() - start))
            if not (np.all(np.isfinite(ee)) and np.all(np.isfinite(pt))):
                bad = int(np.argmax(~np.all(np.isfinite(ee), axis=1)))
                raise RuntimeError(f"{name}: run {bad} diverged (non-finite state); its parameters: "
                                   f"{P[:, bad].round(4).tolist()}")
            out["controllers"][name] = shot_metrics(t_grid, ee, pt, shot_times, self.band)
            out["controllers"][name]["ee_max_mm"] = ee.max(axis=1)
            out["controllers"][name]["pointing_max_mrad"] = pt.max(axis=1)
        out["seconds"] = time.perf_counter() - start
        return out


def _bar(done: int, total: int, name: str, seconds: float, width: int = 30) -> str:
    filled = int(width * done / total)
    return f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total} runs ({name}) {seconds:5.1f} s"


def summarize(raw: dict, runs: int, seed: int) -> dict:
    """The ``summary.json`` schema of the Monte Carlo (errors taken at the shot instants)."""
    ctrls = {}
    for name, m in raw["controllers"].items():
        ctrls[name] = {
            "ee_error_mm_mean": float(np.mean(m["ee_mm"])), "ee_error_mm_p95": float(np.percentile(m["ee_mm"], 95)),
            "pointing_error_mrad_mean": float(np.mean(m["pointing_mrad"])),
            "pointing_error_mrad_p95": float(np.percentile(m["pointing_mrad"], 95)),
            "settling_time_s_p95": float(np.percentile(m["settling_s"], 95)),
            "settling_censored_fraction": float(np.mean(m["censored"])),
            "ee_max_mm_p95": float(np.percentile(m["ee_max_mm"], 95)),
            "pointing_max_mrad_p95": float(np.percentile(m["pointing_max_mrad"], 95)),
        }
    return {"runs": runs, "seed": seed, "controllers": ctrls, "simulation_seconds": raw["seconds"]}


def _stderr(msg: str) -> None:
    sys.stderr.write(msg)
    sys.stderr.flush()


def _report_md(summary: dict, mc: MonteCarlo) -> str:
    rows = []
    for name, s in summary["controllers"].items():
        rows.append(f"| {name} | {s['ee_error_mm_mean']:.4g} | {s['ee_error_mm_p95']:.4g} | "
                    f"{s['pointing_error_mrad_mean']:.4g} | {s['pointing_error_mrad_p95']:.4g} | "
                    f"{s['settling_time_s_p95']:.3g} | {100 * s['settling_censored_fraction']:.1f} % | "
                    f"{s['ee_max_mm_p95']:.4g} | {s['pointing_max_mrad_p95']:.4g} |")
    best_point = min(summary["controllers"], key=lambda n: summary["controllers"][n]["pointing_error_mrad_p95"])
    best_ee = min(summary["controllers"], key=lambda n: summary["controllers"][n]["ee_error_mm_p95"])
    d = mc.distribution
    runs_total = summary["runs"] * len(summary["controllers"])
    return "\n".join([
        "# Firing-recoil Monte Carlo", "",
        (f"{summary['runs']} draws (seed {summary['seed']}), each simulated for {mc.t_final:g} s with each of "
        f"{len(summary['controllers'])} controllers ({runs_total} runs, fixed-step RK4 at {1 / mc.dt:g} Hz, "
        f"{summary['simulation_seconds']:.2f} s of simulation: {runs_total / summary['simulation_seconds']:.0f} "
        "runs/s)."),
        (f"A draw is a burst of {d.n_shots} rounds: the first at U{d.first_shot} s, then every U{d.interval} s. "
        f"Each round has a recoil impulse of U{d.impulse} N s along the barrel over U{d.duration} s. The draw also "
        f"scales every body mass and inertia by U(1 - {mc.uncertainty:g}, 1 + {mc.uncertainty:g}); the "
        "controllers keep the nominal model."),
        (f"The robot starts at rest at the aim q = {mc.q_aim.tolist()} rad and holds it. Its constant wrench guess "
        f"(impedance) and F_hat(0) (adaptive laws) are {mc.initial_guess:g} on every component."), "",
        ("Errors are taken at the shot instants, when each round leaves. Settling is the time from a shot until "
        f"the tool error stays within {mc.band.ee_mm:g} mm and the pointing error within {mc.band.pointing_mrad:g} "
        "mrad, up to the next shot. A run that never settles counts its whole window, and the share of such runs "
        "is given as censored. The last two columns are the worst error over the run."), "",
        ("| controller | ee error mean [mm] | ee error p95 [mm] | pointing mean [mrad] | pointing p95 [mrad] | "
        "settling p95 [s] | censored | ee max p95 [mm] | pointing max p95 [mrad] |"),
        "|---|---|---|---|---|---|---|---|---|", *rows, "",
        (f"Lowest pointing error at the shots (p95): **{best_point}**. Lowest tool error at the shots (p95): "
        f"**{best_ee}**."), ""])


def run_study(out, runs: int, seed: int, *, progress: Callable[[str], None] | None = _stderr,
              **options) -> dict:
    """Run the Monte Carlo and write ``summary.json``, histograms, a box plot and ``report.md``."""
    import json

    from .._output import output_folder
    from ..report import distributions

    mc = MonteCarlo(**options)
    if progress:
        progress(f"compiling {len(mc.controllers)} rollouts (cached after the first run) ...\n")
    mc.compiled()
    raw = mc.run(runs, seed, progress=progress)
    if progress:
        progress("\n")
    summary = summarize(raw, runs, seed)
    ctrls = raw["controllers"]
    with output_folder(out) as tmp:
        distributions(tmp / "hist_ee_error.png", {n: m["ee_mm"] for n, m in ctrls.items()},
                      "tool position error at the shot [mm]", "Tool error when each round leaves")
        distributions(tmp / "hist_pointing_error.png", {n: m["pointing_mrad"] for n, m in ctrls.items()},
                      "pointing error at the shot [mrad]", "Pointing error when each round leaves")
        distributions(tmp / "box_pointing_error.png", {n: m["pointing_mrad"] for n, m in ctrls.items()},
                      "pointing error at the shot [mrad]", "Pointing error at the shots (whiskers 5-95 %)",
                      kind="box")
        distributions(tmp / "box_ee_error.png", {n: m["ee_mm"] for n, m in ctrls.items()},
                      "tool position error at the shot [mm]", "Tool error at the shots (whiskers 5-95 %)", kind="box")
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        (tmp / "report.md").write_text(_report_md(summary, mc))
    return summary
