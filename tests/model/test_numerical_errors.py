"""The numerical boundary of the model, the compiled path and the analysis functions (issue 12).

Finite inputs whose result overflows raise ``NumericalError`` naming the Function, in the
interpreted and the compiled path; a singular or ill-conditioned mass matrix raises it
where the dynamics solve with it; the Euler-angle singularity of the analytical Jacobian
warns, then raises; every wrong type, shape or range is a ``ValueError`` naming the
argument.
"""

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import casadi_manip as cm
from casadi_manip.analysis.controllability import controllability_matrix
from casadi_manip.analysis.gramian import controllability_gramian, describe_direction, gramian_report
from casadi_manip.analysis.lyapunov import adaptive_lyapunov
from casadi_manip.codegen import CompiledRobot
from casadi_manip.model.dynamics import RCOND_MIN
from casadi_manip.model.parameters import MAX_PARAMETER
from casadi_manip.paper import RobotDescription
from casadi_manip.paper.operating_point import fit_operating_point
from casadi_manip.paper.robot import EULER_COS_MIN, EULER_COS_WARN

Q = np.array([0.0, 0.1, 0.2, 0.3])
#: The configuration where link 2 points straight up: with no link inertia the rail and the
#: yaw joint then move the same mass only, and ``D`` is singular.
Q_UP = np.array([0.0, 0.0, np.pi / 2, 0.0])
NO_INERTIA = {name: 0.0 for name in ("I_wy", "I_1z", "I_2y", "I_2z", "I_3y", "I_3z")}


@pytest.fixture(scope="module")
def robot():
    return cm.MobileManipulator("consistent")


@pytest.fixture(scope="module")
def fast(robot):
    return robot.compiled()


@pytest.fixture(scope="module")
def p_singular():
    """Inertial parameters of the consistent robot without link inertias (same layout as the nominal)."""
    return cm.MobileManipulator("consistent", cm.Parameters(**NO_INERTIA)).inertial_parameters()


# ------------------------------------------------------------------ 1. overflow
OVERFLOWING = [
    ("forward_dynamics", lambda r: r.forward_dynamics(Q, np.full(4, 1e155), np.ones(4)), "qd"),
    ("forward_dynamics", lambda r: r.forward_dynamics(Q, np.ones(4), np.full(4, 1.7e308)), "tau"),
    ("inverse_dynamics", lambda r: r.inverse_dynamics(Q, np.full(4, 1e200), np.ones(4)), "qd"),
]


@pytest.mark.parametrize("function,call,argument", OVERFLOWING)
def test_overflow_raises_numerical_error_interpreted(robot, function, call, argument):  # gh-12
    with pytest.raises(
        cm.NumericalError, match=rf"{function} returned a non-finite result .*{argument}"
    ) as info:
        call(robot)
    assert info.value.function == function and argument in info.value.inputs


@pytest.mark.parametrize("function,call,argument", OVERFLOWING)
def test_overflow_raises_numerical_error_compiled(fast, function, call, argument):  # gh-12
    pattern = rf"{function} returned a non-finite result at the given q, qd, (tau|qdd), wrench, p"
    with pytest.raises(cm.NumericalError, match=pattern) as info:
        call(fast)
    assert info.value.function == function and argument in info.value.inputs and "wrench" in info.value.inputs


@pytest.mark.parametrize(
    "call,function",
    [
        (lambda r: r.energy(Q, np.full(4, 1e200)), "energy"),
        (lambda r: r.regressor(Q, np.full(4, 1e200), np.ones(4)), "regressor"),
        (lambda r: r.state_derivative(cm.interleave(Q, np.full(4, 1e200)), np.zeros(4)), "state_derivative"),
        (lambda r: r.mass_matrix(Q, np.full(r.n_params, 1.7e308)), "mass_matrix"),
    ],
)
def test_every_numpy_method_checks_its_outputs(robot, call, function):  # gh-12
    with pytest.raises(cm.NumericalError, match=function):
        call(robot)


