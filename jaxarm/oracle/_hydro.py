"""Strip-theory hydrodynamics: buoyancy, Morison drag and added mass.

Each cylinder is cut into strips along its axis. Per unit length a strip carries
buoyancy ρ g A, drag ½ ρ C_D D |v_n| v_n on the velocity normal to the axis, and
added mass ρ C_M A on its normal motion. Torques are returned as τ_h stands on the
left of Eq. (1): the torque the water takes from the arm.

Along one cylinder the strip point is p(ξ) = p0 + ξ L e (ξ in [0, 1]), so its
Jacobian is affine in ξ: J(ξ) = A + ξ B with A the Jacobian at the start and
B = L ∂J/∂ξ. Buoyancy (degree 1 in ξ) and added mass (degree 2) are therefore
integrated exactly in closed form, which is what Gauss-Legendre quadrature with
two or more points gives; drag, |v_n| v_n, is not polynomial and is integrated
with `arm.quadrature_points` Gauss-Legendre points.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..base._smooth import safe_sqrt
from ..physics._arm import Arm
from ..physics._bodies import cylinder_geometry
from ..physics._current import current_law
from ..physics._kinematics import angular_jacobians, link_frames, point_jacobians
from ._dynamics import christoffel_product


class CylinderJacobians(NamedTuple):
    """Affine Jacobians J(ξ) = start + ξ·slope of each cylinder's axis, base frame.

    Attributes:
        start: (K, 3, 6) position Jacobian of the axis start point.
        slope: (K, 3, 6) change of the Jacobian from start to end of the axis.
        axis: (K, 3) unit axis direction.
        centre_z: (K,) height of the cylinder's centre, m.
        start_z, span_z: (K,) height of the axis start, and end minus start, m.
    """

    start: jax.Array
    slope: jax.Array
    axis: jax.Array
    centre_z: jax.Array
    start_z: jax.Array
    span_z: jax.Array


def cylinder_jacobians(arm: Arm, frames: jax.Array) -> CylinderJacobians:
    """Per-cylinder affine Jacobians at the configuration of `frames`."""
    links = arm.cylinder_link
    rot = jnp.stack([frames[i, :3, :3] for i in links])  # static slices, no gather
    origin = jnp.stack([frames[i, :3, 3] for i in links])
    start = jnp.einsum("kij,kj->ki", rot, arm.cylinder_start) + origin
    span = jnp.einsum("kij,kj->ki", rot, arm.cylinder_end - arm.cylinder_start)
    jw = angular_jacobians(frames)
    jw = jnp.stack([jw[i] for i in links])  # (K, 3, 6)
    # d/dξ (z_j x (p(ξ) - o_j)) = z_j x span = -span x z_j
    slope = -jnp.cross(span[:, :, None], jw, axis=1)
    length = jnp.linalg.norm(span, axis=-1)
    return CylinderJacobians(
        start=point_jacobians(frames, start, links),
        slope=slope,
        axis=span / length[:, None],
        centre_z=start[:, 2] + 0.5 * span[:, 2],
        start_z=start[:, 2],
        span_z=span[:, 2],
    )


def _added_mass(arm: Arm, cyl: CylinderJacobians) -> jax.Array:
    """M_A = Σ μ ∫₀¹ (A + ξB)ᵀ P (A + ξB) dξ, P = I - eeᵀ and PB = B (B ⊥ e)."""
    geo = cylinder_geometry(arm)
    mu = arm.fluid_density * arm.added_mass_coefficient * geo.area * geo.length
    a, b = cyl.start, cyl.slope
    ea = jnp.einsum("ki,kij->kj", cyl.axis, a)  # eᵀA
    ata = jnp.einsum("kai,kaj->kij", a, a) - ea[:, :, None] * ea[:, None, :]
    atb = jnp.einsum("kai,kaj->kij", a, b)
    btb = jnp.einsum("kai,kaj->kij", b, b)
    per = ata + 0.5 * (atb + jnp.swapaxes(atb, 1, 2)) + btb / 3
    return jnp.einsum("k,kij->ij", mu, per)


def _buoyancy(arm: Arm, cyl: CylinderJacobians) -> jax.Array:
    """Upward ρ g V at each cylinder's centre: the exact integral of the strips."""
    geo = cylinder_geometry(arm)
    lift = arm.fluid_density * arm.gravity * geo.volume
    centre_jac = cyl.start[:, 2, :] + 0.5 * cyl.slope[:, 2, :]
    return -lift @ centre_jac


