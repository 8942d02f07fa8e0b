"""Reading a URDF: the file's bytes, its elements, and the checks that it is one tree.

`read_robot` gives the links and joints of a URDF that names every link once, every joint
once, and whose joints join its links into trees (each link the child of one joint at most,
no cycle); `_urdf.load_urdf` builds the arm from them. Every refusal is one line naming
the element.
"""

from __future__ import annotations

import math
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from ._arm_checks import TRIANGLE_TOLERANCE


class Cylinder(NamedTuple):
    """A hydrodynamic body of a link: a cylinder, in the URDF link's own frame.

    Attributes:
        start, end: (3,) the axis end points, m.
        diameter: m.
        drag_coefficient: its C_D, or None: the arm's (`load_urdf`'s keyword, default
            `make_arm`'s).
        added_mass_coefficient: its C_M, or None: likewise.
        flooded: True when water fills it and moves with the link (`Arm.cylinder_flooded`).
    """

    start: Sequence[float]
    end: Sequence[float]
    diameter: float
    drag_coefficient: float | None = None
    added_mass_coefficient: float | None = None
    flooded: bool = False


class Joint(NamedTuple):
    name: str
    kind: str
    parent: str
    child: str
    origin: np.ndarray  # (4, 4) child frame (at zero angle) in the parent link's frame
    axis: np.ndarray  # (3,) unit, in the joint frame
    limits: tuple[float, float]


class Mass(NamedTuple):
    mass: float
    com: np.ndarray  # (3,)
    inertia: np.ndarray  # (3, 3) about the com


class Robot(NamedTuple):
    """A URDF's links (their elements, by name) and joints (by name, in file order)."""

    links: dict[str, ET.Element]
    joints: dict[str, Joint]


def read_robot(source: str | os.PathLike) -> Robot:
    """The links and joints of a URDF (`load_urdf`'s source), checked to form trees.

    Raises:
        ValueError: one line: the file is missing, a directory, not decodable or not XML;
            a link or joint name is given twice; a joint names a link the file does not
            have; a link is the child of two joints (a closed loop); joints form a cycle.
    """
    root = _xml_root(source)
    if root.tag != "robot":
        raise ValueError(f"URDF root element is <{root.tag}>, not <robot>")
    links: dict[str, ET.Element] = {}
    for link in root.findall("link"):
        name = link.get("name")
        if not name:
            raise ValueError("URDF has a <link> without a name")
        if name in links:  # the second definition would replace the first
            raise ValueError(f"URDF has a duplicate link name {name!r}")
        links[name] = link
    joints: dict[str, Joint] = {}
    parent_joint: dict[str, Joint] = {}
    for element in root.findall("joint"):
        joint = _read_joint(element)
        if joint.name in joints:  # the second would replace the first, and orphan its child
            raise ValueError(f"URDF has a duplicate joint name {joint.name!r}")
        joints[joint.name] = joint
        for role, link in (("parent", joint.parent), ("child", joint.child)):
            if link not in links:  # a typo would cut the chain there
                raise ValueError(
                    f"URDF joint {joint.name!r}: its {role} link {link!r} is not a link of the file"
                )
        if joint.child in parent_joint:
            raise ValueError(
                f"URDF link {joint.child!r} is the child of two joints, "
                f"{parent_joint[joint.child].name!r} and {joint.name!r}: a closed loop, which "
                "jaxarm does not simulate (a URDF is a tree)"
            )
        parent_joint[joint.child] = joint
    _refuse_cycles(parent_joint)
    return Robot(links, joints)


def _refuse_cycles(parent_joint: dict[str, Joint]) -> None:
    """Walks up from every link; with one parent each, a walk that meets itself is a cycle
    (which would otherwise have no root and send the chain's walks round forever)."""
    settled: set[str] = set()
    for start in parent_joint:
        walk: dict[str, int] = {}
        link = start
        while link in parent_joint and link not in settled:
            if link in walk:
                cycle = list(walk)[walk[link] :][::-1]  # parent first
                names = " -> ".join(repr(x) for x in [*cycle, cycle[0]])
                raise ValueError(f"URDF joints form a cycle: {names} (each the parent of the next)")
            walk[link] = len(walk)
            link = parent_joint[link].parent
        settled.update(walk)


def _xml_root(source) -> ET.Element:
    """The parsed XML of URDF text or of a file. A file is parsed as bytes, so that its
    `<?xml encoding=...?>` declaration is honoured (UTF-8 where it declares none)."""
    if isinstance(source, str) and source.lstrip().startswith("<"):
        data, where = source, "URDF"
    else:
        path = os.fspath(source)
        if os.path.isdir(path):
            raise ValueError(f"URDF file {path!r} is a directory, not a file")
        if not os.path.isfile(path):
            raise ValueError(f"URDF file {path!r} does not exist")
        with open(path, "rb") as f:
            data = f.read()
        where = f"URDF file {path!r}"
    try:
        return ET.fromstring(data)
    except LookupError as err:  # the declared encoding
        raise ValueError(f"{where} declares an encoding Python does not know ({err})") from None
    except ET.ParseError as err:
        if isinstance(data, bytes) and not _declares_encoding(data):
            try:
                data.decode("utf-8")
            except UnicodeDecodeError as bad:
                raise ValueError(
                    f"{where} is not UTF-8 (byte 0x{data[bad.start]:02x} at offset {bad.start}) "
                    'and declares no other encoding (<?xml version="1.0" encoding=...?>)'
                ) from None
        raise ValueError(f"{where} is not valid XML: {err}") from None


