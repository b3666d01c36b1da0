r"""Names as data: one encoder for each place a name from a user's file reaches.

A joint, a link or a robot is named in its URDF, and the name can hold anything: quotes,
backslashes, newlines, ``*/``, ``%n``, ``??=``, non-ASCII letters.  Every generated file
that shows a name passes it through one of these functions, chosen by where it lands:

* :func:`c_identifier` and :func:`unique_c_identifiers` -- a C identifier (macro names);
* :func:`c_string_literal` -- a C string literal, which is also how a name is written
  inside a C comment (it never holds ``*/``, ``/*``, a newline, a trigraph or a
  backslash at its end); :func:`c_string_value` reads one back;
* :func:`check_c_comment` -- the project's own prose in a comment, checked, not altered;
* :func:`markdown_text` -- text of the bundle's README (no markup, no HTML, no table
  break); :func:`markdown_value` reads it back;
* :func:`csv_row` -- a CSV line (RFC 4180 quoting, by the :mod:`csv` module);
* :func:`shell_word` -- one word of a shell command line;
* :func:`printable` -- a line of terminal output.

JSON is written by :func:`json.dumps`, TOML by ``tomli_w``; the Makefile and the
CMakeLists.txt hold no name (only the fixed C name of the bundle).

Examples
--------
>>> name = 'x"); fclose(fopen("PWNED", "w")); printf("'
>>> print(c_string_literal(name))
"x\"); fclose(fopen(\"PWNED\", \"w\")); printf(\""
>>> c_string_value(c_string_literal(name)) == name
True
>>> c_identifier(name)
'x_fclose_fopen_PWNED_w_printf_'
"""

from __future__ import annotations

import csv
import io
import re
import shlex
import unicodedata
from collections.abc import Iterable

__all__ = [
    "C_IDENTIFIER",
    "C_RESERVED",
    "c_identifier",
    "c_identifier_problem",
    "c_string_literal",
    "c_string_value",
    "check_c_comment",
    "csv_row",
    "markdown_text",
    "markdown_value",
    "printable",
    "shell_word",
    "unique_c_identifiers",
]

#: Names a generated C symbol must not take: the C keywords (C89 to C23) and the C
#: standard-library functions and macros that generated code or its callers are likely
#: to meet (memory, strings, I/O, process control, the math of ``math.h``), plus
#: ``main``.  Not every reserved name of the standard, but the ones a user would pick.
C_RESERVED = frozenset(
    {
        "auto",
        "break",
        "case",
        "char",
        "const",
        "continue",
        "default",
        "do",
        "double",
        "else",
        "enum",
        "extern",
        "float",
        "for",
        "goto",
        "if",
        "inline",
        "int",
        "long",
        "register",
        "restrict",
        "return",
        "short",
        "signed",
        "sizeof",
        "static",
        "struct",
        "switch",
        "typedef",
        "union",
        "unsigned",
        "void",
        "volatile",
        "while",
        "bool",
        "true",
        "false",
        "nullptr",
        "alignas",
        "alignof",
        "constexpr",
        "static_assert",
        "thread_local",
        "typeof",
        "typeof_unqual",
        "main",
        "malloc",
        "calloc",
        "realloc",
        "free",
        "aligned_alloc",
        "alloca",
        "memcpy",
        "memmove",
        "memset",
        "memcmp",
        "memchr",
        "strlen",
        "strcpy",
        "strncpy",
        "strcat",
        "strncat",
        "strcmp",
        "strncmp",
        "strchr",
        "strrchr",
        "strstr",
        "strdup",
        "printf",
        "fprintf",
        "sprintf",
        "snprintf",
        "vprintf",
        "puts",
        "putchar",
        "fputs",
        "fopen",
        "fclose",
        "fread",
        "fwrite",
        "fflush",
        "getchar",
        "scanf",
        "exit",
        "abort",
        "atexit",
        "quick_exit",
        "_Exit",
        "system",
        "getenv",
        "assert",
        "errno",
        "signal",
        "raise",
        "setjmp",
        "longjmp",
        "abs",
        "labs",
        "fabs",
        "sqrt",
        "cbrt",
        "exp",
        "exp2",
        "log",
        "log2",
        "log10",
        "pow",
        "sin",
        "cos",
        "tan",
        "asin",
        "acos",
        "atan",
        "atan2",
        "sinh",
        "cosh",
        "tanh",
        "floor",
        "ceil",
        "round",
        "trunc",
        "fmod",
        "fmin",
        "fmax",
        "hypot",
        "erf",
        "isnan",
        "isinf",
        "qsort",
        "bsearch",
        "rand",
        "srand",
        "time",
        "clock",
        "NULL",
        "EOF",
    }
)
#: An ASCII C identifier (whether or not it is reserved).
C_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
#: Names CasADi's generated C defines for itself: its numbered functions, sparsities and
#: constants (``casadi_f0``, ``casadi_s1``, ``casadi_c0``, ...), its types and the runtime
#: helpers a generated file commonly holds (not every one of them).
_CASADI_NAME = re.compile(
    r"casadi_(?:[a-z]\d+|real|int|copy|clear|fill|zeros|sq|sign|fmin|fmax|dot|"
    r"norm_1|norm_2|norm_inf|mtimes|trans|project|densify|axpy|scal|bilin|rank1|"
    r"clip_min|clip_max|vfmin|vfmax|iszero|printme|mmin|mmax|low|flip|sparsify)"
)
#: C99's minimum of significant initial characters of a macro name or internal identifier.
_C_SIGNIFICANT = 63


