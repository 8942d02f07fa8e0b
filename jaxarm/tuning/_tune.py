"""Gain tuning by gradient through the closed-loop rollout, with optax.

Gains are reparametrised so every step stays admissible: softplus for positive
gains, a sigmoid for the exponents α₁, α₃ in (0, 1); α₂ = α₁/(2 - α₁) is derived
inside the surface and never tuned alone. The rollout runs with
`SimConfig(smooth=True)`: sat, the dead zone, sig, |s| and the metrics' max and
|·| smoothed (see `jaxarm._closed_loop.SimConfig`), so the gradient is finite and
agrees with central differences.
"""

from __future__ import annotations

import functools
import logging
import time
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from ..base._compile import lazy_jit
from ..base._domain import EXPONENT
from ..base._enums import Schedule, choices
from ..base._errors import InputError
from ..control._cases import (
    GAIN_DOMAINS,
    Case,
    Gains,
)
from ..physics._arm import Arm
from ..sim._closed_loop import SimConfig, vmap_simulate
from ..sim._path import Reference
from ..sim._uvms_loop import UvmsConfig, vmap_simulate_uvms
from ._station import STATION_GAINS, VehicleGains, raw_to_station, start_value

TUNABLE_GAINS = (
    "c0", "c1", "c2", "c3", "alpha1", "alpha3", "phi", "k_r",
    "eta_w", "eta_a", "eta_b", "eta_delta", "force_gain", "eta_p", "eps_r",
)  # fmt: skip
UNIT_INTERVAL_GAINS = tuple(n for n in TUNABLE_GAINS if GAIN_DOMAINS[n] == EXPONENT)
TUNABLE = TUNABLE_GAINS + tuple(STATION_GAINS)  # the station keeper's: on a vehicle


def check_movable(gains: Gains, names, controller: int | None = None) -> None:
    """Refuses a positive gain that starts at 0: every smooth map onto [0, ∞) is at its
    minimum there, so its gradient is 0 and no step would move it (ε_r = 0 in law (24)).

    Raises:
        InputError: naming the gain and its start.
    """
    for name in names:
        if name in UNIT_INTERVAL_GAINS:
            continue
        value = np.asarray(getattr(gains, name))
        if np.any(value == 0):
            where = "" if controller is None else f" in case {controller}"
            raise InputError(
                name,
                f"starts at 0{where}: a gain kept non-negative cannot move from 0 by "
                "gradient; leave it out, or start it from a positive value",
            )


def _softplus_inverse(x):
    return x + jnp.log(-jnp.expm1(-x))  # log(exp(x) - 1), stable for large x


def gain_scales(gains: Gains, names, station=None) -> dict:
    """Per-gain scales that put every positive gain's raw parameter at 0 at the start.

    A positive gain is `scale · softplus(raw)` with scale = g₀ / log 2, so one unit of
    raw moves c₁ = 9 and η_b = 0.01 by the same fraction (plain softplus moves large
    gains by absolute amounts: a 0.1 step is 1 % of c₁ but 10 % of η_b). A gain that
    starts at 0 gets scale 1.

    Args:
        gains: one (unbatched) `Gains`, the starting point.
        names: which gains to tune.
        station: the station keeper's `PIDGains`, for its names ("station_kp", ...).

    Returns:
        dict name -> scale array (α₁ and α₃ are not scaled).
    """
    scales = {}
    for name in names:
        if name not in UNIT_INTERVAL_GAINS:
            value = jnp.asarray(start_value(name, gains, station))
            scales[name] = jnp.where(value > 0, value / jnp.log(2.0), 1.0).astype(value.dtype)
    return scales


def gains_to_raw(gains: Gains, names, scales: dict | None = None, station=None) -> dict:
    """Unconstrained parameters for the named gains (logit for α, softplus⁻¹ else).

    Args:
        gains: one (unbatched) `Gains`.
        names: which gains to tune.
        scales: from `gain_scales` (default: 1 for every gain).
        station: the station keeper's `PIDGains`, for its names ("station_kp", ...).

    Returns:
        dict name -> raw array.
    """
    raw = {}
    for name in names:
        value = jnp.asarray(start_value(name, gains, station))
        if name in UNIT_INTERVAL_GAINS:
            raw[name] = jnp.log(value) - jnp.log1p(-value)
        else:
            scale = 1.0 if scales is None else scales[name]
            raw[name] = _softplus_inverse(value / scale)
    return raw


def raw_to_gains(raw: dict, base: Gains, scales: dict | None = None) -> Gains:
    """Gains with the tuned entries replaced, broadcast over `base`'s batch shape (the
    station keeper's entries are `raw_to_station`'s)."""
    updates = {}
    for name, value in raw.items():
        if name in STATION_GAINS:
            continue
        if name in UNIT_INTERVAL_GAINS:
            mapped = jax.nn.sigmoid(value)
        else:
            mapped = (1.0 if scales is None else scales[name]) * jax.nn.softplus(value)
        updates[name] = jnp.broadcast_to(mapped, jnp.shape(getattr(base, name)))
    return base._replace(**updates)


