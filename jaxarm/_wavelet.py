"""The wavelet neural network of Eqs. (2)-(6) and its adaptive laws (25)-(27)."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp


class Wavelet(NamedTuple):
    """Wavelet network parameters (n inputs, m wavelets).

    Attributes:
        weight: (m, n) output weights Ŵ; f̂ = Ŵᵀ Ψ.
        dilation: (n, m) â.
        translation: (n, m) b̂.
    """

    weight: jax.Array
    dilation: jax.Array
    translation: jax.Array


def activations(dilation: jax.Array, translation: jax.Array, s: jax.Array) -> jax.Array:
    """(m,) Ψ^j(s) = Π_i ψ((s_i - b_ij) a_ij), ψ(z) = (1 - z²) exp(-z²/2) (Eqs. (2), (4))."""
    z2 = ((s[:, None] - translation) * dilation) ** 2
    return jnp.prod((1 - z2) * jnp.exp(-z2 / 2), axis=0)


def output(net: Wavelet, s: jax.Array) -> jax.Array:
    """(n,) f̂ = Ŵᵀ Ψ(s, â, b̂) (Eq. (19))."""
    return net.weight.T @ activations(net.dilation, net.translation, s)


def adaptation(net: Wavelet, s: jax.Array, eta_w, eta_a, eta_b) -> Wavelet:
    """Time derivatives of (Ŵ, â, b̂) by Eqs. (25)-(27).

    Ẇ = η_w Ψ sᵀ, ȧ = η_a Ψ_aᵀ Ŵ s, ḃ = η_b Ψ_bᵀ Ŵ s, with Ψ_a = ∂Ψ/∂a and
    Ψ_b = ∂Ψ/∂b (m × mn) applied by one vector-Jacobian product.
    """
    psi, pullback = jax.vjp(lambda a, b: activations(a, b, s), net.dilation, net.translation)
    grad_a, grad_b = pullback(net.weight @ s)
    return Wavelet(eta_w * psi[:, None] * s[None, :], eta_a * grad_a, eta_b * grad_b)
