"""Spatial algebra on small arrays, written as broadcast multiplies and sums.

Motion vectors are pairs (ω, v) and force vectors pairs (n, f) of (..., 3) arrays,
taken about a link's origin in that link's frame (Featherstone's body coordinates).
A spatial inertia is the three blocks (A, B, D) of the symmetric 6x6 matrix
[[A, B], [Bᵀ, D]] that maps (ω, v) to (n, f). Leading axes broadcast, so one call
serves several inertias or wrenches at once.

Every product is written out as elementwise multiplies and adds of components
(`parts`), neither a `dot` nor a reduction over a size-3 axis: under `vmap` these
fuse with their neighbours into loops over the batch, where batched 3x3 `dot`s
become many tiny matrix calls and size-3 reductions vectorise poorly on XLA:CPU.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp


def parts(x: jax.Array, axis: int = -1) -> tuple[jax.Array, ...]:
    """The entries of `x` along a short static `axis`, that axis dropped.

    One `split`, not a slice per entry: a gradient transposes a split into one
    concatenate, and each slice into a zero-padded array of the full shape.
    """
    pieces = jax.lax.split(x, (1,) * x.shape[axis], axis=axis)
    return tuple(jnp.squeeze(p, axis) for p in pieces)


def cross(a: jax.Array, b: jax.Array) -> jax.Array:
    """a x b over the last axis (size 3); leading axes broadcast."""
    a0, a1, a2 = parts(a)
    b0, b1, b2 = parts(b)
    return jnp.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def dot(a: jax.Array, b: jax.Array) -> jax.Array:
    (a0, a1, a2), (b0, b1, b2) = parts(a), parts(b)
    return a0 * b0 + a1 * b1 + a2 * b2


def add_up(x: jax.Array, axis: int) -> jax.Array:
    """Σ of `x` over a short static `axis`, as a chain of adds of its `parts`.

    Not `jnp.sum`: XLA:CPU hands reductions to YNNPACK kernels, which on these small
    axes ran slower than adds that fuse with their neighbours (forward_dynamics at
    batch 1024: 6.6 against 5.4 µs per state).
    """
    first, *rest = parts(x, axis)
    for term in rest:
        first = first + term
    return first


def suffix_sums(x: jax.Array, axis: int) -> jax.Array:
    """x_k + x_{k+1} + ... + x_last along a short static `axis` (a reversed cumulative
    sum, written as adds of `parts` for the reason given in `add_up`)."""
    pieces = parts(x, axis)
    sums = [pieces[-1]]
    for piece in reversed(pieces[:-1]):
        sums.append(piece + sums[-1])
    return jnp.stack(sums[::-1], axis=axis)


def matvec(m: jax.Array, x: jax.Array) -> jax.Array:
    """m x for (..., 3, 3) m and (..., 3) x."""
    (m0, m1, m2), (x0, x1, x2) = parts(m), parts(x[..., None, :])
    return m0 * x0 + m1 * x1 + m2 * x2


def matvec_t(m: jax.Array, x: jax.Array) -> jax.Array:
    """mᵀ x for (..., 3, 3) m and (..., 3) x."""
    (m0, m1, m2), (x0, x1, x2) = parts(m, -2), parts(x[..., None, :])
    return m0 * x0 + m1 * x1 + m2 * x2


def matmul(a: jax.Array, b: jax.Array) -> jax.Array:
    """a b for (..., 3, 3) matrices."""
    (a0, a1, a2), (b0, b1, b2) = parts(a), parts(b, -2)
    return (
        a0[..., :, None] * b0[..., None, :]
        + a1[..., :, None] * b1[..., None, :]
        + a2[..., :, None] * b2[..., None, :]
    )


def rotated(r: jax.Array, x: jax.Array) -> jax.Array:
    """R X Rᵀ for (..., 3, 3) R and X: X's tensor in the frame whose axes R gives."""
    return matmul(matmul(r, x), jnp.swapaxes(r, -1, -2))


def skew(p: jax.Array) -> jax.Array:
    """(..., 3, 3) [p]x, with [p]x y = p x y."""
    p0, p1, p2 = parts(p)
    zero = jnp.zeros_like(p0)
    rows = [
        jnp.stack([zero, -p2, p1], axis=-1),
        jnp.stack([p2, zero, -p0], axis=-1),
        jnp.stack([-p1, p0, zero], axis=-1),
    ]
    return jnp.stack(rows, axis=-2)


