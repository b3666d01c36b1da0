"""Generate C from named casadi Functions: lean (CSE, dense outputs), documented, deterministic.

Every name that becomes a C symbol or file (a Function's name, the ``name`` of
:func:`generate_c`, the ``stem`` of :func:`~casadi_manip.codegen.compile_functions`) is
checked first by :func:`check_c_identifier`, so that a bad one gives a ``ValueError``
naming the argument instead of a CasADi or compiler message.
"""

from __future__ import annotations

import hashlib
import os
import re
from collections.abc import Iterable, Mapping
from pathlib import Path

import casadi as ca

from .._output import temporary_folder
from .interface import FunctionInterface

__all__ = ["C_RESERVED", "check_c_identifier", "document_header", "functions_key", "generate_c",
           "header_work_sizes", "lean", "rollout_memory"]

#: Names a generated C symbol must not take: the C keywords (C89 to C23) and the C
#: standard-library functions and macros that generated code or its callers are likely
#: to meet (memory, strings, I/O, process control, the math of ``math.h``), plus
#: ``main``.  Not every reserved name of the standard, but the ones a user would pick.
C_RESERVED = frozenset({
    "auto", "break", "case", "char", "const", "continue", "default", "do", "double", "else", "enum", "extern",
    "float", "for", "goto", "if", "inline", "int", "long",
    "register", "restrict", "return", "short", "signed", "sizeof", "static", "struct", "switch", "typedef", "union",
    "unsigned", "void", "volatile", "while",
    "bool", "true", "false", "nullptr", "alignas", "alignof", "constexpr", "static_assert", "thread_local", "typeof",
    "typeof_unqual",
    "main", "malloc", "calloc", "realloc", "free", "aligned_alloc", "alloca", "memcpy", "memmove", "memset", "memcmp",
    "memchr",
    "strlen", "strcpy", "strncpy", "strcat", "strncat", "strcmp", "strncmp", "strchr", "strrchr", "strstr", "strdup",
    "printf", "fprintf", "sprintf", "snprintf", "vprintf", "puts", "putchar", "fputs", "fopen", "fclose", "fread",
    "fwrite", "fflush", "getchar", "scanf",
    "exit", "abort", "atexit", "quick_exit", "_Exit", "system", "getenv", "assert", "errno", "signal", "raise",
    "setjmp", "longjmp",
    "abs", "labs", "fabs", "sqrt", "cbrt", "exp", "exp2", "log", "log2", "log10", "pow", "sin", "cos", "tan", "asin",
    "acos", "atan", "atan2", "sinh", "cosh", "tanh",
    "floor", "ceil", "round", "trunc", "fmod", "fmin", "fmax", "hypot", "erf", "isnan", "isinf", "qsort", "bsearch",
    "rand", "srand", "time", "clock",
    "NULL", "EOF",
})
_C_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
#: Names CasADi's generated C defines for itself: its numbered functions, sparsities and
#: constants (``casadi_f0``, ``casadi_s1``, ``casadi_c0``, ...), its types and the runtime
#: helpers a generated file commonly holds (not every one of them); then the names the C
#: standard reserves (``__...``, ``_`` and a capital).
_CASADI_NAME = re.compile(r"casadi_(?:[a-z]\d+|real|int|copy|clear|fill|zeros|sq|sign|fmin|fmax|dot|"
                          r"norm_1|norm_2|norm_inf|mtimes|trans|project|densify|axpy|scal|bilin|rank1|"
                          r"clip_min|clip_max|vfmin|vfmax|iszero|printme|mmin|mmax|low|flip|sparsify)")

#: Memory to build one ``mapaccum`` rollout symbolically, per step: measured at about 18 kB
#: per step (the paper's robot, 14 states) while it is built, and about 4 kB per step per
#: rollout held until compiled; rounded up.  The rollouts of the bundle, the Monte Carlo and
#: the payload study take their time grid as a constant, so their size grows as 1 / dt.
_ROLLOUT_BUILD_BYTES_PER_STEP = 20e3
_ROLLOUT_HELD_BYTES_PER_STEP = 5e3


