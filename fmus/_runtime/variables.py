"""The declarative variable table: one `Variable` per FMI variable, with its allowed range."""

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .units import UNITS

CAUSALITIES = ("parameter", "input", "output")

#: fmi2Integer is a C int: values outside this range cannot reach an FMU unchanged.
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1
TYPES = ("Real", "Integer", "Boolean", "String")


class ParameterError(ValueError):
    """A parameter value (or combination of values) the model cannot run with."""


def with_defaults(
    defaults: Mapping[str, Any], params: Mapping[str, Any] | None, what: str
) -> dict[str, Any]:
    """A model's parameters: its defaults overridden by `params`, which may name no other
    (a misspelt name would otherwise be ignored silently)."""
    unknown = set(params or {}) - set(defaults)
    if unknown:
        raise ParameterError(f"unknown {what} parameter(s): {', '.join(sorted(unknown))}")
    return {**defaults, **(params or {})}


@dataclass(frozen=True)
class Variable:
    """One FMI variable: what the model description says and what the runtime enforces.

    The range is `[min, max]`, with either end open when `min_open` / `max_open` is set
    (a wire length must be > 0, not >= 0). Only closed, finite ends are written into the
    model description as FMI `min` / `max`, since FMI bounds are inclusive.
    """

    name: str
    causality: str
    unit: str
    description: str
    start: float | int | bool | str | None = None
    type: str = "Real"
    variability: str | None = None
    min: float = -math.inf
    max: float = math.inf
    min_open: bool = False
    max_open: bool = False

    def __post_init__(self) -> None:
        if self.causality not in CAUSALITIES:
            raise ValueError(f"{self.name}: causality {self.causality!r} not in {CAUSALITIES}")
        if self.type not in TYPES:
            raise ValueError(f"{self.name}: type {self.type!r} not in {TYPES}")
        if self.unit and self.unit not in UNITS:  # "" = set by the loop (%, Ohm/m, W/m)
            raise ValueError(f"{self.name}: unit {self.unit!r} has no definition in units.py")
        if not self.description:
            raise ValueError(f"{self.name}: every variable needs a description")
        if self.causality != "output" and self.start is None:
            raise ValueError(f"{self.name}: parameters and inputs need a start value")
        if self.causality != "output" and self.check(self.start) is not None:
            raise ValueError(f"{self.name}: start value {self.start!r} fails its own range")

    @property
    def fmi_variability(self) -> str:
        if self.variability is not None:
            return self.variability
        if self.causality == "parameter":
            return "fixed"
        return "continuous" if self.type == "Real" else "discrete"

    def range_text(self) -> str:
        lo = "(" if self.min_open or math.isinf(self.min) else "["
        hi = ")" if self.max_open or math.isinf(self.max) else "]"
        return f"{lo}{self.min:g}, {self.max:g}{hi}"

    def check(self, value: object) -> str | None:
        """None if `value` is allowed, else the reason it is not."""
        if self.type == "String":
            return None if isinstance(value, str) else "not a string"
        if self.type == "Boolean":
            return None if isinstance(value, bool | int) else "not a boolean"
        if isinstance(value, bool) or not isinstance(value, int | float):
            return "not a number"
        if not math.isfinite(value):
            return "not a finite number"
        if self.type == "Integer" and value != int(value):
            return "not an integer"
        if self.type == "Integer" and not INT32_MIN <= value <= INT32_MAX:
            return f"outside the 32-bit Integer range [{INT32_MIN}, {INT32_MAX}]"
        below = value <= self.min if self.min_open else value < self.min
        above = value >= self.max if self.max_open else value > self.max
        if below or above:
            return f"outside the allowed range {self.range_text()} {self.unit}"
        return None

    def coerce(self, value: object) -> object:
        """The value as this variable's Python type (FMI hands Integer and Boolean as ints)."""
        if self.type == "Integer":
            return int(value)
        if self.type == "Boolean":
            return bool(value)
        if self.type == "String":
            return str(value)
        return float(value)


def describe_failure(var: Variable, value: object, reason: str) -> str:
    return f"{var.causality} {var.name} = {value!r} {var.unit}: {reason}"


#: Common allowed ranges for `Variable(..., **POSITIVE)`.
POSITIVE = {"min": 0.0, "min_open": True}
NON_NEGATIVE = {"min": 0.0}


def parameter(
    defaults: Mapping[str, object], name: str, unit: str, description: str, **range_
) -> Variable:
    """A parameter whose start value and FMI type come from a model's DEFAULTS entry."""
    value = defaults[name]
    kinds = ((bool, "Boolean"), (int, "Integer"), (str, "String"), (float, "Real"))
    kind = next(k for t, k in kinds if isinstance(value, t))
    return Variable(name, "parameter", unit, description, value, type=kind, **range_)
