"""Non-smooth scalar functions of the laws, with derivatives that stay finite.

sig(x)^α = sign(x)|x|^α has an infinite derivative at 0 for α < 1; |x| and the
sign have none there. The values are exactly the paper's; only the derivatives
used by `jax.grad` are regularised, as documented per function.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

# Below this |x| the derivative of sig(x)^α is taken at |x| = SIG_DERIVATIVE_FLOOR.
SIG_DERIVATIVE_FLOOR = 1e-6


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


def safe_sqrt(x: jax.Array) -> jax.Array:
    """sqrt(x) for x >= 0 with gradient 0 (not inf or NaN) at x = 0; NaN stays NaN."""
    positive = x > 0
    root = jnp.sqrt(jnp.where(positive, x, 1.0))
    return jnp.where(positive, root, jnp.where(jnp.isnan(x), x, 0.0))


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
