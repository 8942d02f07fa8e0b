"""What `jaxarm tune` reports: the held-out comparison, the loss curve, report.md."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ..io._report import markdown_table
from ..sim._batch import simulate_batch
from ..sim._uvms_loop import simulate_uvms_batch
from ..variants._config import SweepConfig
from ..variants._scene import Scene
from ._config import TuneConfig, deployed_config
from ._station import VehicleGains, value_of
from ._tune import TuneHistory, TuneProblem


def compare_gains(
    problem: TuneProblem, gain_sets: dict, horizon: float, sweep: SweepConfig | None = None
) -> dict:
    """Metrics of the problem's variants under each gain set, as deployed (sat as printed).

    Args:
        problem: the variants (their path is resampled for `horizon`).
        gain_sets: label -> unbatched `Gains` (on a vehicle, `VehicleGains`).
        horizon: rollout length, s.
        sweep: the variants config, for its arm, path, path duration and `[sim]`
            settings (default: the paper's arm and 1000 s scenario, `SimConfig()`'s).

    Returns:
        label -> `Metrics` field -> (variants,) NumPy array.
    """
    scene = Scene() if sweep is None else sweep.scene  # Scene(): the paper's arm and path
    config = deployed_config(horizon, None if sweep is None else sweep.sim)
    reference = scene.reference(scene.arm(problem.reference.q.dtype), config)
    cases = problem.cases
    rows = {}
    for label, gains in gain_sets.items():
        arm_gains = gains.arm if isinstance(gains, VehicleGains) else gains
        batched = jax.tree.map(lambda g, b: jnp.broadcast_to(g, b.shape), arm_gains, cases.gains)
        tuned = cases._replace(gains=batched)
        if scene.vehicle is None:
            m = simulate_batch(problem.arm, tuned, reference, config, problem.model_arm).metrics
        else:
            loop = scene.vehicle.loop_config(config)
            m = simulate_uvms_batch(problem.arm, problem.vehicle, tuned, reference, gains.station,
                                    loop, problem.model_arm).metrics  # fmt: skip
        rows[label] = {k: np.asarray(v) for k, v in m._asdict().items()}
    return rows


def plot_loss(history: TuneHistory, path: str) -> str:
    """loss.png: training and held-out loss per iteration."""
    from ..io._plots import save, subplots

    fig, ax = subplots(figsize=(6, 4))
    steps = range(1, len(history.loss) + 1)
    ax.plot(steps, history.loss, "o-", label="training")
    ax.plot(steps, history.heldout_loss, "s--", label="held-out")
    ax.set_xlabel("iteration")
    ax.set_ylabel("loss (1 = starting gains on the training set)")
    ax.grid(alpha=0.3)
    ax.legend()
    return save(fig, path)


def tune_report(rows: dict, tc: TuneConfig, tuned, start, seconds: float) -> str:
    """report.md: held-out metrics of the starting and the tuned gains.

    Args:
        rows: from `compare_gains` with two gain sets, the start first.
        tc: the tune config.
        tuned, start: the gains (`Gains`, or on a vehicle `VehicleGains`).
        seconds: wall time of the tuning.

    Returns:
        The Markdown text.
    """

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
    ]
    if tc.sweep.scene.vehicle is not None:
        lines[-1:-1] = [
            "On the vehicle of the variants config: the errors are the tool's, in the world; "
            "the station keeper starts from its pole-placement gains (vehicle.bandwidth).",
            "",
        ]
    metrics = ("e_t", "e_f", "peak_torque", "torque_variation")
    lines += markdown_table(
        ("gains", "E_t (m)", "E_f (N)", "peak τ (N m)", "TV(τ) (N m)", "diverged"),
        ([label, *(f"{mean(label, k):.5g}" for k in metrics), int(m["diverged"].sum())]
         for label, m in rows.items()),
    )  # fmt: skip
    (a, b) = list(rows)
    e = 100 * (mean(b, "e_t") / mean(a, "e_t") - 1)
    p = 100 * (mean(b, "peak_torque") / mean(a, "peak_torque") - 1)
    da, db = int(rows[a]["diverged"].sum()), int(rows[b]["diverged"].sum())
    lines += [
        "",
        f"Tuned against Table 2: E_t {e:+.1f} %, peak torque {p:+.1f} %, divergences {da} → {db}.",
        "",
    ]
    lines += markdown_table(
        ("gain", "Table 2", "tuned"),
        ((name, np.round(value_of(name, start), 5).tolist(),
          np.round(value_of(name, tuned), 5).tolist()) for name in tc.gains),
    )  # fmt: skip
    return "\n".join(lines) + "\n"
