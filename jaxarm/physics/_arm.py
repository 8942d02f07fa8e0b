"""The arm as a pytree: joint placements, link bodies and the water it moves in.

A serial chain of n revolute joints. Joint i's frame, at q_i = 0, sits at a fixed
placement (rotation and origin) in frame i-1 (frame 0 is the base), and the joint
turns frame i about its own z axis. The paper's modified D-H rows are one way to
write such placements (`dh_placements`); a URDF's joint origins and axes are another
(`jaxarm.load_urdf`).
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from ..base._dtypes import float_dtype
from ..base._enums import AddedMassModel, parse
from ._current import (
    DEFAULT_CURRENT_BANDWIDTH,
    DEFAULT_CURRENT_MODES,
    DEFAULT_CURRENT_TIME_CONSTANT,
    current_draws,
)

PAPER_NUM_JOINTS = 6  # the paper's arm; any other arm has its own `Arm.num_joints`

# Defaults for what the paper leaves out; each is a named parameter of `paper_arm`.
DEFAULT_LINK_DIAMETER = 0.2  # m, every member a solid cylinder of this diameter
DEFAULT_HUB_LENGTH = 0.3  # m, link 1: a hub coaxial with joint 1 (no length in Table 1)
DEFAULT_END_EFFECTOR_LENGTH = 0.3  # m, link 6: a tool cylinder along -z6
DEFAULT_QUADRATURE_POINTS = 8  # Gauss-Legendre points per cylinder
DEFAULT_DRAG_COEFFICIENT = 1.05  # the paper's C_D (Section 4)
DEFAULT_ADDED_MASS_COEFFICIENT = 0.8  # the paper's C_M (Section 4)


@dataclasses.dataclass(frozen=True)
class Arm:
    """A serial arm in water: static structure plus traced parameters.

    Array fields are pytree leaves (vmap and differentiate them); `cylinder_link`
    and `quadrature_points` are static structure that may drive Python branches.

    Attributes:
        joint_offset: (n, 3) origin of joint frame i in frame i-1 (frame 0: the base), m.
        joint_rotation: (n, 3, 3) axes of joint frame i at q_i = 0 in frame i-1; the
            joint turns frame i about its own z axis.
        cylinder_start: (K, 3) start of each cylinder's axis, in its link's frame, m.
        cylinder_end: (K, 3) end of each cylinder's axis, in its link's frame, m.
        cylinder_diameter: (K,) cylinder diameters, m.
        link_density: () density of the solid links, kg/m^3 (used only where the
            link inertias come from the cylinders).
        fluid_density: () density of the water, kg/m^3.
        drag_coefficient: () or (K,) drag coefficient C_D, one for every cylinder or
            one each.
        added_mass_coefficient: () or (K,) added-mass coefficient C_M (the fluid's
            mass moving with the normal motion, in units of the displaced mass),
            likewise.
        gravity: () gravitational acceleration along -z of the base, m/s^2.
        link_mass: (n,) link masses, kg, or None: the links are the solid cylinders
            they carry (`link_density`).
        link_com: (n, 3) centres of mass in the link frames, m, or None (as link_mass).
        link_inertia: (n, 3, 3) inertia tensors about the centres of mass in the link
            frames, kg m^2, or None (as link_mass).
        tool_offset: (3,) the end effector's origin in the last link's frame, m.
        tool_rotation: (3, 3) the end effector's axes in the last link's frame.
        current_speed: () speed of a horizontal water current, m/s, or None: still
            water (no current modelled; a zero speed is a current of speed zero).
        current_heading: () its direction in the base frame's x-y plane, from x
            towards y, rad (None exactly when current_speed is).
        current_variation: () σ, the standard deviation of the current's speed about
            current_speed as it varies in time (a first-order Gauss-Markov process, see
            `jaxarm.physics._current`), m/s, or None: a steady current. The four
            current_variation fields are None together.
        current_time_constant: () τ, the variation's correlation time, s.
        current_bandwidth: () ω_c, the fastest frequency in the variation, rad/s.
        current_draws: (2, J) the realization: quantiles of the J frequencies and
            the phases (`current_draws(seed)`), numbers in [0, 1).
        cylinder_link: static, (K,) index 0..n-1 of the link that carries each cylinder.
        quadrature_points: static, Gauss-Legendre points per cylinder for strip theory.
        added_mass_model: static, "lagrangian" (default) or "morison": how the
            added mass enters, see `added_mass_velocity_torque`.
        joint_names: static, n names (URDF's, or "joint1".."jointn").
        joint_limits: static, n (lower, upper) angle limits, rad (kept from a URDF
            and written back by `to_urdf`; the simulator does not enforce them).
        current_profile: static, None for a current uniform in depth, or
            ((z, factor), ...) with z increasing: the current at height z (base frame)
            is factor(z) times the current, linear between the knots and constant
            beyond them.
        cylinder_flooded: static, (K,) True for a flooded cylinder: the water inside
            moves with its link (its mass and inertia are added to the link's, a solid
            cylinder of water, thin walls assumed), and, as for a solid one, the
            outer volume's buoyancy, drag and added mass act on it.
    """

    joint_offset: jax.Array
    joint_rotation: jax.Array
    cylinder_start: jax.Array
    cylinder_end: jax.Array
    cylinder_diameter: jax.Array
    link_density: jax.Array
    fluid_density: jax.Array
    drag_coefficient: jax.Array
    added_mass_coefficient: jax.Array
    gravity: jax.Array
    link_mass: jax.Array | None
    link_com: jax.Array | None
    link_inertia: jax.Array | None
    tool_offset: jax.Array
    tool_rotation: jax.Array
    current_speed: jax.Array | None
    current_heading: jax.Array | None
    current_variation: jax.Array | None
    current_time_constant: jax.Array | None
    current_bandwidth: jax.Array | None
    current_draws: jax.Array | None
    cylinder_link: tuple[int, ...] = dataclasses.field(metadata=dict(static=True))
    quadrature_points: int = dataclasses.field(metadata=dict(static=True))
    added_mass_model: str = dataclasses.field(metadata=dict(static=True))
    joint_names: tuple[str, ...] = dataclasses.field(metadata=dict(static=True))
    joint_limits: tuple[tuple[float, float], ...] = dataclasses.field(metadata=dict(static=True))
    current_profile: tuple[tuple[float, float], ...] | None = dataclasses.field(
        metadata=dict(static=True)
    )
    cylinder_flooded: tuple[bool, ...] = dataclasses.field(metadata=dict(static=True))

    @property
    def dtype(self) -> jnp.dtype:
        return self.joint_offset.dtype

    @property
    def num_joints(self) -> int:
        """n, the number of joints (and of moving links)."""
        return len(self.joint_names)

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """Leading axes of a stacked batch of arms; () for one arm."""
        return tuple(self.joint_offset.shape[:-2])

    @property
    def current_velocity(self) -> jax.Array | None:
        """(3,) the current's velocity in the base frame (at a profile factor of 1), or
        None in still water."""
        if self.current_speed is None:
            return None
        h = self.current_heading
        zero = jnp.zeros_like(h)
        return self.current_speed * jnp.stack([jnp.cos(h), jnp.sin(h), zero])

    @property
    def has_inertials(self) -> bool:
        """True where the link inertias are given (`link_mass` ...), not the cylinders'."""
        return self.link_mass is not None

    def replace(self, **changes) -> Arm:
        """A copy with some fields changed (checked like a new arm); `make_arm`'s
        current_seed and current_modes draw a new realization of a varying current.
        Setting current_speed (or current_variation) to None drops what depends on it."""
        fields = _fields(self)
        if "current_speed" in changes and changes["current_speed"] is None:
            changes.setdefault("current_heading", None)
            changes.setdefault("current_variation", None)
        if "current_variation" in changes and changes["current_variation"] is None:
            for name in _VARIATION_FIELDS:
                changes.setdefault(name, None)
        if "current_seed" in changes or "current_modes" in changes:
            fields["current_draws"] = None
        return make_arm(**{**fields, **changes})


jax.tree_util.register_dataclass(Arm)  # leaves and static fields from the field metadata


def _fields(arm: Arm) -> dict:
    return {f.name: getattr(arm, f.name) for f in dataclasses.fields(arm)}


def _is_concrete(x) -> bool:
    return not isinstance(x, jax.core.Tracer)


def make_arm(
    *,
    joint_offset,
    joint_rotation,
    cylinder_start,
    cylinder_end,
    cylinder_diameter,
    cylinder_link,
    link_density=2700.0,
    fluid_density=1025.9,
    drag_coefficient=DEFAULT_DRAG_COEFFICIENT,
    added_mass_coefficient=DEFAULT_ADDED_MASS_COEFFICIENT,
    gravity=9.81,
    link_mass=None,
    link_com=None,
    link_inertia=None,
    tool_offset=(0.0, 0.0, 0.0),
    tool_rotation=None,
    current_speed=None,
    current_heading=None,
    current_profile=None,
    current_variation=None,
    current_time_constant=None,
    current_bandwidth=None,
    current_draws=None,
    current_seed=None,
    current_modes=None,
    cylinder_flooded=None,
    quadrature_points: int = DEFAULT_QUADRATURE_POINTS,
    added_mass_model: str = "lagrangian",
    joint_names=None,
    joint_limits=None,
    dtype=None,
) -> Arm:
    """Builds an `Arm`, checking every field.

    Args:
        joint_offset: (n, 3) origin of joint frame i in frame i-1.
        joint_rotation: (n, 3, 3) rotation of joint frame i (at q_i = 0) in frame
            i-1; each a proper rotation. `dh_placements` gives both from D-H rows.
        cylinder_start, cylinder_end: (K, 3) axis end points in the link frames.
        cylinder_diameter: (K,) diameters.
        cylinder_link: K link indices in 0..n-1. Without given inertials every link
            needs at least one cylinder, or the mass matrix is singular.
        link_density, fluid_density, gravity: scalars, see `Arm`.
        drag_coefficient, added_mass_coefficient: a scalar for every cylinder, or
            K values, one per cylinder.
        link_mass, link_com, link_inertia: the links' mass properties, all three
            or none (default: the solid cylinders').
        tool_offset, tool_rotation: the end effector's pose in the last link's frame
            (default: its origin and axes).
        current_speed, current_heading, current_profile: a horizontal current (see
            `Arm`); default still water. A heading alone is refused; a speed alone
            flows along x.
        current_variation, current_time_constant, current_bandwidth: a current whose
            speed varies in time (see `Arm`); default steady. The time constant
            defaults to 20 s and the bandwidth to 1 rad/s where a variation is given.
        current_draws: its realization, (2, J); default drawn from current_seed.
        current_seed: the realization's seed (default 0); current_modes: J (default 32).
        cylinder_flooded: K booleans (default: every cylinder solid).
        quadrature_points: Gauss-Legendre points per cylinder (>= 1).
        added_mass_model: "lagrangian" (energy-consistent, default) or "morison".
        joint_names: n names; default "joint1".."jointn".
        joint_limits: n (lower, upper) pairs, rad; default (-2π, 2π) each.
        dtype: float dtype of every array; default: JAX's default float.

    Returns:
        The arm.

    Raises:
        ValueError: naming the field that has the wrong shape, a NaN, or a
            non-positive value where a positive one is needed; given inertias that no
            body has (`link_inertia` not symmetric positive semi-definite, or principal
            moments breaking the triangle inequality); a joint that moves no mass or
            inertia, so that the mass matrix is singular (where the values are concrete:
            not under `jax.vmap` or `jax.jit` of them).
    """
    dtype = float_dtype(dtype, "Arm dtype")
    n = _num_joints(joint_offset)
    cylinder_link = _link_indices(cylinder_link, n)
    if isinstance(quadrature_points, bool) or not isinstance(quadrature_points, int | np.integer):
        raise ValueError(f"Arm.quadrature_points must be an integer, got {quadrature_points!r}")
    k = len(cylinder_link)
    arrays = dict(
        joint_offset=(joint_offset, (n, 3)),
        joint_rotation=(joint_rotation, (n, 3, 3)),
        cylinder_start=(cylinder_start, (k, 3)),
        cylinder_end=(cylinder_end, (k, 3)),
        cylinder_diameter=(cylinder_diameter, (k,)),
        link_density=(link_density, ()),
        fluid_density=(fluid_density, ()),
        drag_coefficient=(drag_coefficient, _per_cylinder_shape(drag_coefficient, k)),
        added_mass_coefficient=(
            added_mass_coefficient,
            _per_cylinder_shape(added_mass_coefficient, k),
        ),
        gravity=(gravity, ()),
        tool_offset=(tool_offset, (3,)),
        tool_rotation=(np.eye(3) if tool_rotation is None else tool_rotation, (3, 3)),
    )
    inertials = dict(link_mass=(n,), link_com=(n, 3), link_inertia=(n, 3, 3))
    values = (link_mass, link_com, link_inertia)
    given = {name: v for name, v in zip(inertials, values, strict=True) if v is not None}
    if given and len(given) < 3:
        missing = ", ".join(sorted(set(inertials) - set(given)))
        raise ValueError(f"Arm: {', '.join(given)} given without {missing}: give all three or none")
    arrays.update({name: (value, inertials[name]) for name, value in given.items()})
    if current_speed is None and current_heading is not None:
        raise ValueError("Arm.current_heading given without current_speed")
    if current_speed is None and current_profile is not None:
        raise ValueError("Arm.current_profile given without current_speed")
    if current_speed is not None:
        heading = 0.0 if current_heading is None else current_heading
        arrays.update(current_speed=(current_speed, ()), current_heading=(heading, ()))
    variation = dict(current_time_constant=current_time_constant,
                     current_bandwidth=current_bandwidth, current_draws=current_draws,
                     current_seed=current_seed, current_modes=current_modes)  # fmt: skip
    if current_variation is None:
        stray = [name for name, value in variation.items() if value is not None]
        if stray:
            raise ValueError(f"Arm.{stray[0]} given without current_variation")
    else:
        if current_speed is None:
            raise ValueError("Arm.current_variation given without current_speed")
        if current_draws is None:
            current_draws = _seeded_draws(current_seed, current_modes)
        elif current_seed is not None or current_modes is not None:
            raise ValueError("Arm.current_draws given with current_seed or current_modes")
        draws_shape = np.shape(current_draws)
        if len(draws_shape) != 2 or draws_shape[0] != 2 or draws_shape[1] < 1:
            raise ValueError(f"Arm.current_draws must have shape (2, J), got {draws_shape}")
        if current_time_constant is None:
            current_time_constant = DEFAULT_CURRENT_TIME_CONSTANT
        if current_bandwidth is None:
            current_bandwidth = DEFAULT_CURRENT_BANDWIDTH
        arrays.update(
            current_variation=(current_variation, ()),
            current_time_constant=(current_time_constant, ()),
            current_bandwidth=(current_bandwidth, ()),
            current_draws=(current_draws, tuple(draws_shape)),
        )
    out = {name: _field(name, value, shape, dtype) for name, (value, shape) in arrays.items()}
    _check_rotations(out["joint_rotation"], "joint_rotation of joints")
    _check_rotations(out["tool_rotation"][None], "tool_rotation")  # one: no index named
    _check_cylinders(out["cylinder_start"], out["cylinder_end"], cylinder_link, n, bool(given))
    if given:
        _check_inertials(out["link_mass"], out["link_inertia"])
    if int(quadrature_points) < 1:
        raise ValueError(f"Arm.quadrature_points must be >= 1, got {quadrature_points}")
    added_mass_model = parse(AddedMassModel, added_mass_model, "Arm.added_mass_model")
    currents = ("current_speed", "current_heading", "current_variation", *_VARIATION_FIELDS)
    arm = Arm(
        **{name: out.get(name) for name in dict.fromkeys((*arrays, *inertials, *currents))},
        cylinder_link=cylinder_link,
        quadrature_points=int(quadrature_points),
        added_mass_model=added_mass_model,
        joint_names=_joint_names(joint_names, n),
        joint_limits=_joint_limits(joint_limits, n),
        current_profile=_current_profile(current_profile),
        cylinder_flooded=_flooded(cylinder_flooded, k),
    )
    if given:  # solid cylinders of positive size give every link a positive-definite inertia
        _check_moving_inertia(arm)
    return arm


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

    The joints are placed by Table 1's modified D-H rows (`dh_placements`). The
    members lie along the offsets between consecutive joint origins: link 2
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
    joint_offset, joint_rotation = dh_placements(dh)
    return make_arm(
        joint_offset=joint_offset,
        joint_rotation=joint_rotation,
        cylinder_start=np.stack([c[1] for c in cylinders]),
        cylinder_end=np.stack([c[2] for c in cylinders]),
        cylinder_diameter=np.full(len(cylinders), link_diameter),
        cylinder_link=[c[0] for c in cylinders],
        quadrature_points=quadrature_points,
        dtype=dtype,
        **water,
    )


def _num_joints(joint_offset) -> int:
    shape = np.shape(joint_offset)
    if len(shape) != 2 or shape[1] != 3 or shape[0] < 1:
        raise ValueError(f"Arm.joint_offset must have shape (n, 3) with n >= 1, got {shape}")
    return int(shape[0])


def _joint_names(names, n: int) -> tuple[str, ...]:
    if names is None:
        return tuple(f"joint{i + 1}" for i in range(n))
    names = tuple(str(x) for x in names)
    if len(names) != n or len(set(names)) != n:
        raise ValueError(f"Arm.joint_names must be {n} distinct names, got {names}")
    return names


def _joint_limits(limits, n: int) -> tuple[tuple[float, float], ...]:
    if limits is None:
        return ((-2 * math.pi, 2 * math.pi),) * n
    pairs = np.asarray(limits, dtype=float)
    if pairs.shape != (n, 2) or np.any(np.isnan(pairs)) or np.any(pairs[:, 0] > pairs[:, 1]):
        raise ValueError(f"Arm.joint_limits must be {n} (lower, upper) pairs, got {limits!r}")
    return tuple((float(lo), float(hi)) for lo, hi in pairs)


def _current_profile(profile) -> tuple[tuple[float, float], ...] | None:
    if profile is None:
        return None
    knots = np.asarray(profile, dtype=float)
    if (
        knots.ndim != 2
        or knots.shape[1] != 2
        or len(knots) < 1
        or not np.all(np.isfinite(knots))
        or np.any(np.diff(knots[:, 0]) <= 0)
    ):
        raise ValueError(
            "Arm.current_profile must be (z, factor) pairs of finite numbers with z "
            f"increasing, got {profile!r}"
        )
    return tuple((float(z), float(f)) for z, f in knots)


_VARIATION_FIELDS = ("current_time_constant", "current_bandwidth", "current_draws")


def _seeded_draws(seed, modes) -> np.ndarray:
    """`current_draws(seed, modes)` with make_arm's defaults (seed 0, 32 modes), checked."""
    seed = 0 if seed is None else seed
    modes = DEFAULT_CURRENT_MODES if modes is None else modes
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"Arm.current_seed must be a non-negative integer, got {seed!r}")
    if isinstance(modes, bool) or not isinstance(modes, int | np.integer) or modes < 1:
        raise ValueError(f"Arm.current_modes must be a positive integer, got {modes!r}")
    return current_draws(int(seed), int(modes))


