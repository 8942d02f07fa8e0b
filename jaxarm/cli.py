"""The `jaxarm` command line: reproduce, sweep, tune, worst-case, export-urdf."""

from __future__ import annotations

import argparse
import logging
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
    from .control._cases import CASE_NAMES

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
    from .base._enums import Integrator, parse
    from .paper._reproduce import REPRODUCE_INTEGRATION, reproduce
    from .sim._closed_loop import SimConfig
    from .tuning._tune import load_gains

    cases = parse_cases(args.cases)
    integrator = parse(Integrator, args.integrator, "--integrator")
    integration = dict(integrator=integrator)
    if integrator.adaptive:  # the tolerances and budget of reproduce's default
        integration = {**REPRODUCE_INTEGRATION, **integration}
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
    from .io._store import write_text
    from .physics._arm import paper_arm
    from .physics._urdf import to_urdf
    from .variants._validate import positive_number

    text = to_urdf(paper_arm(link_diameter=positive_number("--link-diameter", args.link_diameter)))
    write_text(args.file, text)  # whole or not at all: a temporary file renamed onto it
    print(f"wrote {args.file}")
    return 0


def _join_processes(args) -> None:
    """`--coordinator/--num-processes/--process-id` (all three) or `--distributed` (JAX
    reads its environment, SLURM or Open MPI): join the other processes first."""
    from .sweep._distributed import initialize
    from .variants._validate import non_negative_int, positive_int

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
    from .sweep._distributed import is_main
    from .sweep._sweep import run_sweep
    from .tuning._tune import load_gains
    from .variants._config import load_sweep_config, with_overrides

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

    from .base._budget import check_reference
    from .io._store import check_output_folder, folder_lock, write_text
    from .tuning._config import load_tune_config, tuning_problem
    from .tuning._report import compare_gains, plot_loss, tune_report
    from .tuning._tune import make_optimizer, save_gains, tune
    from .variants._validate import non_negative_int, positive_int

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
    from .base._enums import SearchMetric, choices
    from .io._store import check_output_folder, folder_lock, write_text
    from .variants._config import load_sweep_config
    from .variants._validate import positive_int, positive_number
    from .worst_case._report import (
        plot_search,
        plot_worst_traces,
        worst_case_report,
        write_worst_cases_csv,
    )
    from .worst_case._search import check_search, search_problem, worst_case_search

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


class _Parser(argparse.ArgumentParser):
    """argparse's parser, its errors in one line as the commands' own are:
    "jaxarm sweep: error: ... (see jaxarm sweep --help)", exit code 2 (argparse
    prints its usage first, over several lines)."""

    commands: dict[str, argparse.ArgumentParser]

    def error(self, message: str):
        _say_error(f"{self.prog}: error: {message} (see {self.prog} --help)")
        sys.exit(2)


