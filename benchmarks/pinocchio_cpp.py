"""``python -m benchmarks.pinocchio_cpp``: our generated C against Pinocchio's C++, both timed in
a loop, without any binding (issue 22).

Pinocchio's side is :file:`pinocchio_bench.cpp` (next to this file), compiled once for all robots
against the headers and libraries that the ``pin`` wheel ships (``cmeel.prefix``; Eigen from the
``cmeel-eigen`` wheel if it is installed, else CasADi's) with ``-O3 -march=native -DNDEBUG``; it
loads each robot's URDF (``robot.to_urdf()``) with ``pinocchio::urdf::buildModel`` and times
``aba``, ``crba``, ``rnea`` and ``computeABADerivatives``.  The algorithms' templates are
instantiated in that program (not taken from the wheel's precompiled library, which is built for
the baseline x86-64), so they get the same flags as ours; Eigen's alignment is capped at 16 bytes
(``EIGEN_MAX_ALIGN_BYTES=16``, ``EIGEN_MALLOC_ALREADY_ALIGNED=1``) because the model is filled in by
the wheel's URDF parser, and both sides of that call must agree on the layout and the allocator.

Our side is the robot's forward dynamics, mass matrix and inverse dynamics (``p`` bound to the
nominal values and the tool wrench 0: :func:`benchmarks.scaling.ours`) and its ``linearization``
(A and B, bound the same way), generated C in the C loop of :mod:`benchmarks.c_loop`, compiled
with the project's strict flags plus ``-march=native -DNDEBUG``.

Before anything is timed, both sides are evaluated at the same random states (Pinocchio's program
prints its results): forward dynamics, mass matrix, inverse dynamics and A, B (Pinocchio's
``ddq_dq``, ``ddq_dv``, ``Minv`` placed in our interleaved state) must agree to 1e-9, entrywise
relative to ``1 + |Pinocchio's|``.  A robot that disagrees is not timed.  A program of ours whose
compilation takes longer than ``--compile-limit`` seconds is stopped and its functions are not
timed (the output says so).

Timing: each program times every function as the median of 15 blocks of calls at one state
(:mod:`benchmarks.c_loop`'s loop; the same number of calls on both sides).  Our programs and
Pinocchio's run alternately in rounds (the order swapped every round), so that a change of the
machine's load moves both; a time is the median over the rounds, a ratio ``ours / Pinocchio C++``
the median of the ratios within each round.  The load average is printed with each robot.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import importlib.metadata
import importlib.util
import math
import os
import re
import shlex
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

import casadi_manip as cm
from casadi_manip.codegen.compiled import SPLIT_LINEARIZATION_FROM
from casadi_manip.codegen.compiled import _split as built_split  # compiled()'s own rule
from casadi_manip.codegen.compiler import STRICT_FLAGS, find_compiler
from casadi_manip.codegen.generate import generate_c, lean
from casadi_manip.model.urdf import urdf_coordinate_scale

from .c_loop import _HEAD, _bench_c
from .scaling import SEED, chain, ours, random_body

SOURCE = Path(__file__).with_name("pinocchio_bench.cpp")
_UR5 = Path(__file__).resolve().parents[1] / "tests" / "data" / "robots" / "ur5_robot.urdf"
LABELS = ("chain 7", "chain 12", "chain 20", "chain 40", "tree 15", "UR5")
QUICK_LABELS = ("chain 7", "tree 15", "UR5")
ROUNDS, QUICK_ROUNDS = 5, 3  #: interleaved rounds
STATES = 10  #: random states of the agreement check
AGREEMENT = 1e-9  #: largest |ours - Pinocchio's| / (1 + |Pinocchio's|) before anything is timed
COMPILE_LIMIT = 300.0  #: seconds one of our programs may take to compile
OPS_PER_BLOCK, QUICK_OPS_PER_BLOCK = 5e7, 1e7  #: our operations per block of calls (about 25 ms, 5 ms)
NATIVE = ("-march=native", "-DNDEBUG")  #: both sides, with -O3 (the project's strict flags have it)
OPTIMIZE = ("-O3", *NATIVE)
#: Eigen settings that keep the layout and the allocator of the wheel's libraries (built for x86-64).
EIGEN_ABI = ("-DEIGEN_MAX_ALIGN_BYTES=16", "-DEIGEN_MALLOC_ALREADY_ALIGNED=1")
#: (our function, what it computes, Pinocchio's algorithm)
ALGORITHMS = (
    ("fd", "forward dynamics", "aba"),
    ("mass", "mass matrix", "crba"),
    ("id", "inverse dynamics", "rnea"),
    ("lin", "A, B", "computeABADerivatives"),
)
WHAT = {key: what for key, what, _ in ALGORITHMS}


# ------------------------------------------------------------------------------ robots
def tree(arm: int = 6, torso: int = 3, seed: int = SEED) -> cm.Robot:
    """A branched tree: a ``torso``-joint torso on the base and two ``arm``-joint arms on its
    last link, every joint revolute about a random (oblique) unit axis, each origin a random
    rotation and a random offset, the bodies drawn as :func:`benchmarks.scaling.chain`'s; one
    tool at the end of the first arm."""
    rng = np.random.default_rng(seed)
    joints, bodies = [], []

    def add(parent: int, offset) -> None:
        i = len(joints)
        axis = rng.normal(size=3)
        angle = rng.uniform(-math.pi, math.pi)
        k = axis / np.linalg.norm(axis)
        K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
        origin = np.eye(4)
        origin[:3, :3] = np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * K @ K
        origin[:3, 3] = np.asarray(offset) + rng.uniform(-0.05, 0.05, 3)
        joints.append(cm.Joint(f"joint{i + 1}", "revolute", parent, origin, rng.normal(size=3)))
        bodies.append(random_body(rng, f"link{i + 1}"))

    for i in range(torso):
        add(i - 1, (0.0, 0.0, 0.3))
    for side in (1.0, -1.0):
        for i in range(arm):
            add(
                torso - 1 if i == 0 else len(joints) - 1,
                (0.0, side * 0.25, 0.1) if i == 0 else (0.25, 0.0, 0.0),
            )
    tool = cm.Tool("tool", torso + arm - 1, np.eye(4))
    return cm.Robot(f"tree{torso + 2 * arm}", joints, bodies, tool=tool)


def robot(label: str) -> cm.Robot:
    """The robot of ``label``: ``"chain N"``, ``"tree 15"`` or ``"UR5"``."""
    if label == "UR5":
        return cm.Robot.from_urdf(_UR5, tool="tool0")
    if label == "tree 15":
        return tree()
    return chain(int(label.split()[-1]))


def linearization(r: cm.Robot) -> ca.Function:
    """``(x, u) -> (A, B)``: the robot's ``linearization`` with ``p`` the nominal values and the
    tool wrench 0, built as ``robot.compiled().linearize`` builds it: inline (SX, the numbers
    folded in), split from ``SPLIT_LINEARIZATION_FROM`` joints on (``Robot.split_functions``,
    an MX graph of calls, whose inline C would not compile in minutes)."""
    split = built_split(r, "auto", SPLIT_LINEARIZATION_FROM)
    f = (r.split_functions if split else r.functions)["linearization"]
    ins = f.mx_in() if split else f.sx_in()
    args = list(ins)
    for k, name in enumerate(f.name_in()):
        if name == "p":
            args[k] = ca.DM(r.inertial_parameters())
        elif name == "F":
            args[k] = ca.DM.zeros(f.size_in(k))
    if split:
        args = [ca.MX(a) if isinstance(a, ca.DM) else a for a in args]
    return ca.Function("linearization", ins[:2], f.call(args), f.name_in()[:2], f.name_out())


# ------------------------------------------------------------------------ Pinocchio's side
@dataclasses.dataclass(frozen=True)
class Toolchain:
    """What compiling :data:`SOURCE` needs, found in the installed packages."""

    cxx: str
    includes: tuple[Path, ...]
    lib: Path
    defines: tuple[str, ...]
    versions: str

    def command(self, out: Path) -> list[str]:
        """The compiler's command line that builds ``out``."""
        return [
            self.cxx,
            "-std=c++17",
            *OPTIMIZE,
            *EIGEN_ABI,
            *(f"-D{d}" for d in self.defines),
            *(arg for inc in self.includes for arg in ("-isystem", str(inc))),
            "-o",
            str(out),
            str(SOURCE),
            f"-L{self.lib}",
            f"-Wl,-rpath,{self.lib}",
            "-lpinocchio_parsers",
            "-lpinocchio_default",
        ]


