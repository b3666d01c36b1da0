"""The tables the commands print: fixed-width columns, each as wide as its widest cell."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

__all__ = ["format_table"]


def format_table(
    header: Sequence[str], rows: Iterable[Sequence[str]], align: str | None = None, indent: str = ""
) -> str:
    """A plain-text table: a header line, a rule, and one line per row.

    Parameters
    ----------
    header : sequence of str
        The column titles.
    rows : iterable of sequences of str
        The cells, already formatted (``f"{x:.4g}"``), one sequence per row, as many
        cells as ``header``.
    align : str, optional
        One character per column: ``"<"`` left, ``">"`` right.  Default: the first column
        left, the others right (a name, then numbers).
    indent : str
        Put in front of every line.

    Returns
    -------
    str
        The lines joined by newlines (no trailing newline); each column is as wide as its
        widest cell or title, columns are two spaces apart, and no line has trailing blanks.
    """
    header = [str(h) for h in header]
    rows = [[str(c) for c in row] for row in rows]
    n = len(header)
    if any(len(row) != n for row in rows):
        raise ValueError(
            f"every row must have {n} cells (the header's), got {sorted({len(r) for r in rows})}"
        )
    align = align or "<" + ">" * (n - 1)
    if len(align) != n or set(align) - {"<", ">"}:
        raise ValueError(f"align must be {n} characters '<' or '>', got {align!r}")
    widths = [max(len(cell) for cell in column) for column in zip(header, *rows, strict=False)]

    def line(cells: Sequence[str]) -> str:
        return (
            indent + "  ".join(f"{c:{a}{w}}" for c, a, w in zip(cells, align, widths, strict=False))
        ).rstrip()

    return "\n".join([line(header), indent + "  ".join("-" * w for w in widths), *map(line, rows)])
