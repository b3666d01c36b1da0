"""ClosedLoop.rollout: the continuous RK4 rollout (unchanged) and the sampled-data rollout of a
digital controller (``sampling="zoh"``), against hand evaluation and cvodes (issue 10)."""

import casadi as ca
import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.control import make_controller
from casadi_manip.paper import Q0_EQ62, eq60_reference, pulse_eq64
from casadi_manip.simulate.closed_loop import EDGE, ClosedLoop

from ..reference.sampled import max_joint_error, sampled_data_cvodes


@pytest.fixture(scope="module")
def paper():
    return cm.MobileManipulator("consistent")


@pytest.fixture(scope="module")
def loop(paper):
    """Section 4's last scenario: the adaptive law on Eqs. 60-61 under the pulse of Eq. 64."""
    return ClosedLoop(paper, make_controller("adaptive", paper), eq60_reference(), pulse_eq64())


@pytest.fixture(scope="module")
def X0(loop):
    return loop.initial_state(Q0_EQ62, np.zeros(4))


def _states(result) -> np.ndarray:
    """The interleaved plant states ``(n_state, samples)`` of a SimulationResult, after t = 0."""
    n = result.q.shape[1]
    return np.stack([result.q[1:], result.qd[1:]], axis=2).reshape(-1, 2 * n).T


def _hand_sample(loop, paper, X, t, h, scheme):
    """One sample by hand: the controller at t (signals read at t + EDGE), tau held over the
    plant's step (the wrench read inside [t, t + h]), z + h zdot."""
    ns = paper.n_state
    q, qd, z = X[0:ns:2], X[1:ns:2], X[ns:]
    q_ref, qd_ref, qdd_ref = loop.reference(t + EDGE)
    F_ctrl = loop.controller_wrench(t + EDGE)
    tau, zdot, _ = (
        np.array(v).ravel()
        for v in loop.controller.function(
            t + EDGE, q, qd, z, q_ref, qd_ref, qdd_ref, F_ctrl, loop.p_controller
        )
    )

    def f(time, x):
        wrench = loop.wrench(min(max(time, t + EDGE), t + h - EDGE))
        out = np.empty(ns)
        out[0::2], out[1::2] = x[1::2], paper.forward_dynamics(x[0::2], x[1::2], tau, wrench)
        return out

    x = X[:ns]
    k1 = f(t, x)
    if scheme == "midpoint":
        x_next = x + h * f(t + h / 2, x + h / 2 * k1)
    else:
        k2 = f(t + h / 2, x + h / 2 * k1)
        k3 = f(t + h / 2, x + h / 2 * k2)
        k4 = f(t + h, x + h * k3)
        x_next = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.concatenate([x_next, z + h * zdot])


@pytest.mark.parametrize("scheme", ["rk4", "midpoint"])
def test_sampled_step_equals_the_controller_then_the_plant_by_hand(loop, paper, X0, scheme):
    """The first two samples of the zoh rollout, started inside the pulse (the wrench acts) with a
    non-zero controller state, equal the controller evaluated once and the plant stepped by hand."""
    h, t0 = 1e-3, 0.65
    X = X0 + np.r_[np.zeros(8), np.linspace(-0.5, 0.5, 6)]
    hand1 = _hand_sample(loop, paper, X, t0, h, scheme)
    hand2 = _hand_sample(loop, paper, hand1, t0 + h, h, scheme)
    for parameters in ("inputs", "nominal"):
        f = loop.rollout(2, parameters=parameters, sampling="zoh", plant_scheme=scheme)
        args = (X, t0, h) if parameters == "nominal" else (X, t0, h, loop.p_plant, loop.p_controller)
        out = np.array(f(*args))
        np.testing.assert_allclose(out[:, 0], hand1, rtol=0, atol=1e-12)
        np.testing.assert_allclose(out[:, 1], hand2, rtol=0, atol=1e-12)
    # The torque is held: the continuous rollout (the controller in every stage) differs.
    continuous = np.array(loop.rollout(1)(X, t0, h, loop.p_plant, loop.p_controller)).ravel()
    assert np.abs(continuous[:8] - hand1[:8]).max() > 1e-9


@pytest.mark.parametrize("scheme, tolerance", [("rk4", 1e-8), ("rk3", 1e-6), ("midpoint", 1e-4)])
def test_sampled_rollout_agrees_with_cvodes_of_the_sampled_loop(loop, X0, scheme, tolerance):
    """Over 1 s at 1 kHz the zoh rollout's joints stay within ``tolerance`` of the same digital
    controller with the plant integrated by cvodes (rtol 1e-12) between the samples; measured
    5e-10 (rk4), 4e-8 (rk3) and 1.6e-5 rad (midpoint)."""
    ref = sampled_data_cvodes(loop, X0, 1000, 1e-3)
    Z = np.array(loop.rollout(1000, parameters="nominal", sampling="zoh", plant_scheme=scheme)(X0, 0.0, 1e-3))
    assert max_joint_error(Z, ref, 8) <= tolerance
    np.testing.assert_allclose(Z[8:], ref[8:], rtol=0, atol=1e3 * tolerance)  # the wrench estimate [N]