def _per_cylinder_shape(value, k: int) -> tuple[int, ...]:
    """() for one value for every cylinder, else (K,): one per cylinder."""
    return () if np.ndim(value) == 0 else (k,)


def _flooded(flooded, k: int) -> tuple[bool, ...]:
    if flooded is None:
        return (False,) * k
    values = tuple(flooded) if isinstance(flooded, list | tuple | np.ndarray) else None
    if (
        values is None
        or len(values) != k
        or not all(isinstance(x, bool | np.bool_) for x in values)
    ):
        raise ValueError(
            f"Arm.cylinder_flooded must be {k} booleans, one per cylinder, got {flooded!r}"
        )
    return tuple(bool(x) for x in values)


def _link_indices(cylinder_link, n: int) -> tuple[int, ...]:
    """The cylinders' link indices as ints, or ValueError."""
    links = np.asarray(cylinder_link).ravel()
    if links.size and not (
        np.issubdtype(links.dtype, np.integer) or np.all(links == np.round(links))
    ):
        raise ValueError(
            f"Arm.cylinder_link must be link indices 0..{n - 1}, got {cylinder_link!r}"
        )
    return tuple(int(i) for i in links)


_POSITIVE_FIELDS = (
    "cylinder_diameter",
    "link_density",
    "fluid_density",
    "current_time_constant",
    "current_bandwidth",
)
_NON_NEGATIVE_FIELDS = (
    "drag_coefficient",
    "added_mass_coefficient",
    "gravity",
    "link_mass",
    "current_speed",
    "current_variation",
)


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
        if name in _NON_NEGATIVE_FIELDS and np.any(v < 0):
            raise ValueError(f"Arm.{name} must be non-negative, got {v}")
        if name == "current_draws" and np.any((v < 0) | (v >= 1)):
            raise ValueError("Arm.current_draws must be numbers in [0, 1)")
    return value


