"""The robot-generic core: kinematic trees, DH tables, recursive dynamics against
closed forms and the Lagrangian, the inertial parameters as an input, the regressor."""

import casadi as ca
import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.model.lagrangian import equations_of_motion
from casadi_manip.model.rnea import kinetic_potential_energy
from casadi_manip.model.tree import body_from_parameters, body_parameters, transform_parameters
from casadi_manip.paper import RobotDescription

G0 = 9.81


def planar_arm(l1=0.7, l2=0.5, m1=1.3, m2=0.8):
    """Two links in the vertical x-y plane (gravity along -y), point masses at the link tips."""
    rows = [{"a": l1, "alpha": 0.0, "d": 0.0}, {"a": l2, "alpha": 0.0, "d": 0.0}]
    return cm.Robot.from_dh(rows, masses=[m1, m2], gravity=(0.0, -G0, 0.0), name="planar")


def random_rotation(rng):
    Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q @ np.diag(np.sign(np.diag(R)))
    return Q if np.linalg.det(Q) > 0 else -Q


def random_body(rng, name):
    L = rng.normal(size=(3, 3))
    S = 0.05 * L @ L.T  # a second moment of mass: I = tr(S) 1 - S is physical
    return cm.Body(name, rng.uniform(0.3, 2.0), 0.1 * rng.normal(size=3), np.trace(S) * np.eye(3) - S)


def random_tree(rng, n=12):
    """A branched tree with prismatic joints, oblique axes, a transmission and rotor inertia."""
    joints, bodies = [], []
    for i in range(n):
        parent = -1 if i == 0 else (2 if i in (5, 9) else i - 1)
        origin = np.eye(4)
        origin[:3, :3], origin[:3, 3] = random_rotation(rng), 0.3 * rng.normal(size=3)
        kind = "prismatic" if i in (0, 4, 10) else "revolute"
        joints.append(
            cm.Joint(
                f"j{i}",
                kind,
                parent,
                origin,
                rng.normal(size=3),
                scale=0.15 if i == 0 else 1.0,
                armature=0.02 * (i % 3),
            )
        )
        bodies.append(random_body(rng, f"b{i}"))
    return cm.Robot("tree", joints, bodies, tool=cm.Tool("tip", n - 1, np.eye(4)))


@pytest.fixture(scope="module")
def tree():
    return random_tree(np.random.default_rng(7))


def test_two_link_arm_against_closed_form():
    """D, C qd and G of the textbook two-link arm with tip masses."""
    l1, l2, m1, m2 = 0.7, 0.5, 1.3, 0.8
    robot = planar_arm(l1, l2, m1, m2)
    rng = np.random.default_rng(1)
    for _ in range(20):
        q, qd = rng.uniform(-np.pi, np.pi, 2), rng.normal(size=2)
        c2, s2 = np.cos(q[1]), np.sin(q[1])
        d11 = m1 * l1**2 + m2 * (l1**2 + l2**2 + 2 * l1 * l2 * c2)
        d12 = m2 * (l2**2 + l1 * l2 * c2)
        D = np.array([[d11, d12], [d12, m2 * l2**2]])
        h = m2 * l1 * l2 * s2
        Cqd = np.array([-h * (2 * qd[0] * qd[1] + qd[1] ** 2), h * qd[0] ** 2])
        G = G0 * np.array(
            [(m1 + m2) * l1 * np.cos(q[0]) + m2 * l2 * np.cos(q[0] + q[1]), m2 * l2 * np.cos(q[0] + q[1])]
        )
        np.testing.assert_allclose(robot.mass_matrix(q), D, rtol=0, atol=1e-14)
        np.testing.assert_allclose(robot.coriolis_vector(q, qd), Cqd, rtol=0, atol=1e-14)
        np.testing.assert_allclose(robot.gravity_vector(q), G, rtol=0, atol=1e-13)
        tip = robot.tool_position(q)
        np.testing.assert_allclose(
            tip,
            [l1 * np.cos(q[0]) + l2 * np.cos(q[0] + q[1]), l1 * np.sin(q[0]) + l2 * np.sin(q[0] + q[1]), 0.0],
            atol=1e-15,
        )


