"""Firing-recoil Monte Carlo: many 1-s runs of each controller under random bursts and
model error, through a compiled RK4 rollout mapped over threads.

It works for any rigid-body model: a :class:`~casadi_manip.model.robot.Robot` (URDF, DH
table, ...) or the paper's :class:`~casadi_manip.paper.robot.MobileManipulator` with the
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

from .executors import ClusterError, DaskExecutor, Executor, InProcess, check_scheduler, open_executor
from .report import run_study, summarize
from .stats import (
    HIST_HIGH,
    HIST_LOW,
    HIST_RATIO,
    METRICS,
    PERCENTILE_ABSOLUTE_ERROR,
    PERCENTILE_RELATIVE_ERROR,
    ControllerStats,
    StreamingStats,
)
from .study import AIM_Q, MC_CONTROLLERS, MonteCarlo, default_aim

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