def improper_rotations(rotation) -> list[int]:
    """1-based indices of the (K, 3, 3) matrices that are not proper rotations:
    RᵀR = 1 and det R = +1, to 1e-6."""
    r = np.asarray(rotation, dtype=float)
    error = np.abs(np.swapaxes(r, -1, -2) @ r - np.eye(3)).max(axis=(-1, -2))
    return [int(i) + 1 for i in np.flatnonzero((error > 1e-6) | (np.linalg.det(r) < 0))]


def _check_rotations(rotation, what: str) -> None:
    """Each rotation (..., 3, 3) is proper (`improper_rotations`)."""
    if not _is_concrete(rotation):
        return
    bad = improper_rotations(rotation)
    if bad:
        raise ValueError(
            f"Arm.{what}{'' if what == 'tool_rotation' else f' {bad}'} is not a proper rotation"
        )


def _check_cylinders(start, end, cylinder_link: tuple[int, ...], n: int, inertials: bool) -> None:
    """Every cylinder has a length and a link; without given inertials, every link has one."""
    if _is_concrete(start):
        lengths = np.linalg.norm(np.asarray(end) - np.asarray(start), axis=-1)
        if np.any(lengths <= 0):
            bad = [i for i, x in enumerate(lengths) if x <= 0]
            raise ValueError(f"Arm cylinders {bad} have non-positive length")
    if any(i < 0 or i >= n for i in cylinder_link):
        raise ValueError(f"Arm.cylinder_link entries must be in 0..{n - 1}, got {cylinder_link}")
    missing = sorted(set(range(n)) - set(cylinder_link))
    if missing and not inertials:
        raise ValueError(
            f"Arm.cylinder_link: links {[i + 1 for i in missing]} carry no cylinder, "
            "so they have no mass and the mass matrix is singular"
        )


