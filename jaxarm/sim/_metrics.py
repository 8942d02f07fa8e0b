"""What a run reports: sampled records, the per-run metrics (38)-(39), and their accumulator.

The metrics are accumulated record by record inside the scan, so a run without
records (a large sweep) keeps nothing of its trajectory but this accumulator.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..base._smooth import Smoothing, safe_sqrt, smooth_abs, smooth_max


class Records(NamedTuple):
    """Traces sampled every `record_interval`, t = 0 included: shapes (R+1, ...).

    Attributes:
        time: (R+1,) s.
        position: (R+1, 3) end-effector position, m.
        desired: (R+1, 3) desired end-effector position, m.
        f_ext: (R+1, 3) external force F_ext, N.
        f_hat: (R+1, 3) its estimate F̂, N.
        tau: (R+1, n) joint torques, N m.
        surface: (R+1, n) sliding variable s.
        delta: (R+1,) adapted robust gain δ̂_r.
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
    """Per-run figures; (38)-(39) over the records, t = 0 included. All () arrays.

    Attributes:
        e_x, e_y, e_z: RMS end-effector position error along x, y, z, m (38).
        e_t: RMS total position error ‖p - p_d‖, m (38).
        e_f: RMS force-estimation error ‖F_ext - F̂‖, N (39).
        max_error_after_onset: largest total position error after the onset, m (NaN:
            no record lies after the onset, undefined over the horizon; so is
            `settling_time`).
        settling_time: time after the onset until the error stays below
            `SimConfig.settle_tolerance`, s (0 if it never leaves it).
        peak_torque: largest |τ_i| over the records and joints, N m.
        torque_variation: Σ_k ‖τ_k - τ_{k-1}‖₁ over the records (chattering), N m.
        diverged: bool, NaN or inf anywhere, or a total error above
            `SimConfig.divergence_bound`.
        evaluations: evaluations of the loop dynamics (RK4: 4 a step; the adaptive
            pairs: 3 or 6 a step, rejected steps included), the run's cost.
        integration_limit: bool, the run was not integrated faithfully: an adaptive
            integrator ran out of its step budget (`SimConfig.max_evaluations`) in some
            record interval, or the fixed RK4 step met a stiffness past its stability
            bound for `SimConfig.stability_streak` consecutive steps (numerical
            chattering). Its other figures are not to be trusted; the studies re-run
            a fixed step's flagged runs at a quarter of the step.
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
    evaluations: jax.Array
    integration_limit: jax.Array


# The reported columns: (table column, `Metrics` field, unit); every field but the flags.
METRIC_COLUMNS = (
    ("E_x", "e_x", "m"),
    ("E_y", "e_y", "m"),
    ("E_z", "e_z", "m"),
    ("E_t", "e_t", "m"),
    ("E_f", "e_f", "N"),
    ("max_error_after_onset", "max_error_after_onset", "m"),
    ("settling_time", "settling_time", "s"),
    ("peak_torque", "peak_torque", "N m"),
    ("torque_variation", "torque_variation", "N m"),
    ("evaluations", "evaluations", ""),
)
FLAGS = ("diverged", "integration_limit")  # the bool fields of `Metrics`
UNITS = {column: unit for column, _, unit in METRIC_COLUMNS}


class Accumulator(NamedTuple):
    """Running sums and extremes over the records seen so far (all () unless noted).

    Attributes:
        sq_error: (3,) Σ (p - p_d)², m².
        sq_force: Σ ‖F_ext - F̂‖², N².
        max_error: largest ‖p - p_d‖, m.
        max_after_onset: largest ‖p - p_d‖ after the onset, m.
        last_violation: last record time after the onset with ‖p - p_d‖ above the
            settle tolerance, s.
        peak_torque: largest |τ_i| (smoothed when tuning), N m.
        variation: Σ ‖τ_k - τ_{k-1}‖₁, N m.
        last_tau: (n,) τ at the previous record, N m.
        finite: bool, no NaN or inf so far.
        first: bool, no record yet (TV(τ) starts at the first record's τ).
        steps: evaluations of the loop dynamics so far.
        max_speed: largest joint speed |q̇_i| seen, rad/s (`simulate`: at the end).
        limit: bool, the step budget ran out in some interval so far.
    """

    sq_error: jax.Array
    sq_force: jax.Array
    max_error: jax.Array
    max_after_onset: jax.Array
    last_violation: jax.Array
    peak_torque: jax.Array
    variation: jax.Array
    last_tau: jax.Array
    finite: jax.Array
    first: jax.Array
    steps: jax.Array
    limit: jax.Array
    max_speed: jax.Array


def start(zero: jax.Array, num_joints: int) -> Accumulator:
    """The accumulator before the first record, batched like `zero`, a () zero
    (see `_carry`)."""
    true = jnp.isfinite(zero) | True  # True, batched like zero
    return Accumulator(
        jnp.zeros(3, zero.dtype) + zero, zero, zero, zero, zero, zero, zero,
        jnp.zeros(num_joints, zero.dtype) + zero, true, true, zero, ~true, zero,
    )  # fmt: skip


def accumulate(
    acc: Accumulator,
    smoothing: Smoothing | None,
    settle_tolerance: float,
    onset,
    t,
    error,
    force_error,
    tau,
) -> Accumulator:
    """Adds one record.

    Args:
        acc: the accumulator so far.
        smoothing: None for the metrics as defined; else |τ| and max smoothed (tuning).
        settle_tolerance: error (m) that defines the settling time.
        onset: () disturbance switch-on time, s.
        t: () record time, s.
        error: (3,) p - p_d, m.
        force_error: (3,) F_ext - F̂, N.
        tau: (n,) joint torques, N m.
    """
    norm = safe_sqrt(jnp.sum(error**2))
    after = t > onset
    if smoothing is None:
        peak = jnp.maximum(acc.peak_torque, jnp.max(jnp.abs(tau)))
        variation = jnp.sum(jnp.abs(tau - acc.last_tau))
    else:  # the loss's peak and TV(τ) without kinks
        width = smoothing.torque
        peak = acc.peak_torque
        for joint in range(tau.shape[-1]):
            peak = smooth_max(peak, smooth_abs(tau[joint], width), width)
        variation = jnp.sum(smooth_abs(tau - acc.last_tau, width))
    return Accumulator(
        sq_error=acc.sq_error + error**2,
        sq_force=acc.sq_force + jnp.sum(force_error**2),
        max_error=jnp.maximum(acc.max_error, norm),
        max_after_onset=jnp.where(
            after, jnp.maximum(acc.max_after_onset, norm), acc.max_after_onset
        ),
        last_violation=jnp.where(after & (norm > settle_tolerance), t, acc.last_violation),
        peak_torque=peak,
        variation=acc.variation + jnp.where(acc.first, 0.0, variation),
        last_tau=tau,
        finite=acc.finite & jnp.all(jnp.isfinite(error)) & jnp.all(jnp.isfinite(tau)),
        first=jnp.array(False),
        steps=acc.steps,
        limit=acc.limit,
        max_speed=acc.max_speed,
    )


def count_steps(acc: Accumulator, steps, limit) -> Accumulator:
    """Adds one record interval's integration effort: its steps, and whether the step
    budget ran out."""
    return acc._replace(steps=acc.steps + steps, limit=acc.limit | limit)


def watch_speed(acc: Accumulator, qd) -> Accumulator:
    """Adds the joint speeds (n,) q̇ (a NaN stays, and fails the bound)."""
    speed = jnp.abs(qd)
    fastest = acc.max_speed
    for joint in range(speed.shape[-1]):
        fastest = jnp.maximum(fastest, speed[joint])
    return acc._replace(max_speed=fastest)


def finish(acc: Accumulator, divergence_bound: float, onset, count: int, speed_bound=None,
           last_time=None):  # fmt: skip
    """The metrics of `count` accumulated records, the last at `last_time` (s): with no
    record after the onset, the metrics after it are NaN (undefined), not 0."""
    rms = safe_sqrt(acc.sq_error / count)
    defined = True if last_time is None else last_time > onset
    after = lambda x: jnp.where(defined, x, jnp.nan)
    diverged = ~acc.finite | ~(acc.max_error <= divergence_bound)
    if speed_bound is not None:
        diverged = diverged | ~(acc.max_speed <= speed_bound)
    return Metrics(
        e_x=rms[0],
        e_y=rms[1],
        e_z=rms[2],
        e_t=safe_sqrt(jnp.sum(acc.sq_error) / count),
        e_f=safe_sqrt(acc.sq_force / count),
        max_error_after_onset=after(acc.max_after_onset),
        settling_time=after(jnp.maximum(acc.last_violation - onset, 0.0)),
        peak_torque=acc.peak_torque,
        torque_variation=acc.variation,
        diverged=diverged,
        evaluations=acc.steps,
        integration_limit=acc.limit,
    )


def needs_confirmation(metrics: Metrics) -> np.ndarray:
    """(runs,) bool: the runs a fixed step flagged, diverged or beyond its stability, which
    the studies re-run under `SimConfig.confirming()`."""
    return np.asarray(metrics.diverged, bool) | np.asarray(metrics.integration_limit, bool)


def confirmed(metrics: Metrics, flagged: np.ndarray, again: Metrics) -> Metrics:
    """`metrics` (one row per run) with the runs at indices `flagged` confirmed by
    `again`, their re-runs under `SimConfig.confirming()` (one row per flagged run).

    A run that diverges again is the system's divergence (`diverged`); one that does
    not was the integrator's (`integration_limit` instead). Every figure of a flagged
    run is its re-run's, diverged or not: the finer step's is the better answer; the
    evaluations add up. NumPy in, NumPy out.
    """
    diverged_again = np.asarray(again.diverged, bool)
    out = {}
    for field in type(metrics)._fields:  # `Metrics`, or a vehicle's `UvmsMetrics`
        value = np.array(getattr(metrics, field))
        redone = np.asarray(getattr(again, field))
        if field == "evaluations":
            value[flagged] = value[flagged] + redone
        elif field == "diverged":
            value[flagged] = diverged_again
        elif field == "integration_limit":
            value[flagged] = ~diverged_again
        else:
            value[flagged] = redone
        out[field] = value
    return type(metrics)(**out)
