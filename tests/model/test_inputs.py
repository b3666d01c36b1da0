"""Models under hostile input, third round (issue 17): ``compiled()`` from many threads,
models that pickle, long chains refused up front, and clear messages for odd URDF paths
and texts, absurd limits and parameters, a read-only cache, an ill-conditioned mass matrix
and denormal numbers."""

import json
import os
import pickle
import stat
import threading
from pathlib import Path

import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip import _budget
from casadi_manip.cli import main
from casadi_manip.codegen import compiler
from casadi_manip.model import urdf

DATA = Path(__file__).resolve().parents[1] / "data" / "robots"
_LINK = (
    '<link name="{name}"><inertial><origin xyz="0.5 0 0"/><mass value="{mass}"/>'
    '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>'
)


def two_link_urdf(limit: str = "3") -> str:
    """A two-joint arm whose joints have position limits ``-limit, limit``."""
    joint = (
        '<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
        '<origin xyz="{x} 0 0"/><axis xyz="{axis}"/>'
        f'<limit lower="-{limit}" upper="{limit}" effort="10" velocity="2"/></joint>'
    )
    return "\n".join(
        [
            '<robot name="two">',
            '<link name="base"/>',
            joint.format(name="j1", parent="base", child="l1", x=0, axis="0 0 1"),
            _LINK.format(name="l1", mass=1),
            joint.format(name="j2", parent="l1", child="l2", x=1, axis="0 1 0"),
            _LINK.format(name="l2", mass=1),
            "</robot>",
        ]
    )


def two_joint_robot(**kwargs) -> cm.Robot:
    return cm.Robot.from_dh(
        [{"a": 1.0, "alpha": 0.0, "d": 0.0}, {"a": 1.0, "alpha": 0.5, "d": 0.0}], masses=[1.0, 1.0], **kwargs
    )


def random_calls(robot, seed: int = 7, n: int = 5):
    """forward_dynamics, inverse_dynamics and mass_matrix of ``robot`` (a model or a compiled
    one) at ``n`` random states."""
    rng = np.random.default_rng(seed)
    n_dof = robot.robot.n_dof if isinstance(robot, cm.codegen.CompiledRobot) else robot.n_dof
    out = []
    for _ in range(n):
        q, qd, u = rng.uniform(-1, 1, (3, n_dof))
        wrench = rng.uniform(-1, 1, 6)
        out += [
            robot.forward_dynamics(q, qd, u, wrench),
            robot.inverse_dynamics(q, qd, u, wrench),
            robot.mass_matrix(q),
        ]
    return out


def assert_bitwise_equal(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=False):
        assert x.shape == y.shape and x.tobytes() == y.tobytes()


