"""The terms of Eq. (1) at one state, and the acceleration they give.

This is the contract both plants fill: the recursive plant the simulator uses
(`jaxarm.physics`) and the autodiff oracle (`jaxarm.oracle`) each return a
`PlantTerms`, and the closed loop, the controller's nominal model and the tests read
only this.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp

from ..base._enums import Dynamics
from ._linalg import cholesky_solve
from .spatial import add_up


class PlantTerms(NamedTuple):
    """Every term of Eq. (1) at one state (q, q̇), computed once and shared by the
    plant and the controller's nominal model.

    Attributes:
        mass: (n, n) rigid-body M(q).
        added_mass: (n, n) added-mass M_A(q).
        coriolis: (n,) C(q, q̇) q̇ of the rigid body.
        coriolis_reference: (n,) C(q, q̇) v for the extra vector v (zeros if none).
        added_mass_velocity: (n,) the added-mass torque at q̈ = 0.
        gravity: (n,) G(q).
        buoyancy: (n,) buoyancy torque.
        drag: (n,) drag torque.
        position: (3,) end-effector position.
        jacobian: (3, n) end-effector position Jacobian.
        still_drag: (n,) the drag torque the arm's motion meets in still water, for a
            controller that does not know the current; None where there is none.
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
    still_drag: jax.Array | None = None

    def still_water(self) -> PlantTerms:
        """The terms as a controller that does not know the current sees them."""
        if self.still_drag is None:
            return self
        return self._replace(drag=self.still_drag, still_drag=None)

    def hydrodynamic(self, qdd: jax.Array) -> jax.Array:
        """(n,) τ_h(q, q̇, q̈) with q̈ = `qdd`."""
        return self.buoyancy + self.drag + matvec(self.added_mass, qdd) + self.added_mass_velocity

    def joint_torque(self, force: jax.Array) -> jax.Array:
        """(n,) Jᵀ `force`: the joint torques of a (3,) force at the end effector."""
        j = self.jacobian
        return j[0] * force[0] + j[1] * force[1] + j[2] * force[2]


def matvec(matrix: jax.Array, x: jax.Array) -> jax.Array:
    """matrix @ x as multiplies and adds, which fuse under vmap (a batched dot does not,
    and XLA:CPU hands a reduction to a slower YNNPACK kernel; see `add_up`)."""
    return add_up(matrix * x[..., None, :], -1)


def acceleration(
    terms: PlantTerms,
    tau: jax.Array,
    tau_d: jax.Array | None = None,
    f_ext: jax.Array | None = None,
    damping: jax.Array | None = None,
) -> jax.Array:
    """q̈ from Eq. (1) given its terms: (M + M_A) q̈ = τ + Jᵀ F - τ_d - C q̇ - G - τ_h(q̈=0).

    Args:
        terms: `PlantTerms` at (q, q̇).
        tau: (n,) joint torques, N m.
        tau_d: (n,) disturbance torque on the left of Eq. (1); default zero.
        f_ext: (3,) external force at the end effector, base frame, N; default zero.
        damping: (n,) a diagonal added to M + M_A before the solve (a linearly implicit
            step's h γ d, where ∂τ/∂q̇ ≈ -diag(d)); default none.

    Returns:
        (n,) q̈.
    """
    with jax.named_scope("solve_acceleration"):
        rhs = tau - terms.coriolis - terms.gravity - terms.buoyancy - terms.drag
        rhs = rhs - terms.added_mass_velocity
        if tau_d is not None:
            rhs = rhs - tau_d
        if f_ext is not None:
            rhs = rhs + terms.joint_torque(f_ext)
        inertia = terms.mass + terms.added_mass
        if damping is not None:
            inertia = inertia + jnp.diag(damping)
        return cholesky_solve(inertia, rhs)


def forward_dynamics_of(plant_terms: Callable, doc: str) -> Callable:
    """forward_dynamics(arm, q, qd, tau, tau_d=None, f_ext=None) -> (n,) q̈ of Eq. (1)
    from a plant's `plant_terms(arm, q, qd)`: the one contract both plants share."""

    def forward_dynamics(arm, q, qd, tau, tau_d=None, f_ext=None) -> jax.Array:
        return acceleration(plant_terms(arm, q, qd), tau, tau_d, f_ext)

    forward_dynamics.__doc__ = doc
    return forward_dynamics


# How each `Dynamics` turns an arm into its terms function (q, q̇, v) -> PlantTerms. The
# recursive plant registers itself beside its code; the oracle registers itself when
# `jaxarm.oracle` is imported, which `plant_for` does by name on the first use of
# "autodiff" (`import jaxarm` imports nothing until used): the simulator selects it
# without depending on it.
_PLANTS: dict[Dynamics, Callable] = {}
_HOMES = {Dynamics.AUTODIFF: "jaxarm.oracle"}  # where a plant registers itself


def register_plant(dynamics: Dynamics, make: Callable) -> None:
    """Makes `make(arm) -> ((q, q̇, v) -> PlantTerms)` the plant of `dynamics`."""
    _PLANTS[Dynamics(dynamics)] = make


def plant_for(dynamics: Dynamics) -> Callable:
    """The registered `make(arm)` of `dynamics`."""
    dynamics = Dynamics(dynamics)
    if dynamics not in _PLANTS and dynamics in _HOMES:
        importlib.import_module(_HOMES[dynamics])
    try:
        return _PLANTS[dynamics]
    except KeyError:
        raise ValueError(f"no plant is registered for dynamics {dynamics!r}") from None
