"""`jaxarm tune`: the TOML definition, variants from a sweep config, the report."""

from __future__ import annotations

import os
import time
import tomllib
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._arm import paper_arm
from ._cases import Gains
from ._closed_loop import SimConfig, simulate_batch
from ._path import make_reference
from ._tune import TUNABLE_GAINS, LossWeights, TuneHistory, make_optimizer, save_gains, tune


class TuneConfig(NamedTuple):
    """A checked `jaxarm tune` definition (schema: sweeps/tune.toml)."""

    controller: int
    gains: tuple
    iterations: int
    learning_rate: float
    schedule: str
    clip_norm: float
    train_variants: int
    heldout_variants: int
    heldout_seed_offset: int
    horizon: float
    heldout_horizon: float
    variants: str | None
    weights: LossWeights


_KEYS = {
    "controller": int, "gains": list, "iterations": int, "learning_rate": float,
    "schedule": str, "clip_norm": float, "train_variants": int, "heldout_variants": int,
    "heldout_seed_offset": int, "horizon": float, "heldout_horizon": float, "variants": str,
}  # fmt: skip
_DEFAULTS = dict(
    controller=4, gains=[n for n in TUNABLE_GAINS if n != "eps_r"], iterations=15,
    learning_rate=0.05, schedule="cosine", clip_norm=1.0, train_variants=4,
    heldout_variants=8, heldout_seed_offset=1000, horizon=30.0, heldout_horizon=1000.0,
    variants=None,
)  # fmt: skip


def load_tune_config(path: str) -> TuneConfig:
    """Reads and checks a tune TOML file.

    Raises:
        ValueError: naming any unknown key or bad value.
    """
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError) as err:
        raise ValueError(f"{path}: {err}") from None
    if set(data) - {"tune", "loss"} or "tune" not in data:
        raise ValueError(f"{path}: tables must be [tune] and [loss], got {sorted(data)}")
    table, loss = data["tune"], data.get("loss", {})
    for key, value in table.items():
        if key not in _KEYS:
            raise ValueError(f"{path}: unknown key tune.{key}; known: {sorted(_KEYS)}")
        kind = _KEYS[key]
        if not isinstance(value, kind) and not (kind is float and isinstance(value, int)):
            raise ValueError(f"{path}: tune.{key} must be {kind.__name__}, got {value!r}")
    for key, value in loss.items():
        if key not in LossWeights._fields:
            raise ValueError(f"{path}: unknown key loss.{key}; known: {list(LossWeights._fields)}")
        if not isinstance(value, int | float) or value < 0:
            raise ValueError(f"{path}: loss.{key} must be a non-negative number, got {value!r}")
    t = {**_DEFAULTS, **table}
    if t["controller"] not in (1, 2, 3, 4, 5):
        raise ValueError(f"{path}: tune.controller must be a paper case 1-5, got {t['controller']}")
    bad = [g for g in t["gains"] if g not in TUNABLE_GAINS]
    if bad:
        raise ValueError(f"{path}: tune.gains: cannot tune {bad}; tunable: {list(TUNABLE_GAINS)}")
    for key in ("iterations", "train_variants", "heldout_variants"):
        if t[key] < 1:
            raise ValueError(f"{path}: tune.{key} must be >= 1, got {t[key]}")
    for key in ("learning_rate", "clip_norm", "horizon", "heldout_horizon"):
        if not t[key] > 0:
            raise ValueError(f"{path}: tune.{key} must be positive, got {t[key]}")
    if t["schedule"] not in ("constant", "cosine"):
        raise ValueError(
            f"{path}: tune.schedule must be 'constant' or 'cosine', got {t['schedule']!r}"
        )
    if t["variants"] is None:
        raise ValueError(f"{path}: tune.variants must name a sweep config to draw variants from")
    t["variants"] = os.path.join(os.path.dirname(os.path.abspath(path)), t["variants"])
    return TuneConfig(**{**t, "gains": tuple(t["gains"]), "weights": LossWeights(**loss)})


def variant_set(tc: TuneConfig, count: int, seed: int):
    """(plants, cases, model_arm) of `count` variants of the tuned controller."""
    from ._sweep import make_variants, variant_batch
    from ._sweep_config import load_sweep_config

    sweep = load_sweep_config(tc.variants)._replace(controllers=(tc.controller,), variants=count)
    batch = variant_batch(make_variants(sweep, seed), np.arange(count))
    as_jax = lambda t: None if t is None else jax.tree.map(jnp.asarray, t)  # noqa: E731
    return as_jax(batch.arm), as_jax(batch.cases), as_jax(batch.model_arm)


def compare(arms, cases, model_arm, gain_sets: dict, horizon: float) -> dict:
    """Metrics of the variants under each gain set, as deployed (sat as printed)."""
    config = SimConfig(horizon=horizon, path_duration=1000.0, record=False)
    reference = make_reference(paper_arm(), config)
    rows = {}
    for label, gains in gain_sets.items():
        batched = jax.tree.map(lambda g, b: jnp.broadcast_to(g, b.shape), gains, cases.gains)
        m = simulate_batch(
            arms, cases._replace(gains=batched), reference, config, model_arm
        ).metrics
        rows[label] = {k: np.asarray(v) for k, v in m._asdict().items()}
    return rows