def test_huge_parameters_are_refused_up_front():  # gh-12
    with pytest.raises(ValueError, match=r"Parameters\.m1 must be at most 1e\+50"):
        cm.Parameters(m1=1e308, m2=1e308, m3=1e308)
    with pytest.raises(ValueError, match=r"Parameters\.m1"):
        cm.Parameters(m1=10**400)
    big = cm.MobileManipulator("paper", cm.Parameters(m1=MAX_PARAMETER, m2=MAX_PARAMETER, m3=MAX_PARAMETER))
    assert np.all(np.isfinite(big.forward_dynamics(Q, np.ones(4), np.ones(4))))


def test_linearize_at_an_absurd_rate_raises_numerical_error(robot):  # gh-12
    with pytest.raises(
        cm.NumericalError, match="linearization returned a non-finite result .* x0, u0, wrench, p"
    ):
        cm.linearize(robot, cm.interleave(Q, np.full(4, 1e200)), np.zeros(4))


def test_overflow_names_the_method_arguments(robot):  # gh-12
    with pytest.raises(cm.NumericalError, match="at the given q, qd, tau, wrench, p") as info:
        robot.forward_dynamics(Q, np.ones(4), np.ones(4), wrench=np.full(6, 1.7e308))
    assert info.value.inputs == ("q", "qd", "tau", "wrench", "p")


def test_compiled_path_refuses_masked_arrays(fast):  # gh-12
    masked = np.ma.masked_array(Q, mask=[True, False, False, False])
    with pytest.raises(ValueError, match="forward_dynamics: qd must .* got a masked array"):
        fast.forward_dynamics(Q, masked, np.ones(4))


def test_with_parameters_that_overflow_name_p():  # gh-12
    robot = cm.Robot.from_dh([{"a": 1.0, "alpha": 0.0, "d": 0.0}] * 2, masses=[1.0, 1.0])
    with pytest.raises(ValueError, match="p does not describe a valid robot"):
        robot.with_parameters(np.full(robot.n_params, 1.7e308))
    with pytest.raises(ValueError, match="p does not describe a valid robot"):
        robot.with_parameters(np.full(robot.n_params, 1e-320))


def test_huge_bodies_build_without_a_spurious_inertia_error():  # gh-12
    # The shift of the inertia to the centre of mass rounds at the size of m |c|^2 = 1e198.
    robot = cm.Robot.from_dh(
        [{"a": 1.0, "alpha": 0.0, "d": 0.0}] * 2,
        bodies=[cm.Body("b1", 1e200, [0.1, 0.0, 0.0]), cm.Body("b2", 1e200, [0.1, 0.0, 0.0])],
    )
    assert np.all(np.isfinite(robot.forward_dynamics([0.1, 0.2], [0.0, 0.0], [1.0, 1.0])))


# --------------------------------------------------------- 2. singular mass matrix
def test_singular_mass_matrix_raises_interpreted(p_singular, robot):  # gh-12
    pattern = r"mass matrix is singular or ill-conditioned at q=\[0\.0, 0\.0, 1\.57.*< 1e-12"
    with pytest.raises(cm.NumericalError, match="forward_dynamics: .*" + pattern):
        robot.forward_dynamics(Q_UP, np.zeros(4), np.ones(4), p=p_singular)
    x = cm.interleave(Q_UP, np.zeros(4))
    with pytest.raises(cm.NumericalError, match="state_derivative: .*" + pattern):
        robot.state_derivative(x, np.ones(4), p=p_singular)
    with pytest.raises(cm.NumericalError, match="linearization: .*" + pattern):
        cm.linearize(robot, x, np.zeros(4), p=p_singular)


