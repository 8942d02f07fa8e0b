"""Compile and run time of the closed loop, recursive plant against the autodiff oracle.

    python benchmarks/closed_loop.py [--horizon 20] [--batches 1,5,256,1024]
                                     [--dynamics recursive,autodiff] [--full]
                                     [--long-horizon 1000] [--json PATH]

Case 4's closed loop (plant = controller's model, as in `jaxarm reproduce`; the
cases 1-5 interleaved for batches over 1), float64, RK4 at 0.01 s, metrics only.
Each row: XLA compile time, the best of two runs, and variant-steps per second.
`--full` adds one run of case 4 alone over `--long-horizon` s (1000 by default) with the
recursive plant, wall time from the call to the result, compile included.
"""

from __future__ import annotations

import argparse
import time

import jax

jax.config.update("jax_enable_x64", True)

from _common import closed_loop_batch, machine, peak_memory_mib  # noqa: E402
from _tables import add_json_argument, finish, progress, table  # noqa: E402

import jaxarm as ja  # noqa: E402


def batch_rows(arm, horizon, batches, plants) -> list[dict]:
    steps = round(horizon / 0.01)
    rows = []
    for dynamics in plants:
        config = ja.SimConfig(
            horizon=horizon, path_duration=1000.0, record=False, dynamics=dynamics
        )
        reference = ja.make_reference(arm, config)
        for batch in batches:
            tic = time.perf_counter()
            run, _ = closed_loop_batch(arm, batch, config, reference)
            compile_s = time.perf_counter() - tic
            best = float("inf")
            for _ in range(2):
                tic = time.perf_counter()
                jax.block_until_ready(run())
                best = min(best, time.perf_counter() - tic)
            rows.append(dict(
                plant=dynamics, batch=batch, compile_s=compile_s, run_s=best,
                variant_steps_per_s=batch * steps / best, us_per_step=best / steps * 1e6,
            ))  # fmt: skip
            progress(f"{dynamics}, batch {batch}: {rows[-1]['variant_steps_per_s']:,.0f} "
                     "variant-steps/s")  # fmt: skip
    return rows


def long_run(arm, horizon) -> dict:
    """Case 4 alone over `horizon` s, recursive plant: one call's wall time, compile included."""
    config = ja.SimConfig(horizon=horizon, record=False)
    reference = ja.make_reference(arm, config)
    tic = time.perf_counter()
    out = ja.simulate_batch(arm, ja.stack([ja.paper_case(4)]), reference, config)
    jax.block_until_ready(out)
    return dict(
        case=4, horizon_s=horizon, rk4_steps=round(horizon / config.step),
        wall_s=time.perf_counter() - tic, e_t=float(out.metrics.e_t[0]),
    )  # fmt: skip


def measure(horizon=20.0, batches=(1, 5, 256, 1024), plants=("recursive", "autodiff"),
            full=False, long_horizon=1000.0) -> dict:  # fmt: skip
    arm = ja.paper_arm()
    batches = [int(b) for b in batches]
    steps = round(horizon / 0.01)
    tables = [table(
        "closed_loop", "The closed loop",
        f"Variant-steps per second of jit(vmap(simulate)) over {horizon:g} s ({steps} RK4 "
        "steps), cases 1-5 interleaved (case 4 alone at batch 1), plant = controller's "
        "model, metrics only; XLA compile time and the best of two runs.",
        [("plant", "plant", ""), ("batch", "batch", "d"), ("compile_s", "compile (s)", ".1f"),
         ("run_s", "run (s)", ".2f"), ("variant_steps_per_s", "variant-steps/s", ",.0f"),
         ("us_per_step", "µs per step", ",.0f")],
        batch_rows(arm, horizon, batches, list(plants)), key=("plant", "batch"),
    )]  # fmt: skip
    if full:
        tables.append(table(
            "long_run", "One long run",
            "Case 4 alone with the recursive plant in one `simulate_batch` call: wall time "
            "from the call to the result, compile included.",
            [("case", "case", "d"), ("horizon_s", "horizon (s)", "g"),
             ("rk4_steps", "RK4 steps", ",d"), ("wall_s", "wall incl. compile (s)", ".1f"),
             ("e_t", "E_t (m)", ".5f")],
            [long_run(arm, long_horizon)], key=("case", "horizon_s"),
        ))  # fmt: skip
    return dict(
        benchmark="closed_loop",
        settings=dict(horizon=horizon, batches=batches, plants=list(plants), full=full,
                      long_horizon=long_horizon if full else None, dtype="float64"),
        machine=machine(),
        summary=f"float64, horizon {horizon:g} s ({steps} RK4 steps of 0.01 s), metrics only",
        tables=tables,
        notes=[f"peak memory {peak_memory_mib():.0f} MiB"],
        peak_mib=peak_memory_mib(),
    )  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--horizon", type=float, default=20.0)
    parser.add_argument("--batches", default="1,5,256,1024")
    parser.add_argument("--dynamics", default="recursive,autodiff")
    parser.add_argument("--full", action="store_true")
    parser.add_argument("--long-horizon", type=float, default=1000.0,
                        help="simulated seconds of the --full run")  # fmt: skip
    add_json_argument(parser)
    args = parser.parse_args()
    result = measure(args.horizon, args.batches.split(","), args.dynamics.split(","),
                     args.full, args.long_horizon)  # fmt: skip
    finish(result, args)


if __name__ == "__main__":
    main()
