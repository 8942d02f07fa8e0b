"""The arm as a pytree: joint placements, link bodies and the water it moves in.

A serial chain of n revolute joints. Joint i's frame, at q_i = 0, sits at a fixed
placement (rotation and origin) in frame i-1 (frame 0 is the base), and the joint
turns frame i about its own z axis. The paper's modified D-H rows are one way to
write such placements (`dh_placements`); a URDF's joint origins and axes are another
(`jaxarm.load_urdf`). `make_arm` builds an arm, its fields checked by `_arm_checks`;
`paper_arm` is the paper's.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from ..base._dtypes import float_dtype
from ..base._enums import AddedMassModel, parse
from ._arm_checks import (
    _check_cylinders,
    _check_inertials,
    _check_moving_inertia,
    _check_rotations,
    _current_arrays,
    _current_profile,
    _field,
    _flooded,
    _joint_limits,
    _joint_names,
    _link_indices,
    _num_joints,
    _per_cylinder_shape,
)
from ._dh import _member_cylinders, dh_placements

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


_VARIATION_FIELDS = ("current_time_constant", "current_bandwidth", "current_draws")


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
    arrays.update(_current_arrays(current_speed, current_heading, current_profile,
                                  current_variation, current_time_constant, current_bandwidth,
                                  current_draws, current_seed, current_modes))  # fmt: skip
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


# Table 1 of the paper: (alpha_{i-1} [deg], a_{i-1} [m], d_i [m]).
PAPER_DH_TABLE = (
    (0.0, 0.0, 1.195),
    (90.0, 0.0, 0.0),
    (0.0, 5.0, 0.7),
    (90.0, 0.0, 6.4),
    (-90.0, 0.0, -0.7),
    (-90.0, 0.0, -0.995),
)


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
