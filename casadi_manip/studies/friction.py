"""Closed-loop study on a plant with joint friction (issue 20): which law keeps its tracking,
with and without friction compensation and adaptation.

The plant is the robot with the ``"coulomb-viscous"`` joint model
(docs/robots.md, "Joint friction and armature") and, on each coordinate joint ``i``, a friction
stated relative to the inertia the joint moves at home, ``d_i = D_ii(q_home)``:
``fv_i = viscous d_i``, ``fc_i = coulomb d_i``, ``f0_i = 0`` (defaults 0.5 1/s and 1 rad/s^2:
alone, the Coulomb friction decelerates the joint at 1 rad/s^2), so that it weighs alike on a
heavy shoulder and a light wrist.  Every law of the control registry runs on it with its default
gains, from rest on :func:`friction_reference` (cvodes, relative tolerance 1e-8, output every
1 ms), in three cases (:data:`CASES`):

* ``nominal``: the controller's model is the robot without a joint model: the friction is a
  disturbance it does not know;
* ``compensated``: the controller's model is the plant, the true friction, which every law adds
  at the measured ``qd`` (:func:`~casadi_manip.control.base.joint_friction`; ``feedforward``
  along the reference);
* ``adaptive``, for the parameter-adaptive laws only: the controller's model has the joint model
  with zero friction, so ``p_hat`` starts from zero friction (the bodies' parameters true) and
  adapts it with the bodies', with the default projection centred there (its ball, of radius 2
  in the scaled units, holds the default friction of up to 3 joints: ``sqrt(n (0.5^2 + 1))``
  from the centre for ``n`` joints).

Each run reports the RMS of ``|q - q_d|`` over the run and over each period of the reference.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

import casadi as ca
import numpy as np

from .._checks import as_choice, as_float, as_instance, as_int, as_positive
from ..control import CONTROLLERS, make_controller
from ..control.parameter_adaptive import PARAMETER_LAWS
from ..model.robot import Robot
from ..simulate.closed_loop import ClosedLoop
from ..simulate.signals import Signal, reference

__all__ = ["CASES", "friction_reference", "friction_robots", "friction_study", "friction_table", "main"]

#: The controller's model of each case (see the module's docstring).
CASES = ("nominal", "compensated", "adaptive")


def _rebuilt(robot: Robot, joints, joint_model: str | None) -> Robot:
    """``robot`` with other joints and joint model (same bodies, tools, gravity and base)."""
    tools = robot.tools[0] if len(robot.tools) == 1 else robot.tools
    return Robot(
        robot.name,
        joints,
        robot.bodies,
        tools,
        robot.gravity,
        robot.base,
        joint_model=joint_model,
        coulomb_eps=robot.coulomb_eps,
    )


def friction_robots(robot: Robot, viscous: float = 0.5, coulomb: float = 1.0) -> dict[str, Robot]:
    """The plant and the controllers' models of the study, by name: ``"plant"`` (the
    ``"coulomb-viscous"`` joint model with ``fv_i = viscous d_i``, ``fc_i = coulomb d_i``,
    ``f0_i = 0``, ``d_i = D_ii(q_home)``), ``"nominal"`` (no joint model) and ``"zero"`` (the
    joint model with zero friction); each keeps the joints' armatures, so all three have the
    same mass matrix.

    Parameters
    ----------
    robot : Robot
        The robot (its joints' own damping, friction and offsets are replaced).
    viscous : float
        ``fv_i / d_i`` [1/s], non-negative.
    coulomb : float
        ``fc_i / d_i`` [rad/s^2], non-negative.
    """
    as_instance(robot, Robot, "robot")
    viscous = as_float(viscous, "viscous", low=0.0)
    coulomb = as_float(coulomb, "coulomb", low=0.0)
    d = dict(zip(robot.joint_names, np.diag(robot.mass_matrix(robot.q_home)), strict=True))

    def joints(fv: float, fc: float) -> list:
        return [
            dataclasses.replace(
                j, damping=fv * d.get(j.name, 0.0), friction=fc * d.get(j.name, 0.0), torque_offset=0.0
            )
            for j in robot.joints
        ]

    return {
        "plant": _rebuilt(robot, joints(viscous, coulomb), "coulomb-viscous"),
        "nominal": _rebuilt(robot, joints(0.0, 0.0), None),
        "zero": _rebuilt(robot, joints(0.0, 0.0), "coulomb-viscous"),
    }


def friction_reference(robot: Robot, amplitude: float = 0.1, period: float = 2.0) -> Signal:
    """``q_d = q_home + a ((1 - cos w t) + (1 - cos k_j w t) / 2)`` on joint ``j`` (from 0), with
    ``w = 2 pi / period`` and ``k_j = 2 + j``: periodic (so that the periods of a run compare), two
    harmonics per joint, every joint's velocity crossing zero, at rest at ``t = 0``.

    Parameters
    ----------
    robot : Robot
        The robot (its ``q_home``).
    amplitude : float
        ``a`` [rad or m], positive.
    period : float
        [s], positive.
    """
    as_instance(robot, Robot, "robot")
    a, w = as_positive(amplitude, "amplitude"), 2 * np.pi / as_positive(period, "period")
    home = ca.DM(np.asarray(robot.q_home, dtype=float))
    k = ca.DM(2.0 + np.arange(robot.n_dof))
    return reference(
        "friction_reference", lambda t: home + a * ((1 - ca.cos(w * t)) + 0.5 * (1 - ca.cos(w * t * k)))
    )


def friction_study(
    robot: Robot,
    *,
    viscous: float = 0.5,
    coulomb: float = 1.0,
    amplitude: float = 0.1,
    period: float = 2.0,
    periods: int = 5,
    dt: float = 1e-3,
    laws=None,
) -> dict:
    """Run every law (default: the whole registry) in every case of :data:`CASES`; see the
    module's docstring.

    Parameters
    ----------
    robot : Robot
        The robot (:func:`friction_robots`).
    viscous, coulomb : float
        The friction relative to each joint's inertia at home (:func:`friction_robots`).
    amplitude, period : float
        Of :func:`friction_reference`.
    periods : int
        The run lasts ``periods`` periods of the reference.
    dt : float
        The output step [s] (default 1 ms), a divisor of ``period``.
    laws : sequence of str, optional
        Names of the control registry; default all.

    Returns
    -------
    dict
        ``{"robot", "viscous", "coulomb", "fv", "fc", "period", "periods", "dt", "runs"}`` with
        ``fv``, ``fc`` the plant's friction per joint and ``runs[law][case] = {"rms", "per_period"}``:
        the RMS of ``|q - q_d|`` [rad] over the run and over each period.
    """
    as_instance(robot, Robot, "robot")
    viscous = as_float(viscous, "viscous", low=0.0)
    coulomb = as_float(coulomb, "coulomb", low=0.0)
    amplitude, period = as_positive(amplitude, "amplitude"), as_positive(period, "period")
    periods, dt = as_int(periods, "periods"), as_positive(dt, "dt")
    per = round(period / dt)
    if per < 1 or abs(per * dt - period) > 1e-9 * period:
        raise ValueError(f"dt must divide period, got dt={dt:g} and period={period:g}")
    if laws is None:
        laws = tuple(CONTROLLERS)
    elif not isinstance(laws, (list, tuple)) or not all(isinstance(name, str) for name in laws):
        raise ValueError(f"laws must be a sequence of controller names, got {laws!r:.60}")
    laws = tuple(as_choice(name, "laws", CONTROLLERS) for name in laws)
    models = friction_robots(robot, viscous, coulomb)
    plant = models["plant"]
    ref = friction_reference(plant, amplitude, period)
    q0, qd0, _ = ref(0.0)
    runs: dict[str, dict] = {}
    for name in laws:
        cases = {"nominal": models["nominal"], "compensated": plant}
        if name in PARAMETER_LAWS:
            cases["adaptive"] = models["zero"]
        runs[name] = {}
        for case, model in cases.items():
            loop = ClosedLoop(plant, make_controller(name, model), ref)
            res = loop.run(q0, qd0, t_final=periods * period, dt=dt, rtol=1e-8, atol=1e-10)
            err = np.sum(res.joint_error[1:] ** 2, axis=1)  # the samples after t = 0
            runs[name][case] = {
                "rms": float(np.sqrt(err.mean())),
                "per_period": np.sqrt(err.reshape(periods, per).mean(axis=1)).tolist(),
            }
    joint_p = plant.inertial_parameters()[plant.n_body_params :].reshape(plant.n_dof, -1)
    return {
        "robot": plant.name,
        "viscous": viscous,
        "coulomb": coulomb,
        "fv": joint_p[:, 0].tolist(),
        "fc": joint_p[:, 1].tolist(),
        "period": period,
        "periods": periods,
        "dt": dt,
        "runs": runs,
    }


def _mrad(value: float) -> str:
    """``value`` [rad] in mrad, 3 significant digits (whole numbers from 1000 on)."""
    x = 1e3 * value
    return f"{x:.0f}" if x >= 1000 else f"{x:.3g}"


def _cell(run: dict | None) -> str:
    if run is None:
        return "—"
    return f"{_mrad(run['rms'])} ({_mrad(run['per_period'][0])} → {_mrad(run['per_period'][-1])})"


def friction_table(study: dict) -> str:
    """The Markdown table of a :func:`friction_study`: per law and case the RMS joint error
    [mrad] over the run, and over its first and last periods.

    Parameters
    ----------
    study : dict
        What :func:`friction_study` returned.
    """
    as_instance(study, dict, "study")
    head = ["law", "friction not modelled", "friction compensated", "friction adapted from zero"]
    rows = [
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
        *(
            f"| `{name}` | " + " | ".join(_cell(cases.get(case)) for case in CASES) + " |"
            for name, cases in study["runs"].items()
        ),
    ]
    return "\n".join(rows)


def main(argv=None) -> int:
    """``python -m casadi_manip.studies.friction URDF``: run :func:`friction_study` on the robot
    of a URDF and print :func:`friction_table`; bad input exits with status 2 and a message.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default ``sys.argv[1:]``).
    """
    parser = argparse.ArgumentParser(
        prog="python -m casadi_manip.studies.friction",
        description="Run the friction study on the robot of a URDF and print its table (mrad).",
    )
    parser.add_argument("urdf", help="the robot's URDF (its last link the tool)")
    parser.add_argument("--viscous", type=float, default=0.5, help="fv / D_ii(q_home) [1/s] (default 0.5)")
    parser.add_argument("--coulomb", type=float, default=1.0, help="fc / D_ii(q_home) [rad/s^2] (default 1)")
    parser.add_argument("--periods", type=int, default=5, help="periods of the reference (default 5)")
    args = parser.parse_args(argv)
    try:
        robot = Robot.from_urdf(args.urdf)
        study = friction_study(robot, viscous=args.viscous, coulomb=args.coulomb, periods=args.periods)
    except (OSError, ValueError) as exc:
        parser.error(str(exc))
    print(friction_table(study))
    return 0


if __name__ == "__main__":
    sys.exit(main())
