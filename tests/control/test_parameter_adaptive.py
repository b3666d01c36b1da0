"""Adaptive control on the inertial parameters (issue 11): the regressor, the proofs of
docs/controllers.md checked along simulated runs, the projection, tracking under a
payload change, generated C, and bad input.

The proofs predict V' exactly: each test integrates the closed loop (plant with a wrong
payload, controller state included) with cvodes and evaluates, at every output instant,
V' from the state (``s^T D s' + 1/2 s^T D' s + p~^T Gam_p p_hat' (+ F~^T Gam F_hat')``,
with the plant's accelerations) against the proven expression, then integrates the
proven V' and compares it with V(t) - V(0).
"""

import os
import shutil
import subprocess
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.control import CONTROLLERS, PARAMETER_LAWS, make_controller
from casadi_manip.control.parameter_adaptive import (
    ParameterSet,
    composite_z0,
    momentum_regressors,
    parameter_scales,
    slotine_li_regressor,
)
from casadi_manip.simulate import ClosedLoop
from casadi_manip.simulate.signals import constant_wrench, reference
from casadi_manip.studies.payload import PayloadStudy, excitation_reference

DATA = Path(__file__).parents[1] / "data" / "robots"
F_CONST = np.array([1.5, -1.0, 2.0, 0.2, 0.3, -0.1])
has_cc = pytest.mark.skipif(shutil.which(os.environ.get("CC", "cc")) is None, reason="no C compiler")


@pytest.fixture(scope="module")
def paper():
    return cm.MobileManipulator("consistent")


@pytest.fixture(scope="module")
def arm3():
    rows = [
        {"a": 0.0, "alpha": np.pi / 2, "d": 0.3},
        {"a": 0.4, "alpha": 0.0, "d": 0.0},
        {"a": 0.3, "alpha": 0.0, "d": 0.0},
    ]
    return cm.Robot.from_dh(rows, masses=[1.0, 1.5, 0.8], name="arm3")


@pytest.fixture(scope="module")
def pendulum():
    return cm.Robot.from_urdf(DATA / "double_pendulum.urdf")


def heavier_payload(robot, delta=0.5):
    """The plant's p: the last body's 10 parameters scaled by 1 + delta."""
    p = robot.inertial_parameters()
    p[-10:] *= 1 + delta
    return p


def moving_reference(robot):
    return excitation_reference(robot, 0.3)


def trajectory(loop, X0, t, pp, tol=1e-11):
    """The closed-loop state at the instants ``t`` (cvodes on ``loop.ode``), shape (N, n_x)."""
    ts, X = ca.SX.sym("t"), ca.SX.sym("X", loop.n_x)
    dae = {"t": ts, "x": X, "ode": loop.ode(ts, X, pp, loop.p_controller)}
    F = ca.integrator(
        "traj", "cvodes", dae, 0.0, list(t[1:]), {"abstol": tol, "reltol": tol, "max_num_steps": 100000}
    )
    return np.vstack([X0, np.array(F(x0=X0)["xf"]).T])


