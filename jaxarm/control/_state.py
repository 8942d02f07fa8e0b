"""`LoopState`: what evolves in the fixed-base closed loop: the plant's joints and the arm
controller's own state."""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import jax

if TYPE_CHECKING:
    from ._sliding_mode import ArmControllerState
    from ._wavelet import Wavelet


class LoopState(NamedTuple):
    """The evolving closed-loop state: the plant's and the controller's side by side.

    Its leaves, flattened, are q, q̇, then the controller's (∫ sig(θ_e)^α₁, ∫ sig(θ̇_e)^α₂,
    ∫ sig(s_c)^α₃, the network's Ŵ, â, b̂, δ̂_r, F̂).

    Attributes:
        q, qd: (n,) joint angles and velocities.
        controller: `ArmControllerState`, what `SlidingModeArm` integrates.

    The controller's fields read through it too (`int_error`, `int_rate`, `int_surface`,
    `net`, `delta`, `force`: read-only, `controller`'s).
    """

    q: jax.Array
    qd: jax.Array
    controller: ArmControllerState

    @property
    def int_error(self) -> jax.Array:
        """(n,) ∫ sig(θ_e)^α₁."""
        return self.controller.int_error

    @property
    def int_rate(self) -> jax.Array:
        """(n,) ∫ sig(θ̇_e)^α₂ (from θ_e(0) in the literal reading of case 2)."""
        return self.controller.int_rate

    @property
    def int_surface(self) -> jax.Array:
        """(n,) ∫ sig(s_c)^α₃."""
        return self.controller.int_surface

    @property
    def net(self) -> Wavelet:
        """`Wavelet` estimates (Ŵ, â, b̂)."""
        return self.controller.net

    @property
    def delta(self) -> jax.Array:
        """() δ̂_r."""
        return self.controller.delta

    @property
    def force(self) -> jax.Array:
        """(3,) F̂."""
        return self.controller.force
