"""What `jaxarm worst-case` writes: worst_cases.csv, report.md, search.png, sensitivity.png
and the worst case's traces."""

from __future__ import annotations

import os

import numpy as np

from ..control._cases import CASE_NAMES
from ..io._report import markdown_table
from ..io._store import write_csv
from ..variants._params import PARAMS
from ._search import Search


def _worst(x: np.ndarray) -> str:
    finite = x[np.isfinite(x)]
    diverged = int(np.sum(np.isinf(x)))
    if diverged:
        return f"diverged ({diverged} of {len(x)})"
    return f"{float(np.max(finite)):.5g}" if len(finite) else "-"


def monte_carlo_correlation(search: Search) -> np.ndarray:
    """(P,) Spearman's ρ between each parameter and the metric over the random search's
    points (the diverged left out), ties at their average rank: the Monte-Carlo ranking
    beside the gradient's. A parameter held fixed has ρ = 0; a metric that is constant
    over the points ranks nothing: every ρ is NaN."""
    keep = np.isfinite(search.random_printed)
    values, metric = search.random_values[keep], search.random_printed[keep]
    if len(metric) < 2 or np.ptp(metric) == 0:
        return np.full(search.random_values.shape[1], np.nan)
    x, y = average_ranks(values), average_ranks(metric[:, None])[:, 0]
    x, y = x - x.mean(axis=0), y - y.mean()
    norm = np.sqrt(np.sum(x**2, axis=0) * np.sum(y**2))
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = np.sum(x * y[:, None], axis=0) / norm
    held = np.ptp(values, axis=0) == 0
    return np.where(np.isfinite(rho) & ~held, rho, 0.0)


def average_ranks(x: np.ndarray) -> np.ndarray:
    """Ranks (0-based) of each column of (N, P) x, tied values at their average rank."""
    out = np.empty(x.shape, float)
    for j in range(x.shape[1]):
        order = np.argsort(x[:, j], kind="stable")
        _, first, counts = np.unique(x[order, j], return_index=True, return_counts=True)
        out[order, j] = np.repeat(first + (counts - 1) / 2, counts)
    return out


def _ranks(x: np.ndarray) -> np.ndarray:
    """1 for the largest |x|."""
    return np.argsort(np.argsort(-np.abs(x))) + 1


def agreement(search: Search, top: int = 3) -> str:
    """Where the gradient's ranking and the Monte-Carlo one agree, in a sentence."""
    names = np.asarray(search.box.names)
    top = min(top, len(names))
    by_gradient = names[np.argsort(-np.abs(search.sensitivity))][:top]
    rho = monte_carlo_correlation(search)
    if np.isnan(rho).all():
        return (f"Top {top} by gradient: {', '.join(by_gradient)}; no Monte-Carlo ranking "
                "(the metric is the same at every random point that did not diverge).")  # fmt: skip
    by_mc = names[np.argsort(-np.abs(rho))][:top]
    both = [n for n in by_gradient if n in by_mc]
    return (
        f"Top {top} by gradient: {', '.join(by_gradient)}; by Monte Carlo: "
        f"{', '.join(by_mc)}; in both: {', '.join(both) if both else 'none'}."
    )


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
        "with the same compute (one gradient counted as its cost in forward rollouts, measured "
        'or as given: the column "gradient / forward"). Every value below is re-evaluated '
        "with the laws and metrics as printed; "
        "a run that diverged counts as the worst. A fixed step's divergence, and a run "
        "beyond the step's stability (numerical chattering), is re-run at a quarter of the "
        'step: "diverged" counts the runs that diverge there (the system\'s), '
        '"integration limit" those that do not (the integrator\'s: they take the quarter '
        "step's value).",
        "",
    ]
    lines += markdown_table(
        ("case", "gradient: worst", "rollouts", "gradient / forward", "random: worst",
         "random rollouts", "random reaching the gradient's worst",
         "diverged (gradient / random)", "integration limit (gradient / random)"),
        ([f"{s.controller}: {CASE_NAMES[s.controller]}", _worst(s.printed), f"{s.rollouts:.0f}",
          f"{s.gradient_cost:.1f}", _worst(s.random_printed), len(s.random_printed),
          int(np.sum(s.random_printed >= np.max(s.printed))),
          f"{int(np.isinf(s.printed).sum())} / {int(np.isinf(s.random_printed).sum())}",
          f"{int(s.printed_limit.sum())} / {int(s.random_limit.sum())}"] for s in searches),
    )  # fmt: skip
    for s in searches:
        k = int(np.argmax(s.printed))
        r = int(np.argmax(s.random_printed))
        rho = monte_carlo_correlation(s)
        grad_rank = _ranks(s.sensitivity)
        mc_rank = _ranks(rho) if np.isfinite(rho).all() else ["-"] * len(rho)
        rho_text = ["-" if np.isnan(v) else f"{v:+.2f}" for v in rho]
        lines += ["", f"## case {s.controller}: the worst points", ""]
        lines += markdown_table(
            ("parameter", "low", "high", "gradient's worst", "random's worst",
             "sensitivity (Δmetric over the range)", "rank", "Monte-Carlo ρ", "rank"),
            ((n, f"{lo:.4g}", f"{hi:.4g}", f"{s.values[k, j]:.4g}",
              f"{s.random_values[r, j]:.4g}", f"{s.sensitivity[j]:+.3g}", grad_rank[j],
              rho_text[j], mc_rank[j])
             for j, (n, lo, hi) in enumerate(zip(s.box.names, s.box.low, s.box.high,
                                                 strict=True))),
        )  # fmt: skip
        note = (" The sensitivity is one gradient at the box's centre (smoothed); ρ is "
                "Spearman's rank correlation over the random search's points.")  # fmt: skip
        lines += ["", agreement(s) + note]
    return "\n".join(lines) + "\n"


