"""Wheeled bases (``casadi_manip.model.wheeled``): the no-slip constraints of a differential
drive and of four mecanum wheels, the reduced dynamics ``Mr nudot + hr = Br tau`` against
closed forms, the Lagrange-multiplier dynamics of the full robot and Pinocchio's CRBA, energy
along simulations, and the refusals.

The robots are built by hand: ``root_x``, ``root_y`` (prismatic, massless), ``root_yaw``
(revolute about z, the chassis), the wheels on the chassis and an arm of two joints (a yaw and
a pitch, so that gravity works on it).
"""

from __future__ import annotations

import math
import pickle

import casadi as ca
import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.model.tree import Body, Joint, transform
from casadi_manip.model.urdf import to_urdf
from casadi_manip.model.wheeled import WheeledRobot

R, W, M, I_YAW, J_WHEEL = (
    0.1,
    0.5,
    20.0,
    1.5,
    0.02,
)  # radius, track, chassis mass and yaw inertia, wheel axle inertia


def planar_root(mass=M, com=(0.0, 0.0, 0.1), inertia=(1.0, 1.2, I_YAW)):
    """The planar root's chart: x, y (massless), then the chassis on the yaw joint."""
    joints = [
        Joint("root_x", "prismatic", -1, np.eye(4), [1, 0, 0]),
        Joint("root_y", "prismatic", 0, np.eye(4), [0, 1, 0]),
        Joint("root_yaw", "revolute", 1, np.eye(4), [0, 0, 1]),
    ]
    bodies = [Body("root_x", 0.0), Body("root_y", 0.0), Body("chassis", mass, com, np.diag(inertia))]
    return joints, bodies


def wheel(name, position, axis=(0, 1, 0), mass=0.0, inertia=(J_WHEEL / 2, J_WHEEL, J_WHEEL / 2)):
    """A wheel on the chassis: a disc turning about its axle (``J``), ``J / 2`` about the others."""
    return Joint(name, "revolute", 2, transform(p=position), axis), Body(
        f"{name}_link", mass, inertia=np.diag(inertia)
    )


def arm(first):
    """A yaw joint on the chassis and a pitch joint, links with offset centres of mass."""
    joints = [
        Joint("arm_1", "revolute", 2, transform(p=[0.1, 0.0, 0.3]), [0, 0, 1]),
        Joint("arm_2", "revolute", first, transform(p=[0.0, 0.0, 0.2]), [0, 1, 0]),
    ]
    bodies = [
        Body("link_1", 2.0, [0.0, 0.02, 0.1], np.diag([0.02, 0.02, 0.01])),
        Body("link_2", 1.0, [0.2, 0.0, 0.0], np.diag([0.005, 0.02, 0.02])),
    ]
    return joints, bodies


def diff_drive_robot(d=0.0, with_arm=True, right_axis=(0, 1, 0), wheel_mass=0.0, axle_x=0.0):
    """A differential drive: the axle at ``axle_x`` along the chassis frame's x axis, the chassis'
    centre of mass ``d`` ahead of the chassis frame's origin."""
    joints, bodies = planar_root(com=(d, 0.0, 0.1))
    for name, y, axis in (("wheel_l", W / 2, (0, 1, 0)), ("wheel_r", -W / 2, right_axis)):
        j, b = wheel(name, [axle_x, y, R], axis, mass=wheel_mass)
        joints.append(j)
        bodies.append(b)
    if with_arm:
        aj, ab = arm(len(joints))
        joints += aj
        bodies += ab
    return cm.Robot("diff_drive", joints, bodies)


AXLE_X = -0.15  # the axle of the robot with an arm, behind the chassis frame's origin
DRIVE = cm.DifferentialDrive(left="wheel_l", right="wheel_r", radius=R, track=W)
A_HALF, B_HALF = 0.3, 0.25  # mecanum half length and half width
MECANUM = cm.Omnidirectional(wheels=("fl", "fr", "rl", "rr"), radius=R, half_length=A_HALF, half_width=B_HALF)


def mecanum_robot(with_arm=True):
    joints, bodies = planar_root(com=(0.0, 0.0, 0.1))
    for name, x, y in (
        ("fl", A_HALF, B_HALF),
        ("fr", A_HALF, -B_HALF),
        ("rl", -A_HALF, B_HALF),
        ("rr", -A_HALF, -B_HALF),
    ):
        j, b = wheel(name, [x, y, R], mass=0.8, inertia=(0.003, J_WHEEL, 0.003))
        joints.append(j)
        bodies.append(b)
    if with_arm:
        aj, ab = arm(len(joints))
        joints += aj
        bodies += ab
    return cm.Robot("mecanum", joints, bodies)


