"""The split build of a robot's C (issue 22): ``Robot.split_functions`` (the recursions as calls of
small Functions shared by the joints, ``rnea.Calls``) and ``compiled()`` built from them.

The split Functions against the inline SX ones (interpreted, 1e-12 relative to the largest entry)
on a 12-joint chain, URDF robots (the UR5, the Panda and its mimic finger, Baxter's tree with
two tools) and a joint model; the compiled split build against the numpy methods (1e-12) on the
chain and the UR5, with a wrench and off-nominal parameters; the choice rule (a small robot
stays inline), the ``build`` argument, pickling, and a mass matrix that is not positive
definite refused as on the inline path.  No assertion on time.
"""

import math
import os
import pickle
import shutil
from pathlib import Path

import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.codegen import compiled as compiled_module
from casadi_manip.codegen.compiled import CompiledRobot
from casadi_manip.model.tree import Body

ROBOTS = Path(__file__).parents[1] / "data" / "robots"
RTOL = 1e-12  #: split against inline, relative to the largest entry of the inline result (at least 1)


def compiles(test):
    """A test that compiles C: skipped without a compiler, marked ``needs_cc``."""
    no_cc = shutil.which(os.environ.get("CC", "cc")) is None
    return pytest.mark.needs_cc(pytest.mark.skipif(no_cc, reason="no C compiler")(test))


def chain(n: int, joint_model=None) -> cm.Robot:
    """A serial chain of ``n`` revolute joints (DH ``a = 0.3``, ``d = 0.1``, ``alpha = +-pi/2``,
    one joint oblique) with random physical bodies."""
    rng = np.random.default_rng(n)
    bodies = []
    for i in range(n):
        A = 0.15 * rng.normal(size=(3, 3))
        S = A @ A.T
        bodies.append(
            Body(
                f"link{i + 1}",
                float(rng.uniform(0.5, 3.0)),
                rng.uniform(-0.15, 0.15, 3),
                np.trace(S) * np.eye(3) - S,
            )
        )
    rows = [{"a": 0.3, "alpha": (1 if i % 2 == 0 else -1) * math.pi / 2, "d": 0.1} for i in range(n)]
    rows[3]["alpha"] = 0.7  # an axis not along a coordinate axis of its parent's frame
    return cm.Robot.from_dh(rows, bodies=bodies, name=f"chain{n}", joint_model=joint_model)


def _urdf(name: str, **kwargs) -> cm.Robot:
    path = ROBOTS / name
    if not path.exists():
        pytest.skip(f"tests/data/robots/{name} is not there")
    return cm.Robot.from_urdf(path, **kwargs)


def _close(got, ref, rtol=RTOL):
    got, ref = np.asarray(got, dtype=float), np.asarray(ref, dtype=float)
    assert got.shape == ref.shape
    assert np.all(np.isfinite(ref))
    np.testing.assert_allclose(got, ref, rtol=0, atol=rtol * max(1.0, float(np.abs(ref).max())))


def _inputs(robot, fn, rng):
    """Random inputs of ``fn`` in its input order: a configuration within the limits, an interleaved
    state, random rates, torques and wrench, parameters 0.7 to 1.3 times the nominal ones."""
    out = []
    for name in fn.name_in():
        if name == "q":
            out.append(robot.random_configuration(rng))
        elif name == "x":
            out.append(cm.interleave(robot.random_configuration(rng), rng.uniform(-2, 2, robot.n_dof)))
        elif name == "p":
            out.append(robot.inertial_parameters() * rng.uniform(0.7, 1.3, robot.n_params))
        else:
            out.append(rng.uniform(-2, 2, fn.numel_in(fn.name_in().index(name))))
    return out


@pytest.fixture(scope="module")
def chain12():
    return chain(12)


@pytest.fixture(scope="module")
def ur5():
    return _urdf("ur5_robot.urdf", tool="tool0")


@pytest.mark.parametrize(
    "make",
    [
        pytest.param(lambda: chain(12), id="chain12"),
        pytest.param(lambda: chain(12, joint_model="coulomb-viscous"), id="chain12-joint-model"),
        pytest.param(lambda: _urdf("ur5_robot.urdf", tool="tool0"), id="ur5"),
        pytest.param(lambda: _urdf("panda.urdf"), id="panda-mimic"),
        pytest.param(lambda: _urdf("baxter.urdf", tool=["left_gripper", "right_gripper"]), id="baxter-tree"),
    ],
)
def test_split_functions_equal_the_inline_ones(make):
    robot = make()
    rng = np.random.default_rng(3)
    names = robot.split_functions.available()
    assert set(names) == {
        "forward_dynamics",
        "inverse_dynamics",
        "mass_matrix",
        "coriolis_vector",
        "gravity_vector",
        "regressor",
        "linearization",
    }
    for name in names:
        inline, split = robot.functions[name], robot.split_functions[name]
        assert split.name_in() == inline.name_in() and split.name_out() == inline.name_out()
        for _ in range(3):
            args = _inputs(robot, inline, rng)
            for got, ref in zip(split.call(args), inline.call(args), strict=True):
                _close(got, ref)
    for name in robot.split_check_functions.available():  # with the reciprocal condition of D
        args = _inputs(robot, robot.check_functions[name], rng)
        got = robot.split_check_functions[name].call(args)
        ref = robot.check_functions[name].call(args)
        for g, r in zip(got, ref, strict=True):
            _close(g, r)


