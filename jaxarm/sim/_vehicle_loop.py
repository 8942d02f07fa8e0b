"""The vehicle's closed loop: station keeping under a controller, vehicle alone.

State (`VehicleLoopState`): the position p (3, world), the attitude q (4, (x, y, z, w)),
the body twist ν (6), the thrusts t (k) and the controller's own state. Its derivative:

    ṗ = R(q) v,   q̇ = ½ q ⊗ (ω, 0),
    ν̇ = hull_acceleration(hull, q, ν, B t, current),
    ṫ = thrust_rate(allocate(layout, τ_cmd).thrust, t, T),
    τ_cmd = controller.output(...),   controller state' = controller.rates(...),

integrated by RK4 (`jaxarm.sim.solvers.RK4`) at a fixed step. The attitude moves on the
sphere: the field's `update` hook takes q to q ⊗ exp(h k / 2) (`integrate_quaternion`)
and everything else additively. For RK4 to stay fourth order there, the stages move from
the step's q_n in the tangent space (Munthe-Kaas): the stage attitude is q_n ⊗ exp(u_i / 2)
with u_i = c_i h k_{i-1}, and the attitude's rate is dexp⁻¹ of the body rate ω_i,

    k_i = ω_i + ½ u_i x ω_i + 1/12 u_i x (u_i x ω_i).

The update keeps u_i in the state (`attitude_step`, the rotation vector of the last update)
for the next stage's derivative; every solver's stage starts from the step's own state,
so it is always the offset of that stage. The attitude's rate is a pure quaternion
(k, 0), the shape of q. `StationConfig(attitude_update="euclidean")` integrates q as four
numbers instead (RK4 on q̇ = ½ q ⊗ (ω, 0)), for comparison: it drifts off the unit sphere.

Nested scans as the arm's loop: an outer scan over the records (its body checkpointed, so a
gradient stores one state per record), an inner scan of steps. Metrics accumulate per step
(from the allocation at each step's start); records are the state at the end of each
record interval. One run, one state: `jax.vmap` it over currents, gains, initial twists or
hulls; `simulate_station_keeping_batch` is it vmapped and jitted, checked first.
"""

from __future__ import annotations

import functools
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..base._carry import zeros_like_carry
from ..base._compile import LazyJit
from ..control._controller import Controller
from ..control._station_keeping import (
    Pose,
    StationKeepingPID,
    VehicleMeasurement,
    attitude_angle,
    safe_norm,
)
from ..physics.spatial import cross
from ..vehicle import (
    Hull,
    ThrusterLayout,
    allocate,
    hull_acceleration,
    integrate_quaternion,
    make_thruster_layout,
    quaternion_derivative,
    rotation_from_quaternion,
    thrust_rate,
    thruster_wrench,
)
from ._vehicle_config import StationConfig
from ._vehicle_metrics import Accumulators, StationMetrics, StationRecords, accumulate, finish
from .solvers import RK4, VectorField, euclidean_update

STATION_PID = StationKeepingPID()  # the default controller
_SOLVER = RK4()


class VehicleLoopState(NamedTuple):
    """The loop's state.

    Attributes:
        position: (3,) p, the body origin CO in the world, m.
        quaternion: (4,) q, (x, y, z, w), body to world.
        twist: (6,) ν = (v, ω), body axes.
        thrust: (k,) the thrusters' actual thrusts, N (first-order lag behind the
            allocation's).
        controller: the controller's state (a `PIDState` for `StationKeepingPID`).
        attitude_step: (3,) the rotation vector of the solver's last update of q (the
            stage's tangent offset u_i from the step's attitude, which the derivative's
            dexp⁻¹ needs; after a step, the step's rotation). Zero with "euclidean".
    """

    position: jax.Array
    quaternion: jax.Array
    twist: jax.Array
    thrust: jax.Array
    controller: Any
    attitude_step: jax.Array

    @property
    def measurement(self) -> VehicleMeasurement:
        return VehicleMeasurement(self.position, self.quaternion, self.twist)


