"""One failure semantics for the solver-backed steps (issue 17): a failed NMPC, RTI or
point-to-point solve raises ``casadi_manip.SolverError`` (status, iteration, inputs) by default,
and hands back a torque only when asked for a fallback (``on_failure="hold"``), with the status;
the parameters ``p`` must be physical, and a problem too large to build is refused before
anything is built.

Measured on 2 cores (paper's robot, consistent model, horizon 2 or 3): IPOPT stops at once with
``Invalid_Number_Detected`` at x = 1e308 (and with dt = 1e300); the RTI's step at x = 1e150
returns NaN (its linearisation overflows).  The refusals take under 10 ms.
"""

from __future__ import annotations

import sys

import casadi as ca
import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip.optimal import (
    NMPC,
    RTI,
    StepStatus,
    point_to_point,
    rk4_interval,
    simulate_nmpc,
    simulate_rti,
)
from casadi_manip.paper import eq59_reference

nmpc_module = sys.modules["casadi_manip.optimal.nmpc"]
rti_module = sys.modules["casadi_manip.optimal.rti"]
integrators_module = sys.modules["casadi_manip.optimal.integrators"]
ptp_module = sys.modules["casadi_manip.optimal.point_to_point"]
budget = sys.modules["casadi_manip._budget"]

Q = np.array([0.0, 0.1, 0.1, 0.1])  # the paper robot's arm held at rest here
TORQUE_TOL = 1e-6  # [N m] a converged NMPC/RTI holds gravity at rest on a resting reference


@pytest.fixture(scope="module")
def robot():
    return cm.MobileManipulator("consistent")


@pytest.fixture(scope="module")
def rest(robot):
    """(x, q_ref, qd_ref) of the arm at rest at Q for a horizon of 3, and its gravity torque."""
    return cm.interleave(Q, np.zeros(4)), np.tile(Q, (4, 1)), np.zeros((4, 4)), robot.gravity_vector(Q)


@pytest.fixture
def nothing_built(monkeypatch):
    """Fail the test if an NLP, an Opti or an interval Function is built."""

    def boom(*args, **kwargs):
        raise AssertionError("a problem was built: the refusal must come before any work")

    monkeypatch.setattr(ca, "nlpsol", boom)
    monkeypatch.setattr(ca, "Opti", boom)
    monkeypatch.setattr(nmpc_module, "rk4_interval", boom)
    monkeypatch.setattr(ptp_module, "rk4_interval", boom)
    monkeypatch.setattr(rti_module, "interval_linearization", boom)


def _huge(size: int, value: float) -> np.ndarray:
    return np.full(size, value)


# --------------------------------------------------------- a failed solve raises by default
@pytest.mark.parametrize("x_value,dt", [(1e308, 0.01), (1e150, 0.01), (0.0, 1e300)])
def test_nmpc_step_after_a_failed_solve_raises_solver_error(robot, rest, x_value, dt):  # gh-17
    x, q_ref, qd_ref, _ = rest
    mpc = NMPC(robot, horizon=3, dt=dt)
    bad = x + x_value
    with pytest.raises(
        cm.SolverError,
        match=r"NMPC.step: nmpc_ipopt did not solve the tracking problem "
        r"\(status 'Invalid_Number_Detected' after 0 iterations\)",
    ) as info:
        mpc.step(bad, q_ref, qd_ref)
    err = info.value
    assert err.solver == "nmpc_ipopt" and err.status == "Invalid_Number_Detected" and err.iteration == 0
    assert set(err.inputs) == {"x", "q_ref_traj", "qd_ref_traj", "F_hat", "p"}
    assert np.array_equal(err.inputs["x"], bad) and np.array_equal(err.inputs["q_ref_traj"], q_ref)
    assert mpc.successes == [False] and mpc.last_status == StepStatus(
        False, "Invalid_Number_Detected", 0, "nmpc_ipopt"
    )
    with pytest.raises(cm.SolverError):  # solve() too: there is no plan to return
        mpc.solve(bad, q_ref, qd_ref)


