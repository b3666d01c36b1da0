"""Snapshot every numerical output of casadi-manip and compare two snapshots.

A refactor that must not change behaviour is checked by taking a snapshot of the
outputs before it and one after it, and comparing the two key by key.

Usage
-----
Before the refactor (on the old code)::

    python tools/compare_outputs.py snapshot before.npz

After it (on the new code)::

    python tools/compare_outputs.py snapshot after.npz
    python tools/compare_outputs.py compare before.npz after.npz [--rtol 1e-12]

``compare`` prints one line per key that differs (with its largest relative error),
the keys found in only one file, and a summary line ``N keys, M differ``; it exits
with status 1 when anything differs or is missing, 0 otherwise.

What a snapshot holds
---------------------
For the paper's robot (``cm.MobileManipulator(v)`` for every model variant) and for the
URDF robots of ``tests/data/robots`` (the double pendulum; the UR5 with ``tool="tool0"``),
at a few fixed random states (a seeded ``numpy.random.Generator``): the dynamics
(forward and inverse dynamics, mass matrix, Coriolis and gravity terms, energy,
regressor, state derivative), the kinematics (tool position and transform, Jacobians),
``cm.linearize``, ``cm.controllability``, the Gramian functions of
``casadi_manip.analysis``, a few calls on the compiled path (``robot.compiled()``),
every controller of the registry called at a fixed input; for the paper's robot a
short ``simulate`` per controller, one NMPC solve and RTI steps; ``point_to_point``
with a small ``N``; the identification of a short simulated recording; and the
numerical files written by the command line (``controllability --json``,
``fit-operating-point --json``, ``reproduce``, ``montecarlo``, ``payload``,
``optimize``, ``identify``, and the SHA-256 of the C text of ``codegen``).

Each entry has a stable key such as ``paper.consistent.forward_dynamics.0``.  A value
is stored as a float (or complex) array, or as text (``text:`` for strings, ``error:``
for an exception raised by the call, so that a changed failure is reported too).
Timing fields (wall times, solve times) are left out.

Comparison rule
---------------
For a numerical key with reference values ``a`` (the first file) and ``b``, the error is
``max |a - b| / (|a| + max(1, scale))`` with ``scale = max |a|`` over the key's finite
entries: a relative error with a floor of ``max(1, scale)`` for entries near zero.  A key
differs when this error exceeds ``rtol``, when the shapes differ, when non-finite entries
differ, or when the text differs.

Examples
--------
>>> # python tools/compare_outputs.py snapshot a.npz        # doctest: +SKIP
>>> # python tools/compare_outputs.py compare a.npz b.npz   # doctest: +SKIP
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import dataclasses
import hashlib
import io
import json
import math
import re
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = ROOT / "tests" / "data" / "robots"
SEED = 20240518
N_STATES = 3
#: The paper robot's kinematics taking all its joints (``q7``) rather than ``q``.
Q7_METHODS = ("tool_transform", "geometric_jacobian", "tool_jacobian", "tool_pose", "manipulability")
#: A duration in a message ("... in 2.92 s"), replaced by "in <t> s".
DURATION = re.compile(r"\bin \d+(?:\.\d+)? s\b")
#: The last part of a key naming a timing field, left out of a snapshot.
TIMING = re.compile(
    r"(^|_)(times?|time_s|seconds|elapsed|wall|duration_s)$|(solve|build|wall|run)_times?(_s)?$"
)


class Snapshot:
    """A named set of outputs: key -> float array or text.

    Parameters
    ----------
    tmp : str
        A temporary folder whose name is replaced by ``<tmp>`` in every text.
    """

    def __init__(self, tmp: str = "") -> None:
        self.values: dict[str, np.ndarray | str] = {}
        self.tmp = tmp

    def text(self, key: str, value: str) -> None:
        """Store ``value`` as text under ``key``."""
        if self.tmp:
            value = value.replace(self.tmp, "<tmp>")
        value = DURATION.sub("in <t> s", value)
        self.values[key] = value

    def add(self, key: str, value) -> None:
        """Store ``value`` under ``key``, flattened: dataclasses, dicts and sequences get
        sub-keys; timing fields are left out."""
        if TIMING.search(key.rsplit(".", 1)[-1]):
            return
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            for field in dataclasses.fields(value):
                self.add(f"{key}.{field.name}", getattr(value, field.name))
        elif isinstance(value, dict):
            for name in sorted(value, key=str):
                self.add(f"{key}.{str(name).replace('/', '|')}", value[name])
        elif isinstance(value, str):
            self.text(key, "text:" + value)
        elif value is None:
            self.text(key, "text:None")
        elif isinstance(value, (list, tuple)) and not _numeric(value):
            for i, item in enumerate(value):
                self.add(f"{key}.{i}", item)
        elif _numeric(value) or hasattr(value, "full"):
            array = np.asarray(value.full() if hasattr(value, "full") else value)
            self.values[key] = array.astype(complex if np.iscomplexobj(array) else float)
        elif isinstance(value, np.ndarray):
            self.text(key, "text:" + repr(value.tolist()))
        else:
            self.text(key, "type:" + type(value).__name__)

    def record(self, key: str, call: Callable[[], object]):
        """Store ``call()`` under ``key``, or its exception as ``error: ...``; return the
        value (None after an exception)."""
        try:
            value = call()
        except Exception as exc:  # noqa: BLE001 - a changed failure is a changed output
            self.text(key, f"error: {type(exc).__name__}: {exc}")
            return None
        self.add(key, value)
        return value


def _numeric(value) -> bool:
    """Whether ``value`` is a number or an array of numbers (bools included)."""
    if isinstance(value, (bool, int, float, complex, np.number, np.bool_)):
        return True
    try:
        array = np.asarray(value)
    except (ValueError, TypeError):
        return False
    return (
        array.dtype.kind in "biufc"
        and array.size > 0
        or (isinstance(value, np.ndarray) and value.dtype.kind in "biufc")
    )


# ------------------------------------------------------------------ snapshot parts
def _states(robot, rng: np.random.Generator, centre) -> list[dict[str, np.ndarray]]:
    """``N_STATES`` random states near ``centre``: q, qd, qdd, tau and a wrench."""
    n = robot.n_dof
    return [
        {
            "q": np.asarray(centre, float) + rng.uniform(-0.3, 0.3, n),
            "qd": rng.normal(0, 0.5, n),
            "qdd": rng.normal(0, 1.0, n),
            "tau": rng.normal(0, 1.0, n),
            "F": rng.normal(0, 1.0, 6),
        }
        for _ in range(N_STATES)
    ]


def _dynamics(snap: Snapshot, name: str, robot, states) -> None:
    """Model methods at every state, linearization, controllability and Gramians at the first."""
    import casadi_manip as cm
    from casadi_manip.analysis import gramian

    snap.record(f"{name}.inertial_parameters", robot.inertial_parameters)
    snap.record(f"{name}.q_home", lambda: robot.q_home)
    kinematic = [
        m
        for m in (
            "tool_position",
            "tool_transform",
            "wrench_jacobian",
            "geometric_jacobian",
            "tool_jacobian",
            "tool_pose",
            "manipulability",
            "wrist_centre",
        )
        if hasattr(robot, m)
    ]

    for i, state in enumerate(states):
        for method, call in _model_calls(robot, kinematic, **state).items():
            snap.record(f"{name}.{method}.{i}", call)
    s = states[0]
    u0 = snap.record(f"{name}.gravity_u0", lambda: robot.gravity_vector(s["q"]))
    AB = snap.record(f"{name}.linearize", lambda: cm.linearize(robot, cm.interleave(s["q"], s["qd"] * 0), u0))
    if AB is None:
        return
    A, B = AB
    snap.record(f"{name}.controllability", lambda: cm.controllability(A, B))
    snap.record(f"{name}.controllability_matrix", lambda: cm.controllability_matrix(A, B))
    snap.record(f"{name}.gramian", lambda: gramian.controllability_gramian(A, B, 0.5))
    n = A.shape[0]
    names = [f"x{k}" for k in range(n)]
    snap.record(
        f"{name}.gramian_report",
        lambda: gramian.gramian_report(A, B, 0.5, names, np.linspace(1, 2, n), np.linspace(1, 3, B.shape[1])),
    )
    snap.record(f"{name}.minimum_energy", lambda: gramian.minimum_energy(A, B, 0.5, np.linspace(0.1, 0.2, n)))
    snap.record(
        f"{name}.scale_system",
        lambda: gramian.scale_system(A, B, np.linspace(1, 2, n), np.linspace(1, 3, B.shape[1])),
    )


def _model_calls(robot, kinematic, q, qd, qdd, tau, F) -> dict[str, Callable[[], object]]:
    """The model's methods at one state, by name, ``kinematic`` ones included."""
    import casadi_manip as cm

    calls = {
        "forward_dynamics": lambda: robot.forward_dynamics(q, qd, tau, F),
        "forward_dynamics_nowrench": lambda: robot.forward_dynamics(q, qd, tau),
        "inverse_dynamics": lambda: robot.inverse_dynamics(q, qd, qdd, F),
        "mass_matrix": lambda: robot.mass_matrix(q),
        "coriolis_vector": lambda: robot.coriolis_vector(q, qd),
        "coriolis_matrix": lambda: robot.coriolis_matrix(q, qd),
        "gravity_vector": lambda: robot.gravity_vector(q),
        "energy": lambda: robot.energy(q, qd),
        "regressor": lambda: robot.regressor(q, qd, qdd),
        "state_derivative": lambda: robot.state_derivative(cm.interleave(q, qd), tau, F),
    }
    for method in kinematic:
        joints = _kinematic_q(robot, q) if method in Q7_METHODS else q
        calls[method] = lambda m=method, joints=joints: getattr(robot, m)(joints)
    return calls


