"""URDF import and export of a robot tree (:mod:`casadi_manip.model.tree`).

:func:`parse_urdf` reads a URDF into the plain data of a
:class:`~casadi_manip.model.robot.Robot` (``Robot.from_urdf`` calls it) and
:func:`to_urdf` writes any robot back.  Both keep only what the dynamics need:
joints, inertial data, the joints' ``<dynamics>`` damping and friction, the tool frames;
geometry (visual, collision, meshes), transmissions, safety controllers and simulator
extensions are ignored.  URDF is plain XML, so the parser is the
standard library's :mod:`xml.etree.ElementTree`: the URDF packages on PyPI are
either unmaintained (``urdfpy``) or pull in mesh libraries (``yourdfpy``: trimesh,
lxml) for the very parts ignored here.

Reading follows Pinocchio's ``buildModel`` (checked against
``pinocchio.buildModelFromXML`` in ``tests/model/test_urdf_import.py``):

* **Joint order.**  Depth first from the root link; the child joints of a link are
  visited in the order of their *names* (urdfdom, the C++ parser under Pinocchio
  and ROS, keeps joints in a ``std::map``), not in file order.
* **Joint kinds.**  ``revolute`` and ``prismatic`` joints are read as such,
  ``continuous`` as ``revolute`` without position limits.  ``axis`` defaults to
  ``(1, 0, 0)`` and is normalized; ``origin`` is ``xyz`` then fixed-axis roll-pitch-yaw,
  ``R = Rz(yaw) Ry(pitch) Rx(roll)``.
* **Planar and floating joints** become the chain of 1-DoF joints of their chart
  (:func:`~casadi_manip.model.tree.chart_joints`): ``<name>_x, <name>_y, <name>_yaw``
  (``q = (x, y, yaw)``) and ``<name>_x, _y, _z, _yaw, _pitch, _roll`` (``q`` the position
  and the Z-Y-X angles, singular at ``pitch = +-pi/2``), where Pinocchio has one joint of
  configuration ``(x, y, cos, sin)`` or ``(position, quaternion)``.  A planar joint's
  ``axis`` is the plane's normal, ``(0, 0, 1)`` when missing (Pinocchio reads every planar
  joint so and ignores the axis; this parser honours one given).  Their ``<limit>``,
  ``<dynamics>`` and ``<mimic>`` are ignored, as the URDF specification has them for a
  floating joint, and they cannot be locked or followed by a mimic joint.
* **Root joint.**  ``parse_urdf(..., root_joint="planar")`` (or ``"floating"``) puts such a
  joint, named ``root`` (joints ``root_x``, ...), between the base frame and the root
  link, as Pinocchio's ``buildModelFromUrdf(path, pinocchio.JointModelPlanar())`` (or
  ``JointModelFreeFlyer()``) does: the root link's body, with the links fixed to it, is
  then the mobile base's.
* **Mimic joints**, as Pinocchio's ``buildModel(..., mimic=True)`` has them: a joint
  with ``<mimic joint="master" multiplier="k" offset="c"/>`` (``k = 1``, ``c = 0`` by
  default) moves by ``q = k q_master + c`` and is no coordinate
  (:class:`~casadi_manip.model.tree.Mimic`).  A mimic of a mimic is resolved to the
  root master (``k2 (k1 q + c1) + c2``; Pinocchio refuses it), and the master may come
  after its mimic in joint order (Pinocchio refuses that too).  A mimic of a missing
  or fixed joint, of itself, a chain that loops and a multiplier or offset that is not
  a finite decimal are refused, naming the joint.
* **Fixed joints** do not become joints: the child link is merged into the body of
  its nearest movable ancestor (or into the fixed base), and the placements of the
  joints below it are composed with the fixed placement.
* **Locked joints** (``parse_urdf(..., lock={"joint": value})``, Pinocchio's
  ``buildReducedModel``) are fixed joints at that value: the joint's motion at
  ``value`` is composed into the fixed placement.
* **xacro.**  A file whose name ends in ``.xacro``, or XML with xacro elements (a
  namespace whose URI ends in ``xacro``, the ``xacro:`` prefix of ROS files), is
  expanded with the ``xacro`` package (``pip install xacro``) when it is installed, and
  refused with a message saying how to expand it otherwise.
* **Limits.**  ``lower``/``upper`` are read for revolute and prismatic joints;
  ``lower = upper = 0`` (both default to 0 in the URDF specification, and exporters
  such as SolidWorks' write ``0 0`` for "not set") is read as no position limit, as
  are continuous joints.  A missing ``velocity`` or ``effort``, or one of ``0``
  (again the exporters' "not set"), means no limit.  A missing ``<limit>`` means
  none (Pinocchio's parser requires one for revolute and prismatic joints).  Drake's
  ``<limit drake:acceleration="..."/>`` (namespace :data:`DRAKE_NAMESPACE`) is the joint's
  acceleration limit (``robot.acceleration_limit``; :func:`to_urdf` writes it back).
* **Armature.**  A joint's rotor inertia travels in the custom element
  ``<casadi_manip:armature value="..."/>`` (namespace :data:`NAMESPACE`), which
  other URDF parsers ignore.
* **Friction.**  ``<dynamics damping="..." friction="..."/>`` (each 0 when missing; other
  attributes, such as the Panda's ``mu_coulomb``, ignored) gives ``Joint.damping``, the
  viscous coefficient, and ``Joint.friction``, the Coulomb friction, as Pinocchio reads
  them (``model.damping``, ``model.friction``) and MuJoCo (``damping``,
  ``frictionloss``); both must be finite and non-negative.  A torque offset travels in
  ``<casadi_manip:offset value="..."/>`` (``Joint.torque_offset``).  They enter the
  dynamics through a robot's joint model only (``Robot(..., joint_model=...)``).
* **Inertia.**  The ``<inertial>`` origin places the centre of mass and rotates the
  inertia tensor; a link without ``<inertial>`` is massless.  Masses and tensors
  must be finite, masses non-negative.  A tensor no rigid body has (a negative
  principal moment or a break of the triangle inequality, beyond rounding:
  :func:`~casadi_manip.model.tree.inertia_violations`) is kept as it is, as Pinocchio
  keeps it, with an :class:`~casadi_manip.model.tree.InertiaWarning` naming the link
  and the violation; ``parse_urdf(..., regularize=eps)`` replaces it by
  :func:`regularize_inertia` ``(I, eps)`` instead.

Writing (:func:`to_urdf`): the root link ``world`` (another name if a body has that
one), each joint with its child link named after its body, and each tool as a fixed
child link named after it (``robot.tool_names``).  Three things a URDF cannot say travel
beside it:

* **Transmissions.**  A joint with ``scale != 1`` moves by ``x = s q``; the URDF
  joint uses ``x``, so a model built from it has ``q_urdf = s * q``,
  ``qd_urdf = s * qd``, ``tau_urdf = tau / s`` and ``D = S D_urdf S`` with
  ``s = urdf_coordinate_scale(robot)`` and ``S = diag(s)``.  For the paper's robot
  the rail joint is the chassis position ``x = r * theta0`` (``tau0 = r f_x``).
* **Armature**, in URDF coordinates ``armature / s^2`` (:func:`urdf_armature`; set
  ``pinocchio.Model.armature`` with it), written in ``<casadi_manip:armature>``; likewise
  the damping ``damping / s^2``, the Coulomb friction ``friction / |s|`` (in
  ``<dynamics>``) and the torque offset ``torque_offset / s`` (in
  ``<casadi_manip:offset>``).
  For the paper's robot it is the wheels' inertia seen by the rail coordinate
  ``x``, ``n_wheels * wheel_inertia / r^2``.
* **Gravity**, in a comment (URDF has no gravity; set ``pinocchio.Model.gravity``).

An intact chart (the joints and massless bodies :func:`~casadi_manip.model.tree.chart_joints`
makes, marked by ``Joint.chart``, nothing else hanging on their inner bodies) is written back
as one ``planar`` or ``floating`` joint of the chart's name, so that reading the file gives
the same joints again; a chart that is not intact (a mass given to an inner body, a limit
changed, a tool on an inner joint) is written as its 1-DoF joints.

Examples
--------
>>> from casadi_manip.model.urdf import parse_urdf
>>> parts = parse_urdf('''<robot name="arm">
...   <link name="base"/>
...   <joint name="shoulder" type="continuous">
...     <parent link="base"/> <child link="upper"/> <axis xyz="0 0 1"/>
...   </joint>
...   <link name="upper">
...     <inertial> <origin xyz="0.2 0 0"/> <mass value="2"/>
...       <inertia ixx="0.01" iyy="0.03" izz="0.03" ixy="0" ixz="0" iyz="0"/> </inertial>
...   </link>
...   <joint name="wrist" type="fixed">
...     <parent link="upper"/> <child link="hand"/> <origin xyz="0.4 0 0"/>
...   </joint>
...   <link name="hand"/>
... </robot>''')
>>> [(j.name, j.kind, j.lower, j.upper) for j in parts["joints"]]
[('shoulder', 'revolute', -inf, inf)]
>>> parts["tool"].name, parts["tool"].joint, parts["tool"].placement[:3, 3].tolist()
('hand', 0, [0.4, 0.0, 0.0])
"""