def _declares_encoding(data: bytes) -> bool:
    return re.match(rb"\s*<\?xml[^>]*\bencoding\s*=", data) is not None


def rotation_rpy(rpy) -> np.ndarray:
    """URDF's fixed-axis XYZ roll-pitch-yaw: Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _numbers(element, attribute: str, count: int, default, where: str) -> np.ndarray:
    text = None if element is None else element.get(attribute)
    if text is None:
        return np.asarray(default, dtype=float)
    try:
        values = np.array([float(x) for x in text.split()])
    except ValueError:
        values = np.array([])
    if values.shape != (count,) or not np.all(np.isfinite(values)):
        raise ValueError(f"URDF {where}: {attribute}={text!r} is not {count} finite numbers")
    return values


def _pose(element, where: str) -> np.ndarray:
    """(4, 4) of an `<origin xyz rpy>` element (identity where absent)."""
    pose = np.eye(4)
    pose[:3, :3] = rotation_rpy(_numbers(element, "rpy", 3, (0, 0, 0), where))
    pose[:3, 3] = _numbers(element, "xyz", 3, (0, 0, 0), where)
    return pose


def _read_joint(element) -> Joint:
    name = element.get("name")
    parent, child = element.find("parent"), element.find("child")
    if not name:
        child_name = None if child is None else child.get("link")
        raise ValueError(f"URDF has a <joint> without a name (its child link {child_name!r})")
    where = f"joint {name!r}"
    if parent is None or child is None or not parent.get("link") or not child.get("link"):
        raise ValueError(f"URDF {where} lacks a parent or child link")
    axis = _numbers(element.find("axis"), "xyz", 3, (1, 0, 0), where)  # URDF's default
    kind = element.get("type", "")
    if kind in ("revolute", "continuous") and np.linalg.norm(axis) == 0:
        raise ValueError(f"URDF {where} has a zero axis")
    limit = element.find("limit")
    lower, upper = -math.inf, math.inf
    if kind == "revolute" and limit is not None:
        low = _numbers(limit, "lower", 1, (0.0,), where)[0]
        high = _numbers(limit, "upper", 1, (0.0,), where)[0]
        if low > high:  # a typo, not "no limits": it would have become a continuous joint
            raise ValueError(f"URDF {where}: its <limit> lower {low:g} is above its upper {high:g}")
        if low < high:  # equal ones (URDF's default 0, 0 where unset) bound nothing
            lower, upper = low, high
    return Joint(
        name,
        kind,
        parent.get("link"),
        child.get("link"),
        _pose(element.find("origin"), where),
        axis / max(np.linalg.norm(axis), 1e-300),
        (float(lower), float(upper)),
    )


def read_inertial(link, where: str) -> Mass | None:
    """The link's `<inertial>` (None where it has none), checked to be a body's: mass
    non-negative, inertia symmetric positive semi-definite, its principal moments each at
    most the sum of the other two (`TRIANGLE_TOLERANCE`)."""
    inertial = link.find("inertial")
    if inertial is None:
        return None
    mass = _numbers(inertial.find("mass"), "value", 1, (math.nan,), where)[0]
    if not (mass >= 0):
        raise ValueError(f"URDF {where}: <inertial> has no non-negative <mass value>")
    pose = _pose(inertial.find("origin"), where)
    tensor_element = inertial.find("inertia")
    names = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    xx, xy, xz, yy, yz, zz = (_numbers(tensor_element, n, 1, (0.0,), where)[0] for n in names)
    local = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    moments = np.linalg.eigvalsh(local)
    scale = max(float(np.abs(moments).max()), 1e-300)
    if moments[0] < -1e-9 * scale:
        raise ValueError(
            f"URDF {where}: its <inertia> is not positive semi-definite "
            f"(principal moments {np.array2string(moments, precision=4)})"
        )
    a, b, c = np.maximum(moments, 0.0)
    if c - (a + b) > TRIANGLE_TOLERANCE * (a + b + c):
        raise ValueError(
            f"URDF {where}: its principal moments of inertia "
            f"{np.array2string(moments, precision=4)} break the triangle inequality (each at "
            "most the sum of the other two): no body has them"
        )
    rot = pose[:3, :3]
    return Mass(float(mass), pose[:3, 3], rot @ local @ rot.T)


def collision_cylinders(link) -> list[Cylinder]:
    """The `<collision><cylinder>` bodies of a link, in its frame."""
    found = []
    for collision in link.findall("collision"):
        shape = collision.find("geometry/cylinder")
        if shape is None:
            continue
        where = f"link {link.get('name')!r} collision"
        radius = _numbers(shape, "radius", 1, (math.nan,), where)[0]
        length = _numbers(shape, "length", 1, (math.nan,), where)[0]
        if not (radius > 0 and length > 0):
            raise ValueError(f"URDF {where}: a cylinder needs a positive radius and length")
        pose = _pose(collision.find("origin"), where)
        half = 0.5 * length * pose[:3, 2]
        found.append(Cylinder(pose[:3, 3] - half, pose[:3, 3] + half, 2 * radius))
    return found
