"""``robot.compiled().linearize``: A and B of the model's ``linearization`` Function in generated C
(issue 22), and the multi-output methods of the fast call path it is built on.

Against the interpreted ``cm.linearize`` (1e-12 relative) on the paper's robot and the UR5, with
and without a tool wrench and off-nominal parameters; against Pinocchio's
``computeABADerivatives`` of the same URDF (1e-9); bad input is a ``ValueError`` naming the
argument, a singular mass matrix and an overflow a ``NumericalError``, as on the numpy path.
"""

import os
import pickle
import shutil
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.codegen import CompiledRobot
from casadi_manip.codegen.fastcall import ConditionCheck, Method, build_fast_module

pytestmark = [
    pytest.mark.skipif(shutil.which(os.environ.get("CC", "cc")) is None, reason="no C compiler"),
    pytest.mark.needs_cc,
]

UR5 = Path(__file__).parents[1] / "data" / "robots" / "ur5_robot.urdf"
RTOL = 1e-12  #: compiled against interpreted, relative to the largest entry (at least 1)
RTOL_PINOCCHIO = 1e-9  #: against Pinocchio, entrywise relative to 1 + |theirs|
#: The consistent robot's configuration with link 2 straight up: without link inertias D is singular there.
Q_UP = np.array([0.0, 0.0, np.pi / 2, 0.0])
NO_INERTIA = {name: 0.0 for name in ("I_wy", "I_1z", "I_2y", "I_2z", "I_3y", "I_3z")}


@pytest.fixture(scope="module")
def paper():
    robot = cm.MobileManipulator("consistent")
    return robot, robot.compiled()


@pytest.fixture(scope="module")
def ur5():
    if not UR5.exists():
        pytest.skip("tests/data/robots/ur5_robot.urdf is not there")
    robot = cm.Robot.from_urdf(UR5)
    return robot, robot.compiled()


