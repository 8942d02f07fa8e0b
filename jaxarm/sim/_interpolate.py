"""The reference between its samples: quintic Hermite interpolation."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from ._path import Reference

# Quintic Hermite basis on [0, 1], one row per node value (y0, h y0', h² y0'', y1, h y1',
# h² y1''), one column per power u^0 .. u^5.
_HERMITE5 = np.array(
    [
        [1, 0, 0, -10, 15, -6],
        [0, 1, 0, -6, 8, -3],
        [0, 0, 0.5, -1.5, 1.5, -0.5],
        [0, 0, 0, 10, -15, 6],
        [0, 0, 0, -4, 7, -3],
        [0, 0, 0, 0.5, -1, 0.5],
    ]
)


def desired_at(reference: Reference, t, spacing: float):
    """(θ_d, θ̇_d, θ̈_d) at any time t from the reference's samples, `spacing` s apart.

    The quintic Hermite interpolant of (θ_d, θ̇_d, θ̈_d) at the two samples around t,
    with its first two derivatives: it matches all three at every sample and is C² in
    between, with errors O(spacing⁶), O(spacing⁵) and O(spacing⁴) (the reference is
    C², its samples from the IK). The adaptive integrators evaluate the loop at times
    off the sample grid.
    """
    dtype = reference.q.dtype
    last = reference.q.shape[0] - 2
    i = jnp.clip(jnp.floor(t / spacing).astype(jnp.int32), 0, last)
    u = t / spacing - i.astype(dtype)
    powers = [jnp.ones_like(u), u, u * u, u**3, u**4, u**5]
    basis = jnp.asarray(_HERMITE5, dtype)
    value = sum(p * basis[:, k] for k, p in enumerate(powers))
    slope = sum(k * powers[k - 1] * basis[:, k] for k in range(1, 6)) / spacing
    curve = sum(k * (k - 1) * powers[k - 2] * basis[:, k] for k in range(2, 6)) / spacing**2
    h = jnp.asarray(spacing, dtype)
    q, qd, qdd = reference.q, reference.qd, reference.qdd
    nodes = (q[i], h * qd[i], h * h * qdd[i], q[i + 1], h * qd[i + 1], h * h * qdd[i + 1])

    def mix(weights):
        return sum(w * n for w, n in zip(weights, nodes, strict=True))

    return mix(value), mix(slope), mix(curve)
