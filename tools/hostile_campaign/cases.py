"""The cases of the hostile-input campaign: :class:`Case`, the hostile values of a vector or a
scalar slot, the sweeps over the public signatures by area, and the cases issue 12 reports by
name; :func:`all_cases` adds the third-round families of :mod:`.families`."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

#: The repository (the child processes run there, with it on ``PYTHONPATH``).
ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data" / "robots"
#: Seconds one case may take before it counts as unclear (work done before validation).
CASE_TIMEOUT = 30
#: The environment variable that limits a run to some areas (comma-separated; ``--area``).
AREAS_VARIABLE = "CASADI_MANIP_CAMPAIGN_AREAS"


@dataclasses.dataclass(frozen=True)
class Case:
    """One hostile call: ``call()`` runs it; ``names`` are the words (any one) the error
    message must contain."""

    id: str
    area: str
    call: Callable[[], Any]
    expect: str
    names: tuple[str, ...]
    timeout: int = CASE_TIMEOUT


def _masked(n: int):
    return np.ma.masked_array(np.zeros(n), mask=[True] + [False] * (n - 1))


def vector_values(n: int, optional: bool = False) -> list[tuple[str, Any, str]]:
    """Hostile values for a slot that takes a real vector of ``n`` entries:
    ``(label, value, expect)``."""
    values = [
        ("string", "abc", "error"),
        ("complex", np.full(n, 1 + 1j), "error"),
        ("masked", _masked(n), "error"),
        ("nan", np.full(n, np.nan), "error"),
        ("inf", np.full(n, np.inf), "error"),
        ("-inf", np.full(n, -np.inf), "error"),
        ("short", np.zeros(n - 1) if n > 1 else np.zeros(2), "error"),
        ("long", np.zeros(n + 1), "error"),
        ("matrix", np.zeros((n, n + 1)), "error"),
        ("empty", [], "error"),
        ("object", object(), "error"),
        ("strings", ["a"] * n, "error"),
        ("bool", True, "error"),
        ("dict", {"q": 1}, "error"),
        ("nested", [[0.0]] * n + [[0.0, 1.0]], "error"),
        ("huge", np.full(n, 1e200), "either"),
        ("max", np.full(n, 1.7e308), "either"),
        ("tiny", np.full(n, 1e-320), "either"),
    ]
    if not optional:
        values.append(("None", None, "error"))
    return values


def scalar_values(positive: bool = True, optional: bool = False) -> list[tuple[str, Any, str]]:
    """Hostile values for a slot that takes a real number (positive when ``positive``)."""
    values = [
        ("string", "1e-9", "error"),
        ("complex", 1 + 1j, "error"),
        ("nan", float("nan"), "error"),
        ("inf", float("inf"), "error"),
        ("list", [1.0, 2.0], "error"),
        ("bool", True, "error"),
        ("object", object(), "error"),
        ("huge-int", 10**400, "error"),
    ]
    if positive:
        values += [("negative", -1.0, "error"), ("zero", 0.0, "error")]
    if not optional:
        values.append(("None", None, "error"))
    return values


def _substitute(
    area: str,
    label: str,
    fn: Callable,
    slots: dict[str, Any],
    name: str,
    values: list[tuple[str, Any, str]],
    names: tuple[str, ...] | None = None,
) -> list[Case]:
    """One case per hostile value of slot ``name``; the other slots keep their good values."""
    cases = []
    for tag, value, expect in values:
        kwargs = dict(slots)
        kwargs[name] = value
        cases.append(
            Case(f"{label}({name}={tag})", area, lambda kw=kwargs: fn(**kw), expect, names or (name,))
        )
    return cases


def _signature_cases(
    area: str, label: str, fn: Callable, slots: dict[str, Any], kinds: dict[str, tuple[str, int | bool]]
) -> list[Case]:
    """Cases for every slot of ``fn``: ``kinds[name] = ("vector", n)``, ``("optvector", n)``,
    ``("positive", optional)`` or ``("real", optional)``; plus the good call itself."""
    cases = [Case(f"{label}(good)", area, lambda: fn(**slots), "valid", ())]
    for name, (kind, arg) in kinds.items():
        if kind in ("vector", "optvector"):
            values = vector_values(arg, optional=kind == "optvector")
        else:
            values = scalar_values(positive=kind == "positive", optional=bool(arg))
        cases += _substitute(area, label, fn, slots, name, values)
    return cases


# --------------------------------------------------------------------------- the cases
def model_cases() -> list[Case]:
    """The dynamics methods, interpreted and compiled, of the paper's robot and of a URDF."""
    import casadi_manip as cm
    from casadi_manip.codegen import CompiledRobot

    cases: list[Case] = []
    paper = cm.MobileManipulator("consistent")
    urdf = cm.Robot.from_urdf(DATA / "double_pendulum.urdf")
    for robot, tag in ((paper, "paper"), (urdf, "urdf")):
        n, npar = robot.n_dof, robot.n_params
        q, qd = np.linspace(0.1, 0.4, n), np.linspace(-0.2, 0.3, n)
        for kind, obj in (("interpreted", robot), ("compiled", None)):
            target = (lambda r=robot: r.compiled()) if obj is None else (lambda o=obj: o)
            area = f"model-{kind}"

            def method(name, t=target):
                return lambda **kw: getattr(t(), name)(**kw)

            dyn = {
                "q": ("vector", n),
                "qd": ("vector", n),
                "tau": ("vector", n),
                "wrench": ("optvector", 6),
                "p": ("optvector", npar),
            }
            cases += _signature_cases(
                area,
                f"{tag}.forward_dynamics",
                method("forward_dynamics"),
                {"q": q, "qd": qd, "tau": np.ones(n)},
                dyn,
            )
            cases += _signature_cases(
                area,
                f"{tag}.inverse_dynamics",
                method("inverse_dynamics"),
                {"q": q, "qd": qd, "qdd": np.ones(n)},
                {**{k: v for k, v in dyn.items() if k != "tau"}, "qdd": ("vector", n)},
            )
            cases += _signature_cases(
                area,
                f"{tag}.mass_matrix",
                method("mass_matrix"),
                {"q": q},
                {"q": ("vector", n), "p": ("optvector", npar)},
            )
            cases += _signature_cases(
                area, f"{tag}.gravity_vector", method("gravity_vector"), {"q": q}, {"q": ("vector", n)}
            )
            cases += _signature_cases(
                area, f"{tag}.tool_position", method("tool_position"), {"q": q}, {"q": ("vector", n)}
            )
        cases += _signature_cases(
            "model-interpreted",
            f"{tag}.energy",
            robot.energy,
            {"q": q, "qd": qd},
            {"qd": ("vector", n), "p": ("optvector", npar)},
        )
    cases += _signature_cases(
        "model-interpreted",
        "urdf.with_parameters",
        urdf.with_parameters,
        {"p": urdf.inertial_parameters()},
        {"p": ("vector", urdf.n_params)},
    )
    q7 = np.array([0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    cases += _signature_cases(
        "model-interpreted",
        "paper.inverse_velocity",
        paper.inverse_velocity,
        {"q7": q7, "pdot": np.ones(6) * 0.01},
        {"q7": ("vector", 7), "pdot": ("vector", 6), "rcond": ("positive", True)},
    )
    cases += _substitute(
        "model-interpreted",
        "paper.inverse_velocity",
        paper.inverse_velocity,
        {"q7": q7, "pdot": np.ones(6) * 0.01, "method": "dls"},
        "damping",
        scalar_values(positive=True, optional=True),
    )
    cases += [
        Case(
            "MobileManipulator(description='robot')",
            "model-build",
            lambda: cm.MobileManipulator(description="robot"),
            "error",
            ("description",),
        ),
        Case(
            "MobileManipulator(params='x')",
            "model-build",
            lambda: cm.MobileManipulator(params="x"),
            "error",
            ("params",),
        ),
        Case(
            "MobileManipulator(model=None)",
            "model-build",
            lambda: cm.MobileManipulator(None),
            "error",
            ("model",),
        ),
        Case(
            "Parameters(m1=m2=m3=1e308)",
            "model-build",
            lambda: cm.MobileManipulator(
                "consistent", cm.Parameters(m1=1e308, m2=1e308, m3=1e308)
            ).forward_dynamics(np.zeros(4), np.zeros(4), np.ones(4)),
            "either",
            ("m1", "mass", "forward_dynamics"),
        ),
        Case("Parameters(m1=-1)", "model-build", lambda: cm.Parameters(m1=-1.0), "error", ("m1",)),
        Case("Parameters(m1='a')", "model-build", lambda: cm.Parameters(m1="a"), "error", ("m1",)),
        Case("Parameters(m1=nan)", "model-build", lambda: cm.Parameters(m1=float("nan")), "error", ("m1",)),
        Case(
            "Robot.from_urdf('<robot')",
            "model-build",
            lambda: cm.Robot.from_urdf("<robot"),
            "error",
            ("URDF", "XML", "urdf"),
        ),
        Case(
            "Robot.from_urdf(None)",
            "model-build",
            lambda: cm.Robot.from_urdf(None),
            "error",
            ("urdf", "URDF"),
        ),
        Case(
            "Robot.from_urdf(missing file)",
            "model-build",
            lambda: cm.Robot.from_urdf("no-such-file.urdf"),
            "error",
            ("no-such-file",),
        ),
        Case(
            "Robot.from_dh(rows=None)",
            "model-build",
            lambda: cm.Robot.from_dh(None, masses=[1.0]),
            "error",
            ("rows",),
        ),
        Case(
            "Robot.from_dh(rows='x')",
            "model-build",
            lambda: cm.Robot.from_dh("x", masses=[1.0]),
            "error",
            ("rows",),
        ),
        Case(
            "CompiledRobot(extra=123)",
            "model-build",
            lambda: CompiledRobot(paper, extra=123),
            "error",
            ("extra",),
        ),
    ]
    return cases


def analysis_cases() -> list[Case]:
    """Linearization and controllability."""
    import casadi_manip as cm

    paper = cm.MobileManipulator("consistent")
    x0, u0 = np.zeros(8), paper.gravity_vector(np.zeros(4))
    cases = _signature_cases(
        "analysis",
        "linearize",
        lambda **kw: cm.linearize(paper, **kw),
        {"x0": x0, "u0": u0},
        {
            "x0": ("vector", 8),
            "u0": ("vector", 4),
            "wrench": ("optvector", 6),
            "p": ("optvector", paper.n_params),
        },
    )
    A, B = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])
    cases += _signature_cases(
        "analysis", "controllability", cm.controllability, {"A": A, "B": B}, {"tol": ("positive", True)}
    )
    for name, bad in (
        ("A", None),
        ("A", "x"),
        ("A", np.zeros((0, 0))),
        ("A", np.full((2, 2), np.nan)),
        ("A", np.zeros((2, 3))),
        ("A", np.eye(2) * (1 + 1j)),
        ("B", None),
        ("B", np.zeros((3, 1))),
        ("B", np.zeros((2, 0))),
        ("A", np.full((2, 2), 1e300)),
    ):
        kw = {"A": A, "B": B, name: bad}
        expect = (
            "either" if isinstance(bad, np.ndarray) and bad.size and np.all(np.abs(bad) == 1e300) else "error"
        )
        cases.append(
            Case(
                f"controllability({name}={np.shape(bad) if bad is not None else None})",
                "analysis",
                lambda kw=kw: cm.controllability(**kw),
                expect,
                (name,),
            )
        )
    cases += [
        Case("linearize(None, ...)", "analysis", lambda: cm.linearize(None, x0, u0), "error", ("robot",)),
        Case(
            "state_space('robot', ...)",
            "analysis",
            lambda: cm.state_space("robot", x0, u0),
            "error",
            ("robot",),
        ),
        Case(
            "linearize(qd=1e200)",
            "analysis",
            lambda: cm.linearize(paper, np.tile([0.0, 1e200], 4), u0),
            "either",
            ("linearization", "x0"),
        ),
    ]
    return cases


