"""The machine and software a benchmark runs on, as a dict.

    python benchmarks/_machine.py      # prints it as JSON

`host()` reads /proc and `platform` only. `software()` imports JAX and asks for its devices,
which initialises the backend (on a GPU, JAX then takes most of the device's memory), so a
driver that starts benchmark processes (run.py, sweep.py, processes.py) asks for it in a
child process of its own: `describe_in_subprocess()`.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _memory_gib() -> float | None:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemTotal:"):
                    return round(int(line.split()[1]) / 2**20, 1)  # kB
    except OSError:
        pass
    return None


def host() -> dict:
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    return dict(
        cpu=_cpu_model(),
        logical_cpus=os.cpu_count(),
        usable_cpus=usable,
        memory_gib=_memory_gib(),
        platform=platform.platform(),
        python=platform.python_version(),
    )


def software() -> dict:
    """Versions of jaxarm, JAX, jaxlib and NumPy, and JAX's devices (initialises JAX)."""
    import jax
    import jaxlib
    import numpy

    import jaxarm

    devices = jax.devices()
    return dict(
        jaxarm=getattr(jaxarm, "__version__", None),
        jax=jax.__version__,
        jaxlib=jaxlib.__version__,
        numpy=numpy.__version__,
        backend=jax.default_backend(),
        devices=[f"{d.platform}:{d.id} {d.device_kind}" for d in devices],
        device_kinds=sorted({d.device_kind for d in devices}),
        environment={k: v for k, v in os.environ.items() if k.startswith(("XLA_", "JAX_"))},
    )


def describe() -> dict:
    return dict(host(), **software())


def describe_in_subprocess() -> dict:
    """describe() from a fresh process, so this one never initialises a JAX backend."""
    proc = subprocess.run(
        [sys.executable, os.path.abspath(__file__)], capture_output=True, text=True, check=True
    )
    return json.loads(proc.stdout)


def one_line(info: dict) -> str:
    """The machine in words, as the benchmark scripts print it."""
    memory = f", {info['memory_gib']:g} GiB" if info.get("memory_gib") else ""
    return (
        f"{info['cpu']}, {info['usable_cpus']} usable of {info['logical_cpus']} logical CPUs"
        f"{memory}; JAX {info['jax']} on {info['backend']} ({', '.join(info['device_kinds'])})"
    )


if __name__ == "__main__":
    print(json.dumps(describe()))
