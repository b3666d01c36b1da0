"""The default gains derived from the robot (issue 19, control/defaults.py): every law of the
registry is stable at the bundle's 1 kHz RK4 step with a margin of 2 on every robot of the
tests, the rule's numbers hold, and the linearisation the rule checks is the closed loop's."""

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.codegen.bundle import bundle_closed_loop, largest_stable_step
from casadi_manip.control import CONTROLLERS, make_controller
from casadi_manip.control.defaults import (
    ADAPTATION_DAMPING,
    BANDWIDTH,
    CONTROL_PERIOD,
    STEP_MARGIN,
    default_gains,
    linearisation,
    rk4_radius,
    step_limit,
)
from casadi_manip.control.registry import accepted_gains, controller_gains
from casadi_manip.paper import GAMMA_EQ65, LAMBDA_EQ65
from casadi_manip.simulate import ClosedLoop
from casadi_manip.simulate.signals import home_reference

DATA = Path(__file__).parents[1] / "data" / "robots"
URDFS = ("ur5_robot", "panda", "kinova", "baxter", "double_pendulum")


@pytest.fixture(scope="module")
def robots():
    """Every robot of tests/data/robots and the paper's, each built once."""
    out = {name: cm.Robot.from_urdf(DATA / f"{name}.urdf") for name in URDFS}
    out["paper"] = cm.MobileManipulator()
    return out


def _ode_eigenvalues(loop: ClosedLoop, X0: np.ndarray) -> np.ndarray:
    t, X = ca.SX.sym("t"), ca.SX.sym("X", loop.n_x)
    A = ca.Function("A", [t, X], [ca.jacobian(loop.ode(t, X, loop.p_plant, loop.p_controller), X)])
    return np.linalg.eigvals(np.array(A(0.0, X0)))


@pytest.mark.parametrize("law", list(CONTROLLERS))
@pytest.mark.parametrize("name", [*URDFS, "paper"])
def test_every_law_is_stable_at_1khz_with_a_margin_of_2(robots, name, law):
    """The requirement: the bundle's example (home_reference, RK4) linearised at its start, with
    the law's default gains, stays stable up to STEP_MARGIN control periods (2 ms).  Before, on
    the panda, slotine_li and the parameter laws were stable only up to 1.8 ms (D^-1 K up to
    1550 rad/s) and adaptive_dinv up to 1.9 ms; adaptive_dinv up to 0.25 ms on the double pendulum
    and 0.22 ms on the kinova (adaptation at 11000 and 12900 rad/s): unstable at 1 kHz."""
    robot = robots[name]
    _, loop = bundle_closed_loop(robot, law)
    X0 = loop.initial_state(np.asarray(robot.q_home, dtype=float), np.zeros(robot.n_dof))
    limit = largest_stable_step(loop, X0, 1.0)
    if (name, law) == ("paper", "adaptive_dinv"):
        # The paper's robot keeps Eq. 65's Gamma, made for Eq. 57's update, in every law: with
        # adaptive_dinv's D^-1 its adaptation reaches 2949 rad/s at Eq. 62, beyond RK4 at 1 ms;
        # codegen refuses it and names gains that work (tests/codegen).
        assert 0.9e-3 < limit < CONTROL_PERIOD
        return
    assert limit >= STEP_MARGIN * CONTROL_PERIOD


def test_the_rule_gives_the_stated_bandwidth_and_damping(robots):
    """Lambda = omega_n I; K = omega_n D(q_home), so D^-1 K = omega_n I; Gamma puts every wrench
    mode that J sees at most at omega_F = omega_n / (2 zeta_F) = 20 rad/s; K_O = 5 omega_n."""
    robot = robots["panda"]
    q = robot.q_home
    D, J = robot.mass_matrix(q), np.array(robot.functions["wrench_jacobian"](q))
    sl = make_controller("slotine_li", robot)
    np.testing.assert_array_equal(sl.gains["Lambda"], BANDWIDTH * np.eye(robot.n_dof))
    np.testing.assert_allclose(np.linalg.solve(D, sl.gains["K"]), BANDWIDTH * np.eye(robot.n_dof), atol=1e-9)
    omega_f = BANDWIDTH / (2 * ADAPTATION_DAMPING)
    for law, coupling in (("adaptive", J @ np.linalg.solve(D, J.T)), ("adaptive_dinv", None)):
        if coupling is None:
            X = np.linalg.solve(D, J.T)
            coupling = X.T @ X
        Gam = make_controller(law, robot).gains["Gamma"]
        rates = np.linalg.eigvals(np.linalg.solve(Gam, coupling)).real
        assert rates.max() == pytest.approx(omega_f**2, rel=2e-3) and rates.max() <= omega_f**2
    n = robot.n_dof
    np.testing.assert_array_equal(make_controller("momentum_observer", robot).gains["K_O"], 100.0 * np.eye(n))
    # The error dynamics at home: double poles at -omega_n for Eq. 43 and Slotine-Li alike (the
    # wrench adaptation slowed to nothing by a huge Gamma).
    for law in ("feedback_linearization", "slotine_li"):
        A, _ = linearisation(robot, law, {"Gam": 1e9} if law == "slotine_li" else None)
        lam = np.linalg.eigvals(A)
        assert np.sum(np.abs(lam + BANDWIDTH) < 1e-3) == 2 * n, law