def build_parser() -> argparse.ArgumentParser:
    from .paper._reproduce import DEFAULT_SEEDS

    parser = _Parser(prog="jaxarm", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)  # its parsers are _Parsers
    parser.commands = sub.choices
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--no-compile-cache", action="store_true",
        help="compile every program anew, not loading or writing JAX's persistent compile "
        "cache (default: on, in $XDG_CACHE_HOME/jaxarm or ~/.cache/jaxarm; "
        "JAXARM_COMPILE_CACHE=off does the same, JAXARM_COMPILE_CACHE=DIR moves it)",
    )  # fmt: skip

    def command(name: str, **kwargs) -> argparse.ArgumentParser:
        return sub.add_parser(name, parents=[common], **kwargs)

    rep = command("reproduce", help="run the paper's cases, write Table 3 and figures")
    rep.add_argument("--cases", default="1,2,3,4,5", help="comma-separated cases (default: all)")
    rep.add_argument("--out", default="results/reproduce", help="output folder")
    rep.add_argument("--horizon", type=float, default=1000.0, help="simulated time, s")
    rep.add_argument(
        "--path-duration", type=float, default=1000.0,
        help="time to traverse the path, s (default 1000, the paper's: a shorter horizon runs "
        "the first part of the paper's scenario)",
    )  # fmt: skip
    rep.add_argument(
        "--seeds", type=int, default=DEFAULT_SEEDS,
        help=f"draws of the wavelet network's a(0) (default {DEFAULT_SEEDS})",
    )  # fmt: skip
    rep.add_argument(
        "--integrator", default="bosh3",
        help="bosh3 (default: each run's step set by accuracy, rtol 1e-4), dopri5, rk4 "
        "(fixed --step, the paper's literal 0.01 s), ros2 (fixed --step, linearly implicit), or "
        "ros2-adaptive (linearly implicit, each run's step set by accuracy)",
    )  # fmt: skip
    rep.add_argument("--step", type=float, default=0.01,
                     help="the fixed step; the adaptive integrators' first step, s")  # fmt: skip
    rep.add_argument("--record-interval", type=float, default=0.05, help="sampling time, s")
    rep.add_argument("--gains", help="gains.json from `jaxarm tune` (its controller only)")
    rep.add_argument("--no-figures", action="store_true", help="tables only")
    rep.set_defaults(run=_reproduce)

    urdf = command("export-urdf", help="write the paper's arm as URDF")
    urdf.add_argument("file")
    urdf.add_argument("--link-diameter", type=float, default=0.2)
    urdf.set_defaults(run=_export_urdf)

    sw = command("sweep", help="Monte-Carlo robustness sweep from a TOML config")
    sw.add_argument("config")
    sw.add_argument("--variants", type=int, help="variants per controller (overrides the config)")
    sw.add_argument("--seed", type=int, default=0)
    sw.add_argument("--out", default="results/sweep")
    sw.add_argument("--chunk", type=int, help="variants per compiled batch (overrides the config)")
    sw.add_argument("--gains", help="gains.json from `jaxarm tune`")
    several = sw.add_argument_group(
        "several processes (run the same command on each; process 0 writes the folder)"
    )
    several.add_argument("--coordinator", help="HOST:PORT of process 0's coordinator")
    several.add_argument("--num-processes", type=int, help="how many processes take part")
    several.add_argument("--process-id", type=int, help="this process, 0 .. P-1")
    several.add_argument(
        "--distributed", action="store_true",
        help="join as jax.distributed.initialize() finds out itself (JAX_COORDINATOR_ADDRESS, "
        "JAX_NUM_PROCESSES, JAX_PROCESS_ID; SLURM; Open MPI)",
    )  # fmt: skip
    several.add_argument(
        "--coordinator-timeout", type=int, default=120,
        help="seconds to wait for every process to join (default 120)",
    )  # fmt: skip
    sw.set_defaults(run=_sweep)

    wc = command(
        "worst-case", help="worst cases of a sweep config's box by gradient, against random search"
    )
    wc.add_argument("config")
    wc.add_argument("--cases", help="comma-separated controllers (default: the config's)")
    wc.add_argument("--metric", default="max_error_after_onset",
                    help="max_error_after_onset (default), e_t, e_f or peak_torque")  # fmt: skip
    wc.add_argument("--starts", type=int, default=4, help="starts per controller (default 4)")
    wc.add_argument("--iterations", type=int, default=10, help="Adam steps (default 10)")
    wc.add_argument("--learning-rate", type=float, default=0.3)
    wc.add_argument(
        "--gradient-cost", type=float,
        help="one gradient's cost in forward rollouts, for the random search's budget "
        "(default: measured once; give it for a rerun that writes the same report)",
    )  # fmt: skip
    wc.add_argument("--seed", type=int, default=0)
    wc.add_argument(
        "--out", default="results/worst_case",
        help="output folder; it keeps each search's checkpoint (search_caseC.npz), so the same "
        "command resumes an interrupted search",
    )  # fmt: skip
    wc.add_argument("--no-traces", action="store_true", help="skip rerunning the worst cases")
    wc.set_defaults(run=_worst_case)

    tu = command("tune", help="tune gains by gradient through the rollout")
    tu.add_argument("config")
    tu.add_argument("--iterations", type=int)
    tu.add_argument("--seed", type=int, default=0)
    tu.add_argument("--out", default="results/tune")
    tu.set_defaults(run=_tune)
    return parser


