"""`jaxarm tune` definitions: the TOML schema, its checks, and the variants it trains on.

A tune file has a `[tune]` table (what to tune, how, on which variants) and an
optional `[loss]` table (`LossWeights`); the variants are drawn from a sweep
config, the same distributions as `jaxarm sweep`. Schema: sweeps/tune.toml.
"""

from __future__ import annotations

import dataclasses
import os
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..base._enums import Schedule, VehicleMotion
from ..base._files import read_toml
from ..control._cases import CASE_NAMES, DEFINING_GAINS, paper_case
from ..sim._closed_loop import SimConfig
from ..sim._config import PAPER_DURATION
from ..sim._uvms_loop import UvmsConfig
from ..variants._config import SweepConfig, load_sweep_config
from ..variants._validate import (
    controller,
    non_negative_number,
    one_of,
    positive_int,
    positive_number,
    unknown,
)
from ..variants._variants import make_variants, variant_batch
from ._station import STATION_GAINS
from ._tune import TUNABLE, TUNABLE_GAINS, LossWeights, TuneProblem, check_movable


class TuneConfig(NamedTuple):
    """A checked `jaxarm tune` definition.

    Attributes:
        controller: the paper case whose gains are tuned.
        gains: names of the tuned gains (subset of `TUNABLE_GAINS`).
        iterations: Adam steps.
        learning_rate: peak learning rate on the raw parameters.
        schedule: "constant" or "cosine".
        clip_norm: global-norm clipping of the raw gradient.
        train_variants, heldout_variants: variants trained on and held out.
        heldout_seed_offset: the held-out variants use seed + this (at least 1: at 0 they
            would be the training variants).
        horizon: training rollouts, s (of the variants config's path: the paper's
            1000 s scenario, or its own [arm] and [path] over its `path_duration`).
        heldout_horizon: report rollouts, s.
        variants: path of the sweep config the variants are drawn from.
        weights: `LossWeights`.
        sweep: that sweep config, read and checked: its arm, path, path duration and
            `[sim]` settings (integrator, step, control period, ...), under which both
            the training and the held-out rollouts run.
    """

    controller: int
    gains: tuple
    iterations: int
    learning_rate: float
    schedule: str
    clip_norm: float
    train_variants: int
    heldout_variants: int
    heldout_seed_offset: int
    horizon: float
    heldout_horizon: float
    variants: str | None
    weights: LossWeights
    sweep: SweepConfig

    def training_config(self) -> SimConfig | UvmsConfig:
        """The training rollouts' settings: `tuning_config` over `horizon`, under the
        variants config's `[sim]` (on its vehicle, that vehicle's `UvmsConfig` around it)."""
        sim = tuning_config(self.horizon, self.sweep.sim.path_duration, self.sweep.sim)
        vehicle = self.sweep.scene.vehicle
        return sim if vehicle is None else vehicle.loop_config(sim)

    def heldout_config(self) -> SimConfig:
        """The held-out rollouts' settings: the variants config's `[sim]` over
        `heldout_horizon`, laws and metrics as printed."""
        return deployed_config(self.heldout_horizon, self.sweep.sim)


DEFAULTS = dict(
    controller=4, gains=[n for n in TUNABLE_GAINS if n != "eps_r"], iterations=15,
    learning_rate=0.05, schedule="cosine", clip_norm=1.0, train_variants=4,
    heldout_variants=8, heldout_seed_offset=1000, horizon=30.0, heldout_horizon=1000.0,
    variants=None,
)  # fmt: skip
_CHECKS = dict(
    controller=controller, iterations=positive_int, learning_rate=positive_number,
    clip_norm=positive_number, train_variants=positive_int, heldout_variants=positive_int,
    heldout_seed_offset=positive_int, horizon=positive_number,  # 0: held out = trained on
    heldout_horizon=positive_number,
)  # fmt: skip


