# SPDX-License-Identifier: BSD-3-Clause
"""Arguments a user types, checked by name: numbers (int, float, numpy scalars; never bool or
str) that must be finite, positive or whole, each refused with the name and the value."""
from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from . import _core


def real(name: str, value: Any, *, positive: bool = False, allow_zero: bool = False,
         error: type[ValueError] = ValueError) -> float:
    """A finite real number, and > 0 (or >= 0 with `allow_zero`) when `positive`."""
    # The one definition of a number from Python is the bindings' (bindings/common.hpp).
    if not _core.is_real_number(value):
        raise error(f"{name} = {value!r}: expected a number")
    try:
        x = float(value)
    except OverflowError:
        raise error(f"{name} = {value!r}: must fit a double") from None
    if not math.isfinite(x):
        raise error(f"{name} = {value!r}: must be finite")
    if positive and not (x > 0 or (allow_zero and x == 0)):
        raise error(f"{name} = {value!r}: must be {'>= 0' if allow_zero else '> 0'}")
    return x


def whole(name: str, value: Any, low: int, high: int, *, error: type[ValueError] = ValueError) -> int:
    """An integer (int or numpy integer; a float is refused even when whole) in [low, high]."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise error(f"{name} = {value!r}: expected a whole number")
    n = int(value)
    if not low <= n <= high:
        raise error(f"{name} = {value!r}: must lie in [{low}, {high}]")
    return n


def round_ticks(seconds: float, dt: float) -> int:
    """round(seconds / dt), halves away from zero, as the core rounds (core/ticks.hpp); Python's
    round() and numpy's rint round halves to even, and are not used for ticks."""
    q = seconds / dt
    return int(math.floor(q)) + (q - math.floor(q) >= 0.5)


def round_ticks_array(seconds: Any, dt: float) -> Any:
    """round_ticks of every element of an array (int64)."""
    q = np.asarray(seconds, dtype=float) / dt
    return (np.floor(q) + (q - np.floor(q) >= 0.5)).astype(np.int64)


def ticks(name: str, seconds: Any, dt: float, *, max_ticks: int = 2**53, error: type[ValueError] = ValueError) -> int:
    """A duration as whole ticks of `dt`: a finite number > 0 of at most `max_ticks` ticks,
    rounded as the core rounds; at least one tick."""
    x = real(name, seconds, positive=True, error=error)
    if not x / dt <= max_ticks:
        raise error(f"{name} = {seconds!r}: at most {max_ticks * dt:g} s ({max_ticks} ticks of {dt:g} s)")
    n = round_ticks(x, dt)
    if n < 1:
        raise error(f"{name} = {seconds!r}: shorter than one tick of {dt:g} s")
    return n
