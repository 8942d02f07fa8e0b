"""The water's current in time: steady, or varying as a first-order Gauss-Markov process.

A varying current keeps its heading and depth profile; its speed is
u(t) = ū + δ(t), δ a stationary Gaussian-like process of standard deviation σ and
autocorrelation E[δ(t) δ(t + s)] ≈ σ² exp(-|s|/τ): the first-order Gauss-Markov
(Ornstein-Uhlenbeck) process UUV Simulator integrates step by step. Here it is a sum of
J cosines with random frequencies and phases (the randomised spectral representation):

    δ(t) = σ √(2/J) Σ_j cos(ω_j t + φ_j),

ω_j drawn from the process's spectral density 2τ / (π (1 + ω²τ²)) (Cauchy, so that
E[cos ω s] = exp(-|s|/τ)), cut off at a bandwidth ω_c (the unbounded spectrum has an
unbounded acceleration), and φ_j uniform. Every realization is a smooth function of t
that any integrator, fixed or adaptive, can step through and differentiate, with the
current's acceleration δ̇(t) in closed form; its variance is σ² exactly and its
autocorrelation that of the process cut off at ω_c. The draws (quantiles of ω_j and
φ_j) are an `Arm` field, so a sweep gives each variant its own.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

DEFAULT_CURRENT_TIME_CONSTANT = 20.0  # s, τ of the speed's variation
DEFAULT_CURRENT_BANDWIDTH = 1.0  # rad/s, ω_c: no variation faster than this
DEFAULT_CURRENT_MODES = 32  # J cosines


def current_draws(seed: int, modes: int = DEFAULT_CURRENT_MODES) -> np.ndarray:
    """(2, modes) numbers in [0, 1): the quantiles of the frequencies and the phases of
    one realization, from `seed`."""
    return np.random.default_rng([int(seed), 0x6A61]).random((2, modes))


class CurrentLaw(NamedTuple):
    """The current as a function of time (see the module docstring).

    Attributes:
        direction: (3,) unit heading in the base frame.
        speed: () ū, m/s.
        amplitude: () σ √(2/J), m/s, or None for a steady current.
        frequency: (J,) ω_j, rad/s, or None.
        phase: (J,) φ_j, rad, or None.
    """

    direction: jax.Array
    speed: jax.Array
    amplitude: jax.Array | None = None
    frequency: jax.Array | None = None
    phase: jax.Array | None = None

    @property
    def varies(self) -> bool:
        return self.amplitude is not None

    def at(self, t) -> tuple[jax.Array, jax.Array | None]:
        """((3,) the current's velocity at time t, m/s, (3,) its acceleration, m/s², or
        None for a steady current), at a depth factor of 1."""
        if not self.varies:
            return self.speed * self.direction, None
        angle = self.frequency * t + self.phase
        variation = self.amplitude * jnp.sum(jnp.cos(angle))
        rate = -self.amplitude * jnp.sum(self.frequency * jnp.sin(angle))
        return (self.speed + variation) * self.direction, rate * self.direction


def current_law(arm) -> CurrentLaw | None:
    """The current of `arm` (an `Arm`) in time, or None in still water."""
    if arm.current_speed is None:
        return None
    h = arm.current_heading
    direction = jnp.stack([jnp.cos(h), jnp.sin(h), jnp.zeros_like(h)])
    if arm.current_variation is None:
        return CurrentLaw(direction, arm.current_speed)
    quantile, phase = arm.current_draws[0], arm.current_draws[1]
    tau = arm.current_time_constant
    # The Cauchy quantile on [0, ω_c]: ω = tan(u atan(ω_c τ)) / τ.
    frequency = jnp.tan(quantile * jnp.arctan(arm.current_bandwidth * tau)) / tau
    amplitude = arm.current_variation * np.sqrt(2.0 / quantile.shape[-1])
    return CurrentLaw(direction, arm.current_speed, amplitude, frequency, 2 * jnp.pi * phase)


def current_at(arm, t) -> tuple[jax.Array, jax.Array] | None:
    """((3,) velocity, m/s, (3,) acceleration, m/s²) of `arm`'s current at time `t` (s),
    in the base frame at a depth factor of 1 (`Arm.current_profile`); None in still
    water. A steady current's acceleration is zero."""
    law = current_law(arm)
    if law is None:
        return None
    velocity, acceleration = law.at(jnp.asarray(t, arm.dtype))
    return velocity, jnp.zeros_like(velocity) if acceleration is None else acceleration
