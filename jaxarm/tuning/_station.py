"""Tuning on the arm's vehicle: the station keeper's gains beside the arm's.

A tune config whose variants ride on a vehicle (`[vehicle]` in the variants config) may
name the station keeper's gains among those it tunes: "station_kp", "station_ki" and
"station_kd", each the PID's (6,) vector of one term, per axis. Each is a positive gain
like the arm's (`scale · softplus(raw)`, every axis its own raw parameter), and the loss is
the same: the tool's world error, the arm's peak torque and chattering, so the station
keeper is tuned for what it is for, the tool on its path. Tuning both sets at once tunes
both controllers of the loop against each other.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..control._cases import Gains
from ..control._station_keeping import PIDGains

STATION_GAINS = {"station_kp": "kp", "station_ki": "ki", "station_kd": "kd"}  # -> PIDGains


class VehicleGains(NamedTuple):
    """What tuning on a vehicle gives: the arm controller's `Gains` and the station
    keeper's `PIDGains`."""

    arm: Gains
    station: PIDGains


def start_value(name: str, gains: Gains, station: PIDGains | None):
    """A tunable's starting value: the arm's gain, or the station keeper's term."""
    if name in STATION_GAINS:
        if station is None:
            raise ValueError(f"{name} tunes a vehicle's station keeper, and there is no vehicle")
        return getattr(station, STATION_GAINS[name])
    return getattr(gains, name)


def value_of(name: str, gains) -> np.ndarray:
    """A tunable's value in a `Gains` or a `VehicleGains`, as NumPy."""
    if isinstance(gains, VehicleGains):
        return np.asarray(start_value(name, gains.arm, gains.station))
    return np.asarray(getattr(gains, name))


def raw_to_station(raw: dict, base: PIDGains | None, scales: dict | None = None):
    """`base` with the tuned station terms of `raw` (scale · softplus(raw)); `base` itself
    when none is tuned (or None: no vehicle)."""
    updates = {}
    for name, field in STATION_GAINS.items():
        if name in raw:
            scale = 1.0 if scales is None else scales[name]
            updates[field] = jnp.broadcast_to(scale * jax.nn.softplus(raw[name]),
                                              jnp.shape(getattr(base, field)))  # fmt: skip
    return base if base is None or not updates else base._replace(**updates)


def station_dict(station: PIDGains) -> dict:
    """The station keeper's gains as plain lists (for JSON)."""
    return {field: np.asarray(value).tolist() for field, value in station._asdict().items()}
