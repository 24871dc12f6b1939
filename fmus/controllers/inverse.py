"""Inverse plant models for feed-forward: current (mA) from a desired feedback value.

Two polynomials, heating and cooling branch, in the normalised variable
`u = (y - inverse_center) / inverse_scale`, coefficients lowest power first
(`heat_c0..heat_c5`, `cool_c0..cool_c5`). The desired value is clamped to
[inverse_min, inverse_max], the range the model was fitted on, and the current to >= 0.
The thesis's power polynomial is one such model (both branches, center 0, scale 1, range
0-9.4 W/m); the strain and resistance ones are fitted on the plant's ramp characterisation
by `sma-cosim fit-inverse` (harness/analysis/inverse_models.py), as the thesis did in MATLAB.
"""

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

DEGREE = 5


def horner(coefficients: Sequence[float], u: float) -> float:
    """sum(c_i u^i), coefficients lowest power first."""
    value = 0.0
    for c in reversed(coefficients):
        value = value * u + c
    return value


@dataclass(frozen=True)
class BranchInverse:
    heating: tuple[float, ...]
    cooling: tuple[float, ...]
    center: float
    scale: float
    low: float
    high: float

    @classmethod
    def from_params(cls, p: Mapping[str, Any]) -> "BranchInverse":
        return cls(
            tuple(p[f"heat_c{i}"] for i in range(DEGREE + 1)),
            tuple(p[f"cool_c{i}"] for i in range(DEGREE + 1)),
            p["inverse_center"],
            p["inverse_scale"],
            p["inverse_min"],
            p["inverse_max"],
        )

    def parameters(self) -> dict[str, float]:
        """The FMU parameter values of this model (the inverse of `from_params`)."""
        values = {f"heat_c{i}": c for i, c in enumerate(self.heating)}
        values |= {f"cool_c{i}": c for i, c in enumerate(self.cooling)}
        values |= {
            "inverse_center": self.center,
            "inverse_scale": self.scale,
            "inverse_min": self.low,
            "inverse_max": self.high,
        }
        return values

    def __call__(self, desired: float, heating: bool) -> float:
        y = min(max(desired, self.low), self.high)
        u = (y - self.center) / self.scale
        return max(horner(self.heating if heating else self.cooling, u), 0.0)
