"""Identification on a wheeled base (``WheeledRobot.reduced``, ``identify(wheeled, ...)``).

The reduced regressor ``Yr = G^T Y(q, G nu, G nu' + G' nu)`` is checked against Pinocchio's
inverse dynamics of the same robot (``G^T rnea_pin``; ``G' nu`` by central differences of the
velocity map, not by our AD) at random states *with a random base pose*: that also checks that
the reduced dynamics do not depend on the pose on a level floor, which lets a log of the wheels
and the arm alone be identified.

The recordings are made by Pinocchio: an exciting trajectory of the wheels and the arm
(sums of sines), the base's yaw from the wheels' rolling (a constant combination of their
angles) and its position integrated, the generalized forces ``G^T rnea_pin(q, qd, qdd)``; the
timestamps jittered (steps drawn from 0.6 to 1.4 of the nominal), noise on the positions and
the torques.  Nothing of casadi-manip's dynamics makes them.  The robots: the TurtleBot3
Burger's vendor URDF (on Pinocchio's ``JointModelPlanar``), and hand-built differential-drive
and mecanum bases carrying a two-joint arm (``tests/model/test_wheeled.py``).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.analysis.identification import filter_recording, identify, predicted_torques, validate
from casadi_manip.model.urdf import to_urdf
from casadi_manip.model.wheeled import WheeledRobot
from tests.model.test_wheeled import AXLE_X, DRIVE, MECANUM, diff_drive_robot, mecanum_robot

pin = pytest.importorskip("pinocchio")

BURGER = Path(__file__).resolve().parents[1] / "data" / "robots" / "turtlebot3_burger.urdf"
BURGER_DRIVE = cm.DifferentialDrive(
    left="wheel_left_joint", right="wheel_right_joint", radius=0.033, track=0.160
)
#: Noise of the recordings: positions [rad] (1e-6 would add about 2.4e-4 N m to the wheels'
#: generalized forces through the filtered second derivative, 1 to 2.5 times the torque noise),
#: torques relative to their RMS.
POSITION_NOISE, TORQUE_NOISE = 1e-7, 1e-3
DT, T_FINAL = 2e-3, 12.0


class PinocchioDynamics:
    """``tau(q, qd, qdd)`` of a wheeled robot's full tree by Pinocchio, in our joint order."""

    def __init__(self, wheeled: WheeledRobot, path: Path | None = None) -> None:
        self.wheeled = wheeled
        robot = wheeled.robot
        if path is None:  # the chart written as its joints: Pinocchio's joints are ours
            self.model = pin.buildModelFromXML(to_urdf(robot))
            self.order = [robot.joint_names.index(n) for n in list(self.model.names)[1:]]
            self.planar = False
        else:  # the vendor URDF on Pinocchio's planar joint
            self.model = pin.buildModelFromUrdf(str(path), pin.JointModelPlanar())
            assert list(self.model.names)[2:] == list(robot.joint_names[3:])
            self.planar = True
        self.model.gravity.linear = robot.gravity
        self.data = self.model.createData()

    def __call__(self, q, qd, qdd) -> np.ndarray:
        if not self.planar:
            tau = np.zeros(q.size)
            o = self.order
            tau[o] = pin.rnea(self.model, self.data, q[o], qd[o], qdd[o])
            return tau
        # (x, y, yaw) -> Pinocchio's planar joint: q (x, y, cos, sin), v and a in the chassis frame
        c, s, w = math.cos(q[2]), math.sin(q[2]), qd[2]
        J = np.eye(q.size)
        J[0:2, 0:2] = [[c, s], [-s, c]]
        drift = np.zeros(q.size)
        drift[0:2] = w * np.array([-s * qd[0] + c * qd[1], -c * qd[0] - s * qd[1]])
        rest = []
        for joint, value in zip(self.model.joints[2:], q[3:], strict=True):
            rest += [math.cos(value), math.sin(value)] if joint.nq == 2 else [value]
        qp = np.array([q[0], q[1], c, s, *rest])
        return J.T @ pin.rnea(self.model, self.data, qp, J @ qd, J @ qdd + drift)

    def reduced(self, q, nu, nudot, h: float = 1e-6) -> np.ndarray:
        """``u = G^T tau_pin(q, G nu, G nu' + G' nu)``, ``G' nu`` by central differences."""
        wr = self.wheeled
        G, qd = wr.velocity_map(q), wr.joint_velocities(q, nu)
        Gdot_nu = (wr.joint_velocities(q + h * qd, nu) - wr.joint_velocities(q - h * qd, nu)) / (2 * h)
        return G.T @ self(q, qd, G @ nudot + Gdot_nu)