from __future__ import annotations

import contextlib
import dataclasses
import importlib
import io
import math
import os
import re
import stat
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from collections.abc import Set as AbstractSet
from xml.parsers.expat import ExpatError
from xml.sax.saxutils import quoteattr

import numpy as np

from .._checks import as_choice, as_float
from .tree import (
    CHARTS,
    Body,
    InertiaWarning,
    Joint,
    Mimic,
    Tool,
    _check_defined,
    chart_joints,
    cos_sin,
    inertia_violations,
    mimic_coupling,
    transform,
)

__all__ = [
    "MAX_URDF_BYTES",
    "NAMESPACE",
    "PLACEHOLDER_LIMIT",
    "ROOT_JOINT",
    "parse_urdf",
    "regularize_inertia",
    "to_urdf",
    "urdf_armature",
    "urdf_coordinate_scale",
    "urdf_joint_names",
]

#: XML namespace of the custom ``<casadi_manip:armature value="..."/>`` and
#: ``<casadi_manip:offset value="..."/>`` elements.
NAMESPACE = "urn:casadi-manip:urdf"
#: XML namespace of Drake's URDF extensions: ``<limit drake:acceleration="..."/>`` is read as the
#: joint's acceleration limit (:attr:`~casadi_manip.model.tree.Joint.acceleration`).
DRAKE_NAMESPACE = "http://drake.mit.edu"
#: What :func:`to_urdf` writes for an infinite limit: position limits ``-/+ 1e4`` [rad or m],
#: velocity ``1e4`` [rad/s or m/s] and effort ``1e4`` [N m or N] (URDF requires finite numbers).
PLACEHOLDER_LIMIT = 1.0e4
#: Largest URDF read, a file or a text [bytes or characters]: the URDFs of real robots, with
#: every visual and collision element, are at most a few MB.
MAX_URDF_BYTES = 16 * 2**20

_MOVABLE = {"revolute": "revolute", "continuous": "revolute", "prismatic": "prismatic"}
#: The name of the joint ``parse_urdf(..., root_joint=...)`` adds (joints ``root_x``, ...).
ROOT_JOINT = "root"
# A decimal number as urdfdom reads one (no "nan", "inf", "1_000" or hexadecimal, which float() accepts).
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")


# ============================================================================ reading
def _xml_text(source) -> str | None:
    """``source`` as URDF XML text (a ``str`` that starts with ``<`` after a byte-order mark
    and white space, which are dropped), else None: a path."""
    if not isinstance(source, str):
        return None
    text = source.lstrip("\ufeff").lstrip()
    return text if text.startswith("<") else None


def _parse(text: str | bytes, shown: str | None = None) -> ET.Element:
    """The root of URDF XML ``text``, the contents of the file ``shown`` if given."""
    if len(text) > MAX_URDF_BYTES:
        what = "the URDF XML" if shown is None else f"URDF file {shown}"
        raise ValueError(f"{what} is larger than {MAX_URDF_BYTES} bytes (MAX_URDF_BYTES): not a robot's URDF")
    try:
        return ET.fromstring(text)
    except ET.ParseError as err:
        raise ValueError(f"malformed URDF XML{'' if shown is None else ' in ' + shown}: {err}") from err


