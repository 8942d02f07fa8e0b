"""Monte-Carlo robustness sweeps: many closed-loop variants, vmapped, sharded, resumable.

A sweep runs every variant (one draw of the uncertain quantities, see
`jaxarm._sweep_config`) under every controller. Run r is variant r // C under
controller r % C (C controllers). Runs go in chunks of `chunk`: each chunk is
one batched pytree, padded to the chunk size (so one compile serves them all)
and to a multiple of the device count, sharded over a 1-D mesh of every JAX
device and run as one jit(shard_map(vmap(simulate))). Each finished chunk is
written to the output folder at once, atomically; a rerun computes only the
runs no chunk file holds.

Output folder: manifest.json (what decides the results: config, seed, gains,
dtype), chunks/*.npz, and at the end variants.csv, summary.csv, summary.md and
the PNG plots.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import glob
import json
import math
import os
import sys
import time
import zipfile
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from ._arm import Arm, paper_arm
from ._cases import CASE_NAMES, Case, Gains, paper_case
from ._closed_loop import SimConfig, simulate, simulate_batch
from ._metrics import Metrics
from ._path import Reference, make_reference
from ._progress import Progress
from ._sweep_config import (
    PARAMS,
    SweepConfig,
    config_record,
    load_sweep_config,
    sample_variants,
    with_overrides,
)

AXIS = "variants"  # the mesh axis the runs are sharded over
METRICS = (  # (column, `Metrics` field, unit)
    ("E_x", "e_x", "m"),
    ("E_y", "e_y", "m"),
    ("E_z", "e_z", "m"),
    ("E_t", "e_t", "m"),
    ("E_f", "e_f", "N"),
    ("max_error_after_onset", "max_error_after_onset", "m"),
    ("settling_time", "settling_time", "s"),
    ("peak_torque", "peak_torque", "N m"),
    ("torque_variation", "torque_variation", "N m"),
)
MANIFEST_FORMAT = 1
_SCALES = ("torque_scale", "force_scale", "force_gain_scale")


class Variants(NamedTuple):
    """A sweep's variants, drawn and ready to batch.

    Attributes:
        config: the sweep.
        seed: its seed.
        samples: parameter name -> (variants,) drawn values.
        base: the controllers' paper cases stacked on a leading axis (NumPy leaves).
        arm: the nominal arm (the controller's, and the plant's unless the plant varies).
        gains: Table 2 overrides given to cases 2-5 (or None).
    """

    config: SweepConfig
    seed: int
    samples: dict[str, np.ndarray]
    base: Case
    arm: Arm
    gains: dict | None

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
    """

    arm: Arm
    cases: Case
    model_arm: Arm | None
    values: dict[str, np.ndarray]
    variant: np.ndarray
    controller: np.ndarray


def make_variants(
    config: SweepConfig, seed: int = 0, *, dtype=None, gains: dict | None = None
) -> Variants:
    """Draws the variants of `config` (checking every drawn value) and the base cases.

    Args:
        config: the sweep.
        seed: non-negative integer.
        dtype: float dtype of the runs (default: JAX's default float).
        gains: Table 2 overrides for cases 2-5 (e.g. from `jaxarm tune`).

    Returns:
        `Variants`.

    Raises:
        ValueError: for a drawn value outside its domain or a bad gain.
    """
    dtype = jnp.dtype(dtype or jnp.zeros(()).dtype)
    samples = sample_variants(config, seed)
    overrides = dict(gains or {})
    cases = [
        paper_case(c, dtype=dtype, **(overrides if c != 1 else {})) for c in config.controllers
    ]
    base = jax.tree.map(lambda *xs: np.stack([np.asarray(x) for x in xs]), *cases)
    return Variants(config, int(seed), samples, base, paper_arm(dtype=dtype), gains)


