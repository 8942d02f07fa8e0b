"""The spatial algebra's shortcuts against their plain 6x6 definitions."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxarm.physics.spatial import (
    Inertia,
    Transform,
    rigid_inertia,
    rigid_to_parent,
    skew,
    suffix_sums,
)


def random_rotations(rng, n):
    q, _ = np.linalg.qr(rng.normal(size=(n, 3, 3)))
    return q * np.sign(np.linalg.det(q))[:, None, None]  # proper: det +1, no reflection


def motion_transform(rot, offset):
    """The 6x6 X taking a motion vector about the parent's origin to the child's."""
    x = np.zeros(rot.shape[:-2] + (6, 6))
    rt = np.swapaxes(rot, -1, -2)
    x[..., :3, :3] = x[..., 3:, 3:] = rt
    x[..., 3:, :3] = -rt @ np.asarray(skew(jnp.asarray(offset)))
    return x


def as_matrix(inertia):
    """The 6x6 [[A, B], [Bᵀ, D]]."""
    bt = np.swapaxes(inertia.b, -1, -2)
    return np.block([[inertia.a, inertia.b], [bt, inertia.d]])


@pytest.mark.parametrize("dtype, rtol", [(jnp.float64, 1e-13), (jnp.float32, 1e-5)])
def test_rigid_to_parent_is_the_congruence_of_the_6x6_inertia(dtype, rtol):
    # Xᵀ I X with X the 6x6 motion transform from the parent's origin to the child's.
    rng = np.random.default_rng(3)
    n = 8
    mass = rng.uniform(0.5, 5.0, n)
    com = rng.normal(size=(n, 3))
    half = rng.normal(size=(n, 3, 3))
    inertia_com = half @ np.swapaxes(half, -1, -2) + np.eye(3)
    rot, offset = random_rotations(rng, n), rng.normal(size=(n, 3))
    cast = lambda x: jnp.asarray(x, dtype)
    body = rigid_inertia(cast(mass), cast(com), cast(inertia_com))
    first, rotational = rigid_to_parent(
        Transform(cast(rot), cast(offset)), cast(mass), cast(mass[:, None] * com), body.a
    )
    assert first.dtype == rotational.dtype == dtype
    x = motion_transform(rot, offset)
    expected = np.swapaxes(x, -1, -2) @ as_matrix(jax.tree.map(np.asarray, body)) @ x
    np.testing.assert_allclose(rotational, expected[:, :3, :3], rtol=rtol, atol=rtol * 50)
    np.testing.assert_allclose(skew(first), expected[:, :3, 3:], rtol=rtol, atol=rtol * 50)
    # The general transform of the same inertia agrees as well.
    general = Transform(cast(rot), cast(offset)).inertia_to_parent(body)
    np.testing.assert_allclose(rotational, general.a, rtol=rtol, atol=rtol * 50)


@pytest.mark.parametrize("dtype, rtol", [(jnp.float64, 1e-13), (jnp.float32, 1e-5)])
def test_inertia_to_parent_is_the_congruence_of_any_symmetric_inertia(dtype, rtol):
    # Not only rigid bodies: the added-mass inertias are general symmetric 6x6 matrices.
    rng = np.random.default_rng(5)
    n = 8
    half = rng.normal(size=(n, 6, 6))
    matrix = half @ np.swapaxes(half, -1, -2)
    rot, offset = random_rotations(rng, n), rng.normal(size=(n, 3))
    inertia = Inertia(
        *(jnp.asarray(x, dtype) for x in (matrix[:, :3, :3], matrix[:, :3, 3:], matrix[:, 3:, 3:]))
    )
    moved = Transform(jnp.asarray(rot, dtype), jnp.asarray(offset, dtype)).inertia_to_parent(
        inertia
    )
    assert all(x.dtype == dtype for x in moved)
    x = motion_transform(rot, offset)
    expected = np.swapaxes(x, -1, -2) @ matrix @ x
    got = as_matrix(jax.tree.map(lambda y: np.asarray(y, np.float64), moved))
    np.testing.assert_allclose(got, expected, rtol=rtol, atol=rtol * 50)


def test_suffix_sums_are_a_reversed_cumulative_sum():
    x = np.random.default_rng(0).normal(size=(4, 6, 3))
    for axis in (0, 1, -1):
        expected = np.flip(np.cumsum(np.flip(x, axis), axis), axis)
        np.testing.assert_allclose(suffix_sums(jnp.asarray(x), axis), expected, rtol=1e-14)