def _kind(mode: int) -> str:
    """What a file that is not a regular one is, for a message."""
    for test, kind in (
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISFIFO, "a named pipe (FIFO)"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return kind
    return "a special file"


def _uses_xacro(root: ET.Element) -> bool:
    """Whether the XML has xacro elements: a namespace whose URI ends in ``xacro``
    (``http://www.ros.org/wiki/xacro``, bound to ``xacro:`` in ROS files).  The namespace
    declaration alone is not: the URDFs xacro writes keep it."""
    namespaces = (e.tag[1:].split("}")[0] for e in root.iter() if isinstance(e.tag, str) and e.tag[:1] == "{")
    return any(uri.rstrip("/").endswith("xacro") for uri in namespaces)


def _expand_xacro(shown: str, path=None, text: str | None = None) -> str:
    """The URDF that the xacro package expands the file ``path`` (or the XML ``text``) to;
    a ``ValueError`` naming ``shown`` when xacro is not installed or fails.  What xacro
    prints (its warnings) becomes a ``UserWarning``."""
    try:
        xacro = importlib.import_module("xacro")
    except ImportError:
        raise ValueError(
            f"{shown} is xacro, not plain URDF, and the xacro package is not installed: expand it with "
            "`xacro FILE > FILE.urdf` (ROS's xacro, or `pip install xacro`) and read the .urdf, or "
            "`pip install xacro` (the extra casadi-manip[xacro]) to have it expanded automatically"
        ) from None
    printed = io.StringIO()
    try:
        with contextlib.redirect_stderr(printed):
            if path is not None:
                doc = xacro.process_file(os.fspath(path))
            else:
                xacro.init_stacks(None)
                doc = xacro.parse(text)
                xacro.process_doc(doc)
            expanded = doc.toxml()
    except (xacro.XacroException, ExpatError, OSError, ValueError) as exc:  # the input's, as xacro says
        hint = (
            " ($(find ...) and the other $(...) substitutions need ROS: expand the file where ROS is "
            "installed, with `xacro FILE > FILE.urdf`)"
            if "substitution args" in str(exc)
            else ""
        )
        raise ValueError(f"xacro could not expand {shown}: {exc}{hint}") from None
    finally:
        if printed.getvalue().strip():
            warnings.warn(f"xacro, expanding {shown}: {' '.join(printed.getvalue().split())}", stacklevel=4)
    return expanded


def _read_root(source) -> ET.Element:
    text = _xml_text(source)
    if text is not None:
        root = _parse(text)
        return _parse(_expand_xacro("the XML", text=text)) if _uses_xacro(root) else root
    if not isinstance(source, (str, os.PathLike)):
        raise ValueError(
            f"source must be a path to a .urdf file or a string of URDF XML, got {type(source).__name__}"
        )
    shown = repr(str(source))
    try:
        st = os.stat(source)
    except (OSError, ValueError) as exc:  # ValueError: a NUL character
        if isinstance(source, str) and any(c in source for c in "<>\n"):
            raise ValueError(
                f"source {source[:60]!r}{'...' if len(source) > 60 else ''} is not URDF XML (the "
                "text must start with '<', after white space and a byte-order mark) and names no "
                "file"
            ) from None
        if isinstance(exc, FileNotFoundError):
            raise ValueError(f"URDF file {shown} does not exist") from None
        if isinstance(exc, ValueError):
            raise ValueError(f"URDF file {shown[:80]} is not a path: it holds a NUL character") from None
        where = str(source)[:80] + ("..." if len(str(source)) > 80 else "")
        raise ValueError(f"cannot read {where}: {getattr(exc, 'strerror', None) or exc}") from None
    if not stat.S_ISREG(st.st_mode):
        raise ValueError(f"URDF file {shown} is {_kind(st.st_mode)}, not a regular file")
    if os.fsdecode(source).endswith(".xacro"):
        return _parse(_expand_xacro(f"file {shown}", path=source), shown)
    try:
        with open(source, "rb") as f:
            data = f.read(MAX_URDF_BYTES + 1)
    except OSError as exc:
        raise ValueError(f"cannot read the URDF file {shown}: {exc.strerror or exc}") from None
    # Bytes: the parser follows the file's encoding declaration and skips a byte-order mark.
    root = _parse(data, shown)
    return _parse(_expand_xacro(f"file {shown}", path=source), shown) if _uses_xacro(root) else root


def _floats(text: str | None, count: int, what: str, default=None) -> np.ndarray:
    """``count`` decimal numbers separated by whitespace (``default`` if ``text`` is None)."""
    if text is None:
        if default is None:
            raise ValueError(f"{what} is missing")
        return np.array(default, dtype=float)
    words = text.split()
    if len(words) != count:
        raise ValueError(f"{what} must have {count} number(s), got {text!r}")
    for word in words:
        if not _NUMBER.fullmatch(word):
            raise ValueError(f"{what}: {word!r} is not a finite decimal number")
    values = np.array([float(w) for w in words])
    if not np.all(np.isfinite(values)):  # an overflowing exponent such as 1e999
        raise ValueError(f"{what} must be finite, got {text!r}")
    return values


def _rotation_rpy(rpy) -> np.ndarray:
    """``Rz(yaw) Ry(pitch) Rx(roll)`` (URDF's fixed-axis roll, pitch, yaw)."""
    (cr, sr), (cp, sp), (cy, sy) = (cos_sin(float(a)) for a in rpy)
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    Ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    Rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    return Rz @ Ry @ Rx


def _read_origin(element: ET.Element, what: str) -> np.ndarray:
    origin = element.find("origin")
    if origin is None:
        return np.eye(4)
    xyz = _floats(origin.get("xyz"), 3, f"{what}: origin xyz", (0.0, 0.0, 0.0))
    rpy = _floats(origin.get("rpy"), 3, f"{what}: origin rpy", (0.0, 0.0, 0.0))
    return transform(_rotation_rpy(rpy), xyz)


def _attribute(element: ET.Element, name: str, what: str) -> float | None:
    text = element.get(name)
    return None if text is None else float(_floats(text, 1, f"{what}: {name}")[0])


def _link_body(link: ET.Element, name: str, eps: float | None) -> Body:
    """The body of one URDF link, in the link frame; an ``InertiaWarning`` for a tensor no
    rigid body has, kept as it is or (``eps``) regularized."""
    what = f"link {name!r}"
    inertial = link.find("inertial")
    if inertial is None:
        return Body(name, 0.0)
    mass_element, inertia_element = inertial.find("mass"), inertial.find("inertia")
    if mass_element is None or inertia_element is None:
        raise ValueError(f"{what}: <inertial> needs a <mass> and an <inertia> element")
    mass = _attribute(mass_element, "value", f"{what}: mass")
    if mass is None:
        raise ValueError(f"{what}: <mass> needs a value")
    entries = {}
    for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
        entries[key] = _attribute(inertia_element, key, f"{what}: inertia")
        if entries[key] is None:
            raise ValueError(f"{what}: <inertia> needs the attribute {key}")
    I = np.array(
        [
            [entries["ixx"], entries["ixy"], entries["ixz"]],
            [entries["ixy"], entries["iyy"], entries["iyz"]],
            [entries["ixz"], entries["iyz"], entries["izz"]],
        ]
    )
    _check_defined(mass, I, what)
    problems = inertia_violations(I)
    if problems:
        message = f"{what}: {'; '.join(problems)}"
        if eps is None:
            message += " (kept as it is; regularize=eps makes it physical)"
        else:
            new = regularize_inertia(I, eps)
            message += (
                f"; regularized to principal moments {np.linalg.eigvalsh(new).tolist()} "
                f"(changed by {float(np.linalg.norm(new - I)):.3g} kg m^2, Frobenius norm)"
            )
            I = new
        warnings.warn(message, InertiaWarning, stacklevel=4)
    placement = _read_origin(inertial, f"{what}: inertial")
    R = placement[:3, :3]
    with warnings.catch_warnings():  # warned above, naming the link
        warnings.simplefilter("ignore", InertiaWarning)
        return Body(name, mass, placement[:3, 3], R @ I @ R.T)


def _limits(joint: ET.Element, kind: str, what: str) -> dict[str, float]:
    out = {
        "lower": -math.inf,
        "upper": math.inf,
        "velocity": math.inf,
        "effort": math.inf,
        "acceleration": math.inf,
    }
    limit = joint.find("limit")
    if limit is None:
        return out
    for key, attribute in (
        ("velocity", "velocity"),
        ("effort", "effort"),
        ("acceleration", f"{{{DRAKE_NAMESPACE}}}acceleration"),
    ):
        value = _attribute(limit, attribute, f"{what}: limit")
        if value is not None and value < 0:
            raise ValueError(f"{what}: the {key} limit must not be negative, got {value}")
        if value:  # None or 0: no limit
            out[key] = value
    if kind != "continuous":
        lower = _attribute(limit, "lower", f"{what}: limit") or 0.0
        upper = _attribute(limit, "upper", f"{what}: limit") or 0.0
        if lower != 0.0 or upper != 0.0:
            out["lower"], out["upper"] = lower, upper
    return out


def _custom(joint: ET.Element, tag: str, what: str) -> float:
    """The value of a joint's ``<casadi_manip:TAG value="..."/>`` (0 without one)."""
    element = joint.find(f"{{{NAMESPACE}}}{tag}")
    if element is None:
        return 0.0
    value = _attribute(element, "value", f"{what}: {tag}")
    if value is None:
        raise ValueError(f"{what}: <casadi_manip:{tag}> needs a value")
    return value


def _armature(joint: ET.Element, what: str) -> float:
    return _custom(joint, "armature", what)


def _friction(joint: ET.Element, what: str) -> tuple[float, float, float]:
    """``(damping, friction, torque_offset)`` of a joint: ``<dynamics damping friction>`` (each
    0 when missing, refused negative) and ``<casadi_manip:offset>``."""
    out = {"damping": 0.0, "friction": 0.0}
    element = joint.find("dynamics")
    if element is not None:
        for key in out:
            value = _attribute(element, key, f"{what}: dynamics")
            if value is not None and value < 0:
                raise ValueError(f"{what}: <dynamics {key}> must not be negative, got {value}")
            out[key] = value or 0.0
    return out["damping"], out["friction"], _custom(joint, "offset", what)


def _names(elements: list[ET.Element], tag: str) -> dict[str, ET.Element]:
    out: dict[str, ET.Element] = {}
    for element in elements:
        name = element.get("name")
        if not name:
            raise ValueError(f"a <{tag}> without a name")
        if name in out:
            raise ValueError(f"{tag} {name!r} is defined twice")
        out[name] = element
    return out


def _endpoint(joint: ET.Element, end: str, links: dict, what: str) -> str:
    element = joint.find(end)
    link = None if element is None else element.get("link")
    if not link:
        raise ValueError(f"{what} has no <{end} link=...>")
    if link not in links:
        raise ValueError(f"{what}: its {end} link {link!r} does not exist")
    return link


def _quoted(names) -> str:
    names = list(names)
    shown = ", ".join(repr(n) for n in names[:5])
    return shown + (f" and {len(names) - 5} more" if len(names) > 5 else "")


def _axis_text(joint: ET.Element) -> str | None:
    element = joint.find("axis")
    return None if element is None else element.get("xyz")


def _axis(joint: ET.Element, what: str) -> np.ndarray:
    """The ``<axis xyz>`` of a joint as written (default ``(1, 0, 0)``)."""
    return _floats(_axis_text(joint), 3, f"{what}: axis", (1.0, 0.0, 0.0))


def _check_chart_names(joints: Sequence[Joint], bodies: Sequence[Body]) -> None:
    """``ValueError`` naming the clash when a chart's joint is named like another joint, or
    its massless body like a link (``root_x``)."""
    for what, names in (("joint", [j.name for j in joints]), ("link", [b.name for b in bodies])):
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            charts = sorted({j.name.rsplit("_", 1)[0] for j in joints if j.chart and j.name in twice})
            raise ValueError(
                f"{what} name(s) {_quoted(twice)} appear twice: the planar or floating joint(s) "
                f"{_quoted(charts)} are modelled by joints <name>_x, <name>_y, ... with massless "
                f"links of those names, which clash with the URDF's; rename the URDF's {what}"
            )


def _displacement(joint: ET.Element, kind: str, value: float, what: str) -> np.ndarray:
    """The motion (4x4) of a movable joint at ``value``: a rotation by ``value`` about its unit
    axis (Rodrigues), or a translation by ``value`` along it."""
    axis = _axis(joint, what)
    norm = float(np.linalg.norm(axis))
    if norm < 1e-9:
        raise ValueError(f"{what}: the axis must not be zero")
    axis = axis / norm
    if kind == "prismatic":
        return transform(p=axis * value)
    c, s = cos_sin(value)
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return transform(np.eye(3) + s * K + (1.0 - c) * (K @ K))


def _mimics(joints: dict[str, ET.Element]) -> dict[str, tuple[str, float, float]]:
    """``name -> (master, multiplier, offset)`` of every movable joint with a ``<mimic>``,
    chains resolved to the root master; ``ValueError`` naming the joint for a mimic of a
    missing or fixed joint, of itself, a chain that loops, or a multiplier or offset that
    is not a finite decimal."""
    direct: dict[str, tuple[str, float, float]] = {}
    for name, joint in joints.items():
        element = joint.find("mimic")
        if element is None or joint.get("type") not in _MOVABLE:  # a fixed joint's <mimic> moves nothing
            continue
        what = f"joint {name!r}"
        master = element.get("joint")
        if not master:
            raise ValueError(f"{what}: <mimic> needs joint=... (the joint it follows)")
        if master == name:
            raise ValueError(f"{what} mimics itself")
        if master not in joints:
            raise ValueError(f"{what} mimics {master!r}, which is not a joint of the URDF")
        if joints[master].get("type") not in _MOVABLE:
            raise ValueError(
                f"{what} mimics {master!r}, a {joints[master].get('type')} joint: only a revolute, continuous "
                "or prismatic joint can be followed"
            )
        k = _attribute(element, "multiplier", f"{what}: mimic")
        c = _attribute(element, "offset", f"{what}: mimic")
        direct[name] = (master, 1.0 if k is None else k, 0.0 if c is None else c)
    resolved: dict[str, tuple[str, float, float]] = {}
    for name, (master, k, c) in direct.items():
        chain = [name]
        while master in direct:  # q = k q_master, q_master = k2 q_next + c2
            if master in chain:
                raise ValueError(f"joint {name!r}: its mimic chain {' -> '.join(chain + [master])} loops")
            chain.append(master)
            master, k2, c2 = direct[master]
            k, c = k * k2, k * c2 + c
        if not (math.isfinite(k) and math.isfinite(c)):
            raise ValueError(
                f"joint {name!r}: its mimic chain {' -> '.join(chain + [master])} has multiplier {k} and offset "
                f"{c}, not finite"
            )
        resolved[name] = (master, k, c)
    return resolved


def _lock_values(lock) -> dict[str, float]:
    """``lock`` (None or a mapping of joint names to finite values) as a dict, checked before
    the file is read; ``ValueError`` starting with ``lock:`` otherwise."""
    if lock is None:
        return {}
    if not isinstance(lock, Mapping):
        raise ValueError(
            "lock: must be a mapping of joint names to values, such as {'panda_finger_joint1': 0.02}, "
            f"got {type(lock).__name__}"
        )
    out: dict[str, float] = {}
    for name, value in lock.items():
        if not isinstance(name, str) or not name:
            raise ValueError(f"lock: a joint name must be a non-empty string, got {name!r:.60}")
        out[name] = as_float(value, f"lock: the value of joint {name!r}")
    return out


def _locked(
    joints: dict[str, ET.Element],
    locks: dict[str, float],
    mimics: dict[str, tuple[str, float, float]],
    charts: bool = False,
) -> dict[str, float]:
    """The joints ``locks`` fixes, each at its value, and the mimic joints of a locked master
    at ``multiplier * value + offset``; ``ValueError`` starting with ``lock:`` and naming the
    joint for a name that is not a movable joint, a mimic joint locked without its master (or
    at another value than its master gives it), a value outside the joint's limits, or every
    joint locked (unless ``charts``: a planar or floating joint, or a root joint, moves still)."""
    if not locks:
        return {}
    movable = [name for name, joint in joints.items() if joint.get("type") in _MOVABLE]
    for name in locks:
        if name not in movable:
            kind = f"a {joints[name].get('type')} joint" if name in joints else "not a joint"
            raise ValueError(
                f"lock: {name!r} is {kind} of the URDF; its movable joints are {', '.join(map(repr, movable))}"
            )
        if name in mimics and mimics[name][0] not in locks:
            master = mimics[name][0]
            raise ValueError(
                f"lock: joint {name!r} mimics {master!r}: lock its master {master!r} instead (the mimic "
                "joint is locked with it, at multiplier * value + offset)"
            )
    out = dict(locks)
    for name, (master, k, c) in mimics.items():
        if master in locks:
            value = k * locks[master] + c
            if name in locks and not math.isclose(locks[name], value, rel_tol=1e-12, abs_tol=1e-15):
                raise ValueError(
                    f"lock: joint {name!r} mimics {master!r}, locked at {locks[master]!r}, which puts it at "
                    f"{value!r} ({k!r} * {locks[master]!r} + {c!r}), not {locks[name]!r}"
                )
            out[name] = value
    for name, value in out.items():
        limits = _limits(joints[name], joints[name].attrib["type"], f"joint {name!r}")
        lower, upper = limits["lower"], limits["upper"]
        slack = 0.0 if name in locks else 1e-12 * max(1.0, abs(lower), abs(upper))  # a mimic's rounding
        if not lower - slack <= value <= upper + slack:
            followed = None if name in locks else mimics[name][0]
            why = "" if followed is None else f" (it mimics {followed!r}, locked at {locks[followed]!r})"
            raise ValueError(
                f"lock: joint {name!r} at {value!r}{why} is outside its limits [{lower!r}, {upper!r}]"
            )
    if len(out) == len(movable) and not charts:
        raise ValueError(
            f"lock: every movable joint of the URDF ({', '.join(map(repr, movable))}) would be locked, "
            "leaving nothing to move; leave at least one free"
        )
    return out


def _tool_links(tool) -> list:
    """The links ``tool`` names (a link's name or a non-empty sequence of distinct ones; None:
    an empty list, the default link), checked before the file is read: ``ValueError`` naming
    ``tool`` otherwise (whether each is a link of the URDF is checked once it is read)."""
    if tool is None:
        return []
    links = list(tool) if isinstance(tool, Sequence) and not isinstance(tool, (str, bytes)) else [tool]
    if not links:
        raise ValueError("tool must name a link or a non-empty sequence of links, got an empty sequence")
    for link in links:
        if not isinstance(link, str):
            raise ValueError(f"tool {link!r:.60} is not a link name (a string)")
    twice = sorted({link for link in links if links.count(link) > 1})
    if twice:
        raise ValueError(f"tool names the link(s) {_quoted(twice)} more than once: each link is one tool")
    return links


def parse_urdf(
    source: str | os.PathLike,
    tool: str | Sequence[str] | None = None,
    regularize: float | None = None,
    lock: Mapping[str, float] | None = None,
    root_joint: str | None = None,
) -> dict:
    """Read a URDF into the parts of a :class:`~casadi_manip.model.robot.Robot`.

    The rules (joint order, kinds, planar and floating joints, mimic, fixed and locked
    joints, limits, armature, friction, xacro) are those of the module docstring.  ``Robot.from_urdf`` is
    ``Robot(**parse_urdf(source, tool=tool))``.

    Parameters
    ----------
    source : str or path-like
        The path of a ``.urdf`` file, or URDF XML itself (a ``str`` that starts,
        after a byte-order mark and white space, with ``<``); at most
        :data:`MAX_URDF_BYTES`.
    tool : str or sequence of str, optional
        The link where the tool frame sits and the external wrench acts.  Default:
        the last link in depth-first order (visiting children in the order of their
        joints' names), a leaf of the tree, such as UR5's ``tool0``.  It may be a link
        merged by a fixed joint: the tool is then placed in its movable ancestor's
        joint frame (or the base) with the composed fixed placement.  A sequence of
        distinct links makes several tools, each with its own wrench, in that order
        (``["left_gripper", "right_gripper"]`` for Baxter).
    regularize : float, optional
        ``None`` (default): a link's inertia tensor that no rigid body has is kept as
        it is, with an :class:`~casadi_manip.model.tree.InertiaWarning`.  A number
        ``eps > 0`` [kg m^2]: each such tensor (only those) is replaced by
        :func:`regularize_inertia` ``(I, eps)``, positive definite with the triangle
        inequalities holding with margin ``eps``; its principal moments are only raised,
        the negative ones to ``eps`` and the two smaller until they sum to the largest
        plus ``eps``, so the change (Frobenius norm) is at most the violation (the
        magnitude of the negative moment plus the deficit ``l3 - l1 - l2``) plus
        ``3 eps``.  Masses, centres of mass and principal axes are kept, and so is a
        physical tensor.  The warning then says what changed.
    lock : mapping of str to float, optional
        Joints to lock, each at a value [rad or m] within its limits, as Pinocchio's
        ``buildReducedModel``: a locked joint becomes a fixed joint at that value (its
        child link merged into the parent body, the links below placed accordingly).
        Locking a mimic's master locks the mimic too, at ``multiplier * value +
        offset`` (which must be within the mimic's own limits); a mimic joint cannot be
        locked alone (lock its master), and locked with its master only at that value.
        Default: none.  A source that is xacro (see the module docstring) is expanded
        first.
    root_joint : {None, "planar", "floating"}
        A joint between the base frame and the root link (a mobile base), named
        :data:`ROOT_JOINT` and modelled by its chart, joints ``root_x, root_y, root_yaw`` or
        ``root_x, root_y, root_z, root_yaw, root_pitch, root_roll``
        (:func:`~casadi_manip.model.tree.chart_joints`), first in the tree; Pinocchio's
        ``buildModelFromUrdf(path, JointModelPlanar())`` or ``JointModelFreeFlyer()``.
        Default None: the root link is fixed to the base frame.  A file that has that joint
        already (a joint of this kind named :data:`ROOT_JOINT`, the only one on a root link
        without inertia, as :func:`to_urdf` writes it) is read as it is, so that a robot
        written out loads back with the same ``root_joint``.

    Returns
    -------
    dict
        ``name`` (str, the robot's name), ``joints`` (tuple of
        :class:`~casadi_manip.model.tree.Joint`, Pinocchio's order; a mimic joint with
        its :class:`~casadi_manip.model.tree.Mimic`, on its root master), ``bodies``
        (tuple of :class:`~casadi_manip.model.tree.Body`, one per joint, named after
        the joint's child link, with the links fixed to it merged in), ``tool``
        (:class:`~casadi_manip.model.tree.Tool`; a tuple of them, in the order given,
        for a sequence of links) and ``base`` (4x4 identity: the root link is the base
        frame).

    Raises
    ------
    ValueError
        Naming the joint or link at fault: a missing file, a path that is a directory
        or another file that is not a regular one, a file or text larger than
        :data:`MAX_URDF_BYTES`, a text that is not XML, malformed XML, a root
        element other than ``<robot>``, an unknown joint type, a ``root_joint`` that is
        not None, ``"planar"`` or ``"floating"`` (before the file is read), a chart joint
        named like another joint (``root_x``) or its massless body like a link, a
        joint naming a missing link, a link with two parents (closed loops), several
        root links, a negative mass, a number that is not a finite decimal, a
        ``regularize`` that is not a positive number,
        a ``tool`` that is not a link (or an empty sequence, or a link named twice), or a
        URDF without a movable joint.  A mimic of a missing or fixed joint, of itself, or
        a chain of mimics that loops.  A source that is xacro when the ``xacro`` package
        is not installed, or that xacro fails to expand (such as ``$(find pkg)`` without
        ROS).  About ``lock`` (the message starts with ``lock:``, before the tree is
        built): a name that is not a movable joint (the message lists them), a value
        that is not finite or outside the joint's limits, a mimic joint locked without
        its master, or every joint locked.
    """
    eps = None if regularize is None else _check_eps(regularize)
    if root_joint is not None:
        root_joint = as_choice(root_joint, "root_joint", CHARTS)
    locks = _lock_values(lock)
    several = isinstance(tool, Sequence) and not isinstance(tool, (str, bytes))
    tool_links = _tool_links(tool)
    root = _read_root(source)
    if root.tag != "robot":
        raise ValueError(f"a URDF's root element is <robot>, got <{root.tag}>")
    robot_name = root.get("name")
    if not robot_name:
        raise ValueError("the URDF's <robot> has no name")
    links = _names(root.findall("link"), "link")
    joints = _names(root.findall("joint"), "joint")
    if not links:
        raise ValueError(f"URDF robot {robot_name!r} has no link")

    parent_joint: dict[str, str] = {}
    children: dict[str, list[str]] = {name: [] for name in links}
    for name, joint in joints.items():
        what = f"joint {name!r}"
        kind = joint.get("type")
        if kind not in _MOVABLE and kind not in CHARTS and kind != "fixed":
            raise ValueError(
                f"{what} has unknown type {kind!r}; expected revolute, continuous, prismatic, planar, "
                "floating or fixed"
            )
        parent = _endpoint(joint, "parent", links, what)
        child = _endpoint(joint, "child", links, what)
        if parent == child:
            raise ValueError(f"{what} connects link {parent!r} to itself (closed loop)")
        if child in parent_joint:
            raise ValueError(
                f"link {child!r} has two parent joints, {parent_joint[child]!r} and {name!r}: "
                "a URDF must be a tree (closed loops are not supported)"
            )
        parent_joint[child] = name
        children[parent].append(name)

    roots = [name for name in links if name not in parent_joint]
    if not roots:
        raise ValueError(f"closed loop: every link has a parent joint (links {_quoted(links)})")
    if len(roots) > 1:
        raise ValueError(f"several root links {_quoted(roots)}: a URDF has exactly one")
    mimics = _mimics(joints)
    kids = children[roots[0]]
    if (
        root_joint is not None
        and kids == [ROOT_JOINT]
        and joints[ROOT_JOINT].get("type") == root_joint
        and links[roots[0]].find("inertial") is None
    ):
        # the file has the root joint already, from a world link (as to_urdf writes it): it is read as
        # the file's own joint, whose chart is the root joint's
        root_joint = None
    charted = root_joint is not None or any(j.get("type") in CHARTS for j in joints.values())
    locked = _locked(joints, locks, mimics, charted)

    tree_joints: list[Joint] = []
    bodies: list[Body] = []
    # link -> (index of the joint whose frame carries it, -1 for the base; its placement in that frame)
    frames: dict[str, tuple[int, np.ndarray]] = {}
    order: list[str] = []
    stack: list[tuple[str, str | None]] = [(roots[0], None)]  # (link, joint from its parent)
    while stack:
        link, joint_name = stack.pop()
        order.append(link)
        body = _link_body(links[link], link, eps)
        if joint_name is None and root_joint is not None:
            new, new_bodies = chart_joints(root_joint, ROOT_JOINT, -1, 0, np.eye(4), body)
            tree_joints += new
            bodies += new_bodies
            frames[link] = (len(tree_joints) - 1, np.eye(4))
        elif joint_name is None:
            frames[link] = (-1, np.eye(4))
        else:
            joint = joints[joint_name]
            what = f"joint {joint_name!r}"
            kind = joint.attrib["type"]  # present: checked with the joints above
            owner, placement = frames[_endpoint(joint, "parent", links, what)]
            origin = placement @ _read_origin(joint, what)
            if joint_name in locked:  # a fixed joint at its locked value
                origin = origin @ _displacement(joint, kind, locked[joint_name], what)
            if kind in CHARTS:
                normal = np.array([0.0, 0.0, 1.0])  # a floating joint has no axis
                if kind == "planar":
                    normal = _floats(_axis_text(joint), 3, f"{what}: axis", normal)
                    if float(np.linalg.norm(normal)) < 1e-9:
                        raise ValueError(f"{what}: the axis (the plane's normal) must not be zero")
                new, new_bodies = chart_joints(
                    kind, joint_name, owner, len(tree_joints), origin, body, normal
                )
                tree_joints += new
                bodies += new_bodies
                frames[link] = (len(tree_joints) - 1, np.eye(4))
            elif kind == "fixed" or joint_name in locked:
                frames[link] = (owner, origin)
                if owner >= 0:
                    with warnings.catch_warnings():  # the link's own warning said it
                        warnings.simplefilter("ignore", InertiaWarning)
                        bodies[owner] = bodies[owner].merged(body, origin)
            else:
                limits = _limits(joint, kind, what)
                damping, friction, offset = _friction(joint, what)
                tree_joints.append(
                    Joint(
                        joint_name,
                        _MOVABLE[kind],
                        owner,
                        origin,
                        _axis(joint, what),
                        lower=limits["lower"],
                        upper=limits["upper"],
                        velocity=limits["velocity"],
                        effort=limits["effort"],
                        acceleration=limits["acceleration"],
                        armature=_armature(joint, what),
                        damping=damping,
                        friction=friction,
                        torque_offset=offset,
                    )
                )
                bodies.append(body)
                frames[link] = (len(tree_joints) - 1, np.eye(4))
        stack.extend(
            (_endpoint(joints[j], "child", links, f"joint {j!r}"), j)
            for j in sorted(children[link], reverse=True)
        )

    unreached = [name for name in links if name not in frames]
    if unreached:
        raise ValueError(
            f"closed loop through links {_quoted(unreached)}: they cannot be reached from the "
            f"root link {roots[0]!r}"
        )
    if not tree_joints:
        raise ValueError(
            f"URDF robot {robot_name!r} has no movable joint (revolute, continuous or prismatic)"
        )
    _check_chart_names(tree_joints, bodies)
    index = {j.name: i for i, j in enumerate(tree_joints)}
    tree_joints = [  # the mimic joints on their masters' indices (a master may come after its mimic)
        dataclasses.replace(j, mimic=Mimic(index[mimics[j.name][0]], *mimics[j.name][1:]))
        if j.name in mimics
        else j
        for j in tree_joints
    ]
    for tool_link in tool_links or [order[-1]]:
        if tool_link not in frames:
            raise ValueError(f"tool {tool_link!r} is not a link of the URDF (links {_quoted(order)})")
    tools = tuple(Tool(link, *frames[link]) for link in tool_links or [order[-1]])
    return {
        "name": robot_name,
        "joints": tuple(tree_joints),
        "bodies": tuple(bodies),
        "tool": tools if several else tools[0],
        "base": np.eye(4),
    }


# ============================================================================ writing
def _as_robot(robot):
    """The robot tree of ``robot``: a ``Robot``, or the ``.robot`` of a ``MobileManipulator``."""
    if hasattr(robot, "robot"):
        if robot.robot is None:
            raise ValueError(
                "only a rigid-body model has a URDF, such as the MobileManipulator model "
                f"'consistent'; this one's model is {getattr(robot, 'model', None)!r} (the "
                "'paper' and 'eq39' energies are not those of a rigid-body chain)"
            )
        return robot.robot
    if all(hasattr(robot, attr) for attr in ("joints", "bodies", "tool")):
        return robot
    raise ValueError(f"robot must be a casadi_manip Robot or MobileManipulator, got {type(robot).__name__}")


def _tree(robot) -> tuple[tuple[Joint, ...], tuple[Body, ...], Tool | None]:
    """``(joints, bodies, tool)`` of a robot tree, checked."""
    joints, bodies = tuple(robot.joints), tuple(robot.bodies)
    if len(bodies) != len(joints) or not joints:
        raise ValueError(
            f"a robot needs one body per joint, got {len(joints)} joints and {len(bodies)} bodies"
        )
    for j in joints:
        if not isinstance(j, Joint):
            raise ValueError(f"robot.joints must hold casadi_manip Joints, got {type(j).__name__}")
    for b in bodies:
        if not isinstance(b, Body):
            raise ValueError(f"robot.bodies must hold casadi_manip Bodies, got {type(b).__name__}")
    mimic_coupling(joints)  # the mimic joints follow joints of the tree
    return joints, bodies, getattr(robot, "tool", None)


def _tools(robot, first_tool: Tool | None) -> list[Tool]:
    return list(getattr(robot, "tools", None) or ([] if first_tool is None else [first_tool]))


def _same_joint(a: Joint, b: Joint) -> bool:
    """Whether two joints are equal, field by field (arrays to ``1e-12``)."""
    for field in dataclasses.fields(Joint):
        x, y = getattr(a, field.name), getattr(b, field.name)
        if isinstance(x, np.ndarray):
            if not np.allclose(x, y, rtol=0.0, atol=1e-12):
                return False
        elif x != y:
            return False
    return True


def _charts(joints: tuple[Joint, ...], bodies: tuple[Body, ...], tools: Sequence[Tool]) -> dict[int, str]:
    """``{index of a chart's first joint: the chart's name}`` of every intact chart: joints
    ``i, ..., i + n - 1`` and bodies exactly as :func:`~casadi_manip.model.tree.chart_joints`
    makes them (``Joint.chart`` set, massless inner bodies), no other joint, tool or mimic on
    its inner joints, no mimic of its joints, its name no other joint's.  :func:`to_urdf`
    writes each as one ``planar`` or ``floating`` joint."""
    out: dict[int, str] = {}
    names = {j.name for j in joints}
    for i, j in enumerate(joints):
        kind = j.chart
        if kind is None:
            continue
        suffixes = CHARTS[kind]
        if not j.name.endswith("_" + suffixes[0]) or i + len(suffixes) > len(joints):
            continue
        n, name = len(suffixes), j.name[: -len(suffixes[0]) - 1]
        chain = range(i, i + n)
        normal = joints[i + 2].axis if kind == "planar" else (0.0, 0.0, 1.0)
        try:
            expected, expected_bodies = chart_joints(
                kind, name, j.parent, i, j.origin, bodies[i + n - 1], normal
            )
        except ValueError:  # a name the joints cannot have
            continue
        inner = set(chain[:-1])
        if (
            name
            and name not in names
            and all(_same_joint(joints[k], e) for k, e in zip(chain, expected, strict=True))
            and all(
                bodies[k].name == b.name and not bodies[k].parameters().any()
                for k, b in zip(chain[:-1], expected_bodies, strict=False)
            )
            and not any(joints[k].parent in inner for k in range(len(joints)) if k not in chain)
            and not any(t.joint in inner for t in tools)
            and not any(k.mimic is not None and k.mimic.joint in chain for k in joints)
        ):
            out[i] = name
    return out


def _urdf_order(joints: tuple[Joint, ...], charts: Mapping[int, str]) -> list[int]:
    """Indices of ``joints`` in the order Pinocchio numbers them in :func:`to_urdf`'s file
    (depth first, the children of a joint by the name it has in the file, a chart's
    first joint by the chart's name): ``range(n)`` when siblings are sorted."""
    children: dict[int, list[int]] = {i: [] for i in range(-1, len(joints))}
    for i, j in enumerate(joints):
        children[j.parent].append(i)

    def key(i: int) -> str:
        return charts.get(i, joints[i].name)

    order, stack = [], sorted(children[-1], key=key, reverse=True)
    while stack:
        i = stack.pop()
        order.append(i)
        stack.extend(sorted(children[i], key=key, reverse=True))
    return order


def _coordinate_order(robot) -> tuple[tuple[Joint, ...], list[int]]:
    """The joints of ``robot`` and :func:`_urdf_order` without the mimic joints: Pinocchio's
    velocity order (``mimic=True``)."""
    joints, bodies, tool = _tree(_as_robot(robot))
    order = _urdf_order(joints, _charts(joints, bodies, _tools(_as_robot(robot), tool)))
    return joints, [i for i in order if joints[i].mimic is None]


def urdf_joint_names(robot) -> list[str]:
    """Names of the URDF's movable joints that are coordinates, in the order Pinocchio numbers them.

    That is depth first, the children of a link by joint name: ``robot.joint_names``
    whenever sibling joints are in name order (a chain, or any robot read by
    :func:`parse_urdf`).  Mimic joints have no coordinate and are left out, as in the
    velocities of Pinocchio's model built with ``mimic=True``.  A planar or floating joint
    written as such (an intact chart, :func:`to_urdf`) is one joint of 3 or 6 velocities in
    Pinocchio, at the place of its chart's joints here; its velocities are the moving
    frame's twist, not the chart's rates (``docs/mobile.md``).  :func:`urdf_armature`
    and :func:`urdf_coordinate_scale` use the same order.

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model.
    """
    joints, order = _coordinate_order(robot)
    return [joints[i].name for i in order]


def urdf_armature(robot) -> np.ndarray:
    """Armature (rotor inertia) of each URDF joint in URDF coordinates, ``armature / scale^2``.

    Shape ``(n_dof,)``, in :func:`urdf_joint_names` order.  For the paper's robot,
    entry 0 is the wheels' inertia seen by the rail coordinate ``x``,
    ``n_wheels * wheel_inertia / r^2`` [kg].  A mimic joint's rotor turns with its
    master: ``multiplier^2 * armature`` of it adds to the master's entry.  Set it with
    ``pinocchio_model.armature = urdf_armature(robot)``.

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model.
    """
    joints, order = _coordinate_order(robot)
    rotor = [j.armature for j in joints]
    for j in joints:
        if j.mimic is not None:
            rotor[j.mimic.joint] += j.mimic.multiplier**2 * j.armature
    return np.array([rotor[i] / joints[i].scale ** 2 for i in order])


def urdf_coordinate_scale(robot) -> np.ndarray:
    """``s`` (the joints' ``scale``), shape ``(n_dof,)``: URDF coordinates are ``s * q``.

    In :func:`urdf_joint_names` order.  Velocities and accelerations scale like
    ``q``, generalized forces inversely (``tau_urdf = tau / s``), and the mass matrix
    as ``D = diag(s) D_urdf diag(s)``.  For the paper's robot ``s = (r, 1, ..., 1)``:
    the rail joint of the URDF is the chassis position ``x = r * theta0``.

    Parameters
    ----------
    robot : Robot or MobileManipulator
        The model.
    """
    joints, order = _coordinate_order(robot)
    return np.array([joints[i].scale for i in order])


def regularize_inertia(inertia, eps: float) -> np.ndarray:
    """A rotational inertia (about the centre of mass) that MuJoCo accepts, close to ``inertia``.

    With ``l1 <= l2 <= l3`` the principal moments (negative ones, from rounding,
    taken as 0) and ``eps > 0``:

    1. every moment below ``eps`` is increased by ``eps`` (so all are at least ``eps``);
    2. if then ``l1 + l2 < l3 + eps``, the two smaller moments are raised to
       ``max(l1, h)`` and ``max(l2, h)``, with the level ``h`` that makes their sum
       exactly ``l3 + eps`` (the smallest is raised first, and both together once
       they are equal).

    The principal axes are kept, so equal moments stay equal and the result does
    not depend on how an eigen-solver picks axes in a degenerate eigenspace.  The
    result is positive definite and satisfies the triangle inequalities with a margin
    ``eps`` (MuJoCo requires positive principal moments and ``A + B >= C``; the
    margin keeps its own eigen-decomposition on the right side).  A tensor that
    already has both margins is returned unchanged.

    Parameters
    ----------
    inertia : array_like, shape (3, 3)
        A symmetric rotational inertia about the centre of mass [kg m^2].
    eps : float
        The margin [kg m^2], positive.

    Examples
    --------
    >>> import numpy as np
    >>> from casadi_manip.model.urdf import regularize_inertia
    >>> np.diag(regularize_inertia(np.diag([0.0, 0.0, 1e-3]), 1e-6)).tolist()  # the paper's link 1
    [0.0005005, 0.0005005, 0.001]
    >>> np.diag(regularize_inertia(np.diag([1e-3, 1e-3, 0.0]), 1e-6)).tolist()  # a rod along z
    [0.001, 0.001, 1e-06]
    """
    eps = _check_eps(eps)
    I = np.asarray(inertia, dtype=float)
    if I.shape != (3, 3) or not np.all(np.isfinite(I)):
        raise ValueError(f"inertia must be a finite 3x3 matrix, got {I.tolist()}")
    moments, axes = np.linalg.eigh(0.5 * (I + I.T))
    moments = np.maximum(moments, 0.0)
    new = np.where(moments < eps, moments + eps, moments)
    order = np.argsort(new, kind="stable")
    small = order[:2]
    a, b = new[small]
    target = new[order[2]] + eps
    if a + b < target:
        h = target - b if target - b <= b else 0.5 * target
        new[small] = np.maximum(new[small], h)
    if np.array_equal(new, moments) and np.array_equal(I, I.T):
        return I.copy()
    return (axes * new) @ axes.T


def _check_eps(eps) -> float:
    if isinstance(eps, bool) or not isinstance(eps, (int, float, np.integer, np.floating)):
        raise ValueError(f"regularize must be None or a positive number [kg m^2], got {eps!r}")
    eps = float(eps)
    if not (math.isfinite(eps) and eps > 0):
        raise ValueError(f"regularize must be None or a positive number [kg m^2], got {eps}")
    return eps


def _num(value: float) -> str:
    """A float at full precision (``repr``), with ``-0.0`` written as ``0.0``."""
    value = float(value)
    return repr(value + 0.0 if value == 0.0 else value)


def _vec(values) -> str:
    return " ".join(_num(v) for v in values)


def _rpy(R: np.ndarray) -> tuple[float, float, float]:
    """URDF ``rpy`` (fixed axes x, y, z): ``R = Rz(yaw) Ry(pitch) Rx(roll)``."""
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if math.hypot(R[0, 0], R[1, 0]) > 1e-12:
        return math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])
    # Gimbal lock (pitch = +-pi/2): only roll - yaw (or roll + yaw) is defined; take yaw = 0.
    return math.atan2(math.copysign(1.0, -R[2, 0]) * R[0, 1], R[1, 1]), pitch, 0.0


