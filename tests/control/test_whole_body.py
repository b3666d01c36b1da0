"""Whole-body tool tracking (``cm.whole_body_tracking``, ``simulate_whole_body``): a
differential-drive base with a two-joint arm, and the UR5 on a planar (holonomic) base.

Against closed forms: with the exact model the task error obeys ``e'' + 2 w e' + w^2 e = 0``,
so an initial offset ``e0`` decays as ``e0 (1 + w t) exp(-w t)`` (the torques held over each
1 ms period cost 0.5 % of ``e0``), and a reference that starts at the tool with zero velocity is
followed to 2e-5 m; a target beyond the arm's reach is reached by driving, the wheels turning
by the distance over the radius; weighting the wheels up moves the arm more and the wheels less.
The generated C equals the interpreted law.
"""

from __future__ import annotations

import warnings

import casadi as ca
import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.codegen import compile_functions
from casadi_manip.model.tree import InertiaWarning, Tool, transform
from casadi_manip.simulate import simulate_whole_body
from tests.model.test_wheeled import AXLE_X, DRIVE, R, diff_drive_robot

UR5 = "tests/data/robots/ur5_robot.urdf"


@pytest.fixture(scope="module")
def mobile():
    r = diff_drive_robot(wheel_mass=1.5, axle_x=AXLE_X)
    r = cm.Robot(r.name, r.joints, r.bodies, Tool("tip", len(r.joints) - 1, transform(p=(0.4, 0.0, 0.0))))
    return cm.WheeledRobot(r, DRIVE)


@pytest.fixture(scope="module")
def law(mobile):
    return cm.whole_body_tracking(mobile)


def _start(model):
    robot = model.robot if isinstance(model, cm.WheeledRobot) else model
    q0 = robot.q_home.copy()
    if isinstance(model, cm.WheeledRobot):
        q0[-1] = -0.5  # the arm's pitch off its straight, singular, pose
    return q0, np.array(robot.functions["tool_transform"](q0)[0:3, 3]).ravel()


def _smooth(x0, d, T):
    """``x0 + d s(t / T)``, ``s`` the quintic with zero velocity and acceleration at both ends."""

    def ref(t):
        s = t / T
        return ca.DM(x0) + ca.DM(d) * (10 * s**3 - 15 * s**4 + 6 * s**5)

    return ref


def test_an_initial_offset_decays_as_the_closed_form(mobile, law):
    q0, x0 = _start(mobile)
    e0 = np.array([0.05, -0.03, 0.02])
    run = simulate_whole_body(law, lambda t: ca.DM(x0 + e0) + 0 * t, q0, t_final=1.0, dt=1e-3)
    w = law.bandwidth
    closed = e0[None, :] * ((1 + w * run.t) * np.exp(-w * run.t))[:, None]
    assert np.abs(run.e - closed).max() < 5e-3 * np.abs(e0).max()
    assert np.abs(run.e[0] - e0).max() < 1e-12


def test_a_smooth_reference_is_followed_with_base_and_arm(mobile, law):
    q0, x0 = _start(mobile)
    run = simulate_whole_body(law, _smooth(x0, [0.3, 0.2, 0.1], 2.0), q0, t_final=2.0, dt=1e-3)
    assert np.abs(run.e).max() < 2e-5
    assert np.abs(run.q[-1, :2]).max() > 0.05  # the base drove
    assert np.abs(run.q[-1, 5:] - q0[5:]).max() > 0.05  # and the arm moved
    # no slip: the joint rates are G nu, and the contact points' slip speeds vanish on them
    slip = [mobile.constraint_violation(q, qd) for q, qd in zip(run.q[::100], run.qd[::100], strict=True)]
    assert np.abs(slip).max() < 1e-12


def test_a_target_beyond_reach_is_reached_by_driving(mobile, law):
    q0, x0 = _start(mobile)
    far = x0 + np.array([1.5, 0.0, 0.0])
    run = simulate_whole_body(law, lambda t: ca.DM(far) + 0 * t, q0, t_final=4.0, dt=1e-3)
    assert np.abs(run.e[-1]).max() < 1e-6
    assert run.q[-1, 0] == pytest.approx(1.5, abs=1e-6)
    # straight ahead: both wheels turned by the distance over the radius
    np.testing.assert_allclose(run.q[-1, 3:5], 1.5 / R, atol=1e-4)