def plot_search(searches: list[Search], metric: str, out_dir: str) -> list[str]:
    """search.png (metric per iteration and start; random search's running worst against
    rollouts) and sensitivity.png (a tornado chart of the scaled sensitivities, over the
    Monte-Carlo ranking: Spearman's ρ over the random search's points, same order)."""
    from ..io._plots import save, subplots

    fig, axes = subplots(1, 2, figsize=(11, 4))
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
    paths = [save(fig, os.path.join(out_dir, "search.png"))]
    fig, axes = subplots(2, len(searches), figsize=(6 * len(searches), 7), squeeze=False)
    for col, s in enumerate(searches):
        order = np.argsort(np.abs(s.sensitivity))
        names = np.asarray(s.box.names)[order]
        axes[0, col].barh(names, s.sensitivity[order])
        axes[0, col].set_title(
            f"case {s.controller}: gradient, Δmetric over each range", fontsize=10
        )
        axes[1, col].barh(names, monte_carlo_correlation(s)[order], color="tab:orange")
        axes[1, col].set_title(f"case {s.controller}: Monte Carlo, Spearman ρ", fontsize=10)
        axes[1, col].set_xlim(-1, 1)
        for ax in axes[:, col]:
            ax.grid(alpha=0.3, axis="x")
    fig.suptitle(metric)
    paths.append(save(fig, os.path.join(out_dir, "sensitivity.png")))
    return paths


def plot_worst_traces(problem, search: Search, out_dir: str) -> list[str]:
    """case{C}_worst_errors.png and case{C}_worst_torques.png: the worst point found that
    did not diverge (by either method), rerun with records as printed, beside the box's
    centre (nominal) run."""
    from ..io._plots import errors, torques

    candidates = np.concatenate([search.values, search.random_values])
    metric = np.concatenate([search.printed, search.random_printed])
    finite = np.isfinite(metric)
    if not finite.any():
        return []
    worst = int(np.argmax(np.where(finite, metric, -np.inf)))
    method = "gradient" if worst < len(search.values) else "random search"
    # Each of the K slots runs its own start's draws of the parameters outside the box
    # (choice, grid), so the worst point is rerun in the slot that found it.
    starts = len(problem.drawn)
    slot = worst % starts
    values = np.array(problem.drawn, float)
    values[slot] = candidates[worst]
    centre = (slot + 1) % starts
    if starts > 1:
        values[centre] = problem.box.centre()
    records = problem.records(values)
    take = lambda k: type(records)(*(np.asarray(x)[k] for x in records))
    runs = {f"worst ({method}): {metric[worst]:.4g}": take(slot)}
    if starts > 1:
        runs[f"box centre (start {centre}'s draws)"] = take(centre)
    c = search.controller
    title = f"case {c}: {CASE_NAMES[c]}, the worst case found"
    return [
        errors(runs, title, os.path.join(out_dir, f"case{c}_worst_errors.png")),
        torques(runs, title, os.path.join(out_dir, f"case{c}_worst_torques.png")),
    ]
