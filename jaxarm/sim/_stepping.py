"""How the closed loop advances from one record to the next: the fixed steps (RK4, ROS2, with
RK4's stability watch and the sampled controller's hold) and the embedded pairs, each as
(advance, the outer scan's rows, the integrator's carry) for `_closed_loop._loop`."""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp

from ..base._enums import Integrator
from ..control._cases import Case
from ..control._state import LoopState
from ._adaptive import (
    BOGACKI_SHAMPINE,
    DORMAND_PRINCE,
    ROS2_PAIR,
    StepControl,
    integrate_interval,
    start_solver,
)
from ._config import RK4_REAL_STABILITY, SimConfig
from ._integrate import rk4_step, ros2_step
from ._interpolate import desired_at
from ._path import Reference


class Signals(NamedTuple):
    """What the loop computes at one instant besides the state derivative."""

    tau: jax.Array
    surface: jax.Array
    f_ext: jax.Array
    position: jax.Array


class Held(NamedTuple):
    """A sampled-data controller's outputs between two samples (`SimConfig.control_period`).

    Attributes:
        tau: (n,) the torque, held.
        rates: `LoopState` derivative at the sample; its controller fields (the
            surface integrals, network, δ̂_r, F̂) are held, its q, q̇ fields unused.
        signals: the loop's `Signals` at the sample.
    """

    tau: jax.Array
    rates: LoopState
    signals: Signals


class _Sampled(NamedTuple):
    """The loop of a sampled-data controller, as the integrators see it."""

    sample: Callable  # (u, x) -> (d state/dt, Signals): controller and plant at a sample
    between: Callable  # (Held, t, x) -> (d state/dt, Signals): the plant between samples


def _hold(sample: Callable, u, state) -> Held:
    """The controller's outputs at one sample instant, to hold until the next."""
    rates, signals = sample(u, state)
    return Held(signals.tau, rates, signals)


def _record_grid(reference: Reference, config: SimConfig, x, offset):
    """Samples of x at t_j + offset·h/2 for every step j, shaped (r + 1, sub): the last
    row repeats the sample at the horizon, for the last record's row (see `_fixed_step`)."""
    r, sub = config.num_records, config.substeps
    last = 2 * sub * r
    picked = x[offset : offset + 2 * r * sub : 2].reshape((r, sub) + x.shape[1:])
    return jnp.concatenate([picked, jnp.broadcast_to(x[last], (1, sub) + x.shape[1:])])


def _fixed_step(rhs, case: Case, reference: Reference, config: SimConfig, state0):
    """RK4 at `config.step`: (advance, the outer scan's rows, the integrator's carry).

    Each row holds the RK4 inputs of one record interval's steps, (start, middle, end),
    each (t, (θ_d, θ̇_d, θ̈_d), right: True at a step's start), and the step length. The
    last record starts no step, but it takes a row of its own, of zero-length steps, so
    that its signals come from the same scan body as every other record's: one copy of
    the loop dynamics in the compiled graph, not two (the forward and gradient compile
    in about half the time; the row costs `substeps` evaluations of a wasted step, 1/r
    of the run).
    """
    dtype = reference.q.dtype
    r, sub = config.num_records, config.substeps
    implicit = config.integrator is Integrator.ROS2
    per_step = 2 if implicit else 4  # evaluations of the loop

    def step_of(f, x, h, u):
        """(x after one step, the signals at its start) by the configured fixed step."""
        if implicit:
            return ros2_step(lambda u_, x_, s, p: f(u_, x_, (s, p)), x, h, u, has_aux=True)
        return rk4_step(f, x, h, u, has_aux=True)

    def stage(o):
        times = _record_grid(reference, config, reference.time, o)
        desired = tuple(_record_grid(reference, config, x, o)
                        for x in (reference.q, reference.qd, reference.qdd))  # fmt: skip
        return times, desired, jnp.full(times.shape, o == 0)  # a step's start: right limit

    stages = tuple(stage(o) for o in (0, 1, 2))
    steps = jnp.concatenate(
        [jnp.full((r,), jnp.asarray(config.step, dtype)), jnp.zeros((1,), dtype)]
    )

    def advance(state, row, solver):
        u, step = row
        next_state, signals = jax.lax.scan(lambda x, u_j: step_of(rhs, x, step, u_j), state, u)
        effort = (jnp.where(step > 0, per_step * sub, 0), jnp.array(False))
        return next_state, jax.tree.map(lambda a: a[0], signals), solver, effort

    def advance_watched(state, row, streak):
        """`advance`, counting the consecutive steps whose stiffness estimate is past
        RK4's stability bound (`SimConfig.stability_streak`); the carry is the count."""
        u, step = row

        def one(carry, u_j):
            x, streak, longest = carry
            x, signals, z = rk4_step(rhs, x, step, u_j, has_aux=True, probe=_accelerations)
            streak = jnp.where(z > RK4_REAL_STABILITY, streak + 1, 0 * streak)
            return (x, streak, jnp.maximum(longest, streak)), signals

        (next_state, streak, longest), signals = jax.lax.scan(one, (state, streak, streak), u)
        beyond = longest >= config.stability_streak
        effort = (jnp.where(step > 0, 4 * sub, 0), beyond)
        return next_state, jax.tree.map(lambda a: a[0], signals), streak, effort

    def advance_sampled(state, row, solver):
        """Per control period: the controller at its first step's start, then its RK4
        steps of the plant under the held outputs."""
        u, step = row
        periods = config.samples
        per_period = jax.tree.map(lambda a: a.reshape((periods, -1) + a.shape[1:]), u)

        def period(x, u_p):
            held = _hold(rhs.sample, jax.tree.map(lambda a: a[0], u_p[0]), x)
            f = lambda u_j, y, implicit=None: rhs.between(held, u_j, y, implicit)
            x, _ = jax.lax.scan(lambda y, u_j: step_of(f, y, step, u_j), x, u_p)
            return x, held.signals

        next_state, signals = jax.lax.scan(period, state, per_period)
        effort = (jnp.where(step > 0, per_step * sub + periods, 0), jnp.array(False))
        return next_state, jax.tree.map(lambda a: a[0], signals), solver, effort

    if config.control_period is not None:
        return advance_sampled, (stages, steps), ()
    if config.watches_stability:
        return advance_watched, (stages, steps), jax.lax.stop_gradient(0 * state0.q[0])
    return advance, (stages, steps), ()


