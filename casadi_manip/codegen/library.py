"""Generated C as a shared library loaded back with ``casadi.external`` (CasADi's test pattern)."""

from __future__ import annotations

from collections.abc import Iterable

import casadi as ca

from .compiler import STRICT_FLAGS, compiler_id, find_compiler, load_cached
from .generate import functions_key, generate_c, lean

__all__ = ["compile_functions"]


def compile_functions(functions: Iterable[ca.Function], stem: str = "lib",
                      flags: tuple[str, ...] = STRICT_FLAGS) -> dict[str, ca.Function]:
    """Generate C for ``functions``, compile it (cached on disk) and load each with
    ``casadi.external``; returns ``{name: external Function}``.

    Examples
    --------
    >>> import casadi as ca
    >>> from casadi_manip.codegen import compile_functions
    >>> x = ca.SX.sym("x", 2)
    >>> f = ca.Function("square", [x], [x * x], ["x"], ["y"])
    >>> compile_functions([f], "doctest")["square"]([3, 4]).full().ravel().tolist()
    [9.0, 16.0]
    """
    lean_fns = [lean(f) for f in functions]
    names = [f.name() for f in lean_fns]
    if len(set(names)) != len(names):
        raise ValueError(f"Function names must be unique, got {names}")
    cc = find_compiler()
    key = functions_key(lean_fns, compiler_id(cc), " ".join(flags))
    c_name = f"cm_{stem}_{key[:16]}"

    def write_sources(folder):
        return [generate_c(lean_fns, c_name, folder)[0]]

    return load_cached(c_name, key, write_sources, lambda path: {n: ca.external(n, str(path)) for n in names},
                       flags, ("-lm",))
