"""Monte-Carlo robustness sweeps: many closed-loop variants, vmapped, sharded, resumable.

A sweep runs every variant (one draw of the uncertain quantities, see
`jaxarm._sweep_config` and `jaxarm._params`) under every controller: run r is
variant r // C under controller r % C (`jaxarm._variants`). Runs go in chunks
of `chunk`, each one sharded batch (`jaxarm._chunks`); each finished chunk is
written to the output folder at once, atomically, and a rerun computes only
the runs no chunk file holds (`jaxarm._store`).

Output folder: manifest.json (what decides the results: config, seed, gains,
dtype), chunks/*.npz, and at the end variants.csv, summary.csv, summary.md and
the PNG plots (`jaxarm._report`, `jaxarm._plots`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import importlib.metadata
import os
import sys
from typing import NamedTuple

import jax
import numpy as np

from ..control._cases import TunedGains
from ..io._report import (
    results_table,
    summarize,
    worst_runs,
    write_summary_csv,
    write_summary_md,
)
from ..io._store import (
    MANIFEST_FORMAT,
    check_output_folder,
    check_sweep_folder,
    folder_lock,
    load_chunks,
    open_folder,
    plan,
    sweep_id,
    write_chunk,
    write_table_csv,
)
from ..sim._batch import simulate_batch
from ..sim._progress import Progress
from ..sim._uvms_loop import simulate_uvms_batch
from ..variants._config import SweepConfig, config_record
from ..variants._variants import Variants, make_variants, variant_batch
from ._chunks import DivergenceCheck, run_chunk
from ._distributed import barrier, check_same, from_main, is_main, several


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


def run_sweep(
    config: SweepConfig,
    out_dir: str,
    *,
    seed: int = 0,
    gains: TunedGains | None = None,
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
        gains: gains tuned for one controller (`jaxarm.tuning.load_gains`), used by its runs only.
        dtype: float dtype (default: JAX's default float).
        max_chunks: stop after computing this many chunks (None: all); the
            results are written only once every run is done.
        progress: show a progress bar on stderr.
        plots: write the PNG plots (default: config.plots).
        devices: shard over these devices (default: all of JAX's).
        compiler_options: XLA compile options, see `prepare_chunk`.

    Returns:
        `SweepResult`.

    Raises:
        ValueError: for a bad config or gains, or an `out_dir` holding another sweep.
    """
    variants = make_variants(config, seed, dtype=dtype, gains=gains)
    manifest = _manifest(variants)
    identity = sweep_id(manifest)
    check_same(identity, "config, seed, gains, dtype or chunk size")
    with contextlib.ExitStack() as stack:
        done = _open_on_main(stack, out_dir, manifest, config.runs)
        return _run(variants, identity, done, out_dir, max_chunks, progress, plots, devices,
                    compiler_options)  # fmt: skip


def _open_on_main(stack: contextlib.ExitStack, out_dir, manifest, runs) -> np.ndarray:
    """Process 0 checks, locks (for the `stack`'s life) and opens the folder; every
    process gets back which runs are done. A refusal on process 0 is raised on all; a
    folder that holds something else is refused before it is locked (no .lock left in it)."""
    done, refusal = np.zeros(runs, bool), ""
    if is_main():
        try:
            check_sweep_folder(out_dir, manifest)
            check_output_folder(out_dir)
            stack.enter_context(folder_lock(out_dir))
            done = open_folder(out_dir, manifest, runs)[1]
        except ValueError as err:
            if not several():
                raise
            refusal = str(err)
    status = from_main(np.asarray([bool(refusal)] + done.tolist(), np.int8))
    if status[0]:
        raise ValueError(refusal or "process 0 refused the output folder (see its error)")
    return status[1:].astype(bool)


def _run(variants, identity, done, out_dir, max_chunks, progress, plots, devices,
         compiler_options) -> SweepResult:  # fmt: skip
    config = variants.config
    main = is_main()
    chunk_dir = os.path.join(out_dir, "chunks")
    devices = tuple(jax.devices() if devices is None else devices)
    todo_chunks = plan(done, config.chunk)
    if max_chunks is not None:
        todo_chunks = todo_chunks[:max_chunks]
    todo = sum(len(rows) for rows in todo_chunks)
    stream = sys.stderr if progress and main else None
    if stream is not None:
        stream.write(
            f"sweep {config.name}: {config.runs} runs ({config.variants} variants x "
            f"{len(config.controllers)} controllers), {config.chunk} per chunk on "
            f"{len(devices)} device(s) in {jax.process_count()} process(es); "
            f"{int(done.sum())} already in {out_dir}, {todo} to run\n"
        )
    computed = 0
    if todo_chunks:
        reference = config.scene.reference(variants.arm, config.sim)
        bar = Progress(todo, f"sweep {config.name}", "variants", stream=stream)
        options = dict(devices=devices, compiler_options=compiler_options)
        confirm = DivergenceCheck(variants, **options)
        try:
            for rows in todo_chunks:
                metrics = run_chunk(variants, rows, reference, size=config.chunk, **options)
                metrics = confirm(rows, metrics)
                if main:  # the one writer; the others go on to the next chunk
                    write_chunk(chunk_dir, rows, metrics, identity)
                computed += len(rows)
                bar.update(computed)
        finally:
            bar.close()
    if not main:
        barrier("jaxarm sweep: results written")  # process 0 writes them meanwhile
        return SweepResult(bool(done.sum() + computed == config.runs), computed, None, None, [])
    try:
        return _finish(variants, chunk_dir, out_dir, computed, plots, done.sum() + computed)
    finally:
        barrier("jaxarm sweep: results written")


