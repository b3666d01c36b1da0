"""``python -m benchmarks.linearize_compiled``: A and B of the linearization from Python,
``robot.compiled().linearize`` (generated C through the fast call path), against
Pinocchio's ``computeABADerivatives`` through its Python bindings, on the UR5 and a
7-joint chain (issue 22's target: at most 2x Pinocchio).

Before anything is timed, our A and B must agree with Pinocchio's ``dqdd/dq``,
``dqdd/dqd`` and ``dqdd/dtau``, rearranged into the interleaved state, to 1e-9 (entrywise,
relative to ``1 + |theirs|``) at 20 random states.  Pinocchio's call returns the three
derivative blocks only: the interleaved A and B (``cm.linearize``'s layout) would cost it a
few numpy operations more, which are not timed, so the comparison flatters Pinocchio.

The calls run in interleaved rounds (ours, Pinocchio, the interpreted ``cm.linearize``;
again ...), each a median of repeats (:func:`benchmarks.timing.per_call_seconds`), so that
a change of the machine's load moves all of them; a value is the median over the rounds
and a ratio the median of the ratios within each round.  The first call of
``compiled().linearize`` builds its C: that build is timed from an empty cache, in a fresh
process (``--no-cold`` leaves it out).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

import casadi_manip as cm

from .scaling import chain, pinocchio_model
from .timing import load_average, per_call_seconds, print_load

ROUNDS = 5  #: interleaved rounds
TARGET = 2.0  #: ours / Pinocchio, at most (issue 22)
AGREEMENT = 1e-9  #: largest relative difference to Pinocchio before anything is timed
_REPO = Path(__file__).resolve().parents[1]
_UR5 = _REPO / "tests" / "data" / "robots" / "ur5_robot.urdf"


def robot(label: str) -> cm.Robot:
    """The robot of ``label``: ``"UR5"`` (its URDF) or ``"chain 7"`` (:func:`benchmarks.scaling.chain`)."""
    return cm.Robot.from_urdf(_UR5, tool="tool0") if label == "UR5" else chain(int(label.split()[-1]))


LABELS = ("UR5", "chain 7")


def pinocchio_ab(pin, model, data, q, qd, tau) -> tuple[np.ndarray, np.ndarray]:
    """Pinocchio's ``computeABADerivatives`` as our interleaved ``A``, ``B``."""
    dq, dv, dtau = (np.array(m) for m in pin.computeABADerivatives(model, data, q, qd, tau))
    n = len(q)
    A, B = np.zeros((2 * n, 2 * n)), np.zeros((2 * n, n))
    A[0::2, 1::2] = np.eye(n)
    A[1::2, 0::2], A[1::2, 1::2], B[1::2] = dq, dv, dtau
    return A, B


def agreement(pin, r: cm.Robot, fast, model, data, n: int = 20) -> float:
    """Largest ``|ours - theirs| / (1 + |theirs|)`` of A and B at ``n`` random states."""
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(n):
        q, qd, tau = r.random_configuration(rng), rng.uniform(-2, 2, r.n_dof), rng.uniform(-3, 3, r.n_dof)
        ours = fast.linearize(cm.interleave(q, qd), tau)
        for a, b in zip(ours, pinocchio_ab(pin, model, data, q, qd, tau), strict=True):
            worst = max(worst, float(np.max(np.abs(a - b) / (1.0 + np.abs(b)))))
    return worst


def cold_child(label: str) -> None:
    """In a fresh process with an empty ``$CASADI_MANIP_CACHE``: print the seconds of the first
    ``compiled().linearize`` call (the build of its C), after ``compiled()`` (not timed)."""
    import time

    r = robot(label)
    fast = r.compiled()
    x, u = np.zeros(r.n_state), np.zeros(r.n_dof)
    start = time.perf_counter()
    fast.linearize(x, u)
    print(f"{time.perf_counter() - start:.6f}")


