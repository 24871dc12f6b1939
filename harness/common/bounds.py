"""Limits the master enforces before it starts, so that no run can hang or wrap a value.

- the time grid: at least one communication step, at most `MAX_STEPS` (the recorded table
  holds one row per step: 2 000 000 rows of 30 connectors are 480 MB), and a whole number
  of steps from the start;
- Integer values: FMI 2.0's fmi2Integer is a C int, 32 bits; fmpy's setInteger wraps a
  larger Python int silently (4294967301 arrives as 5), so anything outside the int32 range
  is refused here, before it reaches fmpy.
"""

import math

from fmus._runtime.variables import INT32_MAX, INT32_MIN

MAX_STEPS = 2_000_000


class BoundError(ValueError):
    """A value beyond what a run can take; the message names it and the bound."""


def steps(start: float, stop: float, step: float) -> int:
    """The number of communication steps from start to stop, checked."""
    span = stop - start
    count = span / step
    if not math.isfinite(count) or count > MAX_STEPS + 0.5:
        raise BoundError(
            f"--stop {stop:g} s with --step {step:g} s is {count:.4g} steps; "
            f"a run takes at most {MAX_STEPS} (raise --step or lower --stop)"
        )
    n = round(count)
    if n < 1:
        raise BoundError(
            f"--stop {stop:g} s is less than one --step of {step:g} s after the start "
            f"{start:g} s: the run would have no step"
        )
    if abs(n * step - span) > 1e-9 * max(1.0, abs(stop)):
        raise BoundError(
            f"stop time {stop} s is not a whole number of {step} s steps from the start"
        )
    return n


def int32(value: int, where: str) -> int:
    if not INT32_MIN <= value <= INT32_MAX:
        raise BoundError(
            f"{where}: {value} is outside the 32-bit Integer range "
            f"[{INT32_MIN}, {INT32_MAX}] of FMI 2.0"
        )
    return value
