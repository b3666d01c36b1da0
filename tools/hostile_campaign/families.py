"""The campaign's third-round families (gh-17): names, recordings, parameter files, solvers,
threads and pickling, long chains, processes killed or starved of disk, a lost cluster.

Each function returns :class:`tools.hostile_campaign.cases.Case` objects; the campaign
(:func:`tools.hostile_campaign.cases.all_cases`) runs them with the others, in its child
process.  Cases that start processes of their own (a command killed mid-run, a full
disk, a Dask scheduler) give themselves a longer time limit.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import pickle
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from .cases import DATA, ROOT, Case, CLIError, _run_cli

#: Names an attacker or a careless exporter puts into a URDF: quotes, backslashes,
#: newlines, comment terminators, format directives, trigraphs, C keywords, unicode,
#: Markdown and TOML syntax.
HOSTILE_NAMES = (
    'x"); fclose(fopen("PWNED", "w")); printf("',
    "end */ int pwned = 1; /*",
    "back\\slash\\",
    "new\nline",
    "tab\tand\rreturn",
    "%n%n%s%x",
    "??=define",
    "int",
    "return",
    "gelenk_\u00fc\u00df_\u5173\u8282",
    "`code` | pipe | <b>html</b>",
    'l"x',
    'a"\n[parameters]\n"m_x',
    "name = 'value'",
    "${HOME}$(touch PWNED)",
)


def _xml_attr(name: str) -> str:
    """``name`` as an XML attribute value (newlines and tabs as character references)."""
    out = name.replace("&", "&amp;").replace('"', "&quot;").replace("<", "&lt;").replace(">", "&gt;")
    return out.replace("\n", "&#10;").replace("\r", "&#13;").replace("\t", "&#9;")


def renamed_urdf(joint_names: tuple[str, str], link_names: tuple[str, str] | None = None) -> str:
    """The double pendulum of tests/data with its two joints (and links) renamed."""
    import xml.etree.ElementTree as ET

    root = ET.fromstring((DATA / "double_pendulum.urdf").read_text())
    joints = [j for j in root.iter("joint") if j.get("type") != "fixed"]
    for joint, new in zip(joints, joint_names, strict=False):
        joint.set("name", new)
    if link_names is not None:
        moving = [j.find("child").get("link") for j in joints]
        mapping = dict(zip(moving, link_names, strict=False))
        for link in root.iter("link"):
            link.set("name", mapping.get(link.get("name"), link.get("name")))
        for joint in root.iter("joint"):
            for end in ("parent", "child"):
                element = joint.find(end)
                element.set("link", mapping.get(element.get("link"), element.get("link")))
    return ET.tostring(root, encoding="unicode")


def _names_kept(urdf: str, joints: tuple[str, str]) -> bool:
    import casadi_manip as cm

    robot = cm.Robot.from_urdf(urdf)
    if tuple(robot.joint_names) != tuple(joints):
        raise RuntimeError(f"joint names changed on import: {robot.joint_names!r}")
    qdd = robot.forward_dynamics(np.zeros(2), np.zeros(2), np.ones(2))
    return bool(np.all(np.isfinite(qdd)))


def names_cases() -> list[Case]:
    """Hostile joint and link names: every one imports with its name kept; written to TOML
    by identify they read back; in C they compile as data and run nothing."""
    cases = []
    for _i, name in enumerate(HOSTILE_NAMES):
        joints = (name, f"{name}_2")
        urdf = renamed_urdf(joints)
        cases.append(
            Case(
                f"from_urdf(joint name {name[:16]!r})",
                "names",
                lambda u=urdf, j=joints: _names_kept(u, j),
                "valid",
                (),
            )
        )
    cases.append(
        Case(
            "C literals and comments of every hostile name", "names", _c_round_trip, "valid", (), timeout=120
        )
    )
    cases.append(
        Case(
            "identify: TOML of hostile link names reads back",
            "names",
            _identify_hostile_names,
            "valid",
            (),
            timeout=240,
        )
    )
    return cases


def _c_round_trip() -> bool:
    """Every hostile name as a C string literal, in a comment and as an identifier, in one
    file compiled with -Wall -Wextra -Werror; the program prints the literals back, byte
    for byte, and creates no file."""
    from casadi_manip.codegen import encode

    names = HOSTILE_NAMES
    idents = encode.unique_c_identifiers(names, prefix="j_")
    lines = ["#include <stdio.h>"]
    lines += [f"/* joint {encode.c_string_literal(n)} */" for n in names]
    lines += [f"static const int {ident} = {k};" for k, ident in enumerate(idents)]
    lines += ["int main(void) {", f"    int sum = {' + '.join(idents)};"]
    lines += [f"    fputs({encode.c_string_literal(n)}, stdout); fputc(0, stdout);" for n in names]
    lines += ["    return sum == " + str(sum(range(len(names)))) + " ? 0 : 1;", "}"]
    with tempfile.TemporaryDirectory() as tmp:
        src, exe = Path(tmp) / "names.c", Path(tmp) / "names"
        src.write_text("\n".join(lines) + "\n", encoding="ascii")
        subprocess.run(
            ["cc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-Wtrigraphs", "-o", str(exe), str(src)],
            check=True,
            capture_output=True,
            cwd=tmp,
        )
        out = subprocess.run([str(exe)], check=True, capture_output=True, cwd=tmp).stdout
        if (Path(tmp) / "PWNED").exists():
            raise RuntimeError("a name ran as code")
    printed = tuple(s.decode("utf-8") for s in out.split(b"\0")[:-1])
    if printed != names:
        raise RuntimeError(f"the names did not survive C: {printed!r}")
    return True


def _pendulum_recording(folder: Path, robot) -> Path:
    """A short simulated recording of ``robot`` (an exciting trajectory, 2 ms steps)."""
    from casadi_manip.analysis.excitation import exciting_trajectory
    from casadi_manip.control import make_controller
    from casadi_manip.simulate import simulate

    ex = exciting_trajectory(robot, harmonics=3, period=2.0)
    res = simulate(
        robot, make_controller("feedback_linearization", robot), ex.reference, t_final=4.0, dt=2e-3
    )
    rng = np.random.default_rng(0)
    res.tau = res.tau + rng.normal(0, 1e-3, res.tau.shape)
    csv = folder / "run.csv"
    res.to_csv(csv)
    return csv


def _identify_hostile_names() -> bool:
    import casadi_manip as cm
    from casadi_manip.model.parameters import read_toml

    joints, links = ('q"1\\', "j\n2 */"), ('l"x', 'a"\n[parameters]\n"m_x')
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        urdf = tmp / "hostile.urdf"
        urdf.write_text(renamed_urdf(joints, links))
        robot = cm.Robot.from_urdf(urdf)
        csv = _pendulum_recording(tmp, robot)
        _run_cli(["identify", "--robot", str(urdf), "--data", str(csv), "--out", str(tmp / "out")])
        data = read_toml(tmp / "out" / "identified.toml")
        if set(data["parameters"]) != set(robot.parameter_names):
            raise RuntimeError(f"identified.toml has other keys: {sorted(data['parameters'])}")
        p = robot.parameters_from_toml(tmp / "out" / "identified.toml")
        if not np.all(np.isfinite(p)):
            raise RuntimeError("non-finite parameters written")
        report = (tmp / "out" / "report.md").read_text()
        if "\n[parameters]" in report:
            raise RuntimeError("a name broke the Markdown report")
    return True


# ----------------------------------------------------------------------- recordings
_RECORDING: dict[str, tuple[list[str], np.ndarray]] = {}


def _good_table() -> tuple[list[str], np.ndarray]:
    """The header and samples of a simulated recording of the double pendulum (cached)."""
    if not _RECORDING:
        import casadi_manip as cm

        with tempfile.TemporaryDirectory() as tmp:
            csv = _pendulum_recording(Path(tmp), cm.Robot.from_urdf(DATA / "double_pendulum.urdf"))
            lines = csv.read_text().splitlines()
        _RECORDING["table"] = (lines[0].split(","), np.loadtxt(lines[1:], delimiter=","))
    names, table = _RECORDING["table"]
    return list(names), table.copy()


def _write_csv(path: Path, names, table, *, encoding="utf-8", bom=False, newline="\n") -> Path:
    text = newline.join([",".join(names), *(",".join(f"{v:.17g}" for v in row) for row in table)]) + newline
    path.write_bytes(("\ufeff" if bom else "").encode(encoding) + text.encode(encoding))
    return path


def _identify_on(make) -> int:
    """``identify`` of the double pendulum on the CSV that ``make(folder)`` writes."""
    with tempfile.TemporaryDirectory() as tmp:
        data = make(Path(tmp))
        return _run_cli(
            [
                "identify",
                "--robot",
                str(DATA / "double_pendulum.urdf"),
                "--data",
                str(data),
                "--out",
                str(Path(tmp) / "out"),
            ]
        )


def _mutated(mutate, **kw):
    def make(folder):
        names, table = _good_table()
        names, table = mutate(names, table)
        return _write_csv(folder / "run.csv", names, table, **kw)

    return make


def _column(names, table, prefix, scale=None, value=None):
    for k, n in enumerate(names):
        if n.startswith(prefix):
            if scale is not None:
                table[:, k] *= scale
            if value is not None:
                table[:, k] = value
    return names, table


def recording_cases() -> list[Case]:
    """identify on recordings as they come from real loggers, right and wrong."""

    def set_cell(row, prefix, value):
        def mutate(names, table):
            table[row, next(k for k, n in enumerate(names) if n.startswith(prefix))] = value
            return names, table

        return mutate

    def raw(text: bytes):
        def make(folder):
            (folder / "run.csv").write_bytes(text)
            return folder / "run.csv"

        return make

    names, _ = _good_table()
    header = ",".join(names).encode()
    cases = [
        ("a UTF-8 byte-order mark", _mutated(lambda n, t: (n, t), bom=True), "valid"),
        ("CRLF line ends", _mutated(lambda n, t: (n, t), newline="\r\n"), "valid"),
        ("torques x 1e300", _mutated(lambda n, t: _column(n, t, "tau_", scale=1e300)), "error"),
        ("torques x 1e-310 (denormal)", _mutated(lambda n, t: _column(n, t, "tau_", scale=1e-310)), "error"),
        ("a NaN torque", _mutated(set_cell(40, "tau_", np.nan)), "error"),
        ("an inf angle", _mutated(set_cell(40, "q_", np.inf)), "error"),
        (
            "no motion",
            _mutated(lambda n, t: _column(*_column(n, t, "q_", value=0.3), "qd_", value=0.0)),
            "error",
        ),
        ("time reversed", _mutated(lambda n, t: (n, t[::-1])), "error"),
        ("a repeated time", _mutated(lambda n, t: (n, np.insert(t, 30, t[30], axis=0))), "error"),
        ("three samples", _mutated(lambda n, t: (n, t[:3])), "error"),
        ("an empty file", raw(b""), "error"),
        ("a header only", raw(header + b"\n"), "error"),
        (
            "a word in a cell",
            raw(header + b"\n" + b",".join([b"0"] + [b"abc"] * (len(names) - 1)) + b"\n"),
            "error",
        ),
        ("binary junk", raw(bytes(range(256)) * 8), "error"),
        ("a ragged row", raw(header + b"\n0,1\n"), "error"),
        (
            "semicolons",
            raw(header.replace(b",", b";") + b"\n" + b";".join([b"0"] * len(names)) + b"\n"),
            "error",
        ),
        ("UTF-16", _mutated(lambda n, t: (n, t), encoding="utf-16"), "error"),
    ]
    out = [
        Case(
            f"identify on a recording with {label}",
            "recordings",
            lambda m=make: _identify_on(m),
            expect,
            ("--data", "run.csv", "recording", "column", "torque", "time", "samples"),
            timeout=120,
        )
        for label, make, expect in cases
    ]
    out.append(
        Case(
            "identify --data a folder",
            "recordings",
            lambda: _identify_on(lambda folder: folder),
            "error",
            ("--data", "recording"),
        )
    )
    out.append(
        Case(
            "identify --data /dev/zero",
            "recordings",
            lambda: _identify_on(lambda folder: Path("/dev/zero")),
            "error",
            ("--data", "/dev/zero"),
        )
    )
    return out


# ------------------------------------------------------------------ parameter files
def toml_cases() -> list[Case]:
    """--params files, for a URDF robot (parameters_from_toml and the command line)."""
    import casadi_manip as cm

    robot = cm.Robot.from_urdf(DATA / "double_pendulum.urdf")
    first = robot.parameter_names[0]
    files = [
        ("top-level keys beside [parameters]", f'{first} = 1.0\n[parameters]\n"{first}" = 2.0\n', "error"),
        ("an unknown key", '[parameters]\n"m_nothing" = 1.0\n', "error"),
        ("a string value", f'[parameters]\n"{first}" = "1.0"\n', "error"),
        ("a 400-digit value", f'[parameters]\n"{first}" = {"9" * 400}\n', "error"),
        ("nan", f'[parameters]\n"{first}" = nan\n', "error"),
        ("inf", f'[parameters]\n"{first}" = inf\n', "error"),
        ("a negative mass", f'[parameters]\n"{first}" = -1.0\n', "error"),
        ("a duplicate key", f'[parameters]\n"{first}" = 1.0\n"{first}" = 2.0\n', "error"),
        ("a key injected by a name", '[parameters]\n"m_l"x" = 1.0\n', "error"),
        ("invalid TOML", "[parameters\n", "error"),
        ("an array for a number", f'[parameters]\n"{first}" = [1.0]\n', "error"),
        ("a byte-order mark", f'\ufeff[parameters]\n"{first}" = 1.5\n', "valid"),
        (
            "its own values",
            "[parameters]\n"
            + "".join(
                f'"{n}" = {float(v)!r}\n'
                for n, v in zip(robot.parameter_names, robot.inertial_parameters(), strict=False)
            ),
            "valid",
        ),
    ]

    def through_library(text):
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "p.toml"
            path.write_text(text, encoding="utf-8")
            p = robot.parameters_from_toml(path)
            robot.with_parameters(p)  # a physical robot, or a ValueError naming p
            return p

    def through_cli(text):
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "p.toml"
            path.write_text(text, encoding="utf-8")
            return _run_cli(
                ["controllability", "--robot", str(DATA / "double_pendulum.urdf"), "--params", str(path)]
            )

    cases = []
    for label, text, expect in files:
        cases.append(
            Case(
                f"parameters_from_toml({label})",
                "toml",
                lambda t=text: through_library(t),
                expect,
                ("p.toml", "p", first),
            )
        )
        cases.append(
            Case(
                f"--params with {label}",
                "toml",
                lambda t=text: through_cli(t),
                expect,
                ("--params", "p.toml"),
            )
        )
    return cases


# --------------------------------------------------------------------------- solvers
def solver_cases() -> list[Case]:
    """Solver-backed steps given inputs they cannot solve: a SolverError (or a ValueError
    naming the input), never a torque."""
    import casadi_manip as cm
    from casadi_manip.analysis.identification import base_parameters
    from casadi_manip.optimal.nmpc import NMPC
    from casadi_manip.optimal.rti import RTI

    paper = cm.MobileManipulator("consistent")
    urdf = cm.Robot.from_urdf(DATA / "double_pendulum.urdf")
    n = paper.n_dof
    ref = np.zeros((6, n))  # horizon + 1 samples of the reference

    def nmpc_step(x, **kw):
        controller = NMPC(paper, horizon=5, **kw)
        return controller.step(x, ref, ref)

    def rti_step(x):
        controller = RTI(paper, horizon=5)
        return controller.step(x, ref, ref)

    big = np.full(2 * n, 1e308)
    return [
        Case("NMPC.step(x=1e308)", "solvers", lambda: nmpc_step(big), "error", ("x", "solve", "status")),
        Case(
            "NMPC(dt=1e300).step",
            "solvers",
            lambda: nmpc_step(np.zeros(2 * n), dt=1e300),
            "error",
            ("dt", "did not solve"),
        ),
        Case(
            "RTI.step(x=1e150)",
            "solvers",
            lambda: rti_step(np.full(2 * n, 1e150)),
            "error",
            ("x", "solve", "status"),
        ),
        Case(
            "NMPC(p=-ones)",
            "solvers",
            lambda: NMPC(paper, horizon=5, p=-np.ones(paper.n_params)),
            "error",
            ("p",),
        ),
        Case(
            "NMPC(substeps=10**6)",
            "solvers",
            lambda: NMPC(paper, horizon=5, substeps=10**6),
            "error",
            ("substeps",),
        ),
        Case("RTI(horizon=10**7)", "solvers", lambda: RTI(paper, horizon=10**7), "error", ("horizon",)),
        Case("NMPC(horizon=10**7)", "solvers", lambda: NMPC(paper, horizon=10**7), "error", ("horizon",)),
        Case(
            "base_parameters(n_samples=10**9)",
            "solvers",
            lambda: base_parameters(urdf, n_samples=10**9),
            "error",
            ("n_samples",),
        ),
        Case("NMPC.step(x=0) (good)", "solvers", lambda: nmpc_step(np.zeros(2 * n)), "valid", ()),
    ]


# ---------------------------------------------------------- threads and pickling
def _threads_compile_once() -> bool:
    """Eight threads ask a fresh robot for its compiled model at once, with an empty
    cache: one CompiledRobot for all, whose answers match the interpreted ones."""
    import casadi_manip as cm

    with tempfile.TemporaryDirectory() as cache, _env("CASADI_MANIP_CACHE", cache):
        robot = cm.Robot.from_urdf(DATA / "double_pendulum.urdf")
        results, errors = [], []

        def work():
            try:
                results.append(robot.compiled())
            except Exception as exc:  # noqa: BLE001 -- counted below
                errors.append(exc)

        threads = [threading.Thread(target=work) for _ in range(8)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        if errors:
            raise errors[0]
        if len({id(r) for r in results}) != 1:
            raise RuntimeError(f"{len({id(r) for r in results})} compiled robots for one robot")
        q = np.array([0.3, -0.2])
        np.testing.assert_allclose(
            results[0].forward_dynamics(q, q, q), robot.forward_dynamics(q, q, q), rtol=1e-12, atol=1e-12
        )
    return True


def _threads_call_at_once(compiled: bool) -> bool:
    """Eight threads call forward dynamics 200 times each on one robot: every answer equals
    the one computed alone."""
    import casadi_manip as cm

    robot = cm.Robot.from_urdf(DATA / "ur5_robot.urdf", tool="tool0")
    model = robot.compiled() if compiled else robot
    rng = np.random.default_rng(1)
    states = rng.uniform(-1, 1, (200, 3, robot.n_dof))
    alone = [model.forward_dynamics(*s) for s in states]
    failures = []

    def work():
        for s, expected in zip(states, alone, strict=False):
            if not np.array_equal(model.forward_dynamics(*s), expected):
                failures.append(s)

    threads = [threading.Thread(target=work) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    if failures:
        raise RuntimeError(f"{len(failures)} answers differ under threads")
    return True


def _round_trip(make, compiled=False) -> bool:
    """``make()`` pickled and unpickled gives bitwise the same dynamics."""
    robot = make()
    model = robot.compiled() if compiled else robot
    copy = pickle.loads(pickle.dumps(model))
    rng = np.random.default_rng(3)
    n = robot.n_dof
    for _ in range(5):
        q, qd, tau = rng.uniform(-1, 1, (3, n))
        for name, args in (
            ("forward_dynamics", (q, qd, tau)),
            ("inverse_dynamics", (q, qd, tau)),
            ("mass_matrix", (q,)),
        ):
            if not np.array_equal(getattr(copy, name)(*args), getattr(model, name)(*args)):
                raise RuntimeError(f"{name} differs after pickling")
    return True


def concurrency_cases() -> list[Case]:
    import casadi_manip as cm

    ur5 = DATA / "ur5_robot.urdf"
    makes = {
        "Robot.from_urdf(ur5)": lambda: cm.Robot.from_urdf(ur5, tool="tool0"),
        "Robot.from_urdf(text)": lambda: cm.Robot.from_urdf((DATA / "double_pendulum.urdf").read_text()),
        "Robot.from_dh": lambda: cm.Robot.from_dh(
            [cm.DHRow(a=0.3, alpha=0.2, d=0.0), cm.DHRow(a=0.2, alpha=0.0, d=0.1)], masses=[1.0, 0.5]
        ),
        "MobileManipulator(consistent)": lambda: cm.MobileManipulator("consistent"),
        "MobileManipulator(paper)": lambda: cm.MobileManipulator("paper"),
        "MobileManipulator(eq39)": lambda: cm.MobileManipulator("eq39"),
    }
    cases = [
        Case(f"pickle {label}", "threads", lambda m=make: _round_trip(m), "valid", ())
        for label, make in makes.items()
    ]
    cases += [
        Case(
            "pickle compiled ur5",
            "threads",
            lambda: _round_trip(makes["Robot.from_urdf(ur5)"], True),
            "valid",
            (),
            timeout=300,
        ),
        Case(
            "pickle compiled paper robot",
            "threads",
            lambda: _round_trip(makes["MobileManipulator(consistent)"], True),
            "valid",
            (),
            timeout=300,
        ),
        Case("8 threads, first compiled()", "threads", _threads_compile_once, "valid", (), timeout=300),
        Case(
            "8 threads, interpreted calls",
            "threads",
            lambda: _threads_call_at_once(False),
            "valid",
            (),
            timeout=120,
        ),
        Case(
            "8 threads, compiled calls",
            "threads",
            lambda: _threads_call_at_once(True),
            "valid",
            (),
            timeout=300,
        ),
    ]
    return cases


# ---------------------------------------------------------------------- long chains
def long_chain_cases() -> list[Case]:
    import casadi_manip as cm

    def chain(n):
        rows = [cm.DHRow(a=0.1, alpha=0.3 * (-1) ** k, d=0.0) for k in range(n)]
        robot = cm.Robot.from_dh(rows, masses=[1.0] * n)
        return robot.forward_dynamics(np.zeros(n), np.zeros(n), np.zeros(n))

    return [
        Case("a 12-joint chain (good)", "long-chains", lambda: chain(12), "valid", (), timeout=120),
        Case("a 200-joint chain", "long-chains", lambda: chain(200), "error", ("200", "joints"), timeout=60),
        Case(
            "a 10**5-joint chain",
            "long-chains",
            lambda: chain(10**5),
            "error",
            ("joints", "100000"),
            timeout=60,
        ),
    ]


# ----------------------------------------------------- processes: killed, disk full
@contextlib.contextmanager
def _env(name: str, value: str):
    old = os.environ.get(name)
    os.environ[name] = value
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = old


def _command(argv: list[str], cwd: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "casadi_manip", *argv],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )


def _killed_mid_run(sig: int, argv: list[str], after: float) -> bool:
    """The command is sent ``sig`` ``after`` seconds into its run: it dies or exits
    non-zero without a traceback, and its output folder, absent before, is still absent."""
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        process = _command([*argv, "--out", "out"], tmp)
        time.sleep(after)
        process.send_signal(sig)
        _, err = process.communicate(timeout=120)
        if process.returncode == 0:
            return True  # it finished first: a valid outcome, nothing to check
        if "Traceback" in err:
            raise RuntimeError(err[-400:])
        if (tmp / "out").exists():
            raise RuntimeError("a killed run left an output folder")
    return True


def _full_disk(argv: list[str], size: str = "96k") -> int:
    """``argv`` with ``--out`` on a tmpfs of ``size``, in a mount namespace of its own:
    a clear error naming a file on it and nothing left on it."""
    with tempfile.TemporaryDirectory() as tmp:
        disk = Path(tmp) / "disk"
        disk.mkdir()
        q = shlex.quote  # every path and argument as one shell word
        script = (
            f"mount -t tmpfs -o size={q(size)} tmpfs {q(str(disk))} && cd {q(tmp)} && "
            f"{q(sys.executable)} -m casadi_manip {shlex.join(argv)} --out {q(str(disk / 'out'))}; status=$?; "
            f"ls -A {q(str(disk))} >&2; exit $status"
        )
        unshare = shutil.which("unshare")
        command = (
            [unshare, "-rm", "sh", "-c", script]
            if os.geteuid() and unshare
            else [unshare, "-m", "sh", "-c", script]
            if unshare
            else None
        )
        if command is None:
            raise RuntimeError("unshare is needed to mount a small disk")
        proc = subprocess.run(
            command,
            check=False,
            capture_output=True,
            text=True,
            timeout=600,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
        )
        if proc.returncode == 0:
            raise RuntimeError(f"wrote to a full disk and exited 0: {proc.stdout[-200:]}")
        if "Traceback" in proc.stderr:
            raise RuntimeError(proc.stderr[-400:])
        left = proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else ""
        if left and not left.startswith("casadi-manip"):
            raise RuntimeError(f"a failed run left {left!r} on the disk")
        raise CLIError(proc.stderr)


def process_cases() -> list[Case]:
    names = ("No space left", "space", "disk")
    return [
        Case(
            "reproduce: SIGTERM mid-run",
            "processes",
            lambda: _killed_mid_run(signal.SIGTERM, ["reproduce", "--dt", "0.01"], 3.0),
            "valid",
            (),
            timeout=180,
        ),
        Case(
            "montecarlo: SIGKILL mid-run",
            "processes",
            lambda: _killed_mid_run(signal.SIGKILL, ["montecarlo", "--runs", "5000"], 4.0),
            "valid",
            (),
            timeout=180,
        ),
        Case(
            "reproduce on a full disk",
            "processes",
            lambda: _full_disk(["reproduce", "--dt", "0.01"]),
            "error",
            names,
            timeout=600,
        ),
        Case(
            "montecarlo on a full disk",
            "processes",
            lambda: _full_disk(["montecarlo", "--runs", "50"], "16k"),
            "error",
            names,
            timeout=600,
        ),
        Case(
            "codegen on a full disk",
            "processes",
            lambda: _full_disk(["codegen"], "64k"),
            "error",
            names,
            timeout=600,
        ),
    ]


# ------------------------------------------------------------------- lost cluster
@contextlib.contextmanager
def scheduler_processes(env: dict | None = None):
    """A Dask scheduler and one single-threaded worker in processes of their own, on the
    loopback interface, as a user's cluster runs: yields ``(address, scheduler process)``;
    both are killed at the end."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), **(env or {})}  # the workers import the tasks from tools/
    with tempfile.TemporaryDirectory() as tmp:
        file = Path(tmp) / "scheduler.json"
        scheduler = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "distributed.cli.dask_scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--scheduler-file",
                str(file),
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env=env,
        )
        worker = None
        try:
            for _ in range(300):
                if file.exists() and file.stat().st_size:
                    break
                time.sleep(0.1)
            address = json.loads(file.read_text())["address"]
            worker = subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "distributed.cli.dask_worker",
                    address,
                    "--nworkers",
                    "1",
                    "--nthreads",
                    "1",
                    "--no-dashboard",
                ],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                env=env,
            )
            yield address, scheduler
        finally:
            for process in (worker, scheduler):
                if process is not None:
                    process.kill()
                    process.wait()


def _lost_cluster() -> None:
    """A scheduler killed by the first task: the study raises ClusterError (a RunError)."""
    from casadi_manip.studies.montecarlo import open_executor

    with (
        scheduler_processes() as (address, scheduler),
        open_executor(address) as executor,
        contextlib.redirect_stderr(io.StringIO()),
    ):
        list(executor.map(kill_first, scheduler.pid, range(8)))


def kill_first(pid: int, item: int, threads: int) -> int:
    """A task that kills process ``pid`` when it is the first (``item == 0``), then waits."""
    if item == 0:
        os.kill(pid, signal.SIGKILL)
    time.sleep(5)
    return item


def cluster_cases() -> list[Case]:
    return [
        Case(
            "Dask scheduler killed mid-run",
            "cluster",
            _lost_cluster,
            "error",
            ("lost the Dask cluster",),
            timeout=180,
        )
    ]


def third_round_cases() -> list[Case]:
    """Every family of this module, in a fixed order."""
    return [
        *names_cases(),
        *recording_cases(),
        *toml_cases(),
        *solver_cases(),
        *concurrency_cases(),
        *long_chain_cases(),
        *process_cases(),
        *cluster_cases(),
    ]
