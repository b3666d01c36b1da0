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

Scale-out and memory.  The runs are cut into chunks of :attr:`MonteCarlo.chunk` draws
(fixed by the study, never by the machine).  Chunk ``i`` draws its parameters from its
own stream, ``np.random.SeedSequence(seed, spawn_key=(i,))`` (the ``i``-th child of
``SeedSequence(seed).spawn(...)``), so a draw depends on the seed, the chunk size and
its index only: not on the number of workers nor on the order the chunks run in.  One
task is one ``(controller, chunk)`` pair; an :class:`Executor` runs the tasks, here
(:class:`InProcess`, the default: Dask is not imported) or on a Dask cluster
(:class:`DaskExecutor`, :func:`open_executor`), and hands the results back in task
order.  A task returns the streaming aggregates of its chunk (:class:`StreamingStats`),
not its runs, and the client merges them chunk by chunk: memory does not grow with the
number of runs.  Means are exact (an exact integer sum of the float64 values, rounded
once); percentiles come from a fixed histogram of log-spaced bins, within
:data:`PERCENTILE_RELATIVE_ERROR` of the value (plus :data:`PERCENTILE_ABSOLUTE_ERROR`
below :data:`HIST_LOW`); every percentile in ``summary.json`` carries its own bound.
Both aggregates are sums of integers, so the summary is the same bit for bit whatever
runs the tasks.
"""

from __future__ import annotations

import collections
import concurrent.futures
import contextlib
import dataclasses
import hashlib
import itertools
import logging
import math
import os
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from typing import Protocol

import casadi as ca
import numpy as np

from .. import _budget
from .._checks import RunError, as_int, as_positive, as_vector
from .._progress import bar_for, is_enabled, note
from ..codegen import compile_functions
from ..codegen.generate import rollout_memory
from ..control import make_controller
from ..model.dynamics import interleave
from ..model.paper import MobileManipulator, is_paper_robot
from ..model.robot import Robot
from ..model.tree import N_BODY_PARAMETERS, body_parameters
from ..simulate.closed_loop import closed_loop_rhs, read_inside, rk4_step
from .firing import Band, RecoilDistribution, barrel, barrel_function, recoil_wrench, shot_metrics

__all__ = [
    "AIM_Q",
    "HIST_HIGH",
    "HIST_LOW",
    "HIST_RATIO",
    "MC_CONTROLLERS",
    "METRICS",
    "PERCENTILE_ABSOLUTE_ERROR",
    "PERCENTILE_RELATIVE_ERROR",
    "ClusterError",
    "ControllerStats",
    "DaskExecutor",
    "Executor",
    "InProcess",
    "MonteCarlo",
    "StreamingStats",
    "check_scheduler",
    "default_aim",
    "open_executor",
    "run_study",
    "summarize",
]

#: The aim held on the paper's robot: barrel 10.3 degrees up, 0.3 rad to the left.
AIM_Q = np.array([0.2, 0.3, 0.8, 0.95])
MC_CONTROLLERS = ("impedance", "adaptive", "adaptive_dinv", "slotine_li", "momentum_observer")
_ESTIMATORS = ("adaptive", "adaptive_dinv", "slotine_li")  # laws whose state is F_hat, starting at F_hat0


def default_aim(robot) -> np.ndarray:
    """The aim the study holds by default: :data:`AIM_Q` on the paper's robot, else
    ``robot.q_home`` (the middle of the joint limits).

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
            raise ValueError(f"the Monte Carlo draws the plant's rigid-body inertial parameters, and model "
                             f"{robot.model!r} (the printed energies) has none: use model='consistent' or a Robot")
        return robot.robot.bodies
    raise ValueError(f"robot must be a casadi_manip Robot or MobileManipulator('consistent'), got "
                     f"{type(robot).__name__}")


def _robot_label(robot) -> str:
    if is_paper_robot(robot):
        return f"the paper's robot (model {robot.model!r})"
    if isinstance(robot, MobileManipulator):
        return f"rail-guided robot {robot.description.name!r} (model {robot.model!r})"
    return f"robot {robot.name!r} ({robot.n_dof} joints, tool {robot.tool.name!r})"


# ------------------------------------------------------------ streaming statistics
#: The per-run metrics streamed for each controller: the errors at the shots, the settling
#: times after them, and the worst errors of each run.
METRICS = ("ee_mm", "pointing_mrad", "settling_s", "ee_max_mm", "pointing_max_mrad")

