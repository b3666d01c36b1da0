"""``casadi-manip controllability``: linearize at an operating point, rank of Eq. 41, and the
rank of the accessibility distribution by Lie brackets beside it."""

from __future__ import annotations

import argparse
import json

import numpy as np

from ..analysis.gramian import gramian_report
from .args import joint_vector, load_model, positive_float, positive_int, robot_parent, vector

__all__ = ["DEFAULT_SPEED_SCALE", "UNBOUNDED", "add_parser", "run", "state_and_input_scales"]

#: Where a robot has no velocity limit, one unit of joint speed in the scaled Gramian [rad/s or m/s].
DEFAULT_SPEED_SCALE = 1.0
#: A half range or a velocity limit above this [rad, m, rad/s or m/s] counts as none in the
#: scaled Gramian: URDF exporters write limits such as +-1e308 for "no limit", and a unit of
#: 1e308 rad would overflow the scaled system.
UNBOUNDED = 1e6


def state_and_input_scales(robot, speed_scale: float = DEFAULT_SPEED_SCALE) -> tuple[np.ndarray, np.ndarray]:
    """Units of the scaled controllability: half of each joint's range (the planner's
    bounds, :func:`casadi_manip.optimal.point_to_point.default_joint_bounds`), its velocity
    limit (else ``speed_scale``), and its torque limit
    (:func:`~casadi_manip.optimal.point_to_point.default_torque_limit`).  A half range or a
    velocity limit above :data:`UNBOUNDED` is taken as none: the default bounds of a joint
    without limits (``[-pi, pi]`` or ``[-1, 1]`` m), ``speed_scale``.

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model.
    speed_scale : float
        The unit of speed of a joint without a velocity limit [rad/s or m/s].
    """
    from ..optimal.point_to_point import (
        PRISMATIC_BOUNDS,
        REVOLUTE_BOUNDS,
        default_joint_bounds,
        default_torque_limit,
    )

    bounds = default_joint_bounds(robot)
    half_range = 0.5 * bounds[:, 1] - 0.5 * bounds[:, 0]  # no overflow at +-1e308
    if not np.all(half_range <= UNBOUNDED):  # only a Robot has limits
        kinds = (j.kind for j in robot.coordinate_joints)
        none = [
            0.5 * (b[1] - b[0])
            for b in (PRISMATIC_BOUNDS if k == "prismatic" else REVOLUTE_BOUNDS for k in kinds)
        ]
        half_range = np.where(half_range <= UNBOUNDED, half_range, none)
    speed = np.asarray(getattr(robot, "velocity_limit", np.full(robot.n_dof, np.inf)), dtype=float)
    speed = np.where((speed > 0) & (speed <= UNBOUNDED), speed, speed_scale)
    return np.column_stack([half_range, speed]).ravel(), default_torque_limit(robot)


def _matrix_text(M: np.ndarray) -> str:
    M = np.where(np.abs(M) < 5e-5, 0.0, M)  # no "-0.0000"
    return "\n".join("  " + " ".join(f"{v:10.4f}" for v in row) for row in M)


def _print_side_by_side(rep, lie) -> None:
    """The linear rank and the Lie-bracket rank, and the question each answers."""
    n = rep.n_states
    print("\nthe linear test and the nonlinear one, side by side:")
    print(
        f"  linear rank {rep.rank:>4} of {n}: is the linearization at x0 controllable, can linear feedback "
        "steer every small deviation from the point? " + ("yes" if rep.controllable else "no")
    )
    print(
        f"  Lie rank    {lie.rank:>4} of {n}: is the nonlinear system locally accessible at x0, does the set "
        "it reaches from x0 have a nonempty interior? "
        + ("yes" if lie.full else f"not shown by the brackets up to degree {lie.searched_depth}")
    )
    print(
        f"  Lie brackets up to degree {lie.searched_depth} (of at most {lie.max_depth}): the rank after each "
        f"degree {list(lie.growth)}, {lie.n_brackets} fields evaluated, relative tolerance {lie.tol:.3g}"
    )
    print(
        "  the fields that span it: " + " ".join(lie.basis) + "  (g_i: the field of joint i's acceleration "
        "at x0, f: the drift at zero torque)"
    )


