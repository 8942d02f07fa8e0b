"""Helpers shared by the tests."""

import jax
import numpy as np

# The whole suite's XLA options (conftest sets them as XLA_FLAGS before jax is imported, so
# the processes the tests start inherit them): LLVM at -O0 and XLA's classic CPU emitters.
# Compiling is most of the suite's time and most of its runs are short: measured on the
# 2-core machine, the default suite takes 17 % less worker time than with the classic
# emitters alone (1198 s against 1438 s), the same numbers to rounding.
FAST_COMPILE = {"xla_backend_optimization_level": 0, "xla_cpu_use_fusion_emitters": False}
FAST_COMPILE_FLAGS = " ".join(f"--{k}={str(v).lower()}" for k, v in FAST_COMPILE.items())
SUITE_XLA_FLAGS = FAST_COMPILE_FLAGS
# The few tests whose rollouts are long (hundreds of simulated seconds) compile their
# program with LLVM's optimisations back on (`jax.jit(..., compiler_options=RUN_FAST)`):
# at -O0 the paper's 400 s batch runs twice as long as it takes to compile optimised.
RUN_FAST = {"xla_backend_optimization_level": 3, "xla_cpu_use_fusion_emitters": False}
# XLA's own defaults, what a user's program compiles with (the suite's flags override them):
# for the tests of two programs computing the same numbers bit for bit, which holds under
# these options but not at -O0 with the classic emitters (they split the fusions apart).
USER_COMPILE = {"xla_backend_optimization_level": 3, "xla_cpu_use_fusion_emitters": True}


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


# The smallest sweep: one variant of case 4 over 0.1 s; compiling is all its time. Its name,
# "tiny", comes from the file it is written to (tiny.toml).
TINY_SWEEP = """
[sweep]
controllers = [4]
variants = 1
chunk = 1

[sim]
horizon = 0.1

[params]
torque_scale = { dist = "uniform", low = 0.9, high = 1.1 }
"""