def test_sampled_rollout_approaches_the_continuous_loop_at_first_order(loop, X0):
    """Against cvodes of the continuous closed loop (ClosedLoop.run, rtol 1e-12) the zoh rollout
    differs by the sampling alone: at most 5 mrad at 1 kHz (measured 2.6), and about half as much
    at 2 kHz (first order in h: the ratio measured 2.29, then 2.12 from 2 to 4 kHz; a second-order
    error would give 4); the continuous RK4 rollout is within 1e-6 (measured 1.5e-7)."""
    errors = []
    for h in (1e-3, 5e-4):
        n = round(1.0 / h)
        ref = _states(loop.run(Q0_EQ62, np.zeros(4), dt=h))
        Z = np.array(loop.rollout(n, parameters="nominal", sampling="zoh")(X0, 0.0, h))
        errors.append(max_joint_error(Z, ref, 8))
        if h == 1e-3:
            R = np.array(loop.rollout(n, parameters="nominal")(X0, 0.0, h))
            assert max_joint_error(R, ref, 8) <= 1e-6
    assert errors[0] <= 5e-3
    assert 1.7 <= errors[0] / errors[1] <= 2.7


def test_continuous_rollout_is_rk4_of_the_closed_loop(loop, X0):
    """The default rollout is still closed_loop_step applied step after step (137 steps: blocks of
    100, 10 and 1 in the generated tower), from any t0, with p as inputs or bound."""
    t0, h, n = 0.43, 1e-3, 137
    X, expected = X0.copy(), []
    for k in range(n):
        X = np.array(loop.rk4_step(t0 + k * h, X, h, loop.p_plant, loop.p_controller)).ravel()
        expected.append(X)
    expected = np.array(expected).T
    general = np.array(loop.rollout(n)(X0, t0, h, loop.p_plant, loop.p_controller))
    nominal = np.array(loop.rollout(n, parameters="nominal")(X0, t0, h))
    np.testing.assert_allclose(general, expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(nominal, expected, rtol=0, atol=1e-12)


def test_rollout_does_not_copy_the_parameters_per_step(loop):
    """p_plant and p_controller reach every step as they are: the work array of a 1000-step
    rollout holds fewer doubles than 1000 copies of them (a mapaccum needs ``repmat(p, 1, N)``)."""
    n_p = loop.p_plant.size + loop.p_controller.size
    for sampling in ("continuous", "zoh"):
        assert loop.rollout(1000, sampling=sampling).sz_w() < 1000 * n_p


def test_called_stages_equal_inlined_stages(loop, X0, monkeypatch):
    """A step above INLINE_STEP_MAX operations calls one function per stage instead of inlining
    them: the same numbers."""
    inlined = {s: np.array(loop.rollout(30, "nominal", s)(X0, 0.6, 1e-3)) for s in ("continuous", "zoh")}
    monkeypatch.setattr(ClosedLoop, "INLINE_STEP_MAX", 0)
    for sampling, expected in inlined.items():
        f = loop.rollout(30, "nominal", sampling)
        np.testing.assert_allclose(np.array(f(X0, 0.6, 1e-3)), expected, rtol=0, atol=1e-12)


def test_a_large_step_calls_its_stage_four_times_with_the_inline_numbers(paper, X0, monkeypatch):
    """``ClosedLoop.rk4_step`` above INLINE_STEP_MAX operations is four calls of one stage
    Function (a bundle's C holds the controller and the plant once): the inline step's
    numbers (1e-13), and the stage Function is the rollout's own (one C function)."""
    inline = ClosedLoop(paper, make_controller("adaptive", paper), eq60_reference(), pulse_eq64())
    assert inline.rk4_step.is_a("SXFunction")
    monkeypatch.setattr(ClosedLoop, "INLINE_STEP_MAX", 0)
    calls = ClosedLoop(paper, make_controller("adaptive", paper), eq60_reference(), pulse_eq64())
    assert calls.rk4_step.is_a("MXFunction") and calls.rk4_step.name_in() == inline.rk4_step.name_in()
    rng = np.random.default_rng(2)
    for t in (0.0, 0.31, 0.6 - 1e-3):
        X = X0 + 0.05 * rng.normal(size=X0.size)
        args = (t, X, 1e-3, inline.p_plant, inline.p_controller)
        np.testing.assert_allclose(
            np.array(calls.rk4_step(*args)), np.array(inline.rk4_step(*args)), rtol=0, atol=1e-13
        )
    assert calls._stage_functions("continuous", False) is calls._stage_functions("continuous", False)
    gen = ca.CodeGenerator("step")
    gen.add(calls.rk4_step)
    gen.add(calls.rollout(10))
    assert gen.dump().count("/* closed_loop_stage:") == 1  # the step's and the rollout's, one C function


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"sampling": "foh"}, "sampling"),
        ({"plant_scheme": "euler"}, "plant_scheme"),
        ({"sampling": "zoh", "plant_scheme": 4}, "plant_scheme"),
        ({"plant_scheme": "rk3"}, "plant_scheme"),
        ({"parameters": "bound"}, "parameters"),
    ],
)
def test_rollout_refuses_unknown_options_by_name(loop, kwargs, name):
    with pytest.raises(ValueError, match=name):
        loop.rollout(10, **kwargs)
