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

The floor table: a scan of RK4 steps of case 4's closed loop (smooth, recursive
plant) against a scan that also takes each step's vjp (`jax.vjp`, cotangent ones)
and sums it: what any reverse pass built from the autodiffed step costs at least
(one forward and one vjp per step), with no checkpointing and no stacked residuals.

Times are the best of 5 forward and 3 gradient calls after a warm-up call.
"""

from __future__ import annotations

import argparse
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
from _common import best_of, case4_step, machine  # noqa: E402

import jaxarm as ja  # noqa: E402


def setup(arm, horizon, dynamics="recursive"):
    config = ja.SimConfig(
        horizon=horizon, path_duration=1000.0, record=False, smooth=True, dynamics=dynamics
    )
    return config, ja.make_reference(arm, config)


def case4_loss(arm, batch, reference, config, names, weights, scale):
    """(loss of raw gains, raw gains at Table 2) for `batch` copies of case 4."""
    gains = ja.paper_case(4).gains
    gain_scale = ja.gain_scales(gains, names)
    problem = ja.TuneProblem(arm, ja.stack([ja.paper_case(4)] * batch), reference, None, gain_scale)
    loss = lambda r: ja.rollout_loss(r, problem, config, weights, scale)[0]
    return loss, ja.gains_to_raw(gains, names, gain_scale)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--horizon", type=float, default=10.0)
    parser.add_argument("--batches", default="1,16,64")
    parser.add_argument("--norm-horizons", default="5,10,20,40")
    parser.add_argument("--dynamics", default="recursive,autodiff")
    parser.add_argument("--floor-batches", default="1,16,64")
    args = parser.parse_args()
    arm = ja.paper_arm()
    weights = ja.LossWeights()
    scale = ja.LossScale(jnp.asarray(0.01), jnp.asarray(5e4), jnp.asarray(1e5))
    names = [n for n in ja.TUNABLE_GAINS if n != "eps_r"]
    print(f"machine: {machine()}")
    print(f"float64, horizon {args.horizon:g} s, step 0.01 s, case 4 variants, "
          f"{len(names)} tuned gains, checkpointed outer scan\n")  # fmt: skip
    print("| plant | batch | forward (s) | gradient (s) | gradient / forward "
          "| gradient memory (MiB) | gradient trace / compile (s) |\n"
          "|---|---|---|---|---|---|---|")  # fmt: skip
    rows = [(d, int(b)) for d in args.dynamics.split(",") for b in args.batches.split(",")]
    for dynamics, b in rows:
        config, reference = setup(arm, args.horizon, dynamics)
        loss, raw = case4_loss(arm, b, reference, config, names, weights, scale)
        forward = jax.jit(loss).lower(raw).compile()
        tic = time.perf_counter()
        traced = jax.jit(jax.grad(loss)).trace(raw)
        trace_s = time.perf_counter() - tic
        grad = traced.lower().compile()
        compile_s = time.perf_counter() - tic - trace_s
        mib = compiled_mib(grad)
        f_s, g_s = best_of(forward, raw), best_of(grad, raw, repeat=3)
        print(f"| {dynamics} | {b} | {f_s:.2f} | {g_s:.2f} | {g_s / f_s:.1f} | {mib:.1f} "
              f"| {trace_s:.1f} / {compile_s:.1f} |")  # fmt: skip
    print(
        "\n| horizon (s) | ‖∇ loss‖ (raw gains) | gradient memory, batch 1 (MiB) |\n|---|---|---|"
    )
    for horizon in [float(x) for x in args.norm_horizons.split(",")]:
        norm, mib = gradient_norm(arm, horizon, names, weights, scale)
        print(f"| {horizon:g} | {norm:.4g} | {mib:.1f} |")
    steps = round(args.horizon / 0.01)
    print(f"\nfloor: {steps} RK4 steps, alone and each with its vjp (no checkpoint)\n")
    print("| batch | steps (s) | steps + their vjps (s) | ratio |\n|---|---|---|---|")
    for b in (int(x) for x in args.floor_batches.split(",")):
        plain, with_vjp = step_vjp_floor(arm, b, steps)
        print(f"| {b} | {plain:.2f} | {with_vjp:.2f} | {with_vjp / plain:.1f} |")


def compiled_mib(compiled) -> float:
    memory = compiled.memory_analysis()
    total = memory.temp_size_in_bytes + memory.argument_size_in_bytes + memory.output_size_in_bytes
    return total / 2**20


def gradient_norm(arm, horizon, names, weights, scale):
    """‖∇ loss‖ of one case-4 rollout over `horizon`, and the compiled gradient's memory."""
    config, reference = setup(arm, horizon)
    loss, raw = case4_loss(arm, 1, reference, config, names, weights, scale)

    grad = jax.jit(jax.grad(loss)).lower(raw).compile()
    grads = grad(raw)
    norm = float(jnp.sqrt(sum(jnp.sum(g**2) for g in jax.tree.leaves(grads))))
    return norm, compiled_mib(grad)


def step_vjp_floor(arm, batch, steps):
    """(s, s): best of three runs of `steps` RK4 steps of case 4, and of the same steps
    each followed by its vjp with respect to the case and the state."""
    config = ja.SimConfig(horizon=steps * 0.01, path_duration=1000.0, smooth=True)
    step, case, state = case4_step(arm, config)

    def plain(case, x):
        return jax.lax.scan(lambda y, _: (step(case, y), None), x, None, length=steps)[0]

    def with_vjp(case, x):
        def body(carry, _):
            y, total = carry
            y_next, pull = jax.vjp(step, case, y)
            d_case, _ = pull(jax.tree.map(jnp.ones_like, y_next))
            return (y_next, jax.tree.map(jnp.add, total, d_case)), None

        zero = jax.tree.map(jnp.zeros_like, case)
        return jax.lax.scan(body, (x, zero), None, length=steps)[0]

    cases = ja.stack([case] * batch)
    states = ja.stack([state] * batch)
    best = []
    for f in (plain, with_vjp):
        compiled = jax.jit(jax.vmap(f)).lower(cases, states).compile()
        best.append(best_of(compiled, cases, states, repeat=3))
    return tuple(best)


if __name__ == "__main__":
    main()
