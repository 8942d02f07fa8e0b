"""Worst cases by gradient: ascent over a sweep's uncertainty box, against random search.

For one controller, the box holds every continuous parameter of a sweep config
(uniform and loguniform bounds; a normal's low/high, or mean ± 3 std); discrete ones
(fixed, choice, grid) keep the values the sweep draws. K starts, drawn as the sweep
draws them, climb the metric together in one vmapped batch: each coordinate is the
sigmoid of a raw parameter onto its interval (log-scaled for loguniform), Adam on the
raw ones. The search runs the smoothed laws and metrics (`SimConfig(smooth=True)`);
what it finds is re-evaluated as printed, and that is what is reported. Random search
over the same box with the same compute (one gradient counted as its measured cost in
forward rollouts) is the baseline.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from ._closed_loop import SimConfig, vmap_simulate
from ._params import PARAMS, apply
from ._path import make_reference
from ._sweep_config import SweepConfig
from ._variants import make_variants, variant_batch

SEARCH_METRICS = ("max_error_after_onset", "e_t", "e_f", "peak_torque")


class Box(NamedTuple):
    """The continuous parameters searched, and their intervals.

    Attributes:
        names: parameter names (keys of `PARAMS`).
        low, high: (P,) bounds.
        log: (P,) bool, searched on a log scale (loguniform).
    """

    names: tuple[str, ...]
    low: np.ndarray
    high: np.ndarray
    log: np.ndarray

    def _scale(self, x, xp):
        """x on the search's scale: log for the log-scaled parameters, else as is."""
        return xp.where(self.log, xp.log(xp.where(self.log, x, 1.0)), x)

    def _unscale(self, y, xp):
        return xp.where(self.log, xp.exp(xp.where(self.log, y, 0.0)), y)

    def from_unit(self, u, xp=jnp):
        """(..., P) parameter values of points u in [0, 1]^P."""
        lo, hi = self._scale(self.low, xp), self._scale(self.high, xp)
        return self._unscale(lo + u * (hi - lo), xp)

    def values(self, raw):
        """(..., P) parameter values of raw coordinates (sigmoid onto the box)."""
        return self.from_unit(jax.nn.sigmoid(raw))

    def raw(self, values) -> np.ndarray:
        """The inverse of `values`, kept a little inside the box."""
        lo, hi = self._scale(self.low, np), self._scale(self.high, np)
        x = self._scale(np.asarray(values, float), np)
        u = np.clip((x - lo) / (hi - lo), 1e-3, 1 - 1e-3)
        return np.log(u) - np.log1p(-u)

    def centre(self) -> np.ndarray:
        """(P,) the nominal point: the middle (geometric middle for log scales)."""
        return np.asarray(self.from_unit(np.full(len(self.names), 0.5), np))


def uncertainty_box(config: SweepConfig, controller: int) -> Box:
    """The continuous parameters of `config` that apply to `controller`, with intervals.

    Raises:
        ValueError: if none is continuous (the box is empty).
    """
    names, low, high, log = [], [], [], []
    for name, d in config.params.items():
        if d.controllers is not None and controller not in d.controllers:
            continue
        if d.dist in ("uniform", "loguniform"):
            lo, hi = d.low, d.high
        elif d.dist == "normal":
            lo = d.mean - 3 * d.std if d.low is None else d.low
            hi = d.mean + 3 * d.std if d.high is None else d.high
            domain = PARAMS[name].domain
            lo, hi = max(lo, domain.low), min(hi, domain.high)
        else:
            continue  # fixed, choice, grid: the drawn values
        names.append(name)
        low.append(lo)
        high.append(hi)
        log.append(d.dist == "loguniform")
    if not names:
        raise ValueError(
            f"the uncertainty box of case {controller} is empty: its parameters are all fixed, "
            "choice or grid (give some a uniform, loguniform or normal distribution)"
        )
    return Box(tuple(names), np.asarray(low), np.asarray(high), np.asarray(log))