def test_singular_mass_matrix_of_a_built_model_and_controllability():  # gh-12
    # The report: qdd ~ 5e33 and "NOT controllable" before; now the linearization refuses.
    flat = cm.MobileManipulator("consistent", cm.Parameters(**NO_INERTIA))
    with pytest.raises(cm.NumericalError, match=r"reciprocal condition .* < 1e-12"):
        flat.forward_dynamics(Q_UP, np.zeros(4), np.ones(4))
    with pytest.raises(cm.NumericalError, match="linearization: the mass matrix is singular"):
        cm.controllability(*cm.linearize(flat, cm.interleave(Q_UP, np.zeros(4)), np.zeros(4)))
    # Away from that configuration the same model is fine.
    assert np.all(np.isfinite(flat.forward_dynamics([0.0, 0.1, 1.0, 0.3], np.zeros(4), np.ones(4))))


def test_singular_mass_matrix_raises_compiled(fast, robot, p_singular):  # gh-12
    with pytest.raises(
        cm.NumericalError,
        match=r"forward_dynamics: the mass matrix is singular or ill-conditioned "
        r"at q=\[0, 0, 1\.5708, 0\] \(reciprocal condition .* < 1e-12\)",
    ):
        fast.forward_dynamics(Q_UP, np.zeros(4), np.ones(4), p=p_singular)
    q = np.array([0.0, 0.1, 1.0, 0.3])
    np.testing.assert_allclose(
        fast.forward_dynamics(q, np.zeros(4), np.ones(4), p=p_singular),
        robot.forward_dynamics(q, np.zeros(4), np.ones(4), p=p_singular),
        rtol=1e-12,
    )


def test_the_threshold_passes_the_nominal_robot(robot, rng):  # gh-12
    assert RCOND_MIN == 1e-12
    rcond = robot.check_functions["mass_matrix_rcond"]
    p = robot.inertial_parameters()
    values = [float(rcond(rng.uniform(-np.pi, np.pi, 4), p)) for _ in range(50)]
    assert min(values) > 1e6 * RCOND_MIN
    # The measure is 1 / (|D|_1 |D^-1|_1).
    D = robot.mass_matrix(Q)
    np.testing.assert_allclose(float(rcond(Q, p)), 1 / np.linalg.cond(D, 1), rtol=1e-9)


# ------------------------------------------------------- 3. Euler-angle singularity
def test_analytical_jacobian_at_the_euler_singularity(robot):  # gh-12
    up = np.array([0.0, 0.0, np.pi / 2, 0.0, 0.0, 0.0, 0.0])  # cos(theta) = 6e-17
    with pytest.raises(cm.SingularConfigurationError, match="Euler-angle singularity.*geometric_jacobian"):
        robot.tool_jacobian(up)
    with pytest.raises(cm.SingularConfigurationError, match="Euler-angle"):
        robot.manipulability(up)
    assert np.all(np.isfinite(robot.geometric_jacobian(up)))
    near = up - [0, 0, 1e-6, 0, 0, 0, 0]  # cos(theta) = 1e-6: between the two thresholds
    assert EULER_COS_MIN < 1e-6 < EULER_COS_WARN
    with pytest.warns(cm.SingularityWarning, match="Euler-angle singularity"):
        J = robot.tool_jacobian(near)
    assert 1e5 < np.abs(J).max() < 1e7
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        robot.tool_jacobian(np.full(7, 0.3))


# ------------------------------------------------------------ 4. inverse_velocity
@pytest.mark.parametrize(
    "kwargs,argument",
    [
        ({"rcond": 0.0}, "rcond"),
        ({"rcond": -1.0}, "rcond"),
        ({"rcond": np.nan}, "rcond"),
        ({"rcond": 1.0}, "rcond"),
        ({"rcond": "1e-6"}, "rcond"),
        ({"method": "dls", "damping": None}, "damping"),
        ({"method": "dls", "damping": 0.0}, "damping"),
        ({"method": "dls", "damping": np.inf}, "damping"),
        ({"method": "dls", "damping": "0.1"}, "damping"),
        ({"method": 3}, "method"),
        ({"method": "svd"}, "method"),
    ],
)
def test_inverse_velocity_validates_its_options(robot, kwargs, argument):  # gh-12
    with pytest.raises(ValueError, match=argument):
        robot.inverse_velocity(np.full(7, 0.3), np.ones(6), **kwargs)