def test_the_paper_robot_keeps_eqs_65_66_and_the_former_rules(robots):
    paper = robots["paper"]
    sl = make_controller("slotine_li", paper)
    np.testing.assert_array_equal(np.diag(sl.gains["Lambda"]), LAMBDA_EQ65)
    np.testing.assert_array_equal(np.diag(sl.gains["Gamma"]), GAMMA_EQ65)
    D = paper.mass_matrix(paper.q_home)
    np.testing.assert_array_equal(sl.gains["K"], np.diag(LAMBDA_EQ65 * np.diag(D)))
    own = default_gains(paper, "momentum_observer")
    assert sorted(own) == ["K_O", "Lam"] and own["K_O"] == 100.0
    np.testing.assert_array_equal(own["Lam"], LAMBDA_EQ65)


def test_the_linearisation_is_the_closed_loops(robots):
    """The rule's linear model is the CasADi closed loop linearised at rest at home on a constant
    reference, eigenvalue for eigenvalue: with the former gains it finds the panda's 1550 rad/s
    mode of slotine_li (K = 20 diag(D)) and the 1500 rad/s of adaptive_dinv (Gamma = 0.01)."""
    robot = robots["panda"]
    D = robot.mass_matrix(robot.q_home)
    former = {"Lam": 20.0, "Gam": 0.01, "K": 20.0 * np.diag(np.diag(D)), "K_O": 100.0}
    fastest = {}
    for law in ("feedback_linearization", "adaptive", "adaptive_dinv", "slotine_li", "momentum_observer"):
        gains = {k: v for k, v in former.items() if k in accepted_gains(law)}
        ctrl = make_controller(law, robot, **gains)
        loop = ClosedLoop(robot, ctrl, home_reference(robot, amplitude=0.0))
        ours = np.linalg.eigvals(linearisation(robot, law, gains)[0])
        theirs = _ode_eigenvalues(loop, loop.initial_state(robot.q_home, np.zeros(robot.n_dof)))
        a, b = (list(v[np.abs(v) > 1e-6 * np.abs(v).max()]) for v in (ours, theirs))
        assert len(a) == len(b), law
        tol = 1e-6 * max(np.abs(b))
        for value in a:  # the same eigenvalues, each matched once
            k = int(np.argmin(np.abs(np.array(b) - value)))
            assert abs(b.pop(k) - value) <= tol, (law, value)
        b = theirs
        fastest[law] = np.abs(b).max()
        assert step_limit(ours) == pytest.approx(step_limit(theirs), rel=1e-6)
    assert fastest["slotine_li"] == pytest.approx(1549.5, abs=1.0)
    assert fastest["adaptive_dinv"] == pytest.approx(1499.9, abs=1.0)


def test_the_defaults_follow_the_control_period(robots):
    """At 1 ms the rates are the stated ones (c = 1); at a period where the margin fails they are
    scaled down together until the linearised loop is stable up to twice the period exactly."""
    robot = robots["ur5_robot"]
    assert default_gains(robot, "slotine_li_parameters")["omega_p"] == 200.0
    dt = 0.02
    slow = default_gains(robot, "slotine_li_parameters", dt=dt)
    c = slow["omega_p"] / 200.0
    assert 0.2 < c < 1
    np.testing.assert_allclose(slow["Lam"], c * BANDWIDTH * np.eye(robot.n_dof))
    A, _ = linearisation(robot, "slotine_li_parameters", slow)
    assert step_limit(np.linalg.eigvals(A)) == pytest.approx(STEP_MARGIN * dt, rel=1e-9)
    fast, slow = default_gains(robot, "adaptive"), default_gains(robot, "adaptive", dt=0.2)
    c = slow["Lam"][0, 0] / BANDWIDTH
    assert c < 1
    np.testing.assert_allclose(slow["Gam"], fast["Gam"] / c**2, rtol=1e-12)  # Gamma scales as c^-2


def test_rk4_radius_is_the_boundary_of_the_stability_region():
    theta = np.linspace(np.pi / 2, np.pi, 50)
    r = rk4_radius(theta)
    z = r * np.exp(1j * theta)
    np.testing.assert_allclose(np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24), 1.0, atol=1e-9)
    assert rk4_radius(np.pi) == pytest.approx(2.785293563, abs=1e-8)
    assert rk4_radius(np.pi / 2) == pytest.approx(2 * np.sqrt(2), abs=1e-8)
    assert rk4_radius(0.3) == rk4_radius(np.pi / 2)  # the right half-plane counts as the imaginary axis
    # Neutral modes set no limit; an unstable real mode counts with the imaginary axis' radius.
    assert step_limit([0.0, 1e-12, -10.0]) == pytest.approx(2.785293563 / 10, rel=1e-8)
    assert step_limit([5.0]) == pytest.approx(2 * np.sqrt(2) / 5, rel=1e-8)
    assert step_limit([0.0]) == np.inf


@pytest.mark.parametrize("law", list(CONTROLLERS))
def test_controller_gains_make_the_controller_again(robots, law):
    """What gains.toml holds: make_controller(name, robot, **controller_gains(c)) is c again."""
    robot = robots["double_pendulum"]
    ctrl = make_controller(law, robot)
    again = make_controller(law, robot, **controller_gains(ctrl))
    rng = np.random.default_rng(3)
    args = [rng.uniform(-1, 1, ctrl.function.size_in(i)) for i in range(ctrl.function.n_in())]
    args[3], args[8] = ctrl.z0 + 0.1 * rng.uniform(-1, 1, ctrl.z0.size), ctrl.p0
    for a, b in zip(ctrl.function.call(args), again.function.call(args), strict=True):
        np.testing.assert_array_equal(np.array(a), np.array(b))
    np.testing.assert_array_equal(ctrl.z0, again.z0)
