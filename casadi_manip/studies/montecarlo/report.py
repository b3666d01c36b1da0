"""The Monte Carlo's outputs: ``summary.json`` (:func:`summarize`) and ``report.md``, and
:func:`run_study`, which runs the study and writes them with the figures (:mod:`.figures`)."""

from __future__ import annotations

import contextlib
import dataclasses
import importlib
import threading

import numpy as np

from ..._checks import as_int
from ..._progress import is_enabled, note
from .executors import Executor, check_scheduler, open_executor
from .stats import HIST_HIGH, HIST_LOW, HIST_RATIO, PERCENTILE_ABSOLUTE_ERROR, PERCENTILE_RELATIVE_ERROR
from .study import MonteCarlo, _robot_label

__all__ = ["run_study", "summarize"]


#: summary key -> streamed metric, for the p95 entries.
_P95_KEYS = {
    "ee_error_mm_p95": "ee_mm",
    "pointing_error_mrad_p95": "pointing_mrad",
    "settling_time_s_p95": "settling_s",
    "ee_max_mm_p95": "ee_max_mm",
    "pointing_max_mrad_p95": "pointing_max_mrad",
}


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
        order = (
            "ee_error_mm_mean",
            "ee_error_mm_p95",
            "pointing_error_mrad_mean",
            "pointing_error_mrad_p95",
            "settling_time_s_p95",
            "settling_censored_fraction",
            "ee_max_mm_p95",
            "pointing_max_mrad_p95",
        )
        ctrls[name], bounds[name] = {k: stats[k] for k in order}, b
    out = {"runs": runs, "seed": seed}
    for key in ("robot", "q_aim", "chunk"):
        if key in raw:
            out[key] = raw[key]
    if "chunk" in raw:
        out["draw"] = (
            f"chunk i (runs {raw['chunk']} i to {raw['chunk']} (i + 1) - 1) from numpy "
            "SeedSequence(seed, spawn_key=(i,)), the i-th child of SeedSequence(seed).spawn(...)"
        )
    percentiles = {
        "method": (
            f"fixed histogram: [0, {HIST_LOW:g}), then log-spaced bins of ratio {HIST_RATIO:g} up to "
            f"{HIST_HIGH:g}, then [{HIST_HIGH:g}, max); each order statistic at the middle of its bin cut "
            "to [min, max], interpolated as np.percentile (linear)"
        ),
        "relative_error": PERCENTILE_RELATIVE_ERROR,
        "absolute_error": PERCENTILE_ABSOLUTE_ERROR,
        "bound": (
            "|p_hat - np.percentile(values, q)| <= relative_error |value| + absolute_error (values below "
            f"{HIST_HIGH:g}); bounds: the bound of each p95 here"
        ),
        "bounds": bounds,
    }
    return {**out, "controllers": ctrls, "percentiles": percentiles, "simulation_seconds": raw["seconds"]}


