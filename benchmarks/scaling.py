"""How the dynamics scale with the number of joints (issue 10): operation counts, C time
and compile time of casadi-manip against casadi_kin_dyn (Pinocchio's algorithms on
CasADi SX) and Pinocchio's C++ ``aba``, on serial chains of 2 to 20 joints, the paper's
robot and the UR5.

Every ratio here is ``ours / baseline`` (below 1: fewer operations, less time), the
baseline measured in the same run.  casadi_kin_dyn lives in an environment of its own
(its wheel brings its own CasADi): :mod:`benchmarks.ckd_export` runs there, with the
python given by ``--ckd-python`` or ``$CKD_PYTHON``, and hands its Functions over
serialized; without it the casadi_kin_dyn rows are left out, with a note.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np

import casadi_manip as cm
from casadi_manip.codegen.fastcall import Method, build_fast_module
from casadi_manip.model.tree import Body, Joint, transform
from casadi_manip.model.urdf import urdf_coordinate_scale, urdf_joint_names

from .c_loop import c_loop_seconds
from .timing import per_call_seconds

SUITE = "scaling"
SIZES = tuple(range(2, 21))  #: joints of the serial chains
TIMED = (4, 7, 12, 20)  #: chains timed in C and against Pinocchio (each costs a compilation)
OBLIQUE = (7, 20)  #: joints of the chains on random axes (operation counts only)
COMPILED = (7, 20)  #: chains whose ``robot.compiled()`` is timed from a cold cache
FIT = (8, 21)  #: degrees of freedom of the growth-exponent fit (both ends included; the chains go to 20)
SEED = 10
ROUNDS = 5  #: interleaved rounds of the C loops (each a median of 15 repeats)
AGREEMENT = 1e-9  #: largest relative difference to the baselines before anything is timed
_REPO = Path(__file__).resolve().parents[1]

#: (our Function, casadi_kin_dyn's) for the operation counts: forward and inverse dynamics, mass matrix.
PAIRS = (("FD", "aba"), ("ID", "rnea"), ("mass matrix", "crba"))


@dataclasses.dataclass(frozen=True)
class Target:
    """A target of the issue: ``value`` (or ``ratio``) at most (or at least) ``bound``."""

    bound: float
    on: str = "value"
    at_most: bool = True
    text: str = ""

    def met(self, value: float, ratio: float | None) -> bool | None:
        x = value if self.on == "value" else ratio
        if x is None or not math.isfinite(x):
            return None
        return x <= self.bound if self.at_most else x >= self.bound

    def describe(self) -> str:
        return self.text or f"{'<=' if self.at_most else '>='} {self.bound:g}"


# ------------------------------------------------------------------------------ robots
def random_body(rng: np.random.Generator, name: str) -> Body:
    """A random physical body: mass in [0.5, 3] kg, centre of mass in a 0.3-m cube, inertia
    ``tr(S) 1 - S`` about it with ``S = A A^T`` random positive semidefinite (principal moments
    ``s_j + s_k``: the triangle inequality holds)."""
    A = 0.15 * rng.normal(size=(3, 3))
    S = A @ A.T
    return Body(name, float(rng.uniform(0.5, 3.0)), rng.uniform(-0.15, 0.15, 3), np.trace(S) * np.eye(3) - S)


def chain(n: int, seed: int = SEED) -> cm.Robot:
    """A serial chain of ``n`` revolute joints: standard DH ``a = 0.3``, ``d = 0.1``,
    ``alpha = +pi/2, -pi/2, ...``, random physical bodies (chain ``n`` is the first ``n``
    links of chain ``n + 1``): mass in [0.5, 3] kg, centre of mass in a 0.3-m cube,
    inertia ``tr(S) 1 - S`` about it with ``S = A A^T`` random positive semidefinite
    (principal moments ``s_j + s_k``: the triangle inequality holds)."""
    rng = np.random.default_rng(seed)
    bodies = [random_body(rng, f"link{i + 1}") for i in range(n)]
    rows = [{"a": 0.3, "alpha": math.pi / 2 if i % 2 == 0 else -math.pi / 2, "d": 0.1} for i in range(n)]
    return cm.Robot.from_dh(rows, bodies=bodies, name=f"chain{n}")


def oblique(n: int, seed: int = 1) -> cm.Robot:
    """A serial chain of ``n`` revolute joints about random unit axes, each placed at a random
    offset in a 0.4-m cube with no rotation, with :func:`random_body` bodies: no entry of a
    joint's rotation is constant, the case where the recursions fold the fewest zeros."""
    rng = np.random.default_rng(seed)
    joints, bodies = [], []
    for i in range(n):
        axis = rng.normal(size=3)
        joints.append(
            Joint(
                f"j{i}",
                "revolute",
                i - 1,
                transform(p=rng.uniform(-0.2, 0.2, 3)),
                axis / np.linalg.norm(axis),
            )
        )
        bodies.append(random_body(rng, f"l{i}"))
    return cm.Robot(f"oblique{n}", joints, bodies)