# ------------------------------------------------------------------ identifiers
def c_identifier_problem(value: str) -> str | None:
    """Why ``value`` cannot name a C symbol of generated code, or None if it can.

    Refused: anything but ASCII letters, digits and ``_``; a leading digit; the names of
    :data:`C_RESERVED`; the names CasADi's generated C defines for itself
    (``casadi_copy``, ``casadi_f0``, ...); and the prefixes C reserves (``__``, or ``_``
    and a capital letter).

    Examples
    --------
    >>> c_identifier_problem("elbow") is None
    True
    >>> c_identifier_problem("return")
    'is a C keyword or a C standard-library name: the generated code would clash with it'
    """
    if not C_IDENTIFIER.fullmatch(value):
        if not value:
            return "is empty"
        if value[0].isdigit():
            return "starts with a digit"
        return "holds characters other than ASCII letters, digits and _"
    if value in C_RESERVED:
        return "is a C keyword or a C standard-library name: the generated code would clash with it"
    if _CASADI_NAME.fullmatch(value):
        return "is a name CasADi's generated C defines for itself"
    if value.startswith("__") or (value[0] == "_" and value[1:2].isupper()):
        return "starts with a prefix C reserves (__, or _ and a capital)"
    return None


def _ascii_word(name: str) -> str:
    """``name`` with accents taken off (NFKD) and every run of other characters and of ``_``
    as one ``_``."""
    folded = "".join(c for c in unicodedata.normalize("NFKD", name) if not unicodedata.combining(c))
    return re.sub(r"[^A-Za-z0-9]+", "_", folded)


def c_identifier(name: str, prefix: str = "") -> str:
    """A C identifier for ``name``: ``prefix`` and ``name`` with accents taken off and
    every run of characters other than ASCII letters and digits (with any ``_`` in it)
    made one ``_``.

    The result passes :func:`c_identifier_problem` (``n`` is put before a leading digit
    or a reserved prefix, ``_`` after a keyword) and has at most 63 characters (C99's
    significant length).  Different names can give the same identifier: use
    :func:`unique_c_identifiers` for a set of names.

    Parameters
    ----------
    name : str
        Any text.
    prefix : str
        Put before it (itself a valid start of an identifier, e.g. ``"CASADI_MANIP_JOINT_"``).

    Examples
    --------
    >>> c_identifier("épaule 1"), c_identifier("int"), c_identifier("2nd"), c_identifier("☃")
    ('epaule_1', 'int_', 'n2nd', '_')
    >>> c_identifier("wrist-1", "CASADI_MANIP_JOINT_")
    'CASADI_MANIP_JOINT_wrist_1'
    """
    return _fix(_ascii_word(prefix + name))[:_C_SIGNIFICANT]


def _fix(word: str) -> str:
    if not word or word[0].isdigit() or word.startswith("__") or (word[0] == "_" and word[1:2].isupper()):
        word = "n" + word
    if c_identifier_problem(word) is not None:  # a keyword, a library or CasADi name
        word += "_"
    return word


