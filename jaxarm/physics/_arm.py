"""The arm as a pytree: D-H table, link cylinders and the water it moves in."""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from ..base._dtypes import float_dtype
from ..base._enums import AddedMassModel, parse

NUM_JOINTS = 6

# Defaults for what the paper leaves out; each is a named parameter of `paper_arm`.
DEFAULT_LINK_DIAMETER = 0.2  # m, every member a solid cylinder of this diameter
DEFAULT_HUB_LENGTH = 0.3  # m, link 1: a hub coaxial with joint 1 (no length in Table 1)
DEFAULT_END_EFFECTOR_LENGTH = 0.3  # m, link 6: a tool cylinder along -z6
DEFAULT_QUADRATURE_POINTS = 8  # Gauss-Legendre points per cylinder


@dataclasses.dataclass(frozen=True)
class Arm:
    """A serial arm in water: static structure plus traced parameters.

    Array fields are pytree leaves (vmap and differentiate them); `cylinder_link`
    and `quadrature_points` are static structure that may drive Python branches.

    Attributes:
        dh: (6, 3) modified (Craig) D-H rows `(alpha_{i-1}, a_{i-1}, d_i)`, rad and m.
        cylinder_start: (K, 3) start of each cylinder's axis, in its link's frame, m.
        cylinder_end: (K, 3) end of each cylinder's axis, in its link's frame, m.
        cylinder_diameter: (K,) cylinder diameters, m.
        link_density: () density of the solid links, kg/m^3.
        fluid_density: () density of the water, kg/m^3.
        drag_coefficient: () Morison drag coefficient C_D.
        added_mass_coefficient: () Morison added-mass coefficient C_M.
        gravity: () gravitational acceleration along -z of the base, m/s^2.
        cylinder_link: static, (K,) index 0..5 of the link that carries each cylinder.
        quadrature_points: static, Gauss-Legendre points per cylinder for strip theory.
        added_mass_model: static, "lagrangian" (default) or "morison": how the
            added mass enters, see `added_mass_velocity_torque`.
    """

    dh: jax.Array
    cylinder_start: jax.Array
    cylinder_end: jax.Array
    cylinder_diameter: jax.Array
    link_density: jax.Array
    fluid_density: jax.Array
    drag_coefficient: jax.Array
    added_mass_coefficient: jax.Array
    gravity: jax.Array
    cylinder_link: tuple[int, ...] = dataclasses.field(metadata=dict(static=True))
    quadrature_points: int = dataclasses.field(metadata=dict(static=True))
    added_mass_model: str = dataclasses.field(metadata=dict(static=True))

    @property
    def dtype(self) -> jnp.dtype:
        return self.dh.dtype

    def replace(self, **changes) -> Arm:
        """A copy with some fields changed (checked like a new arm)."""
        return make_arm(**{**_fields(self), **changes})


jax.tree_util.register_dataclass(Arm)  # leaves and static fields from the field metadata


def _fields(arm: Arm) -> dict:
    return {f.name: getattr(arm, f.name) for f in dataclasses.fields(arm)}


def _is_concrete(x) -> bool:
    return not isinstance(x, jax.core.Tracer)