def add_parser(sub) -> None:
    c = sub.add_parser(
        "controllability",
        parents=[robot_parent()],
        help="linearize at an operating point; is it controllable (staircase form, Eq. 41); "
        "the Lie-bracket rank beside it",
        description="Linearize the state space at (q0, qd0, u0) and report the rank and singular "
        "values of the controllability matrix, and beside it the rank of the accessibility "
        "distribution of the nonlinear dynamics by Lie brackets at x0 = (q0, qd0). By default the "
        "point is an equilibrium: q0 = the robot's home configuration (the recovered Eq. 39 point "
        "0 0.45 0.45 0.45 for the paper's robot), qd0 = 0 and u0 = G(q0).",
    )
    c.add_argument(
        "--q0",
        nargs="+",
        type=vector("--q0"),
        help="joint positions [rad or m] (default: the robot's home configuration, see above)",
    )
    c.add_argument("--qd0", nargs="+", type=vector("--qd0"), help="joint rates (default: 0)")
    c.add_argument(
        "--u0",
        nargs="+",
        type=vector("--u0"),
        help="joint torques (default G(q0), an equilibrium; the paper's Eq. 39 uses 0)",
    )
    c.add_argument(
        "--tol",
        type=positive_float("--tol"),
        default=None,
        help="relative tolerance of the staircase form that decides the rank: a singular value at or "
        "below tol * max(|A|_F, |B|_F) of the (scaled) system counts as zero (default: n^2 * eps); "
        "also that of the Lie-bracket rank (default there: sqrt(eps))",
    )
    c.add_argument(
        "--scale",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="decide the rank in scaled variables: each state by half its joint range or its speed "
        "limit, each torque by its limit, as the Gramian (--no-scale: in raw units)",
    )
    c.add_argument(
        "--horizon",
        type=positive_float("--horizon"),
        default=1.0,
        help="horizon T of the finite-horizon controllability Gramian [s]",
    )
    c.add_argument(
        "--speed-scale",
        type=positive_float("--speed-scale"),
        default=DEFAULT_SPEED_SCALE,
        help="joint speed taken as one unit where the robot has no velocity limit [rad/s or m/s]",
    )
    c.add_argument(
        "--lie-depth",
        type=positive_int("--lie-depth"),
        default=None,
        help="the highest degree of the Lie brackets searched (default: the number of states, or "
        "less where the worst case would not fit the budget)",
    )
    c.add_argument("--json", action="store_true", help="print JSON instead of text")
    c.set_defaults(func=run)


def _run_wheeled(args, model) -> int:
    """A robot on a wheeled base (``--base``): the linear rank of the reduced dynamics and its
    two Lie-bracket ranks, kinematic and dynamic (:mod:`casadi_manip.analysis.wheeled`)."""
    from ..analysis.wheeled import wheeled_controllability

    q0 = joint_vector(args.q0, model.n_q, "--q0", model.robot.q_home)
    nu0 = joint_vector(args.qd0, model.n_nu, "--qd0", np.zeros(model.n_nu))
    u0 = None if args.u0 is None else joint_vector(args.u0, model.n_act, "--u0", None)
    res = wheeled_controllability(model, q0, nu0, u0, tol=args.tol, max_depth=args.lie_depth)
    if args.json:
        print(
            json.dumps(
                {
                    "base": args.base,
                    "joints": list(model.joint_names),
                    "pseudo_velocities": list(model.pseudo_velocity_names),
                    "inputs": list(model.actuated_names),
                    "q0": q0.tolist(),
                    "nu0": nu0.tolist(),
                    "A": res.A.tolist(),
                    "B": res.B.tolist(),
                    **res.as_dict(),
                },
                indent=2,
            )
        )
        return 0
    lin, kin, dyn = res.linear, res.kinematic, res.dynamic
    print(f"robot on a {args.base} base: q0 = {q0.tolist()}, pseudo-velocities nu0 = {nu0.tolist()}")
    print(
        f"pseudo-velocities nu = ({', '.join(model.pseudo_velocity_names)}); "
        f"inputs tau = ({', '.join(model.actuated_names)})"
    )
    left_out = [j for j in model.joint_names if j not in res.kept]
    print(
        f"state of the tests: ({', '.join(res.states)})"
        + (
            f"; the wheel angles {left_out} left out (the state derivative depends on them by at most "
            f"{max(res.wheel_imbalance[j] for j in left_out):.2g} relative: balanced wheels)"
            if left_out
            else ""
        )
    )
    n, nk = len(res.states), kin.n_states
    print("\nthe linear test and the nonlinear ones, side by side:")
    print(
        f"  linear rank          {lin.rank:>4} of {n}: can linear feedback steer every small deviation from "
        "the point (the linearization of the reduced dynamics)? " + ("yes" if lin.controllable else "no")
    )
    print(
        f"  kinematic Lie rank   {kin.rank:>4} of {nk}: does qdot = G(q) nu reach every base pose and arm "
        f"configuration near q0? {'yes' if kin.full else 'not shown'} (brackets up to degree {kin.searched_depth}, "
        f"full at degree {kin.depth}: {' '.join(kin.basis)})"
    )
    print(
        f"  dynamic Lie rank     {dyn.rank:>4} of {n}: is the mechanical system locally accessible from x0? "
        f"{'yes' if dyn.full else 'not shown'} (degree {dyn.depth}, the rank after each degree {list(dyn.growth)})"
    )
    print("  (g_i: the field of pseudo-velocity i, f: the drift at zero torque)")
    return 0