def test_recursive_algorithms_equal_lagrangian_on_a_branched_tree(tree):
    """RNEA (bias, gravity) and CRBA (mass matrix) against the Lagrangian of the same tree's
    energies by automatic differentiation, at random states, to 1e-12 relative."""
    e = tree.eom
    T, U = kinetic_potential_energy(tree.joints, e.q, e.qd, e.p, tree.gravity, tree.base)
    lag = equations_of_motion(e.q, e.qd, T, U, e.J, e.p)
    rec = ca.Function("rec", [e.q, e.qd, e.p], [e.D, e.Cqd, e.G])
    ref = ca.Function("lag", [e.q, e.qd, e.p], [lag.D, lag.Cqd, lag.G])
    rng = np.random.default_rng(2)
    for _ in range(50):
        q, qd = rng.uniform(-2, 2, tree.n_dof), rng.normal(size=tree.n_dof)
        p = tree.inertial_parameters() * rng.uniform(0.5, 1.5)  # any p: the identity holds for all of them
        for a, b in zip(rec(q, qd, p), ref(q, qd, p), strict=False):
            a, b = np.array(a), np.array(b)
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * max(1.0, np.abs(b).max()))


def test_forward_inverse_regressor_and_skew_symmetry(tree):
    rng = np.random.default_rng(3)
    n = tree.n_dof
    armature = np.array([j.armature for j in tree.joints])
    e = tree.eom
    Ddot = ca.reshape(ca.jtimes(ca.vec(e.D), e.q, e.qd), n, n)
    N = ca.Function("N", [e.q, e.qd, e.p], [Ddot - 2 * e.christoffel()])
    p0 = tree.inertial_parameters()
    for _ in range(20):
        q, qd, qdd = rng.uniform(-2, 2, n), rng.normal(size=n), rng.normal(size=n)
        F = rng.normal(size=6)
        tau = tree.inverse_dynamics(q, qd, qdd, F)
        np.testing.assert_allclose(tree.forward_dynamics(q, qd, tau, F), qdd, rtol=0, atol=1e-10)
        # Y p is the rigid-body torque: the rotor inertia and the wrench are not in p.
        Y = tree.regressor(q, qd, qdd)
        assert Y.shape == (n, 10 * n)
        rigid = tau - armature * qdd - tree.wrench_jacobian(q).T @ F
        np.testing.assert_allclose(Y @ p0, rigid, rtol=0, atol=1e-11 * np.abs(rigid).max())
        M = np.array(N(q, qd, p0))
        assert np.abs(M).max() > 1e-3
        np.testing.assert_allclose(M, -M.T, rtol=0, atol=1e-11 * np.abs(M).max())


