"""The uncertainty box of a sweep config: the continuous parameters of one controller,
with their intervals, and the map from raw (sigmoid) coordinates onto it."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..variants._config import SweepConfig
from ..variants._params import PARAMS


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
        domain = PARAMS[name].domain
        interval = d.interval(domain)
        if interval is None:
            continue  # fixed, choice, grid: the drawn values
        lo, hi = interval[:2]
        if not (hi > lo and domain.contains(np.asarray([lo, hi])).all()):
            raise ValueError(
                f"params.{name}: the worst-case interval [{lo:g}, {hi:g}] of its {d.dist} "
                f"distribution is empty or leaves the domain {domain}; "
                "give low and high inside it"
            )
        names.append(name)
        low.append(interval[0])
        high.append(interval[1])
        log.append(interval[2])
    if not names:
        raise ValueError(
            f"the uncertainty box of case {controller} is empty: its parameters are all fixed, "
            "choice or grid (give some a uniform, loguniform or normal distribution)"
        )
    return Box(tuple(names), np.asarray(low), np.asarray(high), np.asarray(log))
