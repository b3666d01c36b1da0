"""CasADi's error messages made readable: the one line that says what went wrong, for the
messages of the simulations and of the solvers (below every layer of the package)."""

from __future__ import annotations

import re

__all__ = ["casadi_reason"]


def casadi_reason(message: str) -> str:
    """The line of a CasADi error ``message`` that says what went wrong, without CasADi's
    source locations, call chain and option listings (at most 200 characters).

    Parameters
    ----------
    message : str or Exception
        CasADi's message (an exception is taken as its text).
    """
    lines = [re.sub(r"^.*?\.[ch]pp:\d+:\s*", "", line).strip() for line in str(message).splitlines()]
    skip = (
        "Error calling",
        "Error in Function",
        ">",
        "Did you mean",
        "Use print_options",
        "Assertion",
        "CasADi -",
    )
    useful = [line for line in lines if line and not line.startswith(skip)]
    reason = useful[0] if useful else (lines[-1] if lines else "")
    return reason if len(reason) <= 200 else reason[:197] + "..."
