"""Adaptive integration of the closed loop: an embedded explicit Runge-Kutta pair with a
PI step-size controller, run per variant between two record instants.

The integrator is a machine that evaluates the loop once per iteration: one stage of the
current step, and after the last stage (first same as last: it lies at the step's end)
the step is accepted or rejected and the next step size chosen. So the compiled graph
holds one copy of the loop dynamics, as the fixed-step RK4 does, and each iteration
costs one evaluation whatever the stage. Under `vmap` every variant keeps its own step
size, error history and stage; the loop runs until the batch's slowest variant has
reached the record instant, so a batch costs its stiffest member's evaluations per
record interval (group variants of like stiffness into one batch where that matters).

Step sizes are constants to autodiff (`lax.stop_gradient`): the gradient is that of the
discrete solution on the steps taken, as for a fixed step.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np


class Tableau(NamedTuple):
    """An embedded Runge-Kutta pair: explicit, with its last stage at the step's end with
    the solution's weights (first same as last), or linearly implicit (Rosenbrock-W).

    Attributes:
        a: (s, s) stage coefficients, strictly lower triangular; for an explicit pair
            its last row is the solution's weights.
        error: (s,) weights of the error estimate, the solution's minus the embedded's.
        c: (s,) stage times as fractions of the step (an explicit pair's c[-1] = 1).
        order: the embedded (lower) order plus one: the error estimate is O(h^order).
        solution: (s,) the solution's weights, for a pair whose last stage is not the
            step's end (None: first same as last); each step then evaluates every stage.
        prior: (s, s) a Rosenbrock-W method's stage i solves W k_i = f(x_i) +
            Σ_j prior[i][j] k_j with W = I - gamma h J (None: explicit).
        gamma: the W matrix's γ.
    """

    a: tuple
    error: tuple
    c: tuple
    order: int
    solution: tuple | None = None
    prior: tuple | None = None
    gamma: float = 0.0


# Bogacki and Shampine's 3(2) pair (Appl. Math. Lett. 2, 1989): 3 new evaluations a step.
BOGACKI_SHAMPINE = Tableau(
    a=((0, 0, 0, 0), (1 / 2, 0, 0, 0), (0, 3 / 4, 0, 0), (2 / 9, 1 / 3, 4 / 9, 0)),
    error=(2 / 9 - 7 / 24, 1 / 3 - 1 / 4, 4 / 9 - 1 / 3, -1 / 8),
    c=(0, 1 / 2, 3 / 4, 1),
    order=3,
)

# Dormand and Prince's 5(4) pair (J. Comput. Appl. Math. 6, 1980): 6 new evaluations a step.
DORMAND_PRINCE = Tableau(
    a=(
        (0, 0, 0, 0, 0, 0, 0),
        (1 / 5, 0, 0, 0, 0, 0, 0),
        (3 / 40, 9 / 40, 0, 0, 0, 0, 0),
        (44 / 45, -56 / 15, 32 / 9, 0, 0, 0, 0),
        (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0, 0, 0),
        (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656, 0, 0),
        (35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0),
    ),
    error=(
        35 / 384 - 5179 / 57600,
        0,
        500 / 1113 - 7571 / 16695,
        125 / 192 - 393 / 640,
        -2187 / 6784 + 92097 / 339200,
        11 / 84 - 187 / 2100,
        -1 / 40,
    ),
    c=(0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1, 1),
    order=5,
)


# ROS2 (Verwer, Spee, Blom and Hundsdorfer, SIAM J. Sci. Comput. 20, 1999; see
# `ros2_step`) with the embedded first-order solution x + h k1 that its authors pair it with
# for step-size control (as KPP and Drake's Rosenbrock2 do): no extra solve, the error
# estimate h (k1 + k2) / 2. Two evaluations and two solves of W a step, W refactored at
# every step (h changes it).
ROS2_PAIR = Tableau(
    a=((0, 0), (1, 0)),
    error=(3 / 2 - 1, 1 / 2),
    c=(0, 1),
    order=2,
    solution=(3 / 2, 1 / 2),
    prior=((0, 0), (-2, 0)),
    gamma=1 + 1 / np.sqrt(2),
)


class StepControl(NamedTuple):
    """The step-size controller's settings (Hairer, Nørsett and Wanner, I, II.4).

    Attributes:
        rtol, atol: a step is accepted when the RMS over every state component of
            err / (atol + rtol max(|x|, |x_new|)) is at most 1.
        max_evaluations: evaluations of the loop allowed between two record instants; a
            variant that needs more stops there and is flagged, it never hangs.
        safety, min_factor, max_factor: the new step is the old times safety ·
            err^-α · err_prev^β, clipped to [min_factor, max_factor].
        beta: the PI controller's β (0: a plain I controller).
    """

    rtol: float = 1e-6
    atol: float = 1e-8
    max_evaluations: int = 256
    safety: float = 0.9
    min_factor: float = 0.2
    max_factor: float = 5.0
    beta: float = 0.04


class Solver(NamedTuple):
    """The integrator's state, carried from one record interval to the next.

    Attributes:
        k: (s, ...) per state leaf, the stage derivatives of the step under way; k[0] is
            the derivative at the step's start.
        signals: what the loop reported with the derivative at the step's start (the
            record instant's signals, when the step starts one).
        fresh: bool, k[0] and `signals` are still to be evaluated (at the start, and
            after a step onto the jump, whose right-hand limit differs).
        h: () the step size to try next.
        error: () the last accepted step's error norm.
    """

    k: object
    signals: object
    fresh: jax.Array
    h: jax.Array
    error: jax.Array


class Interval(NamedTuple):
    """One record interval's integration, as `integrate_interval` returns it."""

    x: object  # the state at the interval's end (or where the budget ran out)
    solver: Solver  # to carry on into the next interval
    signals: object  # the loop's signals at the interval's start
    evaluations: jax.Array  # () evaluations of the loop in this interval
    limit: jax.Array  # () bool: the budget ran out before the interval's end


def start_solver(x0, signals0, h0, stages: int) -> Solver:
    """The solver before the first interval: nothing evaluated yet."""
    k = jax.tree.map(lambda a: jnp.zeros((stages,) + a.shape, a.dtype) + 0 * a, x0)
    return Solver(k, signals0, jnp.isfinite(h0) | True, h0, 0 * h0 + 1e-4)


def _error_norm(x, x_new, err, control: StepControl):
    """RMS over every component of err / (atol + rtol max(|x|, |x_new|))."""
    total, count = 0.0, 0
    leaves = zip(jax.tree.leaves(x), jax.tree.leaves(x_new), jax.tree.leaves(err), strict=True)
    for a, b, e in leaves:
        scale = control.atol + control.rtol * jnp.maximum(jnp.abs(a), jnp.abs(b))
        total = total + jnp.sum((e / scale) ** 2)
        count += e.size
    return jnp.sqrt(total / count)


def _weighted(k, weights):
    """Σ_j w_j k[j] over the stage axis, for every leaf."""
    return jax.tree.map(lambda s: jnp.tensordot(weights.astype(s.dtype), s, axes=1), k)


def integrate_interval(
    f: Callable,
    x0,
    solver: Solver,
    t0,
    t1,
    jump,
    tableau: Tableau,
    control: StepControl,
    bounded: bool,
) -> Interval:
    """ẋ = f(t, x) from t0 to t1 by the embedded pair with PI step-size control.

    Args:
        f: (t, x) -> (ẋ, signals): the derivative, a pytree like x, and what the loop
            reports at that instant; for a linearly implicit pair (t, x, (shift, prior))
            -> (W⁻¹ (ẋ + prior), signals) with W = I - shift · J (see `ros2_step`).
        x0: the state at t0.
        solver: from `start_solver`, or the previous interval's `Interval.solver`.
        t0, t1: the interval; t1 == t0 evaluates the signals at t0 only.
        jump: a time where f jumps (the disturbance's onset): a step that would cross
            it ends on it, and the next starts from f's right-hand limit.
        tableau, control: the pair and the controller.
        bounded: run the evaluations as a `lax.scan` of `control.max_evaluations`
            (finished variants idle), which reverse-mode autodiff can go through;
            otherwise as a `lax.while_loop`, which stops with the batch's last variant.

    Returns:
        `Interval`.
    """
    stages = len(tableau.c)
    dtype = jnp.result_type(t0)
    a = jnp.asarray(np.asarray(tableau.a, float), dtype)
    c = jnp.asarray(np.asarray(tableau.c, float), dtype)
    e = jnp.asarray(np.asarray(tableau.error, float), dtype)
    alpha = 1.0 / tableau.order - 0.75 * control.beta
    right_of_jump = jnp.nextafter(jump, jnp.asarray(jnp.inf, dtype))
    fsal = tableau.solution is None
    first_stage = 1 if fsal else 0  # where a step after an accepted or rejected one starts
    if not fsal:
        b = jnp.asarray(np.asarray(tableau.solution, float), dtype)
    if tableau.prior is not None:
        prior = jnp.asarray(np.asarray(tableau.prior, float), dtype)
        evaluate = lambda t_, x_, h, k, i: f(t_, x_, (tableau.gamma * h, _weighted(k, prior[i])))
    else:
        evaluate = lambda t_, x_, h, k, i: f(t_, x_)

    def iteration(carry):
        t, x, sv, stage, n, signals0 = carry
        h = jax.lax.stop_gradient(jnp.minimum(sv.h, t1 - t))
        crosses = (t < jump) & (jump < t + h)
        h = jnp.where(crosses, jax.lax.stop_gradient(jump - t), h)
        lands = crosses | (t1 - (t + h) <= 1e-12 * jnp.abs(t1))
        t_end = jnp.where(crosses, jump, jnp.where(lands, t1, t + h))  # exactly, no rounding
        # One evaluation: the step's start if it is still to be evaluated (at the jump,
        # its right-hand limit), else stage `stage`; the last stage at the step's end.
        i = jnp.where(sv.fresh, 0, stage)
        at_end = (i == stages - 1) if fsal else (c[i] == 1)
        t_i = jnp.where(at_end, t_end, t + c[i] * h)
        t_i = jnp.where(sv.fresh, jnp.where(t == jump, right_of_jump, t), t_i)
        x_i = jax.tree.map(lambda x_, s: x_ + h * s, x, _weighted(sv.k, a[i]))
        k_i, sig_i = evaluate(t_i, x_i, h, sv.k, i)
        k = jax.tree.map(lambda s, v: s.at[i].set(v), sv.k, k_i)
        last = ~sv.fresh & (i == stages - 1)  # the step's end: accept or reject it
        if fsal:  # the last stage is at the step's end with the solution's weights: x_i
            x_new = x_i
        else:
            x_new = jax.tree.map(lambda x_, s: x_ + h * s, x, _weighted(k, b))
        norm = jax.lax.stop_gradient(_error_norm(x, x_new, _weighted(k, h * e), control))
        accept = last & (norm <= 1.0)  # False for NaN
        safe = jnp.where(jnp.isfinite(norm), jnp.maximum(norm, 1e-10), jnp.inf)
        grow = control.safety * safe**-alpha * sv.error**control.beta
        shrink = control.safety * safe ** (-1.0 / tableau.order)
        factor = jnp.clip(jnp.nan_to_num(jnp.where(accept, grow, shrink), nan=0.0),
                          control.min_factor, control.max_factor)  # fmt: skip
        if fsal:
            k = jax.tree.map(lambda s: jnp.where(accept, s.at[0].set(s[-1]), s), k)
            # The signals at the current step's start: a fresh evaluation gives them,
            # except at the jump, where a record keeps the left-hand limit (the
            # disturbance is on for t > onset); an accepted step gives its end's.
            given = (sv.fresh & (t != jump)) | accept
        else:  # every step evaluates its start (its stage 0), at the jump from the right
            given = i == 0
        signals = jax.tree.map(lambda u, v: jnp.where(given, u, v), sig_i, sv.signals)
        signals0 = jax.tree.map(lambda u, v: jnp.where(n == 0, u, v), signals, signals0)
        sv = Solver(
            k,
            signals,
            accept & crosses,  # after a step onto the jump: evaluate its right-hand side
            jnp.where(last, h * factor, sv.h),
            jnp.where(accept, jnp.maximum(norm, 1e-4), sv.error),
        )
        t = jnp.where(accept, t_end, t)
        x = jax.tree.map(lambda u, v: jnp.where(accept, u, v), x_new, x)
        return t, x, sv, jnp.where(last, first_stage, i + 1), n + 1, signals0

    def running(carry):
        t, _, sv, _, n, _ = carry
        return ((t < t1) | sv.fresh) & (n < control.max_evaluations)

    init = (t0, x0, solver, jnp.asarray(first_stage, jnp.int32), jnp.asarray(0, jnp.int32),
            solver.signals)  # fmt: skip
    if bounded:

        def body(carry, _):
            active = running(carry)
            new = iteration(carry)
            return jax.tree.map(lambda p, q: jnp.where(active, p, q), new, carry), None

        out, _ = jax.lax.scan(body, init, None, length=control.max_evaluations)
    else:
        out = jax.lax.while_loop(running, iteration, init)
    t, x, sv, _, n, signals0 = out
    return Interval(x, sv, signals0, n, t < t1)
