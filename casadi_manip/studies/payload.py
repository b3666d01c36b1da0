"""Payload study: the parameter-adaptive laws against the wrench-only laws and computed
torque when the payload's mass is wrong or changes during the run (issue 11).

The payload is one body of the robot (default: the last one, the body the tool sits
on): a payload error ``delta`` scales that body's 10 standard inertial parameters by
``1 + delta`` -- its mass is off by ``delta`` and its centre of mass and radii of gyration
are kept -- so the plant's parameters are ``p(delta) = p0 + delta pi`` with ``pi`` the
nominal parameters of that body.  With ``payload_mass`` the payload is instead a point mass
at the tool point, added to the tool's body in the nominal model (for a robot whose last
body is light, such as the UR5's wrist), and ``delta`` scales it alone.  Every controller
keeps the nominal model ``p0`` (its ``p_controller``; the centre of the parameter-adaptive laws' projection); the
parameter-adaptive laws start from ``p_hat(0) = p0``, the wrench laws from ``F_hat(0) = 0``.

The robot follows :func:`excitation_reference`, a sum of two cosines per joint around
``robot.q_home``, at rest at ``t = 0`` (where the run starts, on the reference), so that
the regressor is persistently exciting.  The scenarios:

* ``heavier`` and ``lighter``: ``delta = +0.5`` and ``-0.5`` all along;
* ``picked_up``: ``delta = 0`` until ``t_switch``, then ``+0.5`` (a part is picked up):
  the plant's ``p`` switches inside the step function (``p_plant`` of
  :func:`~casadi_manip.simulate.closed_loop.closed_loop_rhs` is the piecewise signal
  ``p_before + [t >= t_switch] (p_after - p_before)``, read inside each step);

and a Monte Carlo over ``delta ~ U(-0.5, 0.5)``.  Each controller's run is one generated
C function (a ``mapaccum`` of RK4 steps, the pattern of :mod:`.montecarlo`), with the
drawn ``P = (p_before, p_after, t_switch)`` as input.

The parameter error is measured in the subspace the run can identify: with ``S`` the
parameter scales (:func:`~casadi_manip.control.parameter_adaptive.parameter_scales`) and
``Pi`` the orthogonal projector onto the row space of the scaled inverse-dynamics
regressor ``Y(q_d, qd_d, qdd_d) S`` stacked along the reference,
``|Pi S^-1 (p_hat - p)|`` (relative units) is the error that changes the torques; the rest
of ``p`` no motion of the run can reveal.
"""

from __future__ import annotations

import dataclasses
import os
import time

import casadi as ca
import numpy as np

from .._budget import check_memory
from .._checks import as_int, as_positive
from .._progress import bar_for, is_enabled, note
from ..codegen import compile_functions
from ..codegen.generate import rollout_memory
from ..control import make_controller
from ..control.parameter_adaptive import PARAMETER_LAWS, parameter_scales
from ..model.dynamics import interleave
from ..paper import MobileManipulator
from ..simulate.closed_loop import closed_loop_rhs, read_inside, rk4_step
from ..simulate.signals import Signal, reference

__all__ = [
    "PAYLOAD_CONTROLLERS",
    "SCENARIOS",
    "WRENCH_LAWS",
    "PayloadStudy",
    "excitation_reference",
    "identifiable_subspace",
    "monte_carlo_summary",
    "run_study",
    "scenario_summary",
]

#: Computed torque, the wrench-only adaptive laws, then the parameter-adaptive ones.
PAYLOAD_CONTROLLERS = ("feedback_linearization", "slotine_li", "adaptive", *PARAMETER_LAWS)
WRENCH_LAWS = ("slotine_li", "adaptive")  # their state is F_hat, started at zero
#: name -> (payload error before t_switch, after t_switch, a sentence).
SCENARIOS = {
    "heavier": (0.5, 0.5, "the payload is 50 % heavier than the model says"),
    "lighter": (-0.5, -0.5, "the payload is 50 % lighter than the model says"),
    "picked_up": (
        0.0,
        0.5,
        ("the model is right until t_switch, then the payload gains half its mass (a part is picked up)"),
    ),
}


def excitation_reference(robot, amplitude: float = 0.25) -> Signal:
    """``q_d = q_home + a ((1 - cos w1 t) + (1 - cos w2 t) / 2)`` on every joint, with
    ``w1 = 2 pi (0.4 + 0.17 j)``, ``w2 = 2 pi (0.9 + 0.29 j)`` for joint ``j``: two
    incommensurate frequencies per joint, at rest at ``t = 0``.  ``a = amplitude`` [rad or
    m], at most a tenth of a finite joint range."""
    amplitude = as_positive(amplitude, "amplitude")
    inf = np.full(robot.n_dof, np.inf)
    span = np.asarray(getattr(robot, "upper", inf), dtype=float) - np.asarray(
        getattr(robot, "lower", -inf), dtype=float
    )
    a = np.where(np.isfinite(span), np.minimum(amplitude, 0.1 * span), amplitude)
    home = ca.DM(np.asarray(robot.q_home, dtype=float))

    def q(t):
        rows = []
        for j in range(robot.n_dof):
            w1, w2 = 2 * np.pi * (0.4 + 0.17 * j), 2 * np.pi * (0.9 + 0.29 * j)
            rows.append(a[j] * ((1 - ca.cos(w1 * t)) + 0.5 * (1 - ca.cos(w2 * t))))
        return home + ca.vertcat(*rows)

    return reference("excitation_reference", q)