def _finish(variants, chunk_dir, out_dir, computed, plots, held) -> SweepResult:
    """Process 0: the tables, summary and plots, once every run is in a chunk file
    (`held` of them are: those found at the start and those computed since)."""
    config = variants.config
    if held < config.runs:
        return SweepResult(False, computed, None, None, [])
    metrics = load_chunks(chunk_dir, config.runs, config.metrics_type._fields)
    table = results_table(variants, metrics)
    summary = summarize(table, config.controllers)
    paths = [
        write_table_csv(os.path.join(out_dir, "variants.csv"), table),
        write_summary_csv(os.path.join(out_dir, "summary.csv"), summary),
        write_summary_md(os.path.join(out_dir, "summary.md"), summary, variants),
    ]
    if config.plots if plots is None else plots:
        paths += write_plots(variants, table, out_dir)
    return SweepResult(True, computed, table, summary, paths)


def _manifest(variants: Variants) -> dict:
    """What decides the results: config, seed, gains, dtype, chunk size (a resumed sweep
    with another chunk size would differ from an uninterrupted one in the last ulp)
    and the jaxarm version."""
    return dict(
        format=MANIFEST_FORMAT,
        version=importlib.metadata.version("jaxarm"),
        chunk=variants.config.chunk,
        config=config_record(variants.config),
        seed=variants.seed,
        gains=None
        if variants.gains is None
        else dict(
            controller=variants.gains.controller,
            gains={k: np.asarray(v).tolist() for k, v in sorted(variants.gains.gains.items())},
            **_station_record(variants),
        ),
        dtype=str(variants.dtype),
    )


def _station_record(variants: Variants) -> dict:
    """The tuned station gains a vehicle sweep runs (they decide its results), or nothing:
    a fixed base, or gains tuned without them, keeps the manifest it always had."""
    station = variants.gains.station
    if station is None or variants.config.scene.vehicle is None:
        return {}
    return dict(station={k: np.asarray(v).tolist() for k, v in sorted(station.items())})


def _worst_records(variants: Variants, table: dict, worst: dict[int, int]) -> dict[int, object]:
    """run index -> its records (NumPy), re-run under the settings its metrics came from: a
    run flagged `integration_limit` under a fixed step has the confirming run's metrics
    (`SimConfig.confirming`), and its trajectory at the sweep's own step is the
    integrator's, not the system's."""
    sim = variants.config.sim
    finer = sim.confirming()
    limited = np.asarray(table["integration_limit"], bool)
    groups: dict[object, list[int]] = {}
    for row in worst.values():
        settings = finer if finer is not None and limited[row] else sim
        groups.setdefault(settings, []).append(row)
    out = {}
    for settings, rows in groups.items():
        batch = variant_batch(variants, np.asarray(rows))
        settings = dataclasses.replace(settings, record=True)
        scene = variants.config.scene
        reference = scene.reference(variants.arm, settings)
        if scene.vehicle is None:
            records = simulate_batch(batch.arm, batch.cases, reference, settings, batch.model_arm)
        else:
            records = simulate_uvms_batch(
                batch.arm, batch.vehicle, batch.cases, reference, variants.station_gains,
                scene.vehicle.loop_config(settings), batch.model_arm,
            )  # fmt: skip
        for i, row in enumerate(rows):
            out[row] = jax.tree.map(lambda x, i=i: np.asarray(x[i]), records.records)
    return out


def write_plots(variants: Variants, table: dict, out_dir: str) -> list[str]:
    """The CDF and sensitivity plots, and worst_errors.png: the worst variant of each
    controller re-run with records, under the settings its figures came from (a run at
    the integration limit: the confirming step), one more compile each.

    Args:
        variants: from `make_variants`.
        table: from `results_table`.
        out_dir: where to write the PNGs.

    Returns:
        The PNG paths.
    """
    from ..io._plots import errors, plot_cdfs, plot_sensitivity

    config = variants.config
    paths = plot_cdfs(table, config.controllers, out_dir)
    paths += plot_sensitivity(table, list(config.params), config.controllers, out_dir)
    worst = worst_runs(table, config.controllers)
    if worst:
        records = _worst_records(variants, table, worst)
        runs = {
            f"case {c}, variant {row // len(config.controllers)}": records[row]
            for c, row in worst.items()
        }
        title = f"sweep {config.name}: worst variant per controller (largest E_t)"
        paths.append(errors(runs, title, os.path.join(out_dir, "worst_errors.png")))
    return paths
