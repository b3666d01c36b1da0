"""The deployment bundle of a whole-body law on a wheeled robot (issue 21): C, header, build
files, an example closed loop.

:func:`write_wheeled_bundle` writes the folder of a
:class:`~casadi_manip.control.whole_body.WholeBodyController` built for a
:class:`~casadi_manip.model.wheeled.WheeledRobot`: the generated C of three functions,

* ``whole_body(q, nu, x_ref, xd_ref, xdd_ref, F, p) -> (tau, e)``: the law, as built;
* ``plant_step(X, tau, h, F, p) -> X_next``: one classical RK4 step over ``h`` of the reduced
  dynamics ``(q, nu)' = (G(q) nu, nudot(q, nu, tau, F, p))``, the torques held, the state
  ``X = (q, nu)`` not interleaved (the step of
  :func:`~casadi_manip.simulate.whole_body.simulate_whole_body`);
* ``tool_reference(t) -> (x_ref, xd_ref, xdd_ref)``: the example's reference, its velocity
  and acceleration by automatic differentiation;

a header with the sizes and the index macros of ``q``, ``nu`` and ``tau``
(``CASADI_MANIP_JOINT_*``, ``CASADI_MANIP_NU_*``, ``CASADI_MANIP_TAU_*``), and ``example.c``,
which runs the loop of ``simulate_whole_body`` (the law every ``dt``, its torques held, one
RK4 step of the plant per period) from ``q0`` at rest and prints the CSV of ``t, q, nu, tau,
e``.  The default reference moves the tool by :data:`DEFAULT_TRAVEL` along the base's heading
at ``q0`` with a quintic over ``t_final`` (:func:`quintic_reference`, :func:`heading`).

What the joint-space bundle (:mod:`~casadi_manip.codegen.bundle`) has is reused: the output
folder written all or nothing, the C encoding of the names, the header's conventions and return
codes, ``Makefile`` and ``CMakeLists.txt`` (``make check`` runs the example, then the
allocation check), the allocation counter and the reentrancy check.  ``timing.c`` and
``control_loop.c`` call ``whole_body``.
"""

from __future__ import annotations

import json
import math
import textwrap
from collections.abc import Callable
from pathlib import Path

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._checks import NumericalError, as_instance, as_positive, as_vector
from .._output import check_output_folder
from ..control.whole_body import WholeBodyController
from ..model.wheeled import DifferentialDrive, WheeledRobot
from ..simulate.closed_loop import rk4_step
from ..simulate.whole_body import reference_function
from .bundle import (
    _WRENCH,
    C_NAME,
    JOINT_MACRO_PREFIX,
    THREAD_SAFETY,
    Bundle,
    _c_array,
    _check_inputs,
    _fill,
    _loop_rate,
    _per_tool,
    allocation_counter_c,
    c_comment,
    check_rules,
    generate_bundle_c,
    index_macros,
    joint_macros,
    parameter_lines,
    shared_values,
    write_folder,
)
from .encode import c_string_literal, markdown_text
from .generate import RETURN_CODES, lean, write_file
from .interface import signature_table, work_table

__all__ = [
    "DEFAULT_TRAVEL",
    "DEFAULT_T_FINAL",
    "NU_MACRO_PREFIX",
    "TAU_MACRO_PREFIX",
    "heading",
    "plant_step_function",
    "quintic_reference",
    "write_wheeled_bundle",
]

#: How far the default reference moves the tool [m], along the base's heading at ``q0``.
DEFAULT_TRAVEL = 0.1
#: The example's default duration [s], the time of the default move.
DEFAULT_T_FINAL = 2.0
#: Prefixes of the header's macros of the pseudo-velocities and of the torques.
NU_MACRO_PREFIX = "CASADI_MANIP_NU_"
TAU_MACRO_PREFIX = "CASADI_MANIP_TAU_"
#: The law's inputs and outputs the C templates rely on, checked before anything is written.
_LAW_INPUTS = ["q", "nu", "x_ref", "xd_ref", "xdd_ref", "F", "p"]
_LAW_OUTPUTS = ["tau", "e"]
#: The files of the bundle and their templates (``templates/<template>.in``).
_TEMPLATES = {
    "example.c": "wheeled_example.c",
    "check_noalloc.c": "wheeled_check_noalloc.c",
    "timing.c": "wheeled_timing.c",
    "control_loop.c": "wheeled_control_loop.c",
    "Makefile": "Makefile",
    "CMakeLists.txt": "CMakeLists.txt",
    "README.md": "wheeled_README.md",
}
#: What ``make check`` runs: the example (its CSV into example.csv), then the allocation check.
_CHECK = ["example example.csv", "check_noalloc"]
#: Where each wheel sits, by the base's order of the wheels.
_PLACES = {
    DifferentialDrive: ("left", "right"),
}
_MECANUM_PLACES = ("front-left", "front-right", "rear-left", "rear-right")


