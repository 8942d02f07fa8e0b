"""Run the benchmarks, write their figures as JSON, render docs/benchmarks.md and the README's
headline table from it.

    python benchmarks/run.py [--quick] [--only NAME,...] [--out benchmarks/results.json]
    python benchmarks/run.py --render-only [--out benchmarks/results.json]
    python benchmarks/run.py --compare A.json B.json

Each benchmark runs as its own script in a fresh process (`python benchmarks/NAME.py ARGS
--json FILE`), one after another, so none inherits another's compile cache, memory or
threads; its tables stream to this terminal as it runs. The full preset uses the settings the
figures in the docs were measured with; `--quick` runs every benchmark at batch 1 and 16 over
0.2 s to check that the runner works (its figures are mostly compile time and noise).

The JSON holds the time, the git commit (and whether the tree had uncommitted changes), the
versions of jaxarm, JAX, jaxlib, NumPy and Python, the machine (CPU model, cores, memory,
platform, JAX's devices), the float dtype, the preset, and every benchmark's command, wall
time and tables of rows. Then docs/benchmarks.md is rewritten from it, and the block between
`<!-- benchmarks:begin -->` and `<!-- benchmarks:end -->` in README.md (nothing else in the
README; if the markers are missing, a warning and no change). `--render-only` redoes those
two from an existing JSON; `--compare A B` prints B / A per row of every table both hold.
"""

from __future__ import annotations

import argparse
import collections
import datetime
import json
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)

from _machine import describe_in_subprocess  # noqa: E402
from _tables import cell, find_rows, find_table, markdown  # noqa: E402

BEGIN, END = "<!-- benchmarks:begin -->", "<!-- benchmarks:end -->"

# Benchmark -> (title, what it measures), in the order they run.
BENCHMARKS = {
    "dynamics": (
        "The plant",
        "The cost of the plant's terms per state, the recursive plant against the autodiff "
        "oracle, and Pinocchio's rigid-body terms for scale.",
    ),
    "closed_loop": (
        "The closed loop",
        "Compile and run time of the closed loop (plant = controller's model, as in "
        "`jaxarm reproduce`), both plants, and one long run of case 4.",
    ),
    "gradient": (
        "Gradients",
        "The tuning loss's gradient against its forward pass, the gradient's norm against the "
        "horizon, and the floor any reverse pass of the autodiffed step stands on.",
    ),
    "sweep": (
        "Sweeps",
        "Throughput of a sweep whose plant and model arms differ (so each stage evaluates the "
        "plant twice), vmapped and one run at a time, against a NumPy loop on Pinocchio.",
    ),
    "processes": (
        "Processes",
        "One `jaxarm sweep` as one process with one or two devices, and as two processes "
        "joined by `jax.distributed`.",
    ),
    "compile": (
        "Compiling",
        "Every kind of program jaxarm compiles: its size, its compile time and its run time, "
        "under XLA's default CPU options and jaxarm's.",
    ),
    "cache": (
        "The compile cache",
        "A command's first run against its second, in new processes sharing one new compile "
        "cache: what JAX's persistent cache saves.",
    ),
    "profile_step": (
        "Where a step's time goes",
        "A `jax.profiler` trace of the closed loop, each XLA thunk's time summed by the named "
        "scope of its HLO instruction.",
    ),
}