def _oblique_label(n: int) -> str:
    return f"oblique {n} (random axes)"


def paper_robot() -> cm.Robot:
    """The paper's robot (``MobileManipulator("consistent").robot``) without the wheels'
    armature on the rail: a URDF cannot carry it to casadi_kin_dyn (it adds one
    operation per evaluation to ours)."""
    r = cm.MobileManipulator("consistent").robot
    joints = [dataclasses.replace(j, armature=0.0) for j in r.joints]
    return cm.Robot(r.name, joints, r.bodies, r.tool, r.gravity, r.base)


def robots(sizes=SIZES) -> dict[str, cm.Robot]:
    """``label -> Robot``: the chains, the paper's robot, the UR5 and the chains on random axes."""
    out = {f"chain {n}": chain(n) for n in sizes}
    out["paper (4 dof)"] = paper_robot()
    out["UR5 (6 dof)"] = cm.Robot.from_urdf(
        _REPO / "tests" / "data" / "robots" / "ur5_robot.urdf", tool="tool0"
    )
    out.update({_oblique_label(n): oblique(n) for n in OBLIQUE})
    return out


# --------------------------------------------------------------------------- functions
def n_ops(f: ca.Function) -> int:
    """Operations of ``f`` after common-subexpression elimination."""
    return ca.Function(f.name(), f.sx_in(), f.call(f.sx_in()), {"cse": True}).n_instructions()


def ours(robot: cm.Robot, bound: bool = True, wrench: bool = False) -> dict[str, ca.Function]:
    """Our FD ``(q, qd, tau)``, ID ``(q, qd, qdd)`` and mass matrix ``(q)``: with ``p``
    the nominal numbers (as deployed) or symbolic (then the last input), the wrench 0
    (the problem casadi_kin_dyn solves) or an input after the others."""
    p0 = ca.DM(robot.inertial_parameters())
    out = {}
    for label, name in (
        ("FD", "forward_dynamics"),
        ("ID", "inverse_dynamics"),
        ("mass matrix", "mass_matrix"),
    ):
        f = robot.functions[name]
        ins = f.sx_in()
        args, keep = list(ins), []
        for k, arg in enumerate(f.name_in()):
            if arg == "p" and bound:
                args[k] = p0
            elif arg == "F" and not wrench:
                args[k] = ca.DM.zeros(6)
            else:
                keep.append(k)
        out[label] = ca.Function(
            name, [ins[k] for k in keep], f.call(args), [f.name_in(k) for k in keep], f.name_out()
        )
    return out


def ckd_python(option: str | None) -> str | None:
    """The python of casadi_kin_dyn's environment: ``option``, else ``$CKD_PYTHON``."""
    return option or os.environ.get("CKD_PYTHON") or None


def ckd_functions(python: str, urdfs: dict[str, str], folder: Path) -> tuple[dict, dict]:
    """casadi_kin_dyn's ``aba``, ``rnea``, ``crba`` of each URDF (``label -> text``),
    exported by :mod:`benchmarks.ckd_export` in its own environment; ``(functions,
    report)`` with ``functions[label][name]`` a deserialized Function."""
    stems = {label: f"robot{i}" for i, label in enumerate(urdfs)}
    files = []
    for label, text in urdfs.items():
        path = folder / f"{stems[label]}.urdf"
        path.write_text(text)
        files.append(str(path))
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    run = subprocess.run(
        [python, str(Path(__file__).with_name("ckd_export.py")), str(folder / "ckd"), *files],
        capture_output=True,
        text=True,
        env=env,
        cwd=folder,
        check=False,
    )
    if run.returncode:
        raise RuntimeError(f"ckd_export.py failed ({python}):\n{run.stderr.strip()[-2000:]}")
    report = json.loads(run.stdout.strip().splitlines()[-1])
    functions = {
        label: {
            name: ca.Function.deserialize((folder / "ckd" / f"{stem}.{name}.casadi").read_text())
            for name in ("aba", "rnea", "crba")
        }
        for label, stem in stems.items()
    }
    report["robots"] = {label: report["robots"][stems[label]] for label in urdfs}
    return functions, report