def quintic_reference(start: ArrayLike, offset: ArrayLike, duration: float) -> Callable[[ca.SX], ca.SX]:
    """The reference ``x(t) = start + offset s(u)``, ``u = min(max(t / duration, 0), 1)``,
    ``s(u) = 10 u^3 - 15 u^4 + 6 u^5``: from ``start`` at rest to ``start + offset`` at rest
    (zero velocity and acceleration at both ends), then held.

    Parameters
    ----------
    start, offset : array_like, shape (3,)
        The tool's start and its displacement [m], world axes.
    duration : float
        The time of the move [s], positive.

    Returns
    -------
    callable
        ``reference(t)`` of a CasADi time ``t``: a 3-entry column.
    """
    x0, d = ca.DM(as_vector(start, 3, "start")), ca.DM(as_vector(offset, 3, "offset"))
    T = as_positive(duration, "duration")

    def reference(t):
        u = ca.fmin(ca.fmax(t / T, 0.0), 1.0)
        return x0 + d * (10 * u**3 - 15 * u**4 + 6 * u**5)

    return reference


def heading(model: WheeledRobot, q: ArrayLike) -> np.ndarray:
    """The base's heading at ``q`` in the world (the heading frame's x axis, docs/mobile.md),
    a unit vector: ``cos(yaw) e_x + sin(yaw) e_y``, with ``e_x`` and ``e_y`` the world directions
    of the base's x and y joints (the derivatives of the tool's position along them: prismatic
    joints at the root move the whole robot).

    Parameters
    ----------
    model : WheeledRobot
    q : array_like, shape (n_q,)
        Joint positions [m, rad].
    """
    as_instance(model, WheeledRobot, "model")
    q = as_vector(q, model.n_q, "q")
    ix, iy, iyaw = (model.joint_names.index(name) for name in model.base.base)
    s = ca.SX.sym("q", model.n_q)
    jacobian = ca.Function(
        "tool_jacobian", [s], [ca.jacobian(model.robot.functions["tool_transform"](s)[0:3, 3], s)]
    )
    J = np.array(jacobian(q))
    return math.cos(q[iyaw]) * J[:, ix] + math.sin(q[iyaw]) * J[:, iy]


def plant_step_function(model: WheeledRobot) -> ca.Function:
    """``plant_step(X, tau, h, F, p) -> X_next``: one classical RK4 step over ``h`` of the reduced
    dynamics of ``model``, ``X = (q, nu)`` (not interleaved), ``X' = (G(q) nu,
    forward_dynamics(q, nu, tau, F, p))``, the torques ``tau`` and the wrench ``F`` held.

    Parameters
    ----------
    model : WheeledRobot
    """
    as_instance(model, WheeledRobot, "model")
    n_q, robot = model.n_q, model.robot
    X, tau, h = ca.SX.sym("X", n_q + model.n_nu), ca.SX.sym("tau", model.n_act), ca.SX.sym("h")
    F, p = ca.SX.sym("F", robot.n_wrench), ca.SX.sym("p", robot.n_params)
    G, fd = model.functions["velocity_map"], model.functions["forward_dynamics"]

    def rhs(_t, state, _lo, _hi):
        q, nu = state[:n_q], state[n_q:]
        return ca.vertcat(G(q) @ nu, fd(q, nu, tau, F, p))

    return ca.Function(
        "plant_step",
        [X, tau, h, F, p],
        [rk4_step(rhs, ca.SX(0.0), X, h)],
        ["X", "tau", "h", "F", "p"],
        ["X_next"],
        {"cse": True},
    )


def _sampled_radius(bandwidth: float, damping_ratio: float, dt: float) -> float:
    """The spectral radius of the error's sampled dynamics under a law held over ``dt``: a
    double integrator ``e'' = a`` with ``a = -w^2 e - 2 zeta w e'`` computed at each sample and
    held (the exact model); below 1 the sampled loop is stable."""
    w, z, h = bandwidth, damping_ratio, dt
    step = np.array([[1 - w * w * h * h / 2, h - z * w * h * h], [-w * w * h, 1 - 2 * z * w * h]])
    return float(np.abs(np.linalg.eigvals(step)).max())


