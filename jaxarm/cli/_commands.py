"""The commands of the `jaxarm` command line, one function each: flags in, exit code out."""

from __future__ import annotations

import math
import os
import sys
import time


def _enable_x64() -> None:
    import jax

    jax.config.update("jax_enable_x64", True)  # the CLI runs in float64, as the tests do


EXIT_DIVERGED = 3  # `jaxarm reproduce`: results written, but a case diverged

# The library names a bad value by its parameter; the command line says which flag took it.
FLAGS = {
    "cases": "--cases",
    "chunk": "--chunk",
    "coordinator": "--coordinator",
    "iterations": "--iterations",
    "out_dir": "--out",
    "seed": "--seed",
    "seeds": "--seeds",
    "starts": "--starts",
    "variants": "--variants",
}


def parse_cases(text: str) -> list[int]:
    """'1,2,5' -> [1, 2, 5], refusing unknown or repeated cases."""
    from ..control._cases import CASE_NAMES

    try:
        cases = [int(c) for c in text.split(",") if c.strip()]
    except ValueError:
        raise ValueError(f"--cases must be a comma-separated list of 1-5, got {text!r}") from None
    bad = [c for c in cases if c not in CASE_NAMES]
    if bad or not cases:
        raise ValueError(f"unknown case(s) {bad or text!r}: the paper has cases 1 to 5")
    if len(set(cases)) != len(cases):
        raise ValueError(f"--cases repeats a case: {text!r}")
    return cases


def _reproduce(args) -> int:
    from ..base._enums import Integrator, parse
    from ..paper._reproduce import REPRODUCE_INTEGRATION, reproduce
    from ..sim._closed_loop import SimConfig
    from ..tuning._gains_file import load_gains

    cases = parse_cases(args.cases)
    integrator = parse(Integrator, args.integrator, "--integrator")
    # reproduce's tolerances and budget: an adaptive solver's, which a fixed step ignores
    integration = {**REPRODUCE_INTEGRATION, "integrator": integrator}
    config = SimConfig(
        horizon=args.horizon, step=args.step, record_interval=args.record_interval,
        path_duration=args.path_duration, **integration,
    )  # fmt: skip
    tuned = load_gains(args.gains) if args.gains else None
    result = reproduce(
        cases, args.out, config, tuned=tuned, gains_path=args.gains, seeds=args.seeds,
        figures=not args.no_figures,
    )  # fmt: skip
    with open(f"{args.out}/table3.md") as f:
        print(f.read())
    print("Findings:")
    for line in result["findings"]:
        print(f"  - {line}")
    print(
        f"\n{len(result['paths'])} files in {args.out}/ ({result['seconds']:.0f} s of simulation)"
    )
    if result["earlier"]:
        print(f"jaxarm reproduce: note: {len(result['earlier'])} file(s) of an earlier run, "
              f"which this one does not write, left in {args.out}/: "
              f"{', '.join(result['earlier'])}", file=sys.stderr)  # fmt: skip
    if result["limited"]:
        runs = ", ".join(str(c) for c in result["limited"])
        print(f"jaxarm reproduce: warning: case(s) {runs} at the integration limit (see "
              "table3.md): figures not integrated faithfully", file=sys.stderr)  # fmt: skip
    if result["diverged"]:
        runs = ", ".join(str(c) for c in result["diverged"])
        print(f"jaxarm reproduce: warning: case(s) {runs} diverged (see table3.md); exit code "
              f"{EXIT_DIVERGED}", file=sys.stderr)  # fmt: skip
        return EXIT_DIVERGED
    return 0


def _export_urdf(args) -> int:
    from ..io._store import write_text
    from ..physics._arm import paper_arm
    from ..physics._urdf import to_urdf
    from ..variants._validate import positive_number

    text = to_urdf(paper_arm(link_diameter=positive_number("--link-diameter", args.link_diameter)))
    write_text(args.file, text)  # whole or not at all: a temporary file renamed onto it
    print(f"wrote {args.file}")
    return 0


def _join_processes(args) -> None:
    """`--coordinator/--num-processes/--process-id` (all three) or `--distributed` (JAX
    reads its environment, SLURM or Open MPI): join the other processes first."""
    from ..sweep._distributed import initialize
    from ..variants._validate import non_negative_int, positive_int

    positive_int("--coordinator-timeout", args.coordinator_timeout)  # used or not
    given = [args.coordinator is not None, args.num_processes is not None,
             args.process_id is not None]  # fmt: skip
    if any(given) and not all(given):
        raise ValueError("--coordinator, --num-processes and --process-id go together")
    if all(given):
        count = positive_int("--num-processes", args.num_processes)
        index = non_negative_int("--process-id", args.process_id)
        if index >= count:
            raise ValueError(f"--process-id {index} must be below --num-processes {count}")
        initialize(args.coordinator, count, index, args.coordinator_timeout)
    elif args.distributed:
        initialize(timeout=args.coordinator_timeout)


def _sweep(args) -> int:
    """`jaxarm sweep CONFIG [--variants N] [--seed S] [--out DIR] [--chunk K] [--gains G]`
    `[--coordinator HOST:PORT --num-processes P --process-id I | --distributed]`."""
    from ..sweep._distributed import is_main
    from ..sweep._sweep import run_sweep
    from ..tuning._gains_file import load_gains
    from ..variants._config import load_sweep_config, with_overrides

    _join_processes(args)  # before any JAX work

    config = with_overrides(
        load_sweep_config(args.config), variants=args.variants, chunk=args.chunk
    )
    gains = load_gains(args.gains) if args.gains else None
    start = time.perf_counter()
    result = run_sweep(config, args.out, seed=args.seed, gains=gains)
    if not is_main():
        return 0  # process 0 reports
    with open(os.path.join(args.out, "summary.md")) as f:
        print(f.read())
    print(
        f"{result.computed} runs computed in {time.perf_counter() - start:.0f} s, "
        f"{config.runs - result.computed} read back; {len(result.paths)} files in {args.out}/"
    )
    return 0