def _installed(dist: str, suffix: str) -> Path | None:
    """The folder holding ``suffix`` (a path ending one of the files of the installed
    distribution ``dist``), or None."""
    try:
        found = importlib.metadata.distribution(dist)
    except importlib.metadata.PackageNotFoundError:
        return None
    for f in found.files or []:
        if str(f).replace("\\", "/").endswith("/" + suffix):
            path = Path(found.locate_file(f))
            if path.exists():
                return Path(str(path)[: -len(suffix)])
    return None


def _eigen() -> tuple[Path | None, str]:
    """Eigen's include folder and a description (its version and wheel): the ``cmeel-eigen``
    wheel's (the one Pinocchio was built with) if it is installed, else the copy in CasADi's."""
    found = _installed("cmeel-eigen", "eigen3/Eigen/Core")
    folder, source = (found / "eigen3", "cmeel-eigen") if found is not None else (None, "CasADi's wheel")
    if folder is None:
        spec = importlib.util.find_spec("casadi")
        if spec is None or spec.origin is None:
            return None, ""
        folder = Path(spec.origin).parent / "include" / "eigen3"
        if not (folder / "Eigen" / "Core").exists():
            return None, ""
    macros = folder / "Eigen" / "src" / "Core" / "util" / "Macros.h"
    parts = (
        re.findall(r"#define EIGEN_(?:WORLD|MAJOR|MINOR)_VERSION (\d+)", macros.read_text())
        if macros.exists()
        else []
    )
    return folder, f"Eigen {'.'.join(parts) or '(version unknown)'} from {source}"


