"""What a run of the arm on its vehicle reports (`_uvms_loop`): its records, and its metrics,
the fixed-base loop's (`Metrics`, accumulated record by record by `_metrics`, on the tool's
world error) and the vehicle's beside them.

The metrics are the fixed-base arm's, field for field, so that every study reads both loops
alike (a sweep's tables, its divergence confirmation, a worst-case metric): E_t is the RMS
of the tool's world distance to its path, E_f the force estimate's error, the peak torque
and TV(τ) the arm's. The vehicle adds its largest distance from its start, its largest tilt
from level, and how often its allocation saturated.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from ..control._station_keeping import safe_norm
from ._metrics import Metrics

# The vehicle's columns of a study's tables: (column, `UvmsMetrics` field, unit).
VEHICLE_COLUMNS = (
    ("tool_error_max", "tool_error_max", "m"),
    ("vehicle_offset_max", "vehicle_offset_max", "m"),
    ("vehicle_tilt_max", "vehicle_tilt_max", "rad"),
    ("saturation_fraction", "saturation_fraction", ""),
)


class UvmsRecords(NamedTuple):
    """Per record instant: time, tool (3, world), desired (3), vehicle position (3),
    quaternion (4), thrust (k), the arm's torque (n), F_ext (3, world) and its estimate F̂."""

    time: jax.Array
    tool: jax.Array
    desired: jax.Array
    vehicle_position: jax.Array
    quaternion: jax.Array
    thrust: jax.Array
    tau: jax.Array
    f_ext: jax.Array
    f_hat: jax.Array

    @property
    def position(self) -> jax.Array:
        """The tool's world position, under `Records`' name (the plots read either)."""
        return self.tool


# The fixed-base loop's fields, then the vehicle's: one flat record, as a study stores it.
_FIELDS = (*Metrics._fields, "tool_error_max", "vehicle_offset_max", "vehicle_tilt_max",
           "saturation_fraction")  # fmt: skip


class UvmsMetrics(NamedTuple("UvmsMetricsFields", [(name, jax.Array) for name in _FIELDS])):
    """A run's figures over its record instants, t = 0 included: the fixed-base loop's
    `Metrics` fields (e_x ... integration_limit, on the tool's world error; see `Metrics`),
    then the tool error's largest value (m), the vehicle's largest distance from its start
    (m) and tilt from level (rad), and the fraction of records whose allocation saturated.
    `diverged` also counts a vehicle state that went NaN or inf."""

    __slots__ = ()

    @property
    def tool_error_rms(self) -> jax.Array:
        """The tool's world error, RMS over the records (E_t), m."""
        return self.e_t

    @property
    def arm(self) -> Metrics:
        """The fixed-base loop's `Metrics` of this run."""
        return Metrics(*self[: len(Metrics._fields)])


class VehicleAccumulator(NamedTuple):
    """The vehicle's running extremes: largest distance from the start (m), largest tilt
    (rad), records whose allocation saturated, and whether its state stayed finite."""

    offset: jax.Array
    tilt: jax.Array
    saturated: jax.Array
    finite: jax.Array


def vehicle_start(zero: jax.Array) -> VehicleAccumulator:
    return VehicleAccumulator(zero, zero, zero, jnp.isfinite(zero) | True)


def tilt(quaternion: jax.Array) -> jax.Array:
    """() the angle between the body's z axis and the world's, rad (roll and pitch, not
    yaw): 2 atan2(|(q_x, q_y)|, |(q_z, q_w)|), R_zz = cos of it."""
    return 2.0 * jnp.arctan2(safe_norm(quaternion[:2]), safe_norm(quaternion[2:]))


def vehicle_accumulate(acc: VehicleAccumulator, position, quaternion, saturated):
    finite = jnp.all(jnp.isfinite(position)) & jnp.all(jnp.isfinite(quaternion))
    return VehicleAccumulator(
        offset=jnp.maximum(acc.offset, safe_norm(position)),
        tilt=jnp.maximum(acc.tilt, tilt(quaternion)),
        saturated=acc.saturated + saturated.astype(acc.saturated.dtype),
        finite=acc.finite & finite,
    )


def uvms_metrics(arm: Metrics, max_error, vehicle: VehicleAccumulator, count: int):
    """The run's `UvmsMetrics` from the arm's finished `Metrics`, its largest tool error and
    the vehicle's accumulator over `count` records."""
    return UvmsMetrics(
        *arm._replace(diverged=arm.diverged | ~vehicle.finite),
        tool_error_max=max_error,
        vehicle_offset_max=vehicle.offset,
        vehicle_tilt_max=vehicle.tilt,
        saturation_fraction=vehicle.saturated / count,
    )


class UvmsRollout(NamedTuple):
    """`simulate_uvms`'s records (None unless `config.sim.record`) and metrics."""

    records: UvmsRecords | None
    metrics: UvmsMetrics
