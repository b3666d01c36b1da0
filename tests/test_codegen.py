"""Generated C against the interpreted Functions, the fast call path, the bundle, the cache.

CasADi's own test pattern: generate C, compile with -Wall -Wextra -Werror, load it back
with ``casadi.external``, compare with the interpreted Function at random inputs.
"""

import os
import shutil
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.codegen import CompilerNotFoundError, compile_functions, generate_c
from casadi_manip.codegen.bundle import bundle_closed_loop, write_bundle
from casadi_manip.control import make_controller

pytestmark = pytest.mark.skipif(shutil.which(os.environ.get("CC", "cc")) is None, reason="no C compiler")


@pytest.fixture(scope="module")
def robot():
    return cm.MobileManipulator("consistent")


def _random_inputs(fn, rng):
    return [rng.uniform(-1.5, 1.5, fn.size_in(i)) for i in range(fn.n_in())]


@pytest.mark.parametrize("model", cm.MobileManipulator.models())
def test_generated_robot_functions_equal_interpreted(model):
    robot = cm.MobileManipulator(model)
    functions = list(robot.functions.values())
    compiled = compile_functions(functions, f"test_{model}")
    rng = np.random.default_rng(7)
    for fn in functions:
        ext = compiled[fn.name()]
        for _ in range(20):
            args = _random_inputs(fn, rng)
            for ref, got in zip(fn.call(args), ext.call(args)):
                ref, got = np.array(ref), np.array(got)
                assert np.abs(got - ref).max() <= 1e-12 * max(1.0, np.abs(ref).max()), fn.name()


def test_generated_controllers_and_closed_loop_equal_interpreted(robot):
    _, loop = bundle_closed_loop("consistent", "adaptive")
    functions = [make_controller(n, robot).function for n in ("feedforward", "feedback_linearization",
                                                               "impedance", "adaptive")]
    functions += [loop.rk4_step, loop.outputs, loop.rollout(50)]
    compiled = compile_functions(functions, "test_control")
    rng = np.random.default_rng(8)
    for fn in functions:
        for _ in range(10):
            args = _random_inputs(fn, rng)
            if fn.name() == "closed_loop_rollout":
                args[2] = np.array([1e-3])
            for ref, got in zip(fn.call(args), compiled[fn.name()].call(args)):
                ref, got = np.array(ref), np.array(got)
                assert np.abs(got - ref).max() <= 1e-12 * max(1.0, np.abs(ref).max()), fn.name()


def test_generated_c_is_deterministic(robot, tmp_path):
    fns = [robot.functions["forward_dynamics"], robot.functions["mass_matrix"]]
    a = generate_c(fns, "model", tmp_path / "a")[0].read_bytes()
    b = generate_c(fns, "model", tmp_path / "b")[0].read_bytes()
    assert a == b


def test_forward_dynamics_signature(robot):
    fd = robot.functions["forward_dynamics"]
    assert fd.name_in() == ["q", "qd", "tau", "F"] and fd.name_out() == ["qdd"]
    assert [fd.size1_in(i) for i in range(4)] == [4, 4, 4, 6] and fd.size1_out(0) == 4


def test_compiled_robot_matches_robot(robot):
    fast = robot.compiled()
    assert robot.compiled() is fast  # built once
    rng = np.random.default_rng(9)
    for _ in range(50):
        q, qd, tau, F = rng.normal(size=4), rng.normal(size=4), rng.normal(size=4), rng.normal(size=6)
        q7 = rng.normal(size=7)
        pairs = [(fast.forward_dynamics(q, qd, tau, F), robot.forward_dynamics(q, qd, tau, F)),
                 (fast.forward_dynamics(q, qd, tau), robot.forward_dynamics(q, qd, tau)),
                 (fast.inverse_dynamics(q, qd, tau, wrench=F), robot.inverse_dynamics(q, qd, tau, F)),
                 (fast.mass_matrix(q), robot.mass_matrix(q)),
                 (fast.coriolis_matrix(q, qd), robot.coriolis_matrix(q, qd)),
                 (fast.gravity_vector(q), robot.gravity_vector(q)),
                 (fast.wrench_jacobian(q), robot.wrench_jacobian(q)),
                 (fast.tool_pose(q7), robot.tool_pose(q7)), (fast.tool_jacobian(q7), robot.tool_jacobian(q7))]
        for got, ref in pairs:
            assert got.shape == ref.shape
            assert np.abs(got - ref).max() <= 1e-12 * max(1.0, np.abs(ref).max())