#: The percentile histogram: a bin for exact zeros, ``(0, HIST_LOW)``, then log-spaced bins
#: of ratio ``HIST_RATIO`` up to at least ``HIST_HIGH``, then ``[HIST_HIGH, inf)``, in the
#: metric's unit (mm, mrad, s).
HIST_LOW, HIST_HIGH, HIST_RATIO = 1e-6, 1e6, 1.001
_N_LOG = math.ceil(math.log(HIST_HIGH / HIST_LOW) / math.log(HIST_RATIO))
_EDGES = np.concatenate([[0.0], HIST_LOW * HIST_RATIO ** np.arange(_N_LOG + 1)])  # bin k + 1 = [_EDGES[k], _EDGES[k+1])
#: ``|p_hat - p| <= PERCENTILE_RELATIVE_ERROR |p|`` for a percentile ``p`` (of the values,
#: as ``np.percentile`` computes it) in ``[HIST_LOW, HIST_HIGH]``: half the widest relative bin.
PERCENTILE_RELATIVE_ERROR = float(np.max(np.diff(_EDGES[1:]) / _EDGES[1:-1])) / 2
#: ... and ``|p_hat - p| <= PERCENTILE_ABSOLUTE_ERROR`` below ``HIST_LOW``.
PERCENTILE_ABSOLUTE_ERROR = HIST_LOW / 2
_SUM_SHIFT = 1126  # a float64 is m 2**(e - 53) with |m| < 2**53 and e - 53 >= -1126


def _exact_sum(x: np.ndarray) -> int:
    """``sum(x) * 2**_SUM_SHIFT`` as an exact integer (no rounding at all)."""
    f, e = np.frexp(x)
    m = (f * 2.0**53).astype(np.int64)  # exact: x = m 2**(e - 53)
    hi, lo = m >> 26, m & ((1 << 26) - 1)  # m = hi 2**26 + lo: the int64 sums below cannot overflow
    total = 0
    for u in np.unique(e):
        sel = e == u
        total += ((int(hi[sel].sum()) << 26) + int(lo[sel].sum())) << (int(u) - 53 + _SUM_SHIFT)
    return total