class Signals(NamedTuple):
    """What one evaluation of the loop reports: the commanded wrench (6,), the allocated
    thrusts (k,) and whether any saturated ()."""

    wrench: jax.Array
    allocated: jax.Array
    saturated: jax.Array


class StationRollout(NamedTuple):
    """A run: its final state, its records (None unless config.record) and metrics."""

    final: VehicleLoopState
    records: StationRecords | None
    metrics: StationMetrics


def tangent_rate(offset: jax.Array, omega: jax.Array) -> jax.Array:
    """(3,) u̇ = dexp⁻¹ of the body rate ω at the tangent offset u, for q = q_n ⊗ exp(u / 2):
    ω + ½ u x ω + 1/12 u x (u x ω), the series enough for a fourth-order method."""
    once = cross(offset, omega)
    return omega + 0.5 * once + cross(offset, once) / 12.0


def manifold_update(x: VehicleLoopState, h, k: VehicleLoopState) -> VehicleLoopState:
    """The state h·k further on: q ⊗ exp(h k_q / 2) on the sphere (k_q = (rate, 0) a pure
    quaternion), the rest additively; keeps h k_q's rotation vector as `attitude_step`."""
    moved = euclidean_update(x, h, k)
    rate = k.quaternion[:3]
    return moved._replace(
        quaternion=integrate_quaternion(x.quaternion, rate, h),
        attitude_step=h * rate,
    )


def station_keeping_field(
    hull: Hull,
    layout: ThrusterLayout,
    gains,
    current: jax.Array,
    target: Pose,
    config: StationConfig,
    controller: Controller,
) -> VectorField:
    """The loop's `VectorField`: derivative(t, x) -> (ẋ, Signals), and the attitude's
    update on the sphere (unless config.attitude_update is "euclidean")."""
    manifold = config.attitude_update == "manifold"

    def derivative(t, x: VehicleLoopState):
        measurement = x.measurement
        wrench = controller.output(gains, x.controller, measurement, target, t)
        allocation = allocate(layout, wrench)
        thrust_dot = thrust_rate(allocation.thrust, x.thrust, layout.time_constant,
                                 layout.dead_band, layout.efficiency)  # fmt: skip
        tau = thruster_wrench(layout, x.thrust)
        nu_dot = hull_acceleration(hull, x.quaternion, x.twist, tau, current)
        position_dot = rotation_from_quaternion(x.quaternion) @ x.twist[:3]
        omega = x.twist[3:]
        if manifold:
            rate = tangent_rate(x.attitude_step, omega)
            quaternion_dot = jnp.concatenate([rate, jnp.zeros_like(rate[:1])])
        else:
            quaternion_dot = quaternion_derivative(x.quaternion, omega)
        rates = VehicleLoopState(
            position=position_dot,
            quaternion=quaternion_dot,
            twist=nu_dot,
            thrust=thrust_dot,
            controller=controller.rates(gains, x.controller, measurement, target, t),
            attitude_step=jnp.zeros_like(x.attitude_step),
        )
        return rates, Signals(wrench, allocation.thrust, allocation.any_saturated)

    return VectorField(derivative, update=manifold_update if manifold else euclidean_update)


def initial_loop_state(
    layout: ThrusterLayout, gains, controller: Controller, start: Pose, twist: jax.Array
) -> VehicleLoopState:
    """At the start pose with the given twist, thrusts at zero, the controller's init."""
    measurement = VehicleMeasurement(start.position, start.quaternion, twist)
    return VehicleLoopState(
        position=start.position,
        quaternion=start.quaternion,
        twist=twist,
        thrust=zeros_like_carry(layout.max_thrust),
        controller=controller.init(gains, measurement, start),
        attitude_step=zeros_like_carry(twist[3:]),
    )


