"""The arm on its vehicle in one closed loop: the paper's arm controller tracks its path
while the vehicle keeps station through its thrusters, both on the whole system's plant
(`jaxarm.vehicle.uvms_terms`: the floating base, the hull's water and the links').

Two controllers on one interface (`jaxarm.control.Controller`), each owning its part of
the state: the arm's (`SlidingModeArm`: the surface integrals, the network, δ̂_r, F̂) and
the vehicle's (`StationKeepingPID`: its integral). The state (`UvmsState`) is the plant's
(the joints, the vehicle's pose, world position and unit quaternion, its body twist and its
thrusters' thrusts), the two controllers' states, and the attitude's tangent offset
(`_vehicle_loop`'s manifold update: RK4 stays fourth order on the sphere).

What the arm's controller knows of the vehicle (`ArmModel`):
- "fixed-base": nothing: its model is the fixed-base arm's, in still water, as on a still
  vehicle (the paper's controller as it is);
- "vehicle-aware": its model adds the vehicle's effect on the joints at the measured
  state: the joint rows of the whole system's bias minus the fixed-base arm's (the base's
  tilt in the weights and buoyancy, its twist in the Coriolis and water terms). Neither
  knows the base's acceleration.
`VehicleMotion.HELD` holds the vehicle ideally still: the arm on a fixed base, its joints
moved by the fixed-base plant's pass (bit for bit `simulate`'s loop), the reference against
which the free vehicle's figures are read.

The path is the arm's reference in frame 0 at the vehicle's start pose (the identity: frame 0
at the mount); the tool error is the world distance from the tool to it. The case's
disturbances act as on the fixed base: τ_d on the joints (internal: reversed on the
vehicle), F_ext on the tool, in world axes, through the whole system's Jacobian (its force
and moment about CO on the vehicle, its frame-0 components through the arm's position
Jacobian on the joints).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..base._carry import zeros_like_carry
from ..base._compile import lazy_jit
from ..base._dtypes import check_dtypes
from ..base._enums import ArmModel, VehicleMotion, parse
from ..control._cases import Case, check_case
from ..control._sliding_mode import ArmControllerState, ArmMeasurement, ArmParams, SlidingModeArm
from ..control._station_keeping import (
    PIDGains,
    Pose,
    StationKeepingPID,
    VehicleMeasurement,
)
from ..physics._arm import Arm
from ..physics._terms import acceleration, plant_for
from ..physics.spatial import cross
from ..vehicle import (
    Vehicle,
    allocate,
    rotation_from_quaternion,
    thrust_rate,
    uvms_acceleration,
    uvms_terms,
)
from . import _metrics
from ._closed_loop import _start, check_joint_counts
from ._config import SimConfig
from ._path import Reference, check_reference_for
from ._stepping import Instant, advancer
from ._uvms_metrics import (
    UvmsRecords,
    UvmsRollout,
    uvms_metrics,
    vehicle_accumulate,
    vehicle_start,
)
from ._vehicle_loop import manifold_update, tangent_rate
from .solvers import VectorField

_PID = StationKeepingPID()


@dataclasses.dataclass(frozen=True)
class UvmsConfig:
    """The static settings of the arm-on-vehicle loop.

    Attributes:
        sim: the arm's settings (`SimConfig`: horizon, step, record interval, the path's
            timing, smoothing); its fixed step (RK4) integrates the whole system.
        arm_model: `ArmModel` (default "fixed-base": the paper's controller unaware of the
            vehicle).
        vehicle_motion: `VehicleMotion` (default "free").
        station_keeping: the vehicle's PID on (default) or its thrusters idle.
        added_mass_current: `jaxarm.vehicle.uvms_terms`'s reading of the current in the
            links' added-mass terms: "relative" (default, Galilean) or "ignored" (the
            fixed-base plant's). A held vehicle runs the fixed-base plant itself.
    """

    sim: SimConfig = SimConfig(horizon=10.0, path_duration=1000.0, record=True)
    arm_model: ArmModel = ArmModel.FIXED_BASE
    vehicle_motion: VehicleMotion = VehicleMotion.FREE
    station_keeping: bool = True
    added_mass_current: str = "relative"

    def __post_init__(self):
        if not isinstance(self.sim, SimConfig):
            raise ValueError(f"UvmsConfig.sim must be a SimConfig, got {self.sim!r}")
        if self.sim.adaptive or self.sim.control_period is not None:
            raise ValueError(
                "UvmsConfig.sim must be a fixed-step continuous-controller SimConfig "
                f"(integrator rk4, no control_period), got {self.sim.integrator}"
            )
        for name, kind in (("arm_model", ArmModel), ("vehicle_motion", VehicleMotion)):
            object.__setattr__(self, name, parse(kind, getattr(self, name), f"UvmsConfig.{name}"))
        if not isinstance(self.station_keeping, bool):
            raise ValueError(
                f"UvmsConfig.station_keeping must be True or False, got {self.station_keeping!r}"
            )


class UvmsState(NamedTuple):
    """The loop's state: the plant's (the joints' q and q̇ (n), the vehicle's position (3,
    world), quaternion (4, (x, y, z, w)), body twist (6) and thrusts (k)), each
    controller's own (the arm's `ArmControllerState`, the station keeper's `PIDState`),
    and the attitude's tangent offset (3, see `_vehicle_loop.manifold_update`)."""

    joints: jax.Array
    joint_rates: jax.Array
    position: jax.Array
    quaternion: jax.Array
    twist: jax.Array
    thrust: jax.Array
    arm_controller: ArmControllerState
    station: object
    attitude_step: jax.Array

    @property
    def measurement(self) -> VehicleMeasurement:
        return VehicleMeasurement(self.position, self.quaternion, self.twist)


