"""Generate C from named casadi Functions: lean (CSE, dense outputs), documented, deterministic."""

from __future__ import annotations

import hashlib
import re
from collections.abc import Iterable, Mapping
from pathlib import Path

import casadi as ca

from .interface import FunctionInterface

__all__ = ["document_header", "functions_key", "generate_c", "header_work_sizes", "lean"]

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


def generate_c(functions: Iterable[ca.Function], name: str, directory: str | Path, *,
               notes: Mapping[str, str] | None = None, preamble: str = "",
               avoid_stack: bool = False) -> tuple[Path, Path]:
    """Write ``name.c`` and ``name.h`` with every Function into ``directory``.

    The C is CasADi's, compiled as emitted (it needs ``-Wno-unused-parameter``:
    every function takes ``iw``, ``w`` and ``mem`` whether or not it uses them).  The
    header gets a comment block above each function naming its inputs and outputs,
    their shapes and order (:class:`~casadi_manip.codegen.interface.FunctionInterface`),
    with ``notes`` (input or output name -> what it holds) where given, and
    ``preamble`` (a C comment) after the calling conventions.

    ``avoid_stack=True`` puts every intermediate in the caller's work array ``w``
    (``*_SZ_W == f.sz_w()``), for a deployment that must own all its memory; the
    default keeps them in local variables (``*_SZ_W`` often 0), which is faster.
    The output depends only on the arguments, so two calls give byte-identical files.
    """
    if not name.isidentifier():
        raise ValueError(f"the C file name must be an identifier, got {name!r}")
    functions = list(functions)
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    cg = ca.CodeGenerator(f"{name}.c", {**CODEGEN_OPTIONS, "avoid_stack": bool(avoid_stack)})
    for fn in functions:
        cg.add(fn)
    cg.generate(str(directory) + "/")
    h_path = directory / f"{name}.h"
    interfaces = [FunctionInterface.of(f, notes) for f in functions]
    h_path.write_text(document_header(h_path.read_text(), interfaces, preamble))
    return directory / f"{name}.c", h_path


_CONVENTIONS = """/* Calling convention of every function below (CasADi's): arg[i] points to input i and res[i]
 * to output i, each a dense array, matrices in column-major order; a null res[i] skips that
 * output.  iw and w are work arrays of at least f_SZ_IW and f_SZ_W entries (arg and res of
 * f_SZ_ARG and f_SZ_RES); give each caller its own and a call allocates nothing and is
 * reentrant.  Each function returns 0 on success. */
"""


def document_header(header: str, interfaces: Iterable[FunctionInterface], preamble: str = "") -> str:
    """CasADi's header with the conventions (and ``preamble``) after its own preamble and
    each function's comment block above its declarations (unchanged otherwise)."""
    lines = header.splitlines()
    first = next((i for i, line in enumerate(lines) if line.startswith("#ifdef __cplusplus")), 0)
    lines[first:first] = [*_CONVENTIONS.splitlines(), *preamble.splitlines()]
    for f in interfaces:
        decl = f"int {f.name}(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem);"
        if decl not in lines:
            raise RuntimeError(f"the generated header does not declare {f.name} as expected: {decl}")
        at = lines.index(decl)
        lines[at:at] = f.header_comment().splitlines()
    return "\n".join(lines) + "\n"


_SZ_MACRO = re.compile(r"^#define (\w+)_SZ_(ARG|RES|IW|W) (\d+)$", re.MULTILINE)


def header_work_sizes(header: str) -> dict[str, dict[str, int]]:
    """``{function: {"sz_arg": ..., "sz_res": ..., "sz_iw": ..., "sz_w": ...}}`` from the
    ``*_SZ_*`` macros of a generated header: the sizes the C needs.  They equal
    ``f.sz_w()`` etc. for SX Functions generated with ``avoid_stack``; for an MX
    Function (a ``mapaccum``) the C may need less than ``f.sz_w()``."""
    sizes: dict[str, dict[str, int]] = {}
    for name, kind, value in _SZ_MACRO.findall(header):
        sizes.setdefault(name, {})[f"sz_{kind.lower()}"] = int(value)
    return sizes


def functions_key(functions: Iterable[ca.Function], *extra: str) -> str:
    """A hash of the Functions' serializations and any extra strings (compiler, flags)."""
    h = hashlib.sha256()
    for fn in functions:
        h.update(fn.serialize().encode())
    for item in extra:
        h.update(b"\0" + item.encode())
    return h.hexdigest()
