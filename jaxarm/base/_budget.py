"""Memory budgets: refuse, before allocating, what this machine cannot hold.

A horizon of 1e9 s, a step of 1e-7 s or a billion sweep variants would otherwise
fail after minutes with a MemoryError, or swap the machine to a halt. The
estimates count the arrays that grow with the request; they are lower bounds
(XLA's temporaries come on top), so the limit is a fraction of the memory.
"""

from __future__ import annotations

import os

from ._errors import InputError

FRACTION = 0.8  # of the physical memory a request may take
_FLOAT = 8  # bytes: estimates assume float64, the worst case
REFERENCE_FLOATS = 1 + 3 + 3 * 6  # per sample: t, p_d, θ_d, θ̇_d, θ̈_d
RECORD_FLOATS = 1 + 3 + 3 + 3 + 3 + 6 + 6 + 1  # per record of one run: the `Records` fields


def physical_memory() -> int:
    """Bytes of memory of this machine."""
    return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


def _gib(n: float) -> str:
    return f"{n / 2**30:.3g} GiB"


def check_fits(need: float, what: str, knobs: str, parameter: str | None = None) -> None:
    """Raises ValueError if `need` bytes exceed the budget, saying how to lower it; an
    `InputError` of `parameter` when that one parameter is what to lower."""
    budget = FRACTION * physical_memory()
    if need > budget:
        why = (f"{what} needs at least {_gib(need)}, more than this machine's "
               f"{_gib(budget)} budget ({FRACTION:.0%} of its memory)")  # fmt: skip
        if parameter is not None:
            raise InputError(parameter, f"is too large: {why}; lower it")
        raise ValueError(f"{why}; lower {knobs}")


def check_reference(config) -> None:
    """The reference of `config` (2N+1 samples for N RK4 steps) fits in memory.

    Raises:
        ValueError: naming what to lower.
    """
    samples = 2 * config.num_records * config.substeps + 1
    check_fits(samples * REFERENCE_FLOATS * _FLOAT, f"the desired motion of a {config.horizon:g} "
               f"s run at step {config.step:g} s", "the horizon, or raise the step")  # fmt: skip


def check_records(config, runs: int = 1) -> None:
    """When `config` records, the records of `runs` runs fit in memory.

    Raises:
        ValueError: naming what to lower.
    """
    if config.record:
        records = runs * (config.num_records + 1) * RECORD_FLOATS * _FLOAT
        check_fits(records, f"the records of {runs} run(s) of {config.horizon:g} s",
                   "the horizon or the number of runs, raise the record interval, or turn "
                   "records off (record=False)")  # fmt: skip


def check_sweep(variants: int, runs: int, params: int) -> None:
    """A sweep's bookkeeping fits: the draws (variants x params) and the per-run
    index, values and metrics (runs).

    Raises:
        ValueError: naming the number of variants.
    """
    need = variants * max(params, 1) * _FLOAT * 2 + runs * (8 + 1 + 10 * _FLOAT + params * _FLOAT)
    check_fits(need, f"a sweep of {variants} variants ({runs} runs)", "", parameter="variants")
