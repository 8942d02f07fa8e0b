"""`jaxarm reproduce`: the paper's five cases, Table 3 with its seed spread, the figures.

Every case runs under several draws of â(0) ~ U[0, 1] (the paper draws it and
gives no seed) in one vmapped batch; Table 3 reports the documented seed's
value and the range over the seeds, and each qualitative claim of the paper is
decided on every seed (the tables and claims in `_tables`). Case 2 also runs under the
literal reading of Eq. (36).
"""

from __future__ import annotations

import glob
import os
import shutil
import tempfile
import time
import types

import jax
import numpy as np

from ..base._budget import check_records, check_reference
from ..control._cases import (
    CASE_NAMES,
    WAVELET_SEED,
    Case,
    TunedGains,
    check_gains_reach,
    gains_for,
    paper_case,
    paper_cases,
)
from ..control._stack import stack
from ..io._store import atomic_write, write_text
from ..physics._arm import paper_arm
from ..sim._batch import simulate_batch
from ..sim._closed_loop import SimConfig
from ..sim._metrics import confirmed, needs_confirmation
from ..sim._path import make_reference
from ..sim._progress import Progress
from ..variants._validate import positive_int
from ._tables import LITERAL, CaseRuns, findings, table_rows, write_tables

# `jaxarm reproduce`'s integration: Bogacki-Shampine with each run's step set by accuracy.
# On the paper's arm the step is held by stability, not by the tolerance (rtol 1e-4 and
# 1e-5 take the same evaluations), and every Table 3 figure agrees with RK4 at 0.0025 s to
# about 2e-5 (`benchmarks/integrators.py`); the budget covers the initial transient of
# case 2 as printed, which needs more than 1024 evaluations in one record interval.
REPRODUCE_INTEGRATION = types.MappingProxyType(
    dict(integrator="bosh3", rtol=1e-4, atol=1e-6, max_evaluations=4096)
)  # read-only: SimConfig keywords, `SimConfig(**REPRODUCE_INTEGRATION)`
RUN_NAMES = {**CASE_NAMES, LITERAL: "global PID-SMC + AWNN, Eq. (36) as printed"}
DEFAULT_SEEDS = 5
# What `reproduce` writes, by exact name (a run replaces those it writes, and touches nothing
# else in the folder).
TABLES = ("table3.csv", "table3.md", "findings.md", "records.npz")
FIGURE_KINDS = ("trajectory", "errors", "force")
STAGING = ".reproduce-"  # the hidden folder a run writes its results into, then moves them
OVERLAYS = ("cases234_errors.png", "cases234_errors_zoom.png")


def run_labels(cases: list[int], literal: bool = True) -> list:
    """The runs of `cases`: each case, and `LITERAL` after case 2 when `literal`."""
    out = []
    for c in cases:
        out.append(c)
        if c == 2 and literal:
            out.append(LITERAL)
    return out


def _case(label, tuned: TunedGains | None, seed: int, dtype) -> Case:
    if label == LITERAL:
        return paper_case(2, dtype=dtype, wavelet_seed=seed, pid_surface="literal",
                          **gains_for(2, tuned))  # fmt: skip
    return paper_cases([label], tuned, dtype=dtype, wavelet_seed=seed)[0]