def plot_loss(history: TuneHistory, path: str) -> str:
    from ._plots import plt

    fig, ax = plt.subplots(figsize=(6, 4))
    steps = range(1, len(history.loss) + 1)
    ax.plot(steps, history.loss, "o-", label="training")
    ax.plot(steps, history.heldout_loss, "s--", label="held-out")
    ax.set_xlabel("iteration")
    ax.set_ylabel("loss (1 = starting gains on the training set)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def report(rows: dict, tc: TuneConfig, tuned: Gains, start: Gains, seconds: float) -> str:
    """report.md: held-out metrics of the starting and the tuned gains."""

    def mean(label, key):
        m = rows[label]
        ok = ~m["diverged"].astype(bool)
        return float(np.mean(m[key][ok])) if ok.any() else float("nan")

    lines = [
        f"# Tuned gains against Table 2 (controller: case {tc.controller})",
        "",
        f"{tc.iterations} Adam iterations ({tc.schedule} schedule, "
        f"learning rate {tc.learning_rate}, "
        f"gradient clipped to norm {tc.clip_norm}) on {tc.train_variants} variants over "
        f"{tc.horizon:g} s, {seconds:.0f} s of wall time. Held out: {tc.heldout_variants} other "
        f"variants (seed + {tc.heldout_seed_offset}), {tc.heldout_horizon:g} s rollouts, "
        "sat as printed. "
        "Means over the variants that did not diverge.",
        "",
        "| gains | E_t (m) | E_f (N) | peak τ (N m) | TV(τ) (N m) | diverged |",
        "|---|---|---|---|---|---|",
    ]
    for label, m in rows.items():
        cells = [f"{mean(label, k):.5g}" for k in ("e_t", "e_f", "peak_torque", "torque_variation")]
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {int(m['diverged'].sum())} |")
    (a, b) = list(rows)
    e = 100 * (mean(b, "e_t") / mean(a, "e_t") - 1)
    p = 100 * (mean(b, "peak_torque") / mean(a, "peak_torque") - 1)
    da, db = int(rows[a]["diverged"].sum()), int(rows[b]["diverged"].sum())
    goal = e <= -20 and p <= 10 and db <= da
    lines += [
        "",
        f"E_t {e:+.1f} % (goal ≤ -20 %), peak torque {p:+.1f} % (goal ≤ +10 %), divergences "
        f"{da} → {db}: goal {'reached' if goal else 'not reached'}.",
        "",
        "| gain | Table 2 | tuned |",
        "|---|---|---|",
    ]
    for name in tc.gains:
        before = np.round(np.asarray(getattr(start, name)), 5).tolist()
        after = np.round(np.asarray(getattr(tuned, name)), 5).tolist()
        lines.append(f"| {name} | {before} | {after} |")
    return "\n".join(lines) + "\n"


def main(args) -> int:
    """`jaxarm tune CONFIG [--iterations K] [--seed S] [--out DIR]`."""
    tc = load_tune_config(args.config)
    if args.iterations is not None:
        if args.iterations < 1:
            raise ValueError(f"--iterations must be >= 1, got {args.iterations}")
        tc = tc._replace(iterations=args.iterations)
    os.makedirs(args.out, exist_ok=True)
    arms, train, model_arm = variant_set(tc, tc.train_variants, args.seed)
    held_arms, held, _ = variant_set(tc, tc.heldout_variants, args.seed + tc.heldout_seed_offset)
    config = SimConfig(horizon=tc.horizon, path_duration=1000.0, record=False, smooth=True)
    reference = make_reference(paper_arm(), config)
    optimizer = make_optimizer(tc.learning_rate, tc.iterations, tc.schedule, tc.clip_norm)
    tic = time.perf_counter()
    tuned, history = tune(
        arms, train, held, reference, config, tc.gains, iterations=tc.iterations,
        optimizer=optimizer, weights=tc.weights, heldout_arm=held_arms, model_arm=model_arm,
        log=lambda line: print(line, flush=True),
    )  # fmt: skip
    seconds = time.perf_counter() - tic
    start = jax.tree.map(lambda x: x[0], train.gains)
    save_gains(os.path.join(args.out, "gains.json"), tuned, tc.controller, tc.gains)
    plot_loss(history, os.path.join(args.out, "loss.png"))
    print(
        f"held-out comparison: {tc.heldout_variants} variants, {tc.heldout_horizon:g} s", flush=True
    )
    rows = compare(
        held_arms, held, model_arm, {"Table 2": start, "tuned": tuned}, tc.heldout_horizon
    )
    text = report(rows, tc, tuned, start, seconds)
    with open(os.path.join(args.out, "report.md"), "w") as f:
        f.write(text)
    print(text)
    return 0
