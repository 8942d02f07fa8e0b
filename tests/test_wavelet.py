"""The adaptive laws (25)-(27) in closed form against the vector-Jacobian product they
replace (`jaxarm.oracle.adaptation_by_vjp`)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxarm as ja
from jaxarm import oracle


def random_net(rng, n=6, m=8, dtype=jnp.float64):
    as_ = lambda x: jnp.asarray(x, dtype)
    return ja.Wavelet(
        weight=as_(rng.normal(size=(m, n))),
        dilation=as_(rng.uniform(0.2, 2.0, size=(n, m))),
        translation=as_(rng.normal(size=(n, m))),
    )


@pytest.mark.parametrize("dtype", [jnp.float64, jnp.float32])
def test_closed_form_matches_the_vjp(dtype):
    rng = np.random.default_rng(3)
    gains = (jnp.asarray(0.7, dtype), jnp.asarray(1.3, dtype), jnp.asarray(0.4, dtype))
    law = jax.jit(jax.vmap(lambda net, s: ja.control.adaptation(net, s, *gains)))
    ref = jax.jit(jax.vmap(lambda net, s: oracle.adaptation_by_vjp(net, s, *gains)))
    nets = [random_net(rng, dtype=dtype) for _ in range(16)]
    s = jnp.asarray(rng.normal(size=(16, 6)), dtype)
    # Put one input of the first network exactly on a zero of ψ (z = 1), where a
    # leave-one-out product by division would fail.
    first = nets[0]
    nets[0] = first._replace(
        translation=first.translation.at[2, 5].set(s[0, 2] - 1 / first.dilation[2, 5])
    )
    batch = jax.tree.map(lambda *x: jnp.stack(x), *nets)
    got, want = law(batch, s), ref(batch, s)
    tol = 1e-12 if dtype == jnp.float64 else 2e-5
    for g, w in zip(got, want, strict=True):
        assert g.dtype == dtype
        scale = float(jnp.max(jnp.abs(w)))
        assert float(jnp.max(jnp.abs(g - w))) <= tol * scale
