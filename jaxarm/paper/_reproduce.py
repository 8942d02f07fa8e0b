"""`jaxarm reproduce`: the paper's five cases, Table 3 with its seed spread, the figures.

Every case runs under several draws of â(0) ~ U[0, 1] (the paper draws it and
gives no seed) in one vmapped batch; Table 3 reports the documented seed's
value and the range over the seeds, and each qualitative claim of the paper is
decided on every seed. Case 2 also runs under the literal reading of Eq. (36).
"""

from __future__ import annotations

import glob
import os
import shutil
import tempfile
import time
import types
from typing import NamedTuple

import jax
import numpy as np

from ..base._budget import check_records, check_reference
from ..control._cases import (
    CASE_NAMES,
    PAPER_TABLE3,
    WAVELET_SEED,
    Case,
    TunedGains,
    check_gains_reach,
    gains_for,
    paper_case,
    paper_cases,
)
from ..control._stack import stack
from ..io._report import integration_text, markdown_table
from ..io._store import atomic_write, write_csv, write_text
from ..physics._arm import paper_arm
from ..sim._closed_loop import SimConfig, simulate_batch
from ..sim._metrics import Records, confirmed, needs_confirmation
from ..sim._path import make_reference
from ..sim._progress import Progress
from ..variants._validate import positive_int

COLUMNS = ("E_x", "E_y", "E_z", "E_t", "E_f")
FIELDS = ("e_x", "e_y", "e_z", "e_t", "e_f")
LITERAL = "2-literal"  # the run of case 2 with Eq. (36) as printed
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


class CaseRuns(NamedTuple):
    """The runs of `run_cases`, keyed by run label (a paper case, or `LITERAL`).

    Attributes:
        records: label -> `Records` of the documented seed (NumPy).
        metrics: label -> `Metrics` of the documented seed.
        seed_metrics: label -> `Metrics` with a leading axis over the seeds
            (the documented seed first).
        seeds: the wavelet seeds, documented one first.
        tuned: label -> whether it ran with tuned gains.
    """

    records: dict
    metrics: dict
    seed_metrics: dict
    seeds: tuple[int, ...]
    tuned: dict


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
    if config.confirming() is not None:
        out = _confirm(arm, runs, out, config.confirming(), tuned, dtype, show_progress)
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
    metrics = confirmed(jax.tree.map(np.asarray, out.metrics), flagged,
                        jax.tree.map(np.asarray, again.metrics))  # fmt: skip
    return out._replace(records=records, metrics=metrics)


def divergence_time(records: Records, bound: float) -> float | None:
    """The first record time (s) with a NaN/inf or a position error above `bound`."""
    error = np.linalg.norm(np.asarray(records.position) - np.asarray(records.desired), axis=1)
    bad = ~(error <= bound) | ~np.all(np.isfinite(np.asarray(records.tau)), axis=1)
    return float(np.asarray(records.time)[np.argmax(bad)]) if bad.any() else None


def table_rows(runs: CaseRuns, config: SimConfig) -> list[dict]:
    """One row per run: the documented seed's E_x .. E_f, the range over the seeds,
    whether (and when) it diverged, and how many seeds diverged."""
    rows = []
    for label, m in runs.metrics.items():
        spread = runs.seed_metrics[label]
        ok = ~np.asarray(spread.diverged, bool)
        limited = np.asarray(spread.integration_limit, bool) & ok
        row = dict(case=label, diverged=bool(m.diverged), seeds=len(runs.seeds),
                   seeds_diverged=int((~ok).sum()), seeds_limited=int(limited.sum()),
                   tuned=runs.tuned[label],
                   diverged_at=divergence_time(runs.records[label], config.divergence_bound)
                   if bool(m.diverged) else None)  # fmt: skip
        for column, field in zip(COLUMNS, FIELDS, strict=True):
            row[column] = float(getattr(m, field))
            values = np.asarray(getattr(spread, field), float)[ok]
            row[f"{column}_min"] = float(values.min()) if len(values) else float("nan")
            row[f"{column}_max"] = float(values.max()) if len(values) else float("nan")
        rows.append(row)
    return rows