def make_arm(
    *,
    dh,
    cylinder_start,
    cylinder_end,
    cylinder_diameter,
    cylinder_link,
    link_density=2700.0,
    fluid_density=1025.9,
    drag_coefficient=1.05,
    added_mass_coefficient=0.8,
    gravity=9.81,
    quadrature_points: int = DEFAULT_QUADRATURE_POINTS,
    added_mass_model: str = "lagrangian",
    dtype=None,
) -> Arm:
    """Builds an `Arm`, checking every field.

    Args:
        dh: (6, 3) modified D-H rows `(alpha_{i-1}, a_{i-1}, d_i)`.
        cylinder_start, cylinder_end: (K, 3) axis end points in the link frames.
        cylinder_diameter: (K,) diameters.
        cylinder_link: K link indices in 0..5; every link needs at least one
            cylinder, or the mass matrix is singular.
        link_density, fluid_density, drag_coefficient, added_mass_coefficient,
            gravity: scalars, see `Arm`.
        quadrature_points: Gauss-Legendre points per cylinder (>= 1).
        added_mass_model: "lagrangian" (energy-consistent, default) or "morison".
        dtype: float dtype of every array; default: JAX's default float.

    Returns:
        The arm.

    Raises:
        ValueError: naming the field that has the wrong shape, a NaN, or a
            non-positive value where a positive one is needed.
    """
    dtype = float_dtype(dtype, "Arm dtype")
    cylinder_link = _link_indices(cylinder_link)
    if isinstance(quadrature_points, bool) or not isinstance(quadrature_points, int | np.integer):
        raise ValueError(f"Arm.quadrature_points must be an integer, got {quadrature_points!r}")
    k = len(cylinder_link)
    arrays = dict(
        dh=(dh, (NUM_JOINTS, 3)),
        cylinder_start=(cylinder_start, (k, 3)),
        cylinder_end=(cylinder_end, (k, 3)),
        cylinder_diameter=(cylinder_diameter, (k,)),
        link_density=(link_density, ()),
        fluid_density=(fluid_density, ()),
        drag_coefficient=(drag_coefficient, ()),
        added_mass_coefficient=(added_mass_coefficient, ()),
        gravity=(gravity, ()),
    )
    out = {name: _field(name, value, shape, dtype) for name, (value, shape) in arrays.items()}
    _check_cylinders(out["cylinder_start"], out["cylinder_end"], cylinder_link)
    if int(quadrature_points) < 1:
        raise ValueError(f"Arm.quadrature_points must be >= 1, got {quadrature_points}")
    added_mass_model = parse(AddedMassModel, added_mass_model, "Arm.added_mass_model")
    return Arm(
        **out,
        cylinder_link=cylinder_link,
        quadrature_points=int(quadrature_points),
        added_mass_model=added_mass_model,
    )


# Table 1 of the paper: (alpha_{i-1} [deg], a_{i-1} [m], d_i [m]).
PAPER_DH_TABLE = (
    (0.0, 0.0, 1.195),
    (90.0, 0.0, 0.0),
    (0.0, 5.0, 0.7),
    (90.0, 0.0, 6.4),
    (-90.0, 0.0, -0.7),
    (-90.0, 0.0, -0.995),
)


def _member_cylinders(dh_deg) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """The members along the offsets between consecutive joint origins.

    The offset from origin i to origin i+1 (a_i along x_i, then d_{i+1} along
    z_{i+1}) is fixed in link i's frame, so it is a member of link i.
    """
    cylinders = []
    for row in range(1, NUM_JOINTS):  # row r spans origin r -> r+1, fixed in link r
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