def _states(robot: cm.Robot, rng: np.random.Generator, k: int = 50):
    for _ in range(k):
        yield robot.random_configuration(rng), rng.normal(size=robot.n_dof), rng.normal(size=robot.n_dof)


def _rel(x, ref) -> float:
    x, ref = np.asarray(x, dtype=float), np.asarray(ref, dtype=float)
    return float(np.abs(x - ref).max() / max(1.0, np.abs(ref).max()))


def ckd_agreement(robot: cm.Robot, fns: dict[str, ca.Function], joint_names) -> float:
    """Largest relative difference of casadi_kin_dyn's aba, rnea and crba from our forward
    and inverse dynamics and mass matrix at random states (URDF coordinates ``x = s q``)."""
    if list(joint_names) != list(urdf_joint_names(robot)) or list(joint_names) != list(robot.joint_names):
        raise SystemExit(
            f"{robot.name}: casadi_kin_dyn's joints {joint_names} are not ours {robot.joint_names}"
        )
    s = urdf_coordinate_scale(robot)
    worst = 0.0
    for q, qd, u in _states(robot, np.random.default_rng(3)):
        qdd = robot.forward_dynamics(q, qd, u)
        worst = max(worst, _rel(fns["aba"](s * q, s * qd, u / s).full().ravel() / s, qdd))
        tau = robot.inverse_dynamics(q, qd, u)
        worst = max(worst, _rel(s * fns["rnea"](s * q, s * qd, s * u).full().ravel(), tau))
        D = fns["crba"](s * q).full()
        worst = max(worst, _rel(s[:, None] * D * s[None, :], robot.mass_matrix(q)))
    return worst


def pinocchio_model(robot: cm.Robot):
    """Pinocchio's model and data of ``robot`` (scale 1 and no armature), from its URDF."""
    import pinocchio

    if np.any(urdf_coordinate_scale(robot) != 1.0) or any(j.armature for j in robot.joints):
        raise ValueError("pinocchio_model: a robot with unit scales and no armature")
    model = pinocchio.buildModelFromXML(robot.to_urdf())
    model.gravity.linear = np.asarray(robot.gravity, dtype=float)
    return model, model.createData()


def _pinocchio_available() -> bool:
    try:
        import pinocchio  # noqa: F401
    except ImportError:
        return False
    return True


def growth_exponent(sizes, counts) -> float:
    """Slope of ``log ops`` against ``log n``: ops ~ n^slope."""
    return float(np.polyfit(np.log(np.asarray(sizes, float)), np.log(np.asarray(counts, float)), 1)[0])


# ----------------------------------------------------------------------- compile time
def compile_child(n: int) -> None:
    """In a fresh process with an empty ``$CASADI_MANIP_CACHE``: print the seconds of
    ``chain(n).compiled()``."""
    import time

    robot = chain(n)
    start = time.perf_counter()
    robot.compiled()
    print(f"{time.perf_counter() - start:.6f}")


def compile_seconds(n: int, repeats: int) -> float:
    """Median seconds of ``chain(n).compiled()`` from a cold cache, each in its own process."""
    samples = []
    code = "import sys; from benchmarks.scaling import compile_child; compile_child(int(sys.argv[1]))"
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, CASADI_MANIP_CACHE=cache)
            run = subprocess.run(
                [sys.executable, "-c", code, str(n)],
                env=env,
                cwd=_REPO,
                capture_output=True,
                text=True,
                check=True,
            )
        samples.append(float(run.stdout.strip().splitlines()[-1]))
    return statistics.median(samples)


# ------------------------------------------------------------------------------- suite
def _label(n: int) -> str:
    return f"chain {n}"


def _fit_sizes() -> list[int]:
    return [n for n in SIZES if FIT[0] <= n <= FIT[1]]


