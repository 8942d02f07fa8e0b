"""The integrators on `jaxarm reproduce`'s batch: Table 3 against RK4 at a quarter step.

For each integrator setting, runs the paper's cases (five â(0) seeds, case 2 under both
readings: 30 runs) as `jaxarm reproduce` does, one vmapped batch or one batch per
controller (`--groups`), and prints the wall time (compile included, and compile apart),
the loop evaluations per run (the batch pays its slowest run's count), and the largest
relative difference of every Table 3 figure from fixed RK4 at `--reference-step`.

    python benchmarks/integrators.py --horizon 100
    python benchmarks/integrators.py --horizon 1000 --only rk4,bosh3 --json out.json

The issue's aim: every figure within 1e-3 relative of RK4 at 0.0025 s, at most 1.5x the
wall time of the default RK4 at 0.01 s.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import jax
import numpy as np

jax.config.update("jax_enable_x64", True)

from _common import machine  # noqa: E402

import jaxarm as ja  # noqa: E402
from jaxarm.paper import run_cases  # noqa: E402
from jaxarm.paper._reproduce import REPRODUCE_INTEGRATION  # noqa: E402

FIELDS = ("e_x", "e_y", "e_z", "e_t", "e_f")
SETTINGS = {
    "reproduce": dict(REPRODUCE_INTEGRATION),  # what `jaxarm reproduce` runs by default
    "rk4": dict(integrator="rk4", step=0.01),
    "rk4-0.005": dict(integrator="rk4", step=0.005),
    "ros2": dict(integrator="ros2", step=0.01),
    "ros2-0.005": dict(integrator="ros2", step=0.005),
    "ros2-0.0025": dict(integrator="ros2", step=0.0025),
    "bosh3": dict(integrator="bosh3"),
    "bosh3-1024": dict(integrator="bosh3", max_evaluations=1024),
    "bosh3-1e-5-1024": dict(integrator="bosh3", rtol=1e-5, atol=1e-7, max_evaluations=1024),
    "bosh3-1e-5": dict(integrator="bosh3", rtol=1e-5, atol=1e-7),
    "bosh3-1e-4": dict(integrator="bosh3", rtol=1e-4, atol=1e-6),
    "bosh3-1e-4-1024": dict(integrator="bosh3", rtol=1e-4, atol=1e-6, max_evaluations=1024),
    "dopri5": dict(integrator="dopri5"),
    "dopri5-1e-5": dict(integrator="dopri5", rtol=1e-5, atol=1e-7),
    "dopri5-1024": dict(integrator="dopri5", max_evaluations=1024),
}


def run(horizon: float, settings: dict, groups: bool):
    config = ja.SimConfig(horizon=horizon, **settings)
    cases = [[1], [2], [3], [4], [5]] if groups else [[1, 2, 3, 4, 5]]
    tic = time.perf_counter()
    out = {}
    for group in cases:
        runs = run_cases(group, config, show_progress=False)
        out.update(runs.seed_metrics)
    wall = time.perf_counter() - tic
    return out, wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--horizon", type=float, default=100.0)
    ap.add_argument("--reference-step", type=float, default=0.0025)
    ap.add_argument(
        "--only",
        default="rk4,bosh3,dopri5",
        help=f"of {','.join(SETTINGS)}; NAME+groups: one batch per controller",
    )
    ap.add_argument("--groups", action="store_true", help="one batch per controller")
    ap.add_argument("--json", help="write the figures here")
    args = ap.parse_args()
    print(machine(), file=sys.stderr)
    cache = f"/tmp/jaxarm-reference-{args.horizon:g}-{args.reference_step:g}.npz"
    if os.path.exists(cache):  # the reference is the costliest run: kept between calls
        saved = np.load(cache, allow_pickle=True)
        reference, ref_wall = saved["metrics"].item(), float(saved["wall"])
    else:
        reference, ref_wall = run(args.horizon, dict(integrator="rk4", step=args.reference_step),
                                  groups=False)  # fmt: skip
        reference = {k: jax.tree.map(np.asarray, m) for k, m in reference.items()}
        np.savez(cache, metrics=np.asarray(reference, dtype=object), wall=ref_wall)
    print(f"reference RK4 {args.reference_step}: {ref_wall:.1f} s", flush=True)
    rows = []
    for name in args.only.split(","):
        grouped = args.groups or name.endswith("+groups")  # "bosh3+groups": by controller
        metrics, wall = run(args.horizon, SETTINGS[name.removesuffix("+groups")], grouped)
        worst, where = 0.0, None
        for label, m in metrics.items():
            for f in FIELDS:
                a = np.asarray(getattr(m, f))
                b = np.asarray(getattr(reference[label], f))
                rel = np.abs(a - b) / np.abs(b)
                print(f"  {name} case {label} {f}: {np.max(rel):.2e}", file=sys.stderr)
                if np.max(rel) > worst:
                    worst, where = float(np.max(rel)), f"case {label} {f}"
        evals = np.concatenate([np.asarray(m.evaluations).ravel() for m in metrics.values()])
        diverged = sum(int(np.sum(m.diverged)) for m in metrics.values())
        limited = sum(int(np.sum(m.integration_limit)) for m in metrics.values())
        per_case = {str(k): int(np.max(m.evaluations)) for k, m in metrics.items()}
        limited_cases = [str(k) for k, m in metrics.items() if np.any(m.integration_limit)]
        row = dict(setting=name, wall_s=wall, worst_rel=worst, worst_at=where,
                   limited_cases=limited_cases, evals_max=int(evals.max()),
                   evals_mean=float(evals.mean()), diverged=diverged, limited=limited,
                   evals_max_per_case=per_case)  # fmt: skip
        rows.append(row)
        print(json.dumps(row), flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(dict(machine=machine(), horizon=args.horizon, groups=args.groups,
                           reference_wall_s=ref_wall, rows=rows), fh, indent=1)  # fmt: skip


if __name__ == "__main__":
    main()