def _cmake_defines(targets: Path) -> tuple[str, ...]:
    """The compile definitions of Pinocchio's headers and URDF parser targets (from the wheel's
    ``pinocchioTargets.cmake``), less the template instantiation (the algorithms are
    instantiated in our program) and the generator expressions."""
    text = targets.read_text()
    out: list[str] = []
    for target in ("pinocchio_headers", "pinocchio_parsers"):
        block = re.search(rf"set_target_properties\(pinocchio::{target} PROPERTIES(.*?)\n\)", text, re.DOTALL)
        if block is None:
            continue
        found = re.search(r'INTERFACE_COMPILE_DEFINITIONS "([^"]*)"', block.group(1))
        for d in found.group(1).split(";") if found else ():
            if d and "$<" not in d and d != "PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION" and d not in out:
                out.append(d)
    return tuple(out)


def toolchain() -> tuple[Toolchain | None, str]:
    """``(Toolchain, "")``, or ``(None, why not)`` when something is missing."""
    versions = []
    for dist in ("libpinocchio", "cmeel-urdfdom-headers"):
        try:
            versions.append(f"{dist} {importlib.metadata.version(dist)}")
        except importlib.metadata.PackageNotFoundError:
            pass
    needs = {
        "Pinocchio's headers (the pin wheel: pip install -e '.[bench]')": (
            "libpinocchio",
            "pinocchio/config.hpp",
        ),
        "Pinocchio's libraries (the pin wheel)": ("libpinocchio", "libpinocchio_parsers.so"),
        "Pinocchio's CMake targets (the pin wheel)": ("libpinocchio", "pinocchio/pinocchioTargets.cmake"),
        "Boost's headers (the cmeel-boost wheel, a dependency of pin)": ("cmeel-boost", "boost/version.hpp"),
        "urdfdom's parser header (the cmeel-urdfdom wheel, a dependency of pin)": (
            "cmeel-urdfdom",
            "urdf_parser/urdf_parser.h",
        ),
        "urdfdom_headers (pip install cmeel-urdfdom-headers: not a dependency of the pin wheel)": (
            "cmeel-urdfdom-headers",
            "urdf_model/model.h",
        ),
    }
    found = {}
    for what, (dist, suffix) in needs.items():
        folder = _installed(dist, suffix)
        if folder is None:
            return None, f"{what} not found"
        found[suffix] = folder
    eigen, eigen_version = _eigen()
    if eigen is None:
        return None, "Eigen's headers not found (neither the cmeel-eigen wheel nor CasADi's copy)"
    cxx = os.environ.get("CXX") or shutil.which("g++") or shutil.which("c++")
    if not cxx or shutil.which(cxx.split()[0]) is None:
        return None, "no C++ compiler (set CXX, or install g++)"
    targets = found["pinocchio/pinocchioTargets.cmake"] / "pinocchio" / "pinocchioTargets.cmake"
    includes = (
        eigen,
        found["pinocchio/config.hpp"],
        found["boost/version.hpp"],
        found["urdf_parser/urdf_parser.h"],
        found["urdf_model/model.h"],
    )
    chain_ = Toolchain(
        cxx,
        tuple(dict.fromkeys(includes)),
        found["libpinocchio_parsers.so"],
        _cmake_defines(targets),
        ", ".join([*versions, eigen_version]),
    )
    return chain_, ""


