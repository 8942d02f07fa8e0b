"""A command's first run against its second: what JAX's persistent compile cache saves.

    python benchmarks/cache.py [--commands smoke-sweep,reproduce-20,case4-256] [--json PATH]

Each command runs twice, each time in a new process writing into a new output folder, with
the compile cache in a new, empty folder (`JAXARM_COMPILE_CACHE`): the first run compiles
every program and writes it there, the second loads it. Per run: the wall time of the whole
command (imports, checks, compiles, integration, writing), the seconds its programs took to
compile or load (the command's last line, `programs: N compiled in X s, M loaded from the
compile cache in Y s`, which sums every program), and how many programs each. `case4-256`
is a 256-variant sweep of case 4 over 10 s (benchmarks/case4-256.toml). `main` is `jaxarm
reproduce` as the README runs it (1000 s, several minutes a run on 2 cores).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time

from _common import machine
from _tables import add_json_argument, finish, progress, table

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
COMMANDS = {
    "smoke-sweep": ["sweep", "sweeps/smoke.toml"],
    "reproduce-20": ["reproduce", "--horizon", "20"],
    "case4-256": ["sweep", "benchmarks/case4-256.toml"],
    "main": ["reproduce"],
}
# The CLI's last line on stderr sums every program it compiled or loaded.
_SUMMARY = re.compile(
    r"^programs: (\d+) compiled in ([\d.]+) s, (\d+) loaded from the compile cache in ([\d.]+) s$",
    re.M,
)


def run_once(argv: list[str], out: str, cache: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
    env["JAXARM_COMPILE_CACHE"] = cache
    command = [sys.executable, "-m", "jaxarm", *argv, "--out", out]
    tic = time.perf_counter()
    proc = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - tic
    if proc.returncode not in (0, 3):  # 3: reproduce wrote its results, a case diverged
        raise SystemExit(f"{' '.join(argv)} failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    (summary,) = _SUMMARY.findall(proc.stderr)
    compiled, compile_s, loaded, load_s = summary
    return dict(wall_s=wall, compile_s=float(compile_s), compiled=int(compiled),
                load_s=float(load_s), loaded=int(loaded))  # fmt: skip


def measure(commands=("smoke-sweep", "reproduce-20", "case4-256")) -> dict:
    rows = []
    for name in commands:
        argv = COMMANDS[name]
        with tempfile.TemporaryDirectory() as folder:
            cache = os.path.join(folder, "cache")
            first = run_once(argv, os.path.join(folder, "first"), cache)
            second = run_once(argv, os.path.join(folder, "second"), cache)
        ratio = (second["compile_s"] + second["load_s"]) / first["compile_s"]
        rows.append(dict(
            command="jaxarm " + " ".join(argv), first_wall_s=first["wall_s"],
            first_compile_s=first["compile_s"], first_programs=first["compiled"],
            second_wall_s=second["wall_s"], second_compile_s=second["compile_s"],
            second_load_s=second["load_s"], second_loaded=second["loaded"],
            compile_ratio=ratio,
        ))  # fmt: skip
        again = second["compile_s"] + second["load_s"]
        progress(f"{name}: {first['wall_s']:.0f} s then {second['wall_s']:.0f} s; compile "
                 f"{first['compile_s']:.1f} s then {again:.1f} s")  # fmt: skip
    return dict(
        benchmark="cache",
        settings=dict(commands=list(commands)),
        machine=machine(),
        summary="each command twice, new processes, one new compile cache folder",
        tables=[
            table(
                "cache",
                "First run and second run",
                "Each command run twice in new processes, into new output folders, sharing one "
                "new compile cache folder: wall time of the whole command, and the seconds its "
                "programs took to compile (first run) or to compile and load (second run, with "
                "the programs it loaded); the ratio is the second's compile-and-load time over "
                "the first's compile time.",
                [
                    ("command", "command", ""),
                    ("first_wall_s", "first run (s)", ".1f"),
                    ("first_compile_s", "its compiles (s)", ".1f"),
                    ("first_programs", "programs compiled", "d"),
                    ("second_wall_s", "second run (s)", ".1f"),
                    ("second_compile_s", "its compiles (s)", ".1f"),
                    ("second_load_s", "its loads (s)", ".1f"),
                    ("second_loaded", "programs loaded", "d"),
                    ("compile_ratio", "second / first", ".3f"),
                ],
                rows,
                key=("command",),
            )
        ],  # fmt: skip
    )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--commands", default="smoke-sweep,reproduce-20,case4-256",
                        help=f"comma-separated, of {', '.join(COMMANDS)}")  # fmt: skip
    add_json_argument(parser)
    args = parser.parse_args()
    names = args.commands.split(",")
    unknown = [n for n in names if n not in COMMANDS]
    if unknown:
        parser.error(f"unknown command(s) {unknown}: choose from {', '.join(COMMANDS)}")
    finish(measure(names), args)


if __name__ == "__main__":
    main()
