"""Worst cases by gradient: ascent over a sweep's uncertainty box, against random search.

For one controller, the box holds every continuous parameter of a sweep config
(uniform and loguniform bounds; a normal's low/high, or mean ± 3 std); discrete ones
(fixed, choice, grid) keep the values the sweep draws. K starts, drawn as the sweep
draws them, climb the metric together in one vmapped batch: each coordinate is the
sigmoid of a raw parameter onto its interval (log-scaled for loguniform), Adam on the
raw ones. The search runs the smoothed laws and metrics (`SimConfig(smooth=True)`);
what it finds is re-evaluated as printed, and that is what is reported. Random search
over the same box with the same compute (one gradient counted as its measured cost in
forward rollouts) is the baseline. The two methods are in `_ascent`, the compiled
programs in `_programs`, the checkpoint that resumes a search in `_checkpoint`.
"""

from __future__ import annotations

import dataclasses
import json
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from ..base._enums import SearchMetric, parse
from ..base._errors import InputError
from ..sim._metrics import confirmed, needs_confirmation
from ..variants._config import SweepConfig
from ..variants._variants import make_variants, variant_batch
from ._ascent import _Ascent, _gradient_cost, _random_search, _sensitivity
from ._box import Box, uncertainty_box
from ._checkpoint import _Checkpoint, _read_checkpoint
from ._programs import _compiled, _Confirmation