def _kinematic_q(robot, q):
    """The joint vector the kinematics take: the paper's robot's 7 joints, or ``q``."""
    n = getattr(robot, "n_joints", robot.n_dof)
    return q if n == robot.n_dof else np.concatenate([q, np.linspace(0.1, 0.3, n - robot.n_dof)])


def _compiled(snap: Snapshot, name: str, robot, states) -> None:
    """A few calls on the compiled path."""
    fast = snap.record(f"{name}.compiled.build", lambda: type(robot.compiled()).__name__)
    if fast is None:
        return
    fast = robot.compiled()
    s = states[0]
    for method, call in {
        "forward_dynamics": lambda: fast.forward_dynamics(s["q"], s["qd"], s["tau"], s["F"]),
        "inverse_dynamics": lambda: fast.inverse_dynamics(s["q"], s["qd"], s["qdd"], s["F"]),
        "mass_matrix": lambda: fast.mass_matrix(s["q"]),
        "gravity_vector": lambda: fast.gravity_vector(s["q"]),
    }.items():
        snap.record(f"{name}.compiled.{method}", call)


def _controllers(snap: Snapshot, name: str, robot, state) -> dict:
    """Every registered controller called at a fixed input; returns them by name."""
    from casadi_manip.control.registry import CONTROLLERS, make_controller

    built = {}
    q, qd, qdd, F = state["q"], state["qd"], state["qdd"], state["F"]
    for law in CONTROLLERS:
        key = f"{name}.controller.{law}"
        ctrl = snap.record(f"{key}.build", lambda law=law: make_controller(law, robot).name)
        if ctrl is None:
            continue
        ctrl = built[law] = make_controller(law, robot)
        snap.add(f"{key}.z0", ctrl.z0)
        snap.add(f"{key}.p0", ctrl.p0)
        z = ctrl.z0 + np.linspace(-0.01, 0.01, ctrl.n_z)
        snap.record(f"{key}.call", lambda c=ctrl, z=z: c(0.1, q, qd, z, q + 0.05, qd * 0.5, qdd * 0.5, F))
    return built