def rollout_memory(n_steps: float, n_rollouts: int = 1) -> float:
    """An estimate of the bytes needed to build and hold ``n_rollouts`` rollouts of
    ``n_steps`` steps each (for :func:`casadi_manip._budget.check_memory`, before any is
    built); ``n_steps`` may be a float (``t_final / dt``), even ``inf``."""
    return float(n_steps) * (_ROLLOUT_BUILD_BYTES_PER_STEP + n_rollouts * _ROLLOUT_HELD_BYTES_PER_STEP)


def check_c_identifier(value, argument: str) -> str:
    """``value`` if it can name a C symbol (ASCII letters, digits and ``_``, not starting
    with a digit, not in :data:`C_RESERVED`, not one of the names CasADi's generated C
    defines for itself such as ``casadi_copy`` or ``casadi_f0``, not starting with ``__``
    or ``_`` and a capital letter), else ``ValueError`` naming ``argument``."""
    if not isinstance(value, str):
        raise ValueError(f"{argument} must be a str naming a C symbol, got {type(value).__name__} {value!r:.60}")
    if not _C_IDENTIFIER.fullmatch(value):
        why = "is empty" if not value else ("starts with a digit" if value[0].isdigit() else
                                            "holds characters other than ASCII letters, digits and _")
        raise ValueError(f"{argument} must be a C identifier (ASCII letters, digits and _, not starting with a "
                         f"digit); {value[:60]!r} {why}")
    if value in C_RESERVED:
        raise ValueError(f"{argument} {value!r} is a C keyword or a C standard-library name: the generated code "
                         "would clash with it; choose another name")
    if _CASADI_NAME.fullmatch(value):
        raise ValueError(f"{argument} {value!r} is a name CasADi's generated C defines for itself; choose another "
                         "name")
    if value.startswith("__") or (value[0] == "_" and value[1:2].isupper()):
        raise ValueError(f"{argument} {value!r} starts with a prefix C reserves (__, or _ and a capital); choose "
                         "another name")
    return value

#: Options of every CodeGenerator of the project: a header, plain doubles.
CODEGEN_OPTIONS = {"with_header": True, "casadi_real": "double", "casadi_int": "long long int"}


def lean(fn: ca.Function) -> ca.Function:
    """The same Function (name, inputs, outputs) with dense outputs and common
    subexpressions eliminated, ready for code generation.

    SX Functions are rebuilt from their expressions with ``cse``; others (MX, for
    example a ``mapaccum``) only get dense outputs.

    Parameters
    ----------
    fn : casadi.Function
        An SX or MX Function.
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

    ``name`` and every Function's name are checked as C identifiers
    (:func:`check_c_identifier`).  Both files are written in a private folder beside them
    and each replaces its old version in one rename, so neither is ever seen half
    written (the two renames are two steps: a process killed between them leaves a new
    ``.h`` beside an old ``.c``).

    Parameters
    ----------
    functions : iterable of casadi.Function
        The Functions, each a C function of its name.
    name : str
        The files' stem: ``name.c`` and ``name.h`` (a C identifier).
    directory : str or Path
        Where to write them (created if missing).
    notes : mapping of str to str, optional
        What an input or output holds, by its name (or ``"function.name"``), for the header.
    preamble : str
        A C comment put after the calling conventions in the header.
    avoid_stack : bool
        Every intermediate in ``w`` (see above); default False.
    """
    check_c_identifier(name, "name (the C file name)")
    functions = list(functions)
    for k, fn in enumerate(functions):
        if not isinstance(fn, ca.Function):
            raise ValueError(f"functions[{k}] must be a casadi Function, got {type(fn).__name__}")
        check_c_identifier(fn.name(), f"functions[{k}].name()")
    names = [fn.name() for fn in functions]
    if len(set(names)) != len(names):
        raise ValueError(f"Function names must be unique, got {names}")
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    cg = ca.CodeGenerator(f"{name}.c", {**CODEGEN_OPTIONS, "avoid_stack": bool(avoid_stack)})
    for fn in functions:
        cg.add(fn)
    interfaces = [FunctionInterface.of(f, notes) for f in functions]
    with temporary_folder(directory, name) as tmp:
        cg.generate(str(tmp) + "/")
        header = tmp / f"{name}.h"
        header.write_text(document_header(header.read_text(), interfaces, preamble))
        for suffix in (".h", ".c"):
            os.replace(tmp / f"{name}{suffix}", directory / f"{name}{suffix}")
    return directory / f"{name}.c", directory / f"{name}.h"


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
