"""The closed loop: plant (1) under law (13) or (24), scanned over time with RK4.

Three kinds of data stay apart: `SimConfig` is static (it shapes the scan);
`Arm`, `Case` and `Reference` are traced parameters (vmap and differentiate
them); `LoopState` is what evolves. The controller is `jaxarm._control`, the
metrics `jaxarm._metrics`; this module composes them with the plant.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..base._budget import check_records
from ..base._carry import zeros_like_carry
from ..base._compile import lazy_jit
from ..base._dtypes import check_dtypes
from ..base._enums import Integrator
from ..control._cases import Case, check_case
from ..control._laws import adaptive_rates, control_torque, surface, velocity_gain
from ..control._state import LoopState
from ..control._wavelet import Wavelet
from ..physics._arm import Arm
from ..physics._terms import PlantTerms, acceleration, matvec, plant_for
from . import _metrics as _metrics
from ._adaptive import (
    BOGACKI_SHAMPINE,
    DORMAND_PRINCE,
    ROS2_PAIR,
    StepControl,
    integrate_interval,
    start_solver,
)
from ._config import RK4_REAL_STABILITY, SimConfig, warn_unresolvable_tolerances
from ._integrate import rk4_step, ros2_step
from ._interpolate import desired_at
from ._metrics import Metrics, Records
from ._path import Reference, check_reference_for, solve_task
from ._progress import ProgressChannel, report_progress

PROGRESS_EVERY = 100  # records between two progress reports


class Signals(NamedTuple):
    """What the loop computes at one instant besides the state derivative."""

    tau: jax.Array
    surface: jax.Array
    f_ext: jax.Array
    position: jax.Array


def plant_model(arm: Arm, config: SimConfig) -> Callable[..., PlantTerms]:
    """(q, q̇, v) -> `PlantTerms` of `arm` by `config.dynamics`; the arm's
    state-independent part is computed here, once, not at every evaluation."""
    return plant_for(config.dynamics)(arm)


def _plant_and_model(arm: Arm, model_arm: Arm | None, config: SimConfig):
    """The plant's terms function, and the controller's (None: the plant's own terms)."""
    model = None if model_arm is None else plant_model(model_arm, config)
    return plant_model(arm, config), model


def loop_dynamics(
    arm: Arm, case: Case, config: SimConfig, fs0, inputs, state: LoopState, model_arm=None
):
    """(d state/dt, Signals) of the closed loop at one instant.

    Args:
        arm: the plant.
        case: controller, nominal model and disturbances.
        config: static settings.
        fs0: (n,) f_s(0) = θ̇_e(0) + c₀ θ_e(0).
        inputs: (t, (θ_d, θ̇_d, θ̈_d)), or (t, (θ_d, θ̇_d, θ̈_d), right): with `right`
            True the plant feels the disturbance's limit from the right at t (a fixed
            step's first stage: the step integrates the open interval after t, so a step
            that starts on the onset feels it switched on); the signals keep the value at
            t itself.
        state: `LoopState`.
        model_arm: the arm the controller's model is built on (default: the plant,
            in still water).
    """
    plant, model = _plant_and_model(arm, model_arm, config)
    return _loop_dynamics(plant, model, case, config, fs0, inputs, state)


def _loop_dynamics(
    plant, model, case: Case, config: SimConfig, fs0, inputs, state: LoopState, implicit=None
):
    """`loop_dynamics` on the plant's and model's terms functions. With `implicit` =
    (shift, prior), a stage of the linearly implicit step (`ros2_step`): it returns
    W⁻¹ (ẋ + prior) for W = I - shift · J, J's one nonzero block the joint
    accelerations' response to the controller's velocity feedback, -(M + M_A)⁻¹ diag(d)
    (`velocity_gain`): (M + M_A + shift · diag(d)) k_q̈ = force + (M + M_A) prior_q̈, one
    Cholesky solve as before; every other component is ẋ + prior."""
    t, desired = inputs[:2]
    smoothing = config.active_smoothing
    with jax.named_scope("surface"):
        sf = surface(case, smoothing, state, t, desired, fs0)
    terms = plant(state.q, state.qd, sf.qd_r, t)
    # Without an arm of its own, the controller models the plant in still water.
    model_terms = terms.still_water() if model is None else model(state.q, state.qd, sf.qd_r, t)
    with jax.named_scope("control_law"):
        tau = control_torque(case, smoothing, model_terms, state, sf)
    tau_d, f_ext = case.disturbance.at(t)  # the signals keep the value at t itself
    damping, drive = None, tau
    if implicit is not None:
        shift, prior = implicit
        damping = shift * velocity_gain(case, smoothing, state, sf.s)
        drive = tau + matvec(terms.mass + terms.added_mass, prior.qd)
    if _starts_step(inputs):  # the plant integrates from t on: the limit from the right
        disturbance = case.disturbance.at(t, right_limit=inputs[2])
    else:
        disturbance = (tau_d, f_ext)
    qdd = acceleration(terms, drive, *disturbance, damping=damping)
    with jax.named_scope("adaptive_laws"):
        rates = adaptive_rates(case, smoothing, model_terms, state, sf.s)
    derivative = LoopState(
        state.qd, qdd, sf.d_error, sf.d_rate, sf.d_surface, rates.net, rates.delta, rates.force
    )
    if implicit is not None:
        derivative = _plus(derivative, prior)._replace(qd=qdd)
    return derivative, Signals(tau, sf.s, f_ext, terms.position)


def _plus(a, b):
    return jax.tree.map(lambda x, y: x + y, a, b)


def _starts_step(inputs) -> bool:
    """Whether the loop's inputs carry the fixed step's right-limit flag (see
    `loop_dynamics`); the adaptive pairs restart at the onset instead."""
    return len(inputs) > 2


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


def _held_dynamics(plant, case: Case, held: Held, u, state: LoopState, implicit=None):
    """(d state/dt, Signals) between two samples: the plant under the held torque and the
    disturbance at u = (t,) or (t, desired, right) (see `loop_dynamics`); the
    controller's states move at their held rates. With `implicit` = (shift, prior), a
    stage of `ros2_step` with J = 0 (the held torque feeds nothing back): ẋ + prior."""
    terms = plant(state.q, state.qd, None, u[0])
    right = u[2] if _starts_step(u) else False
    qdd = acceleration(terms, held.tau, *case.disturbance.at(u[0], right_limit=right))
    derivative = held.rates._replace(q=state.qd, qd=qdd)
    return derivative if implicit is None else _plus(derivative, implicit[1]), held.signals


class Rollout(NamedTuple):
    """Result of `simulate`: records (None when config.record is False) and metrics."""

    records: Records | None
    metrics: Metrics


def initial_state(arm: Arm, case: Case, reference: Reference) -> LoopState:
    """At rest at the initial point (plus the case's offset), estimates at their t = 0 values.

    The surface integrals start at 0, except ∫sig(θ̇_e)^α₂ at θ_e(0) when
    `case.literal_pid` (Eq. (36) as printed)."""
    dtype = arm.dtype
    position = reference.initial_position + case.initial_offset
    start = solve_task(arm, reference.rotation, position, reference.initial_guess, iterations=40)
    zeros = zeros_like_carry(start.q)  # batched like q (see _carry)
    n, m = case.dilation0.shape
    net = Wavelet(
        weight=jnp.full((m, n), case.weight0, dtype),
        dilation=case.dilation0,
        translation=jnp.full((n, m), case.translation0, dtype),
    )
    int_rate = zeros + case.literal_pid * (start.q - reference.q[0])  # + 0: never -0.0
    return LoopState(start.q, zeros, zeros, int_rate, zeros, net, zeros[0], zeros[:3])


def check_joint_counts(arm: Arm, case: Case, reference: Reference, model_arm: Arm | None) -> None:
    """Raises ValueError, before anything is traced, unless the plant, the controller's
    arm, the case and the reference are all sized for the same number of joints."""
    n = arm.num_joints
    sizes = {
        "the controller's arm": None if model_arm is None else model_arm.num_joints,
        "the case's disturbance torque": case.disturbance.torque.shape[-1],
        "the case's wavelet network": case.dilation0.shape[-2],
        "the reference": reference.q.shape[-1],
    }
    wrong = [f"{name} has {k}" for name, k in sizes.items() if k is not None and k != n]
    if wrong:
        raise ValueError(f"the arm has {n} joints but {', '.join(wrong)}: size them for this arm")


def simulate(
    arm: Arm,
    case: Case,
    reference: Reference,
    config: SimConfig,
    model_arm: Arm | None = None,
    progress: ProgressChannel | None = None,
) -> Rollout:
    """One closed-loop run over `config.horizon`.

    Nested scans: an outer scan over the records (its body checkpointed, so a
    gradient stores only one state per record), an inner scan of RK4 steps.
    Pure and traceable: jit it, vmap it over cases, arms or references, and
    differentiate it. `jaxarm.simulate_jit` is it jitted, `jaxarm.simulate_batch`
    jitted and vmapped.

    Args:
        arm: the plant.
        case: the scenario.
        reference: from `make_reference` with the same `config`.
        config: static settings.
        model_arm: the controller's arm, if it differs from the plant's (default: the
            plant, in still water).
        progress: from `jaxarm.progress_channel`: the simulated time is reported to
            it every `PROGRESS_EVERY` records (None: no reports).

    Returns:
        `Rollout`.
    """
    check_dtypes(arm=arm, case=case, reference=reference, model_arm=model_arm)
    check_case(case)
    warn_unresolvable_tolerances(config, arm.dtype)
    check_joint_counts(arm, case, reference, model_arm)
    check_reference_for(reference, config)
    state0, fs0 = _start(arm, case, reference)
    outer, rows, carry0 = _loop(arm, case, reference, config, model_arm, state0, fs0, progress)
    with jax.named_scope("closed_loop_scan"):
        carry, records = jax.lax.scan(outer, carry0, rows)
    return Rollout(records, _finish(case, reference, config, carry))


def _start(arm: Arm, case: Case, reference: Reference):
    """The initial state (`initial_state`) and f_s(0), the surface's offset at t = 0."""
    state0 = initial_state(arm, case, reference)
    error0 = state0.q - reference.q[0]
    fs0 = (state0.qd - reference.qd[0]) + case.gains.c0 * error0
    return state0, fs0


def _loop(arm, case, reference, config, model_arm, state0, fs0, progress=None):
    """The closed loop as one scan: (its body, its rows, its initial carry).

    The carry is (state, metric accumulators, grid index, integrator's carry); row k
    holds the integrator's inputs from record k to record k + 1 (see `_fixed_step`,
    `_adaptive`). `simulate` scans it whole; `simulate_batch` with a progress sink
    scans it in segments (`_segment`)."""
    plant, model = _plant_and_model(arm, model_arm, config)
    rhs = lambda u, x, implicit=None: _loop_dynamics(
        plant, model, case, config, fs0, u, x, implicit
    )
    if config.control_period is not None:
        rhs = _Sampled(rhs, functools.partial(_held_dynamics, plant, case))
    r = config.num_records
    advance, rows, solver0 = (_adaptive if config.adaptive else _fixed_step)(
        rhs, case, reference, config, state0
    )
    sample = functools.partial(_sample, case, reference, config)

    @jax.checkpoint
    def outer(carry, row):
        """Record k's instant, then the integration to the next one: the record comes
        first, from the signals of the first evaluation at its instant."""
        state, acc, k, solver = carry
        next_state, signals, solver, effort = advance(state, row, solver)
        acc = _metrics.count_steps(sample(acc, state, signals, k), *effort)
        record = _record(reference, state, signals, k) if config.record else None
        k = k + 2 * config.substeps
        if progress is not None:
            last = 2 * config.substeps * r
            jax.lax.cond(
                ((k // (2 * config.substeps)) % PROGRESS_EVERY == 0) & (k <= last),
                lambda: report_progress(progress, reference.time[jnp.minimum(k, last)]),
                lambda: None,
            )
        return (next_state, acc, k, solver), record

    acc0 = _metrics.start(zeros_like_carry(state0.q[0]), state0.q.shape[-1])
    return outer, rows, (state0, acc0, jnp.zeros((), jnp.int32), solver0)


def _finish(case: Case, reference: Reference, config: SimConfig, carry) -> Metrics:
    """The metrics of a finished loop, from its last carry."""
    last, acc, _, _ = carry
    acc = _metrics.watch_speed(acc, last.qd)  # at the end: inside the scan it cost 45 %
    r = config.num_records
    return _metrics.finish(acc, config.divergence_bound, case.disturbance.onset, r + 1,
                           config.speed_bound, reference.time[2 * config.substeps * r])  # fmt: skip


def _segment(arm, case, reference, config, model_arm, fs0, carry, first, span: int):
    """Rows first .. first + span - 1 of the loop's scan, from `carry`: (carry, records).
    Rows past the last leave the carry as it is (their records are dropped by the
    caller), so that every segment has one shape and one compiled program."""
    outer, rows, _ = _loop(arm, case, reference, config, model_arm, carry[0], fs0)
    count = config.num_records + 1

    def body(c, i):
        j = first + i
        row = jax.tree.map(lambda a: a[jnp.minimum(j, count - 1)], rows)
        after, record = outer(c, row)
        return jax.tree.map(lambda a, b: jnp.where(j < count, a, b), after, c), record

    with jax.named_scope("closed_loop_segment"):
        return jax.lax.scan(body, carry, jnp.arange(span))


def _sample(case: Case, reference: Reference, config: SimConfig, acc, state, signals, k):
    """The metrics with the record at grid index k (a record instant) added."""
    error = signals.position - reference.position[k]
    return _metrics.accumulate(
        acc, config.active_smoothing, config.settle_tolerance, case.disturbance.onset,
        reference.time[k], error, signals.f_ext - state.force, signals.tau,
    )  # fmt: skip


def _record(reference: Reference, state: LoopState, signals: Signals, k) -> Records:
    return Records(
        reference.time[k], signals.position, reference.position[k], signals.f_ext,
        state.force, signals.tau, signals.surface, state.delta,
    )  # fmt: skip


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


_simulate_compiled = lazy_jit(simulate, static_argnames="config")


def simulate_jit(
    arm: Arm,
    case: Case,
    reference: Reference,
    config: SimConfig,
    model_arm: Arm | None = None,
    progress: ProgressChannel | None = None,
) -> Rollout:
    """`simulate`, jitted (config static): one run, compiled once per config. The
    reference's settings are checked here, where they are concrete: inside the jit only its
    length is known, and references for two configs can have the same length (a record
    interval twice as long over the same horizon)."""
    check_reference_for(reference, config)
    return _simulate_compiled(arm, case, reference, config, model_arm, progress)


def vmap_simulate(batch_arm: bool) -> Callable[..., Rollout]:
    """`simulate` vmapped over the cases, and over the plants when `batch_arm`.

    The reference, config, controller's arm and progress channel are shared by the
    batch. Call it as `vmap_simulate(b)(arm, cases, reference, config, model_arm,
    progress)`; the one place the batch axes are written.
    """
    return jax.vmap(simulate, in_axes=(0 if batch_arm else None, 0, None, None, None, None))


@lazy_jit(static_argnames=("config", "batch_arm"))
def _simulate_batch(arm, cases, reference, config, batch_arm, model_arm, progress):
    return vmap_simulate(batch_arm)(arm, cases, reference, config, model_arm, progress)


def _arm_axis(batch_arm: bool):
    return 0 if batch_arm else None


def _begin(arm, case, reference, config, model_arm):
    """(f_s(0), the loop's initial carry) of one run."""
    state0, fs0 = _start(arm, case, reference)
    return fs0, _loop(arm, case, reference, config, model_arm, state0, fs0)[2]


@lazy_jit(static_argnames=("config", "batch_arm"))
def closed_loop_start(arm, cases, reference, config, batch_arm, model_arm):
    """`_begin` for a batch: each variant's f_s(0) and initial carry."""
    axes = (_arm_axis(batch_arm), 0, None, None, None)
    return jax.vmap(_begin, in_axes=axes)(arm, cases, reference, config, model_arm)


@lazy_jit(static_argnames=("config", "batch_arm", "span"))
def closed_loop_segment(arm, cases, reference, config, batch_arm, model_arm, fs0, carry, first,
                        span):  # fmt: skip
    """`_segment` for a batch; `first` is traced, so every segment runs one program."""
    axes = (_arm_axis(batch_arm), 0, None, None, None, 0, 0, None, None)
    return jax.vmap(_segment, in_axes=axes)(
        arm, cases, reference, config, model_arm, fs0, carry, first, span
    )


@lazy_jit(static_argnames=("config",))
def closed_loop_finish(cases, reference, config, carry):
    """`_finish` for a batch."""
    return jax.vmap(_finish, in_axes=(0, None, None, 0))(cases, reference, config, carry)


def _simulate_batch_in_segments(arm, cases, reference, config, batch_arm, model_arm, progress):
    """`_simulate_batch`, with the horizon run in segments of about `PROGRESS_EVERY`
    records and `progress` called from here between them.

    A report from inside the compiled scan (`jax.debug.callback`) would put a host
    callback into the program, and JAX neither writes nor reads such a program in its
    persistent compilation cache: every process would compile it again. Segments keep
    the programs free of callbacks (start, one segment program for every segment, finish)
    and give the host a point between them to report and to be interrupted at. The
    arithmetic is the single scan's, row by row."""
    count = config.num_records + 1  # scan rows: one per record
    segments = -(-count // PROGRESS_EVERY)
    span = -(-count // segments)  # the last segment is padded by fewer than `segments` rows
    fs0, carry = closed_loop_start(arm, cases, reference, config, batch_arm, model_arm)
    times = np.asarray(reference.time)
    last = 2 * config.substeps * config.num_records
    parts = []
    for s in range(segments):
        carry, records = closed_loop_segment(
            arm, cases, reference, config, batch_arm, model_arm, fs0, carry, s * span, span
        )
        jax.block_until_ready(carry)
        parts.append(records)
        progress(float(times[min(2 * config.substeps * (s + 1) * span, last)]))
    metrics = closed_loop_finish(cases, reference, config, carry)
    records = None
    if config.record:
        records = jax.tree.map(lambda *xs: jnp.concatenate(xs, axis=1)[:, :count], *parts)
    return Rollout(records, metrics)


def simulate_batch(
    arm: Arm,
    cases: Case,
    reference: Reference,
    config: SimConfig,
    model_arm: Arm | None = None,
    progress: Callable[[float], None] | None = None,
) -> Rollout:
    """`simulate` for a batch of cases (and optionally of plants): jit(vmap(simulate)).

    Args:
        arm: one plant, or a batch of plants with the same leading axis as `cases`.
        cases: a batch of cases (see `jaxarm.stack`), leading axis B.
        reference: shared by the batch.
        config: static settings.
        model_arm: one arm for the controller's model, shared by the batch
            (default: each variant's plant).
        progress: called with the simulated time (s) about every `PROGRESS_EVERY`
            records and at the end, e.g. `jaxarm.Progress(config.horizon).update`. The
            horizon then runs in segments of that many records, from the host (three
            small programs instead of one, each cached across processes like any
            other); changing the sink does not recompile, and the results are the
            same as without it.

    Returns:
        `Rollout` with a leading batch axis on every array.
    """
    check_dtypes(arm=arm, cases=cases, reference=reference, model_arm=model_arm)
    check_case(cases)
    if np.ndim(cases.disturbance.onset) == 0:  # a scalar per case
        raise ValueError("simulate_batch takes a batch of cases (jaxarm.stack([...])), got one")
    check_joint_counts(arm, cases, reference, model_arm)
    check_reference_for(reference, config)  # here the settings are concrete
    batch = jax.tree.leaves(cases)[0].shape[0]
    batch_arm = len(arm.batch_shape) == 1
    if batch_arm and arm.batch_shape[0] != batch:
        raise ValueError(f"{arm.batch_shape[0]} arms for {batch} cases")
    check_records(config, batch)
    if progress is None:
        return _simulate_batch(arm, cases, reference, config, batch_arm, model_arm, None)
    if not callable(progress):
        raise ValueError(f"progress must be callable with the simulated time, got {progress!r}")
    return _simulate_batch_in_segments(arm, cases, reference, config, batch_arm, model_arm,
                                       progress)  # fmt: skip
