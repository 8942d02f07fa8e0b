"""Where a closed-loop step's time goes: a `jax.profiler` trace summed by named scope.

    python benchmarks/profile_step.py [--batches 1,1024] [--horizon 2] [--json PATH]

The closed loop of `benchmarks/closed_loop.py` (plant = controller's model, cases 1-5
interleaved, float64, metrics only) runs once under `jax.profiler.trace`. Every XLA
thunk in the trace is an instruction of the optimised HLO; its metadata names the
`jax.named_scope`s it came from (a fusion is named after its root), so the trace's
time is summed by the innermost scope of the list below that the instruction sits in.

Read it with two caveats. A fusion counts in the scope of its root, so elementwise work
that XLA fuses into its consumer counts there (the link wrenches are computed inside
the fusion that stacks them). At batch 1 the profiler's own cost per thunk dominates
(the profiled call runs many times slower than an unprofiled one): that column
counts small operations more than time.
"""

from __future__ import annotations

import argparse
import collections
import glob
import gzip
import json
import os
import re
import tempfile
import time

import jax

jax.config.update("jax_enable_x64", True)

from _common import closed_loop_batch, machine  # noqa: E402
from _tables import add_json_argument, finish, progress, table  # noqa: E402

import jaxarm as ja  # noqa: E402

# Searched from the innermost out: the first that occurs in an instruction's scope path.
SCOPES = (
    ("plant: link kinematics (outward sweep)", "forward_sweep"),
    ("plant: link wrenches (rigid body, water, gravity)", "link_wrenches"),
    ("plant: joint torques (inward sums)", "backward_sweep"),
    ("plant: composite inertias (M + M_A)", "composite_inertia"),
    ("plant: other", "plant_terms"),
    ("plant: solve for q̈ (Cholesky)", "solve_acceleration"),
    ("controller: surface", "surface"),
    ("controller: law and wavelet network", "control_law"),
    ("controller: adaptive laws", "adaptive_laws"),
    ("set-up: the initial state's inverse kinematics", "inverse_kinematics"),
)
REST = "loop: RK4 combination, metrics, scan bookkeeping"


def scope_of_instructions(hlo_text: str) -> dict[str, str]:
    """HLO instruction name -> the label of its scope in SCOPES (REST if none)."""
    labels = {}
    pattern = re.compile(r"^\s*(?:ROOT )?%?([\w.\-]+) = .*?op_name=\"([^\"]*)\"")
    for line in hlo_text.splitlines():
        match = pattern.match(line)
        if match:
            name, op_name = match.groups()
            labels[name] = next((label for label, key in SCOPES if key in op_name), REST)
    return labels


def thunk_times(trace_dir: str) -> collections.Counter:
    """Total duration (µs) of each named event in the perfetto trace under trace_dir."""
    (path,) = glob.glob(os.path.join(trace_dir, "**", "perfetto_trace.json.gz"), recursive=True)
    with gzip.open(path, "rt") as f:
        events = json.load(f)
    events = events["traceEvents"] if isinstance(events, dict) else events
    totals = collections.Counter()
    for event in events:
        if event.get("ph") == "X" and "dur" in event:
            totals[event["name"]] += float(event["dur"])
    return totals


def profile(arm, batch: int, horizon: float) -> tuple[dict[str, float], float, float]:
    """(µs per variant-step by scope label, wall µs per variant-step, share of the
    trace's thunk time matched to an HLO instruction)."""
    config = ja.SimConfig(horizon=horizon, path_duration=1000.0, record=False)
    run, compiled = closed_loop_batch(arm, batch, config, ja.make_reference(arm, config))
    labels = scope_of_instructions(compiled.as_text())
    jax.block_until_ready(run())  # warm
    variant_steps = batch * round(horizon / config.step)
    with tempfile.TemporaryDirectory() as trace_dir:
        with jax.profiler.trace(trace_dir, create_perfetto_trace=True):
            tic = time.perf_counter()
            jax.block_until_ready(run())
            wall = time.perf_counter() - tic
        totals = thunk_times(trace_dir)
    by_label = collections.Counter()
    matched = 0.0
    for name, duration in totals.items():
        if name in labels:
            by_label[labels[name]] += duration
            matched += duration
    # Thunks nest (a while loop's thunk spans its body's), so only leaf instructions
    # count: drop the loops, whose bodies are counted instruction by instruction.
    loops = {n for n in totals if n in labels and re.match(r"while|conditional|call", n)}
    for name in loops:
        by_label[labels[name]] -= totals[name]
        matched -= totals[name]
    per_step = {label: us / variant_steps for label, us in by_label.items()}
    return per_step, wall * 1e6 / variant_steps, matched / variant_steps


def measure(batches=(1, 1024), horizon=2.0) -> dict:
    batches = [int(b) for b in batches]
    arm = ja.paper_arm()
    results = {}
    for b in batches:
        results[b] = profile(arm, b, horizon)
        progress(f"batch {b}: {results[b][1]:.2f} µs per variant-step under the profiler")
    rows = []
    for b in batches:
        per_step, _, matched = results[b]
        for label in [label for label, _ in SCOPES] + [REST]:
            us = per_step.get(label, 0.0)
            rows.append(dict(scope=label, batch=b, us=us, share=us / matched))
    totals = [dict(batch=b, scoped_us=results[b][2], wall_us=results[b][1]) for b in batches]
    tables = [
        table(
            "scopes", "Where a closed-loop step's time goes",
            f"Microseconds per variant-step of the XLA thunks in each named scope, from one "
            f"`jax.profiler` trace of the closed loop over {horizon:g} s (cases 1-5, plant = "
            "model), and their share of the scoped total; a fusion counts in its root's scope.",
            [("scope", "scope", ""), ("batch", "batch", "d"), ("us", "µs per variant-step", ".2f"),
             ("share", "share", ".0%")],
            rows, key=("scope", "batch"),
        ),
        table(
            "profile_totals", "Profiled totals",
            "The sum of the scoped thunks and the wall time of the profiled call, µs per "
            "variant-step (the profiler's own cost dominates at batch 1).",
            [("batch", "batch", "d"), ("scoped_us", "sum of scoped thunks (µs)", ".2f"),
             ("wall_us", "wall of the profiled call (µs)", ".2f")],
            totals, key=("batch",),
        ),
    ]  # fmt: skip
    return dict(
        benchmark="profile_step",
        settings=dict(batches=batches, horizon=horizon, dtype="float64"),
        machine=machine(),
        summary=f"float64, horizon {horizon:g} s, closed loop of cases 1-5 (plant = model)",
        tables=tables,
        notes=[],
    )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--batches", default="1,1024")
    parser.add_argument("--horizon", type=float, default=2.0)
    add_json_argument(parser)
    args = parser.parse_args()
    finish(measure(args.batches.split(","), args.horizon), args)


if __name__ == "__main__":
    main()
