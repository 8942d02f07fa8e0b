"""How the closed loop advances from one record to the next under its solver: a fixed step on
the reference's sample grid (with the solver's stability watch, and the sampled controller's
hold) or an embedded pair under step-size control, each as (advance, the outer scan's rows,
the solver's carry) for `_closed_loop._loop`. Which solver runs is `SimConfig.solver`'s
business: nothing here names one."""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp

from ..control._cases import Case
from ..control._sliding_mode import ArmControllerState
from ..control._state import LoopState
from ._config import SimConfig
from ._interpolate import desired_at
from ._path import Reference
from .solvers import EmbeddedPair, FixedStepSolver, StepControl, VectorField, integrate_interval


class Instant(NamedTuple):
    """The closed loop's inputs at one instant.

    Attributes:
        t: the time.
        desired: (θ_d, θ̇_d, θ̈_d) there (None between two controller samples: the plant
            alone needs none).
        right: None, or (a fixed step's inputs) True where the plant is to feel the
            disturbance's limit from the right at t (a step's first stage: the step
            integrates the open interval after t, so a step that starts on the onset feels
            it switched on); the adaptive pairs restart at the onset instead.
    """

    t: jax.Array
    desired: tuple | None = None
    right: jax.Array | None = None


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
        rates: the controller's state's rates at the sample (`ArmControllerState`: the
            surface integrals, network, δ̂_r, F̂), held.
        signals: the loop's `Signals` at the sample.
    """

    tau: jax.Array
    rates: ArmControllerState
    signals: Signals


class _Sampled(NamedTuple):
    """The loop of a sampled-data controller, as the solvers see it."""

    sample: Callable  # (Instant, x) -> (d state/dt, Signals): controller and plant at a sample
    between: Callable[[Held], VectorField]  # the plant between samples under held outputs


def _hold(sample: Callable, u, state) -> Held:
    """The controller's outputs at one sample instant, to hold until the next."""
    rates, signals = sample(u, state)
    return Held(signals.tau, rates.controller, signals)


def _record_grid(reference: Reference, config: SimConfig, x, offset):
    """Samples of x at t_j + offset·h/2 for every step j, shaped (r + 1, sub): the last
    row repeats the sample at the horizon, for the last record's row (see `_fixed_step`)."""
    r, sub = config.num_records, config.substeps
    last = 2 * sub * r
    picked = x[offset : offset + 2 * r * sub : 2].reshape((r, sub) + x.shape[1:])
    return jnp.concatenate([picked, jnp.broadcast_to(x[last], (1, sub) + x.shape[1:])])


def fixed_step_rows(reference: Reference, config: SimConfig):
    """The outer scan's rows for a fixed step: (stages, steps). stages holds, per record
    interval and step, the `Instant`s at the step's start, middle and end (t, (θ_d, θ̇_d,
    θ̈_d), right: True at a step's start), each (r + 1, substeps); steps the step length
    per row, 0 in the last record's row (see `_fixed_step`)."""
    dtype = reference.q.dtype

    def stage(o):
        times = _record_grid(reference, config, reference.time, o)
        desired = tuple(_record_grid(reference, config, x, o)
                        for x in (reference.q, reference.qd, reference.qdd))  # fmt: skip
        return Instant(times, desired, jnp.full(times.shape, o == 0))  # a step's start: right

    stages = tuple(stage(o) for o in (0, 1, 2))
    steps = jnp.concatenate(
        [jnp.full((config.num_records,), jnp.asarray(config.step, dtype)), jnp.zeros((1,), dtype)]
    )
    return stages, steps