def _own_values(name: str, base: Case, arm: Arm) -> np.ndarray:
    """(C,) each controller's value of `name` when the sweep leaves it alone."""
    count = base.use_fs.shape[0]
    if name in _SCALES:
        return np.ones(count)
    if name == "force_phase":
        return np.zeros(count)
    if name.startswith("nominal_"):
        return np.asarray(getattr(base.nominal, name.removeprefix("nominal_")), float)
    if name == "onset":
        return np.asarray(base.disturbance.onset, float)
    if name == "force_frequency":
        return np.asarray(base.disturbance.frequency, float)
    if name.startswith("initial_offset_"):
        return np.asarray(base.initial_offset[:, "xyz".index(name[-1])], float)
    if name in Gains._fields:
        return np.asarray(getattr(base.gains, name), float)
    if name == "link_diameter":
        return np.full(count, float(arm.cylinder_diameter[0]))
    return np.full(count, float(getattr(arm, name)))


def _apply(name: str, cases: Case, arms: Arm | None, v: np.ndarray):
    """Sets parameter `name` to the (runs,) values `v` in batched cases (and plants)."""
    dt = cases.use_fs.dtype
    v = np.asarray(v, dt)
    d, n, g = cases.disturbance, cases.nominal, cases.gains
    if name.startswith("nominal_"):
        return cases._replace(nominal=n._replace(**{name.removeprefix("nominal_"): v})), arms
    if name == "torque_scale":
        return cases._replace(disturbance=d._replace(torque=d.torque * v[:, None])), arms
    if name == "onset":
        return cases._replace(disturbance=d._replace(onset=v)), arms
    if name == "force_scale":
        d = d._replace(force=d.force * v[:, None], force_amplitude=d.force_amplitude * v[:, None])
        return cases._replace(disturbance=d), arms
    if name == "force_frequency":
        return cases._replace(disturbance=d._replace(frequency=v)), arms
    if name == "force_phase":
        return cases._replace(disturbance=d._replace(phase=d.phase + v[:, None])), arms
    if name.startswith("initial_offset_"):
        offset = cases.initial_offset.copy()
        offset[:, "xyz".index(name[-1])] = v
        return cases._replace(initial_offset=offset), arms
    if name == "force_gain_scale":
        return cases._replace(gains=g._replace(force_gain=g.force_gain * v[:, None])), arms
    if name in Gains._fields:
        return cases._replace(gains=g._replace(**{name: v})), arms
    if name == "link_diameter":
        diameter = np.repeat(v[:, None], arms.cylinder_diameter.shape[1], axis=1)
        return cases, dataclasses.replace(arms, cylinder_diameter=diameter)
    return cases, dataclasses.replace(arms, **{name: v})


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
        own = _own_values(name, variants.base, nominal)[which]
        applies = (
            np.ones(len(rows), bool)
            if dist.controllers is None
            else np.isin(controller, dist.controllers)
        )
        values[name] = np.where(applies, variants.samples[name][rows // count], own)
    return values


def variant_batch(variants: Variants, rows) -> VariantBatch:
    """The runs `rows` of the sweep as one batch.

    Args:
        variants: from `make_variants`.
        rows: run indices; run r is variant r // C under controller r % C.

    Returns:
        `VariantBatch`.
    """
    config = variants.config
    rows = np.asarray(rows, np.int64)
    count = len(config.controllers)
    variant, which = rows // count, rows % count
    cases = jax.tree.map(lambda x: x[which], variants.base)
    nominal = jax.tree.map(np.asarray, variants.arm)
    arms = (
        jax.tree.map(lambda x: np.broadcast_to(x, rows.shape + x.shape).copy(), nominal)
        if config.plant_varies
        else None
    )
    values = run_values(variants, rows)
    for name, v in values.items():
        cases, arms = _apply(name, cases, arms, v)
    return VariantBatch(
        arm=arms if config.plant_varies else variants.arm,
        cases=cases,
        model_arm=variants.arm if config.plant_varies else None,
        values=values,
        variant=variant,
        controller=np.asarray(config.controllers)[which],
    )


@functools.lru_cache(maxsize=16)
def _runner(sim: SimConfig, plant_varies: bool, devices: tuple, options: tuple):
    """jit(shard_map(vmap(simulate))) over a 1-D mesh of `devices`, and the mesh.

    The runs' cases (and plants, when the plant varies) are split over the mesh;
    the reference (and the controller's nominal arm) are replicated.
    """
    mesh = Mesh(np.asarray(devices, dtype=object), (AXIS,))

    def local(arm, cases, reference, *model):
        with jax.named_scope("sweep_chunk"):
            in_axes = (0 if plant_varies else None, 0, None, None, None)
            model_arm = model[0] if model else None
            return jax.vmap(simulate, in_axes=in_axes)(
                arm, cases, reference, sim, model_arm
            ).metrics

    runs, shared = PartitionSpec(AXIS), PartitionSpec()
    in_specs = (runs if plant_varies else shared, runs, shared)
    in_specs += (shared,) if plant_varies else ()
    # check_vma=False: no collectives inside, and the replicated reference seeds scan carries
    sharded = jax.shard_map(local, mesh=mesh, in_specs=in_specs, out_specs=runs, check_vma=False)
    return jax.jit(sharded, compiler_options=dict(options) or None), mesh


def run_chunk(
    variants: Variants,
    rows,
    reference: Reference,
    *,
    size: int | None = None,
    devices=None,
    compiler_options: dict | None = None,
) -> Metrics:
    """Runs some of a sweep's runs as one batch sharded over `devices`.

    Args:
        variants: from `make_variants`.
        rows: run indices.
        reference: from `make_reference` with `variants.config.sim`.
        size: pad the batch to this many runs (keep it fixed: one compile for all chunks).
        devices: the devices to shard over (default: all of JAX's).
        compiler_options: XLA options for the compile. On CPU,
            {"xla_backend_optimization_level": 0, "xla_cpu_use_fusion_emitters": False}
            compiles about three times faster and runs about 1.5-2 times slower
            (worth it for short sweeps and tests).

    Returns:
        `Metrics` of the runs, NumPy arrays of length len(rows).
    """
    fn, args, n = chunk_call(variants, rows, reference, size, devices, compiler_options)
    return jax.tree.map(lambda x: np.asarray(x)[:n], fn(*args))


def chunk_call(
    variants: Variants,
    rows,
    reference: Reference,
    size: int | None = None,
    devices=None,
    compiler_options: dict | None = None,
) -> tuple:
    """What `run_chunk` calls: the jitted chunk function and its placed arguments.

    Args:
        variants, rows, reference, size, devices, compiler_options: as in `run_chunk`.

    Returns:
        (fn, args, n): `fn(*args)` gives the padded batch's `Metrics`, the first n
        of them the runs `rows` (for timing, `fn.lower(*args).compile()`
        separates the compile from the run).
    """
    rows = np.asarray(rows, np.int64)
    n = len(rows)
    if n == 0:
        raise ValueError("run_chunk needs at least one run")
    devices = tuple(jax.devices() if devices is None else devices)
    padded = -(-max(n, size or n) // len(devices)) * len(devices)  # repeats of the last run
    batch = variant_batch(variants, np.concatenate([rows, np.full(padded - n, rows[-1])]))
    plant_varies = variants.config.plant_varies
    options = tuple(sorted((compiler_options or {}).items()))
    fn, mesh = _runner(variants.config.sim, plant_varies, devices, options)
    split, whole = NamedSharding(mesh, PartitionSpec(AXIS)), NamedSharding(mesh, PartitionSpec())
    args = [
        jax.device_put(batch.arm, split if plant_varies else whole),
        jax.device_put(batch.cases, split),
        jax.device_put(reference, whole),
    ]
    if plant_varies:
        args.append(jax.device_put(batch.model_arm, whole))
    return fn, args, n


class SweepResult(NamedTuple):
    """What `run_sweep` did.

    Attributes:
        complete: every run is done and the results are written.
        computed: runs computed by this call (the rest came from chunk files).
        table: the variants.csv columns (None unless complete).
        summary: the summary.csv rows (None unless complete).
        paths: files written at the end.
    """

    complete: bool
    computed: int
    table: dict[str, np.ndarray] | None
    summary: list[dict] | None
    paths: list[str]


def reference_for(config: SweepConfig, arm: Arm) -> Reference:
    """The desired motion of a sweep (float32 arms get a looser IK check)."""
    loose = jnp.dtype(arm.dtype).itemsize < 8
    return make_reference(arm, config.sim, max_residual=1e-4 if loose else 1e-8)


def run_sweep(
    config: SweepConfig,
    out_dir: str,
    *,
    seed: int = 0,
    gains: dict | None = None,
    dtype=None,
    max_chunks: int | None = None,
    progress: bool = True,
    plots: bool | None = None,
    devices=None,
    compiler_options: dict | None = None,
) -> SweepResult:
    """Runs (or resumes) a sweep into `out_dir` and writes its results.

    Everything is checked and drawn before anything compiles. Runs already in
    `out_dir`'s chunk files are not computed again; a rerun of an interrupted
    sweep ends with the results of an uninterrupted one.

    Args:
        config: the sweep.
        out_dir: output folder (created; resumed if it holds this sweep).
        seed: non-negative integer; the variants are a function of (config, seed).
        gains: Table 2 overrides for cases 2-5.
        dtype: float dtype (default: JAX's default float).
        max_chunks: stop after computing this many chunks (None: all); the
            results are written only once every run is done.
        progress: show a progress bar on stderr.
        plots: write the PNG plots (default: config.plots).
        devices: shard over these devices (default: all of JAX's).
        compiler_options: XLA compile options, see `run_chunk`.

    Returns:
        `SweepResult`.

    Raises:
        ValueError: for a bad config or gains, or an `out_dir` holding another sweep.
    """
    variants = make_variants(config, seed, dtype=dtype, gains=gains)
    chunk_dir = _open_folder(out_dir, _manifest(variants))
    devices = tuple(jax.devices() if devices is None else devices)
    done = _covered(chunk_dir, config.runs)
    plan = _plan(done, config.chunk)
    if max_chunks is not None:
        plan = plan[:max_chunks]
    todo = sum(len(rows) for rows in plan)
    stream = sys.stderr if progress else None
    if stream is not None:
        stream.write(
            f"sweep {config.name}: {config.runs} runs ({config.variants} variants x "
            f"{len(config.controllers)} controllers), {config.chunk} per chunk on "
            f"{len(devices)} device(s); {int(done.sum())} already in {out_dir}, {todo} to run\n"
        )
    computed = 0
    if plan:
        reference = reference_for(config, variants.arm)
        bar = Progress(todo, f"sweep {config.name}", "variants", stream=stream)
        try:
            for rows in plan:
                metrics = run_chunk(
                    variants,
                    rows,
                    reference,
                    size=config.chunk,
                    devices=devices,
                    compiler_options=compiler_options,
                )
                _write_chunk(chunk_dir, rows, metrics)
                computed += len(rows)
                bar.update(computed)
        finally:
            bar.close()
    if not _covered(chunk_dir, config.runs).all():
        return SweepResult(False, computed, None, None, [])
    table = results_table(variants, _load_chunks(chunk_dir, config.runs))
    summary = summarize(table, config.controllers)
    paths = [
        _write_csv(os.path.join(out_dir, "variants.csv"), table),
        _write_summary_csv(os.path.join(out_dir, "summary.csv"), summary),
        _write_summary_md(os.path.join(out_dir, "summary.md"), summary, variants),
    ]
    if config.plots if plots is None else plots:
        paths += write_plots(variants, table, out_dir)
    return SweepResult(True, computed, table, summary, paths)


# -- the output folder --------------------------------------------------------------------


def _manifest(variants: Variants) -> dict:
    return dict(
        format=MANIFEST_FORMAT,
        config=config_record(variants.config),
        seed=variants.seed,
        gains=None
        if variants.gains is None
        else {k: np.asarray(v).tolist() for k, v in sorted(variants.gains.items())},
        dtype=str(variants.dtype),
    )


def _differences(a, b, path="") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for key in sorted(set(a) | set(b)):
            out += _differences(a.get(key), b.get(key), f"{path}.{key}" if path else key)
        return out
    return [] if a == b else [path]


def _atomic_write(path: str, write) -> str:
    """Writes via `write(file)` to a temporary file, then renames it onto `path`."""
    folder, name = os.path.split(path)
    tmp = os.path.join(folder, f".tmp-{os.getpid()}-{name}")
    with open(tmp, "wb") as f:
        write(f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path


def _open_folder(out_dir: str, manifest: dict) -> str:
    """Creates `out_dir`, or checks that it holds this sweep; returns its chunk folder."""
    path = os.path.join(out_dir, "manifest.json")
    chunk_dir = os.path.join(out_dir, "chunks")
    # a JSON round trip, so tuples and lists compare equal
    manifest = json.loads(json.dumps(manifest))
    if os.path.exists(path):
        with open(path) as f:
            old = json.load(f)
        diff = _differences(old, manifest)
        if diff:
            raise ValueError(
                f"{out_dir} holds a sweep made with a different config or seed (differs in: "
                f"{', '.join(diff)}); give another --out, or delete the folder to start over"
            )
    else:
        if os.path.isdir(out_dir) and os.listdir(out_dir):
            raise ValueError(f"{out_dir} is not empty and holds no sweep manifest.json")
        os.makedirs(out_dir, exist_ok=True)
        text = json.dumps(manifest, indent=2).encode()
        _atomic_write(path, lambda f: f.write(text))
    os.makedirs(chunk_dir, exist_ok=True)
    for stale in glob.glob(os.path.join(chunk_dir, ".tmp-*")):  # from a killed run
        os.remove(stale)
    for path in _chunk_files(chunk_dir):  # writes are atomic, but disks fill up
        try:
            with np.load(path) as data:
                [data[key] for key in ("rows", *Metrics._fields)]
        except (OSError, ValueError, KeyError, zipfile.BadZipFile) as err:
            print(
                f"sweep: dropping unreadable {path} ({err}); its runs are redone", file=sys.stderr
            )
            os.remove(path)
    return chunk_dir


def _chunk_files(chunk_dir: str) -> list[str]:
    return sorted(glob.glob(os.path.join(chunk_dir, "runs-*.npz")))


def _covered(chunk_dir: str, runs: int) -> np.ndarray:
    """(runs,) bool: which runs a chunk file holds."""
    seen = np.zeros(runs, bool)
    for path in _chunk_files(chunk_dir):
        with np.load(path) as data:
            seen[data["rows"]] = True
    return seen


def _plan(done: np.ndarray, chunk: int) -> list[np.ndarray]:
    """The missing runs, by chunk of the fixed grid [k chunk, (k+1) chunk)."""
    plan = []
    for start in range(0, len(done), chunk):
        rows = np.arange(start, min(start + chunk, len(done)))
        rows = rows[~done[rows]]
        if len(rows):
            plan.append(rows)
    return plan


def _write_chunk(chunk_dir: str, rows: np.ndarray, metrics: Metrics) -> str:
    path = os.path.join(chunk_dir, f"runs-{rows[0]:08d}-{rows[-1]:08d}.npz")
    arrays = {field: np.asarray(getattr(metrics, field)) for field in Metrics._fields}
    return _atomic_write(path, lambda f: np.savez(f, rows=rows, **arrays))


def _load_chunks(chunk_dir: str, runs: int) -> dict[str, np.ndarray]:
    """Metrics field -> (runs,) array, from the chunk files (each run exactly once)."""
    out = {f: np.zeros(runs, bool if f == "diverged" else np.float64) for f in Metrics._fields}
    owner = np.full(runs, -1)
    files = _chunk_files(chunk_dir)
    for k, path in enumerate(files):
        with np.load(path) as data:
            rows = data["rows"]
            if (owner[rows] >= 0).any():
                other = files[owner[rows][owner[rows] >= 0][0]]
                raise ValueError(f"{path} and {other} hold the same runs")
            owner[rows] = k
            for field in Metrics._fields:
                out[field][rows] = data[field]
    if (owner < 0).any():
        raise ValueError(f"{int((owner < 0).sum())} runs are missing from {chunk_dir}")
    return out


# -- tables -------------------------------------------------------------------------------


def results_table(variants: Variants, metrics: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The variants.csv columns: variant, controller, parameters, metrics, diverged.

    Args:
        variants: from `make_variants`.
        metrics: `Metrics` field -> (runs,) array, every run of the sweep.

    Returns:
        Column name -> (runs,) array, runs in order. Runs that went NaN show NaN metrics.
    """
    rows = np.arange(variants.config.runs)
    count = len(variants.config.controllers)
    values = run_values(variants, rows)
    table = dict(
        variant=rows // count,
        controller=np.asarray(variants.config.controllers)[rows % count],
        **values,
    )
    # A run that went NaN has NaN torques; its RMS errors would read 0 (the square
    # roots map NaN to 0), so every metric of it is NaN here.
    blown = ~(np.isfinite(metrics["peak_torque"]) & np.isfinite(metrics["torque_variation"]))
    for column, field, _ in METRICS:
        table[column] = np.where(blown, np.nan, metrics[field])
    table["diverged"] = metrics["diverged"] | blown
    return table


def summarize(table: dict[str, np.ndarray], controllers) -> list[dict]:
    """Per controller and metric: median, 95th percentile and worst over the runs
    that did not diverge, and how many diverged (never averaged in).

    Args:
        table: from `results_table` (or read back from variants.csv).
        controllers: the paper cases, in order.

    Returns:
        Rows with controller, name, metric, unit, variants, diverged, median, p95, worst
        (NaN when every run diverged).
    """
    out = []
    for c in controllers:
        mine = table["controller"] == c
        diverged = np.asarray(table["diverged"], bool)[mine]
        for column, _, unit in METRICS:
            x = np.asarray(table[column], float)[mine][~diverged]
            stats = (
                (float(np.median(x)), float(np.percentile(x, 95)), float(np.max(x)))
                if len(x)
                else (math.nan,) * 3
            )
            out.append(
                dict(controller=int(c), name=CASE_NAMES[int(c)], metric=column, unit=unit,
                     variants=int(mine.sum()), diverged=int(diverged.sum()),
                     median=stats[0], p95=stats[1], worst=stats[2])
            )  # fmt: skip
    return out


def _cell(x) -> str:
    if isinstance(x, bool | np.bool_):
        return str(int(x))
    if isinstance(x, int | np.integer):
        return str(int(x))
    return repr(float(x))  # shortest text that reads back exactly


def _write_csv(path: str, table: dict[str, np.ndarray]) -> str:
    columns = list(table)

    def write(f):
        import io

        text = io.StringIO()
        writer = csv.writer(text, lineterminator="\n")
        writer.writerow(columns)
        for i in range(len(table[columns[0]])):
            writer.writerow([_cell(table[c][i]) for c in columns])
        f.write(text.getvalue().encode())

    return _atomic_write(path, write)


def read_variants_csv(path: str) -> dict[str, np.ndarray]:
    """variants.csv back as columns (variant, controller: int; diverged: bool; rest: float)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    out = {}
    for j, name in enumerate(header):
        col = [r[j] for r in body]
        if name in ("variant", "controller"):
            out[name] = np.asarray(col, np.int64)
        elif name == "diverged":
            out[name] = np.asarray(col, np.int64).astype(bool)
        else:
            out[name] = np.asarray(col, np.float64)
    return out


def _write_summary_csv(path: str, summary: list[dict]) -> str:
    columns = ("controller", "name", "metric", "unit", "variants", "diverged",
               "median", "p95", "worst")  # fmt: skip

    def write(f):
        import io

        text = io.StringIO()
        writer = csv.writer(text, lineterminator="\n")
        writer.writerow(columns)
        for row in summary:
            writer.writerow([row[c] if isinstance(row[c], str) else _cell(row[c]) for c in columns])
        f.write(text.getvalue().encode())

    return _atomic_write(path, write)


def _fmt(x: float) -> str:
    return "-" if math.isnan(x) else f"{x:.4g}"


def _write_summary_md(path: str, summary: list[dict], variants: Variants) -> str:
    config = variants.config
    sim = config.sim
    varied = ", ".join(config.params) or "nothing"
    lines = [
        f"# Sweep `{config.name}`: {config.variants} variants x {len(config.controllers)} "
        f"controllers, seed {variants.seed}",
        "",
        f"{sim.horizon:g} s simulated (path over {sim.path_duration or sim.horizon:g} s), "
        f"RK4 step {sim.step:g} s, metrics sampled every {sim.record_interval:g} s; "
        f"diverged: NaN/inf or a position error above {sim.divergence_bound:g} m. "
        f"Varied: {varied}.",
        "Statistics are over the runs that did not diverge; diverged runs are only counted.",
    ]
    for c in config.controllers:
        rows = [r for r in summary if r["controller"] == c]
        lines += [
            "",
            f"## case {c}: {CASE_NAMES[c]} ({rows[0]['variants']} variants, "
            f"{rows[0]['diverged']} diverged)",
            "",
            "| metric | unit | median | 95th percentile | worst |",
            "|---|---|---|---|---|",
        ]
        lines += [
            f"| {r['metric']} | {r['unit']} | {_fmt(r['median'])} | {_fmt(r['p95'])} | "
            f"{_fmt(r['worst'])} |"
            for r in rows
        ]
    text = ("\n".join(lines) + "\n").encode()
    return _atomic_write(path, lambda f: f.write(text))


# -- plots --------------------------------------------------------------------------------


def _positive_spread(x: np.ndarray) -> bool:
    return len(x) > 1 and np.all(x > 0) and x.max() > 20 * x.min()


def plot_cdfs(table: dict, controllers, out_dir: str) -> list[str]:
    """cdf_E_t.png and cdf_E_f.png: per controller, the CDF over the runs that did not diverge."""
    from ._plots import _save, plt

    paths = []
    for column in ("E_t", "E_f"):
        fig, ax = plt.subplots(figsize=(6.5, 4.2))
        values = []
        for c in controllers:
            mine = (table["controller"] == c) & ~table["diverged"]
            x = np.sort(np.asarray(table[column], float)[mine])
            lost = int(((table["controller"] == c) & table["diverged"]).sum())
            if len(x):
                fraction = np.arange(len(x) + 1) / len(x)
                ax.step(np.concatenate([x[:1], x]), fraction, where="post",
                        label=f"case {c} ({lost} diverged)")  # fmt: skip
                values.append(x)
        if values and _positive_spread(np.concatenate(values)):
            ax.set_xscale("log")
        unit = dict(METRICS_UNITS)[column]
        ax.set_xlabel(f"{column} ({unit})")
        ax.set_ylabel("fraction of variants")
        ax.set_title(f"CDF of {column} (diverged runs left out)")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
        paths.append(_save(fig, os.path.join(out_dir, f"cdf_{column}.png")))
    return paths


METRICS_UNITS = tuple((column, unit) for column, _, unit in METRICS)


def plot_sensitivity(table: dict, params, controllers, out_dir: str) -> list[str]:
    """sensitivity.png: E_t against each parameter that varies, one colour per controller."""
    from ._plots import _save, plt

    varied = [p for p in params if len(np.unique(table[p])) > 1]
    if not varied:
        return []
    cols = min(3, len(varied))
    rows = -(-len(varied) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.2 * rows), squeeze=False)
    ok = ~np.asarray(table["diverged"], bool)
    e_t = np.asarray(table["E_t"], float)
    for ax, name in zip(axes.flat, varied, strict=False):
        for c in controllers:
            mine = ok & (table["controller"] == c)
            ax.scatter(table[name][mine], e_t[mine], s=6, alpha=0.6, label=f"case {c}")
        unit = PARAMS[name].unit
        ax.set_xlabel(f"{name} ({unit})" if unit else name)
        ax.set_ylabel("E_t (m)")
        if _positive_spread(e_t[ok]):
            ax.set_yscale("log")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(varied) :]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=7, markerscale=2)
    fig.suptitle(f"E_t against each parameter ({int((~ok).sum())} diverged runs left out)")
    return [_save(fig, os.path.join(out_dir, "sensitivity.png"))]


def worst_runs(table: dict, controllers) -> dict[int, int]:
    """controller -> run index of its largest E_t among the runs that did not diverge."""
    out = {}
    ok = ~np.asarray(table["diverged"], bool)
    for c in controllers:
        mine = np.flatnonzero(ok & (table["controller"] == c))
        if len(mine):
            out[int(c)] = int(mine[np.argmax(np.asarray(table["E_t"])[mine])])
    return out


def write_plots(variants: Variants, table: dict, out_dir: str) -> list[str]:
    """The CDF and sensitivity plots, and worst_errors.png: the worst variant of each
    controller re-run with records (one more compile).

    Args:
        variants: from `make_variants`.
        table: from `results_table`.
        out_dir: where to write the PNGs.

    Returns:
        The PNG paths.
    """
    from ._plots import errors

    config = variants.config
    paths = plot_cdfs(table, config.controllers, out_dir)
    paths += plot_sensitivity(table, list(config.params), config.controllers, out_dir)
    worst = worst_runs(table, config.controllers)
    if worst:
        rows = np.asarray(list(worst.values()))
        batch = variant_batch(variants, rows)
        sim = dataclasses.replace(config.sim, record=True)
        reference = reference_for(config, variants.arm)
        records = simulate_batch(batch.arm, batch.cases, reference, sim, batch.model_arm).records
        runs = {
            f"case {c}, variant {row // len(config.controllers)}": jax.tree.map(
                lambda x, i=i: np.asarray(x[i]), records
            )
            for i, (c, row) in enumerate(worst.items())
        }
        title = f"sweep {config.name}: worst variant per controller (largest E_t)"
        paths.append(errors(runs, title, os.path.join(out_dir, "worst_errors.png")))
    return paths


# -- command line -------------------------------------------------------------------------


def main(args) -> int:
    """`jaxarm sweep CONFIG [--variants N] [--seed S] [--out DIR] [--chunk K] [--gains G]`."""
    from ._reproduce import load_gains

    config = with_overrides(
        load_sweep_config(args.config), variants=args.variants, chunk=args.chunk
    )
    gains = load_gains(args.gains) if args.gains else None
    start = time.perf_counter()
    result = run_sweep(config, args.out, seed=args.seed, gains=gains)
    with open(os.path.join(args.out, "summary.md")) as f:
        print(f.read())
    print(
        f"{result.computed} runs computed in {time.perf_counter() - start:.0f} s, "
        f"{config.runs - result.computed} read back; {len(result.paths)} files in {args.out}/"
    )
    return 0
