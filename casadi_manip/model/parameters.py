"""Parameter files: reading a TOML table of ``name = value`` pairs, and the bound on a parameter's size
(the generic part of every robot's ``--params``)."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = ["MAX_PARAMETER", "MAX_TOML_BYTES", "parameter_table", "read_toml"]

#: Largest parameter file read [bytes]: a parameter file is a few lines.
MAX_TOML_BYTES = 1_000_000
#: Largest magnitude of a parameter (SI units).  The energies and the mass matrix multiply
#: up to four parameters (a mass, two lengths and ``g``), which stay below ``1e200``: a
#: state up to ``1e50`` then still gives finite results, and no robot is within tens of
#: orders of magnitude of it.  Beyond it the results overflow (:class:`NumericalError`).
MAX_PARAMETER = 1e50


def read_toml(path: str | Path) -> dict[str, Any]:
    """The table of a TOML file: a regular file below :data:`MAX_TOML_BYTES` (a leading
    byte-order mark is skipped), else ``ValueError`` naming the file and the problem."""
    if not isinstance(path, (str, os.PathLike)):
        raise ValueError(f"the parameter file must be a path, got {type(path).__name__} {path!r:.60}")
    path = Path(path)
    try:
        if not path.is_file():
            raise ValueError(f"cannot read parameter file {path}: not a regular file")
        if path.stat().st_size > MAX_TOML_BYTES:
            raise ValueError(f"parameter file {path} is larger than {MAX_TOML_BYTES} bytes")
        text = path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise ValueError(f"cannot read parameter file {path}: {exc.strerror}") from exc
    except UnicodeDecodeError:
        raise ValueError(f"parameter file {path} is not UTF-8 text") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"malformed TOML in {path}: {exc}") from exc
    except RecursionError:  # gh-12: arrays or tables nested thousands deep
        raise ValueError(f"malformed TOML in {path}: nested too deeply to read") from None


def parameter_table(data: dict[str, Any], path: str | Path) -> dict[str, Any]:
    """The ``name = value`` pairs of a parameter file read by :func:`read_toml`: its
    ``[parameters]`` table, or its top level when it has none.  ``ValueError`` naming
    ``path`` for a file with both (top-level keys beside the table would be ignored) or a
    ``parameters`` that is not a table; other tables beside ``[parameters]`` are ignored.
    The one reading of every robot's ``--params``.

    Parameters
    ----------
    data : dict
        The file's top-level table.
    path : str or Path
        The file, for the messages.
    """
    if "parameters" not in data:
        return data
    # Other tables (the base parameters beside an identified set, a tool's own data) are
    # not parameters and are left alone; a plain key beside [parameters] is ambiguous.
    extra = sorted(k for k, v in data.items() if k != "parameters" and not isinstance(v, dict))
    if extra:
        raise ValueError(
            f"{path}: give the parameters either at top level or in a [parameters] table, "
            f"not both (top-level keys {extra})"
        )
    if not isinstance(data["parameters"], dict):
        raise ValueError(f"{path}: [parameters] must be a table of name = value")
    return data["parameters"]