# ------------------------------------------------------------- 5. wrong objects
@pytest.mark.parametrize(
    "call,argument",
    [
        (lambda r: cm.MobileManipulator(description="robot"), "description"),
        (lambda r: cm.MobileManipulator(params="x"), "params"),
        (lambda r: cm.linearize(None, np.zeros(8), np.zeros(4)), "robot must be a DynamicsModel"),
        (lambda r: cm.state_space("robot", np.zeros(8), np.zeros(4)), "robot must be a DynamicsModel"),
        (lambda r: cm.controllability(None, np.zeros((8, 4))), "A must be"),
        (lambda r: cm.controllability(np.eye(2), None), "B must be"),
        (lambda r: cm.controllability([[1.0, 2.0], [3.0]], [[0.0], [1.0]]), "A must be"),
        (lambda r: cm.controllability(np.eye(2), [[0.0], [1.0]], tol="1e-9"), "tol"),
        (lambda r: cm.controllability(np.eye(2), [[0.0], [1.0]], tol=0.0), "tol"),
        (lambda r: cm.controllability(np.eye(2), [[0.0], [1.0]], tol=10**400), "tol"),
        (lambda r: cm.controllability(np.zeros((0, 0)), np.zeros((0, 0))), "A must be a non-empty"),
        (lambda r: cm.controllability(np.eye(2), np.zeros((2, 0))), "B must have shape"),
        (lambda r: controllability_matrix(np.zeros((0, 0)), np.zeros((0, 1))), "A must be a non-empty"),
        (lambda r: controllability_gramian(np.zeros((0, 0)), np.zeros((0, 0)), 1.0), "A must be a non-empty"),
        (lambda r: gramian_report(np.eye(2), np.ones((2, 1)), 1.0, 3, [1.0, 1.0], [1.0]), "state_names"),
        (lambda r: describe_direction(np.zeros(2), ["a", "b"]), "v must be a non-zero"),
        (lambda r: CompiledRobot(None), "model must be a DynamicsModel"),
        (lambda r: CompiledRobot(r, extra=123), "extra"),
        (lambda r: fit_operating_point(None), "robot must be a DynamicsModel"),
        (lambda r: fit_operating_point(r, n_starts="3"), "n_starts"),
        (lambda r: adaptive_lyapunov(None, np.eye(4), np.eye(6)), "robot must be a DynamicsModel"),
        (lambda r: adaptive_lyapunov(r, np.ones(4), np.eye(6)), "Lam"),
    ],
)
def test_wrong_objects_name_the_argument(robot, call, argument):  # gh-12
    with pytest.raises(ValueError, match=argument):
        call(robot)


# ---------------------------------------------- 6. a rank decision at absurd scales
def test_controllability_refuses_an_absurd_operating_point(robot):  # gh-12
    A, B = cm.linearize(robot, cm.interleave(Q, np.full(4, 1e40)), np.zeros(4))
    with pytest.raises(cm.NumericalError, match=r"cannot be decided.*qd0"):
        cm.controllability(A, B)
    # gh-19: a uniformly huge A is no reason: the staircase form decides in units of A and B.
    assert cm.controllability(np.full((2, 2), 1e300), [[0.0], [1.0]]).rank == 2
    with pytest.raises(cm.NumericalError, match="controllability_matrix returned a non-finite result"):
        controllability_matrix(np.full((4, 4), 1e200), np.ones((4, 1)))
    # An ordinary operating point still decides: the double integrator and the robot at rest.
    assert cm.controllability([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]]).controllable
    assert (
        cm.controllability(*cm.linearize(robot, cm.interleave(Q, np.zeros(4)), robot.gravity_vector(Q))).rank
        > 0
    )