def _burger():
    return WheeledRobot.from_urdf(BURGER, BURGER_DRIVE)


@pytest.fixture(scope="module")
def cases():
    """``{name: (wheeled robot, its Pinocchio dynamics)}``."""
    mobile = WheeledRobot(diff_drive_robot(wheel_mass=1.5, axle_x=AXLE_X), DRIVE)
    omni = WheeledRobot(mecanum_robot(), MECANUM)
    burger = _burger()
    return {
        "mobile": (mobile, PinocchioDynamics(mobile)),
        "omni": (omni, PinocchioDynamics(omni)),
        "burger": (burger, PinocchioDynamics(burger, BURGER)),
    }


@pytest.mark.parametrize("name", ["mobile", "omni", "burger"])
def test_reduced_regressor_is_pinocchio_s_at_any_base_pose(cases, name):
    """``Yr(theta, nu, nu') p = G^T rnea_pin`` at 30 random states, each with a random base pose
    (relative 1e-8, the central differences' accuracy), and ``Yr p`` the reduced inverse dynamics
    (1e-12): the regressor is linear in ``p`` and the pose does not enter."""
    wr, dyn = cases[name]
    red = wr.reduced
    rng = np.random.default_rng(3)
    p = wr.robot.inertial_parameters()
    F0 = np.zeros(wr.robot.n_wrench)
    for _ in range(30):
        theta, nu, nudot = (
            rng.uniform(-3, 3, red.n_dof),
            rng.normal(size=red.n_dof),
            rng.normal(size=red.n_dof),
        )
        q = red.joint_positions(theta)
        q[[wr.joint_names.index(b) for b in wr.base.base]] = rng.uniform(-2, 2, 3)
        expected = dyn.reduced(q, nu, nudot)
        Y = np.array(red.functions["regressor"](theta, nu, nudot))
        scale = 1.0 + np.abs(expected).max()
        np.testing.assert_allclose(Y @ p, expected, rtol=0, atol=1e-8 * scale)
        u = np.array(red.functions["inverse_dynamics"](theta, nu, nudot, F0, p)).ravel()
        np.testing.assert_allclose(u, Y @ p, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(  # the wheeled robot's own reduced dynamics at the posed q
            wr.mass_matrix(q) @ nudot + wr.bias(q, nu), u, rtol=0, atol=1e-12 * scale
        )


def test_the_coordinates_are_the_independent_wheels_and_the_arm(cases):
    mobile, omni = cases["mobile"][0], cases["omni"][0]
    assert mobile.reduced.joint_names == ("wheel_l", "wheel_r", "arm_1", "arm_2")
    np.testing.assert_array_equal(mobile.reduced.input_matrix, np.eye(4))  # u = tau
    assert omni.reduced.joint_names == ("fl", "fr", "rl", "arm_1", "arm_2")
    assert omni.reduced.actuated_names == ("fl", "fr", "rl", "rr", "arm_1", "arm_2")
    # the rear right wheel's angle follows the others' (its rate is a fixed combination of
    # theirs, G's row at yaw 0); the base's pose is zero
    theta = np.array([0.3, -0.2, 0.5, 0.1, 0.4])
    q = omni.reduced.joint_positions(theta)
    rolled = omni.joint_velocities(np.zeros(omni.n_q), theta)
    names = omni.joint_names
    np.testing.assert_array_equal(q[[names.index(b) for b in omni.base.base]], 0.0)
    assert q[names.index("rr")] == pytest.approx(rolled[names.index("rr")], abs=1e-15)
    assert abs(q[names.index("rr")]) > 0.1
    np.testing.assert_allclose(q[[names.index(j) for j in omni.reduced.joint_names]], theta, atol=1e-15)


def _excitation(n: int, rng: np.random.Generator, drive: float):
    """``theta(t), theta'(t), theta''(t)`` of sums of three sines per coordinate, the wheels
    (``drive`` of the columns) also turning at a steady rate."""
    w = rng.uniform(0.4, 2.5, (3, n))
    a = rng.uniform(0.3, 0.8, (3, n)) / w
    phi = rng.uniform(0, 2 * math.pi, (3, n))
    steady = np.where(np.arange(n) < drive, rng.uniform(-2.0, 2.0, n), 0.0)

    def at(t):
        arg = w[None] * t[:, None, None] + phi[None]
        return (
            (a * np.sin(arg)).sum(1) + steady * t[:, None],
            (a * w * np.cos(arg)).sum(1) + steady,
            -(a * w**2 * np.sin(arg)).sum(1),
        )

    return at


def _record(wr: WheeledRobot, dyn: PinocchioDynamics, t_final: float, seed: int):
    """A recording of the wheels and the arm by Pinocchio: ``(t, theta, u, tau, u_noise)``,
    the timestamps jittered, noise on ``theta`` and on the logged torques ``tau`` (all wheels);
    ``u = Br tau``, ``u_noise`` the standard deviation of its noise per coordinate."""
    rng = np.random.default_rng(seed)
    red = wr.reduced
    steps = DT * rng.uniform(0.6, 1.4, int(t_final / DT))
    t = np.concatenate([[0.0], np.cumsum(steps)])
    theta, nu, nudot = _excitation(red.n_dof, rng, wr.base.n_independent)(t)
    base = [wr.joint_names.index(b) for b in wr.base.base]
    u_clean = np.empty_like(theta)
    xy = np.zeros(2)
    for k in range(t.size):
        q = red.joint_positions(theta[k])  # the yaw and the dependent wheels from the rolling
        yaw = wr.velocity_map(q)[base[2]] @ theta[k]  # the yaw rate is a fixed combination too
        q[base[2]] = yaw
        if k:
            xy += (t[k] - t[k - 1]) * wr.joint_velocities(q, nu[k])[base[:2]]
        q[base[:2]] = xy
        u_clean[k] = dyn.reduced(q, nu[k], nudot[k])
    tau_clean = u_clean @ np.linalg.pinv(red.input_matrix).T  # the torques a controller would log
    sigma = TORQUE_NOISE * np.sqrt(np.mean(tau_clean**2, axis=0))
    tau = tau_clean + sigma * rng.normal(size=tau_clean.shape)
    theta_logged = theta + POSITION_NOISE * rng.normal(size=theta.shape)
    return t, theta_logged, red.generalized_forces(tau), tau, np.sqrt(red.input_matrix**2 @ sigma**2)


@pytest.mark.parametrize("name", ["mobile", "omni", "burger"])
def test_identify_a_wheeled_recording_made_by_pinocchio(cases, name):
    """The base parameters within 5 standard deviations of the truth's, and the held-out
    torques predicted to within 1.5 times the noise (measured: 0.99 to 1.33; the excess is the
    estimate's error on the weakly excited base parameters, which noise-free data do not show:
    with 1e-9 noise the residual is 3e-7 of the torques)."""
    wr, dyn = cases[name]
    t, theta, u, _, noise = _record(wr, dyn, T_FINAL, seed=7)
    result = identify(wr, t, theta, u)
    base, est = result.base, result.estimate
    truth = base.K @ wr.robot.inertial_parameters()
    z = (est.beta - truth) / est.std
    assert np.all(np.abs(z) <= 5.0), (name, np.round(z, 2))
    assert base.rank < wr.robot.n_params and base.rank >= red_rank_floor(name)
    assert result.holdout_rms is not None
    assert np.all(result.holdout_rms <= 1.5 * noise), (name, result.holdout_rms / noise)
    assert result.p.shape == (wr.robot.n_params,)


def red_rank_floor(name: str) -> int:
    """At least the chassis' yaw inertia and mass (two) and, with the arm, its links' (several)."""
    return 2 if name == "burger" else 10


def test_identified_parameters_predict_a_second_recording(cases):
    """The parameters of one recording predict another (another trajectory) by the reduced
    inverse dynamics (``predicted_torques``) to within 1.5 times its noise."""

    wr, dyn = cases["mobile"]
    result = identify(wr, *_record(wr, dyn, T_FINAL, seed=11)[:3])
    t, theta, u, _, noise = _record(wr, dyn, 6.0, seed=12)
    validation = validate(wr, filter_recording(wr, t, theta, u), {"identified": result.p})
    assert np.all(validation.rms["identified"] <= 1.5 * noise), validation.rms["identified"] / noise
    clean = predicted_torques(wr, result.p, theta[:5], np.ones((5, 4)), np.zeros((5, 4)))
    assert clean.shape == (5, 4) and np.all(np.isfinite(clean))


class DampedPinocchio(PinocchioDynamics):
    """:class:`PinocchioDynamics` plus viscous friction ``fv qd`` on each joint of ``damping``."""

    def __init__(self, wheeled: WheeledRobot, damping: dict[str, float], path: Path | None = None) -> None:
        super().__init__(wheeled, path)
        self.fv = np.array([damping.get(n, 0.0) for n in wheeled.robot.joint_names])

    def __call__(self, q, qd, qdd) -> np.ndarray:
        return super().__call__(q, qd, qdd) + self.fv * qd


def _damped(name: str) -> tuple[WheeledRobot, dict[str, float], Path | None]:
    """A wheeled robot with a viscous joint model, the damping of its driven joints, and the
    URDF Pinocchio reads (None: the robot's own, written)."""
    if name == "burger":
        damping = {"wheel_left_joint": 0.004, "wheel_right_joint": 0.006}
        return WheeledRobot.from_urdf(BURGER, BURGER_DRIVE, joint_model="viscous"), damping, BURGER
    plain = diff_drive_robot(wheel_mass=1.5, axle_x=AXLE_X)
    damping = {"wheel_l": 0.004, "wheel_r": 0.006, "arm_1": 0.02, "arm_2": 0.01}
    joints = [dataclasses.replace(j, damping=damping.get(j.name, 0.0)) for j in plain.joints]
    return (
        WheeledRobot(cm.Robot(plain.name, joints, plain.bodies, joint_model="viscous"), DRIVE),
        damping,
        None,
    )


@pytest.mark.parametrize("name", ["mobile", "burger"])
def test_the_wheels_friction_is_the_wheels_not_the_chart_s(name):
    """A viscous joint model, damping on the wheels (and the arm) and none on the chart
    (``root_x``, ``root_y``, ``root_yaw``: coordinates, not driven joints): each driven joint's
    identified ``fv`` within 5% of the truth (measured: 0.04% to 2.9%), the chart's (``fv`` and
    ``Ia``) kept at the prior's 0 (``chart_joint_parameters``).  With the chart's terms
    fitted they are collinear with the wheels' (the chassis's rates are combinations of the
    wheels'): the differential drive's chart then got 0.001, and the TurtleBot3's physically
    consistent fit did not converge in 500 iterations."""
    wr, damping, path = _damped(name)
    robot = wr.robot
    chart = [robot.parameter_names[i] for i in wr.reduced.chart_joint_parameters]
    assert chart == [f"{t}_root_{j}" for j in ("x", "y", "yaw") for t in ("fv", "Ia")]
    t, theta, u, _, _ = _record(wr, DampedPinocchio(wr, damping, path), T_FINAL, seed=7)
    result = identify(wr, t, theta, u)
    fv = dict(zip(robot.parameter_names, result.p, strict=True))
    for joint, truth in damping.items():
        assert fv[f"fv_{joint}"] == pytest.approx(truth, rel=0.05), (joint, fv[f"fv_{joint}"])
    assert [fv[n] for n in chart] == [0.0] * 6


def test_a_tilted_floor_is_refused():
    """On a slope the reduced dynamics depend on the base's pose: no reduced model."""
    robot = diff_drive_robot()
    tilted = cm.Robot(
        "tilted", robot.joints, robot.bodies, gravity=(0.0, 9.81 * math.sin(0.1), -9.81 * math.cos(0.1))
    )
    wr = WheeledRobot(tilted, DRIVE)
    with pytest.raises(ValueError, match="not along the yaw axis.*depend on the base's pose"):
        _ = wr.reduced
    with pytest.raises(ValueError, match="not along the yaw axis"):
        identify(wr, np.arange(3.0), np.zeros((3, 4)), np.zeros((3, 4)))


def test_bad_inputs_name_the_argument(cases):
    wr = cases["omni"][0]
    red = wr.reduced
    with pytest.raises(ValueError, match=r"tau must have shape \(N, 6\).*fl, fr, rl, rr, arm_1, arm_2"):
        red.generalized_forces(np.zeros((10, 5)))
    with pytest.raises(ValueError, match=r"q must have shape \(N, 5\)"):
        identify(wr, np.arange(10.0), np.zeros((10, 6)), np.zeros((10, 5)))
    with pytest.raises(ValueError, match="robot must be a Robot or a WheeledRobot"):
        identify("cart", np.arange(10.0), np.zeros((10, 5)), np.zeros((10, 5)))
    with pytest.raises(ValueError, match="theta"):
        red.joint_positions([0.0, 1.0])


def test_the_reduced_model_pickles(cases):
    import pickle

    wr = cases["mobile"][0]
    again = pickle.loads(pickle.dumps(wr.reduced))
    args = (np.ones(4), np.ones(4), np.ones(4), np.zeros(wr.robot.n_wrench), wr.robot.inertial_parameters())
    np.testing.assert_allclose(
        np.array(again.functions["inverse_dynamics"](*args)),
        np.array(wr.reduced.functions["inverse_dynamics"](*args)),
    )
