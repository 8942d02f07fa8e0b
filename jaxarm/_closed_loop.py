"""The closed loop: plant (1) under law (13) or (24), scanned over time with RK4.

Three kinds of data stay apart: `SimConfig` is static (it shapes the scan);
`Arm`, `Case` and `Reference` are traced parameters (vmap and differentiate
them); `LoopState` is what evolves.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._arm import Arm
from ._cases import Case
from ._kinematics import inverse_kinematics, pose_matrix
from ._path import (
    PAPER_INITIAL_GUESS_DEG,
    PAPER_INITIAL_POSITION,
    PAPER_ORIENTATION,
    Path,
    desired_motion,
    paper_path,
)
from ._plant import PlantTerms, acceleration, matvec, rk4_step
from ._plant import plant_terms as autodiff_plant_terms
from ._recursive import spatial_arm, spatial_plant_terms
from ._smooth import safe_sqrt, saturation, sig, smooth_abs, smooth_max, smooth_sig
from ._wavelet import Wavelet, adaptation, output

DYNAMICS = ("recursive", "autodiff")


@dataclasses.dataclass(frozen=True)
class SimConfig:
    """Static settings of a closed-loop run (they shape the compiled scan).

    Attributes:
        horizon: simulated time, s (paper: 1000).
        step: fixed RK4 step, s. The laws are continuous-time and K_r = 30 on the
            light wrist is stiff; 0.01 s is stable and converged (see README).
        record_interval: sampling time of the records and metrics, s (paper: 0.05).
        time_law: "quintic" (C², at rest at both ends) or "linear".
        path_duration: time to traverse the path, s; default: the horizon (the
            paper). A shorter horizon with path_duration=1000 runs the first part
            of the paper's scenario.
        divergence_bound: a total position error above this (m) marks the run diverged.
        settle_tolerance: error (m) that defines the settling time after the onset.
        smooth: for gradient-based tuning: tanh everywhere in sat, a
            sigmoid edge of relative width `DEAD_ZONE_SMOOTHING` on the dead zone of (31),
            x (x² + w²)^((α-1)/2) (w = `SIG_SMOOTHING`) for sig(x)^α in the surfaces,
            sqrt(s² + w²) - w (w = `ABS_SMOOTHING`) for |s| in its ‖s‖₁, and the same
            smoothing (w = `TORQUE_SMOOTHING`) of |τ| and max in the peak-torque and TV(τ)
            metrics, so that the rollout and its loss are smooth functions of the gains.
        record: keep the sampled traces (False: metrics only, for large batches).
        progress: report simulated time to `progress_hook` every 100 records.
        dynamics: "recursive" (default: spatial recursions, `jaxarm.plant_terms`) or
            "autodiff" (the slower oracle, `jaxarm.oracle.plant_terms`); the same
            plant, for side-by-side checks and benchmarks.
    """

    horizon: float = 1000.0
    step: float = 0.01
    record_interval: float = 0.05
    time_law: str = "quintic"
    path_duration: float | None = None
    divergence_bound: float = 1.0
    settle_tolerance: float = 0.005
    smooth: bool = False
    record: bool = True
    progress: bool = False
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
        if self.time_law not in ("quintic", "linear"):
            raise ValueError(
                f"SimConfig.time_law must be 'quintic' or 'linear', got {self.time_law!r}"
            )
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


def _divides(small: float, big: float) -> bool:
    ratio = big / small
    return round(ratio) >= 1 and abs(ratio - round(ratio)) < 1e-9 * ratio


class Reference(NamedTuple):
    """Desired motion on the half-step grid t = k h/2, k = 0 .. 2N, and the start.

    Attributes:
        time: (2N+1,) s.
        position: (2N+1, 3) desired end-effector position, m.
        q, qd, qdd: (2N+1, 6) desired joint motion.
        rotation: (3, 3) desired end-effector orientation.
        initial_position: (3,) initial end-effector position, m.
        initial_guess: (6,) IK start for the initial configuration.
    """

    time: jax.Array
    position: jax.Array
    q: jax.Array
    qd: jax.Array
    qdd: jax.Array
    rotation: jax.Array
    initial_position: jax.Array
    initial_guess: jax.Array


def make_reference(
    arm: Arm,
    config: SimConfig,
    path: Path | None = None,
    *,
    rotation=PAPER_ORIENTATION,
    initial_position=PAPER_INITIAL_POSITION,
    initial_guess_deg=PAPER_INITIAL_GUESS_DEG,
    max_residual: float | None = None,
) -> Reference:
    """Samples the desired motion for `config` (IK along the path, once).

    Args:
        arm: the arm whose kinematics the controller uses.
        config: the run's settings.
        path: the path (default: the paper's ABCDEFGHI).
        rotation: (3, 3) desired orientation, held along the path.
        initial_position: (3,) initial end-effector position, m.
        initial_guess_deg: (6,) IK start for the path's first point, degrees.
        max_residual: largest IK residual accepted (default 1e-8 in float64, 1e-4 in
            float32).

    Returns:
        The `Reference`.

    Raises:
        ValueError: if the path leaves the workspace (IK residual too large).
    """
    path = paper_path(arm.dtype) if path is None else path
    n = 2 * config.num_records * config.substeps
    times = np.linspace(0.0, config.horizon, n + 1)
    guess = np.radians(np.asarray(initial_guess_deg, float))
    desired = desired_motion(
        arm,
        path,
        times,
        config.path_duration or config.horizon,
        rotation=rotation,
        q_guess=guess,
        law=config.time_law,
    )
    if max_residual is None:
        max_residual = 1e-8 if arm.dtype == jnp.float64 else 1e-4
    residual = np.asarray(desired.residual)
    worst = int(np.argmax(residual))
    if not residual[worst] <= max_residual:
        raise ValueError(
            f"the path leaves the workspace: IK residual {residual[worst]:.3g} at t = "
            f"{times[worst]:.2f} s, point {np.asarray(desired.position[worst]).round(4)} m"
        )
    return Reference(
        time=jnp.asarray(times, arm.dtype),
        position=desired.position,
        q=desired.q,
        qd=desired.qd,
        qdd=desired.qdd,
        rotation=jnp.asarray(rotation, arm.dtype),
        initial_position=jnp.asarray(initial_position, arm.dtype),
        initial_guess=jnp.asarray(guess, arm.dtype),
    )


DEAD_ZONE_SMOOTHING = 0.1  # relative width of the smoothed dead-zone edge (tuning only)
ABS_SMOOTHING = 1e-3  # width of the smoothed |s| in ‖s‖₁ (tuning only); s in rad/s
SIG_SMOOTHING = 1e-5  # width of the smoothed sig(x)^α in the surface (tuning only); rad, rad/s
TORQUE_SMOOTHING = 1e-2  # N m: width of the smoothed |τ| and max in the metrics (tuning only)
progress_hook = None  # called with the simulated time(s) when SimConfig.progress is set


def _report_progress(t) -> None:
    if progress_hook is not None:
        progress_hook(float(np.max(np.asarray(t))))


class LoopState(NamedTuple):
    """The evolving closed-loop state.

    Attributes:
        q, qd: (6,) joint angles and velocities.
        int_error: (6,) ∫ sig(θ_e)^α₁.
        int_rate: (6,) ∫ sig(θ̇_e)^α₂.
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


def _surface(case: Case, config: SimConfig, state: LoopState, t, desired, fs0):
    """s, s_c, θ̇_r, θ̈_r and the integrands of the surface family (7)-(9), (36)-(37)."""
    g = case.gains
    q_d, qd_d, qdd_d = desired
    error, rate = state.q - q_d, state.qd - qd_d
    alpha2 = g.alpha1 / (2 - g.alpha1)
    fs = case.use_fs * fs0 * jnp.exp(-g.phi * t)
    if config.smooth:
        power = functools.partial(smooth_sig, width=SIG_SMOOTHING)
    else:
        power = sig
    d_error, d_rate = power(error, g.alpha1), power(rate, alpha2)
    s_c = rate + g.c1 * state.int_error + g.c2 * state.int_rate - fs
    d_surface = power(s_c, g.alpha3)
    s = s_c + g.c3 * state.int_surface
    qd_r = state.qd - s
    qdd_r = qdd_d - g.c1 * d_error - g.c2 * d_rate - g.phi * fs - g.c3 * d_surface
    return s, qd_r, qdd_r, (d_error, d_rate, d_surface)


def _control(case: Case, config: SimConfig, terms: PlantTerms, state, s, qd_r, qdd_r):
    """τ of law (24); with use_network = 0, k_r = 0 and eps_r > 0 it is law (13)."""
    g, n = case.gains, case.nominal
    with jax.named_scope("control_law"):
        model = (
            n.mass * matvec(terms.mass, qdd_r)
            + n.coriolis * terms.coriolis_reference
            + n.gravity * terms.gravity
            + n.hydro * terms.hydrodynamic(qdd_r)
        )
        robust = (g.eps_r + state.delta) * saturation(s, g.eta_p, config.smooth)
        f_hat = case.use_network * output(state.net, s)
        return model - f_hat - g.k_r * s - robust - terms.joint_torque(state.force)


def plant_model(arm: Arm, config: SimConfig):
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
    g = case.gains
    with jax.named_scope("surface"):
        s, qd_r, qdd_r, integrands = _surface(case, config, state, t, desired, fs0)
    terms = plant(state.q, state.qd, qd_r)
    model_terms = terms if model is None else model(state.q, state.qd, qd_r)
    tau = _control(case, config, model_terms, state, s, qd_r, qdd_r)
    tau_d, f_ext = case.disturbance.at(t)
    qdd = acceleration(terms, tau, tau_d, f_ext)
    with jax.named_scope("adaptive_laws"):
        if config.smooth:  # smooth |s| and a sigmoid edge for the dead zone's jump
            l1 = jnp.sum(smooth_abs(s, ABS_SMOOTHING))
            active = jax.nn.sigmoid((l1 - g.gamma1) / (DEAD_ZONE_SMOOTHING * g.gamma1))
        else:
            l1 = jnp.sum(jnp.abs(s))
            active = (l1 > g.gamma1).astype(l1.dtype)
        d_delta = active * (g.eta_delta * l1 - g.xi1 * state.delta)
        d_net = jax.tree.map(
            lambda x: case.use_network * x, adaptation(state.net, s, g.eta_w, g.eta_a, g.eta_b)
        )
        d_force = matvec(model_terms.jacobian, s) / g.force_gain
    derivative = LoopState(state.qd, qdd, *integrands, d_net, d_delta, d_force)
    return derivative, Signals(tau, s, f_ext, terms.position)


class Records(NamedTuple):
    """Traces sampled every `record_interval`, t = 0 included: shapes (R+1, ...).

    Attributes:
        time: (R+1,) s. position, desired: (R+1, 3) m. f_ext, f_hat: (R+1, 3) N.
        tau: (R+1, 6) N m. surface: (R+1, 6). delta: (R+1,).
    """

    time: jax.Array
    position: jax.Array
    desired: jax.Array
    f_ext: jax.Array
    f_hat: jax.Array
    tau: jax.Array
    surface: jax.Array
    delta: jax.Array


class Metrics(NamedTuple):
    """Per-run figures; (38)-(39) over the records, t = 0 included.

    Attributes:
        e_x, e_y, e_z, e_t: RMS position errors, m. e_f: RMS ‖F_ext - F̂‖, N.
        max_error_after_onset: largest total position error after the onset, m.
        settling_time: time after the onset until the error stays below
            `settle_tolerance`, s.
        peak_torque: largest |τ_i|, N m.
        torque_variation: Σ_k ‖τ_k - τ_{k-1}‖₁ over the records (chattering), N m.
        diverged: NaN or inf anywhere, or an error above `divergence_bound`.
    """

    e_x: jax.Array
    e_y: jax.Array
    e_z: jax.Array
    e_t: jax.Array
    e_f: jax.Array
    max_error_after_onset: jax.Array
    settling_time: jax.Array
    peak_torque: jax.Array
    torque_variation: jax.Array
    diverged: jax.Array


class _Accumulator(NamedTuple):
    sq_error: jax.Array
    sq_force: jax.Array
    max_error: jax.Array
    max_after_onset: jax.Array
    last_violation: jax.Array
    peak_torque: jax.Array
    variation: jax.Array
    last_tau: jax.Array
    finite: jax.Array


def _accumulate(acc: _Accumulator, config, onset, t, error, force_error, tau) -> _Accumulator:
    norm = safe_sqrt(jnp.sum(error**2))
    after = t > onset
    if config.smooth:  # the loss's peak and TV(τ) without kinks (tuning only)
        peak = acc.peak_torque
        for joint in range(tau.shape[-1]):
            peak = smooth_max(peak, smooth_abs(tau[joint], TORQUE_SMOOTHING), TORQUE_SMOOTHING)
        variation = jnp.sum(smooth_abs(tau - acc.last_tau, TORQUE_SMOOTHING))
    else:
        peak = jnp.maximum(acc.peak_torque, jnp.max(jnp.abs(tau)))
        variation = jnp.sum(jnp.abs(tau - acc.last_tau))
    return _Accumulator(
        sq_error=acc.sq_error + error**2,
        sq_force=acc.sq_force + jnp.sum(force_error**2),
        max_error=jnp.maximum(acc.max_error, norm),
        max_after_onset=jnp.where(
            after, jnp.maximum(acc.max_after_onset, norm), acc.max_after_onset
        ),
        last_violation=jnp.where(after & (norm > config.settle_tolerance), t, acc.last_violation),
        peak_torque=peak,
        variation=acc.variation + variation,
        last_tau=tau,
        finite=acc.finite & jnp.all(jnp.isfinite(error)) & jnp.all(jnp.isfinite(tau)),
    )


class Rollout(NamedTuple):
    """Result of `simulate`: records (None when config.record is False) and metrics."""

    records: Records | None
    metrics: Metrics


def initial_state(arm: Arm, case: Case, reference: Reference) -> LoopState:
    """At rest at the initial point (plus the case's offset), estimates at their t = 0 values."""
    dtype = arm.dtype
    start = inverse_kinematics(
        arm,
        pose_matrix(reference.rotation, reference.initial_position + case.initial_offset),
        reference.initial_guess,
        iterations=40,
    )
    zeros = jnp.zeros(6, dtype)
    m = case.dilation0.shape[1]
    net = Wavelet(
        weight=jnp.full((m, 6), case.weight0, dtype),
        dilation=case.dilation0,
        translation=jnp.full((6, m), case.translation0, dtype),
    )
    return LoopState(
        start.q, zeros, zeros, zeros, zeros, net, jnp.zeros((), dtype), jnp.zeros(3, dtype)
    )


def simulate(
    arm: Arm, case: Case, reference: Reference, config: SimConfig, model_arm: Arm | None = None
) -> Rollout:
    """One closed-loop run over `config.horizon`.

    Nested scans: an outer scan over the records (its body checkpointed, so a
    gradient stores only one state per record), an inner scan of RK4 steps.
    Pure and traceable: jit it, vmap it over cases, arms or references, and
    differentiate it. `jaxarm.simulate_batch` is the jitted, vmapped entry point.

    Args:
        arm: the plant.
        case: the scenario.
        reference: from `make_reference` with the same `config`.
        config: static settings.
        model_arm: the controller's arm, if it differs from the plant's.

    Returns:
        `Rollout`.
    """
    dtype = arm.dtype
    h = jnp.asarray(config.step, dtype)
    state0 = initial_state(arm, case, reference)
    error0 = state0.q - reference.q[0]
    fs0 = (state0.qd - reference.qd[0]) + case.gains.c0 * error0
    plant, model = _plant_and_model(arm, model_arm, config)
    rhs = lambda u, x: _loop_dynamics(plant, model, case, config, fs0, u, x)[0]
    signals = lambda t, x, k: _loop_dynamics(
        plant, model, case, config, fs0, (t, (reference.q[k], reference.qd[k], reference.qdd[k])), x
    )[1]

    r, sub = config.num_records, config.substeps

    def grid(x, offset):  # samples at t_j + offset·h/2 for every step j, shaped (r, sub)
        picked = x[offset : offset + 2 * r * sub : 2]
        return picked.reshape((r, sub) + x.shape[1:])

    # RK4 inputs per step, (start, middle, end), each (t, (θ_d, θ̇_d, θ̈_d)), shaped (r, sub, ...).
    stages = tuple(
        (
            grid(reference.time, o),
            (grid(reference.q, o), grid(reference.qd, o), grid(reference.qdd, o)),
        )
        for o in (0, 1, 2)
    )

    def inner(state, u):
        return rk4_step(rhs, state, h, u), None

    def sample(acc, state, k):
        """Metrics and the record at grid index k (a record instant)."""
        t = reference.time[k]
        sig_k = signals(t, state, k)
        error = sig_k.position - reference.position[k]
        acc = _accumulate(
            acc, config, case.disturbance.onset, t, error, sig_k.f_ext - state.force, sig_k.tau
        )
        record = Records(
            t, sig_k.position, reference.position[k], sig_k.f_ext, state.force, sig_k.tau,
            sig_k.surface, state.delta,
        )  # fmt: skip
        return acc, record

    @jax.checkpoint
    def outer(carry, u):
        state, acc, k = carry
        state, _ = jax.lax.scan(inner, state, u)
        k = k + 2 * sub
        acc, record = sample(acc, state, k)
        if config.progress:
            jax.lax.cond(
                (k // (2 * sub)) % 100 == 0,
                lambda: jax.debug.callback(_report_progress, reference.time[k]),
                lambda: None,
            )
        return (state, acc, k), record if config.record else None

    zero = jnp.zeros((), dtype)
    tau0 = signals(reference.time[0], state0, 0).tau  # TV(τ) starts from τ(0)
    acc0 = _Accumulator(
        jnp.zeros(3, dtype), zero, zero, zero, zero, zero, zero, tau0, jnp.array(True)
    )
    acc0, first = sample(acc0, state0, 0)
    with jax.named_scope("closed_loop_scan"):
        (_, acc, _), records = jax.lax.scan(outer, (state0, acc0, 0), stages)
    if config.record:
        records = jax.tree.map(lambda a, b: jnp.concatenate([a[None], b]), first, records)
    return Rollout(records, _finish(acc, config, case, r + 1))


def _finish(acc: _Accumulator, config: SimConfig, case: Case, count: int) -> Metrics:
    rms = safe_sqrt(acc.sq_error / count)
    diverged = ~acc.finite | ~(acc.max_error <= config.divergence_bound)
    settle = jnp.maximum(acc.last_violation - case.disturbance.onset, 0.0)
    return Metrics(
        e_x=rms[0],
        e_y=rms[1],
        e_z=rms[2],
        e_t=safe_sqrt(jnp.sum(acc.sq_error) / count),
        e_f=safe_sqrt(acc.sq_force / count),
        max_error_after_onset=acc.max_after_onset,
        settling_time=settle,
        peak_torque=acc.peak_torque,
        torque_variation=acc.variation,
        diverged=diverged,
    )


@functools.partial(jax.jit, static_argnames=("config", "batch_arm"))
def _simulate_batch(arm, cases, reference, config, batch_arm, model_arm):
    in_axes = (0 if batch_arm else None, 0, None, None, None)
    return jax.vmap(simulate, in_axes=in_axes)(arm, cases, reference, config, model_arm)


def simulate_batch(
    arm: Arm, cases: Case, reference: Reference, config: SimConfig, model_arm: Arm | None = None
) -> Rollout:
    """`simulate` for a batch of cases (and optionally of plants): jit(vmap(simulate)).

    Args:
        arm: one plant, or a batch of plants with the same leading axis as `cases`.
        cases: a batch of cases (see `jaxarm.stack`), leading axis B.
        reference: shared by the batch.
        config: static settings.
        model_arm: one arm for the controller's model, shared by the batch
            (default: each variant's plant).

    Returns:
        `Rollout` with a leading batch axis on every array.
    """
    batch = jax.tree.leaves(cases)[0].shape[0]
    batch_arm = arm.dh.ndim == 3
    if batch_arm and arm.dh.shape[0] != batch:
        raise ValueError(f"{arm.dh.shape[0]} arms for {batch} cases")
    return _simulate_batch(arm, cases, reference, config, batch_arm, model_arm)