class UvmsSignals(NamedTuple):
    """What one evaluation reports: the arm's torque (n), the tool's world position (3),
    the vehicle's commanded wrench (6), whether its allocation saturated (), and F_ext at
    t itself (3, world)."""

    tau: jax.Array
    tool: jax.Array
    wrench: jax.Array
    saturated: jax.Array
    f_ext: jax.Array


def _on_body(vehicle: Vehicle, frame0_point: jax.Array) -> jax.Array:
    """A point given in the arm's frame 0, in the vehicle's body frame (from CO)."""
    return vehicle.mount_offset + vehicle.mount_rotation @ frame0_point


def _world(state: UvmsState, vehicle: Vehicle, frame0_point: jax.Array) -> jax.Array:
    """A point given in the arm's frame 0, in the world."""
    rotation = rotation_from_quaternion(state.quaternion)
    return state.position + rotation @ _on_body(vehicle, frame0_point)


def uvms_field(
    arm: Arm, vehicle: Vehicle, case: Case, gains: PIDGains, start: Pose, fs0,
    config: UvmsConfig, model_arm: Arm | None = None,
) -> VectorField:  # fmt: skip
    """The loop's `VectorField` on `Instant` inputs: derivative(u, x) -> (ẋ, UvmsSignals),
    the attitude moving on the sphere (`manifold_update`). `model_arm`: the arm the arm
    controller's model is built on (default: the plant's own, in still water)."""
    sim = config.sim
    arm_controller = SlidingModeArm(sim.active_smoothing)
    params = ArmParams(case, fs0)
    fixed_base = plant_for(sim.dynamics)(arm)
    believed_base = fixed_base if model_arm is None else plant_for(sim.dynamics)(model_arm)
    held = config.vehicle_motion is VehicleMotion.HELD
    aware = config.arm_model is ArmModel.VEHICLE_AWARE
    # Held ideally still, the vehicle is a fixed base: the joints move by the fixed-base
    # plant's pass, and the whole system's is needed only for what an aware model knows.
    system = not held or aware
    reading = config.added_mass_current

    def derivative(u: Instant, x: UvmsState):
        t, desired = u.t, u.desired
        q = jnp.concatenate([x.position, x.quaternion, x.joints])
        v = jnp.concatenate([x.twist, x.joint_rates])
        terms = None
        if system:
            with jax.named_scope("uvms_terms"):
                terms = uvms_terms(arm, vehicle, q, v, t, added_mass_current=reading)
        plant_pass = []  # the plant's fixed-base terms, when the model's pass is the plant's

        def model(qd_r, t):
            """What the arm's controller believes at the measured joints (its frame-0
            kinematics, the position and Jacobian, are the plant's own)."""
            fixed = believed_base(x.joints, x.joint_rates, qd_r, t)
            if model_arm is None:
                plant_pass.append(fixed)
            believed = fixed.still_water()
            if aware:  # the vehicle's effect on the joints, at the measured state
                own = fixed if model_arm is None else fixed_base(x.joints, x.joint_rates, qd_r, t)
                alone = own.coriolis + own.gravity + own.buoyancy + own.drag
                effect = terms.bias[6:] - alone - own.added_mass_velocity
                reference_term = believed.coriolis_reference + effect
                believed = believed._replace(coriolis_reference=reference_term)
            return believed

        measured = ArmMeasurement(x.joints, x.joint_rates, model)
        arm_step = arm_controller.step(params, x.arm_controller, measured, desired, t)
        tau, fixed = arm_step.tau, arm_step.model
        right = False if u.right is None else u.right
        tau_d, f_ext = case.disturbance.at(t, right_limit=right)
        # F_ext on the tool (world axes): in base axes on the vehicle about CO, in frame-0
        # axes on the joints; what the arm's joints feel adds to their torque
        rotation = rotation_from_quaternion(x.quaternion)
        f_base = rotation.T @ f_ext
        tool_base = _on_body(vehicle, fixed.position)
        on_vehicle = jnp.concatenate([f_base, cross(tool_base, f_base)])
        on_joints = fixed.joint_torque(vehicle.mount_rotation.T @ f_base)
        if config.station_keeping:
            wrench = _PID.output(gains, x.station, x.measurement, start, t)
            station_rates = _PID.rates(gains, x.station, x.measurement, start, t)
        else:
            wrench = jnp.zeros(6, tau.dtype) + 0 * x.twist
            station_rates = jax.tree.map(jnp.zeros_like, x.station)
        layout = vehicle.thrusters
        allocation = allocate(layout, wrench)
        thrust_dot = thrust_rate(allocation.thrust, x.thrust, layout.time_constant,
                                 layout.dead_band, layout.efficiency)  # fmt: skip
        if held:  # the vehicle ideally still: the arm on a fixed base, as `simulate` runs it
            own = plant_pass[0] if plant_pass else fixed_base(x.joints, x.joint_rates,
                                                              arm_step.surface.qd_r, t)  # fmt: skip
            qdd = acceleration(own, tau, tau_d, vehicle.mount_rotation.T @ f_base)
            v_dot = jnp.concatenate([jnp.zeros(6, qdd.dtype) + 0 * x.twist, qdd])
        else:
            drive = tau - tau_d + on_joints
            v_dot = uvms_acceleration(terms, drive, on_vehicle, thrusters=layout, thrust=x.thrust)
        twist_dot = v_dot[:6]
        position_dot = rotation @ x.twist[:3]
        omega = tangent_rate(x.attitude_step, x.twist[3:])
        quaternion_dot = jnp.concatenate([omega, jnp.zeros_like(omega[:1])])
        if held:  # the vehicle ideally still: the arm on a fixed base
            twist_dot, position_dot, quaternion_dot = (
                0 * twist_dot, 0 * position_dot, 0 * quaternion_dot
            )  # fmt: skip
        derivative = UvmsState(x.joint_rates, v_dot[6:], position_dot, quaternion_dot,
                               twist_dot, thrust_dot, arm_step.rates, station_rates,
                               jnp.zeros_like(x.attitude_step))  # fmt: skip
        tool = _world(x, vehicle, fixed.position)
        f_now = f_ext if u.right is None else case.disturbance.at(t)[1]
        return derivative, UvmsSignals(tau, tool, wrench, allocation.any_saturated, f_now)

    return VectorField(derivative, update=manifold_update)


