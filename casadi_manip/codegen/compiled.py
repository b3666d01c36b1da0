"""``robot.compiled()``: the robot's dynamics running generated C through the fast path."""

from __future__ import annotations

import re

from .fastcall import Method, build_fast_module

__all__ = ["CompiledRobot"]

#: method name -> (Python argument names, how many trailing ones are optional)
_METHODS = {
    "forward_dynamics": (("q", "qd", "tau", "wrench"), 1),
    "inverse_dynamics": (("q", "qd", "qdd", "wrench"), 1),
    "mass_matrix": (("q",), 0),
    "coriolis_matrix": (("q", "qd"), 0),
    "coriolis_vector": (("q", "qd"), 0),
    "gravity_vector": (("q",), 0),
    "wrench_jacobian": (("q",), 0),
    "tool_transform": (("q7",), 0),
    "tool_pose": (("q7",), 0),
    "tool_jacobian": (("q7",), 0),
}


class CompiledRobot:
    """The dynamics and kinematics methods of a :class:`MobileManipulator`, compiled.

    Same names, arguments and results as the robot's methods; each is a C function
    (about 0.5 us a call here against about 35-80 us interpreted).  Arguments may be
    any array-like; a wrong shape, NaN, inf or a non-numeric value raises
    ``ValueError``.  Built on first use and cached on disk, so a second process loads
    it in milliseconds.

    Examples
    --------
    >>> import numpy as np, casadi_manip as cm
    >>> robot = cm.MobileManipulator("consistent")
    >>> fast = robot.compiled()
    >>> q = np.array([0.0, 0.1, 0.2, 0.3])
    >>> bool(np.allclose(fast.mass_matrix(q), robot.mass_matrix(q), rtol=1e-14, atol=0))
    True
    """

    def __init__(self, robot) -> None:
        self.robot = robot
        methods = [Method(robot.functions[name], args, n_opt) for name, (args, n_opt) in _METHODS.items()]
        self.module = build_fast_module(methods, stem=re.sub(r"\W+", "_", robot.model)[:16])
        for name in _METHODS:
            setattr(self, name, getattr(self.module, name))

    def __repr__(self) -> str:
        return f"CompiledRobot({self.robot!r}, module={self.module.__name__!r})"
