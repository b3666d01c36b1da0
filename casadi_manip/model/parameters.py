"""Parameter files: reading a TOML table of ``name = value`` pairs, and the bound on a parameter's size
(the generic part of every robot's ``--params``); the ``[joints.<name>]`` tables of a robot's
joint model (:func:`read_joint_tables`, :func:`write_joint_tables`)."""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import tomli_w

from .._checks import as_float

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = [
    "JOINT_FIELDS",
    "MAX_PARAMETER",
    "MAX_TOML_BYTES",
    "parameter_table",
    "read_joint_tables",
    "read_toml",
    "write_joint_tables",
]

#: Largest parameter file read [bytes]: a parameter file is a few lines.
MAX_TOML_BYTES = 1_000_000
#: Largest magnitude of a parameter (SI units).  The energies and the mass matrix multiply
#: up to four parameters (a mass, two lengths and ``g``), which stay below ``1e200``: a
#: state up to ``1e50`` then still gives finite results, and no robot is within tens of
#: orders of magnitude of it.  Beyond it the results overflow (:class:`NumericalError`).
MAX_PARAMETER = 1e50
#: The keys of a ``[joints.<name>]`` table and the joint-model parameters they set
#: (``fv_<name>``, ... of ``robot.parameter_names``): viscous friction [N m s/rad or N s/m],
#: Coulomb friction [N m or N], torque offset [N m or N] and armature [kg m^2 or kg].
JOINT_FIELDS = {"viscous": "fv", "coulomb": "fc", "offset": "f0", "armature": "Ia"}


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


def read_joint_tables(data: dict[str, Any], path: str | Path) -> dict[str, dict[str, float]]:
    """The ``[joints.<name>]`` tables of a parameter file read by :func:`read_toml`:
    ``{joint name: {key: value}}`` with the keys of :data:`JOINT_FIELDS` (``viscous``,
    ``coulomb``, ``offset``, ``armature``), each a finite number; empty when the file has
    no ``joints`` table.  ``ValueError`` naming ``path`` and the table for anything else
    (a ``joints`` that is not a table of tables, an unknown key, a value that is not a
    finite number).  Whether the joints and their parameters exist is the robot's to say
    (:meth:`~casadi_manip.model.robot.Robot.parameters_from_toml`).

    Parameters
    ----------
    data : dict
        The file's top-level table.
    path : str or Path
        The file, for the messages.
    """
    joints = data.get("joints", {})
    if not isinstance(joints, dict):
        raise ValueError(f"{path}: joints must be tables [joints.<name>] of {', '.join(JOINT_FIELDS)}")
    out: dict[str, dict[str, float]] = {}
    for name, table in joints.items():
        what = f"{path}: joint table [joints.<name>] of {name!r}"
        if not isinstance(table, dict):
            raise ValueError(f"{what} must be a table of {', '.join(JOINT_FIELDS)}, got {table!r:.60}")
        unknown = sorted(set(table) - set(JOINT_FIELDS))
        if unknown:
            raise ValueError(f"{what}: unknown key(s) {unknown}; expected {list(JOINT_FIELDS)}")
        values = {}
        for key, value in table.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"{what}: {key} must be a finite number, got {value!r:.60}")
            values[key] = float(value)
        out[name] = values
    return out


def write_joint_tables(tables: Mapping[str, Mapping[str, float]]) -> str:
    """TOML text of ``[joints.<name>]`` tables, ``{joint name: {key: value}}`` with the keys
    of :data:`JOINT_FIELDS`, written by ``tomli_w`` (the names, any unicode, quoted and
    escaped as TOML keys); :func:`read_joint_tables` reads it back exactly.

    Parameters
    ----------
    tables : mapping of str to mapping of str to float
        The values of each joint.

    Examples
    --------
    >>> print(write_joint_tables({"shoulder": {"viscous": 0.5, "coulomb": 1.25}}).strip())
    [joints.shoulder]
    viscous = 0.5
    coulomb = 1.25
    """
    out: dict[str, dict[str, float]] = {}
    for name, table in tables.items():
        if not isinstance(name, str) or not name:
            raise ValueError(f"a joint name must be a non-empty string, got {name!r:.60}")
        unknown = sorted(set(table) - set(JOINT_FIELDS))
        if unknown:
            raise ValueError(f"joint {name!r}: unknown key(s) {unknown}; expected {list(JOINT_FIELDS)}")
        out[name] = {key: as_float(value, f"joint {name!r}: {key}") for key, value in table.items()}
    return tomli_w.dumps({"joints": out})
