"""Small dense linear algebra, unrolled into elementwise arithmetic.

Under `vmap` a LAPACK call per 6x6 system is a custom call per batch; written out
entry by entry, the factorisation and the two triangular solves fuse into a few
loops over the batch.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def cholesky_solve(matrix: jax.Array, rhs: jax.Array) -> jax.Array:
    """x with `matrix` x = `rhs`, for a small symmetric positive-definite `matrix`.

    Only the lower triangle of `matrix` is read. A matrix that is not positive
    definite gives NaN (as LAPACK's failure would), which the closed loop reports
    as a divergence.

    Args:
        matrix: (n, n), n small (unrolled: n² / 2 scalar steps).
        rhs: (n,).

    Returns:
        (n,) solution.
    """
    n = rhs.shape[-1]
    low = [[None] * n for _ in range(n)]
    inv_diag = [None] * n
    for j in range(n):
        pivot = matrix[j, j] - sum((low[j][k] ** 2 for k in range(j)), start=0.0)
        inv_diag[j] = jax.lax.rsqrt(pivot)
        low[j][j] = pivot * inv_diag[j]
        for i in range(j + 1, n):
            total = matrix[i, j] - sum((low[i][k] * low[j][k] for k in range(j)), start=0.0)
            low[i][j] = total * inv_diag[j]
    y = [None] * n
    for i in range(n):
        y[i] = (rhs[i] - sum((low[i][k] * y[k] for k in range(i)), start=0.0)) * inv_diag[i]
    x = [None] * n
    for i in reversed(range(n)):
        x[i] = (y[i] - sum((low[k][i] * x[k] for k in range(i + 1, n)), start=0.0)) * inv_diag[i]
    return jnp.stack(x)
