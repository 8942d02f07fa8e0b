"""Compile and run time of the closed loop: one case, and the five cases batched.

python benchmarks/closed_loop.py [--horizon 1000] [--step 0.01]
"""

from __future__ import annotations

import argparse
import time

import jax

jax.config.update("jax_enable_x64", True)

from _common import machine, peak_memory_mib  # noqa: E402

import jaxarm as ja  # noqa: E402


def timed(fn, *args):
    tic = time.perf_counter()
    jax.block_until_ready(fn(*args))
    first = time.perf_counter() - tic
    tic = time.perf_counter()
    jax.block_until_ready(fn(*args))
    return first - (time.perf_counter() - tic), time.perf_counter() - tic


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--horizon", type=float, default=1000.0)
    parser.add_argument("--step", type=float, default=0.01)
    args = parser.parse_args()
    arm = ja.paper_arm()
    config = ja.SimConfig(horizon=args.horizon, step=args.step, path_duration=1000.0)
    tic = time.perf_counter()
    reference = ja.make_reference(arm, config)
    ref_seconds = time.perf_counter() - tic
    steps = round(args.horizon / args.step)
    print(f"machine: {machine()}")
    print(f"float64, horizon {args.horizon:g} s, RK4 step {args.step} s ({steps} steps), "
          f"records every {config.record_interval} s; "
          f"reference (IK) {ref_seconds:.1f} s\n")  # fmt: skip
    print("| run | compile (s) | run (s) | µs per step | µs per case-step |\n|---|---|---|---|---|")
    single = jax.jit(ja.simulate, static_argnums=3)
    compile_s, run_s = timed(single, arm, ja.paper_case(4), reference, config)
    print(f"| case 4 alone | {compile_s:.1f} | {run_s:.2f} | {run_s / steps * 1e6:.0f} | "
          f"{run_s / steps * 1e6:.0f} |")  # fmt: skip
    cases = ja.stack([ja.paper_case(k) for k in (1, 2, 3, 4, 5)])
    compile_s, run_s = timed(ja.simulate_batch, arm, cases, reference, config)
    print(f"| cases 1-5 batched | {compile_s:.1f} | {run_s:.2f} | {run_s / steps * 1e6:.0f} | "
          f"{run_s / steps / 5 * 1e6:.0f} |")  # fmt: skip
    print(f"\npeak memory {peak_memory_mib():.0f} MiB")


if __name__ == "__main__":
    main()