AFTER_ONSET = ("max_error_after_onset", "settling_time")  # metrics after the onset only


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
            on log scales; R whole batches of K, point r run with start r mod K's other
            draws); random_printed: (R,) its metric as
            printed (inf: diverged).
        sensitivity: (P,) ∂metric/∂p × (high - low) at the box's centre (smoothed; the
            discrete parameters at the first start's draws).
        seconds: wall time.
        printed_limit, random_limit: (K,) and (R,) bool: runs a fixed step flagged
            diverged that a quarter of the step did not (their metric is the quarter
            step's; see `SearchProblem.printed_check`).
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
    printed_limit: np.ndarray
    random_limit: np.ndarray


class SearchProblem(NamedTuple):
    """One controller's search, compiled once: the box, the K drawn starts, and the
    metric as jitted functions of the (K, P) box values.

    Attributes:
        controller: the paper case.
        metric: the `Metrics` field searched.
        box: the box.
        drawn: (K, P) the starts' drawn values of the box parameters.
        args: (cases, arms, model_arm, reference) of the K starts: the draws of the
            parameters outside the box applied, the box's left at the base values.
        smooth: values -> (K,) smoothed metric.
        gradient: values -> ((sum, (K,) smoothed metric), (K, P) gradient).
        printed: values -> `Metrics` with the laws and metrics as printed.
        traces: values -> `Rollout` with records, as printed (compiled on first use).
        key: what defines the search (settings, box, draws), to match a checkpoint.
        confirm: values -> `Metrics` as printed at a quarter of a fixed step (None for
            the adaptive integrators), for the runs `printed` flags diverged.
        settings: the key's parts by name, as JSON data: a checkpoint of another search
            is refused naming the ones that differ.
    """

    controller: int
    metric: str
    box: Box
    drawn: np.ndarray
    args: tuple
    smooth: object
    gradient: object
    printed: object
    traces: object
    key: str
    confirm: object = None
    settings: dict | None = None

    def printed_check(self, values) -> tuple[np.ndarray, np.ndarray]:
        """((K,) the metric as printed, inf where the run diverged (the worst case there
        is); (K,) bool, runs at the integration limit). A fixed step's divergence, and a
        run beyond its stability (`SimConfig.stability_streak`), is re-run at a quarter
        of the step: one that diverges there is the system's divergence; one that does
        not was the integrator's, is at the limit, and takes the quarter step's metric.
        An adaptive pair's exhausted budget is at the limit as it stands."""
        values = jnp.asarray(values)
        m = jax.device_get(self.printed(values, *self.args))
        flagged = np.flatnonzero(needs_confirmation(m))
        if self.confirm is not None and len(flagged):
            again = jax.device_get(self.confirm(values))  # the K runs: one compiled shape
            m = confirmed(m, flagged, jax.tree.map(lambda a: np.asarray(a)[flagged], again))
        diverged = np.asarray(m.diverged, bool)
        limited = np.asarray(m.integration_limit, bool) & ~diverged
        metric = np.asarray(getattr(m, self.metric), float)
        return np.where(diverged, np.inf, metric), limited

    def printed_metric(self, values) -> np.ndarray:
        """(K,) the metric as printed; inf where the run diverged (see `printed_check`)."""
        return self.printed_check(values)[0]

    def records(self, values):
        """`Records` of the K runs at (K, P) `values`, laws and metrics as printed."""
        return jax.device_get(self.traces(jnp.asarray(values), *self.args).records)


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
    metric, box, sweep, variants, batch, drawn = _prepare(config, controller, metric, starts,
                                                          seed)  # fmt: skip
    reference = sweep.scene.reference(variants.arm, sweep.sim)
    as_jax = lambda t: None if t is None else jax.tree.map(jnp.asarray, t)
    args = (as_jax(batch.cases), as_jax(batch.arm), as_jax(batch.model_arm), reference)
    on_vehicle = ()  # the vehicles (batched when the study varies them) and their gains
    if sweep.scene.vehicle is not None:
        on_vehicle = (as_jax(batch.vehicle), as_jax(variants.station_gains))
    options = tuple(sorted((compiler_options or {}).items()))
    programs = lambda sim: _compiled(sim, sweep.plant_varies, box.names, metric, options,
                                     sweep.scene.vehicle, sweep.vehicle_varies)  # fmt: skip
    compiled = programs(sweep.sim)
    key = _problem_key(controller, metric, starts, seed, sweep, box, drawn)
    confirm, finer = None, sweep.sim.confirming()
    if finer is not None:
        confirm = _Confirmation(programs(finer)[2], args[:3], variants.arm, finer, sweep.scene,
                                on_vehicle)  # fmt: skip
    args += on_vehicle
    settings = _problem_settings(controller, metric, starts, seed, sweep, box, drawn)
    return SearchProblem(controller, metric, box, drawn, args, *compiled, key, confirm, settings)


def _check_defined(metric: str, batch, box: Box, horizon: float) -> None:
    """Refuses a metric after the onset where some start, or the box, switches the
    disturbance on at or after the horizon: it is undefined there (NaN)."""
    if metric not in AFTER_ONSET:
        return
    if "onset" in box.names:  # searched: the cases hold the base value, unapplied
        onsets = np.asarray([box.high[box.names.index("onset")]])
    else:
        onsets = np.asarray(batch.cases.disturbance.onset, float)
    if np.any(onsets >= horizon):
        raise InputError(
            "metric",
            f"{metric} is undefined where the disturbance switches on at or after the "
            f"horizon ({float(np.max(onsets)):g} s >= {horizon:g} s): lengthen the horizon "
            "or move the onset",
        )


def _problem_key(controller, metric, starts, seed, sweep, box, drawn) -> str:
    return repr((controller, metric, starts, seed, sweep.sim, box.names, drawn.tolist(),
                 box.low.tolist(), box.high.tolist()))  # fmt: skip


def _search_key(problem_key, iterations, learning_rate, seed, free, gradient_cost) -> str:
    return repr((problem_key, iterations, learning_rate, seed, free, gradient_cost))


def _problem_settings(controller, metric, starts, seed, sweep, box, drawn) -> dict:
    """`_problem_key`'s parts by name (JSON data)."""
    sim = {f.name: getattr(sweep.sim, f.name) for f in dataclasses.fields(sweep.sim)}
    return json.loads(json.dumps(dict(
        case=controller, metric=metric, starts=starts, seed=seed, sim=sim,
        box=dict(parameters=list(box.names), low=box.low.tolist(), high=box.high.tolist()),
        draws=np.asarray(drawn).tolist(),
    ), default=str))  # fmt: skip


def _search_settings(problem_settings, iterations, learning_rate, free, gradient_cost) -> dict:
    """`_search_key`'s parts by name (JSON data)."""
    return json.loads(json.dumps(dict(
        problem_settings or {}, iterations=iterations, learning_rate=learning_rate,
        free=None if free is None else list(free), gradient_cost=gradient_cost,
    ), default=str))  # fmt: skip


def check_search(
    config: SweepConfig,
    controller: int,
    metric: str,
    starts: int,
    seed: int = 0,
    *,
    checkpoint: str | None = None,
    iterations: int = 10,
    learning_rate: float = 0.3,
    free: tuple[str, ...] | None = None,
    gradient_cost: float | None = None,
) -> None:
    """Every check of `search_problem`, and that `checkpoint` (if it exists) holds this
    search, without a reference or a compile: a command checks all its searches before
    the first runs. The keywords are `worst_case_search`'s.

    Raises:
        ValueError: as `search_problem`, or for a checkpoint of another search.
    """
    metric, box, sweep, _, _, drawn = _prepare(config, controller, metric, starts, seed)
    key = _problem_key(controller, metric, starts, seed, sweep, box, drawn)
    settings = _search_settings(
        _problem_settings(controller, metric, starts, seed, sweep, box, drawn),
        iterations, learning_rate, free, gradient_cost,
    )  # fmt: skip
    _read_checkpoint(checkpoint, _search_key(key, iterations, learning_rate, seed, free,
                                             gradient_cost), settings)  # fmt: skip


def _prepare(config: SweepConfig, controller: int, metric: str, starts: int, seed: int):
    """(metric, box, the one-controller sweep, its variants, the starts' batch, the starts'
    (K, P) values in the box), checked."""
    metric = parse(SearchMetric, metric, "metric")
    if controller not in config.controllers:
        raise ValueError(f"case {controller} is not among the config's {config.controllers}")
    if isinstance(starts, bool) or not isinstance(starts, int) or starts < 1:
        raise InputError("starts", f"must be a positive integer, got {starts!r}")
    box = uncertainty_box(config, controller)
    sweep = config._replace(controllers=(controller,), variants=starts)
    variants = make_variants(sweep, seed)
    batch = variant_batch(variants, np.arange(starts), unapplied=box.names)
    _check_defined(metric, batch, box, sweep.sim.horizon)
    drawn = np.stack([batch.values[n] for n in box.names], axis=1)
    return metric, box, sweep, variants, batch, drawn


def worst_case_search(
    problem: SearchProblem,
    *,
    iterations: int = 10,
    learning_rate: float = 0.3,
    seed: int = 0,
    free: tuple[str, ...] | None = None,
    log=None,
    checkpoint: str | None = None,
    gradient_cost: float | None = None,
) -> Search:
    """Gradient ascent of the problem's metric from its K starts, then random search over
    the same box with the same compute, and the sensitivities at the box's centre.

    Args:
        problem: from `search_problem`.
        iterations: Adam steps.
        learning_rate: on the raw (sigmoid) coordinates.
        seed: of the random search.
        free: search only these box parameters (the others stay at their draws).
        log: called with one line per iteration and per tenth of the random search.
        checkpoint: an .npz path written after every step (atomically): a search
            interrupted and called again with the same arguments resumes where it
            stopped, and a finished one is read back, not rerun.
        gradient_cost: one gradient's cost in forward rollouts, which sets the random
            search's budget. None: measured once (wall time of a gradient over a forward
            pass, both compiled; stored in the checkpoint, so a resumed search keeps it);
            a number (at least 1) makes a rerun from scratch give the same report.

    Returns:
        `Search`.

    Raises:
        ValueError: for bad iterations, or a checkpoint of another search.
    """
    if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 1:
        raise InputError("iterations", f"must be a positive integer, got {iterations!r}")
    if gradient_cost is not None and not (
        isinstance(gradient_cost, int | float) and math.isfinite(gradient_cost)
        and gradient_cost >= 1 and not isinstance(gradient_cost, bool)
    ):  # fmt: skip
        raise InputError("gradient_cost", f"must be a number >= 1, got {gradient_cost!r}")
    key = _search_key(problem.key, iterations, learning_rate, seed, free, gradient_cost)
    settings = _search_settings(problem.settings, iterations, learning_rate, free, gradient_cost)
    saved = _read_checkpoint(checkpoint, key, settings)
    if "sensitivity" in saved:
        return _search_from(problem, problem.box, saved)
    store = _Checkpoint(checkpoint, key, float(saved.get("seconds", 0.0)), settings)
    mask = np.array([free is None or n in free for n in problem.box.names], float)
    ascent = _Ascent.resume(problem, optax.adam(learning_rate), saved)
    ascent.run(problem, mask, iterations, store, log)
    if gradient_cost is not None:
        cost = float(gradient_cost)
    elif "cost" in saved:
        cost = float(saved["cost"])
    else:
        cost = _gradient_cost(problem, ascent.raw, ascent.grad_seconds)
    if "printed" in saved:
        printed, printed_limit = saved["printed"], saved["printed_limit"]
    else:
        printed, printed_limit = problem.printed_check(ascent.best)
    starts = len(problem.drawn)
    rollouts = starts * iterations * cost + starts  # the gradients and the last point
    done = dict(cost=cost, printed=printed, printed_limit=printed_limit)
    found = (list(saved.get("random_printed", [])), list(saved.get("random_limit", [])))
    save = lambda found: store.write(ascent, **done, random_printed=np.asarray(found[0]),
                                     random_limit=np.asarray(found[1], bool))  # fmt: skip
    points, (random_printed, random_limit) = _random_search(
        problem, mask, seed, rollouts, found, save, log
    )
    result = dict(**done, random_printed=np.asarray(random_printed),
                  random_limit=np.asarray(random_limit, bool), random_values=points,
                  rollouts=rollouts, sensitivity=_sensitivity(problem),
                  seconds=store.seconds())  # fmt: skip
    store.write(ascent, **result)
    history = np.asarray(ascent.history)
    return _search_from(problem, problem.box, dict(history=history, values=ascent.best, **result))


def _search_from(problem: SearchProblem, box: Box, f: dict) -> Search:
    return Search(
        problem.controller, box, np.asarray(f["history"]), np.asarray(f["values"]),
        np.asarray(f["printed"]), float(f["rollouts"]), float(f["cost"]),
        np.asarray(f["random_values"]), np.asarray(f["random_printed"]),
        np.asarray(f["sensitivity"]), float(f["seconds"]),
        np.asarray(f["printed_limit"], bool), np.asarray(f["random_limit"], bool),
    )  # fmt: skip