def simulate_station_keeping(
    hull: Hull,
    layout: ThrusterLayout,
    gains,
    current,
    config: StationConfig,
    *,
    controller: Controller = STATION_PID,
    initial_twist=None,
    start: Pose | None = None,
) -> StationRollout:
    """One station-keeping run: the vehicle starts at `start` (default: the origin, level)
    with `initial_twist` (default: at rest) and holds that pose in a steady current.

    Pure and traceable: jit it (config and controller static), vmap it over currents,
    gains, initial twists or hulls, and differentiate it through the gains (or any traced
    input). `simulate_station_keeping_batch` checks its inputs and runs it jitted and
    vmapped.

    Args:
        hull: the vehicle (`jaxarm.vehicle.make_hull`, `bluerov2_heavy`).
        layout: its thrusters (`make_thruster_layout`, `bluerov2_heavy_thrusters`).
        gains: the controller's params (a `PIDGains` for the default controller).
        current: (3,) the water's velocity in the world frame, m/s.
        config: static settings.
        controller: a `Controller` (default `STATION_PID`, a `StationKeepingPID()`).
        initial_twist: (6,) ν(0), body axes; None: at rest.
        start: the start pose and the target, a `Pose`; None: the origin, level.

    Raises:
        ValueError: one line, before anything is compiled: a bad shape (always), or a
            bad value where the inputs are concrete (a negative gain, a thruster layout
            that cannot produce every wrench, NaN).
    """
    check_station_inputs(hull, layout, gains, current, controller, initial_twist)
    dtype = hull.dtype
    current = jnp.asarray(current, dtype=dtype)
    if start is None:
        start = Pose(jnp.zeros(3, dtype), jnp.array([0.0, 0.0, 0.0, 1.0], dtype))
    twist = jnp.zeros(6, dtype) if initial_twist is None else jnp.asarray(initial_twist, dtype)
    seed = _seed(dtype, hull, layout, gains, current, twist, start)
    x0 = _seeded(initial_loop_state(layout, gains, controller, start, twist), seed)
    field = station_keeping_field(hull, layout, gains, current, start, config, controller)
    h = config.step
    spr = config.steps_per_record
    acc0 = Accumulators(*(seed for _ in range(7)), seed == 0)

    def step(carry, i):
        x, acc = carry
        t = i.astype(dtype) * h
        x_next, signals = _SOLVER.step(field, x, h, (t, t + h / 2, t + h))
        return (x_next, accumulate(acc, x, signals, start, h)), None

    @jax.checkpoint
    def record(carry, k):
        carry, _ = jax.lax.scan(step, carry, k * spr + jnp.arange(spr))
        if not config.record:
            return carry, None
        x = carry[0]
        t = ((k + 1) * spr).astype(dtype) * h
        _, signals = field.derivative(t, x)
        return carry, StationRecords(
            time=t,
            position=x.position,
            quaternion=x.quaternion,
            twist=x.twist,
            thrust=x.thrust,
            wrench=signals.wrench,
            allocated=signals.allocated,
            saturated=signals.saturated,
            position_error=safe_norm(x.position - start.position),
            attitude_error=attitude_angle(x.quaternion, start.quaternion),
        )

    (final, acc), records = jax.lax.scan(record, (x0, acc0), jnp.arange(config.num_records))
    return StationRollout(final, records, finish(acc, final, start, config))


def _seed(dtype, *trees) -> jax.Array:
    """() a zero that depends on every floating leaf of the inputs, so that the initial
    carries built from it are batched and differentiated as the inputs are and each scan
    settles its batching in one pass (`jaxarm.base._carry`): without it, tracing the
    gradient of a run took 8 s instead of 1."""
    total = jnp.zeros((), dtype)
    for leaf in jax.tree.leaves(trees):
        if jnp.issubdtype(jnp.result_type(leaf), jnp.floating):
            leaf = jnp.asarray(leaf)
            total = total + jnp.sum(jnp.where(jnp.isfinite(leaf), leaf, 0.0)).astype(dtype)
    return zeros_like_carry(total)


def _seeded(tree, seed):
    """Each floating leaf of `tree` plus the zero `seed` (its batch axis and tangent)."""
    return jax.tree.map(
        lambda a: a + seed.astype(a.dtype) if jnp.issubdtype(a.dtype, jnp.floating) else a,
        tree,
    )


