"""Several processes, one sweep: JAX's own distributed runtime, and what the sweep needs of it.

Every process runs the same command. `jax.distributed.initialize` joins them; then
`jax.devices()` lists every process's devices, each chunk's mesh spans them all, and
each process supplies only its own shards of the inputs. Process 0 alone touches the
output folder; it decides what is left to run and tells the others.
"""

from __future__ import annotations

import logging
import socket
import time

import jax
import numpy as np
from jax.experimental import multihost_utils

from ..base._errors import InputError

log = logging.getLogger(__name__)


def initialize(
    coordinator: str | None = None,
    num_processes: int | None = None,
    process_id: int | None = None,
    timeout: int = 120,
) -> None:
    """Joins this process to the others (`jax.distributed.initialize`), before any JAX work.

    With no arguments, JAX reads its environment (JAX_COORDINATOR_ADDRESS,
    JAX_NUM_PROCESSES, JAX_PROCESS_ID) or detects SLURM and Open MPI itself. On CPU
    the collectives go through gloo.

    Args:
        coordinator: "host:port" of process 0's coordinator.
        num_processes: how many processes take part.
        process_id: this process's index, 0 .. num_processes - 1.
        timeout: seconds to wait for every process to join.

    Raises:
        ValueError: for a timeout that is not a positive integer; if the coordinator does
            not answer within `timeout` (processes other than 0 check it first: JAX's
            runtime would abort the process instead).
    """
    if isinstance(timeout, bool) or not isinstance(timeout, int) or timeout < 1:
        raise InputError("timeout", f"must be a positive integer (seconds), got {timeout!r}")
    if coordinator is not None and process_id:
        _wait_for_coordinator(coordinator, timeout)
    elif coordinator is not None:
        log.info(f"jaxarm: process 0 of {num_processes}, waiting up to {timeout} s for the "
                 f"others at {coordinator}")  # fmt: skip
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    try:
        jax.distributed.initialize(
            coordinator_address=coordinator,
            num_processes=num_processes,
            process_id=process_id,
            initialization_timeout=timeout,
        )
    except Exception as err:  # the runtime raises several kinds; all mean "not joined"
        where = coordinator or "the coordinator from the environment"
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ValueError(
            f"could not join {where} within {timeout} s ({first}); start every process, "
            "with the same coordinator address and number of processes"
        ) from None


def _wait_for_coordinator(coordinator: str, timeout: float) -> None:
    host, _, port = coordinator.rpartition(":")
    if not host or not port.isdigit():
        raise InputError("coordinator", f"must be HOST:PORT, got {coordinator!r}")
    deadline = time.monotonic() + timeout
    while True:
        try:
            socket.create_connection((host, int(port)), timeout=1.0).close()
            return
        except OSError as err:
            if time.monotonic() > deadline:
                raise ValueError(
                    f"the coordinator {coordinator} did not answer within {timeout:g} s "
                    f"({err.strerror or err}); start process 0 first, or check the address"
                ) from None
            time.sleep(0.25)


def several() -> bool:
    """Whether this run has more than one process."""
    return jax.process_count() > 1


def is_main() -> bool:
    """Whether this is process 0, the one that reads and writes the output folder."""
    return jax.process_index() == 0


def check_same(identity: str, what: str) -> None:
    """Raises ValueError on every process unless all of them hold the same `identity`
    (a hex digest), compared before anything compiles."""
    if not several():
        return
    mine = np.asarray([int(identity[:15], 16)], np.int64)
    every = np.asarray(multihost_utils.process_allgather(mine)).reshape(-1)
    odd = [i for i, x in enumerate(every) if x != every[0]]
    if odd:
        raise ValueError(
            f"process(es) {odd} were started with a different {what} than process 0; "
            "run the same command on every process"
        )


def from_main(value: np.ndarray) -> np.ndarray:
    """Process 0's `value` on every process (same shape and dtype everywhere)."""
    if not several():
        return value
    return np.asarray(multihost_utils.broadcast_one_to_all(value))


def gather(tree):
    """A pytree of (possibly not fully addressable) arrays as NumPy arrays on every process."""
    if not several():
        return jax.tree.map(np.asarray, tree)
    return jax.tree.map(np.asarray, multihost_utils.process_allgather(tree, tiled=True))


def barrier(name: str) -> None:
    """Waits until every process gets here."""
    if several():
        multihost_utils.sync_global_devices(name)
