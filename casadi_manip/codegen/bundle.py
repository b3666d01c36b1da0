"""The deployment bundle of ``casadi-manip codegen``: C, header, build files, an example.

The folder is self-contained: ``make`` builds ``./example``, which runs a closed loop
at a fixed step and prints a CSV, and ``make check`` builds and runs
``./check_noalloc``, which counts heap allocations during 1000 control steps and fails
if there is one.  Nothing in it needs Python.  Every size comes from the robot: any
:class:`~casadi_manip.model.robot.Robot` or
:class:`~casadi_manip.paper.MobileManipulator` works.  The scenario the example runs
(a reference, a wrench, the controller's wrench guess) is given by the caller, as data; by
default :func:`~casadi_manip.simulate.signals.home_reference` and no wrench.  The C around the
generated code lives in ``templates/`` and is filled with :class:`string.Template`.

The controller and the closed-loop functions take the inertial parameters as inputs
(``p``; ``p_plant`` and ``p_controller``), so a deployed controller follows a new
payload without generating code again.

Every function returns a code (:data:`~.generate.RETURN_CODES`, macros of the header):
``CASADI_MANIP_NONFINITE`` for an output with NaN or inf, and ``forward_dynamics``
``CASADI_MANIP_ILL_CONDITIONED`` where the mass matrix is singular, checked as the
compiled Python path does; the programs of the bundle stop on any code but
``CASADI_MANIP_OK``.  The names of the robot, its joints and its bodies come from the
user's file: each reaches the C, the README and the CSV header encoded for the place
(:mod:`~casadi_manip.codegen.encode`), so that a name can never become code or markup.
"""

from __future__ import annotations

import dataclasses
import json
import re
import string
import textwrap
from importlib import resources
from pathlib import Path

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._budget import check_memory
from .._checks import as_positive, as_vector, check_finite
from .._output import check_output_folder, output_folder
from ..control import Controller, make_controller
from ..control.base import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS
from ..control.defaults import GAIN_RATES, scale_gains, step_limit
from ..control.registry import controller_gains
from ..model.dynamics import RCOND_MIN
from ..model.tree import JOINT_MODELS
from ..simulate.closed_loop import ClosedLoop
from ..simulate.signals import Signal, constant_wrench, home_reference
from .compiler import STRICT_FLAGS
from .encode import c_string_literal, csv_row, markdown_text, unique_c_identifiers
from .generate import RETURN_CODES, generate_c, header_work_sizes, lean, rollout_memory, write_file
from .interface import FunctionInterface, signature_table, work_table

__all__ = [
    "C_NAME",
    "JOINT_MACRO_PREFIX",
    "THREAD_SAFETY",
    "Bundle",
    "allocation_counter_c",
    "bundle_closed_loop",
    "c_comment",
    "check_fixed_step",
    "check_reentrant",
    "check_rules",
    "index_macros",
    "joint_macros",
    "largest_stable_step",
    "parameter_lines",
    "write_bundle",
    "write_folder",
]

C_NAME = "casadi_manip_bundle"
#: The model Functions of every bundle, then the kinematics the model has.  forward_dynamics
#: is the model's with its reciprocal condition as a second output (``check_functions``),
#: which its return code checks, as the compiled Python path does.
_ROBOT_FUNCTIONS = (
    "forward_dynamics",
    "inverse_dynamics",
    "mass_matrix",
    "coriolis_vector",
    "gravity_vector",
    "wrench_jacobian",
    "tool_position",
)
_KINEMATICS = ("tool_transform", "tool_pose", "tool_jacobian")
#: The inputs and outputs the C templates rely on, checked before anything is written.
_STEP_INPUTS = ["t", "X", "h", "p_plant", "p_controller"]
_OUTPUTS_INPUTS = ["t", "X", "p_plant", "p_controller"]
#: The output of forward_dynamics holding the reciprocal condition of the mass matrix.
_RCOND = {"forward_dynamics": "rcond"}
#: Prefix of the header's joint-index macros.
JOINT_MACRO_PREFIX = "CASADI_MANIP_JOINT_"
_F_HAT_LABELS = ("Fx_hat", "Fy_hat", "Fz_hat", "Mx_hat", "My_hat", "Mz_hat")
_TEMPLATES = (
    "example.c",
    "check_noalloc.c",
    "timing.c",
    "control_loop.c",
    "Makefile",
    "CMakeLists.txt",
    "README.md",
)


@dataclasses.dataclass(frozen=True)
class Bundle:
    """What :func:`write_bundle` wrote: the folder, the step, and each Function's work sizes."""

    folder: Path
    controller: str
    model: str
    dt: float
    n_steps: int
    work: dict[str, dict[str, int]]
    n_dof: int = 0
    n_x: int = 0
    joint_names: tuple[str, ...] = ()


class _Template(string.Template):
    """``@name@`` placeholders (CMake's ``configure_file`` style), so that the ``$`` of
    make and CMake and the braces of C need no escaping; any other ``@`` is kept."""

    delimiter = "@"
    pattern = r"@(?:(?P<named>[a-z][a-z0-9_]*)@|(?P<escaped>(?!))|(?P<braced>(?!))|(?P<invalid>(?!)))"


def _fill(template: str, values: dict) -> str:
    """The template ``templates/<template>.in`` with every placeholder replaced
    (``KeyError`` for one without a value)."""
    text = (resources.files(__package__) / "templates" / f"{template}.in").read_text(encoding="utf-8")
    return _Template(text).substitute(values)


def allocation_counter_c() -> str:
    """C that counts heap allocations (``allocations``) when linked with
    ``-Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc``: the one copy used by the bundle's
    ``check_noalloc.c`` and by every allocation check of generated code."""
    return (resources.files(__package__) / "templates" / "allocation_counter.c.in").read_text(
        encoding="utf-8"
    )


def _as_robot(robot):
    if not (
        hasattr(robot, "functions") and hasattr(robot, "n_dof") and hasattr(robot, "inertial_parameters")
    ):
        raise ValueError(f"robot must be a Robot or a MobileManipulator, got {type(robot).__name__}")
    return robot