def unique_c_identifiers(names: Iterable[str], prefix: str = "") -> list[str]:
    """:func:`c_identifier` of each name, made unique: a name whose identifier an earlier
    name already took (or another name gives) gets ``_2``, ``_3``, ... appended.

    Examples
    --------
    >>> unique_c_identifiers(["wrist 1", "wrist-1", "wrist_1_2", "int"])
    ['wrist_1', 'wrist_1_3', 'wrist_1_2', 'int_']
    """
    bases = [c_identifier(n, prefix) for n in names]
    reserved, used, out = set(bases), set(), []
    for base in bases:
        candidate, k = base, 1
        while candidate in used or (candidate != base and candidate in reserved):
            k += 1
            suffix = f"_{k}"
            candidate = _fix(base[: _C_SIGNIFICANT - len(suffix) - 1].rstrip("_") + suffix)
        used.add(candidate)
        out.append(candidate)
    return out


# --------------------------------------------------------------- C literals
_C_ESCAPES = {"\\": "\\\\", '"': '\\"', "\n": "\\n", "\t": "\\t", "\r": "\\r"}


def c_string_literal(text: str) -> str:
    r"""A C string literal (with its quotes) whose value is ``text`` in UTF-8.

    Backslash, double quote, newline, tab and carriage return are escaped as ``\\``,
    ``\"``, ``\n``, ``\t``, ``\r``; every other control character and every byte of a
    non-ASCII character as a three-digit octal escape (which ends after three digits,
    so a following digit cannot join it, as it would join a hex escape); a ``?`` after a
    ``?`` as ``\?`` (no trigraph such as ``??/`` can form); a ``/`` beside a ``*`` as
    ``\057`` (no ``*/`` or ``/*``).  The literal is plain ASCII, one line, and ends with
    its quote: it is a valid C string literal and also safe to write inside a C comment,
    which is how the header shows names.

    Parameters
    ----------
    text : str
        Any text (lone surrogates are encoded as they are, ``surrogatepass``).

    Examples
    --------
    >>> print(c_string_literal('a"b\\c'))
    "a\"b\\c"
    >>> print(c_string_literal("line\n??=x */"))
    "line\n?\?=x *\057"
    >>> print(c_string_literal("é1"))
    "\303\2511"
    """
    out = []
    for i, char in enumerate(text):
        if char in _C_ESCAPES:
            out.append(_C_ESCAPES[char])
        elif char == "?" and i > 0 and text[i - 1] == "?":
            out.append("\\?")
        elif char == "/" and "*" in text[max(i - 1, 0) : i] + text[i + 1 : i + 2]:
            out.append("\\057")
        elif " " <= char <= "~":
            out.append(char)
        else:
            out.extend(f"\\{b:03o}" for b in char.encode("utf-8", "surrogatepass"))
    return '"' + "".join(out) + '"'


_C_SIMPLE = {
    "\\": 0x5C,
    '"': 0x22,
    "'": 0x27,
    "?": 0x3F,
    "a": 7,
    "b": 8,
    "f": 12,
    "n": 10,
    "r": 13,
    "t": 9,
    "v": 11,
}


def c_string_value(literal: str) -> str:
    r"""The text a C string literal stands for (UTF-8 decoded): the inverse of
    :func:`c_string_literal`, for the escapes of C (simple, octal and hex).

    Examples
    --------
    >>> c_string_value('"a\\"b\\303\\251\\x41"')
    'a"béA'
    """
    if len(literal) < 2 or literal[0] != '"' or literal[-1] != '"':
        raise ValueError(f"not a C string literal: {literal[:60]!r}")
    body, out, i = literal[1:-1], bytearray(), 0
    while i < len(body):
        char = body[i]
        if char != "\\":
            out += char.encode("utf-8", "surrogatepass")
            i += 1
            continue
        nxt = body[i + 1 : i + 2]
        if nxt in _C_SIMPLE:
            out.append(_C_SIMPLE[nxt])
            i += 2
        elif nxt.isdigit() and nxt < "8":
            digits = re.match(r"[0-7]{1,3}", body[i + 1 :]).group()
            out.append(int(digits, 8) & 0xFF)
            i += 1 + len(digits)
        elif nxt == "x":
            digits = re.match(r"[0-9A-Fa-f]*", body[i + 2 :]).group()
            if not digits:
                raise ValueError(f"a \\x escape without digits in {literal[:60]!r}")
            out.append(int(digits, 16) & 0xFF)
            i += 2 + len(digits)
        else:
            raise ValueError(f"an unknown escape \\{nxt} in {literal[:60]!r}")
    return out.decode("utf-8", "surrogatepass")