def simulate_uvms(
    arm: Arm,
    vehicle: Vehicle,
    case: Case,
    reference: Reference,
    gains: PIDGains,
    config: UvmsConfig,
    model_arm: Arm | None = None,
) -> UvmsRollout:
    """One run of the arm on its vehicle over `config.sim.horizon`, from rest at the
    vehicle's identity pose (frame 0 at the mount), RK4 at `config.sim.step` with its
    stability watch (`SimConfig.stability_streak`, on the joints' accelerations). Pure
    and traceable: jit it, vmap it over cases, vehicles or gains, differentiate it.

    Args:
        arm: the plant's arm (its water is the system's: the hull must share it).
        vehicle: a `Vehicle` with thrusters (`jaxarm.vehicle.make_vehicle`).
        case: the arm's scenario (`jaxarm.paper_case`).
        reference: from `make_reference(arm, config.sim)`.
        gains: the station-keeping PID's (`station_gains_for(arm, vehicle)`).
        config: `UvmsConfig`.
        model_arm: the arm controller's model's arm, as `simulate` takes it (default: the
            plant's, in still water); it shares the plant's kinematics (lengths, mount).
    """
    sim = config.sim
    dtype = arm.dtype
    arm_state0, fs0 = _start(arm, case, reference)
    start = Pose(jnp.zeros(3, dtype), jnp.array([0.0, 0.0, 0.0, 1.0], dtype))
    twist0 = zeros_like_carry(jnp.zeros(6, dtype))
    x0 = UvmsState(
        arm_state0.q, arm_state0.qd, start.position, start.quaternion, twist0,
        zeros_like_carry(vehicle.thrusters.max_thrust), arm_state0.controller,
        _PID.init(gains, VehicleMeasurement(start.position, start.quaternion, twist0), start),
        jnp.zeros(3, dtype),
    )  # fmt: skip
    field = uvms_field(arm, vehicle, case, gains, start, fs0, config, model_arm)
    advance, rows, solver0 = advancer(field, case, reference, sim, x0,
                                      accelerations=lambda d: d.joint_rates)  # fmt: skip
    onset = case.disturbance.onset

    @jax.checkpoint
    def record(carry, row):
        x, acc, on_vehicle, k, solver = carry
        x_next, signals, solver, effort = advance(x, row, solver)
        desired = _on_body(vehicle, reference.position[k])  # the start pose: the world's
        error = signals.tool - desired
        f_hat = x.arm_controller.force
        acc = _metrics.accumulate(
            acc,
            sim.active_smoothing,
            sim.settle_tolerance,
            onset,
            reference.time[k],
            error,
            signals.f_ext - f_hat,
            signals.tau,
        )
        acc = _metrics.count_steps(acc, *effort)
        on_vehicle = vehicle_accumulate(on_vehicle, x.position, x.quaternion, signals.saturated)
        out = None
        if sim.record:
            out = UvmsRecords(reference.time[k], signals.tool, desired, x.position, x.quaternion,
                              x.thrust, signals.tau, signals.f_ext, f_hat)  # fmt: skip
        return (x_next, acc, on_vehicle, k + 2 * sim.substeps, solver), out

    zero = zeros_like_carry(arm_state0.q[0])
    carry0 = (x0, _metrics.start(zero, arm.num_joints), vehicle_start(zero),
              jnp.zeros((), jnp.int32), solver0)  # fmt: skip
    with jax.named_scope("uvms_scan"):
        (last, acc, on_vehicle, _, _), records = jax.lax.scan(record, carry0, rows)
    acc = _metrics.watch_speed(acc, last.joint_rates)
    r = sim.num_records
    arm_metrics = _metrics.finish(acc, sim.divergence_bound, onset, r + 1, sim.speed_bound,
                                  reference.time[2 * sim.substeps * r])  # fmt: skip
    metrics = uvms_metrics(arm_metrics, acc.max_error, on_vehicle, r + 1)
    return UvmsRollout(records if sim.record else None, metrics)