def test_a_failed_solve_resets_the_warm_start(robot, rest):  # gh-17
    x, q_ref, qd_ref, gravity = rest
    mpc = NMPC(robot, horizon=3)
    mpc.step(x, q_ref, qd_ref)
    with pytest.raises(cm.SolverError):
        mpc.step(_huge(8, 1e308), q_ref, qd_ref)
    assert mpc._w is None  # the next step starts from the reference, not from the failed iterate
    assert np.allclose(mpc.step(x, q_ref, qd_ref), gravity, atol=TORQUE_TOL) and mpc.successes == [
        True,
        False,
        True,
    ]


def test_a_solver_that_raises_inside_casadi_is_a_solver_error(robot, rest):  # gh-17
    # error_on_fail=True makes the nlpsol itself raise: the step still raises SolverError only
    _, q_ref, qd_ref, _ = rest
    mpc = NMPC(robot, horizon=3, solver_options={"error_on_fail": True})
    with pytest.raises(cm.SolverError, match="Invalid_Number_Detected") as info:
        mpc.step(_huge(8, 1e308), q_ref, qd_ref)
    assert type(info.value) is cm.SolverError


def test_sqpmethod_failure_raises_with_its_status(robot, rest):  # gh-17
    _, q_ref, qd_ref, _ = rest
    mpc = NMPC(robot, horizon=3, solver="sqpmethod")
    with pytest.raises(cm.SolverError, match="NMPC.step: nmpc_sqpmethod did not solve") as info:
        mpc.step(_huge(8, 1e308), q_ref, qd_ref)
    assert info.value.solver == "nmpc_sqpmethod" and info.value.status and mpc.successes == [False]


def test_rti_step_at_a_huge_state_raises(robot, rest):  # gh-17
    x, q_ref, qd_ref, gravity = rest
    rti = RTI(robot, horizon=3)
    with pytest.raises(
        cm.SolverError, match=r"RTI.step: the real-time iteration failed \(status 'non_finite'"
    ) as info:
        rti.step(_huge(8, 1e150), q_ref, qd_ref)
    assert info.value.status == "non_finite" and info.value.iteration == 1
    assert np.array_equal(info.value.inputs["x"], _huge(8, 1e150))
    assert np.array_equal(info.value.inputs["q_ref_traj"], q_ref) and rti.successes == [False]
    assert rti.w is None  # the next sample starts from the reference
    assert np.allclose(rti.step(x, q_ref, qd_ref), gravity, atol=TORQUE_TOL)
    rti.reset()  # from the cold start the first SQP step overflows (from the plan, the second)
    with pytest.raises(
        cm.SolverError, match="RTI.iterate: SQP step 1 of 2 returned a non-finite result"
    ) as info:
        rti.iterate(_huge(8, 1e150), q_ref, qd_ref, iterations=2)
    assert info.value.iteration == 1 and rti.w is None


def test_rti_feedback_after_a_failed_preparation_raises(robot, rest):  # gh-17
    x, q_ref, _, _ = rest
    rti = RTI(robot, horizon=3)
    rti.prepare(q_ref, np.full((4, 4), 1e200))  # finite, but the linearisation overflows
    with pytest.raises(cm.SolverError, match="RTI.feedback: the real-time iteration failed") as info:
        rti.feedback(x)
    assert info.value.status == "non_finite" and np.array_equal(info.value.inputs["x"], x)
    assert np.array_equal(info.value.inputs["qd_ref_traj"], np.full((4, 4), 1e200))


def test_a_compiled_qp_that_fails_is_a_solver_error(robot, rest):  # gh-17
    # a generated C function that returns nonzero, called from Python, is a RuntimeError
    x, q_ref, qd_ref, _ = rest

    def failing_qp(*args):
        raise RuntimeError("Error in Function::call for 'nmpc_rti_step' [External]: returned 1")

    rti = RTI(robot, horizon=3)
    rti.functions = {**rti.functions, "step": failing_qp}
    with pytest.raises(cm.SolverError, match="status 'qp_failed': the QP returned an error") as info:
        rti.step(x, q_ref, qd_ref)
    assert info.value.status == "qp_failed" and rti.successes == [False]


