"""Firing-recoil Monte Carlo: many 1-s runs of each controller under random bursts and
model error, through a compiled RK4 rollout mapped over threads.

It works for any rigid-body model: a :class:`~casadi_manip.model.robot.Robot` (URDF, DH
table, ...) or the paper's :class:`~casadi_manip.model.paper.MobileManipulator` with the
``consistent`` model (the printed energies have no rigid-body parameters to draw).

Every draw is one burst of recoil (:class:`~casadi_manip.studies.firing.RecoilDistribution`)
and one plant: the vector ``p`` of the plant's inertial parameters (10 per body), drawn
body by body so that each body stays physical (:meth:`MonteCarlo.plant_parameters`).  For
body ``i`` with mass ``m``, centre of mass ``c`` and rotational inertia ``I_c`` about the
centre of mass, two independent factors ``a_i, b_i ~ U(1 - u, 1 + u)`` give

    m' = a_i m,   c' = c,   I_c' = a_i b_i I_c,

``a_i`` scaling the whole body (all 10 standard parameters) and ``b_i`` its rotational
inertia alone; ``p`` follows from ``(m', c', I_c')`` (:func:`~casadi_manip.model.tree.body_parameters`).
Joint armatures (the paper's wheel spin inertia) are not in ``p`` and keep their
nominal values.  The drawn ``p`` enters the closed loop of
:func:`~casadi_manip.simulate.closed_loop.closed_loop_rhs` as its ``p_plant``; the
controllers keep the nominal model (``p_controller`` is the controller's ``p0``).  All
controllers see the same draws.  A draw starts at rest at the aim; the aim is held
(the reference is constant).  The rollout of each controller is one generated C
function; ``Function.map(..., "thread")`` spreads a chunk of runs over the cores.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import time
from collections.abc import Callable

import casadi as ca
import numpy as np

from .._checks import as_int, as_positive, as_vector
from ..codegen import compile_functions
from ..control import make_controller
from ..model.dynamics import interleave
from ..model.paper import MobileManipulator
from ..model.robot import Robot
from ..model.tree import N_BODY_PARAMETERS, body_parameters
from ..simulate.closed_loop import closed_loop_rhs, read_inside, rk4_step
from .firing import Band, RecoilDistribution, barrel, barrel_function, recoil_wrench, shot_metrics

__all__ = ["AIM_Q", "MC_CONTROLLERS", "MonteCarlo", "default_aim", "run_study", "summarize"]

#: The aim held on the paper's robot: barrel 10.3 degrees up, 0.3 rad to the left.
AIM_Q = np.array([0.2, 0.3, 0.8, 0.95])
MC_CONTROLLERS = ("impedance", "adaptive", "adaptive_dinv", "slotine_li", "momentum_observer")
_ESTIMATORS = ("adaptive", "adaptive_dinv", "slotine_li")  # laws whose state is F_hat, starting at F_hat0


def _is_paper_robot(robot) -> bool:
    return isinstance(robot, MobileManipulator) and robot.description.name == "paper" and robot.n_dof == AIM_Q.size


def default_aim(robot) -> np.ndarray:
    """The aim the study holds by default: :data:`AIM_Q` on the paper's robot, else
    ``robot.q_home`` (the middle of the joint limits)."""
    return AIM_Q.copy() if _is_paper_robot(robot) else np.array(robot.q_home, dtype=float)


def _rigid_bodies(robot) -> tuple:
    """The rigid bodies whose 10 standard parameters each make up ``robot``'s ``p``."""
    if isinstance(robot, Robot):
        return robot.bodies
    if isinstance(robot, MobileManipulator):
        if robot.robot is None:
            raise ValueError(f"the Monte Carlo draws the plant's rigid-body inertial parameters, and model "
                             f"{robot.model!r} (the printed energies) has none: use model='consistent' or a Robot")
        return robot.robot.bodies
    raise ValueError(f"robot must be a casadi_manip Robot or MobileManipulator('consistent'), got "
                     f"{type(robot).__name__}")


def _robot_label(robot) -> str:
    if _is_paper_robot(robot):
        return f"the paper's robot (model {robot.model!r})"
    if isinstance(robot, MobileManipulator):
        return f"rail-guided robot {robot.description.name!r} (model {robot.model!r})"
    return f"robot {robot.name!r} ({robot.n_dof} joints, tool {robot.tool.name!r})"


