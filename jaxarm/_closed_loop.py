"""The closed loop: plant (1) under law (13) or (24), scanned over time with RK4.

Three kinds of data stay apart: `SimConfig` is static (it shapes the scan);
`Arm`, `Case` and `Reference` are traced parameters (vmap and differentiate
them); `LoopState` is what evolves. The controller is `jaxarm._control`, the
metrics `jaxarm._metrics`; this module composes them with the plant.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp

from . import _metrics
from ._arm import Arm
from ._budget import check_records
from ._carry import zeros_like_carry
from ._cases import Case
from ._control import adaptive_rates, control_torque, surface
from ._dtypes import check_dtypes
from ._kinematics import inverse_kinematics, pose_matrix
from ._metrics import Metrics, Records
from ._path import PAPER_DURATION, TIME_LAWS, Reference
from ._plant import PlantTerms, acceleration, rk4_step
from ._plant import plant_terms as autodiff_plant_terms
from ._progress import ProgressChannel, progress_channel, report_progress
from ._recursive import spatial_plant_terms
from ._smooth import Smoothing
from ._spatial_arm import spatial_arm
from ._wavelet import Wavelet

DYNAMICS = ("recursive", "autodiff")
PROGRESS_EVERY = 100  # records between two progress reports


@dataclasses.dataclass(frozen=True)
class SimConfig:
    """Static settings of a closed-loop run (they shape the compiled scan).

    Attributes:
        horizon: simulated time, s (paper: 1000).
        step: fixed RK4 step, s. The laws are continuous-time and K_r = 30 on the
            light wrist is stiff; 0.01 s is stable and converged (see README).
        record_interval: sampling time of the records and metrics, s (paper: 0.05).
        time_law: "quintic" (C², at rest at both ends) or "linear".
        path_duration: time to traverse the path, s (default 1000, the paper's), so a
            shorter horizon runs the first part of the paper's scenario; None: the
            horizon (the whole path, faster).
        divergence_bound: a total position error above this (m) marks the run diverged.
        settle_tolerance: error (m) that defines the settling time after the onset.
        smooth: for gradient-based tuning: tanh everywhere in sat, a sigmoid edge on
            the dead zone of (31), a smoothed sig(x)^α in the surfaces and |s| in its
            ‖s‖₁, and a smoothed |τ| and max in the peak-torque and TV(τ) metrics, so
            that the rollout and its loss are smooth functions of the gains.
        smoothing: the widths of those smoothed functions (used only when `smooth`).
        record: keep the sampled traces (False: metrics only, for large batches).
        dynamics: "recursive" (default: spatial recursions, `jaxarm.plant_terms`) or
            "autodiff" (the slower oracle, `jaxarm.oracle.plant_terms`); the same
            plant, for side-by-side checks and benchmarks.
    """

    horizon: float = 1000.0
    step: float = 0.01
    record_interval: float = 0.05
    time_law: str = "quintic"
    path_duration: float | None = PAPER_DURATION
    divergence_bound: float = 1.0
    settle_tolerance: float = 0.005
    smooth: bool = False
    smoothing: Smoothing = Smoothing()
    record: bool = True
    dynamics: str = "recursive"

    def __post_init__(self):
        if self.dynamics not in DYNAMICS:
            raise ValueError(f"SimConfig.dynamics must be one of {DYNAMICS}, got {self.dynamics!r}")
        for name in ("horizon", "step", "record_interval", "divergence_bound", "settle_tolerance"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"SimConfig.{name} must be a positive number, got {value!r}")
        if self.path_duration is not None and not (
            isinstance(self.path_duration, int | float) and self.path_duration > 0
        ):
            raise ValueError(
                f"SimConfig.path_duration must be positive, got {self.path_duration!r}"
            )
        if self.time_law not in TIME_LAWS:
            raise ValueError(
                f"SimConfig.time_law must be one of {TIME_LAWS}, got {self.time_law!r}"
            )
        if not isinstance(self.smoothing, Smoothing):
            raise ValueError(f"SimConfig.smoothing must be a Smoothing, got {self.smoothing!r}")
        if not _divides(self.step, self.record_interval):
            raise ValueError(
                f"SimConfig.step={self.step} must divide record_interval={self.record_interval}"
            )
        if not _divides(self.record_interval, self.horizon):
            raise ValueError(
                f"SimConfig.record_interval={self.record_interval} must divide "
                f"horizon={self.horizon}"
            )

    @property
    def substeps(self) -> int:
        return round(self.record_interval / self.step)

    @property
    def num_records(self) -> int:
        return round(self.horizon / self.record_interval)

    @property
    def active_smoothing(self) -> Smoothing | None:
        """The smoothing the laws and metrics use: None for the laws as printed."""
        return self.smoothing if self.smooth else None


def _divides(small: float, big: float) -> bool:
    ratio = big / small
    return round(ratio) >= 1 and abs(ratio - round(ratio)) < 1e-9 * ratio


class LoopState(NamedTuple):
    """The evolving closed-loop state.

    Attributes:
        q, qd: (6,) joint angles and velocities.
        int_error: (6,) ∫ sig(θ_e)^α₁.
        int_rate: (6,) ∫ sig(θ̇_e)^α₂ (from θ_e(0) in the literal reading of case 2).
        int_surface: (6,) ∫ sig(s_c)^α₃.
        net: `Wavelet` estimates (Ŵ, â, b̂).
        delta: () δ̂_r.
        force: (3,) F̂.
    """

    q: jax.Array
    qd: jax.Array
    int_error: jax.Array
    int_rate: jax.Array
    int_surface: jax.Array
    net: Wavelet
    delta: jax.Array
    force: jax.Array


class Signals(NamedTuple):
    """What the loop computes at one instant besides the state derivative."""

    tau: jax.Array
    surface: jax.Array
    f_ext: jax.Array
    position: jax.Array


def plant_model(arm: Arm, config: SimConfig) -> Callable[..., PlantTerms]:
    """(q, q̇, v) -> `PlantTerms` of `arm` by `config.dynamics`; the arm's
    state-independent part is computed here, once, not at every evaluation."""
    if config.dynamics == "autodiff":
        return lambda q, qd, v: autodiff_plant_terms(arm, q, qd, v)
    spatial = spatial_arm(arm)
    return lambda q, qd, v: spatial_plant_terms(spatial, q, qd, v)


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
        fs0: (6,) f_s(0) = θ̇_e(0) + c₀ θ_e(0).
        inputs: (t, (θ_d, θ̇_d, θ̈_d)).
        state: `LoopState`.
        model_arm: the arm the controller's model is built on (default: the plant).
    """
    plant, model = _plant_and_model(arm, model_arm, config)
    return _loop_dynamics(plant, model, case, config, fs0, inputs, state)


def _loop_dynamics(plant, model, case: Case, config: SimConfig, fs0, inputs, state: LoopState):
    t, desired = inputs
    smoothing = config.active_smoothing
    with jax.named_scope("surface"):
        sf = surface(case, smoothing, state, t, desired, fs0)
    terms = plant(state.q, state.qd, sf.qd_r)
    model_terms = terms if model is None else model(state.q, state.qd, sf.qd_r)
    with jax.named_scope("control_law"):
        tau = control_torque(case, smoothing, model_terms, state, sf)
    tau_d, f_ext = case.disturbance.at(t)
    qdd = acceleration(terms, tau, tau_d, f_ext)
    with jax.named_scope("adaptive_laws"):
        rates = adaptive_rates(case, smoothing, model_terms, state, sf.s)
    derivative = LoopState(
        state.qd, qdd, sf.d_error, sf.d_rate, sf.d_surface, rates.net, rates.delta, rates.force
    )
    return derivative, Signals(tau, sf.s, f_ext, terms.position)


class Rollout(NamedTuple):
    """Result of `simulate`: records (None when config.record is False) and metrics."""

    records: Records | None
    metrics: Metrics


def initial_state(arm: Arm, case: Case, reference: Reference) -> LoopState:
    """At rest at the initial point (plus the case's offset), estimates at their t = 0 values.

    The surface integrals start at 0, except ∫sig(θ̇_e)^α₂ at θ_e(0) when
    `case.literal_pid` (Eq. (36) as printed)."""
    dtype = arm.dtype
    start = inverse_kinematics(
        arm,
        pose_matrix(reference.rotation, reference.initial_position + case.initial_offset),
        reference.initial_guess,
        iterations=40,
    )
    zeros = zeros_like_carry(start.q)  # batched like q (see _carry)
    m = case.dilation0.shape[1]
    net = Wavelet(
        weight=jnp.full((m, 6), case.weight0, dtype),
        dilation=case.dilation0,
        translation=jnp.full((6, m), case.translation0, dtype),
    )
    int_rate = zeros + case.literal_pid * (start.q - reference.q[0])  # + 0: never -0.0
    return LoopState(start.q, zeros, zeros, int_rate, zeros, net, zeros[0], zeros[:3])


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
        model_arm: the controller's arm, if it differs from the plant's.
        progress: from `jaxarm.progress_channel`: the simulated time is reported to
            it every `PROGRESS_EVERY` records (None: no reports).

    Returns:
        `Rollout`.
    """
    check_dtypes(arm=arm, case=case, reference=reference, model_arm=model_arm)
    dtype = arm.dtype
    h = jnp.asarray(config.step, dtype)
    smoothing = config.active_smoothing
    onset = case.disturbance.onset
    state0 = initial_state(arm, case, reference)
    error0 = state0.q - reference.q[0]
    fs0 = (state0.qd - reference.qd[0]) + case.gains.c0 * error0
    plant, model = _plant_and_model(arm, model_arm, config)
    rhs = lambda u, x: _loop_dynamics(plant, model, case, config, fs0, u, x)

    r, sub = config.num_records, config.substeps
    last = 2 * sub * r  # grid index of the last record, t = horizon

    def grid(x, offset):
        """Samples at t_j + offset·h/2 for every step j, shaped (r + 1, sub): the last
        row repeats the sample at the horizon, for the last record's row (below)."""
        picked = x[offset : offset + 2 * r * sub : 2].reshape((r, sub) + x.shape[1:])
        return jnp.concatenate([picked, jnp.broadcast_to(x[last], (1, sub) + x.shape[1:])])

    # RK4 inputs per step, (start, middle, end), each (t, (θ_d, θ̇_d, θ̈_d)), and the step
    # length. The last record starts no step, but it takes a row of its own, of
    # zero-length steps, so that its signals come from the same scan body as every
    # other record's: one copy of the loop dynamics in the compiled graph, not two
    # (the forward and gradient compile in about half the time; the row costs
    # `sub` evaluations of a wasted step, 1/r of the run).
    stages = tuple(
        (
            grid(reference.time, o),
            (grid(reference.q, o), grid(reference.qd, o), grid(reference.qdd, o)),
        )
        for o in (0, 1, 2)
    )
    steps = jnp.concatenate([jnp.full((r,), h), jnp.zeros((1,), dtype)])

    def sample(acc, state, sig_k, k):
        """Metrics and the record at grid index k (a record instant), whose signals
        `sig_k` are those of the first RK4 stage from it (no extra evaluation)."""
        t = reference.time[k]
        error = sig_k.position - reference.position[k]
        acc = _metrics.accumulate(
            acc, smoothing, config.settle_tolerance, onset, t, error,
            sig_k.f_ext - state.force, sig_k.tau,
        )  # fmt: skip
        record = Records(
            t, sig_k.position, reference.position[k], sig_k.f_ext, state.force, sig_k.tau,
            sig_k.surface, state.delta,
        )  # fmt: skip
        return acc, record

    @jax.checkpoint
    def outer(carry, row):
        """Record k's instant and the steps to the next: the record comes first,
        from the signals of the first step's first stage."""
        state, acc, k = carry
        u, step = row
        next_state, signals = jax.lax.scan(
            lambda x, u_j: rk4_step(rhs, x, step, u_j, has_aux=True), state, u
        )
        acc, record = sample(acc, state, jax.tree.map(lambda a: a[0], signals), k)
        k = k + 2 * sub
        if progress is not None:
            jax.lax.cond(
                ((k // (2 * sub)) % PROGRESS_EVERY == 0) & (k <= last),
                lambda: report_progress(progress, reference.time[jnp.minimum(k, last)]),
                lambda: None,
            )
        return (next_state, acc, k), record if config.record else None

    with jax.named_scope("closed_loop_scan"):
        (_, acc, _), records = jax.lax.scan(
            outer, (state0, _metrics.start(zeros_like_carry(state0.q[0])), 0), (stages, steps)
        )
    return Rollout(records, _metrics.finish(acc, config.divergence_bound, onset, r + 1))


simulate_jit = jax.jit(simulate, static_argnames="config")
simulate_jit.__doc__ = "`simulate`, jitted (config static): one run, compiled once per config."


def vmap_simulate(batch_arm: bool) -> Callable[..., Rollout]:
    """`simulate` vmapped over the cases, and over the plants when `batch_arm`.

    The reference, config, controller's arm and progress channel are shared by the
    batch. Call it as `vmap_simulate(b)(arm, cases, reference, config, model_arm,
    progress)`; the one place the batch axes are written.
    """
    return jax.vmap(simulate, in_axes=(0 if batch_arm else None, 0, None, None, None, None))


@functools.partial(jax.jit, static_argnames=("config", "batch_arm"))
def _simulate_batch(arm, cases, reference, config, batch_arm, model_arm, progress):
    return vmap_simulate(batch_arm)(arm, cases, reference, config, model_arm, progress)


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
        progress: called with the simulated time (s) every `PROGRESS_EVERY`
            records, e.g. `jaxarm.Progress(config.horizon).update`; changing it
            does not recompile.

    Returns:
        `Rollout` with a leading batch axis on every array.
    """
    check_dtypes(arm=arm, cases=cases, reference=reference, model_arm=model_arm)
    batch = jax.tree.leaves(cases)[0].shape[0]
    batch_arm = arm.dh.ndim == 3
    if batch_arm and arm.dh.shape[0] != batch:
        raise ValueError(f"{arm.dh.shape[0]} arms for {batch} cases")
    check_records(config, batch)
    if progress is None:
        return _simulate_batch(arm, cases, reference, config, batch_arm, model_arm, None)
    with progress_channel(progress) as channel:
        out = _simulate_batch(arm, cases, reference, config, batch_arm, model_arm, channel)
        return jax.block_until_ready(out)  # every report arrives while the channel is open