def paper_arm(
    *,
    link_diameter: float = DEFAULT_LINK_DIAMETER,
    hub_length: float = DEFAULT_HUB_LENGTH,
    end_effector_length: float = DEFAULT_END_EFFECTOR_LENGTH,
    quadrature_points: int = DEFAULT_QUADRATURE_POINTS,
    dtype=None,
    **water,
) -> Arm:
    """The 6-DOF underwater manipulator of the paper (Table 1, Section 4).

    The members lie along the offsets between consecutive joint origins: link 2
    the 5.0 m upper arm and its 0.7 m offset, link 3 the 6.4 m forearm, links 4
    and 5 the 0.7 m and 0.995 m wrist members. Links 1 and 6 have no length in
    Table 1; they get a hub coaxial with joint 1 and a tool cylinder along -z6
    (continuing the wrist), so that every link has mass and M(q) is positive
    definite. The pedestal below joint 1 is fixed to the base and plays no part.

    Args:
        link_diameter: diameter of every cylinder, m (not in the paper).
        hub_length: length of link 1's hub, centred on joint 1's origin, m.
        end_effector_length: length of link 6's tool cylinder, m.
        quadrature_points: Gauss-Legendre points per cylinder.
        dtype: float dtype of the arrays.
        **water: overrides of `make_arm`'s scalars (fluid_density, ...).

    Returns:
        The arm.
    """
    cylinders = [(0, np.array([0, 0, -hub_length / 2]), np.array([0, 0, hub_length / 2]))]
    cylinders += _member_cylinders(PAPER_DH_TABLE)
    cylinders.append((5, np.zeros(3), np.array([0.0, 0.0, -end_effector_length])))
    dh = np.array(PAPER_DH_TABLE)
    dh[:, 0] = np.radians(dh[:, 0])
    return make_arm(
        dh=dh,
        cylinder_start=np.stack([c[1] for c in cylinders]),
        cylinder_end=np.stack([c[2] for c in cylinders]),
        cylinder_diameter=np.full(len(cylinders), link_diameter),
        cylinder_link=[c[0] for c in cylinders],
        quadrature_points=quadrature_points,
        dtype=dtype,
        **water,
    )


def _link_indices(cylinder_link) -> tuple[int, ...]:
    """The cylinders' link indices as ints, or ValueError."""
    links = np.asarray(cylinder_link).ravel()
    if not (
        np.issubdtype(links.dtype, np.integer) or (links.size and np.all(links == np.round(links)))
    ):
        raise ValueError(f"Arm.cylinder_link must be link indices 0..5, got {cylinder_link!r}")
    return tuple(int(i) for i in links)


_POSITIVE_FIELDS = ("cylinder_diameter", "link_density", "fluid_density")
_NON_NEGATIVE_FIELDS = ("drag_coefficient", "added_mass_coefficient", "gravity")


def _field(name: str, value, shape: tuple, dtype) -> jax.Array:
    """Field `name` as an array of `shape` and `dtype`; concrete values are checked finite
    and, where the field needs it, positive or non-negative (traced ones pass as they are)."""
    given = np.asarray(value) if _is_concrete(value) else value
    if not (np.issubdtype(given.dtype, np.integer) or np.issubdtype(given.dtype, np.floating)):
        raise ValueError(f"Arm.{name} must be real numbers, got dtype {given.dtype}")
    value = jnp.asarray(value, dtype=dtype)
    if value.shape != shape:
        raise ValueError(f"Arm.{name} must have shape {shape}, got {value.shape}")
    if _is_concrete(value):
        v = np.asarray(value)
        if not np.all(np.isfinite(v)):
            raise ValueError(f"Arm.{name} contains NaN or inf: {v}")
        if name in _POSITIVE_FIELDS and np.any(v <= 0):
            raise ValueError(f"Arm.{name} must be positive, got {v}")
        if name in _NON_NEGATIVE_FIELDS and v < 0:
            raise ValueError(f"Arm.{name} must be non-negative, got {v}")
    return value


def _check_cylinders(start, end, cylinder_link: tuple[int, ...]) -> None:
    """Every cylinder has a length and a link, and every link has a cylinder."""
    if _is_concrete(start):
        lengths = np.linalg.norm(np.asarray(end) - np.asarray(start), axis=-1)
        if np.any(lengths <= 0):
            bad = [i for i, n in enumerate(lengths) if n <= 0]
            raise ValueError(f"Arm cylinders {bad} have non-positive length")
    if any(i < 0 or i >= NUM_JOINTS for i in cylinder_link):
        raise ValueError(f"Arm.cylinder_link entries must be in 0..5, got {cylinder_link}")
    missing = sorted(set(range(NUM_JOINTS)) - set(cylinder_link))
    if missing:
        raise ValueError(
            f"Arm.cylinder_link: links {[i + 1 for i in missing]} carry no cylinder, "
            "so they have no mass and the mass matrix is singular"
        )