def _fit_label() -> str:
    fit = _fit_sizes()
    return f"chains {fit[0]}-{fit[-1]} dof"


def targets(sizes=SIZES, labels=None) -> dict[tuple[str, str], Target]:
    """The issue's targets, keyed like the rows: ``(suite, case) -> Target``."""
    labels = (
        list(labels)
        if labels is not None
        else [_label(n) for n in sizes]
        + ["paper (4 dof)", "UR5 (6 dof)"]
        + [_oblique_label(n) for n in OBLIQUE]
    )
    out = {}
    for label in labels:
        for ours_name, ckd_name in PAIRS:
            out[(SUITE, f"{label}: {ours_name} ops, p bound")] = Target(
                1.0, "ratio", True, f"<= casadi_kin_dyn {ckd_name}"
            )
    for ours_name, ckd_name in PAIRS:
        for where in ("", ", chains"):
            out[(SUITE, f"worst {ours_name} ops / casadi_kin_dyn {ckd_name}, p bound{where}")] = Target(
                1.0, text="<= 1"
            )
    out[(SUITE, f"FD ops growth exponent, p bound, {_fit_label()}")] = Target(1.3)
    for n in TIMED:
        out[(SUITE, f"{_label(n)}: FD C loop, p bound")] = Target(1.0, "ratio", True, "<= casadi_kin_dyn aba")
        if n >= 7:
            out[(SUITE, f"{_label(n)}: FD C loop vs Pinocchio aba")] = Target(
                0.5, "ratio", True, "<= 0.5 Pinocchio (2x faster)"
            )
    for n, bound in ((7, 5.0), (20, 30.0)):
        out[(SUITE, f"{_label(n)}: robot.compiled(), cold cache")] = Target(bound, text=f"<= {bound:g} s")
    return out


