"""The Monte Carlo's fast paths give the numbers of the plain ones, bit for bit (issue 22: the
whole command in seconds, the same summary): the draws of a chunk at once against run after
run, the rollouts built with the AVX encoding against the strict flags alone, the figures laid
out once against ``style.write_png``; and the in-process executor on two threads hands the
results back in order and stops at an error."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.codegen import compile_functions
from casadi_manip.codegen.compiler import STRICT_FLAGS
from casadi_manip.report import style
from casadi_manip.studies.firing import RecoilDistribution
from casadi_manip.studies.montecarlo import InProcess, MonteCarlo, StreamingStats, figures
from casadi_manip.studies.montecarlo.library import _evaluate, compile_rollouts, rollout_flags
from tests.studies.test_montecarlo import dh_arm

DISTRIBUTIONS = {
    "default": RecoilDistribution(),
    "two early shots": RecoilDistribution(
        n_shots=2, first_shot=(0.02, 0.04), interval=(0.03, 0.05), duration=(0.002, 0.005)
    ),
    "integer bounds, pulses of one step": RecoilDistribution(
        n_shots=1, first_shot=(0, 1), interval=(0, 0), impulse=(1, 1), duration=(0.0001, 0.0031)
    ),
}


def _bits(x: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(x).view(np.uint64)  # -0.0 and 0.0 differ, NaNs are compared


@pytest.mark.parametrize("which", ["paper", "arm"])
@pytest.mark.parametrize("name", sorted(DISTRIBUTIONS))
def test_a_chunk_drawn_at_once_is_the_chunk_drawn_run_by_run(which, name):
    """``chunk_draws`` (the chunk's doubles at once) against ``_run_by_run`` (the definition:
    ``RecoilDistribution.draw``, the factors, ``body_parameters``), bit for bit, for several
    seeds, chunks, sizes, uncertainties and control periods."""
    robot = cm.MobileManipulator("consistent") if which == "paper" else dh_arm()
    for uncertainty, dt in ((0.2, 1e-3), (0.0, 1e-3), (0.5, 7e-4)):
        mc = MonteCarlo(
            robot=robot,
            distribution=DISTRIBUTIONS[name],
            uncertainty=uncertainty,
            dt=dt,
            t_final=dt * round(2.0 / dt),
            controllers=("impedance",),
        )
        for seed, index, m in ((0, 0, mc.chunk), (12345, 3, 57), (7, 1, 1)):
            fast = mc._draw.chunk_draws(seed, index, m)
            rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))
            plain = mc._draw._run_by_run(rng, m)
            for x, y in zip(fast, plain, strict=True):
                assert x.shape == y.shape
                np.testing.assert_array_equal(_bits(x), _bits(y))


@pytest.mark.parametrize(
    "distribution,error",
    [
        (RecoilDistribution(first_shot=(-0.3, -0.2)), "a shot needs time >= 0"),  # Shot refuses it
        (RecoilDistribution(impulse=(-1.0, 0.5)), "a shot needs time >= 0"),
        (RecoilDistribution(duration=(0.02, 0.01)), "high - low < 0"),  # Generator.uniform refuses it
    ],
)
def test_a_draw_that_the_plain_path_refuses_is_refused_alike(distribution, error):
    mc = MonteCarlo(
        robot=cm.MobileManipulator("consistent"), distribution=distribution, controllers=("impedance",)
    )
    with pytest.raises(ValueError, match=error):
        mc.draw_chunk(0, 3)


def test_the_rollouts_built_with_avx_give_the_strict_build_bit_for_bit(tmp_path, monkeypatch):
    """``rollout_flags`` adds ``-mavx`` where the CPU has it: the same operations in another
    encoding, the same errors after every step of 20 drawn runs of two laws."""
    if rollout_flags() == STRICT_FLAGS:
        pytest.skip("this machine builds the rollouts with the strict flags alone (no AVX)")
    monkeypatch.setenv("CASADI_MANIP_CACHE", str(tmp_path))
    mc = MonteCarlo(
        robot=dh_arm(),
        distribution=RecoilDistribution(n_shots=1, first_shot=(0.01, 0.02)),
        t_final=0.05,
        controllers=("impedance", "momentum_observer"),
    )
    fns = [mc.rollout(c) for c in mc.controllers]
    fast, strict = compile_rollouts(fns), compile_functions(fns, "montecarlo", flags=STRICT_FLAGS)
    P, _, _ = mc.draw_chunk(0, 1, 20)
    for name in mc.controllers:
        X0 = np.repeat(mc.initial_state(name)[:, None], 20, axis=1)
        E_fast = _evaluate(fast[f"mc_{name}"].map(20), X0, P)
        E_strict = _evaluate(strict[f"mc_{name}"].map(20), X0, P)
        assert np.abs(E_strict).max() > 1e-3  # the shot moves the tool
        np.testing.assert_array_equal(_bits(E_fast), _bits(E_strict))


def test_the_figures_laid_out_once_are_the_bytes_of_write_png(tmp_path, monkeypatch):
    rng = np.random.default_rng(5)
    stats = {}
    for name in ("impedance", "adaptive", "momentum_observer"):
        stats[name] = StreamingStats()
        stats[name].add(rng.gamma(2.0, 1.0, 2000))
    for draw in (figures.histograms, figures.boxes):
        draw(tmp_path / "once.png", stats, "error [mm]", "Tool error")
        with monkeypatch.context() as m:
            m.setattr(figures, "_write_png", style.write_png)
            draw(tmp_path / "twice.png", stats, "error [mm]", "Tool error")
        assert (tmp_path / "once.png").read_bytes() == (tmp_path / "twice.png").read_bytes()


def test_in_process_tasks_on_two_threads_come_back_in_order():
    """Tasks that end out of order: the results in the order of the items, each task given
    half the threads; with one thread, the tasks run in the calling thread."""

    def task(shared, item, threads):
        time.sleep(0.02 if item % 3 == 0 else 0.0)
        return item, threads, threading.current_thread().name

    results = list(InProcess(threads=2).map(task, None, range(12)))
    assert [r[0] for r in results] == list(range(12))
    assert {r[1] for r in results} == {1} and len({r[2] for r in results}) <= 2
    assert {r[1] for r in InProcess(threads=5).map(task, None, range(4))} == {3}
    here = threading.current_thread().name
    assert [r[1:] for r in InProcess(threads=1).map(task, None, range(3))] == [(1, here)] * 3


def test_an_error_in_a_task_stops_the_in_process_map():
    """The error of item 2 reaches the caller; the items after the window (two tasks running,
    two waiting) never start."""
    started = []

    def task(shared, item, threads):
        started.append(item)
        if item == 2:
            raise RuntimeError("run 2 diverged")
        return item

    with pytest.raises(RuntimeError, match="run 2 diverged"):
        list(InProcess(threads=2).map(task, None, range(100)))
    assert set(started) <= set(range(6))