class Run:
    """Every quantity of the proofs along one run, at the output instants."""

    def __init__(self, robot, ctrl, pp, wrench=None, t_final=1.0, n=2001, z0=None, ref=None):
        wrench = np.zeros(6) if wrench is None else wrench
        self.robot, self.ctrl, self.pp, self.wrench = robot, ctrl, pp, wrench
        ref = moving_reference(robot) if ref is None else ref
        loop = ClosedLoop(robot, ctrl, ref, constant_wrench(wrench))
        q0, qd0, _ = ref(0.0)
        self.t = np.linspace(0.0, t_final, n)
        X = trajectory(loop, loop.initial_state(q0, qd0, z0), self.t, pp)
        nd, ns = robot.n_dof, robot.n_state
        self.q, self.qd, self.z = X[:, 0:ns:2], X[:, 1:ns:2], X[:, ns:]
        outs = loop.outputs.map(n)(self.t[None, :], X.T, pp, loop.p_controller)
        self.qdd, q_ref, qd_ref, qdd_ref = (np.array(outs[i]).T for i in (1, 3, 4, 5))
        self.refs = q_ref, qd_ref, qdd_ref
        Lam = ctrl.gains["Lambda"]
        e, ed = self.q - q_ref, self.qd - qd_ref
        self.s = ed + e @ Lam.T
        self.sd = (self.qdd - qdd_ref) + ed @ Lam.T
        q, qd, p = ca.SX.sym("q", nd), ca.SX.sym("qd", nd), ca.SX.sym("p", robot.n_params)
        D = robot.functions["mass_matrix"](q, p)
        Dd = ca.reshape(ca.jtimes(ca.vec(D), q, qd), nd, nd)
        DDd = ca.Function("DDd", [q, qd, p], [D, Dd]).map(n)(self.q.T, self.qd.T, pp)
        self.D, self.Dd = (np.array(M).reshape(nd, n, nd).transpose(1, 0, 2) for M in DDd)
        self.zdot = self.controller_rates(ctrl)
        self.n_p = robot.n_params
        self.pt = self.z[:, : self.n_p] - pp  # p~

    def controller_rates(self, ctrl):
        f = ctrl.function.map(self.t.size)
        out = f(
            self.t[None, :],
            self.q.T,
            self.qd.T,
            self.z.T,
            *(r.T for r in self.refs),
            np.zeros((6, 1)),
            self.ctrl.p0,
        )
        return np.array(out[1]).T

    def quad(self, a, M, b=None):
        b = a if b is None else b
        return np.einsum("ni,ij,nj->n", a, M, b) if M.ndim == 2 else np.einsum("ni,nij,nj->n", a, M, b)

    def V(self, F_tilde=None):
        V = 0.5 * self.quad(self.s, self.D) + 0.5 * self.quad(self.pt, self.ctrl.gains["Gamma_p"])
        if F_tilde is not None:
            V = V + 0.5 * self.quad(F_tilde, self.ctrl.gains["Gamma"])
        return V

    def Vdot(self, F_tilde=None):
        """V' from the state: s^T D s' + 1/2 s^T D' s + p~^T Gam_p p_hat' (+ F~^T Gam F_hat')."""
        n_p = self.n_p
        Vd = (
            np.einsum("ni,nij,nj->n", self.s, self.D, self.sd)
            + 0.5 * self.quad(self.s, self.Dd)
            + self.quad(self.pt, self.ctrl.gains["Gamma_p"], self.zdot[:, :n_p])
        )
        if F_tilde is not None:
            Vd = Vd + self.quad(F_tilde, self.ctrl.gains["Gamma"], self.zdot[:, n_p : n_p + 6])
        return Vd


def integral_gap(V, Vdot, t):
    """max |V(t) - V(0) - int_0^t Vdot| / V(0) at every other instant, by Simpson's rule on
    the uniform grid (the estimate moves on a 5 ms time scale: 1/omega_p)."""
    h = t[1] - t[0]
    pieces = h / 3 * (Vdot[0:-2:2] + 4 * Vdot[1:-1:2] + Vdot[2::2])
    integral = np.concatenate([[0.0], np.cumsum(pieces)])
    return np.abs(V[0::2][: integral.size] - V[0] - integral).max() / V[0]


def assert_proven(V, Vdot, proven, t, floor=1e-3):
    assert np.abs(proven).max() > floor * V[0]  # the run is not trivial
    assert np.abs(Vdot - proven).max() <= 1e-8 * np.abs(proven).max()
    assert np.diff(V).max() <= 1e-9 * V[0]  # V never increases
    assert integral_gap(V, proven, t) <= 1e-4