def bundle_closed_loop(
    robot,
    controller: str | Controller = "adaptive",
    *,
    reference: Signal | None = None,
    wrench: Signal | ArrayLike | None = None,
    controller_wrench: Signal | ArrayLike | None = None,
    gains: dict | None = None,
) -> tuple[object, ClosedLoop]:
    """The robot and the closed loop a bundle runs, for a controller.

    ``controller`` is a name of the registry, made with ``gains`` (``make_controller``; default
    the law's defaults), or a :class:`~casadi_manip.control.base.Controller` already made for
    ``robot`` (then no ``gains``).  The scenario is the caller's: ``reference`` (default
    :func:`home_reference`), ``wrench`` (default none) and ``controller_wrench``, what the
    controller's wrench input receives (default none); the paper's Section 4 scenario is
    :func:`casadi_manip.paper.bundle_scenario`.
    """
    robot = _as_robot(robot)
    if reference is None:
        reference = home_reference(robot)
    if not isinstance(reference, Signal):
        raise ValueError(f"reference must be a Signal (simulate.signals), got {type(reference).__name__}")
    if wrench is not None and not isinstance(wrench, Signal):
        wrench = constant_wrench(wrench)
    if gains is not None and not isinstance(gains, dict):
        raise ValueError(f"gains must be a dict of gains by keyword name, got {type(gains).__name__}")
    if isinstance(controller, Controller):
        if gains:
            raise ValueError("gains are for a controller given by name; this one is already made")
        ctrl = controller
    else:
        ctrl = make_controller(controller, robot, **(gains or {}))
    return robot, ClosedLoop(robot, ctrl, reference, wrench, controller_wrench)


#: What a ``summary`` of :func:`write_bundle` may hold: it reaches a C comment and a Markdown
#: line as it is, so plain words and ``,;:'().-`` only, starting with a letter.
_SUMMARY = re.compile(r"[A-Za-z][A-Za-z0-9 ,;:'().-]*")


def _check_summary(summary) -> tuple[str, str] | None:
    if summary is None:
        return None
    if not (
        isinstance(summary, tuple)
        and len(summary) == 2
        and all(isinstance(s, str) and _SUMMARY.fullmatch(s) and "*/" not in s for s in summary)
    ):
        raise ValueError(
            "summary must be a (title, sentence) pair of plain text (letters, digits, spaces and "
            f",;:'().-, starting with a letter), got {summary!r:.80}"
        )
    return summary


def _c_array(values) -> str:
    """A C initializer, each double written so that it reads back exactly."""
    body = ", ".join(repr(float(v)) for v in np.asarray(values, dtype=float).ravel())
    return "{" + "\n    ".join(textwrap.wrap(body, 96, break_long_words=False, break_on_hyphens=False)) + "}"


def _c_lines(text: str, width: int = 72) -> str:
    """``text`` as adjacent C string literals, one per line of at most about ``width``
    characters of ``text`` (C joins them; each piece is :func:`~.encode.c_string_literal`,
    cut between characters, so no escape is split)."""
    pieces = [text[i : i + width] for i in range(0, len(text), width)] or [""]
    return "\n  ".join(c_string_literal(piece) for piece in pieces)


def _check_inputs(fn: ca.Function, expected: list[str]) -> None:
    if fn.name_in() != list(expected):
        raise RuntimeError(f"{fn.name()} takes {fn.name_in()}; the bundle's C expects {expected}")


#: What the header and the README say about threads and ``mem``: checked against the generated C
#: by :func:`check_reentrant` before the bundle is written.
THREAD_SAFETY = (
    (
        "Threads: the generated code keeps no state between calls. Its only static data are constant tables "
        "(sparsity patterns, constants); there is no global or static variable that a call writes. So every "
        "function is reentrant and thread-safe as long as each thread (or each concurrent call) has its own "
        "arg, res, iw and w arrays and its own output buffers; two threads must not share a w."
    ),
    (
        "mem: CasADi's index of a memory object (from f_checkout()). These functions have none: f_checkout() "
        "returns 0, f_release(), f_incref() and f_decref() do nothing, and no function reads mem. Pass 0."
    ),
)

#: The unit of each entry of the wrench (Fx, Fy, Fz, Mx, My, Mz).
_WRENCH = "(Fx, Fy, Fz [N], Mx, My, Mz [N m])"


def _tool_order(robot) -> str:
    """The order of the tools in the wrench and the tool positions, as C string literals
    (:func:`~.encode.c_string_literal`), for the header's notes of a robot of several tools."""
    return ", ".join(c_string_literal(name) for name in robot.tool_names)


def _per_tool(robot, what: str) -> str:
    """``what`` (one tool's wrench or position) for every tool of ``robot``: as it is for one
    tool, else "what per tool, k tools in the order "a", "b"" (names encoded)."""
    if robot.n_wrench == 6:
        return what
    return f"{what} per tool, {robot.n_wrench // 6} tools stacked in the order {_tool_order(robot)}"


def check_reentrant(c_source: str) -> None:
    """Check that generated C backs :data:`THREAD_SAFETY`: no static or global variable
    other than ``const`` tables, and ``mem`` never read except to be passed on.

    Parameters
    ----------
    c_source : str
        The text of the generated ``.c`` file.

    Raises
    ------
    RuntimeError
        Naming the first line that breaks either rule (a CasADi version that generates
        memory objects or global state would need its documentation changed).
    """
    for number, line in enumerate(c_source.splitlines(), 1):
        code = line.strip()
        declaration = code.split("=")[0]
        writable_static = (
            code.startswith("static ") and not code.startswith("static const ") and "(" not in declaration
        )
        writable_global = line[:1].isalpha() and _GLOBAL.match(code) is not None and "(" not in declaration
        if writable_static or writable_global:
            raise RuntimeError(
                f"the generated C has a writable static or global variable, line {number}: {code}"
            )
        if re.search(r"\bmem\b", code) and not _PASSES_MEM.fullmatch(code):
            raise RuntimeError(f"the generated C reads mem, line {number}: {code}")


