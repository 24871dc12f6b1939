"""Sums that give the same float on every CPython the FMUs run on.

`sum()` of floats adds left to right in CPython 3.11 and compensates the rounding from
3.12 on (Neumaier), so the same model gave last-bit different numbers on the two, and in a
closed loop those grow. The models add with `total` instead: plain left-to-right double
additions from 0.0, which are 3.11's `sum()` exactly, so results made on 3.11 stand.
"""

from collections.abc import Iterable
from functools import reduce
from operator import add, mul


def total(values: Iterable[float]) -> float:
    """0.0 + v0 + v1 + ..., in that order."""
    return reduce(add, values, 0.0)


def dot(a: Iterable[float], b: Iterable[float]) -> float:
    """total(a_i * b_i)."""
    return reduce(add, map(mul, a, b), 0.0)