def test_the_weights_share_the_motion_between_wheels_and_arm(mobile):
    """The drive is forced by the task (the base cannot slide sideways), the arm's share is
    the weights' choice: weighted up, the arm moves less; the wheels weighted up, it moves more."""
    q0, x0 = _start(mobile)
    ref = _smooth(x0, [0.2, 0.1, 0.0], 2.0)
    arm = {}
    for name, weights in (
        ("even", None),
        ("wheels up", [1e3, 1e3, 1.0, 1.0]),
        ("arm up", [1.0, 1.0, 1e3, 1e3]),
    ):
        law = cm.whole_body_tracking(mobile, weights=weights, singular_damping=1e-6)
        run = simulate_whole_body(law, ref, q0, t_final=2.0, dt=1e-3)
        assert np.abs(run.e).max() < 1e-5
        arm[name] = np.abs(run.nu[:, 2:]).sum() * np.diff(run.t)[0]  # the arm's joint travel [rad]
    assert arm["arm up"] < 0.1 * arm["even"]
    assert arm["wheels up"] > 1.1 * arm["even"]


def test_a_holonomic_planar_base_under_the_ur5():
    robot = cm.Robot.from_urdf(UR5, root_joint="planar")
    law = cm.whole_body_tracking(robot)
    q0, x0 = _start(robot)
    run = simulate_whole_body(law, _smooth(x0, [0.4, -0.3, 0.1], 2.0), q0, t_final=2.0, dt=1e-3)
    assert np.abs(run.e).max() < 2e-5
    assert np.abs(run.q[-1, :2]).max() > 0.05


def test_the_pr2_tracks_with_its_omnidirectional_base_and_right_arm():
    """A real mobile manipulator: the PR2 on a planar root (its omnidirectional base driven in
    x, y and yaw), its right arm free, the rest locked (``tests/model/test_root_joints.py``)."""
    from tests.model.test_root_joints import PR2, pr2_locks

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InertiaWarning)  # two sensor links break the triangle inequality
        robot = cm.Robot.from_urdf(PR2, root_joint="planar", lock=pr2_locks()[0], tool="r_gripper_tool_frame")
    law = cm.whole_body_tracking(robot)
    q0, x0 = _start(robot)
    run = simulate_whole_body(law, _smooth(x0, [0.5, 0.3, -0.2], 2.0), q0, t_final=2.0, dt=1e-3)
    assert np.abs(run.e).max() < 1e-4
    assert np.abs(run.q[-1, :2]).max() > 0.05 and np.abs(run.q[-1, 3:] - q0[3:]).max() > 0.05


@pytest.mark.needs_cc
def test_generated_c_equals_the_interpreted_law(mobile, law):
    compiled = compile_functions([law.function], "whole_body_test")["whole_body"]
    rng = np.random.default_rng(1)
    robot = mobile.robot
    for _ in range(5):
        args = [
            rng.uniform(-1, 1, mobile.n_q),
            rng.uniform(-1, 1, mobile.n_nu),
            *(rng.uniform(-1, 1, 3) for _ in range(3)),
            rng.uniform(-1, 1, robot.n_wrench),
            robot.inertial_parameters(),
        ]
        for ours, theirs in zip(compiled(*args), law.function(*args), strict=True):
            np.testing.assert_allclose(np.array(ours), np.array(theirs), rtol=1e-12, atol=1e-12)


def test_at_rest_on_target_the_law_holds_the_arm_against_gravity(mobile):
    q0, x0 = _start(mobile)
    law = cm.whole_body_tracking(mobile, posture=q0[5:])  # no pull of the posture at q0
    tau, e = law(q0, np.zeros(mobile.n_nu), x0, np.zeros(3), np.zeros(3))
    assert tau.shape == (mobile.n_act,) and np.abs(e).max() < 1e-15
    g = mobile.robot.gravity_vector(q0)
    np.testing.assert_allclose(tau[2:], g[5:], rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"bandwidth": 0.0}, "bandwidth"),
        ({"damping_ratio": np.nan}, "damping_ratio"),
        ({"weights": [1.0, 1.0]}, "weights"),
        ({"weights": [1.0, -1.0, 1.0, 1.0]}, "weights must be positive"),
        ({"posture": [0.0]}, "posture"),
        ({"singular_damping": -1.0}, "singular_damping"),
    ],
)
def test_bad_gains_are_refused(mobile, kwargs, match):
    with pytest.raises(ValueError, match=match):
        cm.whole_body_tracking(mobile, **kwargs)


def test_bad_models_and_runs_are_refused(mobile, law):
    with pytest.raises(ValueError, match="model must be a casadi_manip Robot or WheeledRobot"):
        cm.whole_body_tracking("robot.urdf")
    q0, x0 = _start(mobile)
    with pytest.raises(ValueError, match="multiple of dt"):
        simulate_whole_body(law, lambda t: ca.DM(x0) + 0 * t, q0, t_final=1.0005, dt=1e-3)
    with pytest.raises(ValueError, match="3 expressions"):
        simulate_whole_body(law, lambda t: ca.vertcat(t, t), q0, t_final=0.01)
    with pytest.raises(ValueError, match="q0"):
        simulate_whole_body(law, lambda t: ca.DM(x0) + 0 * t, q0[:3], t_final=0.01)
