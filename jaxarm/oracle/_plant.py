"""The oracle's plant: every term of Eq. (1) by Jacobians and autodiff.

M and M_A are assembled from per-link and per-cylinder Jacobians, their velocity
terms by autodiff of that assembly. It is verified against Pinocchio and the energy
tests, and kept as the oracle of the recursive plant (`jaxarm.physics`), which the
simulator uses.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ..physics._arm import Arm
from ..physics._bodies import link_inertia
from ..physics._kinematics import end_effector_jacobian, end_effector_pose, link_frames
from ..physics._terms import PlantTerms, forward_dynamics_of
from ._dynamics import com_jacobians, gravity_from_jacobians, mass_matrix_from_frames
from ._hydro import _added_mass, _buoyancy, _drag, _morison_velocity, cylinder_jacobians


def plant_terms(
    arm: Arm, q: jax.Array, qd: jax.Array, v: jax.Array | None = None, t=None
) -> PlantTerms:
    """`jaxarm.plant_terms` (same arguments and result) by Jacobians and autodiff.

    One kinematic pass; the Coriolis products come from one linearization of
    q -> (M, M_A) and one reverse pass (see `christoffel_product`).
    """
    with jax.named_scope("plant_terms"):
        inertia = link_inertia(arm)
        lagrangian = arm.added_mass_model == "lagrangian"
        v = jnp.zeros_like(qd) if v is None else v

        def kinematics(q_):
            frames = link_frames(arm, q_)
            com_jac = com_jacobians(frames, inertia)
            cyl = cylinder_jacobians(arm, frames)
            mass = mass_matrix_from_frames(frames, inertia, com_jac)
            added = _added_mass(arm, cyl)
            return (mass, added), (frames, com_jac, cyl)

        (mass, added), lin, (frames, com_jac, cyl) = jax.linearize(kinematics, q, has_aux=True)
        (dm_qd, dma_qd) = lin(qd)
        dm_v, _ = lin(v)

        def energies(q_):
            m, ma = kinematics(q_)[0]
            return jnp.stack([qd @ m @ qd, qd @ m @ v, qd @ ma @ qd])

        grads = jax.jacrev(energies)(q)
        coriolis = dm_qd @ qd - 0.5 * grads[0]
        coriolis_ref = 0.5 * (dm_qd @ v + dm_v @ qd - grads[1])
        if lagrangian:
            added_velocity = dma_qd @ qd - 0.5 * grads[2]
        else:
            added_velocity = _morison_velocity(arm, q, qd)
        return PlantTerms(
            mass=mass,
            added_mass=added,
            coriolis=coriolis,
            coriolis_reference=coriolis_ref,
            added_mass_velocity=added_velocity,
            gravity=gravity_from_jacobians(arm, inertia, com_jac),
            buoyancy=_buoyancy(arm, cyl),
            drag=_drag(arm, cyl, qd, t=t),
            position=end_effector_pose(arm, frames)[:3, 3],
            jacobian=end_effector_jacobian(arm, frames)[:3],
            still_drag=None if arm.current_speed is None else _drag(arm, cyl, qd, still=True),
        )


forward_dynamics = forward_dynamics_of(
    plant_terms, "(n,) q̈ of Eq. (1) from the oracle's terms; see `jaxarm.forward_dynamics`."
)