def _fixed_step(solver: FixedStepSolver, loop, case: Case, reference: Reference,
                config: SimConfig, state0, accelerations=None):  # fmt: skip
    """A fixed-step solver at `config.step`: (advance, the outer scan's rows, its carry).

    Each row holds the step inputs of one record interval's steps, (start, middle, end),
    each an `Instant` (t, (θ_d, θ̇_d, θ̈_d), right: True at a step's start), and the step
    length. The last record starts no step, but it takes a row of its own, of zero-length
    steps, so that its signals come from the same scan body as every other record's: one
    copy of the loop dynamics in the compiled graph, not two (the forward and gradient
    compile in about half the time; the row costs `substeps` evaluations of a wasted step,
    1/r of the run).
    """
    sub = config.substeps
    per_step = solver.evaluations
    stages, steps = fixed_step_rows(reference, config)
    probe = _accelerations if accelerations is None else accelerations

    def advance(state, row, carry):
        u, step = row
        next_state, signals = jax.lax.scan(lambda x, u_j: solver.step(loop, x, step, u_j),
                                           state, u)  # fmt: skip
        effort = (jnp.where(step > 0, per_step * sub, 0), jnp.array(False))
        return next_state, jax.tree.map(lambda a: a[0], signals), carry, effort

    def advance_watched(state, row, streak):
        """`advance`, counting the consecutive steps whose stiffness estimate is past the
        solver's stability bound (`SimConfig.stability_streak`); the carry is the count."""
        u, step = row

        def one(carry, u_j):
            x, streak, longest = carry
            x, signals, z = solver.watched_step(loop, x, step, u_j, probe)
            streak = jnp.where(z > solver.stability_bound, streak + 1, 0 * streak)
            return (x, streak, jnp.maximum(longest, streak)), signals

        (next_state, streak, longest), signals = jax.lax.scan(one, (state, streak, streak), u)
        beyond = longest >= config.stability_streak
        effort = (jnp.where(step > 0, per_step * sub, 0), beyond)
        return next_state, jax.tree.map(lambda a: a[0], signals), streak, effort

    def advance_sampled(state, row, carry):
        """Per control period: the controller at its first step's start, then the
        solver's steps of the plant under the held outputs."""
        u, step = row
        periods = config.samples
        per_period = jax.tree.map(lambda a: a.reshape((periods, -1) + a.shape[1:]), u)

        def period(x, u_p):
            held = _hold(loop.sample, jax.tree.map(lambda a: a[0], u_p[0]), x)
            between = loop.between(held)
            x, _ = jax.lax.scan(lambda y, u_j: solver.step(between, y, step, u_j), x, u_p)
            return x, held.signals

        next_state, signals = jax.lax.scan(period, state, per_period)
        effort = (jnp.where(step > 0, per_step * sub + periods, 0), jnp.array(False))
        return next_state, jax.tree.map(lambda a: a[0], signals), carry, effort

    if config.control_period is not None:
        return advance_sampled, (stages, steps), ()
    if config.watches_stability:
        zero = 0 * jax.tree.leaves(state0)[0][0]  # the joints' first angle's: batched like it
        return advance_watched, (stages, steps), jax.lax.stop_gradient(zero)
    return advance, (stages, steps), ()


def _accelerations(derivative: LoopState) -> jax.Array:
    """The joint accelerations of a loop derivative: where the stiff feedback shows."""
    return derivative.qd


def _adaptive(pair: EmbeddedPair, loop, case: Case, reference: Reference, config: SimConfig,
              state0):  # fmt: skip
    """An embedded pair, its step set per variant by accuracy between two records:
    (advance, the outer scan's rows, the pair's carry).

    The loop is evaluated off the reference's sample grid at interpolated θ_d, θ̇_d,
    θ̈_d (`desired_at`); the record instants are sample points. A step that would cross
    the disturbance's onset ends on it.
    """
    r, sub = config.num_records, config.substeps
    spacing = config.step / 2
    control = StepControl(config.rtol, config.atol, config.max_evaluations)
    at = lambda t: Instant(t, desired_at(reference, t, spacing))
    index = 2 * sub * jnp.arange(r + 1)
    t_end = jnp.concatenate([reference.time[index[1:]], reference.time[index[-1:]]])

    zero = 0 * state0.q  # batched like the state (see _carry)
    nothing = Signals(zero, zero, zero[:3], zero[:3])  # evaluated in the first interval
    solver0 = pair.init(state0, nothing, zero[0] + config.step)

    def integrate(field, state, solver, t0, t1):
        return integrate_interval(
            pair, field, state, solver, t0, t1, case.disturbance.onset, control,
            config.differentiable,
        )  # fmt: skip

    def advance(state, row, solver):
        k, t1 = row
        out = integrate(loop.at(at), state, solver, reference.time[k], t1)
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
            held = _hold(loop.sample, at(t_a), x)
            solver = solver._replace(fresh=solver.fresh | True)
            out = integrate(loop.between(held).at(Instant), x, solver, t_a, t_b)
            effort = (evaluations + out.evaluations + 1, limit | out.limit)
            return (out.x, out.solver, *effort), held.signals

        zero = jnp.zeros((), jnp.int32)
        (x, solver, evaluations, limit), signals = jax.lax.scan(
            period, (state, solver, zero, jnp.asarray(False)), jnp.arange(periods)
        )
        return x, jax.tree.map(lambda a: a[0], signals), solver, (evaluations, limit)

    sampled = config.control_period is not None
    return (advance_sampled if sampled else advance), (index, t_end), solver0


def advancer(loop, case: Case, reference: Reference, config: SimConfig, state0,
             accelerations=None):  # fmt: skip
    """How the closed loop advances from one record to the next under `config.solver`:
    (advance, the outer scan's rows, the solver's initial carry), with advance(state,
    row, carry) -> (next state, the signals at the record, carry, (evaluations, limit)).
    `accelerations`: a derivative's joint accelerations, where a fixed step's stability
    watch looks (default: a `LoopState`'s q̈)."""
    solver = config.solver
    if solver.adaptive:
        return _adaptive(solver, loop, case, reference, config, state0)
    return _fixed_step(solver, loop, case, reference, config, state0, accelerations)