class Search(NamedTuple):
    """A worst-case search of one controller.

    Attributes:
        controller: the paper case.
        box: the box searched.
        history: (iterations + 1, K) smoothed metric per start, before each step and at the end.
        values: (K, P) each start's best point (its largest smoothed metric).
        printed: (K,) the metric at those points with the laws and metrics as printed
            (inf where the run diverged: the worst case there is).
        rollouts: forward-rollout equivalents spent (gradients counted at `gradient_cost`).
        gradient_cost: measured time of one gradient over one forward pass.
        random_values: (R, P) the random search's points (uniform in the box, log-uniform
            on log scales; R whole batches of K); random_printed: (R,) its metric as
            printed (inf: diverged).
        sensitivity: (P,) ∂metric/∂p × (high - low) at the box's centre (smoothed; the
            discrete parameters at the first start's draws).
        seconds: wall time.
    """

    controller: int
    box: Box
    history: np.ndarray
    values: np.ndarray
    printed: np.ndarray
    rollouts: float
    gradient_cost: float
    random_values: np.ndarray
    random_printed: np.ndarray
    sensitivity: np.ndarray
    seconds: float


class SearchProblem(NamedTuple):
    """One controller's search, compiled once: the box, the K drawn starts, and the
    metric as jitted functions of the (K, P) box values.

    Attributes:
        controller: the paper case.
        metric: the `Metrics` field searched.
        box: the box.
        drawn: (K, P) the starts' drawn values of the box parameters.
        args: (cases, arms, model_arm, reference) of the K starts (discrete draws applied).
        smooth: values -> (K,) smoothed metric.
        gradient: values -> ((sum, (K,) smoothed metric), (K, P) gradient).
        printed: values -> `Metrics` with the laws and metrics as printed.
    """

    controller: int
    metric: str
    box: Box
    drawn: np.ndarray
    args: tuple
    smooth: object
    gradient: object
    printed: object

    def printed_metric(self, values) -> np.ndarray:
        """(K,) the metric as printed; inf where the run diverged (the worst case there is)."""
        m = self.printed(jnp.asarray(values), *self.args)
        return np.where(np.asarray(m.diverged), np.inf, np.asarray(getattr(m, self.metric)))


def search_problem(
    config: SweepConfig,
    controller: int,
    *,
    metric: str = "max_error_after_onset",
    starts: int = 4,
    seed: int = 0,
    compiler_options: dict | None = None,
) -> SearchProblem:
    """The box of `controller` in `config`, its K starts drawn as the sweep draws them,
    and the metric's jitted functions (`compiler_options`: XLA options for their
    compiles, as in `prepare_chunk`).

    Raises:
        ValueError: for an unknown metric, a controller not in the config, starts < 1
            or an empty box, before anything compiles.
    """
    if metric not in SEARCH_METRICS:
        raise ValueError(f"metric must be one of {SEARCH_METRICS}, got {metric!r}")
    if controller not in config.controllers:
        raise ValueError(f"case {controller} is not among the config's {config.controllers}")
    if isinstance(starts, bool) or not isinstance(starts, int) or starts < 1:
        raise ValueError(f"--starts must be a positive integer, got {starts!r}")
    box = uncertainty_box(config, controller)
    sweep = config._replace(controllers=(controller,), variants=starts)
    variants = make_variants(sweep, seed)
    batch = variant_batch(variants, np.arange(starts))
    reference = make_reference(variants.arm, sweep.sim)
    as_jax = lambda t: None if t is None else jax.tree.map(jnp.asarray, t)
    args = (as_jax(batch.cases), as_jax(batch.arm), as_jax(batch.model_arm), reference)
    drawn = np.stack([batch.values[n] for n in box.names], axis=1)
    options = tuple(sorted((compiler_options or {}).items()))
    compiled = _compiled(sweep.sim, sweep.plant_varies, box.names, metric, options)
    return SearchProblem(controller, metric, box, drawn, args, *compiled)


@functools.lru_cache(maxsize=8)
def _compiled(sim, plant_varies: bool, names: tuple[str, ...], metric: str, options: tuple):
    """(smooth, gradient, printed) jitted once per program: every controller and every
    call with the same box and settings reuses the compiles (the values are arguments)."""
    smooth_metrics = _metrics_fn(sim, plant_varies, names, smooth=True)
    smooth = lambda values, *a: getattr(smooth_metrics(values, *a), metric)

    def total(values, *a):
        per_start = smooth(values, *a)
        return jnp.sum(per_start), per_start

    jit = functools.partial(jax.jit, compiler_options=dict(options) or None)
    return (
        jit(smooth),
        jit(jax.value_and_grad(total, has_aux=True)),
        jit(_metrics_fn(sim, plant_varies, names, smooth=False)),
    )