def _rank(A: np.ndarray, rtol: float = 1e-8) -> tuple[int, np.ndarray]:
    """``(rank, V_r)``: the numerical rank of ``A`` and an orthonormal basis of its row space."""
    _, sv, Vt = np.linalg.svd(A, full_matrices=False)
    r = int(np.sum(sv > rtol * sv[0])) if sv.size and sv[0] > 0 else 0
    return r, Vt[:r].T


def identifiable_subspace(robot, ref: Signal, t_final: float, samples: int = 400) -> dict:
    """The subspaces a run along ``ref`` identifies, from the regressors stacked at
    ``samples`` instants in ``[0, t_final]``.

    Returns ``basis`` (orthonormal, ``n_params x r``: the row space of ``Y S``), ``rank_Y``
    (``r``), ``rank_J`` (of ``J^T`` stacked: the wrench directions seen), ``rank_YJ`` (of
    ``[Y S, J^T]`` stacked), ``confounded = rank_Y + rank_J - rank_YJ``, the directions in
    which a parameter error and a wrench error give the same torques along the run, and
    ``gram = Y^T Y / (samples n_dof)``, so that ``sqrt(p~^T gram p~)`` is the RMS joint torque
    [N m or N] that a parameter error ``p~`` mispredicts along the reference.
    """
    S = parameter_scales(robot)
    f = robot.functions
    Ys, Js = [], []
    for t in np.linspace(0.0, t_final, samples):
        qd, qdd_d, qddd = ref(t)
        Ys.append(np.array(f["regressor"](qd, qdd_d, qddd)) * S)
        Js.append(np.array(f["wrench_jacobian"](qd)).T)
    Y, JT = np.vstack(Ys), np.vstack(Js)
    r_Y, basis = _rank(Y)
    r_J, _ = _rank(JT)
    r_YJ, _ = _rank(np.hstack([Y / np.abs(Y).max(), JT / max(np.abs(JT).max(), 1e-300)]))
    Yp = Y / S  # the regressor in the parameters' own units
    return {
        "basis": basis,
        "rank_Y": r_Y,
        "rank_J": r_J,
        "rank_YJ": r_YJ,
        "confounded": r_Y + r_J - r_YJ,
        "gram": Yp.T @ Yp / (samples * robot.n_dof),
    }


def _robot_label(robot) -> str:
    if isinstance(robot, MobileManipulator):
        return f"the paper's robot (model {robot.model!r})"
    return f"robot {robot.name!r} ({robot.n_dof} joints, tool {robot.tool.name!r})"


