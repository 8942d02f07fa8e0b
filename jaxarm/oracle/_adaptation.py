"""The adaptive laws (25)-(27) with the network's derivatives by autodiff."""

from __future__ import annotations

import jax

from ..control._wavelet import Wavelet, activations


def adaptation_by_vjp(net: Wavelet, s: jax.Array, eta_w, eta_a, eta_b) -> Wavelet:
    """`adaptation` with Ψ_a, Ψ_b by one vector-Jacobian product of `activations`
    (the first implementation, kept as the test oracle)."""
    psi, pullback = jax.vjp(lambda a, b: activations(a, b, s), net.dilation, net.translation)
    grad_a, grad_b = pullback(net.weight @ s)
    return Wavelet(eta_w * psi[:, None] * s[None, :], eta_a * grad_a, eta_b * grad_b)