def test_parameters_are_an_input_not_constants(tree):
    """The dynamics are linear in p: doubling p doubles D (less the rotor inertia) and G;
    the numpy methods bind the nominal p only when none is given."""
    q = np.linspace(-1, 1, tree.n_dof)
    p0 = tree.inertial_parameters()
    armature = np.diag([j.armature for j in tree.joints])
    D1, D2 = tree.mass_matrix(q), tree.mass_matrix(q, p=2 * p0)
    np.testing.assert_allclose(D2 - armature, 2 * (D1 - armature), rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(
        tree.gravity_vector(q, p=2 * p0), 2 * tree.gravity_vector(q), rtol=1e-13, atol=1e-13
    )
    assert tree.functions["forward_dynamics"].name_in() == ["q", "qd", "tau", "F", "p"]
    heavier = tree.with_parameters(2 * p0)
    np.testing.assert_allclose(heavier.mass_matrix(q), D2, rtol=1e-14, atol=1e-14)
    with pytest.raises(ValueError, match="p must have shape"):
        tree.mass_matrix(q, p=p0[:-1])


def test_body_parameters_round_trip_and_transform():
    rng = np.random.default_rng(4)
    body = random_body(rng, "b")
    pi = body.parameters()
    back = body_from_parameters("b", pi)
    np.testing.assert_allclose(back.com, body.com, atol=1e-15)
    np.testing.assert_allclose(back.inertia, body.inertia, atol=1e-15)
    # Moving a body by a transform and back is the identity; the mass and |first moment| stay.
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = random_rotation(rng), rng.normal(size=3)
    moved = transform_parameters(transform_parameters(pi, T), np.linalg.inv(T))
    np.testing.assert_allclose(moved, pi, atol=1e-13)
    # A point mass m at c: I_o = m (|c|^2 1 - c c^T).
    c = np.array([0.1, -0.2, 0.3])
    point = body_parameters(2.0, c, np.zeros((3, 3)))
    expected = 2.0 * (c @ c * np.eye(3) - np.outer(c, c))
    np.testing.assert_allclose(
        point,
        [
            2.0,
            *(2 * c),
            expected[0, 0],
            expected[0, 1],
            expected[1, 1],
            expected[0, 2],
            expected[1, 2],
            expected[2, 2],
        ],
        atol=1e-15,
    )


def test_standard_and_modified_dh_describe_the_same_arm():
    """A 3-joint arm (one prismatic joint) in both conventions: the same tool pose and the
    same dynamics when the masses sit at the same points."""
    std = [
        {"a": 0.3, "alpha": np.pi / 2, "d": 0.2},
        {"a": 0.0, "alpha": -np.pi / 2, "d": 0.1, "kind": "prismatic"},
        {"a": 0.25, "alpha": 0.0, "d": 0.0, "theta": 0.3},
    ]
    # Modified DH: row i holds (a_{i-1}, alpha_{i-1}, d_i, theta_i); the tool is a_3 further.
    mod = [
        {"a": 0.0, "alpha": 0.0, "d": 0.2},
        {"a": 0.3, "alpha": np.pi / 2, "d": 0.1, "kind": "prismatic"},
        {"a": 0.0, "alpha": -np.pi / 2, "d": 0.0, "theta": 0.3},
    ]
    m = [1.0, 0.7, 0.4]
    standard = cm.Robot.from_dh(std, masses=m)  # point masses at the origins of DH frames 1-3
    # The same points in the modified frames: (a1, 0, 0) in frame 1, the origin of frame 2
    # (a2 = 0, d3 = 0), and the tool point (a3, 0, 0) in frame 3.
    bodies = [
        cm.Body("link1", m[0], [0.3, 0.0, 0.0]),
        cm.Body("link2", m[1]),
        cm.Body("link3", m[2], [0.25, 0, 0]),
    ]
    modified = cm.Robot.from_dh(mod, "modified", bodies=bodies)
    rng = np.random.default_rng(5)
    for _ in range(10):
        q = rng.uniform(-1, 1, 3)
        T_std = standard.tool_transform(q)
        T_mod = modified.tool_transform(q) @ cm.model.dh.trans(x=0.25)
        np.testing.assert_allclose(T_std, T_mod, atol=1e-14)
        np.testing.assert_allclose(standard.mass_matrix(q), modified.mass_matrix(q), atol=1e-13)
        np.testing.assert_allclose(standard.gravity_vector(q), modified.gravity_vector(q), atol=1e-12)


def test_paper_robot_is_one_robot():
    """MobileManipulator("consistent") runs on the Robot of its description, and Table 2
    maps onto p: the rail body carries wheels and chassis, the wheels' spin is armature."""
    P = cm.Parameters(m2=3.0, a2=1.0)
    mm = cm.MobileManipulator("consistent", P)
    robot = mm.robot
    assert robot.joint_names == ("rail", "joint1", "joint2", "joint3")
    p = mm.inertial_parameters()
    assert p.shape == (40,) and mm.parameter_names[0] == "m_chassis"
    assert p[0] == pytest.approx(4 * P.m_w + P.m_b) and p[10] == P.m1 and p[20] == 3.0 and p[30] == P.m3
    assert robot.joints[0].armature == pytest.approx(4 * P.I_wy) and robot.joints[0].scale == P.r
    rng = np.random.default_rng(6)
    for _ in range(10):
        q, qd = rng.normal(size=4), rng.normal(size=4)
        np.testing.assert_allclose(mm.mass_matrix(q), robot.mass_matrix(q), atol=1e-15)
        np.testing.assert_allclose(mm.coriolis_vector(q, qd), robot.coriolis_vector(q, qd), atol=1e-14)
    # The custom m2 and a2 are not ignored.
    default = cm.MobileManipulator("consistent")
    assert not np.allclose(mm.mass_matrix(np.full(4, 0.3)), default.mass_matrix(np.full(4, 0.3)))


@pytest.mark.parametrize(
    "build,match",
    [
        (
            lambda: cm.Robot.from_dh(
                [{"a": 1.0, "alpha": 0.0, "d": 0.0}, {"a": 1.0, "alpha": 0.0, "d": 0.0}], masses=[1.0, 0.0]
            ),
            "joint2",
        ),
        (
            lambda: cm.MobileManipulator(
                "consistent", params=cm.Parameters(m2=3), description=cm.paper_robot()
            ),
            "params or description",
        ),
        (
            lambda: RobotDescription(
                "x",
                cm.paper_robot().rail,
                cm.paper_robot().rows,
                cm.paper_robot().bodies + tuple(cm.Body(f"wrist{i}", 0.0) for i in range(3)),
            ).to_robot(),
            "joint4",
        ),
        (lambda: cm.Joint("j", "planar", -1, np.eye(4), [0, 0, 1]), "unknown kind"),
        (lambda: cm.Joint("j", "revolute", -1, np.eye(4), [0, 0, 0]), "axis must not be zero"),
        (lambda: cm.Joint("j", "revolute", -1, 2 * np.eye(4), [0, 0, 1]), "rotation"),
        (lambda: cm.Body("b", -1.0), "non-negative"),
        (
            lambda: cm.Robot(
                "r",
                [
                    cm.Joint("a", "revolute", 1, np.eye(4), [0, 0, 1]),
                    cm.Joint("b", "revolute", -1, np.eye(4), [0, 0, 1]),
                ],
                [cm.Body("x", 1.0), cm.Body("y", 1.0)],
            ),
            "must come before",
        ),
        (
            lambda: cm.Robot.from_dh([{"a": 1.0, "alpha": 0.0, "d": 0.0}], convention="craig"),
            "unknown DH convention",
        ),
    ],
)
def test_bad_robots_raise_naming_the_problem(build, match):
    with pytest.raises(ValueError, match=match):
        build()


def test_a_body_keeps_an_inertia_that_is_not_positive_semidefinite_with_a_warning():
    """As Pinocchio does: the dynamics are defined; the warning names the body."""
    from casadi_manip.model.tree import InertiaWarning

    with pytest.warns(InertiaWarning, match="body 'b': the inertia tensor is not positive semidefinite"):
        body = cm.Body("b", 1.0, inertia=-np.eye(3))
    assert not body.is_physical()
    np.testing.assert_array_equal(body.inertia, -np.eye(3))


def test_every_controller_works_for_a_three_joint_robot():
    """The laws, their default gains and the closed loop for a robot that is not the paper's:
    feedback linearization makes the tracking error decay as exp(-Lambda t)."""
    from casadi_manip.control import CONTROLLERS, make_controller
    from casadi_manip.simulate import simulate
    from casadi_manip.simulate.signals import reference

    rows = [
        {"a": 0.0, "alpha": np.pi / 2, "d": 0.3},
        {"a": 0.4, "alpha": 0.0, "d": 0.0},
        {"a": 0.3, "alpha": 0.0, "d": 0.0},
    ]
    robot = cm.Robot.from_dh(rows, masses=[1.0, 1.5, 0.8])
    ref = reference(
        "arm_ref", lambda t: ca.vertcat(0.3 * ca.sin(2 * t), 0.5 + 0.2 * ca.cos(3 * t), -0.4 + 0 * t)
    )
    for name in CONTROLLERS:
        ctrl = make_controller(name, robot)
        assert ctrl.function.size1_in(1) == 3 and ctrl.p0.size == robot.n_params
    fl = make_controller("feedback_linearization", robot)
    res = simulate(robot, fl, ref, q0=ref(0.0)[0] + 0.05, t_final=0.5, dt=0.01)
    e = np.linalg.norm(res.joint_error, axis=1)
    lam = 20.0  # GENERIC_GAINS: e'' + 2 lam e' + lam^2 e = 0 from e(0) = 0.05, e'(0) = 0
    expected = np.sqrt(3) * 0.05 * (1 + lam * res.t) * np.exp(-lam * res.t)
    np.testing.assert_allclose(e, expected, rtol=1e-6, atol=1e-9)
    names, table = res.columns()
    assert len(names) == table.shape[1] == 1 + 7 * 3 + 18  # gh-9: 47 names for 40 columns before
    assert "q_joint2" in names and "tau_joint3" in names
    from casadi_manip.report import compute_metrics

    metrics = compute_metrics(res)
    assert len(metrics["joint_rms_per_joint"]) == 3
    assert metrics["joint_rms"] == pytest.approx(np.sqrt(np.trapezoid(e**2, res.t) / res.t[-1]), rel=1e-12)


def test_articulated_body_algorithm_equals_mass_matrix_solve():
    """ABA (used from ABA_FROM joints on) and the CRBA + LDL^T solve (used below) are the
    same forward dynamics, on the paper's 4-joint robot and on a 12-joint tree."""
    from casadi_manip.model.lagrangian import spd_solve
    from casadi_manip.model.rnea import aba
    from casadi_manip.model.robot import ABA_FROM

    rng = np.random.default_rng(8)
    for robot in (cm.MobileManipulator("consistent").robot, random_tree(np.random.default_rng(9))):
        e = robot.eom
        f = ca.Function(
            "both",
            [e.q, e.qd, e.tau, e.p],
            [
                aba(robot.joints, e.q, e.qd, e.tau, e.p, robot.gravity, robot.base),
                spd_solve(e.D, e.tau - e.Cqd - e.G),
            ],
        )
        for _ in range(20):
            q, qd, tau = (
                robot.random_configuration(rng),
                rng.normal(size=robot.n_dof),
                rng.normal(size=robot.n_dof),
            )
            a, b = (np.array(x).ravel() for x in f(q, qd, tau, robot.inertial_parameters()))
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * max(1.0, np.abs(b).max()))
    assert random_tree(np.random.default_rng(9)).n_dof >= ABA_FROM > 4


