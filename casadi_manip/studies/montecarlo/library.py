"""The compiled rollouts of each process, loaded once and shared by its tasks under a lock:
the libraries (by token, the most recent few) and their mapped Functions."""

from __future__ import annotations

import collections
import functools
import platform
import threading
from collections.abc import Iterable
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from ...codegen import compile_functions
from ...codegen.compiler import STRICT_FLAGS

if TYPE_CHECKING:
    from .tasks import _Spec

_LOADED: collections.OrderedDict[str, dict[str, ca.Function]] = collections.OrderedDict()
_MAPPED: dict[tuple, ca.Function] = {}
_LOCK = threading.Lock()
_KEEP_LOADED = 4  # libraries kept loaded per process


@functools.cache
def rollout_flags() -> tuple[str, ...]:
    """The compiler flags of the rollouts: the strict ones (``STRICT_FLAGS``), plus ``-mavx``
    on an x86-64 Linux machine whose CPU has AVX.

    ``-mavx`` lets the compiler use the VEX encoding of the same scalar double operations:
    the rollouts of the paper's robot take about 0.7 of the time without it, with the same
    results bit for bit (AVX has no fused multiply-add, and nothing is reassociated without
    ``-ffast-math``).  The flags are part of the library's cache key, so a machine without
    AVX never loads a library built with it: it builds its own."""
    if platform.system() == "Linux" and platform.machine() in ("x86_64", "AMD64"):
        try:
            with open("/proc/cpuinfo") as info:
                flags = next((line.split(":", 1)[1].split() for line in info if line.startswith("flags")), [])
        except OSError:
            flags = []
        if "avx" in flags:
            return (*STRICT_FLAGS, "-mavx")
    return STRICT_FLAGS


def compile_rollouts(functions: Iterable[ca.Function]) -> dict[str, ca.Function]:
    """The rollouts compiled into one library (``cm_montecarlo_<hash>``, cached on disk by
    :func:`~casadi_manip.codegen.compile_functions`) with :func:`rollout_flags`: ``{name:
    external Function}``.

    Parameters
    ----------
    functions : iterable of casadi.Function
        The rollouts (:meth:`MonteCarlo.rollout <casadi_manip.studies.montecarlo.MonteCarlo.rollout>`).
    """
    return compile_functions(functions, "montecarlo", flags=rollout_flags())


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
    library compiled here (in-process: ``spec.rollouts``) or compiled from ``spec.functions`` by
    :func:`compile_rollouts`, whose disk cache it usually hits."""
    key = (spec.token, name, m, threads)
    if key not in _MAPPED:
        with _LOCK:
            rollouts = spec.rollouts or _LOADED.get(spec.token)
        if rollouts is None:
            fns = [ca.Function.deserialize(text) for text in spec.functions]
            rollouts = compile_rollouts(fns)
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
