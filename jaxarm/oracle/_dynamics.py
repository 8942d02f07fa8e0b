"""Rigid-body dynamics of the dry arm: M(q), C(q, q̇), G(q).

M is assembled from link Jacobians. C comes from the Christoffel symbols of M,
applied to vectors by automatic differentiation (two jvps and one gradient of M),
so Ṁ - 2C is skew-symmetric without ever forming the (6, 6, 6) tensor.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

from ..physics._arm import Arm
from ..physics._bodies import LinkInertia, link_inertia
from ..physics._kinematics import angular_jacobians, link_frames, point_jacobians


def com_jacobians(frames: jax.Array, inertia: LinkInertia) -> jax.Array:
    """(6, 3, 6) position Jacobians of the six links' centres of mass."""
    com_world = jnp.einsum("lij,lj->li", frames[:, :3, :3], inertia.com) + frames[:, :3, 3]
    return point_jacobians(frames, com_world, tuple(range(frames.shape[0])))


def mass_matrix_from_frames(frames: jax.Array, inertia: LinkInertia, com_jac: jax.Array):
    """M = Σ_i m_i Jv_iᵀ Jv_i + Jw_iᵀ R_i I_i R_iᵀ Jw_i over the links."""
    jw = angular_jacobians(frames)
    rot = frames[:, :3, :3]
    inertia_world = rot @ inertia.inertia @ jnp.swapaxes(rot, 1, 2)
    translational = jnp.einsum("l,lai,laj->ij", inertia.mass, com_jac, com_jac)
    rotational = jnp.einsum("lai,lab,lbj->ij", jw, inertia_world, jw)
    return translational + rotational


def gravity_from_jacobians(arm: Arm, inertia: LinkInertia, com_jac: jax.Array):
    return arm.gravity * jnp.einsum("l,li->i", inertia.mass, com_jac[:, 2, :])


def mass_matrix(arm: Arm, q: jax.Array) -> jax.Array:
    """(6, 6) rigid-body mass matrix M(q) of the dry arm."""
    with jax.named_scope("mass_matrix"):
        frames = link_frames(arm, q)
        inertia = link_inertia(arm)
        return mass_matrix_from_frames(frames, inertia, com_jacobians(frames, inertia))


def gravity(arm: Arm, q: jax.Array) -> jax.Array:
    """(6,) gravity torque G(q) = dV/dq of the dry arm (buoyancy not included)."""
    with jax.named_scope("gravity"):
        frames = link_frames(arm, q)
        inertia = link_inertia(arm)
        return gravity_from_jacobians(arm, inertia, com_jacobians(frames, inertia))


def christoffel_product(
    inertia_fn: Callable[[jax.Array], jax.Array], q: jax.Array, qd: jax.Array, v: jax.Array
) -> jax.Array:
    """C(q, q̇) v for the Christoffel-symbol C of an inertia matrix function.

    (C v)_k = sum_ij Γ_ijk q̇_i v_j with Γ_ijk = ½(∂_i M_kj + ∂_j M_ki - ∂_k M_ij), i.e.
    C v = ½ [ (∂M·q̇) v + (∂M·v) q̇ - ∇_q (q̇ᵀ M v) ]. With v = q̇ it is Ṁq̇ - ½∇(q̇ᵀMq̇).

    Args:
        inertia_fn: q -> (6, 6) symmetric inertia matrix.
        q, qd, v: (6,) configuration, velocity, and the vector C is applied to.

    Returns:
        (6,) C(q, q̇) v.
    """
    dm_qd = jax.jvp(inertia_fn, (q,), (qd,))[1]
    dm_v = jax.jvp(inertia_fn, (q,), (v,))[1]
    grad = jax.grad(lambda q_: qd @ inertia_fn(q_) @ v)(q)
    return 0.5 * (dm_qd @ v + dm_v @ qd - grad)


def coriolis_matrix(arm: Arm, q: jax.Array, qd: jax.Array) -> jax.Array:
    """(6, 6) Coriolis and centrifugal matrix C(q, q̇) from Christoffel symbols.

    Ṁ - 2C is skew-symmetric. For C applied to one vector, `coriolis_product`
    is cheaper than forming the matrix.
    """
    eye = jnp.eye(q.shape[0], dtype=q.dtype)
    columns = jax.vmap(lambda v: coriolis_product(arm, q, qd, v))(eye)
    return columns.T


def coriolis_product(arm: Arm, q: jax.Array, qd: jax.Array, v: jax.Array) -> jax.Array:
    """(6,) C(q, q̇) v of the dry rigid body, without forming C."""
    with jax.named_scope("coriolis"):
        return christoffel_product(lambda q_: mass_matrix(arm, q_), q, qd, v)
