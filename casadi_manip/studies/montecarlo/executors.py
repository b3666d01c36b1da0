"""Where the Monte Carlo's tasks run: in this process (:class:`InProcess`) or on a Dask
cluster (:class:`DaskExecutor`, :func:`open_executor`), the results handed back in task order."""

from __future__ import annotations

import collections
import concurrent.futures
import contextlib
import itertools
import logging
import os
from collections.abc import Callable, Iterable, Iterator
from typing import Protocol

from ... import _budget
from ..._checks import RunError, as_int

__all__ = ["ClusterError", "DaskExecutor", "Executor", "InProcess", "check_scheduler", "open_executor"]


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
    """The tasks in this process on ``threads`` cores (default: the CPU count).  The default
    executor: Dask is not imported.

    With one thread the tasks run one after the other in the calling thread.  With more, two
    tasks run at a time on threads of their own, each over half the cores
    (``Function.map(..., "thread")``, serial with two cores): the compiled rollouts release the
    GIL, so one task draws its chunk or reduces its metrics while the other is in C, and no core
    waits for the slower half of a chunk.  The results come back in the order of the items,
    the same whatever the threads; at most two chunks are in flight, whatever the cores.
    """

    #: Tasks run at the same time (with more than one thread).
    tasks_at_once = 2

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
        if self.threads == 1:
            for item in items:
                yield fn(shared, item, 1)
            return
        workers = self.tasks_at_once
        per_task = -(-self.threads // workers)
        items = iter(items)
        pending: collections.deque = collections.deque()
        pool = concurrent.futures.ThreadPoolExecutor(workers, thread_name_prefix="casadi_manip-montecarlo")
        try:
            pending.extend(
                pool.submit(fn, shared, item, per_task) for item in itertools.islice(items, 2 * workers)
            )
            while pending:
                result = pending.popleft().result()
                pending.extend(pool.submit(fn, shared, item, per_task) for item in itertools.islice(items, 1))
                yield result
        finally:
            for future in pending:  # an error or an interrupt: the tasks not started never start
                future.cancel()
            pool.shutdown(wait=True, cancel_futures=True)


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
        """Run ``fn(shared, item, 1)`` for every item on the cluster, at most ``window`` tasks
        in flight; yield the results in the order of ``items``.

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
                pending.extend(
                    self.client.submit(fn, handle, item, self.threads, pure=False)
                    for item in itertools.islice(items, self.window)
                )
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
    return (
        isinstance(exc, (concurrent.futures.CancelledError, OSError, TimeoutError))
        or type(exc).__name__ == "KilledWorker"
    )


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
        raise ClusterError(
            f"lost the Dask cluster at {address} in the middle of the run ({type(exc).__name__}: "
            f"{reason}); no result was written: restart the scheduler and its workers, then run "
            "the command again (the same seed gives the same summary)"
        ) from None


#: Memory of one local Dask worker process with the rollouts loaded (Python, NumPy,
#: CasADi, distributed): an estimate, for the up-front check of ``workers``.
_WORKER_BYTES = 200e6


def _distributed():
    try:
        import distributed
    except ImportError:
        raise ValueError(
            "a Dask scheduler needs Dask: install the 'dask' extra, pip install 'casadi-manip[dask]'"
        ) from None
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
            raise ValueError(
                "workers (--workers) needs the local Dask cluster: scheduler='local' (--scheduler local)"
            )
        return
    if not isinstance(scheduler, str) or not scheduler.strip():
        raise ValueError(
            f"scheduler (--scheduler) must be 'local' or the address of a Dask scheduler, got {scheduler!r}"
        )
    if workers is not None:
        if scheduler != "local":
            raise ValueError(
                "workers (--workers) sets the size of the local cluster (--scheduler local); a "
                f"remote cluster at {scheduler!r} has the workers it was started with"
            )
        workers = as_int(workers, "workers (--workers)")
        _budget.check_memory(
            workers * _WORKER_BYTES,
            f"workers={workers} (--workers)",
            f"each local Dask worker process takes about {_budget.format_bytes(_WORKER_BYTES)}",
        )
    _distributed()


@contextlib.contextmanager
def open_executor(
    scheduler: str | None = None, workers: int | None = None, threads: int | None = None
) -> Iterator[Executor]:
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
        with (
            distributed.LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                silence_logs=logging.ERROR,
            ) as cluster,
            distributed.Client(cluster) as client,
        ):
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
        for logger, level in zip(loggers, levels, strict=False):
            logger.setLevel(level)
