"""``casadi-manip controllability``: linearize at an operating point, rank of Eq. 41."""

from __future__ import annotations

import argparse
import json

import numpy as np

from ..analysis.gramian import gramian_report
from .args import joint_vector, load_robot, positive_float, robot_parent, vector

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


def add_parser(sub) -> None:
    c = sub.add_parser(
        "controllability",
        parents=[robot_parent()],
        help="linearize at an operating point; is it controllable (staircase form, Eq. 41)",
        description="Linearize the state space at (q0, qd0, u0) and report the rank and singular "
        "values of the controllability matrix. By default the point is an equilibrium: "
        "q0 = the robot's home configuration (the recovered Eq. 39 point "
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
        "below tol * max(|A|_F, |B|_F) of the (scaled) system counts as zero (default: n^2 * eps)",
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
    c.add_argument("--json", action="store_true", help="print JSON instead of text")
    c.set_defaults(func=run)


def run(args) -> int:
    from .. import EQ39_OPERATING_POINT
    from ..analysis import controllability, linearize
    from ..model.dynamics import interleave
    from ..model.robot import Robot

    robot = load_robot(args)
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