def run_cases(
    cases: list[int],
    config: SimConfig,
    *,
    tuned: TunedGains | None = None,
    seeds: int = DEFAULT_SEEDS,
    literal: bool = True,
    show_progress: bool = True,
    dtype=None,
) -> CaseRuns:
    """Runs the cases under `seeds` draws of â(0), vmapped: one batch under RK4, one batch
    per run label (its seeds) under an adaptive integrator, where a batch costs its
    stiffest member's steps (case 1 takes about 2.5 times the others' evaluations).

    Args:
        cases: paper cases.
        config: the runs' settings (records on).
        tuned: gains tuned for one controller (see `paper_cases`).
        seeds: how many â(0) seeds, from the documented `WAVELET_SEED` up.
        literal: also run case 2 with Eq. (36) as printed.
        show_progress: a progress line on stderr.
        dtype: float dtype.

    Returns:
        `CaseRuns`.
    """
    positive_int("seeds", seeds)
    check_gains_reach(tuned, cases)
    labels = run_labels(cases, literal)
    check_records(config, len(labels) * seeds)  # before the reference is computed
    arm = paper_arm(dtype=dtype)
    reference = make_reference(arm, config)
    seed_list = tuple(WAVELET_SEED + k for k in range(seeds))
    groups = [[label] for label in labels] if config.adaptive else [labels]
    progress = (
        Progress(
            config.horizon * len(groups), f"cases {','.join(map(str, cases))} x {seeds} seeds", "s"
        )  # fmt: skip
        if show_progress
        else None
    )
    outs = []
    try:
        for g, group in enumerate(groups):  # same shapes: one compile serves every group
            batch = stack([_case(label, tuned, s, dtype) for label in group for s in seed_list])
            update = None
            if progress:
                update = lambda t, g=g: progress.update(g * config.horizon + t)
            outs.append(simulate_batch(arm, batch, reference, config, progress=update))
    finally:
        if progress:
            progress.close()
    out = jax.tree.map(lambda *xs: np.concatenate([np.asarray(x) for x in xs]), *outs)
    runs = [(label, s) for label in labels for s in seed_list]  # the batch's order
    finer = config.confirming()
    if finer is not None:
        out = _confirm(arm, runs, out, finer, tuned, dtype, show_progress)
    n = len(seed_list)
    pick = lambda tree, rows: jax.tree.map(lambda x: np.asarray(x[rows]), tree)
    return CaseRuns(
        records={lab: pick(out.records, i * n) for i, lab in enumerate(labels)},
        metrics={lab: pick(out.metrics, i * n) for i, lab in enumerate(labels)},
        seed_metrics={
            lab: pick(out.metrics, slice(i * n, (i + 1) * n)) for i, lab in enumerate(labels)
        },  # fmt: skip
        seeds=seed_list,
        tuned={lab: bool(gains_for(2 if lab == LITERAL else lab, tuned)) for lab in labels},
    )


def _confirm(arm, runs, out, finer: SimConfig, tuned, dtype, show_progress: bool):
    """`out` with every run a fixed step flagged, diverged or beyond its stability, re-run
    under `finer` (`SimConfig.confirming`), as sweeps and worst-case searches confirm
    theirs: diverged again, it is the system's divergence; if not, it was the
    integrator's (`integration_limit`), with the finer run's figures and records."""
    flagged = np.flatnonzero(needs_confirmation(out.metrics))
    if len(flagged) == 0:
        return out
    batch = stack([_case(runs[i][0], tuned, runs[i][1], dtype) for i in flagged])
    progress = None
    if show_progress:
        label = f"confirming {len(flagged)} run(s) at {finer.step:g} s"
        progress = Progress(finer.horizon, label, "s")
    try:
        again = simulate_batch(arm, batch, make_reference(arm, finer), finer,
                               progress=progress.update if progress else None)  # fmt: skip
    finally:
        if progress:
            progress.close()
    records = jax.tree.map(np.array, out.records)
    for field, finer_values in zip(records, again.records, strict=True):
        field[flagged] = np.asarray(finer_values)
    metrics = confirmed(out.metrics, flagged, jax.tree.map(np.asarray, again.metrics))
    return out._replace(records=records, metrics=metrics)


def output_names() -> tuple[str, ...]:
    """Every file name `reproduce` can write, for any cases."""
    labels = run_labels(list(CASE_NAMES))
    figures = tuple(f"case{label}_{kind}.png" for label in labels for kind in FIGURE_KINDS)
    return TABLES + figures + OVERLAYS


