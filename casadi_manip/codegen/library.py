"""Generated C as a shared library loaded back with ``casadi.external`` (CasADi's test pattern)."""

from __future__ import annotations

from collections.abc import Iterable

import casadi as ca

from .compiler import STRICT_FLAGS, compiler_id, find_compiler, load_cached
from .generate import check_c_identifier, functions_key, generate_c, lean

__all__ = ["compile_functions"]


def compile_functions(
    functions: Iterable[ca.Function], stem: str = "lib", flags: tuple[str, ...] = STRICT_FLAGS
) -> dict[str, ca.Function]:
    """Generate C for ``functions``, compile it (cached on disk) and load each with
    ``casadi.external``; returns ``{name: external Function}``.

    ``stem`` (part of the library's C name, ``cm_<stem>_<hash>``) and every Function's
    name must be C identifiers (:func:`~casadi_manip.codegen.generate.check_c_identifier`):
    ``ValueError`` naming them otherwise, before anything is generated.

    Parameters
    ----------
    functions : iterable of casadi.Function
        The Functions to compile together.
    stem : str
        Part of the library's name (a C identifier).
    flags : tuple of str
        Compiler flags (default the strict ones, ``-O3 -fPIC -Wall -Wextra -Werror ...``).

    Examples
    --------
    >>> import casadi as ca
    >>> from casadi_manip.codegen import compile_functions
    >>> x = ca.SX.sym("x", 2)
    >>> f = ca.Function("square", [x], [x * x], ["x"], ["y"])
    >>> compile_functions([f], "doctest")["square"]([3, 4]).full().ravel().tolist()
    [9.0, 16.0]
    """
    check_c_identifier(stem, "stem")
    functions = list(functions)
    for k, fn in enumerate(functions):
        if not isinstance(fn, ca.Function):
            raise ValueError(f"functions[{k}] must be a casadi Function, got {type(fn).__name__}")
        check_c_identifier(fn.name(), f"functions[{k}].name()")
    lean_fns = [lean(f) for f in functions]
    names = [f.name() for f in lean_fns]
    if len(set(names)) != len(names):
        raise ValueError(f"Function names must be unique, got {names}")
    cc = find_compiler()
    key = functions_key(lean_fns, compiler_id(cc), " ".join(flags))
    c_name = f"cm_{stem}_{key[:16]}"

    def write_sources(folder):
        return [generate_c(lean_fns, c_name, folder)[0]]

    return load_cached(
        c_name,
        key,
        write_sources,
        lambda path: {n: ca.external(n, str(path)) for n in names},
        flags,
        ("-lm",),
    )