#: A declaration at file scope of a variable of a plain type (not const).
_GLOBAL = re.compile(r"(casadi_real|casadi_int|int|long|double|float|char|unsigned)\b")
#: The only lines of generated C that may name ``mem``: a signature, or passing it on (to
#: CasADi's function, inside the return-code check of :func:`~.generate.add_return_codes`).
_PASSES_MEM = re.compile(
    r"(CASADI_SYMBOL_EXPORT )?(static )?(int|void) \w+\(.*\bint mem\)\s*\{?|"
    r"return casadi_f\d+\(arg, res, iw, w, mem\);|"
    r"(return|flag =) casadi_manip_return_code\(casadi_f\d+\(arg, res, iw, w, mem\), res, \d+, "
    r"(\w+|0), -?\d+\);"
)


def _listed(items: list[str], width: int = 92) -> list[str]:
    """``items`` joined by ``", "`` in lines of about ``width`` characters, broken only
    between items (so an item's escapes are never split)."""
    lines, line = [], ""
    for item in items:
        if line and len(line) + 2 + len(item) > width:
            lines.append(line + ",")
            line = item
        else:
            line = f"{line}, {item}" if line else item
    return [*lines, line] if line else lines


#: What each entry of a joint model's block of ``p`` is, with its unit (revolute or prismatic joint).
_JOINT_TERMS = {
    "fv": "fv viscous friction [N m s/rad or N s/m]",
    "fc": "fc Coulomb friction [N m or N]",
    "f0": "f0 torque offset [N m or N]",
    "Ia": "Ia armature [kg m^2 or kg]",
}


def _joint_block_note(robot) -> list[str]:
    """The header's lines on the joint block of ``p`` (none for a robot without a joint model):
    the joint model, its entries per coordinate joint and their names, ``<term>_<joint>``."""
    if getattr(robot, "n_body_params", robot.n_params) == robot.n_params:
        return []
    terms = JOINT_MODELS[robot.joint_model]
    entries = [
        _JOINT_TERMS[t] + (f" (times tanh(qd / {robot.coulomb_eps:g}))" if t == "fc" else "") for t in terms
    ]
    return [
        f"  then the joint block of the joint model {robot.joint_model!r}, per coordinate joint in joint order:",
        *(f"  {line}" for line in _listed(entries)),
        f"  (named {', '.join(f'{t}_<joint>' for t in terms)}).",
    ]


def _preamble(robot, loop: ClosedLoop) -> str:
    """The header's description of the robot: its name, the joint-index macros (one per
    joint, in joint order) and the parameter order, every name a C string literal
    (:func:`~.encode.c_string_literal`); then what threads may do and what ``mem`` is
    (:data:`THREAD_SAFETY`)."""
    tools = (
        []
        if robot.n_wrench == 6
        else [
            (
                f"Tools ({robot.n_wrench // 6}; the wrenches F and F_hat stack 6 entries per tool, the "
                "tool positions 3, the rows of J 6, in this order):"
            ),
            *(f"  {line}" for line in _listed([c_string_literal(n) for n in robot.tool_names])),
        ]
    )
    body = [
        f"Robot {c_string_literal(robot.model)}, {robot.n_dof} joints; controller {loop.controller.name!r}.",
        *tools,
        "Joint order (q, qd, qdd, tau, q_ref, qd_ref, qdd_ref and the pairs of X): the",
        f"{JOINT_MACRO_PREFIX}* macros below, each the index of a joint, its name as a C string literal.",
        *parameter_lines(robot, "p, p_plant, p_controller"),
        "Units: SI; [rad or m] means rad for a revolute joint and m for a prismatic one, in joint order.",
        *(line for text in THREAD_SAFETY for line in textwrap.wrap(text, 96)),
    ]
    macros = index_macros(robot.joint_names, JOINT_MACRO_PREFIX, "CASADI_MANIP_N_JOINTS")
    return "\n".join([c_comment(body), *macros])


def c_comment(lines: list[str]) -> str:
    """``lines`` as one C block comment, `` * `` before each line but the first.

    Parameters
    ----------
    lines : list of str
        The project's prose, any name in it already a C string literal
        (:func:`~.encode.c_string_literal`).
    """
    return "\n".join([f"/* {lines[0]}", *(f" * {line}" for line in lines[1:])]) + " */"


def parameter_lines(robot, inputs: str) -> list[str]:
    """The header's lines on the order of the inertial parameters, every name a C string
    literal, and their units; then the joint block's (:func:`_joint_block_note`).

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model.
    inputs : str
        The inputs that take the parameters (``"p, p_plant, p_controller"``).
    """
    return [
        f"Inertial-parameter order ({inputs}; {robot.n_params} entries), as C string literals:",
        *(f"  {line}" for line in _listed([c_string_literal(n) for n in robot.parameter_names])),
        "  per body: m [kg], m c (mcx, mcy, mcz) [kg m], the inertia about the joint-frame origin",
        "  (Ixx, Ixy, Iyy, Ixz, Iyz, Izz) [kg m^2], in the joint frame.",
        *_joint_block_note(robot),
    ]


def index_macros(names, prefix: str, count: str) -> list[str]:
    """The header's ``#define count n`` and one macro per name, its index, the name as a C string
    literal in a comment.

    Parameters
    ----------
    names : iterable of str
        The names (from the user's file), in the order of the vector they index.
    prefix : str
        The macros' prefix (:func:`joint_macros`).
    count : str
        The macro of their number.
    """
    names = list(names)
    return [f"#define {count} {len(names)}"] + [
        f"#define {macro} {i} /* {c_string_literal(name)} */"
        for i, (macro, name) in enumerate(zip(joint_macros(names, prefix), names, strict=True))
    ]