def control_cases() -> list[Case]:
    """Controller construction and direct calls."""
    import casadi_manip as cm
    from casadi_manip.control import make_controller

    paper = cm.MobileManipulator("consistent")
    ctrl = make_controller("adaptive", paper)
    n = paper.n_dof
    good = {
        "t": 0.0,
        "q": np.zeros(n),
        "qd": np.zeros(n),
        "z": np.zeros(ctrl.n_z),
        "q_ref": np.zeros(n),
        "qd_ref": np.zeros(n),
        "qdd_ref": np.zeros(n),
        "F": np.zeros(6),
    }
    kinds = {
        "q": ("vector", n),
        "qd": ("vector", n),
        "z": ("vector", ctrl.n_z),
        "q_ref": ("vector", n),
        "F": ("vector", 6),
        "p": ("optvector", paper.n_params),
        "t": ("real", False),
    }
    cases = _signature_cases("control", "adaptive(...)", ctrl, good, kinds)
    for gain, values in (
        ("Gam", scalar_values(positive=True, optional=True) + [("denormal", 1e-320, "error")]),
        ("Lam", scalar_values(positive=True, optional=True) + [("overflow", 1e200, "error")]),
    ):
        cases += _substitute(
            "control",
            "make_controller(adaptive)",
            lambda **kw: make_controller("adaptive", paper, **kw),
            {},
            gain,
            values,
        )
    cases += [
        Case(
            "make_controller('adaptive', None)",
            "control",
            lambda: make_controller("adaptive", None),
            "error",
            ("robot",),
        ),
        Case(
            "make_controller('nope', robot)",
            "control",
            lambda: make_controller("nope", paper),
            "error",
            ("nope", "controller"),
        ),
        Case(
            "make_controller(3, robot)",
            "control",
            lambda: make_controller(3, paper),
            "error",
            ("name", "controller"),
        ),
        Case(
            "make_controller(adaptive, bogus=1)",
            "control",
            lambda: make_controller("adaptive", paper, bogus=1.0),
            "error",
            ("bogus",),
        ),
    ]
    return cases


