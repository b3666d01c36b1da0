"""The closed loop on CasADi integrators: plant and controller state integrated together.

``simulate(plant, controller, reference, wrench)`` integrates
``X = (x, z)`` -- the interleaved plant state of Eq. 37 and the controller state --
with ``cvodes`` (default) or a fixed-step RK4, split at every break point of the
reference and of the wrench so that no step straddles a discontinuity.
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._checks import as_int, as_positive, as_vector
from ..control.base import Controller
from .result import SimulationResult
from .signals import Signal, constant_wrench

if TYPE_CHECKING:
    from ..model.paper import MobileManipulator

__all__ = ["EDGE", "ClosedLoop", "SimulationError", "closed_loop_rhs", "read_inside", "rk4_step", "simulate"]


EDGE = 1e-12  # [s] how far inside its segment a signal is read
_DIVERGED = 1e6  # a state entry beyond this (rad, rad/s, N) means the run diverged


def read_inside(time, lo, hi):
    """``time`` clamped to ``[lo + 1e-12, hi - 1e-12]``: the instant at which the signals
    of an interval ``[lo, hi]`` are read, so that a step ending or starting on a break
    point sees the piece it belongs to."""
    return ca.fmin(ca.fmax(time, lo + EDGE), hi - EDGE)


def rk4_step(f, t, X, h):
    """One classical RK4 step of ``X' = f(t, X, lo, hi)`` over ``[t, t + h]`` (SX).

    ``f`` reads its signals inside the step (:func:`read_inside` with ``lo = t``,
    ``hi = t + h``): a fixed step never straddles a break point that lies on its grid.
    """
    k1 = f(t, X, t, t + h)
    k2 = f(t + h / 2, X + h / 2 * k1, t, t + h)
    k3 = f(t + h / 2, X + h / 2 * k2, t, t + h)
    k4 = f(t + h, X + h * k3, t, t + h)
    return X + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def closed_loop_rhs(plant, controller: Controller, t, X, p_plant, p_controller, reference, F_plant, F_controller):
    """The closed-loop right-hand side, the one builder of every closed loop (simulator,
    Monte Carlo, NMPC plant, deployment bundle).

    ``X = (x, z)``: the interleaved plant state and the controller state.  ``reference``
    is ``(q_ref, qd_ref, qdd_ref)``; ``F_plant`` the wrench acting on the plant and
    ``F_controller`` what the controller's wrench input receives; ``p_plant`` and
    ``p_controller`` the inertial parameters of the plant and of the controller's model.
    All SX.  Returns ``(Xdot, tau, qdd, F_hat)``.
    """
    ns = plant.n_state
    x, z = X[:ns], X[ns:]
    q, qd = x[0::2], x[1::2]
    q_ref, qd_ref, qdd_ref = reference
    tau, zdot, F_hat = controller.function(t, q, qd, z, q_ref, qd_ref, qdd_ref, F_controller, p_controller)
    qdd = plant.functions["forward_dynamics"](q, qd, tau, F_plant, p_plant)
    xdot = ca.SX.zeros(ns)
    xdot[0::2], xdot[1::2] = qd, qdd
    return ca.vertcat(xdot, zdot), tau, qdd, F_hat


class SimulationError(RuntimeError):
    """The integrator failed; the message names the time and the state."""


class ClosedLoop:
    """The closed-loop ODE of one plant, controller, reference and wrench, built once.

    Parameters
    ----------
    plant : MobileManipulator
        The robot simulated (it may differ from the one the controller was built on).
    controller : Controller
    reference : Signal
        ``t -> (q_ref, qd_ref, qdd_ref)``.
    wrench : Signal, optional
        The true wrench ``F(t)`` acting on the plant (default none).
    controller_wrench : Signal or array_like, optional
        What the controller's ``F`` input receives: the exact profile (impedance with a
        known wrench), a constant guess, or nothing (zeros, default).
    """

    def __init__(self, plant, controller: Controller, reference: Signal, wrench: Signal | None = None,
                 controller_wrench: Signal | np.ndarray | None = None) -> None:
        if not isinstance(controller, Controller):
            raise ValueError(f"controller must be a casadi_manip Controller, got {type(controller).__name__}")
        self.plant, self.controller, self.reference = plant, controller, reference
        self.wrench = wrench if wrench is not None else constant_wrench(np.zeros(6))
        if controller_wrench is None:
            controller_wrench = np.zeros(6)
        if not isinstance(controller_wrench, Signal):
            controller_wrench = constant_wrench(controller_wrench)
        self.controller_wrench = controller_wrench
        self.breakpoints = tuple(sorted(set(reference.breakpoints) | set(self.wrench.breakpoints)
                                        | set(controller_wrench.breakpoints)))
        if controller.function.size1_in(1) != plant.n_dof:
            raise ValueError(f"the controller was built for {controller.function.size1_in(1)} joints, the plant has "
                             f"{plant.n_dof}")
        self.n_x = plant.n_state + controller.n_z
        self.p_plant, self.p_controller = plant.inertial_parameters(), np.asarray(controller.p0, dtype=float)
        t, X = ca.SX.sym("t"), ca.SX.sym("X", self.n_x)
        pp, pc = ca.SX.sym("p_plant", plant.n_params), ca.SX.sym("p_controller", self.p_controller.size)
        q = X[0:plant.n_state:2]
        ref = reference.function(t)
        q_ref = ref[0]
        F_true = self.wrench.function(t)
        Xdot, tau, qdd, F_hat = closed_loop_rhs(plant, controller, t, X, pp, pc, ref, F_true,
                                                controller_wrench.function(t))
        tool = plant.functions["tool_position"](q)
        tool_ref = plant.functions["tool_position"](q_ref)
        self._t, self._X, self._Xdot, self._P = t, X, Xdot, ca.vertcat(pp, pc)
        io = ["t", "X", "p_plant", "p_controller"]
        self.ode = ca.Function("closed_loop_ode", [t, X, pp, pc], [Xdot], io, ["Xdot"])
        self.outputs = ca.Function("closed_loop_outputs", [t, X, pp, pc],
                                   [tau, qdd, F_true, *ref, tool, tool_ref, F_hat],
                                   io, ["tau", "qdd", "F", "q_ref", "qd_ref", "qdd_ref", "tool",
                                        "tool_ref", "F_hat"])
        # Within a segment [lo, hi] every signal is read strictly inside it (see rk4_step).
        lo, hi, h = ca.SX.sym("lo"), ca.SX.sym("hi"), ca.SX.sym("h")

        def f(time, state, a=lo, b=hi):
            return ca.substitute(Xdot, ca.vertcat(t, X), ca.vertcat(read_inside(time, a, b), state))

        self.rk4_step = ca.Function("closed_loop_step", [t, X, h, pp, pc], [rk4_step(f, t, X, h)],
                                    ["t", "X", "h", "p_plant", "p_controller"], ["X_next"])
        self._segment_ode = f
        self._lo, self._hi = lo, hi
        self._cvodes: dict[tuple, ca.Function] = {}
        self._output_maps: dict[int, ca.Function] = {}

    def rollout(self, n_steps: int, parameters: str = "inputs") -> ca.Function:
        """``closed_loop_rollout(X0, t0, h, p_plant, p_controller) -> X``: ``n_steps`` RK4
        steps, ``X`` of shape ``(n_x, n_steps)`` (the state after each step); a
        ``mapaccum`` of ``closed_loop_step``, so it generates to one C loop.

        ``parameters="nominal"`` specializes it for deployment: the nominal ``p_plant`` and
        ``p_controller`` are bound as constants, so that CasADi folds the zero inertia
        entries away, and the Function is ``closed_loop_rollout(X0, t0, h) -> X``.
        """
        n_steps = as_int(n_steps, "n_steps")
        if parameters not in ("inputs", "nominal"):
            raise ValueError(f"parameters must be 'inputs' or 'nominal', got {parameters!r}")
        t, X, h = ca.SX.sym("t"), ca.SX.sym("X", self.n_x), ca.SX.sym("h")
        pp, pc = ca.SX.sym("p_plant", self.p_plant.size), ca.SX.sym("p_controller", self.p_controller.size)
        X0, t0, hh = ca.MX.sym("X0", self.n_x), ca.MX.sym("t0"), ca.MX.sym("h")
        times = t0 + hh * ca.DM(list(range(n_steps))).T
        # The step with common subexpressions eliminated: plant and controller evaluate
        # D, C qd, G and J at the same state, and the generated loop shares them.
        if parameters == "nominal":
            step = self.rk4_step(t, X, h, ca.DM(self.p_plant), ca.DM(self.p_controller))
            acc = ca.Function("closed_loop_step_acc", [X, t, h], [step], {"cse": True}).mapaccum(
                "closed_loop_steps", n_steps)
            return ca.Function("closed_loop_rollout", [X0, t0, hh], [acc(X0, times, ca.repmat(hh, 1, n_steps))],
                               ["X0", "t0", "h"], ["X"])
        acc = ca.Function("closed_loop_step_acc", [X, t, h, pp, pc], [self.rk4_step(t, X, h, pp, pc)],
                          {"cse": True}).mapaccum("closed_loop_steps", n_steps)
        Pp, Pc = ca.MX.sym("p_plant", self.p_plant.size), ca.MX.sym("p_controller", self.p_controller.size)
        X = acc(X0, times, ca.repmat(hh, 1, n_steps), ca.repmat(Pp, 1, n_steps), ca.repmat(Pc, 1, n_steps))
        return ca.Function("closed_loop_rollout", [X0, t0, hh, Pp, Pc], [X],
                           ["X0", "t0", "h", "p_plant", "p_controller"], ["X"])

    def initial_state(self, q0: ArrayLike, qd0: ArrayLike, z0: ArrayLike | None = None) -> np.ndarray:
        """``X0 = (x0, z0)`` with the interleaved plant state of Eq. 37."""
        q0 = as_vector(q0, self.plant.n_dof, "q0")
        qd0 = as_vector(qd0, self.plant.n_dof, "qd0")
        z0 = self.controller.z0 if z0 is None else as_vector(z0, self.controller.n_z, "z0")
        return np.concatenate([np.column_stack([q0, qd0]).ravel(), z0])

    def _integrator(self, K: int, rtol: float, atol: float) -> ca.Function:
        """cvodes over a normalized segment ``[t0, t1]`` with K equally spaced outputs (cached)."""
        key = (K, rtol, atol)
        if key not in self._cvodes:
            tau, p = ca.SX.sym("tau"), ca.SX.sym("p", 2)  # p = (t0, t1)
            span = p[1] - p[0]
            ode = span * ca.substitute(self._segment_ode(p[0] + span * tau, self._X),
                                       ca.vertcat(self._lo, self._hi), p)
            dae = {"t": tau, "x": self._X, "p": ca.vertcat(p, self._P), "ode": ode}
            opts = {"abstol": atol, "reltol": rtol, "max_num_steps": 100000}
            self._cvodes[key] = ca.integrator(f"closed_loop_cvodes_{K}", "cvodes", dae, 0.0,
                                              list(np.arange(1, K + 1) / K), opts)
        return self._cvodes[key]

    def segments(self, t_final: float, dt: float) -> list[tuple[float, float, int]]:
        """``(t0, t1, K)``: the run split at break points, K output steps in each."""
        edges = [0.0] + [b for b in self.breakpoints if 0.0 < b < t_final] + [t_final]
        return [(a, b, max(1, round((b - a) / dt))) for a, b in itertools.pairwise(edges)]

    def run(self, q0: ArrayLike, qd0: ArrayLike, z0: ArrayLike | None = None, *, t_final: float = 1.0, dt: float = 1e-3, method: str = "cvodes",
            rtol: float = 1e-12, atol: float = 1e-12, substeps: int = 1, p_plant: ArrayLike | None = None,
            p_controller: ArrayLike | None = None) -> SimulationResult:
        """Integrate from ``(q0, qd0, z0)``; outputs every ``dt`` and at each break point.

        ``p_plant`` and ``p_controller`` default to the nominal inertial parameters of the
        plant and of the controller's model.
        """
        X = self.initial_state(q0, qd0, z0)
        pp = self.p_plant if p_plant is None else as_vector(p_plant, self.p_plant.size, "p_plant")
        pc = self.p_controller if p_controller is None else as_vector(p_controller, self.p_controller.size,
                                                                     "p_controller")
        t_final, dt = as_positive(t_final, "t_final"), as_positive(dt, "dt")
        if dt > t_final:
            raise ValueError(f"dt must be in (0, t_final], got {dt}")
        if method not in ("cvodes", "rk4"):
            raise ValueError(f"method must be 'cvodes' or 'rk4', got {method!r}")
        substeps = as_int(substeps, "substeps")
        times, states = [0.0], [X]
        for t0, t1, K in self.segments(t_final, dt):
            if method == "cvodes":
                try:
                    out = np.array(self._integrator(K, rtol, atol)(x0=X, p=np.concatenate([[t0, t1], pp, pc]))["xf"])
                except RuntimeError as exc:
                    raise SimulationError(f"cvodes failed in [{t0:g}, {t1:g}] s starting from "
                                          f"X = {np.round(X, 6).tolist()}: {str(exc).splitlines()[-1]}") from None
                seg = list(out.T)
            else:
                seg, h = [], (t1 - t0) / (K * substeps)
                Xk = X
                for k in range(K * substeps):
                    Xk = np.array(self.rk4_step(t0 + k * h, Xk, h, pp, pc)).ravel()
                    if (k + 1) % substeps == 0:
                        seg.append(Xk)
            times += list(t0 + (t1 - t0) * np.arange(1, K + 1) / K)
            states += seg
            X = seg[-1]
            bad_rows = ~np.all(np.isfinite(np.array(seg)) & (np.abs(np.array(seg)) < _DIVERGED), axis=1)
            if bad_rows.any():
                bad = int(np.argmax(bad_rows))
                raise SimulationError(f"the state diverged (non-finite or beyond {_DIVERGED:g}) at t = "
                                      f"{times[-K + bad]:.6g} s in segment [{t0:g}, {t1:g}] s, which started from "
                                      f"X = {np.round(states[-K - 1], 6).tolist()}")
        return self._result(np.array(times), np.array(states), pp, pc)

    def _result(self, t: np.ndarray, S: np.ndarray, pp: np.ndarray, pc: np.ndarray) -> SimulationResult:
        N = t.size
        if N not in self._output_maps:  # one map per output length, reused by later runs
            self._output_maps[N] = self.outputs.map(N)
        outs = self._output_maps[N](t[None, :], S.T, pp, pc)
        tau, qdd, F, q_ref, qd_ref, qdd_ref, tool, tool_ref, F_hat = (np.array(o).T for o in outs)
        ns = self.plant.n_state
        return SimulationResult(t=t, q=S[:, 0:ns:2], qd=S[:, 1:ns:2], qdd=qdd, tau=tau, F_hat=F_hat, wrench=F,
                                q_ref=q_ref, qd_ref=qd_ref, qdd_ref=qdd_ref, tool_position=tool,
                                tool_position_ref=tool_ref, controller=self.controller.name, model=self.plant.model,
                                joint_names=tuple(self.plant.joint_names))


def simulate(plant: MobileManipulator, controller: Controller, reference: Signal, wrench: Signal | None = None, *,
             controller_wrench=None, q0: ArrayLike | None = None, qd0: ArrayLike | None = None, z0: ArrayLike | None = None, **options) -> SimulationResult:
    """Simulate the closed loop once; see :class:`ClosedLoop` and :meth:`ClosedLoop.run`.

    ``q0`` and ``qd0`` default to the reference at ``t = 0``.  ``options`` go to
    :meth:`ClosedLoop.run` (``t_final``, ``dt``, ``method``, ``rtol``, ``atol``,
    ``substeps``).
    """
    loop = ClosedLoop(plant, controller, reference, wrench, controller_wrench)
    r0 = reference(0.0)
    return loop.run(r0[0] if q0 is None else q0, r0[1] if qd0 is None else qd0, z0, **options)
