"""One process with two devices against two processes with one device each, same sweep.

    python benchmarks/processes.py [--variants 32] [--chunk 32] [--horizon 5] [--json PATH]

Runs `jaxarm sweep sweeps/smoke.toml` (the horizon and sizes overridden in a copy of the
config) three ways on this machine and prints a table of wall times from the command's
start to its end, compile included: one process with one device, one process with two
(`--xla_force_host_platform_device_count=2`), and two processes with one device each
joined by `jax.distributed` over localhost. Then the time process 0 takes to write one
chunk file, the serial part that bounds the scaling over many hosts. This process itself
never starts a JAX backend (the sweeps run in child processes).
"""

from __future__ import annotations

import argparse
import os
import re
import socket
import subprocess
import sys
import tempfile
import time

import numpy as np
from _machine import describe_in_subprocess, one_line
from _tables import add_json_argument, finish, progress, table

import jaxarm as ja

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def config_file(folder: str, horizon: float) -> str:
    text = open(os.path.join(ROOT, "sweeps", "smoke.toml")).read()
    text = re.sub(r"horizon = [0-9.]+", f"horizon = {horizon}", text)
    text = text.replace("[sweep]", "[sweep]\nplots = false", 1)
    path = os.path.join(folder, "bench.toml")
    with open(path, "w") as f:
        f.write(text)
    return path


def run(config, out, args, devices, processes) -> float:
    env = dict(os.environ, XLA_FLAGS=f"--xla_force_host_platform_device_count={devices}")
    base = [sys.executable, "-m", "jaxarm", "sweep", config, "--out", out,
            "--variants", str(args.variants), "--chunk", str(args.chunk)]  # fmt: skip
    if processes > 1:
        with socket.socket() as s:
            s.bind(("localhost", 0))
            port = s.getsockname()[1]
        join = ["--coordinator", f"localhost:{port}", "--num-processes", str(processes)]
        commands = [base + join + ["--process-id", str(i)] for i in range(processes)]
    else:
        commands = [base]
    tic = time.perf_counter()
    running = [subprocess.Popen(c, cwd=ROOT, env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True) for c in commands]  # fmt: skip
    for p in running:
        output = p.communicate()[0]
        if p.returncode:
            raise SystemExit(output)
    return time.perf_counter() - tic


LAYOUTS = (("1 process, 1 device", 1, 1), ("1 process, 2 devices", 2, 1),
           ("2 processes, 1 device each", 1, 2))  # fmt: skip


def measure(variants=32, chunk=32, horizon=5.0) -> dict:
    args = argparse.Namespace(variants=variants, chunk=chunk, horizon=horizon)
    runs = 4 * variants
    steps = round(horizon / 0.01)
    rows, tables = [], {}
    with tempfile.TemporaryDirectory() as folder:
        config = config_file(folder, horizon)
        for label, devices, processes in LAYOUTS:
            out = os.path.join(folder, label.replace(" ", "_").replace(",", ""))
            seconds = run(config, out, args, devices, processes)
            tables[label] = ja.io.read_variants_csv(os.path.join(out, "variants.csv"))
            rate = runs * steps / seconds
            rows.append(dict(layout=label, devices=devices, processes=processes,
                             wall_s=seconds, variant_steps_per_s=rate))  # fmt: skip
            progress(f"{label}: {seconds:.1f} s")
        first = tables[LAYOUTS[0][0]]
        worst = max(float(np.nanmax(np.abs(t["E_t"] - first["E_t"]) / first["E_t"]))
                    for t in tables.values())  # fmt: skip
        same = all(np.array_equal(t["diverged"], first["diverged"]) for t in tables.values())
        rng = np.random.default_rng(0)
        metrics = ja.Metrics(*(rng.random(chunk) for _ in ja.Metrics._fields))
        chunk_dir = os.path.join(folder, "write")
        os.makedirs(chunk_dir)
        tic = time.perf_counter()
        for k in range(20):
            rows_k = np.arange(k * chunk, (k + 1) * chunk)
            ja.io.write_chunk(chunk_dir, rows_k, metrics, "0123456789abcdef")
        write_ms = (time.perf_counter() - tic) / 20 * 1e3
    description = (
        f"`jaxarm sweep` of sweeps/smoke.toml over {horizon:g} s ({steps} RK4 steps), {runs} "
        f"runs in chunks of {chunk}, float64, plant and model arms differing: wall time of the "
        "whole command, compile included, per layout."
    )
    return dict(
        benchmark="processes",
        settings=dict(variants=variants, chunk=chunk, horizon=horizon, runs=runs,
                      dtype="float64"),
        machine=one_line(describe_in_subprocess()),
        tables=[
            table(
                "layouts", "One process or two", description,
                [("layout", "layout", ""), ("wall_s", "wall (s)", ".1f"),
                 ("variant_steps_per_s", "variant-steps/s", ",.0f")],
                rows, key=("layout",),
            ),
            table(
                "serial_part", "Agreement and the serial part",
                "The largest relative difference in E_t between the layouts, whether the same "
                "runs diverged in each, and the time process 0 takes to write one chunk file "
                "(fsync'ed).",
                [("largest_e_t_difference", "largest relative E_t difference", ".1e"),
                 ("same_diverged", "same runs diverged", ""),
                 ("chunk_runs", "runs per chunk file", "d"),
                 ("write_ms", "write one chunk file (ms)", ".1f")],
                [dict(largest_e_t_difference=worst, same_diverged=same, chunk_runs=chunk,
                      write_ms=write_ms)],
                key=("chunk_runs",),
            ),
        ],
        notes=[],
    )  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--variants", type=int, default=32)
    parser.add_argument("--chunk", type=int, default=32)
    parser.add_argument("--horizon", type=float, default=5.0)
    add_json_argument(parser)
    args = parser.parse_args()
    finish(measure(args.variants, args.chunk, args.horizon), args)


if __name__ == "__main__":
    main()
