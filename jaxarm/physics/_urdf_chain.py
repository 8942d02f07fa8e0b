"""A URDF's tree as the arm's chain, for `_urdf.load_urdf`: the joints from the base link
to the tip link (`_chain`), and the bodies of rigidly joined links moved into one frame
(`_moved`) and merged into one (`_combined`)."""

from __future__ import annotations

import numpy as np

from ._urdf_read import Mass, Robot


def _moved(body: Mass, pose: np.ndarray) -> Mass:
    """`body` (in some frame F) in the frame where F sits at `pose`."""
    rot = pose[:3, :3]
    return Mass(body.mass, rot @ body.com + pose[:3, 3], rot @ body.inertia @ rot.T)


def _combined(bodies: list[Mass]) -> Mass:
    """One body of several rigidly joined (same frame): parallel-axis theorem."""
    mass = sum(b.mass for b in bodies)
    if mass <= 0:
        return Mass(0.0, np.zeros(3), sum((b.inertia for b in bodies), np.zeros((3, 3))))
    com = sum(b.mass * b.com for b in bodies) / mass
    inertia = np.zeros((3, 3))
    for b in bodies:
        d = b.com - com
        inertia += b.inertia + b.mass * (d @ d * np.eye(3) - np.outer(d, d))
    return Mass(mass, com, inertia)


def _chain(robot: Robot, base: str | None, tip: str | None):
    """The joints from the base link to the tip link, in order (`read_robot` made the
    joints a forest: each link has one parent joint at most, and no cycle)."""
    by_child = {j.child: j for j in robot.joints.values()}
    children: dict[str, list[str]] = {}
    for j in robot.joints.values():
        children.setdefault(j.parent, []).append(j.child)
    roots = sorted(link for link in robot.links if link not in by_child)
    if base is None:
        if len(roots) != 1:
            raise ValueError(f"URDF has {len(roots)} root links {roots}: name the base link")
        base = roots[0]
    for name, role in ((base, "base"), (tip, "tip")):
        if name is not None and name not in robot.links:
            raise ValueError(f"URDF has no link {name!r} (the {role} named)")
    if tip is None:
        tip, link = base, base
        while children.get(link):
            if len(children[link]) > 1:
                raise ValueError(
                    f"URDF is a tree (link {link!r} has children {sorted(children[link])}): "
                    "name the tip link"
                )
            link = tip = children[link][0]
    path, link = [], tip
    while link != base:
        if link not in by_child:
            raise ValueError(f"URDF link {tip!r} does not hang from the base link {base!r}")
        path.append(by_child[link])
        link = by_child[link].parent
    return base, tip, path[::-1]
