"""The models the identification takes: a robot, or a wheeled robot through its reduced model."""

from __future__ import annotations

from typing import Any

from ...model.reduced import ReducedModel
from ...model.robot import Robot
from ...model.wheeled import WheeledRobot


def identification_model(robot: Any) -> Robot | ReducedModel:
    """``robot`` as the identification sees it: a :class:`~casadi_manip.model.robot.Robot` as
    it is; a :class:`~casadi_manip.model.wheeled.WheeledRobot` as its
    :attr:`~casadi_manip.model.wheeled.WheeledRobot.reduced` model (coordinates: the wheels' and
    the arm's positions; torques: the generalized forces ``Br tau``); else ``ValueError``
    naming ``robot``."""
    if isinstance(robot, WheeledRobot):
        return robot.reduced
    if isinstance(robot, (Robot, ReducedModel)):
        return robot
    raise ValueError(f"robot must be a Robot or a WheeledRobot, got {type(robot).__name__} {robot!r:.60}")