def cold_seconds(label: str) -> float:
    """Seconds of the first ``compiled().linearize`` from a cold cache, in its own process."""
    code = "import sys; from benchmarks.linearize_compiled import cold_child; cold_child(sys.argv[1])"
    with tempfile.TemporaryDirectory() as cache:
        run = subprocess.run(
            [sys.executable, "-c", code, label],
            env=dict(os.environ, CASADI_MANIP_CACHE=cache),
            cwd=_REPO,
            capture_output=True,
            text=True,
            check=True,
        )
    return float(run.stdout.strip().splitlines()[-1])


def time_robot(pin, label: str, rounds: int, number: int, cold: bool) -> dict:
    """The row of one robot: the medians (seconds per call), the ratios and the agreement."""
    r = robot(label)
    fast = r.compiled()
    model, data = pinocchio_model(r)
    worst = agreement(pin, r, fast, model, data)
    if not worst <= AGREEMENT:
        raise SystemExit(f"{label}: A, B differ from Pinocchio's by {worst:.1e} > {AGREEMENT:g}: not timed")
    rng = np.random.default_rng(0)
    q, qd, tau = r.random_configuration(rng), rng.normal(size=r.n_dof), rng.normal(size=r.n_dof)
    x0 = cm.interleave(q, qd)
    calls = {
        "ours": (lambda: fast.linearize(x0, tau), number),
        "pinocchio": (lambda: pin.computeABADerivatives(model, data, q, qd, tau), number),
        "interpreted": (lambda: cm.linearize(r, x0, tau), max(50, number // 40)),
    }
    samples: dict[str, list[float]] = {key: [] for key in calls}
    for _ in range(rounds):
        for key, (fn, n) in calls.items():
            samples[key].append(per_call_seconds(fn, n))
    ratio = {
        key: statistics.median(a / b for a, b in zip(samples[key], samples["pinocchio"], strict=True))
        for key in ("ours", "interpreted")
    }
    return {
        "robot": f"{label} ({r.n_dof} dof)",
        **{key: statistics.median(v) for key, v in samples.items()},
        "ours / pinocchio": ratio["ours"],
        "interpreted / pinocchio": ratio["interpreted"],
        "agreement": worst,
        "cold build": cold_seconds(label) if cold else None,
    }


def run(quick: bool = False, cold: bool = True) -> list[dict]:
    """One row per robot of :data:`LABELS` (:func:`time_robot`)."""
    import pinocchio as pin

    rounds, number = (3, 2000) if quick else (ROUNDS, 20000)
    return [time_robot(pin, label, rounds, number, cold) for label in LABELS]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.linearize_compiled", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--quick", action="store_true", help="fewer rounds and calls (a smoke run)")
    parser.add_argument(
        "--no-cold", action="store_true", help="do not time the first build from a cold cache"
    )
    args = parser.parse_args(argv)
    load = load_average()
    rows = run(args.quick, not args.no_cold)
    print(
        f"{'robot':16s} {'compiled (Python)':>18s} {'Pinocchio (Python)':>19s} {'interpreted':>12s} "
        f"{'ours/pin':>9s} {'interp./pin':>12s} {'agreement':>10s} {'cold build':>11s}"
    )
    for row in rows:
        cold = f"{row['cold build']:10.1f}s" if row["cold build"] is not None else f"{'-':>11s}"
        verdict = "met" if row["ours / pinocchio"] <= TARGET else "MISSED"
        print(
            f"{row['robot']:16s} {row['ours'] * 1e6:15.2f} us {row['pinocchio'] * 1e6:16.2f} us "
            f"{row['interpreted'] * 1e6:9.1f} us {row['ours / pinocchio']:8.2f}x "
            f"{row['interpreted / pinocchio']:11.1f}x {row['agreement']:10.1e} {cold}"
            f"  [target ours/pin <= {TARGET:g}: {verdict}]"
        )
    print_load(load)
    return 0


if __name__ == "__main__":
    sys.exit(main())
