"""What `reproduce` reports of its runs (`CaseRuns`, by run label: a paper case, or
`LITERAL`, case 2 with Eq. (36) as printed): Table 3's rows, table3.csv and table3.md
beside the paper's values, and the paper's qualitative claims decided on every seed
(findings.md)."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..control._cases import PAPER_TABLE3, WAVELET_SEED
from ..io._report import integration_text, markdown_table
from ..io._store import write_csv, write_text

if TYPE_CHECKING:
    from ..sim._config import SimConfig
    from ..sim._metrics import Records

COLUMNS = ("E_x", "E_y", "E_z", "E_t", "E_f")
FIELDS = ("e_x", "e_y", "e_z", "e_t", "e_f")
LITERAL = "2-literal"  # the run of case 2 with Eq. (36) as printed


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
