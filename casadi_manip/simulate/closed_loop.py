"""The closed loop on CasADi integrators: plant and controller state integrated together.

``simulate(plant, controller, reference, wrench)`` integrates
``X = (x, z)`` -- the interleaved plant state of Eq. 37 and the controller state --
with ``cvodes`` (default) or a fixed-step RK4, split at every break point of the
reference and of the wrench so that no step straddles a discontinuity.
"""

from __future__ import annotations

import itertools
import numbers
import re
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._budget import check_memory
from .._casadi_errors import casadi_reason
from .._checks import NumericalError, as_choice, as_instance, as_int, as_positive, as_vector, check_finite
from ..control.base import Controller, as_robot, check_keywords
from .result import SimulationResult
from .signals import Signal, as_reference_signal, as_wrench_signal

if TYPE_CHECKING:
    from ..model.dynamics import Model

__all__ = [
    "EDGE",
    "ClosedLoop",
    "SimulationError",
    "casadi_reason",
    "closed_loop_rhs",
    "read_inside",
    "rk4_step",
    "simulate",
]


EDGE = 1e-12  # [s] how far inside its segment a signal is read
_DIVERGED = 1e6  # a state entry beyond this (rad, rad/s, N) means the run diverged
_MAX_NUM_STEPS = 100000  # cvodes steps allowed within one output interval
#: What a cvodes return flag means for a closed loop.
_CVODES_FLAGS = {
    "CV_TOO_MUCH_WORK": f"more than {_MAX_NUM_STEPS} internal steps within one output interval (a stiff or very "
    "fast closed loop: large gains, or a state running away)",
    "CV_TOO_MUCH_ACC": "rtol and atol ask for more accuracy than double precision gives",
    "CV_ERR_FAILURE": "the error test failed repeatedly (a state running away, or a discontinuity inside a segment)",
    "CV_CONV_FAILURE": "the corrector iteration failed repeatedly (a stiff or diverging closed loop)",
    "CV_FIRST_RHSFUNC_ERR": "the right-hand side was not finite at the start of the segment",
    "CV_RHSFUNC_FAIL": "the right-hand side was not finite (a state running away)",
    "CV_REPTD_RHSFUNC_ERR": "the right-hand side was not finite repeatedly (a state running away)",
    "CV_UNREC_RHSFUNC_ERR": "the right-hand side was not finite (a state running away)",
}
#: What the symbolic builders take for a time, a state or a step: an expression or a number.
_EXPRESSION = (ca.SX, ca.MX, ca.DM, numbers.Real)


def _state_text(X) -> str:
    """A state vector for a message: 6 significant digits per entry (no overflow for huge ones)."""
    return "[" + ", ".join(f"{v:.6g}" for v in np.ravel(X)) + "]"


def read_inside(time, lo, hi):
    """``time`` clamped to ``[lo + 1e-12, hi - 1e-12]``: the instant at which the signals
    of an interval ``[lo, hi]`` are read, so that a step ending or starting on a break
    point sees the piece it belongs to.

    Parameters
    ----------
    time : casadi.SX or float
        The instant.
    lo, hi : casadi.SX or float
        The interval's ends.
    """
    for name, value in (("time", time), ("lo", lo), ("hi", hi)):
        as_instance(value, _EXPRESSION, name)
    return ca.fmin(ca.fmax(time, lo + EDGE), hi - EDGE)


