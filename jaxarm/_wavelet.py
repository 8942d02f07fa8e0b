"""The wavelet neural network of Eqs. (2)-(6) and its adaptive laws (25)-(27)."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from ._spatial import parts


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
    Ψ_b = ∂Ψ/∂b (m × mn) in closed form: ∂Ψ^j/∂z_ij = ψ'(z_ij) Π_{k≠i} ψ(z_kj) with
    z_ij = (s_i - b_ij) a_ij and ψ'(z) = z (z² - 3) exp(-z²/2). No autodiff inside
    the loop, so a gradient through a rollout stays first order here
    (`jaxarm.oracle.adaptation_by_vjp` is the vector-Jacobian product it replaces).
    """
    offset = s[:, None] - net.translation  # (n, m)
    z = offset * net.dilation
    gauss = jnp.exp(-0.5 * z * z)
    factors = parts((1 - z * z) * gauss, 0)  # n rows of (m,) ψ(z_ij)
    # Π_{k≠i} ψ(z_kj) from prefix and suffix products (ψ may be 0: no division).
    n = len(factors)
    prefix, suffix = [jnp.ones_like(factors[0])], [jnp.ones_like(factors[0])]
    for i in range(n - 1):
        prefix.append(prefix[-1] * factors[i])
        suffix.append(suffix[-1] * factors[n - 1 - i])
    others = jnp.stack([prefix[i] * suffix[n - 1 - i] for i in range(n)])  # (n, m)
    psi = prefix[-1] * factors[-1]  # (m,) Ψ
    slope = others * z * (z * z - 3) * gauss * (net.weight @ s)  # c_j ∂Ψ^j/∂z_ij
    return Wavelet(
        eta_w * psi[:, None] * s[None, :], eta_a * slope * offset, -eta_b * slope * net.dilation
    )


def adaptation_by_vjp(net: Wavelet, s: jax.Array, eta_w, eta_a, eta_b) -> Wavelet:
    """`adaptation` with Ψ_a, Ψ_b by one vector-Jacobian product of `activations`
    (the first implementation, kept as the test oracle)."""
    psi, pullback = jax.vjp(lambda a, b: activations(a, b, s), net.dilation, net.translation)
    grad_a, grad_b = pullback(net.weight @ s)
    return Wavelet(eta_w * psi[:, None] * s[None, :], eta_a * grad_a, eta_b * grad_b)
