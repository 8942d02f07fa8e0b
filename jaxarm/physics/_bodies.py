"""The arm's bodies: each cylinder's geometry and each link's mass properties.

Both plants (the recursive one here and `jaxarm.oracle`) build on these.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._arm import Arm


def check_cylinders(cylinders, where: str = "cylinders") -> None:
    """Raises ValueError, in one line naming the link and the body, unless `cylinders`
    is what `load_urdf` takes: None, or URDF link name -> a list (or tuple) of
    `Cylinder`s, each with a start and an end of 3 finite numbers, a positive finite
    diameter, coefficients None or finite and non-negative, and `flooded` a bool.

    A lone `Cylinder` where a list is expected is refused by name: it is a tuple too,
    and read as one its numbers would be taken for cylinders.
    """
    from ._urdf import Cylinder  # _urdf builds on this module

    if cylinders is None:
        return
    if not isinstance(cylinders, Mapping):
        raise ValueError(
            f"{where} must map URDF link names to lists of Cylinder, got {cylinders!r}"
        )
    for link, bodies in cylinders.items():
        at = f"{where}[{link!r}]"
        if isinstance(bodies, Cylinder):
            raise ValueError(f"{at} must be a list of Cylinder, got one Cylinder: write [it]")
        if not isinstance(bodies, list | tuple):
            raise ValueError(f"{at} must be a list of Cylinder, got {bodies!r}")
        for i, body in enumerate(bodies):
            if not isinstance(body, Cylinder):
                raise ValueError(f"{at}[{i}] must be a Cylinder, got {body!r}")
            for name in ("start", "end"):
                _finite(f"{at}[{i}].{name}", getattr(body, name), (3,), "3 finite numbers")
            diameter = _finite(f"{at}[{i}].diameter", body.diameter, (), "a number")
            if not diameter > 0:
                raise ValueError(f"{at}[{i}].diameter must be positive, got {body.diameter!r}")
            for name in ("drag_coefficient", "added_mass_coefficient"):
                value = getattr(body, name)
                if value is not None and not _finite(f"{at}[{i}].{name}", value, (),
                                                     "None or a number") >= 0:  # fmt: skip
                    raise ValueError(f"{at}[{i}].{name} must be non-negative, got {value!r}")
            if not isinstance(body.flooded, bool | np.bool_):
                raise ValueError(f"{at}[{i}].flooded must be True or False, got {body.flooded!r}")


def _finite(where: str, x, shape: tuple, what: str) -> np.ndarray | float:
    """`x` as finite numbers of `shape`, or ValueError naming `where`."""
    try:
        value = None if isinstance(x, str | bytes | bool) else np.asarray(x, float)
    except (TypeError, ValueError):
        value = None
    if value is None or value.shape != shape or not np.all(np.isfinite(value)):
        raise ValueError(f"{where} must be {what}, got {x!r}")
    return float(value) if shape == () else value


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


def link_inertia(arm: Arm, *, entrained: bool = True) -> LinkInertia:
    """Mass, centre of mass and inertia of each link: the arm's own where given
    (`Arm.link_mass` ...), else those of its solid cylinders; with `entrained`, plus
    the water inside its flooded cylinders (`Arm.cylinder_flooded`), which moves with it.
    """
    flooded = np.asarray(arm.cylinder_flooded, bool)
    geo = cylinder_geometry(arm)
    with_water = entrained and bool(flooded.any())
    if arm.has_inertials and not with_water:
        return LinkInertia(arm.link_mass, arm.link_com, arm.link_inertia)
    water = arm.fluid_density * jnp.asarray(flooded, arm.dtype) if with_water else 0.0
    density = water if arm.has_inertials else arm.link_density + water
    mass_k = density * geo.volume
    com_k = 0.5 * (arm.cylinder_start + arm.cylinder_end)
    radius2 = (arm.cylinder_diameter / 2) ** 2
    eye = jnp.eye(3, dtype=arm.dtype)
    outer = geo.axis[:, :, None] * geo.axis[:, None, :]
    transverse = (3 * radius2 + geo.length**2) / 12
    inertia_k = mass_k[:, None, None] * (
        transverse[:, None, None] * (eye - outer) + (radius2 / 2)[:, None, None] * outer
    )
    links = np.asarray(arm.cylinder_link, dtype=int)
    mass = _link_sum(arm, mass_k)
    first = _link_sum(arm, mass_k[:, None] * com_k)
    if arm.has_inertials:  # the given bodies, then the water inside them
        mass = mass + arm.link_mass
        first = first + arm.link_mass[:, None] * arm.link_com
    # A massless link (a frame in given inertials, with no water in it) keeps its com.
    com = first / jnp.where(mass > 0, mass, 1.0)[:, None]
    if arm.has_inertials:
        com = jnp.where((mass > 0)[:, None], com, arm.link_com)
    inertia = _link_sum(arm, inertia_k + _parallel_axis(mass_k, com_k - com[links], eye))
    if arm.has_inertials:
        inertia = inertia + arm.link_inertia
        inertia = inertia + _parallel_axis(arm.link_mass, arm.link_com - com, eye)
    return LinkInertia(mass, com, inertia)


def _parallel_axis(mass: jax.Array, offset: jax.Array, eye: jax.Array) -> jax.Array:
    """(..., 3, 3) m (|d|² 1 - d dᵀ): a body's inertia moved by d off its centre of mass."""
    return mass[:, None, None] * (
        jnp.sum(offset**2, -1)[:, None, None] * eye - offset[:, :, None] * offset[:, None, :]
    )