def joint_macros(joint_names, prefix: str = JOINT_MACRO_PREFIX) -> list[str]:
    """The header's macro of each joint (its index in ``q``): ``prefix`` (default
    :data:`JOINT_MACRO_PREFIX`) and the joint's name as a C identifier, unique
    (:func:`~.encode.unique_c_identifiers`).

    Parameters
    ----------
    joint_names : iterable of str
        The names, in joint order (or of any vector: ``prefix``).
    prefix : str
        The macros' prefix.

    Examples
    --------
    >>> joint_macros(["elbow", "wrist 1", "wrist-1"])
    ['CASADI_MANIP_JOINT_elbow', 'CASADI_MANIP_JOINT_wrist_1', 'CASADI_MANIP_JOINT_wrist_1_2']
    """
    return unique_c_identifiers(joint_names, prefix)


def _state_note(robot, controller) -> str:
    """What the controller state ``z`` holds, entry by entry, for ``controller``."""
    n, n_p, n_z = robot.n_dof, robot.n_params, controller.n_z
    estimate = f"the wrench estimate F_hat {_per_tool(robot, _WRENCH)}"
    layout = {
        "adaptive": estimate,
        "adaptive_dinv": estimate,
        "slotine_li": estimate,
        "momentum_observer": f"the observer's momentum integral xi [N m s or N s] ({n}), joint order",
        "slotine_li_parameters": f"the parameter estimate p_hat ({n_p}), parameter order",
        "combined": f"(p_hat ({n_p}), parameter order; then F_hat {_per_tool(robot, _WRENCH)})",
        "composite": (
            f"(p_hat ({n_p}), parameter order; Phi, the filtered regressor ({n}x{n_p}, column-major); "
            f"T, the filtered torque [N m or N] ({n}))"
        ),
    }.get(controller.name)
    if layout is None:
        return f"unused by the {controller.name} law ({n_z} entries; its zdot is 0)"
    return f"state of the {controller.name} law ({n_z} entries): {layout}; integrate z += h zdot"


def _notes(robot, loop: ClosedLoop) -> dict[str, str]:
    """What each input and output holds, for the header's comment blocks."""
    ctrl, n_z = loop.controller.name, loop.controller.n_z
    wrench = _per_tool(robot, _WRENCH)
    point = "the wrench point" if robot.n_wrench == 6 else "each tool's wrench point"
    if robot.n_wrench == 6:
        rows, position = "6 rows (vx, vy, vz, wx, wy, wz)", "tool position (x, y, z) [m]"
    else:
        rows = f"6 rows (vx, vy, vz, wx, wy, wz) per tool, the tools in the order {_tool_order(robot)}"
        position = f"tool positions {_per_tool(robot, '(x, y, z) [m]')}"
    return {
        "t": "time [s]",
        "q": "joint positions [rad or m], joint order",
        "qd": "joint velocities [rad/s or m/s], joint order",
        "qdd": "joint accelerations [rad/s^2 or m/s^2], joint order",
        "tau": "joint torques or forces [N m or N], joint order",
        "F": f"wrench {wrench}, world axes, at {point} of wrench_jacobian: the load the motors bear",
        "p": f"inertial parameters of the model ({robot.n_params}), parameter order",
        "D": "mass matrix [kg m^2, kg m or kg by joint pair], joint order, column-major",
        "Cqd": "Coriolis and centrifugal torques C(q, qd) qd [N m or N], joint order",
        "G": "gravity torques [N m or N], joint order",
        "J": (
            f"geometric Jacobian (v [m/s]; omega [rad/s]) of {point} per unit joint rate, world "
            f"axes: {rows}, one column per joint, column-major"
        ),
        "position": f"{position}, world axes",
        "T": (
            "tool transform (world from tool; rotation [1], translation [m]), 4x4, column-major"
            + ("" if robot.n_wrench == 6 else f", of the first tool {c_string_literal(robot.tool_names[0])}")
        ),
        "pose": "tool pose (x, y, z [m], psi, theta, phi [rad]), R = Rz(phi) Ry(theta) Rx(psi)",
        "q7": "every joint of the chain [rad or m], the dynamic ones first",
        "tool_jacobian.J": "analytical Jacobian d pose / d q7 (rows: the pose entries; columns: q7), column-major",
        "z": _state_note(robot, loop.controller),
        "q_ref": "reference joint positions [rad or m], joint order",
        "qd_ref": "reference joint velocities [rad/s or m/s], joint order",
        "qdd_ref": "reference joint accelerations [rad/s^2 or m/s^2], joint order",
        f"{ctrl}.F": f"the wrench the law is told (known or guessed; zeros if none) {wrench}, world axes",
        f"{ctrl}.p": f"inertial parameters of the controller's model ({loop.p_controller.size}), parameter order",
        "zdot": "derivative of the controller state z [its units per s], the order of z",
        "F_hat": f"the wrench the controller assumes (its estimate, its input or zero) {wrench}",
        "X": (
            f"closed-loop state (q and qd of the first joint, ..., q and qd of the last [rad, rad/s or m, "
            f"m/s], joint order; then z[0..{n_z - 1}], the controller state)"
        ),
        "forward_dynamics.rcond": (
            "reciprocal condition 1/(|D|_1 |D^-1|_1) of the mass matrix at q (0 where D is "
            "not positive definite), computed even when res[1] is null; below "
            "CASADI_MANIP_RCOND_MIN the call returns CASADI_MANIP_ILL_CONDITIONED"
        ),
        "X0": "initial closed-loop state, the order of X",
        "X_next": "closed-loop state after one RK4 step of h, the order of X",
        "closed_loop_rollout.X": (
            "closed-loop state after each step, one column per step, each the order of X "
            "(joint pairs [rad, rad/s or m, m/s], then z)"
        ),
        "h": "step [s]",
        "t0": "time of X0 [s]",
        "p_plant": f"inertial parameters of the plant ({loop.p_plant.size}), parameter order",
        "p_controller": f"inertial parameters of the controller's model ({loop.p_controller.size}), parameter order",
        "closed_loop_outputs.F": f"the wrench acting on the plant at t {wrench}, world axes",
        "tool": f"{position} at q, world axes",
        "tool_ref": f"{position} at q_ref, world axes",
    }


#: Above this many states the step limit takes the fastest modes only (Arnoldi on Jacobian-vector
#: products, :func:`_fastest_modes`), not every eigenvalue of a dense Jacobian.
_DENSE_STATES = 400


