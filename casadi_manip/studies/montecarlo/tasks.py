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
        """``(P (n_params, m), a (m, nb), b (m, nb))``: the first ``m`` draws of chunk ``index``."""
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))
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
            P[3 * S :, r] = _plant_parameters(self.bodies, a[r], b[r])
        return P, a, b


def _plant_parameters(bodies, a, b) -> np.ndarray:
    return np.concatenate(
        [
            body_parameters(ai * mass, com, (ai * bi) * inertia)
            for ai, bi, (mass, com, inertia) in zip(a, b, bodies, strict=False)
        ]
    )


# ----------------------------------------------------------------- the tasks
@dataclasses.dataclass(frozen=True)
class _Spec:
    """What a task needs, shipped once to each worker: the draw, the initial states, the
    serialized rollouts (a worker compiles them into its own cache, or finds them there)."""

    draw: _Draw
    runs: int
    seed: int
    n_steps: int
    band: Band
    x0: dict
    token: str
    functions: tuple[str, ...]
    keep_runs: bool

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
