"""Linearization of the state space of Eqs. 36-38 by automatic differentiation."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._checks import as_instance
from ..model.dynamics import Model, as_model

if TYPE_CHECKING:
    import control

__all__ = ["linearize", "state_space"]


def linearize(
    robot: Model,
    x0: ArrayLike,
    u0: ArrayLike,
    wrench: ArrayLike | None = None,
    p: ArrayLike | None = None,
    *,
    compiled: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """``A = df/dx`` and ``B = df/du`` at ``(x0, u0)`` (Eq. 38-39).

    The model's :meth:`~casadi_manip.model.dynamics.DynamicsModel.linearize`, or with
    ``compiled=True`` the same Function in generated C
    (:meth:`CompiledRobot.linearize <casadi_manip.codegen.compiled.CompiledRobot.linearize>`:
    built on the first call and cached on disk; each call then some 40 times faster).

    Parameters
    ----------
    robot : Robot or MobileManipulator
    x0 : array_like, shape (2 n_dof,)
        Operating state, interleaved as in Eq. 37.
    u0 : array_like, shape (n_dof,)
        Operating torques.
    wrench : array_like, shape (n_wrench,), optional
        Constant wrench at the wrist centre (at the tools: 6 entries per tool; default none).
    p : array_like, shape (n_params,), optional
        Inertial parameters (default: the robot's nominal ones).
    compiled : bool
        Evaluate in generated C (default False: the interpreted Function).

    Returns
    -------
    A : ndarray, shape (2 n_dof, 2 n_dof)
    B : ndarray, shape (2 n_dof, n_dof)

    Raises
    ------
    ValueError
        If ``robot`` is not a model, or for a bad ``x0``, ``u0``, ``wrench`` or ``p``.
    NumericalError
        Where the mass matrix is singular or ill-conditioned at ``x0`` (reciprocal
        condition below :data:`~casadi_manip.model.dynamics.RCOND_MIN`) or ``A``, ``B``
        overflow (an operating point such as ``qd0 = 1e200``).

    Examples
    --------
    >>> import numpy as np, casadi_manip as cm
    >>> robot = cm.MobileManipulator("eq39")
    >>> x0 = cm.interleave([0, 0.45, 0.45, 0.45], np.zeros(4))
    >>> A, B = cm.linearize(robot, x0, np.zeros(4))
    >>> print(np.round(A[1, [2, 4, 6]], 4))
    [ 1.1875 -4.0049  0.8202]
    """
    model = as_model(robot)
    if as_instance(compiled, bool, "compiled"):
        return model.compiled().linearize(x0, u0, wrench, p)
    return model.linearize(x0, u0, wrench, p)


def state_space(
    robot: Model, x0: ArrayLike, u0: ArrayLike, wrench: ArrayLike | None = None, p: ArrayLike | None = None
) -> control.StateSpace:
    """The linearization as a python-control ``StateSpace`` with ``C = I``, ``D = 0``.

    States are named after the joints and their rates (``th0, th0d, th1, th1d, ...`` for
    the paper's robot) and inputs ``tau0 ...``.

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model.
    x0 : array_like, shape (2 n_dof,)
        The operating state, interleaved (Eq. 37).
    u0 : array_like, shape (n_dof,)
        The operating torques [N m or N].
    wrench : array_like, shape (n_wrench,), optional
        A constant wrench at the operating point (6 entries per tool); default none.
    p : array_like, optional
        Inertial parameters; default the nominal ones.
    """
    A, B = linearize(robot, x0, u0, wrench, p)
    import control  # imported here: it takes a second and only this function needs it

    n, m = B.shape
    states = [robot.joint_names[i // 2] + ("d" if i % 2 else "") for i in range(n)]
    return control.ss(
        A, B, np.eye(n), np.zeros((n, m)), states=states, inputs=[f"tau{i}" for i in range(m)], outputs=states
    )