def _accelerations(derivative: LoopState) -> jax.Array:
    """The joint accelerations of a loop derivative: where the stiff feedback shows."""
    return derivative.qd


_TABLEAUS = {Integrator.BOSH3: BOGACKI_SHAMPINE, Integrator.DOPRI5: DORMAND_PRINCE,
             Integrator.ROS2_ADAPTIVE: ROS2_PAIR}  # fmt: skip


def _adaptive(rhs, case: Case, reference: Reference, config: SimConfig, state0):
    """An embedded pair, its step set per variant by accuracy between two records:
    (advance, the outer scan's rows, the integrator's carry).

    The loop is evaluated off the reference's sample grid at interpolated θ_d, θ̇_d,
    θ̈_d (`desired_at`); the record instants are sample points. A step that would cross
    the disturbance's onset ends on it.
    """
    r, sub = config.num_records, config.substeps
    spacing = config.step / 2
    control = StepControl(config.rtol, config.atol, config.max_evaluations)
    tableau = _TABLEAUS[config.integrator]
    at = lambda t: (t, desired_at(reference, t, spacing))
    index = 2 * sub * jnp.arange(r + 1)
    t_end = jnp.concatenate([reference.time[index[1:]], reference.time[index[-1:]]])

    zero = 0 * state0.q  # batched like the state (see _carry)
    nothing = Signals(zero, zero, zero[:3], zero[:3])  # evaluated in the first interval
    solver0 = start_solver(state0, nothing, zero[0] + config.step, len(tableau.c))

    def integrate(f, state, solver, t0, t1):
        return integrate_interval(
            f, state, solver, t0, t1, case.disturbance.onset, tableau, control,
            config.differentiable,
        )  # fmt: skip

    def advance(state, row, solver):
        k, t1 = row
        out = integrate(lambda t, x, implicit=None: rhs(at(t), x, implicit), state, solver,
                        reference.time[k], t1)  # fmt: skip
        return out.x, out.signals, out.solver, (out.evaluations, out.limit)

    def advance_sampled(state, row, solver):
        """Per control period: the controller at its start, then the plant under the held
        outputs to its end (the derivative jumps at a sample: the step restarts there)."""
        k, t1 = row
        t0, periods = reference.time[k], config.samples

        def period(carry, p):
            x, solver, evaluations, limit = carry
            t_a = t0 + (t1 - t0) * p / periods
            t_b = jnp.where(p == periods - 1, t1, t0 + (t1 - t0) * (p + 1) / periods)
            held = _hold(rhs.sample, at(t_a), x)
            solver = solver._replace(fresh=solver.fresh | True)
            between = lambda t, y, implicit=None: rhs.between(held, (t,), y, implicit)
            out = integrate(between, x, solver, t_a, t_b)
            effort = (evaluations + out.evaluations + 1, limit | out.limit)
            return (out.x, out.solver, *effort), held.signals

        zero = jnp.zeros((), jnp.int32)
        (x, solver, evaluations, limit), signals = jax.lax.scan(
            period, (state, solver, zero, jnp.asarray(False)), jnp.arange(periods)
        )
        return x, jax.tree.map(lambda a: a[0], signals), solver, (evaluations, limit)

    sampled = config.control_period is not None
    return (advance_sampled if sampled else advance), (index, t_end), solver0
