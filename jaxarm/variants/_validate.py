"""Checks of user input shared by the sweep and tune configs: each error names the key."""

from __future__ import annotations

import math

from ..base._errors import InputError
from ..control._cases import CASE_NAMES


def is_number(x) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def number(where: str, x) -> float:
    """`x` as a float, or ValueError naming `where` unless it is a finite number."""
    if not is_number(x) or not math.isfinite(x):
        raise InputError(where, f"must be a finite number, got {x!r}")
    return float(x)


def positive_number(where: str, x) -> float:
    value = number(where, x)
    if not value > 0:
        raise InputError(where, f"must be positive, got {x!r}")
    return value


def non_negative_number(where: str, x) -> float:
    value = number(where, x)
    if value < 0:
        raise ValueError(f"{where} must be a non-negative number, got {x!r}")
    return value


def positive_int(where: str, x) -> int:
    if not isinstance(x, int) or isinstance(x, bool) or x < 1:
        raise InputError(where, f"must be a positive integer, got {x!r}")
    return x


def non_negative_int(where: str, x) -> int:
    if not isinstance(x, int) or isinstance(x, bool) or x < 0:
        raise InputError(where, f"must be a non-negative integer, got {x!r}")
    return x


def unknown(where: str, given, known) -> None:
    """ValueError naming the first key of `given` not in `known`."""
    bad = [k for k in given if k not in known]
    if bad:
        raise ValueError(f"unknown key {where}{bad[0]!r} (known: {', '.join(known)})")


def controller(where: str, c) -> int:
    if not isinstance(c, int) or isinstance(c, bool) or c not in CASE_NAMES:
        raise ValueError(f"{where}: unknown controller {c!r}, the paper has cases 1 to 5")
    return c


def controllers(where: str, x) -> tuple[int, ...]:
    if not isinstance(x, list) or not x:
        raise ValueError(f"{where} must be a non-empty list of paper cases 1-5, got {x!r}")
    for c in x:
        controller(where, c)
    if len(set(x)) != len(x):
        raise ValueError(f"{where} repeats a controller: {x}")
    return tuple(x)


def one_of(where: str, x, choices) -> str:
    if x not in choices:
        raise ValueError(f"{where} must be one of {', '.join(map(repr, choices))}, got {x!r}")
    return x
