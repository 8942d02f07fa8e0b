"""Domains: the values a quantity can physically take, one definition for checks and draws."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np


class Domain(NamedTuple):
    """An interval, open or closed at each end.

    Attributes:
        low, high: the ends (±inf for none).
        low_closed, high_closed: whether each end belongs to the domain.
    """

    low: float = -math.inf
    high: float = math.inf
    low_closed: bool = False
    high_closed: bool = False

    def contains(self, x) -> np.ndarray:
        """Elementwise: finite and inside."""
        x = np.asarray(x, float)
        above = x >= self.low if self.low_closed else x > self.low
        below = x <= self.high if self.high_closed else x < self.high
        return np.isfinite(x) & above & below

    def __str__(self) -> str:
        lo = "[" if self.low_closed else "("
        hi = "]" if self.high_closed else ")"
        return f"{lo}{self.low:g}, {self.high:g}{hi}"


REAL = Domain()
POSITIVE = Domain(0.0)
NON_NEGATIVE = Domain(0.0, low_closed=True)
FRACTION = Domain(0.0, 1.0, low_closed=True, high_closed=True)  # 0 <= x <= 1
EXPONENT = Domain(0.0, 1.0, high_closed=True)  # 0 < α < 1, or α = 1 for a linear surface