def run(rows: list, quick: bool, ckd: str | None = None, notes: list | None = None) -> None:
    """Append the rows of the scaling suite to ``rows``."""
    notes = [] if notes is None else notes
    models = robots()
    ops_ckd: dict[str, dict[str, int]] = {}
    ckd_fns: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        if ckd is not None and shutil.which(ckd) is None:
            notes.append(
                f"scaling: casadi_kin_dyn rows skipped: {ckd!r} (--ckd-python or CKD_PYTHON) is not an "
                "executable"
            )
            ckd = None
        elif ckd is None:
            notes.append(
                "scaling: casadi_kin_dyn rows skipped: give its environment's python with --ckd-python "
                "PATH or CKD_PYTHON"
            )
        else:
            ckd_fns, report = ckd_functions(
                ckd, {label: r.to_urdf() for label, r in models.items()}, Path(tmp)
            )
            notes.append(f"scaling: casadi_kin_dyn {report['casadi_kin_dyn']} on CasADi {report['casadi']}")
            for label, r in models.items():
                worst = ckd_agreement(r, ckd_fns[label], report["robots"][label]["joint_names"])
                rows.append(
                    (
                        SUITE,
                        f"{label}: casadi_kin_dyn vs ours, max relative difference",
                        worst,
                        "-",
                        None,
                        None,
                    )
                )
                if worst > AGREEMENT:
                    raise SystemExit(
                        f"{label}: casadi_kin_dyn disagrees with casadi-manip by {worst:.3g} > "
                        f"{AGREEMENT:g}: not comparing"
                    )
                ops_ckd[label] = {name: n_ops(f) for name, f in ckd_fns[label].items()}

    # Operation counts.
    ops_ours: dict[str, dict[str, int]] = {}
    for label, r in models.items():
        bound, symbolic, wrench = ours(r), ours(r, bound=False), ours(r, wrench=True)
        ops_ours[label] = {}
        base = ops_ckd.get(label)
        for name, ckd_name in PAIRS:
            b_case = f"{label}: casadi_kin_dyn {ckd_name} ops"
            if base:
                rows.append((SUITE, b_case, base[ckd_name], "ops", None, None))
            variants = [("p bound", bound), ("p symbolic", symbolic)]
            if name != "mass matrix":
                variants.append(("p bound, wrench input", wrench))
            for variant, fns in variants:
                k = n_ops(fns[name])
                ops_ours[label][f"{name}, {variant}"] = k
                rows.append(
                    (
                        SUITE,
                        f"{label}: {name} ops, {variant}",
                        k,
                        "ops",
                        b_case if base else None,
                        k / base[ckd_name] if base else None,
                    )
                )
    if ops_ckd:
        chains = [_label(n) for n in SIZES]
        for name, ckd_name in PAIRS:
            for where, labels in (("", list(models)), (", chains", chains)):
                worst = max(
                    ops_ours[label][f"{name}, p bound"] / ops_ckd[label][ckd_name] for label in labels
                )
                rows.append(
                    (
                        SUITE,
                        f"worst {name} ops / casadi_kin_dyn {ckd_name}, p bound{where}",
                        worst,
                        "-",
                        None,
                        None,
                    )
                )
    fit = _fit_sizes()
    for name, ckd_name in PAIRS:
        b_case = f"casadi_kin_dyn {ckd_name} ops growth exponent, {_fit_label()}"
        b_exp = None
        if ops_ckd:
            b_exp = growth_exponent(fit, [ops_ckd[_label(n)][ckd_name] for n in fit])
            rows.append((SUITE, b_case, b_exp, "-", None, None))
        for variant in ("p bound", "p symbolic"):
            e = growth_exponent(fit, [ops_ours[_label(n)][f"{name}, {variant}"] for n in fit])
            rows.append(
                (
                    SUITE,
                    f"{name} ops growth exponent, {variant}, {_fit_label()}",
                    e,
                    "-",
                    b_case if b_exp else None,
                    e / b_exp if b_exp else None,
                )
            )

    # Time per call: generated C (-O3) in a C loop; Pinocchio's C++ through its bindings.  The C
    # functions run in interleaved rounds (ours, ours with the wrench, casadi_kin_dyn; again ...),
    # so that a change of the machine's load between them moves all three.
    timed = TIMED if not quick else (4, 7)
    rounds = 3 if quick else ROUNDS
    rng = np.random.default_rng(4)
    cases, fast, keys = [], {}, []
    for n in timed:
        r = models[_label(n)]
        q, qd, tau, F = (
            r.random_configuration(rng),
            rng.normal(size=n),
            rng.normal(size=n),
            rng.normal(size=6),
        )
        budget = 2e7 if quick else 1e8  # operations per repeat of the C loop: about 0.03 s
        for key, f, args in (
            ("ours", ours(r)["FD"], [q, qd, tau]),
            ("ours_wrench", ours(r, wrench=True)["FD"], [q, qd, tau, F]),
            ("ckd", ckd_fns.get(_label(n), {}).get("aba"), [q, qd, tau]),
        ):
            if f is None:
                continue
            keys.append(f"{key}_fd_{n}")
            calls = max(1000, int(budget / n_ops(f)))
            for k in range(rounds):
                named = ca.Function(f"{key}_fd_{n}_r{k}", f.sx_in(), f.call(f.sx_in()))
                cases.append((named, [np.atleast_1d(a) for a in args], calls))
        if not quick:
            p0 = r.inertial_parameters()
            full = r.functions["forward_dynamics"]
            fast[n] = build_fast_module(
                [Method(full, ("q", "qd", "tau", "wrench", "p"), 2, (None, p0))], stem=f"bench_chain{n}"
            ).forward_dynamics
    order = sorted(range(len(cases)), key=lambda i: (int(cases[i][0].name().rsplit("_r", 1)[1]), i))
    by_round = c_loop_seconds([cases[i] for i in order])
    samples = {key: [by_round[f"{key}_r{k}"] for k in range(rounds)] for key in keys}
    c = {key: statistics.median(v) for key, v in samples.items()}

    def c_ratio(key: str, base: str) -> float:
        """Median over the rounds of the ratio within a round."""
        return statistics.median(a / b for a, b in zip(samples[key], samples[base], strict=False))

    pin = _pinocchio_available()
    if not pin:
        notes.append("scaling: Pinocchio rows skipped: install the bench extra (pip install -e '.[bench]')")
    else:
        import pinocchio

        floor_model, floor_data = pinocchio_model(chain(1))
        z = np.zeros(1)
        floor = per_call_seconds(
            lambda: pinocchio.aba(floor_model, floor_data, z, z, z), 2000 if quick else 20000
        )
        rows.append(
            (SUITE, "Pinocchio aba (Python bindings), 1 joint: the call overhead", floor, "s", None, None)
        )
    for n in timed:
        r, label = models[_label(n)], _label(n)
        b_case = f"{label}: casadi_kin_dyn aba C loop"
        base = c.get(f"ckd_fd_{n}")
        if base is not None:
            rows.append((SUITE, b_case, base, "s", None, None))
        for key, case in (
            ("ours", "FD C loop, p bound"),
            ("ours_wrench", "FD C loop, p bound, wrench input"),
        ):
            t = c[f"{key}_fd_{n}"]
            rows.append(
                (
                    SUITE,
                    f"{label}: {case}",
                    t,
                    "s",
                    b_case if base else None,
                    c_ratio(f"{key}_fd_{n}", f"ckd_fd_{n}") if base else None,
                )
            )
        if pin:
            model, data = pinocchio_model(r)
            worst = 0.0
            for q, qd, tau in _states(r, np.random.default_rng(5)):
                worst = max(
                    worst, _rel(pinocchio.aba(model, data, q, qd, tau), r.forward_dynamics(q, qd, tau))
                )
            rows.append(
                (SUITE, f"{label}: Pinocchio vs ours FD, max relative difference", worst, "-", None, None)
            )
            if worst > AGREEMENT:
                raise SystemExit(
                    f"{label}: Pinocchio disagrees with casadi-manip by {worst:.3g} > {AGREEMENT:g}"
                )
            q, qd, tau = r.random_configuration(rng), rng.normal(size=n), rng.normal(size=n)
            pt = per_call_seconds(
                lambda m=model, d=data, q=q, qd=qd, tau=tau: pinocchio.aba(m, d, q, qd, tau),
                2000 if quick else 20000,
            )
            p_case = f"{label}: Pinocchio aba (Python bindings)"
            rows.append((SUITE, p_case, pt, "s", None, None))
            t = c[f"ours_fd_{n}"]
            rows.append((SUITE, f"{label}: FD C loop vs Pinocchio aba", t, "s", p_case, t / pt))
            if n in fast:
                tp = per_call_seconds(lambda f=fast[n], q=q, qd=qd, tau=tau: f(q, qd, tau), 20000)
                rows.append(
                    (SUITE, f"{label}: FD compiled (Python) vs Pinocchio aba", tp, "s", p_case, tp / pt)
                )

    # robot.compiled() from a cold cache, each in a fresh process.
    for n in COMPILED if not quick else (7,):
        rows.append(
            (
                SUITE,
                f"{_label(n)}: robot.compiled(), cold cache",
                compile_seconds(n, 1 if quick else 3),
                "s",
                None,
                None,
            )
        )


