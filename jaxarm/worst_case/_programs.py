"""The search's metric as jitted programs of the (K, P) box values: smoothed, its gradient,
as printed, and as printed with records, each compiled once and shared by every controller
and call with the same box and settings (`_compiled`); and the printed metric at the finer
step that confirms a fixed step's divergences (`_Confirmation`)."""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp

from ..base._compile import compiler_options
from ..sim._closed_loop import SimConfig, vmap_simulate
from ..sim._uvms_loop import vmap_simulate_uvms
from ..variants._params import apply_to_plant


class _Confirmation:
    """values -> `Metrics` as printed at the finer step; its reference made on first use.
    `args` come before the reference, `after` (a vehicle and its gains) after it."""

    def __init__(self, printed, args, arm, sim, scene, after=()):
        self.printed, self.args, self.arm, self.sim, self.scene = printed, args, arm, sim, scene
        self.after = after
        self.reference = None

    def __call__(self, values):
        if self.reference is None:
            self.reference = self.scene.reference(self.arm, self.sim)
        return self.printed(values, *self.args, self.reference, *self.after)


@functools.lru_cache(maxsize=8)
def _compiled(sim, plant_varies: bool, names: tuple[str, ...], metric: str, options: tuple,
              vehicle=None, vehicle_varies: bool = False):  # fmt: skip
    """(smooth, gradient, printed, traces) jitted once per program: every controller and every
    call with the same box and settings reuses the compiles (the values are arguments).
    `vehicle`: the study's `VehicleScene` (None: a fixed base)."""
    on = dict(vehicle=vehicle, vehicle_varies=vehicle_varies)
    smooth_runs = _runs_fn(sim, plant_varies, names, smooth=True, record=False, **on)
    smooth = lambda values, *a: getattr(smooth_runs(values, *a).metrics, metric)
    printed_runs = _runs_fn(sim, plant_varies, names, smooth=False, record=False, **on)

    def total(values, *a):
        per_start = smooth(values, *a)
        return jnp.sum(per_start), per_start

    jit = functools.partial(jax.jit, compiler_options=compiler_options(dict(options)))
    return (
        jit(smooth),
        jit(jax.value_and_grad(total, has_aux=True)),
        jit(lambda values, *a: printed_runs(values, *a).metrics),
        jit(_runs_fn(sim, plant_varies, names, smooth=False, record=True, **on)),
    )


def _runs_fn(sim: SimConfig, plant_varies: bool, names: tuple[str, ...], smooth, record,
             vehicle=None, vehicle_varies: bool = False):  # fmt: skip
    """(values (K, P), cases, arms, model, reference[, vehicles, station gains]) -> the K
    runs' `Rollout` (on a vehicle: `UvmsRollout`)."""
    sim = dataclasses.replace(sim, smooth=smooth, record=record)
    if vehicle is None:
        run = vmap_simulate(plant_varies)
    else:
        loop = vehicle.loop_config(sim)
        run_uvms = vmap_simulate_uvms(plant_varies, vehicle_varies, batch_gains=False)

    def runs_of(values, cases, arms, model_arm, reference, *on_vehicle):
        vehicles, gains = on_vehicle or (None, None)
        for j, name in enumerate(names):
            cases, arms, vehicles = apply_to_plant(name, cases, arms, vehicles, values[:, j])
        if vehicle is None:
            return run(arms, cases, reference, sim, model_arm, None)
        return run_uvms(arms, vehicles, cases, reference, gains, loop, model_arm)

    return runs_of