# Principal moments a <= b <= c of a body satisfy c <= a + b; given values (a URDF's,
# printed to a few digits) may break it by their rounding: this much of a + b + c passes.
TRIANGLE_TOLERANCE = 1e-6

# A joint whose pivot in the mass matrix (below) is at most this much of the matrix's
# largest entry moves no inertia: M is singular to float64 rounding.
SINGULAR_PIVOT = 1e-12


def _check_inertials(mass, inertia) -> None:
    """Given inertia tensors are symmetric, positive semi-definite, and a body's: their
    principal moments each at most the sum of the other two (`TRIANGLE_TOLERANCE`)."""
    if not _is_concrete(inertia):
        return
    tensor = np.asarray(inertia, dtype=float)
    scale = np.maximum(np.abs(tensor).max(axis=(-1, -2)), 1e-300)
    asym = np.abs(tensor - np.swapaxes(tensor, -1, -2)).max(axis=(-1, -2)) / scale
    moments = np.linalg.eigvalsh(0.5 * (tensor + np.swapaxes(tensor, -1, -2)))
    bad = [int(i) + 1 for i in np.flatnonzero((asym > 1e-9) | (moments[:, 0] < -1e-9 * scale))]
    if bad:
        raise ValueError(f"Arm.link_inertia of links {bad} is not symmetric positive semi-definite")
    a, b, c = np.maximum(moments, 0.0).T
    bad = [int(i) + 1 for i in np.flatnonzero(c - (a + b) > TRIANGLE_TOLERANCE * (a + b + c))]
    if bad:
        raise ValueError(
            f"Arm.link_inertia of links {bad}: the principal moments break the triangle "
            "inequality (each at most the sum of the other two): no body has them"
        )


