"""`LoopState`: what evolves in the closed loop."""

from __future__ import annotations

from typing import NamedTuple

import jax

from ._wavelet import Wavelet


class LoopState(NamedTuple):
    """The evolving closed-loop state.

    Attributes:
        q, qd: (n,) joint angles and velocities.
        int_error: (n,) ∫ sig(θ_e)^α₁.
        int_rate: (n,) ∫ sig(θ̇_e)^α₂ (from θ_e(0) in the literal reading of case 2).
        int_surface: (n,) ∫ sig(s_c)^α₃.
        net: `Wavelet` estimates (Ŵ, â, b̂).
        delta: () δ̂_r.
        force: (3,) F̂.
    """

    q: jax.Array
    qd: jax.Array
    int_error: jax.Array
    int_rate: jax.Array
    int_surface: jax.Array
    net: Wavelet
    delta: jax.Array
    force: jax.Array
