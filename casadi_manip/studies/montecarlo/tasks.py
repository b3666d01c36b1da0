"""A task of the Monte Carlo: the draws of one chunk (:class:`_Draw`), what every task needs
(:class:`_Spec`) and the run of one ``(controller, chunk)`` pair (:func:`_chunk_task`)."""

from __future__ import annotations

import dataclasses

import numpy as np

from ...model.tree import N_BODY_PARAMETERS, body_parameters
from ..firing import Band, RecoilDistribution, shot_metrics
from .library import _evaluate, _mapped
from .stats import METRICS, StreamingStats


@dataclasses.dataclass(frozen=True)
class _Draw:
    """Everything a chunk's draw needs (picklable, for the workers)."""

    distribution: RecoilDistribution
    dt: float
    uncertainty: float
    bodies: tuple  # ((mass, com, inertia about the centre of mass), ...)
    chunk: int

    @property
    def n_params(self) -> int:
        return 3 * self.distribution.n_shots + N_BODY_PARAMETERS * len(self.bodies)

    def chunk_draws(self, seed: int, index: int, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(P (n_params, m), a (m, nb), b (m, nb))``: the first ``m`` draws of chunk ``index``.

        Run after run, the stream gives the burst (:meth:`RecoilDistribution.draw
        <casadi_manip.studies.firing.RecoilDistribution.draw>`: the first shot's time, then per
        shot a duration, an impulse and an interval) and then the ``2 nb`` factors ``a, b``, every
        one a uniform draw of one double.  The chunk takes its ``m (1 + 3 S + 2 nb)`` doubles at
        once and maps them as ``Generator.uniform`` does (``low + (high - low) u``), which gives
        the same numbers, bit for bit, as drawing run after run (:meth:`_run_by_run`; a
        distribution whose bounds ``uniform`` would refuse goes that way, to raise its error).
        """
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))
        d, nb, S = self.distribution, len(self.bodies), self.distribution.n_shots
        lo_u, hi_u = 1 - self.uncertainty, 1 + self.uncertainty
        bounds = (d.first_shot, d.duration, d.impulse, d.interval, (lo_u, hi_u))
        if not all(_drawable(bound) for bound in bounds):
            return self._run_by_run(rng, m)
        state = rng.bit_generator.state
        U = rng.random((m, 1 + 3 * S + 2 * nb))

        def uniform(bound, u):
            lo, hi = float(bound[0]), float(bound[1])
            return lo + (hi - lo) * u

        dt, P = self.dt, np.empty((self.n_params, m))
        t = uniform(d.first_shot, U[:, 0])
        for k in range(S):
            duration = np.maximum(dt, dt * np.rint(uniform(d.duration, U[:, 1 + 3 * k]) / dt))
            impulse = uniform(d.impulse, U[:, 2 + 3 * k])
            P[k], P[S + k], P[2 * S + k] = dt * np.rint(t / dt), impulse / duration, duration
            t = t + uniform(d.interval, U[:, 3 + 3 * k])
        if not (np.all(P[0:S] >= 0) and np.all(np.isfinite(P[0 : 3 * S])) and np.all(P[S : 2 * S] >= 0)):
            rng.bit_generator.state = state  # a shot that Shot refuses: raise its error, run by run
            return self._run_by_run(rng, m)
        factors = lo_u + (hi_u - lo_u) * U[:, 1 + 3 * S :]
        a, b = factors[:, :nb].copy(), factors[:, nb:].copy()
        P[3 * S :] = _plant_parameters(self.bodies, a, b)
        return P, a, b

    def _run_by_run(self, rng: np.random.Generator, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`chunk_draws` one run at a time from ``rng``: the definition of the draw."""
        nb, S, u = len(self.bodies), self.distribution.n_shots, self.uncertainty
        P = np.empty((self.n_params, m))
        a, b = np.empty((m, nb)), np.empty((m, nb))
        for r in range(m):
            shots = self.distribution.draw(rng, self.dt)
            P[0:S, r] = [s.time for s in shots]
            P[S : 2 * S, r] = [s.force for s in shots]
            P[2 * S : 3 * S, r] = [s.duration for s in shots]
            factors = rng.uniform(1 - u, 1 + u, 2 * nb)
            a[r], b[r] = factors[:nb], factors[nb:]
            P[3 * S :, r] = np.concatenate(
                [
                    body_parameters(ai * mass, com, (ai * bi) * inertia)
                    for ai, bi, (mass, com, inertia) in zip(a[r], b[r], self.bodies, strict=True)
                ]
            )
        return P, a, b


def _drawable(bound) -> bool:
    """Whether ``Generator.uniform(*bound)`` draws (two finite bounds, ``low <= high``) rather than raises."""
    try:
        lo, hi = (float(x) for x in bound)
    except (TypeError, ValueError):
        return False
    return bool(np.isfinite(hi - lo) and lo <= hi)


def _plant_parameters(bodies, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The plants' body parameters ``(10 nb, m)`` of the factors ``a, b`` ``(m, nb)``: body ``i``
    of run ``r`` is :func:`~casadi_manip.model.tree.body_parameters` of ``(a m, c, a b I_c)``,
    computed for all runs at once with the same operations (the same numbers, bit for bit)."""
    m = a.shape[0]
    out = np.empty((N_BODY_PARAMETERS * len(bodies), m))
    for i, (mass, com, inertia) in enumerate(bodies):
        M, c = a[:, i] * mass, np.asarray(com, dtype=float)
        K = np.array([[0.0, -c[2], c[1]], [c[2], 0.0, -c[0]], [-c[1], c[0], 0.0]])  # c x
        I = (a[:, i] * b[:, i])[:, None, None] * inertia - (M[:, None, None] * K) @ K
        out[N_BODY_PARAMETERS * i : N_BODY_PARAMETERS * (i + 1)] = [
            M,
            *(M[:, None] * c).T,
            I[:, 0, 0],
            I[:, 0, 1],
            I[:, 1, 1],
            I[:, 0, 2],
            I[:, 1, 2],
            I[:, 2, 2],
        ]
    return out


# ----------------------------------------------------------------- the tasks
@dataclasses.dataclass(frozen=True)
class _Spec:
    """What a task needs, shipped once to each worker: the draw, the initial states, the
    serialized rollouts (a worker compiles them into its own cache, or finds them there);
    in this process, the loaded rollouts instead (``rollouts``, by Function name)."""

    draw: _Draw
    runs: int
    seed: int
    n_steps: int
    band: Band
    x0: dict
    token: str
    functions: tuple[str, ...]
    keep_runs: bool
    rollouts: dict | None = None

    @property
    def n_chunks(self) -> int:
        return -(-self.runs // self.draw.chunk)


def _chunk_task(
    spec: _Spec, task: tuple[str, int], threads: int
) -> tuple[tuple[str, int], dict, dict | None]:
    """Run chunk ``index`` of controller ``name`` (``task``): ``(task, partial aggregate,
    per-run metrics or None)``."""
    name, index = task
    lo = index * spec.draw.chunk
    m = min(spec.runs, lo + spec.draw.chunk) - lo
    P, a, b = spec.draw.chunk_draws(spec.seed, index, m)
    S = spec.draw.distribution.n_shots
    E = _evaluate(_mapped(spec, name, m, threads), np.repeat(spec.x0[name][:, None], m, axis=1), P)
    E = E.reshape(2, m, spec.n_steps)
    ee, pt = E[0], E[1]
    finite = np.all(np.isfinite(ee), axis=1) & np.all(np.isfinite(pt), axis=1)
    if not np.all(finite):
        bad = int(np.argmax(~finite))
        raise RuntimeError(
            f"{name}: run {lo + bad} diverged (non-finite state); its shots "
            f"{P[: 3 * S, bad].round(4).tolist()}, mass scales {a[bad].round(4).tolist()}, "
            f"inertia scales {b[bad].round(4).tolist()}"
        )
    t_grid = spec.draw.dt * np.arange(1, spec.n_steps + 1)
    metrics = shot_metrics(t_grid, ee, pt, P[0:S].T, spec.band)
    metrics["ee_max_mm"], metrics["pointing_max_mrad"] = ee.max(axis=1), pt.max(axis=1)
    part = {k: StreamingStats.partial(metrics[k]) for k in METRICS}
    part["censored"] = (int(np.count_nonzero(metrics["censored"])), metrics["censored"].size)
    return task, part, (metrics if spec.keep_runs else None)