@dataclasses.dataclass
class PayloadStudy:
    """The payload study of one robot: builds and compiles one rollout per controller.

    Parameters
    ----------
    robot : Robot or MobileManipulator, optional
        Any rigid-body model (default ``MobileManipulator("consistent")``).
    controllers : tuple of str
        Names of the control registry (default :data:`PAYLOAD_CONTROLLERS`).
    body : int, optional
        Index of the payload body (default the last one).
    payload_mass : float, optional
        ``None`` (default): the payload is the body itself, its own parameters scaled.  A
        mass [kg]: a point mass at the tool point, carried by the tool's body (``body`` is
        then the tool's), added to the nominal model; the payload error scales it alone.
        Only for a :class:`~casadi_manip.model.robot.Robot`.
    gains : dict, optional
        ``{controller: {gain: value}}`` passed to ``make_controller`` (default: the laws'
        defaults; the wrench laws and ``combined`` start from ``F_hat0 = 0``).
    amplitude : float
        Of :func:`excitation_reference`.
    dt, t_final, t_switch : float
        RK4 step (the control period), run length and the instant of the switch [s];
        ``t_switch`` lies on the step grid.
    """

    robot: object = None
    controllers: tuple[str, ...] = PAYLOAD_CONTROLLERS
    body: int | None = None
    payload_mass: float | None = None
    amplitude: float = 0.25
    dt: float = 1e-3
    t_final: float = 4.0
    t_switch: float = 2.0
    gains: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.robot is None:
            self.robot = MobileManipulator("consistent")
        robot = self.robot
        if not (hasattr(robot, "functions") and hasattr(robot, "inertial_parameters")):
            raise ValueError(f"robot must be a Robot or a MobileManipulator, got {type(robot).__name__}")
        if getattr(robot, "n_wrench", 6) != 6:
            raise ValueError(
                f"robot: the payload study estimates the wrench of one tool; this robot has {robot.n_tools} "
                f"tools {list(robot.tool_names)}: build it with one (--tool LINK)"
            )
        self.scales = parameter_scales(robot)  # ValueError for a model without rigid bodies
        n_bodies = getattr(robot, "n_body_params", robot.n_params) // 10  # not a joint model's block
        body = n_bodies - 1 if self.body is None else self.body
        if (
            isinstance(body, bool)
            or not isinstance(body, (int, np.integer))
            or not -n_bodies <= body < n_bodies
        ):
            raise ValueError(f"body must be the index of one of the {n_bodies} bodies, got {self.body!r}")
        if self.payload_mass is not None:
            self._add_point_payload()  # on the tool's body
            robot = self.robot
        else:
            self.body = int(body) % n_bodies
        self.scales = parameter_scales(robot)
        self.p0 = robot.inertial_parameters()
        block = slice(10 * self.body, 10 * self.body + 10)
        self.direction = np.zeros(robot.n_params)
        self.direction[block] = self._payload if self.payload_mass is not None else self.p0[block]
        if self.direction[10 * self.body] <= 0:
            raise ValueError(f"the payload body {self.body} has no mass")
        self.controllers = tuple(self.controllers)
        from ..control import CONTROLLERS

        unknown = [c for c in self.controllers if c not in CONTROLLERS]
        if unknown or not self.controllers or len(set(self.controllers)) != len(self.controllers):
            raise ValueError(
                f"controllers must be distinct names of {list(CONTROLLERS)}, got {list(self.controllers)}"
            )
        self.dt, self.t_final = as_positive(self.dt, "dt"), as_positive(self.t_final, "t_final")
        self.t_switch = as_positive(self.t_switch, "t_switch")
        steps = self.t_final / self.dt
        check_memory(
            rollout_memory(steps, 2 * len(self.controllers)),
            f"dt={self.dt:g} (--dt) with t_final={self.t_final:g} (--t-final)",
            f"each controller's two rollouts are built over t_final / dt = {steps:.3g} steps; use a larger dt",
        )
        self.n_steps = round(steps)
        if self.n_steps < 1 or abs(self.n_steps * self.dt - self.t_final) > 1e-9:
            raise ValueError("t_final must be a positive multiple of dt")
        k = round(self.t_switch / self.dt)
        if abs(k * self.dt - self.t_switch) > 1e-9 or not 0 < self.t_switch < self.t_final:
            raise ValueError("t_switch must be a multiple of dt inside (0, t_final)")
        self.reference = excitation_reference(robot, self.amplitude)
        if not isinstance(self.gains, dict) or any(
            k not in self.controllers or not isinstance(v, dict) for k, v in self.gains.items()
        ):
            raise ValueError("gains must map names of the study's controllers to dicts of gains")
        self._controllers: dict = {}
        for name in self.controllers:
            self.controller(name)  # bad gains fail here, before anything is compiled
        self._compiled: dict | None = None
        self._subspace: dict | None = None

    def _add_point_payload(self) -> None:
        from ..model.robot import Robot
        from ..model.tree import body_parameters

        if not isinstance(self.robot, Robot):
            raise ValueError(
                "payload_mass puts a point mass on a Robot's tool body; this robot is a "
                f"{type(self.robot).__name__} (use its .robot, or payload_mass=None)"
            )
        mass = as_positive(self.payload_mass, "payload_mass")
        tool = self.robot.tool
        if tool.joint < 0:
            raise ValueError("the tool sits on the base: no body carries the payload")
        if self.body is not None and int(self.body) % self.robot.n_dof != tool.joint:
            raise ValueError(
                f"a point payload sits on the tool's body ({tool.joint}), not on body {self.body}"
            )
        self.body = tool.joint
        self._payload = body_parameters(mass, tool.placement[:3, 3], np.zeros((3, 3)))
        p = self.robot.inertial_parameters()
        p[10 * tool.joint : 10 * tool.joint + 10] += self._payload
        self.robot = self.robot.with_parameters(p)

    # ---------------------------------------------------------------- building
    def controller(self, name: str):
        """The controller ``name`` with its default gains (the wrench laws from ``F_hat = 0``)."""
        if name not in self._controllers:
            gains = {"F_hat0": np.zeros(6)} if name in (*WRENCH_LAWS, "combined") else {}
            gains.update(self.gains.get(name, {}))
            self._controllers[name] = make_controller(name, self.robot, **gains)
        return self._controllers[name]

    def plant_parameters(self, delta: float) -> np.ndarray:
        """``p0 + delta pi``: the payload body scaled by ``1 + delta`` (``delta > -1``)."""
        delta = float(delta)
        if not (np.isfinite(delta) and delta > -1):
            raise ValueError(f"a payload error must be finite and above -100 %, got {delta}")
        return self.p0 + delta * self.direction

    def drawn(self, before: float, after: float | None = None) -> np.ndarray:
        """The input ``P = (p_before, p_after, t_switch)`` of a run; ``after=None`` keeps the
        payload error ``before`` all along."""
        after = before if after is None else after
        return np.concatenate([self.plant_parameters(before), self.plant_parameters(after), [self.t_switch]])

    def initial_state(self, name: str) -> np.ndarray:
        """At rest on the reference at ``t = 0``, the controller state at its ``z0``."""
        q0, qd0, _ = self.reference(0.0)
        return np.concatenate([interleave(q0, qd0), self.controller(name).z0])

    def _step(self, name: str) -> ca.Function:
        """``payload_step_<name>(X, t, h, P) -> (X_next, E)``: one RK4 step.  The right-hand
        side is one SX Function (common subexpressions shared) called four times, so the
        generated C holds it once."""
        robot, ctrl = self.robot, self.controller(name)
        n_p, nx = robot.n_params, robot.n_state + ctrl.n_z
        t, X, P = ca.SX.sym("t"), ca.SX.sym("X", nx), ca.SX.sym("P", 2 * n_p + 1)
        lo, hi = ca.SX.sym("lo"), ca.SX.sym("hi")
        p_before, p_after, t_switch = P[:n_p], P[n_p : 2 * n_p], P[2 * n_p]
        ref = self.reference.function
        tr = read_inside(t, lo, hi)
        p_plant = p_before + (tr >= t_switch) * (p_after - p_before)
        zero = ca.DM.zeros(6)
        Xdot = closed_loop_rhs(robot, ctrl, tr, X, p_plant, ca.DM(ctrl.p0), ref(tr), zero, zero)[0]
        rhs = ca.Function(f"payload_rhs_{name}", [t, X, P, lo, hi], [Xdot], {"cse": True})
        q, q_ref = X[0 : robot.n_state : 2], ref(t)[0]
        tool = robot.functions["tool_position"]
        E = ca.vertcat(1000 * ca.norm_2(tool(q) - tool(q_ref)), ca.norm_2(q - q_ref))
        errors = ca.Function(f"payload_errors_{name}", [t, X], [E], {"cse": True})
        Xm, tm, hm, Pm = ca.MX.sym("X", nx), ca.MX.sym("t"), ca.MX.sym("h"), ca.MX.sym("P", 2 * n_p + 1)
        X_next = rk4_step(lambda time_, state, a, b: rhs(time_, state, Pm, a, b), tm, Xm, hm)
        return ca.Function(f"payload_step_{name}", [Xm, tm, hm, Pm], [X_next, errors(tm + hm, X_next)])

    def rollouts(self, name: str) -> tuple[ca.Function, ca.Function]:
        """``payload_run_<name>(X0, P) -> (X, E)`` and ``payload_mc_<name>(X0, P) -> E``:
        ``n_steps`` RK4 steps; ``X`` the state after each step, ``E`` the tool error [mm]
        and the joint error norm after each step."""
        acc = self._step(name).mapaccum(f"payload_steps_{name}", self.n_steps)
        nx = self.robot.n_state + self.controller(name).n_z
        X0, P = ca.MX.sym("X0", nx), ca.MX.sym("P", 2 * self.robot.n_params + 1)
        times = self.dt * ca.DM(list(range(self.n_steps))).T
        X, E = acc(X0, times, ca.DM.ones(1, self.n_steps) * self.dt, ca.repmat(P, 1, self.n_steps))
        return (
            ca.Function(f"payload_run_{name}", [X0, P], [X, E], ["X0", "P"], ["X", "E"]),
            ca.Function(f"payload_mc_{name}", [X0, P], [E], ["X0", "P"], ["E"]),
        )

    def compiled(self) -> dict[str, tuple[ca.Function, ca.Function]]:
        """The rollouts of every controller as generated, compiled C (cached on disk)."""
        if self._compiled is None:
            fns = {c: self.rollouts(c) for c in self.controllers}
            lib = compile_functions([f for pair in fns.values() for f in pair], "payload")
            self._compiled = {c: (lib[f"payload_run_{c}"], lib[f"payload_mc_{c}"]) for c in self.controllers}
        return self._compiled

    def subspace(self) -> dict:
        """:func:`identifiable_subspace` of the reference (computed once)."""
        if self._subspace is None:
            self._subspace = identifiable_subspace(self.robot, self.reference, self.t_final)
        return self._subspace

    # ----------------------------------------------------------------- running
    def run(self, name: str, before: float, after: float | None = None) -> dict:
        """One run of controller ``name``: ``t`` (``n_steps + 1``), ``q``, ``qd``, ``z``, the
        plant's ``p`` at each instant, ``tool_mm`` and ``joint_error``, the estimate
        ``p_hat`` (the nominal ``p`` for a law that has none), ``F_hat``, ``V`` (the
        law's Lyapunov function, see :meth:`lyapunov`), ``parameter_error``
        (``|Pi S^-1 (p_hat - p)|``) and ``torque_error`` (the RMS torque the estimate
        mispredicts along the reference, :func:`identifiable_subspace`)."""
        run_fn, _ = self.compiled()[name]
        X0, P = self.initial_state(name), self.drawn(before, after)
        X, E = (np.array(v) for v in run_fn(X0, P))
        X, E = np.column_stack([X0, X]).T, np.column_stack([np.zeros(2), E]).T
        t = self.dt * np.arange(self.n_steps + 1)
        n, n_p = self.robot.n_dof, self.robot.n_params
        p_plant = np.where((t >= self.t_switch)[:, None], P[n_p : 2 * n_p], P[:n_p])
        out = {
            "t": t,
            "q": X[:, 0 : 2 * n : 2],
            "qd": X[:, 1 : 2 * n : 2],
            "z": X[:, 2 * n :],
            "p_plant": p_plant,
            "tool_mm": E[:, 0],
            "joint_error": E[:, 1],
        }
        out["p_hat"], out["F_hat"] = self._estimates(name, out["z"])
        out["V"] = self.lyapunov(name, out)
        sub = self.subspace()
        pt = out["p_hat"] - p_plant
        out["parameter_error"] = np.linalg.norm((pt / self.scales) @ sub["basis"], axis=1)
        out["torque_error"] = np.sqrt(np.maximum(np.einsum("ni,ij,nj->n", pt, sub["gram"], pt), 0.0))
        return out

    def _estimates(self, name: str, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n_p, N = self.robot.n_params, z.shape[0]
        p_hat = z[:, :n_p] if name in PARAMETER_LAWS else np.repeat(self.p0[None], N, axis=0)
        if name in WRENCH_LAWS:
            F_hat = z[:, :6]
        elif name == "combined":
            F_hat = z[:, n_p : n_p + 6]
        else:
            F_hat = np.zeros((N, 6))
        return p_hat, F_hat

    def lyapunov(self, name: str, run: dict) -> np.ndarray:
        """``V = 1/2 s^T D(q, p) s + 1/2 p~^T Gam_p p~ + 1/2 F~^T Gam F~`` (the terms the
        law has; ``F = 0``, no wrench acts), with ``s = e' + Lam e`` and the plant's ``D``."""
        ctrl = self.controller(name)
        ref = self.reference.function.map(run["t"].size)(run["t"][None, :])
        q_ref, qd_ref = (np.array(r).T for r in ref[:2])
        Lam = ctrl.gains["Lambda"]
        s = (run["qd"] - qd_ref) + (run["q"] - q_ref) @ Lam.T
        D = np.array(self.robot.functions["mass_matrix"].map(run["t"].size)(run["q"].T, run["p_plant"].T))
        D = D.reshape(self.robot.n_dof, -1, self.robot.n_dof).transpose(1, 0, 2)
        V = 0.5 * np.einsum("ni,nij,nj->n", s, D, s)
        if name in PARAMETER_LAWS:
            pt = run["p_hat"] - run["p_plant"]
            V = V + 0.5 * np.einsum("ni,ij,nj->n", pt, ctrl.gains["Gamma_p"], pt)
        if name in (*WRENCH_LAWS, "combined", "adaptive_dinv"):
            V = V + 0.5 * np.einsum("ni,ij,nj->n", run["F_hat"], ctrl.gains["Gamma"], run["F_hat"])
        return V

    def scenario(self, key: str) -> dict[str, dict]:
        """The runs of every controller in scenario ``key`` of :data:`SCENARIOS`."""
        if key not in SCENARIOS:
            raise ValueError(f"unknown scenario {key!r}; expected one of {list(SCENARIOS)}")
        before, after, _ = SCENARIOS[key]
        return {name: self.run(name, before, after) for name in self.controllers}

    def memory_needed(self, runs: int) -> int:
        """Bytes :meth:`monte_carlo` keeps for ``runs`` draws: the errors of every run and
        step of one controller (``2 x runs x n_steps``), the draws, and three numbers per
        run and controller; the rollouts themselves are checked when the study is made."""
        runs = as_int(runs, "runs")
        per_run = 8 * (2 * self.n_steps + 2 * self.robot.n_params + 2 + 3 * len(self.controllers))
        return runs * per_run

    def check_memory(self, runs: int) -> int:
        """:meth:`memory_needed`, refused (``ValueError`` naming ``runs`` / ``--runs``) when it
        exceeds half the memory available."""
        return int(
            check_memory(
                self.memory_needed(runs),
                f"runs={runs} (--runs) of {self.n_steps} steps each",
                "every run's errors are kept for the percentiles; use fewer runs or a larger dt",
            )
        )

    def monte_carlo(
        self, runs: int, seed: int = 0, *, threads: int | None = None, chunk: int = 100, progress=False
    ) -> dict:
        """``runs`` payload errors ``delta ~ U(-0.5, 0.5)`` (constant along each run), each
        simulated with every controller.  Returns ``delta`` and, per controller, the RMS
        and the maximum over each run of the tool error [mm] (``tool_rms_mm``,
        ``tool_max_mm``) and of the joint error norm (``joint_rms``), and ``seconds``.

        Parameters
        ----------
        runs : int
            Number of payload errors drawn, each run with every controller.
        seed : int
            Random seed of the draws.
        threads : int, optional
            Threads of the mapped rollouts (default: the CPU count).
        chunk : int
            Runs per mapped call.
        progress : bool or tqdm
            A progress bar over the runs on stderr (``casadi_manip._progress``): False
            (default) shows nothing, True a bar when stderr is a terminal.

        Returns
        -------
        dict
            See above.
        """
        runs = as_int(runs, "runs")
        chunk = as_int(chunk, "chunk")
        is_enabled(progress)
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        threads = as_int(threads, "threads") if threads is not None else (os.cpu_count() or 1)
        self.check_memory(runs)
        compiled = self.compiled()
        delta = np.random.default_rng(int(seed)).uniform(-0.5, 0.5, runs)
        P = np.column_stack([self.drawn(d) for d in delta])
        out = {"delta": delta, "controllers": {}}
        start = time.perf_counter()
        with bar_for(progress, runs * len(self.controllers), desc="payload Monte Carlo", unit="run") as bar:
            for name in self.controllers:
                bar.set_postfix_str(name, refresh=False)
                out["controllers"][name] = self._monte_carlo_runs(
                    name, compiled[name][1], P, delta, chunk, threads, bar
                )
        out["seconds"] = time.perf_counter() - start
        return out

    def _monte_carlo_runs(
        self, name: str, rollout: ca.Function, P: np.ndarray, delta: np.ndarray, chunk: int, threads: int, bar
    ) -> dict:
        """The runs of one controller for :meth:`monte_carlo`, ``chunk`` per mapped call,
        ``bar`` advanced by each chunk."""
        runs = delta.size
        X0 = self.initial_state(name)
        E = np.empty((2, runs, self.n_steps))
        mapped: dict[int, ca.Function] = {}
        for lo in range(0, runs, chunk):
            hi = min(runs, lo + chunk)
            m = hi - lo
            if m not in mapped:
                mapped[m] = rollout.map(m, "thread", threads)
            Em = mapped[m](np.repeat(X0[:, None], m, axis=1), P[:, lo:hi])
            E[:, lo:hi] = np.array(Em).reshape(2, m, self.n_steps)
            bar.update(m)
        if not np.all(np.isfinite(E)):
            bad = int(np.argmax(~np.all(np.isfinite(E), axis=(0, 2))))
            raise RuntimeError(f"{name}: run {bad} (payload error {delta[bad]:+.3f}) diverged")
        return {
            "tool_rms_mm": np.sqrt(np.mean(E[0] ** 2, axis=1)),
            "tool_max_mm": E[0].max(axis=1),
            "joint_rms": np.sqrt(np.mean(E[1] ** 2, axis=1)),
        }


# --------------------------------------------------------------------- summary and report
def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def _increase(V: np.ndarray, t: np.ndarray, t_switch: float | None) -> float:
    """The largest step-to-step increase of ``V`` relative to its largest value, the step
    across a parameter switch left out."""
    dV = np.diff(V)
    if t_switch is not None:
        dV = dV[~np.isclose(t[1:], t_switch)]
    return float(max(dV.max(), 0.0) / max(np.abs(V).max(), 1e-300))


def scenario_summary(study: PayloadStudy, key: str, runs: dict[str, dict]) -> dict:
    """The numbers of one scenario per controller: tool error RMS and maximum [mm] over the
    run and after ``t_switch``, the parameter errors at the end, and the largest relative
    increase of ``V`` between steps (the switch left out)."""
    before, after, _ = SCENARIOS[key]
    out = {}
    for name, r in runs.items():
        late = r["t"] >= study.t_switch
        out[name] = {
            "tool_rms_mm": _rms(r["tool_mm"]),
            "tool_max_mm": float(r["tool_mm"].max()),
            "tool_rms_after_switch_mm": _rms(r["tool_mm"][late]),
            "parameter_error_end": float(r["parameter_error"][-1]),
            "torque_error_end": float(r["torque_error"][-1]),
            "V_end": float(r["V"][-1]),
            "V_max_increase": _increase(r["V"], r["t"], study.t_switch if before != after else None),
        }
    return out


def monte_carlo_summary(mc: dict) -> dict:
    """Per controller: the median and 95th percentile over the runs of each run's RMS tool
    error, the 95th percentile of its maximum [mm] and of its RMS joint error."""
    out = {}
    for name, m in mc["controllers"].items():
        out[name] = {
            "tool_rms_mm_p50": float(np.percentile(m["tool_rms_mm"], 50)),
            "tool_rms_mm_p95": float(np.percentile(m["tool_rms_mm"], 95)),
            "tool_max_mm_p95": float(np.percentile(m["tool_max_mm"], 95)),
            "joint_rms_p95": float(np.percentile(m["joint_rms"], 95)),
        }
    return out


def _scenario_figure(path, study: PayloadStudy, key: str, runs: dict[str, dict]) -> None:
    """Tool error, identifiable parameter error, mispredicted torque and V of every law, in
    the report's style (:mod:`casadi_manip.report.style`)."""
    from ..report import style  # matplotlib only when a figure is drawn

    style.styled(_draw_scenario)(path, study, key, runs)


def _draw_scenario(path, study: PayloadStudy, key: str, runs: dict[str, dict]) -> None:
    from ..report import style

    panels = [
        ("tool_mm", "tool error [mm]"),
        ("parameter_error", "|Pi S^-1 (p_hat - p)|"),
        ("torque_error", "mispredicted torque [N m]"),
        ("V", "V [J]"),
    ]
    fig = style.new_figure(12.0, 7.5)
    axes = fig.subplots(2, 2).ravel()
    for ax, (field, label) in zip(axes, panels, strict=False):
        top = max(float(np.max(r[field])) for r in runs.values())
        for name, r in runs.items():
            line = {**style.line_style(name), **({"linestyle": "--"} if name not in PARAMETER_LAWS else {})}
            y = np.asarray(r[field], dtype=float)
            ax.plot(r["t"], np.where(y > 0, y, np.nan), label=style.words(name), linewidth=1.2, **line)
        ax.set(xlabel="time [s]", ylabel=label, yscale="log")
        if top > 0:  # five decades below the largest value: the numerical floor is not the story
            ax.set_ylim(1e-5 * top, 2 * top)
        if SCENARIOS[key][0] != SCENARIOS[key][1]:
            ax.axvline(study.t_switch, color="grey", linewidth=0.8)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize="small")
    style.title(fig, f"{key}: {SCENARIOS[key][2]}")
    style.write_png(fig, path)
    fig.clear()


