"""The dynamics of a ``Robot`` read from a URDF against Pinocchio's of the same file.

UR5, the double pendulum (``tests/data/robots``) and the generated 12-joint tree
(``tests/reference/robots.py``: prismatic and continuous joints, a branch, general axes) at
random states within the joint limits: mass matrix (``crba``), ``C(q, qd) qd``
(``rnea(q, v, 0) - rnea(q, 0, 0)``), gravity (``computeGeneralizedGravity``), inverse
dynamics with a wrench (``rnea + J^T F``), forward dynamics with a wrench (``aba``),
the regressor (``computeJointTorqueRegressor``) and the tool frame.  Gravity is not
along -Z, to check its direction.  Pinocchio's ``q`` of a continuous joint is
``(cos, sin)`` of the angle (``model.nq > model.nv``).  The largest errors are printed
(``pytest -s``).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from casadi_manip.model.robot import Robot
from casadi_manip.model.tree import Body, Joint, Tool, transform
from casadi_manip.model.urdf import parse_urdf, to_urdf, urdf_armature, urdf_coordinate_scale

from ..reference.robots import tree_urdf

pin = pytest.importorskip("pinocchio")

DATA = Path(__file__).parents[1] / "data" / "robots"
N_STATES = 100
RTOL = ATOL = 1e-10
GRAVITY = np.array([0.4, -0.3, -9.7])
LOCAL_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _xml(which: str) -> str:
    if which == "tree":
        return tree_urdf(0)
    return (DATA / {"ur5": "ur5_robot.urdf", "double_pendulum": "double_pendulum.urdf"}[which]).read_text()


class Pair:
    """A Robot and Pinocchio's model of the same URDF, with state conversions."""

    def __init__(self, which: str) -> None:
        self.which = which
        xml = _xml(which)
        self.robot = Robot(**parse_urdf(xml), gravity=GRAVITY)
        self.model = pin.buildModelFromXML(xml)
        self.model.gravity.linear = GRAVITY
        self.data = self.model.createData()
        self.tool = self.model.getFrameId(self.robot.tool.name)
        self.errors: dict[str, float] = {}

    def q(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's configuration: ``(cos, sin)`` for a continuous joint."""
        out = np.zeros(self.model.nq)
        for i in range(1, self.model.njoints):
            k, v, nq = self.model.idx_qs[i], self.model.idx_vs[i], self.model.nqs[i]
            out[k : k + nq] = (math.cos(q[v]), math.sin(q[v])) if nq == 2 else q[v]
        return out

    def states(self, seed: int, n: int = N_STATES):
        """``n`` random ``(q, qd, qdd, tau, F)`` with ``q`` within the joint limits
        (``[-pi, pi]`` or ``[-1, 1]`` m without)."""
        rng = np.random.default_rng(seed)
        joints = self.robot.joints
        default = np.array([math.pi if j.kind == "revolute" else 1.0 for j in joints])
        lo = np.array(
            [j.lower if math.isfinite(j.lower) else -d for j, d in zip(joints, default, strict=False)]
        )
        hi = np.array(
            [j.upper if math.isfinite(j.upper) else d for j, d in zip(joints, default, strict=False)]
        )
        n_dof = len(joints)
        for _ in range(n):
            yield (
                rng.uniform(lo, hi),
                rng.uniform(-2, 2, n_dof),
                rng.uniform(-5, 5, n_dof),
                rng.uniform(-3, 3, n_dof),
                rng.uniform(-4, 4, 6),
            )

    def tool_jacobian(self, q_pin: np.ndarray) -> np.ndarray:
        """``[v; omega]`` in world axes of the tool frame origin."""
        pin.computeJointJacobians(self.model, self.data, q_pin)
        pin.updateFramePlacements(self.model, self.data)
        return pin.getFrameJacobian(self.model, self.data, self.tool, LOCAL_WORLD_ALIGNED)

    def check(self, what: str, ours, theirs) -> None:
        ours, theirs = np.asarray(ours, dtype=float), np.asarray(theirs, dtype=float)
        err = float(np.max(np.abs(ours - theirs) / (1.0 + np.abs(theirs))))
        self.errors[what] = max(self.errors.get(what, 0.0), err)
        np.testing.assert_allclose(ours, theirs, rtol=RTOL, atol=ATOL, err_msg=f"{self.which}: {what}")

    def report(self) -> None:
        """Print the largest errors since the last report, as ``|ours - theirs| / (1 + |theirs|)``."""
        print(self.which, {k: f"{v:.1e}" for k, v in self.errors.items()})
        self.errors.clear()


@pytest.fixture(scope="module", params=["ur5", "double_pendulum", "tree"])
def pair(request):
    return Pair(request.param)


def _symmetric(M: np.ndarray) -> np.ndarray:
    return np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle only


def test_parameters_are_pinocchio_s(pair):
    expected = np.concatenate(
        [pair.model.inertias[i].toDynamicParameters() for i in range(1, pair.model.njoints)]
    )
    np.testing.assert_allclose(pair.robot.inertial_parameters(), expected, rtol=0, atol=1e-12)
    assert list(pair.robot.joint_names) == list(pair.model.names)[1:]


def test_mass_matrix(pair):
    m, d = pair.model, pair.data
    for q, *_ in pair.states(1):
        pair.check("mass matrix (crba)", pair.robot.mass_matrix(q), _symmetric(pin.crba(m, d, pair.q(q))))
    pair.report()


def test_coriolis_and_gravity(pair):
    m, d, zero = pair.model, pair.data, np.zeros(pair.model.nv)
    for q, qd, *_ in pair.states(2):
        qp = pair.q(q)
        gravity = pin.rnea(m, d, qp, zero, zero)
        pair.check("C qd (rnea)", pair.robot.coriolis_vector(q, qd), pin.rnea(m, d, qp, qd, zero) - gravity)
        pair.check(
            "G (computeGeneralizedGravity)",
            pair.robot.gravity_vector(q),
            pin.computeGeneralizedGravity(m, d, qp),
        )
    pair.report()


def test_inverse_and_forward_dynamics(pair):
    """With a wrench ``F`` at the tool frame (world axes): ``tau = rnea + J^T F``, ``qdd = aba(tau - J^T F)``."""
    m, d = pair.model, pair.data
    for q, qd, qdd, tau, F in pair.states(3):
        qp = pair.q(q)
        JtF = pair.tool_jacobian(qp).T @ F
        pair.check(
            "inverse dynamics (rnea)", pair.robot.inverse_dynamics(q, qd, qdd), pin.rnea(m, d, qp, qd, qdd)
        )
        pair.check(
            "inverse dynamics + J^T F",
            pair.robot.inverse_dynamics(q, qd, qdd, F),
            pin.rnea(m, d, qp, qd, qdd) + JtF,
        )
        pair.check(
            "forward dynamics (aba)", pair.robot.forward_dynamics(q, qd, tau), pin.aba(m, d, qp, qd, tau)
        )
        pair.check(
            "forward dynamics - J^T F",
            pair.robot.forward_dynamics(q, qd, tau, F),
            pin.aba(m, d, qp, qd, tau - JtF),
        )
    pair.report()


def test_regressor(pair):
    m, d = pair.model, pair.data
    p = pair.robot.inertial_parameters()
    for q, qd, qdd, *_ in pair.states(4, 30):
        qp = pair.q(q)
        Y = pair.robot.regressor(q, qd, qdd)
        pair.check(
            "regressor (computeJointTorqueRegressor)", Y, pin.computeJointTorqueRegressor(m, d, qp, qd, qdd)
        )
        pair.check("regressor @ p (rnea)", Y @ p, pin.rnea(m, d, qp, qd, qdd))
    pair.report()


def test_tool_transform(pair):
    m, d = pair.model, pair.data
    for q, *_ in pair.states(5, 20):
        pin.framesForwardKinematics(m, d, pair.q(q))
        pair.check("tool transform (oMf)", pair.robot.tool_transform(q), d.oMf[pair.tool].homogeneous)
    pair.report()


def test_export_keeps_the_dynamics(pair):
    """``Robot(**parse_urdf(to_urdf(robot)))`` has the same dynamics (scale 1, no armature here)."""
    again = Robot(**parse_urdf(to_urdf(pair.robot)), gravity=GRAVITY)
    worst = 0.0
    for q, qd, qdd, _, F in pair.states(6, 10):
        for ours, theirs in [
            (again.mass_matrix(q), pair.robot.mass_matrix(q)),
            (again.inverse_dynamics(q, qd, qdd, F), pair.robot.inverse_dynamics(q, qd, qdd, F)),
        ]:
            worst = max(worst, float(np.max(np.abs(ours - theirs))))
            np.testing.assert_allclose(ours, theirs, rtol=1e-12, atol=1e-12)
    print(pair.which, f"round trip: {worst:.1e}")


def test_scaled_joint_with_armature_in_pinocchio():
    """A transmission (``scale``) and a rotor inertia (``armature``) through the URDF:
    ``D = S D_urdf S``, ``tau = s * tau_urdf`` with ``s = urdf_coordinate_scale(robot)`` and
    ``pinocchio.Model.armature = urdf_armature(robot)``."""
    joints = (
        Joint("rail", "prismatic", -1, np.eye(4), (1.0, 0.0, 0.0), scale=0.15, armature=0.02),
        Joint("yaw", "revolute", 0, transform(p=(0.0, 0.0, 0.3)), (0.0, 0.0, 1.0), armature=0.01),
        Joint(
            "pitch", "revolute", 1, transform(p=(0.1, 0.0, 0.2)), (0.0, 1.0, 0.0), scale=-2.0, armature=0.003
        ),
    )
    bodies = (
        Body("chassis", 10.0, (0.0, 0.0, 0.1)),
        Body("turret", 2.0, (0.01, 0.02, 0.1), np.diag([0.02, 0.02, 0.01])),
        Body("arm", 1.0, (0.3, 0.0, 0.0), np.diag([0.001, 0.03, 0.03])),
    )
    robot = Robot("scaled", joints, bodies, Tool("hand", 2, transform(p=(0.6, 0.0, 0.0))), gravity=GRAVITY)
    model = pin.buildModelFromXML(to_urdf(robot))
    model.gravity.linear = GRAVITY
    model.armature = urdf_armature(robot)
    data = model.createData()
    s = urdf_coordinate_scale(robot)
    rng = np.random.default_rng(7)
    for _ in range(20):
        q, qd, qdd = rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3), rng.uniform(-5, 5, 3)
        np.testing.assert_allclose(
            robot.mass_matrix(q),
            np.diag(s) @ _symmetric(pin.crba(model, data, s * q)) @ np.diag(s),
            rtol=RTOL,
            atol=ATOL,
        )
        np.testing.assert_allclose(
            robot.inverse_dynamics(q, qd, qdd),
            s * pin.rnea(model, data, s * q, s * qd, s * qdd),
            rtol=RTOL,
            atol=ATOL,
        )


def test_compiled_forward_dynamics():
    """``robot.compiled().forward_dynamics`` (generated C) against ``aba`` (UR5; compiling takes a while)."""
    pair = Pair("ur5")
    try:
        fast = pair.robot.compiled()
    except Exception as err:  # no C compiler on this machine
        if type(err).__name__ == "CompilerNotFoundError":
            pytest.skip(str(err))
        raise
    m, d = pair.model, pair.data
    for q, qd, _, tau, F in pair.states(8):
        qp = pair.q(q)
        pair.check(
            "compiled forward dynamics (aba)", fast.forward_dynamics(q, qd, tau), pin.aba(m, d, qp, qd, tau)
        )
        pair.check(
            "compiled forward dynamics - J^T F",
            fast.forward_dynamics(q, qd, tau, F),
            pin.aba(m, d, qp, qd, tau - pair.tool_jacobian(qp).T @ F),
        )
    pair.report()