def simulate_cases() -> list[Case]:
    """The simulator's options."""
    import casadi_manip as cm
    from casadi_manip.control import make_controller
    from casadi_manip.simulate import simulate
    from casadi_manip.simulate.signals import home_reference

    paper = cm.MobileManipulator("consistent")
    ctrl = make_controller("feedback_linearization", paper)
    ref = home_reference(paper)

    def sim(**kw):
        args = {"plant": paper, "controller": ctrl, "reference": ref, "t_final": 0.05, "dt": 0.01, **kw}
        return simulate(args.pop("plant"), args.pop("controller"), args.pop("reference"), **args).q

    cases = _signature_cases(
        "simulate",
        "simulate",
        sim,
        {},
        {
            "dt": ("positive", True),
            "t_final": ("positive", True),
            "rtol": ("positive", True),
            "atol": ("positive", True),
            "q0": ("optvector", 4),
            "qd0": ("optvector", 4),
        },
    )
    # A huge but finite initial state may be refused by the integrator: clear when the
    # message names the state it started from.
    cases = [
        dataclasses.replace(c, names=(*c.names, "starting from X")) if c.expect == "either" else c
        for c in cases
    ]
    cases += [
        Case("simulate(reference=None)", "simulate", lambda: sim(reference=None), "error", ("reference",)),
        Case("simulate(plant='x')", "simulate", lambda: sim(plant="x"), "error", ("plant",)),
        Case("simulate(controller=None)", "simulate", lambda: sim(controller=None), "error", ("controller",)),
        Case(
            "simulate(dt=1e-9, t_final=10)", "simulate", lambda: sim(dt=1e-9, t_final=10.0), "error", ("dt",)
        ),
        Case("simulate(method='euler')", "simulate", lambda: sim(method="euler"), "error", ("method",)),
    ]
    return cases