def _report_md(study: PayloadStudy, summary: dict) -> str:
    sub = summary["subspace"]
    lines = [
        "# Payload study: adaptation of the inertial parameters",
        "",
        (
            f"Robot: {summary['robot']}. The payload is body {study.body} "
            + (
                f"(a point mass of {study.payload_mass:g} kg at the tool point, added to the nominal model)"
                if study.payload_mass is not None
                else "(the whole body: its 10 standard parameters)"
            )
            + f"; a payload error delta scales its parameters by 1 + delta (nominal payload mass "
            f"{study.direction[10 * study.body]:.4g} kg). Every controller keeps the nominal model; the "
            "parameter-adaptive laws start from it, the wrench laws from F_hat = 0."
        ),
        (
            f"Each run follows the two-cosine excitation reference (amplitude {study.amplitude:g}) for "
            f"{study.t_final:g} s at {1 / study.dt:g} Hz (fixed-step RK4, compiled), starting at rest on "
            "it."
        ),
        "",
        (
            f"Identifiable along the reference: {sub['rank_Y']} of {study.robot.n_params} parameter "
            f"directions (rank of the stacked regressor), {sub['rank_J']} of 6 wrench directions; stacked "
            f"together they have rank {sub['rank_YJ']}, so {sub['confounded']} direction(s) of (p, F) give "
            "the same torques along the run (a payload error the combined law may take for a wrench)."
        ),
        "",
    ]
    header = (
        "| controller | tool RMS [mm] | tool max [mm] | tool RMS after t_switch [mm] | "
        "parameter error at the end | mispredicted torque at the end [N m] | largest rise of V |"
    )
    for key, table in summary["scenarios"].items():
        lines += [
            f"## {key}",
            "",
            f"{SCENARIOS[key][2].capitalize()} (t_switch = {study.t_switch:g} s).",
            "",
            header,
            "|---|---|---|---|---|---|---|",
        ]
        for name, m in table.items():
            lines.append(
                f"| {name} | {m['tool_rms_mm']:.4g} | {m['tool_max_mm']:.4g} | "
                f"{m['tool_rms_after_switch_mm']:.4g} | {m['parameter_error_end']:.3g} | "
                f"{m['torque_error_end']:.3g} | {m['V_max_increase']:.2g} |"
            )
        lines += ["", f"![{key}](payload_{key}.png)", ""]
    mc = summary["monte_carlo"]
    lines += [
        "## Monte Carlo",
        "",
        (
            f"{mc['runs']} payload errors delta ~ U(-0.5, 0.5) (seed {mc['seed']}), constant along each "
            f"run, each simulated with every controller ({mc['seconds']:.1f} s). Per run: the RMS and the "
            "maximum of the tool error; then the percentiles over the runs."
        ),
        "",
        "| controller | tool RMS p50 [mm] | tool RMS p95 [mm] | tool max p95 [mm] | joint RMS p95 |",
        "|---|---|---|---|---|",
    ]
    for name, m in mc["controllers"].items():
        lines.append(
            f"| {name} | {m['tool_rms_mm_p50']:.4g} | {m['tool_rms_mm_p95']:.4g} | "
            f"{m['tool_max_mm_p95']:.4g} | {m['joint_rms_p95']:.4g} |"
        )
    best = min(mc["controllers"], key=lambda n: mc["controllers"][n]["tool_rms_mm_p95"])
    lines += [
        "",
        f"Lowest p95 tool error: **{best}**.",
        "",
        "![Monte Carlo](montecarlo_tool_rms.png)",
        "",
        (
            "The parameter error is |Pi S^-1 (p_hat - p)|, the error in the subspace the reference "
            "identifies, in the relative units of the parameter scales S; the mispredicted torque is the "
            "RMS joint torque that p_hat - p gets wrong along the reference. V is each law's Lyapunov "
            "function; only the parameter-adaptive laws' proofs claim it non-increasing under a payload "
            "error, between switches (the composite law's filters remember the old payload for a few "
            "1/lambda_f after one; docs/controllers.md). The largest rise of V is the largest increase "
            "between two steps relative to max V, the step across the switch left out."
        ),
        "",
    ]
    return "\n".join(lines)


