"""Physical parameters of the paper's robot (Table 2), validated, with TOML in and out."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import tomli_w

from .._checks import as_float
from ..model.parameters import MAX_PARAMETER, parameter_table, read_toml

__all__ = ["Parameters"]


# Fields that must be strictly positive (masses, lengths the geometry divides by or
# builds on, gravity).  Inertias may be zero (a point mass) but not negative.
_POSITIVE = ("g", "m_w", "m_b", "m1", "m2", "m3", "r", "a2", "a3")
_NONNEGATIVE = ("I_wy", "I_1z", "I_2y", "I_2z", "I_3y", "I_3z", "d1", "d6", "l")


@dataclasses.dataclass(frozen=True)
class Parameters:
    """Table 2 of the paper, SI units, with the paper's symbols as field names.

    Parameters
    ----------
    g : float
        Gravitational acceleration [m/s^2].
    m_w, m_b, m1, m2, m3 : float
        Mass of each wheel, of the chassis and of links 1-3 [kg].
    I_wy, I_1z, I_2y, I_2z, I_3y, I_3z : float
        Moments of inertia [kg m^2] about the axes named by the subscript.
    r : float
        Wheel radius [m]; the chassis runs at ``x = r * theta0``.
    d1, a2, a3, d6 : float
        DH lengths of link 1, 2, 3 and of the wrist [m] (Table 1).
    l : float
        Height of the arm base above the rail [m].

    Raises
    ------
    ValueError
        If a field is not a finite real number, if a mass, ``g``, ``r``, ``a2`` or
        ``a3`` is not positive, if an inertia or another length is negative, or if a
        field is larger than :data:`MAX_PARAMETER`.

    Examples
    --------
    >>> import casadi_manip as cm
    >>> p = cm.Parameters(m3=0.6)
    >>> p.m3, p.m2
    (0.6, 0.5)
    >>> cm.Parameters(m1=-1.0)
    Traceback (most recent call last):
    ...
    ValueError: Parameters.m1 must be positive, got -1.0
    """

    g: float = 9.81
    m_w: float = 0.25
    m_b: float = 1.5
    m1: float = 0.3
    m2: float = 0.5
    m3: float = 0.5
    I_wy: float = 0.005
    I_1z: float = 0.005
    I_2y: float = 0.005
    I_2z: float = 0.005
    I_3y: float = 0.005
    I_3z: float = 0.005
    r: float = 0.15
    d1: float = 0.1
    a2: float = 0.2
    a3: float = 0.2
    d6: float = 0.06
    l: float = 0.23

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = as_float(getattr(self, f.name), f"Parameters.{f.name}")
            if f.name in _POSITIVE and value <= 0.0:
                raise ValueError(f"Parameters.{f.name} must be positive, got {value}")
            if f.name in _NONNEGATIVE and value < 0.0:
                raise ValueError(f"Parameters.{f.name} must be non-negative, got {value}")
            if value > MAX_PARAMETER:
                raise ValueError(
                    f"Parameters.{f.name} must be at most {MAX_PARAMETER:g} (the energies would "
                    f"overflow), got {value}"
                )
            object.__setattr__(self, f.name, value)

    # ------------------------------------------------------------------ helpers
    @classmethod
    def names(cls) -> tuple[str, ...]:
        """Field names in Table 2 order."""
        return tuple(f.name for f in dataclasses.fields(cls))

    def as_dict(self) -> dict[str, float]:
        """The parameters as a plain ``{name: value}`` dictionary."""
        return dataclasses.asdict(self)

    def replace(self, **changes: float) -> Parameters:
        """A copy with some fields changed (validated again).

        Parameters
        ----------
        **changes : float
            New values of fields, by name.
        """
        return dataclasses.replace(self, **changes)

    # --------------------------------------------------------------------- TOML
    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Parameters:
        """Build from a mapping; unknown keys raise ``ValueError`` naming them.

        Parameters
        ----------
        data : dict
            Field names and values.
        """
        if not isinstance(data, dict):
            raise ValueError(f"parameters must be a table of name = value, got {type(data).__name__}")
        unknown = sorted(set(data) - set(cls.names()))
        if unknown:
            raise ValueError(f"unknown parameter(s) {unknown}; expected a subset of {list(cls.names())}")
        return cls(**data)

    @classmethod
    def from_toml(cls, path: str | Path) -> Parameters:
        """Read parameters from a TOML file.

        The file holds ``name = value`` pairs at top level or in a ``[parameters]``
        table; missing names keep their Table 2 defaults.

        Parameters
        ----------
        path : str or Path
            The TOML file.
        """
        return cls.from_dict(parameter_table(read_toml(path), path))

    def to_toml(self, path: str | Path | None = None) -> str:
        """Write the parameters as TOML (to ``path`` if given); return the text.

        Parameters
        ----------
        path : str or Path, optional
            The file to write; default none (the text only).
        """
        text = "# casadi-manip parameters (Table 2 symbols, SI units)\n" + tomli_w.dumps(
            {"parameters": {k: float(v) for k, v in self.as_dict().items()}}
        )
        if path is not None:
            Path(path).write_text(text, encoding="utf-8")
        return text
