"""A fast, memory-safe call path from Python into generated C.

For each Function a small CPython extension method is generated next to the CasADi
code, in one translation unit.  It converts each argument with numpy (lists, other
dtypes, non-contiguous arrays all work), checks its shape and finiteness, calls the
generated function on work arrays sized by its ``*_SZ_*`` macros (on the stack, but a work
vector of more than 64 kB, from the heap for the call), and returns
a new numpy array, or a tuple of them for a Function with several outputs (the
linearization's ``A`` and ``B``).  Bad input raises ``ValueError``; nothing is kept
between calls.

A masked array is refused (its mask would be ignored).  Every result is checked before it
is returned: an entry that is NaN or inf (finite inputs that overflowed) raises
:class:`~casadi_manip.NumericalError` naming the function and its arguments, as the
interpreted methods do.  A method may also carry a :class:`ConditionCheck`:
``forward_dynamics`` and ``linearization`` compute the reciprocal condition of the mass
matrix in the same call and refuse a singular or ill-conditioned one.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.machinery
import importlib.util
import sysconfig
from pathlib import Path

import casadi as ca
import numpy as np

from .compiler import STRICT_FLAGS, compiler_id, find_compiler, load_cached
from .generate import functions_key, generate_c, lean

__all__ = ["ConditionCheck", "Method", "build_fast_module"]

#: Part of every cache key: this module's source, which writes the wrapper C, so that a
#: change of the wrappers rebuilds the extensions.
_WRAPPER_KEY = hashlib.sha256(Path(__file__).read_bytes()).hexdigest()


@dataclasses.dataclass(frozen=True)
class ConditionCheck:
    """Refuse a call where the mass matrix it solves with is singular or ill-conditioned.

    The method's Function then has one more output, its last: the reciprocal condition
    number of the mass matrix at the same inputs (a model's ``check_functions``, whose
    common subexpressions with the result cost little).  The wrapper raises
    :class:`~casadi_manip.NumericalError` where it is below ``rcond_min`` (or NaN),
    showing every ``stride``-th entry of the input numbered ``shown`` (``q``; stride 2 shows
    the ``q`` of an interleaved state ``x``), and returns the other outputs only.
    """

    rcond_min: float
    shown: int = 0
    stride: int = 1

    def key(self) -> str:
        return f"{float(self.rcond_min).hex()}|{self.shown}|{self.stride}"


@dataclasses.dataclass(frozen=True)
class Method:
    """A Python-callable wrapper of one Function.

    It returns the Function's output as a numpy array (1-D for a column, else 2-D), or,
    for a Function with several outputs, a tuple of them in order (less the reciprocal
    condition of a :class:`ConditionCheck`).

    ``args`` are the Python argument names, one per Function input; the trailing
    ``n_optional`` of them may be omitted or ``None``.  ``defaults`` gives, for each
    optional argument in order, the vector an omitted one takes (baked into the C as
    a ``static const`` array; ``None``, or no entry, means zeros): for example the
    nominal inertial parameters.  ``condition``: an optional :class:`ConditionCheck`.
    """

    function: ca.Function
    args: tuple[str, ...]
    n_optional: int = 0
    defaults: tuple = ()
    condition: ConditionCheck | None = None

    def default_vectors(self) -> list[np.ndarray | None]:
        """One entry per input: its default vector, or ``None`` (zeros or required)."""
        n_in, name = self.function.n_in(), self.function.name()
        if not 0 <= self.n_optional <= n_in:
            raise ValueError(f"{name}: n_optional must be in [0, {n_in}], got {self.n_optional}")
        if len(self.defaults) > self.n_optional:
            raise ValueError(
                f"{name}: {len(self.defaults)} defaults for {self.n_optional} optional arguments"
            )
        out: list[np.ndarray | None] = [None] * n_in
        for k, value in enumerate(self.defaults):
            i = n_in - self.n_optional + k
            if value is None or self.function.numel_in(i) == 0:
                continue
            v = np.asarray(value, dtype=float).ravel(order="F")
            if v.size != self.function.numel_in(i) or not np.all(np.isfinite(v)):
                raise ValueError(
                    f"{name}: the default of {self.args[i]} must be {self.function.numel_in(i)} "
                    f"finite numbers, got {np.shape(value)}"
                )
            out[i] = v
        return out

    def key(self) -> str:
        """The argument names and defaults, exactly (part of the cache key)."""
        defaults = ";".join(
            "" if v is None else ",".join(float(x).hex() for x in v) for v in self.default_vectors()
        )
        condition = "" if self.condition is None else self.condition.key()
        return f"{','.join(self.args)}|{self.n_optional}|{defaults}|{condition}"


_HELPERS = r"""
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>
#include <math.h>
#include <string.h>

