"""Initial scan carries that keep the batch axis and tangent of the inputs.

Under `vmap` (and `jvp`), `lax.scan` finds by a fixpoint which carries are batched
(have nonzero tangents): a carry that starts as a constant, such as `jnp.zeros(6)`,
but leaves the body batched makes it batch (differentiate) the body again, and in
the closed loop's four nested scans (records, RK4 steps, stages, links) the passes
multiply. Zeros made from an input x as `0 * x` are batched and differentiated like
x, so each scan's batching settles in one pass: the forward closed loop traces in a
third of the time, the tuning gradient in a fifth to a third less. The cost is one
fused multiply per carry; a NaN in x stays a NaN.
"""

from __future__ import annotations

import jax


def zeros_like_carry(x: jax.Array) -> jax.Array:
    """Zeros shaped like `x` that carry its batch axis and tangent (`0 * x`)."""
    return 0 * x
