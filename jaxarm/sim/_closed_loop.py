"""The closed loop: plant (1) under law (13) or (24), scanned over time.

Three kinds of data stay apart: `SimConfig` is static (it shapes the scan); `Arm`, `Case`
and `Reference` are traced parameters (vmap and differentiate them); `LoopState` is what
evolves: the joints and the controller's own state. The controller is `jaxarm.control`'s
`SlidingModeArm` (a `Controller`), the metrics `sim._metrics`, how the loop advances between
two records `sim._stepping`, a batch `sim._batch`; this module composes them with the plant.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp

from ..base._carry import zeros_like_carry
from ..base._compile import lazy_jit
from ..base._dtypes import check_dtypes
from ..control._cases import Case, check_case
from ..control._laws import velocity_gain
from ..control._sliding_mode import ArmMeasurement, ArmParams, SlidingModeArm
from ..control._state import LoopState
from ..physics._arm import Arm
from ..physics._terms import PlantTerms, acceleration, matvec, plant_for
from . import _metrics as _metrics
from ._config import SimConfig, warn_unresolvable_tolerances
from ._metrics import Metrics, Records
from ._path import Reference, check_reference_for, solve_task
from ._progress import ProgressChannel, report_progress
from ._stepping import Held, Instant, Signals, _Sampled, advancer
from .solvers import VectorField

PROGRESS_EVERY = 100  # records between two progress reports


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
    return _loop_dynamics(plant, model, case, config, fs0, Instant(*inputs), state)


def _loop_dynamics(
    plant,
    model,
    case: Case,
    config: SimConfig,
    fs0,
    inputs: Instant,
    state: LoopState,
    implicit=None,
    with_rate: bool = False,
):
    """`loop_dynamics` on the plant's and model's terms functions. With `implicit` =
    (shift, prior), the field's linearly implicit part (`VectorField.linearly_implicit`,
    a stage of `ros2_step`): it returns
    W⁻¹ (ẋ + prior) for W = I - shift · J, J's one nonzero block the joint
    accelerations' response to the controller's velocity feedback, -(M + M_A)⁻¹ diag(d)
    (`velocity_gain`): (M + M_A + shift · diag(d)) k_q̈ = force + (M + M_A) prior_q̈, one
    Cholesky solve as before; every other component is ẋ + prior. With `with_rate` too,
    ((that, ẋ itself), Signals): the rate a Rosenbrock method's later stages combine
    (`VectorField.linearly_implicit_with_rate`; ẋ's q̈ one more solve, of M + M_A)."""
    t, desired = inputs.t, inputs.desired
    smoothing = config.active_smoothing
    measured, plant_pass = _measurement(plant, model, state)
    arm_step = SlidingModeArm(smoothing).step(ArmParams(case, fs0), state.controller, measured,
                                              desired, t)  # fmt: skip
    tau, sf, terms = arm_step.tau, arm_step.surface, plant_pass[0]
    tau_d, f_ext = case.disturbance.at(t)  # the signals keep the value at t itself
    damping, drive = None, tau
    if implicit is not None:
        shift, prior = implicit
        damping = shift * velocity_gain(case, smoothing, state.controller, sf.s)
        drive = tau + matvec(terms.mass + terms.added_mass, prior.qd)
    if inputs.right is not None:  # the plant integrates from t on: the limit from the right
        disturbance = case.disturbance.at(t, right_limit=inputs.right)
    else:
        disturbance = (tau_d, f_ext)
    qdd = acceleration(terms, drive, *disturbance, damping=damping)
    derivative = LoopState(state.qd, qdd, arm_step.rates)
    signals = Signals(tau, sf.s, f_ext, terms.position)
    if implicit is None:
        return derivative, signals
    solved = _plus(derivative, prior)._replace(qd=qdd)
    if not with_rate:
        return solved, signals
    rate = derivative._replace(qd=acceleration(terms, tau, *disturbance))
    return (solved, rate), signals


def _measurement(plant, model, state: LoopState):
    """What the controller measures at `state`, and a list its model fills with the plant's
    terms at (q, q̇, q̇_r, t): the loop's plant pass. Without an arm of its own (`model`
    None) the controller models the plant in still water, and that one pass serves both;
    with one, its model is a pass of its own, after the plant's."""

    def believed(qd_r, t):
        terms = plant(state.q, state.qd, qd_r, t)
        plant_pass.append(terms)
        return terms.still_water() if model is None else model(state.q, state.qd, qd_r, t)

    plant_pass: list[PlantTerms] = []
    return ArmMeasurement(state.q, state.qd, believed), plant_pass


def _plus(a, b):
    return jax.tree.map(lambda x, y: x + y, a, b)


def _held_dynamics(
    plant, case: Case, held: Held, u: Instant, state: LoopState, implicit=None,
    with_rate: bool = False,
):  # fmt: skip
    """(d state/dt, Signals) between two samples: the plant under the held torque and the
    disturbance at u (see `loop_dynamics`); the controller's state moves at its held
    rates. With `implicit` = (shift, prior), a stage of `ros2_step` with J = 0 (the held
    torque feeds nothing back): ẋ + prior; with `with_rate` too, (ẋ + prior, ẋ)."""
    terms = plant(state.q, state.qd, None, u.t)
    right = False if u.right is None else u.right
    qdd = acceleration(terms, held.tau, *case.disturbance.at(u.t, right_limit=right))
    derivative = LoopState(state.qd, qdd, held.rates)
    if implicit is None:
        return derivative, held.signals
    solved = _plus(derivative, implicit[1])
    return ((solved, derivative) if with_rate else solved), held.signals


class Rollout(NamedTuple):
    """Result of `simulate`: records (None when config.record is False) and metrics."""

    records: Records | None
    metrics: Metrics


def initial_state(arm: Arm, case: Case, reference: Reference) -> LoopState:
    """At rest at the initial point (plus the case's offset), estimates at their t = 0 values.

    The surface integrals start at 0, except ∫sig(θ̇_e)^α₂ at θ_e(0) when
    `case.literal_pid` (Eq. (36) as printed)."""
    position = reference.initial_position + case.initial_offset
    start = solve_task(arm, reference.rotation, position, reference.initial_guess, iterations=40)
    zeros = zeros_like_carry(start.q)  # batched like q (see _carry)
    measured = ArmMeasurement(start.q, zeros, None)  # the estimates' start needs no model
    params = ArmParams(case, None)  # nor f_s(0)
    desired0 = (reference.q[0], reference.qd[0], reference.qdd[0])
    estimates = SlidingModeArm().init(params, measured, desired0)
    return LoopState(start.q, zeros, estimates)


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
        progress: from `jaxarm.sim.progress_channel`: the simulated time is reported to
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
    dynamics = functools.partial(_loop_dynamics, plant, model, case, config, fs0)
    if config.control_period is None:
        loop = _field(dynamics)
    else:
        held = functools.partial(_held_dynamics, plant, case)
        loop = _Sampled(dynamics, lambda h: _field(functools.partial(held, h)))
    r = config.num_records
    advance, rows, solver0 = advancer(loop, case, reference, config, state0)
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


def _field(dynamics: Callable) -> VectorField:
    """The loop's `VectorField` from its dynamics (u, x, implicit=None, with_rate=False) ->
    (ẋ, Signals), which offer the linearly implicit part through `implicit` = (shift,
    prior), and the rate beside it through `with_rate`."""
    return VectorField(
        dynamics,  # (u, x): implicit None
        lambda u, x, shift, prior: dynamics(u, x, (shift, prior)),
        linearly_implicit_with_rate=lambda u, x, shift, prior: dynamics(u, x, (shift, prior), True),
    )


def _finish(case: Case, reference: Reference, config: SimConfig, carry) -> Metrics:
    """The metrics of a finished loop, from its last carry."""
    last, acc, _, _ = carry
    acc = _metrics.watch_speed(acc, last.qd)  # at the end: inside the scan it cost 45 %
    r = config.num_records
    return _metrics.finish(acc, config.divergence_bound, case.disturbance.onset, r + 1,
                           config.speed_bound, reference.time[2 * config.substeps * r])  # fmt: skip


def _sample(case: Case, reference: Reference, config: SimConfig, acc, state, signals, k):
    """The metrics with the record at grid index k (a record instant) added."""
    error = signals.position - reference.position[k]
    return _metrics.accumulate(
        acc, config.active_smoothing, config.settle_tolerance, case.disturbance.onset,
        reference.time[k], error, signals.f_ext - state.controller.force, signals.tau,
    )  # fmt: skip


def _record(reference: Reference, state: LoopState, signals: Signals, k) -> Records:
    return Records(
        reference.time[k], signals.position, reference.position[k], signals.f_ext,
        state.controller.force, signals.tau, signals.surface, state.controller.delta,
    )  # fmt: skip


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