#: Options whose word ``inf`` means "no limit" (a number that overflows to inf is still refused).
NO_LIMIT_OPTIONS = ("--velocity-limit", "--acceleration-limit")


def cli_cases() -> list[Case]:
    """Every numeric and path option of every command, given values that must be refused."""
    from casadi_manip.cli.main import build_parser

    cases: list[Case] = []
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    for command, cparser in sub.choices.items():
        for action in cparser._actions:
            opt = next((s for s in action.option_strings if s.startswith("--")), None)
            if (
                opt is None
                or action.nargs == 0
                or action.choices is not None
                or opt in ("--help", "--version")
            ):
                continue
            if (
                action.type in (int, float)
                or getattr(action.type, "__name__", "") in ("parse",)
                or "float" in repr(action.type)
                or "int" in repr(action.type)
            ):
                bad = ["nan", "inf", "abc", "", "1e400", "9" * 400]
            elif opt in ("--out", "--params", "--robot"):
                bad = ["", "/dev/zero" if opt == "--params" else "/dev/null/x"]
            else:
                continue
            for value in bad:
                argv = [command, opt, value]
                cases.append(
                    Case(
                        f"cli {command} {opt} {value[:12]!r}",
                        "cli",
                        lambda a=argv: _run_cli(a),
                        "valid" if (value == "inf" and opt in NO_LIMIT_OPTIONS) else "error",
                        (opt,),
                    )
                )
    return cases