def _tool_singular_values(robot, q):
    return np.linalg.svd(np.array(robot.functions["wrench_jacobian"](q)), compute_uv=False)


def test_home_is_not_a_singular_configuration():
    """issue 19: the middle of the iiwa's symmetric limits (all zeros) is its straight-up pose,
    where its tool Jacobian has rank 3; q_home is then the first candidate of the rule (every
    joint offset by 5 % of its range, alternating signs), where the Jacobian has full rank.
    Robots whose middle is regular keep it: the panda, the double pendulum without limits, the
    paper's robot (Eq. 62)."""
    limits = np.radians([170, 120, 170, 120, 170, 120, 175])
    rows = [
        {"a": 0.0, "alpha": alpha, "d": d, "lower": -lim, "upper": lim}
        for d, alpha, lim in zip(
            (0.36, 0.0, 0.42, 0.0, 0.4, 0.0, 0.126),
            (-1, 1, 1, -1, -1, 1, 0) * np.array(np.pi / 2),
            limits,
            strict=True,
        )
    ]
    masses = (4.0, 4.0, 3.0, 2.7, 1.7, 1.8, 0.3)
    bodies = [
        cm.Body(f"link{i}", m, np.zeros(3), np.diag([0.02, 0.02, 0.01]) * m) for i, m in enumerate(masses)
    ]
    iiwa = cm.Robot.from_dh(rows, bodies=bodies, name="iiwa_like")
    middle = _tool_singular_values(iiwa, np.zeros(7))
    assert np.sum(middle > 1e-9 * middle[0]) == 3  # straight up: joints 1, 3, 5, 7 on one axis
    home = iiwa.q_home
    np.testing.assert_allclose(home, 0.05 * 2 * limits * (-1.0) ** np.arange(7), rtol=1e-12)
    sv = _tool_singular_values(iiwa, home)
    assert sv.size == 6 and sv[-1] >= 0.01 * sv[0]
    assert np.all((iiwa.lower <= home) & (home <= iiwa.upper))
    np.testing.assert_array_equal(iiwa.q_home, home)  # deterministic
    from pathlib import Path

    data = Path(__file__).parents[1] / "data" / "robots"
    panda = cm.Robot.from_urdf(data / "panda.urdf")
    np.testing.assert_array_equal(
        panda.q_home, np.clip(0.5 * panda.lower + 0.5 * panda.upper, panda.lower, panda.upper)
    )
    np.testing.assert_array_equal(cm.Robot.from_urdf(data / "double_pendulum.urdf").q_home, np.zeros(2))
    from casadi_manip.paper import Q0_EQ62

    np.testing.assert_array_equal(cm.MobileManipulator().q_home, Q0_EQ62)
    # The UR5's middle (all zeros: the arm stretched out) is singular too; its home is regular.
    ur5 = cm.Robot.from_urdf(data / "ur5_robot.urdf")
    assert _tool_singular_values(ur5, np.zeros(6))[-1] < 1e-9
    sv = _tool_singular_values(ur5, ur5.q_home)
    assert sv[-1] >= 0.01 * sv[0]
