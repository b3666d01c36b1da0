"""The Monte Carlo on a real Dask LocalCluster (two worker processes): the same summary,
bit for bit, as in-process; streamed percentiles within their stated bounds; bookkeeping
that does not grow with the runs."""

import json
import tracemalloc

import dask
import numpy as np
import pytest

distributed = pytest.importorskip("distributed")

import casadi_manip as cm  # noqa: E402 -- after the importorskip of distributed
from casadi_manip.studies import montecarlo  # noqa: E402 -- after the importorskip of distributed
from casadi_manip.studies.firing import RecoilDistribution  # noqa: E402 -- after the importorskip of distributed
from casadi_manip.studies.montecarlo import DaskExecutor, InProcess, MonteCarlo, library, summarize  # noqa: E402 -- after the importorskip of distributed
from casadi_manip.studies.montecarlo.report import _P95_KEYS  # noqa: E402 -- after the importorskip of distributed

#: Two rounds in the first 0.1 s, so that a run of 0.15 s sees both.
EARLY = RecoilDistribution(n_shots=2, first_shot=(0.02, 0.04), interval=(0.03, 0.05), duration=(0.002, 0.005))


@pytest.fixture(scope="module")
def worker_cache(tmp_path_factory):
    return tmp_path_factory.mktemp("worker_cache")


@pytest.fixture(scope="module")
def client(worker_cache):
    """Two single-threaded worker processes with a compilation cache of their own: like
    remote workers, they compile the shipped rollouts themselves."""
    with (
        distributed.LocalCluster(
            n_workers=2,
            processes=True,
            threads_per_worker=1,
            dashboard_address=None,
            scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
            env={"CASADI_MANIP_CACHE": str(worker_cache)},
        ) as cluster,
        distributed.Client(cluster) as c,
    ):
        yield c


@pytest.fixture(scope="module")
def study():
    mc = MonteCarlo(
        robot=cm.MobileManipulator("consistent"),
        distribution=EARLY,
        t_final=0.15,
        chunk=64,
        controllers=("impedance", "adaptive", "momentum_observer"),
    )
    mc.compiled()
    return mc


def _summary(mc, runs, seed, executor):
    s = summarize(mc.run(runs, seed, executor=executor), runs, seed)
    s.pop("simulation_seconds")  # the only entry that is not a function of the study, runs and seed
    return s


def test_same_seed_same_summary_in_process_and_on_the_cluster(study, client, worker_cache):
    """300 runs (4 full chunks of 64 and one of 44) per controller: in-process on one and
    on two threads, and on the cluster with up to 4 tasks in flight or one at a time: one
    summary, bit for bit.  Another seed gives another one."""
    here = _summary(study, 300, 7, InProcess(threads=1))
    assert _summary(study, 300, 7, InProcess(threads=2)) == here
    assert _summary(study, 300, 7, DaskExecutor(client)) == here
    assert _summary(study, 300, 7, DaskExecutor(client, window=1)) == here
    other = _summary(study, 300, 8, DaskExecutor(client))
    assert other != here
    assert all(
        other["controllers"][n]["ee_error_mm_mean"] != here["controllers"][n]["ee_error_mm_mean"]
        for n in study.controllers
    )
    # The tasks ran in the workers, which compiled the shipped rollouts into their own cache.
    loaded = client.run(lambda: list(library._LOADED))
    token = study._library[0]
    assert any(token in tokens for tokens in loaded.values())
    assert list(worker_cache.glob("cm_montecarlo_*.so"))


def test_streamed_percentiles_are_within_their_bounds(study, client):
    """Every run's metrics, gathered from the cluster (keep_runs): the same as in-process
    bit for bit; each p95 of the summary within its stated bound of np.percentile of
    them, the bound within relative_error |p95| + absolute_error, and the means those of
    the runs."""
    raw = study.run(300, 5, executor=DaskExecutor(client), keep_runs=True)
    here = study.run(300, 5, threads=1, keep_runs=True)
    s = summarize(raw, 300, 5)
    pc = s["percentiles"]
    assert pc["relative_error"] <= 5.001e-4 and pc["absolute_error"] == 5e-7
    for name, stats in s["controllers"].items():
        runs = raw["controllers"][name]
        for key, metric in _P95_KEYS.items():
            np.testing.assert_array_equal(runs[metric], here["controllers"][name][metric])
            exact = np.percentile(runs[metric], 95)
            bound = pc["bounds"][name][key]
            assert abs(stats[key] - exact) <= bound, (name, key)
            assert bound <= (pc["relative_error"] * exact + pc["absolute_error"]) * (1 + 1e-11), (name, key)
        assert stats["ee_error_mm_mean"] == pytest.approx(np.mean(runs["ee_mm"]), rel=1e-14)
        assert stats["pointing_error_mrad_mean"] == pytest.approx(np.mean(runs["pointing_mrad"]), rel=1e-14)
        assert stats["settling_censored_fraction"] == np.mean(runs["censored"])
        assert stats["ee_max_mm_p95"] > stats["ee_error_mm_p95"] > 0.1  # the recoil knocks the tool


