"""Compiling jaxarm's programs: the XLA options they compile with, JAX's persistent
compilation cache, and a report per compiled program.

A closed-loop program takes seconds to compile and the same program is compiled again by
every new process; with the cache on, a second process loads it from disk instead. The CLI
turns it on (unless `JAXARM_COMPILE_CACHE=off` or `--no-compile-cache`); library users call
`enable_compile_cache()` once, before their first jitted call. Nothing here runs at import:
the options are chosen when a program is first compiled, on the backend of that moment.
"""

from __future__ import annotations

import functools
import importlib.metadata
import os
from collections.abc import Callable

# XLA options of every jaxarm program on the CPU backend. XLA's classic CPU emitters compile
# a closed loop in about half the time of its newer fusion emitters, and run it as fast
# (benchmarks/compile.py measures both side by side). Other backends get XLA's defaults.
CPU_COMPILER_OPTIONS = {"xla_cpu_use_fusion_emitters": False}


def compiler_options(extra: dict | None = None) -> dict | None:
    """The XLA options of a jaxarm program: `CPU_COMPILER_OPTIONS` on the CPU backend, then
    `extra` (the caller's, which win); None when there are none."""
    import jax

    base = CPU_COMPILER_OPTIONS if jax.default_backend() == "cpu" else {}
    return {**base, **(extra or {})} or None


class LazyJit:
    """`jax.jit(fn, compiler_options=compiler_options(), **jit_kwargs)`, made on first use
    (so that importing jaxarm chooses no backend). Calls, `.lower`, `.trace` and every other
    attribute go to the jitted function. Called on traced values (inside the caller's own
    `jax.jit`, `vmap` or `grad`) it is the plain `jax.jit(fn, **jit_kwargs)`: JAX takes
    compiler options on the outermost jit only, and the caller's program is compiled whole
    with the caller's options."""

    def __init__(self, fn: Callable, **jit_kwargs):
        functools.update_wrapper(self, fn)
        self._fn, self._jit_kwargs = fn, jit_kwargs
        self._jitted = self._nested = None

    def jitted(self):
        """The top-level jitted function, with jaxarm's compiler options."""
        if self._jitted is None:
            import jax

            options = compiler_options()
            self._jitted = jax.jit(self._fn, compiler_options=options, **self._jit_kwargs)
        return self._jitted

    def _inner(self):
        if self._nested is None:
            import jax

            self._nested = jax.jit(self._fn, **self._jit_kwargs)
        return self._nested

    def __call__(self, *args, **kwargs):
        import jax

        traced = any(isinstance(x, jax.core.Tracer) for x in jax.tree.leaves((args, kwargs)))
        return (self._inner() if traced else self.jitted())(*args, **kwargs)

    def __getattr__(self, name):
        if name.startswith("__"):
            raise AttributeError(name)
        return getattr(self.jitted(), name)


def lazy_jit(fn: Callable | None = None, **jit_kwargs):
    """`LazyJit` as a decorator: `@lazy_jit(static_argnames=...)` or `@lazy_jit`."""
    if fn is None:
        return lambda f: LazyJit(f, **jit_kwargs)
    return LazyJit(fn, **jit_kwargs)


# The environment variable that turns the cache off ("off", "0", "false", "no") or names its
# folder (any other value).
ENV = "JAXARM_COMPILE_CACHE"
_OFF = {"off", "0", "false", "no"}
# Every program is written to the cache, however fast it compiles (JAX's own default skips
# those under 1 s, for remote file systems): a run's small programs (the reference, the
# initial IK, random draws) together take seconds to compile, and each loads from a local
# disk in milliseconds.
MIN_COMPILE_SECONDS = 0.0
# Programs that compile in less than this are not named on the progress output, one by one.
REPORT_MIN_SECONDS = 1.0


def default_cache_dir() -> str:
    """`$XDG_CACHE_HOME/jaxarm/<versions>` (else `~/.cache/jaxarm/<versions>`): one folder per
    jaxarm, JAX and jaxlib version, so that an upgrade starts a new folder and the old one can
    be deleted whole."""
    import jax
    import jaxlib

    root = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    version = importlib.metadata.version("jaxarm")
    name = f"jaxarm-{version}-jax-{jax.__version__}-jaxlib-{jaxlib.__version__}"
    return os.path.join(root, "jaxarm", name)


