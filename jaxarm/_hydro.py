"""Strip-theory hydrodynamics: buoyancy, Morison drag and added mass.

Each cylinder is cut into strips at Gauss-Legendre points along its axis. Per unit
length a strip carries buoyancy ρ g A, drag ½ ρ C_D D |v_n| v_n on the velocity
normal to the axis, and added mass ρ C_M A on its normal motion. Torques are
returned as τ_h stands on the left of Eq. (1): the torque the water takes from
the arm.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._arm import ADDED_MASS_MODELS, Arm
from ._dynamics import christoffel_product, cylinder_geometry
from ._kinematics import link_frames, point_jacobians


class Strips(NamedTuple):
    """Quadrature strips of every cylinder, in the base frame.

    Attributes:
        jacobian: (N, 3, 6) position Jacobian of each strip point.
        normal_projector: (N, 3, 3) I - e eᵀ for the strip's axis e.
        weight: (N,) strip length (quadrature weight), m.
        diameter: (N,) cylinder diameter at the strip, m.
        area: (N,) cross-section area, m^2.
    """

    jacobian: jax.Array
    normal_projector: jax.Array
    weight: jax.Array
    diameter: jax.Array
    area: jax.Array


def strips(arm: Arm, frames: jax.Array) -> Strips:
    """Strip points of all cylinders at the configuration of `frames`."""
    nodes, weights = np.polynomial.legendre.leggauss(arm.quadrature_points)
    frac = jnp.asarray((nodes + 1) / 2, arm.dtype)  # (P,) on [0, 1]
    geo = cylinder_geometry(arm)
    span = arm.cylinder_end - arm.cylinder_start
    local = arm.cylinder_start[:, None, :] + frac[None, :, None] * span[:, None, :]  # (K,P,3)
    links = np.repeat(np.asarray(arm.cylinder_link), arm.quadrature_points)
    rot, origin = frames[links, :3, :3], frames[links, :3, 3]
    points = jnp.einsum("nij,nj->ni", rot, local.reshape(-1, 3)) + origin
    axis = jnp.einsum("nij,nj->ni", rot, jnp.repeat(geo.axis, arm.quadrature_points, axis=0))
    eye = jnp.eye(3, dtype=arm.dtype)
    weight = jnp.asarray(weights / 2, arm.dtype)[None, :] * geo.length[:, None]
    return Strips(
        jacobian=point_jacobians(frames, points, tuple(links)),
        normal_projector=eye - axis[:, :, None] * axis[:, None, :],
        weight=weight.reshape(-1),
        diameter=jnp.repeat(arm.cylinder_diameter, arm.quadrature_points),
        area=jnp.repeat(geo.area, arm.quadrature_points),
    )


def _strips_at(arm: Arm, q: jax.Array) -> Strips:
    return strips(arm, link_frames(arm, q))


def buoyancy_torque(arm: Arm, q: jax.Array) -> jax.Array:
    """(6,) buoyancy torque: ρ g A per unit length upward, integrated over the strips."""
    with jax.named_scope("buoyancy"):
        s = _strips_at(arm, q)
        lift = arm.fluid_density * arm.gravity * s.area * s.weight  # (N,) upward force
        return -jnp.einsum("n,ni->i", lift, s.jacobian[:, 2, :])


def _safe_norm(x: jax.Array) -> jax.Array:
    """|x| along the last axis with gradient 0 (not NaN) at x = 0."""
    sq = jnp.sum(x * x, axis=-1)
    positive = sq > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, sq, 1.0)), 0.0)


def drag_torque(arm: Arm, q: jax.Array, qd: jax.Array) -> jax.Array:
    """(6,) drag torque: ½ ρ C_D D |v_n| v_n per unit length on the normal velocity."""
    with jax.named_scope("drag"):
        return _drag(arm, _strips_at(arm, q), qd)


def _drag(arm: Arm, s: Strips, qd: jax.Array) -> jax.Array:
    v = jnp.einsum("nij,j->ni", s.jacobian, qd)
    vn = jnp.einsum("nij,nj->ni", s.normal_projector, v)
    force = (0.5 * arm.fluid_density * arm.drag_coefficient * s.diameter * s.weight)[
        :, None
    ] * (_safe_norm(vn)[:, None] * vn)
    return jnp.einsum("nij,ni->j", s.jacobian, force)


def _added_mass(arm: Arm, s: Strips) -> jax.Array:
    mu = arm.fluid_density * arm.added_mass_coefficient * s.area * s.weight
    return jnp.einsum("n,nai,nab,nbj->ij", mu, s.jacobian, s.normal_projector, s.jacobian)


def added_mass_matrix(arm: Arm, q: jax.Array) -> jax.Array:
    """(6, 6) added-mass inertia M_A(q) = Σ ρ C_M A w Jᵀ (I - eeᵀ) J over the strips."""
    with jax.named_scope("added_mass_matrix"):
        return _added_mass(arm, _strips_at(arm, q))


def added_mass_velocity_torque(arm: Arm, q: jax.Array, qd: jax.Array) -> jax.Array:
    """(6,) the added-mass torque at q̈ = 0, by `arm.added_mass_model`:

    "lagrangian" (default): the fluid kinetic energy ½ q̇ᵀ M_A q̇ in the Lagrangian,
    giving C_A(q, q̇) q̇ from the Christoffel symbols of M_A; it keeps
    d/dt(M + M_A) - 2(C + C_A) skew and injects no energy.
    "morison": Morison's force on the normal acceleration, Σ μ Jᵀ P J̇ q̇.

    Args:
        arm: the arm.
        q, qd: (6,) configuration and velocity.

    Returns:
        (6,) torque.
    """
    model = arm.added_mass_model
    with jax.named_scope("added_mass_velocity"):
        if model == "lagrangian":
            return christoffel_product(lambda q_: added_mass_matrix(arm, q_), q, qd, qd)
        if model == "morison":
            s = _strips_at(arm, q)
            bias = jax.jvp(
                lambda q_: jnp.einsum("nij,j->ni", _strips_at(arm, q_).jacobian, qd), (q,), (qd,)
            )[1]
            mu = arm.fluid_density * arm.added_mass_coefficient * s.area * s.weight
            an = jnp.einsum("nij,nj->ni", s.normal_projector, bias)
            return jnp.einsum("n,nij,ni->j", mu, s.jacobian, an)
        raise ValueError(f"added-mass model must be one of {ADDED_MASS_MODELS}, got {model!r}")


def hydrodynamic_torque(arm: Arm, q: jax.Array, qd: jax.Array, qdd: jax.Array) -> jax.Array:
    """(6,) τ_h of Eq. (1): buoyancy + drag + added mass, on the left-hand side.

    Args:
        arm: the arm.
        q, qd, qdd: (6,) joint angles, velocities, accelerations.

    Returns:
        (6,) torque; τ_h(q, q̇, q̈) - τ_h(q, q̇, 0) = M_A(q) q̈.
    """
    with jax.named_scope("hydrodynamic_torque"):
        return (
            buoyancy_torque(arm, q)
            + drag_torque(arm, q, qd)
            + added_mass_matrix(arm, q) @ qdd
            + added_mass_velocity_torque(arm, q, qd)
        )