def parse_tune_config(data: dict, source: str = "<config>") -> TuneConfig:
    """Checks a tune definition given as a dict (the parsed TOML).

    Args:
        data: with table `tune` (required) and `loss`.
        source: the file, to resolve `tune.variants` against its folder.

    Returns:
        The `TuneConfig`.

    Raises:
        ValueError: naming the first unknown key or bad value.
    """
    unknown("", data, ("tune", "loss"))
    if not isinstance(data.get("tune"), dict):
        raise ValueError("missing table [tune] (with at least 'variants')")
    table, loss = data["tune"], data.get("loss", {})
    if not isinstance(loss, dict):
        raise ValueError(f"'loss' must be a table, got {loss!r}")
    unknown("tune.", table, tuple(DEFAULTS))
    unknown("loss.", loss, LossWeights._fields)
    t = {**DEFAULTS, **table}
    for key, check in _CHECKS.items():
        t[key] = check(f"tune.{key}", t[key])
    t["schedule"] = one_of("tune.schedule", t["schedule"], [m.value for m in Schedule])
    if not isinstance(t["gains"], list) or not t["gains"]:
        raise ValueError(f"tune.gains must be a non-empty list of gain names, got {t['gains']!r}")
    bad = [g for g in t["gains"] if g not in TUNABLE]
    if bad:
        raise ValueError(f"tune.gains: cannot tune {bad}; tunable: {list(TUNABLE)}")
    if len(set(t["gains"])) != len(t["gains"]):
        raise ValueError(f"tune.gains repeats a gain: {t['gains']}")
    defining = [g for g in t["gains"] if g in DEFINING_GAINS.get(t["controller"], ())]
    if defining:
        raise ValueError(
            f"tune.gains: {defining} define case {t['controller']} "
            f"({CASE_NAMES[t['controller']]}); tuning them would make it another controller"
        )
    arm_gains = [g for g in t["gains"] if g in TUNABLE_GAINS]
    try:
        check_movable(paper_case(t["controller"]).gains, arm_gains, t["controller"])
    except ValueError as err:
        raise ValueError(f"tune.gains: {err}") from None
    if not isinstance(t["variants"], str) or not t["variants"]:
        raise ValueError("tune.variants must name a sweep config to draw variants from")
    t["variants"] = os.path.join(os.path.dirname(os.path.abspath(source)), t["variants"])
    try:
        sweep = load_sweep_config(t["variants"])  # its arm and path, checked now
    except ValueError as err:
        raise ValueError(f"tune.variants: {err}") from None
    station = [g for g in t["gains"] if g in STATION_GAINS]
    vehicle = sweep.scene.vehicle
    if station and (
        vehicle is None or not vehicle.station_keeping or vehicle.motion is VehicleMotion.HELD
    ):
        raise ValueError(
            f"tune.gains: {station} tune the station keeper of a free vehicle: the variants "
            "config has no [vehicle], or its vehicle is held or keeps no station"
        )
    rollouts = {"horizon": lambda h: tuning_config(h, sweep.sim.path_duration, sweep.sim),
                "heldout_horizon": lambda h: deployed_config(h, sweep.sim)}  # fmt: skip
    for key, rollout in rollouts.items():  # the rollouts, checked now, not after training
        try:
            rollout(t[key])
        except ValueError as err:
            raise ValueError(f"tune.{key}: {err}") from None
    weights = LossWeights(**{k: non_negative_number(f"loss.{k}", v) for k, v in loss.items()})
    return TuneConfig(**{**t, "gains": tuple(t["gains"]), "weights": weights, "sweep": sweep})


def load_tune_config(path: str) -> TuneConfig:
    """Reads and checks a tune TOML file (schema: sweeps/tune.toml).

    Raises:
        ValueError: for a missing file, a TOML syntax error or any bad key or value.
    """
    return read_toml(path, "tune config", parse_tune_config)


def tuning_config(
    horizon: float, path_duration: float | None = PAPER_DURATION, sim: SimConfig | None = None
) -> SimConfig:
    """The rollout tuning trains on: the first `horizon` s of a path timed over
    `path_duration` (default the paper's 1000 s scenario), smoothed laws and metrics,
    no records, under the settings of `sim` (the variants config's: integrator, step,
    control period, ...; default `SimConfig()`'s). An adaptive integrator runs
    `differentiable`, its bounded scan, which reverse mode needs (a fixed step ignores it)."""
    base = SimConfig() if sim is None else sim
    return dataclasses.replace(base, horizon=horizon, path_duration=path_duration,
                               record=False, smooth=True, differentiable=True)  # fmt: skip


def deployed_config(horizon: float, sim: SimConfig | None = None) -> SimConfig:
    """The rollout gains are judged on (the held-out comparison): `horizon` s under the
    settings of `sim` (the variants config's; default `SimConfig()`'s, the paper's
    1000 s scenario), laws and metrics as printed, no records."""
    base = SimConfig() if sim is None else sim
    return dataclasses.replace(base, horizon=horizon, record=False, smooth=False)


def tuning_problem(
    tc: TuneConfig, count: int, seed: int, config: SimConfig | UvmsConfig
) -> TuneProblem:
    """`count` variants of the tuned controller, drawn from `tc.variants` with `seed`,
    on its arm and path (the paper's unless it has an [arm] or [path]) sampled for
    `config` (whose `path_duration` should be the variants config's), and on its vehicle
    if it has one."""
    sweep = tc.sweep._replace(controllers=(tc.controller,), variants=count)
    variants = make_variants(sweep, seed)
    batch = variant_batch(variants, np.arange(count))
    as_jax = lambda t: None if t is None else jax.tree.map(jnp.asarray, t)
    sim = config.sim if isinstance(config, UvmsConfig) else config
    reference = sweep.scene.reference(variants.arm, sim)
    return TuneProblem(as_jax(batch.arm), as_jax(batch.cases), reference, as_jax(batch.model_arm),
                       vehicle=as_jax(batch.vehicle),
                       station_gains=as_jax(variants.station_gains))  # fmt: skip
