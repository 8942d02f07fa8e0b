"""The sharded chunk runner: some runs of a sweep as one jit(shard_map(vmap(simulate))),
or of `simulate_uvms` when the arm rides on a vehicle.

A chunk is padded to a fixed size (so one compile serves every chunk) and to a
multiple of the device count, then split over a 1-D mesh of the devices; the
reference (and the controller's nominal arm, the nominal vehicle and the station
keeper's gains) are replicated.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from ..base._compile import compiler_options
from ..sim._closed_loop import SimConfig, vmap_simulate
from ..sim._metrics import Metrics, confirmed, needs_confirmation
from ..sim._path import Reference
from ..sim._uvms_loop import UvmsConfig, vmap_simulate_uvms
from ..variants._variants import Variants, variant_batch
from ._distributed import gather

AXIS = "variants"  # the mesh axis the runs are sharded over


@functools.lru_cache(maxsize=16)
def _runner(sim: SimConfig, plant_varies: bool, devices: tuple, options: tuple,
            vehicle_loop: UvmsConfig | None = None, vehicle_varies: bool = False):  # fmt: skip
    """jit(shard_map(vmap(simulate))) over a 1-D mesh of `devices`, and the mesh; with a
    `vehicle_loop`, of `simulate_uvms`, its arguments (arm, cases, reference, vehicle,
    station gains[, model arm])."""
    mesh = Mesh(np.asarray(devices, dtype=object), (AXIS,))

    def local(arm, cases, reference, *extra):
        with jax.named_scope("sweep_chunk"):
            if vehicle_loop is None:
                model_arm = extra[0] if extra else None
                run = vmap_simulate(plant_varies)
                return run(arm, cases, reference, sim, model_arm, None).metrics
            vehicle, gains, *model = extra
            run = vmap_simulate_uvms(plant_varies, vehicle_varies, batch_gains=False)
            return run(arm, vehicle, cases, reference, gains, vehicle_loop,
                       model[0] if model else None).metrics  # fmt: skip

    runs, shared = PartitionSpec(AXIS), PartitionSpec()
    in_specs = (runs if plant_varies else shared, runs, shared)
    if vehicle_loop is not None:
        in_specs += (runs if vehicle_varies else shared, shared)
    in_specs += (shared,) if plant_varies else ()
    # check_vma=False: no collectives inside, and the replicated reference seeds scan carries
    sharded = jax.shard_map(local, mesh=mesh, in_specs=in_specs, out_specs=runs, check_vma=False)
    return jax.jit(sharded, compiler_options=compiler_options(dict(options))), mesh


class PreparedChunk(NamedTuple):
    """A chunk ready to run: `fn(*args)` gives the padded batch's `Metrics`.

    Attributes:
        fn: the jitted, sharded function (`fn.lower(*args).compile()` separates
            the compile from the run, for timing).
        args: its arguments, placed on the mesh.
        count: how many of the padded runs are the requested ones (the first).
    """

    fn: object
    args: tuple
    count: int

    def run(self) -> Metrics:
        """Runs the chunk; `Metrics` of the requested runs as NumPy arrays (on every
        process of a multi-process run)."""
        return jax.tree.map(lambda x: x[: self.count], gather(self.fn(*self.args)))


def prepare_chunk(
    variants: Variants,
    rows,
    reference: Reference,
    *,
    size: int | None = None,
    devices=None,
    compiler_options: dict | None = None,
) -> PreparedChunk:
    """Builds the batch of runs `rows`, places it on the devices, and picks the compiled runner.

    Args:
        variants: from `make_variants`.
        rows: run indices (at least one).
        reference: from `make_reference` with `variants.config.sim`.
        size: pad the batch to this many runs (keep it fixed: one compile for all chunks).
        devices: the devices to shard over (default: all of JAX's).
        compiler_options: XLA options for the compile, e.g. on CPU
            {"xla_backend_optimization_level": 0, "xla_cpu_use_fusion_emitters": False}
            to compile faster and run slower (short sweeps and tests).

    Returns:
        `PreparedChunk`.
    """
    rows = np.asarray(rows, np.int64)
    n = len(rows)
    if n == 0:
        raise ValueError("a chunk needs at least one run")
    devices = tuple(jax.devices() if devices is None else devices)
    padded = -(-max(n, size or n) // len(devices)) * len(devices)  # repeats of the last run
    batch = variant_batch(variants, np.concatenate([rows, np.full(padded - n, rows[-1])]))
    config = variants.config
    plant_varies = config.plant_varies
    options = tuple(sorted((compiler_options or {}).items()))
    on_vehicle = config.scene.vehicle
    vehicle_loop = None if on_vehicle is None else on_vehicle.loop_config(config.sim)
    fn, mesh = _runner(config.sim, plant_varies, devices, options, vehicle_loop,
                       config.vehicle_varies)  # fmt: skip
    split, whole = NamedSharding(mesh, PartitionSpec(AXIS)), NamedSharding(mesh, PartitionSpec())
    args = [
        _place(batch.arm, split if plant_varies else whole),
        _place(batch.cases, split),
        _place(reference, whole),
    ]
    if vehicle_loop is not None:
        args.append(_place(batch.vehicle, split if config.vehicle_varies else whole))
        args.append(_place(variants.station_gains, whole))
    if plant_varies:
        args.append(_place(batch.model_arm, whole))
    return PreparedChunk(fn, tuple(args), n)


def _place(tree, sharding: NamedSharding):
    """Every leaf as a global array with `sharding`, each process supplying only the
    shards of its own devices (in one process: `jax.device_put`)."""

    def one(x):
        x = np.asarray(x)
        return jax.make_array_from_callback(x.shape, sharding, lambda index: x[index])

    return jax.tree.map(one, tree)


def run_chunk(variants: Variants, rows, reference: Reference, **options) -> Metrics:
    """`prepare_chunk(variants, rows, reference, **options).run()`: the runs' metrics.

    Args:
        variants, rows, reference: as in `prepare_chunk`.
        **options: its keywords `size`, `devices` and `compiler_options`.

    Returns:
        `Metrics` of the runs, NumPy arrays of length len(rows).
    """
    return prepare_chunk(variants, rows, reference, **options).run()


class DivergenceCheck:
    """Re-runs every run a fixed step flagged, diverged or beyond the step's stability
    (`SimConfig.stability_streak`), at a quarter of that step.

    A run that diverges there is the system's divergence (`diverged`); one that does
    not was the integrator's: it is flagged `integration_limit` instead, with the
    quarter step's metrics (and both runs' evaluations). The adaptive integrators are
    not checked: their step follows accuracy, and a step budget that runs out is
    flagged already. The re-runs go in batches padded to a power of two (a few
    compiles, none while nothing is flagged), and the quarter step's reference is made
    on first use.
    """

    def __init__(self, variants: Variants, **options):
        finer = variants.config.sim.confirming()
        self.active = finer is not None
        self.options = options
        if self.active:
            self.variants = variants._replace(config=variants.config._replace(sim=finer))
        self._reference = None

    def __call__(self, rows, metrics: Metrics) -> Metrics:
        """The chunk's `metrics` (NumPy) with its flagged runs confirmed or cleared."""
        flagged = np.flatnonzero(needs_confirmation(metrics)) if self.active else []
        if len(flagged) == 0:
            return metrics
        if self._reference is None:
            self._reference = self.variants.config.scene.reference(
                self.variants.arm, self.variants.config.sim
            )
        size = 1 << (len(flagged) - 1).bit_length()
        again = run_chunk(self.variants, np.asarray(rows)[flagged], self._reference,
                          size=size, **self.options)  # fmt: skip
        return confirmed(metrics, flagged, again)