def check_c_comment(text: str, what: str) -> str:
    r"""``text`` if it can be written inside a C comment as it is: no ``*/`` or ``/*``, no
    ``??`` (a trigraph), no control character (a newline), and no backslash at its end (a
    line continuation); else ``ValueError`` naming ``what``.  For the project's own
    prose; names go into comments as :func:`c_string_literal`.

    Examples
    --------
    >>> check_c_comment("joint positions [rad or m]", "note")
    'joint positions [rad or m]'
    """
    bad = next((s for s in ("*/", "/*", "??") if s in text), None)
    if bad is None and any(ord(c) < 32 or ord(c) == 127 for c in text):
        bad = "a control character"
    if bad is None and text.endswith("\\"):
        bad = "a backslash at its end"
    if bad is not None:
        raise ValueError(f"{what} cannot be written in a C comment: it holds {bad}: {text[:60]!r}")
    return text


# ------------------------------------------------------------------ Markdown
#: Punctuation that both CommonMark and Python-Markdown (with tables) take back from a backslash.
_MD_BACKSLASH = set("\\`*_{}[]()#+-.!|")
#: Characters shown as they are: letters, digits, space and inert punctuation.
_MD_PLAIN = set(",;%=?/:'")


def markdown_text(text: str) -> str:
    r"""``text`` as inline Markdown text that renders as itself: no emphasis, code, link,
    heading, list, table-cell break or HTML.

    Letters, digits, spaces, non-ASCII printable characters and ``,;%=?/:'`` stay; ``_``
    between two ASCII letters or digits stays (it cannot start emphasis there); the
    punctuation ``\`*_{}[]()#+-.!|`` gets a backslash; everything else (``<``, ``>``,
    ``&``, ``"``, ``~``, newlines and other control or invisible characters) becomes a
    numeric character reference such as ``&#60;``.

    Examples
    --------
    >>> print(markdown_text("shoulder_pan_joint"))
    shoulder_pan_joint
    >>> print(markdown_text("a|b `c` <script>\n*_x_*"))
    a\|b \`c\` &#60;script&#62;&#10;\*\_x\_\*
    >>> markdown_value(markdown_text("a|b `c` <script>\n")) == "a|b `c` <script>\n"
    True
    """
    out = []
    for i, char in enumerate(text):
        inert_underscore = (
            char == "_"
            and 0 < i < len(text) - 1
            and all(c.isascii() and c.isalnum() for c in (text[i - 1], text[i + 1]))
        )
        if (
            (char.isascii() and char.isalnum())
            or char == " "
            or char in _MD_PLAIN
            or inert_underscore
            or (not char.isascii() and char.isprintable())
        ):
            out.append(char)
        elif char in _MD_BACKSLASH:
            out.append("\\" + char)
        else:
            out.append(f"&#{ord(char)};")
    return "".join(out)


def markdown_value(text: str) -> str:
    r"""The text :func:`markdown_text` encoded (backslash escapes and numeric character
    references undone).

    Examples
    --------
    >>> markdown_value("a\\|b &#60;")
    'a|b <'
    """
    return re.sub(r"\\(.)|&#(\d+);", lambda m: m.group(1) or chr(int(m.group(2))), text)


# ------------------------------------------------------------ CSV, shell, terminal
def csv_row(fields: Iterable[str]) -> str:
    """One CSV line (no line end) of ``fields``: a field with a comma, a quote or a line
    break is quoted, its quotes doubled (RFC 4180, the :mod:`csv` module's writer).

    Examples
    --------
    >>> print(csv_row(["t", 'q_a,b', 'q_"c" d']))
    t,"q_a,b","q_""c"" d"
    >>> csv_row(["q_a\\nb"])
    '"q_a\\nb"'
    """
    buffer = io.StringIO()
    # The writer quotes a field holding a character of its line terminator: "\r\n", not "" (with
    # which a name holding a line break went unquoted and split the row).
    csv.writer(buffer, lineterminator="\r\n").writerow(list(fields))
    return buffer.getvalue().removesuffix("\r\n")


def shell_word(text: str) -> str:
    """``text`` as one word of a POSIX shell command line (:func:`shlex.quote`).

    Examples
    --------
    >>> print(shell_word("my bundle; rm -rf x"))
    'my bundle; rm -rf x'
    """
    return shlex.quote(str(text))


def printable(text: str) -> str:
    r"""``text`` for a line of terminal output: every character that is not printable
    (newline, escape sequences, invisible format characters) written as a Python escape.

    Examples
    --------
    >>> print(printable("ur5\n\x1b[31m"))
    ur5\n\x1b[31m
    """
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(text))