# ------------------------------------------------------------ on_failure="hold", explicitly
@pytest.mark.parametrize("kind,status", [("nmpc", "Invalid_Number_Detected"), ("rti", "non_finite")])
def test_hold_returns_the_last_good_torque_and_a_failed_status(robot, rest, kind, status):  # gh-17
    x, q_ref, qd_ref, gravity = rest
    ctrl = (NMPC if kind == "nmpc" else RTI)(robot, horizon=3, on_failure="hold")
    # inputs that fail whatever the warm start: a state of 1e308 (IPOPT), a reference rate of 1e200
    # (the RTI's linearisation overflows)
    bad = (_huge(8, 1e308), q_ref, qd_ref) if kind == "nmpc" else (x, q_ref, np.full((4, 4), 1e200))
    u, st = ctrl.step(*bad)  # no successful step yet: the documented hold value is zero torque
    assert np.array_equal(u, np.zeros(4)) and isinstance(st, StepStatus)
    assert not st.success and st.status == status
    u, st = ctrl.step(x, q_ref, qd_ref)  # every step returns its status
    assert st.success and np.allclose(u, gravity, atol=TORQUE_TOL)
    good = u.copy()
    u, st = ctrl.step(*bad)
    assert not st.success and st.status == status and np.array_equal(u, good)
    u[:] = 99.0  # the caller owns the array it got: the held torque is unchanged
    assert np.array_equal(ctrl.step(*bad)[0], good)
    assert ctrl.successes == [False, True, False, False]
    ctrl.reset()  # forgets the held torque too
    assert np.array_equal(ctrl.step(*bad)[0], np.zeros(4))


def _limited(robot, **kwargs) -> NMPC:
    """An NMPC whose IPOPT stops after one iteration: from an offset it fails at every sample."""
    return NMPC(robot, horizon=2, solver_options={"ipopt.max_iter": 1}, **kwargs)


class _FailsSecond:
    """Stands for an NMPC's nlpsol and returns NaN at its second call (the others are the solver's)."""

    def __init__(self, solver):
        self.solver, self.calls = solver, 0

    def __call__(self, **kwargs):
        self.calls += 1
        out = self.solver(**kwargs)
        return {**out, "x": out["x"] * np.nan} if self.calls == 2 else out

    def stats(self):
        return self.solver.stats()

    def name(self):
        return self.solver.name()


def test_closed_loop_stops_at_the_failed_sample_or_records_the_hold(robot):  # gh-17
    ref = eq59_reference()
    q0 = ref(0.0)[0] + 0.2
    with pytest.raises(
        cm.SolverError,
        match=r"^the closed loop at the sample t = 0 s: NMPC.step: nmpc_ipopt did "
        r"not solve .*status 'Maximum_Iterations_Exceeded' after 1 iteration\)",
    ) as info:
        simulate_nmpc(robot, ref, None, estimator="none", nmpc=_limited(robot), t_final=0.03, q0=q0)
    assert info.value.inputs["t"] == 0.0 and info.value.iteration == 1
    res = simulate_nmpc(
        robot, ref, None, estimator="none", nmpc=_limited(robot, on_failure="hold"), t_final=0.03, q0=q0
    )
    assert res.solver_success.tolist() == [False] * 3 and np.array_equal(
        res.tau, np.zeros((3, 4))
    )  # never a good one
    # one failure amid good solves: the loop stops there, or holds the torque of the sample before
    mpc = NMPC(robot, horizon=2)
    mpc.solver = _FailsSecond(mpc.solver)
    with pytest.raises(
        cm.SolverError, match=r"^the closed loop at the sample t = 0.01 s: .*its solution is not finite"
    ):
        simulate_nmpc(robot, ref, None, estimator="none", nmpc=mpc, t_final=0.03)
    mpc = NMPC(robot, horizon=2, on_failure="hold")
    mpc.solver = _FailsSecond(mpc.solver)
    res = simulate_nmpc(robot, ref, None, estimator="none", nmpc=mpc, t_final=0.03)
    assert res.solver_success.tolist() == [True, False, True]
    assert np.array_equal(res.tau[1], res.tau[0]) and not np.array_equal(res.tau[2], res.tau[0])