# ------------------------------------------------------------------ threads
def test_compiled_from_many_threads_builds_once(tmp_path, monkeypatch):
    """8 threads asking a fresh robot for ``compiled()`` at once (a fresh cache): 7 of them
    raised KeyError('forward_dynamics') while the first built it.  All get the same one."""
    monkeypatch.setenv("CASADI_MANIP_CACHE", str(tmp_path))
    robot = two_joint_robot()
    barrier = threading.Barrier(8)
    results: list = [None] * 8

    def ask(i):
        barrier.wait()
        try:
            results[i] = robot.compiled()
        except Exception as exc:  # noqa: BLE001 - recorded for the assertion
            results[i] = exc

    threads = [threading.Thread(target=ask, args=(i,)) for i in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(r is results[0] for r in results), results
    assert isinstance(results[0], cm.codegen.CompiledRobot)


# ------------------------------------------------------------------ pickling
def test_robots_pickle_from_urdf_and_from_dh():
    """A Robot pickles (for Dask workers, for saving) and comes back with identical numbers."""
    for robot in (cm.Robot.from_urdf(DATA / "double_pendulum.urdf"), two_joint_robot()):
        robot.controller_defaults = {"Lambda": np.array([1.0, 2.0])}
        back = pickle.loads(pickle.dumps(robot))
        assert type(back) is cm.Robot and back.joint_names == robot.joint_names
        assert back.parameter_names == robot.parameter_names
        np.testing.assert_array_equal(back.lower, robot.lower)
        assert not back.joints[0].origin.flags.writeable and not back.bodies[0].inertia.flags.writeable
        np.testing.assert_array_equal(back.controller_defaults["Lambda"], [1.0, 2.0])
        assert_bitwise_equal(random_calls(back), random_calls(robot))


def test_mobile_manipulators_pickle():
    for model in ("consistent", "eq39", cm.PaperReading(n_wheels=2)):
        robot = cm.MobileManipulator(model)
        back = pickle.loads(pickle.dumps(robot))
        assert type(back) is cm.MobileManipulator and back.model == robot.model
        assert back.controller_defaults.keys() == robot.controller_defaults.keys()
        assert_bitwise_equal(random_calls(back), random_calls(robot))


def test_compiled_robot_pickles_and_reloads_from_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("CASADI_MANIP_CACHE", str(tmp_path))
    robot = two_joint_robot()
    fast = robot.compiled()

    def no_compiling(*args, **kwargs):
        raise AssertionError("unpickling compiled the model again instead of loading it from the cache")

    monkeypatch.setattr(compiler, "_compile", no_compiling)
    back = pickle.loads(pickle.dumps(fast))
    assert back.methods == fast.methods
    assert back.robot.compiled() is back  # the unpickled robot's own compiled()
    assert_bitwise_equal(random_calls(back), random_calls(fast))
    assert_bitwise_equal(random_calls(back.robot), random_calls(robot))


# ------------------------------------------------------------------ long chains
def test_long_chains_are_refused_before_they_are_built(monkeypatch):
    """60 joints took 31 s, 200 ran past 300 s at 1.8 GB: beyond MAX_JOINTS the robot is
    refused at once, naming its length and what it would need; max_joints overrides."""
    from casadi_manip.model.robot import MAX_JOINTS

    n = MAX_JOINTS + 1
    rows = [{"a": 0.1, "alpha": 0.3, "d": 0.05}] * n
    with pytest.raises(
        ValueError, match=rf"{n} joints.*max_joints={MAX_JOINTS}.*B of memory.*max_joints={n}"
    ):
        cm.Robot.from_dh(rows, masses=[1.0] * n)
    with pytest.raises(ValueError, match="100000 joints"):  # refused before its tree is made
        cm.Robot.from_dh(rows[:1] * 10**5, masses=[1.0] * 10**5)
    with pytest.raises(ValueError, match="3 joints"):
        cm.Robot.from_dh(rows[:3], masses=[1.0] * 3, max_joints=2)
    assert cm.Robot.from_dh(rows[:3], masses=[1.0] * 3, max_joints=3).n_dof == 3
    monkeypatch.setattr(
        _budget, "available_memory", lambda: 10**8
    )  # the override does not skip the memory check
    with pytest.raises(ValueError, match="a robot of 40 joints would need about .* of memory"):
        cm.Robot.from_dh(rows[:40], masses=[1.0] * 40, max_joints=40)


# ------------------------------------------------------------------ URDF paths and texts
def test_urdf_paths_that_are_not_files_say_what_they_are(tmp_path, monkeypatch):
    with pytest.raises(ValueError, match="is a directory"):
        cm.Robot.from_urdf(tmp_path)
    fifo = tmp_path / "pipe.urdf"
    os.mkfifo(fifo)
    with pytest.raises(ValueError, match="is a named pipe.*not a regular file"):
        cm.Robot.from_urdf(fifo)
    with pytest.raises(ValueError, match="is a character device, not a regular file"):
        cm.Robot.from_urdf(os.devnull)
    with pytest.raises(ValueError, match="does not exist"):
        cm.Robot.from_urdf(tmp_path / "missing.urdf")
    big = tmp_path / "big.urdf"
    big.write_text(two_link_urdf())
    monkeypatch.setattr(urdf, "MAX_URDF_BYTES", 100)
    with pytest.raises(ValueError, match=r"larger than .*MAX_URDF_BYTES"):
        cm.Robot.from_urdf(big)
    with pytest.raises(ValueError, match=r"larger than .*MAX_URDF_BYTES"):
        cm.Robot.from_urdf(two_link_urdf())


def test_urdf_text_with_a_byte_order_mark_is_xml():
    text = two_link_urdf()
    reference = cm.Robot.from_urdf(text)
    for variant in ("\ufeff" + text, "\ufeff  \n" + text, '\ufeff<?xml version="1.0"?>\n' + text):
        assert_bitwise_equal(random_calls(cm.Robot.from_urdf(variant)), random_calls(reference))
    with pytest.raises(ValueError, match="not URDF XML"):
        cm.Robot.from_urdf("robot name='two'>\n<link name='base'/>")


# ------------------------------------------------------------------ absurd numbers
def test_limits_of_1e308_give_a_robot_and_its_controllability(tmp_path, capsys):
    """URDF limits of +-1e308 (an exporter's "none") gave an OverflowError traceback."""
    robot = cm.Robot.from_urdf(two_link_urdf("1e308"))
    q = robot.random_configuration(np.random.default_rng(1))
    assert np.all(np.isfinite(q)) and np.all(np.abs(q) <= np.pi)
    path = tmp_path / "wide.urdf"
    path.write_text(two_link_urdf("1e308"))
    code = main(["controllability", "--robot", str(path), "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    report = json.loads(out)
    assert report["state_scale"][0::2] == [np.pi, np.pi]  # scaled as joints without limits
    assert all(np.isfinite(report["gramian_eigenvalues"]))


def test_a_400_digit_parameter_of_a_urdf_robot_is_refused(tmp_path, capsys):
    robot = cm.Robot.from_urdf(two_link_urdf())
    params = tmp_path / "p.toml"
    params.write_text(f"[parameters]\nm_l1 = {'9' * 400}\n")
    with pytest.raises(ValueError, match="m_l1 must be a real number within the float range"):
        robot.parameters_from_toml(params)
    path = tmp_path / "two.urdf"
    path.write_text(two_link_urdf())
    code = main(["controllability", "--robot", str(path), "--params", str(params)])
    err = capsys.readouterr().err
    assert code == 2 and "--params" in err and "m_l1" in err and "Traceback" not in err


def test_parameter_files_with_keys_inside_and_outside_the_table_are_refused_for_every_robot(tmp_path, capsys):
    """--params of a URDF robot ignored the top-level keys when a [parameters] table was
    present; the paper's robot refused such a file.  Both refuse it now, and the command
    line names --params for every problem of the file (a negative mass too)."""
    robot = cm.Robot.from_urdf(two_link_urdf())
    mixed = tmp_path / "mixed.toml"
    mixed.write_text("m_l2 = 2.0\n[parameters]\nm_l1 = 3.0\n")
    with pytest.raises(ValueError, match=r"either at top level or in a \[parameters\] table.*m_l2"):
        robot.parameters_from_toml(mixed)
    path = tmp_path / "two.urdf"
    path.write_text(two_link_urdf())
    negative = tmp_path / "negative.toml"
    negative.write_text("m_l1 = -1.0\n")
    for params, message in ((mixed, "not both"), (negative, "mass must be non-negative")):
        assert main(["controllability", "--robot", str(path), "--params", str(params)]) == 2
        err = capsys.readouterr().err
        assert err.startswith("casadi-manip: error: --params: ") and message in err, err
    mixed.write_text("m2 = 2.0\n[parameters]\nm1 = 3.0\n")
    with pytest.raises(ValueError, match=r"either at top level or in a \[parameters\] table.*m2"):
        cm.Parameters.from_toml(mixed)
    top = tmp_path / "top.toml"
    top.write_text("m_l2 = 2.0\n")
    assert robot.parameters_from_toml(top)[robot.parameter_names.index("m_l2")] == 2.0


# ------------------------------------------------------------------ the cache
def test_a_read_only_cache_is_named_with_the_way_out(tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    cache.mkdir(mode=0o700)
    cache.chmod(stat.S_IRUSR | stat.S_IXUSR)
    monkeypatch.setenv("CASADI_MANIP_CACHE", str(cache))
    if os.geteuid() == 0:  # root writes anywhere: make the access check see what any other user would
        real_access = os.access
        monkeypatch.setattr(
            os,
            "access",
            lambda path, mode, **kw: (
                real_access(path, mode, **kw) and not (mode & os.W_OK and Path(path) == cache)
            ),
        )
    try:
        with pytest.raises(ValueError, match=r"cache folder .*cache is not writable.*CASADI_MANIP_CACHE"):
            two_joint_robot().compiled()
    finally:
        cache.chmod(stat.S_IRWXU)


# ------------------------------------------------------------------ the mass matrix
def test_an_ill_conditioned_mass_matrix_is_not_said_to_move_no_mass():
    """A finite, extreme scaling (a 1e-14 kg link after a 1 kg one) is refused as
    ill-conditioned with its reciprocal condition; "moves no mass" only when true."""
    rows = [{"a": 1.0, "alpha": 0.0, "d": 0.0}, {"a": 1.0, "alpha": 0.0, "d": 0.0}]
    with pytest.raises(ValueError, match="ill-conditioned.*reciprocal condition") as info:
        cm.Robot.from_dh(rows, masses=[1.0, 1e-14])
    assert "no mass" not in str(info.value) and "joint2" in str(info.value)
    with pytest.raises(ValueError, match=r"joint\(s\) \['joint2'\] move no mass"):
        cm.Robot.from_dh(rows, masses=[1.0, 0.0])


def test_denormal_numbers_keep_their_controllability_rank():
    """[B AB] of denormal entries lost its rank in the SVD (precision below 1e-308); the
    matrix is scaled by a power of two first, so rank and condition do not depend on it."""
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[1e-320], [5e-324]])
    tiny, scaled = cm.controllability(A, B), cm.controllability(A, B * 2.0**1000)
    assert tiny.rank == scaled.rank == 2 and tiny.controllable
    assert np.isfinite(tiny.condition_number) and tiny.condition_number == scaled.condition_number
