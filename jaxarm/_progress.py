"""A dependency-free progress line on stderr."""

from __future__ import annotations

import sys
import time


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
        eta = (self.total - self.done) / rate if rate > 0 else float("nan")
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        self.stream.write(
            f"\r{self.label} [{bar}] {100 * frac:5.1f}% {self.done:g}/{self.total:g} {self.unit}"
            f"  {rate:.3g} {self.unit}/s  elapsed {elapsed:.0f}s  eta {eta:.0f}s  "
        )
        self.stream.flush()

    def close(self) -> None:
        if self.stream is not None:
            self.update(self.done)
            self.stream.write("\n")
            self.stream.flush()