def _origin(T: np.ndarray) -> str:
    return f'<origin xyz="{_vec(T[:3, 3])}" rpy="{_vec(_rpy(T[:3, :3]))}"/>'


def _inertial(body: Body, eps: float | None, indent: str) -> list[str]:
    I = body.inertia if eps is None else regularize_inertia(body.inertia, eps)
    names = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    values = (I[0, 0], I[0, 1], I[0, 2], I[1, 1], I[1, 2], I[2, 2])
    attrs = " ".join(f'{n}="{_num(v)}"' for n, v in zip(names, values, strict=False))
    return [
        f"{indent}<inertial>",
        f'{indent}  <origin xyz="{_vec(body.com)}" rpy="0.0 0.0 0.0"/>',
        f'{indent}  <mass value="{_num(body.mass)}"/>',
        f"{indent}  <inertia {attrs}/>",
        f"{indent}</inertial>",
    ]


def _limit(joint: Joint) -> str:
    """The ``<limit>`` of a joint in URDF coordinates ``x = s q``, placeholders for infinite limits."""
    s = joint.scale
    lower, upper = sorted((s * joint.lower, s * joint.upper))
    velocity, effort = abs(s) * joint.velocity, joint.effort / abs(s)

    def finite(value: float, placeholder: float) -> str:
        return _num(value if math.isfinite(value) else placeholder)

    acceleration = (
        f' drake:acceleration="{_num(abs(s) * joint.acceleration)}"'
        if math.isfinite(joint.acceleration)
        else ""
    )
    return (
        f'<limit lower="{finite(lower, -PLACEHOLDER_LIMIT)}" upper="{finite(upper, PLACEHOLDER_LIMIT)}" '
        f'effort="{finite(effort, PLACEHOLDER_LIMIT)}" velocity="{finite(velocity, PLACEHOLDER_LIMIT)}"{acceleration}/>'
    )


