"""The arm's bodies: each cylinder's geometry and each link's mass properties.

Both plants (the recursive one here and `jaxarm.oracle`) build on these.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._arm import Arm


class CylinderGeometry(NamedTuple):
    """Per-cylinder geometry in its link's frame.

    Attributes:
        length: (K,) axis lengths, m.
        axis: (K, 3) unit axis directions.
        area: (K,) cross-section areas, m^2.
        volume: (K,) volumes, m^3.
    """

    length: jax.Array
    axis: jax.Array
    area: jax.Array
    volume: jax.Array


def cylinder_geometry(arm: Arm) -> CylinderGeometry:
    span = arm.cylinder_end - arm.cylinder_start
    length = jnp.linalg.norm(span, axis=-1)
    area = jnp.pi * arm.cylinder_diameter**2 / 4
    return CylinderGeometry(length, span / length[:, None], area, area * length)


class LinkInertia(NamedTuple):
    """Mass properties of the n links, each in its own frame.

    Attributes:
        mass: (n,) kg.
        com: (n, 3) centre of mass, m.
        inertia: (n, 3, 3) inertia tensor about the centre of mass, kg m^2.
    """

    mass: jax.Array
    com: jax.Array
    inertia: jax.Array


def _link_sum(arm: Arm, per_cylinder: jax.Array) -> jax.Array:
    """Sums a per-cylinder quantity over the cylinders of each link."""
    onehot = link_onehot(arm)  # (n, K), static
    return jnp.tensordot(jnp.asarray(onehot, per_cylinder.dtype), per_cylinder, axes=1)


def link_onehot(arm: Arm) -> np.ndarray:
    """(n, K) static: 1 where cylinder k is on link l."""
    onehot = np.zeros((arm.num_joints, len(arm.cylinder_link)))
    onehot[np.asarray(arm.cylinder_link, dtype=int), np.arange(len(arm.cylinder_link))] = 1.0
    return onehot


def link_inertia(arm: Arm) -> LinkInertia:
    """Mass, centre of mass and inertia of each link: the arm's own where given
    (`Arm.link_mass` ...), else those of its solid cylinders."""
    if arm.has_inertials:
        return LinkInertia(arm.link_mass, arm.link_com, arm.link_inertia)
    geo = cylinder_geometry(arm)
    mass_k = arm.link_density * geo.volume
    com_k = 0.5 * (arm.cylinder_start + arm.cylinder_end)
    radius2 = (arm.cylinder_diameter / 2) ** 2
    eye = jnp.eye(3, dtype=arm.dtype)
    outer = geo.axis[:, :, None] * geo.axis[:, None, :]
    transverse = (3 * radius2 + geo.length**2) / 12
    inertia_k = mass_k[:, None, None] * (
        transverse[:, None, None] * (eye - outer) + (radius2 / 2)[:, None, None] * outer
    )
    mass = _link_sum(arm, mass_k)
    com = _link_sum(arm, mass_k[:, None] * com_k) / mass[:, None]
    offset = com_k - com[np.asarray(arm.cylinder_link)]  # parallel-axis shift
    shift = mass_k[:, None, None] * (
        jnp.sum(offset**2, -1)[:, None, None] * eye - offset[:, :, None] * offset[:, None, :]
    )
    return LinkInertia(mass, com, _link_sum(arm, inertia_k + shift))