def _step_limit(loop: ClosedLoop, X0: np.ndarray, p_plant=None, p_controller=None) -> float:
    """The largest step at which RK4 keeps every mode of the closed loop linearized at ``X0``
    and ``t = 0`` (:func:`~casadi_manip.control.defaults.step_limit` of the eigenvalues of the
    Jacobian of the closed-loop ODE there); ``inf`` if every mode is neutral."""
    pp = loop.p_plant if p_plant is None else p_plant
    pc = loop.p_controller if p_controller is None else p_controller
    t, X = ca.SX.sym("t"), ca.SX.sym("X", loop.n_x)
    Xdot = loop.ode(t, X, pp, pc)
    if loop.n_x > _DENSE_STATES:
        v = ca.SX.sym("v", loop.n_x)
        jvp = ca.Function("ode_jvp", [t, X, v], [ca.jtimes(Xdot, X, v)])
        lam = _fastest_modes(lambda x: np.array(jvp(0.0, X0, x)).ravel(), loop.n_x)
        if lam is not None:
            return step_limit(lam)
    A = np.array(ca.Function("ode_jacobian", [t, X], [ca.jacobian(Xdot, X)])(0.0, X0))
    check_finite([A], "the closed loop's Jacobian at the start", ("X0",))
    return step_limit(np.linalg.eigvals(A))


def _fastest_modes(matvec, n: int) -> np.ndarray | None:
    """The eigenvalues of largest modulus of the ``n x n`` operator ``matvec``, enough of them to
    hold every one above 0.88 of the largest: along any ray of the left half-plane the RK4
    region reaches between 2.62 and 2.96 (:func:`~casadi_manip.control.defaults.rk4_radius`), so
    the step limit is set by one of those.  ARPACK; ``None`` if it does not converge (then the
    dense eigenvalues)."""
    from scipy.sparse.linalg import ArpackError, ArpackNoConvergence, LinearOperator, eigs

    operator = LinearOperator((n, n), matvec=matvec, dtype=float)
    k = 16
    while k < n - 2:
        try:
            lam = eigs(operator, k=k, which="LM", return_eigenvectors=False, tol=1e-10, maxiter=50 * n)
        except (ArpackNoConvergence, ArpackError):
            return None
        check_finite([lam.real, lam.imag], "the closed loop's Jacobian at the start", ("X0",))
        size = np.abs(lam)
        if size.min() < 0.88 * size.max():
            return lam
        k *= 2
    return None


def largest_stable_step(
    loop: ClosedLoop, X0: np.ndarray, dt: float, p_plant=None, p_controller=None
) -> float:
    """The largest step ``h <= dt`` at which the RK4 step keeps every mode of the closed loop
    linearized at ``X0`` and ``t = 0``: a local estimate of the stability limit of the
    fixed-step loop.

    Each eigenvalue ``lambda`` of the Jacobian of the closed-loop ODE there must have ``h
    lambda`` in the stability region of RK4 (:func:`~casadi_manip.control.defaults.step_limit`:
    ``h |lambda| <= r(arg lambda)``, ``r`` from 2.785 on the negative real axis to 2.83 on the
    imaginary one).  The neutral modes (a wrench or parameter direction the adaptation cannot
    see, eigenvalue 0, which any step maps to 1) set no limit; an unstable mode of the loop
    itself (the open-loop plant of ``feedforward``) counts with the radius of the imaginary
    axis, the step then resolving it.
    """
    return min(as_positive(dt, "dt"), _step_limit(loop, X0, p_plant, p_controller))