@dataclasses.dataclass
class MonteCarlo:
    """The Monte Carlo study: builds and compiles one rollout per controller (once).

    Parameters
    ----------
    robot : Robot or MobileManipulator, optional
        The nominal robot: any :class:`~casadi_manip.model.robot.Robot`, or the paper's
        ``MobileManipulator("consistent")`` (the default).  The printed variants
        (``paper``, ``eq39``) have no rigid-body parameters and are refused.
    model : str, optional
        Shortcut for ``robot=MobileManipulator(model)``; give ``robot`` or ``model``.
    controllers : tuple of str
    distribution : RecoilDistribution
    uncertainty : float
        Relative half-width ``u`` of the two scale factors of each body (0.2: +-20 %);
        see the module docstring.
    initial_guess : float
        The constant wrench guess of ``impedance`` and the ``F_hat(0)`` of the adaptive
        laws, on every component (0: no load between shots; the paper's Eq. 66 uses 2.25).
    dt, t_final : float
        Fixed RK4 step (the control period) and run length [s].
    q_aim : array_like, optional
        The aim held (``n_dof``): default :func:`default_aim`.
    band : Band
        The settling band.

    The controllers' gains are the robot's (``robot.controller_defaults``: Eq. 65 for the
    paper's robot), else :data:`~casadi_manip.control.base.GENERIC_GAINS`.
    """

    robot: Robot | MobileManipulator | None = None
    model: str | None = None
    controllers: tuple[str, ...] = MC_CONTROLLERS
    distribution: RecoilDistribution = dataclasses.field(default_factory=RecoilDistribution)
    uncertainty: float = 0.2
    initial_guess: float = 0.0
    dt: float = 1e-3
    t_final: float = 1.0
    q_aim: np.ndarray | None = None
    band: Band = dataclasses.field(default_factory=Band)

    def __post_init__(self) -> None:
        if self.robot is not None and self.model is not None:
            raise ValueError("give robot or model, not both")
        if self.robot is None:
            self.robot = MobileManipulator("consistent" if self.model is None else self.model)
        self.bodies = _rigid_bodies(self.robot)
        if N_BODY_PARAMETERS * len(self.bodies) != self.robot.n_params:
            raise ValueError(f"the robot's p has {self.robot.n_params} entries, not 10 per body of its "
                             f"{len(self.bodies)} bodies")
        self.controllers = tuple(self.controllers)
        unknown = [c for c in self.controllers if c not in MC_CONTROLLERS + ("feedback_linearization",)]
        if unknown or not self.controllers:
            raise ValueError(f"unknown controller(s) {unknown}; expected a subset of {list(MC_CONTROLLERS)}")
        if len(set(self.controllers)) != len(self.controllers):
            raise ValueError(f"controllers must not repeat, got {list(self.controllers)}")
        if not isinstance(self.distribution, RecoilDistribution):
            raise ValueError(f"distribution must be a RecoilDistribution, got {type(self.distribution).__name__}")
        if not isinstance(self.band, Band):
            raise ValueError(f"band must be a Band, got {type(self.band).__name__}")
        self.uncertainty = _real(self.uncertainty, "uncertainty")
        if not (0 <= self.uncertainty < 1):
            raise ValueError(f"uncertainty must be in [0, 1), got {self.uncertainty}")
        self.initial_guess = _real(self.initial_guess, "initial_guess")
        if not math.isfinite(self.initial_guess):
            raise ValueError("initial_guess must be finite")
        self.dt, self.t_final = as_positive(self.dt, "dt"), as_positive(self.t_final, "t_final")
        self.q_aim = as_vector(default_aim(self.robot) if self.q_aim is None else self.q_aim, self.robot.n_dof,
                               "q_aim")
        self.n_steps = round(self.t_final / self.dt)
        if self.n_steps < 1 or abs(self.n_steps * self.dt - self.t_final) > 1e-9:
            raise ValueError("t_final must be a positive multiple of dt")
        self._rollouts: dict[str, ca.Function] | None = None
        self._controllers: dict[str, tuple] = {}

    # ------------------------------------------------------------------ building
    @property
    def n_bodies(self) -> int:
        """Bodies of the plant, each with 10 inertial parameters and two scale factors."""
        return len(self.bodies)

    @property
    def n_params(self) -> int:
        """Length of a draw ``P``: the shots' times, forces and durations, then the plant's ``p``."""
        return 3 * self.distribution.n_shots + self.robot.n_params

    def _controller(self, name: str):
        """``(controller, constant wrench input)`` of ``name``, built once per study."""
        if name not in self._controllers:
            guess = np.full(6, self.initial_guess)
            if name in _ESTIMATORS:
                self._controllers[name] = make_controller(name, self.robot, F_hat0=guess), np.zeros(6)
            else:
                self._controllers[name] = make_controller(name, self.robot), guess
        return self._controllers[name]

    def initial_state(self, name: str) -> np.ndarray:
        """``X0`` of controller ``name``: at rest at the aim, the controller state at its ``z0``."""
        return np.concatenate([interleave(self.q_aim, np.zeros(self.robot.n_dof)), self._controller(name)[0].z0])

    def rollout(self, name: str) -> ca.Function:
        """``mc_<name>(X0, P) -> E``: ``E`` (2 x n_steps) the tool error [mm] and the
        pointing error [mrad] after each step; ``P`` the shots' times, forces and
        durations, then the plant's inertial parameters ``p_plant``.

        The step is :func:`~casadi_manip.simulate.closed_loop.closed_loop_rhs` under RK4,
        with the controller's nominal ``p0`` as its ``p_controller``.
        """
        robot = self.robot
        ctrl, F_guess = self._controller(name)
        S, n = self.distribution.n_shots, robot.n_dof
        nx = robot.n_state + ctrl.n_z
        t, X, h, P = ca.SX.sym("t"), ca.SX.sym("X", nx), ca.SX.sym("h"), ca.SX.sym("P", self.n_params)
        t_k, f_k, d_k, p_plant = P[0:S], P[S:2 * S], P[2 * S:3 * S], P[3 * S:]
        p_controller = ca.DM(ctrl.p0)
        W = ca.DM(recoil_wrench(robot, self.q_aim))
        reference = (ca.DM(self.q_aim), ca.DM.zeros(n), ca.DM.zeros(n))
        F_controller = ca.DM(F_guess)

        def f(time, state, lo, hi):
            tr = read_inside(time, lo, hi)
            on = ca.SX(0)
            for k in range(S):
                on = on + f_k[k] * (tr >= t_k[k]) * (tr < t_k[k] + d_k[k])
            return closed_loop_rhs(robot, ctrl, tr, state, p_plant, p_controller, reference, on * W,
                                   F_controller)[0]

        X_next = rk4_step(f, t, X, h)
        T = barrel_function(robot)(X_next[0:2 * n:2])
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
    def plant_parameters(self, mass_scale, inertia_scale) -> np.ndarray:
        """The plant's ``p`` with body ``i`` scaled by ``a_i = mass_scale[i]`` (the whole
        body: mass and inertia) and its rotational inertia about the centre of mass
        further by ``b_i = inertia_scale[i]``: ``m' = a m``, ``c' = c``, ``I_c' = a b I_c``.
        Both factors must be positive; with all ones it is the nominal ``p``."""
        nb = self.n_bodies
        a, b = as_vector(mass_scale, nb, "mass_scale"), as_vector(inertia_scale, nb, "inertia_scale")
        if np.any(a <= 0) or np.any(b <= 0):
            raise ValueError("the scale factors must be positive (a body keeps a positive mass and inertia)")
        return np.concatenate([body_parameters(ai * body.mass, body.com, (ai * bi) * body.inertia)
                               for ai, bi, body in zip(a, b, self.bodies)])

    def draw_scales(self, runs: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(P, mass_scale, inertia_scale)``: the draws ``(n_params, runs)`` and the factors
        ``a, b`` of each run ``(runs, n_bodies)``."""
        runs = as_int(runs, "runs")
        rng = np.random.default_rng(_seed(seed))
        nb, S = self.n_bodies, self.distribution.n_shots
        P = np.empty((self.n_params, runs))
        a, b = np.empty((runs, nb)), np.empty((runs, nb))
        u = self.uncertainty
        for r in range(runs):
            shots = self.distribution.draw(rng, self.dt)
            P[0:S, r] = [s.time for s in shots]
            P[S:2 * S, r] = [s.force for s in shots]
            P[2 * S:3 * S, r] = [s.duration for s in shots]
            factors = rng.uniform(1 - u, 1 + u, 2 * nb)
            a[r], b[r] = factors[:nb], factors[nb:]
            P[3 * S:, r] = self.plant_parameters(a[r], b[r])
        return P, a, b

    def draw(self, runs: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """``(P, shot_times)``: parameters ``(n_params, runs)`` and shot times ``(runs, n_shots)``."""
        P, _, _ = self.draw_scales(runs, seed)
        return P, P[0:self.distribution.n_shots].T.copy()

    # ------------------------------------------------------------------- running
    def run(self, runs: int, seed: int = 0, *, threads: int | None = None, chunk: int = 200,
            progress: Callable[[str], None] | None = None) -> dict:
        """Simulate ``runs`` draws with every controller; returns raw per-shot metrics.

        Returns ``{"P": ..., "shot_times": ..., "mass_scale": ..., "inertia_scale": ...,
        "controllers": {name: shot_metrics}}`` and the wall time of the simulations in
        ``"seconds"``.
        """
        runs = as_int(runs, "runs")
        chunk = as_int(chunk, "chunk")
        threads = as_int(threads, "threads") if threads is not None else (os.cpu_count() or 1)
        rollouts = self.compiled()
        P, a, b = self.draw_scales(runs, seed)
        shot_times = P[0:self.distribution.n_shots].T.copy()
        t_grid = self.dt * np.arange(1, self.n_steps + 1)
        out = {"P": P, "shot_times": shot_times, "mass_scale": a, "inertia_scale": b, "controllers": {},
               "robot": _robot_label(self.robot), "q_aim": self.q_aim.tolist()}
        start = time.perf_counter()
        total, done = runs * len(self.controllers), 0
        for name in self.controllers:
            X0 = self.initial_state(name)
            ee = np.empty((runs, self.n_steps))
            pt = np.empty((runs, self.n_steps))
            mapped: dict[int, ca.Function] = {}
            for lo in range(0, runs, chunk):
                hi = min(runs, lo + chunk)
                m = hi - lo
                if m not in mapped:
                    mapped[m] = rollouts[name].map(m, "thread", threads)
                E = np.array(mapped[m](np.repeat(X0[:, None], m, axis=1), P[:, lo:hi])).reshape(2, m, self.n_steps)
                ee[lo:hi], pt[lo:hi] = E[0], E[1]
                done += m
                if progress:
                    progress(_bar(done, total, name, time.perf_counter() - start))
            if not (np.all(np.isfinite(ee)) and np.all(np.isfinite(pt))):
                bad = int(np.argmax(~(np.all(np.isfinite(ee), axis=1) & np.all(np.isfinite(pt), axis=1))))
                raise RuntimeError(f"{name}: run {bad} diverged (non-finite state); its shots "
                                   f"{P[:3 * self.distribution.n_shots, bad].round(4).tolist()}, mass scales "
                                   f"{a[bad].round(4).tolist()}, inertia scales {b[bad].round(4).tolist()}")
            out["controllers"][name] = shot_metrics(t_grid, ee, pt, shot_times, self.band)
            out["controllers"][name]["ee_max_mm"] = ee.max(axis=1)
            out["controllers"][name]["pointing_max_mrad"] = pt.max(axis=1)
        out["seconds"] = time.perf_counter() - start
        return out


def _real(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    return float(value)


def _seed(seed) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed)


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
    out = {"runs": runs, "seed": seed}
    for key in ("robot", "q_aim"):
        if key in raw:
            out[key] = raw[key]
    return {**out, "controllers": ctrls, "simulation_seconds": raw["seconds"]}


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
    u = mc.uncertainty
    runs_total = summary["runs"] * len(summary["controllers"])
    return "\n".join([
        "# Firing-recoil Monte Carlo", "",
        (f"{summary['runs']} draws (seed {summary['seed']}) on {_robot_label(mc.robot)}, each simulated for "
        f"{mc.t_final:g} s with each of {len(summary['controllers'])} controllers ({runs_total} runs, fixed-step "
        f"RK4 at {1 / mc.dt:g} Hz, {summary['simulation_seconds']:.2f} s of simulation: "
        f"{runs_total / summary['simulation_seconds']:.0f} runs/s)."),
        (f"A draw is a burst of {d.n_shots} rounds: the first at U{d.first_shot} s, then every U{d.interval} s. "
        f"Each round has a recoil impulse of U{d.impulse} N s along the barrel over U{d.duration} s. The draw also "
        f"gives the plant its inertial parameters: each of its {mc.n_bodies} bodies is scaled as a whole (mass "
        f"and inertia) by a ~ U(1 - {u:g}, 1 + {u:g}), and its rotational inertia about the centre of mass by a "
        f"second, independent b ~ U(1 - {u:g}, 1 + {u:g}) (centres of mass and joint armatures unchanged). The "
        "controllers keep the nominal model."),
        (f"The robot starts at rest at the aim q = {np.round(mc.q_aim, 6).tolist()} and holds it. Its constant "
        f"wrench guess (impedance) and F_hat(0) (adaptive laws) are {mc.initial_guess:g} on every component."), "",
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
    """Run the Monte Carlo and write ``summary.json``, histograms, box plots and ``report.md``.

    ``options`` are those of :class:`MonteCarlo` (``robot=``, ``uncertainty=``,
    ``initial_guess=``, ...).  Every argument and the output folder are checked before
    anything is compiled (``ValueError``); the folder is written all or nothing.
    """
    import json

    from .._output import output_folder
    from ..report import distributions

    runs = as_int(runs, "runs")
    seed = _seed(seed)
    unknown = sorted(set(options) - {f.name for f in dataclasses.fields(MonteCarlo)})
    if unknown:
        raise ValueError(f"unknown Monte Carlo option(s) {unknown}")
    mc = MonteCarlo(**options)
    with output_folder(out) as tmp:
        if progress:
            progress(f"compiling {len(mc.controllers)} rollouts (cached after the first run) ...\n")
        mc.compiled()
        raw = mc.run(runs, seed, progress=progress)
        if progress:
            progress("\n")
        summary = summarize(raw, runs, seed)
        ctrls = raw["controllers"]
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
