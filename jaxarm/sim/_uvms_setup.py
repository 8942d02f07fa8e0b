"""Setting the arm's vehicle up for the loop (`_uvms_loop`): trimmed for its arm, and station
keeping gains for the whole system."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ..base._compile import lazy_jit
from ..control._station_keeping import DEFAULT_BANDWIDTH, PIDGains, pole_placement_gains
from ..physics._arm import Arm
from ..vehicle import Vehicle, allocation_matrix, uvms_terms


def _start_configuration(arm: Arm, joints=None) -> jax.Array:
    dtype = arm.dtype
    joints = jnp.zeros(arm.num_joints, dtype) if joints is None else jnp.asarray(joints, dtype)
    return jnp.concatenate([jnp.zeros(6, dtype), jnp.ones(1, dtype), joints])


def trimmed_vehicle(arm: Arm, vehicle: Vehicle, joints=None) -> Vehicle:
    """`vehicle` with its hull's centre of buoyancy moved horizontally so that, level and
    at rest with the arm at `joints` (default zero), the weights and buoyancies of hull and
    arm have no roll or pitch moment about CO: a vehicle trimmed for its arm, as a real
    one is ballasted, so that the thrusters hold a pose instead of the arm's weight.
    Raises ValueError if the hull has no buoyancy to move."""
    if not float(vehicle.hull.buoyancy) > 0:
        raise ValueError("trimmed_vehicle: the hull has no buoyancy to move")
    trimmed = _trimmed_center(arm, vehicle, _start_configuration(arm, joints))
    return vehicle._replace(hull=vehicle.hull.replace(center_of_buoyancy=trimmed))


@lazy_jit
def _trimmed_center(arm: Arm, vehicle: Vehicle, q) -> jax.Array:
    """The hull's centre of buoyancy with its x and y moved to cancel the roll and pitch
    moments at rest at q (they are linear in them: one Newton step is exact)."""
    hull = vehicle.hull
    at_rest = jnp.zeros(arm.num_joints + 6, arm.dtype)

    def moment(center):  # roll and pitch rows of everything the level system needs at rest
        moved = vehicle._replace(hull=hull._replace(center_of_buoyancy=center))
        return uvms_terms(arm, moved, q, at_rest).bias[3:5]

    center = hull.center_of_buoyancy
    slope = jax.jacfwd(moment)(center)[:, :2]
    return center.at[:2].add(jnp.linalg.solve(slope, -moment(center)))


def station_gains_for(arm: Arm, vehicle: Vehicle, bandwidth=DEFAULT_BANDWIDTH) -> PIDGains:
    """Station-keeping gains for the vehicle carrying `arm`: `pid_gains_for`'s triple pole
    per axis, on the diagonal of the whole system's base block of M + M_A at the start
    (the arm at rest at zero joint angles: its inertia about CO counts, not the hull's
    alone), and the integral's wrench clamped at what the thrusters can give per axis,
    Σ_i |B_ij| t_max,i. One compiled program (per arm structure), not eager steps."""
    return _station_gains(arm, vehicle, jnp.asarray(bandwidth, arm.dtype))


@lazy_jit
def _station_gains(arm: Arm, vehicle: Vehicle, bandwidth) -> PIDGains:
    dtype = arm.dtype
    terms = uvms_terms(
        arm, vehicle, _start_configuration(arm), jnp.zeros(arm.num_joints + 6, dtype)
    )
    layout = vehicle.thrusters
    reach = jnp.abs(allocation_matrix(layout)) @ layout.max_thrust
    return pole_placement_gains(jnp.diag(terms.inertia[:6, :6]), bandwidth, reach)
