"""What every command shares: the robot options (``--robot``/``--tool`` or ``--model``,
``--params``), vector arguments, and the choices taken from the registries."""

from __future__ import annotations

import argparse

import numpy as np

__all__ = ["_floats", "joint_vector", "load_robot", "robot_parent", "vector"]


def _numbers(text: str, name: str) -> list[float]:
    parts = text.replace(",", " ").split()
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name} must be numbers, got {text!r}") from None
    if not all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(f"{name} must be finite numbers, got {text!r}")
    return values


def _floats(n: int, name: str):
    """An argument type: exactly ``n`` finite numbers, separated by spaces or commas."""

    def parse(text: str) -> list[float]:
        values = _numbers(text, name)
        if len(values) != n:
            raise argparse.ArgumentTypeError(f"{name} must be {n} numbers, got {text!r}")
        return values

    return parse


def vector(name: str):
    """An argument type for ``nargs="+"``: finite numbers, each token may hold several
    separated by commas or spaces (``--q0 0 0.1``, ``--q0 '0 0.1'`` and ``--q0 0,0.1``)."""

    def parse(text: str) -> list[float]:
        return _numbers(text, name)

    return parse


def joint_vector(values, n: int, name: str, default=None) -> np.ndarray:
    """Flatten the tokens of a ``nargs="+"`` vector option and check it has ``n`` entries
    (one per joint); ``None`` gives ``default``."""
    if values is None:
        return np.array(default, dtype=float)
    flat = [v for chunk in values for v in (chunk if isinstance(chunk, list) else [chunk])]
    if len(flat) != n:
        raise ValueError(f"{name} must be {n} numbers (one per joint), got {len(flat)}")
    return np.array(flat, dtype=float)


def robot_parent() -> argparse.ArgumentParser:
    """The options that choose the robot, shared by every command that takes one."""
    from ..model.variants import variant_names

    parent = argparse.ArgumentParser(add_help=False)
    group = parent.add_argument_group("robot")
    group.add_argument("--robot", metavar="FILE.urdf", help="a URDF of your robot (default: the paper's robot)")
    group.add_argument("--tool", metavar="LINK", help="with --robot: the link where the tool and the wrench sit "
                       "(default: the last link)")
    group.add_argument("--model", default="consistent", choices=variant_names(),
                       help="the paper's robot: which model variant (default consistent)")
    group.add_argument("--params", metavar="FILE.toml",
                       help="TOML parameters: Table 2 fields for the paper's robot, or a [parameters] table of "
                            "inertial parameters named as in robot.parameter_names for --robot")
    return parent


def load_robot(args):
    """The robot the options name: ``Robot.from_urdf`` for ``--robot``, else the paper's
    ``MobileManipulator`` of ``--model``; ``--params`` applied."""
    from ..model.paper import MobileManipulator
    from ..model.parameters import Parameters
    from ..model.robot import Robot
    from ..model.variants import resolve_variant

    if getattr(args, "robot", None):
        if not resolve_variant(args.model)[1].rigid_body:
            raise ValueError("--model chooses a variant of the paper's robot; a --robot URDF is a rigid-body model")
        robot = Robot.from_urdf(args.robot, tool=args.tool)
        if args.params:
            robot = robot.with_parameters(robot.parameters_from_toml(args.params))
        return robot
    if getattr(args, "tool", None):
        raise ValueError("--tool names a link of a --robot URDF")
    params = Parameters.from_toml(args.params) if args.params else None
    return MobileManipulator(args.model, params)
