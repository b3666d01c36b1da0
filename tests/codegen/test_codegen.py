"""Generated C against the interpreted Functions, the fast call path, the bundle, the cache.

CasADi's own test pattern: generate C, compile with the strict flags, load it back with
``casadi.external``, compare with the interpreted Function at random inputs -- for the
paper's robot and for ``Robot`` models (a 3-joint arm with a prismatic joint, the UR5),
with inertial parameters away from the nominal ones so that a C that ignored ``p``
would fail.
"""

import ctypes
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.codegen import CompiledRobot, CompilerNotFoundError, compile_functions, generate_c, lean
from casadi_manip.codegen.bundle import THREAD_SAFETY, bundle_closed_loop, check_reentrant, write_bundle
from casadi_manip.codegen.compiler import STRICT_FLAGS, find_compiler
from casadi_manip.codegen.generate import CODEGEN_OPTIONS
from casadi_manip.control import CONTROLLERS, make_controller
from casadi_manip.model import DHRow, Robot
from casadi_manip.paper import bundle_scenario, is_paper_robot

pytestmark = pytest.mark.skipif(shutil.which(os.environ.get("CC", "cc")) is None, reason="no C compiler")

UR5 = Path(__file__).parents[1] / "data" / "robots" / "ur5_robot.urdf"
_P_INPUTS = ("p", "p_plant", "p_controller")


def arm3() -> Robot:
    """A 3-joint arm: two revolute joints, then a prismatic one with limits."""
    rows = [
        DHRow(a=0.0, alpha=-np.pi / 2, d=0.3),
        DHRow(a=0.4, alpha=0.0, d=0.0),
        DHRow(a=0.0, alpha=0.0, d=0.1, kind="prismatic", lower=-0.2, upper=0.3),
    ]
    return Robot.from_dh(rows, masses=[2.0, 1.5, 0.8], name="arm3")


def ur5() -> Robot:
    if not UR5.exists():
        pytest.skip("tests/data/robots/ur5_robot.urdf is not there")
    return Robot.from_urdf(UR5)


def _scenario(robot, controller="adaptive", summary=True) -> dict:
    """The scenario the CLI gives a bundle of ``robot``: Section 4's last for the paper's robot,
    the bundle's default for any other; ``summary=False`` leaves out the text (for
    ``bundle_closed_loop``)."""
    scenario = bundle_scenario(controller) if is_paper_robot(robot) else {}
    if not summary:
        scenario.pop("summary", None)
    return scenario


def _model(name):
    if name == "arm3":
        return arm3()
    if name == "ur5":
        return ur5()
    return cm.MobileManipulator(name)


@pytest.fixture(scope="module")
def robot():
    return cm.MobileManipulator("consistent")