def _confirmation_words(config: SimConfig) -> str:
    finer = config.confirming()
    if finer is None:
        return ""
    return (f"; a run that diverged or ran beyond the step's stability re-run at {finer.step:g} "
            "s: diverged only if it diverges there too, else at the integration limit, with "
            "the finer run's figures")  # fmt: skip


def _label(case) -> str:
    return "2 (literal Eq. 36)" if case == LITERAL else str(case)


def write_tables(rows: list[dict], out_dir: str, config: SimConfig, gains_path=None):
    """table3.csv and table3.md: E_x .. E_f per run (the documented seed) with the range
    over the seeds, and the paper's values and our ratio to them."""
    spread = [f"{c}_{end}" for c in COLUMNS for end in ("min", "max")]
    csv_path = write_csv(
        os.path.join(out_dir, "table3.csv"),
        ("case", *COLUMNS, "diverged", "seeds", "seeds_diverged", *spread, "tuned_gains"),
        ([r["case"], *(f"{r[c]:.6g}" for c in COLUMNS), r["diverged"], r["seeds"],
          r["seeds_diverged"], *(f"{r[c]:.6g}" for c in spread), r["tuned"]] for r in rows),
    )  # fmt: skip
    table = []
    for r in rows:
        paper = PAPER_TABLE3.get(2 if r["case"] == LITERAL else r["case"])
        flag = f" (diverged at {r['diverged_at']:g} s)" if r["diverged"] else ""
        if r["seeds_diverged"] and not r["diverged"]:
            flag = f" ({r['seeds_diverged']} of {r['seeds']} seeds diverged)"
        if r["seeds_limited"]:  # not integrated faithfully: the integrator's figures
            flag += f" ({r['seeds_limited']} of {r['seeds']} seeds at the integration limit)"
        cells = [_label(r["case"]) + (" *" if r["tuned"] else "") + flag]
        for i, c in enumerate(COLUMNS):
            ours = f"{r[c]:.4g}"
            if r["seeds"] > 1:
                ours += f" ({r[c + '_min']:.4g}–{r[c + '_max']:.4g})"
            if paper is None:
                cells += [ours, "-", "-"]
            else:
                cells += [ours, f"{paper[i]:.4g}", f"{r[c] / paper[i]:.2f}"]
        table.append(cells)
    seeds = rows[0]["seeds"] if rows else 1
    lines = [
        f"Table 3, jaxarm ({config.horizon:g} s simulated of a path over "
        f"{config.path_duration or config.horizon:g} s, {integration_text(config)}, sampled every "
        f"{config.record_interval} s{_confirmation_words(config)}) beside the paper; "
        "ratio = ours / paper.",
        "",
        f"Ours: the documented â(0) seed ({WAVELET_SEED}), in brackets the range over "
        f"{seeds} seed(s) that did not diverge.",
        "",
        *markdown_table(
            ("case", *(h for c in COLUMNS for h in (f"{c} ours", f"{c} paper", "ratio"))),
            table,
        ),
        "",
        "Units: E_x, E_y, E_z, E_t in m; E_f in N. Case 1 is not in the paper's Table 3. "
        "Case 2 (literal Eq. 36): the C₂ term as printed, C₂θ_e, not C₂∫θ̇_e (README).",
    ]
    if any(r["tuned"] for r in rows):
        lines.append(f"* tuned gains from {gains_path or 'a gains file'}; the others: Table 2.")
    md_path = write_text(os.path.join(out_dir, "table3.md"), "\n".join(lines) + "\n")
    return csv_path, md_path