@pytest.fixture(scope="module")
def mobile():
    return WheeledRobot(diff_drive_robot(wheel_mass=1.5, axle_x=AXLE_X), DRIVE)


@pytest.fixture(scope="module")
def omni():
    return WheeledRobot(mecanum_robot(), MECANUM)


def random_state(wr, rng):
    q = rng.uniform(-math.pi, math.pi, wr.n_q)
    return q, rng.uniform(-2, 2, wr.n_nu), rng.uniform(-3, 3, wr.n_act)


def tau_profile(t):
    """Varying wheel and arm torques [N m]."""
    return [2.0 * ca.sin(2 * t), 1.5 * ca.cos(3 * t), 0.5 * ca.sin(t), 0.3 * ca.cos(2 * t) + 2.0]


# ------------------------------------------------------------------ kinematics
def test_sizes_and_names(mobile, omni):
    assert (mobile.n_q, mobile.n_nu, mobile.n_act) == (7, 4, 4)
    assert mobile.pseudo_velocity_names == ("wheel_l", "wheel_r", "arm_1", "arm_2")
    assert mobile.actuated_names == ("wheel_l", "wheel_r", "arm_1", "arm_2")
    assert (omni.n_q, omni.n_nu, omni.n_act) == (9, 5, 6)
    assert omni.pseudo_velocity_names == ("fl", "fr", "rl", "arm_1", "arm_2")
    assert omni.actuated_names == ("fl", "fr", "rl", "rr", "arm_1", "arm_2")


@pytest.mark.parametrize("which", ["mobile", "omni"])
def test_constraints_annihilate_the_allowed_motions(which, request):
    """``A(q) G(q) = 0`` at random ``q`` (1e-12), ``G`` of full column rank, ``A`` of full row rank."""
    wr = request.getfixturevalue(which)
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(50):
        q = rng.uniform(-math.pi, math.pi, wr.n_q)
        G, A = wr.velocity_map(q), wr.constraint_matrix(q)
        assert G.shape == (wr.n_q, wr.n_nu) and A.shape == (wr.n_q - wr.n_nu, wr.n_q)
        worst = max(worst, float(np.abs(A @ G).max()))
        assert np.linalg.matrix_rank(G) == wr.n_nu and np.linalg.matrix_rank(A) == wr.n_q - wr.n_nu
    print(which, "max |A G|", worst)
    assert worst <= 1e-12