def _say_error(line: str) -> None:
    # One write with its newline, so that other writers on the same pipe (gloo's C++ log
    # in a multi-process sweep) cannot land inside the line.
    sys.stderr.write(line + "\n")
    sys.stderr.flush()


class _StderrLines(logging.Handler):
    """The library's log records as plain lines on stderr (the stream of the moment)."""

    def emit(self, record):
        _say_error(self.format(record))


def _log_to_stderr() -> None:
    logger = logging.getLogger("jaxarm")
    if not any(isinstance(h, _StderrLines) for h in logger.handlers):
        logger.addHandler(_StderrLines())
    logger.setLevel(logging.INFO)


def _message(err: ValueError) -> str:
    from .base._errors import InputError

    if isinstance(err, InputError) and err.parameter in FLAGS:
        return err.named(FLAGS[err.parameter])
    return str(err)


def _use_compile_cache(args) -> None:
    """JAX's persistent compile cache, unless the flag or the environment says off."""
    from .base._compile import cache_setting, enable_compile_cache

    folder = None if args.no_compile_cache else cache_setting()
    if folder is None:
        return
    try:
        enable_compile_cache(folder)
    except OSError as err:  # a cache that cannot be written is no reason to stop
        logging.getLogger("jaxarm").warning(
            f"warning: compiling without the compile cache: {folder}: {err.strerror or err}"
        )


def main(argv=None) -> int:
    """Runs one command; returns its exit code (see the README: 0, 2, 3, 130, 143)."""
    from .base import _interrupt

    command = ["jaxarm"]
    try:
        return _run(argv, command)
    except BaseException as err:
        # A stop asked for may surface as another exception: a KeyboardInterrupt raised
        # inside an extension's initialisation comes out as its ImportError.
        if not isinstance(err, KeyboardInterrupt) and _interrupt.received() is None:
            raise
        print(f"\n{command[-1]}: {_interrupt.words()}", file=sys.stderr)
        return _interrupt.exit_code()


def _run(argv, command: list) -> int:
    from .base import _interrupt

    try:
        with _interrupt.deferred():  # the imports of JAX and NumPy: seconds, not to be broken
            parser = build_parser()
            args, extra = parser.parse_known_args(argv)
            if extra:  # said by the command's parser, not by jaxarm's: it is the command's flag
                parser.commands[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
            command.append(f"jaxarm {args.command}")
            _enable_x64()
        _log_to_stderr()
        from .base._compile import CompileReport

        _use_compile_cache(args)
        log = logging.getLogger("jaxarm").info
        with CompileReport(log) as report:
            code = args.run(args)
        log(report.summary())
        return code
    except (ValueError, OSError) as err:
        _interrupt.check()  # an error of a run being stopped is no error of its input
        if isinstance(err, ValueError):  # bad input: say what, no traceback
            _say_error(f"{command[-1]}: error: {_message(err)}")
        else:  # a path that cannot be read or written: name it
            where = f"{err.filename}: " if err.filename else ""
            _say_error(f"{command[-1]}: error: {where}{err.strerror or err}")
        return 2


def entry() -> None:
    """The `jaxarm` command: `main`, with SIGINT and SIGTERM taken over before JAX is
    imported (`jaxarm.base._interrupt`), so that either stops it at any moment with 130 or
    143, and a stopped run leaves past the interpreter's teardown."""
    from .base import _interrupt

    owned = _interrupt.install("jaxarm")
    code = main()
    if owned and _interrupt.received() is not None:
        _interrupt.leave("jaxarm", code)
    sys.exit(code)


if __name__ == "__main__":
    entry()
