"""URDF export: the same links, inertias and cylinders the simulator uses."""

from __future__ import annotations

import math

import numpy as np

from ._arm import NUM_JOINTS, Arm
from ._bodies import cylinder_geometry, link_inertia

PEDESTAL_DIAMETER = 0.4  # m, visual only: the pedestal is fixed to the base


def _rpy(rot: np.ndarray) -> tuple[float, float, float]:
    """Roll-pitch-yaw (URDF's fixed-axis XYZ) of a rotation matrix."""
    pitch = math.asin(-max(-1.0, min(1.0, rot[2, 0])))
    if abs(math.cos(pitch)) > 1e-9:
        roll = math.atan2(rot[2, 1], rot[2, 2])
        yaw = math.atan2(rot[1, 0], rot[0, 0])
    else:  # gimbal lock: put everything in yaw
        roll = 0.0
        yaw = math.atan2(-rot[0, 1], rot[1, 1])
    return roll, pitch, yaw


def _z_to(direction: np.ndarray) -> np.ndarray:
    """A rotation taking the z axis onto the unit vector `direction`."""
    z = direction / np.linalg.norm(direction)
    helper = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def _origin(xyz, rpy=(0.0, 0.0, 0.0)) -> str:
    f = lambda v: " ".join(f"{float(c):.17g}" for c in v)
    return f'<origin xyz="{f(xyz)}" rpy="{f(rpy)}"/>'


def to_urdf(arm: Arm, name: str = "jaxarm") -> str:
    """The arm as URDF text.

    Every link carries its inertial block (mass, centre of mass, full inertia
    tensor about it) and its cylinders as both collision and visual geometry,
    exactly the cylinders the strip theory integrates over. Joint i's fixed
    transform is the modified D-H RotX(α) TransX(a) TransZ(d); it turns about z.

    Args:
        arm: the arm (its concrete values are written).
        name: robot name.

    Returns:
        URDF XML text.
    """
    dh = np.asarray(arm.dh, dtype=float)
    inertia = link_inertia(arm)
    mass, com, tensor = (np.asarray(x, dtype=float) for x in inertia)
    if not (np.all(np.isfinite(mass)) and np.all(mass > 0) and np.all(np.isfinite(tensor))):
        raise ValueError(
            "the arm's link masses or inertias are not finite and positive (masses "
            f"{np.array2string(mass, precision=3)} kg): its link diameters or densities "
            "are out of any physical range"
        )
    geo = cylinder_geometry(arm)
    lengths = np.asarray(geo.length, dtype=float)
    start = np.asarray(arm.cylinder_start, dtype=float)
    end = np.asarray(arm.cylinder_end, dtype=float)
    diameter = np.asarray(arm.cylinder_diameter, dtype=float)
    pedestal = float(dh[0, 2])
    lines = [
        '<?xml version="1.0"?>',
        f'<robot name="{name}">',
        '  <link name="base">',
        "    <visual>",
        f"      {_origin((0, 0, pedestal / 2))}",
        f'      <geometry><cylinder radius="{PEDESTAL_DIAMETER / 2}" length="{pedestal}"/>'
        "</geometry>",
        "    </visual>",
        "  </link>",
    ]
    for i in range(NUM_JOINTS):
        alpha, a, d = dh[i]
        parent = "base" if i == 0 else f"link{i}"
        lines += [
            f'  <joint name="joint{i + 1}" type="revolute">',
            f'    <parent link="{parent}"/>',
            f'    <child link="link{i + 1}"/>',
            f"    {_origin((a, -d * math.sin(alpha), d * math.cos(alpha)), (alpha, 0, 0))}",
            '    <axis xyz="0 0 1"/>',
            '    <limit lower="-6.2832" upper="6.2832" effort="1e6" velocity="10"/>',
            "  </joint>",
        ]
        t = tensor[i]
        lines += [
            f'  <link name="link{i + 1}">',
            "    <inertial>",
            f"      {_origin(com[i])}",
            f'      <mass value="{mass[i]:.17g}"/>',
            f'      <inertia ixx="{t[0, 0]:.17g}" ixy="{t[0, 1]:.17g}" ixz="{t[0, 2]:.17g}" '
            f'iyy="{t[1, 1]:.17g}" iyz="{t[1, 2]:.17g}" izz="{t[2, 2]:.17g}"/>',
            "    </inertial>",
        ]
        for k, link in enumerate(arm.cylinder_link):
            if link != i:
                continue
            origin = _origin(0.5 * (start[k] + end[k]), _rpy(_z_to(end[k] - start[k])))
            shape = (
                f'<geometry><cylinder radius="{diameter[k] / 2:.17g}" '
                f'length="{lengths[k]:.17g}"/></geometry>'
            )
            for tag in ("collision", "visual"):
                lines += [f"    <{tag}>", f"      {origin}", f"      {shape}", f"    </{tag}>"]
        lines.append("  </link>")
    lines.append("</robot>")
    return "\n".join(lines) + "\n"