def test_rti_closed_loop_with_a_failing_qp(robot):  # gh-17
    ref = eq59_reference()
    calls = []

    def fails_second(rti):
        step = rti.functions["step"]

        def wrapped(*args):
            calls.append(1)
            if len(calls) == 2:
                raise RuntimeError("qrqp failed")
            return step(*args)

        rti.functions = {**rti.functions, "step": wrapped}
        return rti

    with pytest.raises(
        cm.SolverError, match=r"^the closed loop at the sample t = 0.01 s: RTI.step: .*qp_failed"
    ):
        simulate_rti(robot, ref, estimator="none", rti=fails_second(RTI(robot, horizon=3)), t_final=0.03)
    calls.clear()
    res = simulate_rti(
        robot, ref, estimator="none", rti=fails_second(RTI(robot, horizon=3, on_failure="hold")), t_final=0.03
    )
    assert res.solver_success.tolist() == [True, False, True]
    assert np.array_equal(res.tau[1], res.tau[0])


@pytest.mark.parametrize(
    "make",
    [
        lambda r: NMPC(r, horizon=2, on_failure="fallback"),
        lambda r: RTI(r, horizon=2, on_failure=None),
        lambda r: point_to_point(r, Q, Q + 0.1, N=4, on_failure="hold"),
    ],
)
def test_on_failure_must_be_a_known_choice(robot, nothing_built, make):  # gh-17
    with pytest.raises(ValueError, match="on_failure must be one of"):
        make(robot)


# -------------------------------------------------------------- point-to-point and the CLI
def test_point_to_point_at_a_limit_raises_by_default(robot):  # gh-17
    goal = np.array([0.45, 1.0, 0.5, 0.3])
    with pytest.raises(
        cm.SolverError,
        match=r"point_to_point: IPOPT Maximum_Iterations_Exceeded after 2 iterations"
        r".*iteration limit max_iter=2 \(--max-iter\)",
    ) as info:  # an iteration limit: a limit that stops the solve on any machine, without the clock
        point_to_point(robot, Q, goal, N=10, max_iter=2)
    assert info.value.status == "Maximum_Iterations_Exceeded" and info.value.solver == "ipopt"
    assert np.array_equal(info.value.inputs["q_start"], Q) and info.value.inputs["N"] == 10
    assert "the result holds the last iterate" not in str(info.value)


# ---------------------------------------------------------------- p must be physical
NEGATIVE = "p does not describe a valid robot: body 'chassis': the mass must be non-negative, got -1.0"


@pytest.mark.parametrize(
    "make",
    [
        lambda r, p: NMPC(r, horizon=2, p=p),
        lambda r, p: RTI(r, horizon=2, p=p),
        lambda r, p: point_to_point(r, Q, Q + 0.1, N=4, p=p),
    ],
)
def test_negative_masses_are_refused_before_anything_is_built(robot, nothing_built, make):  # gh-17
    with pytest.raises(ValueError, match=f"^{NEGATIVE}$"):
        make(robot, -np.ones(robot.n_params))


def test_a_step_or_a_loop_refuses_unphysical_parameters(robot, rest):  # gh-17
    x, q_ref, qd_ref, _ = rest
    mpc, rti = NMPC(robot, horizon=3), RTI(robot, horizon=3)
    p = robot.inertial_parameters()
    p[14] = -1.0  # Ixx of link1 (Pinocchio's order m, mc, Ixx, ...): the inertia is not semidefinite
    for step in (mpc.step, rti.step):
        with pytest.raises(ValueError, match="p does not describe a valid robot: body 'link1': the inertia"):
            step(x, q_ref, qd_ref, p=p)
    assert mpc.successes == [] and rti.successes == []
    with pytest.raises(ValueError, match="p_plant does not describe a valid robot"):
        simulate_nmpc(robot, eq59_reference(), estimator="none", nmpc=mpc, t_final=0.02, p_plant=-np.ones(40))


PAPER_NEGATIVE = r"p does not describe a valid robot: Parameters.m_w must be positive, got -1.0"
TOO_LARGE = r"p\[3\] \(mcz_chassis\) = 1e\+60 is larger than MAX_PARAMETER = 1e\+50"


