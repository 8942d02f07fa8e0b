"""Modified (Craig) D-H rows: the joint placements they give (`dh_placements`), and the
members along the offsets between consecutive joint origins (the paper's arm's links)."""

from __future__ import annotations

import math

import numpy as np


def dh_placements(dh) -> tuple[np.ndarray, np.ndarray]:
    """Joint placements from modified (Craig) D-H rows.

    Row i, `(alpha_{i-1}, a_{i-1}, d_i)` in rad and m, places frame i at
    RotX(alpha) TransX(a) TransZ(d) in frame i-1; the joint then turns about z_i.

    Args:
        dh: (n, 3) rows.

    Returns:
        `(joint_offset, joint_rotation)`, (n, 3) and (n, 3, 3), for `make_arm`.
    """
    dh = np.asarray(dh, dtype=float)
    if dh.ndim != 2 or dh.shape[1] != 3:
        raise ValueError(f"D-H rows must have shape (n, 3), got {dh.shape}")
    alpha, a, d = dh[:, 0], dh[:, 1], dh[:, 2]
    ca, sa = np.cos(alpha), np.sin(alpha)
    zero, one = np.zeros_like(ca), np.ones_like(ca)
    offset = np.stack([a, -sa * d, ca * d], axis=-1)
    rotation = np.stack(
        [
            np.stack([one, zero, zero], axis=-1),
            np.stack([zero, ca, -sa], axis=-1),
            np.stack([zero, sa, ca], axis=-1),
        ],
        axis=-2,
    )
    return offset, rotation


def _member_cylinders(dh_deg) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """The members along the offsets between consecutive joint origins.

    The offset from origin i to origin i+1 (a_i along x_i, then d_{i+1} along
    z_{i+1}) is fixed in link i's frame, so it is a member of link i.
    """
    cylinders = []
    for row in range(1, len(dh_deg)):  # row r spans origin r -> r+1, fixed in link r
        alpha, a, d = dh_deg[row]
        alpha = math.radians(alpha)
        corner = np.array([a, 0.0, 0.0])
        z_next = np.array([0.0, -math.sin(alpha), math.cos(alpha)])
        end = corner + d * z_next
        if a != 0.0:
            cylinders.append((row - 1, np.zeros(3), corner))
        if d != 0.0:
            cylinders.append((row - 1, corner, end))
    return cylinders