def _toml_value(value):
    """A gain as TOML holds it: a bool, a number (a scalar or a multiple of the identity), a
    list (a vector or the diagonal of a diagonal matrix) or a list of lists (a matrix)."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 2 and arr.shape[0] == arr.shape[1]:
        diagonal = np.diag(arr)
        if np.array_equal(arr, np.diag(diagonal)):
            arr = diagonal[0] if np.all(diagonal == diagonal[0]) else diagonal
    return arr.tolist() if arr.ndim else float(arr)


def gains_table(gains: dict) -> dict:
    """``gains`` (keyword names, as :func:`~casadi_manip.control.registry.controller_gains`
    gives them) as a TOML table, the one of a bundle's ``gains.toml`` and of a ``--gains`` file:
    each a number, a list (diagonal entries) or a list of lists (a matrix), ``projection`` a bool.

    Parameters
    ----------
    gains : dict
        Gains by keyword name.
    """
    return {name: _toml_value(value) for name, value in gains.items()}


#: How much below the step limit the scaling a refusal suggests aims (the scaled gains are
#: checked: the suggestion is computed, not guessed).
_SUGGESTION_MARGIN = 0.9


def _significant(value, digits: int = 6):
    """A TOML value of :func:`gains_table` with every number rounded to ``digits`` significant
    digits (a bool as it is)."""
    if isinstance(value, bool):
        return value
    if isinstance(value, list):
        return [_significant(v, digits) for v in value]
    return float(f"{value:.{digits}g}")


def _short_form(robot, gains: dict) -> dict:
    """``gains`` with the matrices that follow from a scalar written as that scalar, so that a
    ``--gains`` file of a few lines makes the same law: ``K`` dropped when it is the default
    for ``Lam`` (:func:`~casadi_manip.control.defaults.damping_gain`), ``Gam_p = gamma_p S^-2``
    as ``gamma_p``, ``R = kappa K^-1`` as ``kappa``."""
    from ..control.defaults import damping_gain
    from ..control.parameter_adaptive import parameter_scales

    out = dict(gains)
    if "R" in out and "K" in out:
        kappa = np.asarray(out["R"]) @ np.asarray(out["K"])
        if np.allclose(kappa, kappa[0, 0] * np.eye(len(kappa)), rtol=0, atol=1e-12 * abs(kappa[0, 0])):
            out.pop("R")
            out["kappa"] = float(kappa[0, 0])
    if (
        "K" in out
        and "Lam" in out
        and np.allclose(out["K"], damping_gain(robot, out["Lam"]), rtol=1e-12, atol=0)
    ):
        out.pop("K")
    if "Gam_p" in out:
        G = np.asarray(out["Gam_p"])
        gamma = np.diag(G) * parameter_scales(robot) ** 2
        if np.array_equal(G, np.diag(np.diag(G))) and np.allclose(gamma, gamma[0], rtol=1e-12, atol=0):
            out.pop("Gam_p")
            out["gamma_p"] = float(gamma[0])
    return out


def _scaled_gains(
    loop: ClosedLoop, q0: np.ndarray, dt: float, limit: float
) -> tuple[float, dict, dict] | None:
    """``(c, table, kept)``: the controller's gains scaled by the bandwidth factor ``c``
    (:func:`~casadi_manip.control.defaults.scale_gains`) at which the loop linearized at the
    start is stable at ``dt``, as the TOML ``table`` of the scaled ones (in their short form,
    :func:`_short_form`, 6 significant digits) and the ``kept`` others (``F_hat0``, ...), checked
    on the loop made with exactly them; ``None`` when the law has no rate to scale or no such
    ``c`` is found in four tries (a mode of the plant itself)."""
    gains = controller_gains(loop.controller)
    if not any(GAIN_RATES.get(name, 0) for name in gains):
        return None
    c = _SUGGESTION_MARGIN * limit / dt
    for _ in range(4):
        short = _short_form(loop.plant, scale_gains(gains, c))
        kept = {k: v for k, v in short.items() if not GAIN_RATES.get(k, 0) and k != "kappa"}
        table = {k: _significant(v) for k, v in gains_table(short).items() if k not in kept}
        try:
            ctrl = make_controller(loop.controller.name, loop.plant, **kept, **table)
        except ValueError:  # scaled out of GAIN_BOUNDS
            return None
        trial = ClosedLoop(loop.plant, ctrl, loop.reference, loop.wrench, loop.controller_wrench)
        got = _step_limit(trial, trial.initial_state(q0, np.zeros(loop.plant.n_dof)))
        if got >= dt:
            return c, table, kept
        c *= _SUGGESTION_MARGIN * got / dt
    return None


def _suggestion(loop: ClosedLoop, q0: np.ndarray, dt: float, limit: float) -> str:
    """What the refusal of :func:`check_fixed_step` adds: the gains that would be stable at ``dt``
    (:func:`_scaled_gains`), as the lines of a ``--gains`` file (a matrix of more than 12
    entries by its rule only)."""
    import tomli_w

    found = _scaled_gains(loop, q0, dt, limit)
    if found is None:
        return ""
    c, table, _ = found
    rates = [k for k in controller_gains(loop.controller) if GAIN_RATES.get(k, 0)]
    rule = ", ".join(
        f"{k} {'times' if GAIN_RATES[k] > 0 else 'divided by'} {c ** abs(GAIN_RATES[k]):.4g}" for k in rates
    )
    shown = {k: v for k, v in table.items() if np.size(v) <= 12}
    # One line per gain (tomli_w writes an array over several lines): "Lam = [ 21.78, 30.49, ]".
    lines = "; ".join(" ".join(tomli_w.dumps({k: v}).split()) for k, v in shown.items())
    rest = sorted(set(table) - set(shown))
    return (
        f"; the law's gains scaled by c = {c:.3g} would be stable at dt = {dt:g} s ({rule}): pass them with "
        f"--gains FILE.toml holding {lines}"
        + (f" and {', '.join(rest)} scaled as said (too long to show)" if rest else "")
    )


def check_fixed_step(loop: ClosedLoop, q0: np.ndarray, dt: float, t_final: float) -> None:
    """Refuse a step at which the example's fixed-step closed loop is unstable: run it in Python
    (RK4 at ``dt``, as the generated example does) and linearize it at the start
    (:func:`largest_stable_step`); raise ``ValueError`` naming ``dt`` and the estimated
    stability limit if the state diverges or if ``dt`` is beyond the limit (a loop that stays
    finite, far from its reference).  The message also gives the law's gains scaled to be
    stable at ``dt``, computed and checked (:func:`_scaled_gains`), as the lines of a
    ``--gains`` file."""
    from ..simulate.closed_loop import SimulationError

    X0 = loop.initial_state(q0, np.zeros(loop.plant.n_dof))
    limit = _step_limit(loop, X0)
    diverged = None
    try:
        loop.run(q0, np.zeros(loop.plant.n_dof), t_final=t_final, dt=dt, method="rk4")
    except SimulationError as exc:
        diverged = exc
    if diverged is None and dt <= limit:
        return
    what = f"diverges ({diverged})" if diverged is not None else "is unstable at its start"
    raise ValueError(
        f"dt = {dt:g} s (--dt): the fixed-step (RK4) closed loop of the example {what}; "
        f"its linearization at the start is stable up to about dt = {min(dt, limit):.3g} s"
        + _suggestion(loop, q0, dt, limit)
    ) from None


def shared_values(q0, csv: list[str]) -> dict[str, str]:
    """The template values every bundle fills alike: the start ``q0`` (shown and as C doubles),
    the example's CSV header row ``csv`` (encoded), the thread-safety notes and the warning flags."""
    return {
        "q0": ", ".join(f"{v:g}" for v in q0),
        "q0_c": ", ".join(repr(float(v)) for v in q0),
        "csv_header": _c_lines(csv_row(csv) + "\n"),
        "thread_safety": "\n\n".join(THREAD_SAFETY),
        "warnings": " ".join(f for f in STRICT_FLAGS if f.startswith("-W")),
    }


def generate_bundle_c(lean_fns, folder, notes: dict, preamble: str, **options):
    """``(interfaces, work)``: the bundle's C of ``lean_fns`` written in ``folder``
    (``generate_c`` with ``avoid_stack``: every intermediate in the caller's ``w``, so that
    the deployed code keeps no large arrays on the stack; and the return codes), checked
    reentrant, with each Function's interface and work sizes as the header gives them (what
    the README and work_sizes.json show).  ``options`` go to ``generate_c`` (``rcond=``)."""
    source, header = generate_c(
        lean_fns,
        C_NAME,
        folder,
        notes=notes,
        preamble=preamble,
        avoid_stack=True,
        return_codes=True,
        **options,
    )
    check_reentrant(source.read_text())
    sizes = header_work_sizes(header.read_text())
    interfaces = [FunctionInterface.of(f, notes, sizes[f.name()]) for f in lean_fns]
    return interfaces, {f.name: f.work for f in interfaces}


