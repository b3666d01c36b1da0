"""Generate C from named casadi Functions: lean (CSE, dense outputs), documented, deterministic.

Every name that becomes a C symbol or file (a Function's name, the ``name`` of
:func:`generate_c`, the ``stem`` of :func:`~casadi_manip.codegen.compile_functions`) is
checked first by :func:`check_c_identifier`, so that a bad one gives a ``ValueError``
naming the argument instead of a CasADi or compiler message; names from users' files
reach the C only through :mod:`~casadi_manip.codegen.encode`.

With ``return_codes`` (the deployment bundle) every generated function also reports in its
return code what CasADi's code does not: an output with NaN or inf, and a mass matrix
whose reciprocal condition is below the model's ``RCOND_MIN`` (:func:`add_return_codes`,
:data:`RETURN_CODES`).  A file that cannot be written (a full disk, where CasADi stops
short without an error) raises ``OSError`` naming it.
"""

from __future__ import annotations

import errno
import hashlib
import os
import re
import textwrap
from collections.abc import Iterable, Mapping
from pathlib import Path

import casadi as ca

from .._output import temporary_folder
from ..model.dynamics import RCOND_MIN
from .encode import C_IDENTIFIER, C_RESERVED, c_identifier_problem
from .interface import FunctionInterface

__all__ = [
    "C_RESERVED",
    "RETURN_CODES",
    "add_return_codes",
    "check_c_identifier",
    "document_header",
    "functions_key",
    "generate_c",
    "header_work_sizes",
    "lean",
    "rollout_memory",
    "write_file",
]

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
    or ``_`` and a capital letter: :func:`~.encode.c_identifier_problem`), else
    ``ValueError`` naming ``argument``."""
    if not isinstance(value, str):
        raise ValueError(
            f"{argument} must be a str naming a C symbol, got {type(value).__name__} {value!r:.60}"
        )
    problem = c_identifier_problem(value)
    if problem is None:
        return value
    if not C_IDENTIFIER.fullmatch(value):
        raise ValueError(
            f"{argument} must be a C identifier (ASCII letters, digits and _, not starting with a "
            f"digit); {value[:60]!r} {problem}"
        )
    raise ValueError(f"{argument} {value!r} {problem}; choose another name")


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


def generate_c(
    functions: Iterable[ca.Function],
    name: str,
    directory: str | Path,
    *,
    notes: Mapping[str, str] | None = None,
    preamble: str = "",
    avoid_stack: bool = False,
    return_codes: bool = False,
    rcond: Mapping[str, str] | None = None,
) -> tuple[Path, Path]:
    """Write ``name.c`` and ``name.h`` with every Function into ``directory``.

    The C is CasADi's, compiled as emitted (it needs ``-Wno-unused-parameter``:
    every function takes ``iw``, ``w`` and ``mem`` whether or not it uses them).  The
    header gets a comment block above each function naming its inputs and outputs,
    their shapes and order (:class:`~casadi_manip.codegen.interface.FunctionInterface`),
    with ``notes`` (input or output name -> what it holds) where given, and
    ``preamble`` (C: comments, macros) after the calling conventions.

    ``avoid_stack=True`` puts every intermediate in the caller's work array ``w``
    (``*_SZ_W == f.sz_w()``), for a deployment that must own all its memory; the
    default keeps them in local variables (``*_SZ_W`` often 0), which is faster.
    The output depends only on the arguments, so two calls give byte-identical files.

    ``return_codes=True`` makes every function report what CasADi's code does not
    (:func:`add_return_codes`, :data:`RETURN_CODES`, documented in the header): an
    output with NaN or inf, and for the Functions of ``rcond`` (Function name -> the name
    of its output holding a reciprocal condition) a condition below
    :data:`~casadi_manip.model.dynamics.RCOND_MIN`.

    ``name``, every Function's name and every input and output name are checked as C
    identifiers (:func:`check_c_identifier`; the port names may be reserved words).
    Both files are written in a private folder beside them and each replaces its old
    version in one rename, so neither is ever seen half written (the two renames are
    two steps: a process killed between them leaves a new ``.h`` beside an old ``.c``).
    A file that cannot be written completely (a full disk: CasADi itself stops short
    without an error) raises ``OSError`` naming it.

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
        C (comments, macros) put after the calling conventions in the header.
    avoid_stack : bool
        Every intermediate in ``w`` (see above); default False.
    return_codes : bool
        Check the outputs and report in the return code (see above); default False (the
        C is CasADi's, unchanged).
    rcond : mapping of str to str, optional
        With ``return_codes``: Function name -> its output holding the reciprocal
        condition to check.
    """
    check_c_identifier(name, "name (the C file name)")
    functions = list(functions)
    for k, fn in enumerate(functions):
        if not isinstance(fn, ca.Function):
            raise ValueError(f"functions[{k}] must be a casadi Function, got {type(fn).__name__}")
        check_c_identifier(fn.name(), f"functions[{k}].name()")
        for port in (*fn.name_in(), *fn.name_out()):
            if not C_IDENTIFIER.fullmatch(port):
                raise ValueError(
                    f"functions[{k}] ({fn.name()}): the input or output name {port[:60]!r} must be a "
                    "C identifier (ASCII letters, digits and _, not starting with a digit)"
                )
    names = [fn.name() for fn in functions]
    if len(set(names)) != len(names):
        raise ValueError(f"Function names must be unique, got {names}")
    rcond = dict(rcond or {})
    if rcond and not return_codes:
        raise ValueError("rcond needs return_codes=True")
    for fname, out in rcond.items():
        fn = next((f for f in functions if f.name() == fname), None)
        if fn is None or out not in fn.name_out() or fn.numel_out(fn.name_out().index(out)) != 1:
            raise ValueError(
                f"rcond: {fname!r} must be one of the Functions and {out!r} one of its outputs with one entry"
            )
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    cg = ca.CodeGenerator(f"{name}.c", {**CODEGEN_OPTIONS, "avoid_stack": bool(avoid_stack)})
    for fn in functions:
        cg.add(fn)
    interfaces = [FunctionInterface.of(f, notes) for f in functions]
    source, header = directory / f"{name}.c", directory / f"{name}.h"
    with temporary_folder(directory, name) as tmp:
        try:
            cg.generate(str(tmp) + "/")
        except RuntimeError as exc:  # CasADi could not open a file
            raise OSError(errno.EIO, f"CasADi could not write it: {exc}", str(source)) from None
        c_text, h_text = (
            _read_generated(tmp / f"{name}{suffix}", shown)
            for suffix, shown in ((".c", source), (".h", header))
        )
        h_text = document_header(h_text, interfaces, preamble, rcond if return_codes else None)
        if return_codes:
            c_text = add_return_codes(c_text, interfaces, name, rcond)
        for suffix, text, shown in ((".h", h_text, header), (".c", c_text, source)):
            write_file(tmp / f"{name}{suffix}", text, shown)
        for suffix in (".h", ".c"):
            os.replace(tmp / f"{name}{suffix}", directory / f"{name}{suffix}")
    return source, header


#: How CasADi ends every file it writes: a file that does not end so was cut short.
_CASADI_END = '#ifdef __cplusplus\n} /* extern "C" */\n#endif\n'


def _read_generated(path: Path, shown: Path) -> str:
    """The text CasADi wrote at ``path``; ``OSError`` naming ``shown`` if it is missing or
    cut short (CasADi writes on a full disk without reporting it)."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror or str(exc), str(shown)) from None
    if not text.endswith(_CASADI_END):
        raise OSError(
            errno.EIO, "could not be written completely (CasADi stopped short: is the disk full?)", str(shown)
        )
    return text


def write_file(path: str | Path, text: str, shown: str | Path | None = None) -> Path:
    """Write ``text`` (UTF-8) to ``path``; an ``OSError`` (a full disk) names ``shown``
    (default ``path``), the file the user will look for.

    Parameters
    ----------
    path : str or Path
        The file to write.
    text : str
        Its content.
    shown : str or Path, optional
        The name an error gives (the final place of a file written in a temporary folder).
    """
    try:
        Path(path).write_text(text, encoding="utf-8")
    except OSError as exc:
        raise OSError(
            exc.errno, exc.strerror or str(exc), str(shown if shown is not None else path)
        ) from None
    return Path(path)


#: The return codes of generated functions with ``return_codes``: name -> (value, meaning).
RETURN_CODES = {
    "CASADI_MANIP_OK": (0, "success: every output whose res[i] is not null holds its result"),
    "CASADI_MANIP_NONFINITE": (
        2,
        (
            "an entry of an output is NaN or inf: an input was NaN or inf, or so large "
            "that the result overflowed"
        ),
    ),
    "CASADI_MANIP_ILL_CONDITIONED": (
        3,
        (
            "the mass matrix D(q) is singular or ill-conditioned: its reciprocal "
            "condition, the output rcond, is below CASADI_MANIP_RCOND_MIN (rcond is 0 "
            "where D is not positive definite and where q or p is not finite), so the "
            "result is not defined"
        ),
    ),
}

_CONVENTIONS = """/* Calling convention of every function below (CasADi's): arg[i] points to input i and res[i]
 * to output i, each a dense array, matrices in column-major order; a null res[i] skips that
 * output.  iw and w are work arrays of at least f_SZ_IW and f_SZ_W entries (arg and res of
 * f_SZ_ARG and f_SZ_RES); give each caller its own and a call allocates nothing and is
 * reentrant.  @returns@ */
"""


def _return_code_block(rcond: Mapping[str, str]) -> list[str]:
    """The header's macros and comment on the return codes."""
    width = max(map(len, RETURN_CODES)) + 5
    lines = ["/* Return codes: every function below returns one of"]
    for macro, (value, meaning) in RETURN_CODES.items():
        if macro == "CASADI_MANIP_ILL_CONDITIONED":
            if not rcond:
                continue
            meaning = f"({', '.join(sorted(rcond))} only) {meaning}"
        head = f"{macro} ({value})"
        for k, text in enumerate(textwrap.wrap(meaning, 96 - width)):
            lines.append(f" *   {head if k == 0 else '':<{width}}{text}")
    lines.append(f" *   {'any other value':<{width}}CasADi's code itself failed.")
    text = (
        "On any nonzero code every entry of every output whose res[i] is not null is NaN"
        + (", except rcond, which holds the reciprocal condition found" if rcond else "")
        + "; an output whose res[i] is null is never written."
        + (
            f" {', '.join(sorted(rcond))} computes rcond and checks it even when its res[i] is null (it points "
            "res[i] at a local variable during the call and restores it)."
            if rcond
            else ""
        )
        + " The checks read every entry of the outputs after CasADi's code: do not compile with -ffast-math "
        "(-ffinite-math-only), which removes them."
    )
    lines += [f" * {line}" for line in textwrap.wrap(text, 96)]
    lines[-1] += " */"
    lines += [f"#define {macro} {value}" for macro, (value, _) in RETURN_CODES.items()]
    lines.append(f"#define CASADI_MANIP_RCOND_MIN {RCOND_MIN!r}")
    return lines


def document_header(
    header: str,
    interfaces: Iterable[FunctionInterface],
    preamble: str = "",
    rcond: Mapping[str, str] | None = None,
) -> str:
    """CasADi's header with the conventions (and ``preamble``) after its own preamble and
    each function's comment block above its declarations (unchanged otherwise).  With
    ``rcond`` (a mapping, possibly empty: the functions have return codes, see
    :func:`add_return_codes`) the header also defines and explains the return codes."""
    lines = header.splitlines()
    first = next((i for i, line in enumerate(lines) if line.startswith("#ifdef __cplusplus")), 0)
    returns = (
        "Each function returns 0 on success."
        if rcond is None
        else "Each function returns CASADI_MANIP_OK (0) on success, another code below otherwise."
    )
    block = _CONVENTIONS.replace("@returns@", returns).splitlines()
    if rcond is not None:
        block += _return_code_block(rcond)
    lines[first:first] = [*block, *preamble.splitlines()]
    for f in interfaces:
        decl = f"int {f.name}(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem);"
        if decl not in lines:
            raise RuntimeError(f"the generated header does not declare {f.name} as expected: {decl}")
        at = lines.index(decl)
        lines[at:at] = f.header_comment(None if rcond is None else _returns(f.name, rcond)).splitlines()
    return "\n".join(lines) + "\n"


def _returns(function: str, rcond: Mapping[str, str]) -> str:
    codes = ["CASADI_MANIP_OK", "CASADI_MANIP_NONFINITE"]
    if function in rcond:
        codes.insert(1, "CASADI_MANIP_ILL_CONDITIONED (checked first)")
    return f"Returns {', '.join(codes[:-1])} or {codes[-1]} (the return codes above)."


#: The C helper that gives a checked function its return code (one copy per ``.c``).
_RETURN_CODE_C = """
/* casadi-manip: the return code of a function (see the header): CasADi's own if it is not 0;
 * else CASADI_MANIP_ILL_CONDITIONED if res[rcond][0] (rcond >= 0) is below CASADI_MANIP_RCOND_MIN
 * (or NaN); else CASADI_MANIP_NONFINITE if an entry of an output (res[i] not null) is NaN or inf.
 * On a nonzero code every entry of those outputs but res[rcond] is set to NaN. */
static int casadi_manip_return_code(int flag, casadi_real** res, casadi_int n_out, const casadi_int* numel,
                                    casadi_int rcond) {
  casadi_int i, k;
  if (!flag && rcond >= 0 && !(res[rcond][0] >= CASADI_MANIP_RCOND_MIN)) flag = CASADI_MANIP_ILL_CONDITIONED;
  for (i = 0; i < n_out && !flag; ++i) {
    for (k = 0; res[i] && k < numel[i] && !flag; ++k) {
      if (!isfinite(res[i][k])) flag = CASADI_MANIP_NONFINITE;
    }
  }
  for (i = 0; i < n_out && flag; ++i) {
    for (k = 0; res[i] && i != rcond && k < numel[i]; ++k) res[i][k] = NAN;
  }
  return flag;
}
"""
_WRAPPER = re.compile(
    r"^CASADI_SYMBOL_EXPORT int (\w+)\(const casadi_real\*\* arg, casadi_real\*\* res, "
    r"casadi_int\* iw, casadi_real\* w, int mem\)\{\n  return (casadi_f\d+)\(arg, res, iw, w, "
    r"mem\);\n\}\n",
    re.MULTILINE,
)


def add_return_codes(
    source: str, interfaces: Iterable[FunctionInterface], name: str, rcond: Mapping[str, str] | None = None
) -> str:
    """CasADi's C with each public function's body replaced by one that reports what
    CasADi's code does not, in its return code (:data:`RETURN_CODES`).

    After CasADi's code, the function returns ``CASADI_MANIP_ILL_CONDITIONED`` if it is
    one of ``rcond`` and its reciprocal-condition output is below ``RCOND_MIN`` (computed
    even when the caller's ``res[i]`` is null), else ``CASADI_MANIP_NONFINITE`` if an entry
    of an output the caller asked for is NaN or inf; on such a code the outputs are set to
    NaN (but the reciprocal condition).  The ``.c`` includes its header ``name.h``, which
    defines the codes.

    Parameters
    ----------
    source : str
        The ``.c`` CasADi generated.
    interfaces : iterable of FunctionInterface
        Its public functions.
    name : str
        The stem of the files (the header is ``name.h``).
    rcond : mapping of str to str, optional
        Function name -> the name of its output holding the reciprocal condition.

    Raises
    ------
    RuntimeError
        If CasADi's C does not have the expected shape (a CasADi version that generates
        it otherwise).
    """
    rcond = dict(rcond or {})
    by_name = {f.name: f for f in interfaces}
    found: set[str] = set()

    def wrap(match: re.Match) -> str:
        f = by_name.get(match.group(1))
        if f is None:
            return match.group(0)
        found.add(f.name)
        call, n_out = f"{match.group(2)}(arg, res, iw, w, mem)", len(f.outputs)
        table = f"casadi_manip_numel_{f.name}" if n_out else "0"
        out = [
            f"static const casadi_int {table}[{n_out}] = {{{', '.join(str(p.numel) for p in f.outputs)}}};\n"
            if n_out
            else "",
            match.group(0).split("\n")[0] + "\n",
        ]
        if f.name in rcond:
            r = [p.name for p in f.outputs].index(rcond[f.name])
            out += [
                f"  casadi_real rcond, *given = res[{r}];\n",
                "  int flag;\n",
                f"  if (!given) res[{r}] = &rcond;\n",
                f"  flag = casadi_manip_return_code({call}, res, {n_out}, {table}, {r});\n",
                f"  res[{r}] = given;\n",
                "  return flag;\n",
            ]
        else:
            out.append(f"  return casadi_manip_return_code({call}, res, {n_out}, {table}, -1);\n")
        return "".join(out) + "}\n"

    text = _WRAPPER.sub(wrap, source)
    missing = sorted(set(by_name) - found)
    if missing or "#include <math.h>\n" not in text:
        raise RuntimeError(
            f"the generated C does not define {missing or 'math.h'} as expected: the return codes "
            "cannot be added"
        )
    text = text.replace("#include <math.h>\n", f'#include <math.h>\n#include "{name}.h"\n', 1)
    at = re.search(
        r"^static const casadi_int casadi_manip_numel_|^CASADI_SYMBOL_EXPORT int \w+\(const casadi_real",
        text,
        re.MULTILINE,
    ).start()
    return text[:at] + _RETURN_CODE_C.lstrip("\n") + "\n" + text[at:]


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