def _check_period(controller: WholeBodyController, dt: float) -> None:
    """``ValueError`` naming ``dt`` if the law held over ``dt`` is unstable: its task loop
    (``bandwidth``, ``damping_ratio``) or its posture loop (``posture_bandwidth``, damping 1)."""
    for what, w, z in (
        ("task", controller.bandwidth, controller.damping_ratio),
        ("posture", controller.posture_bandwidth, 1.0),
    ):
        rho = _sampled_radius(w, z, dt)
        if rho >= 1.0:
            stable, unstable = 0.0, dt  # the largest stable period, by bisection
            for _ in range(60):
                mid = 0.5 * (stable + unstable)
                stable, unstable = (mid, unstable) if _sampled_radius(w, z, mid) < 1.0 else (stable, mid)
            raise ValueError(
                f"dt = {dt:g} s (--dt): the whole-body law held over dt is unstable: its {what} error, a double "
                f"integrator under the acceleration -w^2 e - 2 zeta w e' held over each period (w = {w:g} rad/s, "
                f"zeta = {z:g}), grows by a factor {rho:.3g} per period; it is stable up to about dt = "
                f"{stable:.3g} s: use a smaller dt or a lower bandwidth"
            )


def _wheel_notes(model: WheeledRobot) -> list[tuple[str, str, bool]]:
    """``(joint, place, drives forward)`` of each wheel, in the base's order: whether a positive
    joint rate drives the base forward, read from the no-slip residuals ``A(q) qd`` (row ``k``
    is wheel ``k``'s slip speed, ``... - r omega_k``, ``omega_k`` its forward-driving rate; the
    wheels' columns of ``A`` do not depend on ``q``)."""
    A = model.constraint_matrix(model.robot.q_home)
    wheels = model.base.wheels
    places = _PLACES.get(type(model.base), _MECANUM_PLACES)
    return [(w, places[k], bool(A[k, model.joint_names.index(w)] < 0)) for k, w in enumerate(wheels)]


def _unit(joint, rate: bool = False, force: bool = False) -> str:
    """The unit of a joint's position, rate or torque."""
    revolute = joint.kind == "revolute"
    if force:
        return "N m" if revolute else "N"
    return ("rad" if revolute else "m") + ("/s" if rate else "")


