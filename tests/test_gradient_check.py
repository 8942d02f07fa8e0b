"""The gradient of a 10 s rollout loss against central differences, for every tuned gain.

In a file of its own so that pytest-xdist runs it beside the other tuning tests.
"""

import jax
import jax.flatten_util
import jax.numpy as jnp
import numpy as np

import jaxarm as ja

NAMES = ja.tuning.TUNABLE_GAINS


def test_gradient_matches_central_differences(arm, tuning_setup):
    config, reference = tuning_setup(10.0)
    # Case 1's law has eps_r, case 4's the rest: tune every gain on a case 4 whose
    # robust term also carries a small eps_r, so that each gain is felt. (A large one
    # would chatter: (K_r + eps_r/eta_p) h / 0.127 kg m^2 past RK4's stability limit
    # 2.8, and the linearised rollout, hence the gradient, grows without bound.)
    # The disturbances switch on at 2.5 s and the start is off the path: with the paper's
    # 50 s onset the loop stays near s = 0, K_r, φ and the network's rates move the loss by
    # ~1e-9 and central differences drown in rounding.
    case = ja.paper_case(4, eps_r=0.01, eta_p=0.3)
    case = case._replace(
        disturbance=case.disturbance._replace(onset=jnp.asarray(2.5)),
        initial_offset=jnp.asarray([0.01, -0.01, 0.01]),
    )
    problem = ja.tuning.TuneProblem(arm, ja.stack([case]), reference)
    weights = ja.tuning.LossWeights(peak_torque=0.1, chattering=0.01)
    scale = ja.tuning.LossScale(jnp.asarray(0.01), jnp.asarray(5e4), jnp.asarray(1e5))
    raw = ja.tuning.gains_to_raw(case.gains, NAMES)

    def loss(r):
        return ja.tuning.rollout_loss(r, problem, config, weights, scale)[0]

    grad = jax.jit(jax.grad(loss))(raw)
    flat, unravel = jax.flatten_util.ravel_pytree(raw)
    p = flat.shape[0]
    # Central differences err by ~eps² (truncation) plus ~1e-13/eps (rounding): the
    # small learning-rate gains want the larger step, the strongly curved 1/K_F the
    # smaller. Each gain is judged on the better of two steps, both in one batch.
    eps = jnp.concatenate(
        [1e-5 * jnp.maximum(1.0, jnp.abs(flat)), 1e-4 * jnp.maximum(1.0, jnp.abs(flat))]
    )
    shifts = jnp.concatenate([jnp.eye(p), jnp.eye(p)]) * eps[:, None]  # (2P, P)
    probes = jnp.concatenate([flat + shifts, flat - shifts])  # (4P, P)
    losses = jax.jit(jax.vmap(lambda f: loss(unravel(f))))(probes)
    fd = ((losses[: 2 * p] - losses[2 * p :]) / (2 * eps)).reshape(2, p)
    ad = jax.flatten_util.ravel_pytree(grad)[0]
    assert bool(jnp.all(jnp.abs(ad) > 1e-6)), "every tuned gain must influence the loss"
    rel = np.min(np.abs(np.asarray(ad - fd)) / np.abs(np.asarray(fd)), axis=0)
    assert rel.max() <= 1e-4, dict(zip(range(p), rel.round(8), strict=True))
