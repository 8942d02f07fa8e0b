"""One process with two devices against two processes with one device each, same sweep.

    python benchmarks/processes.py [--variants 32] [--chunk 32] [--horizon 5]

Runs `jaxarm sweep sweeps/smoke.toml` (the horizon and sizes overridden in a copy of the
config) three ways on this machine and prints a table of wall times from the command's
start to its end, compile included: one process with one device, one process with two
(`--xla_force_host_platform_device_count=2`), and two processes with one device each
joined by `jax.distributed` over localhost. Then the time process 0 takes to write one
chunk file, the serial part that bounds the scaling over many hosts.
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

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402
from _common import machine  # noqa: E402

import jaxarm as ja  # noqa: E402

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
    base = [sys.executable, "-m", "jaxarm._cli", "sweep", config, "--out", out,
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


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--variants", type=int, default=32)
    parser.add_argument("--chunk", type=int, default=32)
    parser.add_argument("--horizon", type=float, default=5.0)
    args = parser.parse_args()
    print(f"machine: {machine()}")
    runs = 4 * args.variants
    steps = round(args.horizon / 0.01)
    print(f"sweeps/smoke.toml over {args.horizon:g} s ({steps} RK4 steps), {runs} runs in chunks "
          f"of {args.chunk}, float64, plant and model arms differ; wall time of the whole "
          "command, compile included\n")  # fmt: skip
    print("| layout | wall (s) | variant-steps/s |\n|---|---|---|")
    with tempfile.TemporaryDirectory() as folder:
        config = config_file(folder, args.horizon)
        tables = {}
        for label, devices, processes in (("1 process, 1 device", 1, 1),
                                          ("1 process, 2 devices", 2, 1),
                                          ("2 processes, 1 device each", 1, 2)):  # fmt: skip
            out = os.path.join(folder, label.replace(" ", "_").replace(",", ""))
            seconds = run(config, out, args, devices, processes)
            tables[label] = ja.read_variants_csv(os.path.join(out, "variants.csv"))
            print(f"| {label} | {seconds:.1f} | {runs * steps / seconds:,.0f} |", flush=True)
        first = tables["1 process, 1 device"]
        worst = max(float(np.nanmax(np.abs(t["E_t"] - first["E_t"]) / first["E_t"]))
                    for t in tables.values())  # fmt: skip
        same = all(np.array_equal(t["diverged"], first["diverged"]) for t in tables.values())
        print(f"\nlargest relative E_t difference between the layouts: {worst:.1e} "
              f"(the same runs diverged in each: {same})")  # fmt: skip
        metrics = ja.Metrics(*(np.random.default_rng(0).random(args.chunk) for _ in range(10)))
        chunk_dir = os.path.join(folder, "write")
        os.makedirs(chunk_dir)
        tic = time.perf_counter()
        for k in range(20):
            rows = np.arange(k * args.chunk, (k + 1) * args.chunk)
            ja.write_chunk(chunk_dir, rows, metrics, "0123456789abcdef")
        print(f"writing one chunk file of {args.chunk} runs (process 0, fsync'ed): "
              f"{(time.perf_counter() - tic) / 20 * 1e3:.1f} ms")  # fmt: skip


if __name__ == "__main__":
    main()