def run(args) -> int:
    from .. import EQ39_OPERATING_POINT
    from ..analysis import controllability, linearize
    from ..analysis.lie import robot_lie_rank
    from ..model.dynamics import interleave
    from ..model.robot import Robot
    from ..model.wheeled import WheeledRobot

    model = load_model(args)
    if isinstance(model, WheeledRobot):
        return _run_wheeled(args, model)
    robot = model
    n = robot.n_dof
    home = robot.q_home if isinstance(robot, Robot) else np.array(EQ39_OPERATING_POINT["q0"])
    q0 = joint_vector(args.q0, n, "--q0", home)
    qd0 = joint_vector(args.qd0, n, "--qd0", np.zeros(n))
    u0 = joint_vector(args.u0, n, "--u0", robot.gravity_vector(q0) if args.u0 is None else None)
    x0 = interleave(q0, qd0)
    A, B = linearize(robot, x0, u0)
    x_scale, u_scale = state_and_input_scales(robot, args.speed_scale)
    scales = (x_scale, u_scale) if args.scale else (None, None)
    rep = controllability(A, B, args.tol, *scales)
    residual = float(np.linalg.norm(robot.state_derivative(x0, u0)))
    names = [name for j in robot.joint_names for name in (j, f"{j} velocity")]
    gram = gramian_report(A, B, args.horizon, names, x_scale, u_scale)
    lie = robot_lie_rank(
        robot, x0, max_depth=args.lie_depth, tol=args.tol, state_scale=x_scale if args.scale else None
    )
    if args.json:
        print(
            json.dumps(
                {
                    "model": robot.model,
                    "joints": list(robot.joint_names),
                    "q0": q0.tolist(),
                    "qd0": qd0.tolist(),
                    "u0": u0.tolist(),
                    "f_norm": residual,
                    "A": A.tolist(),
                    "B": B.tolist(),
                    **rep.as_dict(),
                    **gram.as_dict(),
                    **{f"lie_{key}": value for key, value in lie.as_dict().items()},
                },
                indent=2,
            )
        )
        return 0
    print(
        f"model {robot.model}: linearization at q0 = {q0.tolist()}, qd0 = {qd0.tolist()}, u0 = {u0.tolist()}"
    )
    kind = "an equilibrium" if residual < 1e-9 * max(1.0, float(np.abs(u0).max())) else "NOT an equilibrium"
    print(f"|f(x0, u0)| = {residual:.3g}: {kind}")
    states = ", ".join(f"{j}, {j}d" for j in robot.joint_names)
    print(f"state x = ({states})  (Eq. 37)")
    print("A =")
    print(_matrix_text(A))
    print("B =")
    print(_matrix_text(B))
    rows, cols = rep.matrix.shape
    print(
        f"rank of the controllability matrix [B AB ... A^{rows - 1} B] ({rows}x{cols}, Eq. 41): "
        f"{rep.rank} of {rep.n_states} by the staircase form ({'scaled' if args.scale else 'unscaled'}, "
        f"relative tolerance {rep.tol:.3g})"
    )
    print("its singular values (information): " + " ".join(f"{s:.6g}" for s in rep.singular_values))
    print(f"its condition number: {rep.condition_number:.6g}")
    print("controllable" if rep.controllable else "NOT controllable")
    _print_side_by_side(rep, lie)
    print(
        f"\nfinite-horizon Gramian W(T), T = {gram.horizon:g} s, scaled: each state by half its joint range or "
        "its speed limit, each torque by its limit"
    )
    print("  eigenvalues: " + " ".join(f"{v:.4g}" for v in gram.eigenvalues))
    print(
        f"  condition number {gram.condition_number:.4g}; the hardest unit state needs {gram.worst_energy:.4g} "
        "(torque limit)^2 s of input energy"
    )
    if rep.controllable and not gram.positive_definite:
        print(
            f"  its smallest eigenvalue is below the rounding of the largest: over {gram.horizon:g} s the "
            "Gramian cannot show the controllability found above; try a shorter --horizon"
        )
    print(f"  weakest direction: {gram.weakest}")
    print(f"  strongest direction: {gram.strongest}")
    return 0