def rk4_step(f, t, X, h):
    """One classical RK4 step of ``X' = f(t, X, lo, hi)`` over ``[t, t + h]`` (SX).

    ``f`` reads its signals inside the step (:func:`read_inside` with ``lo = t``,
    ``hi = t + h``): a fixed step never straddles a break point that lies on its grid.

    Parameters
    ----------
    f : callable
        ``f(t, X, lo, hi) -> X'``.
    t : casadi.SX or float
        Start of the step.
    X : casadi.SX
        State at ``t``.
    h : casadi.SX or float
        The step.
    """
    if not callable(f):
        raise ValueError(f"f must be a callable f(t, X, lo, hi), got {type(f).__name__}")
    for name, value in (("t", t), ("X", X), ("h", h)):
        as_instance(value, _EXPRESSION, name)
    k1 = f(t, X, t, t + h)
    k2 = f(t + h / 2, X + h / 2 * k1, t, t + h)
    k3 = f(t + h / 2, X + h / 2 * k2, t, t + h)
    k4 = f(t + h, X + h * k3, t, t + h)
    return X + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def closed_loop_rhs(
    plant: Model, controller: Controller, t, X, p_plant, p_controller, reference, F_plant, F_controller
):
    """The closed-loop right-hand side, the one builder of every closed loop (simulator,
    Monte Carlo, NMPC plant, deployment bundle).

    ``X = (x, z)``: the interleaved plant state and the controller state.  ``reference``
    is ``(q_ref, qd_ref, qdd_ref)``; ``F_plant`` the wrench acting on the plant and
    ``F_controller`` what the controller's wrench input receives; ``p_plant`` and
    ``p_controller`` the inertial parameters of the plant and of the controller's model.
    All SX.  Returns ``(Xdot, tau, qdd, F_hat)``.
    """
    ns = as_robot(plant, "plant").n_state
    as_instance(controller, Controller, "controller")
    x, z = X[:ns], X[ns:]
    q, qd = x[0::2], x[1::2]
    q_ref, qd_ref, qdd_ref = reference
    tau, zdot, F_hat = controller.function(t, q, qd, z, q_ref, qd_ref, qdd_ref, F_controller, p_controller)
    qdd = plant.functions["forward_dynamics"](q, qd, tau, F_plant, p_plant)
    xdot = ca.SX.zeros(ns)
    xdot[0::2], xdot[1::2] = qd, qdd
    return ca.vertcat(xdot, zdot), tau, qdd, F_hat


class SimulationError(NumericalError, RuntimeError):
    """The integrator failed or the state diverged; the message names the time and the state.

    A :class:`~casadi_manip.NumericalError` (so a ``ValueError``: finite inputs gave no finite
    run) and, as before, a ``RuntimeError``."""


