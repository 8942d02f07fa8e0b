"""The vehicle a study's arm rides on: the `[vehicle]` table of a config.

    [vehicle]                      # absent: the arm on a fixed base (the paper's)
    hull = "work-class"            # or "bluerov2-heavy"; each with its own thrusters
    arm_model = "fixed-base"       # what the arm's controller knows: or "vehicle-aware"
    motion = "free"                # or "held": ideally still, the fixed-base reference
    station_keeping = true         # the vehicle's PID on its thrusters
    bandwidth = [1.5, 1.5, 1.5, 2.0, 2.0, 2.0]   # the PID's poles per axis, rad/s
    trim = true                    # centre of buoyancy moved to cancel the arm's moment
    mount_offset = [0.0, 0.0, 0.0] # frame 0 in the body frame, from CO, m
    [vehicle.hull_overrides]       # any `make_hull` field of the named hull
    mass = 4630.0
    added_mass = [1000, 1200, 3000, 200, 300, 400]   # (6,) diagonal, or (6, 6)
    [vehicle.thrusters]            # any `make_thruster_layout` field of its thrusters
    max_thrust = 12000.0

Everything is built and checked here, when the config is read (the hull's and thrusters'
own checks: a non-positive mass, an added mass that is not positive semi-definite, thrusters
that cannot produce some wrench direction), and each refusal names its key.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from ..base._enums import ArmModel, VehicleHull, VehicleMotion, parse
from ..control._station_keeping import DEFAULT_BANDWIDTH, PIDGains
from ..physics._arm import Arm
from ..sim._config import SimConfig
from ..sim._uvms_loop import UvmsConfig
from ..sim._uvms_setup import station_gains_for, trimmed_vehicle
from ..vehicle import (
    Vehicle,
    bluerov2_heavy,
    bluerov2_heavy_thrusters,
    heavy_vehicle_for_paper_arm,
    heavy_vehicle_thrusters,
    make_thruster_layout,
    make_vehicle,
)
from ._validate import unknown

VEHICLE_KEYS = ("hull", "arm_model", "motion", "station_keeping", "bandwidth", "trim",
                "mount_offset", "hull_overrides", "thrusters")  # fmt: skip
HULL_OVERRIDES = ("mass", "inertia", "added_mass", "volume", "center_of_gravity",
                  "center_of_buoyancy", "linear_damping", "quadratic_damping")  # fmt: skip
THRUSTER_OVERRIDES = ("position", "direction", "max_thrust", "max_reverse_thrust",
                      "time_constant", "dead_band", "efficiency")  # fmt: skip
_HULLS = {
    VehicleHull.WORK_CLASS: (heavy_vehicle_for_paper_arm, heavy_vehicle_thrusters),
    VehicleHull.BLUEROV2_HEAVY: (bluerov2_heavy, bluerov2_heavy_thrusters),
}


class VehicleScene(NamedTuple):
    """A study's vehicle, as its config names it (plain, hashable data).

    Attributes:
        hull: `VehicleHull`, the example hull and its thrusters.
        arm_model, motion, station_keeping: `UvmsConfig`'s.
        bandwidth: (6,) the station keeper's poles per axis, rad/s (`station_gains_for`).
        trim: move the centre of buoyancy to cancel the arm's weight moment at its start
            (`trimmed_vehicle`).
        mount_offset: (3,) the arm's frame 0 in the body frame, m.
        hull_overrides, thrusters: (field, value) pairs for `Hull.replace` and
            `make_thruster_layout`, values as nested tuples.
        thruster_count: how many thrusters the vehicle has (set when the table is read).
    """

    hull: VehicleHull = VehicleHull.WORK_CLASS
    arm_model: ArmModel = ArmModel.FIXED_BASE
    motion: VehicleMotion = VehicleMotion.FREE
    station_keeping: bool = True
    bandwidth: tuple[float, ...] = DEFAULT_BANDWIDTH
    trim: bool = True
    mount_offset: tuple[float, ...] = (0.0, 0.0, 0.0)
    hull_overrides: tuple = ()
    thrusters: tuple = ()
    thruster_count: int = 8

    def loop_config(self, sim: SimConfig) -> UvmsConfig:
        """The arm-on-vehicle loop's settings around a study's `sim`."""
        return UvmsConfig(sim=sim, arm_model=self.arm_model, vehicle_motion=self.motion,
                          station_keeping=self.station_keeping)  # fmt: skip

    def vehicle(self, arm: Arm, joints=None, trim: bool | None = None, body=None) -> Vehicle:
        """The nominal vehicle for `arm` (its water), trimmed for it at `joints` (default
        `self.trim`; the trim compiles a small program). `body`: a `FloatingBase` whose
        mass, centre of gravity and inertia replace the hull's (a URDF's root link), the
        hull's water and thrusters kept."""
        make_hull_, make_thrusters = _HULLS[self.hull]
        water = dict(fluid_density=float(arm.fluid_density), gravity=float(arm.gravity))
        hull = make_hull_(dtype=arm.dtype, **water)
        if body is not None:
            hull = hull.replace(mass=body.mass, center_of_gravity=body.com, inertia=body.inertia)
        if self.hull_overrides:
            hull = hull.replace(**{k: _array(v) for k, v in self.hull_overrides})
        thrusters = make_thrusters(dtype=arm.dtype)
        if self.thrusters:
            fields = {**{k: np.asarray(v) for k, v in thrusters._asdict().items()
                         if v is not None},
                      **{k: _array(v) for k, v in self.thrusters}}  # fmt: skip
            thrusters = make_thruster_layout(**fields, dtype=arm.dtype)
        vehicle = make_vehicle(hull, mount_offset=self.mount_offset, thrusters=thrusters)
        trim = self.trim if trim is None else trim
        return trimmed_vehicle(arm, vehicle, joints) if trim else vehicle

    def gains(self, arm: Arm, vehicle: Vehicle) -> PIDGains:
        """The station keeper's gains, designed for the nominal `vehicle` carrying `arm`."""
        return station_gains_for(arm, vehicle, self.bandwidth)

    def record(self) -> dict:
        """What decides the results, as plain JSON data."""
        return {k: (_plain(v) if k not in ("hull_overrides", "thrusters")
                    else {name: _plain(x) for name, x in v})
                for k, v in self._asdict().items() if k != "thruster_count"}  # fmt: skip