def test_differential_drive_closed_form_kinematics(mobile):
    """``v = r (wL + wR) / 2`` along the heading, no lateral speed, ``yawdot = r (wR - wL) / w``,
    of the axle's centre ``AXLE_X`` behind the chassis frame's origin."""
    rng = np.random.default_rng(4)
    for _ in range(20):
        q, nu, _ = random_state(mobile, rng)
        qd = mobile.joint_velocities(q, nu)
        yaw, (wl, wr) = q[2], nu[:2]
        heading, lateral = np.array([math.cos(yaw), math.sin(yaw)]), np.array([-math.sin(yaw), math.cos(yaw)])
        np.testing.assert_allclose(heading @ qd[:2], R * (wl + wr) / 2, rtol=0, atol=1e-12)
        np.testing.assert_allclose(lateral @ qd[:2] + AXLE_X * qd[2], 0.0, rtol=0, atol=1e-12)
        assert abs(lateral @ qd[:2]) > 1e-3 or abs(qd[2]) < 1e-2  # the chassis origin does slide sideways
        np.testing.assert_allclose(qd[2], R * (wr - wl) / W, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(qd[3:], nu)
        np.testing.assert_allclose(mobile.constraint_violation(q, qd), 0.0, rtol=0, atol=1e-12)
        # a slip of the left wheel alone: its contact point's speed is the first residual
        slipping = qd.copy()
        slipping[3] += 1.0
        np.testing.assert_allclose(
            mobile.constraint_violation(q, slipping), [-R, 0.0, 0.0], rtol=0, atol=1e-12
        )


def test_wheel_axis_rounded_as_in_urdfs():
    """A wheel turned by a URDF's ``rpy="-1.57 0 0"`` with ``axis="0 0 1"`` (TurtleBot3's) turns
    about ``(0, 1, 8e-4)``: taken as the lateral axis; a tilt of 0.01 rad is refused."""
    joints, bodies = planar_root()
    c, s = math.cos(-1.57), math.sin(-1.57)
    rx = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    for name, y in (("wheel_l", W / 2), ("wheel_r", -W / 2)):
        joints.append(Joint(name, "revolute", 2, transform(rx, [0.0, y, R]), [0, 0, 1]))
        bodies.append(Body(f"{name}_link", 0.0, inertia=np.diag([J_WHEEL / 2, J_WHEEL / 2, J_WHEEL])))
    wr = WheeledRobot(cm.Robot("turtle", joints, bodies), DRIVE)
    np.testing.assert_allclose(wr.joint_velocities([0, 0, 0, 0, 0], [1.0, 1.0])[:3], [R, 0, 0], atol=1e-15)
    tilt = 0.01
    joints[4] = Joint(
        "wheel_r", "revolute", 2, transform(p=[0.0, -W / 2, R]), [0, math.cos(tilt), math.sin(tilt)]
    )
    with pytest.raises(ValueError, match=r"right: the joint 'wheel_r' turns about .* within 0.001 rad"):
        WheeledRobot(cm.Robot("tilted", joints, bodies), DRIVE)


def test_wheel_axis_sign():
    """A wheel whose axis points to the right drives forward at a negative joint rate."""
    wr = WheeledRobot(diff_drive_robot(with_arm=False, right_axis=(0, -1, 0)), DRIVE)
    q = np.array([0.3, -0.2, 0.7, 0.1, 0.2])
    qd = wr.joint_velocities(q, [1.0, -1.0])
    np.testing.assert_allclose(qd[:3], [R * math.cos(0.7), R * math.sin(0.7), 0.0], rtol=0, atol=1e-15)
    qd = wr.joint_velocities(q, [1.0, 1.0])  # both wheels forward-turning as seen in their own frames: a spin
    np.testing.assert_allclose(qd[:3], [0.0, 0.0, -2 * R / W], rtol=0, atol=1e-15)


def test_mecanum_closed_form_kinematics(omni):
    """``(vx, vy, yawdot)`` from the four wheels (Omnidirectional's formulas), wheel 4's rate
    from the others', each roller's slip zero."""
    rng = np.random.default_rng(5)
    for _ in range(20):
        q, nu, _ = random_state(omni, rng)
        qd = omni.joint_velocities(q, nu)
        w = qd[3:7]
        np.testing.assert_allclose(w[0] + w[1], w[2] + w[3], rtol=0, atol=1e-12)
        np.testing.assert_array_equal(qd[[3, 4, 5, 7, 8]], nu)
        yaw = q[2]
        vx, vy = np.array([[math.cos(yaw), math.sin(yaw)], [-math.sin(yaw), math.cos(yaw)]]) @ qd[:2]
        np.testing.assert_allclose(vx, R * w.sum() / 4, rtol=0, atol=1e-12)
        np.testing.assert_allclose(vy, R * (-w[0] + w[1] + w[2] - w[3]) / 4, rtol=0, atol=1e-12)
        np.testing.assert_allclose(
            qd[2], R * (-w[0] + w[1] - w[2] + w[3]) / (4 * (A_HALF + B_HALF)), rtol=0, atol=1e-12
        )


# -------------------------------------------------------------- closed forms
def chassis_closed_form(d):
    """``Mr`` and ``hr(nu)`` of a differential-drive chassis alone, centre of mass ``d`` ahead of
    the axle, massless disc wheels: ``T = m |v_c|^2 / 2 + I_c yawdot^2 / 2 + J (wL^2 + wR^2) / 2``
    with ``I_c`` the chassis' yaw inertia about its centre of mass plus the wheels' ``J / 2`` each.  With ``v`` and
    ``w = yawdot`` the axle's speed and the yaw rate, the reduced equations are ``m vdot - m d w^2
    = (tau_L + tau_R) / r`` and ``(I_c + m d^2) wdot + m d v w = (tau_R - tau_L) w_track / (2 r)``,
    so ``hr_L = -m d r w^2 / 2 - m d r w v / w_track`` and ``hr_R = -m d r w^2 / 2 + m d r w v /
    w_track``."""
    Ia = I_YAW + J_WHEEL + M * d * d  # the yaw inertia about the axle
    a, b = M * R * R / 4, Ia * R * R / W**2
    Mr = np.array([[a + b + J_WHEEL, a - b], [a - b, a + b + J_WHEEL]])

    def hr(nu):
        v, w = R * (nu[0] + nu[1]) / 2, R * (nu[1] - nu[0]) / W
        return np.array(
            [-M * d * R * w * w / 2 - M * d * R * w * v / W, -M * d * R * w * w / 2 + M * d * R * w * v / W]
        )

    return Mr, hr


@pytest.mark.parametrize("d", [0.0, 0.15])
def test_chassis_closed_form(d):
    """``Mr`` (``m r^2/4 + I r^2/w^2 + J`` on the diagonal, ``m r^2/4 - I r^2/w^2`` off it, ``I``
    about the axle) and the velocity-product term ``hr`` (zero for ``d = 0``) to 1e-12."""
    wr = WheeledRobot(diff_drive_robot(d=d, with_arm=False), DRIVE)
    Mr, hr = chassis_closed_form(d)
    rng = np.random.default_rng(6)
    for _ in range(20):
        q, nu, _ = random_state(wr, rng)
        np.testing.assert_allclose(wr.mass_matrix(q), Mr, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(wr.bias(q, nu), hr(nu), rtol=1e-12, atol=1e-13)
    if d:
        assert np.abs(hr(np.array([0.5, 2.0]))).max() > 0.01  # the term checked is not zero


def test_reduced_dynamics_are_the_multiplier_dynamics(mobile, omni):
    """``qdd = G nudot + Gdot nu`` of the reduced dynamics equals the solution of the full robot's
    ``M qdd + h = S^T tau + A^T lambda, A qdd + Adot qd = 0`` (``Gdot``, ``Adot`` by central
    differences along ``qd``, 1e-7 relative)."""
    rng = np.random.default_rng(7)
    eps = 1e-5
    for wr in (mobile, omni):
        robot, n, nc = wr.robot, wr.n_q, wr.n_q - wr.n_nu
        act = [wr.joint_names.index(name) for name in wr.actuated_names]
        for _ in range(10):
            q, nu, tau = random_state(wr, rng)
            qd = wr.joint_velocities(q, nu)
            nudot = wr.forward_dynamics(q, nu, tau)
            Gdot_nu = (wr.velocity_map(q + eps * qd) - wr.velocity_map(q - eps * qd)) @ nu / (2 * eps)
            qdd = wr.velocity_map(q) @ nudot + Gdot_nu
            A = wr.constraint_matrix(q)
            Adot_qd = (
                (wr.constraint_matrix(q + eps * qd) - wr.constraint_matrix(q - eps * qd)) @ qd / (2 * eps)
            )
            Mq, h = robot.mass_matrix(q), robot.inverse_dynamics(q, qd, np.zeros(n))
            generalized = np.zeros(n)
            generalized[act] = tau
            K = np.block([[Mq, -A.T], [A, np.zeros((nc, nc))]])
            expected = np.linalg.solve(K, np.concatenate([generalized - h, -Adot_qd]))[:n]
            np.testing.assert_allclose(qdd, expected, rtol=1e-7, atol=1e-7 * np.abs(expected).max())


@pytest.mark.parametrize("which", ["mobile", "omni"])
def test_reduced_mass_matrix_against_pinocchio(which, request):
    """``Mr = G^T M_pin G`` with Pinocchio's CRBA on the robot written to a URDF (1e-10)."""
    pin = pytest.importorskip("pinocchio")
    wr = request.getfixturevalue(which)
    model = pin.buildModelFromXML(to_urdf(wr.robot))
    data = model.createData()
    assert model.nq == model.nv == wr.n_q
    order = [wr.joint_names.index(name) for name in list(model.names)[1:]]  # Pinocchio's joint -> ours
    rng = np.random.default_rng(8)
    worst = 0.0
    for _ in range(20):
        q = rng.uniform(-math.pi, math.pi, wr.n_q)
        Mp = pin.crba(model, data, q[order])
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        M_ours = np.zeros_like(Mp)
        M_ours[np.ix_(order, order)] = Mp  # back in our joint order
        G = wr.velocity_map(q)
        expected = G.T @ M_ours @ G
        worst = max(worst, float(np.abs(wr.mass_matrix(q) - expected).max() / np.abs(expected).max()))
        np.testing.assert_allclose(wr.mass_matrix(q), expected, rtol=1e-10, atol=1e-12)
    print(which, "Mr vs G^T M_pin G, max relative error", worst)


@pytest.mark.parametrize("which", ["mobile", "omni"])
def test_contact_points_do_not_slip_by_pinocchio(which, request):
    """At ``qd = G nu``, the velocity of each wheel's contact point (Pinocchio's frame velocity of
    the wheel link, ``v + omega x (0, 0, -r)`` in world axes) is zero for a differential drive and
    has no component along the contact roller's axis for mecanum wheels (1e-12)."""
    pin = pytest.importorskip("pinocchio")
    wr = request.getfixturevalue(which)
    model = pin.buildModelFromXML(to_urdf(wr.robot))
    data = model.createData()
    order = [wr.joint_names.index(name) for name in list(model.names)[1:]]
    wheels = wr.base.wheels
    rollers = {"fl": (1, -1), "fr": (1, 1), "rl": (1, 1), "rr": (1, -1)}  # Omnidirectional's
    rng = np.random.default_rng(10)
    for _ in range(20):
        q, nu, _ = random_state(wr, rng)
        qd = wr.joint_velocities(q, nu)
        pin.forwardKinematics(model, data, q[order], qd[order])
        yaw = q[2]
        for name in wheels:
            velocity = pin.getFrameVelocity(
                model, data, model.getFrameId(f"{name}_link"), pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            )
            contact = velocity.linear + np.cross(velocity.angular, [0.0, 0.0, -R])
            if which == "mobile":
                np.testing.assert_allclose(contact, 0.0, rtol=0, atol=1e-12)
            else:
                a, b = rollers[name]
                axis = np.array(
                    [a * math.cos(yaw) - b * math.sin(yaw), a * math.sin(yaw) + b * math.cos(yaw), 0.0]
                )
                np.testing.assert_allclose(contact @ axis, 0.0, rtol=0, atol=1e-12)
                assert np.linalg.norm(contact) > 1e-3 or np.abs(nu[:3]).max() < 0.1  # the rollers do roll


# ----------------------------------------------------------------- simulation
def test_constraint_kept_along_a_simulation(mobile):
    """Varying wheel and arm torques for 2 s: the axle's lateral speed (computed here from ``q``
    and ``qd``) stays below 1e-9 m/s, the residuals below 1e-9, and the integrable part of the
    constraint, ``yaw - r (phi_R - phi_L) / w``, stays constant to 1e-8 rad."""
    q0 = np.array([0.2, -0.1, 0.4, 0.0, 0.0, 0.3, -0.5])
    res = mobile.simulate(q0, [0.5, 1.0, 0.0, 0.0], tau_profile, 2.0, 1e-2, rtol=1e-11, atol=1e-11)
    assert res.t[-1] == pytest.approx(2.0) and res.q.shape == (201, 7) and res.nu.shape == (201, 4)
    yaw = res.q[:, 2]
    lateral = -np.sin(yaw) * res.qd[:, 0] + np.cos(yaw) * res.qd[:, 1] + AXLE_X * res.qd[:, 2]
    residuals = np.array([mobile.constraint_violation(q, qd) for q, qd in zip(res.q, res.qd, strict=True)])
    drift = yaw - R * (res.q[:, 4] - res.q[:, 3]) / W
    print(
        "max lateral speed",
        np.abs(lateral).max(),
        "residual",
        np.abs(residuals).max(),
        "yaw drift",
        np.ptp(drift),
    )
    assert np.abs(lateral).max() <= 1e-9
    assert np.abs(residuals).max() <= 1e-9
    assert np.ptp(drift) <= 1e-8
    # it did move: forward and turning, the arm swinging
    assert np.hypot(*(res.q[-1, :2] - q0[:2])) > 0.1 and np.ptp(yaw) > 0.1 and np.ptp(res.q[:, 6]) > 0.1
    np.testing.assert_allclose(res.tau[0], [0.0, 1.5, 0.0, 2.3], atol=1e-15)


def test_energy_is_conserved_without_torques(mobile):
    """No torques, gravity along -z (no work on x, y, yaw; the arm pitches in the vertical):
    ``T + U`` constant to 1e-8 of the largest kinetic energy, over 2 s (cvodes at 1e-12)."""
    q0 = np.array([0.0, 0.0, 0.3, 0.0, 0.0, 0.2, 0.8])
    res = mobile.simulate(q0, [2.0, -1.0, 1.5, 0.5], np.zeros(4), 2.0, 1e-2, rtol=1e-12, atol=1e-12)
    TU = np.array([mobile.energy(q, nu) for q, nu in zip(res.q, res.nu, strict=True)])
    E, T = TU.sum(axis=1), TU[:, 0]
    drift = np.abs(E - E[0]).max() / T.max()
    print("energy drift / max T", drift, "U range", np.ptp(TU[:, 1]))
    assert np.ptp(TU[:, 1]) > 0.1 * T.max()  # gravity did work on the arm
    assert drift <= 1e-8


def test_power_balance_with_torques(mobile):
    """``dE/dt = tau . (wheel and arm rates)``: ``E(t) - E(0)`` against the power integrated by
    Simpson's rule on the 1e-3 s output grid, to 1e-7 of the energy supplied."""
    q0 = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5])
    res = mobile.simulate(q0, np.zeros(4), tau_profile, 2.0, 1e-3, rtol=1e-12, atol=1e-12)
    act = [mobile.joint_names.index(name) for name in mobile.actuated_names]
    power = np.einsum("ij,ij->i", res.tau, res.qd[:, act])
    h = res.t[1] - res.t[0]
    work = h / 3 * (power[0] + 4 * power[1:-1:2].sum() + 2 * power[2:-1:2].sum() + power[-1])
    E = np.array([sum(mobile.energy(q, nu)) for q, nu in ((res.q[0], res.nu[0]), (res.q[-1], res.nu[-1]))])
    error = abs(E[1] - E[0] - work) / abs(work)
    print("work", work, "energy change", E[1] - E[0], "relative error", error)
    assert abs(work) > 1.0 and error <= 1e-7