/* The most work entries a wrapper keeps on the stack (64 kB); a Function that needs more (the
   split build of a large robot) gets its work array from the heap for the call. */
#define CM_STACK_W 8192

/* casadi_manip.NumericalError and numpy.ma.MaskedArray, set when the module is imported. */
static PyObject* cm_NumericalError = NULL;
static PyObject* cm_MaskedArray = NULL;

/* Copy obj into dst[n] after checking it is a finite real array of n entries (not masked). */
static int cm_load(PyObject* obj, double* dst, npy_intp n, const char* fname, const char* name) {
  PyArrayObject* arr;
  npy_intp i;
  int nd, ok;
  npy_intp* d;
  const double* src;
  if (!PyArray_CheckExact(obj) && PyArray_Check(obj)) {
    int masked = PyObject_IsInstance(obj, cm_MaskedArray);
    if (masked < 0) return -1;
    if (masked) {
      PyErr_Format(PyExc_ValueError, "%s: %s must be a real numeric array of shape (%zd), got a masked array "
                   "(fill or drop the masked entries first)", fname, name, (Py_ssize_t)n);
      return -1;
    }
  }
  arr = (PyArrayObject*)PyArray_FROMANY(obj, NPY_DOUBLE, 0, 2, NPY_ARRAY_IN_ARRAY);
  if (arr == NULL) {
    PyErr_Clear();
    PyErr_Format(PyExc_ValueError, "%s: %s must be a real numeric array of shape (%zd)", fname, name,
                 (Py_ssize_t)n);
    return -1;
  }
  nd = PyArray_NDIM(arr);
  d = PyArray_DIMS(arr);
  ok = (nd == 0 && n == 1) || (nd == 1 && d[0] == n) ||
       (nd == 2 && ((d[0] == n && d[1] == 1) || (d[0] == 1 && d[1] == n)));
  if (!ok) {
    PyErr_Format(PyExc_ValueError, "%s: %s must have shape (%zd), got %d dimension(s) of size %zd", fname,
                 name, (Py_ssize_t)n, nd, (Py_ssize_t)(nd ? d[0] : 1));
    Py_DECREF(arr);
    return -1;
  }
  src = (const double*)PyArray_DATA(arr);
  for (i = 0; i < n; ++i) {
    if (!isfinite(src[i])) {
      PyErr_Format(PyExc_ValueError, "%s: %s must be finite (entry %zd is not)", fname, name, (Py_ssize_t)i);
      Py_DECREF(arr);
      return -1;
    }
    dst[i] = src[i];
  }
  Py_DECREF(arr);
  return 0;
}

/* Positional then keyword arguments into slots[nin]; slots of omitted optional ones stay NULL. */
static int cm_parse(PyObject* const* args, Py_ssize_t nargs, PyObject* kwnames, PyObject** slots, int nin,
                    int nreq, const char* const* names, const char* fname) {
  Py_ssize_t i, nkw = kwnames ? PyTuple_GET_SIZE(kwnames) : 0;
  int j;
  for (j = 0; j < nin; ++j) slots[j] = NULL;
  if (nargs > nin) {
    PyErr_Format(PyExc_ValueError, "%s takes at most %d arguments, got %zd", fname, nin, nargs);
    return -1;
  }
  for (i = 0; i < nargs; ++i) slots[i] = args[i];
  for (i = 0; i < nkw; ++i) {
    const char* key = PyUnicode_AsUTF8(PyTuple_GET_ITEM(kwnames, i));
    int found = 0;
    if (key == NULL) return -1;
    for (j = 0; j < nin; ++j) {
      if (strcmp(key, names[j]) == 0) {
        if (slots[j] != NULL) {
          PyErr_Format(PyExc_ValueError, "%s got %s twice", fname, key);
          return -1;
        }
        slots[j] = args[nargs + i];
        found = 1;
      }
    }
    if (!found) {
      PyErr_Format(PyExc_ValueError, "%s got an unexpected argument %s", fname, key);
      return -1;
    }
  }
  for (j = 0; j < nin; ++j) {
    if (slots[j] == Py_None) slots[j] = NULL;
    if (slots[j] == NULL && j < nreq) {
      PyErr_Format(PyExc_ValueError, "%s: missing argument %s", fname, names[j]);
      return -1;
    }
  }
  return 0;
}