def test_split_steps_do_not_grow_with_the_joints():
    """The split forward dynamics of 24 joints calls as many distinct Functions as that of 12:
    each kind of joint step once, whatever the number of joints (the C of the steps)."""
    counts = [len(chain(n).split_functions["forward_dynamics"].find_functions()) for n in (12, 24)]
    assert counts[0] == counts[1]


def test_split_refuses_a_mass_matrix_that_is_not_positive_definite(chain12):
    # A negative mass makes D indefinite: reciprocal condition 0, inline and split.
    p = chain12.inertial_parameters()
    p[10 * 5] = -20.0
    q = chain12.q_home
    args = [q, np.zeros(12), np.zeros(12), np.zeros(6), p]
    assert np.linalg.eigvalsh(chain12.mass_matrix(q, p)).min() < 0
    assert float(chain12.check_functions["forward_dynamics"](*args)[1]) == 0.0
    assert float(chain12.split_check_functions["forward_dynamics"](*args)[1]) == 0.0


@pytest.mark.parametrize("build", ["fast", None, 3])
def test_bad_build_is_refused_before_any_work(ur5, build):
    with pytest.raises(ValueError, match="build must be one of 'auto', 'inline', 'split'"):
        CompiledRobot(ur5, build=build)


def test_split_needs_a_robot_tree():
    with pytest.raises(ValueError, match="build='split' needs a robot tree"):
        CompiledRobot(cm.MobileManipulator("consistent"), build="split")


@compiles
def test_the_choice_rule(ur5, monkeypatch):
    # Below SPLIT_FROM degrees of freedom compiled() stays inline (its linearization below
    # SPLIT_LINEARIZATION_FROM); from it on, split; build= forces either.
    assert ur5.n_dof < min(compiled_module.SPLIT_FROM, compiled_module.SPLIT_LINEARIZATION_FROM)
    fast = ur5.compiled()
    assert not fast.split and not fast.split_linearization
    monkeypatch.setattr(compiled_module, "SPLIT_FROM", 6)
    fast = CompiledRobot(ur5)
    assert fast.split and not fast.split_linearization
    fast = CompiledRobot(ur5, build="inline")
    assert not fast.split and not fast.split_linearization


def _check_compiled(robot, fast, rng, linearize=False):
    """Every method of the split ``fast`` against the numpy (inline) methods of ``robot``."""
    n = robot.n_dof
    for _ in range(3):
        q, qd, v = robot.random_configuration(rng), rng.uniform(-2, 2, n), rng.uniform(-3, 3, n)
        F = rng.uniform(-5, 5, robot.n_wrench)
        p = robot.inertial_parameters() * rng.uniform(0.7, 1.3, robot.n_params)
        _close(fast.forward_dynamics(q, qd, v, F, p), robot.forward_dynamics(q, qd, v, F, p))
        _close(fast.forward_dynamics(q, qd, v), robot.forward_dynamics(q, qd, v))
        _close(fast.inverse_dynamics(q, qd, v, F, p), robot.inverse_dynamics(q, qd, v, F, p))
        _close(fast.mass_matrix(q, p), robot.mass_matrix(q, p))
        _close(fast.coriolis_vector(q, qd, p), robot.coriolis_vector(q, qd, p))
        _close(fast.gravity_vector(q), robot.gravity_vector(q))
        _close(fast.regressor(q, qd, v), robot.functions["regressor"](q, qd, v))
        if linearize:
            x = cm.interleave(q, qd)
            for got, ref in zip(fast.linearize(x, v, F, p), robot.linearize(x, v, F, p), strict=True):
                _close(got, ref)


@compiles
def test_compiled_split_chain(chain12):
    fast = CompiledRobot(chain12, build="split")
    assert fast.split
    # Its linearization needs more work memory than the wrappers keep on the stack: from the heap.
    assert chain12.split_check_functions["linearization"].sz_w() > 8192
    _check_compiled(chain12, fast, np.random.default_rng(4), linearize=True)


@compiles
def test_compiled_split_urdf(ur5):
    fast = CompiledRobot(ur5, build="split")
    assert fast.split and fast.split_linearization
    _check_compiled(ur5, fast, np.random.default_rng(5), linearize=True)
    # A mass matrix that is not positive definite is refused as on the inline path.
    p = ur5.inertial_parameters()
    p[10 * 2] = -50.0
    q = ur5.q_home
    with pytest.raises(cm.NumericalError, match="mass matrix is singular or ill-conditioned"):
        ur5.forward_dynamics(q, np.zeros(6), np.zeros(6), p=p)
    with pytest.raises(cm.NumericalError, match="mass matrix is singular or ill-conditioned"):
        fast.forward_dynamics(q, np.zeros(6), np.zeros(6), p=p)
    with pytest.raises(cm.NumericalError, match="mass matrix is singular or ill-conditioned"):
        fast.linearize(cm.interleave(q, np.zeros(6)), np.zeros(6), p=p)
    # It pickles with its build: the same machine code, from the cache.
    again = pickle.loads(pickle.dumps(fast))
    assert again.split and again.module.__name__ == fast.module.__name__
    q, qd, tau = ur5.random_configuration(np.random.default_rng(6)), np.ones(6), np.ones(6)
    assert np.array_equal(again.forward_dynamics(q, qd, tau), fast.forward_dynamics(q, qd, tau))
