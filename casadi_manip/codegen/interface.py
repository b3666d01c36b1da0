"""What a generated C function takes and returns: one description, two renderings.

:class:`FunctionInterface` reads a Function's inputs and outputs (``name_in()``,
``size_in()``, ...) and its work sizes (``sz_arg()``, ...).  The same object writes
the comment block above each function in the generated header
(:meth:`FunctionInterface.header_comment`) and the tables of the bundle's README
(:func:`signature_table`, :func:`work_table`), so the two cannot disagree.
"""

from __future__ import annotations

import dataclasses
import textwrap
from collections.abc import Iterable, Mapping

import casadi as ca

from .encode import check_c_comment

__all__ = ["FunctionInterface", "Port", "signature_table", "work_table"]

_WIDTH = 100  # of the header's comment lines


@dataclasses.dataclass(frozen=True)
class Port:
    """One input (``arg[index]``) or output (``res[index]``) of a generated function."""

    kind: str  # "arg" or "res"
    index: int
    name: str
    rows: int
    cols: int
    note: str = ""

    @property
    def shape(self) -> str:
        """``"rowsxcols"``, e.g. ``"4x1"``."""
        return f"{self.rows}x{self.cols}"

    @property
    def numel(self) -> int:
        return self.rows * self.cols


@dataclasses.dataclass(frozen=True)
class FunctionInterface:
    """Name, inputs, outputs and work sizes of one Function, in C's order."""

    name: str
    inputs: tuple[Port, ...]
    outputs: tuple[Port, ...]
    sz_arg: int
    sz_res: int
    sz_iw: int
    sz_w: int

    @classmethod
    def of(
        cls, fn: ca.Function, notes: Mapping[str, str] | None = None, work: Mapping[str, int] | None = None
    ) -> FunctionInterface:
        """The interface of ``fn``; ``notes`` maps an input or output name (or
        ``"function.name"``, which wins) to what it holds.  The work sizes are ``work``
        (``sz_arg``, ``sz_res``, ``sz_iw``, ``sz_w``: those of the generated C, see
        :func:`~casadi_manip.codegen.generate.header_work_sizes`), else ``fn``'s own."""
        notes = notes or {}

        def note(name: str) -> str:
            return notes.get(f"{fn.name()}.{name}", notes.get(name, ""))

        ins = tuple(
            Port("arg", i, fn.name_in(i), fn.size1_in(i), fn.size2_in(i), note(fn.name_in(i)))
            for i in range(fn.n_in())
        )
        outs = tuple(
            Port("res", i, fn.name_out(i), fn.size1_out(i), fn.size2_out(i), note(fn.name_out(i)))
            for i in range(fn.n_out())
        )
        sizes = (
            dict(work)
            if work is not None
            else {"sz_arg": fn.sz_arg(), "sz_res": fn.sz_res(), "sz_iw": fn.sz_iw(), "sz_w": fn.sz_w()}
        )
        return cls(fn.name(), ins, outs, *(int(sizes[k]) for k in ("sz_arg", "sz_res", "sz_iw", "sz_w")))

    @property
    def work_bytes(self) -> int:
        """Bytes of ``arg``, ``res``, ``iw`` and ``w`` on a 64-bit target (8-byte pointers,
        ``long long`` and ``double``): the memory one caller needs for a call."""
        return 8 * (self.sz_arg + self.sz_res + self.sz_iw + self.sz_w)

    @property
    def work(self) -> dict[str, int]:
        """``{"sz_arg": ..., "sz_res": ..., "sz_iw": ..., "sz_w": ...}``."""
        return {"sz_arg": self.sz_arg, "sz_res": self.sz_res, "sz_iw": self.sz_iw, "sz_w": self.sz_w}

    def signature(self) -> str:
        """``name(q[4], p[40]) -> (D[4x4])``: names and sizes in call order."""

        def fmt(p: Port) -> str:
            return f"{p.name}[{p.rows if p.cols == 1 else p.shape}]"

        return f"{self.name}({', '.join(map(fmt, self.inputs))}) -> ({', '.join(map(fmt, self.outputs))})"

    def header_comment(self, returns: str | None = None) -> str:
        """The C comment block that documents every input and output, one line each:
        ``arg[i] name rowsxcols what it holds``, then ``returns`` (what the function
        returns) if given.  Each note is checked to be safe in a C comment
        (:func:`~.encode.check_c_comment`: ``ValueError`` otherwise).

        Parameters
        ----------
        returns : str, optional
            A sentence on the return codes.
        """
        width = max(len(p.name) for p in (*self.inputs, *self.outputs))
        n_in, n_out = len(self.inputs), len(self.outputs)
        lines = [
            f"/* {self.name}: {n_in} input{'s' * (n_in != 1)}, {n_out} output{'s' * (n_out != 1)}.",
            (
                f" * int {self.name}(const casadi_real** arg, casadi_real** res, casadi_int* iw, "
                "casadi_real* w, int mem);"
            ),
        ]
        for p in (*self.inputs, *self.outputs):
            head = f" *   {p.kind}[{p.index}]  {p.name:<{width}}  {p.shape:>6}"
            if not p.note:
                lines.append(head)
                continue
            note = check_c_comment(p.note, f"the note of {self.name}'s {p.name}")
            wrapped = textwrap.wrap(note, _WIDTH - len(head) - 2) or [""]
            lines.append(f"{head}  {wrapped[0]}")
            lines += [f" *{' ' * (len(head) - 1)}  {w}" for w in wrapped[1:]]
        if returns:
            lines += [f" * {line}" for line in textwrap.wrap(check_c_comment(returns, "returns"), _WIDTH - 3)]
        lines.append(f" * Work arrays: the {self.name}_SZ_ARG, _SZ_RES, _SZ_IW and _SZ_W macros below. */")
        return "\n".join(lines)


def signature_table(interfaces: Iterable[FunctionInterface]) -> str:
    """A Markdown table: each function with its inputs and outputs in call order."""
    rows = ["| function | inputs (`arg[0]`, `arg[1]`, ...) | outputs (`res[0]`, ...) |", "|---|---|---|"]
    for f in interfaces:
        ins = ", ".join(f"`{p.name}` {p.shape}" for p in f.inputs)
        outs = ", ".join(f"`{p.name}` {p.shape}" for p in f.outputs)
        rows.append(f"| `{f.name}` | {ins} | {outs} |")
    return "\n".join(rows)


def work_table(interfaces: Iterable[FunctionInterface]) -> str:
    """A Markdown table of the work sizes, equal to the header's ``*_SZ_*`` macros, and the
    bytes of the four arrays (:attr:`FunctionInterface.work_bytes`).

    Parameters
    ----------
    interfaces : iterable of FunctionInterface
        The functions, in the order of the table.

    Returns
    -------
    str
        The table, one row per function.
    """
    rows = ["| function | sz_arg | sz_res | sz_iw | sz_w | bytes |", "|---|---|---|---|---|---|"]
    rows += [
        f"| `{f.name}` | {f.sz_arg} | {f.sz_res} | {f.sz_iw} | {f.sz_w} | {f.work_bytes} |"
        for f in interfaces
    ]
    return "\n".join(rows)
