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
from ..variants._params import apply


class _Confirmation:
    """values -> `Metrics` as printed at the finer step; its reference made on first use."""

    def __init__(self, printed, args, arm, sim, scene):
        self.printed, self.args, self.arm, self.sim, self.scene = printed, args, arm, sim, scene
        self.reference = None

    def __call__(self, values):
        if self.reference is None:
            self.reference = self.scene.reference(self.arm, self.sim)
        return self.printed(values, *self.args, self.reference)


@functools.lru_cache(maxsize=8)
def _compiled(sim, plant_varies: bool, names: tuple[str, ...], metric: str, options: tuple):
    """(smooth, gradient, printed, traces) jitted once per program: every controller and every
    call with the same box and settings reuses the compiles (the values are arguments)."""
    smooth_runs = _runs_fn(sim, plant_varies, names, smooth=True, record=False)
    smooth = lambda values, *a: getattr(smooth_runs(values, *a).metrics, metric)
    printed_runs = _runs_fn(sim, plant_varies, names, smooth=False, record=False)

    def total(values, *a):
        per_start = smooth(values, *a)
        return jnp.sum(per_start), per_start

    jit = functools.partial(jax.jit, compiler_options=compiler_options(dict(options)))
    return (
        jit(smooth),
        jit(jax.value_and_grad(total, has_aux=True)),
        jit(lambda values, *a: printed_runs(values, *a).metrics),
        jit(_runs_fn(sim, plant_varies, names, smooth=False, record=True)),
    )


def _runs_fn(sim: SimConfig, plant_varies: bool, names: tuple[str, ...], smooth, record):
    """(values (K, P), cases, arms, model, reference) -> the K runs' `Rollout`."""
    sim = dataclasses.replace(sim, smooth=smooth, record=record)
    run = vmap_simulate(plant_varies)

    def runs_of(values, cases, arms, model_arm, reference):
        for j, name in enumerate(names):
            cases, arms = apply(name, cases, arms, values[:, j])
        return run(arms, cases, reference, sim, model_arm, None)

    return runs_of