def _unique(name: str, taken: AbstractSet[str | None]) -> str:
    out, k = name, 0
    while out in taken:
        out, k = f"{name}_{k}", k + 1
    return out


def _comment(text: str) -> str:
    return text.replace("--", "- -")


def _chart_joint(
    joints: tuple[Joint, ...], bodies: tuple[Body, ...], i: int, name: str, parent: str, origin, eps
) -> list[str]:
    """The lines of the ``planar`` or ``floating`` joint of the intact chart whose first joint
    is ``joints[i]``, and of its child link."""
    kind = joints[i].chart or ""
    n = len(CHARTS[kind])
    body = bodies[i + n - 1]
    chain = ", ".join(j.name for j in joints[i : i + n])
    out = [
        f'  <joint name={quoteattr(name)} type="{kind}">',
        f"    <!-- casadi-manip models it as the joints {_comment(chain)} (docs/mobile.md) -->",
        f"    <parent link={quoteattr(parent)}/>",
        f"    <child link={quoteattr(body.name)}/>",
        f"    {_origin(origin)}",
    ]
    if kind == "planar":
        out.append(f'    <axis xyz="{_vec(joints[i + 2].axis)}"/>')
    return [
        *out,
        "  </joint>",
        f"  <link name={quoteattr(body.name)}>",
        *_inertial(body, eps, "    "),
        "  </link>",
    ]