def _check_moving_inertia(arm: Arm) -> None:
    """Every joint moves some inertia: M(q) is positive definite at q = 0 and at one
    generic configuration. A massless link is fine where the links beyond it give its
    joint inertia; a massless last link, or one whose mass sits on its own axis with no
    inertia about it, makes M singular, and the simulation runs into NaN."""
    if any(not _is_concrete(x) for x in jax.tree_util.tree_leaves(arm)):
        return  # under vmap or jit of the parameters: nothing concrete to check
    from ._bodies import link_inertia  # here: _bodies builds on this module

    mass, com, inertia = (np.asarray(x, dtype=float) for x in link_inertia(arm))  # with water
    offset = np.asarray(arm.joint_offset, dtype=float)
    rotation = np.asarray(arm.joint_rotation, dtype=float)
    n = arm.num_joints
    for q, at in ((np.zeros(n), "q = 0"), (0.5 + 0.7 * np.arange(n), "a generic q")):
        matrix = _rigid_mass_matrix(offset, rotation, mass, com, inertia, q)
        joint = _first_singular_joint(matrix)
        if joint is not None:
            raise ValueError(
                f"Arm: joint {arm.joint_names[joint]!r} moves no inertia at {at}: link "
                f"{joint + 1} and those beyond it have no mass or inertia about its axis "
                "that the joints beyond do not take up, so the mass matrix is singular; "
                "give them mass and an inertia"
            )