_BAD_CALLS = """
import numpy as np, casadi_manip as cm
fast = cm.MobileManipulator("consistent").compiled()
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
    lambda: fast.forward_dynamics(q, q, q, q, q),
    lambda: fast.forward_dynamics(q, q, q, force=np.zeros(6)),
    lambda: fast.mass_matrix(None),
    lambda: fast.mass_matrix(3.0),
    lambda: fast.tool_pose(np.zeros(4)),
]
for k, call in enumerate(bad):
    try:
        call()
    except ValueError:
        continue
    raise SystemExit(f"case {k} did not raise ValueError")
# Accepted: lists, integers, float32, non-contiguous views, (4, 1) columns.
ref = fast.forward_dynamics(q + 0.1, q, q)
for x in ([0.1] * 4, np.full(4, 0.1, dtype=np.float32).astype(np.float64), np.full(8, 0.1)[::2],
          np.full((4, 1), 0.1)):
    assert np.allclose(fast.forward_dynamics(x, q, q), ref)
print("ok")
"""


def test_compiled_path_rejects_bad_input_without_crashing():
    """Run in a subprocess, so that a segfault shows as a failure rather than killing pytest."""
    proc = subprocess.run([sys.executable, "-c", _BAD_CALLS], capture_output=True, text=True, timeout=300,
                          check=False)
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
    script = ("import casadi as ca; from casadi_manip.codegen import compile_functions; x = ca.SX.sym('x', 3); "
              "f = compile_functions([ca.Function('race', [x], [ca.sin(x) * 2])], 'race')['race']; "
              "print(float(f([1, 2, 3])[0]))")
    procs = [subprocess.Popen([sys.executable, "-c", script], env=env, stdout=subprocess.PIPE, text=True)
             for _ in range(3)]
    outs = [p.communicate(timeout=300)[0] for p in procs]
    assert all(p.returncode == 0 for p in procs)
    assert all(abs(float(o) - 2 * np.sin(1)) < 1e-15 for o in outs)
    libs = list(tmp_path.glob("*.so"))
    assert len(libs) == 1 and not [p for p in tmp_path.iterdir() if p.is_dir()]  # no temporary left
    mtime = libs[0].stat().st_mtime_ns
    subprocess.run([sys.executable, "-c", script], env=env, check=True, capture_output=True)
    assert libs[0].stat().st_mtime_ns == mtime  # loaded from the cache, not rebuilt


@pytest.fixture(scope="module")
def bundle(tmp_path_factory):
    out = tmp_path_factory.mktemp("bundle")
    b = write_bundle(out)
    subprocess.run(["make", "-C", str(out)], check=True, capture_output=True)
    return b


def test_bundle_example_matches_python_fixed_step(bundle):
    csv = subprocess.run([str(bundle.folder / "example")], check=True, capture_output=True, text=True).stdout
    header, *rows = csv.strip().splitlines()
    table = np.array([[float(v) for v in r.split(",")] for r in rows])
    assert header.split(",")[:2] == ["t", "q0"] and table.shape == (1001, 19)
    _, loop = bundle_closed_loop("consistent", "adaptive")
    res = loop.run(np.full(4, 0.1), np.zeros(4), method="rk4", dt=1e-3)
    ours = np.column_stack([res.t, res.q, res.qd, res.tau, res.F_hat])
    assert np.abs(table - ours).max() <= 1e-9


def test_bundle_step_allocates_no_heap(bundle):
    proc = subprocess.run(["make", "-C", str(bundle.folder), "check"], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "heap allocations in 1000 steps: 0" in proc.stdout


def test_bundle_reports_work_sizes(bundle):
    assert bundle.work["forward_dynamics"]["sz_w"] > 0 and bundle.work["adaptive"]["sz_arg"] >= 8
    readme = (bundle.folder / "README.md").read_text()
    assert "adaptive_SZ_W" in readme and "| `closed_loop_step` |" in readme


@pytest.mark.skipif(shutil.which("cmake") is None, reason="no cmake")
def test_bundle_builds_with_cmake(bundle, tmp_path):
    subprocess.run(["cmake", "-S", str(bundle.folder), "-B", str(tmp_path)], check=True, capture_output=True)
    subprocess.run(["cmake", "--build", str(tmp_path)], check=True, capture_output=True)
    assert (tmp_path / "example").exists()


def test_codegen_cli(tmp_path, capsys):
    from casadi_manip.cli import main

    assert main(["codegen", "--out", str(tmp_path / "b"), "--controller", "impedance"]) == 0
    assert "closed_loop_step" in capsys.readouterr().out
    assert (tmp_path / "b" / "casadi_manip_bundle.h").exists()
