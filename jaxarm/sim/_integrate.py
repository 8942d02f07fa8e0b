"""Integrators of the closed loop."""

from __future__ import annotations

import math
from collections.abc import Callable

import jax
import jax.numpy as jnp

from ..base._carry import zeros_like_carry

# Classical RK4 as a table: stage i evaluates f at x + A[i] h k_{i-1}; x advances by h Σ B[i] k_i.
_RK4_A = (0.0, 0.5, 0.5, 1.0)
_RK4_B = (1 / 6, 1 / 3, 1 / 3, 1 / 6)


def rk4_step(f: Callable, x, h, inputs, has_aux: bool = False, probe: Callable | None = None):
    """One classical Runge-Kutta step of ẋ = f(u, x) for any pytree state x.

    The four stages run as a `lax.scan`, so f is traced and compiled once, not four
    times (the closed loop compiles faster; see the README).

    Args:
        f: (u, x) -> ẋ with the structure of x; with `has_aux`, (u, x) -> (ẋ, aux).
        x: state pytree at the start of the step.
        h: step length.
        inputs: (u0, u_half, u1), what f needs at the start, middle and end of the
            step: the times for a plain ODE, or precomputed references.
        has_aux: f also returns a pytree `aux`; the step then returns it too, from
            the first stage, i.e. at (u0, x) (the closed loop's record of the
            instant, without a fifth evaluation of f).
        probe: ẋ -> a vector of it (the closed loop: the joint accelerations); the
            step then also returns the stiffness it met, z = 2‖p(k2) - p(k1)‖ / ‖p(k1)‖,
            which for ẋ = λx is |hλ| (k2 - k1 = (hλ/2) k1); a constant to autodiff.

    Returns:
        x after one step; with `has_aux`, (x after one step, aux at (u0, x)); with
        `probe`, z appended to either.
    """
    u0, u_half, u1 = inputs
    stage_inputs = jax.tree.map(lambda a, b, c: jnp.stack([a, b, b, c]), u0, u_half, u1)
    dtype = jax.tree.leaves(x)[0].dtype
    a, b = jnp.asarray(_RK4_A, dtype), jnp.asarray(_RK4_B, dtype)
    f_aux = f if has_aux else lambda u, x_: (f(u, x_), None)

    def stage(carry, per_stage):
        k_prev, total = carry
        u, a_i, b_i = per_stage
        k, aux = f_aux(u, jax.tree.map(lambda x0, k_: x0 + (a_i * h) * k_, x, k_prev))
        probed = None if probe is None else jax.lax.stop_gradient(probe(k))
        return (k, jax.tree.map(lambda t, k_: t + b_i * k_, total, k)), (aux, probed)

    zeros = jax.tree.map(zeros_like_carry, x)
    (_, total), (auxes, probes) = jax.lax.scan(stage, (zeros, zeros), (stage_inputs, a, b))
    x_next = jax.tree.map(lambda x0, t: x0 + h * t, x, total)
    out = (x_next, jax.tree.map(lambda a_: a_[0], auxes)) if has_aux else (x_next,)
    if probe is not None:
        out += (_stiffness(probes[0], probes[1]),)
    return out if len(out) > 1 else out[0]


# Verwer, Spee, Blom and Hundsdorfer's ROS2 (SIAM J. Sci. Comput. 20, 1999): with
# W = I - γ h J, W k1 = f(x), W k2 = f(x + h k1) - 2 k1, x' = x + h (3/2 k1 + 1/2 k2).
# Second order for any J (a W-method: J may be an approximation), L-stable for the exact.
ROS2_GAMMA = 1 + 1 / math.sqrt(2)
_ROS2_A = (0.0, 1.0)  # stage i evaluates f at x + A[i] h k_{i-1}
_ROS2_PRIOR = (0.0, -2.0)  # ... and solves W k_i = f + PRIOR[i] k_{i-1}
_ROS2_B = (1.5, 0.5)


def ros2_step(f: Callable, x, h, inputs, has_aux: bool = False):
    """One step of the linearly implicit ROS2 method for any pytree state x.

    f solves the stage's linear system itself, so a caller folds its approximate
    Jacobian into a factorisation it makes anyway (the closed loop: the velocity
    feedback into M + M_A).

    Args:
        f: (u, x, shift, prior) -> W⁻¹ (ẋ(u, x) + prior), a pytree like x, where
            W = I - shift · J for the caller's J ≈ ∂ẋ/∂x (J = 0: W = I, Heun's method);
            with `has_aux`, (that, aux).
        x: state pytree at the start of the step.
        h: step length.
        inputs: (u0, u_half, u1) as for `rk4_step`; ROS2 evaluates at u0 and u1.
        has_aux: also return f's aux from the first stage, at (u0, x).

    Returns:
        x after one step; with `has_aux`, (x after one step, aux at (u0, x)).
    """
    u0, _, u1 = inputs
    stage_inputs = jax.tree.map(lambda a, c: jnp.stack([a, c]), u0, u1)
    dtype = jax.tree.leaves(x)[0].dtype
    a, prior, b = (jnp.asarray(c, dtype) for c in (_ROS2_A, _ROS2_PRIOR, _ROS2_B))
    shift = ROS2_GAMMA * h
    f_aux = f if has_aux else lambda u, x_, s, p: (f(u, x_, s, p), None)

    def stage(carry, per_stage):
        k_prev, total = carry
        u, a_i, p_i, b_i = per_stage
        x_i = jax.tree.map(lambda x0, k_: x0 + (a_i * h) * k_, x, k_prev)
        k, aux = f_aux(u, x_i, shift, jax.tree.map(lambda k_: p_i * k_, k_prev))
        return (k, jax.tree.map(lambda t, k_: t + b_i * k_, total, k)), aux

    zeros = jax.tree.map(zeros_like_carry, x)
    (_, total), auxes = jax.lax.scan(stage, (zeros, zeros), (stage_inputs, a, prior, b))
    x_next = jax.tree.map(lambda x0, t: x0 + h * t, x, total)
    return (x_next, jax.tree.map(lambda a_: a_[0], auxes)) if has_aux else x_next


def _stiffness(first, second):
    """2‖second - first‖ / ‖first‖ (0 where first is 0: nothing moves)."""
    size = jnp.sqrt(jnp.sum(first * first))
    change = jnp.sqrt(jnp.sum((second - first) ** 2))
    return 2 * change / jnp.where(size > 0, size, 1.0)