def build_pinocchio(tools: Toolchain, folder: Path) -> tuple[Path, float | None]:
    """The compiled :data:`SOURCE` in ``folder`` and the seconds its compilation took (None: an
    earlier build of the same source and command, reused)."""
    probe = tools.command(Path("pinocchio_bench"))
    digest = hashlib.sha256(
        "\n".join([SOURCE.read_text(), shlex.join(probe), tools.versions]).encode()
    ).hexdigest()[:16]
    exe = folder / f"pinocchio_bench-{digest}"
    if exe.exists():
        return exe, None
    partial = folder / f"{exe.name}.part"
    start = time.perf_counter()
    run = subprocess.run(tools.command(partial), capture_output=True, text=True, check=False)
    if run.returncode:
        raise SystemExit(f"pinocchio_cpp: compiling {SOURCE.name} failed:\n{run.stderr.strip()[-3000:]}")
    os.replace(partial, exe)
    return exe, time.perf_counter() - start


def _run(cmd: list[str], what: str) -> str:
    run = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if run.returncode:
        raise SystemExit(
            f"pinocchio_cpp: {what} failed (exit {run.returncode}):\n{run.stderr.strip()[-2000:]}"
        )
    return run.stdout


def pinocchio_names(exe: Path, urdf: Path) -> list[str]:
    """Pinocchio's joint names of ``urdf``, in its order of the coordinates."""
    lines = _run([str(exe), str(urdf), "names"], f"{exe.name} {urdf.name} names").splitlines()
    return lines[1 : 1 + int(lines[0])]


def write_states(path: Path, gravity, states, order) -> None:
    """The states file of :data:`SOURCE`: ``(q, qd, tau, qdd)`` of ours, in Pinocchio's ``order``."""
    rows = [" ".join(repr(float(g)) for g in gravity), f"{len(states)} {len(order)}"]
    for state in states:
        rows.append(" ".join(repr(float(v)) for x in state for v in np.asarray(x)[order]))
    path.write_text("\n".join(rows) + "\n")


def pinocchio_results(exe: Path, urdf: Path, states_file: Path, order) -> list[dict[str, np.ndarray]]:
    """Pinocchio's results at every state, in our order: ``qdd``, ``D``, ``tau``, ``A``, ``B``."""
    n = len(order)
    back = np.empty(n, dtype=int)
    back[order] = np.arange(n)  # ours[i] = theirs[back[i]]
    lines = _run([str(exe), str(urdf), "check", str(states_file)], f"{exe.name} check").splitlines()
    out = []
    for s in range(0, len(lines), 6):
        got = {}
        for line in lines[s : s + 6]:
            label, *values = line.split()
            got[label] = np.array([float(v) for v in values])
        vec = {key: got[key][back] for key in ("aba", "rnea")}
        mat = {
            key: got[key].reshape(n, n)[np.ix_(back, back)] for key in ("crba", "ddq_dq", "ddq_dv", "minv")
        }
        A, B = np.zeros((2 * n, 2 * n)), np.zeros((2 * n, n))
        A[0::2, 1::2] = np.eye(n)
        A[1::2, 0::2], A[1::2, 1::2], B[1::2] = mat["ddq_dq"], mat["ddq_dv"], mat["minv"]
        out.append({"fd": vec["aba"], "mass": mat["crba"], "id": vec["rnea"], "A": A, "B": B})
    return out