def _tune(args) -> int:
    """`jaxarm tune CONFIG [--iterations K] [--seed S] [--out DIR]`."""
    import jax

    from ..base._budget import check_reference
    from ..io._store import check_output_folder, folder_lock, write_text
    from ..tuning._config import load_tune_config, tuning_problem
    from ..tuning._gains_file import save_gains
    from ..tuning._report import compare_gains, plot_loss, tune_report
    from ..tuning._station import VehicleGains
    from ..tuning._tune import make_optimizer, tune
    from ..variants._validate import non_negative_int, positive_int

    non_negative_int("--seed", args.seed)  # before the folder exists, not inside its lock
    tc = load_tune_config(args.config)
    if args.iterations is not None:
        tc = tc._replace(iterations=positive_int("--iterations", args.iterations))
    check_output_folder(args.out)  # before training, not after it
    config = tc.training_config()  # the variants config's path and [sim] settings
    check_reference(tc.heldout_config())  # the held-out runs, now
    with folder_lock(args.out):
        train = tuning_problem(tc, tc.train_variants, args.seed, config)
        held = tuning_problem(tc, tc.heldout_variants, args.seed + tc.heldout_seed_offset, config)
        optimizer = make_optimizer(tc.learning_rate, tc.iterations, tc.schedule, tc.clip_norm)
        tic = time.perf_counter()
        tuned, history = tune(
            train, held, config, tc.gains, iterations=tc.iterations, optimizer=optimizer,
            weights=tc.weights, log=lambda line: print(line, flush=True),
        )  # fmt: skip
        seconds = time.perf_counter() - tic
        start = jax.tree.map(lambda x: x[0], train.cases.gains)
        if train.vehicle is not None:  # the station keeper's gains, designed or tuned
            start = VehicleGains(start, train.station_gains)
        print(f"held-out comparison: {tc.heldout_variants} variants, {tc.heldout_horizon:g} s",
              flush=True)  # fmt: skip
        rows = compare_gains(held, {"Table 2": start, "tuned": tuned}, tc.heldout_horizon, tc.sweep)
        text = tune_report(rows, tc, tuned, start, seconds)
        # every file once everything is computed: no new gains beside an old report
        save_gains(os.path.join(args.out, "gains.json"), tuned, tc.controller, tc.gains)
        plot_loss(history, os.path.join(args.out, "loss.png"))
        write_text(os.path.join(args.out, "report.md"), text)
    print(text)
    return 0


def _worst_case(args) -> int:
    """`jaxarm worst-case CONFIG [--cases C] [--metric M] [--starts K] [--iterations N] ...`."""
    from ..base._enums import SearchMetric, choices
    from ..io._store import check_output_folder, folder_lock, write_text
    from ..variants._config import load_sweep_config
    from ..variants._validate import positive_int, positive_number
    from ..worst_case._report import (
        plot_search,
        plot_worst_traces,
        worst_case_report,
        write_worst_cases_csv,
    )
    from ..worst_case._search import check_search, search_problem, worst_case_search

    config = load_sweep_config(args.config)
    if args.metric not in set(SearchMetric):
        raise ValueError(f"--metric must be one of {choices(SearchMetric)}, got {args.metric!r}")
    starts = positive_int("--starts", args.starts)
    iterations = positive_int("--iterations", args.iterations)
    rate = positive_number("--learning-rate", args.learning_rate)
    cost = args.gradient_cost
    if cost is not None and not (math.isfinite(cost) and cost >= 1):
        raise ValueError(f"--gradient-cost must be a number >= 1, got {cost!r}")
    cases = config.controllers if args.cases is None else parse_cases(args.cases)
    missing = [c for c in cases if c not in config.controllers]
    if missing:
        raise ValueError(f"--cases {missing} not among the config's {list(config.controllers)}")
    checkpoint = lambda c: os.path.join(args.out, f"search_case{c}.npz")
    for c in cases:  # every search (and checkpoint) is checked before anything compiles
        check_search(config, c, args.metric, starts, args.seed, checkpoint=checkpoint(c),
                     iterations=iterations, learning_rate=rate, gradient_cost=cost)  # fmt: skip
    check_output_folder(args.out)
    with folder_lock(args.out):
        searches, problems = [], []
        for c in cases:
            problem = search_problem(config, c, metric=args.metric, starts=starts, seed=args.seed)
            searches.append(worst_case_search(
                problem, iterations=iterations, learning_rate=rate, seed=args.seed,
                log=lambda line: print(line, file=sys.stderr, flush=True),
                checkpoint=checkpoint(c), gradient_cost=cost,
            ))  # fmt: skip
            problems.append(problem)
        write_worst_cases_csv(os.path.join(args.out, "worst_cases.csv"), searches)
        text = worst_case_report(searches, args.metric, config.name)
        write_text(os.path.join(args.out, "report.md"), text)
        plot_search(searches, args.metric, args.out)
        if not args.no_traces:
            for problem, search in zip(problems, searches, strict=True):
                plot_worst_traces(problem, search, args.out)
    print(text)
    return 0


def _say_error(line: str) -> None:
    # One write with its newline, so that other writers on the same pipe (gloo's C++ log
    # in a multi-process sweep) cannot land inside the line.
    sys.stderr.write(line + "\n")
    sys.stderr.flush()