# ------------------------------------------------- 7. types, shapes and ranges
@pytest.mark.parametrize(
    "call,argument",
    [
        (
            lambda: cm.Robot.from_dh([{"a": 1.0, "alpha": 0.0, "d": 0.0}], masses=1.0),
            "masses must be a sequence",
        ),
        (
            lambda: cm.Robot.from_dh([{"a": 1.0, "alpha": 0.0, "d": 0.0}], bodies=3),
            "bodies must be a sequence",
        ),
        (lambda: cm.Robot.from_dh([{"a": 1.0, "alpha": 0.0, "d": 0.0}], masses=[1.0], base="x"), "base"),
        (
            lambda: cm.Robot.from_dh([{"a": 1.0, "alpha": 0.0, "d": 0.0}], masses=[1.0], base=[[1, 2], [3]]),
            "base",
        ),
        (lambda: cm.Robot.from_dh([{"a": 1.0, "alpha": 0.0, "d": 0.0}], masses=[1.0], tool=3), "tool"),
        (lambda: cm.Robot.from_dh([{"a": 10**400, "alpha": 0.0, "d": 0.0}], masses=[1.0]), r"DHRow\.a"),
        (lambda: cm.Robot("x", 3, []), "joints must be a sequence"),
        (lambda: cm.Robot("x", None, None), "joints must be a sequence"),
        (lambda: cm.Tool("t", "x"), "joint must be a joint index"),
        (lambda: cm.Body(3, 1.0), "body needs a non-empty name"),
        (lambda: cm.Joint("j", "revolute", -1, "x", [0, 0, 1]), "origin"),
        (lambda: cm.Rail(0.1, "x"), r"Rail\.mass"),
        (lambda: RobotDescription("x", None, (), ()), r"RobotDescription\.rail"),
        (lambda: RobotDescription("x", cm.paper_robot().rail, 3, ()), r"RobotDescription\.rows"),
        (
            lambda: RobotDescription("x", cm.paper_robot().rail, (cm.Body("b", 1.0),), ()),
            r"RobotDescription\.rows\[0\]",
        ),
        (
            lambda: RobotDescription("x", cm.paper_robot().rail, cm.paper_robot().rows, "1"),
            r"RobotDescription\.bodies",
        ),
        (
            lambda: cm.Robot.from_dh([{"a": 1.0, "alpha": 0.0, "d": 0.0}], masses=[1.0]).parameters_from_toml(
                None
            ),
            "parameter file must be a path",
        ),
        (
            lambda: cm.Robot.from_dh(
                [{"a": 1.0, "alpha": 0.0, "d": 0.0}] * 2, masses=[1.0, 1.0]
            ).with_parameters(np.ones(3)),
            r"p must have shape \(20\)",
        ),
    ],
)
def test_bad_model_construction_names_the_argument(call, argument):  # gh-12
    with pytest.raises(ValueError, match=argument):
        call()


# --------------------------------------------------------------- properties
_sane = st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=4, max_size=4)
_huge = st.lists(
    st.tuples(st.floats(150.0, 300.0), st.sampled_from([-1.0, 1.0])).map(lambda t: t[1] * 10 ** t[0]),
    min_size=4,
    max_size=4,
)


@settings(max_examples=60, deadline=None)
@given(q=_sane, qd=_sane, tau=_sane)
def test_sane_inputs_give_finite_agreeing_results(robot, fast, q, qd, tau):  # gh-12
    interpreted = robot.forward_dynamics(q, qd, tau)
    compiled = fast.forward_dynamics(q, qd, tau)
    assert np.all(np.isfinite(interpreted))
    assert np.abs(compiled - interpreted).max() <= 1e-9 * max(1.0, np.abs(interpreted).max())


@settings(max_examples=60, deadline=None)
@given(q=_huge, qd=st.one_of(_huge, _sane), tau=st.one_of(_huge, _sane))
def test_huge_inputs_give_finite_results_or_numerical_error(robot, fast, q, qd, tau):  # gh-12
    for model in (robot, fast):
        for call in (lambda m: m.forward_dynamics(q, qd, tau), lambda m: m.inverse_dynamics(q, qd, tau)):
            try:
                out = call(model)
            except cm.NumericalError:
                continue
            assert np.all(np.isfinite(out))
