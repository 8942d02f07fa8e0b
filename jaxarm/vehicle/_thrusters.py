"""Thrusters: the layout and its allocation matrix, weighted allocation with saturation,
and first-order thrust dynamics.

Thruster i at r_i (body frame, from CO) pushes the vehicle with t_i d_i, d_i the unit
direction of positive thrust: its wrench about CO is t_i [d_i; r_i x d_i], the i-th
column of the allocation matrix B (6 x k), so τ = B t (Fossen 2011, control allocation).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..base._dtypes import float_dtype
from ..physics import cholesky_solve
from ..physics.spatial import cross

# A direction whose norm is this close to 1 is normalised (printed values such as
# 0.7071 are unit to 4 digits); one further off is refused, zero included: a wrong
# norm is more likely a thrust or a unit put in the wrong place than a rounding.
DIRECTION_TOLERANCE = 1e-3
# Singular values of B below this much of the largest count as zero in the span check.
RANK_TOLERANCE = 1e-9
DEFAULT_TIME_CONSTANT = 0.1  # s, the first-order lag of each thruster (not from a source)
DEFAULT_DEAD_BAND = 0.0  # N, commands inside ±dead_band give no thrust

# Blue Robotics T200 at 16 V, from its technical details: 5.25 kgf forward, 4.1 kgf reverse.
T200_FORWARD_THRUST = 51.5  # N
T200_REVERSE_THRUST = 40.2  # N

_WRENCH_AXES = (
    "force along x",
    "force along y",
    "force along z",
    "torque about x",
    "torque about y",
    "torque about z",
)


class ThrusterLayout(NamedTuple):
    """k thrusters fixed to the body (build it with `make_thruster_layout`).

    Attributes:
        position: (k, 3) r_i, each thruster's point of action in the body frame, m.
        direction: (k, 3) d_i, unit: the direction of the force a positive thrust puts
            on the vehicle, body frame.
        max_thrust: (k,) the largest positive thrust, N.
        max_reverse_thrust: (k,) the magnitude of the largest negative thrust, N.
        time_constant: (k,) T_i of the first-order lag ṫ = (t_cmd - t) / T_i, s.
        dead_band: (k,) commands with |t_cmd| <= dead_band give no thrust, N.
        efficiency: (k,) the fraction of its command each thruster gives, in [0, 1]:
            1 healthy, below 1 weakened (fouled, worn), 0 failed. The plant's alone:
            the allocation and the station keeper do not know it. None: every one 1.
    """

    position: jax.Array
    direction: jax.Array
    max_thrust: jax.Array
    max_reverse_thrust: jax.Array
    time_constant: jax.Array
    dead_band: jax.Array
    efficiency: jax.Array | None = None

    @property
    def num_thrusters(self) -> int:
        return self.position.shape[-2]


def allocation_matrix(layout: ThrusterLayout) -> jax.Array:
    """(6, k) B, its columns [d_i; r_i x d_i]: τ = B t."""
    return jnp.concatenate([layout.direction, cross(layout.position, layout.direction)], -1).T


def thruster_wrench(layout: ThrusterLayout, thrust: jax.Array) -> jax.Array:
    """(6,) τ = B t, the generalized force of thrusts t (k,) on the vehicle, body axes,
    about CO."""
    return allocation_matrix(layout) @ thrust


class Allocation(NamedTuple):
    """What `allocate` gives.

    Attributes:
        thrust: (k,) the thrusts, each within [-max_reverse_thrust, max_thrust].
        saturated: (k,) True where the unconstrained thrust was out of bounds and cut.
        achieved: (6,) B thrust, the wrench the cut thrusts make (the asked one where
            nothing saturates).
    """

    thrust: jax.Array
    saturated: jax.Array
    achieved: jax.Array

    @property
    def any_saturated(self) -> jax.Array:
        """() True where any thruster saturated: the wrench was not achieved."""
        return jnp.any(self.saturated, axis=-1)


def allocate(layout: ThrusterLayout, wrench: jax.Array, weights=None) -> Allocation:
    """Thrusts for a wrench: the weighted pseudo-inverse, then saturation.

    t = B_W⁺ τ with B_W⁺ = W⁻¹ Bᵀ (B W⁻¹ Bᵀ)⁻¹ (Fossen 2011): of all t with
    B t = τ the one of least tᵀ W t, so a larger weight spares that thruster. Each
    thrust is then cut to its bounds (clipping, not a redistribution: a saturated
    allocation's achieved wrench differs from τ, which `saturated` reports).

    Args:
        layout: the thrusters (B has rank 6, as `make_thruster_layout` checks).
        wrench: (6,) τ, body axes, about CO.
        weights: (k,) positive diagonal of W, or None: all equal.
    """
    b = allocation_matrix(layout)
    if weights is None:
        inverse_weight = jnp.ones(b.shape[-1], dtype=b.dtype)
    else:
        _check_positive("allocate weights", weights)
        inverse_weight = 1.0 / jnp.asarray(weights, dtype=b.dtype)
    scaled = b * inverse_weight  # B W⁻¹
    thrust = inverse_weight * (b.T @ cholesky_solve(scaled @ b.T, wrench))
    low, high = -layout.max_reverse_thrust, layout.max_thrust
    saturated = (thrust > high) | (thrust < low)
    cut = jnp.clip(thrust, low, high)
    return Allocation(thrust=cut, saturated=saturated, achieved=b @ cut)


def thrust_rate(
    commanded, actual, time_constant, dead_band=DEFAULT_DEAD_BAND, efficiency=None
) -> jax.Array:
    """ṫ = (η t_cmd - t) / T, each thruster's thrust following its command with a
    first-order lag (the motor and propeller spinning up); (k,) or any shape that
    broadcasts.

    A command inside ±dead_band is taken as zero (an ESC that does not start the motor
    for small commands); outside it the thruster follows the command itself, times its
    efficiency η (`ThrusterLayout.efficiency`; None: 1). Default 0: no dead band. The
    solver calls this as the rate of the thrust states; saturation is `allocate`'s.
    """
    commanded = jnp.asarray(commanded)
    effective = jnp.where(jnp.abs(commanded) > dead_band, commanded, 0.0)
    if efficiency is not None:
        effective = efficiency * effective
    return (effective - actual) / time_constant


def make_thruster_layout(
    *,
    position,
    direction,
    max_thrust,
    max_reverse_thrust=None,
    time_constant=DEFAULT_TIME_CONSTANT,
    dead_band=DEFAULT_DEAD_BAND,
    efficiency=1.0,
    dtype=None,
) -> ThrusterLayout:
    """Builds a `ThrusterLayout`, checking it before anything is traced or compiled.

    Args:
        position: (k, 3) points of action, body frame, m.
        direction: (k, 3) directions of positive thrust; unit to DIRECTION_TOLERANCE
            (normalised), else refused.
        max_thrust: () or (k,) the positive bound, N, > 0.
        max_reverse_thrust: () or (k,) the negative bound's magnitude, N, >= 0; None
            (default): max_thrust, a symmetric bound.
        time_constant: () or (k,) s, > 0 (default 0.1 s).
        dead_band: () or (k,) N, >= 0 (default 0: none).
        efficiency: () or (k,) in [0, 1] (default 1: healthy; 0: failed); the plant's,
            unknown to the allocation.
        dtype: float32 or float64; default JAX's default float.

    Raises:
        ValueError: one line: a wrong shape, NaN or inf, a direction that is not a unit
            vector, a non-positive bound or time constant, or thrusters that do not span
            all six wrench directions (naming those they cannot produce), where the
            values are concrete.
    """
    dtype = float_dtype(dtype, "ThrusterLayout dtype")
    k = np.shape(position)[0] if np.ndim(position) == 2 else 0
    if np.shape(position) != (k, 3) or k < 1:
        raise ValueError(
            f"ThrusterLayout.position must have shape (k, 3), got {np.shape(position)}"
        )
    if max_reverse_thrust is None:
        max_reverse_thrust = max_thrust
    fields = dict(
        position=(position, (k, 3), None),
        direction=(direction, (k, 3), None),
        max_thrust=(max_thrust, (k,), "positive"),
        max_reverse_thrust=(max_reverse_thrust, (k,), "non-negative"),
        time_constant=(time_constant, (k,), "positive"),
        dead_band=(dead_band, (k,), "non-negative"),
        efficiency=(efficiency, (k,), "fraction"),
    )
    out = {name: _field(name, *spec, dtype) for name, spec in fields.items()}
    out["direction"] = _unit_directions(out["direction"])
    layout = ThrusterLayout(**out)
    _check_span(layout)
    return layout


def _traced(x) -> bool:
    return isinstance(x, jax.core.Tracer)


def _field(name, value, shape, sign, dtype) -> jax.Array:
    array = jnp.asarray(value, dtype=dtype)
    if array.ndim == 0 and len(shape) == 1:
        array = jnp.broadcast_to(array, shape)  # one value for every thruster
    if array.shape != shape:
        raise ValueError(f"ThrusterLayout.{name} must have shape {shape}, got {array.shape}")
    if _traced(array):
        return array
    v = np.asarray(array)
    if not np.all(np.isfinite(v)):
        raise ValueError(f"ThrusterLayout.{name} contains NaN or inf")
    if (sign == "positive" and np.any(v <= 0)) or (sign == "non-negative" and np.any(v < 0)):
        raise ValueError(f"ThrusterLayout.{name} must be {sign}, got {v}")
    if sign == "fraction" and np.any((v < 0) | (v > 1)):
        raise ValueError(f"ThrusterLayout.{name} must lie in [0, 1], got {v}")
    return array


def _unit_directions(direction: jax.Array) -> jax.Array:
    if _traced(direction):
        return direction
    norms = np.linalg.norm(np.asarray(direction, dtype=float), axis=-1)
    bad = np.flatnonzero(np.abs(norms - 1.0) > DIRECTION_TOLERANCE)
    if bad.size:
        raise ValueError(
            f"ThrusterLayout.direction of thrusters {bad.tolist()} is not a unit vector "
            f"(norms {np.round(norms[bad], 6).tolist()}): give each thrust direction as one"
        )
    return direction / jnp.asarray(norms, dtype=direction.dtype)[:, None]


def _check_span(layout: ThrusterLayout) -> None:
    """B has rank 6; otherwise name the wrench axes no thruster acts on (B's zero rows),
    and say how many independent combinations the others come in (thrusters below CO
    give surge only with pitch: the two are one combination)."""
    if any(_traced(x) for x in layout):
        return
    b = np.asarray(allocation_matrix(layout), dtype=float)
    s = np.linalg.svd(b, compute_uv=False)
    scale = max(float(s[0]), 1e-300)
    rank = int(np.sum(s > RANK_TOLERANCE * scale))
    if rank == 6:
        return
    rows = np.linalg.norm(b, axis=1) <= RANK_TOLERANCE * scale
    missing = [axis for axis, zero in zip(_WRENCH_AXES, rows, strict=True) if zero]
    others = 6 - len(missing)
    said = [f"cannot produce {', '.join(missing)}"] if missing else []
    if rank < others:
        said.append(f"give the {'other ' if missing else ''}{others} only in {rank} combinations")
    raise ValueError(
        f"ThrusterLayout: the thrusters span {rank} of the 6 wrench directions: they "
        + ", and ".join(said)
    )


def _check_positive(what: str, values) -> None:
    if _traced(values):
        return
    v = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(v)) or np.any(v <= 0):
        raise ValueError(f"{what} must be positive and finite, got {v}")


def bluerov2_heavy_thrusters(
    *,
    max_thrust=T200_REVERSE_THRUST,
    max_reverse_thrust=None,
    time_constant=DEFAULT_TIME_CONSTANT,
    dead_band=DEFAULT_DEAD_BAND,
    dtype=None,
) -> ThrusterLayout:
    """The BlueROV2 Heavy's eight T200s, in jaxarm's body frame (x forward, y left,
    z up; CO at the CG of `bluerov2_heavy`).

    Four horizontal thrusters at (±0.156, ±0.111, -0.085) m, vectored at 45° (the
    front pair pointing forward and inwards, the rear pair backward and inwards, so
    that their sum makes surge, sway and yaw), and four vertical ones at
    (±0.12, ±0.218, 0) m thrusting up. The geometry is von Benzon et al. 2022's (its
    thruster placement, in NED: the horizontal ones 85 mm below CO), as reproduced
    by re-implementations of their simulator, the same as Wu 2018's (whose
    allocation matrix has the 0.1888 m yaw arm, 0.7071 (0.156 + 0.111), and the
    0.218 and 0.12 m roll and pitch arms). Numbering: 1-4 horizontal front-right,
    front-left, rear-right, rear-left; 5-8 vertical in the same order.

    Bounds: a T200 at 16 V gives about 51.5 N forward and 40.2 N reverse
    (`T200_FORWARD_THRUST`, `T200_REVERSE_THRUST`, Blue Robotics' figures, not checked
    here). Which way a thruster's "forward" points depends on how it is mounted and
    its propeller, so the default is the symmetric, conservative ±40.2 N; pass
    max_thrust=51.5, max_reverse_thrust=40.2 for a layout whose directions are the
    thrusters' forward ones.
    """
    h = 1.0 / np.sqrt(2.0)
    position = [
        [0.156, -0.111, -0.085],
        [0.156, 0.111, -0.085],
        [-0.156, -0.111, -0.085],
        [-0.156, 0.111, -0.085],
        [0.12, -0.218, 0.0],
        [0.12, 0.218, 0.0],
        [-0.12, -0.218, 0.0],
        [-0.12, 0.218, 0.0],
    ]
    direction = [[h, h, 0.0], [h, -h, 0.0], [-h, h, 0.0], [-h, -h, 0.0]] + [[0.0, 0.0, 1.0]] * 4
    return make_thruster_layout(
        position=position,
        direction=direction,
        max_thrust=max_thrust,
        max_reverse_thrust=max_reverse_thrust,
        time_constant=time_constant,
        dead_band=dead_band,
        dtype=dtype,
    )