def _simulations(snap: Snapshot, robot, controllers: dict) -> None:
    """A short fixed-step simulate per controller, one with cvodes."""
    from casadi_manip.paper import eq60_reference, pulse_eq64
    from casadi_manip.simulate import simulate

    ref, wrench = eq60_reference(), pulse_eq64(t_on=0.01, t_off=0.03)
    for law, ctrl in controllers.items():
        snap.record(
            f"paper.consistent.simulate.{law}",
            lambda c=ctrl: simulate(robot, c, ref, wrench, t_final=0.05, dt=1e-3, method="rk4"),
        )
    if "adaptive" in controllers:
        snap.record(
            "paper.consistent.simulate_cvodes.adaptive",
            lambda: simulate(robot, controllers["adaptive"], ref, wrench, t_final=0.05, dt=5e-3),
        )


def _optimal(snap: Snapshot, robot, pendulum) -> None:
    """One NMPC solve, RTI steps and point-to-point moves."""
    from casadi_manip.cli.optimize import DEFAULT_GOAL, DEFAULT_START
    from casadi_manip.optimal import NMPC, RTI, point_to_point

    n, H = robot.n_dof, 3
    q = np.array(robot.q_home, float)
    x = np.ravel(np.column_stack([q + 0.01, np.zeros(n)]))
    q_ref, qd_ref = np.tile(q, (H + 1, 1)), np.zeros((H + 1, n))
    F_hat = np.linspace(-0.5, 0.5, 6)
    snap.record(
        "paper.consistent.nmpc.solve", lambda: NMPC(robot, horizon=H, dt=0.01).solve(x, q_ref, qd_ref, F_hat)
    )
    rti = snap.record("paper.consistent.rti.build", lambda: type(RTI(robot, horizon=5, dt=0.01)).__name__)
    if rti is not None:
        rti = RTI(robot, horizon=5, dt=0.01)
        q_ref5, qd_ref5 = np.tile(q, (6, 1)), np.zeros((6, n))
        for k in range(2):
            snap.record(f"paper.consistent.rti.step.{k}", lambda: rti.step(x, q_ref5, qd_ref5, F_hat))
    snap.record(
        "paper.consistent.point_to_point",
        lambda: point_to_point(robot, np.array(DEFAULT_START), np.array(DEFAULT_GOAL), N=10),
    )
    snap.record(
        "pendulum.point_to_point.min_effort",
        lambda: point_to_point(
            pendulum, np.zeros(2), np.array([0.3, -0.2]), objective="min_effort", T=0.5, N=10
        ),
    )


