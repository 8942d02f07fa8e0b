"""Helpers shared by the tests."""

import jax
import numpy as np

# XLA options for the tests whose runs are short and whose time is compiling: LLVM at -O0
# and the classic emitters about halve the compile. As compiler options and as XLA_FLAGS.
FAST_COMPILE = {"xla_backend_optimization_level": 0, "xla_cpu_use_fusion_emitters": False}
FAST_COMPILE_FLAGS = " ".join(f"--{k}={str(v).lower()}" for k, v in FAST_COMPILE.items())

# The whole suite's XLA flags (conftest sets them before jax is imported): the classic
# emitters alone halve a closed loop's compile (11 s to 6 s) and run it as fast; LLVM -O0
# too would cut the compile further but make the long runs several times slower.
SUITE_XLA_FLAGS = "--xla_cpu_use_fusion_emitters=false"


def tree_allclose(actual, expected, *, rtol=1e-7, atol=0.0, equal_nan=True) -> None:
    """Asserts two pytrees have the same structure and allclose leaves, naming the leaf
    (NaN in the same place in both is equal: a metric undefined in both)."""
    paths, tree = jax.tree_util.tree_flatten_with_path(actual)
    expected_leaves, expected_tree = jax.tree_util.tree_flatten(expected)
    assert tree == expected_tree, f"structures differ: {tree} vs {expected_tree}"
    for (path, a), b in zip(paths, expected_leaves, strict=True):
        np.testing.assert_allclose(
            np.asarray(a), np.asarray(b), rtol=rtol, atol=atol, equal_nan=equal_nan,
            err_msg=jax.tree_util.keystr(path),
        )  # fmt: skip


class CompileEvents:
    """Records the names of the functions JAX traces and compiles while it is active.

    with CompileEvents() as events: ...; then events.traced and events.compiled.
    """

    TRACE = "/jax/core/compile/jaxpr_trace_duration"
    COMPILE = "/jax/core/compile/backend_compile_duration"

    def __init__(self):
        self.traced: list[str] = []
        self.compiled: list[str] = []

    def _listen(self, event, duration, fun_name=None, **_):
        if event == self.TRACE:
            self.traced.append(fun_name)
        elif event == self.COMPILE:
            self.compiled.append(fun_name)

    def __enter__(self):
        jax.monitoring.register_event_duration_secs_listener(self._listen)
        return self

    def __exit__(self, *exc):
        jax.monitoring.unregister_event_duration_listener(self._listen)
