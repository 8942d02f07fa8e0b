"""The plant of Eq. (1): its terms, the acceleration they give, RK4.

`plant_terms` here is the first implementation: M and M_A assembled from per-link
and per-cylinder Jacobians, their velocity terms by autodiff of that assembly. It is
verified against Pinocchio and the energy tests, and kept as the oracle
(`jaxarm.oracle`) of the recursive plant in `_recursive`, which the package uses.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp

from ._arm import Arm
from ._carry import zeros_like_carry
from ._dynamics import (
    com_jacobians,
    gravity_from_jacobians,
    link_inertia,
    mass_matrix_from_frames,
)
from ._hydro import _added_mass, _buoyancy, _drag, _morison_velocity, cylinder_jacobians
from ._kinematics import end_effector_jacobian, link_frames
from ._linalg import cholesky_solve
from ._spatial import add_up


class PlantTerms(NamedTuple):
    """Every term of Eq. (1) at one state (q, q̇), computed once and shared by the
    plant and the controller's nominal model.

    Attributes:
        mass: (6, 6) rigid-body M(q).
        added_mass: (6, 6) added-mass M_A(q).
        coriolis: (6,) C(q, q̇) q̇ of the rigid body.
        coriolis_reference: (6,) C(q, q̇) v for the extra vector v (zeros if none).
        added_mass_velocity: (6,) the added-mass torque at q̈ = 0.
        gravity: (6,) G(q).
        buoyancy: (6,) buoyancy torque.
        drag: (6,) drag torque.
        position: (3,) end-effector position.
        jacobian: (3, 6) end-effector position Jacobian.
    """

    mass: jax.Array
    added_mass: jax.Array
    coriolis: jax.Array
    coriolis_reference: jax.Array
    added_mass_velocity: jax.Array
    gravity: jax.Array
    buoyancy: jax.Array
    drag: jax.Array
    position: jax.Array
    jacobian: jax.Array

    def hydrodynamic(self, qdd: jax.Array) -> jax.Array:
        """(6,) τ_h(q, q̇, q̈) with q̈ = `qdd`."""
        return self.buoyancy + self.drag + matvec(self.added_mass, qdd) + self.added_mass_velocity

    def joint_torque(self, force: jax.Array) -> jax.Array:
        """(6,) Jᵀ `force`: the joint torques of a (3,) force at the end effector."""
        j = self.jacobian
        return j[0] * force[0] + j[1] * force[1] + j[2] * force[2]


def matvec(matrix: jax.Array, x: jax.Array) -> jax.Array:
    """matrix @ x as multiplies and adds, which fuse under vmap (a batched dot does not,
    and XLA:CPU hands a reduction to a slower YNNPACK kernel; see `add_up`)."""
    return add_up(matrix * x[..., None, :], -1)


def plant_terms(arm: Arm, q: jax.Array, qd: jax.Array, v: jax.Array | None = None) -> PlantTerms:
    """All terms of Eq. (1) at (q, q̇), sharing one kinematic pass (the oracle).

    The Coriolis products come from one linearization of q -> (M, M_A) and one
    reverse pass (see `christoffel_product`).

    Args:
        arm: the arm.
        q, qd: (6,) joint angles and velocities.
        v: optional (6,) vector for `coriolis_reference` = C(q, q̇) v (the
            controller's C θ̇_r).

    Returns:
        `PlantTerms`.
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
        ee = frames[-1:, :3, 3]
        return PlantTerms(
            mass=mass,
            added_mass=added,
            coriolis=coriolis,
            coriolis_reference=coriolis_ref,
            added_mass_velocity=added_velocity,
            gravity=gravity_from_jacobians(arm, inertia, com_jac),
            buoyancy=_buoyancy(arm, cyl),
            drag=_drag(arm, cyl, qd),
            position=ee[0],
            jacobian=end_effector_jacobian(frames)[:3],
        )


def acceleration(
    terms: PlantTerms,
    tau: jax.Array,
    tau_d: jax.Array | None = None,
    f_ext: jax.Array | None = None,
) -> jax.Array:
    """q̈ from Eq. (1) given its terms: (M + M_A) q̈ = τ + Jᵀ F - τ_d - C q̇ - G - τ_h(q̈=0).

    Args:
        terms: `PlantTerms` at (q, q̇).
        tau: (6,) joint torques, N m.
        tau_d: (6,) disturbance torque on the left of Eq. (1); default zero.
        f_ext: (3,) external force at the end effector, base frame, N; default zero.

    Returns:
        (6,) q̈.
    """
    with jax.named_scope("solve_acceleration"):
        rhs = tau - terms.coriolis - terms.gravity - terms.buoyancy - terms.drag
        rhs = rhs - terms.added_mass_velocity
        if tau_d is not None:
            rhs = rhs - tau_d
        if f_ext is not None:
            rhs = rhs + terms.joint_torque(f_ext)
        return cholesky_solve(terms.mass + terms.added_mass, rhs)


def forward_dynamics(
    arm: Arm,
    q: jax.Array,
    qd: jax.Array,
    tau: jax.Array,
    tau_d: jax.Array | None = None,
    f_ext: jax.Array | None = None,
) -> jax.Array:
    """(6,) q̈ of Eq. (1) from the oracle's terms; see `jaxarm.forward_dynamics`."""
    return acceleration(plant_terms(arm, q, qd), tau, tau_d, f_ext)


# Classical RK4 as a table: stage i evaluates f at x + A[i] h k_{i-1}; x advances by h Σ B[i] k_i.
_RK4_A = (0.0, 0.5, 0.5, 1.0)
_RK4_B = (1 / 6, 1 / 3, 1 / 3, 1 / 6)


def rk4_step(f: Callable, x, h, inputs, has_aux: bool = False):
    """One classical Runge-Kutta step of ẋ = f(u, x) for any pytree state x.

    The four stages run as a `lax.scan`, so f is traced and compiled once, not four
    times (the closed loop compiles faster; see the README).

    Args:
        f: (u, x) -> ẋ with the structure of x; with `has_aux`, (u, x) -> (ẋ, aux).
        x: state pytree at the start of the step.
        h: step length.
        inputs: (u0, u_half, u1), what f needs at the start, middle and end of the
            step: the times for a plain ODE, or precomputed references.
        has_aux: f also returns a pytree `aux`; the step then returns it too, from
            the first stage, i.e. at (u0, x) (the closed loop's record of the
            instant, without a fifth evaluation of f).

    Returns:
        x after one step; with `has_aux`, (x after one step, aux at (u0, x)).
    """
    u0, u_half, u1 = inputs
    stage_inputs = jax.tree.map(lambda a, b, c: jnp.stack([a, b, b, c]), u0, u_half, u1)
    dtype = jax.tree.leaves(x)[0].dtype
    a, b = jnp.asarray(_RK4_A, dtype), jnp.asarray(_RK4_B, dtype)
    f_aux = f if has_aux else lambda u, x_: (f(u, x_), None)

    def stage(carry, per_stage):
        k_prev, total = carry
        u, a_i, b_i = per_stage
        k, aux = f_aux(u, jax.tree.map(lambda x0, k_: x0 + (a_i * h) * k_, x, k_prev))
        return (k, jax.tree.map(lambda t, k_: t + b_i * k_, total, k)), aux

    zeros = jax.tree.map(zeros_like_carry, x)
    (_, total), auxes = jax.lax.scan(stage, (zeros, zeros), (stage_inputs, a, b))
    x_next = jax.tree.map(lambda x0, t: x0 + h * t, x, total)
    if not has_aux:
        return x_next
    return x_next, jax.tree.map(lambda a_: a_[0], auxes)