PRESETS = {
    "full": {
        "dynamics": ["--batches", "1,256,1024"],
        "closed_loop": ["--horizon", "2", "--full", "--integrators", "rk4,bosh3"],
        "gradient": ["--horizon", "5", "--batches", "1,16,64", "--dynamics", "recursive",
                     "--integrators", "rk4,bosh3"],
        "sweep": ["--batches", "1,256,1024", "--dtypes", "float64", "--single", "4",
                  "--pinocchio", "1"],
        "processes": ["--variants", "32", "--chunk", "64", "--horizon", "20"],
        "compile": [],
        "cache": ["--commands", "smoke-sweep,reproduce-20,case4-256"],
        "profile_step": ["--batches", "1,1024", "--horizon", "2"],
    },
    "quick": {
        "dynamics": ["--batches", "1,16", "--functions", "forward_dynamics"],
        "closed_loop": ["--horizon", "0.2", "--batches", "1,16", "--dynamics", "recursive",
                        "--full", "--long-horizon", "2", "--integrators", "rk4,bosh3"],
        "gradient": ["--horizon", "0.2", "--batches", "1,16", "--dynamics", "recursive",
                     "--norm-horizons", "0.2", "--floor-batches", "1",
                     "--integrators", "rk4,bosh3"],
        "sweep": ["--batches", "1,16", "--horizon", "0.2", "--dtypes", "float64",
                  "--single", "1", "--pinocchio", "1"],
        "processes": ["--variants", "2", "--chunk", "8", "--horizon", "0.2"],
        "compile": ["--horizon", "0.1", "--batches", "1,16", "--integrators", "rk4,bosh3",
                    "--sweep-horizon", "0.2", "--chunk", "16", "--tune-horizon", "0.2"],
        "cache": ["--commands", "smoke-sweep"],
        "profile_step": ["--batches", "1", "--horizon", "0.2"],
    },
}  # fmt: skip


# -- running ------------------------------------------------------------------------------


def _git(*args) -> str:
    proc = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True)
    return proc.stdout.strip() if proc.returncode == 0 else ""


def git_state() -> dict:
    changed = _git("status", "--porcelain", "--untracked-files=no").splitlines()
    commit = _git("rev-parse", "HEAD")
    return dict(
        commit=commit or None,
        short=commit[:7] or None,
        dirty=bool(changed),
        changed_files=len(changed),
        branch=_git("rev-parse", "--abbrev-ref", "HEAD") or None,
    )


