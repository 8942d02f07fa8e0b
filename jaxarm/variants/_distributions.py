"""Deterministic draws of a sweep's parameters: distributions, grids, per-variant streams.

Variant i's value of a parameter depends on (its distribution, the seed, i)
alone, so a resumed or longer sweep redraws exactly what a shorter one drew.
"""

from __future__ import annotations

import math
import statistics
import zlib
from typing import NamedTuple

import numpy as np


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

    @property
    def kind(self) -> _Kind:
        return KINDS[self.dist]

    def draw(self, u: np.ndarray) -> np.ndarray:
        """The values at uniforms `u` in (0, 1) (not for grids: see `sample_variants`)."""
        return self.kind.draw(self, u)

    def check(self, where: str, name: str, domain) -> None:
        """ValueError naming `where` unless every value this can give lies in `domain`."""

        def inside(key: str, value: float) -> None:
            if not domain.contains(value):
                raise ValueError(
                    f"{where}.{key} = {value:g} is impossible: {name} lies in {domain}"
                )

        if self.low is not None and self.high is not None and not self.low < self.high:
            raise ValueError(f"{where}: low = {self.low:g} must be below high = {self.high:g}")
        self.kind.check(self, where, inside)
        if self.weights is not None:
            if len(self.weights) != len(self.values):
                raise ValueError(
                    f"{where}.weights has {len(self.weights)} entries for {len(self.values)} values"
                )
            if any(w < 0 for w in self.weights) or not sum(self.weights) > 0:
                raise ValueError(f"{where}.weights must be non-negative and not all zero")

    def interval(self, domain) -> tuple[float, float, bool] | None:
        """(low, high, log scale) of the interval a worst-case search spans, or None for
        the distributions of separate values (fixed, choice, grid)."""
        return self.kind.interval(self, domain)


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


def current_realizations(seed: int, count: int, modes: int) -> np.ndarray:
    """(count, 2, modes) draws of a varying current (`Arm.current_draws`), one per
    variant: entry i depends on (seed, i) only."""
    rng = np.random.default_rng([seed, zlib.crc32(b"current_draws")])
    return rng.random((count, 2, modes))


class _Kind:
    """What one kind of distribution needs, knows and draws."""

    required: tuple[str, ...] = ()
    optional: tuple[str, ...] = ()

    def check(self, d: Distribution, where: str, inside) -> None:
        pass

    def draw(self, d: Distribution, u: np.ndarray) -> np.ndarray:
        raise ValueError(f"no random draw for dist {d.dist!r}")

    def interval(self, d: Distribution, domain) -> tuple[float, float, bool] | None:
        return None


class _Fixed(_Kind):
    required = ("value",)

    def check(self, d, where, inside):
        inside("value", d.value)

    def draw(self, d, u):
        return np.full(u.shape, d.value)


class _Uniform(_Kind):
    required = ("low", "high")

    def check(self, d, where, inside):
        inside("low", d.low)
        inside("high", d.high)

    def draw(self, d, u):
        return d.low + u * (d.high - d.low)

    def interval(self, d, domain):
        return d.low, d.high, False


class _LogUniform(_Uniform):
    def check(self, d, where, inside):
        super().check(d, where, inside)
        if d.low <= 0:
            raise ValueError(f"{where}.low must be positive for loguniform, got {d.low:g}")

    def draw(self, d, u):
        return np.exp(math.log(d.low) + u * (math.log(d.high) - math.log(d.low)))

    def interval(self, d, domain):
        return d.low, d.high, True


class _Normal(_Kind):
    required = ("mean", "std")
    optional = ("low", "high")

    def check(self, d, where, inside):
        if not d.std > 0:
            raise ValueError(f"{where}.std must be positive, got {d.std:g}")
        for key in ("low", "high"):
            if getattr(d, key) is not None:
                inside(key, getattr(d, key))
        lo, hi = normal_mass(d)
        if not hi > lo:
            raise ValueError(f"{where}: the truncation [low, high] holds no probability")

    def draw(self, d, u):
        lo, hi = normal_mass(d)
        inv = statistics.NormalDist(d.mean, d.std).inv_cdf
        x = np.array([inv(p) for p in lo + u * (hi - lo)])
        low = -math.inf if d.low is None else d.low
        high = math.inf if d.high is None else d.high
        return np.clip(x, low, high)  # only rounding can step outside

    def interval(self, d, domain):
        """The truncation bounds where given; a missing one is the truncated
        distribution's quantile at the mass of mean ± 3 std (exactly mean ± 3 std
        without truncation), so the interval always lies on the side its mass does.
        Clipped to the parameter's domain (the box's check refuses an open end)."""
        lo_mass, hi_mass = normal_mass(d)
        tail = statistics.NormalDist().cdf(-3.0)
        quantile = statistics.NormalDist(d.mean, d.std).inv_cdf
        at = lambda p: quantile(lo_mass + p * (hi_mass - lo_mass))
        lo = at(tail) if d.low is None else d.low
        hi = at(1 - tail) if d.high is None else d.high
        return max(lo, domain.low), min(hi, domain.high), False


class _Values(_Kind):
    required = ("values",)

    def check(self, d, where, inside):
        for i, v in enumerate(d.values):
            inside(f"values[{i}]", v)


class _Choice(_Values):
    optional = ("weights",)

    def draw(self, d, u):
        weights = np.ones(len(d.values)) if d.weights is None else np.asarray(d.weights)
        cdf = np.cumsum(weights) / np.sum(weights)
        index = np.minimum(np.searchsorted(cdf, u, side="right"), len(d.values) - 1)
        return np.asarray(d.values)[index]


# Every kind of distribution by its `dist` name: the one place each kind's keys, checks,
# draws and search interval are written.
KINDS: dict[str, _Kind] = {
    "fixed": _Fixed(),
    "uniform": _Uniform(),
    "loguniform": _LogUniform(),
    "normal": _Normal(),
    "choice": _Choice(),
    "grid": _Values(),
}
