"""A batch of runs: `simulate_batch` (jit(vmap(simulate))), and the horizon in segments from
the host when progress is reported (programs without a host callback, which JAX caches)."""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from ..base._budget import check_records
from ..base._compile import lazy_jit
from ..base._dtypes import check_dtypes
from ..control._cases import Case, check_case
from ..physics._arm import Arm
from ._closed_loop import (
    PROGRESS_EVERY,
    Rollout,
    _finish,
    _loop,
    _start,
    check_joint_counts,
    vmap_simulate,
)
from ._config import SimConfig
from ._path import Reference, check_reference_for


def _segment(arm, case, reference, config, model_arm, fs0, carry, first, span: int):
    """Rows first .. first + span - 1 of the loop's scan, from `carry`: (carry, records).
    Rows past the last leave the carry as it is (their records are dropped by the
    caller), so that every segment has one shape and one compiled program."""
    outer, rows, _ = _loop(arm, case, reference, config, model_arm, carry[0], fs0)
    count = config.num_records + 1

    def body(c, i):
        j = first + i
        row = jax.tree.map(lambda a: a[jnp.minimum(j, count - 1)], rows)
        after, record = outer(c, row)
        return jax.tree.map(lambda a, b: jnp.where(j < count, a, b), after, c), record

    with jax.named_scope("closed_loop_segment"):
        return jax.lax.scan(body, carry, jnp.arange(span))


@lazy_jit(static_argnames=("config", "batch_arm"))
def _simulate_batch(arm, cases, reference, config, batch_arm, model_arm):
    return vmap_simulate(batch_arm)(arm, cases, reference, config, model_arm, None)


def _arm_axis(batch_arm: bool):
    return 0 if batch_arm else None


def _begin(arm, case, reference, config, model_arm):
    """(f_s(0), the loop's initial carry) of one run."""
    state0, fs0 = _start(arm, case, reference)
    return fs0, _loop(arm, case, reference, config, model_arm, state0, fs0)[2]


@lazy_jit(static_argnames=("config", "batch_arm"))
def closed_loop_start(arm, cases, reference, config, batch_arm, model_arm):
    """`_begin` for a batch: each variant's f_s(0) and initial carry."""
    axes = (_arm_axis(batch_arm), 0, None, None, None)
    return jax.vmap(_begin, in_axes=axes)(arm, cases, reference, config, model_arm)


@lazy_jit(static_argnames=("config", "batch_arm", "span"))
def closed_loop_segment(arm, cases, reference, config, batch_arm, model_arm, fs0, carry, first,
                        span):  # fmt: skip
    """`_segment` for a batch; `first` is traced, so every segment runs one program."""
    axes = (_arm_axis(batch_arm), 0, None, None, None, 0, 0, None, None)
    return jax.vmap(_segment, in_axes=axes)(
        arm, cases, reference, config, model_arm, fs0, carry, first, span
    )


@lazy_jit(static_argnames=("config",))
def closed_loop_finish(cases, reference, config, carry):
    """`_finish` for a batch."""
    return jax.vmap(_finish, in_axes=(0, None, None, 0))(cases, reference, config, carry)


def _simulate_batch_in_segments(arm, cases, reference, config, batch_arm, model_arm, progress):
    """`_simulate_batch`, with the horizon run in segments of about `PROGRESS_EVERY`
    records and `progress` called from here between them.

    A report from inside the compiled scan (`jax.debug.callback`) would put a host
    callback into the program, and JAX neither writes nor reads such a program in its
    persistent compilation cache: every process would compile it again. Segments keep
    the programs free of callbacks (start, one segment program for every segment, finish)
    and give the host a point between them to report and to be interrupted at. The
    arithmetic is the single scan's, row by row."""
    count = config.num_records + 1  # scan rows: one per record
    segments = -(-count // PROGRESS_EVERY)
    span = -(-count // segments)  # the last segment is padded by fewer than `segments` rows
    fs0, carry = closed_loop_start(arm, cases, reference, config, batch_arm, model_arm)
    times = np.asarray(reference.time)
    last = 2 * config.substeps * config.num_records
    parts = []
    for s in range(segments):
        carry, records = closed_loop_segment(
            arm, cases, reference, config, batch_arm, model_arm, fs0, carry, s * span, span
        )
        jax.block_until_ready(carry)
        parts.append(records)
        progress(float(times[min(2 * config.substeps * (s + 1) * span, last)]))
    metrics = closed_loop_finish(cases, reference, config, carry)
    records = None
    if config.record:
        records = jax.tree.map(lambda *xs: jnp.concatenate(xs, axis=1)[:, :count], *parts)
    return Rollout(records, metrics)


def simulate_batch(
    arm: Arm,
    cases: Case,
    reference: Reference,
    config: SimConfig,
    model_arm: Arm | None = None,
    progress: Callable[[float], None] | None = None,
) -> Rollout:
    """`simulate` for a batch of cases (and optionally of plants): jit(vmap(simulate)).

    Args:
        arm: one plant, or a batch of plants with the same leading axis as `cases`.
        cases: a batch of cases (see `jaxarm.stack`), leading axis B.
        reference: shared by the batch.
        config: static settings.
        model_arm: one arm for the controller's model, shared by the batch
            (default: each variant's plant).
        progress: called with the simulated time (s) about every `PROGRESS_EVERY`
            records and at the end, e.g. `jaxarm.Progress(config.horizon).update`. The
            horizon then runs in segments of that many records, from the host (three
            small programs instead of one, each cached across processes like any
            other); changing the sink does not recompile, and the results are the
            same as without it.

    Returns:
        `Rollout` with a leading batch axis on every array.
    """
    check_dtypes(arm=arm, cases=cases, reference=reference, model_arm=model_arm)
    check_case(cases)
    if np.ndim(cases.disturbance.onset) == 0:  # a scalar per case
        raise ValueError("simulate_batch takes a batch of cases (jaxarm.stack([...])), got one")
    check_joint_counts(arm, cases, reference, model_arm)
    check_reference_for(reference, config)  # here the settings are concrete
    batch = jax.tree.leaves(cases)[0].shape[0]
    batch_arm = len(arm.batch_shape) == 1
    if batch_arm and arm.batch_shape[0] != batch:
        raise ValueError(f"{arm.batch_shape[0]} arms for {batch} cases")
    check_records(config, batch)
    if progress is None:
        return _simulate_batch(arm, cases, reference, config, batch_arm, model_arm)
    if not callable(progress):
        raise ValueError(f"progress must be callable with the simulated time, got {progress!r}")
    return _simulate_batch_in_segments(arm, cases, reference, config, batch_arm, model_arm,
                                       progress)  # fmt: skip
