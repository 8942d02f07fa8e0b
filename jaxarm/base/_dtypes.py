"""Float dtypes: the one default, and the checks that every input shares one."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def float_dtype(dtype, what: str = "dtype") -> jnp.dtype:
    """`dtype` (default: JAX's default float) checked to be float32 or float64."""
    dtype = jnp.dtype(dtype or jnp.zeros(()).dtype)  # the one place the default is read
    if dtype not in (jnp.float32, jnp.float64):
        raise ValueError(f"{what} must be float32 or float64, got {dtype}")
    return dtype


def check_dtypes(**trees) -> None:
    """Raises ValueError unless every floating leaf of the named pytrees has one dtype,
    naming each argument's dtype (mixed float32/float64 fails deep inside JAX)."""
    found = {}
    for name, tree in trees.items():
        kinds = {jnp.dtype(x.dtype) for x in jax.tree.leaves(tree)
                 if hasattr(x, "dtype") and jnp.issubdtype(x.dtype, jnp.floating)}  # fmt: skip
        if kinds:
            found[name] = kinds
    if len(set().union(*found.values())) > 1:
        detail = ", ".join(f"{n}: {'/'.join(sorted(map(str, k)))}" for n, k in found.items())
        raise ValueError(f"mixed float dtypes ({detail}); build every input with one dtype")