# ------------------------------------------------------------------ the regressor
@pytest.mark.parametrize("name", ["paper", "arm3"])
def test_regressor_is_the_model_for_every_p(name, paper, arm3, rng):
    """Y p + A qdd_r = D(q, p) qdd_r + C(q, qd, p) qd_r + G(q, p) at random points and random
    (not nominal) p; A qdd_r is the armature torque, independent of p.  Also the
    momentum form used by the composite law."""
    robot = paper if name == "paper" else arm3
    n, n_p = robot.n_dof, robot.n_params
    q, qd, a, b, p = (ca.SX.sym(k, m) for k, m in (("q", n), ("qd", n), ("a", n), ("b", n), ("p", n_p)))
    Y, tau_a = slotine_li_regressor(robot, q, qd, a, b)
    Y_M, m_a, Y_h, h_a = momentum_regressors(robot, q, qd)
    fY = ca.Function("fY", [q, qd, a, b, p], [Y @ p + tau_a, tau_a, Y_M @ p + m_a, Y_h @ p + h_a])
    armature = np.array([j.armature for j in (robot.robot if name == "paper" else robot).joints])
    e = robot.eom
    Ddot = ca.Function("Dd", [e.q, e.qd, e.p], [ca.reshape(ca.jtimes(ca.vec(e.D), e.q, e.qd), n, n)])
    for _ in range(20):
        qn, qdn, an, bn = rng.uniform(-2, 2, (4, n))
        pn = robot.inertial_parameters() * rng.uniform(0.5, 1.5, n_p)
        lhs, ta, mom, h = (np.array(v).ravel() for v in fY(qn, qdn, an, bn, pn))
        D, C = robot.mass_matrix(qn, pn), robot.coriolis_matrix(qn, qdn, pn)
        G = robot.gravity_vector(qn, pn)
        rhs = D @ bn + C @ an + G
        np.testing.assert_allclose(lhs, rhs, rtol=1e-10, atol=1e-10 * np.abs(rhs).max())
        np.testing.assert_allclose(ta, armature * bn, atol=1e-12)
        np.testing.assert_allclose(mom, D @ qdn, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(np.array(Ddot(qn, qdn, pn)), C + C.T, atol=1e-10 * np.abs(C).max())
        np.testing.assert_allclose(h, -C.T @ qdn + G, rtol=1e-10, atol=1e-10 * np.abs(G).max())
    if name == "paper":
        assert armature[0] > 0  # the rail's wheels: the known term is exercised


# ------------------------------------------------------------------ the proofs along runs
def test_slotine_li_parameters_lyapunov(paper):
    """V = 1/2 s^T D s + 1/2 p~^T Gam_p p~, V' = -s^T K s under a 50 % payload error."""
    ctrl = make_controller("slotine_li_parameters", paper)
    run = Run(paper, ctrl, heavier_payload(paper))
    free = make_controller("slotine_li_parameters", paper, projection=False)
    assert np.array_equal(run.controller_rates(free), run.zdot)  # the projection is inactive here
    V, Vdot = run.V(), run.Vdot()
    proven = -run.quad(run.s, ctrl.gains["K"])
    assert_proven(V, Vdot, proven, run.t)
    # the payload error is being learnt: V drops, and so does the identifiable error
    assert V[-1] < 0.8 * V[0]


def test_composite_lyapunov(arm3):
    """V' = -s^T K s - eps^T R eps / m^2 with eps = W p~ from the filter states: the
    prediction error of the law (from T) is W p~ along the run."""
    ctrl = make_controller("composite", arm3)
    run = Run(arm3, ctrl, heavier_payload(arm3))
    n, n_p = arm3.n_dof, arm3.n_params
    q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
    YM = ca.Function("YM", [q, qd], [momentum_regressors(arm3, q, qd)[0]])
    lam_f, R, nu = ctrl.gains["lambda_f"], ctrl.gains["R"], ctrl.gains["nu"]
    Gi = np.linalg.inv(ctrl.gains["Gamma_p"])
    proven = np.empty(run.t.size)
    for k in range(run.t.size):
        Phi = run.z[k, n_p : n_p + n * n_p].reshape(n, n_p, order="F")
        W = lam_f * np.array(YM(run.q[k], run.qd[k])) - Phi
        eps = W @ run.pt[k]
        m2 = 1 + np.trace(R @ W @ Gi @ W.T) / nu
        proven[k] = -run.s[k] @ ctrl.gains["K"] @ run.s[k] - eps @ R @ eps / m2
    assert_proven(run.V(), run.Vdot(), proven, run.t)
    prediction = proven + run.quad(run.s, ctrl.gains["K"])
    assert prediction.min() < -0.05 * np.abs(proven).max()  # the prediction term takes part


def test_composite_z0_makes_the_filter_exact_from_a_moving_start(arm3):
    """From a moving start, composite_z0 sets Phi(0), T(0) so that eps = W p~ holds at once."""
    ctrl = make_controller("composite", arm3)
    ref = reference(
        "wave", lambda t: ca.vertcat(0.3 * ca.sin(3 * t), 0.5 + 0.2 * ca.sin(2 * t), 0.4 * ca.sin(t))
    )
    q0, qd0, _ = ref(0.0)
    assert np.abs(qd0).max() > 0.5
    z0 = composite_z0(arm3, ctrl, q0, qd0)
    run = Run(arm3, ctrl, heavier_payload(arm3), z0=z0, ref=ref, t_final=0.5, n=201)
    proven = np.empty(run.t.size)
    n, n_p = arm3.n_dof, arm3.n_params
    q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
    YM = ca.Function("YM", [q, qd], [momentum_regressors(arm3, q, qd)[0]])
    Gi, R = np.linalg.inv(ctrl.gains["Gamma_p"]), ctrl.gains["R"]
    for k in range(run.t.size):
        W = ctrl.gains["lambda_f"] * np.array(YM(run.q[k], run.qd[k])) - run.z[
            k, n_p : n_p + n * n_p
        ].reshape(n, n_p, order="F")
        eps = W @ run.pt[k]
        proven[k] = -run.s[k] @ ctrl.gains["K"] @ run.s[k] - eps @ R @ eps / (
            1 + np.trace(R @ W @ Gi @ W.T) / ctrl.gains["nu"]
        )
    assert np.abs(run.Vdot() - proven).max() <= 1e-8 * np.abs(proven).max()


def test_combined_lyapunov(paper):
    """Payload error and a constant wrench at once: V = 1/2 s^T D s + 1/2 p~^T Gam_p p~ +
    1/2 F~^T Gam F~ and V' = -s^T K s."""
    ctrl = make_controller("combined", paper, F_hat0=np.zeros(6))
    run = Run(paper, ctrl, heavier_payload(paper), wrench=F_CONST)
    Ft = run.z[:, paper.n_params :] - F_CONST
    proven = -run.quad(run.s, ctrl.gains["K"])
    assert_proven(run.V(Ft), run.Vdot(Ft), proven, run.t)


# ------------------------------------------------------------------ the projection
def test_projection_keeps_vdot_below_the_unprojected_one_and_the_set_invariant(paper, rng):
    """For p in Omega_0 and any p_hat and rate u: p~^T Gam (Proj(u) - u) <= 0, and on the
    boundary of Omega_1 (P_j = layer) Proj(u) does not point outwards."""
    S = parameter_scales(paper)
    pset = ParameterSet(S, radius=1.0, layer=0.1)
    n_p = paper.n_params
    ph, pc, u = ca.SX.sym("ph", n_p), ca.SX.sym("pc", n_p), ca.SX.sym("u", n_p)
    Gam = np.diag(rng.uniform(0.5, 2.0, n_p) / S**2)
    proj = ca.Function("proj", [ph, pc, u], [pset.project(ph, pc, u, np.linalg.inv(Gam))])
    P = ca.Function("P", [ph, pc], [ca.vertcat(*(c for c, _ in pset.constraints(ph, pc)))])
    p_c = paper.inertial_parameters()
    checked = {"inside": 0, "layer": 0, "edge": 0}
    for _ in range(400):
        d = rng.normal(size=n_p)
        p_hat = p_c + S * d / np.linalg.norm(d) * rng.uniform(0.5, 1.05)  # inside, in the layer or beyond
        p_hat[::10] = np.where(rng.random(4) < 0.3, S[::10] * rng.uniform(-0.01, 0.1, 4), p_hat[::10])
        while True:  # a true p in Omega_0
            p = p_c + S * rng.normal(size=n_p) * 0.2
            if pset.contains(p, p_c):
                break
        uu = rng.normal(size=n_p) / S * 0.1 * S**2
        out = np.array(proj(p_hat, p_c, uu)).ravel()
        assert (p_hat - p) @ Gam @ (out - uu) <= 1e-12 * np.abs((p_hat - p) @ Gam @ uu) + 1e-300
        Pv = np.array(P(p_hat, p_c)).ravel()
        checked["inside" if Pv.max() <= 0 else "layer"] += 1
        if Pv.max() <= 0:
            np.testing.assert_array_equal(out, uu)
    for _ in range(200):  # on the outer boundary of one bound: no step outwards
        d = rng.normal(size=n_p)
        p_hat = p_c + S * d / np.linalg.norm(d) * np.sqrt(1.1)  # P_ball = layer exactly
        uu = rng.normal(size=n_p) * S
        out = np.array(proj(p_hat, p_c, uu)).ravel()
        grad = 2 * (p_hat - p_c) / S**2
        assert grad @ out <= 1e-9 * np.abs(grad) @ np.abs(uu)
        checked["edge"] += 1
        p_hat = p_c.copy()
        p_hat[30] = 0.0  # the payload's mass on the bound m >= 0 (P_mass = layer)
        out = np.array(proj(p_hat, p_c, uu)).ravel()
        assert out[30] >= -1e-12 * np.abs(uu[30])
    assert min(checked.values()) > 20


def test_projection_active_along_a_run(paper):
    """A small set (radius 0.6, the truth inside it) that the estimate reaches: the projection
    acts, V' = -s^T K s + p~^T Gam_p (p_hat' - u) <= -s^T K s, and p_hat stays in Omega_1."""
    delta = 0.3  # |S^-1 (p - p0)| = 0.56 < 0.6
    pp = heavier_payload(paper, delta)
    ctrl = make_controller("slotine_li_parameters", paper, radius=0.6)
    free = make_controller("slotine_li_parameters", paper, projection=False)
    pset = ParameterSet(ctrl.gains["scales"], 0.6, ctrl.gains["layer"])
    assert pset.contains(pp, paper.inertial_parameters())
    run = Run(paper, ctrl, pp, n=8001)  # V' has kinks where a bound becomes active
    u = run.controller_rates(free)[:, : paper.n_params]
    extra = run.quad(run.pt, ctrl.gains["Gamma_p"], run.zdot[:, : paper.n_params] - u)
    proven = -run.quad(run.s, ctrl.gains["K"]) + extra
    assert extra.min() < -1e-3 * np.abs(proven).max()  # the projection acted
    assert extra.max() <= 0
    assert_proven(run.V(), run.Vdot(), proven, run.t)
    p0 = paper.inertial_parameters()
    assert all(pset.contains(p, p0, layer=pset.layer) for p in run.z)
    assert max(np.linalg.norm((p - p0) / pset.scales) for p in run.z) > 0.6  # it entered the layer


# ------------------------------------------------------------------ tracking a payload change
@pytest.fixture(scope="module")
def study(pendulum):
    st = PayloadStudy(pendulum, t_final=2.0, t_switch=1.0)  # every law of PAYLOAD_CONTROLLERS
    st.compiled()
    return st


@has_cc
def test_parameter_laws_track_a_picked_up_part_better_than_computed_torque(study):
    runs = study.scenario("picked_up")
    late = runs["feedback_linearization"]["t"] >= study.t_switch
    rms = {n: np.sqrt(np.mean(r["tool_mm"][late] ** 2)) for n, r in runs.items()}
    assert rms["feedback_linearization"] > 1.0  # mm: computed torque with the old payload
    for name in PARAMETER_LAWS:
        assert rms[name] < 0.1 * rms["feedback_linearization"], (name, rms)
        assert rms[name] < 0.5 * rms["slotine_li"], (name, rms)  # and better than the wrench law
        r = runs[name]
        # V is non-increasing on either side of the switch; the composite law's filters
        # remember the old payload for a few 1/lambda_f after it (docs/controllers.md)
        keep = ~np.isclose(r["t"][1:], study.t_switch)
        if name == "composite":
            memory = 5 / study.controller(name).gains["lambda_f"]
            keep &= (r["t"][1:] < study.t_switch) | (r["t"][1:] > study.t_switch + memory)
        assert np.diff(r["V"])[keep].max() <= 1e-9 * r["V"].max()
        assert r["torque_error"][-1] < 0.7 * r["torque_error"][late][0]  # the new payload is being learnt
    # the composite law's prediction error pulls the estimate towards the truth faster
    assert runs["composite"]["torque_error"][-1] < 0.7 * runs["slotine_li_parameters"]["torque_error"][-1]


@has_cc
def test_payload_monte_carlo_and_the_command(study, tmp_path, capsys):
    import argparse

    from casadi_manip.cli import payload as command
    from casadi_manip.studies.payload import monte_carlo_summary

    mc = study.monte_carlo(16, seed=3, threads=2, chunk=8)
    summ = monte_carlo_summary(mc)
    assert np.all(np.abs(mc["delta"]) <= 0.5)
    for name in PARAMETER_LAWS:
        assert summ[name]["tool_rms_mm_p95"] < 0.2 * summ["feedback_linearization"]["tool_rms_mm_p95"]
    parser = argparse.ArgumentParser()
    command.add_parser(parser.add_subparsers(dest="command"))
    out = tmp_path / "out"
    args = parser.parse_args(
        [
            "payload",
            "--robot",
            str(DATA / "double_pendulum.urdf"),
            "--runs",
            "6",
            "--t-final",
            "2",
            "--t-switch",
            "1",
            "--out",
            str(out),
        ]
    )
    assert args.func(args) == 0  # the same rollouts as the study's: taken from the cache
    assert "composite" in capsys.readouterr().out
    text = (out / "report.md").read_text()
    assert "| composite |" in text and "## picked_up" in text and "## Monte Carlo" in text
    written = {p.name for p in out.iterdir()}
    assert written >= {
        "report.md",
        "summary.json",
        "payload_heavier.png",
        "payload_picked_up.png",
        "montecarlo_tool_rms.png",
    }
    import json

    summary = json.loads((out / "summary.json").read_text())
    assert summary["subspace"]["confounded"] == 2  # planar: payload weight and in-plane wrench look alike
    assert summary["monte_carlo"]["runs"] == 6
    with pytest.raises(SystemExit):  # gh-12: refused by the option's type, before any work
        parser.parse_args(["payload", "--runs", "0", "--out", str(tmp_path / "bad")])
    assert "--runs must be a positive integer" in capsys.readouterr().err


def test_payload_study_rejects_bad_options(pendulum):
    with pytest.raises(ValueError, match="t_switch"):
        PayloadStudy(pendulum, t_final=2.0, t_switch=1.0005)
    with pytest.raises(ValueError, match="body"):
        PayloadStudy(pendulum, body=5)
    with pytest.raises(ValueError, match="controllers"):
        PayloadStudy(pendulum, controllers=("nope",))
    with pytest.raises(ValueError, match="10 standard"):
        PayloadStudy(cm.MobileManipulator("paper"))
    with pytest.raises(ValueError, match="payload_mass must be positive"):
        PayloadStudy(pendulum, payload_mass=-1.0)
    with pytest.raises(ValueError, match="a point mass on a Robot"):
        PayloadStudy(cm.MobileManipulator("consistent"), payload_mass=1.0)
    with pytest.raises(ValueError, match="gains must map"):
        PayloadStudy(pendulum, gains={"nope": {}})
    # a point payload at the tool: the nominal model carries it, the error scales it alone
    st = PayloadStudy(pendulum, controllers=("slotine_li_parameters",), payload_mass=0.5)
    k = 10 * st.body
    assert st.body == pendulum.tool.joint
    assert st.p0[k] == pytest.approx(pendulum.inertial_parameters()[k] + 0.5)
    assert st.direction[k] == 0.5 and np.count_nonzero(st.direction[:k]) == 0
    np.testing.assert_allclose(st.plant_parameters(0.5)[k], st.p0[k] + 0.25)


# ------------------------------------------------------------------ generated C
def _random_inputs(fn, rng, p0):
    args = []
    for i in range(fn.n_in()):
        name = fn.name_in(i)
        if name == "p":
            args.append(p0 * rng.uniform(0.7, 1.3, p0.size))
        elif name == "z":
            z = rng.uniform(-1.0, 1.0, fn.size1_in(i))
            z[: p0.size] = p0 * rng.uniform(-1.0, 3.0, p0.size)  # inside and outside the projection set
            args.append(z)
        else:
            args.append(rng.uniform(-1.5, 1.5, fn.size_in(i)))
    return args


@has_cc
def test_generated_c_equals_the_interpreted_laws(pendulum, rng):
    from casadi_manip.codegen import compile_functions

    functions = [make_controller(n, pendulum).function for n in PARAMETER_LAWS]
    compiled = compile_functions(functions, "test_parameter_laws")
    p0 = pendulum.inertial_parameters()
    for fn in functions:
        for _ in range(20):
            args = _random_inputs(fn, rng, p0)
            for ref, got in zip(fn.call(args), compiled[fn.name()].call(args), strict=False):
                ref, got = np.array(ref), np.array(got)
                assert np.all(np.isfinite(ref))
                assert np.abs(got - ref).max() <= 1e-12 * max(1.0, np.abs(ref).max()), fn.name()


@has_cc
@pytest.mark.skipif(shutil.which("make") is None, reason="no make")
@pytest.mark.parametrize("law", PARAMETER_LAWS)
def test_bundle_of_each_law_allocates_nothing(pendulum, law, tmp_path):
    from casadi_manip.codegen.bundle import write_bundle

    b = write_bundle(tmp_path / law, pendulum, law)
    assert b.n_x == pendulum.n_state + make_controller(law, pendulum).n_z
    proc = subprocess.run(["make", "-C", str(b.folder), "check"], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "heap allocations in 1000 steps: 0" in proc.stdout


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize("law", PARAMETER_LAWS)
@pytest.mark.parametrize(
    "gains,match",
    [
        ({"Gam_p": -1.0}, "Gamma_p must be positive definite"),
        ({"Gam_p": np.ones((20, 20))}, "Gamma_p must be positive definite"),
        ({"Gam_p": np.eye(5)}, "Gamma_p must be a scalar, 20 diagonal entries or a 20x20 matrix"),
        ({"K": np.eye(3)}, "K must be"),
        ({"Lam": [1.0, -1.0]}, "Lambda must be positive definite"),
        ({"gamma_p": 0.0}, "gamma_p must be positive"),
        ({"gamma_p": 1.0, "omega_p": 10.0}, "give one of"),
        ({"radius": -1.0}, "radius must be positive"),
        ({"projection": False, "radius": 1.0}, "need projection=True"),
    ],
)
def test_bad_gains_raise_a_clear_error(pendulum, law, gains, match):
    with pytest.raises(ValueError, match=match):
        make_controller(law, pendulum, **gains)


def test_more_bad_input(pendulum, paper):
    G = np.eye(20)
    G[0, 1] = G[1, 0] = 0.5  # couples the first mass to a first moment
    with pytest.raises(ValueError, match="must not couple a mass"):
        make_controller("slotine_li_parameters", pendulum, Gam_p=G)
    make_controller("slotine_li_parameters", pendulum, Gam_p=G, projection=False)  # fine without it
    with pytest.raises(ValueError, match="lambda_f must be positive"):
        make_controller("composite", pendulum, lambda_f=0.0)
    with pytest.raises(ValueError, match="R must be"):
        make_controller("composite", pendulum, R=np.eye(3))
    with pytest.raises(ValueError, match="Gamma must be"):
        make_controller("combined", pendulum, Gam=np.eye(4))
    with pytest.raises(ValueError, match="10 standard inertial parameters"):
        make_controller("slotine_li_parameters", cm.MobileManipulator("paper"))
    ctrl = make_controller("composite", pendulum)
    with pytest.raises(ValueError, match="q0"):
        composite_z0(pendulum, ctrl, np.zeros(3), np.zeros(2))
    with pytest.raises(ValueError, match="composite law"):
        composite_z0(pendulum, make_controller("combined", pendulum), np.zeros(2), np.zeros(2))
    assert set(PARAMETER_LAWS) <= set(CONTROLLERS)
    assert make_controller("combined", paper).z0.size == paper.n_params + 6
