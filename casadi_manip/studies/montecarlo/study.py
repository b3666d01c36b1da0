"""The Monte Carlo study (:class:`MonteCarlo`): the rollout of each controller, compiled once,
the draws of the plant and the bursts, and the run of every chunk through an executor."""

from __future__ import annotations

import dataclasses
import time
import uuid

import casadi as ca
import numpy as np

from ... import _budget
from ..._checks import as_float, as_int, as_positive, as_vector
from ..._progress import bar_for, is_enabled
from ...codegen.generate import rollout_memory
from ...control import make_controller
from ...control.whole_body import whole_body_tracking
from ...model.dynamics import interleave
from ...model.robot import Robot
from ...model.tree import N_BODY_PARAMETERS
from ...model.wheeled import WheeledRobot
from ...paper import MobileManipulator, is_paper_robot
from ...simulate.closed_loop import closed_loop_rhs, read_inside, rk4_step
from ..firing import Band, RecoilDistribution, barrel, barrel_function, recoil_wrench
from .executors import Executor, InProcess
from .library import _register, compile_rollouts
from .stats import METRICS, ControllerStats, StreamingStats
from .tasks import _chunk_task, _Draw, _plant_parameters, _Spec

__all__ = ["AIM_Q", "MC_CONTROLLERS", "WHEELED_CONTROLLERS", "MonteCarlo", "default_aim"]

#: The aim held on the paper's robot: barrel 10.3 degrees up, 0.3 rad to the left.
AIM_Q = np.array([0.2, 0.3, 0.8, 0.95])
MC_CONTROLLERS = ("impedance", "adaptive", "adaptive_dinv", "slotine_li", "momentum_observer")
#: The controllers of a robot on a wheeled base: the whole-body law holding the tool at the aim.
WHEELED_CONTROLLERS = ("whole_body",)
_ESTIMATORS = ("adaptive", "adaptive_dinv", "slotine_li")  # laws whose state is F_hat, starting at F_hat0


def default_aim(robot) -> np.ndarray:
    """The aim the study holds by default: :data:`AIM_Q` on the paper's robot, else
    ``robot.q_home`` (the middle of the joint limits unless it is singular there).

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model.
    """
    return AIM_Q.copy() if is_paper_robot(robot) else np.array(robot.q_home, dtype=float)


def _rigid_bodies(robot) -> tuple:
    """The rigid bodies whose 10 standard parameters each make up ``robot``'s ``p``."""
    if isinstance(robot, Robot):
        return robot.bodies
    if isinstance(robot, MobileManipulator):
        if robot.robot is None:
            raise ValueError(
                f"the Monte Carlo draws the plant's rigid-body inertial parameters, and model "
                f"{robot.model!r} (the printed energies) has none: use model='consistent' or a Robot"
            )
        return robot.robot.bodies
    raise ValueError(
        f"robot must be a casadi_manip Robot or MobileManipulator('consistent'), got {type(robot).__name__}"
    )


def _robot_label(robot) -> str:
    if isinstance(robot, WheeledRobot):
        return (
            f"robot {robot.robot.name!r} on a {type(robot.base).__name__} base ({robot.n_q} joints, "
            f"tool {robot.robot.tool.name!r})"
        )
    if is_paper_robot(robot):
        return f"the paper's robot (model {robot.model!r})"
    if isinstance(robot, MobileManipulator):
        return f"rail-guided robot {robot.description.name!r} (model {robot.model!r})"
    return f"robot {robot.name!r} ({robot.n_dof} joints, tool {robot.tool.name!r})"