class CLIError(ValueError):
    """The command line refused its input (the exit code was non-zero): the message is
    what it printed."""


def _run_cli(argv: list[str]) -> int:
    from casadi_manip.cli.main import main

    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
    text = err.getvalue()
    if code not in (0, None):
        if "Traceback" in text:
            raise RuntimeError(text)
        raise CLIError(text)
    return 0


def reported_cases() -> list[Case]:
    """The cases issue 12 reports by name (its crashes, silent wrong answers and unclear
    errors that the generic sweeps above do not already spell out)."""
    import casadi as ca

    import casadi_manip as cm
    from casadi_manip.codegen.library import compile_functions
    from casadi_manip.control import make_controller
    from casadi_manip.simulate import simulate
    from casadi_manip.studies.montecarlo import MonteCarlo

    paper = cm.MobileManipulator("consistent")
    ones, q = np.ones(4), np.array([0.0, 0.1, 0.2, 0.3])
    x = ca.SX.sym("x")
    f = ca.Function("f", [x], [3 * x])
    twice = ca.Function("twice", [x], [2 * x])
    malloc = ca.Function("malloc", [x], [2 * x])
    zero_inertia = cm.Parameters(**dict.fromkeys(("I_wy", "I_1z", "I_2y", "I_2z", "I_3y", "I_3z"), 0.0))
    cases = [
        Case(
            "forward_dynamics(q, 1e155, 1)",
            "reported",
            lambda: paper.forward_dynamics(q, 1e155 * ones, ones),
            "either",
            ("forward_dynamics",),
        ),
        Case(
            "forward_dynamics(tau=1.7e308)",
            "reported",
            lambda: paper.forward_dynamics(q, 0 * ones, 1.7e308 * ones),
            "either",
            ("forward_dynamics",),
        ),
        Case(
            "compiled forward_dynamics(q, 1e155, 1)",
            "reported",
            lambda: paper.compiled().forward_dynamics(q, 1e155 * ones, ones),
            "either",
            ("forward_dynamics",),
        ),
        Case(
            "compiled forward_dynamics(tau=1.7e308)",
            "reported",
            lambda: paper.compiled().forward_dynamics(q, 0 * ones, 1.7e308 * ones),
            "either",
            ("forward_dynamics",),
        ),
        Case(
            "zero inertias at q=[0,0,pi/2,0]",
            "reported",
            lambda: cm.MobileManipulator("consistent", zero_inertia).forward_dynamics(
                [0, 0, np.pi / 2, 0], 0 * ones, ones
            ),
            "either",
            ("mass matrix", "inert"),
        ),
        Case(
            "tool_jacobian at the Euler singularity",
            "reported",
            lambda: paper.tool_jacobian([0.0, 0.0, np.pi / 2, 0.0, 0.0, 0.0, 0.0]),
            "either",
            ("singular",),
        ),
        Case(
            "controller(q=nan)",
            "reported",
            lambda: make_controller("adaptive", paper)(
                0.0, [np.nan] * 4, 0 * ones, np.zeros(6), 0 * ones, 0 * ones, 0 * ones, np.zeros(6)
            ),
            "error",
            ("q",),
        ),
        Case(
            "controllability --qd0 1e40",
            "reported",
            lambda: _run_cli(["controllability", "--qd0", "1e40", "1e40", "1e40", "1e40"]),
            "error",
            ("qd0",),
        ),
        Case(
            "optimize --torque-limit 1e-3 --N 10",
            "reported",
            lambda: _run_cli(["optimize", "--torque-limit", "1e-3", "--N", "10", "--out", "opt"]),
            "error",
            ("--torque-limit",),
        ),
        Case(
            "optimize --N 1e7",
            "reported",
            lambda: _run_cli(["optimize", "--N", "10000000", "--out", "opt"]),
            "error",
            ("--N",),
        ),
        # The summary streams, so 1e8 runs need no more memory than 1e3 (they need time: the
        # progress bar says how much); keeping every run is refused up front.
        Case("MonteCarlo.check_memory(1e8 runs)", "reported", lambda: _streams(10**8), "valid", ()),
        Case(
            "MonteCarlo.check_memory(1e9 runs, keep_runs)",
            "reported",
            lambda: MonteCarlo().check_memory(10**9, keep_runs=True),
            "error",
            ("runs",),
        ),
        Case(
            "codegen --dt 1e-7",
            "reported",
            lambda: _run_cli(["codegen", "--out", "bundle", "--dt", "1e-7"]),
            "error",
            ("--dt",),
        ),
        Case(
            "codegen --dt 0.3",
            "reported",
            lambda: _run_cli(["codegen", "--out", "bundle", "--dt", "0.3"]),
            "error",
            ("--dt",),
        ),
        Case(
            "reproduce --dt 0", "reported", lambda: _run_cli(["reproduce", "--dt", "0"]), "error", ("--dt",)
        ),
        Case(
            "montecarlo --seed -1",
            "reported",
            lambda: _run_cli(["montecarlo", "--seed", "-1"]),
            "error",
            ("--seed",),
        ),
        Case(
            "montecarlo --out FILE",
            "reported",
            lambda: _run_cli(["montecarlo", "--runs", "5", "--out", _a_file()]),
            "error",
            ("--out", "out"),
        ),
        Case(
            "reproduce --out ''",
            "reported",
            lambda: _run_cli(["reproduce", "--out", ""]),
            "error",
            ("--out",),
        ),
        Case(
            "simulate(dt=1e-9)",
            "reported",
            lambda: simulate(paper, make_controller("feedforward", paper), _home(paper), dt=1e-9),
            "error",
            ("dt",),
        ),
        Case(
            "compile_functions(stem='rob\u00f6t')",
            "reported",
            lambda: compile_functions([twice], stem="roböt"),
            "error",
            ("stem",),
        ),
        Case(
            "compile_functions(Function 'malloc')",
            "reported",
            lambda: compile_functions([malloc], stem="lib"),
            "error",
            ("malloc",),
        ),
        Case("compile_functions(f)", "reported", lambda: compile_functions([f], stem="lib"), "valid", ()),
    ]
    return cases


def _streams(runs: int) -> int:
    from casadi_manip.studies.montecarlo import MonteCarlo

    mc = MonteCarlo()
    need = mc.check_memory(runs)
    if need != mc.memory_needed(1000):
        raise RuntimeError(f"the memory of {runs} runs grows with the runs: {need} bytes")
    return need


def _a_file() -> str:
    with open("a-file.txt", "w") as f:
        f.write("not a folder")
    return "a-file.txt"


def _home(robot):
    from casadi_manip.simulate.signals import home_reference

    return home_reference(robot)


def all_cases() -> list[Case]:
    """Every case of the campaign, in a fixed order."""
    from .families import third_round_cases

    cases = [
        *model_cases(),
        *analysis_cases(),
        *control_cases(),
        *simulate_cases(),
        *cli_cases(),
        *reported_cases(),
        *third_round_cases(),
    ]
    areas = os.environ.get(AREAS_VARIABLE)
    return [c for c in cases if c.area in areas.split(",")] if areas else cases
