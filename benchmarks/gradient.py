"""Gradient of a rollout loss against the forward pass; gradient norm against horizon.

    python benchmarks/gradient.py [--horizon 10] [--batches 1,16,64] [--norm-horizons 5,10,20,40]
                                  [--dynamics recursive,autodiff]

The issue asks for 1000 s rollouts; on a 2-core CPU a 1000 s forward pass of one
variant takes about a minute, so the default horizon is shorter: pass --horizon 1000
on a faster machine. Memory is XLA's own account of the compiled gradient
(arguments, outputs and temporaries, `Compiled.memory_analysis()`); the checkpointed
scan keeps one loop state per record, so memory grows linearly with the horizon: the
horizon table gives the slope. `--dynamics` runs the timing rows with each plant, the
package's recursive one and the autodiff oracle, side by side.
"""

from __future__ import annotations

import argparse
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
from _common import machine  # noqa: E402

import jaxarm as ja  # noqa: E402
from jaxarm import _tune  # noqa: E402


def setup(arm, horizon, dynamics="recursive"):
    config = ja.SimConfig(
        horizon=horizon, path_duration=1000.0, record=False, smooth=True, dynamics=dynamics
    )
    return config, ja.make_reference(arm, config)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--horizon", type=float, default=10.0)
    parser.add_argument("--batches", default="1,16,64")
    parser.add_argument("--norm-horizons", default="5,10,20,40")
    parser.add_argument("--dynamics", default="recursive,autodiff")
    args = parser.parse_args()
    arm = ja.paper_arm()
    weights = _tune.LossWeights()
    scale = _tune.LossScale(jnp.asarray(0.01), jnp.asarray(5e4), jnp.asarray(1e5))
    names = [n for n in _tune.TUNABLE_GAINS if n != "eps_r"]
    print(f"machine: {machine()}")
    print(f"float64, horizon {args.horizon:g} s, step 0.01 s, case 4 variants, "
          f"{len(names)} tuned gains, checkpointed outer scan\n")  # fmt: skip
    print("| plant | batch | forward (s) | gradient (s) | gradient / forward "
          "| gradient memory (MiB) |\n|---|---|---|---|---|---|")  # fmt: skip
    gain_scale = _tune.gain_scales(ja.paper_case(4).gains, names)
    raw = _tune.gains_to_raw(ja.paper_case(4).gains, names, gain_scale)
    rows = [(d, int(b)) for d in args.dynamics.split(",") for b in args.batches.split(",")]
    for dynamics, b in rows:
        config, reference = setup(arm, args.horizon, dynamics)
        cases = ja.stack([ja.paper_case(4)] * b)
        loss = lambda r, cases=cases, reference=reference, config=config: _tune.rollout_loss(  # noqa: E731
            r, arm, cases, reference, config, weights, scale, None, gain_scale
        )[0]
        forward = jax.jit(loss).lower(raw).compile()
        grad = jax.jit(jax.grad(loss)).lower(raw).compile()
        mib = compiled_mib(grad)
        jax.block_until_ready(forward(raw))
        jax.block_until_ready(grad(raw))
        tic = time.perf_counter()
        jax.block_until_ready(forward(raw))
        f_s = time.perf_counter() - tic
        tic = time.perf_counter()
        jax.block_until_ready(grad(raw))
        g_s = time.perf_counter() - tic
        print(f"| {dynamics} | {b} | {f_s:.2f} | {g_s:.2f} | {g_s / f_s:.1f} | {mib:.1f} |")
    print(
        "\n| horizon (s) | ‖∇ loss‖ (raw gains) | gradient memory, batch 1 (MiB) |\n|---|---|---|"
    )
    for horizon in [float(x) for x in args.norm_horizons.split(",")]:
        norm, mib = gradient_norm(arm, horizon, names, weights, scale)
        print(f"| {horizon:g} | {norm:.4g} | {mib:.1f} |")


def compiled_mib(compiled) -> float:
    memory = compiled.memory_analysis()
    total = memory.temp_size_in_bytes + memory.argument_size_in_bytes + memory.output_size_in_bytes
    return total / 2**20


def gradient_norm(arm, horizon, names, weights, scale):
    """‖∇ loss‖ of one case-4 rollout over `horizon`, and the compiled gradient's memory."""
    config, reference = setup(arm, horizon)
    cases = ja.stack([ja.paper_case(4)])
    gain_scale = _tune.gain_scales(ja.paper_case(4).gains, names)
    raw = _tune.gains_to_raw(ja.paper_case(4).gains, names, gain_scale)

    def loss(r):
        return _tune.rollout_loss(
            r, arm, cases, reference, config, weights, scale, None, gain_scale
        )[0]

    grad = jax.jit(jax.grad(loss)).lower(raw).compile()
    grads = grad(raw)
    norm = float(jnp.sqrt(sum(jnp.sum(g**2) for g in jax.tree.leaves(grads))))
    return norm, compiled_mib(grad)


if __name__ == "__main__":
    main()
