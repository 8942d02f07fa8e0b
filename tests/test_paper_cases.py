"""The paper's qualitative results (Section 4) over the first 400 s of its 1000 s scenario.

The path still takes 1000 s; everything the paper shows happens by then (switch-on at
50 s, recovery, the force estimate converged by 300 s), at 2.5x less test time.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import RUN_FAST

import jaxarm as ja

# One batch of four variants serves the tests below.
VARIANTS = ("case1", "case4", "case5", "constant_force")


@pytest.fixture(scope="module")
def paper_runs(arm):
    config = ja.SimConfig(horizon=400.0, path_duration=1000.0)
    reference = ja.make_reference(arm, config)
    case1 = ja.paper_case(1)
    constant = case1._replace(disturbance=case1.disturbance._replace(torque=jnp.zeros(6)))
    batch = ja.stack([case1, ja.paper_case(4), ja.paper_case(5), constant])
    # 4 x 40 000 steps: a long run, so compiled with LLVM's optimisations (see helpers)
    run = jax.jit(ja.vmap_simulate(batch_arm=False), static_argnums=3, compiler_options=RUN_FAST)
    out = run(arm, batch, reference, config, None, None)
    return {
        name: jax.tree.map(lambda x, i=i: np.asarray(x[i]), out) for i, name in enumerate(VARIANTS)
    }


def error_norm(records):
    return np.linalg.norm(records.position - records.desired, axis=1)


@pytest.mark.parametrize("name", ["case1", "case4", "case5"])
def test_steady_tracking_and_recovery(paper_runs, name):
    run = paper_runs[name]
    t, err = run.records.time, error_norm(run.records)
    assert not run.metrics.diverged
    assert err[t >= 150].max() < 5e-3
    assert err[(t > 50) & (t < 60)].max() > err[(t > 40) & (t < 50)].max()  # the switch-on shows
    assert err[t >= 80].max() < 5e-3  # back below 5 mm within 30 s of the switch-on
    assert run.metrics.settling_time < 30.0


def test_force_estimate_converges_with_exact_model(paper_runs):
    run = paper_runs["constant_force"].records
    late = run.time > 300
    force_error = np.linalg.norm(run.f_hat - run.f_ext, axis=1)[late]
    assert force_error.max() < 0.05 * np.linalg.norm([40.0, 50.0, 0.0])


@pytest.mark.long
def test_exact_model_without_disturbance_drives_s_to_zero(arm):
    # Law (13)'s eps_r/eta_p = 100 on the 0.127 kg m² wrist is past RK4's stability limit
    # at 0.01 s: s_6 chatters there at about eta_p (invisible in the position, which joint
    # 6 does not move). At 0.0025 s it is inside, and s goes to zero on every joint.
    config = ja.SimConfig(horizon=200.0, step=0.0025, path_duration=1000.0)
    reference = ja.make_reference(arm, config)
    case1 = ja.paper_case(1)
    quiet = case1._replace(disturbance=case1.disturbance._replace(
        torque=jnp.zeros(6), force=jnp.zeros(3)))  # fmt: skip
    run = ja.simulate_jit(arm, quiet, reference, config)
    records = jax.tree.map(np.asarray, run.records)
    late = records.time > 150
    assert np.abs(records.surface[late]).max() < 1e-3
    assert np.abs(records.surface[-1]).max() < 1e-5
    assert error_norm(records)[late].max() < 1e-3