@dataclasses.dataclass
class MonteCarlo:
    """The Monte Carlo study: builds and compiles one rollout per controller (once).

    Parameters
    ----------
    robot : Robot, MobileManipulator or WheeledRobot, optional
        The nominal robot: any :class:`~casadi_manip.model.robot.Robot`, or the paper's
        ``MobileManipulator("consistent")`` (the default), or a robot on a wheeled base
        (:class:`~casadi_manip.model.wheeled.WheeledRobot`), whose controller is the whole-body
        law (:func:`~casadi_manip.control.whole_body.whole_body_tracking`, ``"whole_body"``)
        holding the tool's position at the aim with the base and the arm.  The printed variants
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
    chunk : int
        Draws per chunk (default 200): chunk ``i`` draws from
        ``SeedSequence(seed, spawn_key=(i,))`` and is one task per controller.  The
        chunk size is part of the study: another one gives other draws.
    gains : dict, optional
        ``{controller: {gain: value}}`` passed to ``make_controller`` (default: the laws'
        defaults; the estimators start from ``F_hat0`` of ``initial_guess`` unless given).

    Notes
    -----
    The controllers' gains are ``gains``, else the robot's (``robot.controller_defaults``: Eq. 65
    for the paper's robot), else derived from the robot (:mod:`casadi_manip.control.defaults`).
    """

    robot: Robot | MobileManipulator | WheeledRobot | None = None
    model: str | None = None
    controllers: tuple[str, ...] = MC_CONTROLLERS
    distribution: RecoilDistribution = dataclasses.field(default_factory=RecoilDistribution)
    uncertainty: float = 0.2
    initial_guess: float = 0.0
    dt: float = 1e-3
    t_final: float = 1.0
    q_aim: np.ndarray | None = None
    band: Band = dataclasses.field(default_factory=Band)
    chunk: int = 200
    gains: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.robot is not None and self.model is not None:
            raise ValueError("give robot or model, not both")
        if self.robot is None:
            self.robot = MobileManipulator("consistent" if self.model is None else self.model)
        # a wheeled robot's rigid body tree: its bodies, tool and barrel (its own state is (q, nu))
        wheeled, rigid = isinstance(self.robot, WheeledRobot), self.rigid
        if getattr(rigid, "n_wrench", 6) != 6:
            raise ValueError(
                f"robot: the Monte Carlo fires along one tool's z axis; this robot has {rigid.n_tools} "
                f"tools {list(rigid.tool_names)}: build it with one (--tool LINK)"
            )
        if wheeled and tuple(self.controllers) == MC_CONTROLLERS:
            self.controllers = WHEELED_CONTROLLERS
        self.bodies = _rigid_bodies(rigid)
        n_body = getattr(rigid, "n_body_params", rigid.n_params)
        if N_BODY_PARAMETERS * len(self.bodies) != n_body:
            raise ValueError(
                f"the robot's p has {n_body} inertial entries, not 10 per body of its {len(self.bodies)} bodies"
            )
        # A joint model's block of p (friction, offsets, armature) stays at its nominal values
        # in every run: the draws scale the bodies only.
        self._joint_block = np.asarray(rigid.inertial_parameters(), dtype=float)[n_body:]
        self.controllers = tuple(self.controllers)
        known = WHEELED_CONTROLLERS if wheeled else MC_CONTROLLERS + ("feedback_linearization",)
        unknown = [c for c in self.controllers if c not in known]
        if unknown or not self.controllers:
            expected = list(WHEELED_CONTROLLERS if wheeled else MC_CONTROLLERS)
            on = " on a wheeled base" if wheeled else ""
            raise ValueError(f"unknown controller(s) {unknown}{on}; expected a subset of {expected}")
        if len(set(self.controllers)) != len(self.controllers):
            raise ValueError(f"controllers must not repeat, got {list(self.controllers)}")
        if not isinstance(self.distribution, RecoilDistribution):
            raise ValueError(
                f"distribution must be a RecoilDistribution, got {type(self.distribution).__name__}"
            )
        if not isinstance(self.band, Band):
            raise ValueError(f"band must be a Band, got {type(self.band).__name__}")
        try:
            self.uncertainty = as_float(self.uncertainty, "uncertainty", low=0.0, high=1.0, high_open=True)
        except ValueError:
            raise ValueError(
                f"uncertainty must be a real number in [0, 1), got {self.uncertainty!r}"
            ) from None
        self.initial_guess = as_float(self.initial_guess, "initial_guess")
        self.dt, self.t_final = as_positive(self.dt, "dt"), as_positive(self.t_final, "t_final")
        self.q_aim = as_vector(default_aim(rigid) if self.q_aim is None else self.q_aim, rigid.n_dof, "q_aim")
        steps = self.t_final / self.dt
        _budget.check_memory(
            rollout_memory(steps, len(self.controllers)),
            f"dt={self.dt:g} with t_final={self.t_final:g} ({steps:.3g} steps)",
            "each controller's rollout is built over every step; use a larger dt",
        )
        self.n_steps = round(steps)
        if self.n_steps < 1 or abs(self.n_steps * self.dt - self.t_final) > 1e-9:
            raise ValueError("t_final must be a positive multiple of dt")
        d = self.distribution
        last = d.first_shot[1] + (d.n_shots - 1) * d.interval[1]
        if not last < self.t_final:
            raise ValueError(
                f"the last shot of a burst may come at {last:g} s: t_final ({self.t_final:g} s) must "
                "be later, for every shot to fall inside the run"
            )
        self.chunk = as_int(self.chunk, "chunk")
        if not isinstance(self.gains, dict) or any(
            k not in self.controllers or not isinstance(v, dict) for k, v in self.gains.items()
        ):
            raise ValueError("gains must map names of the study's controllers to dicts of gains")
        self._draw = _Draw(
            d,
            self.dt,
            self.uncertainty,
            tuple(
                (b.mass, np.array(b.com, dtype=float), np.array(b.inertia, dtype=float)) for b in self.bodies
            ),
            self.chunk,
        )
        self._rollouts: dict[str, ca.Function] | None = None
        self._functions: list[ca.Function] = []  # the rollouts before compiling
        self._token = ""  # the library's name in the registry, once compiled
        self._texts: tuple[str, ...] | None = None
        self._controllers: dict[str, tuple] = {}

    # ------------------------------------------------------------------ building
    @property
    def rigid(self):
        """The robot's tree of rigid bodies: ``robot``, or a wheeled robot's ``robot.robot`` (its
        bodies, tool and barrel; its own state is ``(q, nu)``)."""
        return self.robot.robot if isinstance(self.robot, WheeledRobot) else self.robot

    @property
    def n_bodies(self) -> int:
        """Bodies of the plant, each with 10 inertial parameters and two scale factors."""
        return len(self.bodies)

    @property
    def n_params(self) -> int:
        """Length of a draw ``P``: the shots' times, forces and durations, then the plant's
        bodies' 10 parameters each (a joint model's block of ``p`` stays nominal)."""
        return 3 * self.distribution.n_shots + N_BODY_PARAMETERS * self.n_bodies

    def _controller(self, name: str):
        """``(controller, constant wrench input)`` of ``name``, built once per study."""
        if name not in self._controllers and isinstance(self.robot, WheeledRobot):
            # the whole-body law holds the tool at the aim, its posture the aim's arm joints
            m = self.robot
            arm = [m.joint_names.index(j) for j in m.pseudo_velocity_names[m.base.n_independent :]]
            gains = {"posture": self.q_aim[arm], **self.gains.get(name, {})}
            self._controllers[name] = whole_body_tracking(m, **gains), np.zeros(6)
        if name not in self._controllers:
            guess, gains = np.full(6, self.initial_guess), self.gains.get(name, {})
            if name in _ESTIMATORS:
                self._controllers[name] = (
                    make_controller(name, self.robot, **{"F_hat0": guess, **gains}),
                    np.zeros(6),
                )
            else:
                self._controllers[name] = make_controller(name, self.robot, **gains), guess
        return self._controllers[name]

    def initial_state(self, name: str) -> np.ndarray:
        """``X0`` of controller ``name``: at rest at the aim, the controller state at its ``z0``.

        Parameters
        ----------
        name : str
            A controller of the study.
        """
        if isinstance(self.robot, WheeledRobot):
            return np.concatenate([self.q_aim, np.zeros(self.robot.n_nu)])
        return np.concatenate(
            [interleave(self.q_aim, np.zeros(self.robot.n_dof)), self._controller(name)[0].z0]
        )

    def rollout(self, name: str) -> ca.Function:
        """``mc_<name>(X0, P) -> E``: ``E`` (2 x n_steps) the tool error [mm] and the
        pointing error [mrad] after each step; ``P`` the shots' times, forces and
        durations, then the plant's bodies' inertial parameters; the plant's ``p`` is those, then
        the robot's nominal joint block (its friction, offsets and armature, if it has a joint model).

        The step is :func:`~casadi_manip.simulate.closed_loop.closed_loop_rhs` under RK4,
        with the controller's nominal ``p0`` as its ``p_controller``.

        Parameters
        ----------
        name : str
            A controller of the study.
        """
        robot, rigid = self.robot, self.rigid
        ctrl, F_guess = self._controller(name)
        S, n = self.distribution.n_shots, rigid.n_dof
        nx = robot.n_q + robot.n_nu if isinstance(robot, WheeledRobot) else robot.n_state + ctrl.n_z
        t, X, h, P = ca.SX.sym("t"), ca.SX.sym("X", nx), ca.SX.sym("h"), ca.SX.sym("P", self.n_params)
        t_k, f_k, d_k = P[0:S], P[S : 2 * S], P[2 * S : 3 * S]
        p_plant = ca.vertcat(P[3 * S :], ca.DM(self._joint_block))
        W = ca.DM(recoil_wrench(rigid, self.q_aim))
        F_controller = ca.DM(F_guess)
        p_aim, b_aim = (ca.DM(v) for v in barrel(rigid, self.q_aim))

        def recoil(tr):
            on = ca.SX(0)
            for k in range(S):
                on = on + f_k[k] * (tr >= t_k[k]) * (tr < t_k[k] + d_k[k])
            return on * W

        if isinstance(robot, WheeledRobot):
            G, fd = robot.functions["velocity_map"], robot.functions["forward_dynamics"]
            p0, zero = ca.DM(rigid.inertial_parameters()), ca.DM.zeros(3)

            def f(time, state, lo, hi):
                q, nu = state[:n], state[n:]
                tau = ctrl.function(q, nu, p_aim, zero, zero, F_controller, p0)[0]
                return ca.vertcat(G(q) @ nu, fd(q, nu, tau, recoil(read_inside(time, lo, hi)), p_plant))

            positions = slice(0, n)
        else:
            p_controller = ca.DM(ctrl.p0)
            reference = (ca.DM(self.q_aim), ca.DM.zeros(n), ca.DM.zeros(n))

            def f(time, state, lo, hi):
                tr = read_inside(time, lo, hi)
                return closed_loop_rhs(
                    robot, ctrl, tr, state, p_plant, p_controller, reference, recoil(tr), F_controller
                )[0]

            positions = slice(0, 2 * n, 2)

        X_next = rk4_step(f, t, X, h)
        T = barrel_function(rigid)(X_next[positions])
        ee = 1000 * ca.norm_2(T[0:3, 3] - p_aim)
        b = T[0:3, 2]
        point = 1000 * ca.atan2(ca.norm_2(ca.cross(b, b_aim)), ca.dot(b, b_aim))
        step = ca.Function(f"mc_step_{name}", [X, t, h, P], [X_next, ca.vertcat(ee, point)], {"cse": True})
        # nested loops of up to 32 steps rather than CasADi's default 10: five rollouts build in
        # about 0.19 s instead of 0.35 s, and run as fast, with the same numbers
        acc = step.mapaccum(f"mc_steps_{name}", self.n_steps, 1, {"base": 32})
        X0, Pm = ca.MX.sym("X0", nx), ca.MX.sym("P", self.n_params)
        times = self.dt * ca.DM(list(range(self.n_steps))).T
        _, E = acc(X0, times, ca.DM.ones(1, self.n_steps) * self.dt, ca.repmat(Pm, 1, self.n_steps))
        return ca.Function(f"mc_{name}", [X0, Pm], [E], ["X0", "P"], ["E"])

    def compiled(self) -> dict[str, ca.Function]:
        """The compiled rollouts (generated, compiled and cached on disk on first use).

        The workers of a cluster get the serialized rollouts (:attr:`_library`, serialized
        when first asked for: a run in this process does not need them): each compiles them
        with :func:`~casadi_manip.studies.montecarlo.library.compile_rollouts` into its own
        cache, and a worker on this machine (same cache folder) finds the library already there."""
        if self._rollouts is None:
            fns = [self.rollout(c) for c in self.controllers]
            lib = compile_rollouts(fns)
            self._rollouts = {c: lib[f"mc_{c}"] for c in self.controllers}
            self._functions, self._token = fns, uuid.uuid4().hex
            _register(self._token, lib)
        return self._rollouts

    @property
    def _library(self) -> tuple[str, tuple[str, ...]]:
        """``(token, serialized rollouts)``: the library's name in each process's registry
        (:mod:`~casadi_manip.studies.montecarlo.library`) and what a worker compiles."""
        self.compiled()
        if self._texts is None:
            self._texts = tuple(f.serialize() for f in self._functions)
        return self._token, self._texts

    # ------------------------------------------------------------------- drawing
    def plant_parameters(self, mass_scale, inertia_scale) -> np.ndarray:
        """The plant's ``p`` with body ``i`` scaled by ``a_i = mass_scale[i]`` (the whole
        body: mass and inertia) and its rotational inertia about the centre of mass
        further by ``b_i = inertia_scale[i]``: ``m' = a m``, ``c' = c``, ``I_c' = a b I_c``.
        Both factors must be positive; with all ones it is the nominal ``p``.  A joint
        model's block of ``p`` (after the bodies') keeps its nominal values.

        Parameters
        ----------
        mass_scale : array_like, shape (n_bodies,)
            The factors ``a`` of the bodies.
        inertia_scale : array_like, shape (n_bodies,)
            The factors ``b`` of their rotational inertias.
        """
        nb = self.n_bodies
        a, b = as_vector(mass_scale, nb, "mass_scale"), as_vector(inertia_scale, nb, "inertia_scale")
        if np.any(a <= 0) or np.any(b <= 0):
            raise ValueError("the scale factors must be positive (a body keeps a positive mass and inertia)")
        return np.concatenate(
            [_plant_parameters(self._draw.bodies, a[None], b[None])[:, 0], self._joint_block]
        )

    def draw_chunk(
        self, index: int, seed: int, runs: int | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(P, mass_scale, inertia_scale)`` of chunk ``index``: its first ``runs``
        (default :attr:`chunk`) draws, from ``SeedSequence(seed, spawn_key=(index,))``.

        Parameters
        ----------
        index : int
            The chunk.
        seed : int
            Random seed.
        runs : int, optional
            Draws of the chunk; default :attr:`chunk`.
        """
        index = as_int(index, "index", minimum=0)
        runs = self.chunk if runs is None else as_int(runs, "runs")
        if runs > self.chunk:
            raise ValueError(f"a chunk has at most {self.chunk} runs, got {runs}")
        return self._draw.chunk_draws(as_int(seed, "seed", 0), index, runs)

    def draw_scales(self, runs: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(P, mass_scale, inertia_scale)``: the draws ``(n_params, runs)`` and the factors
        ``a, b`` of each run ``(runs, n_bodies)``, chunk after chunk: exactly the draws
        of :meth:`run` with the same ``runs`` and ``seed``.  Sequential within a chunk:
        the shots of a run, then its ``2 n_bodies`` scale factors.

        Parameters
        ----------
        runs : int
            Number of draws.
        seed : int
            Random seed: same seed, same draws.
        """
        runs = as_int(runs, "runs")
        seed = as_int(seed, "seed", 0)
        parts = [
            self._draw.chunk_draws(seed, i, min(self.chunk, runs - i * self.chunk))
            for i in range(-(-runs // self.chunk))
        ]
        return tuple(
            np.concatenate(x, axis=axis)
            for x, axis in zip(zip(*parts, strict=False), (1, 0, 0), strict=False)
        )

    def draw(self, runs: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """``(P, shot_times)``: parameters ``(n_params, runs)`` and shot times ``(runs, n_shots)``.

        Parameters
        ----------
        runs : int
            Number of draws.
        seed : int
            Random seed: same seed, same draws.
        """
        P, _, _ = self.draw_scales(runs, seed)
        return P, P[0 : self.distribution.n_shots].T.copy()

    # ------------------------------------------------------------------- running
    def memory_needed(self, runs: int, *, keep_runs: bool = False) -> int:
        """Bytes of bookkeeping :meth:`run` needs for ``runs`` draws on the client: the
        streamed aggregates and the arrays of the two chunks in flight (independent of
        ``runs`` and of the cores: :class:`InProcess`), plus, with ``keep_runs``, every run's
        draw and metrics.

        Parameters
        ----------
        runs : int
            Number of draws.
        keep_runs : bool
            Every run kept as well.
        """
        runs = as_int(runs, "runs")
        S, nc = self.distribution.n_shots, len(self.controllers)
        state = nc * (len(METRICS) * StreamingStats().nbytes + 16)
        chunk = self.chunk * (2 * self.n_steps * 8 * 3 + 8 * (self.n_params + 2 * self.n_bodies + 4 * S))
        per_run = 0
        if keep_runs:
            per_run = runs * (8 * (self.n_params + 2 * self.n_bodies + S) + nc * (8 * (3 * S + 2) + S))
        return state + 2 * chunk + per_run

    def check_memory(self, runs: int, *, keep_runs: bool = False) -> int:
        """:meth:`memory_needed`, refused (``ValueError`` naming ``runs``/``--runs`` and the
        memory) when it exceeds half the memory available.

        Parameters
        ----------
        runs : int
            Number of draws.
        keep_runs : bool
            Every run kept as well.
        """
        need = self.memory_needed(runs, keep_runs=keep_runs)
        hint = (
            "keep_runs keeps every run: without it the summary streams, in memory that does not grow with the "
            "runs"
            if keep_runs
            else "use smaller chunks"
        )
        _budget.check_memory(need, f"runs={runs} (--runs) in chunks of {self.chunk}", hint)
        return need

    def spec(self, runs: int, seed: int, *, keep_runs: bool = False, ship: bool = True) -> _Spec:
        """What a task needs (compiles the rollouts on first use).

        Parameters
        ----------
        runs : int
            Number of draws.
        seed : int
            Random seed: same seed, same draws.
        keep_runs : bool
            Every run kept as well.
        ship : bool
            With the serialized rollouts, for workers in other processes (default); without,
            the tasks run in this process, on the rollouts loaded here.
        """
        rollouts = self.compiled()
        token, texts = self._library if ship else (self._token, ())
        return _Spec(
            self._draw,
            as_int(runs, "runs"),
            as_int(seed, "seed", 0),
            self.n_steps,
            self.band,
            {c: self.initial_state(c) for c in self.controllers},
            token,
            texts,
            bool(keep_runs),
            None if ship else {f"mc_{c}": f for c, f in rollouts.items()},
        )

    def run(
        self,
        runs: int,
        seed: int = 0,
        *,
        executor: Executor | None = None,
        threads: int | None = None,
        progress=False,
        keep_runs: bool = False,
    ) -> dict:
        """Simulate ``runs`` draws with every controller and stream the metrics.

        One task per controller and chunk goes through ``executor`` (default
        :class:`InProcess` over ``threads`` threads); the results are merged in task order
        into one :class:`ControllerStats` per controller.  Returns ``{"aggregates": {name:
        ControllerStats}, "robot", "q_aim", "runs", "seed", "chunk"}`` and the wall time of
        the simulations in ``"seconds"``.  ``keep_runs=True`` (a debugging aid, checked
        against the memory available) also returns every run: ``"P"``, ``"shot_times"``,
        ``"mass_scale"``, ``"inertia_scale"`` and ``"controllers": {name: shot_metrics}``
        with ``ee_max_mm`` and ``pointing_max_mrad``.

        Parameters
        ----------
        runs : int
            Number of draws, each simulated with every controller.
        seed : int
            Random seed: same seed, same draws and same summary.
        executor : Executor, optional
            Where the chunks run (default :class:`InProcess`).
        threads : int, optional
            Threads of the default in-process executor (not with ``executor``).
        progress : bool or tqdm
            A progress bar over the runs on stderr (``casadi_manip._progress``), with the
            time left as the runs go: False (default) shows nothing, True a bar when stderr
            is a terminal.
        keep_runs : bool
            Also return every run (a debugging aid).

        Returns
        -------
        dict
            See above.
        """
        runs = as_int(runs, "runs")
        seed = as_int(seed, "seed", 0)
        is_enabled(progress)
        if executor is not None and threads is not None:
            raise ValueError("give executor or threads, not both (threads sets the in-process executor)")
        self.check_memory(runs, keep_runs=keep_runs)
        executor = InProcess(threads) if executor is None else executor
        spec = self.spec(runs, seed, keep_runs=keep_runs, ship=not isinstance(executor, InProcess))
        aggregates = {name: ControllerStats() for name in self.controllers}
        kept: dict[str, list] = {name: [] for name in self.controllers}
        tasks = ((name, i) for name in self.controllers for i in range(spec.n_chunks))
        start = time.perf_counter()
        with bar_for(progress, runs * len(self.controllers), desc="Monte Carlo", unit="run") as bar:
            for (name, i), part, per_run in executor.map(_chunk_task, spec, tasks):
                aggregates[name].merge(part)
                if keep_runs:
                    kept[name].append(per_run)
                bar.set_postfix_str(name, refresh=False)
                bar.update(min(runs, (i + 1) * self.chunk) - i * self.chunk)
        out = {
            "aggregates": aggregates,
            "robot": _robot_label(self.robot),
            "q_aim": self.q_aim.tolist(),
            "runs": runs,
            "seed": seed,
            "chunk": self.chunk,
            "seconds": time.perf_counter() - start,
        }
        if keep_runs:
            P, a, b = self.draw_scales(runs, seed)
            out.update(
                P=P, shot_times=P[0 : self.distribution.n_shots].T.copy(), mass_scale=a, inertia_scale=b
            )
            out["controllers"] = {
                name: {k: np.concatenate([c[k] for c in chunks]) for k in chunks[0]}
                for name, chunks in kept.items()
            }
        return out
