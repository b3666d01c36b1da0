"""Generated robot descriptions for the URDF and dynamics tests.

:func:`tree_urdf` writes a 12-joint kinematic tree that exercises what real URDFs of
industrial arms rarely do all at once: prismatic and continuous joints, a branch,
fixed joints (a mount on the root link, a flange in the middle of the main chain and a
tool at the end of each chain), joint axes along and off the coordinate axes, random
joint origins, full inertia tensors with a rotated inertial frame, a link without
``<inertial>`` and elements in shuffled file order (mimic joints, which are not
independent coordinates, are in ``tests/model/test_urdf_mimic.py``).

The tree (movable joints in Pinocchio's order, which visits the children of a link in
the order of their joints' names, so ``b01`` before ``m04``)::

    base -mount(fixed)- mount -m01- -m02- -m03- +-b01- -b02- -b03- -b04- -b05- -b_tool(fixed)
                                                +-m04- -m04_flange(fixed)- -m05- -m06- -m07- -m_tool(fixed)
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["TREE_JOINTS", "tree_urdf"]

#: The tree's movable joints: name -> (kind, parent link).  The child link of joint ``x`` is ``x_link``.
_MOVABLE = {
    "m01": ("revolute", "mount"),
    "m02": ("prismatic", "m01_link"),
    "m03": ("revolute", "m02_link"),
    "m04": ("revolute", "m03_link"),
    "m05": ("continuous", "m04_flange_link"),
    "m06": ("prismatic", "m05_link"),
    "m07": ("revolute", "m06_link"),
    "b01": ("revolute", "m03_link"),
    "b02": ("prismatic", "b01_link"),
    "b03": ("continuous", "b02_link"),
    "b04": ("prismatic", "b03_link"),
    "b05": ("revolute", "b04_link"),
}
#: The fixed joints: name -> (parent link, child link).
_FIXED = {
    "mount": ("base", "mount"),
    "m04_flange": ("m04_link", "m04_flange_link"),
    "m_tool": ("m07_link", "m_tool_link"),
    "b_tool": ("b05_link", "b_tool_link"),
}
#: Names of the movable joints in Pinocchio's order (depth first, siblings by joint name).
TREE_JOINTS = ("m01", "m02", "m03", "b01", "b02", "b03", "b04", "b05", "m04", "m05", "m06", "m07")
_MASSLESS = ("b02_link",)  # a link without <inertial>: its joint moves only its descendants
_AXES = {"m01": (0.0, 0.0, 1.0), "m03": (0.0, -1.0, 0.0), "b04": (1.0, 0.0, 0.0)}  # the others are random


def _num(value: float) -> str:
    return repr(float(value))


def _vec(values) -> str:
    return " ".join(_num(v) for v in values)


def _rotation(rpy) -> np.ndarray:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    Ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    Rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    return Rz @ Ry @ Rx


def _origin(rng: np.random.Generator) -> str:
    xyz = rng.uniform(-0.3, 0.3, 3)
    rpy = rng.uniform(-math.pi, math.pi, 3)
    return f'<origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/>'


def _inertial(rng: np.random.Generator) -> str:
    """A box of random size and density: principal moments that a rigid body can have,
    turned by a random rotation and written in a rotated inertial frame."""
    mass = rng.uniform(0.2, 3.0)
    a, b, c = rng.uniform(0.02, 0.4, 3)
    moments = mass / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    R = _rotation(rng.uniform(-math.pi, math.pi, 3))
    inertia = R @ np.diag(moments) @ R.T
    names = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    values = (inertia[0, 0], inertia[0, 1], inertia[0, 2], inertia[1, 1], inertia[1, 2], inertia[2, 2])
    attrs = " ".join(f'{n}="{_num(v)}"' for n, v in zip(names, values, strict=False))
    return f'<inertial>{_origin(rng)}<mass value="{_num(mass)}"/><inertia {attrs}/></inertial>'


def _limit(rng: np.random.Generator, kind: str) -> str:
    effort, velocity = rng.uniform(5.0, 100.0), rng.uniform(0.5, 5.0)
    if kind == "continuous":
        return f'<limit effort="{_num(effort)}" velocity="{_num(velocity)}"/>'
    span = (0.1, 0.6) if kind == "prismatic" else (0.5, 3.0)
    lower, upper = -rng.uniform(*span), rng.uniform(*span)
    return f'<limit lower="{_num(lower)}" upper="{_num(upper)}" effort="{_num(effort)}" velocity="{_num(velocity)}"/>'


def tree_urdf(seed: int = 0) -> str:
    """URDF text of the 12-joint test tree (module docstring), deterministic for a seed.

    Parameters
    ----------
    seed : int
        Seed of ``numpy.random.default_rng`` for the origins, axes, limits, inertias
        and the order of the elements in the file.

    Returns
    -------
    str
        A URDF document with 12 movable joints (:data:`TREE_JOINTS`), 4 fixed ones
        and 17 links, no geometry.
    """
    rng = np.random.default_rng(seed)
    elements = []
    links = ["base"] + [child for _, child in _FIXED.values()] + [f"{name}_link" for name in _MOVABLE]
    for link in links:
        body = "" if link in _MASSLESS or link == "base" else _inertial(rng)
        elements.append(f'<link name="{link}">{body}</link>')
    elements[0] = '<link name="base"><visual><geometry><box size="0.1 0.1 0.1"/></geometry></visual></link>'
    for name, (kind, parent) in _MOVABLE.items():
        axis = np.array(_AXES.get(name) or rng.normal(size=3))
        axis /= np.linalg.norm(axis)
        elements.append(
            f'<joint name="{name}" type="{kind}"><parent link="{parent}"/>'
            f'<child link="{name}_link"/>{_origin(rng)}<axis xyz="{_vec(axis)}"/>'
            f'{_limit(rng, kind)}<dynamics damping="0.1"/></joint>'
        )
    for name, (parent, child) in _FIXED.items():
        elements.append(
            f'<joint name="{name}" type="fixed"><parent link="{parent}"/><child link="{child}"/>'
            f"{_origin(rng)}</joint>"
        )
    order = rng.permutation(len(elements))
    body = "\n  ".join(elements[i] for i in order)
    return f'<?xml version="1.0"?>\n<robot name="tree{seed}">\n  {body}\n</robot>\n'
