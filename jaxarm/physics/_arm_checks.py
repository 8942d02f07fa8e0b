"""`make_arm`'s checks of an arm's fields: each field's shape and values (finite, positive
where it must be) and its defaults, the current's fields, proper rotations, cylinders with
a length and a link, inertias that a body has, and that every joint moves some inertia
(the mass matrix not singular)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
import numpy as np

from ._current import (
    DEFAULT_CURRENT_BANDWIDTH,
    DEFAULT_CURRENT_MODES,
    DEFAULT_CURRENT_TIME_CONSTANT,
    current_draws,
)

if TYPE_CHECKING:
    from ._arm import Arm


def _is_concrete(x) -> bool:
    return not isinstance(x, jax.core.Tracer)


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


def _current_arrays(current_speed, current_heading, current_profile, current_variation,
                    current_time_constant, current_bandwidth, current_draws, current_seed,
                    current_modes) -> dict:  # fmt: skip
    """The current's fields as `make_arm` checks them, (value, shape) by name, their
    defaults filled in: none in still water (current_speed None)."""
    arrays = {}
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
    return arrays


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
    from ._bodies import link_inertia  # here: _bodies builds on _arm, which builds on this module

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