/* Raise NumericalError(message, fname, names[0:nin]). */
static void cm_raise_numerical(const char* message, const char* fname, const char* const* names, int nin) {
  PyObject* inputs = PyTuple_New(nin);
  PyObject* exc;
  int j;
  if (inputs == NULL) return;
  for (j = 0; j < nin; ++j) {
    PyObject* s = PyUnicode_FromString(names[j]);
    if (s == NULL) {
      Py_DECREF(inputs);
      return;
    }
    PyTuple_SET_ITEM(inputs, j, s);
  }
  exc = PyObject_CallFunction(cm_NumericalError, "ssO", message, fname, inputs);
  Py_DECREF(inputs);
  if (exc != NULL) {
    PyErr_SetObject(cm_NumericalError, exc);
    Py_DECREF(exc);
  }
}

/* NumericalError unless every entry of out[n] is finite; which names the output ("" or " (output k)"),
   args the arguments. */
static int cm_check_finite(const double* out, npy_intp n, const char* fname, const char* which,
                           const char* args, const char* const* names, int nin) {
  npy_intp i;
  char message[512];
  for (i = 0; i < n; ++i) {
    if (!isfinite(out[i])) {
      snprintf(message, sizeof(message), "%s returned a non-finite result%s at the given %s: the inputs are "
               "finite, so the computation overflowed or met a singular matrix (entry %ld is %g)", fname,
               which, args, (long)i, out[i]);
      cm_raise_numerical(message, fname, names, nin);
      return -1;
    }
  }
  return 0;
}

"""

#: C of the :class:`ConditionCheck` blocks, in a module only when a method has one.
_CONDITION_HELPERS = r"""
/* NumericalError: the mass matrix is singular or ill-conditioned at q = (q[0], q[stride], ...)
   (nq entries). */
static void cm_raise_ill_conditioned(const char* fname, const double* q, int nq, int stride, double rcond,
                                     double rcond_min, const char* const* names, int nin) {
  char message[2048];
  size_t at;
  int i;
  at = (size_t)snprintf(message, sizeof(message), "%s: the mass matrix is singular or ill-conditioned at q=[", fname);
  for (i = 0; i < nq && at < sizeof(message); ++i)
    at += (size_t)snprintf(message + at, sizeof(message) - at, i ? ", %.6g" : "%.6g", q[i * stride]);
  if (at < sizeof(message))
    snprintf(message + at, sizeof(message) - at, "] (reciprocal condition %.3g < %g), so the accelerations are "
             "not defined there: a joint moves (almost) no inertia in this configuration; give the bodies it "
             "moves inertia about its axis", rcond, rcond_min);
  cm_raise_numerical(message, fname, names, nin);
}
"""


#: Before the model code of an MX Function (the split build of a large robot): CasADi's C of an
#: MX graph hands a called Function the address of a local scalar for a result through the
#: caller's ``res`` array, used during the call only; gcc 12's ``-Wdangling-pointer`` (in
#: ``-Wall``) takes it for a pointer that outlives the call.
_DANGLING = (
    "#if defined(__GNUC__) && !defined(__clang__) && __GNUC__ >= 12",
    '#pragma GCC diagnostic ignored "-Wdangling-pointer"',
    "#endif",
)


def _returned(m: Method) -> int:
    """How many outputs the wrapper of ``m`` returns: all but a :class:`ConditionCheck`'s."""
    return m.function.n_out() - (m.condition is not None)