class StreamingStats:
    """Streaming statistics of one non-negative metric in bounded memory: the count, the
    exact sum (so an exact mean), the minimum, the maximum and a fixed histogram
    (``_EDGES.size + 1`` int64 counts, whatever the number of values).

    :meth:`partial` turns a chunk of values into a small sparse partial; :meth:`merge`
    adds one in.  Every field is an integer sum, a minimum or a maximum, so the result is
    the same bit for bit whatever the chunks and the order they are merged in.
    """

    __slots__ = ("counts", "maximum", "minimum", "n", "total")

    def __init__(self) -> None:
        self.counts = np.zeros(_EDGES.size + 1, dtype=np.int64)
        self.n, self.total, self.minimum, self.maximum = 0, 0, math.inf, -math.inf

    @staticmethod
    def partial(values) -> tuple:
        """``(bins, counts, n, exact sum, min, max)`` of a chunk of finite values >= 0.

        Parameters
        ----------
        values : array_like
            Finite values >= 0.
        """
        x = np.asarray(values, dtype=float).ravel()
        if x.size == 0:
            return np.zeros(0, np.int64), np.zeros(0, np.int64), 0, 0, math.inf, -math.inf
        if not np.all(np.isfinite(x)) or x.min() < 0:
            raise ValueError("streamed metrics must be finite and non-negative")
        bins, counts = np.unique(np.where(x > 0, np.searchsorted(_EDGES, x, side="right"), 0), return_counts=True)
        return bins.astype(np.int64), counts.astype(np.int64), x.size, _exact_sum(x), float(x.min()), float(x.max())

    def merge(self, part: tuple) -> None:
        """Add the partial statistics of a chunk (:meth:`partial`).

        Parameters
        ----------
        part : tuple
            The output of :meth:`partial`.
        """
        bins, counts, n, total, lo, hi = part
        self.counts[bins] += counts
        self.n += n
        self.total += total
        self.minimum, self.maximum = min(self.minimum, lo), max(self.maximum, hi)

    def add(self, values) -> None:
        """Add finite values >= 0 to the statistics.

        Parameters
        ----------
        values : array_like
            The values of one chunk.
        """
        self.merge(self.partial(values))

    @property
    def nbytes(self) -> int:
        """Bytes held: the histogram, and the exact sum (at most 2213 bits)."""
        return self.counts.nbytes + 8 * (self.total.bit_length() // 64 + 1) + 24

    def mean(self) -> float:
        """The mean, correctly rounded (int / int is)."""
        if self.n == 0:
            raise ValueError("no values streamed")
        return self.total / (self.n << _SUM_SHIFT)

    def _order_statistic(self, cum: np.ndarray, r: int) -> tuple[float, float]:
        """Estimate and error bound of the ``r``-th smallest value (0-based): the middle of
        its bin, cut to ``[minimum, maximum]`` (the smallest and largest: exact)."""
        if r in (0, self.n - 1):
            return (self.minimum, 0.0) if r == 0 else (self.maximum, 0.0)
        j = int(np.searchsorted(cum, r, side="right"))
        if j == 0:
            return 0.0, 0.0
        a = max(float(_EDGES[j - 1]), self.minimum)
        b = min(float(_EDGES[j]) if j < _EDGES.size else math.inf, self.maximum)
        return (a + b) / 2, (b - a) / 2

    def percentile(self, q: float) -> tuple[float, float]:
        """``(estimate, bound)`` of ``np.percentile(values, q)`` (linear interpolation
        between order statistics): ``|estimate - np.percentile(values, q)| <= bound``, and
        ``bound <= PERCENTILE_RELATIVE_ERROR * |value| + PERCENTILE_ABSOLUTE_ERROR``
        (up to rounding) while the value is below :data:`HIST_HIGH`.

        Parameters
        ----------
        q : float
            The percentile, in [0, 100].
        """
        if self.n == 0:
            raise ValueError("no values streamed")
        h = (self.n - 1) * (q / 100)
        k = math.floor(h)
        frac = h - k
        cum = np.cumsum(self.counts)
        est, bound = self._order_statistic(cum, k)
        if frac > 0:
            est2, bound2 = self._order_statistic(cum, k + 1)
            est, bound = est + frac * (est2 - est), (1 - frac) * bound + frac * bound2
        return est, bound + 4 * np.finfo(float).eps * abs(est)

    def coarse(self, edges: np.ndarray) -> np.ndarray:
        """The counts re-binned onto ``edges`` (for a figure): each histogram bin goes
        whole to the display bin of its middle (cut to ``[minimum, maximum]``).

        Parameters
        ----------
        edges : ndarray
            The display bins' edges.
        """
        nz = np.nonzero(self.counts)[0]
        lower, upper = np.concatenate([[0.0], _EDGES])[nz], np.concatenate([[0.0], _EDGES[1:], [math.inf]])[nz]
        mid = (np.maximum(lower, self.minimum) + np.minimum(upper, self.maximum)) / 2
        idx = np.clip(np.searchsorted(edges, mid, side="right") - 1, 0, len(edges) - 2)
        return np.bincount(idx, weights=self.counts[nz], minlength=len(edges) - 1)


class ControllerStats:
    """The streamed aggregate of one controller: a :class:`StreamingStats` per metric of
    :data:`METRICS` and the count of censored settlings."""

    def __init__(self) -> None:
        self.metrics = {k: StreamingStats() for k in METRICS}
        self.censored = 0
        self.shots = 0

    def merge(self, part: dict) -> None:
        """Add the aggregates of one chunk (``part``: metric -> partial of :meth:`StreamingStats.partial`).

        Parameters
        ----------
        part : dict
            The chunk's partial aggregates, by metric.
        """
        for k in METRICS:
            self.metrics[k].merge(part[k])
        self.censored += part["censored"][0]
        self.shots += part["censored"][1]

    @property
    def nbytes(self) -> int:
        return sum(m.nbytes for m in self.metrics.values()) + 16


# ------------------------------------------------------------------ the draw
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
            P[S:2 * S, r] = [s.force for s in shots]
            P[2 * S:3 * S, r] = [s.duration for s in shots]
            factors = rng.uniform(1 - u, 1 + u, 2 * nb)
            a[r], b[r] = factors[:nb], factors[nb:]
            P[3 * S:, r] = _plant_parameters(self.bodies, a[r], b[r])
        return P, a, b


def _plant_parameters(bodies, a, b) -> np.ndarray:
    return np.concatenate([body_parameters(ai * mass, com, (ai * bi) * inertia)
                           for ai, bi, (mass, com, inertia) in zip(a, b, bodies)])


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


_LOADED: collections.OrderedDict[str, dict[str, ca.Function]] = collections.OrderedDict()
_MAPPED: dict[tuple, ca.Function] = {}
_LOCK = threading.Lock()
_KEEP_LOADED = 4  # libraries kept loaded per process


def _register(token: str, rollouts: dict[str, ca.Function]) -> None:
    with _LOCK:
        _LOADED[token] = rollouts
        _LOADED.move_to_end(token)
        while len(_LOADED) > _KEEP_LOADED:
            old, _ = _LOADED.popitem(last=False)
            for key in [k for k in _MAPPED if k[0] == old]:
                del _MAPPED[key]


def _mapped(spec: _Spec, name: str, m: int, threads: int) -> ca.Function:
    """The rollout of ``name`` mapped over ``m`` runs: loaded once per process, from the
    library compiled here (in-process) or compiled from ``spec.functions`` by
    :func:`~casadi_manip.codegen.compile_functions`, whose disk cache it usually hits."""
    key = (spec.token, name, m, threads)
    if key not in _MAPPED:
        with _LOCK:
            rollouts = _LOADED.get(spec.token)
        if rollouts is None:
            fns = [ca.Function.deserialize(text) for text in spec.functions]
            rollouts = compile_functions(fns, "montecarlo")
            _register(spec.token, rollouts)
        f = rollouts[f"mc_{name}"]
        _MAPPED[key] = f.map(m, "thread", threads) if threads > 1 else f.map(m, "serial")
    return _MAPPED[key]


def _evaluate(f: ca.Function, *args: np.ndarray) -> np.ndarray:
    """``f(*args)`` of a one-output Function as a numpy array of its shape, through a
    function buffer: the arrays are read and written in place, with no conversion to and
    from ``DM`` (0.1 ms of the 0.7 ms a run takes)."""
    buf, run = f.buffer()
    inputs = [np.ascontiguousarray(np.asarray(a, dtype=float).ravel(order="F")) for a in args]
    for i, x in enumerate(inputs):  # kept alive in ``inputs`` until run() has read them
        buf.set_arg(i, memoryview(x))
    out = np.empty(f.nnz_out(0))
    buf.set_res(0, memoryview(out))
    run()
    return out.reshape(f.size_out(0), order="F")


def _chunk_task(spec: _Spec, task: tuple[str, int], threads: int) -> tuple[tuple[str, int], dict, dict | None]:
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
        raise RuntimeError(f"{name}: run {lo + bad} diverged (non-finite state); its shots "
                           f"{P[:3 * S, bad].round(4).tolist()}, mass scales {a[bad].round(4).tolist()}, "
                           f"inertia scales {b[bad].round(4).tolist()}")
    t_grid = spec.draw.dt * np.arange(1, spec.n_steps + 1)
    metrics = shot_metrics(t_grid, ee, pt, P[0:S].T, spec.band)
    metrics["ee_max_mm"], metrics["pointing_max_mrad"] = ee.max(axis=1), pt.max(axis=1)
    part = {k: StreamingStats.partial(metrics[k]) for k in METRICS}
    part["censored"] = (int(np.count_nonzero(metrics["censored"])), metrics["censored"].size)
    return task, part, (metrics if spec.keep_runs else None)


# ---------------------------------------------------------------- executors
class Executor(Protocol):
    """Runs ``fn(shared, item, threads)`` for every item and yields the results in the
    order of ``items``; ``shared`` is shipped once, ``threads`` is the number of threads
    one task may use (``Function.map(..., "thread")``)."""

    def map(self, fn: Callable, shared, items: Iterable) -> Iterator:
        """Run ``fn`` on every item and yield the results in the order of ``items``.

        Parameters
        ----------
        fn : callable
            ``fn(shared, item, threads) -> result``, a module-level function (it may be sent to workers).
        shared : object
            What every task needs, sent once.
        items : iterable
            One task per item.
        """
        ...


class InProcess:
    """The tasks one after the other in this process, each over ``threads`` threads
    (default: the CPU count).  The default executor: Dask is not imported."""

    def __init__(self, threads: int | None = None) -> None:
        self.threads = as_int(threads, "threads") if threads is not None else (os.cpu_count() or 1)

    def map(self, fn: Callable, shared, items: Iterable) -> Iterator:
        """Run ``fn(shared, item, threads)`` for every item in this process; yield the results in order.

        Parameters
        ----------
        fn : callable
            ``fn(shared, item, threads) -> result``, a module-level function (it may be sent to workers).
        shared : object
            What every task needs, sent once.
        items : iterable
            One task per item.
        """
        for item in items:
            yield fn(shared, item, self.threads)


class DaskExecutor:
    """The tasks on a Dask ``distributed.Client``: ``shared`` is scattered to every worker
    once, at most ``window`` tasks are in flight (default twice the cluster's threads),
    and the results come back in task order.  Each task runs its chunk on one thread.  A
    worker with several threads runs several tasks at once (the CasADi call releases the
    GIL; the draw and the metrics, a few per cent of a task, do not): one single-threaded
    worker process per core is what ``open_executor("local")`` starts."""

    threads = 1

    def __init__(self, client, window: int | None = None) -> None:
        self.client = client
        if window is None:
            window = 2 * max(1, sum(client.nthreads().values()))
        self.window = as_int(window, "window")

    def map(self, fn: Callable, shared, items: Iterable) -> Iterator:
        """Run ``fn(shared, item, 1)`` for every item on the cluster, at most ``window`` tasks in flight; yield the results in the order of ``items``.

        Parameters
        ----------
        fn : callable
            ``fn(shared, item, threads) -> result``, a module-level function (it may be sent to workers).
        shared : object
            What every task needs, sent once.
        items : iterable
            One task per item.
        """
        with _cluster_errors(self.client):
            handle = self.client.scatter(shared, broadcast=True, hash=False)
        items = iter(items)
        pending: collections.deque = collections.deque()
        try:
            with _cluster_errors(self.client):
                pending.extend(self.client.submit(fn, handle, item, self.threads, pure=False)
                               for item in itertools.islice(items, self.window))
            while pending:
                future = pending.popleft()
                with _cluster_errors(self.client):
                    result = future.result()
                    future.release()
                    for item in itertools.islice(items, 1):
                        pending.append(self.client.submit(fn, handle, item, self.threads, pure=False))
                yield result
        finally:
            with contextlib.suppress(Exception):  # a lost cluster has nothing left to cancel
                for future in pending:
                    future.cancel()
                handle.release()


class ClusterError(RunError):
    """The Dask cluster was lost in the middle of a run: the scheduler stopped answering, the
    connection to it closed, or the workers died (``KilledWorker``).  A
    :class:`~casadi_manip._checks.RunError`: the command line reports it in one line and
    exits with status 1; nothing is written."""


def _lost_cluster(exc: BaseException) -> bool:
    """Whether ``exc``, raised while waiting for a task, means the cluster is gone (not that
    the task itself failed, which is a bug to show with its traceback)."""
    return (isinstance(exc, (concurrent.futures.CancelledError, OSError, TimeoutError))
            or type(exc).__name__ == "KilledWorker")


@contextlib.contextmanager
def _cluster_errors(client) -> Iterator[None]:
    """Turn the errors of a lost cluster into one :class:`ClusterError` naming the scheduler."""
    try:
        yield
    except Exception as exc:
        if not _lost_cluster(exc):
            raise
        address = getattr(getattr(client, "scheduler", None), "address", None) or "the Dask scheduler"
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise ClusterError(f"lost the Dask cluster at {address} in the middle of the run ({type(exc).__name__}: "
                           f"{reason}); no result was written: restart the scheduler and its workers, then run "
                           "the command again (the same seed gives the same summary)") from None


#: Memory of one local Dask worker process with the rollouts loaded (Python, NumPy,
#: CasADi, distributed): an estimate, for the up-front check of ``workers``.
_WORKER_BYTES = 200e6


def _distributed():
    try:
        import distributed
    except ImportError:
        raise ValueError("a Dask scheduler needs Dask: install the 'dask' extra, "
                         "pip install 'casadi-manip[dask]'") from None
    return distributed


def check_scheduler(scheduler: str | None, workers: int | None = None) -> None:
    """Check the ``scheduler`` (``None``: in-process; ``"local"``: a ``LocalCluster`` of
    ``workers`` processes; else the address of a Dask scheduler) and that Dask is
    installed when one is named; ``ValueError`` otherwise.

    Parameters
    ----------
    scheduler : str, optional
        ``"local"`` or a Dask scheduler's address; None for in-process.
    workers : int, optional
        Worker processes of ``"local"``.
    """
    if scheduler is None:
        if workers is not None:
            raise ValueError("workers (--workers) needs the local Dask cluster: scheduler='local' (--scheduler local)")
        return
    if not isinstance(scheduler, str) or not scheduler.strip():
        raise ValueError(f"scheduler (--scheduler) must be 'local' or the address of a Dask scheduler, "
                         f"got {scheduler!r}")
    if workers is not None:
        if scheduler != "local":
            raise ValueError("workers (--workers) sets the size of the local cluster (--scheduler local); a "
                             f"remote cluster at {scheduler!r} has the workers it was started with")
        workers = as_int(workers, "workers (--workers)")
        _budget.check_memory(workers * _WORKER_BYTES, f"workers={workers} (--workers)",
                             f"each local Dask worker process takes about {_budget.format_bytes(_WORKER_BYTES)}")
    _distributed()


@contextlib.contextmanager
def open_executor(scheduler: str | None = None, workers: int | None = None,
                  threads: int | None = None) -> Iterator[Executor]:
    """The executor of ``scheduler`` (see :func:`check_scheduler`), closed at the end:
    :class:`InProcess` (over ``threads``), or a :class:`DaskExecutor` on a new
    ``LocalCluster(n_workers=workers or the CPU count, threads_per_worker=1,
    processes=True)`` or on ``distributed.Client(scheduler)``.

    Parameters
    ----------
    scheduler : str, optional
        See :func:`check_scheduler`.
    workers : int, optional
        Worker processes of ``"local"``.
    threads : int, optional
        Threads of the in-process executor.
    """
    check_scheduler(scheduler, workers)
    if scheduler is None:
        yield InProcess(threads)
        return
    distributed = _distributed()
    if scheduler == "local":
        n = workers if workers is not None else (os.cpu_count() or 1)
        # No dashboard; the scheduler's HTTP server (health, metrics) on a free local port, not 8787.
        with distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                                      scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                                      silence_logs=logging.ERROR) as cluster, distributed.Client(cluster) as client:
            yield DaskExecutor(client)
        return
    try:
        client = distributed.Client(scheduler)  # times out after distributed.comm.timeouts.connect
    except (OSError, TimeoutError, ValueError) as exc:
        raise ValueError(f"cannot connect to the Dask scheduler at {scheduler!r}: {exc}") from None
    with _quiet_reconnects(), client:
        yield DaskExecutor(client)


