"""``casadi-manip controllability``: linearize at an operating point, rank of Eq. 41."""

from __future__ import annotations

import json

import numpy as np

from .args import joint_vector, load_robot, robot_parent, vector

__all__ = ["add_parser", "run"]


def _matrix_text(M: np.ndarray) -> str:
    M = np.where(np.abs(M) < 5e-5, 0.0, M)  # no "-0.0000"
    return "\n".join("  " + " ".join(f"{v:10.4f}" for v in row) for row in M)


def add_parser(sub) -> None:
    c = sub.add_parser("controllability", parents=[robot_parent()],
                       help="linearize at an operating point; rank of Eq. 41",
                       description="Linearize the state space at (q0, qd0, u0) and report the rank and singular "
                                   "values of the controllability matrix. By default the point is an equilibrium: "
                                   "q0 = the robot's home configuration (the recovered Eq. 39 point "
                                   "0 0.45 0.45 0.45 for the paper's robot), qd0 = 0 and u0 = G(q0).")
    c.add_argument("--q0", nargs="+", type=vector("--q0"), help="joint positions [rad or m]")
    c.add_argument("--qd0", nargs="+", type=vector("--qd0"), help="joint rates (default 0)")
    c.add_argument("--u0", nargs="+", type=vector("--u0"),
                   help="joint torques (default G(q0), an equilibrium; the paper's Eq. 39 uses 0)")
    c.add_argument("--tol", type=float, default=None, help="rank tolerance (default sigma_max * n * eps)")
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
    rep = controllability(A, B, tol=args.tol)
    residual = float(np.linalg.norm(robot.state_derivative(x0, u0)))
    if args.json:
        print(json.dumps({"model": robot.model, "joints": list(robot.joint_names), "q0": q0.tolist(),
                          "qd0": qd0.tolist(), "u0": u0.tolist(), "f_norm": residual,
                          "A": A.tolist(), "B": B.tolist(), **rep.as_dict()}, indent=2))
        return 0
    print(f"model {robot.model}: linearization at q0 = {q0.tolist()}, qd0 = {qd0.tolist()}, u0 = {u0.tolist()}")
    kind = "an equilibrium" if residual < 1e-9 * max(1.0, float(np.abs(u0).max())) else "NOT an equilibrium"
    print(f"|f(x0, u0)| = {residual:.3g}: {kind}")
    states = ", ".join(f"{j}, {j}d" for j in robot.joint_names)
    print(f"state x = ({states})  (Eq. 37)")
    print("A =")
    print(_matrix_text(A))
    print("B =")
    print(_matrix_text(B))
    rows, cols = rep.matrix.shape
    print(f"rank of the controllability matrix [B AB ... A^{rows - 1} B] ({rows}x{cols}, Eq. 41): "
          f"{rep.rank} of {rep.n_states} (tolerance {rep.tol:.3g})")
    print("singular values: " + " ".join(f"{s:.6g}" for s in rep.singular_values))
    print(f"condition number: {rep.condition_number:.6g}")
    print("controllable" if rep.controllable else "NOT controllable")
    return 0