class LossWeights(NamedTuple):
    """Loss = mean over variants of (E_t/E_t⁰)² + peak_torque·(peak/peak⁰)² +
    chattering·(TV(τ)/TV⁰), each relative to the starting gains' value (⁰)."""

    peak_torque: float = 0.1
    chattering: float = 0.01


class LossScale(NamedTuple):
    e_t: jax.Array
    peak_torque: jax.Array
    torque_variation: jax.Array


class TuneProblem(NamedTuple):
    """What a tuning loss is evaluated on: one pytree, so jit and grad take it whole.

    Attributes:
        arm: the plant, or a batch of plants with the leading axis of `cases`.
        cases: batched `Case`; the tuned gains replace their gains.
        reference: shared by the batch.
        model_arm: the controller's arm when the plants vary (else None).
        gain_scale: from `gain_scales` (None: unscaled softplus).
        vehicle: the vehicles the arms ride on (batched alike when they vary), or None.
        station_gains: the station keeper's `PIDGains` on that vehicle (shared).
    """

    arm: Arm
    cases: Case
    reference: Reference
    model_arm: Arm | None = None
    gain_scale: dict | None = None
    vehicle: object = None
    station_gains: object = None


def batch_metrics(raw: dict, problem: TuneProblem, config: SimConfig | UvmsConfig):
    """Metrics of the problem's vmapped batch of variants under the tuned gains `raw`: on
    the fixed base under a `SimConfig`, on the problem's vehicle under a `UvmsConfig`."""
    cases = problem.cases
    tuned = cases._replace(gains=raw_to_gains(raw, cases.gains, problem.gain_scale))
    batch_arm = len(problem.arm.batch_shape) == 1
    if isinstance(config, UvmsConfig):
        station = raw_to_station(raw, problem.station_gains, problem.gain_scale)
        batch_vehicle = np.ndim(problem.vehicle.hull.mass) == 1
        run = vmap_simulate_uvms(batch_arm, batch_vehicle, batch_gains=False)
        return run(problem.arm, problem.vehicle, tuned, problem.reference, station, config,
                   problem.model_arm).metrics  # fmt: skip
    run = vmap_simulate(batch_arm)
    return run(problem.arm, tuned, problem.reference, config, problem.model_arm, None).metrics


def loss_from_metrics(metrics, weights: LossWeights, scale: LossScale):
    """The mean over variants of the weighted, relative metrics (see `LossWeights`)."""
    per_variant = (
        (metrics.e_t / scale.e_t) ** 2
        + weights.peak_torque * (metrics.peak_torque / scale.peak_torque) ** 2
        + weights.chattering * metrics.torque_variation / scale.torque_variation
    )
    return jnp.mean(per_variant)


def rollout_loss(
    raw: dict, problem: TuneProblem, config: SimConfig, weights: LossWeights, scale: LossScale
):
    """(loss, metrics) for the problem's batch of variants; differentiable in `raw`."""
    metrics = batch_metrics(raw, problem, config)
    return loss_from_metrics(metrics, weights, scale), metrics


def make_optimizer(learning_rate: float, iterations: int, schedule: str, clip_norm: float):
    """Adam with global-norm clipping (`tune` handles non-finite steps itself).

    Args:
        learning_rate: peak learning rate (on the raw parameters).
        iterations: number of steps (for the cosine schedule).
        schedule: "constant" or "cosine".
        clip_norm: clip the raw gradient to this global norm.

    Returns:
        An optax `GradientTransformation`.
    """
    if schedule == "constant":
        lr = learning_rate
    elif schedule == "cosine":
        lr = optax.cosine_decay_schedule(learning_rate, max(iterations, 1), alpha=0.1)
    else:
        raise ValueError(f"tune.schedule must be one of {choices(Schedule)}, got {schedule!r}")
    return optax.chain(optax.clip_by_global_norm(clip_norm), optax.adam(lr))


class TuneHistory(NamedTuple):
    """Per iteration: training loss, held-out loss, raw-gradient norm, wall seconds."""

    loss: list
    heldout_loss: list
    grad_norm: list
    seconds: list


