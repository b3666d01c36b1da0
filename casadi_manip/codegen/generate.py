"""Generate C from named casadi Functions: lean (CSE, dense outputs) and deterministic."""

from __future__ import annotations

import hashlib
import re
from collections.abc import Iterable
from pathlib import Path

import casadi as ca

__all__ = ["functions_key", "generate_c", "lean"]

#: Options of every CodeGenerator of the project: a header, plain doubles.
CODEGEN_OPTIONS = {"with_header": True, "casadi_real": "double", "casadi_int": "long long int"}


def lean(fn: ca.Function) -> ca.Function:
    """The same Function (name, inputs, outputs) with dense outputs and common
    subexpressions eliminated, ready for code generation.

    SX Functions are rebuilt from their expressions with ``cse``; others (MX, for
    example a ``mapaccum``) only get dense outputs.
    """
    if fn.is_a("SXFunction"):
        ins = fn.sx_in()
        outs = [ca.densify(o) for o in fn.call(ins)]
        return ca.Function(fn.name(), ins, outs, fn.name_in(), fn.name_out(), {"cse": True})
    ins = fn.mx_in()
    outs = [ca.densify(o) for o in fn.call(ins)]
    return ca.Function(fn.name(), ins, outs, fn.name_in(), fn.name_out())


def generate_c(functions: Iterable[ca.Function], name: str, directory: str | Path) -> tuple[Path, Path]:
    """Write ``name.c`` and ``name.h`` with every Function into ``directory``.

    The output depends only on the Functions (CasADi's code generation is
    deterministic), so two calls give byte-identical files.
    """
    if not name.isidentifier():
        raise ValueError(f"the C file name must be an identifier, got {name!r}")
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    cg = ca.CodeGenerator(f"{name}.c", CODEGEN_OPTIONS)
    for fn in functions:
        cg.add(fn)
    cg.generate(str(directory) + "/")
    c_path = directory / f"{name}.c"
    c_path.write_text(mark_parameters_used(c_path.read_text()))
    return c_path, directory / f"{name}.h"


_DEFINITION = re.compile(r"^(?:CASADI_SYMBOL_EXPORT |static )?[A-Za-z_][\w\s\*]*?\b\w+\(([^()]*)\)\s*\{\s*$")


def mark_parameters_used(c_text: str) -> str:
    """Add ``(void)param;`` at the top of every generated function definition.

    CasADi's generated functions take ``iw``, ``w`` and ``mem`` whether or not they
    use them, which ``-Wextra -Werror`` rejects as unused parameters.  Casting each
    parameter to void is a no-op for the compiler and keeps the strict flags.
    """
    out = []
    for line in c_text.splitlines():
        out.append(line)
        m = _DEFINITION.match(line)
        if m and m.group(1).strip() not in ("", "void"):
            names = [re.sub(r"[\[\]\*]", " ", p).split()[-1] for p in m.group(1).split(",")]
            out.append("  " + " ".join(f"(void){n};" for n in names))
    return "\n".join(out) + "\n"


def functions_key(functions: Iterable[ca.Function], *extra: str) -> str:
    """A hash of the Functions' serializations and any extra strings (compiler, flags)."""
    h = hashlib.sha256()
    for fn in functions:
        h.update(fn.serialize().encode())
    for item in extra:
        h.update(b"\0" + item.encode())
    return h.hexdigest()