class Inertia(NamedTuple):
    """A symmetric spatial inertia [[A, B], [Bᵀ, D]] about a frame's origin.

    Attributes:
        a: (..., 3, 3) rotational block (moment per angular velocity).
        b: (..., 3, 3) coupling block (moment per linear velocity).
        d: (..., 3, 3) translational block (force per linear velocity).
    """

    a: jax.Array
    b: jax.Array
    d: jax.Array

    def apply(self, w: jax.Array, v: jax.Array) -> tuple[jax.Array, jax.Array]:
        """(n, f) = I (ω, v)."""
        return matvec(self.a, w) + matvec(self.b, v), matvec_t(self.b, w) + matvec(self.d, v)

    def __add__(self, other: Inertia) -> Inertia:
        return Inertia(self.a + other.a, self.b + other.b, self.d + other.d)


def rigid_inertia(mass: jax.Array, com: jax.Array, inertia_com: jax.Array) -> Inertia:
    """Spatial inertia about the origin of a body of `mass` (...), centre of mass
    `com` (..., 3) and inertia tensor `inertia_com` (..., 3, 3) about the centre."""
    c = skew(com)
    m = mass[..., None, None]
    eye = jnp.eye(3, dtype=com.dtype)
    return Inertia(inertia_com - m * matmul(c, c), m * c, m * eye)


def outer(a: jax.Array, b: jax.Array) -> jax.Array:
    """(..., 3, 3) a bᵀ."""
    return a[..., :, None] * b[..., None, :]


def motion_cross(w, v, w2, v2):
    """(ω, v) x (ω₂, v₂) = (ω x ω₂, ω x v₂ + v x ω₂)."""
    return cross(w, w2), cross(w, v2) + cross(v, w2)


def force_cross(w, v, n, f):
    """(ω, v) x* (n, f) = (ω x n + v x f, ω x f)."""
    return cross(w, n) + cross(v, f), cross(w, f)


class Transform(NamedTuple):
    """Placement of a child frame in its parent: rotation and origin offset.

    Attributes:
        rotation: (..., 3, 3) the child's axes in the parent frame.
        offset: (..., 3) the child's origin in the parent frame.
    """

    rotation: jax.Array
    offset: jax.Array

    def motion_to_child(self, w, v):
        """A motion vector about the parent's origin, in the child's frame and origin."""
        return matvec_t(self.rotation, w), matvec_t(self.rotation, v + cross(w, self.offset))

    def inertia_to_parent(self, inertia: Inertia) -> Inertia:
        """Xᵀ I X: an inertia about the child's origin, about the parent's (CRBA).

        Rotated blocks A, B, D and p = offset give A - B[p] + [p]Bᵀ - [p]D[p],
        B + [p]D and D; each product with [p] is a cross product per row (row i of
        M[p] is m_i x p), and [p]Bᵀ = -(B[p])ᵀ, [p]D = -(D[p])ᵀ as D is symmetric.
        """
        a, b, d = (rotated(self.rotation, x) for x in inertia)
        p = self.offset[..., None, :]
        t = lambda x: jnp.swapaxes(x, -1, -2)
        bp = cross(b, p)
        pd = -t(cross(d, p))
        return Inertia(a=a - bp - t(bp) - cross(pd, p), b=b + pd, d=d)


def rigid_to_parent(tf: Transform, mass, first_moment, rotational):
    """A rigid body's inertia about the child's origin, about the parent's, in its axes.

    A rigid body's spatial inertia is [[A, [h]x], [-[h]x, m 1]] (h = m c the first
    moment), so only (h, A) move, with [x]x[y]x = y xᵀ - (x·y) 1 in place of 3x3
    products: A' = R A Rᵀ - p h'ᵀ - h' pᵀ + (2 h'·p + m |p|²) 1 - m p pᵀ, h' = R h.

    Args:
        tf: the child's placement in the parent.
        mass: (...) the body's mass.
        first_moment: (..., 3) h about the child's origin, child axes.
        rotational: (..., 3, 3) A about the child's origin, child axes.

    Returns:
        (first moment (..., 3), rotational block (..., 3, 3)) about the parent's origin.
    """
    r, p = tf.rotation, tf.offset
    h = matvec(r, first_moment)
    a = rotated(r, rotational)
    diagonal = (2 * dot(h, p) + mass * dot(p, p))[..., None, None]
    eye = jnp.eye(3, dtype=p.dtype)
    a = a - outer(p, h) - outer(h, p) + diagonal * eye - mass[..., None, None] * outer(p, p)
    return h + mass[..., None] * p, a
