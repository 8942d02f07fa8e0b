"""Stopping on SIGINT or SIGTERM at any moment of a command, with its documented exit code.

Python runs a signal's handler in the main thread, between two bytecodes: a Ctrl-C while
XLA compiles or a computation runs waits for it, a KeyboardInterrupt raised inside JAX's
garbage-collection callback is printed and swallowed, and an interpreter that exits while
XLA's threads still compile can crash in their teardown (SIGSEGV after "interrupted"). So
the CLI blocks both signals in every thread (`install`, before JAX is imported: the threads
XLA starts later inherit the mask) and waits for them in a thread of its own. The first asks
the main thread to stop (a KeyboardInterrupt at its next bytecode, and again at each
`check`); if it has not left within `GRACE_SECONDS` (it is inside a compile or a
computation), or at a second signal, the process leaves at once. Either way it leaves by
`os._exit`, past the interpreter's teardown: the work in flight is lost, everything written
is whole (every result file is written aside and renamed into place), and a lock held dies
with the process.
"""

from __future__ import annotations

import _thread
import contextlib
import functools
import os
import signal
import sys
import threading
from collections.abc import Iterator

EXIT_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}  # 128 + the signal's number
WORDS = {signal.SIGINT: "interrupted", signal.SIGTERM: "terminated"}
GRACE_SECONDS = 3.0

_received: list[int] = []  # the first signal's number, once one arrived
_deferring = threading.Event()  # set while the main thread imports (see `deferred`)
_leaving = threading.Lock()


def received() -> int | None:
    """The signal that asked this process to stop, if one did."""
    return _received[0] if _received else None


def check() -> None:
    """Raises KeyboardInterrupt if a signal asked the process to stop: called between two
    pieces of work, it stops a run whose first KeyboardInterrupt something swallowed."""
    if _received:
        raise KeyboardInterrupt


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """While the main thread imports JAX and NumPy, a signal is held rather than raised
    there (a KeyboardInterrupt inside an extension's initialisation is printed by it, or
    turned into an ImportError); it is raised when the block ends."""
    _deferring.set()
    try:
        yield
    finally:
        _deferring.clear()
    check()


def exit_code() -> int:
    """130 after SIGINT (or a KeyboardInterrupt with no signal), 143 after SIGTERM."""
    return EXIT_CODES.get(received(), 130)


def words() -> str:
    return WORDS.get(received(), "interrupted")


def leave(code: int | None = None) -> None:
    """Flushes the standard streams and ends the process with `code` (default
    `exit_code()`), past the interpreter's teardown (see the module's docstring)."""
    if not _leaving.acquire(blocking=False):  # another thread is leaving already
        threading.Event().wait()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(exit_code() if code is None else code)


def install(name: str) -> bool:
    """Takes SIGINT and SIGTERM over for the process (see the module's docstring); `name`
    prefixes the message of a forced leave. Only from the main thread, before any other
    thread exists (a thread started earlier would keep the signals unblocked); False, and
    nothing changed, otherwise."""
    main = threading.current_thread() is threading.main_thread()
    if not main or threading.active_count() > 1 or not hasattr(signal, "pthread_sigmask"):
        return False
    signals = set(EXIT_CODES)
    signal.pthread_sigmask(signal.SIG_BLOCK, signals)
    sys.unraisablehook = functools.partial(_unraisable, sys.unraisablehook)
    threading.Thread(target=_watch, args=(name, signals), name="jaxarm-signals",
                     daemon=True).start()  # fmt: skip
    return True


def _unraisable(hook, unraisable) -> None:
    """A KeyboardInterrupt a callback swallowed (JAX's gc callback) is not printed: the
    stop it carried is taken at the next `check`, or by the grace period."""
    if _received and isinstance(unraisable.exc_value, KeyboardInterrupt):
        return
    hook(unraisable)


def _watch(name: str, signals: set) -> None:
    while True:
        signum = signal.sigwait(signals)
        if _received:  # a second signal: at once
            _force(name)
        _received.append(signum)
        if not _deferring.is_set():
            _thread.interrupt_main()  # a KeyboardInterrupt at the main thread's next bytecode
        timer = threading.Timer(GRACE_SECONDS, _force, args=(name,))
        timer.daemon = True
        timer.start()


def _force(name: str) -> None:
    try:
        sys.stderr.write(f"\n{name}: {words()}\n")
    except (OSError, ValueError):
        pass
    leave()