def _identification(snap: Snapshot, pendulum, folder: Path) -> Path | None:
    """Identify the double pendulum from a short simulated, noisy recording; return its CSV."""
    from casadi_manip.analysis import identify
    from casadi_manip.analysis.excitation import exciting_trajectory
    from casadi_manip.control import make_controller
    from casadi_manip.simulate import simulate

    ex = snap.record(
        "pendulum.exciting_trajectory",
        lambda: exciting_trajectory(pendulum, harmonics=2, period=2.0, max_iter=50).reference.breakpoints,
    )
    if ex is None:
        return None
    ex = exciting_trajectory(pendulum, harmonics=2, period=2.0, max_iter=50)
    res = simulate(
        pendulum, make_controller("feedback_linearization", pendulum), ex.reference, t_final=2.0, dt=2e-3
    )
    rng = np.random.default_rng(SEED + 1)
    res.tau = res.tau + rng.normal(0, 1e-3, res.tau.shape)
    res.q = res.q + rng.normal(0, 1e-6, res.q.shape)
    snap.add("pendulum.recording.q", res.q)
    snap.add("pendulum.recording.tau", res.tau)
    snap.record("pendulum.identify", lambda: identify(pendulum, res.t, res.q, res.tau))
    path = folder / "run.csv"
    res.to_csv(path)
    return path


def _cli(snap: Snapshot, argv: list[str]) -> str:
    """Run ``casadi-manip argv``; store the exit status; return stdout."""
    from casadi_manip.cli import main

    out = io.StringIO()
    key = "cli." + argv[0]
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        status = snap.record(f"{key}.status", lambda: main(argv))
    return out.getvalue() if status == 0 else ""