def write_bundle(
    out: str | Path,
    robot,
    controller: str | Controller = "adaptive",
    *,
    gains: dict | None = None,
    dt: float = 1e-3,
    t_final: float = 1.0,
    reference: Signal | None = None,
    wrench: Signal | ArrayLike | None = None,
    q0: ArrayLike | None = None,
    controller_wrench: Signal | ArrayLike | None = None,
    summary: tuple[str, str] | None = None,
) -> Bundle:
    """Write the deployment bundle of ``robot`` and ``controller`` into ``out`` (created,
    written all or nothing) and return what it holds.

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model.
    controller : str or Controller
        A name of the controller registry (``control.CONTROLLERS``), or a controller made for
        ``robot`` (``make_controller``).
    gains : dict, optional
        The gains of a controller given by name, by the keyword names of its law
        (``make_controller``); default the law's defaults.  The bundle's ``gains.toml`` holds
        the gains it used, in the form ``casadi-manip codegen --gains`` reads back.
    dt, t_final : float
        The example's fixed step and duration [s]; ``dt`` is also the period of
        ``control_loop.c``.
    reference, wrench, controller_wrench : optional
        The example's scenario, see :func:`bundle_closed_loop` for the defaults.
    summary : (str, str), optional
        What the example runs, as a title for a C comment and a sentence of the README
        (plain text: letters, digits, spaces and ``,;:'().-``); default: which reference and
        wrench (their Function names).
    q0 : array_like, optional
        The example's initial joint positions (default ``robot.q_home``), at rest.

    Returns
    -------
    Bundle
        The folder, the step and each function's work sizes.

    Notes
    -----
    Every argument, ``out`` and the memory are checked before anything is built: the
    example's rollout has ``t_final / dt`` steps, and building it takes memory in
    proportion (:func:`~casadi_manip.codegen.generate.rollout_memory`).  ``out`` is
    written all or nothing and, when complete, replaces the folder as a whole (what it
    held before is gone: :func:`casadi_manip._output.output_folder`).
    """
    check_output_folder(out, "out")
    summary = _check_summary(summary)
    dt, t_final = as_positive(dt, "dt"), as_positive(t_final, "t_final")
    if dt > t_final:
        raise ValueError(f"dt must be in (0, t_final], got {dt}")
    steps = t_final / dt
    check_memory(
        rollout_memory(steps),
        f"dt={dt:g} (--dt) with t_final={t_final:g}",
        f"the example's closed-loop rollout has t_final / dt = {steps:.3g} steps; use a larger dt",
    )
    robot, loop = bundle_closed_loop(
        robot,
        controller,
        reference=reference,
        wrench=wrench,
        controller_wrench=controller_wrench,
        gains=gains,
    )
    q0 = np.asarray(robot.q_home, dtype=float) if q0 is None else as_vector(q0, robot.n_dof, "q0")
    check_fixed_step(loop, q0, dt, t_final)
    scenario = summary if summary is not None else _scenario(robot, loop, reference is None, wrench is None)
    return write_folder(out, lambda tmp: _write_bundle_into(tmp, robot, loop, dt, t_final, q0, scenario))


def write_folder(out: str | Path, write) -> Bundle:
    """``write(folder)`` into a private folder that replaces ``out`` as a whole once it returns
    (:func:`casadi_manip._output.output_folder`: all or nothing); the :class:`Bundle` it returns,
    with ``out`` as its folder.  An ``OSError`` (a full disk) names the file of ``out``, not of
    the private folder.

    Parameters
    ----------
    out : str or Path
        The bundle's folder (checked before by :func:`~casadi_manip._output.check_output_folder`).
    write : callable
        ``write(folder) -> Bundle``: writes every file into ``folder``.
    """
    out = Path(out)
    with output_folder(out) as tmp:
        try:
            bundle = write(tmp)
        except OSError as exc:
            raise _shown_in(exc, tmp, out) from None
    return dataclasses.replace(bundle, folder=out)


def _shown_in(exc: OSError, tmp: Path, out: Path) -> OSError:
    """``exc`` with a file of ``tmp`` named as the same file of ``out``."""
    name = exc.filename
    if name is not None and Path(name).is_relative_to(tmp):
        name = str(out / Path(name).relative_to(tmp))
    return OSError(exc.errno, exc.strerror or str(exc), name)


def _scenario(robot, loop: ClosedLoop, default_reference: bool, default_wrench: bool) -> tuple[str, str]:
    """A title for a C comment and a Markdown sentence that say what the example runs
    (names encoded for each: :mod:`~.encode`)."""
    reference = loop.reference.function.name()
    if default_reference:
        ref = (
            "the reference `q_home + a (1 - cos(2 pi t)) / 2` of every joint, `a` 0.1 rad or m, at most a "
            "quarter of the joint's range and within its limits (`home_reference`)"
        )
    else:
        ref = f"the reference {markdown_text(reference)}"
    wrench = "no wrench" if default_wrench else f"the wrench {markdown_text(loop.wrench.function.name())}"
    return (
        f"The robot {c_string_literal(robot.model)} on {c_string_literal(reference)}",
        f"the closed loop on {ref}, {wrench}",
    )


def _loop_rate(dt: float) -> dict[str, str]:
    """The placeholders of ``control_loop.c`` and the README for the period ``dt``: the period in
    whole nanoseconds, the rate (``1 kHz``, ``500 Hz``), the period in seconds and the cycles of
    10 s (the loop's default run)."""
    period_ns = max(1, round(dt * 1e9))
    hz = 1e9 / period_ns
    khz = hz / 1e3
    rate = f"{khz:.6g} kHz" if khz >= 1 and abs(khz - round(khz)) < 1e-9 else f"{hz:.6g} Hz"
    return {
        "period_ns": str(period_ns),
        "rate": rate,
        "period": f"{period_ns / 1e9:.9g}",
        "cycles": str(max(1, round(10.0 / (period_ns / 1e9)))),
    }