def earlier_outputs(out_dir: str, written) -> list[str]:
    """The files of an earlier `reproduce` in `out_dir` (its exact names) that this run,
    writing `written` (names), leaves as they are: nothing is removed that is not replaced."""
    mine = set(written)
    return [n for n in output_names() if n not in mine and os.path.isfile(os.path.join(out_dir, n))]


def reproduce(
    cases: list[int],
    out_dir: str,
    config: SimConfig,
    *,
    tuned: TunedGains | None = None,
    gains_path: str | None = None,
    seeds: int = DEFAULT_SEEDS,
    literal: bool = True,
    figures: bool = True,
) -> dict:
    """Runs the cases, writes table3.csv, table3.md, findings.md, records.npz and the figures.

    The folder is checked before the run (`check_output_folder`). The results are written
    into a hidden folder inside it and moved into place only once every one is written: an
    interrupted run leaves an earlier run's results as they were, and a file this run does
    not write (another case's figure) is never removed (`earlier`, in the result).

    Returns:
        dict with rows, findings, the written paths, the seconds of simulation, and
        `diverged`: the labels of the runs that diverged on any seed (confirmed at a finer
        step under a fixed step, as sweeps confirm theirs);
        `limited`: the labels of the runs at the integration limit on a seed that did
        not diverge (the step budget ran out, or a fixed step ran beyond its stability
        or diverged where the finer step did not);
        `earlier`: the names of an earlier run's files this run left in the folder.
    """
    from ..io._store import check_output_folder, folder_lock

    positive_int("seeds", seeds)
    check_gains_reach(tuned, cases)
    check_reference(config)  # what will not fit is refused before the folder is touched
    check_records(config, len(run_labels(cases, literal)) * seeds)
    check_output_folder(out_dir)
    with folder_lock(out_dir):  # one writer per folder, as a sweep's
        return _reproduce_into(cases, out_dir, config, tuned, gains_path, seeds, literal,
                               figures)  # fmt: skip


def _reproduce_into(cases, out_dir, config, tuned, gains_path, seeds, literal, figures):
    start = time.perf_counter()
    runs = run_cases(cases, config, tuned=tuned, seeds=seeds, literal=literal)
    elapsed = time.perf_counter() - start
    rows = table_rows(runs, config)
    notes = findings(rows, runs)
    for stale in glob.glob(os.path.join(out_dir, STAGING + "*")):  # of a run killed mid-write:
        shutil.rmtree(stale, ignore_errors=True)  # the lock we hold says none is running
    staging = tempfile.mkdtemp(prefix=STAGING, dir=out_dir)
    try:
        written = _write_results(staging, runs, rows, notes, config, gains_path, figures)
        names = [os.path.basename(p) for p in written]
        for name in names:  # same file system: each move is a rename
            os.replace(os.path.join(staging, name), os.path.join(out_dir, name))
    finally:
        shutil.rmtree(staging, ignore_errors=True)  # this run's own folder
    diverged = [r["case"] for r in rows if r["seeds_diverged"]]  # on any seed
    limited = [r["case"] for r in rows if r["seeds_limited"]]
    return dict(rows=rows, findings=notes, paths=[os.path.join(out_dir, n) for n in names],
                seconds=elapsed, diverged=diverged, limited=limited,
                earlier=earlier_outputs(out_dir, names))  # fmt: skip


def _write_results(folder, runs, rows, notes, config, gains_path, figures) -> list[str]:
    """Every result file of a run into `folder`: the paths."""
    from ..io._plots import case_figures

    csv_path, md_path = write_tables(rows, folder, config, gains_path)
    findings_path = write_text(
        os.path.join(folder, "findings.md"), "\n".join(f"- {n}" for n in notes) + "\n"
    )
    npz = os.path.join(folder, "records.npz")
    arrays = {
        f"case{c}_{k}": v for c, rec in runs.records.items() for k, v in rec._asdict().items()
    }
    atomic_write(npz, lambda f: np.savez_compressed(f, **arrays))
    paths = case_figures(runs.records, RUN_NAMES, folder) if figures else []
    return [csv_path, md_path, findings_path, npz, *paths]