def _read(snap: Snapshot, key: str, path: Path) -> None:
    """Store the numbers of a JSON or TOML file (or the hash of any other text)."""
    from casadi_manip.model.parameters import read_toml

    if not path.exists():
        snap.text(key, "error: missing file " + path.name)
    elif path.suffix == ".json":
        snap.add(key, json.loads(path.read_text()))
    elif path.suffix == ".toml":
        snap.add(key, read_toml(path))
    elif path.suffix == ".csv":
        with path.open(newline="") as f:
            header, *rows = list(csv.reader(f))
        for i, column in enumerate(header):
            cells = [row[i] for row in rows]
            try:
                snap.add(f"{key}.{column}", np.array(cells, dtype=float))
            except ValueError:
                snap.add(f"{key}.{column}", cells)
    else:
        snap.text(key, "sha256:" + hashlib.sha256(path.read_bytes()).hexdigest())


def _commands(snap: Snapshot, folder: Path, recording: Path | None) -> None:
    """The numerical output of every command of the command line."""
    pendulum, ur5 = str(ROBOTS / "double_pendulum.urdf"), str(ROBOTS / "ur5_robot.urdf")
    for tag, extra in {
        "paper": [],
        "eq39": ["--model", "eq39"],
        "pendulum": ["--robot", pendulum],
        "ur5": ["--robot", ur5, "--tool", "tool0"],
    }.items():
        text = _cli(snap, ["controllability", *extra, "--json"])
        snap.record(f"cli.controllability.{tag}", lambda text=text: json.loads(text))
    text = _cli(snap, ["fit-operating-point", "--starts", "2", "--json"])
    snap.record("cli.fit-operating-point.json", lambda: json.loads(text))
    _cli(snap, ["reproduce", "--dt", "0.01", "--no-sweep", "--out", str(folder / "reproduce")])
    _read(snap, "cli.reproduce.metrics", folder / "reproduce" / "metrics.json")
    _cli(snap, ["montecarlo", "--runs", "20", "--out", str(folder / "montecarlo")])
    _read(snap, "cli.montecarlo.summary", folder / "montecarlo" / "summary.json")
    _cli(
        snap,
        [
            "payload",
            "--runs",
            "2",
            "--t-final",
            "0.2",
            "--t-switch",
            "0.1",
            "--dt",
            "0.002",
            "--out",
            str(folder / "payload"),
        ],
    )
    for path in sorted((folder / "payload").glob("*.json")) + sorted((folder / "payload").glob("*.csv")):
        _read(snap, f"cli.payload.{path.name}", path)
    _cli(snap, ["optimize", "--N", "10", "--out", str(folder / "optimize")])
    _read(snap, "cli.optimize.result", folder / "optimize" / "result.json")
    if recording is not None:
        _cli(
            snap,
            ["identify", "--robot", pendulum, "--data", str(recording), "--out", str(folder / "identify")],
        )
        for name in ("identified.toml", "base_parameters.toml", "identified.urdf"):
            _read(snap, f"cli.identify.{name}", folder / "identify" / name)
    _cli(snap, ["codegen", "--out", str(folder / "codegen"), "--dt", "0.01"])
    for path in sorted((folder / "codegen").rglob("*.[ch]")):
        _read(snap, f"cli.codegen.{path.relative_to(folder / 'codegen').as_posix().replace('/', '|')}", path)


def snapshot(progress: bool = True) -> dict[str, np.ndarray | str]:
    """Compute every output of the snapshot.

    Parameters
    ----------
    progress : bool
        Print each part and its run time on stderr.

    Returns
    -------
    dict
        Key -> float (or complex) array, or text.
    """
    import casadi_manip as cm

    with tempfile.TemporaryDirectory() as tmp:
        snap, folder = Snapshot(tmp), Path(tmp)
        rng = np.random.default_rng(SEED)
        start = time.perf_counter()

        def done(part: str) -> None:
            if progress:
                print(
                    f"{part:<24} {time.perf_counter() - start:7.1f} s, {len(snap.values)} keys",
                    file=sys.stderr,
                )

        pendulum = cm.Robot.from_urdf(ROBOTS / "double_pendulum.urdf")
        robots = {f"paper.{v}": cm.MobileManipulator(v) for v in cm.MobileManipulator.models()}
        robots["pendulum"] = pendulum
        robots["ur5"] = cm.Robot.from_urdf(ROBOTS / "ur5_robot.urdf", tool="tool0")
        states = {name: _states(robot, rng, robot.q_home) for name, robot in robots.items()}
        controllers = {}
        for name, robot in robots.items():
            _dynamics(snap, name, robot, states[name])
            controllers[name] = _controllers(snap, name, robot, states[name][0])
            done(name)
        for name in ("paper.consistent", "pendulum"):
            _compiled(snap, name, robots[name], states[name])
        done("compiled")
        _simulations(snap, robots["paper.consistent"], controllers["paper.consistent"])
        done("simulate")
        _optimal(snap, robots["paper.consistent"], pendulum)
        done("optimal")
        recording = _identification(snap, pendulum, folder)
        done("identification")
        _commands(snap, folder, recording)
        done("commands")
        return dict(snap.values)


