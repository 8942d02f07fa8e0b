"""`stack` and `unstack`: pytrees of one structure (cases, arms ...) batched along a new
leading axis, as `vmap` takes them, and the batch back as one pytree per entry."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def stack(trees):
    """Stacks pytrees of equal structure (cases, arms ...) along a new leading batch axis.

    Raises:
        ValueError: for no pytree at all (there is nothing to take the structure from).
    """
    trees = list(trees)
    if not trees:
        raise ValueError("stack needs at least one pytree (a case, an arm ...), got none")
    return jax.tree.map(lambda *xs: jnp.stack(xs), *trees)


def unstack(tree) -> list:
    """The inverse of `stack`: one pytree per entry of the leading axis."""
    count = jax.tree.leaves(tree)[0].shape[0]
    return [jax.tree.map(lambda x, i=i: x[i], tree) for i in range(count)]
