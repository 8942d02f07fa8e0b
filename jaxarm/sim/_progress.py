"""Progress of long runs: a dependency-free progress line, and channels out of jitted code.

A compiled rollout reports its simulated time through `jax.debug.callback`. The
callback cannot close over the caller's progress bar (that would bake the bar
into the compiled program, and a new bar would recompile it), so the rollout
carries a traced token instead: `progress_channel(sink)` registers `sink` under
a fresh token for the duration of a `with` block, and the callback looks the
sink up by token (the pattern of diffrax's progress meters).
"""

from __future__ import annotations

import contextlib
import itertools
import sys
import time
from collections.abc import Callable, Iterator
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..base import _interrupt as interrupt


class Progress:
    """Prints `label [#####.....] 50% 3/6 unit  12.3 unit/s  eta 4s` in place.

    Args:
        total: the amount of work.
        label: shown first.
        unit: what is counted.
        stream: where to print (default stderr); None prints nothing.
    """

    def __init__(self, total: float, label: str = "", unit: str = "", stream=sys.stderr):
        self.total, self.label, self.unit, self.stream = float(total), label, unit, stream
        self.start = time.perf_counter()
        self.done = 0.0
        self._last = -1.0
        self._first = None  # (time, done) at the first update: rates exclude compile time

    def update(self, done: float) -> None:
        interrupt.check()  # between two pieces of work: a stop asked for is taken here
        self.done = float(done)
        if self.stream is None:
            return
        now = time.perf_counter()
        if now - self._last < 0.2 and self.done < self.total:
            return
        self._last = now
        if self._first is None:
            self._first = (now, self.done)
        elapsed = now - self.start
        frac = min(1.0, self.done / self.total) if self.total else 1.0
        span = now - self._first[0]
        if self.done > self._first[1] and span > 0:  # rate since the first report: no compile
            rate = (self.done - self._first[1]) / span
        else:
            rate = self.done / elapsed if elapsed > 0 else 0.0
        eta = f"{(self.total - self.done) / rate:.0f}s" if rate > 0 else "--"
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        self.stream.write(
            f"\r{self.label} [{bar}] {100 * frac:5.1f}% {self.done:g}/{self.total:g} {self.unit}"
            f"  {rate:.3g} {self.unit}/s  elapsed {elapsed:.0f}s  eta {eta}  "
        )
        self.stream.flush()

    def close(self) -> None:
        if self.stream is not None:
            self.update(self.done)
            self.stream.write("\n")
            self.stream.flush()


class ProgressChannel(NamedTuple):
    """A traced handle on a progress sink, from `progress_channel`.

    Attributes:
        token: () int32 key of the sink.
    """

    token: jax.Array


_SINKS: dict[int, Callable[[float], None]] = {}
_TOKENS = itertools.count()


@contextlib.contextmanager
def progress_channel(sink: Callable[[float], None]) -> Iterator[ProgressChannel]:
    """Opens a channel to `sink` for the `with` block; pass the channel to `simulate`.

    Args:
        sink: called with the simulated time, s (e.g. `Progress.update`).

    Yields:
        `ProgressChannel`. Reports that arrive after the block are dropped, so
        block on the results inside it.
    """
    if not callable(sink):
        raise ValueError(f"progress must be callable with the simulated time, got {sink!r}")
    token = next(_TOKENS)
    _SINKS[token] = sink
    try:
        yield ProgressChannel(jnp.asarray(token, jnp.int32))
    finally:
        del _SINKS[token]


def _deliver(token, t) -> None:
    sink = _SINKS.get(int(np.asarray(token).flat[0]))
    if sink is not None:
        sink(float(np.max(np.asarray(t))))


def report_progress(channel: ProgressChannel, t) -> None:
    """Inside traced code: sends the simulated time `t` to the channel's sink."""
    jax.debug.callback(_deliver, channel.token, t)