def test_mecanum_moves_sideways():
    """Constant wheel rates ``(-1, 1, 1, -1) Omega`` and no torques (a symmetric base: pure
    translation is a motion of it): the base translates to the left of its heading at ``r (-w1 +
    w2 + w3 - w4) / 4 = r Omega``, without turning, the rates constant (1e-9)."""
    omni = WheeledRobot(mecanum_robot(with_arm=False), MECANUM)
    omega, yaw0, t_final = 3.0, 0.4, 1.5
    q0 = np.array([0.5, -0.2, yaw0, 0.0, 0.0, 0.0, 0.0])
    nu0 = np.array([-omega, omega, omega])
    res = omni.simulate(q0, nu0, np.zeros(4), t_final, 1e-2, rtol=1e-12, atol=1e-12)
    speed = R * omega  # r (-w1 + w2 + w3 - w4) / 4 with w4 = w1 + w2 - w3 = -omega
    expected = q0[:2] + np.outer(res.t, speed * np.array([-math.sin(yaw0), math.cos(yaw0)]))
    np.testing.assert_allclose(res.q[:, :2], expected, rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.q[:, 2], yaw0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.nu, np.tile(nu0, (res.t.size, 1)), rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.qd[:, 6], -omega, rtol=0, atol=1e-9)  # the rear-right wheel