def _drag(
    arm: Arm, cyl: CylinderJacobians, qd: jax.Array, still: bool = False, t=None
) -> jax.Array:
    """Σ ∫ J(ξ)ᵀ ½ ρ C_D D |v_n| v_n L dξ by Gauss-Legendre on ξ, v_n the strip's
    velocity relative to the water normal to the axis, at time t (default 0), and an
    accelerating current's push Σ ∫ -J(ξ)ᵀ ρ A (1 + C_M) P a L dξ (`still`: ignoring
    any current)."""
    nodes, weights = np.polynomial.legendre.leggauss(arm.quadrature_points)
    xi = jnp.asarray((nodes + 1) / 2, qd.dtype)  # (P,)
    w = jnp.asarray(weights / 2, qd.dtype)
    geo = cylinder_geometry(arm)
    va = jnp.einsum("kij,j->ki", cyl.start, qd)
    va = va - jnp.sum(va * cyl.axis, -1, keepdims=True) * cyl.axis  # normal part
    vb = jnp.einsum("kij,j->ki", cyl.slope, qd)  # already normal to the axis
    vn = va[:, None, :] + xi[None, :, None] * vb[:, None, :]  # (K, P, 3)
    law = current_law(arm)
    push = None  # (K, P, 3) the accelerating current's strip forces, weighted
    if law is not None and not still:
        current, accel = law.at(jnp.zeros((), qd.dtype) if t is None else t)
        z = cyl.start_z[:, None] + xi[None, :] * cyl.span_z[:, None]  # (K, P)
        factor = jnp.ones_like(z)
        if arm.current_profile is not None:
            knots = np.asarray(arm.current_profile)
            factor = jnp.interp(z, knots[:, 0], knots[:, 1])
        water = current[None, :] - (cyl.axis @ current)[:, None] * cyl.axis  # normal part
        vn = vn - factor[..., None] * water[:, None, :]
        if accel is not None:
            normal = accel[None, :] - (cyl.axis @ accel)[:, None] * cyl.axis  # (K, 3)
            mass = arm.fluid_density * geo.volume * (1 + arm.added_mass_coefficient)
            push = -(mass[:, None] * w * factor)[..., None] * normal[:, None, :]
    coef = 0.5 * arm.fluid_density * arm.drag_coefficient * arm.cylinder_diameter * geo.length
    force = (
        coef[:, None, None]
        * safe_sqrt(jnp.sum(vn * vn, axis=-1))[..., None]
        * vn
        * w[None, :, None]
    )
    if push is not None:
        force = force + push
    f0 = jnp.sum(force, axis=1)  # ∫ f dξ
    f1 = jnp.einsum("p,kpi->ki", xi, force)  # ∫ ξ f dξ
    return jnp.einsum("kij,ki->j", cyl.start, f0) + jnp.einsum("kij,ki->j", cyl.slope, f1)


def _morison_velocity(arm: Arm, q: jax.Array, qd: jax.Array) -> jax.Array:
    """Σ μ ∫ (A + ξB)ᵀ P (Ȧ + ξḂ) q̇ dξ: Morison's force on the normal acceleration."""

    def velocities(q_):
        cyl = cylinder_jacobians(arm, link_frames(arm, q_))
        return cyl.start @ qd, cyl.slope @ qd

    cyl = cylinder_jacobians(arm, link_frames(arm, q))
    alpha, beta = jax.jvp(velocities, (q,), (qd,))[1]  # (K, 3) bias accelerations
    alpha = alpha - jnp.sum(alpha * cyl.axis, -1, keepdims=True) * cyl.axis
    beta = beta - jnp.sum(beta * cyl.axis, -1, keepdims=True) * cyl.axis
    geo = cylinder_geometry(arm)
    mu = arm.fluid_density * arm.added_mass_coefficient * geo.area * geo.length
    f0 = mu[:, None] * (alpha + beta / 2)
    f1 = mu[:, None] * (alpha / 2 + beta / 3)
    return jnp.einsum("kij,ki->j", cyl.start, f0) + jnp.einsum("kij,ki->j", cyl.slope, f1)


def _cylinders_at(arm: Arm, q: jax.Array) -> CylinderJacobians:
    return cylinder_jacobians(arm, link_frames(arm, q))


def buoyancy_torque(arm: Arm, q: jax.Array) -> jax.Array:
    """(6,) buoyancy torque: ρ g A per unit length upward along every cylinder."""
    with jax.named_scope("buoyancy"):
        return _buoyancy(arm, _cylinders_at(arm, q))


def drag_torque(arm: Arm, q: jax.Array, qd: jax.Array) -> jax.Array:
    """(6,) drag torque: ½ ρ C_D D |v_n| v_n per unit length on the normal velocity."""
    with jax.named_scope("drag"):
        return _drag(arm, _cylinders_at(arm, q), qd)


def added_mass_matrix(arm: Arm, q: jax.Array) -> jax.Array:
    """(6, 6) added-mass inertia M_A(q) = Σ ∫ ρ C_M A J(ξ)ᵀ (I - eeᵀ) J(ξ) dℓ."""
    with jax.named_scope("added_mass_matrix"):
        return _added_mass(arm, _cylinders_at(arm, q))


def added_mass_velocity_torque(arm: Arm, q: jax.Array, qd: jax.Array) -> jax.Array:
    """(6,) the added-mass torque at q̈ = 0, by `arm.added_mass_model`:

    "lagrangian" (default): the fluid kinetic energy ½ q̇ᵀ M_A q̇ in the Lagrangian,
    giving C_A(q, q̇) q̇ from the Christoffel symbols of M_A; it keeps
    d/dt(M + M_A) - 2(C + C_A) skew and injects no energy.
    "morison": Morison's force on the normal acceleration a_n = P J̇ q̇.

    Args:
        arm: the arm.
        q, qd: (6,) configuration and velocity.

    Returns:
        (6,) torque.
    """
    with jax.named_scope("added_mass_velocity"):
        if arm.added_mass_model == "morison":
            return _morison_velocity(arm, q, qd)
        return christoffel_product(lambda q_: added_mass_matrix(arm, q_), q, qd, qd)


def hydrodynamic_torque(arm: Arm, q: jax.Array, qd: jax.Array, qdd: jax.Array) -> jax.Array:
    """`jaxarm.hydrodynamic_torque` (same arguments and result) by cylinder Jacobians."""
    with jax.named_scope("hydrodynamic_torque"):
        cyl = _cylinders_at(arm, q)
        return (
            _buoyancy(arm, cyl)
            + _drag(arm, cyl, qd)
            + _added_mass(arm, cyl) @ qdd
            + added_mass_velocity_torque(arm, q, qd)
        )