@pytest.mark.parametrize("model,message", [("paper", PAPER_NEGATIVE), ("consistent", TOO_LARGE)])
def test_parameters_are_checked_by_the_models_own_rules(nothing_built, model, message):  # gh-17
    robot = cm.MobileManipulator(model)
    p = -np.ones(robot.n_params) if model == "paper" else robot.inertial_parameters()
    if model == "consistent":
        p[3] = 1e60
    with pytest.raises(ValueError, match=message):
        NMPC(robot, horizon=2, p=p)


def test_nominal_parameters_of_every_kind_of_robot_pass(robot):  # gh-17
    from casadi_manip.optimal._guards import as_parameters

    arm = cm.Robot.from_dh([{"a": 0.5, "alpha": 0.0, "d": 0.0}] * 2, masses=[1.0, 1.0])
    for model in (robot, cm.MobileManipulator("paper"), cm.MobileManipulator("eq39"), arm):
        p = model.inertial_parameters()
        assert np.array_equal(as_parameters(model, p), p)


# ----------------------------------------------------- size and build cost, before building
def _refused(make) -> str:
    """The message of the ValueError ``make()`` raises (with ``nothing_built``: before any build)."""
    with pytest.raises(ValueError) as info:
        make()
    return str(info.value)


def test_a_million_substeps_are_refused_before_anything_is_built(robot, nothing_built):  # gh-17
    message = _refused(lambda: NMPC(robot, substeps=10**6))
    assert (
        message.startswith("horizon=10 with substeps=1000000 would need about") and "TB of memory" in message
    )
    assert "fewer substeps" in message


def test_a_long_build_is_refused_even_when_memory_would_fit(robot, nothing_built, monkeypatch):  # gh-17
    monkeypatch.setattr(budget, "available_memory", lambda: 10**15)
    # 10 x (4 x 300 x 569 + 428) = 6.8 M instructions: about 170 s to build at the measured rate
    message = _refused(lambda: NMPC(robot, substeps=300))
    assert message.startswith("horizon=10 with substeps=300 would take about ")
    assert "s to build (estimated from the size of the problem), more than the limit of 60 s" in message
    message = _refused(lambda: RTI(robot, horizon=10**6))  # 10^6 stages of the Riccati recursion
    assert message.startswith("horizon=1000000 would take about ") and "grows as the horizon" in message


_REAL_LINEARIZATION = rti_module.interval_linearization  # before nothing_built replaces it


def test_the_rti_refuses_a_chain_whose_linearisation_is_too_long_to_build(nothing_built):  # gh-17
    # 35 joints: about 4e6 instructions, some 80 s to build at the measured rate (30 joints: 22 s measured)
    chain = cm.Robot.from_dh([{"a": 0.3, "alpha": 0.5, "d": 0.1}] * 35, masses=[1.0] * 35)
    message = _refused(lambda: RTI(chain, horizon=5))
    assert message.startswith("horizon=5 would ") and "instructions for 35 joints" in message
    with pytest.raises(ValueError, match="^the linearisation of a robot of 35 joints would "):
        _REAL_LINEARIZATION(chain)


@pytest.mark.parametrize("substeps", [1, 3])
def test_the_nmpc_size_estimate_bounds_the_built_size(robot, substeps):  # gh-17
    built = 2 * (
        rk4_interval(robot, substeps).n_instructions() + robot.functions["inverse_dynamics"].n_instructions()
    )
    assert built <= nmpc_module._nlp_size(robot, 2, substeps) <= 1.2 * built  # measured 1.03


@pytest.mark.parametrize("model", ["paper robot", "chain of 5"])
def test_the_rti_size_estimate_bounds_the_built_linearisation(model):  # gh-17
    robot = (
        cm.MobileManipulator("consistent")
        if model == "paper robot"
        else cm.Robot.from_dh([{"a": 0.3, "alpha": 0.5, "d": 0.1}] * 5, masses=[1.0] * 5)
    )  # new: not cached yet
    estimate = integrators_module.linearization_size(robot)
    built = integrators_module.interval_linearization(robot).n_instructions()
    # measured: 1.43 times on the paper's robot, 1.05 on chains of 7 and 20 joints
    assert built <= estimate <= 1.5 * built
    assert integrators_module.linearization_size(robot) == 0.0  # cached: nothing more to build
