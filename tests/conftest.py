import jax
import pytest

import jaxarm as ja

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
        config = ja.tuning_config(horizon)
        return config, ja.make_reference(arm, config)

    return make
