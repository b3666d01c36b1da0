"""Checks shared by the solver-backed steps of :mod:`casadi_manip.optimal` (NMPC, RTI,
point-to-point), run before any work: the inertial parameters ``p`` must describe a physical
robot, and a problem is refused before it is built when its memory or its build time would be
out of reach."""

from __future__ import annotations

import weakref

import numpy as np

from .._budget import check_memory
from .._checks import as_vector

__all__ = ["MAX_BUILD_SECONDS", "as_parameters", "check_build"]

#: Longest estimated build of a controller's problem [s]: a problem whose estimated build (its
#: size times the build rate measured on 2 cores) takes longer is refused before it is built.
#: The problems of the tests and benchmarks take well under 10 s; the estimate is 1.2 to 2.5 times
#: the measured build.
MAX_BUILD_SECONDS = 60.0

#: The last ``p`` found valid for each robot (its bytes): a control loop that passes the same
#: ``p`` at every step checks it once.
_VALID: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def as_parameters(robot, p, name: str = "p") -> np.ndarray:
    """``p`` as the inertial parameters of ``robot``, checked physical; its nominal ones for None.

    ``p`` must be a finite vector of ``robot.n_params`` entries, none larger in magnitude than
    :data:`~casadi_manip.model.parameters.MAX_PARAMETER`, that the model itself accepts: for a
    rigid-body model (a :class:`~casadi_manip.model.robot.Robot`, the paper's robot's
    ``"consistent"`` model) the 10 standard parameters of every body through
    :func:`~casadi_manip.model.tree.body_from_parameters` (a mass not negative, an inertia
    positive semidefinite, as :meth:`Robot.with_parameters` checks); for a printed reading of
    the paper (``"paper"``, ``"eq39"``) the Table 2 fields through
    :class:`~casadi_manip.paper.parameters.Parameters` (masses positive, inertias not negative).
    Otherwise ``ValueError`` naming ``name``.
    """
    from ..model.parameters import MAX_PARAMETER
    from ..model.tree import N_BODY_PARAMETERS, body_from_parameters

    if p is None:
        return robot.inertial_parameters()
    p = as_vector(p, robot.n_params, name)
    key = p.tobytes()
    if _VALID.get(robot) == key:
        return p
    names = list(getattr(robot, "parameter_names", ()))
    big = np.flatnonzero(np.abs(p) > MAX_PARAMETER)
    if big.size:
        i = int(big[0])
        label = f" ({names[i]})" if i < len(names) else ""
        raise ValueError(
            f"{name}[{i}]{label} = {p[i]:g} is larger than MAX_PARAMETER = {MAX_PARAMETER:g} "
            "(the dynamics would overflow)"
        )
    rigid = getattr(robot, "robot", robot)  # the paper's robot: its rigid-body Robot, or None for a reading
    try:
        if rigid is None:
            robot.params.replace(**dict(zip(names, p.tolist(), strict=False)))
        else:
            k = N_BODY_PARAMETERS
            for i, body in enumerate(rigid.bodies):
                body_from_parameters(body.name, p[k * i : k * i + k])
    except ValueError as exc:
        raise ValueError(f"{name} does not describe a valid robot: {exc}") from None
    _VALID[robot] = key
    return p


def check_build(nbytes: float, seconds: float, argument: str, hint: str) -> None:
    """Refuse, with a ``ValueError`` naming ``argument``, a problem whose estimated memory
    ``nbytes`` exceeds half the memory available (:func:`~casadi_manip._budget.check_memory`)
    or whose estimated build time ``seconds`` exceeds :data:`MAX_BUILD_SECONDS`; ``hint`` says
    what to change.

    Parameters
    ----------
    nbytes : float
        The estimated peak memory of building the problem [bytes].
    seconds : float
        The estimated time to build it [s].
    argument : str
        What the user set, e.g. ``"horizon=10 with substeps=1000"``.
    hint : str
        What to change.
    """
    check_memory(nbytes, argument, hint)
    if not seconds <= MAX_BUILD_SECONDS:
        raise ValueError(
            f"{argument} would take about {seconds:.3g} s to build (estimated from the size of the "
            f"problem), more than the limit of {MAX_BUILD_SECONDS:g} s; {hint}"
        )