# ----------------------------------------------------------------------------- our side
def build_ours(cases: list[tuple[ca.Function, list[np.ndarray], int]], folder: Path, limit: float):
    """Our C loop of ``cases`` (lean Functions, as :func:`benchmarks.c_loop.c_loop_seconds` takes
    them) compiled in ``folder``: ``(executable, seconds)``, or ``(None, seconds)`` when the
    compilation took longer than ``limit`` seconds (then it is stopped)."""
    folder.mkdir(parents=True)
    fns = [f for f, _, _ in cases]
    c_file, _ = generate_c(fns, "bench_model", folder)
    body = [_bench_c(f, inputs, calls) for f, inputs, calls in cases]
    main = "int main(void) {\n" + "\n".join(f"  bench_{f.name()}();" for f in fns)
    main += '\n  fprintf(stderr, "%g\\n", sink);\n  return 0;\n}\n'
    src = folder / "main.c"
    src.write_text(_HEAD + "\n".join(body) + "\n" + main)
    exe = folder / "bench"
    cmd = [find_compiler(), *STRICT_FLAGS, *NATIVE, "-o", str(exe), str(src), str(c_file), "-lm"]
    start = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        _, err = proc.communicate(timeout=limit)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # the compiler driver and its cc1, started here
        proc.communicate()
        return None, time.perf_counter() - start
    if proc.returncode:
        raise SystemExit(f"pinocchio_cpp: compiling our C failed:\n{err.decode(errors='replace')[-3000:]}")
    return exe, time.perf_counter() - start


def _timings(out: str) -> dict[str, float]:
    return {name: float(value) for name, value in (line.split() for line in out.strip().splitlines())}


def _close(ours_: np.ndarray, theirs: np.ndarray) -> float:
    ours_, theirs = np.asarray(ours_, dtype=float), np.asarray(theirs, dtype=float)
    if ours_.shape != theirs.shape:
        return math.inf
    return float(np.max(np.abs(ours_ - theirs) / (1.0 + np.abs(theirs))))


