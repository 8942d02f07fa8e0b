"""Shared helpers for the benchmark scripts: timing and the machine's description."""

from __future__ import annotations

import resource
import time

import jax
import jax.numpy as jnp
from _machine import describe, one_line

import jaxarm as ja


def machine() -> str:
    """The machine in one line (this process's JAX: it initialises the backend)."""
    x64 = "on" if jax.config.jax_enable_x64 else "off"
    return f"{one_line(describe())}; x64 {x64}"


def best_of(fn, *args, repeat: int = 5, number: int = 1) -> float:
    """Best wall time of `number` calls, over `repeat` tries, seconds per call."""
    jax.block_until_ready(fn(*args))
    best = float("inf")
    for _ in range(repeat):
        tic = time.perf_counter()
        for _ in range(number):
            out = fn(*args)
        jax.block_until_ready(out)
        best = min(best, (time.perf_counter() - tic) / number)
    return best


def peak_memory_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def closed_loop_batch(arm, batch: int, config, reference, timings: dict | None = None):
    """(run, compiled): the closed loop of `batch` variants (case 4 alone at batch 1,
    else cases 1-5 interleaved), plant = controller's model; run() calls the compiled
    `jit(vmap(simulate))` on its inputs, compiled with jaxarm's compiler options as the
    library's own programs are. `timings`, if given, receives the seconds spent building
    the batch of cases (`build_s`), tracing and lowering (`lower_s`) and compiling
    (`compile_s`), apart."""
    tic = time.perf_counter()
    cases = ja.stack([ja.paper_case(4 if batch == 1 else 1 + k % 5) for k in range(batch)])
    jax.block_until_ready(cases)
    built = time.perf_counter()
    simulate = jax.jit(ja.vmap_simulate(batch_arm=False), static_argnums=3,
                       compiler_options=ja.base.compiler_options())  # fmt: skip
    lowered = simulate.lower(arm, cases, reference, config, None, None)
    traced = time.perf_counter()
    compiled = lowered.compile()
    if timings is not None:
        timings.update(build_s=built - tic, lower_s=traced - built,
                       compile_s=time.perf_counter() - traced)  # fmt: skip
    return (lambda: compiled(arm, cases, reference, None, None)), compiled


def case4_step(arm, config):
    """(step, case, state): one RK4 step of case 4's closed loop from its first reference
    instant, step(case, state) -> state, and case 4 with its initial state."""
    reference = ja.make_reference(arm, config)
    case = ja.paper_case(4)
    state = ja.initial_state(arm, case, reference)
    fs0 = jnp.zeros(6, state.q.dtype)
    inputs = (reference.time[0], (reference.q[0], reference.qd[0], reference.qdd[0]))

    def step(case, x):
        rhs = lambda u, y: ja.loop_dynamics(arm, case, config, fs0, u, y)[0]
        return ja.rk4_step(rhs, x, config.step, (inputs,) * 3)

    return step, case, state