def run_study(out, runs: int = 300, seed: int = 0, *, progress=False, **options) -> dict:
    """Run the three scenarios and the Monte Carlo; write ``report.md``, ``summary.json``
    and the figures into ``out`` (all or nothing; on success the folder is replaced as a
    whole, so what it held before is gone: :func:`casadi_manip._output.output_folder`).
    ``options`` are those of :class:`PayloadStudy`; every argument, ``out`` and the memory
    are checked before anything is compiled.

    Parameters
    ----------
    out : str or Path
        The output folder.
    runs : int
        Monte Carlo draws, each run with every controller.
    seed : int
        Random seed of the Monte Carlo.
    progress : bool or tqdm
        False (default) is quiet; True prints what is being done on stderr and shows a
        progress bar over the Monte Carlo runs there when stderr is a terminal
        (``casadi_manip._progress``).
    **options
        The fields of :class:`PayloadStudy`.

    Returns
    -------
    dict
        The summary written to ``summary.json``.
    """
    import json

    from .._output import check_output_folder, output_folder
    from ..report import distributions

    check_output_folder(out, "out")
    runs = as_int(runs, "runs")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    is_enabled(progress)
    unknown = sorted(set(options) - {f.name for f in dataclasses.fields(PayloadStudy)})
    if unknown:
        raise ValueError(f"unknown payload-study option(s) {unknown}")
    study = PayloadStudy(**options)
    study.check_memory(runs)
    with output_folder(out) as tmp:
        note(f"compiling {len(study.controllers)} rollouts (cached after the first run) ...", progress)
        study.compiled()
        sub = study.subspace()
        summary = {
            "robot": _robot_label(study.robot),
            "payload_body": study.body,
            "payload_mass_kg": float(study.direction[10 * study.body]),
            "subspace": {k: int(sub[k]) for k in ("rank_Y", "rank_J", "rank_YJ", "confounded")},
            "scenarios": {},
        }
        note(f"running the {len(SCENARIOS)} scenarios ({', '.join(SCENARIOS)}) ...", progress)
        for key in SCENARIOS:
            res = study.scenario(key)
            summary["scenarios"][key] = scenario_summary(study, key, res)
            _scenario_figure(tmp / f"payload_{key}.png", study, key, res)
        mc = study.monte_carlo(runs, seed, progress=progress)
        summary["monte_carlo"] = {
            "runs": runs,
            "seed": int(seed),
            "seconds": mc["seconds"],
            "controllers": monte_carlo_summary(mc),
        }
        samples = {n: m["tool_rms_mm"] for n, m in mc["controllers"].items()}
        distributions(
            tmp / "montecarlo_tool_rms.png",
            samples,
            "RMS tool error over the run [mm]",
            "Payload error U(-50 %, +50 %): tool error (5-95 %)",
            kind="box",
        )
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        (tmp / "report.md").write_text(_report_md(study, summary))
    return summary