def _rigid_mass_matrix(offset, rotation, mass, com, inertia, q) -> np.ndarray:
    """(n, n) M(q) of the links' bodies, in NumPy: sum of m Jvᵀ Jv + Jωᵀ I Jω."""
    n = len(q)
    pose_r, pose_p = np.eye(3), np.zeros(3)
    axes, origins, centres, tensors = [], [], [], []
    for i in range(n):
        c, s = np.cos(q[i]), np.sin(q[i])
        pose_p = pose_p + pose_r @ offset[i]
        pose_r = pose_r @ rotation[i] @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        axes.append(pose_r[:, 2])
        origins.append(pose_p)
        centres.append(pose_p + pose_r @ com[i])
        tensors.append(pose_r @ inertia[i] @ pose_r.T)
    matrix = np.zeros((n, n))
    for j in range(n):
        linear = np.zeros((3, n))
        angular = np.zeros((3, n))
        for k in range(j + 1):
            linear[:, k] = np.cross(axes[k], centres[j] - origins[k])
            angular[:, k] = axes[k]
        matrix += mass[j] * linear.T @ linear + angular.T @ tensors[j] @ angular
    return matrix


def _first_singular_joint(matrix: np.ndarray) -> int | None:
    """The joint (0-based), from the tip inwards, whose pivot of M's elimination from the
    tip is not positive (the articulated inertia about its axis, ABA's d_i), or None."""
    m = np.array(matrix, dtype=float)
    tolerance = SINGULAR_PIVOT * max(float(np.abs(m).max()), 1e-300)
    for i in range(len(m) - 1, -1, -1):
        pivot = m[i, i]
        if not pivot > tolerance:
            return i
        m[:i, :i] -= np.outer(m[:i, i], m[:i, i]) / pivot
    return None
