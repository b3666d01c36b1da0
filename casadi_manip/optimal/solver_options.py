"""Solver options checked up front: a refused name or value is a ``ValueError`` naming the
option before any problem is built, for the NMPC (``solver_options``) and
:func:`~casadi_manip.optimal.point_to_point` (``ipopt_options``) alike."""

from __future__ import annotations

import casadi as ca

from .._casadi_errors import casadi_reason
from .._checks import as_choice, as_instance

__all__ = ["check_solver_options"]


def check_solver_options(
    plugin: str,
    options: dict | None,
    base: dict | None = None,
    argument: str = "solver_options",
    prefix: str = "",
) -> dict:
    """``options`` if the nlpsol ``plugin`` accepts them, else ``ValueError`` naming the option.

    They are tried on a one-variable problem on top of ``base``, built and (for IPOPT,
    which checks some values only then) solved once; after a refusal each option is tried
    alone to name the culprit.

    Parameters
    ----------
    plugin : {"ipopt", "sqpmethod"}
        The nlpsol plugin.
    options : dict or None
        The user's options (None: none), keyed by option name.
    base : dict, optional
        The nlpsol options they are added to (default none).
    argument : str
        The name of the argument in the messages (``"solver_options"``, ``"ipopt_options"``).
    prefix : str
        Put before each name for nlpsol: ``"ipopt."`` for IPOPT's own options given bare.

    Returns
    -------
    dict
        ``options`` (an empty dict for None).
    """
    options = {} if options is None else as_instance(options, dict, argument)
    for key in options:
        if not isinstance(key, str):
            raise ValueError(f"{argument} must have string keys (option names), got {key!r:.60}")
    if not options:
        return options
    plugin = as_choice(plugin, "plugin", ("ipopt", "sqpmethod"))
    base = {**(base or {}), "error_on_fail": False}
    x = ca.SX.sym("x")
    nlp = {"x": x, "f": (x - 1) ** 2, "g": x}

    def refusal(opts: dict) -> str | None:
        try:
            probe = ca.nlpsol(
                "options_probe", plugin, nlp, {**base, **{prefix + k: v for k, v in opts.items()}}
            )
            probe(x0=0.0, lbg=-10.0, ubg=10.0)
        except RuntimeError as exc:
            return casadi_reason(exc)
        status = probe.stats().get("return_status", "")
        return f"IPOPT's status is {status}" if status == "Invalid_Option" else None

    if refusal(options) is None:
        return options
    for key, value in options.items():
        reason = refusal({key: value})
        if reason is not None:
            raise ValueError(f"{argument}[{key!r}] = {value!r:.60}: {plugin} refuses it ({reason})")
    raise ValueError(
        f"{argument}: {plugin} refuses the options {sorted(options)} together ({refusal(options)})"
    )
