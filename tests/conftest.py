import os
import shutil
import tempfile

# One XLA compilation cache for the whole run, shared by the xdist workers and the
# processes the tests start (CLI runs, notebook kernels), which inherit the variable:
# a restarted sweep process reads what the first one compiled. JAXARM_TEST_CACHE=DIR
# keeps the cache between runs (a warm rerun compiles almost nothing). Set before
# jax is imported, which reads it then.
_OWN_CACHE = "JAX_COMPILATION_CACHE_DIR" not in os.environ
if _OWN_CACHE:
    os.environ["JAX_COMPILATION_CACHE_DIR"] = os.environ.get(
        "JAXARM_TEST_CACHE"
    ) or tempfile.mkdtemp(prefix="jaxarm-xla-cache-")

# Compiling is most of the suite's time: every test process, and the processes it starts,
# compiles with `SUITE_XLA_FLAGS` (LLVM -O0, XLA's classic emitters), the same numbers to
# rounding. JAXARM_TEST_XLA_FLAGS overrides them ("" for XLA's defaults).
from helpers import SUITE_XLA_FLAGS  # noqa: E402

_TEST_FLAGS = os.environ.get("JAXARM_TEST_XLA_FLAGS", SUITE_XLA_FLAGS)
os.environ["XLA_FLAGS"] = " ".join(filter(None, (os.environ.get("XLA_FLAGS", ""), _TEST_FLAGS)))

import jax  # noqa: E402
import pytest  # noqa: E402

import jaxarm as ja  # noqa: E402

# float64 is switched on by the tests, the CLI and the notebooks, never at import.
jax.config.update("jax_enable_x64", True)


@pytest.fixture(scope="module")
def arm():
    """The paper's arm, float64."""
    return ja.paper_arm()


@pytest.fixture
def tuning_setup(arm):
    """horizon -> (SimConfig for tuning rollouts, its Reference) on the paper's path."""

    def make(horizon):
        config = ja.tuning.tuning_config(horizon)
        return config, ja.make_reference(arm, config)

    return make


def pytest_unconfigure(config):
    """The controller removes the run's cache (workers leave it to the controller)."""
    if _OWN_CACHE and "JAXARM_TEST_CACHE" not in os.environ and not hasattr(config, "workerinput"):
        shutil.rmtree(os.environ["JAX_COMPILATION_CACHE_DIR"], ignore_errors=True)