# ------------------------------------------------------------------ storage, comparison
def save(values: dict[str, np.ndarray | str], path: str | Path) -> None:
    """Write a snapshot to ``path`` (``.npz``; text as 0-d unicode arrays)."""
    np.savez(path, **{k: np.asarray(v) for k, v in values.items()})


def load(path: str | Path) -> dict[str, np.ndarray | str]:
    """Read a snapshot written by :func:`save`."""
    with np.load(path, allow_pickle=False) as data:
        return {k: str(data[k]) if data[k].dtype.kind == "U" else data[k] for k in data.files}


def relative_error(a: np.ndarray, b: np.ndarray) -> float:
    """``max |a - b| / (|a| + max(1, max |a|))``; inf when shapes or non-finite entries differ."""
    if a.shape != b.shape:
        return math.inf
    fa, fb = np.isfinite(a), np.isfinite(b)
    if not np.array_equal(fa, fb) or not np.array_equal(a[~fa], b[~fb], equal_nan=True):
        return math.inf
    if not fa.any():
        return 0.0
    a, b = a[fa], b[fb]
    floor = max(1.0, float(np.max(np.abs(a))))
    return float(np.max(np.abs(a - b) / (np.abs(a) + floor)))


def compare(a: dict, b: dict, rtol: float = 1e-12, out=sys.stdout) -> int:
    """Compare snapshot ``b`` with the reference ``a``; print the differences; return the
    number of keys that differ or are missing.

    Parameters
    ----------
    a, b : dict
        The reference snapshot and the one checked (see :func:`load`).
    rtol : float
        The largest relative error accepted.
    out : file
        Where to print.

    Returns
    -------
    int
        Keys that differ plus keys found in only one snapshot.
    """
    bad = 0
    for key in sorted(a.keys() & b.keys()):
        x, y = a[key], b[key]
        if isinstance(x, str) or isinstance(y, str):
            if x != y:
                bad += 1
                print(f"{key}: text differs: {str(x)[:100]!r} vs {str(y)[:100]!r}", file=out)
            continue
        err = relative_error(x, y)
        if err > rtol:
            bad += 1
            print(f"{key}: max relative error {err:.3e}", file=out)
    for key in sorted(a.keys() - b.keys()):
        print(f"{key}: only in the first", file=out)
    for key in sorted(b.keys() - a.keys()):
        print(f"{key}: only in the second", file=out)
    missing = len(a.keys() ^ b.keys())
    print(f"{len(a.keys() | b.keys())} keys, {bad + missing} differ", file=out)
    return bad + missing


def main(argv: list[str] | None = None) -> int:
    """The command line: ``snapshot OUT.npz`` or ``compare A.npz B.npz [--rtol R]``."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    snap = sub.add_parser("snapshot", help="compute the outputs and save them")
    snap.add_argument("out", help="the .npz file written")
    cmp = sub.add_parser("compare", help="compare two snapshots key by key")
    cmp.add_argument("a", help="the reference snapshot")
    cmp.add_argument("b", help="the snapshot checked")
    cmp.add_argument(
        "--rtol", type=float, default=1e-12, help="largest relative error accepted (default: 1e-12)"
    )
    args = parser.parse_args(argv)
    if args.command == "snapshot":
        start = time.perf_counter()
        values = snapshot()
        save(values, args.out)
        print(f"{len(values)} keys written to {args.out} in {time.perf_counter() - start:.1f} s")
        return 0
    return 1 if compare(load(args.a), load(args.b), args.rtol) else 0


if __name__ == "__main__":
    sys.exit(main())