def test_torque_steps_give_the_closed_form_rates():
    """A chassis with its centre of mass on the axle has ``hr = 0`` and a constant ``Mr``: under a
    torque ``Signal`` that steps at 0.5 s (a break point), ``nu`` is piecewise linear,
    ``nu0 + Mr^-1 tau t`` (1e-9)."""
    from casadi_manip.simulate.signals import Signal

    wr = WheeledRobot(diff_drive_robot(with_arm=False), DRIVE)
    Mr, _ = chassis_closed_form(0.0)
    before, after = np.array([1.0, 0.4]), np.array([-0.5, 0.8])
    t = ca.SX.sym("t")
    step = Signal(ca.Function("step", [t], [ca.if_else(t >= 0.5, ca.DM(after), ca.DM(before))]), (0.5,))
    nu0 = np.array([0.3, -0.2])
    res = wr.simulate(np.zeros(5), nu0, step, 1.0, 0.05, rtol=1e-12, atol=1e-12)
    a, b = np.linalg.solve(Mr, before), np.linalg.solve(Mr, after)
    expected = nu0 + np.where(res.t[:, None] <= 0.5, res.t[:, None] * a, 0.5 * a + (res.t[:, None] - 0.5) * b)
    np.testing.assert_allclose(res.nu, expected, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(res.tau[res.t < 0.5], np.tile(before, (10, 1)))


def test_pickles(mobile):
    again = pickle.loads(pickle.dumps(mobile))
    q, nu, tau = random_state(mobile, np.random.default_rng(9))
    np.testing.assert_array_equal(again.forward_dynamics(q, nu, tau), mobile.forward_dynamics(q, nu, tau))


# ------------------------------------------------------------------ from_urdf
def test_from_urdf_asks_for_the_planar_root(monkeypatch, mobile):
    """``WheeledRobot.from_urdf`` passes ``root_joint="planar"`` and the other keywords on, and
    refuses ``root_joint`` itself."""
    calls = []

    def with_root(source, tool=None, *, root_joint=None, lock=None):
        calls.append((source, tool, root_joint, lock))
        return mobile.robot

    monkeypatch.setattr(cm.Robot, "from_urdf", staticmethod(with_root))
    wr = WheeledRobot.from_urdf("robot.urdf", DRIVE, tool="link_2")
    assert calls == [("robot.urdf", "link_2", "planar", None)] and wr.n_nu == 4
    with pytest.raises(ValueError, match="root_joint"):
        WheeledRobot.from_urdf("robot.urdf", DRIVE, root_joint="floating")
    with pytest.raises(ValueError, match="base must be a DifferentialDrive or Omnidirectional"):
        WheeledRobot.from_urdf("robot.urdf", "wheel_l")


DISC = f'<inertia ixx="{J_WHEEL / 2}" iyy="{J_WHEEL}" izz="{J_WHEEL / 2}" ixy="0" ixz="0" iyz="0"/>'
CHASSIS_URDF = f"""<robot name="cart">
  <link name="chassis"><inertial><origin xyz="0 0 0.1"/><mass value="{M}"/>
    <inertia ixx="1.0" iyy="1.2" izz="{I_YAW}" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="wheel_l_link"><inertial><mass value="0"/>{DISC}</inertial></link>
  <link name="wheel_r_link"><inertial><mass value="0"/>{DISC}</inertial></link>
  <joint name="wheel_l" type="continuous"><parent link="chassis"/><child link="wheel_l_link"/>
    <origin xyz="0 {W / 2} {R}"/><axis xyz="0 1 0"/></joint>
  <joint name="wheel_r" type="continuous"><parent link="chassis"/><child link="wheel_r_link"/>
    <origin xyz="0 {-W / 2} {R}"/><axis xyz="0 1 0"/></joint>
</robot>"""


def test_from_urdf_with_the_planar_root():
    """A chassis URDF with its planar root has the closed-form ``Mr`` of the chassis (1e-12), by
    ``WheeledRobot.from_urdf`` and by ``Robot.from_urdf(..., base=)``."""
    Mr, _ = chassis_closed_form(0.0)
    for wr in (WheeledRobot.from_urdf(CHASSIS_URDF, DRIVE), cm.Robot.from_urdf(CHASSIS_URDF, base=DRIVE)):
        assert isinstance(wr, WheeledRobot)
        assert wr.joint_names == ("root_x", "root_y", "root_yaw", "wheel_l", "wheel_r")
        np.testing.assert_allclose(wr.mass_matrix([0.3, -0.4, 1.1, 0.2, 0.5]), Mr, rtol=1e-12, atol=1e-14)
    with pytest.raises(ValueError, match="root_joint: a wheeled base rolls on a planar root joint"):
        cm.Robot.from_urdf(CHASSIS_URDF, base=DRIVE, root_joint="floating")
    with pytest.raises(ValueError, match="base must be a DifferentialDrive or an Omnidirectional"):
        cm.Robot.from_urdf(CHASSIS_URDF, base="diff-drive")


# ------------------------------------------------------------------- refusals
@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: cm.DifferentialDrive(left="wheel_l", right="wheel_r", radius=0.0, track=W), "radius"),
        (lambda: cm.DifferentialDrive(left="wheel_l", right="wheel_r", radius=-0.1, track=W), "radius"),
        (lambda: cm.DifferentialDrive(left="wheel_l", right="wheel_r", radius=R, track=0.0), "track"),
        (lambda: cm.DifferentialDrive(left="wheel_l", right="wheel_r", radius=R, track=math.nan), "track"),
        (lambda: cm.DifferentialDrive(left="", right="wheel_r", radius=R, track=W), "left"),
        (lambda: cm.DifferentialDrive(left="wheel_l", right=3, radius=R, track=W), "right"),
        (
            lambda: cm.DifferentialDrive(left="root_yaw", right="wheel_r", radius=R, track=W),
            "left: 'root_yaw' is one of the base's joints",
        ),
        (
            lambda: cm.DifferentialDrive(left="wheel_l", right="wheel_l", radius=R, track=W),
            "right: 'wheel_l' is already the wheel left",
        ),
        (
            lambda: cm.DifferentialDrive(left="a", right="b", radius=R, track=W, base=("x", "y")),
            "base must be a sequence of 3",
        ),
        (
            lambda: cm.DifferentialDrive(left="a", right="b", radius=R, track=W, base=("x", "x", "yaw")),
            "base must name three different",
        ),
        (
            lambda: cm.Omnidirectional(wheels=("a", "b", "c"), radius=R, half_length=0.3, half_width=0.2),
            "wheels must be a sequence of 4",
        ),
        (
            lambda: cm.Omnidirectional(
                wheels=("a", "b", "c", "d"), radius=R, half_length=0.0, half_width=0.2
            ),
            "half_length",
        ),
        (
            lambda: cm.Omnidirectional(
                wheels=("a", "b", "c", "d"), radius=R, half_length=0.3, half_width=-1.0
            ),
            "half_width",
        ),
        (
            lambda: cm.Omnidirectional(
                wheels=("a", "b", "c", "c"), radius=R, half_length=0.3, half_width=0.2
            ),
            r"wheels\[3\]",
        ),
    ],
)
def test_base_refusals(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_robot_refusals(mobile):
    robot = mobile.robot

    def drive(**changes):
        return cm.DifferentialDrive(
            **{"left": "wheel_l", "right": "wheel_r", "radius": R, "track": W, **changes}
        )

    with pytest.raises(ValueError, match=r"left: the robot has no joint 'nope'; its joints are \['root_x'"):
        WheeledRobot(robot, drive(left="nope"))
    with pytest.raises(ValueError, match="right: the joint 'arm_2' does not hang on the chassis"):
        WheeledRobot(robot, drive(right="arm_2"))
    with pytest.raises(ValueError, match=r"right: the joint 'arm_1' turns about \[0.0, 0.0, 1.0\]"):
        WheeledRobot(robot, drive(right="arm_1"))
    with pytest.raises(ValueError, match="left: the joint 'wheel_r' sits to the right of 'wheel_l'"):
        WheeledRobot(robot, drive(left="wheel_r", right="wheel_l"))
    with pytest.raises(ValueError, match="base: the y joint 'root_yaw' is revolute"):
        WheeledRobot(robot, drive(base=("root_x", "root_yaw", "root_y")))
    with pytest.raises(ValueError, match="base: the robot has no joint 'root_z'"):
        WheeledRobot(robot, drive(base=("root_x", "root_y", "root_z")))
    with pytest.raises(ValueError, match="robot must be a Robot"):
        WheeledRobot(to_urdf(robot), drive())
    with pytest.raises(ValueError, match="base must be a DifferentialDrive or Omnidirectional"):
        WheeledRobot(robot, ("wheel_l", "wheel_r"))
    # a prismatic "wheel" on the chassis
    joints, bodies = list(robot.joints), list(robot.bodies)
    joints[4] = Joint("wheel_r", "prismatic", 2, transform(p=[0.0, -W / 2, R]), [0, 1, 0])
    bodies[4] = Body("wheel_r_link", 1.0)
    with pytest.raises(ValueError, match="right: the joint 'wheel_r' is prismatic; a wheel is a revolute"):
        WheeledRobot(cm.Robot("slider", joints, bodies), drive())
    # base joints that are not a chain from the robot's base
    joints, bodies = planar_root()
    joints[2] = Joint("root_yaw", "revolute", 0, np.eye(4), [0, 0, 1])
    bodies[1] = Body("root_y", 1.0)  # so that root_y, a branch now, moves some mass
    for name, y in (("wheel_l", W / 2), ("wheel_r", -W / 2)):
        j, b = wheel(name, [0.0, y, R])
        joints.append(j)
        bodies.append(b)
    with pytest.raises(ValueError, match="base: the joint 'root_yaw' must hang on 'root_y'"):
        WheeledRobot(cm.Robot("broken", joints, bodies), drive())
    # mecanum wheels out of order
    omni_robot = mecanum_robot(with_arm=False)
    swapped = cm.Omnidirectional(
        wheels=("fl", "rl", "fr", "rr"), radius=R, half_length=A_HALF, half_width=B_HALF
    )
    with pytest.raises(ValueError, match=r"wheels\[1\]: the joint 'rl' is not the front-right wheel"):
        WheeledRobot(omni_robot, swapped)


def test_call_refusals(mobile):
    q = np.zeros(mobile.n_q)
    with pytest.raises(ValueError, match="tau must have shape"):
        mobile.forward_dynamics(q, np.zeros(4), np.zeros(3))
    with pytest.raises(ValueError, match="nu must have shape"):
        mobile.energy(q, np.zeros(7))
    with pytest.raises(ValueError, match="qd must have shape"):
        mobile.constraint_violation(q, np.zeros(4))
    with pytest.raises(ValueError, match="dt must be in"):
        mobile.simulate(q, np.zeros(4), np.zeros(4), 0.1, 0.2)
    with pytest.raises(
        ValueError, match=r"tau must give the 4 torques \(wheel_l, wheel_r, arm_1, arm_2\) as a column"
    ):
        mobile.simulate(q, np.zeros(4), lambda t: [ca.sin(t)], 0.1, 0.01)
    with pytest.raises(ValueError, match="tau must give the 4 torques.*no expression of t"):
        mobile.simulate(q, np.zeros(4), lambda t: "torque", 0.1, 0.01)
    with pytest.raises(ValueError, match="tau must give the 4 torques.*no expression of t"):
        mobile.simulate(q, np.zeros(4), lambda t: [ca.SX.sym("free"), 0, 0, t], 0.1, 0.01)
    with pytest.raises(ValueError, match="tau must have shape"):
        mobile.simulate(q, np.zeros(4), np.zeros(5), 0.1, 0.01)
    with pytest.raises(ValueError, match="rtol must be positive"):
        mobile.simulate(q, np.zeros(4), np.zeros(4), 0.1, 0.01, rtol=0.0)