def ops_table(rows: list) -> str:
    """The operation counts as one line per robot (for the terminal)."""
    values = {case: value for suite, case, value, *_ in rows if suite == SUITE}
    labels = []
    for case in values:
        label = case.split(":")[0]
        if case.endswith("ops, p bound") and label not in labels:
            labels.append(label)
    cols = [
        ("FD", "FD ops, p bound"),
        ("FD p", "FD ops, p symbolic"),
        ("FD F", "FD ops, p bound, wrench input"),
        ("aba", "casadi_kin_dyn aba ops"),
        ("ID", "ID ops, p bound"),
        ("ID p", "ID ops, p symbolic"),
        ("rnea", "casadi_kin_dyn rnea ops"),
        ("D", "mass matrix ops, p bound"),
        ("D p", "mass matrix ops, p symbolic"),
        ("crba", "casadi_kin_dyn crba ops"),
    ]
    lines = [
        f"{'operations after CSE':16s}"
        + "".join(f"{h:>8s}" for h, _ in cols)
        + f"{'FD/aba':>8s}{'ID/rnea':>8s}{'D/crba':>8s}"
    ]
    for label in labels:
        v = [values.get(f"{label}: {c}") for _, c in cols]
        cells = "".join(f"{x:8d}" if x is not None else f"{'-':>8s}" for x in v)
        ratios = "".join(
            f"{a / b:8.3f}" if a and b else f"{'-':>8s}"
            for a, b in ((v[0], v[3]), (v[4], v[6]), (v[7], v[9]))
        )
        lines.append(f"{label:16s}{cells}{ratios}")
    return "\n".join(lines)