def write_wheeled_bundle(
    controller: WholeBodyController,
    out: str | Path,
    *,
    dt: float = 1e-3,
    t_final: float = DEFAULT_T_FINAL,
    reference: Callable[[ca.SX], object] | None = None,
    offset: ArrayLike | None = None,
    q0: ArrayLike | None = None,
) -> Bundle:
    """Write the deployment bundle of a whole-body law on a wheeled robot into ``out`` (created,
    written all or nothing) and return what it holds (module docstring).

    Parameters
    ----------
    controller : WholeBodyController
        The law, :func:`~casadi_manip.control.whole_body.whole_body_tracking` of a
        :class:`~casadi_manip.model.wheeled.WheeledRobot`; its gains are compiled into the C.
    out : str or Path
        The folder, replaced as a whole when the bundle is complete (what it held is gone).
    dt : float
        The control period [s] of the example (and of ``control_loop.c``): the law's torques
        are held over it, the plant takes one RK4 step of it.
    t_final : float
        The example's duration [s], a multiple of ``dt`` (and the time of the default move).
    reference : callable, optional
        ``reference(t) -> x_ref``, the tool's position [m, world axes] as 3 CasADi expressions
        of an SX time ``t`` (as :func:`~casadi_manip.simulate.simulate_whole_body` takes it),
        generated as C; default :func:`quintic_reference` from the tool at ``q0`` by ``offset``
        over ``t_final``.
    offset : array_like, shape (3,), optional
        The default reference's move [m, world axes]; default :data:`DEFAULT_TRAVEL` along the
        base's heading at ``q0`` (:func:`heading`).  Not with ``reference``.
    q0 : array_like, shape (n_q,), optional
        The example's start, at rest (``nu = 0``); default the robot's ``q_home``.

    Returns
    -------
    Bundle
        The folder, the period, the number of steps and each function's work sizes
        (``controller`` is ``"whole_body"``, ``n_dof`` the number of joints ``n_q``, ``n_x``
        that of the state ``n_q + n_nu``).

    Raises
    ------
    ValueError
        Before anything is written, naming the argument: ``out`` refused
        (:func:`~casadi_manip._output.check_output_folder`), a controller that is not a
        whole-body law of a wheeled robot, a ``dt`` or ``t_final`` that is not positive, a
        ``t_final`` that is not a multiple of ``dt``, a ``dt`` at which the law held over each
        period is unstable, ``reference`` and ``offset`` both given, a bad ``reference``,
        ``offset`` or ``q0``; the example's closed loop, run in Python first
        (:func:`~casadi_manip.simulate.simulate_whole_body`), leaving the finite numbers.

    Notes
    -----
    ``example.c`` runs the loop of ``simulate_whole_body(controller, reference, q0,
    t_final=t_final, dt=dt)``, whose results it reproduces to rounding (tests/codegen/
    test_wheeled_bundle.py); the inertial parameters of the plant and of the law's model are
    the nominal ones, and no tool wrench acts.
    """
    from ..simulate.whole_body import simulate_whole_body

    check_output_folder(out, "out")
    as_instance(controller, WholeBodyController, "controller")
    model = controller.model
    if not isinstance(model, WheeledRobot):
        raise ValueError(
            "controller must be a whole-body law of a WheeledRobot (whole_body_tracking(WheeledRobot(...))), got "
            f"one of a {type(model).__name__}; a robot whose every joint is driven has the joint-space bundle, "
            "write_bundle"
        )
    dt, t_final = as_positive(dt, "dt"), as_positive(t_final, "t_final")
    _check_period(controller, dt)
    q0 = np.asarray(model.robot.q_home, dtype=float) if q0 is None else as_vector(q0, model.n_q, "q0")
    if reference is not None and offset is not None:
        raise ValueError("offset moves the default reference: give reference or offset, not both")
    if reference is None:
        start = np.array(model.robot.functions["tool_transform"](q0)[0:3, 3]).ravel()
        move = DEFAULT_TRAVEL * heading(model, q0) if offset is None else as_vector(offset, 3, "offset")
        reference = quintic_reference(start, move, t_final)
        scenario = (
            "The tool moved by a quintic",
            f"the tool moved by `({', '.join(f'{v:.6g}' for v in move + 0.0)})` m (world axes"
            + (f", {DEFAULT_TRAVEL:g} m along the base's heading at `q0`" if offset is None else "")
            + f") from where it is at `q0`, along the quintic `10 u^3 - 15 u^4 + 6 u^5` of `u = t / {t_final:g} s`, "
            "at rest at both ends",
        )
    else:
        scenario = ("The reference given", "the tool tracking the reference given to `write_wheeled_bundle`")
    ref = reference_function(reference)
    try:  # the example's own loop, in Python first: t_final a multiple of dt, the run finite
        run = simulate_whole_body(controller, reference, q0, t_final=t_final, dt=dt)
    except NumericalError as exc:
        raise ValueError(
            f"the example's closed loop, run in Python first, is not finite ({exc}): a smaller dt (--dt), another "
            "reference or start"
        ) from None
    n_steps = run.t.size - 1
    functions = [ref, controller.function, plant_step_function(model)]
    return write_folder(
        out, lambda folder: _write_into(folder, controller, functions, dt, t_final, n_steps, q0, scenario)
    )


def _base_text(model: WheeledRobot, quote: Callable[[str], str]) -> str:
    """``a differential drive (left "l", right "r"; wheel radius 0.1 m, track 0.5 m)`` or the
    mecanum base's, each name through ``quote`` (the encoder of the place it goes)."""
    base = model.base
    wheels = ", ".join(f"{place} {quote(name)}" for name, place, _ in _wheel_notes(model))
    if isinstance(base, DifferentialDrive):
        return f"a differential drive ({wheels}; wheel radius {base.radius!r} m, track {base.track!r} m)"
    return (
        f"four mecanum wheels ({wheels}; wheel radius {base.radius!r} m, half length {base.half_length!r} m, "
        f"half width {base.half_width!r} m)"
    )


