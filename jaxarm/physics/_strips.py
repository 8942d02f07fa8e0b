"""The water's wrenches on the links, strip by strip along their cylinders, in closed
form over each cylinder where the integrand allows: drag on the normal velocity (relative
to the water in a current), an accelerating current's push, Morison's added-mass force on
the normal convective acceleration, and the current around the links (`_water`): what
`_recursive`'s sweep adds to the rigid bodies' wrenches."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..base._smooth import safe_sqrt
from ._spatial_arm import Cylinders, SpatialArm
from .spatial import add_up, cross, dot, matvec_t, parts


def _per_cylinder(x: jax.Array, links: tuple[int, ...]) -> jax.Array:
    """(K, ...) rows of the per-link `x` (n, ...): each cylinder's link's row."""
    if not links:
        return jnp.zeros((0, *x.shape[1:]), x.dtype)
    rows = parts(x, 0)
    return jnp.stack([rows[link] for link in links])


def _per_link(x: jax.Array, n: int, links: tuple[int, ...]) -> jax.Array:
    """(n, ...) sums of the per-cylinder rows `x` (K, ...) over each link's cylinders
    (zero for a link that carries none: it feels no water)."""
    rows = parts(x, 0) if links else []
    sums = [None] * n
    for row, link in zip(rows, links, strict=True):
        sums[link] = row if sums[link] is None else sums[link] + row
    zero = jnp.zeros(x.shape[1:], x.dtype)
    return jnp.stack([zero if row is None else row for row in sums])


def _drag_wrench(cyl: Cylinders, links, w, v, current=None):
    """(n, f), (n, 3) each, of ½ρC_D D|v_n|v_n at each link's Gauss points, about the
    link origin; w, v: (n, 3) link twists; links: each cylinder's link (static).

    Along a cylinder the normal velocity is affine, v_n(ξ) = P(v + ω x start) + ξ ω x span
    (ω x span is already normal to the axis), and the moment of the point forces is
    start x Σ f_i + span x Σ ξ_i f_i: no cross product per point.

    current: None (still water), or the `_Water` around the links: the drag is then
    on the velocity relative to the water, v_n - P c factor.
    """
    n = w.shape[0]
    w, v = _per_cylinder(w, links), _per_cylinder(v, links)  # (K, 3)
    v0 = v + cross(w, cyl.start)
    vn0 = v0 - dot(v0, cyl.axis)[..., None] * cyl.axis
    slope = cross(w, cyl.span)
    xi = cyl.nodes[:, None]  # (P, 1)
    vn = vn0[..., None, :] + xi * slope[..., None, :]  # (K, P, 3)
    if current is not None:
        factor = current.factor
        water = _per_cylinder(current.velocity, links)
        water = (water - dot(water, cyl.axis)[..., None] * cyl.axis)[..., None, :]
        vn = vn - (water if factor is None else factor[..., None] * water)
    force = (cyl.drag * safe_sqrt(dot(vn, vn)))[..., None] * vn
    total = add_up(force, -2)  # (K, 3)
    first = add_up(xi * force, -2)  # Σ ξ_i f_i
    moment = cross(cyl.start, total) + cross(cyl.span, first)
    return _per_link(moment, n, links), _per_link(total, n, links)


def _current_push(cyl: Cylinders, links, accel, factor):
    """(n, f), (n, 3) each, about the link origins, on the left of Eq. (1): minus the
    force of an accelerating current, ρ A (1 + C_M) P a per unit length (Froude-Krylov
    and added mass), a the current's acceleration (n, 3) in each link's frame, times
    the depth factor (K, P) at the Gauss points (None: uniform)."""
    n = accel.shape[0]
    a = _per_cylinder(accel, links)
    a = a - dot(a, cyl.axis)[..., None] * cyl.axis  # the part normal to the axis
    if factor is None:  # ∫ dξ = 1, ∫ ξ dξ = 1/2
        total = -cyl.displaced[:, None] * a
        first = 0.5 * total
    else:
        weighted = factor * cyl.weights  # (K, P)
        total = -(cyl.displaced * add_up(weighted, -1))[:, None] * a
        first = -(cyl.displaced * add_up(weighted * cyl.nodes, -1))[:, None] * a
    moment = cross(cyl.start, total) + cross(cyl.span, first)
    return _per_link(moment, n, links), _per_link(total, n, links)


def _morison_wrench(cyl: Cylinders, links, w, v):
    """(n, f) of Morison's μ P (ω x v_p) over a link's cylinders, about the link origin.

    Along a cylinder v_p(ξ) = v0 + ξ ω x span is affine, so with b0 = ω x v0 and
    b1 = ω x (ω x span) the force ∫ μ P (b0 + ξ b1) dξ and its moment are closed forms.
    """
    n = w.shape[0]
    w, v = _per_cylinder(w, links), _per_cylinder(v, links)  # (K, 3)
    v0 = v + cross(w, cyl.start)
    b0 = cross(w, v0)
    b1 = cross(w, cross(w, cyl.span))

    def normal(x):
        return x - dot(x, cyl.axis)[..., None] * cyl.axis

    mu = cyl.added_mass[..., None]
    force = mu * normal(b0 + b1 / 2)
    first = mu * normal(b0 / 2 + b1 / 3)  # ∫ ξ f dξ
    moment = cross(cyl.start, force) + cross(cyl.span, first)
    return _per_link(moment, n, links), _per_link(force, n, links)


class _Water(NamedTuple):
    """The current around the links (`_water`).

    Attributes:
        velocity: (n, 3) its velocity in each link's frame (at a depth factor of 1).
        factor: (K, P) the depth profile at each cylinder's Gauss points, or None: uniform.
        acceleration: (n, 3) its acceleration in each link's frame, or None: steady.
    """

    velocity: jax.Array
    factor: jax.Array | None
    acceleration: jax.Array | None


def _water(sp: SpatialArm, world_r, world_o, flow) -> _Water | None:
    """The current around the links, or None in still water.

    flow: the current's (velocity, acceleration) in the base frame (`CurrentLaw.at`)."""
    if flow is None:
        return None
    velocity, acceleration = flow
    water = matvec_t(world_r, velocity)  # (n, 3): in each link's frame
    accel = None if acceleration is None else matvec_t(world_r, acceleration)
    if sp.current_profile is None:
        return _Water(water, None, accel)
    links = sp.cylinder_link
    cyl = sp.cylinders
    up = _per_cylinder(world_r[:, 2, :], links)  # (K, 3)
    height = _per_cylinder(world_o[:, 2], links)  # (K,)
    z = (height + dot(up, cyl.start))[:, None] + cyl.nodes * dot(up, cyl.span)[:, None]
    knots = np.asarray(sp.current_profile)
    factor = jnp.interp(z, jnp.asarray(knots[:, 0], z.dtype), jnp.asarray(knots[:, 1], z.dtype))
    return _Water(water, factor, accel)
