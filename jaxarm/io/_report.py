"""Reports of many runs: the per-run table, per-controller statistics, Markdown tables.

Statistics are over the runs that did not diverge; diverged runs are counted,
never averaged in.
"""

from __future__ import annotations

import math

import numpy as np

from ..base._enums import VehicleMotion
from ..control._cases import CASE_NAMES, SAME_CONTROLLER
from ..sim._metrics import METRIC_COLUMNS
from ..sim._uvms_metrics import VEHICLE_COLUMNS
from ..variants._variants import Variants, run_values
from ._store import write_csv, write_text

SUMMARY_COLUMNS = ("controller", "name", "metric", "unit", "variants", "diverged",
                   "integration_limit", "median", "p95", "worst")  # fmt: skip


def markdown_table(header, rows) -> list[str]:
    """Lines of a Markdown table: header cells, then one line per row of cells."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]


def fmt(x: float) -> str:
    """4 significant digits; "-" for NaN (no run to take a statistic of)."""
    return "-" if math.isnan(x) else f"{x:.4g}"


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
    for column, field, _ in variants.config.metric_columns:
        table[column] = np.where(blown, np.nan, metrics[field])
    table["diverged"] = metrics["diverged"] | blown
    table["integration_limit"] = np.asarray(metrics["integration_limit"], bool)
    return table


def summarize(table: dict[str, np.ndarray], controllers) -> list[dict]:
    """Per controller and metric: median, 95th percentile and worst over the runs
    that neither diverged nor hit the integration limit, and how many did each (never
    averaged in).

    Args:
        table: from `results_table` (or read back from variants.csv).
        controllers: the paper cases, in order.

    Returns:
        Rows with the `SUMMARY_COLUMNS` (statistics NaN when no run is left: every run
        diverged, or the metric is undefined over the horizon).
    """
    out = []
    for c in controllers:
        mine = table["controller"] == c
        diverged = np.asarray(table["diverged"], bool)[mine]
        limited = np.asarray(table.get("integration_limit", np.zeros_like(mine)), bool)[mine]
        for column, _, unit in columns_of(table):
            x = np.asarray(table[column], float)[mine][~diverged & ~limited]
            x = x[~np.isnan(x)]  # undefined: the metrics after an onset past the horizon
            stats = (
                (float(np.median(x)), float(np.percentile(x, 95)), float(np.max(x)))
                if len(x)
                else (math.nan,) * 3
            )
            out.append(
                dict(controller=int(c), name=CASE_NAMES[int(c)], metric=column, unit=unit,
                     variants=int(mine.sum()), diverged=int(diverged.sum()),
                     integration_limit=int(limited.sum()),
                     median=stats[0], p95=stats[1], worst=stats[2])
            )  # fmt: skip
    return out


def columns_of(table: dict) -> tuple:
    """The metric columns `table` has: every study's, and a vehicle's when it has them."""
    return METRIC_COLUMNS + tuple(c for c in VEHICLE_COLUMNS if c[0] in table)


def worst_runs(table: dict, controllers) -> dict[int, int]:
    """controller -> run index of its largest E_t among the runs that did not diverge."""
    out = {}
    ok = ~np.asarray(table["diverged"], bool)
    for c in controllers:
        mine = np.flatnonzero(ok & (table["controller"] == c))
        if len(mine):
            out[int(c)] = int(mine[np.argmax(np.asarray(table["E_t"])[mine])])
    return out


def write_summary_csv(path: str, summary: list[dict]) -> str:
    return write_csv(path, SUMMARY_COLUMNS, ([row[c] for c in SUMMARY_COLUMNS] for row in summary))


def write_summary_md(path: str, summary: list[dict], variants: Variants) -> str:
    config = variants.config
    sim = config.sim
    varied = ", ".join(n for n, d in config.params.items() if d.dist != "fixed") or "nothing"
    fixed = [
        f"{name} = {d.value:g}"
        + ("" if d.controllers is None else f" (case(s) {', '.join(map(str, d.controllers))})")
        for name, d in config.params.items()
        if d.dist == "fixed"
    ]
    varied += f"; fixed: {', '.join(fixed)}" if fixed else ""
    lines = [
        f"# Sweep `{config.name}`: {config.variants} variants x {len(config.controllers)} "
        f"controllers, seed {variants.seed}",
        "",
        f"{sim.horizon:g} s simulated (path over {sim.path_duration or sim.horizon:g} s), "
        f"{integration_text(sim)}, metrics sampled every {sim.record_interval:g} s; "
        f"diverged: NaN/inf, a position error above {sim.divergence_bound:g} m or a joint "
        f"speed above {sim.speed_bound:g} rad/s{_confirmed(sim)}; integration limit: "
        f"{_limit(sim)} (the integrator's failure, not the system's). Varied: {varied}.",
        "Statistics are over the runs that did neither; those are only counted.",
    ]
    if config.scene.vehicle is not None:
        lines.append(vehicle_text(config.scene.vehicle))
    if variants.gains is not None:
        tuned = [c for c in config.controllers if c in SAME_CONTROLLER[variants.gains.controller]]
        lines.append(
            f"Tuned gains (for case {variants.gains.controller}) in case(s) "
            f"{', '.join(map(str, tuned)) or 'none'}; the others run Table 2."
        )
    for c in config.controllers:
        rows = [r for r in summary if r["controller"] == c]
        lines += [
            "",
            f"## case {c}: {CASE_NAMES[c]} ({rows[0]['variants']} variants, "
            f"{rows[0]['diverged']} diverged, {rows[0]['integration_limit']} at the "
            "integration limit)",
            "",
        ]
        lines += markdown_table(
            ("metric", "unit", "median", "95th percentile", "worst"),
            ((r["metric"], r["unit"], fmt(r["median"]), fmt(r["p95"]), fmt(r["worst"]))
             for r in rows),
        )  # fmt: skip
    return write_text(path, "\n".join(lines) + "\n")


def vehicle_text(vehicle) -> str:
    """What the arm rides on, in words (a `VehicleScene`)."""
    keeping = "keeping station" if vehicle.station_keeping else "its thrusters idle"
    held = vehicle.motion is VehicleMotion.HELD
    motion = "held ideally still" if held else f"free, {keeping}"
    trim = ", trimmed for the arm" if vehicle.trim else ""
    return (
        f"The arm rides on the {vehicle.hull} vehicle{trim} ({motion}; the arm's controller's "
        f"model: {vehicle.arm_model}); the errors are the tool's, in the world. Vehicle "
        "columns: the tool error's largest value, the vehicle's largest offset from its "
        "start and tilt from level, the fraction of records whose thrust allocation saturated."
    )


def _confirmed(sim) -> str:
    return sim.solver.confirmation_words(sim)


def _limit(sim) -> str:
    return sim.solver.limit_words(sim)


def integration_text(sim) -> str:
    """How the runs were integrated, in words."""
    sampled = (
        ""
        if sim.control_period is None
        else (f", the controller sampled every {sim.control_period:g} s (zero-order hold)")
    )
    return sim.solver.describe(sim) + sampled
