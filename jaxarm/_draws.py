"""Deterministic draws of a sweep's parameters: distributions, grids, per-variant streams.

Variant i's value of a parameter depends on (its distribution, the seed, i)
alone, so a resumed or longer sweep redraws exactly what a shorter one drew.
"""

from __future__ import annotations

import math
import statistics
import zlib
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ._params import PARAMS

if TYPE_CHECKING:
    from ._sweep_config import SweepConfig

# dist -> (required keys, optional keys); "controllers" is allowed for every dist.
DISTRIBUTIONS = {
    "fixed": (("value",), ()),
    "uniform": (("low", "high"), ()),
    "loguniform": (("low", "high"), ()),
    "normal": (("mean", "std"), ("low", "high")),
    "choice": (("values",), ("weights",)),
    "grid": (("values",), ()),
}


class Distribution(NamedTuple):
    """How one parameter is drawn (unused fields are None).

    Attributes:
        dist: "fixed", "uniform", "loguniform", "normal", "choice" or "grid".
        value: fixed value.
        low, high: bounds of uniform and loguniform; optional truncation of normal.
        mean, std: of normal.
        values: candidates of choice; points of grid (grids combine as a
            Cartesian product, the first grid parameter varying slowest; variant
            i takes point i mod the product's size).
        weights: optional relative weights of choice.
        controllers: the cases the parameter applies to (None: all); the others
            keep their own value.
    """

    dist: str
    value: float | None = None
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    std: float | None = None
    values: tuple[float, ...] | None = None
    weights: tuple[float, ...] | None = None
    controllers: tuple[int, ...] | None = None


def grid_size(params: dict[str, Distribution]) -> int:
    """Number of points of the Cartesian product of the grid parameters (1 if none)."""
    return math.prod(len(d.values) for d in params.values() if d.dist == "grid")


def normal_mass(d: Distribution) -> tuple[float, float]:
    """(Φ(a), Φ(b)) of the truncation bounds, standardised."""
    unit = statistics.NormalDist()
    lo = 0.0 if d.low is None else unit.cdf((d.low - d.mean) / d.std)
    hi = 1.0 if d.high is None else unit.cdf((d.high - d.mean) / d.std)
    return lo, hi


def uniforms(seed: int, name: str, count: int) -> np.ndarray:
    """(count,) numbers in (0, 1): entry i depends on (seed, name, i) only."""
    rng = np.random.default_rng([seed, zlib.crc32(name.encode())])
    return rng.random(count) + 2.0**-54  # random() is k 2^-53, k < 2^53: keep off 0 and 1


def _draw(d: Distribution, u: np.ndarray) -> np.ndarray:
    if d.dist == "fixed":
        return np.full(u.shape, d.value)
    if d.dist == "uniform":
        return d.low + u * (d.high - d.low)
    if d.dist == "loguniform":
        return np.exp(math.log(d.low) + u * (math.log(d.high) - math.log(d.low)))
    if d.dist == "normal":
        lo, hi = normal_mass(d)
        inv = statistics.NormalDist(d.mean, d.std).inv_cdf
        x = np.array([inv(p) for p in lo + u * (hi - lo)])
        low = -math.inf if d.low is None else d.low
        high = math.inf if d.high is None else d.high
        return np.clip(x, low, high)  # only rounding can step outside
    if d.dist == "choice":
        weights = np.ones(len(d.values)) if d.weights is None else np.asarray(d.weights)
        cdf = np.cumsum(weights) / np.sum(weights)
        index = np.minimum(np.searchsorted(cdf, u, side="right"), len(d.values) - 1)
        return np.asarray(d.values)[index]
    raise ValueError(f"no random draw for dist {d.dist!r}")


def sample_variants(config: SweepConfig, seed: int) -> dict[str, np.ndarray]:
    """Every variant's parameter values, checked against their domains.

    Variant i's value of parameter p depends only on (p's distribution, seed, i)
    (grids: on i and the grid), so the first k variants of a longer sweep are
    those of a shorter one.

    Args:
        config: the sweep.
        seed: non-negative integer.

    Returns:
        name -> (variants,) float64 values, in `config.params` order.

    Raises:
        ValueError: for a bad seed, or a drawn value outside its parameter's domain.
    """
    if not isinstance(seed, int | np.integer) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    n = config.variants
    index = np.arange(n)
    out: dict[str, np.ndarray] = {}
    grid = [(k, d) for k, d in config.params.items() if d.dist == "grid"]
    point = index % grid_size(config.params)
    for name, d in reversed(grid):  # the last grid parameter varies fastest
        out[name] = np.asarray(d.values)[point % len(d.values)]
        point = point // len(d.values)
    for name, d in config.params.items():
        if d.dist != "grid":
            out[name] = _draw(d, uniforms(int(seed), name, n))
    for name in config.params:
        ok = PARAMS[name].domain.contains(out[name])
        if not ok.all():
            i = int(np.argmin(ok))
            raise ValueError(
                f"params.{name}: variant {i} drew {out[name][i]:g}, impossible for {name} "
                f"(domain {PARAMS[name].domain}); bound the distribution with low/high"
            )
    return {name: out[name].astype(np.float64) for name in config.params}
