"""Denavit-Hartenberg tables as kinematic trees, with a fixed base or the paper's rail.

Standard DH (``convention="standard"``): ``A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``;
the joint turns ``theta_i`` (revolute) or slides ``d_i`` (prismatic) about or along the
z axis of frame ``i-1``, and DH frame ``i`` sits at the far end of link ``i``.
Modified DH (Craig, ``convention="modified"``): ``A_i = Rx(alpha_{i-1}) Tx(a_{i-1})
Rz(theta_i) Tz(d_i)``; each row gives ``(a_{i-1}, alpha_{i-1}, d_i, theta_i)`` and DH
frame ``i`` is the joint frame itself.  In both, a row's ``theta`` (revolute) or ``d``
(prismatic) is the offset added to the joint coordinate.

Inertial data are given in DH frame ``i`` and carried into the joint frame.  A
:class:`Rail` base prepends the paper's rail: a prismatic joint along world X driven
through a wheel of radius ``r`` (``x = r q0``), with the wheels' rotor inertia as its
armature, carrying the chassis.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence

import numpy as np

from .._checks import as_array, as_float
from .tree import Body, Joint, Tool, as_items, body_from_parameters, cos_sin, transform, transform_parameters

__all__ = ["CONVENTIONS", "DHRow", "Rail", "dh_tree"]

CONVENTIONS = ("standard", "modified")


def rot_x(angle: float) -> np.ndarray:
    c, s = cos_sin(angle)
    return transform(np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]))


def rot_z(angle: float) -> np.ndarray:
    c, s = cos_sin(angle)
    return transform(np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]))


def trans(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> np.ndarray:
    return transform(p=[x, y, z])


@dataclasses.dataclass(frozen=True)
class DHRow:
    """One row of a DH table: lengths [m], angles [rad], the joint kind and its limits.

    ``theta`` (revolute) or ``d`` (prismatic) is the constant offset added to ``q``.
    """

    a: float
    alpha: float
    d: float
    theta: float = 0.0
    kind: str = "revolute"
    lower: float = -math.inf
    upper: float = math.inf
    velocity: float = math.inf
    effort: float = math.inf
    name: str | None = None

    def __post_init__(self) -> None:
        for field in ("a", "alpha", "d", "theta"):
            object.__setattr__(self, field, as_float(getattr(self, field), f"DHRow.{field}"))
        if not isinstance(self.kind, str) or self.kind not in ("revolute", "prismatic"):
            raise ValueError(f"DHRow.kind must be 'revolute' or 'prismatic', got {self.kind!r}")


@dataclasses.dataclass(frozen=True)
class Rail:
    """The paper's base: a chassis on a rail along world ``axis``, moved by wheels.

    The coordinate is the wheel angle; the chassis moves ``x = wheel_radius * q0``.
    ``mass`` is everything that translates with the chassis (wheels included), with its
    centre of mass at ``com_height``; ``armature`` the wheels' spin inertia on ``q0``
    [kg m^2]; the arm's base sits ``height`` above the rail.
    """

    wheel_radius: float
    mass: float
    armature: float = 0.0
    height: float = 0.0
    com_height: float = 0.0
    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    name: str = "rail"

    def __post_init__(self) -> None:
        try:
            as_float(self.wheel_radius, "Rail.wheel_radius", low=0.0, low_open=True)
        except ValueError:
            raise ValueError(
                f"Rail.wheel_radius must be positive and finite, got {self.wheel_radius!r}"
            ) from None
        for field in ("mass", "armature", "height", "com_height"):
            object.__setattr__(
                self,
                field,
                as_float(
                    getattr(self, field), f"Rail.{field}", low=0.0 if field in ("mass", "armature") else None
                ),
            )
        object.__setattr__(self, "axis", tuple(as_array(self.axis, (3,), "Rail.axis")))

    def joint(self) -> Joint:
        return Joint(
            self.name,
            "prismatic",
            -1,
            np.eye(4),
            np.asarray(self.axis, dtype=float),
            scale=self.wheel_radius,
            armature=self.armature,
        )

    def body(self) -> Body:
        return Body("chassis", self.mass, np.array([0.0, 0.0, self.com_height]), np.zeros((3, 3)))


def _row(row, i: int) -> DHRow:
    if isinstance(row, DHRow):
        return row
    if isinstance(row, Mapping):
        try:
            return DHRow(**row)
        except TypeError as exc:
            raise ValueError(f"DH row {i}: {exc}") from None
    raise ValueError(f"DH row {i} must be a DHRow or a mapping of its fields, got {type(row).__name__}")


def _split(row: DHRow, convention: str) -> tuple[np.ndarray, np.ndarray]:
    """``(pre, post)`` with ``A = pre M(q) post``: the fixed parts before and after the motion."""
    if convention == "standard":
        if row.kind == "revolute":
            return rot_z(row.theta), trans(z=row.d) @ trans(x=row.a) @ rot_x(row.alpha)
        return rot_z(row.theta) @ trans(z=row.d), trans(x=row.a) @ rot_x(row.alpha)
    pre = rot_x(row.alpha) @ trans(x=row.a)
    if row.kind == "revolute":
        return pre @ rot_z(row.theta) @ trans(z=row.d), np.eye(4)
    return pre @ rot_z(row.theta) @ trans(z=row.d), np.eye(4)


def dh_tree(
    rows: Sequence,
    convention: str = "standard",
    *,
    name: str = "dh_robot",
    masses=None,
    bodies=None,
    base: Rail | np.ndarray | None = None,
    tool: str = "tool",
) -> dict:
    """The joints, bodies and tool of a serial DH chain (the arguments of ``Robot``).

    Parameters
    ----------
    rows : sequence of DHRow or mappings
    convention : {"standard", "modified"}
    masses : sequence of float, optional
        A point mass at the origin of each DH frame ``i``.
    bodies : sequence of Body, optional
        Full inertial data per link, in DH frame ``i`` (instead of ``masses``).
    base : Rail or (4, 4) array, optional
        The paper's rail, or a fixed placement of the base (default identity).
    tool : str
        Name of the tool frame, at the last DH frame.
    """
    if not isinstance(convention, str) or convention not in CONVENTIONS:
        raise ValueError(f"unknown DH convention {convention!r}; expected one of {list(CONVENTIONS)}")
    if isinstance(rows, (str, bytes)) or not isinstance(rows, Sequence) or not rows:
        raise ValueError(f"rows must be a non-empty sequence of DH rows, got {type(rows).__name__}")
    rows = [_row(r, i) for i, r in enumerate(rows)]
    n = len(rows)
    if masses is not None and bodies is not None:
        raise ValueError("give masses or bodies, not both")
    if not isinstance(tool, str) or not tool:
        raise ValueError(f"tool must be the non-empty name of the tool frame, got {tool!r}")
    if bodies is None:
        masses = [0.0] * n if masses is None else as_items(masses, "masses")
        if len(masses) != n:
            raise ValueError(f"masses must have {n} entries, one per DH row, got {len(masses)}")
        bodies = [Body(f"link{i + 1}", m) for i, m in enumerate(masses)]
    bodies = as_items(bodies, "bodies")
    if len(bodies) != n or not all(isinstance(b, Body) for b in bodies):
        raise ValueError(f"bodies must be {n} casadi_manip Body objects, one per DH row")
    joints: list[Joint] = []
    tree_bodies: list[Body] = []
    before = np.eye(4)  # the fixed part between the previous joint frame and the next joint
    offset = 0
    placement = np.eye(4)
    if isinstance(base, Rail):
        joints.append(base.joint())
        tree_bodies.append(base.body())
        before = trans(z=base.height)
        offset = 1
    elif base is not None:
        placement = as_array(base, (4, 4), "base (a Rail or a 4x4 transform)")
    for i, row in enumerate(rows):
        pre, post = _split(row, convention)
        parent = offset + i - 1
        joints.append(
            Joint(
                row.name or f"joint{i + 1}",
                row.kind,
                parent,
                before @ pre,
                np.array([0.0, 0.0, 1.0]),
                lower=row.lower,
                upper=row.upper,
                velocity=row.velocity,
                effort=row.effort,
            )
        )
        b = bodies[i]
        tree_bodies.append(body_from_parameters(b.name, transform_parameters(b.parameters(), post)))
        before = post
    tool_frame = Tool(tool, len(joints) - 1, before)
    return {
        "name": name,
        "joints": tuple(joints),
        "bodies": tuple(tree_bodies),
        "tool": tool_frame,
        "base": placement,
    }