class ClosedLoop:
    """The closed-loop ODE of one plant, controller, reference and wrench, built once.

    Parameters
    ----------
    plant : Robot or MobileManipulator
        The robot simulated (it may differ from the one the controller was built on).
    controller : Controller
    reference : Signal
        ``t -> (q_ref, qd_ref, qdd_ref)``.
    wrench : Signal or array_like, optional
        The true wrench ``F(t)`` acting on the plant: a profile or a constant vector of
        ``plant.n_wrench`` entries, 6 per tool (default none).
    controller_wrench : Signal or array_like, optional
        What the controller's ``F`` input receives: the exact profile (impedance with a
        known wrench), a constant guess, or nothing (zeros, default).

    Attributes
    ----------
    rk4_step : casadi.Function
        ``closed_loop_step(t, X, h, p_plant, p_controller) -> X_next``: one RK4 step of the
        closed loop, one SX expression; where that exceeds :attr:`INLINE_STEP_MAX` operations
        (from 5 to 7 joints on), four calls of one stage Function, so that its C (a deployment
        bundle's) holds the controller and the plant once, not four times.
    """

    def __init__(
        self,
        plant: Model,
        controller: Controller,
        reference: Signal,
        wrench: Signal | None = None,
        controller_wrench: Signal | np.ndarray | None = None,
    ) -> None:
        as_robot(plant, "plant")
        as_instance(controller, Controller, "controller")
        if controller.function.size1_in(1) != plant.n_dof:
            raise ValueError(
                f"controller: it was built for {controller.function.size1_in(1)} joints, the plant "
                f"has {plant.n_dof}"
            )
        if controller.function.numel_in(7) != plant.n_wrench:
            raise ValueError(
                f"controller: it was built for a wrench of {controller.function.numel_in(7)} entries, the "
                f"plant's has {plant.n_wrench} (6 per tool)"
            )
        self.plant, self.controller = plant, controller
        self.reference = as_reference_signal(reference, plant.n_dof)
        self.wrench = as_wrench_signal(wrench, "wrench", plant)
        self.controller_wrench = controller_wrench = as_wrench_signal(
            controller_wrench, "controller_wrench", plant
        )
        self.breakpoints = tuple(
            sorted(
                set(self.reference.breakpoints)
                | set(self.wrench.breakpoints)
                | set(controller_wrench.breakpoints)
            )
        )
        self.n_x = plant.n_state + controller.n_z
        self.p_plant, self.p_controller = plant.inertial_parameters(), np.asarray(controller.p0, dtype=float)
        t, X = ca.SX.sym("t"), ca.SX.sym("X", self.n_x)
        pp, pc = ca.SX.sym("p_plant", plant.n_params), ca.SX.sym("p_controller", self.p_controller.size)
        q = X[0 : plant.n_state : 2]
        ref = self.reference.function(t)
        q_ref = ref[0]
        F_true = self.wrench.function(t)
        Xdot, tau, qdd, F_hat = closed_loop_rhs(
            plant, controller, t, X, pp, pc, ref, F_true, controller_wrench.function(t)
        )
        tool = plant.functions["tool_position"](q)
        tool_ref = plant.functions["tool_position"](q_ref)
        self._t, self._X, self._Xdot, self._P = t, X, Xdot, ca.vertcat(pp, pc)
        io = ["t", "X", "p_plant", "p_controller"]
        self.ode = ca.Function("closed_loop_ode", [t, X, pp, pc], [Xdot], io, ["Xdot"])
        self.outputs = ca.Function(
            "closed_loop_outputs",
            [t, X, pp, pc],
            [tau, qdd, F_true, *ref, tool, tool_ref, F_hat],
            io,
            ["tau", "qdd", "F", "q_ref", "qd_ref", "qdd_ref", "tool", "tool_ref", "F_hat"],
        )
        # Within a segment [lo, hi] every signal is read strictly inside it (see rk4_step).
        lo, hi, h = ca.SX.sym("lo"), ca.SX.sym("hi"), ca.SX.sym("h")

        def f(time, state, a=lo, b=hi):
            return ca.substitute(Xdot, ca.vertcat(t, X), ca.vertcat(read_inside(time, a, b), state))

        step_io = (["t", "X", "h", "p_plant", "p_controller"], ["X_next"])
        self.rk4_step = ca.Function("closed_loop_step", [t, X, h, pp, pc], [rk4_step(f, t, X, h)], *step_io)
        self._segment_ode = f
        self._lo, self._hi = lo, hi
        self._stages: dict[tuple[str, bool], tuple[ca.Function, ...]] = {}
        if self.rk4_step.n_instructions() > self.INLINE_STEP_MAX:
            # the four stages as calls of one Function (its C once: a deployment bundle's
            # closed_loop_step, whose inline C would hold the controller and the plant four times)
            calls = self._step(
                "closed_loop_calls", self._stage_functions("continuous", False), "rk4", False, ca.MX
            )
            t_, X_, h_ = ca.MX.sym("t"), ca.MX.sym("X", self.n_x), ca.MX.sym("h")
            pp_, pc_ = ca.MX.sym("p_plant", plant.n_params), ca.MX.sym("p_controller", self.p_controller.size)
            self.rk4_step = ca.Function(
                "closed_loop_step", [t_, X_, h_, pp_, pc_], [calls(X_, t_, h_, pp_, pc_)], *step_io
            )
        self._cvodes: dict[tuple, ca.Function] = {}
        self._output_maps: dict[int, ca.Function] = {}

    #: The explicit Runge-Kutta schemes a sampled-data rollout can integrate the plant with over a
    #: sample: ``(name, stages, weights, denominator)``, each stage after the first ``(c, a)`` (its
    #: time ``t + c h`` and its state ``x + h sum(a_j k_j)``), the step ``x + h / denominator *
    #: sum(weights_i k_i)``.
    PLANT_SCHEMES = (
        (
            "rk4",
            ((0.5, (0.5,)), (0.5, (0.0, 0.5)), (1.0, (0.0, 0.0, 1.0))),
            (1, 2, 2, 1),
            6,
        ),  # classical, order 4
        ("rk3", ((0.5, (0.5,)), (1.0, (-1.0, 2.0))), (1, 4, 1), 6),  # Kutta's, order 3
        ("midpoint", ((0.5, (0.5,)),), (0, 1), 1),  # order 2
    )
    #: Operations of a rollout's step up to which its stages are inlined into one function (shared
    #: subexpressions, constants folded across stages); a larger step calls one function per stage,
    #: whose code is reused by every stage and stays in the instruction cache (from 5 to 7 joints on,
    #: docs/benchmarks.md).
    INLINE_STEP_MAX = 6000

    def rollout(
        self,
        n_steps: int,
        parameters: str = "inputs",
        sampling: str = "continuous",
        plant_scheme: str = "rk4",
    ) -> ca.Function:
        """``closed_loop_rollout(X0, t0, h, p_plant, p_controller) -> X``: ``n_steps`` steps
        of ``h`` from ``X0`` at ``t0``, ``X`` of shape ``(n_x, n_steps)`` (the state after each
        step), generated to C as nested calls of one step (:meth:`_accumulate`).

        ``sampling="continuous"`` (default): RK4 of the whole closed loop (``closed_loop_step``),
        the controller evaluated in each of the four stages, as :meth:`run` with
        ``method="rk4"``.

        ``sampling="zoh"``: a digital controller sampled every ``h`` (``closed_loop_rollout_zoh_
        <plant_scheme>``).  At each sample ``t_k`` the controller runs once, on ``X_k``; its torque
        is held (zero-order hold) while the plant evolves over ``[t_k, t_k + h]`` under the wrench
        ``F(t)``, integrated by ``plant_scheme`` (:attr:`PLANT_SCHEMES`: ``"rk4"``, ``"rk3"`` or
        ``"midpoint"``, 4, 3 or 2 forward dynamics per step); the controller's state advances by
        its derivative held over the sample, ``z_{k+1} = z_k + h zdot_k``, as a discrete-time
        implementation of the law computes it.  This is another closed loop than the continuous
        one, which it approaches as ``h -> 0`` (to first order, docs/benchmarks.md).

        ``parameters="nominal"`` specializes it for deployment: the nominal ``p_plant`` and
        ``p_controller`` are bound as constants, so that CasADi folds the zero inertia
        entries away, and the Function is ``(X0, t0, h) -> X``.  Otherwise the parameters are
        handed to every step as they are (not repeated ``n_steps`` times).

        Parameters
        ----------
        n_steps : int
            Steps of the rollout.
        parameters : {"inputs", "nominal"}
            The inertial parameters as inputs, or bound to the nominal ones (see above).
        sampling : {"continuous", "zoh"}
            RK4 of the whole loop, or a sampled controller (see above).
        plant_scheme : str
            The plant's integrator with ``sampling="zoh"`` (default "rk4").
        """
        n_steps = as_int(n_steps, "n_steps")
        parameters = as_choice(parameters, "parameters", ("inputs", "nominal"))
        sampling = as_choice(sampling, "sampling", ("continuous", "zoh"))
        plant_scheme = as_choice(plant_scheme, "plant_scheme", [scheme[0] for scheme in self.PLANT_SCHEMES])
        if sampling == "continuous" and plant_scheme != "rk4":
            raise ValueError(
                f"plant_scheme={plant_scheme!r} needs sampling='zoh': the continuous rollout is RK4 of "
                "the whole closed loop"
            )
        name = (
            "closed_loop_rollout" if sampling == "continuous" else f"closed_loop_rollout_zoh_{plant_scheme}"
        )
        nominal = parameters == "nominal"
        stages = self._stage_functions(sampling, nominal)
        step = self._step(name, stages, plant_scheme, nominal, ca.SX)
        if step.n_instructions() > self.INLINE_STEP_MAX:
            step = self._step(name, stages, plant_scheme, nominal, ca.MX)
        names = ["X0", "t0", "h"] + ([] if nominal else ["p_plant", "p_controller"])
        return self._accumulate(step, n_steps, name, names)

    def _stage_functions(self, sampling: str, nominal: bool) -> tuple[ca.Function, ...]:
        """:meth:`_build_stages`, built once per ``(sampling, nominal)`` (the rollouts and the
        step share them: one C function each)."""
        key = (sampling, nominal)
        if key not in self._stages:
            self._stages[key] = self._build_stages(sampling, nominal)
        return self._stages[key]

    def _build_stages(self, sampling: str, nominal: bool) -> tuple[ca.Function, ...]:
        """The SX Functions of a rollout's stages, with the nominal parameters folded in or as
        the last inputs.  ``continuous``: ``(ode,)``, ``ode(time, X, lo, hi, [p_plant,
        p_controller]) -> Xdot`` (the signals read inside ``[lo, hi]``).  ``zoh``: ``(sample,
        plant)``, ``sample(t, X, h, [p_plant, p_controller]) -> (Xdot, tau)`` the closed loop at
        the sample and ``plant(time, x, tau, t, h, [p_plant]) -> xdot`` the plant under the held
        ``tau`` and the wrench at ``time`` (read inside ``[t, t + h]``)."""
        pp, pc = ca.SX.sym("p_plant", self.p_plant.size), ca.SX.sym("p_controller", self.p_controller.size)
        t, X, h, lo, hi = (
            ca.SX.sym("t"),
            ca.SX.sym("X", self.n_x),
            ca.SX.sym("h"),
            ca.SX.sym("lo"),
            ca.SX.sym("hi"),
        )
        P: tuple[ca.SX | ca.DM, ca.SX | ca.DM] = (
            (ca.DM(self.p_plant), ca.DM(self.p_controller)) if nominal else (pp, pc)
        )

        def function(fname, inputs, outputs, params):
            return ca.Function(fname, inputs + ([] if nominal else params), outputs, {"cse": True})

        if sampling == "continuous":
            Xdot = ca.substitute(self._segment_ode(t, X, lo, hi), self._P, ca.vertcat(*P))
            return (function("closed_loop_stage", [t, X, lo, hi], [Xdot], [pp, pc]),)
        ns, tr = self.plant.n_state, read_inside(t, t, t + h)
        Xdot, tau, _, _ = closed_loop_rhs(
            self.plant,
            self.controller,
            tr,
            X,
            *P,
            self.reference.function(tr),
            self.wrench.function(tr),
            self.controller_wrench.function(tr),
        )
        time, x, u = ca.SX.sym("time"), ca.SX.sym("x", ns), ca.SX.sym("tau", self.plant.n_dof)
        xdot = ca.SX.zeros(ns)
        F = self.wrench.function(read_inside(time, t, t + h))
        xdot[0::2], xdot[1::2] = (
            x[1::2],
            self.plant.functions["forward_dynamics"](x[0::2], x[1::2], u, F, P[0]),
        )
        return (
            function("closed_loop_sample", [t, X, h], [Xdot, tau], [pp, pc]),
            function("plant_stage", [time, x, u, t, h], [xdot], [pp]),
        )

    def _step(
        self, name: str, stages: tuple[ca.Function, ...], plant_scheme: str, nominal: bool, sym
    ) -> ca.Function:
        """``<name>_step(X, t, h, [p_plant, p_controller]) -> X_next`` from the ``stages`` of
        :meth:`_stage_functions` (``nominal``: they take no parameters): with ``sym = ca.SX`` the
        stages are inlined (common subexpressions eliminated across them), with ``ca.MX`` each
        is a call."""
        t, X, h = sym.sym("t"), sym.sym("X", self.n_x), sym.sym("h")
        shared = (
            []
            if nominal
            else [sym.sym("p_plant", self.p_plant.size), sym.sym("p_controller", self.p_controller.size)]
        )
        if len(stages) == 1:  # continuous: RK4 of the closed loop
            X_next = rk4_step(lambda time, state, lo, hi: stages[0](time, state, lo, hi, *shared), t, X, h)
        else:  # sampled: the controller once, the plant under the held torque
            sample, plant = stages
            ns = self.plant.n_state
            Xdot, tau = sample(t, X, h, *shared)
            _, stage_list, weights, denominator = next(s for s in self.PLANT_SCHEMES if s[0] == plant_scheme)
            x, ks = X[:ns], [Xdot[:ns]]  # the first stage is the closed loop's own plant derivative
            for c, a in stage_list:
                ks.append(
                    plant(
                        t + c * h,
                        x + h * sum(aj * kj for aj, kj in zip(a, ks, strict=False) if aj),
                        tau,
                        t,
                        h,
                        *shared[:1],
                    )
                )
            x_next = x + h / denominator * sum(
                w * k if w != 1 else k for w, k in zip(weights, ks, strict=False) if w
            )
            X_next = ca.vertcat(x_next, X[ns:] + h * Xdot[ns:])
        opts = {"cse": True} if sym is ca.SX else {}
        return ca.Function(f"{name}_step", [X, t, h, *shared], [X_next], opts)

    @staticmethod
    def _accumulate(
        step: ca.Function, n_steps: int, name: str, names: list[str], base: int = 10
    ) -> ca.Function:
        """``name(X0, t0, h, *shared) -> X``: ``step(X, t, h, *shared) -> X_next`` applied
        ``n_steps`` times at ``t = t0 + k h``, the states after each step side by side.

        As ``mapaccum``, a tower of blocks of ``base`` unrolled calls of the block below (so the
        graph and the generated C stay small), but each block takes the index ``k0`` of its
        first step and forms ``t0 + k h`` itself, and the shared inputs (the parameters) reach
        every call as they are: no ``n_steps``-long copies of ``t``, ``h`` and ``p``."""
        nx, n_shared = step.size1_in(0), step.n_in() - 3

        def symbols():
            return (
                ca.MX.sym("X0", nx),
                ca.MX.sym("k0"),
                ca.MX.sym("t0"),
                ca.MX.sym("h"),
                [ca.MX.sym(f"s{k}", step.sparsity_in(3 + k)) for k in range(n_shared)],
            )

        def chain(block, size: int, count: int, x, k0, t0, hh, shared) -> list:
            """``count`` calls of ``block`` (``size`` steps each, 1: ``step``) one after the other."""
            out = []
            for j in range(count):
                k = k0 + j * size
                x = step(x, t0 + k * hh, hh, *shared) if block is None else block(x, k, t0, hh, *shared)
                out.append(x)
                x = x[:, -1]
            return out

        # steps -> the block of that many steps (1: the step itself)
        blocks: dict[int, ca.Function | None] = {1: None}
        size = 1
        while size * base <= n_steps:
            X0, k0, t0, hh, shared = symbols()
            blocks[size * base] = ca.Function(
                f"{name}_{size * base}",
                [X0, k0, t0, hh, *shared],
                [ca.horzcat(*chain(blocks[size], size, base, X0, k0, t0, hh, shared))],
            )
            size *= base
        X0, _, t0, hh, shared = symbols()
        out, x, done = [], X0, 0
        for size in sorted(blocks, reverse=True):  # n_steps in base-`base` digits: the largest blocks first
            count = (n_steps - done) // size
            if count:
                out += chain(blocks[size], size, count, x, done, t0, hh, shared)
                x, done = out[-1][:, -1], done + count * size
        return ca.Function(name, [X0, t0, hh, *shared], [ca.horzcat(*out)], names, ["X"])

    def initial_state(self, q0: ArrayLike, qd0: ArrayLike, z0: ArrayLike | None = None) -> np.ndarray:
        """``X0 = (x0, z0)`` with the interleaved plant state of Eq. 37.

        Parameters
        ----------
        q0 : array_like, shape (n_dof,)
            Initial joint positions.
        qd0 : array_like, shape (n_dof,)
            Initial joint velocities.
        z0 : array_like, optional
            Initial controller state; default the controller's ``z0``.
        """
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
            ode = span * ca.substitute(
                self._segment_ode(p[0] + span * tau, self._X), ca.vertcat(self._lo, self._hi), p
            )
            dae = {"t": tau, "x": self._X, "p": ca.vertcat(p, self._P), "ode": ode}
            opts = {"abstol": atol, "reltol": rtol, "max_num_steps": _MAX_NUM_STEPS}
            self._cvodes[key] = ca.integrator(
                f"closed_loop_cvodes_{K}", "cvodes", dae, 0.0, list(np.arange(1, K + 1) / K), opts
            )
        return self._cvodes[key]

    def segments(self, t_final: float, dt: float) -> list[tuple[float, float, int]]:
        """``(t0, t1, K)``: the run split at break points, K output steps in each.

        Parameters
        ----------
        t_final : float
            Duration [s].
        dt : float
            Output step [s].
        """
        t_final, dt = as_positive(t_final, "t_final"), as_positive(dt, "dt")
        edges = [0.0] + [b for b in self.breakpoints if 0.0 < b < t_final] + [t_final]
        return [(a, b, max(1, round((b - a) / dt))) for a, b in itertools.pairwise(edges)]

    def run(
        self,
        q0: ArrayLike,
        qd0: ArrayLike,
        z0: ArrayLike | None = None,
        *,
        t_final: float = 1.0,
        dt: float = 1e-3,
        method: str = "cvodes",
        rtol: float = 1e-12,
        atol: float = 1e-12,
        substeps: int = 1,
        p_plant: ArrayLike | None = None,
        p_controller: ArrayLike | None = None,
    ) -> SimulationResult:
        """Integrate from ``(q0, qd0, z0)``; outputs every ``dt`` and at each break point.

        ``p_plant`` and ``p_controller`` default to the nominal inertial parameters of the
        plant and of the controller's model.

        Parameters
        ----------
        q0 : array_like, shape (n_dof,)
            Initial joint positions.
        qd0 : array_like, shape (n_dof,)
            Initial joint velocities.
        z0 : array_like, optional
            Initial controller state; default the controller's ``z0``.
        t_final : float
            Duration [s].
        dt : float
            Output step [s] (and the step of ``method="rk4"``).
        method : {"cvodes", "rk4"}
            The integrator.
        rtol, atol : float
            Tolerances of cvodes.
        substeps : int
            RK4 steps per output step.
        p_plant, p_controller : array_like, optional
            See above.

        Raises
        ------
        ValueError
            Before any work: an argument of the wrong type, shape or range (named), a run
            whose output would not fit in memory (``dt`` and ``t_final`` named), or an initial
            state with an entry beyond 1e6 (``q0``, ``qd0`` or ``z0`` named).
        NumericalError
            The closed loop's right-hand side is not finite at the initial state.
        SimulationError
            (a ``NumericalError`` and a ``RuntimeError``) cvodes failed -- the message names
            the output interval and the state where, the reason and the remedies -- or the
            state became non-finite or beyond 1e6 -- the message names the time.
        """
        t_final, dt = as_positive(t_final, "t_final"), as_positive(dt, "dt")
        if dt > t_final:
            raise ValueError(f"dt must be in (0, t_final], got {dt}")
        method = as_choice(method, "method", ("cvodes", "rk4"))
        rtol, atol = as_positive(rtol, "rtol"), as_positive(atol, "atol")
        substeps = as_int(substeps, "substeps")
        X = self.initial_state(q0, qd0, z0)
        pp = self.p_plant if p_plant is None else as_vector(p_plant, self.p_plant.size, "p_plant")
        pc = (
            self.p_controller
            if p_controller is None
            else as_vector(p_controller, self.p_controller.size, "p_controller")
        )
        segments = self.segments(t_final, dt)
        check_memory(
            self._run_bytes(1 + sum(K for _, _, K in segments)),
            f"dt={dt:g} with t_final={t_final:g}",
            "use a larger dt or a shorter t_final",
        )
        self._check_start(X, pp, pc)
        times, states = [0.0], [X]
        for t0, t1, K in segments:
            if method == "cvodes":
                seg = self._run_cvodes(K, rtol, atol, X, t0, t1, pp, pc)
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
                raise SimulationError(
                    f"the state diverged (non-finite or beyond {_DIVERGED:g}) at t = "
                    f"{times[-K + bad]:.6g} s in segment [{t0:g}, {t1:g}] s, which started from "
                    f"X = {_state_text(states[-K - 1])}; lower the gains, or use a "
                    "smaller dt with method='rk4'",
                    "closed_loop_ode",
                    ("t", "X"),
                )
        return self._result(np.array(times), np.array(states), pp, pc)

    def _check_start(self, X: np.ndarray, pp: np.ndarray, pc: np.ndarray) -> None:
        """Refuse an initial state the run would call diverged at once (an entry beyond 1e6:
        ``ValueError`` naming ``q0``, ``qd0`` or ``z0``) and one where the closed loop's right-hand
        side is not finite (:class:`~casadi_manip.NumericalError` naming the inputs)."""
        big = np.flatnonzero(np.abs(X) >= _DIVERGED)
        if big.size:
            i, ns = int(big[0]), self.plant.n_state
            name, k = (("q0", i // 2) if i % 2 == 0 else ("qd0", i // 2)) if i < ns else ("z0", i - ns)
            raise ValueError(
                f"{name} has the entry {X[i]:g} at {k}, beyond the {_DIVERGED:g} at which a run counts as "
                "diverged"
            )
        check_finite(
            np.array(self.ode(0.0, X, pp, pc)),
            self.ode.name(),
            ("q0", "qd0", "z0", "p_plant", "p_controller"),
        )

    def _run_bytes(self, n_samples: int) -> float:
        """Bytes a run of ``n_samples`` output samples holds at its peak: the states (the
        integrator's output, its numpy copy, the list of rows and the stacked array), the
        signals of the result (CasADi's and numpy's copies) and about 200 bytes of Python
        objects per sample."""
        # tau, qdd, q_ref, qd_ref, qdd_ref (n each), F, F_hat (n_wrench each), tool, tool_ref (3 per tool), t
        n_signals = 5 * self.plant.n_dof + 3 * self.plant.n_wrench + 1
        return float(n_samples) * (8.0 * (4 * self.n_x + 2 * n_signals) + 200.0)

    def _run_cvodes(
        self,
        K: int,
        rtol: float,
        atol: float,
        X: np.ndarray,
        t0: float,
        t1: float,
        pp: np.ndarray,
        pc: np.ndarray,
    ) -> list[np.ndarray]:
        """The K output states of cvodes over ``[t0, t1]`` from ``X``.  A failure raises
        :class:`SimulationError` naming the segment, the output interval where it failed (found
        again one interval at a time) and the state there, the reason and the remedies."""
        try:
            return list(
                np.array(self._integrator(K, rtol, atol)(x0=X, p=np.concatenate([[t0, t1], pp, pc]))["xf"]).T
            )
        except RuntimeError as exc:
            message = str(exc)
        flag = re.search(r'CVode returned "(\w+)"', message)
        if flag:
            reason = f"{flag.group(1)}, {_CVODES_FLAGS.get(flag.group(1), 'see the CVODES documentation')}"
        else:
            reason = casadi_reason(message)
        where = self._cvodes_failure(K, rtol, atol, X, t0, t1, pp, pc)
        at = (
            ""
            if where is None
            else (
                f"; it failed between t = {where[0]:.6g} and {where[1]:.6g} s, from "
                f"X = {_state_text(where[2])}"
            )
        )
        raise SimulationError(
            f"cvodes failed in [{t0:g}, {t1:g}] s starting from X = {_state_text(X)}: "
            f"{reason}{at}. Remedies: a smaller dt (each output interval has its own budget of "
            f"{_MAX_NUM_STEPS} steps), looser rtol/atol, method='rk4' with a small dt, or smaller "
            "gains",
            "cvodes",
            ("t", "X"),
        )

    def _cvodes_failure(self, K, rtol, atol, X, t0, t1, pp, pc) -> tuple[float, float, np.ndarray] | None:
        """``(ta, tb, X(ta))``: the first output interval of ``[t0, t1]`` on which cvodes fails
        when run one interval at a time, or None if it does not fail so."""
        step = self._integrator(1, rtol, atol)
        edges = t0 + (t1 - t0) * np.arange(K + 1) / K
        for ta, tb in itertools.pairwise(edges):
            try:
                X_next = np.array(step(x0=X, p=np.concatenate([[ta, tb], pp, pc]))["xf"]).ravel()
            except RuntimeError:
                return float(ta), float(tb), X
            if not np.all(np.isfinite(X_next)):
                return float(ta), float(tb), X
            X = X_next
        return None

    def _result(self, t: np.ndarray, S: np.ndarray, pp: np.ndarray, pc: np.ndarray) -> SimulationResult:
        N = t.size
        if N not in self._output_maps:  # one map per output length, reused by later runs
            self._output_maps[N] = self.outputs.map(N)
        outs = [np.array(o).T for o in self._output_maps[N](t[None, :], S.T, pp, pc)]
        check_finite(outs, self.outputs.name(), ("t", "X", "p_plant", "p_controller"))
        tau, qdd, F, q_ref, qd_ref, qdd_ref, tool, tool_ref, F_hat = outs
        ns = self.plant.n_state
        return SimulationResult(
            t=t,
            q=S[:, 0:ns:2],
            qd=S[:, 1:ns:2],
            qdd=qdd,
            tau=tau,
            F_hat=F_hat,
            wrench=F,
            q_ref=q_ref,
            qd_ref=qd_ref,
            qdd_ref=qdd_ref,
            tool_position=tool,
            tool_position_ref=tool_ref,
            controller=self.controller.name,
            model=self.plant.model,
            joint_names=tuple(self.plant.joint_names),
            tool_names=tuple(self.plant.tool_names) if self.plant.n_tools > 1 else (),
        )


def simulate(
    plant: Model,
    controller: Controller,
    reference: Signal,
    wrench: Signal | None = None,
    *,
    controller_wrench=None,
    q0: ArrayLike | None = None,
    qd0: ArrayLike | None = None,
    z0: ArrayLike | None = None,
    **options,
) -> SimulationResult:
    """Simulate the closed loop once; see :class:`ClosedLoop` and :meth:`ClosedLoop.run`.

    ``q0`` and ``qd0`` default to the reference at ``t = 0``.  ``options`` go to
    :meth:`ClosedLoop.run` (``t_final``, ``dt``, ``method``, ``rtol``, ``atol``,
    ``substeps``, ``p_plant``, ``p_controller``); any other raises ``ValueError`` naming it.

    Parameters
    ----------
    plant : Robot or MobileManipulator
        The robot simulated.
    controller : Controller
        The control law.
    reference : Signal
        The joint reference.
    wrench : Signal, optional
        The wrench on the plant; default none.
    controller_wrench : Signal or array_like, optional
        What the controller's wrench input receives; default zeros.
    q0, qd0 : array_like, optional
        Initial state; default the reference at ``t = 0``.
    z0 : array_like, optional
        Initial controller state; default the controller's.
    **options
        See above.
    """
    check_keywords(options, ClosedLoop.run, "option", "simulate", exclude=("self", "q0", "qd0", "z0"))
    loop = ClosedLoop(plant, controller, reference, wrench, controller_wrench)
    r0 = loop.reference(0.0)
    return loop.run(r0[0] if q0 is None else q0, r0[1] if qd0 is None else qd0, z0, **options)