def _metrics_fn(sim: SimConfig, plant_varies: bool, names: tuple[str, ...], smooth: bool):
    """(values (K, P), cases, arms, model, reference) -> `Metrics` of the K runs."""
    sim = dataclasses.replace(sim, smooth=smooth, record=False)
    run = vmap_simulate(plant_varies)

    def metrics_of(values, cases, arms, model_arm, reference):
        for j, name in enumerate(names):
            cases, arms = apply(name, cases, arms, values[:, j])
        return run(arms, cases, reference, sim, model_arm, None).metrics

    return metrics_of


def worst_case_search(
    problem: SearchProblem,
    *,
    iterations: int = 10,
    learning_rate: float = 0.3,
    seed: int = 0,
    free: tuple[str, ...] | None = None,
    log=None,
) -> Search:
    """Gradient ascent of the problem's metric from its K starts, then random search over
    the same box with the same compute, and the sensitivities at the box's centre.

    Args:
        problem: from `search_problem`.
        iterations: Adam steps.
        learning_rate: on the raw (sigmoid) coordinates.
        seed: of the random search.
        free: search only these box parameters (the others stay at their draws).
        log: called with one line per iteration.

    Returns:
        `Search`.
    """
    if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 1:
        raise ValueError(f"--iterations must be a positive integer, got {iterations!r}")
    tic = time.perf_counter()
    box, args, starts = problem.box, problem.args, len(problem.drawn)
    mask = np.array([free is None or n in free for n in box.names], float)
    raw = jnp.asarray(box.raw(problem.drawn))
    optimizer = optax.adam(learning_rate)
    state = optimizer.init(raw)
    slope = jax.jit(lambda r: jax.jvp(box.values, (r,), (jnp.ones_like(r),))[1])  # elementwise
    history, best, best_metric = [], np.asarray(box.values(raw)), np.full(starts, -np.inf)
    grad_seconds = []
    for it in range(iterations + 1):
        values = box.values(raw)
        if it == iterations:  # the last point needs only its value
            per_start = np.asarray(problem.smooth(values, *args))
        else:
            t0 = time.perf_counter()
            (_, per_start), grad_v = problem.gradient(values, *args)
            per_start = np.asarray(per_start)
            grad_seconds.append(time.perf_counter() - t0)
        history.append(per_start)
        better = per_start > best_metric
        best = np.where(better[:, None], np.asarray(values), best)
        best_metric = np.where(better, per_start, best_metric)
        if it == iterations:
            break
        grad_raw = grad_v * slope(raw) * mask
        grad_raw = jnp.where(jnp.isfinite(grad_raw), grad_raw, 0.0)
        updates, state = optimizer.update(-grad_raw, state, raw)  # ascent
        raw = optax.apply_updates(raw, updates)
        if log is not None:
            log(f"case {problem.controller} iteration {it + 1}/{iterations}: {problem.metric} "
                f"{float(np.nanmax(per_start)):.5g} (best start, smoothed)")  # fmt: skip
    # one gradient in forward passes, both timed after their compiles
    t0 = time.perf_counter()
    jax.block_until_ready(problem.smooth(box.values(raw), *args))
    forward_s = time.perf_counter() - t0
    gradient_s = float(np.median(grad_seconds[1:])) if len(grad_seconds) > 1 else forward_s
    cost = max(1.0, gradient_s / forward_s)
    printed = problem.printed_metric(best)
    rollouts = starts * iterations * cost + starts  # the gradients and the last point

    budget = max(starts, starts * math.ceil(rollouts / starts))  # whole batches of K
    rng = np.random.default_rng([seed, 7])
    points = np.asarray(box.from_unit(rng.random((budget, len(box.names))), np))
    drawn = np.tile(problem.drawn, (budget // starts, 1))
    points = np.where(mask[None, :] > 0, points, drawn)
    random_printed = np.concatenate(
        [problem.printed_metric(points[k : k + starts]) for k in range(0, budget, starts)]
    )
    centre = np.tile(box.centre(), (starts, 1))
    _, grad_c = problem.gradient(jnp.asarray(centre), *args)
    sensitivity = np.asarray(grad_c)[0] * (box.high - box.low)
    return Search(
        problem.controller, box, np.asarray(history), best, printed, float(rollouts), cost,
        points, random_printed, sensitivity, time.perf_counter() - tic,
    )  # fmt: skip