@contextlib.contextmanager
def _quiet_reconnects() -> Iterator[None]:
    """Silence the tracebacks that ``distributed`` logs while its client tries to reconnect
    to a scheduler that is gone: the run reports a lost cluster itself, in one line
    (:class:`ClusterError`)."""
    loggers = [logging.getLogger(name) for name in ("distributed.client", "distributed.utils")]
    levels = [logger.level for logger in loggers]
    for logger in loggers:
        logger.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for logger, level in zip(loggers, levels):
            logger.setLevel(level)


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
    chunk : int
        Draws per chunk (default 200): chunk ``i`` draws from
        ``SeedSequence(seed, spawn_key=(i,))`` and is one task per controller.  The
        chunk size is part of the study: another one gives other draws.

    Notes
    -----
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
    chunk: int = 200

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
        steps = self.t_final / self.dt
        _budget.check_memory(rollout_memory(steps, len(self.controllers)),
                             f"dt={self.dt:g} with t_final={self.t_final:g} ({steps:.3g} steps)",
                             "each controller's rollout is built over every step; use a larger dt")
        self.n_steps = round(steps)
        if self.n_steps < 1 or abs(self.n_steps * self.dt - self.t_final) > 1e-9:
            raise ValueError("t_final must be a positive multiple of dt")
        d = self.distribution
        last = d.first_shot[1] + (d.n_shots - 1) * d.interval[1]
        if not last < self.t_final:
            raise ValueError(f"the last shot of a burst may come at {last:g} s: t_final ({self.t_final:g} s) must "
                             "be later, for every shot to fall inside the run")
        self.chunk = as_int(self.chunk, "chunk")
        self._draw = _Draw(d, self.dt, self.uncertainty,
                           tuple((b.mass, np.array(b.com, dtype=float), np.array(b.inertia, dtype=float))
                                 for b in self.bodies), self.chunk)
        self._rollouts: dict[str, ca.Function] | None = None
        self._library: tuple[str, tuple[str, ...]] | None = None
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
        """``X0`` of controller ``name``: at rest at the aim, the controller state at its ``z0``.

        Parameters
        ----------
        name : str
            A controller of the study.
        """
        return np.concatenate([interleave(self.q_aim, np.zeros(self.robot.n_dof)), self._controller(name)[0].z0])

    def rollout(self, name: str) -> ca.Function:
        """``mc_<name>(X0, P) -> E``: ``E`` (2 x n_steps) the tool error [mm] and the
        pointing error [mrad] after each step; ``P`` the shots' times, forces and
        durations, then the plant's inertial parameters ``p_plant``.

        The step is :func:`~casadi_manip.simulate.closed_loop.closed_loop_rhs` under RK4,
        with the controller's nominal ``p0`` as its ``p_controller``.

        Parameters
        ----------
        name : str
            A controller of the study.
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
        """The compiled rollouts (generated, compiled and cached on disk on first use).

        The serialized rollouts are kept for the workers of a cluster: each compiles them
        with :func:`~casadi_manip.codegen.compile_functions` into its own cache, and a
        worker on this machine (same cache folder) finds the library already there."""
        if self._rollouts is None:
            fns = [self.rollout(c) for c in self.controllers]
            lib = compile_functions(fns, "montecarlo")
            texts = tuple(f.serialize() for f in fns)
            token = hashlib.sha256("\0".join(texts).encode()).hexdigest()
            self._rollouts = {c: lib[f"mc_{c}"] for c in self.controllers}
            self._library = token, texts
            _register(token, lib)
        return self._rollouts

    # ------------------------------------------------------------------- drawing
    def plant_parameters(self, mass_scale, inertia_scale) -> np.ndarray:
        """The plant's ``p`` with body ``i`` scaled by ``a_i = mass_scale[i]`` (the whole
        body: mass and inertia) and its rotational inertia about the centre of mass
        further by ``b_i = inertia_scale[i]``: ``m' = a m``, ``c' = c``, ``I_c' = a b I_c``.
        Both factors must be positive; with all ones it is the nominal ``p``.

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
        return _plant_parameters(self._draw.bodies, a, b)

    def draw_chunk(self, index: int, seed: int, runs: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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
        return self._draw.chunk_draws(_seed(seed), index, runs)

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
        seed = _seed(seed)
        parts = [self._draw.chunk_draws(seed, i, min(self.chunk, runs - i * self.chunk))
                 for i in range(-(-runs // self.chunk))]
        return tuple(np.concatenate(x, axis=axis) for x, axis in zip(zip(*parts), (1, 0, 0)))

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
        return P, P[0:self.distribution.n_shots].T.copy()

    # ------------------------------------------------------------------- running
    def memory_needed(self, runs: int, *, keep_runs: bool = False) -> int:
        """Bytes of bookkeeping :meth:`run` needs for ``runs`` draws on the client: the
        streamed aggregates and the arrays of one chunk in flight (independent of
        ``runs``), plus, with ``keep_runs``, every run's draw and metrics.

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
        hint = ("keep_runs keeps every run: without it the summary streams, in memory that does not grow with the "
                "runs" if keep_runs else "use smaller chunks")
        _budget.check_memory(need, f"runs={runs} (--runs) in chunks of {self.chunk}", hint)
        return need

    def spec(self, runs: int, seed: int, *, keep_runs: bool = False) -> _Spec:
        """What a task needs (compiles the rollouts on first use).

        Parameters
        ----------
        runs : int
            Number of draws.
        seed : int
            Random seed: same seed, same draws.
        keep_runs : bool
            Every run kept as well.
        """
        self.compiled()
        token, texts = self._library
        return _Spec(self._draw, as_int(runs, "runs"), _seed(seed), self.n_steps, self.band,
                     {c: self.initial_state(c) for c in self.controllers}, token, texts, bool(keep_runs))

    def run(self, runs: int, seed: int = 0, *, executor: Executor | None = None, threads: int | None = None,
            progress=False, keep_runs: bool = False) -> dict:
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
        seed = _seed(seed)
        is_enabled(progress)
        if executor is not None and threads is not None:
            raise ValueError("give executor or threads, not both (threads sets the in-process executor)")
        self.check_memory(runs, keep_runs=keep_runs)
        executor = InProcess(threads) if executor is None else executor
        spec = self.spec(runs, seed, keep_runs=keep_runs)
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
        out = {"aggregates": aggregates, "robot": _robot_label(self.robot), "q_aim": self.q_aim.tolist(),
               "runs": runs, "seed": seed, "chunk": self.chunk, "seconds": time.perf_counter() - start}
        if keep_runs:
            P, a, b = self.draw_scales(runs, seed)
            out.update(P=P, shot_times=P[0:self.distribution.n_shots].T.copy(), mass_scale=a, inertia_scale=b)
            out["controllers"] = {name: {k: np.concatenate([c[k] for c in chunks]) for k in chunks[0]}
                                  for name, chunks in kept.items()}
        return out


def _real(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    return float(value)


def _seed(seed) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed)


#: summary key -> streamed metric, for the p95 entries.
_P95_KEYS = {"ee_error_mm_p95": "ee_mm", "pointing_error_mrad_p95": "pointing_mrad",
             "settling_time_s_p95": "settling_s", "ee_max_mm_p95": "ee_max_mm",
             "pointing_max_mrad_p95": "pointing_max_mrad"}


def summarize(raw: dict, runs: int, seed: int) -> dict:
    """The ``summary.json`` schema of the Monte Carlo (errors taken at the shot instants),
    from the streamed aggregates of :meth:`MonteCarlo.run`.

    Means are exact (correctly rounded); each p95 comes from the histogram and its bound
    is in ``summary["percentiles"]["bounds"][controller][key]``: ``|p95 - np.percentile(
    values, 95)| <= bound``.  Everything but ``simulation_seconds`` is a function of the
    study, ``runs`` and ``seed`` alone.

    Parameters
    ----------
    raw : dict
        The output of :meth:`MonteCarlo.run`.
    runs : int
        Number of draws.
    seed : int
        Random seed.
    """
    ctrls, bounds = {}, {}
    for name, agg in raw["aggregates"].items():
        m = agg.metrics
        stats = {"ee_error_mm_mean": m["ee_mm"].mean(), "pointing_error_mrad_mean": m["pointing_mrad"].mean()}
        b = {}
        for key, metric in _P95_KEYS.items():
            stats[key], b[key] = (float(v) for v in m[metric].percentile(95))
        stats["settling_censored_fraction"] = agg.censored / agg.shots
        order = ("ee_error_mm_mean", "ee_error_mm_p95", "pointing_error_mrad_mean", "pointing_error_mrad_p95",
                 "settling_time_s_p95", "settling_censored_fraction", "ee_max_mm_p95", "pointing_max_mrad_p95")
        ctrls[name], bounds[name] = {k: stats[k] for k in order}, b
    out = {"runs": runs, "seed": seed}
    for key in ("robot", "q_aim", "chunk"):
        if key in raw:
            out[key] = raw[key]
    if "chunk" in raw:
        out["draw"] = (f"chunk i (runs {raw['chunk']} i to {raw['chunk']} (i + 1) - 1) from numpy "
                       "SeedSequence(seed, spawn_key=(i,)), the i-th child of SeedSequence(seed).spawn(...)")
    percentiles = {
        "method": (f"fixed histogram: [0, {HIST_LOW:g}), then log-spaced bins of ratio {HIST_RATIO:g} up to "
                   f"{HIST_HIGH:g}, then [{HIST_HIGH:g}, max); each order statistic at the middle of its bin cut "
                   "to [min, max], interpolated as np.percentile (linear)"),
        "relative_error": PERCENTILE_RELATIVE_ERROR, "absolute_error": PERCENTILE_ABSOLUTE_ERROR,
        "bound": ("|p_hat - np.percentile(values, q)| <= relative_error |value| + absolute_error (values below "
                  f"{HIST_HIGH:g}); bounds: the bound of each p95 here"),
        "bounds": bounds}
    return {**out, "controllers": ctrls, "percentiles": percentiles, "simulation_seconds": raw["seconds"]}


def _figure():
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, 4.5))
    return fig, fig.add_subplot(1, 1, 1)


def _save(fig, ax, path, title) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from ..report.figures import DPI

    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=DPI, format="png")
    fig.clear()


def _histograms(path, stats: dict[str, StreamingStats], xlabel: str, title: str) -> None:
    """Overlaid histograms (40 bins over the range of all values) from the streamed ones."""
    lo = min(s.minimum for s in stats.values())
    hi = max(s.maximum for s in stats.values())
    edges = np.linspace(lo, hi if hi > lo else lo + 1.0, 41)
    fig, ax = _figure()
    for name, s in stats.items():
        ax.stairs(s.coarse(edges), edges, linewidth=1.5, label=name)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("count")
    ax.legend()
    _save(fig, ax, path, title)


def _boxes(path, stats: dict[str, StreamingStats], ylabel: str, title: str) -> None:
    """Box plots (whiskers 5-95 %, quartiles, median) from the streamed percentiles."""
    boxes = []
    for name, s in stats.items():
        q = [s.percentile(v)[0] for v in (5, 25, 50, 75, 95)]
        boxes.append({"label": name, "whislo": q[0], "q1": q[1], "med": q[2], "q3": q[3], "whishi": q[4]})
    fig, ax = _figure()
    ax.bxp(boxes, showfliers=False)
    ax.set_xticks(range(1, len(boxes) + 1), list(stats), rotation=15)
    ax.set_ylabel(ylabel)
    _save(fig, ax, path, title)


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
        (f"The runs were drawn and simulated in chunks of {mc.chunk}, and the statistics streamed chunk by chunk: "
        "the means are exact, and each p95 comes from a fixed histogram of log-spaced bins, within "
        f"{100 * summary['percentiles']['relative_error']:.2g} % of the value (plus "
        f"{summary['percentiles']['absolute_error']:.2g} below {HIST_LOW:g}); summary.json gives the bound of "
        "each."), "",
        ("| controller | ee error mean [mm] | ee error p95 [mm] | pointing mean [mrad] | pointing p95 [mrad] | "
        "settling p95 [s] | censored | ee max p95 [mm] | pointing max p95 [mrad] |"),
        "|---|---|---|---|---|---|---|---|---|", *rows, "",
        (f"Lowest pointing error at the shots (p95): **{best_point}**. Lowest tool error at the shots (p95): "
        f"**{best_ee}**."), ""])


def run_study(out, runs: int, seed: int, *, progress=False,
              scheduler: str | None = None, workers: int | None = None, executor: Executor | None = None,
              **options) -> dict:
    """Run the Monte Carlo and write ``summary.json``, histograms, box plots and ``report.md``.

    ``options`` are those of :class:`MonteCarlo` (``robot=``, ``uncertainty=``,
    ``initial_guess=``, ...).  ``scheduler`` and ``workers`` choose where the runs go
    (:func:`open_executor`: in-process by default, ``"local"`` for a ``LocalCluster``, or
    a Dask scheduler's address); ``executor`` passes one already open instead.  Every
    argument, the memory and the output folder are checked, and the cluster is reached,
    before anything is compiled (``ValueError``); the folder is written all or nothing
    and, on success, replaces ``out`` as a whole (what it held before is gone:
    :func:`casadi_manip._output.output_folder`).

    Parameters
    ----------
    out : str or Path
        The output folder.
    runs : int
        Number of draws, each simulated with every controller.
    seed : int
        Random seed: same seed, same summary.
    progress : bool or tqdm
        False (default) is quiet; True prints what is being done on stderr and shows a
        progress bar over the runs there when stderr is a terminal, with the time left
        measured from the chunks done (``casadi_manip._progress``).
    scheduler : str, optional
        ``"local"`` or a Dask scheduler's address (:func:`open_executor`).
    workers : int, optional
        Worker processes of ``scheduler="local"``.
    executor : Executor, optional
        An executor already open, instead of ``scheduler``.
    **options
        The fields of :class:`MonteCarlo`.

    Returns
    -------
    dict
        The summary written to ``summary.json`` (:func:`summarize`).
    """
    import json

    from .._output import check_output_folder, output_folder

    check_output_folder(out, "out")
    runs = as_int(runs, "runs")
    seed = _seed(seed)
    is_enabled(progress)
    unknown = sorted(set(options) - {f.name for f in dataclasses.fields(MonteCarlo)})
    if unknown:
        raise ValueError(f"unknown Monte Carlo option(s) {unknown}")
    if executor is not None and (scheduler is not None or workers is not None):
        raise ValueError("give executor or scheduler/workers, not both")
    check_scheduler(scheduler, workers)
    mc = MonteCarlo(**options)
    mc.check_memory(runs)
    opened = contextlib.nullcontext(executor) if executor is not None else open_executor(scheduler, workers)
    with opened as ex, output_folder(out) as tmp:  # reach the cluster before creating the folder
        note(f"compiling {len(mc.controllers)} rollouts (cached after the first run) ...", progress)
        mc.compiled()
        raw = mc.run(runs, seed, executor=ex, progress=progress)
        summary = summarize(raw, runs, seed)
        stats = {metric: {n: agg.metrics[metric] for n, agg in raw["aggregates"].items()}
                 for metric in ("ee_mm", "pointing_mrad")}
        _histograms(tmp / "hist_ee_error.png", stats["ee_mm"], "tool position error at the shot [mm]",
                    "Tool error when each round leaves")
        _histograms(tmp / "hist_pointing_error.png", stats["pointing_mrad"], "pointing error at the shot [mrad]",
                    "Pointing error when each round leaves")
        _boxes(tmp / "box_pointing_error.png", stats["pointing_mrad"], "pointing error at the shot [mrad]",
               "Pointing error at the shots (whiskers 5-95 %)")
        _boxes(tmp / "box_ee_error.png", stats["ee_mm"], "tool position error at the shot [mm]",
               "Tool error at the shots (whiskers 5-95 %)")
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        (tmp / "report.md").write_text(_report_md(summary, mc))
    return summary