def check_station_inputs(
    hull, layout, gains, current, controller, initial_twist=None, batched: bool = False
) -> None:
    """The one-line checks `simulate_station_keeping` makes (batched: the currents (B, 3),
    and gains and initial twists that may carry a leading batch axis)."""
    if not isinstance(hull, Hull):
        raise ValueError(f"hull must be a jaxarm.vehicle.Hull, got {type(hull).__name__}")
    if not isinstance(layout, ThrusterLayout):
        raise ValueError(f"layout must be a ThrusterLayout, got {type(layout).__name__}")
    if not isinstance(controller, Controller):
        raise ValueError(f"controller must be a Controller, got {type(controller).__name__}")
    if not any(isinstance(leaf, jax.core.Tracer) for leaf in layout):
        # the layout's own checks, for one built without make_thruster_layout
        make_thruster_layout(**layout._asdict(), dtype=layout.position.dtype)
    want = "(B, 3)" if batched else "(3,)"
    if np.shape(current)[-1:] != (3,) or np.ndim(current) != (2 if batched else 1):
        raise ValueError(f"current must have shape {want} (m/s, world frame), got "
                         f"{np.shape(current)}")  # fmt: skip
    if not isinstance(current, jax.core.Tracer) and not np.all(np.isfinite(current)):
        raise ValueError("current contains NaN or inf")
    if initial_twist is not None and np.shape(initial_twist)[-1:] != (6,):
        raise ValueError(f"initial_twist must have shape (6,), got {np.shape(initial_twist)}")
    controller.check(gains, batched and _gains_batched(gains))


def _gains_batched(gains) -> bool:
    leaves = jax.tree.leaves(gains)
    return bool(leaves) and np.ndim(leaves[0]) == 2


@functools.lru_cache(maxsize=32)
def station_keeping_program(
    config: StationConfig,
    controller: Controller = STATION_PID,
    batch_gains: bool = False,
    batch_twist: bool = False,
):
    """jit(vmap(simulate_station_keeping)) over currents (B, 3), and over the gains and
    initial twists when batched: (hull, layout, gains, currents, initial_twists) ->
    StationRollout with a leading batch axis. One program per config and batch pattern,
    compiled with jaxarm's compiler options (its `.lower(...)` for timing the compile)."""

    def run(hull, layout, gains, current, twist):
        return simulate_station_keeping(hull, layout, gains, current, config,
                                        controller=controller, initial_twist=twist)  # fmt: skip

    axes = (None, None, 0 if batch_gains else None, 0, 0 if batch_twist else None)
    return LazyJit(jax.vmap(run, in_axes=axes))


def simulate_station_keeping_batch(
    hull: Hull,
    layout: ThrusterLayout,
    gains,
    currents,
    config: StationConfig,
    *,
    controller: Controller = STATION_PID,
    initial_twist=None,
) -> StationRollout:
    """A batch of station-keeping runs, one per current: checked here (concrete), then
    `station_keeping_program` (jitted and vmapped).

    Args:
        currents: (B, 3) one current per run, m/s, world frame.
        gains: one set for every run (leaves (6,)) or one per run ((B, 6)).
        initial_twist: None (at rest), (6,) for every run, or (B, 6).
        The rest as `simulate_station_keeping`.
    """
    check_station_inputs(hull, layout, gains, currents, controller, initial_twist, True)
    currents = jnp.asarray(currents, dtype=hull.dtype)
    b = currents.shape[0]
    sizes = {"currents": b}
    batch_gains = _gains_batched(gains)
    if batch_gains:
        sizes["gains"] = np.shape(jax.tree.leaves(gains)[0])[0]
    twist = (
        jnp.zeros(6, hull.dtype)
        if initial_twist is None
        else jnp.asarray(initial_twist, hull.dtype)
    )
    batch_twist = twist.ndim == 2
    if batch_twist:
        sizes["initial_twist"] = twist.shape[0]
    if len(set(sizes.values())) > 1:
        raise ValueError(f"batch sizes differ: {sizes}")
    program = station_keeping_program(config, controller, batch_gains, batch_twist)
    return program(hull, layout, gains, currents, twist)