def _off_nominal(p0, rng):
    """Physical but not nominal inertial parameters: each scaled by 0.7 to 1.3 (a body's
    10 together, so that its inertia stays positive definite)."""
    k = 10 if p0.size % 10 == 0 else 1
    return p0 * np.repeat(rng.uniform(0.7, 1.3, p0.size // k), k)


def _random_inputs(fn, rng, p0):
    """Random inputs, off-nominal inertial parameters for the ``p`` inputs."""
    args = []
    for i in range(fn.n_in()):
        if fn.name_in(i) in _P_INPUTS:
            args.append(_off_nominal(p0, rng))
        elif fn.name_in(i) == "h":
            args.append(np.array([1e-3]))
        else:
            args.append(rng.uniform(-1.5, 1.5, fn.size_in(i)))
    return args


def _assert_close(fn, compiled, args):
    for ref, got in zip(fn.call(args), compiled.call(args), strict=False):
        ref, got = np.array(ref), np.array(got)
        assert np.all(np.isfinite(ref)), fn.name()
        assert np.abs(got - ref).max() <= 1e-12 * max(1.0, np.abs(ref).max()), fn.name()


@pytest.mark.parametrize("model", [*cm.MobileManipulator.models(), "arm3", "ur5"])
def test_generated_robot_functions_equal_interpreted(model):
    robot = _model(model)
    functions = [robot.functions[n] for n in robot.functions.available()]
    compiled = compile_functions(functions, f"test_{model}")
    rng = np.random.default_rng(7)
    p0 = robot.inertial_parameters()
    for fn in functions:
        for _ in range(20):
            _assert_close(fn, compiled[fn.name()], _random_inputs(fn, rng, p0))


@pytest.mark.parametrize("model", ["consistent", "arm3"])
def test_generated_controllers_and_closed_loop_equal_interpreted(model):
    robot = _model(model)
    robot, loop = bundle_closed_loop(robot, "adaptive", **_scenario(robot, summary=False))
    functions = [make_controller(n, robot).function for n in CONTROLLERS]
    functions += [loop.rk4_step, loop.outputs, loop.rollout(50)]
    compiled = compile_functions(functions, f"test_control_{model}")
    rng = np.random.default_rng(8)
    p0 = robot.inertial_parameters()
    for fn in functions:
        for _ in range(10):
            args = _random_inputs(fn, rng, p0)
            _assert_close(fn, compiled[fn.name()], args)
            if fn.name() == "closed_loop_step":  # the C follows p: nominal p gives another step
                nominal = [p0 if fn.name_in(i) in _P_INPUTS else a for i, a in enumerate(args)]
                assert (
                    np.abs(
                        np.array(compiled[fn.name()].call(nominal)[0])
                        - np.array(compiled[fn.name()].call(args)[0])
                    ).max()
                    > 1e-9
                )


def test_generated_c_is_casadis_output_unchanged_and_compiles_without_warnings(robot, tmp_path):
    fns = [lean(robot.functions[n]) for n in ("forward_dynamics", "mass_matrix")]
    fns.append(lean(make_controller("adaptive", robot).function))
    c_file, _ = generate_c(fns, "model", tmp_path / "ours")
    cg = ca.CodeGenerator("model.c", CODEGEN_OPTIONS)
    for f in fns:
        cg.add(f)
    (tmp_path / "casadi").mkdir()
    cg.generate(str(tmp_path / "casadi") + "/")
    assert c_file.read_bytes() == (tmp_path / "casadi" / "model.c").read_bytes()
    proc = subprocess.run(
        [find_compiler(), *STRICT_FLAGS, "-std=c99", "-c", str(c_file), "-o", str(tmp_path / "model.o")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    assert "-Wno-unused-parameter" in STRICT_FLAGS and "-Werror" in STRICT_FLAGS


def test_generated_c_is_deterministic(robot, tmp_path):
    fns = [robot.functions["forward_dynamics"], robot.functions["mass_matrix"]]
    a = generate_c(fns, "model", tmp_path / "a")
    b = generate_c(fns, "model", tmp_path / "b")
    assert all(x.read_bytes() == y.read_bytes() for x, y in zip(a, b, strict=False))


def test_forward_dynamics_signature(robot):
    fd = robot.functions["forward_dynamics"]
    assert fd.name_in() == ["q", "qd", "tau", "F", "p"] and fd.name_out() == ["qdd"]
    assert [fd.size1_in(i) for i in range(5)] == [4, 4, 4, 6, robot.n_params] and fd.size1_out(0) == 4


def _pairs(model, fast, rng):
    """(compiled, interpreted, depends on p) for every compiled method at random inputs,
    with the nominal parameters (p omitted) and with others."""
    n = model.n_dof
    q, qd, qdd = rng.uniform(-1.5, 1.5, (3, n))
    F = rng.normal(size=6)
    p = _off_nominal(model.inertial_parameters(), rng)
    out = [
        (fast.forward_dynamics(q, qd, qdd, F), model.forward_dynamics(q, qd, qdd, F), None),
        (fast.forward_dynamics(q, qd, qdd), model.forward_dynamics(q, qd, qdd), None),
        (
            fast.forward_dynamics(q, qd, qdd, F, p),
            model.forward_dynamics(q, qd, qdd, F, p),
            "forward_dynamics",
        ),
        (fast.forward_dynamics(q, qd, qdd, p=p), model.forward_dynamics(q, qd, qdd, p=p), None),
        (fast.inverse_dynamics(q, qd, qdd, wrench=F), model.inverse_dynamics(q, qd, qdd, F), None),
        (
            fast.inverse_dynamics(q, qd, qdd, F, p=p),
            model.inverse_dynamics(q, qd, qdd, F, p),
            "inverse_dynamics",
        ),
        (fast.mass_matrix(q), model.mass_matrix(q), None),
        (fast.mass_matrix(q, p), model.mass_matrix(q, p), "mass_matrix"),
        (fast.coriolis_vector(q, qd), model.coriolis_vector(q, qd), None),
        (fast.coriolis_vector(q, qd, p=p), model.coriolis_vector(q, qd, p), "coriolis_vector"),
        (fast.gravity_vector(q), model.gravity_vector(q), None),
        (fast.gravity_vector(q, p), model.gravity_vector(q, p), "gravity_vector"),
        (fast.wrench_jacobian(q), model.wrench_jacobian(q), None),
        (fast.tool_position(q), model.tool_position(q), None),
        (fast.regressor(q, qd, qdd), model.regressor(q, qd, qdd), None),
    ]
    if isinstance(model, cm.MobileManipulator):
        q7 = rng.uniform(-1.5, 1.5, model.n_joints)
        out += [
            (fast.tool_transform(q7), model.tool_transform(q7), None),
            (fast.tool_pose(q7), model.tool_pose(q7), None),
            (fast.tool_jacobian(q7), model.tool_jacobian(q7), None),
        ]
    else:
        out.append((fast.tool_transform(q), model.tool_transform(q), None))
    return out, (q, qd, qdd, F, p)


@pytest.mark.parametrize("model", ["consistent", "ur5"])
def test_compiled_robot_matches_robot(model):
    model = _model(model)
    fast = model.compiled()
    assert model.compiled() is fast  # built once
    assert not hasattr(fast, "coriolis_matrix")  # n^3: only when asked for
    rng = np.random.default_rng(9)
    for _ in range(50):
        pairs, (q, qd, qdd, F, _) = _pairs(model, fast, rng)
        for got, ref, _p_name in pairs:
            assert got.shape == ref.shape
            assert np.abs(got - ref).max() <= 1e-12 * max(1.0, np.abs(ref).max())
        # p is used: the same call with the nominal parameters gives another result.
        nominal = {
            "forward_dynamics": fast.forward_dynamics(q, qd, qdd, F),
            "inverse_dynamics": fast.inverse_dynamics(q, qd, qdd, F),
            "mass_matrix": fast.mass_matrix(q),
            "coriolis_vector": fast.coriolis_vector(q, qd),
            "gravity_vector": fast.gravity_vector(q),
        }
        for got, _, p_name in pairs:
            if p_name is not None:
                assert np.abs(got - nominal[p_name]).max() > 1e-6 * max(1.0, np.abs(got).max()), p_name


def test_compiled_robot_builds_extra_functions_when_asked(robot):
    fast = CompiledRobot(robot, extra=("coriolis_matrix",))
    q, qd = np.array([0.1, -0.2, 0.3, 0.4]), np.array([0.5, 0.1, -0.3, 0.2])
    p = 1.2 * robot.inertial_parameters()
    for args in ((q, qd), (q, qd, p)):
        ref = robot.coriolis_matrix(*args)
        assert np.abs(fast.coriolis_matrix(*args) - ref).max() <= 1e-12 * max(1.0, np.abs(ref).max())
    with pytest.raises(ValueError, match="not a Function"):
        CompiledRobot(robot, extra=("no_such_function",))


_BAD_CALLS = """
import numpy as np, casadi_manip as cm
robot = cm.MobileManipulator("consistent")
fast = robot.compiled()
q = np.zeros(4)
bad = [
    lambda: fast.forward_dynamics([1.0, 2.0, 3.0], q, q),
    lambda: fast.forward_dynamics(np.zeros(5), q, q),
    lambda: fast.forward_dynamics(np.zeros((4, 4)), q, q),
    lambda: fast.forward_dynamics("abcd", q, q),
    lambda: fast.forward_dynamics([np.nan, 0, 0, 0], q, q),
    lambda: fast.forward_dynamics([np.inf, 0, 0, 0], q, q),
    lambda: fast.forward_dynamics(q, q, q, np.zeros(5)),
    lambda: fast.forward_dynamics(np.array([1j, 0, 0, 0]), q, q),
    lambda: fast.forward_dynamics(np.array(["a", "b", "c", "d"], dtype=object), q, q),
    lambda: fast.forward_dynamics(q, q),
    lambda: fast.forward_dynamics(q, q, q, q, q, q),
    lambda: fast.forward_dynamics(q, q, q, force=np.zeros(6)),
    lambda: fast.forward_dynamics(q, q, q, p=np.zeros(robot.n_params - 1)),
    lambda: fast.forward_dynamics(q, q, q, None, np.full(robot.n_params, np.nan)),
    lambda: fast.forward_dynamics(q, q, q, np.zeros(6), robot.inertial_parameters(), p=None),
    lambda: fast.mass_matrix(None),
    lambda: fast.mass_matrix(3.0),
    lambda: fast.mass_matrix(q, "p"),
    lambda: fast.regressor(q, q),
    lambda: fast.tool_pose(np.zeros(4)),
]
for k, call in enumerate(bad):
    try:
        call()
    except ValueError:
        continue
    raise SystemExit(f"case {k} did not raise ValueError")
# Accepted: lists, integers, float32, non-contiguous views, (4, 1) columns; None is the default.
ref = fast.forward_dynamics(q + 0.1, q, q)
for x in ([0.1] * 4, np.full(4, 0.1, dtype=np.float32).astype(np.float64), np.full(8, 0.1)[::2],
          np.full((4, 1), 0.1)):
    assert np.allclose(fast.forward_dynamics(x, q, q), ref)
assert np.array_equal(fast.forward_dynamics(q + 0.1, q, q, None, None), ref)
assert np.array_equal(fast.forward_dynamics(q + 0.1, q, q, p=list(robot.inertial_parameters())), ref)
print("ok")
"""


def test_compiled_path_rejects_bad_input_without_crashing():
    """Run in a subprocess, so that a segfault shows as a failure rather than killing pytest."""
    proc = subprocess.run(
        [sys.executable, "-c", _BAD_CALLS], capture_output=True, text=True, timeout=300, check=False
    )
    assert proc.returncode == 0, proc.stderr + proc.stdout
    assert proc.stdout.strip() == "ok"


def test_missing_compiler_is_a_clear_error(robot, monkeypatch, tmp_path):
    monkeypatch.setenv("CC", "no-such-compiler-cc")
    monkeypatch.setenv("CASADI_MANIP_CACHE", str(tmp_path))
    x = ca.SX.sym("x")
    with pytest.raises(CompilerNotFoundError, match="apt-get install gcc"):
        compile_functions([ca.Function("nocc", [x], [x])], "nocc")


def test_cache_reuses_library_and_survives_concurrent_builds(tmp_path):
    env = dict(os.environ, CASADI_MANIP_CACHE=str(tmp_path))
    script = (
        "import casadi as ca; from casadi_manip.codegen import compile_functions; x = ca.SX.sym('x', 3); "
        "f = compile_functions([ca.Function('race', [x], [ca.sin(x) * 2])], 'race')['race']; "
        "print(float(f([1, 2, 3])[0]))"
    )
    procs = [
        subprocess.Popen([sys.executable, "-c", script], env=env, stdout=subprocess.PIPE, text=True)
        for _ in range(3)
    ]
    outs = [p.communicate(timeout=300)[0] for p in procs]
    assert all(p.returncode == 0 for p in procs)
    assert all(abs(float(o) - 2 * np.sin(1)) < 1e-15 for o in outs)
    libs = list(tmp_path.glob("*.so"))
    assert len(libs) == 1 and not [p for p in tmp_path.iterdir() if p.is_dir()]  # no temporary left
    mtime = libs[0].stat().st_mtime_ns
    subprocess.run([sys.executable, "-c", script], env=env, check=True, capture_output=True)
    assert libs[0].stat().st_mtime_ns == mtime  # loaded from the cache, not rebuilt


# ------------------------------------------------------------------ the bundle
# One bundle per robot, built once: the paper's robot (with the scenario the CLI gives it)
# and the 3-joint arm.
_BUNDLE_ROBOTS = {"paper": "consistent", "arm3": None}


@pytest.fixture(scope="module")
def bundles(tmp_path_factory):
    """``get(name) -> (Bundle, robot)``: the bundle of a robot, written and built with make once."""
    built = {}

    def get(name):
        if name not in built:
            robot = _model(_BUNDLE_ROBOTS[name] or "arm3")
            out = tmp_path_factory.mktemp(f"bundle_{name}")
            b = write_bundle(out, robot, **_scenario(robot))
            proc = subprocess.run(["make", "-C", str(out)], capture_output=True, text=True, check=False)
            assert proc.returncode == 0, proc.stdout + proc.stderr
            assert "warning" not in proc.stderr.lower(), proc.stderr
            built[name] = b, robot
        return built[name]

    return get


@pytest.fixture(scope="module", params=list(_BUNDLE_ROBOTS))
def bundle(request, bundles):
    return bundles(request.param)


def _bundle_functions(robot, b):
    """The Functions a bundle generated, rebuilt in Python, by name."""
    robot, loop = bundle_closed_loop(robot, b.controller, **_scenario(robot, b.controller, summary=False))
    fns = {n: robot.functions[n] for n in b.work if n in robot.functions.available()}
    fns["forward_dynamics"] = robot.check_functions["forward_dynamics"]  # qdd, then rcond (gh-17)
    fns.update(
        {
            loop.controller.name: loop.controller.function,
            "closed_loop_step": loop.rk4_step,
            "closed_loop_outputs": loop.outputs,
            "closed_loop_rollout": loop.rollout(b.n_steps),
        }
    )
    return robot, loop, {n: lean(f) for n, f in fns.items()}


def test_bundle_example_matches_python_fixed_step(bundle):
    b, robot = bundle
    csv = subprocess.run([str(b.folder / "example")], check=True, capture_output=True, text=True).stdout
    header, *rows = csv.strip().splitlines()
    table = np.array([[float(v) for v in r.split(",")] for r in rows])
    robot, loop = bundle_closed_loop(robot, b.controller, **_scenario(robot, b.controller, summary=False))
    n = robot.n_dof
    assert header.split(",")[:2] == ["t", f"q_{robot.joint_names[0]}"]
    assert table.shape == (b.n_steps + 1, 1 + 3 * n + 6)
    assert np.array_equal(table[0, 1 : 1 + n], robot.q_home)  # starts at q_home, at rest
    res = loop.run(robot.q_home, np.zeros(n), method="rk4", dt=b.dt)
    ours = np.column_stack([res.t, res.q, res.qd, res.tau, res.F_hat])
    assert np.abs(table - ours).max() <= 1e-9
    final = np.array(
        loop.rollout(b.n_steps)(
            loop.initial_state(robot.q_home, np.zeros(n)), 0.0, b.dt, loop.p_plant, loop.p_controller
        )
    )[:, -1]
    assert (
        np.abs(table[-1, 1 : 1 + 2 * n] - np.concatenate([final[0 : 2 * n : 2], final[1 : 2 * n : 2]])).max()
        <= 1e-9
    )
    assert np.abs(table[:, 1 : 1 + n] - table[0, 1 : 1 + n]).max() > 0.05  # the robot moved


def test_bundle_step_allocates_no_heap(bundle):
    b, _ = bundle
    proc = subprocess.run(["make", "-C", str(b.folder), "check"], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "heap allocations in 1000 steps: 0" in proc.stdout


def _header_blocks(header: str, notes: dict | None = None) -> dict[str, list[tuple[str, int, str, int, int]]]:
    """function -> [(arg|res, index, name, rows, cols)] read from the header's comment blocks;
    ``notes`` (if given) gets ``(function, name) -> what the header says it holds``."""
    blocks, current, last = {}, None, None
    for line in header.splitlines():
        m = re.match(r"/\* (\w+): \d+ inputs?, \d+ outputs?\.$", line)
        if m:
            current, function = blocks.setdefault(m.group(1), []), m.group(1)
            continue
        m = re.match(r" \*   (arg|res)\[(\d+)\]  (\w+) +(\d+)x(\d+)(.*)", line)
        if m and current is not None:
            current.append((m.group(1), int(m.group(2)), m.group(3), int(m.group(4)), int(m.group(5))))
            last = (function, m.group(3))
            if notes is not None:
                notes[last] = m.group(6).strip()
        elif current is not None and notes is not None and last and re.match(r" \* {20,}\S", line):
            notes[last] += " " + line[2:].strip()  # a wrapped note
        if line.endswith("*/"):
            current, last = None, None
    return blocks


def test_bundle_header_documents_every_input_and_output(bundle):
    b, robot = bundle
    header = (b.folder / "casadi_manip_bundle.h").read_text()
    blocks = _header_blocks(header)
    robot, _, fns = _bundle_functions(robot, b)
    assert set(blocks) == set(fns) == set(b.work)
    for name, f in fns.items():
        expected = [("arg", i, f.name_in(i), f.size1_in(i), f.size2_in(i)) for i in range(f.n_in())]
        expected += [("res", i, f.name_out(i), f.size1_out(i), f.size2_out(i)) for i in range(f.n_out())]
        assert blocks[name] == expected, name
    assert "p" in fns[b.controller].name_in() and {"p_plant", "p_controller"} <= set(
        fns["closed_loop_step"].name_in()
    )
    assert fns["forward_dynamics"].name_out() == ["qdd", "rcond"]
    joints = re.findall(r'^#define CASADI_MANIP_JOINT_\w+ (\d+) /\* "(.*)" \*/$', header, flags=re.MULTILINE)
    assert joints == [(str(i), n) for i, n in enumerate(robot.joint_names)]  # the joint order, once
    assert ", ".join(f'"{n}"' for n in robot.parameter_names[:3]) in header  # and the parameter order
    assert all(f'"{n}"' in header for n in robot.parameter_names)


# Every input and output whose entries carry a physical unit, with a unit it must name.
_UNITS = {
    "t": "[s]",
    "h": "[s]",
    "t0": "[s]",
    "q": "[rad or m]",
    "qd": "[rad/s or m/s]",
    "qdd": "[rad/s^2 or m/s^2]",
    "tau": "[N m or N]",
    "F": "[N]",
    "F_hat": "[N m]",
    "q_ref": "[rad or m]",
    "qd_ref": "[rad/s or m/s]",
    "qdd_ref": "[rad/s^2 or m/s^2]",
    "Cqd": "[N m or N]",
    "G": "[N m or N]",
    "D": "[kg m^2",
    "position": "[m]",
    "tool": "[m]",
    "tool_ref": "[m]",
    "X": "[rad, rad/s or m, m/s]",
    "pose": "[rad]",
}


def test_bundle_header_gives_every_input_and_output_what_it_holds_and_its_unit(bundle):
    """gh-13: a user can embed the bundle from the header alone: every argument and result
    has a description, the dimensional ones their unit, the parameters their order."""
    b, _ = bundle
    notes = {}
    _header_blocks((b.folder / "casadi_manip_bundle.h").read_text(), notes)
    assert len(notes) > 40
    missing = [key for key, note in notes.items() if not note]
    assert not missing, missing
    for (function, name), note in notes.items():
        if name in _UNITS:
            assert _UNITS[name] in note, (function, name, note)
        if name in ("p", "p_plant", "p_controller"):
            assert "parameter order" in note, (function, name, note)
    assert "state of the adaptive law (6 entries): the wrench estimate F_hat" in notes[("adaptive", "z")]


def _compiled_work_sizes(b, tmp_path) -> dict[str, list[int]]:
    """function -> what ``f_work()`` of the compiled bundle returns (sz_arg, sz_res, sz_iw, sz_w)."""
    lib = tmp_path / "bundle.so"
    subprocess.run(
        [
            os.environ.get("CC", "cc"),
            "-shared",
            "-fPIC",
            "-O0",
            "-o",
            str(lib),
            str(b.folder / "casadi_manip_bundle.c"),
            "-lm",
        ],
        check=True,
        capture_output=True,
    )
    dll = ctypes.CDLL(str(lib))
    sizes = {}
    for name in b.work:
        out = [ctypes.c_longlong() for _ in range(4)]
        assert getattr(dll, f"{name}_work")(*map(ctypes.byref, out)) == 0
        sizes[name] = [v.value for v in out]
    return sizes


def test_bundle_readme_work_sizes_equal_header_macros_and_functions(bundle, tmp_path):
    """gh-13: the README said sz_w 89 for forward_dynamics where the header and
    forward_dynamics_work() said 0 (the README took the un-leaned Function's sizes, the C was
    generated from the leaned one without avoid_stack). Now the README table, work_sizes.json,
    the *_SZ_* macros and f_work() of the compiled library are one set of numbers."""
    b, robot = bundle
    header = (b.folder / "casadi_manip_bundle.h").read_text()
    macros = {
        (m.group(1), m.group(2).lower()): int(m.group(3))
        for m in re.finditer(r"#define (\w+?)_SZ_(ARG|RES|IW|W) (\d+)", header)
    }
    readme = (b.folder / "README.md").read_text()
    rows = re.findall(
        r"^\| `(\w+)` \| (\d+) \| (\d+) \| (\d+) \| (\d+) \| (\d+) \|$", readme, flags=re.MULTILINE
    )
    _, _, fns = _bundle_functions(robot, b)
    compiled = _compiled_work_sizes(b, tmp_path)
    assert {r[0] for r in rows} == set(fns) == set(b.work) == set(compiled)
    for name, *sizes, nbytes in rows:
        f = fns[name]
        from_function = [int(f.sz_arg()), int(f.sz_res()), int(f.sz_iw()), int(f.sz_w())]
        from_header = [macros[(name, k)] for k in ("arg", "res", "iw", "w")]
        assert [int(s) for s in sizes] == from_header == list(b.work[name].values()) == compiled[name], name
        assert int(nbytes) == 8 * sum(from_header), name
        if f.is_a("SXFunction"):
            assert from_header == from_function, name  # every intermediate in w, none on the stack
        else:  # the rollout (MX, a mapaccum): the C needs at most what the Function does
            assert from_header[:3] == from_function[:3] and 0 < from_header[3] <= from_function[3], name
    assert b.work["closed_loop_step"]["sz_w"] > 0


def test_bundle_is_deterministic_and_sized_from_the_robot(bundle, tmp_path):
    b, robot = bundle
    again = write_bundle(tmp_path / "again", robot, **_scenario(robot))
    files = sorted(p.name for p in again.folder.iterdir())
    assert {
        "example.c",
        "check_noalloc.c",
        "timing.c",
        "control_loop.c",
        "Makefile",
        "CMakeLists.txt",
        "README.md",
    } <= set(files)
    assert all((b.folder / f).read_bytes() == (again.folder / f).read_bytes() for f in files)
    example = (b.folder / "example.c").read_text()
    assert f"#define N_DOF {b.n_dof}" in example and f"#define N_X {b.n_x}" in example
    robot, loop, _ = _bundle_functions(robot, b)
    assert f"P_PLANT[{robot.n_params}]" in example and f"P_CONTROLLER[{loop.p_controller.size}]" in example


def test_bundle_threads_and_mem_are_documented_and_true(bundle):
    """gh-13: the header and the README say what threads may do and what mem is, and the
    generated C backs it: no writable static or global variable, mem never read."""
    b, _ = bundle
    header = " ".join((b.folder / "casadi_manip_bundle.h").read_text().replace(" * ", " ").split())
    readme = " ".join((b.folder / "README.md").read_text().split())
    for text in THREAD_SAFETY:
        assert " ".join(text.split()) in header and text in readme
    source = (b.folder / "casadi_manip_bundle.c").read_text()
    check_reentrant(source)
    assert re.search(r"int adaptive_checkout\(void\) \{\s*return 0;\s*\}", source)
    with pytest.raises(RuntimeError, match="writable static or global variable, line 1"):
        check_reentrant("static casadi_real memory[10];\n" + source)
    with pytest.raises(RuntimeError, match="reads mem"):
        check_reentrant(
            source.replace("casadi_f0(arg, res, iw, w, mem)", "casadi_f0(arg, res, iw, w, mem + 1)")
        )


def test_bundle_times_one_call_and_runs_the_1khz_loop(bundles):
    """The timing of the README and docs/embedding.md: medians of the controller and of a
    closed-loop step; the 1 kHz loop of control_loop.c runs its cycles on the clock."""
    b, _ = bundles("paper")
    proc = subprocess.run(
        ["make", "-C", str(b.folder), "timing", "control_loop"], capture_output=True, text=True, check=False
    )
    assert proc.returncode == 0 and "warning" not in proc.stderr.lower(), proc.stdout + proc.stderr
    timing = subprocess.run(
        [str(b.folder / "timing"), "2000"], capture_output=True, text=True, check=True
    ).stdout
    medians = dict(re.findall(r"^(\w+) +median +([\d.]+) us", timing, flags=re.MULTILINE))
    assert set(medians) == {b.controller, "closed_loop_step"}, timing
    assert all(float(v) > 0 for v in medians.values()), timing  # the figures themselves belong to benchmarks/
    # The loop waits for its clock: absolute deadlines one period of 1 ms apart.
    _assert_paced_by_the_clock(b.folder / "control_loop.c", 1_000_000)
    loop = subprocess.run([str(b.folder / "control_loop"), "200"], capture_output=True, text=True, check=True)
    assert re.match(r"200 cycles at 1 kHz: \d+ overran the period", loop.stdout), loop.stdout


@pytest.mark.skipif(
    shutil.which("cmake") is None, reason="cmake is not installed: the CMake build is not tested"
)
def test_bundle_builds_with_cmake_and_make_check(bundles, tmp_path):
    """gh-13: the CMake build has a check target, as the Makefile has: cmake, then make check."""
    b, _ = bundles("arm3")  # one CMake build: the CMakeLists.txt is the same for every robot
    subprocess.run(["cmake", "-S", str(b.folder), "-B", str(tmp_path)], check=True, capture_output=True)
    subprocess.run(["cmake", "--build", str(tmp_path)], check=True, capture_output=True)
    assert (tmp_path / "example").exists()
    proc = subprocess.run(["make", "-C", str(tmp_path), "check"], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "heap allocations in 1000 steps: 0" in proc.stdout
    proc = subprocess.run(
        ["make", "-C", str(tmp_path), "timing", "control_loop"], capture_output=True, text=True, check=False
    )
    assert proc.returncode == 0 and (tmp_path / "timing").exists() and (tmp_path / "control_loop").exists(), (
        proc.stdout + proc.stderr
    )


def test_bundle_does_not_import_the_studies():
    code = (
        "import sys, casadi_manip.codegen.bundle; "
        "print([m for m in sys.modules if m.startswith('casadi_manip.studies')])"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert proc.stdout.strip() == "[]"


def test_codegen_cli(tmp_path, capsys):
    from casadi_manip.cli import main

    assert main(["codegen", "--out", str(tmp_path / "b"), "--controller", "impedance"]) == 0
    assert "closed_loop_step" in capsys.readouterr().out
    assert (tmp_path / "b" / "casadi_manip_bundle.h").exists()


def test_codegen_cli_with_a_urdf(tmp_path, capsys):
    from casadi_manip.cli import main

    robot = ur5()
    assert main(["codegen", "--out", str(tmp_path / "ur5"), "--robot", str(UR5)]) == 0
    assert "model ur5" in capsys.readouterr().out
    blocks = _header_blocks((tmp_path / "ur5" / "casadi_manip_bundle.h").read_text())
    assert ("arg", 8, "p", robot.n_params, 1) in blocks["adaptive"]
    assert ("arg", 1, "X", 2 * robot.n_dof + 6, 1) in blocks["closed_loop_step"]
    assert "#define N_DOF 6" in (tmp_path / "ur5" / "example.c").read_text()


def test_codegen_refuses_a_step_at_which_the_example_diverges(tmp_path):
    """gh-13: `codegen --dt 0.3` was accepted and the example blew up to 1e10. The step is
    checked by running the fixed-step loop first; nothing is written.  The limit it names is
    that of the loop linearized at the start: every h lambda in the RK4 stability region."""
    from casadi_manip.codegen.bundle import bundle_closed_loop, largest_stable_step

    out, robot = tmp_path / "bundle", cm.MobileManipulator()
    with pytest.raises(ValueError, match=r"dt = 0\.3 s.*stable up to about dt"):
        write_bundle(out, robot, "adaptive", dt=0.3, **_scenario(robot))
    assert not out.exists()
    _, loop = bundle_closed_loop(robot, "adaptive", **_scenario(robot, summary=False))
    X0 = loop.initial_state(np.full(4, 0.1), np.zeros(4))
    limit = largest_stable_step(loop, X0, 0.3)
    assert 1e-3 < limit < 0.3
    t, X, h = ca.SX.sym("t"), ca.SX.sym("X", loop.n_x), ca.SX.sym("h")
    ode = ca.Function("a", [t, X], [ca.jacobian(loop.ode(t, X, loop.p_plant, loop.p_controller), X)])
    lam = np.linalg.eigvals(np.array(ode(0.0, X0)))

    def amplification(step):  # RK4 on x' = lambda x
        z = step * lam
        return np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24).max()

    assert amplification(limit) <= 1 + 1e-9 < amplification(1.05 * limit)
    jac = ca.Function(
        "j", [t, X, h], [ca.jacobian(loop.rk4_step(t, X, h, loop.p_plant, loop.p_controller), X)]
    )

    def radius(step):  # the RK4 step of the loop itself, linearized at X0 (not a rest point)
        return np.abs(np.linalg.eigvals(np.array(jac(0.0, X0, step)))).max()

    assert radius(limit) <= 1 + 1e-5 and radius(1.05 * limit) > 1 + 1e-3


def test_the_step_limit_leaves_out_the_neutral_modes():
    """issue 19: the bisection on the spectral radius of the RK4 step took the unidentified
    wrench and parameter directions (eigenvalue 0, defective: computed 1 + 1e-8) for unstable
    and put the limit of the paper's combined law at 0.1 ms; its fastest mode is 237 rad/s."""
    from casadi_manip.codegen.bundle import largest_stable_step

    robot = cm.MobileManipulator()
    _, loop = bundle_closed_loop(robot, "combined")
    X0 = loop.initial_state(robot.q_home, np.zeros(4))
    assert 0.01 < largest_stable_step(loop, X0, 1.0) < 0.013


def test_a_refused_step_names_gains_that_are_stable_at_it(tmp_path):
    """issue 19: the paper robot's adaptive_dinv (Eq. 65's Gamma with the D^-1 update) is unstable
    at 1 ms at its Eq. 62 start, but its run stayed finite (9.7 rad from the reference) and the
    bundle was written.  It is refused now, and the refusal gives the law's gains scaled to be
    stable at that step, computed and checked: passed back, the bundle is written."""
    import tomllib

    from casadi_manip.control.defaults import GAIN_RATES

    robot = cm.MobileManipulator()
    out = tmp_path / "bundle"
    with pytest.raises(ValueError) as info:
        write_bundle(out, robot, "adaptive_dinv", **_scenario(robot, "adaptive_dinv"))
    message = str(info.value)
    assert not out.exists()
    assert re.search(
        r"dt = 0\.001 s \(--dt\): .* is unstable at its start; .* stable up to about dt = 0\.000968 s",
        message,
    )
    c = float(re.search(r"scaled by c = ([\d.]+) would be stable at dt = 0\.001 s", message).group(1))
    assert 0.8 < c < 0.968
    lines = re.search(r"--gains FILE\.toml holding (.*)$", message).group(1)
    gains = tomllib.loads(lines.replace("; ", "\n"))
    assert sorted(gains) == ["Gam", "Lam"] and all(GAIN_RATES[k] for k in gains)
    np.testing.assert_allclose(gains["Lam"], cm.paper.LAMBDA_EQ65 * c, rtol=2e-3)
    b = write_bundle(out, robot, "adaptive_dinv", gains=gains, **_scenario(robot, "adaptive_dinv"))
    written = tomllib.loads((b.folder / "gains.toml").read_text())
    np.testing.assert_allclose(written["Lam"], gains["Lam"], rtol=1e-15)
    np.testing.assert_allclose(written["Gam"], gains["Gam"], rtol=1e-15)


def test_codegen_bundle_runs_at_its_own_rate_and_its_gains_come_back(tmp_path, capsys):
    """issue 19, end to end on the panda (a 7-joint arm, light wrist) with slotine_li and its
    defaults derived from the robot: codegen --dt 0.002 builds with the strict flags, the
    example runs, control_loop.c and the README say 500 Hz and 0.002 s (not a fixed 1 kHz) and
    the loop waits for its clock; gains.toml passed back with --gains gives the same gains."""
    import tomllib

    from casadi_manip.cli import main

    panda = Path(__file__).parents[1] / "data" / "robots" / "panda.urdf"
    out = tmp_path / "panda"
    args = ["codegen", "--robot", str(panda), "--controller", "slotine_li", "--dt", "0.002"]
    assert main([*args, "--out", str(out)]) == 0
    assert "gains.toml" in capsys.readouterr().out
    loop_c = (out / "control_loop.c").read_text()
    assert "#define PERIOD_NS 2000000L /* 500 Hz: the bundle's dt, 0.002 s */" in loop_c
    assert "cycles at 500 Hz" in loop_c and "1 kHz" not in loop_c
    readme = (out / "README.md").read_text()
    assert "500 Hz loop" in readme and "1 kHz" not in readme
    proc = subprocess.run(
        ["make", "-C", str(out), "example", "control_loop"], capture_output=True, text=True, check=False
    )
    assert proc.returncode == 0 and "warning" not in proc.stderr.lower(), proc.stdout + proc.stderr
    csv = subprocess.run([str(out / "example")], check=True, capture_output=True, text=True).stdout
    table = np.array([[float(v) for v in r.split(",")] for r in csv.strip().splitlines()[1:]])
    n = 8
    assert table.shape[0] == 501 and np.abs(table[:, 1 : 1 + n] - table[0, 1 : 1 + n]).max() < 0.2
    _assert_paced_by_the_clock(out / "control_loop.c", 2_000_000)
    run = subprocess.run([str(out / "control_loop"), "5"], capture_output=True, text=True, check=True)
    assert re.match(r"5 cycles at 500 Hz: \d+ overran the period", run.stdout), run.stdout
    first = tomllib.loads((out / "gains.toml").read_text())
    assert sorted(first) == ["F_hat0", "Gam", "K", "Lam"] and first["Lam"] == 20.0
    again = tmp_path / "again"
    assert main([*args, "--out", str(again), "--gains", str(out / "gains.toml")]) == 0
    assert tomllib.loads((again / "gains.toml").read_text()) == first


@pytest.mark.parametrize(
    "text,match",
    [
        (
            "Lam = 10.0\nGam = 1.0\n",
            r"unknown gain\(s\) Gam of controller 'feedback_linearization'; it takes Lam",
        ),
        ("Lam = [1.0, 2.0]\n", r"Lambda must be a scalar, 4 diagonal entries or a 4x4 matrix"),
        ("Lam = -1.0\n", r"Lambda must be positive definite"),
        ('Lam = "big"\n', r"Lam must be a number, a list of numbers"),
        ("Lam = [[1.0, 2.0], [3.0]]\n", r"Lam must be a number"),
        ("[adaptive]\nLam = 1.0\n", r"\[adaptive\] is not a table of a controller this command makes"),
        ("Lam = \n", r"malformed TOML"),
    ],
)
def test_codegen_refuses_bad_gains_before_any_work(tmp_path, capsys, text, match):
    """issue 19: --gains FILE.toml; each problem is a message naming --gains and the file, exit
    2, nothing written."""
    from casadi_manip.cli import main

    path = tmp_path / "g.toml"
    path.write_text(text)
    out = tmp_path / "b"
    args = ["codegen", "--out", str(out), "--controller", "feedback_linearization", "--gains", str(path)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"casadi-manip: error: --gains {path}: ") and re.search(match, err), err
    assert not out.exists()


def _assert_paced_by_the_clock(source, period_ns: int) -> None:
    """``control_loop.c`` sleeps to absolute deadlines ``period_ns`` apart (read from its source,
    not timed: the machine's speed says nothing about it)."""
    text = source.read_text()
    assert re.search(rf"#define PERIOD_NS {period_ns}L\b", text), re.findall(r"#define PERIOD_NS .*", text)
    assert "tick.tv_nsec += PERIOD_NS;" in text
    assert "clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &tick, NULL)" in text