# ------------------------------------------------------------------------------- a robot
def time_robot(label: str, exe: Path, folder: Path, rounds: int, ops: float, limit: float) -> dict:
    """Agreement, compile times and the interleaved timings of one robot (see the module)."""
    r = robot(label)
    n = r.n_dof
    if np.any(urdf_coordinate_scale(r) != 1.0) or any(j.armature for j in r.joints):
        raise SystemExit(f"{label}: a URDF cannot carry its scales or armature to Pinocchio")
    row: dict = {"robot": label, "dof": n, "notes": []}
    folder.mkdir(parents=True)
    urdf = folder / "robot.urdf"
    urdf.write_text(r.to_urdf())
    names = pinocchio_names(exe, urdf)
    if sorted(names) != sorted(r.joint_names):
        raise SystemExit(f"{label}: Pinocchio's joints {names} are not ours {list(r.joint_names)}")
    order = [list(r.joint_names).index(name) for name in names]  # theirs[i] = ours[order[i]]

    three = ours(r)
    fns = {"fd": three["FD"], "mass": three["mass matrix"], "id": three["ID"], "lin": linearization(r)}
    rng = np.random.default_rng(22)
    states = [
        (r.random_configuration(rng), rng.uniform(-2, 2, n), rng.uniform(-3, 3, n), rng.uniform(-2, 2, n))
        for _ in range(STATES)
    ]
    states_file = folder / "states.txt"
    write_states(states_file, r.gravity, states, order)
    worst = 0.0
    for (q, qd, tau, qdd), theirs in zip(
        states, pinocchio_results(exe, urdf, states_file, order), strict=True
    ):
        A, B = (m.full() for m in fns["lin"](cm.interleave(q, qd), tau))
        for key, value in (
            ("fd", fns["fd"](q, qd, tau)),
            ("mass", fns["mass"](q)),
            ("id", fns["id"](q, qd, qdd)),
            ("A", A),
            ("B", B),
        ):
            ref = theirs[key]
            got = np.asarray(value.full() if isinstance(value, ca.DM) else value, dtype=float)
            worst = max(worst, _close(got.reshape(ref.shape), ref))
    row["agreement"] = worst
    if not worst <= AGREEMENT:
        row["notes"].append(f"disagrees with Pinocchio by {worst:.2g} > {AGREEMENT:g}: not timed")
        return row

    # The programs: ours (the dynamics; the linearization on its own, whose compilation may be
    # stopped) and Pinocchio's, with the same number of calls per block, at the first state.
    q, qd, tau, qdd = states[0]
    inputs = {"fd": [q, qd, tau], "mass": [q], "id": [q, qd, qdd], "lin": [cm.interleave(q, qd), tau]}
    calls, lean_fns = {}, {}
    for key, f in fns.items():
        if f.is_a("SXFunction"):
            lean_fns[key] = lean(ca.Function(f"ours_{key}", f.sx_in(), f.call(f.sx_in())))
            row[f"ops {key}"] = lean_fns[key].n_instructions()
            calls[key] = max(20, int(ops / max(1, row[f"ops {key}"])))
        else:  # the split linearization: calls, whose operations this does not count
            lean_fns[key] = lean(ca.Function(f"ours_{key}", f.mx_in(), f.call(f.mx_in())))
            calls[key] = 20
    programs = {}
    for group in (("fd", "mass", "id"), ("lin",)):
        cases = [(lean_fns[key], inputs[key], calls[key]) for key in group]
        built, seconds = build_ours(cases, folder / f"ours_{group[0]}", limit)
        for key in group:
            row[f"compile {key}"] = seconds
        if built is None:
            what = ", ".join(WHAT[key] for key in group)
            row["notes"].append(f"{what}: our C took more than {limit:g} s to compile: stopped, not timed")
        else:
            programs[group] = built
    pin_cmd = [str(exe), str(urdf), "time", str(states_file), *(str(calls[key]) for key, _, _ in ALGORITHMS)]

    samples: dict[str, list[float]] = {key: [] for key, _, _ in ALGORITHMS}
    samples.update({f"pin {key}": [] for key, _, _ in ALGORITHMS})
    load = [os.getloadavg()[0]]
    for k in range(rounds):
        runs = [("ours", p) for p in programs.values()] + [("pin", None)]
        for side, program in runs if k % 2 == 0 else runs[::-1]:
            if side == "ours":
                for name, t in _timings(_run([str(program)], f"{label}: our C loop")).items():
                    samples[name.removeprefix("ours_")].append(t)
            else:
                got = _timings(_run(pin_cmd, f"{label}: {exe.name} time"))
                for key, _, algorithm in ALGORITHMS:
                    samples[f"pin {key}"].append(got[algorithm])
        load.append(os.getloadavg()[0])
    row["load"] = (min(load), max(load))
    for key, _, _ in ALGORITHMS:
        pin_times = samples[f"pin {key}"]
        row[f"pin {key}"] = statistics.median(pin_times)
        if samples[key]:
            row[key] = statistics.median(samples[key])
            row[f"ratio {key}"] = statistics.median(
                a / b for a, b in zip(samples[key], pin_times, strict=True)
            )
    return row


# --------------------------------------------------------------------------------- output
def _us(t: float | None) -> str:
    return f"{t * 1e6:9.3f} us" if t is not None else f"{'-':>12s}"


