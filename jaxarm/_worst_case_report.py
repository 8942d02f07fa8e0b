"""What `jaxarm worst-case` writes: worst_cases.csv, report.md, search.png, sensitivity.png."""

from __future__ import annotations

import os

import numpy as np

from ._cases import CASE_NAMES
from ._params import PARAMS
from ._report import markdown_table
from ._store import write_csv
from ._worst_case import Search


def _worst(x: np.ndarray) -> str:
    finite = x[np.isfinite(x)]
    diverged = int(np.sum(np.isinf(x)))
    if diverged:
        return f"diverged ({diverged} of {len(x)})"
    return f"{float(np.max(finite)):.5g}" if len(finite) else "-"


def write_worst_cases_csv(path: str, searches: list[Search]) -> str:
    """One row per start and controller: its best point, smoothed and as-printed metric."""
    names = sorted({n for s in searches for n in s.box.names}, key=list(PARAMS).index)
    rows = []
    for s in searches:
        for k in range(len(s.printed)):
            point = dict(zip(s.box.names, s.values[k], strict=True))
            rows.append([s.controller, k, *(point.get(n, float("nan")) for n in names),
                         float(np.max(s.history[:, k])), float(s.printed[k])])  # fmt: skip
    header = ("controller", "start", *names, "metric_smoothed", "metric_printed")
    return write_csv(path, header, rows)


def worst_case_report(searches: list[Search], metric: str, config_name: str) -> str:
    """report.md: per controller, the worst found by gradient and by random search."""
    lines = [
        f"# Worst cases of `{config_name}`: {metric}",
        "",
        "Gradient ascent (Adam on sigmoid coordinates of the box, laws and metrics smoothed) "
        "from K starts drawn as the sweep draws them, against random search over the same box "
        "with the same compute (one gradient counted as its measured cost in forward "
        "rollouts). Every value below is re-evaluated with the laws and metrics as printed; "
        "a run that diverged counts as the worst.",
        "",
    ]
    lines += markdown_table(
        ("case", "gradient: worst", "rollouts", "gradient / forward", "random: worst",
         "random rollouts", "random reaching the gradient's worst"),
        ([f"{s.controller}: {CASE_NAMES[s.controller]}", _worst(s.printed), f"{s.rollouts:.0f}",
          f"{s.gradient_cost:.1f}", _worst(s.random_printed), len(s.random_printed),
          int(np.sum(s.random_printed >= np.max(s.printed)))] for s in searches),
    )  # fmt: skip
    for s in searches:
        k = int(np.argmax(s.printed))
        r = int(np.argmax(s.random_printed))
        lines += ["", f"## case {s.controller}: the worst points", ""]
        lines += markdown_table(
            ("parameter", "low", "high", "gradient's worst", "random's worst",
             "sensitivity (Δmetric over the range)"),
            ((n, f"{lo:.4g}", f"{hi:.4g}", f"{s.values[k, j]:.4g}",
              f"{s.random_values[r, j]:.4g}", f"{s.sensitivity[j]:+.3g}")
             for j, (n, lo, hi) in enumerate(zip(s.box.names, s.box.low, s.box.high,
                                                 strict=True))),
        )  # fmt: skip
    return "\n".join(lines) + "\n"


def plot_search(searches: list[Search], metric: str, out_dir: str) -> list[str]:
    """search.png (metric per iteration and start; random search's running worst against
    rollouts) and sensitivity.png (a tornado chart of the scaled sensitivities)."""
    from ._plots import _save, plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for s in searches:
        steps = np.arange(len(s.history))
        for k in range(s.history.shape[1]):
            label = f"case {s.controller}" if k == 0 else None
            axes[0].plot(steps, s.history[:, k], lw=0.8, label=label)
        finite = np.where(np.isfinite(s.random_printed), s.random_printed, np.nan)
        envelope = np.fmax.accumulate(np.nan_to_num(finite, nan=-np.inf))
        axes[1].plot(np.arange(1, len(envelope) + 1), envelope, lw=1.0,
                     label=f"random, case {s.controller}")  # fmt: skip
        axes[1].axhline(np.max(s.printed[np.isfinite(s.printed)], initial=0.0), ls="--", lw=0.8,
                        color=axes[1].lines[-1].get_color(),
                        label=f"gradient ({s.rollouts:.0f} rollouts)")  # fmt: skip
    axes[0].set_xlabel("iteration")
    axes[0].set_ylabel(f"{metric} (smoothed)")
    axes[0].set_title("gradient ascent, one line per start")
    axes[1].set_xlabel("random rollouts")
    axes[1].set_ylabel(f"worst {metric} so far (as printed, diverged left out)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    paths = [_save(fig, os.path.join(out_dir, "search.png"))]
    fig, axes = plt.subplots(1, len(searches), figsize=(5 * len(searches), 4), squeeze=False)
    for ax, s in zip(axes.flat, searches, strict=True):
        order = np.argsort(np.abs(s.sensitivity))
        ax.barh(np.asarray(s.box.names)[order], s.sensitivity[order])
        ax.set_title(f"case {s.controller}: Δ{metric} over each range")
        ax.grid(alpha=0.3, axis="x")
    paths.append(_save(fig, os.path.join(out_dir, "sensitivity.png")))
    return paths