def _method_c(m: Method) -> str:
    f = m.function
    name, n_in = f.name(), f.n_in()
    if len(m.args) != n_in:
        raise ValueError(f"{name}: {len(m.args)} argument names for {n_in} inputs")
    sizes = [f.numel_in(i) for i in range(n_in)]
    n_ret = _returned(m)
    quoted = ", ".join(f'"{a}"' for a in m.args)
    lines = [
        (
            f"static PyObject* py_{name}(PyObject* self, PyObject* const* args, Py_ssize_t nargs, "
            "PyObject* kwnames) {"
        ),
        f"  static const char* const names[{n_in}] = {{{quoted}}};",
        f"  PyObject* slots[{n_in}];",
    ]
    defaults = m.default_vectors()
    lines += [
        f"  static const double def{i}[{s}] = {{{', '.join(repr(float(x)) for x in d)}}};"
        for i, (s, d) in enumerate(zip(sizes, defaults, strict=False))
        if d is not None
    ]
    lines += [f"  double in{i}[{max(s, 1)}];" for i, s in enumerate(sizes)]
    lines += [
        f"  const casadi_real* arg[{name}_SZ_ARG + 1];",
        f"  casadi_real* res[{name}_SZ_RES + 1];",
        f"  casadi_int iw[{name}_SZ_IW + 1];",
        f"#if {name}_SZ_W > CM_STACK_W",
        "  casadi_real* w;",
        "#else",
        f"  casadi_real w[{name}_SZ_W + 1];",
        "#endif",
        f"  PyObject* out[{n_ret}] = {{{', '.join(['NULL'] * n_ret)}}};",
        "  int k;",
        *(["  PyObject* tuple;"] if n_ret > 1 else []),
        *(["  double rc = 0.0;"] if m.condition is not None else []),
        "  (void)self;",
        (
            f'  if (cm_parse(args, nargs, kwnames, slots, {n_in}, {n_in - m.n_optional}, names, "{name}") < 0) '
            "return NULL;"
        ),
    ]
    for i, s in enumerate(sizes):
        lines.append(f"  arg[{i}] = in{i};")
        if defaults[i] is not None:
            lines.append(f"  if (slots[{i}] == NULL) arg[{i}] = def{i};")
        elif i >= n_in - m.n_optional:
            lines.append(f"  if (slots[{i}] == NULL) memset(in{i}, 0, sizeof(in{i}));")
        lines.append(
            f'  if (slots[{i}] != NULL && cm_load(slots[{i}], in{i}, {s}, "{name}", names[{i}]) < 0) '
            "return NULL;"
        )
    for k in range(n_ret):
        rows, cols = f.size1_out(k), f.size2_out(k)
        if cols == 1:
            new = f"{{ npy_intp dims[1] = {{{rows}}}; out[{k}] = PyArray_SimpleNew(1, dims, NPY_DOUBLE); }}"
        else:
            new = (
                f"{{ npy_intp dims[2] = {{{rows}, {cols}}}; out[{k}] = PyArray_New(&PyArray_Type, 2, dims, "
                "NPY_DOUBLE, NULL, NULL, 0, NPY_ARRAY_FARRAY, NULL); }"
            )
        lines += [
            f"  {new}",
            f"  if (out[{k}] == NULL) goto fail;",
            f"  res[{k}] = (casadi_real*)PyArray_DATA((PyArrayObject*)out[{k}]);",
        ]
    if m.condition is not None:
        lines.append(f"  res[{n_ret}] = &rc;")
    lines += [
        f"#if {name}_SZ_W > CM_STACK_W",
        f"  w = (casadi_real*)PyMem_Malloc(sizeof(casadi_real) * ({name}_SZ_W + 1));",
        "  if (w == NULL) {",
        "    PyErr_NoMemory(); goto fail;",
        "  }",
        f"  k = {name}(arg, res, iw, w, 0);",
        "  PyMem_Free(w);",
        "#else",
        f"  k = {name}(arg, res, iw, w, 0);",
        "#endif",
        "  if (k) {",
        f'    PyErr_SetString(PyExc_RuntimeError, "{name} failed"); goto fail;',
        "  }",
    ]
    if m.condition is not None:
        lines += _condition_c(m.condition, m.function)
    for k in range(n_ret):
        which = f" (output {k})" if n_ret > 1 else ""
        lines.append(
            f'  if (cm_check_finite(res[{k}], {f.numel_out(k)}, "{name}", "{which}", "{", ".join(m.args)}", '
            f"names, {n_in}) < 0) goto fail;"
        )
    if n_ret == 1:
        lines.append("  return out[0];")
    else:
        lines += [
            f"  tuple = PyTuple_New({n_ret});",
            "  if (tuple == NULL) goto fail;",
            f"  for (k = 0; k < {n_ret}; ++k) PyTuple_SET_ITEM(tuple, k, out[k]); /* steals out[k] */",
            "  return tuple;",
        ]
    lines += [
        "fail:",
        f"  for (k = 0; k < {n_ret}; ++k) Py_XDECREF(out[k]);",
        "  return NULL;",
        "}",
    ]
    return "\n".join(lines)


def _condition_c(c: ConditionCheck, f: ca.Function) -> list[str]:
    """The lines of the wrapper of ``f`` that check ``c`` (on the last output, ``rc``)."""
    name, n_in, last = f.name(), f.n_in(), f.n_out() - 1
    shown = f.numel_in(c.shown) if 0 <= c.shown < n_in else 0
    if f.numel_out(last) != 1 or not shown or not 0 < c.rcond_min < 1 or not 1 <= c.stride <= shown:
        raise ValueError(
            f"{name}: a ConditionCheck needs a scalar last output, an input to show, rcond_min in (0, 1) "
            f"and a stride in [1, its size], got {f.numel_out(last)} entries, input {c.shown}, "
            f"{c.rcond_min}, {c.stride}"
        )
    return [
        f"  if (!(rc >= {float(c.rcond_min)!r})) {{",
        (
            f'    cm_raise_ill_conditioned("{name}", arg[{c.shown}], {-(-shown // c.stride)}, {c.stride}, '
            f"rc, {float(c.rcond_min)!r}, names, {n_in});"
        ),
        "    goto fail;",
        "  }",
    ]