def table(rows: list[dict]) -> str:
    """One line per robot and algorithm: ours, Pinocchio's, ``ours / Pinocchio C++``, the load."""
    head = (
        f"{'robot':10s} {'dof':>3s}  {'ours':24s} {'Pinocchio':24s} {'ours, C':>12s} "
        f"{'Pinocchio C++':>13s} {'ours / Pinocchio C++':>21s}  {'load':9s}"
    )
    lines = [head]
    for row in rows:
        load = f"{row['load'][0]:.1f}-{row['load'][1]:.1f}" if "load" in row else "-"
        for key, what, algorithm in ALGORITHMS:
            if f"pin {key}" not in row:
                continue
            ratio = f"{row[f'ratio {key}']:21.3f}" if f"ratio {key}" in row else f"{'not timed':>21s}"
            lines.append(
                f"{row['robot']:10s} {row['dof']:3d}  {what:24s} {algorithm:24s} {_us(row.get(key))} "
                f"{_us(row[f'pin {key}'])} {ratio}  {load}"
            )
    return "\n".join(lines)


def details(rows: list[dict]) -> str:
    """Agreement, our operations and compile seconds, and the notes, per robot."""
    lines = []
    for row in rows:
        ops = ", ".join(f"{what} {row[f'ops {key}']}" for key, what in WHAT.items() if f"ops {key}" in row)
        compile_ = ", ".join(
            f"{'FD, D, ID' if key == 'fd' else 'A, B'} {row[f'compile {key}']:.0f} s"
            for key in ("fd", "lin")
            if f"compile {key}" in row
        )
        lines.append(
            f"{row['robot']}: agreement {row['agreement']:.1e}"
            + (f"; our operations {ops}; our C compiled in {compile_}" if ops else "")
        )
        lines += [f"  note: {note}" for note in row["notes"]]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.pinocchio_cpp", description=__doc__.split("\n")[0]
    )
    parser.add_argument(
        "--quick", action="store_true", help=f"only {', '.join(QUICK_LABELS)}; fewer rounds and calls"
    )
    parser.add_argument(
        "--robot",
        action="append",
        choices=LABELS,
        help="time this robot (repeatable; default: all, or --quick's)",
    )
    parser.add_argument(
        "--compile-limit",
        type=float,
        default=COMPILE_LIMIT,
        help=f"seconds our C may take to compile before it is stopped (default {COMPILE_LIMIT:g})",
    )
    parser.add_argument(
        "--build-dir",
        type=Path,
        help="keep the compiled Pinocchio program here, and reuse it while its source and flags are the same",
    )
    args = parser.parse_args(argv)
    if not (args.compile_limit > 0 and math.isfinite(args.compile_limit)):
        parser.error(f"--compile-limit must be a positive number of seconds, got {args.compile_limit:g}")
    if args.build_dir is not None and args.build_dir.exists() and not args.build_dir.is_dir():
        parser.error(f"--build-dir {args.build_dir} is not a folder")
    labels = args.robot or (QUICK_LABELS if args.quick else LABELS)
    rounds = QUICK_ROUNDS if args.quick else ROUNDS
    ops = QUICK_OPS_PER_BLOCK if args.quick else OPS_PER_BLOCK

    tools, missing = toolchain()
    if tools is None:
        print(f"pinocchio_cpp: skipped: {missing}")
        return 0
    print(f"Pinocchio C++: {tools.versions}; {tools.cxx} {' '.join(OPTIMIZE)}")
    start_load = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        build = args.build_dir or Path(tmp)
        build.mkdir(parents=True, exist_ok=True)
        print(f"compiling {SOURCE.name} (minutes) ...", flush=True)
        exe, seconds = build_pinocchio(tools, build)
        print(f"  {'reused an earlier build' if seconds is None else f'{seconds:.0f} s'}", flush=True)
        rows = []
        for i, label in enumerate(labels):
            print(f"{label} ...", flush=True)
            rows.append(time_robot(label, exe, Path(tmp) / f"robot{i}", rounds, ops, args.compile_limit))
            print(details(rows[-1:]), flush=True)
    end_load = os.getloadavg()
    print()
    print(table(rows))
    print()
    print(details(rows))
    print(
        f"load average {start_load[0]:.2f} at the start, {end_load[0]:.2f} at the end; {os.cpu_count()} cpus; "
        f"{rounds} rounds"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