def test_memory_does_not_grow_with_the_runs(study, client):
    """The aggregate state is the same size for 64 and 1280 runs, and so is the peak of
    the memory the client allocates (numpy and Python) while the cluster runs them;
    keeping every run would grow with them."""
    peaks, sizes = {}, {}
    for runs in (64, 1280):
        tracemalloc.start()
        raw = study.run(runs, 3, executor=DaskExecutor(client))
        peaks[runs] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        sizes[runs] = {n: agg.nbytes for n, agg in raw["aggregates"].items()}
        assert sum(agg.metrics["ee_mm"].n for agg in raw["aggregates"].values()) == 3 * 2 * runs
    assert sizes[64] == sizes[1280]
    kept = study.memory_needed(1280, keep_runs=True) - study.memory_needed(64, keep_runs=True)
    assert peaks[1280] - peaks[64] < kept / 2 < 2e6, (peaks, kept)
    assert study.memory_needed(10**6) == study.memory_needed(64)


def test_cli_on_a_local_cluster(tmp_path, capsys):
    """--scheduler local --workers 2 writes the summary of the in-process run (bar the
    timing), and the figures; --workers needs --scheduler local; a scheduler that does not
    answer is an error, and nothing is written."""
    from casadi_manip.cli import main

    argv = ["montecarlo", "--runs", "12", "--seed", "4"]
    assert main([*argv, "--out", str(tmp_path / "here")]) == 0
    assert main([*argv, "--out", str(tmp_path / "dask"), "--scheduler", "local", "--workers", "2"]) == 0
    here, there = (json.loads((tmp_path / d / "summary.json").read_text()) for d in ("here", "dask"))
    here.pop("simulation_seconds"), there.pop("simulation_seconds")
    assert here == there and set(here["controllers"]) == set(montecarlo.MC_CONTROLLERS)
    for name in ("hist_ee_error.png", "box_pointing_error.png", "report.md"):
        assert (tmp_path / "dask" / name).stat().st_size > 0
    capsys.readouterr()
    assert main([*argv, "--out", str(tmp_path / "x"), "--workers", "2"]) == 2
    assert "--scheduler local" in capsys.readouterr().err
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        assert main([*argv, "--out", str(tmp_path / "x"), "--scheduler", "tcp://127.0.0.1:9"]) == 2
    assert "cannot connect to the Dask scheduler at 'tcp://127.0.0.1:9'" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.fixture
def remote_scheduler(tmp_path):
    """A scheduler and one worker in processes of their own: (address, scheduler process)."""
    from tools.hostile_campaign.families import scheduler_processes

    with scheduler_processes({"CASADI_MANIP_CACHE": str(tmp_path / "cache")}) as cluster:
        yield cluster


def test_a_scheduler_killed_mid_run_is_one_clear_error(remote_scheduler, tmp_path, capsys):
    """The first task kills the scheduler (SIGKILL) while the others wait: the executor
    raises ClusterError (a RunError) naming the scheduler, not distributed's
    FutureCancelledError; the command line says so in one line, exit status 1, and writes
    nothing."""
    from casadi_manip.cli import main
    from casadi_manip.studies.montecarlo import ClusterError, open_executor
    from tools.hostile_campaign.families import kill_first

    address, scheduler = remote_scheduler

    with (
        pytest.raises(ClusterError, match=f"lost the Dask cluster at {address}") as info,
        open_executor(address) as executor,
    ):
        list(executor.map(kill_first, scheduler.pid, range(8)))
    assert isinstance(info.value, cm.RunError) and "run the command again" in str(info.value)
    scheduler.wait(timeout=10)
    # The command line on a scheduler that is gone before the run: refused, nothing written.
    capsys.readouterr()
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        status = main(["montecarlo", "--runs", "12", "--out", str(tmp_path / "mc"), "--scheduler", address])
    err = capsys.readouterr().err
    assert status in (1, 2) and "Traceback" not in err and err.count("casadi-manip: error:") == 1, err
    assert not (tmp_path / "mc").exists()