def _module_c(module: str, c_name: str, methods: list[Method]) -> str:
    table = ",\n".join(
        f'  {{"{m.function.name()}", (PyCFunction)(void(*)(void))py_{m.function.name()}, '
        f'METH_FASTCALL | METH_KEYWORDS, "{m.function.name()}({", ".join(m.args)}) in compiled C"}}'
        for m in methods
    )
    return "\n".join(
        [
            _HELPERS,
            *([_CONDITION_HELPERS] if any(m.condition is not None for m in methods) else []),
            f'#include "{c_name}.h"',
            *(_DANGLING if any(not m.function.is_a("SXFunction") for m in methods) else []),
            f'#include "{c_name}.c"',
            "",
            *(_method_c(m) for m in methods),
            "",
            f"static PyMethodDef methods[] = {{\n{table},\n  {{NULL, NULL, 0, NULL}}\n}};",
            (
                "static struct PyModuleDef moddef = "
                f'{{PyModuleDef_HEAD_INIT, "{module}", NULL, -1, methods, NULL, NULL, '
                "NULL, NULL};"
            ),
            f"PyMODINIT_FUNC PyInit_{module}(void) {{",
            "  PyObject* from;",
            "  import_array();",
            '  from = PyImport_ImportModule("casadi_manip._checks");',
            "  if (from == NULL) return NULL;",
            '  cm_NumericalError = PyObject_GetAttrString(from, "NumericalError");',
            "  Py_DECREF(from);",
            "  if (cm_NumericalError == NULL) return NULL;",
            '  from = PyImport_ImportModule("numpy.ma");',
            "  if (from == NULL) return NULL;",
            '  cm_MaskedArray = PyObject_GetAttrString(from, "MaskedArray");',
            "  Py_DECREF(from);",
            "  if (cm_MaskedArray == NULL) return NULL;",
            "  return PyModule_Create(&moddef);",
            "}",
            "",
        ]
    )


def build_fast_module(methods: list[Method], stem: str = "fast", flags: tuple[str, ...] = STRICT_FLAGS):
    """Generate, compile (cached on disk) and import the extension for ``methods``.

    Parameters
    ----------
    methods : list of Method
        One method of the module each, named after its Function; each Function needs an
        output to return (besides the reciprocal condition of a :class:`ConditionCheck`).
    stem : str
        Part of the module's name (a C identifier).
    flags : tuple of str
        The compiler flags (default :data:`~casadi_manip.codegen.compiler.STRICT_FLAGS`; the
        include folders of Python and numpy are added).

    Returns
    -------
    module
        The extension module: ``module.<Function name>(...)`` returns an array, or a tuple of
        arrays for several outputs.
    """
    lean_methods = [dataclasses.replace(m, function=lean(m.function)) for m in methods]
    for m in lean_methods:
        if _returned(m) < 1:
            raise ValueError(
                f"{m.function.name()}: the fast path needs an output to return (besides the reciprocal "
                "condition number of a ConditionCheck)"
            )
    functions = [m.function for m in lean_methods]
    cc = find_compiler()
    includes = (f"-I{sysconfig.get_paths()['include']}", f"-I{np.get_include()}")
    flags = (*flags, *includes)
    key = functions_key(
        functions,
        *(m.key() for m in lean_methods),
        _WRAPPER_KEY,
        compiler_id(cc),
        " ".join(flags),
        np.__version__,
        sysconfig.get_config_var("SOABI") or "",
    )
    module = f"cm_{stem}_{key[:16]}"

    def write_sources(folder):
        # The wrapper includes the model code: one translation unit, so the compiler
        # can inline the generated functions into the wrappers.
        generate_c(functions, f"{module}_model", folder)
        wrapper = folder / f"{module}.c"
        wrapper.write_text(_module_c(module, f"{module}_model", lean_methods))
        return [wrapper]

    def load(path):
        loader = importlib.machinery.ExtensionFileLoader(module, str(path))
        spec = importlib.util.spec_from_file_location(module, str(path), loader=loader)
        mod = importlib.util.module_from_spec(spec)
        loader.exec_module(mod)
        return mod

    return load_cached(module, key, write_sources, load, flags, ("-lm",))
