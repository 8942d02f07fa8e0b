"""Compile and run time of the closed loop, recursive plant against the autodiff oracle.

    python benchmarks/closed_loop.py [--horizon 20] [--batches 1,5,256,1024]
                                     [--dynamics recursive,autodiff] [--full]

Case 4's closed loop (plant = controller's model, as in `jaxarm reproduce`; the
cases 1-5 interleaved for batches over 1), float64, RK4 at 0.01 s, metrics only.
Each row: XLA compile time, the best of two runs, and variant-steps per second.
`--full` adds one 1000 s run of case 4 alone with the recursive plant, wall time
from the call to the result, compile included.
"""

from __future__ import annotations

import argparse
import time

import jax

jax.config.update("jax_enable_x64", True)

from _common import closed_loop_batch, machine, peak_memory_mib  # noqa: E402

import jaxarm as ja  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--horizon", type=float, default=20.0)
    parser.add_argument("--batches", default="1,5,256,1024")
    parser.add_argument("--dynamics", default="recursive,autodiff")
    parser.add_argument("--full", action="store_true")
    args = parser.parse_args()
    arm = ja.paper_arm()
    print(f"machine: {machine()}")
    steps = round(args.horizon / 0.01)
    print(f"float64, horizon {args.horizon:g} s ({steps} RK4 steps of 0.01 s), metrics only\n")
    print("| plant | batch | compile (s) | run (s) | variant-steps/s | µs per step |")
    print("|---|---|---|---|---|---|")
    for dynamics in args.dynamics.split(","):
        config = ja.SimConfig(
            horizon=args.horizon, path_duration=1000.0, record=False, dynamics=dynamics
        )
        reference = ja.make_reference(arm, config)
        for batch in (int(b) for b in args.batches.split(",")):
            tic = time.perf_counter()
            run, _ = closed_loop_batch(arm, batch, config, reference)
            compile_s = time.perf_counter() - tic
            best = float("inf")
            for _ in range(2):
                tic = time.perf_counter()
                jax.block_until_ready(run())
                best = min(best, time.perf_counter() - tic)
            rate = batch * steps / best
            print(f"| {dynamics} | {batch} | {compile_s:.1f} | {best:.2f} | {rate:,.0f} | "
                  f"{best / steps * 1e6:.0f} |", flush=True)  # fmt: skip
    if args.full:
        config = ja.SimConfig(horizon=1000.0, record=False)
        reference = ja.make_reference(arm, config)
        tic = time.perf_counter()
        out = ja.simulate_batch(arm, ja.stack([ja.paper_case(4)]), reference, config)
        jax.block_until_ready(out)
        print(f"\ncase 4 over 1000 s, recursive plant, one call: {time.perf_counter() - tic:.1f} s "
              f"wall including compile (E_t {float(out.metrics.e_t[0]):.5f} m)")  # fmt: skip
    print(f"\npeak memory {peak_memory_mib():.0f} MiB")


if __name__ == "__main__":
    main()
