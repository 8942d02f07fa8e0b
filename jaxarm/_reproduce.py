"""`jaxarm reproduce`: the paper's five cases, Table 3 and the figures."""

from __future__ import annotations

import os
import time

import jax
import numpy as np

from ._arm import paper_arm
from ._cases import CASE_NAMES, PAPER_TABLE3, Case, paper_cases, stack
from ._closed_loop import SimConfig, simulate_batch
from ._path import make_reference
from ._plots import case_figures
from ._progress import Progress
from ._report import markdown_table
from ._store import write_csv, write_text

COLUMNS = ("E_x", "E_y", "E_z", "E_t", "E_f")


def parse_cases(text: str) -> list[int]:
    """'1,2,5' -> [1, 2, 5], refusing unknown or repeated cases."""
    try:
        cases = [int(c) for c in text.split(",") if c.strip()]
    except ValueError:
        raise ValueError(f"--cases must be a comma-separated list of 1-5, got {text!r}") from None
    bad = [c for c in cases if c not in CASE_NAMES]
    if bad or not cases:
        raise ValueError(f"unknown case(s) {bad or text!r}: the paper has cases 1 to 5")
    if len(set(cases)) != len(cases):
        raise ValueError(f"--cases repeats a case: {text!r}")
    return cases


def run_cases(cases: list[int], config: SimConfig, *, gains=None, show_progress=True, dtype=None):
    """Runs the cases as one vmapped batch; returns (records by case, metrics by case)."""
    arm = paper_arm(dtype=dtype)
    reference = make_reference(arm, config)
    batch: Case = stack(paper_cases(cases, gains, dtype=dtype))
    progress = (
        Progress(config.horizon, f"cases {','.join(map(str, cases))}", "s")
        if show_progress
        else None
    )
    try:
        out = simulate_batch(
            arm, batch, reference, config, progress=progress.update if progress else None
        )
        jax.block_until_ready(out)
    finally:
        if progress:
            progress.close()
    records = {
        c: jax.tree.map(lambda x, i=i: np.asarray(x[i]), out.records) for i, c in enumerate(cases)
    }
    metrics = {
        c: jax.tree.map(lambda x, i=i: np.asarray(x[i]), out.metrics) for i, c in enumerate(cases)
    }
    return records, metrics


def table_rows(metrics: dict) -> list[dict]:
    rows = []
    for case, m in metrics.items():
        rows.append(
            dict(case=case, E_x=float(m.e_x), E_y=float(m.e_y), E_z=float(m.e_z), E_t=float(m.e_t),
                 E_f=float(m.e_f), diverged=bool(m.diverged))
        )  # fmt: skip
    return rows


def write_tables(rows: list[dict], out_dir: str, config: SimConfig) -> tuple[str, str]:
    """table3.csv and table3.md: our E_x .. E_f per case, the .md beside the paper's."""
    csv_path = write_csv(
        os.path.join(out_dir, "table3.csv"),
        ("case",) + COLUMNS,
        ([r["case"]] + [f"{r[c]:.6g}" for c in COLUMNS] for r in rows),
    )
    table = []
    for r in rows:
        paper = PAPER_TABLE3.get(r["case"])
        cells = [f"{r['case']}" + (" (diverged)" if r["diverged"] else "")]
        for i, c in enumerate(COLUMNS):
            ours = r[c]
            if paper is None:
                cells += [f"{ours:.4g}", "-", "-"]
            else:
                cells += [f"{ours:.4g}", f"{paper[i]:.4g}", f"{ours / paper[i]:.2f}"]
        table.append(cells)
    lines = [
        f"Table 3, jaxarm (RK4 step {config.step} s, sampled every {config.record_interval} s, "
        f"{config.horizon:g} s) beside the paper; ratio = ours / paper.",
        "",
        *markdown_table(
            ("case", *(h for c in COLUMNS for h in (f"{c} ours", f"{c} paper", "ratio"))),
            table,
        ),
        "",
        "Units: E_x, E_y, E_z, E_t in m; E_f in N. Case 1 is not in the paper's Table 3.",
    ]
    md_path = write_text(os.path.join(out_dir, "table3.md"), "\n".join(lines) + "\n")
    return csv_path, md_path


def findings(rows: list[dict], records: dict) -> list[str]:
    """The paper's qualitative claims, checked on this run."""
    by = {r["case"]: r for r in rows}
    out = []
    if all(c in by for c in (2, 3, 4)):
        holds = by[2]["E_t"] > by[3]["E_t"] > by[4]["E_t"]
        out.append(f"E_t case 2 > case 3 > case 4: {'holds' if holds else 'does not hold'} "
                   f"({by[2]['E_t']:.4g} / {by[3]['E_t']:.4g} / {by[4]['E_t']:.4g} m)")  # fmt: skip
    if 4 in by and 5 in by:
        rel = abs(by[5]["E_t"] - by[4]["E_t"]) / by[4]["E_t"]
        verdict = "holds" if rel < 0.1 else "does not hold"
        out.append(f"case 5 within 10 % of case 4 in E_t: {verdict} ({100 * rel:.1f} %)")
        verdict = "holds" if by[5]["E_f"] > by[4]["E_f"] else "does not hold"
        out.append(f"E_f case 5 > case 4: {verdict} ({by[5]['E_f']:.4g} vs {by[4]['E_f']:.4g} N)")
    for c in (2, 3, 4, 5):
        if c in by:
            f_rms = float(np.sqrt(np.mean(np.sum(np.asarray(records[c].f_ext) ** 2, axis=1))))
            out.append(f"case {c}: E_f = {by[c]['E_f']:.4g} N against RMS ‖F_ext‖ = {f_rms:.4g} N")
    return out


def reproduce(
    cases: list[int], out_dir: str, config: SimConfig, *, gains=None, figures=True
) -> dict:
    """Runs the cases, writes table3.csv, table3.md, findings.md and the figures.

    Returns:
        dict with rows, findings and the written paths.
    """
    os.makedirs(out_dir, exist_ok=True)
    start = time.perf_counter()
    records, metrics = run_cases(cases, config, gains=gains)
    elapsed = time.perf_counter() - start
    rows = table_rows(metrics)
    csv_path, md_path = write_tables(rows, out_dir, config)
    notes = findings(rows, records)
    write_text(os.path.join(out_dir, "findings.md"), "\n".join(f"- {n}" for n in notes) + "\n")
    npz = os.path.join(out_dir, "records.npz")
    np.savez_compressed(
        npz, **{f"case{c}_{k}": v for c, rec in records.items() for k, v in rec._asdict().items()}
    )
    paths = case_figures(records, CASE_NAMES, out_dir) if figures else []
    return dict(rows=rows, findings=notes, paths=[csv_path, md_path, npz, *paths], seconds=elapsed)


def load_records(path: str) -> dict:
    """Records saved by `reproduce` (records.npz): case -> Records."""
    from ._metrics import Records

    data = np.load(path)
    cases = sorted({int(k.split("_")[0][4:]) for k in data.files})
    return {c: Records(**{f: data[f"case{c}_{f}"] for f in Records._fields}) for c in cases}
