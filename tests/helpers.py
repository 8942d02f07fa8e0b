"""Helpers shared by the tests."""

import jax
import numpy as np


def tree_allclose(actual, expected, *, rtol=1e-7, atol=0.0, equal_nan=False) -> None:
    """Asserts two pytrees have the same structure and allclose leaves, naming the leaf."""
    paths, tree = jax.tree_util.tree_flatten_with_path(actual)
    expected_leaves, expected_tree = jax.tree_util.tree_flatten(expected)
    assert tree == expected_tree, f"structures differ: {tree} vs {expected_tree}"
    for (path, a), b in zip(paths, expected_leaves, strict=True):
        np.testing.assert_allclose(
            np.asarray(a), np.asarray(b), rtol=rtol, atol=atol, equal_nan=equal_nan,
            err_msg=jax.tree_util.keystr(path),
        )  # fmt: skip
