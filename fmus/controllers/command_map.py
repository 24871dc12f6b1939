"""A static polynomial map of a command, `y = sum(c_i u^i)` (i = 0..5), for indirect strain
control (spec 5): a strain command becomes a resistance command (the thesis's 5th-order
polynomial, the default) or a power command (3rd order, fitted on the plant's
characterisation by `sma-cosim fit-inverse`). The input is clamped to [input_min,
input_max], the range the polynomial was fitted on."""

from collections.abc import Mapping
from typing import Any

from .._runtime import Model, ParameterError
from .inverse import horner

#: The thesis's strain -> resistance mid-line (spec 2.1), Ohm/m from strain in %, lowest
#: power first; fitted over the wire's 0-2.95 % strain range.
STRAIN_TO_RESISTANCE = (28.4, 3.37, -7.77, 5.49, -1.84, 0.235)
STRAIN_RANGE = (0.0, 2.95)

DEFAULTS: dict[str, Any] = {
    **{f"c{i}": c for i, c in enumerate(STRAIN_TO_RESISTANCE)},
    "input_min": STRAIN_RANGE[0],
    "input_max": STRAIN_RANGE[1],
}


class CommandMap(Model):
    state_fields = ()

    def __init__(self, params: Mapping[str, Any] | None = None, log=None) -> None:
        p = {**DEFAULTS, **(params or {})}
        unknown = set(p) - set(DEFAULTS)
        if unknown:
            raise ParameterError(f"unknown command-map parameter(s): {sorted(unknown)}")
        if not p["input_min"] < p["input_max"]:
            raise ParameterError(
                f"input_min = {p['input_min']} must be below input_max = {p['input_max']}"
            )
        self._coefficients = tuple(p[f"c{i}"] for i in range(6))
        super().__init__(p, log)

    def reset(self) -> None:
        pass

    def step(self, inputs: Mapping[str, float], dt: float) -> dict[str, float]:
        u = min(max(inputs["input"], self.params["input_min"]), self.params["input_max"])
        return {"output": horner(self._coefficients, u)}
