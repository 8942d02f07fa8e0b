"""Gradients through the closed-loop rollout: finite everywhere, descent, reparametrisation.

The check against central differences is in test_gradient_check.py.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest
from helpers import FAST_COMPILE, CompileEvents

import jaxarm as ja

NAMES = ja.tuning.TUNABLE_GAINS
UNIT_INTERVAL = [n for n in NAMES if ja.GAIN_DOMAINS[n] == ja.GAIN_DOMAINS["alpha1"]]


@pytest.mark.long  # a study over 100 variants (the gradient's values: test_gradient_check)
@pytest.mark.parametrize("integrator", ["rk4", "bosh3"])
def test_gradient_is_finite_over_random_variants(arm, tuning_setup, integrator):
    config, reference = tuning_setup(1.0)
    if integrator != "rk4":  # reverse mode through a bounded scan of each interval's steps
        config = dataclasses.replace(
            config, integrator=integrator, differentiable=True, max_evaluations=64
        )
    rng = np.random.default_rng(0)
    on_path = jnp.asarray(ja.paper_path().point(jnp.asarray(0.0)) - reference.initial_position)
    cases = []
    # Gains inside RK4's stability region at 0.01 s: K_r + (eps_r + δ)/eta_p below about
    # 2.8 · 0.127 kg m² / h ≈ 35 (past it the rollout chatters and its gradient overflows).
    for i in range(100):
        number = int(rng.choice([1, 2, 3, 4, 5]))
        case = ja.paper_case(number)
        gains = case.gains._replace(
            c1=jnp.asarray(rng.uniform(1, 20)), alpha1=jnp.asarray(rng.uniform(0.5, 0.99)),
            k_r=jnp.asarray(0.0 if number == 1 else rng.uniform(0, 30)),
            eta_p=jnp.asarray(rng.uniform(0.5, 1.0)),
        )  # fmt: skip
        offset = on_path if i % 4 == 0 else jnp.asarray(rng.normal(scale=0.05, size=3))
        cases.append(case._replace(gains=gains, initial_offset=offset))
    batch = ja.stack(cases)
    scale = ja.tuning.LossScale(jnp.asarray(0.01), jnp.asarray(5e4), jnp.asarray(1e5))

    def loss_one(raw, case):
        one = ja.tuning.TuneProblem(arm, jax.tree.map(lambda x: x[None], case), reference)
        return ja.tuning.rollout_loss(raw, one, config, ja.tuning.LossWeights(), scale)[0]

    # The gradient with respect to what is tuned: the unconstrained parameters. (A gain
    # at 0, such as K_r in law (13), maps to raw = -inf, where softplus' slope is 0.)
    raws = jax.vmap(lambda g: ja.tuning.gains_to_raw(g, NAMES))(batch.gains)
    # XLA -O0 without fusion emitters: a third of the compile, the same finiteness
    fast = FAST_COMPILE
    grads = jax.jit(jax.vmap(jax.grad(loss_one)), compiler_options=fast)(raws, batch)
    for leaf in jax.tree.leaves(grads):
        assert bool(jnp.all(jnp.isfinite(leaf)))


def test_a_few_adam_steps_lower_the_loss(arm, tuning_setup):
    config, reference = tuning_setup(2.0)
    train = ja.stack([ja.paper_case(4), ja.paper_case(5)])
    held = ja.stack([
        ja.paper_case(n)._replace(initial_offset=jnp.asarray(offset))
        for n, offset in ((4, [0.01, 0.0, -0.01]), (5, [-0.01, 0.01, 0.0]))
    ])  # fmt: skip
    optimizer = ja.tuning.make_optimizer(0.05, 4, "constant", clip_norm=1.0)
    lines = []
    _, history = ja.tuning.tune(
        ja.tuning.TuneProblem(arm, train, reference),
        ja.tuning.TuneProblem(arm, held, reference),
        config,
        ("c1", "c2", "c0", "phi", "k_r"), iterations=4, optimizer=optimizer, log=lines.append,
    )  # fmt: skip
    assert len(lines) == 4
    assert history.loss[-1] < history.loss[0]
    assert history.heldout_loss[-1] < history.heldout_loss[0]  # not only the training set

    # A second call with the same shapes (a notebook's next run) traces neither the
    # rollout nor its gradient again: only its own small optimizer step.
    with CompileEvents() as events:
        ja.tuning.tune(
            ja.tuning.TuneProblem(arm, train, reference),
            ja.tuning.TuneProblem(arm, held, reference),
            config,
            ("c1", "c2", "c0", "phi", "k_r"), iterations=1, optimizer=optax.adam(0.01),
            log=lambda line: None,
        )  # fmt: skip
    traced = events.traced
    assert traced and not any("loss" in name or "metrics" in name for name in traced), traced


def test_reparametrisation_round_trips_and_stays_admissible():
    gains = ja.make_gains()
    for scales in (None, ja.tuning.gain_scales(gains, NAMES[:-1])):
        raw = ja.tuning.gains_to_raw(gains, NAMES[:-1], scales)
        back = ja.tuning.raw_to_gains(raw, gains, scales)
        for name in NAMES[:-1]:
            np.testing.assert_allclose(getattr(back, name), getattr(gains, name), rtol=1e-12)
    # Scaled, every positive gain starts at raw = 0 and moves by the same fraction per unit.
    scales = ja.tuning.gain_scales(gains, NAMES[:-1])
    raw = ja.tuning.gains_to_raw(gains, NAMES[:-1], scales)
    positive = [n for n in NAMES[:-1] if n not in UNIT_INTERVAL]
    np.testing.assert_allclose(
        np.concatenate([np.ravel(raw[n]) for n in positive]), 0.0, atol=1e-12
    )
    moved = ja.tuning.raw_to_gains({n: raw[n] + 1.0 for n in positive}, gains, scales)
    ratios = np.concatenate([np.ravel(getattr(moved, n) / getattr(gains, n)) for n in positive])
    np.testing.assert_allclose(ratios, jax.nn.softplus(1.0) / np.log(2.0), rtol=1e-12)
    wild = {
        k: v + 50.0 * jnp.sign(jnp.sin(jnp.arange(v.size).reshape(v.shape) + 1))
        for k, v in raw.items()
    }
    wild_gains = ja.tuning.raw_to_gains(wild, gains)
    assert 0 < float(wild_gains.alpha1) <= 1 and 0 < float(wild_gains.alpha3) <= 1
    assert all(float(jnp.min(getattr(wild_gains, n))) >= 0 for n in NAMES[:-1])
    zero = ja.paper_case(4).gains  # ε_r = 0 in law (24): softplus⁻¹(0) = -inf, gradient 0
    with pytest.raises(ValueError, match="eps_r starts at 0"):
        ja.tuning.check_movable(zero, ("c1", "eps_r"))
    ja.tuning.check_movable(zero, ("c1", "alpha1"))  # the others can move
    with pytest.raises(ValueError, match="cannot tune"):
        ja.tuning.tune(None, None, None, ("alpha2",), iterations=1, optimizer=optax.sgd(1.0))


def test_the_rollouts_run_under_the_variants_configs_sim_settings(tmp_path):
    """A variants config's [sim] (integrator, step, ...) is what both the training and
    the held-out rollouts run under, not only its path duration; the training smooths
    the laws, the held-out runs them as printed; without [sim] settings, the defaults."""
    sim = '[sim]\nhorizon = 20.0\npath_duration = 1000.0\nintegrator = "ros2"\nstep = 0.005\n'
    (tmp_path / "v.toml").write_text(
        '[sweep]\nname = "v"\ncontrollers = [4]\nvariants = 2\n' + sim
        + '[params]\ntorque_scale = { dist = "uniform", low = 0.5, high = 1.5 }\n'
    )  # fmt: skip
    tune = '[tune]\nvariants = "v.toml"\nhorizon = 5.0\nheldout_horizon = 50.0\n'
    (tmp_path / "t.toml").write_text(tune)
    tc = ja.tuning.load_tune_config(str(tmp_path / "t.toml"))
    train, held = tc.training_config(), tc.heldout_config()
    assert train.integrator is ja.Integrator.ROS2 and held.integrator is ja.Integrator.ROS2
    assert train.step == held.step == 0.005
    assert (train.horizon, held.horizon) == (5.0, 50.0)
    assert train.smooth and not held.smooth and not train.record and not held.record
    plain = sim.replace('integrator = "ros2"\nstep = 0.005\n', "")
    (tmp_path / "v.toml").write_text((tmp_path / "v.toml").read_text().replace(sim, plain))
    tc = ja.tuning.load_tune_config(str(tmp_path / "t.toml"))
    assert tc.training_config() == ja.tuning.tuning_config(5.0, 1000.0)
    assert tc.heldout_config() == ja.SimConfig(horizon=50.0, path_duration=1000.0, record=False)