def _off_nominal(p0, rng):
    """Physical, not nominal, parameters: each body's 10 scaled by one factor in [0.7, 1.3]."""
    k = 10 if p0.size % 10 == 0 else 1
    return p0 * np.repeat(rng.uniform(0.7, 1.3, p0.size // k), k)


def _close(got, ref, rtol=RTOL):
    assert got.shape == ref.shape and got.dtype == np.float64
    assert np.all(np.isfinite(ref))
    assert np.abs(got - ref).max() <= rtol * max(1.0, np.abs(ref).max())


def _states(robot, rng, n):
    """``n`` random (x0, u0, wrench, p): rates in [-2, 2], torques in [-3, 3], wrench in [-4, 4]."""
    for _ in range(n):
        q = rng.uniform(-np.pi, np.pi, robot.n_dof)
        x0 = cm.interleave(q, rng.uniform(-2, 2, robot.n_dof))
        yield (
            x0,
            rng.uniform(-3, 3, robot.n_dof),
            rng.uniform(-4, 4, robot.n_wrench),
            _off_nominal(robot.inertial_parameters(), rng),
        )


@pytest.mark.parametrize("which", ["paper", "ur5"])
def test_compiled_linearize_equals_interpreted(which, request):
    robot, fast = request.getfixturevalue(which)
    rng = np.random.default_rng(22)
    for x0, u0, F, p in _states(robot, rng, 20):
        for extra in [(), (F,), (None, p), (F, p)]:
            A, B = fast.linearize(x0, u0, *extra)
            A0, B0 = cm.linearize(robot, x0, u0, *extra)
            assert A.shape == (robot.n_state, robot.n_state) and B.shape == (robot.n_state, robot.n_dof)
            _close(A, A0)
            _close(B, B0)
        A, B = fast.linearize(x0=x0, u0=u0, wrench=F, p=p)  # by keyword
        A0, B0 = cm.linearize(robot, x0, u0, F, p)
        _close(A, A0)
        _close(B, B0)
        # The wrench and p are used: each moves A.
        A_plain = fast.linearize(x0, u0)[0]
        assert np.abs(fast.linearize(x0, u0, F)[0] - A_plain).max() > 1e-6
        assert np.abs(fast.linearize(x0, u0, p=p)[0] - A_plain).max() > 1e-6


def test_compiled_linearize_with_a_tool_wrench_is_the_derivative_of_the_dynamics(ur5):
    """With a wrench at the tool, B = D^-1 in the rate rows and A's position rows hold the
    identity; the rate rows of A match central differences of the compiled forward dynamics."""
    robot, fast = ur5
    rng = np.random.default_rng(5)
    x0, u0 = cm.interleave(rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 6)), rng.uniform(-3, 3, 6)
    F = np.array([10.0, -5.0, 20.0, 1.0, -2.0, 0.5])
    A, B = fast.linearize(x0, u0, F)
    q, qd = x0[0::2], x0[1::2]
    np.testing.assert_array_equal(A[0::2], np.kron(np.eye(6), [0.0, 1.0]))
    np.testing.assert_array_equal(B[0::2], 0.0)
    np.testing.assert_allclose(B[1::2], np.linalg.inv(robot.mass_matrix(q)), rtol=1e-10, atol=1e-12)
    h = 1e-6
    for j in range(6):
        e = np.zeros(6)
        e[j] = h
        dq = (fast.forward_dynamics(q + e, qd, u0, F) - fast.forward_dynamics(q - e, qd, u0, F)) / (2 * h)
        dqd = (fast.forward_dynamics(q, qd + e, u0, F) - fast.forward_dynamics(q, qd - e, u0, F)) / (2 * h)
        np.testing.assert_allclose(A[1::2, 2 * j], dq, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(A[1::2, 2 * j + 1], dqd, rtol=1e-6, atol=1e-6)


def test_compiled_linearize_against_pinocchio(ur5):
    """``computeABADerivatives`` of the same URDF: dqdd/dq, dqdd/dqd, dqdd/dtau, interleaved."""
    pin = pytest.importorskip("pinocchio")
    robot, fast = ur5
    model = pin.buildModelFromUrdf(str(UR5))
    model.gravity.linear = np.asarray(robot.gravity, dtype=float)
    data = model.createData()
    assert list(model.names)[1:] == list(robot.joint_names) and model.nq == model.nv == robot.n_dof
    rng = np.random.default_rng(8)
    n = robot.n_dof
    worst = 0.0
    for _ in range(30):
        q, qd, tau = rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n), rng.uniform(-3, 3, n)
        dq, dv, dtau = (np.array(m) for m in pin.computeABADerivatives(model, data, q, qd, tau))
        A_pin, B_pin = np.zeros((2 * n, 2 * n)), np.zeros((2 * n, n))
        A_pin[0::2, 1::2] = np.eye(n)
        A_pin[1::2, 0::2], A_pin[1::2, 1::2], B_pin[1::2] = dq, dv, dtau
        A, B = fast.linearize(cm.interleave(q, qd), tau)
        for ours, theirs in ((A, A_pin), (B, B_pin)):
            err = np.abs(ours - theirs) / (1.0 + np.abs(theirs))
            worst = max(worst, float(err.max()))
            assert err.max() <= RTOL_PINOCCHIO
    print(f"UR5 linearization against computeABADerivatives: {worst:.1e}")


def _bad_calls(n_dof, n_wrench, n_params):
    x, u = np.zeros(2 * n_dof), np.zeros(n_dof)
    return [
        ("x0", lambda f: f(np.zeros(2 * n_dof - 1), u)),
        ("x0", lambda f: f(np.zeros((2 * n_dof, 2)), u)),
        ("x0", lambda f: f("abcd", u)),
        ("x0", lambda f: f(np.full(2 * n_dof, np.nan), u)),
        ("x0", lambda f: f(None, u)),
        ("x0", lambda f: f(np.ma.masked_array(x, mask=[True] + [False] * (2 * n_dof - 1)), u)),
        ("u0", lambda f: f(x, np.zeros(n_dof + 1))),
        ("u0", lambda f: f(x, np.full(n_dof, np.inf))),
        ("u0", lambda f: f(x, np.array([1j] * n_dof))),
        ("wrench", lambda f: f(x, u, np.zeros(n_wrench - 1))),
        ("wrench", lambda f: f(x, u, np.full(n_wrench, np.nan))),
        ("p", lambda f: f(x, u, None, np.zeros(n_params - 1))),
        ("p", lambda f: f(x, u, None, np.full(n_params, np.inf))),
    ]


def test_bad_input_is_a_value_error_naming_the_argument(paper):
    robot, fast = paper
    for argument, call in _bad_calls(robot.n_dof, robot.n_wrench, robot.n_params):
        pattern = rf"^linearization: ({argument} must|missing argument {argument}$)"
        with pytest.raises(ValueError, match=pattern) as compiled:
            call(fast.linearize)
        assert not isinstance(compiled.value, cm.NumericalError)
        with pytest.raises(ValueError, match=rf"^{argument} must"):  # as the numpy path
            call(robot.linearize)
    x, u = np.zeros(robot.n_state), np.zeros(robot.n_dof)
    # Accepted as the numpy path accepts them: lists, (n, 1) columns, non-contiguous views.
    ref = fast.linearize(x + 0.1, u)
    for value in (list(x + 0.1), (x + 0.1).reshape(-1, 1), np.full(2 * robot.n_state, 0.1)[::2]):
        for got, want in zip(fast.linearize(value, u), ref, strict=True):
            np.testing.assert_array_equal(got, want)


def test_singular_mass_matrix_raises_numerical_error_as_the_numpy_path(paper):
    robot, fast = paper
    p_singular = cm.MobileManipulator("consistent", cm.Parameters(**NO_INERTIA)).inertial_parameters()
    x = cm.interleave(Q_UP, np.zeros(4))
    with pytest.raises(cm.NumericalError) as numpy_path:
        robot.linearize(x, np.zeros(4), p=p_singular)
    # q = x0[0::2] is shown, not the interleaved state.
    with pytest.raises(
        cm.NumericalError,
        match=r"linearization: the mass matrix is singular or ill-conditioned at q=\[0, 0, 1\.5708, 0\] "
        r"\(reciprocal condition .* < 1e-12\)",
    ) as compiled:
        fast.linearize(x, np.zeros(4), p=p_singular)
    assert compiled.value.function == numpy_path.value.function == "linearization"
    assert compiled.value.inputs == numpy_path.value.inputs == ("x0", "u0", "wrench", "p")
    # Away from that configuration the same parameters are fine, and agree.
    x = cm.interleave([0.0, 0.1, 1.0, 0.3], np.zeros(4))
    ours, numpy_ = fast.linearize(x, np.ones(4), p=p_singular), robot.linearize(x, np.ones(4), p=p_singular)
    for got, ref in zip(ours, numpy_, strict=True):
        _close(got, ref)


def test_overflow_raises_numerical_error_as_the_numpy_path(paper):
    robot, fast = paper
    x = cm.interleave([0.0, 0.1, 0.2, 0.3], np.full(4, 1e200))
    pattern = r"linearization returned a non-finite result \(output 0\) at the given x0, u0, wrench, p"
    with pytest.raises(cm.NumericalError, match=pattern) as compiled:
        fast.linearize(x, np.zeros(4))
    with pytest.raises(cm.NumericalError, match=pattern) as numpy_path:
        robot.linearize(x, np.zeros(4))
    assert compiled.value.inputs == numpy_path.value.inputs == ("x0", "u0", "wrench", "p")


def test_linearize_from_many_threads_at_once(paper):
    """The first calls, from 6 threads at once on a new CompiledRobot, build (load) the C once."""
    robot, _ = paper
    fast = CompiledRobot(robot)
    x, u = cm.interleave([0.0, 0.1, 0.2, 0.3], [0.1, 0.2, 0.3, 0.4]), np.ones(4)
    barrier = threading.Barrier(6)

    def first_call(_):
        barrier.wait()
        return fast.linearize(x, u), fast._linearization

    with ThreadPoolExecutor(6) as pool:
        results = list(pool.map(first_call, range(6)))
    assert len({id(fn) for _, fn in results}) == 1
    A0, B0 = robot.linearize(x, u)
    for (A, B), _ in results:
        _close(A, A0)
        _close(B, B0)


def test_linearize_after_pickling(paper):
    _, fast = paper
    back = pickle.loads(pickle.dumps(fast))
    x, u = cm.interleave([0.0, 0.1, 0.2, 0.3], [0.1, 0.2, 0.3, 0.4]), np.ones(4)
    for got, ref in zip(back.linearize(x, u), fast.linearize(x, u), strict=True):
        np.testing.assert_array_equal(got, ref)


# ------------------------------------------------------------- multi-output fast path
def test_a_method_with_several_outputs_returns_a_tuple_of_arrays():
    a, b = ca.SX.sym("a", 3), ca.SX.sym("b", 2)
    fn = ca.Function(
        "three_outputs", [a, b], [a * b[0], ca.mtimes(a, b.T), ca.sum1(a) / b[1]], ["a", "b"], ["v", "M", "s"]
    )
    one = ca.Function("one_output", [a], [2 * a], ["a"], ["v"])
    module = build_fast_module([Method(fn, ("a", "b")), Method(one, ("a",))], stem="test_multi")
    av, bv = np.array([1.0, 2.0, 3.0]), np.array([2.0, 4.0])
    out = module.three_outputs(av, bv)
    assert isinstance(out, tuple) and len(out) == 3
    v, M, s = out
    np.testing.assert_array_equal(v, 2 * av)
    np.testing.assert_array_equal(M, np.outer(av, bv))
    assert v.shape == (3,) and M.shape == (3, 2) and s.shape == (1,) and s[0] == 1.5
    single = module.one_output(av)
    assert isinstance(single, np.ndarray) and single.shape == (3,)  # one output: an array, as before
    # A non-finite entry of any output names it.
    with pytest.raises(
        cm.NumericalError, match=r"three_outputs returned a non-finite result \(output 2\) at the given a, b"
    ):
        module.three_outputs(av, [2.0, 0.0])
    with pytest.raises(ValueError, match="three_outputs: b must have shape"):
        module.three_outputs(av, [2.0])


def test_a_condition_check_on_a_method_with_several_outputs():
    """The reciprocal condition is the last output; every ``stride``-th entry of the shown input is shown."""
    x, c = ca.SX.sym("x", 4), ca.SX.sym("c")
    fn = ca.Function("checked", [x, c], [x, ca.sum1(x), c], ["x", "c"], ["x2", "s", "rcond"])
    method = Method(fn, ("x", "c"), condition=ConditionCheck(1e-3, 0, 2))
    module = build_fast_module([method], stem="test_multi_rc")
    x2, s = module.checked([1.0, 2.0, 3.0, 4.0], 0.5)
    np.testing.assert_array_equal(x2, [1.0, 2.0, 3.0, 4.0])
    assert s.shape == (1,) and s[0] == 10.0
    with pytest.raises(
        cm.NumericalError, match=r"checked: the mass matrix .* at q=\[1, 3\] \(reciprocal condition 1e-06"
    ):
        module.checked([1.0, 2.0, 3.0, 4.0], 1e-6)
    no_output = ca.Function("only_rcond", [c], [c], ["c"], ["rcond"])
    with pytest.raises(ValueError, match="needs an output to return"):
        build_fast_module([Method(no_output, ("c",), condition=ConditionCheck(1e-3))], stem="test_multi_rc")


def test_extra_functions_with_several_outputs(paper):
    robot, _ = paper
    fast = CompiledRobot(robot, extra=("energy", "state_derivative"))
    q, qd = np.array([0.1, -0.2, 0.3, 0.4]), np.array([0.5, 0.1, -0.3, 0.2])
    T, U, E = fast.energy(q, qd)
    assert (T.shape, U.shape, E.shape) == ((1,), (1,), (1,))
    T0, U0 = robot.energy(q, qd)
    assert abs(T[0] - T0) <= RTOL * max(1.0, abs(T0)) and abs(U[0] - U0) <= RTOL * max(1.0, abs(U0))
    # state_derivative solves with D: checked as forward_dynamics is.
    x = cm.interleave(q, qd)
    _close(fast.state_derivative(x, np.ones(4)), robot.state_derivative(x, np.ones(4)))
    p_singular = cm.MobileManipulator("consistent", cm.Parameters(**NO_INERTIA)).inertial_parameters()
    with pytest.raises(
        cm.NumericalError, match=r"state_derivative: the mass matrix is singular .* q=\[0, 0, 1\.5708, 0\]"
    ):
        fast.state_derivative(cm.interleave(Q_UP, np.zeros(4)), np.ones(4), p=p_singular)


def test_cm_linearize_takes_the_compiled_path(paper):
    """``cm.linearize(..., compiled=True)`` is the robot's compiled ``linearize`` (the same
    numbers as the interpreted path, 1e-12), and ``compiled`` must be a bool."""
    robot, _ = paper
    rng = np.random.default_rng(4)
    for x0, u0, wrench, p in _states(robot, rng, 5):
        A, B = cm.linearize(robot, x0, u0, wrench, p, compiled=True)
        Ai, Bi = cm.linearize(robot, x0, u0, wrench, p)
        _close(A, Ai)
        _close(B, Bi)
    with pytest.raises(ValueError, match="compiled must be a bool"):
        cm.linearize(robot, x0, u0, compiled="yes")