def run_benchmark(name: str, args: list[str]) -> dict:
    """Run benchmarks/NAME.py ARGS in a fresh process; its result, with command and wall time."""
    script = os.path.join(HERE, f"{name}.py")
    with tempfile.TemporaryDirectory() as folder:
        out = os.path.join(folder, f"{name}.json")
        command = [sys.executable, "-u", script, *args, "--json", out]
        shown = " ".join(["python", f"benchmarks/{name}.py", *args])
        print(f"\n=== {name}: {shown}", flush=True)
        tail = collections.deque(maxlen=40)
        tic = time.perf_counter()
        proc = subprocess.Popen(
            command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        for line in proc.stdout:
            sys.stdout.write(line)
            sys.stdout.flush()
            tail.append(line.rstrip("\n"))
        proc.wait()
        wall = time.perf_counter() - tic
        result = {}
        if proc.returncode == 0 and os.path.exists(out):
            with open(out) as f:
                result = json.load(f)
    entry = dict(command=shown, args=list(args), wall_s=wall, returncode=proc.returncode)
    if proc.returncode or not result:
        entry["error"] = "\n".join(tail)
        print(f"=== {name} FAILED (exit {proc.returncode}) after {wall:.0f} s", flush=True)
    else:
        print(f"=== {name}: {wall:.0f} s", flush=True)
    entry.update(result)
    entry.setdefault("tables", [])
    return entry


def run_all(preset: str, only: list[str]) -> dict:
    tic = time.perf_counter()
    info = describe_in_subprocess()
    software = ("jaxarm", "jax", "jaxlib", "numpy", "python")
    results = dict(
        schema=1,
        timestamp=datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        preset=preset,
        dtype="float64",
        git=git_state(),
        versions={k: info.get(k) for k in software},
        machine={k: v for k, v in info.items() if k not in software},
        benchmarks={},
    )
    for name in only:
        results["benchmarks"][name] = run_benchmark(name, PRESETS[preset][name])
    results["wall_s"] = time.perf_counter() - tic
    return results


# -- rendering ----------------------------------------------------------------------------


def machine_words(results: dict) -> str:
    m = results["machine"]
    cores = m.get("usable_cpus") or m.get("logical_cpus")
    memory = f", {m['memory_gib']:g} GiB" if m.get("memory_gib") else ""
    backend = m.get("backend") or "?"
    devices = ", ".join(m.get("device_kinds") or [])
    on = "CPU" if backend == "cpu" else f"{backend} ({devices})"
    return f"{m['cpu']} ({cores} cores{memory}), JAX on {on}"


def commit_words(results: dict) -> str:
    g = results["git"]
    if not g.get("short"):
        return "no git commit"
    return f"commit {g['short']}" + (" with uncommitted changes" if g.get("dirty") else "")


def version_words(results: dict) -> str:
    v = results["versions"]
    return (
        f"jaxarm {v.get('jaxarm')}, JAX {v.get('jax')}, jaxlib {v.get('jaxlib')}, "
        f"NumPy {v.get('numpy')}, Python {v.get('python')}"
    )


def render_docs(results: dict, json_name: str) -> str:
    m, g = results["machine"], results["git"]
    lines = [
        "# Benchmarks",
        "",
        f"Written by `python benchmarks/run.py` from `{json_name}`; do not edit by hand. "
        "To measure your own machine, run it again; to set two runs side by side, "
        "`python benchmarks/run.py --compare A.json B.json` (see "
        "[benchmarks/README.md](../benchmarks/README.md)).",
        "",
        "| | |",
        "|---|---|",
        f"| machine | {m['cpu']}, {m.get('usable_cpus')} usable of {m.get('logical_cpus')} "
        f"logical CPUs, {cell(m.get('memory_gib'), 'g')} GiB |",
        f"| platform | {m.get('platform')} |",
        f"| JAX devices | {m.get('backend')}: {', '.join(m.get('devices') or [])} |",
        f"| commit | {g.get('commit') or '–'}"
        + (f" (uncommitted changes in {g['changed_files']} files)" if g.get("dirty") else "")
        + " |",
        f"| versions | {version_words(results)} |",
        f"| dtype | {results['dtype']} |",
        f"| preset | {results['preset']} |",
        f"| measured | {results['timestamp']}, {results['wall_s'] / 60:.0f} min in all |",
    ]
    environment = m.get("environment") or {}
    if environment:
        flags = ", ".join(f"`{k}={v}`" for k, v in sorted(environment.items()))
        lines.append(f"| environment | {flags} |")
    lines += [
        "",
        "Times are wall-clock seconds on this machine; on a shared machine they move by tens "
        "of percent between runs, so compare figures from one run.",
    ]
    for name, entry in results["benchmarks"].items():
        title, what = BENCHMARKS.get(name, (name, ""))
        ran = f"`{entry['command']}` ({entry['wall_s']:.0f} s)"
        lines += ["", f"## {title}", "", what, "", ran]
        if entry.get("error"):
            lines += ["", f"This benchmark failed (exit {entry['returncode']}); no figures."]
            continue
        for t in entry["tables"]:
            if t["title"] != title:
                lines += ["", f"### {t['title']}"]
            lines += ["", t["description"], "", markdown(t)]
        for note in entry.get("notes", ()):
            if not note.startswith("peak memory"):
                lines += ["", note]
    return "\n".join(lines) + "\n"


def _rk4_first(integrator: str) -> tuple:
    return (integrator != "rk4", integrator)


def _integrator_words(integrator: str) -> str:
    return "RK4 at 0.01 s" if integrator == "rk4" else f"{integrator}, reproduce's tolerances"


def headline_rows(results: dict) -> list[tuple[str, str]]:
    """(what, figure) pairs for the README; a pair whose rows were not measured is left out."""
    bench = results["benchmarks"]
    rows = []

    plant = find_table(bench.get("dynamics", {}), "plant")
    fd = find_rows(plant, function="forward_dynamics")
    if fd:
        r = max(fd, key=lambda r: r["batch"])
        rows.append((
            f"`forward_dynamics` (water included), batch {r['batch']}",
            f"{r['us_recursive']:.1f} µs per state (autodiff oracle: {r['us_autodiff']:.1f})",
        ))  # fmt: skip

    table = find_table(bench.get("closed_loop", {}), "closed_loop")
    loop = find_rows(table, plant="recursive")
    for integrator in sorted({r.get("integrator", "rk4") for r in loop}, key=_rk4_first):
        rows_of = [r for r in loop if r.get("integrator", "rk4") == integrator]
        batches = sorted({r["batch"] for r in rows_of})
        for b in sorted({batches[0], 1024 if 1024 in batches else batches[-1]}):
            (r,) = [r for r in rows_of if r["batch"] == b]
            what = "case 4" if b == 1 else "cases 1-5 interleaved"
            rows.append((f"closed loop ({_integrator_words(integrator)}), {what}, batch {b}",
                         f"{r['variant_steps_per_s']:,.0f} variant-steps/s (compile "
                         f"{r['compile_s']:.1f} s)"))  # fmt: skip

    long = find_table(bench.get("closed_loop", {}), "long_run")
    for r in sorted(long["rows"] if long else [], key=lambda r: _rk4_first(r["integrator"])):
        rows.append((
            f"case 4 over {r['horizon_s']:g} s ({_integrator_words(r['integrator'])}, "
            f"{r['evaluations']:,.0f} evaluations), one call, compile included",
            f"{r['wall_s']:.1f} s",
        ))  # fmt: skip

    sweep = bench.get("sweep", {})
    vmap = find_rows(find_table(sweep, "sweep"), how="vmap")
    if vmap:
        dtype = "float64" if any(r["dtype"] == "float64" for r in vmap) else vmap[0]["dtype"]
        vmap = [r for r in vmap if r["dtype"] == dtype]
        b = max(r["batch"] for r in vmap)
        rate = {r["plant"]: r["variant_steps_per_s"] for r in vmap if r["batch"] == b}
        if "recursive" in rate and "autodiff" in rate:
            config = os.path.basename(sweep.get("settings", {}).get("config", "the sweep"))
            rows.append((
                f"sweep of `{config}` (plant ≠ model), batch {b}, recursive / autodiff plant",
                f"{rate['recursive'] / rate['autodiff']:.1f}× ({rate['recursive']:,.0f} / "
                f"{rate['autodiff']:,.0f} variant-steps/s)",
            ))  # fmt: skip

    gradient = bench.get("gradient", {})
    grad = [
        r
        for r in find_rows(find_table(gradient, "gradient"), plant="recursive")
        if r.get("integrator", "rk4") == "rk4"
    ]
    picked = [r for b in (1, 16) for r in grad if r["batch"] == b]
    if picked:
        horizon = gradient.get("settings", {}).get("horizon")
        batches = " / ".join(str(r["batch"]) for r in picked)
        seconds = " / ".join(f"{r['gradient_s']:.2f} s" for r in picked)
        ratios = " / ".join(f"{r['ratio']:.1f}×" for r in picked)
        compiles = " / ".join(f"{r['compile_s']:.0f} s" for r in picked if "compile_s" in r)
        compiles = f"; compile {compiles}" if compiles else ""
        rows.append((f"tuning gradient, case 4 over {horizon:g} s, batch {batches}",
                     f"{seconds} ({ratios} the forward pass{compiles})"))  # fmt: skip

    cache = find_table(bench.get("cache", {}), "cache")
    for r in cache["rows"] if cache else []:
        rows.append((
            f"`{r['command']}`, first run / second run (compile cache warm)",
            f"{r['first_wall_s']:.0f} s / {r['second_wall_s']:.0f} s (compiling "
            f"{r['first_compile_s']:.0f} s / {r['second_compile_s'] + r['second_load_s']:.1f} s)",
        ))  # fmt: skip
    return rows


def render_readme_block(results: dict, docs_link: str) -> str:
    when = results["timestamp"][:10]
    lines = [
        f"{machine_words(results)}, {results['dtype']}; {version_words(results)}; "
        f"{commit_words(results)}; preset {results['preset']}, {when}. "
        f"Every figure, and the machine in full: [{docs_link}]({docs_link}).",
        "",
        "| what | figure |",
        "|---|---|",
    ]
    lines += [f"| {what} | {figure} |" for what, figure in headline_rows(results)]
    return "\n".join(lines)


def rewrite_readme(path: str, block: str) -> bool:
    """Replace what lies between the markers in `path`; False (and a warning) if they are
    missing. Nothing else in the file changes."""
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except OSError as error:
        print(f"warning: {path} not rewritten: {error}", file=sys.stderr)
        return False
    start, end = text.find(BEGIN), text.find(END)
    if start < 0 or end < start:
        print(f"warning: {path} has no {BEGIN} ... {END} block; not rewritten", file=sys.stderr)
        return False
    new = text[: start + len(BEGIN)] + "\n" + block + "\n" + text[end:]
    if new != text:
        with open(path, "w", encoding="utf-8") as f:
            f.write(new)
    return True


def render(results: dict, json_path: str, docs: str, readme: str) -> None:
    json_name = os.path.relpath(os.path.abspath(json_path), ROOT)
    if json_name.startswith(".."):
        json_name = os.path.basename(json_path)
    os.makedirs(os.path.dirname(os.path.abspath(docs)), exist_ok=True)
    with open(docs, "w", encoding="utf-8") as f:
        f.write(render_docs(results, json_name))
    print(f"wrote {docs}")
    link = os.path.relpath(os.path.abspath(docs), os.path.dirname(os.path.abspath(readme)))
    if rewrite_readme(readme, render_readme_block(results, link)):
        print(f"rewrote the benchmarks block of {readme}")


# -- comparing ----------------------------------------------------------------------------


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def compare(path_a: str, path_b: str) -> None:
    """For every table both files hold, per row (matched by its key columns) and numeric
    column: A, B and B / A."""
    with open(path_a) as f:
        a = json.load(f)
    with open(path_b) as f:
        b = json.load(f)
    for label, r in (("A", a), ("B", b)):
        print(f"{label}: {path_a if label == 'A' else path_b}: {machine_words(r)}; "
              f"{commit_words(r)}; {version_words(r)}; preset {r['preset']}, "
              f"{r['timestamp']}")  # fmt: skip
    print("B / A above 1: B took longer (times) or ran faster (rates, variant-steps/s).")
    for name, entry_a in a["benchmarks"].items():
        entry_b = b["benchmarks"].get(name)
        if not entry_b:
            continue
        for ta in entry_a.get("tables", ()):
            tb = find_table(entry_b, ta["id"])
            if tb is None:
                continue
            key = ta["key"]
            rows_b = {tuple(r.get(k) for k in key): r for r in tb["rows"]}
            lines = []
            for ra in ta["rows"]:
                rb = rows_b.get(tuple(ra.get(k) for k in key))
                if rb is None:
                    continue
                for c in ta["columns"]:
                    va, vb = ra.get(c["key"]), rb.get(c["key"])
                    if c["key"] in key or not (_number(va) and _number(vb)):
                        continue
                    ratio = f"{vb / va:.2f}" if va else "–"
                    names = ", ".join(cell(ra.get(k)) for k in key)
                    lines.append(f"| {names} | {c['label']} | {cell(va, c['format'])} | "
                                 f"{cell(vb, c['format'])} | {ratio} |")  # fmt: skip
            if lines:
                print(f"\n{name}: {ta['title']}\n")
                print(f"| {', '.join(key)} | column | A | B | B / A |\n|---|---|---|---|---|")
                print("\n".join(lines))


# -- the command line ---------------------------------------------------------------------


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="tiny sizes, to check the runner")
    parser.add_argument("--only", help=f"comma-separated, of: {','.join(BENCHMARKS)}")
    parser.add_argument("--out", default=os.path.join(HERE, "results.json"), help="the JSON")
    parser.add_argument("--docs", default=os.path.join(ROOT, "docs", "benchmarks.md"))
    parser.add_argument("--readme", default=os.path.join(ROOT, "README.md"))
    parser.add_argument(
        "--render-only",
        action="store_true",
        help="render --docs and the README block from --out; run nothing",
    )
    parser.add_argument("--no-render", action="store_true", help="write the JSON only")
    parser.add_argument(
        "--compare",
        nargs=2,
        metavar=("A", "B"),
        help="print B / A per row of two result files; run nothing",
    )
    args = parser.parse_args()
    if args.compare:
        compare(*args.compare)
        return 0
    if args.render_only:
        with open(args.out) as f:
            results = json.load(f)
        render(results, args.out, args.docs, args.readme)
        return 0
    only = args.only.split(",") if args.only else list(BENCHMARKS)
    unknown = [n for n in only if n not in BENCHMARKS]
    if unknown:
        parser.error(f"unknown benchmark {', '.join(unknown)}; choose from {', '.join(BENCHMARKS)}")
    results = run_all("quick" if args.quick else "full", only)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(results, f, indent=1)
        f.write("\n")
    print(f"\nwrote {args.out} ({results['wall_s']:.0f} s in all)")
    if not args.no_render:
        render(results, args.out, args.docs, args.readme)
    failed = [n for n, e in results["benchmarks"].items() if e.get("error")]
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
