"""The search's two methods at equal compute: Adam ascent of the smoothed metric from the
K starts (`_Ascent`), and random search over the box (`_random_search`), its budget set by
a gradient's cost in forward passes (`_gradient_cost`); and the sensitivities at the box's
centre."""

from __future__ import annotations

import dataclasses
import math
import time
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
import numpy as np
import optax

if TYPE_CHECKING:
    from ._checkpoint import _Checkpoint
    from ._search import SearchProblem


@dataclasses.dataclass
class _Ascent:
    """The gradient ascent's state: Adam on the raw coordinates, from every start."""

    optimizer: optax.GradientTransformation
    raw: jax.Array  # (K, P) raw coordinates of the K starts
    state: optax.OptState
    history: list  # per iteration, (K,) metric of each start
    best: np.ndarray  # (K, P) values of each start's best point so far
    best_metric: np.ndarray  # (K,)
    grad_seconds: list  # wall time of each gradient after the first of a session

    @classmethod
    def resume(cls, problem: SearchProblem, optimizer, saved: dict) -> _Ascent:
        """From the drawn starts, or where a checkpoint left off."""
        box = problem.box
        raw = jnp.asarray(saved.get("raw", box.raw(problem.drawn)))
        state = optimizer.init(raw)
        if "raw" in saved:
            treedef = jax.tree.structure(state)
            state = jax.tree.unflatten(treedef, [jnp.asarray(saved[f"adam{i}"])
                                                 for i in range(treedef.num_leaves)])  # fmt: skip
        return cls(
            optimizer, raw, state, list(saved.get("history", [])),
            saved.get("values", np.asarray(box.values(raw))),
            saved.get("best_metric", np.full(len(problem.drawn), -np.inf)),
            list(saved.get("grad_seconds", [])),
        )  # fmt: skip

    def run(self, problem: SearchProblem, mask, iterations: int, store: _Checkpoint, log) -> None:
        """The steps left up to `iterations`, and the last point's metric."""
        box, args = problem.box, problem.args
        slope = jax.jit(lambda r: jax.jvp(box.values, (r,), (jnp.ones_like(r),))[1])  # elementwise
        first = len(self.history)
        for it in range(first, iterations + 1):
            values = box.values(self.raw)
            if it == iterations:  # the last point needs only its value
                per_start = np.asarray(problem.smooth(values, *args))
            else:
                t0 = time.perf_counter()
                (_, per_start), grad_v = problem.gradient(values, *args)
                per_start = np.asarray(per_start)
                if it > first:  # the first gradient of a session compiles
                    self.grad_seconds.append(time.perf_counter() - t0)
            self.history.append(per_start)
            better = per_start > self.best_metric
            self.best = np.where(better[:, None], np.asarray(values), self.best)
            self.best_metric = np.where(better, per_start, self.best_metric)
            if it < iterations:
                grad_raw = grad_v * slope(self.raw) * mask
                grad_raw = jnp.where(jnp.isfinite(grad_raw), grad_raw, 0.0)
                updates, self.state = self.optimizer.update(-grad_raw, self.state, self.raw)
                self.raw = optax.apply_updates(self.raw, updates)  # ascent: -grad above
                if log is not None:
                    log(f"case {problem.controller} iteration {it + 1}/{iterations}: "
                        f"{problem.metric} {float(np.nanmax(per_start)):.5g} (best start, "
                        "smoothed)")  # fmt: skip
            store.write(self)


def _gradient_cost(problem: SearchProblem, raw, grad_seconds: list) -> float:
    """One gradient in forward passes, both timed after their compiles (a search of one
    iteration timed no gradient after its compile: one is timed here)."""
    values = problem.box.values(raw)
    t0 = time.perf_counter()
    jax.block_until_ready(problem.smooth(values, *problem.args))
    forward_s = time.perf_counter() - t0
    if not grad_seconds:
        t0 = time.perf_counter()
        jax.block_until_ready(problem.gradient(values, *problem.args))
        grad_seconds = [time.perf_counter() - t0]
    gradient_s = float(np.median(grad_seconds))
    return max(1.0, gradient_s / forward_s)


def _random_search(problem: SearchProblem, mask, seed: int, rollouts: float, found: tuple,
                   save, log):  # fmt: skip
    """Random points of the box in whole batches of K, at least `rollouts` of them, and
    their printed metric and integration-limit flags (continuing `found`, two lists;
    `save(found)` after each batch)."""
    box, starts = problem.box, len(problem.drawn)
    budget = max(starts, starts * math.ceil(rollouts / starts))
    rng = np.random.default_rng([seed, 7])
    points = np.asarray(box.from_unit(rng.random((budget, len(box.names))), np))
    drawn = np.tile(problem.drawn, (budget // starts, 1))
    points = np.where(mask[None, :] > 0, points, drawn)
    for k in range(len(found[0]), budget, starts):
        metric, limited = problem.printed_check(points[k : k + starts])
        found[0].extend(metric)
        found[1].extend(limited)
        save(found)
        done = k // starts + 1
        if log is not None and done % max(1, budget // starts // 10) == 0:
            log(f"case {problem.controller} random search: {k + starts}/{budget} rollouts")
    return points, found


def _sensitivity(problem: SearchProblem) -> np.ndarray:
    """(P,) the metric's gradient at the box's centre, times each interval's width."""
    box = problem.box
    centre = np.tile(box.centre(), (len(problem.drawn), 1))
    _, grad_c = problem.gradient(jnp.asarray(centre), *problem.args)
    return np.asarray(grad_c)[0] * (box.high - box.low)