@lazy_jit(static_argnames=("config", "batch_arm", "batch_vehicle"))
def _uvms_batch(arm, vehicle, cases, reference, gains, config, batch_arm, batch_vehicle,
                model_arm=None):  # fmt: skip
    return vmap_simulate_uvms(batch_arm, batch_vehicle)(
        arm, vehicle, cases, reference, gains, config, model_arm
    )


def vmap_simulate_uvms(batch_arm: bool, batch_vehicle: bool, batch_gains: bool | None = None):
    """`simulate_uvms` vmapped over the cases, the plants when `batch_arm`, the vehicles
    when `batch_vehicle` and their gains when `batch_gains` (default: with the vehicles);
    the reference, config and controller's arm shared. The one place its batch axes are
    written."""
    batch_gains = batch_vehicle if batch_gains is None else batch_gains
    axes = (0 if batch_arm else None, 0 if batch_vehicle else None, 0, None,
            0 if batch_gains else None, None, None)  # fmt: skip
    return jax.vmap(simulate_uvms, in_axes=axes)


def simulate_uvms_batch(
    arm: Arm,
    vehicle: Vehicle,
    cases: Case,
    reference: Reference,
    gains: PIDGains,
    config: UvmsConfig,
    model_arm: Arm | None = None,
) -> UvmsRollout:
    """`simulate_uvms` for a batch of cases (`jaxarm.stack`), checked here first, jitted
    and vmapped; the reference shared. A Monte-Carlo over the plant and the vehicle: a
    batch of arms (leading axis B, as `simulate_batch` takes them: their water and current
    too) and a batch of vehicles (every leaf with a leading axis B: added mass, damping,
    buoyancy, thrusters ...) with a batch of gains beside them (`station_gains_for` per
    vehicle, or one set broadcast to B); one vehicle and one set of gains are shared."""
    if not isinstance(config, UvmsConfig):
        raise ValueError(
            f"config must be a UvmsConfig (the arm on a vehicle), got {type(config).__name__}"
        )
    if not isinstance(vehicle, Vehicle):
        raise ValueError(
            f"vehicle must be a jaxarm.vehicle.Vehicle (make_vehicle), got {type(vehicle).__name__}"
        )
    check_dtypes(arm=arm, cases=cases, reference=reference, vehicle=vehicle, gains=gains,
                 model_arm=model_arm)  # fmt: skip
    check_case(cases)
    check_joint_counts(arm, cases, reference, model_arm)
    if vehicle.thrusters is None:
        raise ValueError("simulate_uvms_batch needs a vehicle with thrusters (make_vehicle)")
    check_reference_for(reference, config.sim)
    batch = jax.tree.leaves(cases)[0].shape[0]
    batch_arm = len(arm.batch_shape) == 1
    batch_vehicle = np.ndim(vehicle.hull.mass) == 1
    sizes = {"cases": batch}
    if batch_arm:
        sizes["arms"] = arm.batch_shape[0]
    if batch_vehicle:
        sizes["vehicles"] = np.shape(vehicle.hull.mass)[0]
        if np.ndim(gains.kp) == 1:  # one set of gains for every vehicle
            gains = jax.tree.map(lambda g: jnp.broadcast_to(g, (batch,) + np.shape(g)), gains)
        sizes["gains"] = np.shape(gains.kp)[0]
    elif np.ndim(gains.kp) != 1:
        raise ValueError("a batch of gains needs a batch of vehicles beside it")
    if len(set(sizes.values())) > 1:
        raise ValueError(f"batch sizes differ: {sizes}")
    return _uvms_batch(arm, vehicle, cases, reference, gains, config, batch_arm, batch_vehicle,
                       model_arm)  # fmt: skip