def _report_md(summary: dict, mc: MonteCarlo) -> str:
    rows = []
    for name, s in summary["controllers"].items():
        rows.append(
            f"| {name} | {s['ee_error_mm_mean']:.4g} | {s['ee_error_mm_p95']:.4g} | "
            f"{s['pointing_error_mrad_mean']:.4g} | {s['pointing_error_mrad_p95']:.4g} | "
            f"{s['settling_time_s_p95']:.3g} | {100 * s['settling_censored_fraction']:.1f} % | "
            f"{s['ee_max_mm_p95']:.4g} | {s['pointing_max_mrad_p95']:.4g} |"
        )
    best_point = min(
        summary["controllers"], key=lambda n: summary["controllers"][n]["pointing_error_mrad_p95"]
    )
    best_ee = min(summary["controllers"], key=lambda n: summary["controllers"][n]["ee_error_mm_p95"])
    d = mc.distribution
    u = mc.uncertainty
    runs_total = summary["runs"] * len(summary["controllers"])
    return "\n".join(
        [
            "# Firing-recoil Monte Carlo",
            "",
            (
                f"{summary['runs']} draws (seed {summary['seed']}) on {_robot_label(mc.robot)}, each simulated for "
                f"{mc.t_final:g} s with each of {len(summary['controllers'])} controllers "
                f"({runs_total} runs, fixed-step "
                f"RK4 at {1 / mc.dt:g} Hz, {summary['simulation_seconds']:.2f} s of simulation: "
                f"{runs_total / summary['simulation_seconds']:.0f} runs/s)."
            ),
            (
                f"A draw is a burst of {d.n_shots} rounds: the first at U{d.first_shot} s, then every U{d.interval} s. "
                f"Each round has a recoil impulse of U{d.impulse} N s along the barrel over "
                f"U{d.duration} s. The draw also "
                f"gives the plant its inertial parameters: each of its {mc.n_bodies} bodies is scaled as a whole (mass "
                f"and inertia) by a ~ U(1 - {u:g}, 1 + {u:g}), and its rotational inertia about the "
                "centre of mass by a "
                f"second, independent b ~ U(1 - {u:g}, 1 + {u:g}) (centres of mass and joint armatures unchanged). The "
                "controllers keep the nominal model."
            ),
            (
                f"The robot starts at rest at the aim q = {np.round(mc.q_aim, 6).tolist()} and holds it. Its constant "
                f"wrench guess (impedance) and F_hat(0) (adaptive laws) are {mc.initial_guess:g} on every component."
            ),
            "",
            (
                "Errors are taken at the shot instants, when each round leaves. Settling is the time from a shot until "
                f"the tool error stays within {mc.band.ee_mm:g} mm and the pointing error within "
                f"{mc.band.pointing_mrad:g} "
                "mrad, up to the next shot. A run that never settles counts its whole window, and "
                "the share of such runs "
                "is given as censored. The last two columns are the worst error over the run."
            ),
            "",
            (
                f"The runs were drawn and simulated in chunks of {mc.chunk}, and the statistics "
                "streamed chunk by chunk: "
                "the means are exact, and each p95 comes from a fixed histogram of log-spaced bins, within "
                f"{100 * summary['percentiles']['relative_error']:.2g} % of the value (plus "
                f"{summary['percentiles']['absolute_error']:.2g} below {HIST_LOW:g}); summary.json gives the bound of "
                "each."
            ),
            "",
            (
                "| controller | ee error mean [mm] | ee error p95 [mm] | pointing mean [mrad] | pointing p95 [mrad] | "
                "settling p95 [s] | censored | ee max p95 [mm] | pointing max p95 [mrad] |"
            ),
            "|---|---|---|---|---|---|---|---|---|",
            *rows,
            "",
            (
                f"Lowest pointing error at the shots (p95): **{best_point}**. Lowest tool error at the shots (p95): "
                f"**{best_ee}**."
            ),
            "",
        ]
    )


def _import_meanwhile(module: str) -> threading.Thread:
    """Start importing ``module`` on a thread of its own and return the thread.

    The figures' module imports Matplotlib (half a second or more): imported while the
    rollouts run in C, which releases the GIL, it shares the cores with them instead of adding
    its time after them.  An error is left for the import that follows the ``join()`` to raise."""

    def load() -> None:
        with contextlib.suppress(Exception):
            importlib.import_module(module)

    thread = threading.Thread(target=load, name="casadi_manip-import")
    thread.start()
    return thread


def run_study(
    out,
    runs: int,
    seed: int,
    *,
    progress=False,
    scheduler: str | None = None,
    workers: int | None = None,
    executor: Executor | None = None,
    **options,
) -> dict:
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

    from ..._output import check_output_folder, output_folder

    check_output_folder(out, "out")
    runs = as_int(runs, "runs")
    seed = as_int(seed, "seed", 0)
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
        figures = _import_meanwhile(f"{__package__}.figures")  # matplotlib, while the runs are in C
        raw = mc.run(runs, seed, executor=ex, progress=progress)
        summary = summarize(raw, runs, seed)
        figures.join()
        from .figures import boxes, histograms

        stats = {
            metric: {n: agg.metrics[metric] for n, agg in raw["aggregates"].items()}
            for metric in ("ee_mm", "pointing_mrad")
        }
        histograms(
            tmp / "hist_ee_error.png",
            stats["ee_mm"],
            "tool position error at the shot [mm]",
            "Tool error when each round leaves",
        )
        histograms(
            tmp / "hist_pointing_error.png",
            stats["pointing_mrad"],
            "pointing error at the shot [mrad]",
            "Pointing error when each round leaves",
        )
        boxes(
            tmp / "box_pointing_error.png",
            stats["pointing_mrad"],
            "pointing error at the shot [mrad]",
            "Pointing error at the shots (whiskers 5-95 %)",
        )
        boxes(
            tmp / "box_ee_error.png",
            stats["ee_mm"],
            "tool position error at the shot [mm]",
            "Tool error at the shots (whiskers 5-95 %)",
        )
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        (tmp / "report.md").write_text(_report_md(summary, mc))
    return summary