def _notes(model: WheeledRobot) -> dict[str, str]:
    """What each input and output of the three functions holds, for the header's comment blocks."""
    robot = model.robot
    wrench = _per_tool(robot, _WRENCH)
    return {
        "t": "time [s]",
        "x_ref": "the tool's reference position (x, y, z) [m], world axes",
        "xd_ref": "the tool's reference velocity [m/s], world axes",
        "xdd_ref": "the tool's reference acceleration [m/s^2], world axes",
        "q": (
            "joint positions [m or rad], joint order (CASADI_MANIP_JOINT_*): the base's x, y [m] and yaw "
            "[rad] among them"
        ),
        "nu": (
            "pseudo-velocities [rad/s or m/s] (CASADI_MANIP_NU_*): the independent wheels' joint rates, then "
            "the other joints' rates; qd = G(q) nu"
        ),
        "F": f"the known tool wrench {wrench}, world axes (the load the motors bear); zeros if none",
        "whole_body.p": f"inertial parameters of the law's model ({robot.n_params}), parameter order",
        "plant_step.p": f"inertial parameters of the plant ({robot.n_params}), parameter order",
        "plant_step.F": f"the tool wrench acting on the plant {wrench}, world axes",
        "tau": "torques [N m or N] (CASADI_MANIP_TAU_*): every wheel's, then the other joints'",
        "e": "the tool's error x_ref - x(q) [m], world axes",
        "X": (
            "plant state (q, nu), not interleaved: the CASADI_MANIP_N_JOINTS joint positions [m or rad], then "
            "the CASADI_MANIP_N_NU pseudo-velocities [rad/s or m/s]"
        ),
        "h": "step [s]: tau and F held over it",
        "X_next": "plant state after one RK4 step of h, the order of X",
    }


def _preamble(model: WheeledRobot, wheels: list[tuple[str, str, bool]]) -> str:
    """The header's description of the robot and its state: the base, the order of ``q``,
    ``nu`` and ``tau`` (their index macros, each name a C string literal), the sense of each
    wheel's rate, the parameter order, what threads may do and what ``mem`` is."""
    robot = model.robot
    body = [
        f"Robot {c_string_literal(robot.model)} on {_base_text(model, c_string_literal)}: {model.n_q} joints,",
        f"{model.n_nu} pseudo-velocities, {model.n_act} torques; the whole-body law whole_body.",
        "State (q, nu), not interleaved: X = (q[0 .. CASADI_MANIP_N_JOINTS - 1], nu[0 .. CASADI_MANIP_N_NU - 1]);",
        "the joint rates are qd = G(q) nu (the wheels roll without slipping).",
        f"q: joint positions in joint order, the {JOINT_MACRO_PREFIX}* macros below (the base's x, y, yaw among them).",
        f"nu: the pseudo-velocities, the {NU_MACRO_PREFIX}* macros: the independent wheels' joint rates, then",
        "  every other joint's rate. A wheel's entry is its joint's rate in the robot file's sign, not a",
        "  forward-driving rate:",
        *(
            f"  {c_string_literal(name)} ({place} wheel): a positive rate drives the base "
            f"{'forward' if forward else 'backward'}"
            + (
                ""
                if name in model.pseudo_velocity_names
                else " (not in nu: its rate follows from the others')"
            )
            for name, place, forward in wheels
        ),
        f"tau: the torques, the {TAU_MACRO_PREFIX}* macros: every wheel's [N m], then the other joints'.",
        *parameter_lines(robot, "p"),
        "Units: SI; [rad or m] means rad for a revolute joint and m for a prismatic one.",
        *(line for text in THREAD_SAFETY for line in textwrap.wrap(text, 96)),
    ]
    macros = [
        *index_macros(model.joint_names, JOINT_MACRO_PREFIX, "CASADI_MANIP_N_JOINTS"),
        *index_macros(model.pseudo_velocity_names, NU_MACRO_PREFIX, "CASADI_MANIP_N_NU"),
        *index_macros(model.actuated_names, TAU_MACRO_PREFIX, "CASADI_MANIP_N_TAU"),
        f"#define CASADI_MANIP_N_X {model.n_q + model.n_nu}",
    ]
    return "\n".join([c_comment(body), *macros])


