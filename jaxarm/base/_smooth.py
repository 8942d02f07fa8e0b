"""Non-smooth scalar functions of the laws, with derivatives that stay finite.

sig(x)^α = sign(x)|x|^α has an infinite derivative at 0 for α < 1; |x| and the
sign have none there. The values are exactly the paper's; only the derivatives
used by `jax.grad` are regularised, as documented per function.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

# Below this |x| the derivative of sig(x)^α is taken at |x| = SIG_DERIVATIVE_FLOOR.
# Far below any error the loop resolves: joint errors of 1e-7 rad are common once it
# tracks, and a floor of 1e-6 biased the gradients of c1, α3 and the adaptive gains
# by 1e-4 to 1e-2 against central differences. At 1e-12 the derivative stays finite
# (at most α·1e12^(1-α)) and matches them.
SIG_DERIVATIVE_FLOOR = 1e-12


@jax.custom_jvp
def sig(x: jax.Array, alpha: jax.Array) -> jax.Array:
    """sign(x) |x|^α element-wise; sig(x)^1 = x."""
    return jnp.sign(x) * jnp.abs(x) ** alpha


@sig.defjvp
def _sig_jvp(primals, tangents):
    x, alpha = primals
    dx, dalpha = tangents
    magnitude = jnp.abs(x)
    floored = jnp.maximum(magnitude, SIG_DERIVATIVE_FLOOR)
    y = jnp.sign(x) * magnitude**alpha
    # d/dx = α |x|^(α-1), capped at the floor; d/dα = sig(x)^α log|x| (0 at x = 0).
    dy_dx = alpha * floored ** (alpha - 1)
    log_mag = jnp.log(floored)
    return y, dy_dx * dx + y * log_mag * dalpha


def smooth_sig(x: jax.Array, alpha: jax.Array, width: float) -> jax.Array:
    """x (x² + w²)^((α-1)/2): sig(x)^α away from |x| ~ w, infinitely smooth at 0.

    For tuning: sig's cusp at 0 (slope → ∞ for α < 1) makes a rollout only piecewise
    smooth in the gains, and central differences that straddle a zero crossing of an
    error or surface component disagree with the gradient.
    """
    return x * (x * x + width * width) ** ((alpha - 1) / 2)


def safe_sqrt(x: jax.Array) -> jax.Array:
    """sqrt(x) for x >= 0 with gradient 0 (not inf or NaN) at x = 0; NaN stays NaN."""
    positive = x > 0
    root = jnp.sqrt(jnp.where(positive, x, 1.0))
    return jnp.where(positive, root, jnp.where(jnp.isnan(x), x, 0.0))


def smooth_abs(x: jax.Array, width: float) -> jax.Array:
    """sqrt(x² + w²) - w: |x| minus at most w, with a continuous derivative at 0.

    For tuning: summed over every step of a rollout, the kinks of |x| at its zero
    crossings make the loss only piecewise smooth, and central differences that
    straddle one disagree with the gradient.
    """
    return jnp.sqrt(x * x + width * width) - width


def smooth_max(a: jax.Array, b: jax.Array, width: float) -> jax.Array:
    """(a + b + sqrt((a - b)² + w²)) / 2: max(a, b) plus at most w/2, smooth where a = b."""
    return 0.5 * (a + b + jnp.sqrt((a - b) ** 2 + width * width))


def saturation(s: jax.Array, width: jax.Array, smooth: bool = False) -> jax.Array:
    """sat of Eq. (32): tanh(s/η) inside |s| < η, sign(s) outside.

    Args:
        s: values.
        width: boundary-layer width η_p > 0.
        smooth: if True use tanh(s/η) everywhere (continuous; for gradient-based
            tuning, where the jump from tanh(1) to 1 at |s| = η has no derivative).

    Returns:
        sat(s), in [-1, 1].
    """
    inside = jnp.tanh(s / width)
    if smooth:
        return inside
    return jnp.where(jnp.abs(s) < width, inside, jnp.sign(s))


class Smoothing(NamedTuple):
    """Widths of the smoothed laws and metrics of `SimConfig(smooth=True)` (tuning only).

    Attributes:
        dead_zone: relative width of the sigmoid edge of the dead zone of (31).
        abs: width of sqrt(s² + w²) - w for |s| in ‖s‖₁, rad/s.
        sig: width of x (x² + w²)^((α-1)/2) for sig(x)^α in the surfaces, rad and rad/s.
        torque: width of the smoothed |τ| and max in the peak-torque and TV(τ) metrics, N m.
    """

    dead_zone: float = 0.1
    abs: float = 1e-3
    sig: float = 1e-5
    torque: float = 1e-2
