"""Case 4 under a sampled-data controller at 1 kHz, 200 Hz and 100 Hz against continuous.

The plant integrates with RK4 at 0.001 s in every run (so only the controller's timing
differs); the first 100 s of the paper's scenario (the disturbance switches on at 50 s).
Writes a markdown table to stdout, and to `--out` when given.

    python benchmarks/sampled_control.py --out docs/figures/sampled_control.md
"""

from __future__ import annotations

import argparse
import time

import jax

jax.config.update("jax_enable_x64", True)

import jaxarm as ja  # noqa: E402

RATES = (None, 1000.0, 200.0, 100.0)  # Hz; None: continuous


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--horizon", type=float, default=100.0)
    ap.add_argument("--step", type=float, default=0.001)
    ap.add_argument("--out")
    args = ap.parse_args()
    arm = ja.paper_arm()
    cases = ja.stack([ja.paper_case(4)])
    rows = []
    for rate in RATES:
        period = None if rate is None else 1.0 / rate
        config = ja.SimConfig(horizon=args.horizon, step=args.step, control_period=period,
                              record=False)  # fmt: skip
        tic = time.perf_counter()
        m = ja.simulate_batch(arm, cases, ja.make_reference(arm, config), config).metrics
        m = jax.tree.map(lambda x: float(x[0]), m)
        label = "continuous" if rate is None else f"{rate:g} Hz (T = {period * 1e3:g} ms)"
        if m.diverged:
            cells = [label, "diverged", "-", "-", "-", "-"]
        else:
            figures = (m.e_t * 1e3, m.max_error_after_onset * 1e3, m.e_f, m.peak_torque,
                       m.torque_variation)  # fmt: skip
            cells = [label, *(f"{x:.4g}" for x in figures)]
        rows.append(cells)
        print(f"{label}: {time.perf_counter() - tic:.1f} s", flush=True)
    header = ("controller timing", "E_t (mm)", "max error after onset (mm)", "E_f (N)",
              "peak τ (N m)", "TV(τ)")  # fmt: skip
    lines = [
        f"Case 4, {args.horizon:g} s of the paper's scenario (path over 1000 s, disturbance "
        f"from 50 s), plant integrated by RK4 at {args.step:g} s in every run; written by "
        "`python benchmarks/sampled_control.py`.",
        "",
        "| " + " | ".join(header) + " |",
        "|" + "---|" * len(header),
    ] + ["| " + " | ".join(r) + " |" for r in rows]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(text)


if __name__ == "__main__":
    main()
