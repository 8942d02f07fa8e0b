"""A sweep's variants: the draws, and any subset of its runs as one batch.

Run r of a sweep is variant r // C under controller r % C (C controllers).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import numpy as np

from ..base._dtypes import float_dtype
from ..control._cases import Case, TunedGains, check_gains_reach, paper_cases
from ..physics._arm import Arm
from ._config import SweepConfig
from ._distributions import current_realizations, grid_size, uniforms
from ._params import PARAMS, apply_to_plant, in_a_current, own_values


def sample_variants(config: SweepConfig, seed: int) -> dict[str, np.ndarray]:
    """Every variant's parameter values, checked against their domains.

    Variant i's value of parameter p depends only on (p's distribution, seed, i)
    (grids: on i and the grid), so the first k variants of a longer sweep are
    those of a shorter one.

    Args:
        config: the sweep.
        seed: non-negative integer.

    Returns:
        name -> (variants,) float64 values, in `config.params` order.

    Raises:
        ValueError: for a bad seed, or a drawn value outside its parameter's domain.
    """
    if not isinstance(seed, int | np.integer) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    n = config.variants
    index = np.arange(n)
    out: dict[str, np.ndarray] = {}
    grid = [(k, d) for k, d in config.params.items() if d.dist == "grid"]
    point = index % grid_size(config.params)
    for name, d in reversed(grid):  # the last grid parameter varies fastest
        out[name] = np.asarray(d.values)[point % len(d.values)]
        point = point // len(d.values)
    for name, d in config.params.items():
        if d.dist != "grid":
            out[name] = d.draw(uniforms(int(seed), name, n))
    for name in config.params:
        ok = PARAMS[name].domain.contains(out[name])
        if not ok.all():
            i = int(np.argmin(ok))
            raise ValueError(
                f"params.{name}: variant {i} drew {out[name][i]:g}, impossible for {name} "
                f"(domain {PARAMS[name].domain}); bound the distribution with low/high"
            )
    return {name: out[name].astype(np.float64) for name in config.params}


class Variants(NamedTuple):
    """A sweep's variants, drawn and ready to batch.

    Attributes:
        config: the sweep.
        seed: its seed.
        samples: parameter name -> (variants,) drawn values.
        base: the controllers' paper cases stacked on a leading axis (NumPy leaves).
        arm: the nominal arm (the controller's, and the plant's unless the plant varies).
        gains: the tuned gains its controller runs with (or None: Table 2).
        vehicle: the nominal `Vehicle` the arm rides on (NumPy leaves; trimmed for the
            arm's start when the config says so), or None: a fixed base.
        station_gains: the station keeper's `PIDGains`, designed for the nominal
            vehicle (or None).
    """

    config: SweepConfig
    seed: int
    samples: dict[str, np.ndarray]
    base: Case
    arm: Arm
    gains: TunedGains | None
    vehicle: object = None
    station_gains: object = None

    @property
    def dtype(self):
        return self.arm.dtype


class VariantBatch(NamedTuple):
    """Some runs of a sweep as one batch (NumPy leaves, leading axis = run).

    Attributes:
        arm: the plants, batched, when the config varies the plant; else the nominal arm.
        cases: batched `Case`.
        model_arm: the controller's arm (the nominal one) when the plant varies, else None.
        values: parameter name -> (runs,) value each run used (a parameter
            restricted to some controllers shows the others' own value).
        variant, controller: (runs,) variant index and paper case of each run.
        vehicle: the runs' vehicles, batched, when the config varies the vehicle; else
            the nominal one (None: a fixed base).
    """

    arm: Arm
    cases: Case
    model_arm: Arm | None
    values: dict[str, np.ndarray]
    variant: np.ndarray
    controller: np.ndarray
    vehicle: object = None


def make_variants(
    config: SweepConfig, seed: int = 0, *, dtype=None, gains: TunedGains | None = None
) -> Variants:
    """Draws the variants of `config` (checking every drawn value) and the base cases.

    Args:
        config: the sweep.
        seed: non-negative integer.
        dtype: float dtype of the runs (default: JAX's default float).
        gains: gains tuned for one controller (`jaxarm.tuning.load_gains`); only that
            controller's runs use them.

    Returns:
        `Variants`.

    Raises:
        ValueError: for a drawn value outside its domain or a bad gain.
    """
    if gains is not None and not isinstance(gains, TunedGains):
        raise ValueError(
            "gains must be a TunedGains(controller, gains) (see jaxarm.tuning.load_gains), "
            f"got {gains!r}"
        )
    dtype = float_dtype(dtype)
    samples = sample_variants(config, seed)
    check_gains_reach(gains, config.controllers)
    arm = in_a_current(config.scene.arm(dtype), config.params)
    cases = paper_cases(config.controllers, gains, dtype=dtype, num_joints=arm.num_joints)
    base = jax.tree.map(lambda *xs: np.stack([np.asarray(x) for x in xs]), *cases)
    vehicle = station = None
    if config.scene.vehicle is not None:  # trimmed for the arm where the path starts
        vehicle = config.scene.vehicle_for(arm, config.scene.start_joints(arm, config.sim))
        station = config.scene.vehicle.gains(arm, vehicle)
        if gains is not None and gains.station is not None:  # tuned beside the arm's
            station = station._replace(**{k: np.asarray(v) for k, v in gains.station.items()})
        station = jax.tree.map(lambda x: np.asarray(x, dtype), station)
        vehicle = jax.tree.map(np.asarray, vehicle)
    return Variants(config, int(seed), samples, base, arm, gains, vehicle, station)


def run_values(variants: Variants, rows) -> dict[str, np.ndarray]:
    """Parameter name -> (len(rows),) value each run uses: the variant's draw, or the
    controller's own value where the parameter is restricted to other controllers."""
    config = variants.config
    rows = np.asarray(rows, np.int64)
    count = len(config.controllers)
    which = rows % count
    controller = np.asarray(config.controllers)[which]
    nominal = jax.tree.map(np.asarray, variants.arm)
    values = {}
    for name, dist in config.params.items():
        own = own_values(name, variants.base, nominal, variants.vehicle)[which]
        applies = (
            np.ones(len(rows), bool)
            if dist.controllers is None
            else np.isin(controller, dist.controllers)
        )
        values[name] = np.where(applies, variants.samples[name][rows // count], own)
    return values


def _per_run(tree, rows: np.ndarray):
    """`tree` (a nominal arm or vehicle) copied once per run, NumPy leaves of leading axis
    len(rows), for the parameters to set run by run."""
    return jax.tree.map(lambda x: np.broadcast_to(x, rows.shape + np.shape(x)).copy(), tree)


def variant_batch(variants: Variants, rows, unapplied: tuple[str, ...] = ()) -> VariantBatch:
    """The runs `rows` of the sweep as one batch.

    Args:
        variants: from `make_variants`.
        rows: run indices; run r is variant r // C under controller r % C.
        unapplied: parameters left at the base cases' values (their draws are still in
            `values`): the worst-case search applies its own values of these, and a
            "scale" or "add" parameter must not be applied twice.

    Returns:
        `VariantBatch`.
    """
    config = variants.config
    rows = np.asarray(rows, np.int64)
    count = len(config.controllers)
    variant, which = rows // count, rows % count
    cases = jax.tree.map(lambda x: x[which], variants.base)
    arms = _per_run(variants.arm, rows) if config.plant_varies else None
    vehicles = _per_run(variants.vehicle, rows) if config.vehicle_varies else None
    values = run_values(variants, rows)
    for name, v in values.items():
        if name not in unapplied:
            cases, arms, vehicles = apply_to_plant(name, cases, arms, vehicles, v)
    if arms is not None and arms.current_draws is not None:
        # Each variant its own realization of the current, the same under every controller.
        modes = arms.current_draws.shape[-1]
        draws = current_realizations(variants.seed, int(variant.max(initial=-1)) + 1, modes)
        arms = dataclasses.replace(arms, current_draws=draws[variant].astype(arms.dtype))
    return VariantBatch(
        arm=arms if config.plant_varies else variants.arm,
        cases=cases,
        model_arm=variants.arm if config.plant_varies else None,
        values=values,
        variant=variant,
        controller=np.asarray(config.controllers)[which],
        vehicle=vehicles if config.vehicle_varies else variants.vehicle,
    )