def _tables(model: WheeledRobot, controller: WholeBodyController, wheels) -> dict[str, str]:
    """The README's tables of ``q``, ``nu`` (with the law's weights) and ``tau``, names encoded."""
    robot = model.robot
    joint = {j.name: j for j in robot.coordinate_joints}
    forward = {name: (place, fwd) for name, place, fwd in wheels}

    def nu_meaning(name: str) -> str:
        unit = _unit(joint[name], rate=True)
        if name in forward:
            place, fwd = forward[name]
            return (
                f"the {place} wheel's joint rate [{unit}]: positive drives {'forward' if fwd else 'backward'}"
            )
        return f"joint rate [{unit}]"

    def rows(names, macros, cell) -> str:
        return "\n".join(
            f"| {i} | {markdown_text(n)} | `{m}` | {cell(i, n)} |"
            for i, (n, m) in enumerate(zip(names, macros, strict=True))
        )

    return {
        "joint_table": rows(model.joint_names, joint_macros(model.joint_names), lambda i, n: _unit(joint[n])),
        "nu_table": rows(
            model.pseudo_velocity_names,
            joint_macros(model.pseudo_velocity_names, NU_MACRO_PREFIX),
            lambda i, n: f"{nu_meaning(n)} | {float(controller.weights[i])!r}",
        ),
        "tau_table": rows(
            model.actuated_names,
            joint_macros(model.actuated_names, TAU_MACRO_PREFIX),
            lambda i, n: _unit(joint[n], force=True),
        ),
    }


def _write_into(
    folder: Path,
    controller: WholeBodyController,
    functions: list[ca.Function],
    dt: float,
    t_final: float,
    n_steps: int,
    q0: np.ndarray,
    scenario: tuple[str, str],
) -> Bundle:
    model = controller.model
    assert isinstance(model, WheeledRobot)
    robot = model.robot
    _check_inputs(controller.function, _LAW_INPUTS)
    if controller.function.name_out() != _LAW_OUTPUTS:
        raise RuntimeError(
            f"whole_body returns {controller.function.name_out()}; the bundle's C expects {_LAW_OUTPUTS}"
        )
    lean_fns = [lean(f) for f in functions]
    notes = _notes(model)
    wheels = _wheel_notes(model)
    interfaces, work = generate_bundle_c(lean_fns, folder, notes, _preamble(model, wheels))
    csv = [
        "t",
        *(f"q_{j}" for j in model.joint_names),
        *(f"nu_{j}" for j in model.pseudo_velocity_names),
        *(f"tau_{j}" for j in model.actuated_names),
        "e_x",
        "e_y",
        "e_z",
    ]
    title, text = scenario
    arm = model.pseudo_velocity_names[model.base.n_independent :]
    values = {
        "c_name": C_NAME,
        "model_c": c_string_literal(robot.model),
        "model_md": markdown_text(robot.model),
        "base_c": _base_text(model, c_string_literal),
        "base_md": _base_text(model, markdown_text),
        "n_q": model.n_q,
        "n_nu": model.n_nu,
        "last_q": model.n_q - 1,
        "last_nu": model.n_nu - 1,
        "n_tau": model.n_act,
        "n_x": model.n_q + model.n_nu,
        "n_f": robot.n_wrench,
        "n_p": robot.n_params,
        "n_steps": n_steps,
        "dt": repr(dt),
        "t_final": f"{t_final:g}",
        **_loop_rate(dt),
        **_tables(model, controller, wheels),
        "p": _c_array(robot.inertial_parameters()),
        "x0": _c_array(np.concatenate([q0, np.zeros(model.n_nu)])),
        **shared_values(q0, csv),
        **check_rules(_CHECK, ", after ./example example.csv"),
        "scenario_title": title,
        "scenario": text,
        "bandwidth": repr(float(controller.bandwidth)),
        "damping_ratio": repr(float(controller.damping_ratio)),
        "posture_bandwidth": repr(float(controller.posture_bandwidth)),
        "singular_damping": repr(float(controller.singular_damping)),
        "posture": ", ".join(
            f"{markdown_text(n)} {v!r}" for n, v in zip(arm, controller.posture.tolist(), strict=True)
        )
        or "none (no arm)",
        "signature_table": signature_table(interfaces),
        "work_table": work_table(interfaces),
        "allocation_counter": allocation_counter_c(),
        "return_codes": "\n".join(
            f"- `{m}` ({v}): {t}."
            for m, (v, t) in RETURN_CODES.items()
            if m != "CASADI_MANIP_ILL_CONDITIONED"
        ),
    }
    for name, template in _TEMPLATES.items():
        write_file(folder / name, _fill(template, values))
    write_file(folder / "work_sizes.json", json.dumps(work, indent=2) + "\n")
    return Bundle(
        folder,
        "whole_body",
        robot.model,
        dt,
        n_steps,
        work,
        model.n_q,
        model.n_q + model.n_nu,
        model.joint_names,
    )