def to_urdf(robot, regularize: float | None = None) -> str:
    """URDF text of a robot tree: its joints, bodies and tool.

    Parameters
    ----------
    robot : Robot or MobileManipulator
        A :class:`~casadi_manip.model.robot.Robot` (or any object with its ``joints``,
        ``bodies``, ``tool`` and, optionally, ``name``, ``base`` and ``gravity``), or
        a :class:`~casadi_manip.MobileManipulator`, whose rigid-body tree
        ``robot.robot`` is written.
    regularize : float, optional
        ``None`` (default): the exact inertia tensors.  A number ``eps`` [kg m^2]:
        every body's rotational inertia about its centre of mass is replaced by
        ``regularize_inertia(inertia, eps)``: principal moments below ``eps`` are
        raised by ``eps``, then the smaller moments are raised until the two smaller
        sum to the largest plus ``eps`` (exactly as :func:`regularize_inertia` says),
        principal axes, masses and centres of mass unchanged.  MuJoCo needs it for
        tensors such as the paper's ``diag(0, 0, I)`` (a link turned about z only),
        a rod or a point mass; it does not help a massless moving body, which MuJoCo
        refuses too.

    Returns
    -------
    str
        The URDF document.  The root link is ``world`` (``world_0``, ... if a body
        is so named) and carries ``robot.base``, composed into the placements of the
        joints on the base (the file has no base placement).  Joint ``i`` moves link
        ``bodies[i].name``; the tool is a fixed child link ``robot.tool.name`` (no
        extra link if the tool is a body's own frame, with that body's name).  Joint
        coordinates are ``urdf_coordinate_scale(robot) * q``, each joint's armature
        ``armature / scale^2`` is in ``<casadi_manip:armature>``, its ``damping / scale^2``
        and ``friction / |scale|`` in ``<dynamics damping friction>`` (where either is not
        zero; Pinocchio's ``model.damping`` and ``model.friction``, MuJoCo's ``damping``
        and ``frictionloss``) and its ``torque_offset / scale`` in
        ``<casadi_manip:offset>``, a mimic joint has its
        ``<mimic>`` (in URDF coordinates: multiplier ``k s / s_master``, offset ``c s``;
        Pinocchio reads it with ``mimic=True``), infinite limits are
        written as :data:`PLACEHOLDER_LIMIT` (so a continuous joint is written as a
        revolute one with limits ``-/+ 1e4``, and a model built from the file has
        ``nq == nv``), and gravity is in a comment (module docstring).  An intact chart of
        a planar or floating joint (``Joint.chart``; module docstring) is written as that
        one joint, any other chain of 1-DoF joints as it is.  For a robot
        with ``scale = 1`` everywhere, ``parse_urdf(to_urdf(robot))`` has the same
        dynamics, to rounding, and ``parse_urdf(text, tool=robot.tool.name)`` its tool
        (``tool=list(robot.tool_names)`` its tools: each is written, as one fixed link).

    Raises
    ------
    ValueError
        If ``robot`` is neither a robot nor a ``MobileManipulator``, is a
        ``MobileManipulator`` variant that is not a rigid-body tree (``"paper"``,
        ``"eq39"``), has two bodies of the same name (or a tool named like a body
        other than its own), or if ``regularize`` is not ``None`` or a positive number.
    """
    robot = _as_robot(robot)
    joints, bodies, first_tool = _tree(robot)
    eps = None if regularize is None else _check_eps(regularize)
    name = str(getattr(robot, "name", None) or "robot")
    base = getattr(robot, "base", None)
    base = np.eye(4) if base is None else np.asarray(base, dtype=float)
    gravity = getattr(robot, "gravity", None)

    link_names = [b.name for b in bodies]
    duplicated = sorted({n for n in link_names if link_names.count(n) > 1})
    if duplicated:
        raise ValueError(f"bodies {_quoted(duplicated)} appear twice: URDF link names must be unique")
    # (tool, its fixed joint, its link) of each tool that is not its body's own frame
    tool_frames: list[tuple[Tool, str, str]] = []
    charts = _charts(joints, bodies, _tools(robot, first_tool))
    written = {k for i in charts for k in range(i + 1, i + len(CHARTS[joints[i].chart or ""]))}
    taken = {j.name for j in joints} | set(charts.values())
    for tool in _tools(robot, first_tool):
        at_body = tool.joint >= 0 and bodies[tool.joint].name == tool.name
        if at_body and np.allclose(tool.placement, np.eye(4), rtol=0, atol=1e-15):
            continue  # the tool frame is its body's frame: that link is the tool
        if tool.name in link_names:
            raise ValueError(f"the tool {tool.name!r} is named like a body but is not that body's frame")
        tool_joint = _unique(f"{tool.name}_joint", taken)
        taken.add(tool_joint)
        tool_frames.append((tool, tool_joint, tool.name))
    root = _unique("world", set(link_names) | {link for _, _, link in tool_frames})

    scaled = [j for j in joints if j.scale != 1.0]
    out = [
        '<?xml version="1.0"?>',
        f"<!-- Generated by casadi_manip.model.urdf.to_urdf from the robot {_comment(name)}.",
        "     Not expressible in URDF:",
    ]
    if gravity is not None:
        out.append(f"     gravity {_vec(np.asarray(gravity, dtype=float).ravel())} m/s^2 (world frame);")
    if scaled:
        out.append(
            f"     the transmissions of {_comment(_quoted(j.name for j in scaled))}: the URDF coordinate"
            " is x = scale*q;"
        )
    out += [
        "     the armature (rotor inertia, in URDF coordinates) in <casadi_manip:armature>,",
        "     a torque offset in <casadi_manip:offset>.",
        f"     Infinite joint limits are written as {_num(PLACEHOLDER_LIMIT)}."
        + (f" Inertias regularized with eps = {_num(eps)} kg m^2." if eps is not None else ""),
        "-->",
        f'<robot name={quoteattr(name)} xmlns:casadi_manip="{NAMESPACE}"'
        + (f' xmlns:drake="{DRAKE_NAMESPACE}"' if any(math.isfinite(j.acceleration) for j in joints) else "")
        + ">",
        f"  <link name={quoteattr(root)}/>",
    ]
    for i, (joint, body) in enumerate(zip(joints, bodies, strict=False)):
        parent = root if joint.parent < 0 else bodies[joint.parent].name
        origin = base @ joint.origin if joint.parent < 0 else joint.origin
        if i in written:
            continue  # with its chart's first joint
        if i in charts:
            out += _chart_joint(joints, bodies, i, charts[i], parent, origin, eps)
            continue
        out += [
            f'  <joint name={quoteattr(joint.name)} type="{joint.kind}">',
            f"    <parent link={quoteattr(parent)}/>",
            f"    <child link={quoteattr(body.name)}/>",
            f"    {_origin(origin)}",
            f'    <axis xyz="{_vec(joint.axis)}"/>',
            f"    {_limit(joint)}",
        ]
        if joint.scale != 1.0:
            out.append(f"    <!-- x = {_num(joint.scale)} * q -->")
        if joint.mimic is not None:  # q = k q_master + c, in URDF coordinates x = s q
            master, k, c = joints[joint.mimic.joint], joint.mimic.multiplier, joint.mimic.offset
            out.append(
                f"    <mimic joint={quoteattr(master.name)} multiplier="
                f'"{_num(k * joint.scale / master.scale)}" offset="{_num(c * joint.scale)}"/>'
            )
        if joint.damping != 0.0 or joint.friction != 0.0:
            out.append(
                f'    <dynamics damping="{_num(joint.damping / joint.scale**2)}" '
                f'friction="{_num(joint.friction / abs(joint.scale))}"/>'
            )
        if joint.armature != 0.0:
            out.append(f'    <casadi_manip:armature value="{_num(joint.armature / joint.scale**2)}"/>')
        if joint.torque_offset != 0.0:
            out.append(f'    <casadi_manip:offset value="{_num(joint.torque_offset / joint.scale)}"/>')
        out += [
            "  </joint>",
            f"  <link name={quoteattr(body.name)}>",
            *_inertial(body, eps, "    "),
            "  </link>",
        ]
    for tool, tool_joint, tool_link in tool_frames:
        parent = root if tool.joint < 0 else bodies[tool.joint].name
        placement = base @ tool.placement if tool.joint < 0 else tool.placement
        out += [
            "  <!-- The tool frame, where the external wrench acts. -->",
            f'  <joint name={quoteattr(tool_joint)} type="fixed">',
            f"    <parent link={quoteattr(parent)}/>",
            f"    <child link={quoteattr(tool_link)}/>",
            f"    {_origin(placement)}",
            "  </joint>",
            f"  <link name={quoteattr(tool_link)}/>",
        ]
    out += ["</robot>", ""]
    return "\n".join(out)