def _array(value) -> np.ndarray:
    return np.asarray(value, dtype=float)


def _plain(v):
    """A field as JSON data: an enum as its string, a flag as it is, numbers as lists."""
    if isinstance(v, str):
        return str(v)
    return v if isinstance(v, bool) else np.asarray(v).tolist()


def _frozen(value):
    """A TOML number or nested list as nested tuples (hashable), or ValueError."""
    if isinstance(value, list):
        return tuple(_frozen(v) for v in value)
    if isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    raise ValueError(f"expected numbers, got {value!r}")


def _numbers(where: str, value, size: int | None = None) -> tuple:
    try:
        out = _frozen(value)
    except ValueError:
        raise ValueError(f"{where} must be numbers, got {value!r}") from None
    if size is not None and (np.shape(out) != (size,) and np.shape(out) != ()):
        raise ValueError(f"{where} must be one number or {size}, got {value!r}")
    if not np.all(np.isfinite(np.asarray(out, float))):
        raise ValueError(f"{where} must be finite, got {value!r}")
    return out


def _overrides(where: str, table, keys) -> tuple:
    if not isinstance(table, dict):
        raise ValueError(f"{where} must be a table of {', '.join(keys)}, got {table!r}")
    unknown(f"{where}.", table, keys)
    return tuple((k, _numbers(f"{where}.{k}", v)) for k, v in table.items())


def parse_vehicle(table: dict[str, Any], arm: Arm, sim: SimConfig, body=None) -> VehicleScene:
    """The `[vehicle]` table, checked and its vehicle built once for `arm` (the config's
    nominal arm, and `body`: its URDF's root link, for an arm with a floating base),
    untrimmed, under the study's `sim`.

    Raises:
        ValueError: one line naming the first bad key, or what the hull, the thrusters,
            the trim or the loop's settings refuse (as `vehicle: <their words>`).
    """
    if not isinstance(table, dict):
        raise ValueError(f"'vehicle' must be a table, got {table!r}")
    unknown("vehicle.", table, VEHICLE_KEYS)
    fields: dict[str, Any] = {}
    fields["hull"] = parse(VehicleHull, table.get("hull", VehicleHull.WORK_CLASS), "vehicle.hull")
    fields["arm_model"] = parse(ArmModel, table.get("arm_model", ArmModel.FIXED_BASE),
                                "vehicle.arm_model")  # fmt: skip
    fields["motion"] = parse(VehicleMotion, table.get("motion", VehicleMotion.FREE),
                             "vehicle.motion")  # fmt: skip
    for key in ("station_keeping", "trim"):
        if key in table:
            if not isinstance(table[key], bool):
                raise ValueError(f"vehicle.{key} must be true or false, got {table[key]!r}")
            fields[key] = table[key]
    if "bandwidth" in table:
        bandwidth = np.broadcast_to(np.asarray(_numbers("vehicle.bandwidth", table["bandwidth"],
                                                        6)), (6,))  # fmt: skip
        if np.any(bandwidth <= 0):
            raise ValueError(f"vehicle.bandwidth must be positive, got {table['bandwidth']!r}")
        fields["bandwidth"] = tuple(float(b) for b in bandwidth)
    if "mount_offset" in table:
        offset = _numbers("vehicle.mount_offset", table["mount_offset"])
        if np.shape(offset) != (3,):
            raise ValueError(
                f"vehicle.mount_offset must be 3 numbers, got {table['mount_offset']!r}"
            )
        fields["mount_offset"] = offset
    if "hull_overrides" in table:
        fields["hull_overrides"] = _overrides("vehicle.hull_overrides", table["hull_overrides"],
                                              HULL_OVERRIDES)  # fmt: skip
    if "thrusters" in table:
        fields["thrusters"] = _overrides("vehicle.thrusters", table["thrusters"],
                                         THRUSTER_OVERRIDES)  # fmt: skip
    if sim.adaptive or sim.control_period is not None:
        raise ValueError(
            "a [vehicle] study runs RK4 at a fixed step, the controller continuous: give "
            f'sim.integrator = "rk4" and no sim.control_period (got {sim.integrator})'
        )
    scene = VehicleScene(**fields)
    try:
        scene.loop_config(sim)
        vehicle = scene.vehicle(arm, trim=False, body=body)  # the checks, nothing compiled
    except ValueError as err:
        raise ValueError(f"vehicle: {err}") from None
    if scene.trim and not float(vehicle.hull.buoyancy) > 0:
        raise ValueError("vehicle.trim: the hull has no buoyancy to move; give trim = false")
    return scene._replace(thruster_count=vehicle.thrusters.num_thrusters)
