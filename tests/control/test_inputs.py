"""The public boundary of the controllers, the simulation, the NMPC and the metrics (issue 12).

The reported cases each have a test; :data:`SLOTS` then feeds every public callable of
``control``, ``simulate``, ``optimal.nmpc``, ``optimal.rti`` and ``report.metrics`` each value of
:data:`HOSTILE` in every argument where it is wrong, and checks that the call raises ``ValueError``
(not ``TypeError``, ``AttributeError``, ...) with the argument's name in the message.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable
from functools import cached_property
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import pytest

import casadi_manip as cm
from casadi_manip import NumericalError, SolverError
from casadi_manip.control import (
    base,
    defaults,
    laws,
    make_controller,
    observer,
    parameter_adaptive,
    proven,
    registry,
)
from casadi_manip.control.base import GAIN_BOUNDS, Controller, LawSymbols, spd_gain
from casadi_manip.optimal import NMPC, RTI, nmpc, problem, rti, simulate_nmpc, simulate_rti, solver_options
from casadi_manip.paper import Q0_EQ62, eq59_reference, eq60_reference, scenario
from casadi_manip.report import metrics
from casadi_manip.simulate import (
    ClosedLoop,
    SimulationError,
    SimulationResult,
    closed_loop,
    result,
    signals,
    simulate,
)
from casadi_manip.simulate.signals import home_reference

DATA = Path(__file__).parents[1] / "data" / "robots"

#: The hostile values of the sweep.
HOSTILE = {
    "None": None,
    "str": "x",
    "complex": complex(1, 1),
    "masked": np.ma.masked_array([1.0], mask=[True]),
    "nan": np.nan,
    "negative": -1.0,
    "shape": np.zeros((2, 3)),
}
#: Values of HOSTILE that are valid in some slots: None where it means the default, any real number
#: where the argument may be negative, "x" where a name or a path is wanted.
OPTIONAL, REAL, NAME = ("None",), ("negative",), ("str",)
#: The symbolic builders take any real number (NaN is a valid expression).
NUMBER = ("nan", "negative")


class Context:
    """The objects the calls need, built once, on first use."""

    @cached_property
    def robot(self):
        return cm.MobileManipulator("consistent")

    @cached_property
    def pendulum(self):
        return cm.Robot.from_urdf(DATA / "double_pendulum.urdf")

    @cached_property
    def ctrl(self):
        return make_controller("adaptive", self.robot)

    @cached_property
    def composite(self):
        return make_controller("composite", self.pendulum)

    @cached_property
    def ref(self):
        return home_reference(self.robot)

    @cached_property
    def loop(self):
        return ClosedLoop(self.robot, make_controller("feedback_linearization", self.robot), self.ref)

    @cached_property
    def result(self):
        return self.loop.run(self.robot.q_home, np.zeros(4), t_final=0.02, dt=0.01)

    @cached_property
    def mpc(self):
        return NMPC(self.robot, horizon=2)

    @cached_property
    def rti(self):
        return RTI(self.robot, horizon=2)

    @cached_property
    def problem(self):
        return problem.TrackingProblem(self.robot, horizon=2)

    @cached_property
    def mpc_result(self):
        return simulate_nmpc(self.robot, eq59_reference(), estimator="none", nmpc=self.mpc, t_final=0.02)

    @cached_property
    def pset(self):
        return parameter_adaptive.ParameterSet(parameter_adaptive.parameter_scales(self.pendulum), 2.0, 0.1)

    @cached_property
    def symbols(self):
        return base.law_symbols(self.robot)

    @property
    def traj(self):
        """A reference over the horizon 2 of :attr:`mpc` and :attr:`rti`: (3, 4) zeros."""
        return np.zeros((3, 4))


@pytest.fixture(scope="module")
def ctx():
    return Context()


# ------------------------------------------------------------------------ the reported cases
def test_controller_call_checks_each_input_and_its_outputs(ctx):  # gh-12
    n = 4
    good = {
        "t": 0.0,
        "q": np.zeros(n),
        "qd": np.zeros(n),
        "z": np.zeros(6),
        "q_ref": np.zeros(n),
        "qd_ref": np.zeros(n),
        "qdd_ref": np.zeros(n),
        "F": np.zeros(6),
    }
    tau, zdot, F_hat = ctx.ctrl(**good)
    assert tau.shape == (4,) and zdot.shape == (6,) and F_hat.shape == (6,)
    with pytest.raises(ValueError, match="q must be finite"):
        ctx.ctrl(**{**good, "q": [0.0, np.nan, 0.0, 0.0]})
    with pytest.raises(ValueError, match=r"z must have shape \(6\)"):
        ctx.ctrl(**{**good, "z": np.zeros(4)})
    with pytest.raises(ValueError, match="t must be a real number"):
        ctx.ctrl(**{**good, "t": "0"})
    # finite inputs whose Coriolis term overflows: a NumericalError naming the law
    with pytest.raises(NumericalError, match="adaptive returned a non-finite result"):
        ctx.ctrl(**{**good, "qd": np.full(n, 1e200)})


@pytest.mark.parametrize(
    "gains,name",
    [
        ({"Gam": 1e-320}, "Gamma"),
        ({"Lam": 1e200}, "Lambda"),
        ({"Gam": 1e13}, "Gamma"),
        ({"Lam": [20.0, 20.0, 20.0, 1e-13]}, "Lambda"),
    ],
)
def test_gains_whose_inverse_or_square_overflows_are_refused(ctx, gains, name):  # gh-12
    with pytest.raises(ValueError, match=f"{name} is out of range"):
        make_controller("adaptive", ctx.robot, **gains)


def test_gain_bounds_are_inclusive(ctx):  # gh-12
    low, high = GAIN_BOUNDS
    assert (low, high) == (1e-12, 1e12)
    np.testing.assert_array_equal(spd_gain([low, high], 2, "G"), np.diag([low, high]))
    np.testing.assert_array_equal(
        spd_gain(0.0, 2, "Q", definite=False), np.zeros((2, 2))
    )  # a weight may be 0
    with pytest.raises(ValueError, match="G is out of range"):
        spd_gain([low / 2, 1.0], 2, "G")
    with pytest.raises(ValueError, match="Q is out of range"):
        spd_gain([0.0, 2 * high], 2, "Q", definite=False)
    ctrl = make_controller("adaptive", ctx.robot, Gam=low)  # at the bound: accepted, and finite
    assert np.all(
        np.isfinite(
            ctrl(
                0.0,
                np.zeros(4),
                np.zeros(4),
                np.zeros(6),
                np.full(4, 0.1),
                np.zeros(4),
                np.zeros(4),
                np.zeros(6),
            )[1]
        )
    )


@pytest.mark.parametrize(
    "args,gains,name",
    [
        (("adaptive", None), {}, "robot"),
        (("nonexistent", "robot"), {}, "nonexistent"),
        ((None, "robot"), {}, "name must be one of"),
        (("adaptive", "robot"), {"Lam": "20"}, "Lambda must be numeric"),
        (("adaptive", "robot"), {"Gam": {}}, "Gamma"),
        (("adaptive", "robot"), {"F_hat0": "x"}, "F_hat0"),
        (("adaptive", "robot"), {"bogus": 1.0}, "unknown gain bogus"),
        (("momentum_observer", "robot"), {"K_O": [1.0, 2.0]}, "K_O"),
        (("slotine_li_parameters", "pendulum"), {"projection": None}, "projection"),
        (("composite", "pendulum"), {"nu": "fast"}, "nu"),
    ],
)
def test_make_controller_names_the_bad_argument(ctx, args, gains, name):  # gh-12
    name_, robot = args
    robot = getattr(ctx, robot) if isinstance(robot, str) else robot
    with pytest.raises(ValueError, match=name):
        make_controller(name_, robot, **gains)


@pytest.mark.parametrize(
    "kwargs,name",
    [
        ({"reference": None}, "reference must be a Signal"),
        ({"plant": "x"}, "plant must be"),
        ({"controller": None}, "controller must be a Controller"),
        ({"wrench": "x"}, "wrench"),
        ({"controller_wrench": [1.0, 2.0]}, "controller_wrench"),
        ({"reference": eq59_reference().function}, "reference must be a Signal"),
        ({"rtol": -1.0}, "rtol must be positive"),
        ({"atol": np.nan}, "atol must be positive"),
        ({"rtol": None}, "rtol"),
        ({"substeps": None}, "substeps"),
        ({"method": None}, "method"),
        ({"dt": "0.01"}, "dt"),
        ({"q0": np.zeros(3)}, "q0"),
        ({"bogus": 1}, "unknown option bogus"),
    ],
)
def test_simulate_names_the_bad_argument(ctx, kwargs, name):  # gh-12
    args = {
        "plant": ctx.robot,
        "controller": ctx.loop.controller,
        "reference": ctx.ref,
        "t_final": 0.02,
        "dt": 0.01,
        **kwargs,
    }
    with pytest.raises(ValueError, match=name):
        simulate(args.pop("plant"), args.pop("controller"), args.pop("reference"), **args)


def test_a_run_too_large_for_memory_is_refused_before_any_work(ctx):  # gh-12
    with pytest.raises(ValueError, match=r"dt=1e-09 with t_final=1 would need about .* of memory"):
        simulate(ctx.robot, ctx.loop.controller, ctx.ref, t_final=1.0, dt=1e-9)
    with pytest.raises(ValueError, match=r"dt=1e-06 with t_final=1e\+06 would need"):
        ctx.loop.run(ctx.robot.q_home, np.zeros(4), t_final=1e6, dt=1e-6)


def test_a_cvodes_failure_names_where_and_what_to_do():  # gh-12
    robot = cm.MobileManipulator("consistent")
    loop = ClosedLoop(robot, make_controller("feedback_linearization", robot, Lam=1e7), eq60_reference())
    with pytest.raises(SimulationError) as info:
        loop.run(Q0_EQ62, np.zeros(4), rtol=1e-12, atol=1e-12)
    message = str(info.value)
    assert isinstance(info.value, NumericalError) and isinstance(info.value, RuntimeError)
    assert re.search(r"CV_TOO_MUCH_WORK, more than 100000 internal steps", message)
    assert re.search(r"it failed between t = 0 and 0\.001 s, from X = \[0\.1, 0, ", message)
    assert "a smaller dt" in message and "method='rk4'" in message
    assert ".cpp" not in message  # no CasADi source location


@pytest.mark.parametrize(
    "start,name",
    [
        ({"q0": np.full(4, 1e200)}, r"q0 has the entry 1e\+200 at 0"),
        ({"qd0": [0.0, 0.0, 2e6, 0.0]}, r"qd0 has the entry 2e\+06 at 2"),
        ({"z0": np.full(6, -1e7)}, r"z0 has the entry -1e\+07 at 0"),
    ],
)
def test_a_start_the_run_would_call_diverged_is_refused(ctx, start, name):  # gh-12
    loop = ClosedLoop(ctx.robot, ctx.ctrl, ctx.ref)
    with pytest.raises(ValueError, match=name):
        loop.run(**{"q0": ctx.robot.q_home, "qd0": np.zeros(4), **start}, t_final=0.02, dt=0.01)


def test_a_non_finite_right_hand_side_at_the_start_is_a_numerical_error(ctx):  # gh-12
    p = np.full(ctx.robot.n_params, 1.7e308)  # finite parameters whose mass matrix overflows
    with pytest.raises(
        NumericalError, match="closed_loop_ode returned a non-finite result at the given q0, qd0"
    ):
        ctx.loop.run(ctx.robot.q_home, np.zeros(4), t_final=0.02, dt=0.01, p_plant=p)


def test_a_diverging_run_is_a_numerical_error_naming_the_time(ctx):  # gh-12
    loop = ClosedLoop(
        ctx.robot, make_controller("feedback_linearization", ctx.robot, Lam=1e4), eq60_reference()
    )
    with pytest.raises(NumericalError, match=r"diverged .* at t = 0\.01 s"):
        loop.run(Q0_EQ62, np.zeros(4), dt=1e-2, method="rk4")


@pytest.mark.parametrize(
    "solver,options,name",
    [
        (
            "ipopt",
            {"ipopt.foo": 1},
            r"solver_options\['ipopt.foo'\] = 1: ipopt refuses it \(No such IPOPT option: foo\)",
        ),
        ("ipopt", {"ipopt.max_iter": "abc"}, r"solver_options\['ipopt.max_iter'\]"),
        ("ipopt", {"ipopt.tol": -1.0}, r"solver_options\['ipopt.tol'\]"),
        ("ipopt", {"ipopt.linear_solver": "no_such_solver"}, r"solver_options\['ipopt.linear_solver'\]"),
        ("ipopt", {"bogus": 1}, r"solver_options\['bogus'\] = 1: ipopt refuses it \(Unknown option: bogus\)"),
        ("sqpmethod", {"max_iter": "a"}, r"solver_options\['max_iter'\].*Illegal type for max_iter"),
        ("ipopt", {1: 2}, "string keys"),
        ("ipopt", "ipopt.tol=1", "solver_options must be a dict"),
    ],
)
def test_nmpc_solver_options_are_checked_at_construction(ctx, solver, options, name):  # gh-12
    with pytest.raises(ValueError, match=name):
        NMPC(ctx.robot, horizon=2, solver=solver, solver_options=options)


def test_good_solver_options_are_kept(ctx):  # gh-12
    mpc = NMPC(ctx.robot, horizon=2, solver_options={"ipopt.max_iter": 7, "ipopt.tol": 1e-6})
    tau = mpc.step(np.zeros(8), ctx.traj, ctx.traj)
    assert tau.shape == (4,) and np.all(np.isfinite(tau))


@pytest.mark.parametrize("cls", [NMPC, RTI])
def test_a_huge_horizon_is_refused_before_the_build(ctx, cls):  # gh-12
    with pytest.raises(ValueError, match=r"horizon=10000000 would need about .* of memory"):
        cls(ctx.robot, horizon=10**7)


@pytest.mark.parametrize(
    "kwargs,name",
    [
        ({"Q": "big"}, "Q must be numeric"),
        ({"R": "x"}, "R must be numeric"),
        ({"Q_terminal": {}}, "Q_terminal"),
        ({"substeps": 0}, "substeps"),
        ({"solver": None}, "solver"),
        ({"p": "nominal"}, "p"),
        ({"R": 1e200}, "R is out of range"),
    ],
)
def test_nmpc_constructor_names_the_bad_argument(ctx, kwargs, name):  # gh-12
    with pytest.raises(ValueError, match=name):
        NMPC(ctx.robot, horizon=2, **{"R": 1.0, **kwargs})


class _NaNSolver:
    """Stands for the nlpsol of an NMPC and returns NaN."""

    def __init__(self, n_w, n_g):
        self.n_w, self.n_g = n_w, n_g

    def __call__(self, **kwargs):
        return {
            "x": np.full(self.n_w, np.nan),
            "f": np.nan,
            "lam_x": np.zeros(self.n_w),
            "lam_g": np.zeros(self.n_g),
        }

    def stats(self):
        return {"success": False, "return_status": "Invalid_Number_Detected"}

    def name(self):
        return "nmpc_ipopt"


def test_non_finite_solver_output_is_a_solver_error(ctx):  # gh-12, gh-17: never a torque after a failed solve
    mpc = NMPC(ctx.robot, horizon=2)
    mpc.solver = _NaNSolver(mpc.n_w, mpc.n_g)
    with pytest.raises(SolverError, match="nmpc_ipopt did not solve .*its solution is not finite"):
        mpc.step(np.zeros(8), ctx.traj, ctx.traj)
    assert mpc.successes == [False]
    rti_ = RTI(ctx.robot, horizon=2)
    huge = np.full((3, 4), 1e200)  # finite, but the linearisation overflows
    with pytest.raises(SolverError, match="RTI.iterate: SQP step 1 of 1 returned a non-finite result"):
        rti_.iterate(np.zeros(8), huge, huge)
    with pytest.raises(SolverError, match="RTI.step: the real-time iteration failed"):
        rti_.step(np.zeros(8), huge, huge)
    assert rti_.successes[-1] is False


@pytest.mark.parametrize(
    "kwargs,name",
    [
        ({"estimator": "oracle"}, "estimator: unknown controller"),
        ({"estimator": None}, "estimator must be"),
        ({"estimator_gains": "x"}, "estimator_gains"),
        ({"nmpc": "x"}, "nmpc must be"),
        ({"plant": "x"}, "plant"),
        ({"t_final": "1"}, "t_final"),
        ({"dt": None}, "dt"),
        ({"wrench": [1.0]}, "wrench"),
        ({"bogus": 1, "nmpc": None}, "bogus"),
    ],
)
def test_simulate_nmpc_names_the_bad_argument(ctx, kwargs, name):  # gh-12
    args = {"estimator": "none", "nmpc": ctx.mpc, "t_final": 0.02, **kwargs}
    with pytest.raises(ValueError, match=name):
        simulate_nmpc(ctx.robot, eq59_reference(), **args)


def test_metrics_name_the_bad_argument(ctx):  # gh-12
    r = ctx.result
    with pytest.raises(ValueError, match="t must have shape"):
        SimulationResult(**{**vars(r), "t": np.zeros(0)})
    with pytest.raises(ValueError, match="result must be a SimulationResult"):
        metrics.compute_metrics(None)
    bad = dataclasses.replace(r)
    bad.q = np.zeros((r.t.size + 1, 4))
    with pytest.raises(ValueError, match="result.q must have shape"):
        metrics.compute_metrics(bad)
    bad.q = np.full_like(r.q, np.nan)
    with pytest.raises(ValueError, match="result.q contains non-finite"):
        metrics.compute_metrics(bad)
    with pytest.raises(ValueError, match="transient"):
        metrics.compute_metrics(r, transient=True)
    with pytest.raises(ValueError, match="metrics_a must be a Mapping"):
        metrics.compare([], {})
    with pytest.raises(ValueError, match="a must be positive"):
        metrics.improvement(np.nan, 1.0)


def test_result_files_name_the_path(ctx, tmp_path):  # gh-12
    with pytest.raises(ValueError, match="path .*missing.npz.*cannot read it"):
        SimulationResult.from_npz(tmp_path / "missing.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="junk.npz"):
        SimulationResult.from_npz(tmp_path / "junk.npz")
    with pytest.raises(ValueError, match="cannot write it"):
        ctx.result.to_npz(tmp_path / "no_such_folder" / "r.npz")
    ctx.result.to_npz(tmp_path / "r.npz")
    np.testing.assert_array_equal(SimulationResult.from_npz(tmp_path / "r.npz").q, ctx.result.q)


# ------------------------------------------------------------------------ the sweep
@dataclasses.dataclass(frozen=True)
class Slot:
    """One argument of one public callable: ``call(ctx, value)`` calls it with ``value`` there and
    good values elsewhere; the message must contain ``name``; ``skip`` lists the values of
    :data:`HOSTILE` that are valid here."""

    label: str
    name: str
    call: Callable[[Context, Any], Any]
    skip: tuple[str, ...] = ()


def _slots(
    label: str,
    call: Callable[[Context, dict], Any],
    kinds: dict[str, tuple[str, ...]],
    names: dict[str, str] | None = None,
) -> list[Slot]:
    """One Slot per keyword of ``kinds`` (its value: the skipped hostile values), ``call(ctx, kwargs)``
    taking the keyword given; ``names`` maps a keyword to the word of its message, if not itself."""
    names = names or {}
    return [
        Slot(f"{label}:{k}", names.get(k, k), lambda c, v, k=k: call(c, {k: v}), skip)
        for k, skip in kinds.items()
    ]


def _ctrl_call(c: Context, kw: dict):
    good = {
        "t": 0.0,
        "q": np.zeros(4),
        "qd": np.zeros(4),
        "z": np.zeros(6),
        "q_ref": np.zeros(4),
        "qd_ref": np.zeros(4),
        "qdd_ref": np.zeros(4),
        "F": np.zeros(6),
    }
    return c.ctrl(**{**good, **kw})


def _law(fn, robot: str = "robot"):
    return lambda c, kw: fn(**{"robot": getattr(c, robot), **kw})


def _sim(c: Context, kw: dict):
    args = {
        "plant": c.robot,
        "controller": c.loop.controller,
        "reference": c.ref,
        "t_final": 0.02,
        "dt": 0.01,
        **kw,
    }
    return simulate(args.pop("plant"), args.pop("controller"), args.pop("reference"), **args)


def _result(c: Context, kw: dict):
    return SimulationResult(**{**vars(c.result), **kw})


def _mpc_args(c: Context, kw: dict) -> list:
    return [
        kw.get(k, v)
        for k, v in (
            ("x", np.zeros(8)),
            ("q_ref_traj", c.traj),
            ("qd_ref_traj", c.traj),
            ("F_hat", None),
            ("p", None),
        )
    ]


def _loop(fn, keyword: str, attribute: str):
    """``fn(robot, reference, ...)`` (simulate_nmpc, simulate_rti) with the prebuilt controller ``ctx.<attribute>``."""

    def call(c: Context, kw: dict):
        args = {
            "reference": eq59_reference(),
            "estimator": "none",
            keyword: getattr(c, attribute),
            "t_final": 0.02,
            **kw,
        }
        return fn(c.robot, args.pop("reference"), **args)

    return call


GAIN = OPTIONAL  # a gain: None is its default, every other hostile value is refused
VEC = ()  # a required vector: every hostile value is refused
OBJ = ()  # a required object (robot, controller, Signal): every hostile value is refused
POS = ()  # a required positive number
_P = {"p": "p"}

SLOTS: list[Slot] = [
    # control.base
    *_slots(
        "Controller.__call__",
        _ctrl_call,
        {
            "t": REAL,
            "q": VEC,
            "qd": VEC,
            "z": VEC,
            "q_ref": VEC,
            "qd_ref": VEC,
            "qdd_ref": VEC,
            "F": VEC,
            "p": OPTIONAL,
        },
    ),
    *_slots(
        "Controller",
        lambda c, kw: Controller(**{**dataclasses.asdict(c.ctrl), **kw}),
        {"name": NAME, "function": OBJ, "gains": OBJ, "z0": VEC, "p0": VEC},
    ),
    *_slots(
        "spd_gain",
        lambda c, kw: spd_gain(**{"value": 1.0, "n": 4, "name": "G", **kw}),
        {"value": ()},
        {"value": "G"},
    ),
    *_slots(
        "real_array",
        lambda c, kw: base.real_array(kw["value"], "v"),
        {"value": ("negative", "shape")},
        {"value": "v"},
    ),
    *_slots("as_robot", lambda c, kw: base.as_robot(kw["robot"]), {"robot": OBJ}),
    *_slots(
        "default_gain",
        lambda c, kw: base.default_gain(**{"robot": c.robot, "name": "Gamma", **kw}),
        {"robot": OBJ, "name": ()},
    ),
    *_slots(
        "law_symbols",
        lambda c, kw: base.law_symbols(**{"robot": c.robot, **kw}),
        {"robot": OBJ, "n_z": OPTIONAL},
    ),
    *_slots(
        "joint_friction",
        lambda c, kw: base.joint_friction(kw["robot"], c.symbols.qd, c.symbols.p),
        {"robot": OBJ},
    ),
    *_slots(
        "LawSymbols",
        lambda c, kw: LawSymbols(**{**{k: getattr(c.symbols, k) for k in base.CONTROLLER_INPUTS}, **kw}),
        {"q": OBJ, "p": OBJ},
    ),
    *_slots(
        "LawSymbols.function",
        lambda c, kw: c.symbols.function(**{"name": "law", "tau": c.symbols.q, **kw}),
        {"name": NAME, "tau": OBJ},
    ),
    *_slots(
        "check_keywords",
        lambda c, kw: base.check_keywords(kw["given"], simulate, "option", "simulate"),
        {"given": OBJ},
    ),
    # control.defaults, the gains of registry
    *_slots(
        "default_gains",
        lambda c, kw: defaults.default_gains(**{"robot": c.pendulum, "law": "slotine_li", **kw}),
        {"robot": OBJ, "law": (), "dt": ()},
    ),
    *_slots(
        "damping_gain",
        lambda c, kw: defaults.damping_gain(**{"robot": c.pendulum, "Lam": 20.0, **kw}),
        {"robot": OBJ, "Lam": ()},
        {"Lam": "Lambda"},
    ),
    *_slots(
        "wrench_gain", lambda c, kw: defaults.wrench_gain(**{"A": np.eye(6), "omega": 20.0, **kw}), {"A": ()}
    ),
    *_slots(
        "wrench_gain(omega)",
        lambda c, kw: defaults.wrench_gain(**{"A": np.eye(6), "omega": 20.0, **kw}),
        {"omega": ()},
    ),
    *_slots(
        "linearisation",
        lambda c, kw: defaults.linearisation(**{"robot": c.pendulum, "law": "adaptive", **kw}),
        {"robot": OBJ, "law": (), "gains": OPTIONAL},
    ),
    *_slots(
        "scale_gains",
        lambda c, kw: defaults.scale_gains(**{"gains": {"Lam": 1.0}, "c": 0.5, **kw}),
        {"gains": ()},
    ),
    *_slots(
        "scale_gains(c)",
        lambda c, kw: defaults.scale_gains(**{"gains": {"Lam": 1.0}, "c": 0.5, **kw}),
        {"c": ()},
    ),
    *_slots("rk4_radius", lambda c, kw: defaults.rk4_radius(**kw), {"angle": ("negative", "shape")}),
    *_slots(
        "step_limit",
        lambda c, kw: defaults.step_limit(**kw),
        {"eigenvalues": ("complex", "negative", "shape")},
    ),
    *_slots("accepted_gains", lambda c, kw: registry.accepted_gains(**kw), {"name": ()}),
    *_slots("controller_gains", lambda c, kw: registry.controller_gains(**kw), {"controller": OBJ}),
    # control.laws, observer, proven, registry
    *_slots(
        "make_controller",
        lambda c, kw: make_controller(**{"name": "adaptive", "robot": c.robot, **kw}),
        {"name": (), "robot": OBJ, "Lam": GAIN, "Gam": GAIN, "F_hat0": GAIN},
        {"Lam": "Lambda", "Gam": "Gamma"},
    ),
    *_slots("feedforward", _law(laws.feedforward), {"robot": OBJ}),
    *_slots("bundle_scenario", lambda c, kw: scenario.bundle_scenario(**kw), {"controller": ()}),
    *_slots(
        "feedback_linearization",
        _law(laws.feedback_linearization),
        {"robot": OBJ, "Lam": GAIN},
        {"Lam": "Lambda"},
    ),
    *_slots("impedance", _law(laws.impedance), {"robot": OBJ, "Lam": GAIN}, {"Lam": "Lambda"}),
    *_slots("adaptive", _law(laws.adaptive), {"robot": OBJ, "Gam": GAIN}, {"Gam": "Gamma"}),
    *_slots(
        "gains",
        _law(laws.gains),
        {"robot": OBJ, "Lam": GAIN, "Gam": GAIN, "F_hat0": GAIN},
        {"Lam": "Lambda", "Gam": "Gamma"},
    ),
    *_slots("momentum_observer", _law(observer.momentum_observer), {"robot": OBJ, "K_O": GAIN}),
    *_slots("adaptive_dinv", _law(proven.adaptive_dinv), {"robot": OBJ, "Gam": GAIN}, {"Gam": "Gamma"}),
    *_slots("slotine_li", _law(proven.slotine_li), {"robot": OBJ, "K": GAIN, "Lam": GAIN}, {"Lam": "Lambda"}),
    *_slots("default_K", _law(proven.default_K), {"robot": OBJ, "Lam": GAIN}, {"Lam": "Lambda"}),
    *_slots(
        "coriolis_product",
        lambda c, kw: proven.coriolis_product(kw["robot"], *[c.symbols.q] * 3, c.symbols.p),
        {"robot": OBJ},
    ),
    # control.parameter_adaptive
    *_slots(
        "slotine_li_parameters",
        _law(parameter_adaptive.slotine_li_parameters, "pendulum"),
        {
            "robot": OBJ,
            "Gam_p": GAIN,
            "gamma_p": OPTIONAL,
            "omega_p": OPTIONAL,
            "radius": OPTIONAL,
            "layer": OPTIONAL,
            "projection": (),
        },
        {"Gam_p": "Gamma_p"},
    ),
    *_slots(
        "composite",
        _law(parameter_adaptive.composite, "pendulum"),
        {"lambda_f": OPTIONAL, "R": GAIN, "kappa": OPTIONAL, "nu": OPTIONAL},
    ),
    *_slots(
        "combined",
        _law(parameter_adaptive.combined, "pendulum"),
        {"robot": OBJ, "Gam": GAIN, "F_hat0": GAIN},
        {"Gam": "Gamma"},
    ),
    *_slots(
        "parameter_scales", lambda c, kw: parameter_adaptive.parameter_scales(kw["robot"]), {"robot": OBJ}
    ),
    *_slots(
        "default_gamma_p",
        lambda c, kw: parameter_adaptive.default_gamma_p(**{"robot": c.pendulum, **kw}),
        {"robot": OBJ, "omega_p": OPTIONAL},
    ),
    *_slots(
        "parameter_gain",
        lambda c, kw: parameter_adaptive.parameter_gain(**{"robot": c.pendulum, **kw}),
        {"robot": OBJ, "Gam_p": OPTIONAL, "gamma_p": OPTIONAL, "omega_p": OPTIONAL},
        {"Gam_p": "Gamma_p"},
    ),
    *_slots(
        "ParameterSet",
        lambda c, kw: parameter_adaptive.ParameterSet(
            **{"scales": c.pset.scales, "radius": 2.0, "layer": 0.1, **kw}
        ),
        {"scales": (), "radius": (), "layer": ()},
    ),
    *_slots(
        "ParameterSet.contains",
        lambda c, kw: c.pset.contains(
            **{"p": c.pendulum.inertial_parameters(), "centre": c.pendulum.inertial_parameters(), **kw}
        ),
        {"p": VEC, "centre": VEC, "layer": ()},
    ),
    *_slots(
        "slotine_li_regressor",
        lambda c, kw: parameter_adaptive.slotine_li_regressor(kw["robot"], *[c.symbols.q] * 4),
        {"robot": OBJ},
    ),
    *_slots(
        "momentum_regressors",
        lambda c, kw: parameter_adaptive.momentum_regressors(kw["robot"], *[c.symbols.q] * 2),
        {"robot": OBJ},
    ),
    *_slots(
        "composite_z0",
        lambda c, kw: parameter_adaptive.composite_z0(
            **{"robot": c.pendulum, "ctrl": c.composite, "q0": np.zeros(2), "qd0": np.zeros(2), **kw}
        ),
        {"robot": OBJ, "ctrl": OBJ, "q0": VEC, "qd0": VEC, "p_hat0": OPTIONAL},
    ),
    # simulate.closed_loop
    *_slots(
        "simulate",
        _sim,
        {
            "plant": OBJ,
            "controller": OBJ,
            "reference": OBJ,
            "wrench": OPTIONAL,
            "controller_wrench": OPTIONAL,
            "q0": OPTIONAL,
            "qd0": OPTIONAL,
            "z0": OPTIONAL,
            "t_final": POS,
            "dt": POS,
            "method": (),
            "rtol": POS,
            "atol": POS,
            "substeps": (),
            "p_plant": OPTIONAL,
            "p_controller": OPTIONAL,
        },
    ),
    *_slots(
        "ClosedLoop",
        lambda c, kw: ClosedLoop(
            **{"plant": c.robot, "controller": c.loop.controller, "reference": c.ref, **kw}
        ),
        {
            "plant": OBJ,
            "controller": OBJ,
            "reference": OBJ,
            "wrench": OPTIONAL,
            "controller_wrench": OPTIONAL,
        },
    ),
    *_slots(
        "ClosedLoop.initial_state",
        lambda c, kw: c.loop.initial_state(**{"q0": np.zeros(4), "qd0": np.zeros(4), **kw}),
        {"q0": VEC, "qd0": VEC, "z0": OPTIONAL},
    ),
    *_slots(
        "ClosedLoop.segments",
        lambda c, kw: c.loop.segments(**{"t_final": 1.0, "dt": 0.1, **kw}),
        {"t_final": POS, "dt": POS},
    ),
    *_slots(
        "closed_loop_rhs",
        lambda c, kw: closed_loop.closed_loop_rhs(
            *[kw.get(k, v) for k, v in (("plant", c.robot), ("controller", c.ctrl))],
            None,
            None,
            None,
            None,
            None,
            None,
            None,
        ),
        {"plant": OBJ, "controller": OBJ},
    ),
    *_slots(
        "read_inside",
        lambda c, kw: closed_loop.read_inside(**{"time": 0.5, "lo": 0.0, "hi": 1.0, **kw}),
        {"time": NUMBER, "lo": NUMBER, "hi": NUMBER},
    ),
    *_slots(
        "rk4_step",
        lambda c, kw: closed_loop.rk4_step(
            **{"f": lambda t, x, lo, hi: -x, "t": 0.0, "X": 1.0, "h": 0.1, **kw}
        ),
        {"f": OBJ, "t": NUMBER, "X": NUMBER, "h": NUMBER},
    ),
    # simulate.signals
    *_slots(
        "Signal",
        lambda c, kw: signals.Signal(**{"function": c.ref.function, **kw}),
        {"function": OBJ, "breakpoints": ()},
    ),
    *_slots("Signal.__call__", lambda c, kw: c.ref(**kw), {"t": REAL}),
    *_slots(
        "reference",
        lambda c, kw: signals.reference(**{"name": "r", "expr": lambda t: t, **kw}),
        {"name": NAME, "expr": OBJ, "breakpoints": ()},
    ),
    *_slots(
        "wrench_profile",
        lambda c, kw: signals.wrench_profile(**{"name": "w", "expr": lambda t: ca.DM.zeros(6), **kw}),
        {"name": NAME, "expr": OBJ, "breakpoints": ()},
    ),
    *_slots("eq60_reference", lambda c, kw: eq60_reference(**kw), {"eq61": ()}),
    *_slots(
        "home_reference",
        lambda c, kw: home_reference(**{"robot": c.robot, **kw}),
        {"robot": OBJ, "amplitude": REAL, "period": POS},
    ),
    *_slots(
        "home_swing",
        lambda c, kw: signals.home_swing(**{"robot": c.robot, **kw}),
        {"robot": OBJ, "amplitude": REAL},
    ),
    *_slots(
        "piecewise_constant_wrench",
        lambda c, kw: signals.piecewise_constant_wrench(**{"times": [0.5], "values": np.ones((1, 6)), **kw}),
        {"times": (), "values": ()},
    ),
    *_slots(
        "pulse_eq64", lambda c, kw: scenario.pulse_eq64(**kw), {"amplitude": REAL, "t_on": REAL, "t_off": ()}
    ),
    *_slots("constant_wrench", lambda c, kw: signals.constant_wrench(**kw), {"value": VEC}),
    *_slots(
        "as_reference_signal",
        lambda c, kw: signals.as_reference_signal(kw["value"], 4),
        {"value": OBJ},
        {"value": "reference"},
    ),
    *_slots(
        "as_wrench_signal",
        lambda c, kw: signals.as_wrench_signal(kw["value"]),
        {"value": OPTIONAL},
        {"value": "wrench"},
    ),
    # simulate.result
    *_slots(
        "SimulationResult",
        _result,
        {
            "t": (),
            "q": (),
            "qd": (),
            "tau": (),
            "F_hat": (),
            "wrench": (),
            "tool_position": (),
            "controller": NAME,
            "joint_names": NAME,
        },
    ),
    *_slots("SimulationResult.to_csv", lambda c, kw: c.result.to_csv(kw["path"]), {"path": NAME}),
    *_slots("SimulationResult.from_npz", lambda c, kw: SimulationResult.from_npz(kw["path"]), {"path": ()}),
    # optimal.nmpc
    *_slots(
        "NMPC",
        lambda c, kw: NMPC(**{"robot": c.robot, "horizon": 2, **kw}),
        {
            "robot": OBJ,
            "horizon": (),
            "dt": POS,
            "Q": GAIN,
            "R": GAIN,
            "Q_terminal": GAIN,
            "substeps": (),
            "solver": (),
            "solver_options": OPTIONAL,
            "p": OPTIONAL,
        },
    ),
    *_slots(
        "NMPC.parameters",
        lambda c, kw: c.mpc.parameters(*_mpc_args(c, kw)),
        {"x": VEC, "q_ref_traj": VEC, "qd_ref_traj": VEC, "F_hat": OPTIONAL, "p": OPTIONAL},
    ),
    *_slots(
        "NMPC.step",
        lambda c, kw: c.mpc.step(*_mpc_args(c, kw)),
        {"x": VEC, "q_ref_traj": VEC, "qd_ref_traj": VEC, "F_hat": OPTIONAL, "p": OPTIONAL},
    ),
    *_slots("NMPC.initial_guess", lambda c, kw: c.mpc.initial_guess(**kw), {"params": VEC}),
    *_slots("NMPC.shift", lambda c, kw: c.mpc.shift(**kw), {"w": VEC}),
    *_slots("NMPC.codegen_function", lambda c, kw: c.mpc.codegen_function(**kw), {"name": NAME}),
    *_slots("NMPCResult.rms_error", lambda c, kw: c.mpc_result.rms_error(**kw), {"t_from": REAL}),
    *_slots("NMPCResult.max_error", lambda c, kw: c.mpc_result.max_error(**kw), {"t_from": REAL}),
    *_slots(
        "NMPCResult",
        lambda c, kw: nmpc.NMPCResult(**{**vars(c.mpc_result), **kw}),
        {"t": (), "q": (), "tau": (), "solver_success": (), "estimator": NAME},
    ),
    *_slots("adaptive_gamma", lambda c, kw: nmpc.adaptive_gamma(kw["robot"]), {"robot": OBJ}),
    *_slots(
        "check_solver_options",
        lambda c, kw: solver_options.check_solver_options(**{"plugin": "ipopt", "options": {"a": 1}, **kw}),
        {"plugin": (), "options": OPTIONAL},
        {"options": "solver_options"},
    ),
    *_slots(
        "simulate_nmpc",
        _loop(simulate_nmpc, "nmpc", "mpc"),
        {
            "reference": OBJ,
            "wrench": OPTIONAL,
            "estimator": (),
            "t_final": POS,
            "dt": POS,
            "q0": OPTIONAL,
            "qd0": OPTIONAL,
            "F_hat0": OPTIONAL,
            "plant": OPTIONAL,
            "plant_substeps": (),
            "nmpc": OPTIONAL,
            "estimator_gains": OPTIONAL,
            "p": OPTIONAL,
            "p_plant": OPTIONAL,
        },
    ),
    *_slots(
        "simulate_nmpc(robot)",
        lambda c, kw: simulate_nmpc(
            kw["robot"], eq59_reference(), nmpc=c.mpc, estimator="none", t_final=0.02
        ),
        {"robot": OBJ},
    ),
    *_slots(
        "run_mpc_loop",
        lambda c, kw: nmpc.run_mpc_loop(c.robot, eq59_reference(), None, kw["controller"], t_final=0.02),
        {"controller": OBJ},
    ),
    # optimal.problem
    *_slots(
        "TrackingProblem",
        lambda c, kw: problem.TrackingProblem(**{"robot": c.robot, "horizon": 2, **kw}),
        {
            "robot": OBJ,
            "horizon": (),
            "dt": POS,
            "Q": GAIN,
            "R": GAIN,
            "Q_terminal": GAIN,
            "torque_limit": OPTIONAL,
            "p": OPTIONAL,
            "substeps": (),
            "on_failure": (),
        },
    ),
    *_slots(
        "state_weight",
        lambda c, kw: problem.state_weight(kw["value"], 4, "Q"),
        {"value": VEC},
        {"value": "Q"},
    ),
    *_slots(
        "NMPC.from_problem",
        lambda c, kw: NMPC.from_problem(**{"problem": c.problem, **kw}),
        {"problem": OBJ, "solver": (), "solver_options": OPTIONAL},
    ),
    *_slots(
        "RTI.from_problem",
        lambda c, kw: RTI.from_problem(**{"problem": c.problem, **kw}),
        {"problem": OBJ, "record": ()},
    ),
    # optimal.rti
    *_slots(
        "RTI",
        lambda c, kw: RTI(**{"robot": c.robot, "horizon": 2, **kw}),
        {
            "robot": OBJ,
            "horizon": (),
            "dt": POS,
            "Q": GAIN,
            "R": GAIN,
            "Q_terminal": GAIN,
            "p": OPTIONAL,
            "record": (),
        },
    ),
    *_slots(
        "RTI.step",
        lambda c, kw: c.rti.step(*_mpc_args(c, kw)),
        {"x": VEC, "q_ref_traj": VEC, "qd_ref_traj": VEC, "F_hat": OPTIONAL, "p": OPTIONAL},
    ),
    *_slots(
        "RTI.initial_guess",
        lambda c, kw: c.rti.initial_guess(*_mpc_args(c, kw)),
        {"x": VEC, "q_ref_traj": VEC, "F_hat": OPTIONAL},
    ),
    *_slots(
        "RTI.reference",
        lambda c, kw: c.rti.reference(**{"q_ref_traj": c.traj, "qd_ref_traj": c.traj, **kw}),
        {"q_ref_traj": VEC, "qd_ref_traj": VEC},
    ),
    *_slots(
        "RTI.prepare",
        lambda c, kw: c.rti.prepare(**{"q_ref_traj": c.traj, "qd_ref_traj": c.traj, **kw}),
        {"q_ref_traj": VEC, "F_hat": OPTIONAL, "p": OPTIONAL},
    ),
    *_slots(
        "RTI.iterate",
        lambda c, kw: c.rti.iterate(*_mpc_args(c, kw), **{k: v for k, v in kw.items() if k == "iterations"}),
        {"x": VEC, "iterations": ()},
    ),
    *_slots("RTI.compile", lambda c, kw: c.rti.compile(**kw), {"stem": OPTIONAL + NAME, "flags": ()}),
    *_slots("interval_linearization", lambda c, kw: rti.interval_linearization(kw["robot"]), {"robot": OBJ}),
    *_slots(
        "lqr_terminal_weight",
        lambda c, kw: rti.lqr_terminal_weight(**{"robot": c.robot, "dt": 1e-3, "Q": 1.0, "R": 1.0, **kw}),
        {"robot": OBJ, "dt": POS, "Q": (), "R": (), "q": OPTIONAL, "p": OPTIONAL},
    ),
    *_slots(
        "simulate_rti",
        _loop(simulate_rti, "rti", "rti"),
        {"reference": OBJ, "wrench": OPTIONAL, "t_final": POS, "q0": OPTIONAL, "rti": OPTIONAL},
    ),
    # report.metrics
    *_slots(
        "compute_metrics",
        lambda c, kw: metrics.compute_metrics(**{"result": c.result, **kw}),
        {"result": OBJ, "transient": REAL},
    ),
    *_slots(
        "improvement", lambda c, kw: metrics.improvement(**{"a": 1.0, "b": 1.0, **kw}), {"a": POS, "b": POS}
    ),
    *_slots(
        "compare",
        lambda c, kw: metrics.compare(**{"metrics_a": {}, "metrics_b": {}, **kw}),
        {"metrics_a": OBJ, "metrics_b": OBJ},
    ),
]
CASES = [(slot, key) for slot in SLOTS for key in HOSTILE if key not in slot.skip]


@pytest.mark.parametrize("slot,key", CASES, ids=[f"{slot.label}={key}" for slot, key in CASES])
def test_hostile_value_is_a_value_error_naming_the_argument(ctx, slot, key):  # gh-12
    with pytest.raises(ValueError, match=rf"\b{re.escape(slot.name)}\b"):
        slot.call(ctx, HOSTILE[key])


def test_the_sweep_covers_every_public_callable():  # gh-12
    modules = [
        base,
        defaults,
        laws,
        observer,
        proven,
        parameter_adaptive,
        registry,
        closed_loop,
        signals,
        scenario,
        result,
        nmpc,
        problem,
        rti,
        solver_options,
        metrics,
    ]
    constants = {
        "CONTROLLERS",
        "CONTROLLER_INPUTS",
        "CONTROLLER_OUTPUTS",
        "GAIN_BOUNDS",
        "GENERIC_GAINS",
        "N_STATE",
        "F_HAT0_EQ66",
        "GAMMA_EQ65",
        "LAMBDA_EQ65",
        "K_O_DEFAULT",
        "A_REF",
        "PARAMETER_GAINS",
        "PARAMETER_LAWS",
        "EDGE",
        "EQ61_DEFAULT",
        "EQ61_REPAIRS",
        "Q0_EQ62",
        "ADAPTIVE_GAMMA_FACTOR",
        "DEFAULT_Q",
        "DEFAULT_R",
        "DEFAULT_COMPILE_FLAGS",
        "MAX_HORIZON",
        "MAX_SUBSTEPS",
        "ON_FAILURE",
        "METRIC_NAMES",
        "SimulationError",
        "casadi_reason",
        "eq59_reference",
        "EQ61_ALTERNATIVE",
        "EQ61_FORMULAS",
        "ADAPTATION_DAMPING",
        "BANDWIDTH",
        "CONTROL_PERIOD",
        "DERIVED",
        "GAIN_NAMES",
        "GAIN_RATES",
        "OBSERVER_RATIO",
        "REGULARIZATION",
        "STEP_MARGIN",
        "HOME_SWING_FRACTION",
    }
    swept = {slot.label.split(":")[0].split(".")[0].split("(")[0] for slot in SLOTS}
    public = {name for m in modules for name in m.__all__} - constants
    assert public - swept == set()