def _claim(text: str, holds: np.ndarray, detail: str, evaluated=None) -> str:
    """The verdict over the seeds `evaluated` (default all); the others are named."""
    evaluated = np.ones(len(holds), bool) if evaluated is None else np.asarray(evaluated)
    holds = np.asarray(holds)[evaluated]
    k, n = int(np.sum(holds)), len(holds)
    verdict = "holds" if k == n else "does not hold" if k == 0 else "holds for some seeds"
    left = len(evaluated) - n
    skipped = f"; {left} seed(s) not evaluated: a case diverged there" if left else ""
    return f"{text}: {verdict} ({k} of {n} seeds{skipped}; documented seed: {detail})"


def findings(rows: list[dict], runs: CaseRuns) -> list[str]:
    """The paper's qualitative claims, decided on every seed; a claim that needs a case
    that diverged is not evaluated."""
    by = {r["case"]: r for r in rows}
    spread = {lab: {f: np.asarray(getattr(m, f), float) for f in FIELDS}
              for lab, m in runs.seed_metrics.items()}  # fmt: skip
    out = []

    def blocked(labels) -> str | None:
        """Why a claim on `labels` is not evaluated at all: the documented seed diverged."""
        for lab in labels:
            if by[lab]["diverged"]:
                when = by[lab]["diverged_at"]
                return f"not evaluated: case {_label(lab)} diverged at t = {when:g} s"
        return None

    def evaluated(labels) -> np.ndarray:
        """The seeds on which no case of `labels` diverged."""
        return ~np.any([np.asarray(runs.seed_metrics[lab].diverged, bool) for lab in labels],
                       axis=0)  # fmt: skip

    for two in (2, LITERAL):
        if all(c in by for c in (two, 3, 4)):
            text = f"E_t case {_label(two)} > case 3 > case 4"
            reason = blocked((two, 3, 4))
            if reason:
                out.append(f"{text}: {reason}")
                continue
            e = [spread[c]["e_t"] for c in (two, 3, 4)]
            detail = " / ".join(f"{by[c]['E_t']:.4g}" for c in (two, 3, 4)) + " m"
            out.append(_claim(text, (e[0] > e[1]) & (e[1] > e[2]), detail,
                              evaluated((two, 3, 4))))  # fmt: skip
    if 4 in by and 5 in by:
        reason = blocked((4, 5))
        if reason:
            out.append(f"case 5 against case 4: {reason}")
        else:
            rel = np.abs(spread[5]["e_t"] - spread[4]["e_t"]) / spread[4]["e_t"]
            ok = evaluated((4, 5))
            out.append(_claim("case 5 within 10 % of case 4 in E_t", rel < 0.1,
                              f"{100 * rel[0]:.1f} %", ok))  # fmt: skip
            out.append(_claim("E_f case 5 > case 4", spread[5]["e_f"] > spread[4]["e_f"],
                              f"{by[5]['E_f']:.4g} vs {by[4]['E_f']:.4g} N", ok))  # fmt: skip
    if 2 in by and LITERAL in by and not blocked((2, LITERAL)):
        out.append(
            f"case 2 as read here (C₂∫θ̇_e) and as printed (C₂θ_e): E_t {by[2]['E_t']:.4g} vs "
            f"{by[LITERAL]['E_t']:.4g} m, E_f {by[2]['E_f']:.4g} vs {by[LITERAL]['E_f']:.4g} N"
        )
    for c in (c for c in (2, LITERAL, 3, 4, 5) if c in by):
        reason = blocked((c,))
        if reason:
            out.append(f"case {_label(c)}: {reason}")
        else:
            f_ext = np.asarray(runs.records[c].f_ext)
            f_rms = float(np.sqrt(np.mean(np.sum(f_ext**2, axis=1))))
            out.append(f"case {_label(c)}: E_f = {by[c]['E_f']:.4g} N against RMS ‖F_ext‖ = "
                       f"{f_rms:.4g} N")  # fmt: skip
    return out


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