def cache_setting() -> str | None:
    """The folder `JAXARM_COMPILE_CACHE` asks for: None when it says off, the default folder
    when it is unset or empty."""
    value = os.environ.get(ENV, "").strip()
    if value.lower() in _OFF:
        return None
    return value or default_cache_dir()


def enable_compile_cache(path: str | os.PathLike | None = None) -> str:
    """Turns on JAX's persistent compilation cache and returns its folder.

    Every program is written there (`MIN_COMPILE_SECONDS`), and every later process that
    compiles the same program (same code, shapes, settings, JAX and jaxlib) loads it
    instead. Call it once, before the first jitted call; a folder that JAX already uses
    (`JAX_COMPILATION_CACHE_DIR`, or an earlier call) is kept, since JAX reads the setting
    once per process.

    Args:
        path: the folder (created if missing); default `default_cache_dir()`.
    """
    import jax

    current = jax.config.jax_compilation_cache_dir
    if current:
        return current
    folder = os.fspath(path) if path is not None else default_cache_dir()
    os.makedirs(folder, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", folder)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_SECONDS)
    return folder


# JAX's monitoring events: the span of each program's compile (a cache hit included), the
# hit itself and, with it, the compile time the cache entry saved and its retrieval's time,
# all recorded inside that span.
_COMPILE = "/jax/core/compile/backend_compile_duration"
_HIT = "/jax/compilation_cache/cache_hits"
_SAVED = "/jax/compilation_cache/compile_time_saved_sec"
_RETRIEVAL = "/jax/compilation_cache/cache_retrieval_time_sec"


class CompileReport:
    """Says, for each program XLA compiles while it is active, "NAME: compiled in X s" or
    "NAME: loaded from the compile cache in X s" to `say`. Programs that compiled in under
    `min_seconds` are not named (a loaded one by the compile time its entry records, whole
    seconds), but they are counted: `summary()` sums every program. Use as a context
    manager; `events` keeps (name, seconds, from_cache) of every program."""

    def __init__(self, say: Callable[[str], None], min_seconds: float = REPORT_MIN_SECONDS):
        self.say, self.min_seconds = say, min_seconds
        self.events: list[tuple[str, float, bool]] = []
        self._hit = False
        self._first_compile = 0.0  # of the program being loaded: its entry's compile time

    def _on_event(self, event: str, **_) -> None:
        if event == _HIT:
            self._hit = True

    def _on_duration(self, event: str, seconds: float, fun_name: str | None = None, **_):
        if event in (_SAVED, _RETRIEVAL):  # their sum is the compile time the entry records
            self._first_compile += seconds
            return
        if event != _COMPILE:
            return
        hit, self._hit = self._hit, False
        first_compile, self._first_compile = self._first_compile, 0.0
        name = _program_name(fun_name)
        self.events.append((name, seconds, hit))
        if (first_compile if hit else seconds) >= self.min_seconds:
            how = "loaded from the compile cache" if hit else "compiled"
            self.say(f"{name}: {how} in {seconds:.1f} s")

    def summary(self) -> str:
        """'programs: N compiled in X s, M loaded from the compile cache in Y s'."""
        compiled = [s for _, s, hit in self.events if not hit]
        loaded = [s for _, s, hit in self.events if hit]
        return (
            f"programs: {len(compiled)} compiled in {sum(compiled):.1f} s, "
            f"{len(loaded)} loaded from the compile cache in {sum(loaded):.1f} s"
        )

    def __enter__(self) -> CompileReport:
        import jax

        jax.monitoring.register_event_listener(self._on_event)
        jax.monitoring.register_event_duration_secs_listener(self._on_duration)
        return self

    def __exit__(self, *exc) -> None:
        import jax

        jax.monitoring.unregister_event_listener(self._on_event)
        jax.monitoring.unregister_event_duration_listener(self._on_duration)


def _program_name(fun_name: str | None) -> str:
    """'jit(_simulate_batch)' -> 'simulate_batch': the jitted function's own name."""
    name = fun_name or "program"
    while name.startswith("jit(") and name.endswith(")"):
        name = name[4:-1]
    return name.lstrip("_") or "program"