def tune(
    train: TuneProblem,
    heldout: TuneProblem,
    config: SimConfig,
    names,
    *,
    iterations: int,
    optimizer: optax.GradientTransformation,
    weights: LossWeights | None = None,
    log=None,
):
    """Gradient descent on the named gains over a batch of training variants.

    A step whose loss or gradient is not finite (a variant left RK4's stability
    region, e.g. K_r past ~36 at 0.01 s) is not taken: the gains go back to the last
    ones with a finite loss and every later step is halved. This is the one NaN
    policy; the optimizer never sees a non-finite gradient.

    Args:
        train: the training variants; their cases' gains (the first's) are the start
            (and on a vehicle, their station gains).
        heldout: the held-out variants, reported each iteration, never trained on.
        config: the training rollout (use smooth=True, record=False): a `SimConfig`, or
            on the problems' vehicle a `UvmsConfig`.
        names: gains to tune (subset of `TUNABLE_GAINS`; on a vehicle also the station
            keeper's "station_kp", "station_ki", "station_kd").
        iterations: optimizer steps.
        optimizer: an optax transformation (see `make_optimizer`).
        weights: loss weights.
        log: called with one line per iteration (default: the `jaxarm` logger, at INFO).

    Returns:
        (tuned, TuneHistory): tuned the `Gains` (unbatched); on a vehicle, a
        `VehicleGains` of them and the station keeper's `PIDGains`.

    Raises:
        ValueError: for a gain that cannot be tuned.
    """
    weights = LossWeights() if weights is None else weights
    log = logging.getLogger(__name__).info if log is None else log
    on_vehicle = isinstance(config, UvmsConfig)
    tunable = TUNABLE if on_vehicle else TUNABLE_GAINS
    unknown = set(names) - set(tunable)
    if unknown:
        raise ValueError(f"cannot tune {sorted(unknown)}; tunable gains: {list(tunable)}")
    start_gains = jax.tree.map(lambda x: x[0], train.cases.gains)
    start_station = train.station_gains
    check_movable(start_gains, [n for n in names if n not in STATION_GAINS])  # before compiling
    gain_scale = gain_scales(start_gains, names, start_station)
    train, heldout = train._replace(gain_scale=gain_scale), heldout._replace(gain_scale=gain_scale)
    raw = gains_to_raw(start_gains, names, gain_scale, start_station)
    metrics_fn = _batch_metrics_jit
    base = metrics_fn(raw, train, config)
    scale = LossScale(
        jnp.mean(base.e_t), jnp.mean(base.peak_torque), jnp.mean(base.torque_variation)
    )

    def heldout_loss(r):  # the same compiled metrics as above when the batch shapes agree
        return loss_from_metrics(metrics_fn(r, heldout, config), weights, scale)

    history = TuneHistory([], [], [], [])
    raw, good = _descend(
        raw, train, config, weights, scale, heldout_loss, optimizer, iterations, history, log
    )
    final = metrics_fn(raw, train, config)
    if not bool(jnp.isfinite(loss_from_metrics(final, weights, scale))):
        raw = good[0]  # the last step diverged: keep the last gains that did not
    tuned = raw_to_gains(raw, start_gains, gain_scale)
    if on_vehicle:
        tuned = VehicleGains(tuned, raw_to_station(raw, start_station, gain_scale))
    return tuned, history


def _descend(raw, train, config, weights, scale, heldout_loss, optimizer, iterations, history, log):
    """`iterations` optimizer steps from `raw`, appending to `history`; a step whose loss
    or gradient is not finite goes back to the last good gains and halves the steps.

    Returns:
        (raw after the last step, (raw, optimizer state) of the last finite loss).
    """
    state = optimizer.init(raw)
    step = jax.jit(functools.partial(_optimizer_step, optimizer))  # one small compile
    good, step_scale = (raw, state), 1.0
    for it in range(iterations):
        tic = time.perf_counter()
        loss, grads, gnorm = _loss_and_gradient(raw, train, config, weights, scale)
        finite = bool(jnp.isfinite(loss) & jnp.isfinite(gnorm))
        if finite:
            good = (raw, state)
            held = heldout_loss(raw)
            raw, state = step(grads, state, raw, step_scale)
        else:
            held = jnp.nan
            (raw, state), step_scale = good, 0.5 * step_scale
        seconds = time.perf_counter() - tic
        for trace, value in zip(
            history, (float(loss), float(held), float(gnorm), seconds), strict=True
        ):
            trace.append(value)
        note = "" if finite else f"  not finite: back to the last good gains, step x{step_scale:g}"
        log(f"iteration {it + 1}/{iterations}  loss {float(loss):.4f}  held-out {float(held):.4f}  "
            f"|grad| {float(gnorm):.3g}  {seconds:.1f} s{note}")  # fmt: skip
    return raw, good


# Jitted once per module, not per `tune` call: a second call with the same shapes and
# config (a notebook's next run) reuses the compiled rollout and its gradient.
_batch_metrics_jit = lazy_jit(batch_metrics, static_argnames="config")


@lazy_jit(static_argnames="config")
def _loss_and_gradient(raw, problem, config, weights, scale):
    """(loss, its gradient in the raw parameters, the gradient's norm)."""
    (loss, _), grads = jax.value_and_grad(rollout_loss, has_aux=True)(
        raw, problem, config, weights, scale
    )
    return loss, grads, optax.tree.norm(grads)


def _optimizer_step(optimizer, grads, state, raw, step_scale):
    """One optax update, scaled by `step_scale` (halved after a non-finite step)."""
    updates, state = optimizer.update(grads, state, raw)
    return optax.apply_updates(raw, optax.tree.scale(step_scale, updates)), state
