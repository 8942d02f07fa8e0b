"""The arm as spatial quantities: what the recursions need, computed once per arm.

Per link, in the link's own frame: its rigid and added spatial inertias, mass and
first moment, buoyancy, and the padded cylinders whose strips feel drag (see
`jaxarm._recursive` for how they enter the dynamics).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._arm import Arm
from ._bodies import cylinder_geometry, link_inertia, link_onehot
from ._current import CurrentLaw, current_law
from .spatial import Inertia, matmul, rigid_inertia, skew


class Cylinders(NamedTuple):
    """The arm's cylinders, each in the frame of the link that carries it
    (`SpatialArm.cylinder_link`), for drag and Morison's added mass.

    One row per cylinder, not a per-link table padded to the most any link has:
    the paper's arm has 7 cylinders on 6 links, which padding made 12.

    Attributes:
        start: (K, 3) axis start points, m.
        span: (K, 3) axis end minus start, m.
        axis: (K, 3) unit axes.
        added_mass: (K,) ρ C_M A L, kg.
        drag: (K, P) ½ ρ C_D D L w_i: drag force per (m/s)² at Gauss point i, N s²/m².
        nodes: (P,) the Gauss points' ξ in [0, 1] along the axis.
        weights: (P,) their weights, summing to 1.
        displaced: (K,) ρ A L (1 + C_M), kg: what an accelerating current pushes on
            (Froude-Krylov and added mass).
    """

    start: jax.Array
    span: jax.Array
    axis: jax.Array
    added_mass: jax.Array
    drag: jax.Array
    nodes: jax.Array
    weights: jax.Array
    displaced: jax.Array


@dataclasses.dataclass(frozen=True)
class SpatialArm:
    """What the recursive plant needs of an `Arm`, per link and in the link's frame.

    It depends on the arm's parameters but not on the state: compute it once per
    rollout with `spatial_arm` (it is a pytree: vmap and differentiate through it).

    Attributes:
        rotation: (n, 3, 3) joint frame i's axes at q_i = 0 in frame i-1.
        offset: (n, 3) origin of frame i in frame i-1, m.
        rigid: `Inertia` with (n, 3, 3) blocks: the links about their origins.
        added: `Inertia` with (n, 3, 3) blocks: the added mass of their cylinders.
        mass: (n,) link masses, kg.
        first_moment: (n, 3) mass times centre of mass, kg m.
        lift: (n,) buoyancy ρ g V of each link's cylinders, N.
        lift_moment: (n, 3) Σ ρ g V c over the link's cylinders (c their centres), N m.
        gravity: () m/s².
        tool_offset: (3,) the end effector's origin in the last link's frame, m.
        current: the current's `CurrentLaw` in time, or None in still water.
        cylinders: `Cylinders`.
        cylinder_link: static, as `Arm.cylinder_link`: the link of each cylinder.
        added_mass_model: static, as `Arm.added_mass_model`.
        current_profile: static, as `Arm.current_profile`.
    """

    rotation: jax.Array
    offset: jax.Array
    rigid: Inertia
    added: Inertia
    mass: jax.Array
    first_moment: jax.Array
    lift: jax.Array
    lift_moment: jax.Array
    gravity: jax.Array
    tool_offset: jax.Array
    current: CurrentLaw | None
    cylinders: Cylinders
    cylinder_link: tuple[int, ...] = dataclasses.field(metadata=dict(static=True))
    added_mass_model: str = dataclasses.field(metadata=dict(static=True))
    current_profile: tuple[tuple[float, float], ...] | None = dataclasses.field(
        metadata=dict(static=True)
    )


jax.tree_util.register_dataclass(SpatialArm)  # static: the fields marked so


def _cylinder_added_inertia(start, span, axis, mu) -> Inertia:
    """K = μ ∫₀¹ G(ξ)ᵀ P G(ξ) dξ, G(ξ) = [-[p(ξ)]x, 1], p(ξ) = start + ξ span, P = 1 - eeᵀ.

    With G = G0 + ξ G1 (G1 = [-[span]x, 0], and P G1 = G1 since span ∥ e) the integral
    is G0ᵀPG0 + ½(G0ᵀG1 + G1ᵀG0) + ⅓ G1ᵀG1, in blocks as below. Shapes (K, ...).
    """
    eye = jnp.eye(3, dtype=start.dtype)
    proj = eye - axis[:, :, None] * axis[:, None, :]
    p0, s = skew(start), skew(span)
    a = -matmul(matmul(p0, proj), p0) - 0.5 * (matmul(p0, s) + matmul(s, p0)) - matmul(s, s) / 3
    b = matmul(p0, proj) + 0.5 * s
    m = mu[:, None, None]
    return Inertia(m * a, m * b, m * proj)


def spatial_arm(arm: Arm) -> SpatialArm:
    """The per-link, state-independent quantities of `arm` for the recursive plant."""
    with jax.named_scope("spatial_arm"):
        dtype = arm.dtype
        inertia = link_inertia(arm)
        rigid = rigid_inertia(inertia.mass, inertia.com, inertia.inertia)

        geo = cylinder_geometry(arm)
        span = arm.cylinder_end - arm.cylinder_start
        mu = arm.fluid_density * arm.added_mass_coefficient * geo.area * geo.length
        per_cylinder = _cylinder_added_inertia(arm.cylinder_start, span, geo.axis, mu)
        onehot = jnp.asarray(link_onehot(arm), dtype)  # (n, K), static
        added = Inertia(*(jnp.einsum("lk,kij->lij", onehot, x) for x in per_cylinder))

        lift_k = arm.fluid_density * arm.gravity * geo.volume
        centre = arm.cylinder_start + 0.5 * span
        nodes, weights = np.polynomial.legendre.leggauss(arm.quadrature_points)
        xi = jnp.asarray((nodes + 1) / 2, dtype)
        w = jnp.asarray(weights / 2, dtype)
        drag_k = 0.5 * arm.fluid_density * arm.drag_coefficient * arm.cylinder_diameter
        drag_k = drag_k * geo.length
        cylinders = Cylinders(
            start=arm.cylinder_start,
            span=span,
            axis=geo.axis,
            added_mass=mu,
            drag=drag_k[:, None] * w,
            nodes=xi,
            weights=w,
            displaced=arm.fluid_density * geo.volume + mu,
        )
        return SpatialArm(
            rotation=arm.joint_rotation,
            offset=arm.joint_offset,
            rigid=rigid,
            added=added,
            mass=inertia.mass,
            first_moment=inertia.mass[:, None] * inertia.com,
            lift=onehot @ lift_k,
            lift_moment=onehot @ (lift_k[:, None] * centre),
            gravity=arm.gravity,
            tool_offset=arm.tool_offset,
            current=current_law(arm),
            cylinders=cylinders,
            cylinder_link=arm.cylinder_link,
            added_mass_model=arm.added_mass_model,
            current_profile=arm.current_profile,
        )