def check_rules(runs: list[str], also: str = "") -> dict[str, str]:
    """The placeholders of the ``check`` target of ``Makefile`` and ``CMakeLists.txt``.

    Parameters
    ----------
    runs : list of str
        The commands ``make check`` runs, in order: a program of the bundle and its arguments
        (fixed words, no name from a user's file).
    also : str
        What completes the templates' comment "the allocation check (``make check`` builds and
        runs it...)".
    """
    programs = " ".join(dict.fromkeys(run.split()[0] for run in runs))
    return {
        "check_needs": programs,
        "check_runs": "\n".join(f"\t./{run}" for run in runs),
        "cmake_check": " ".join(f"COMMAND {run}" for run in runs) + f" DEPENDS {programs}",
        "check_also": also,
    }


def _gains_file(ctrl) -> str:
    """``gains.toml``: the gains the bundle's controller was made with (:func:`gains_table`),
    written by ``tomli_w`` after a fixed comment; ``codegen --gains`` reads it back."""
    import tomli_w

    return (
        f"# The gains of the bundle's {ctrl.name} controller, by the keyword names of its law (SI units):\n"
        "# a number (times the identity), a list (diagonal entries) or a list of lists (a matrix).\n"
        "# Edit them and pass the file back: casadi-manip codegen ... --gains gains.toml\n"
        + tomli_w.dumps(gains_table(controller_gains(ctrl)))
    )


def _write_bundle_into(
    out: Path, robot, loop: ClosedLoop, dt: float, t_final: float, q0: np.ndarray, scenario: tuple[str, str]
) -> Bundle:
    n_steps = round(t_final / dt)
    ctrl = loop.controller
    available = robot.functions.available()
    functions = [
        (robot.check_functions if n in _RCOND else robot.functions)[n]
        for n in (*_ROBOT_FUNCTIONS, *(k for k in _KINEMATICS if k in available))
    ]
    functions += [ctrl.function, loop.rk4_step, loop.outputs, loop.rollout(n_steps)]
    lean_fns = [lean(f) for f in functions]
    _check_inputs(ctrl.function, CONTROLLER_INPUTS)
    _check_inputs(loop.rk4_step, _STEP_INPUTS)
    _check_inputs(loop.outputs, _OUTPUTS_INPUTS)
    if ctrl.function.name_out()[:2] != CONTROLLER_OUTPUTS[:2]:
        raise RuntimeError(
            f"{ctrl.name} returns {ctrl.function.name_out()}; the bundle's C expects tau, zdot first"
        )
    notes = _notes(robot, loop)
    interfaces, work = generate_bundle_c(lean_fns, out, notes, _preamble(robot, loop), rcond=_RCOND)
    X0 = loop.initial_state(q0, np.zeros(robot.n_dof))
    names_out = loop.outputs.name_out()
    f_hat_out, tau_out = names_out.index("F_hat"), names_out.index("tau")
    n_f_hat = loop.outputs.size1_out(f_hat_out)
    if n_f_hat == len(_F_HAT_LABELS):
        labels = _F_HAT_LABELS
    elif n_f_hat == robot.n_wrench:  # several tools: each one's columns end in its name
        labels = tuple(f"{label}_{tool}" for tool in robot.tool_names for label in _F_HAT_LABELS)
    else:
        labels = tuple(f"F_hat{i}" for i in range(n_f_hat))
    joints = robot.joint_names
    csv = [
        "t",
        *(f"q_{j}" for j in joints),
        *(f"qd_{j}" for j in joints),
        *(f"tau_{j}" for j in joints),
        *labels,
    ]
    title, scenario = scenario
    macros = joint_macros(joints)
    ctrl_if = next(f for f in interfaces if f.name == ctrl.name)
    values = {
        "c_name": C_NAME,
        "model_c": c_string_literal(robot.model),
        "model_md": markdown_text(robot.model),
        "controller": ctrl.name,
        "n_dof": robot.n_dof,
        "n_x": loop.n_x,
        "n_z": ctrl.n_z,
        "n_f": ctrl.function.size1_in(CONTROLLER_INPUTS.index("F")),
        "n_f_hat": n_f_hat,
        "n_steps": n_steps,
        "tau_out": tau_out,
        "f_hat_out": f_hat_out,
        "dt": repr(dt),
        **_loop_rate(dt),
        "joint_table": "\n".join(
            f"| {i} | {markdown_text(j)} | `{m}` |"
            for i, (j, m) in enumerate(zip(joints, macros, strict=True))
        ),
        "n_p_plant": loop.p_plant.size,
        "p_plant": _c_array(loop.p_plant),
        "n_p_controller": loop.p_controller.size,
        "p_controller": _c_array(loop.p_controller),
        "x0": _c_array(X0),
        "z0": _c_array(ctrl.z0),
        **shared_values(q0, csv),
        **check_rules(["check_noalloc"]),
        "scenario_title": title,
        "scenario": scenario,
        "controller_signature": ctrl_if.signature(),
        "controller_args": ", ".join(["&t", *ctrl.function.name_in()[1:]]),
        "controller_results": ", ".join(ctrl.function.name_out()),
        "signature_table": signature_table(interfaces),
        "work_table": work_table(interfaces),
        "allocation_counter": allocation_counter_c(),
        "return_codes": "\n".join(f"- `{m}` ({v}): {text}." for m, (v, text) in RETURN_CODES.items()),
        "rcond_min": repr(RCOND_MIN),
    }
    for name in _TEMPLATES:
        write_file(out / name, _fill(name, values))
    write_file(out / "work_sizes.json", json.dumps(work, indent=2) + "\n")
    write_file(out / "gains.toml", _gains_file(ctrl))
    return Bundle(out, ctrl.name, robot.model, dt, n_steps, work, robot.n_dof, loop.n_x, tuple(joints))
