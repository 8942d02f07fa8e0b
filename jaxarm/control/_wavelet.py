"""The wavelet neural network of Eqs. (2)-(6) and its adaptive laws (25)-(27)."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from ..physics.spatial import parts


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


def _factors(dilation: jax.Array, translation: jax.Array, s: jax.Array):
    """(offset s_i - b_ij, z_ij, exp(-z²/2), the n rows (m,) of ψ(z_ij)): the pieces of
    Ψ and of its derivatives, shared so that XLA computes them once per instant."""
    offset = s[:, None] - translation  # (n, m)
    z = offset * dilation
    gauss = jnp.exp(-0.5 * z * z)
    return offset, z, gauss, parts((1 - z * z) * gauss, 0)


def _running_products(factors):
    """[f_0, f_0 f_1, ..., f_0 ... f_{n-1}] as a chain of multiplies (no reduction)."""
    products = [factors[0]]
    for f in factors[1:]:
        products.append(products[-1] * f)
    return products


def activations(dilation: jax.Array, translation: jax.Array, s: jax.Array) -> jax.Array:
    """(m,) Ψ^j(s) = Π_i ψ((s_i - b_ij) a_ij), ψ(z) = (1 - z²) exp(-z²/2) (Eqs. (2), (4))."""
    return _running_products(_factors(dilation, translation, s)[3])[-1]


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
    offset, z, gauss, factors = _factors(net.dilation, net.translation, s)
    # Π_{k≠i} ψ(z_kj) from running products from both ends (ψ may be 0: no division);
    # the forward chain's last is Ψ, the same operations as in `output`.
    prefix = _running_products(factors)
    suffix = _running_products(factors[::-1])[::-1]  # suffix[i] = Π_{k>=i}
    ones = jnp.ones_like(factors[0])
    before = [ones, *prefix[:-1]]
    after = [*suffix[1:], ones]
    others = jnp.stack([b * a for b, a in zip(before, after, strict=True)])  # (n, m)
    psi = prefix[-1]  # (m,) Ψ
    slope = others * z * (z * z - 3) * gauss * (net.weight @ s)  # c_j ∂Ψ^j/∂z_ij
    return Wavelet(
        eta_w * psi[:, None] * s[None, :], eta_a * slope * offset, -eta_b * slope * net.dilation
    )
