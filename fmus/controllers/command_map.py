"""A polynomial map of a command, `y = sum(c_i u^i)` (i = 0..5), for indirect strain
control (spec 5): a strain command becomes a resistance command (the thesis's 5th-order
polynomial, the default) or a power command (3rd order, fitted on the plant's
characterisation by `sma-cosim fit-inverse`). The input is clamped to [input_min,
input_max], the range the polynomial was fitted on.

The thesis maps through the mid-line between the heating and cooling branches, which is
off by half the hysteresis on either branch: fine for resistance (its strain hysteresis is
narrow), not for power. With `branches` on, the map has a second polynomial for the cooling
branch (`cool_c0..cool_c5`; `c0..c5` is then the heating branch) and uses the heating one
after a rise of the input and the cooling one after a fall, as the feed-forward's inverse
models do: direction memory, so it is FMU state."""

from collections.abc import Mapping
from typing import Any

from .._runtime import Model, ParameterError, with_defaults
from .inverse import horner

#: The thesis's strain -> resistance mid-line (spec 2.1), Ohm/m from strain in %, lowest
#: power first; fitted over the wire's 0-2.95 % strain range.
STRAIN_TO_RESISTANCE = (28.4, 3.37, -7.77, 5.49, -1.84, 0.235)
STRAIN_RANGE = (0.0, 2.95)

DEFAULTS: dict[str, Any] = {
    **{f"c{i}": c for i, c in enumerate(STRAIN_TO_RESISTANCE)},
    "input_min": STRAIN_RANGE[0],
    "input_max": STRAIN_RANGE[1],
    "branches": False,
    **{f"cool_c{i}": c for i, c in enumerate(STRAIN_TO_RESISTANCE)},
}


class CommandMap(Model):
    state_fields = ("rising", "previous_input")

    def __init__(self, params: Mapping[str, Any] | None = None, log=None) -> None:
        p = with_defaults(DEFAULTS, params, "command-map")
        if not p["input_min"] < p["input_max"]:
            raise ParameterError(
                f"input_min = {p['input_min']} must be below input_max = {p['input_max']}"
            )
        self._coefficients = tuple(p[f"c{i}"] for i in range(6))
        self._cooling = tuple(p[f"cool_c{i}"] for i in range(6))
        super().__init__(p, log)

    def reset(self) -> None:
        self.rising = True
        self.previous_input = None

    def step(self, inputs: Mapping[str, float], dt: float) -> dict[str, float]:
        value = inputs["input"]
        previous = self.previous_input
        if previous is not None and value != previous:
            self.rising = value > previous
        self.previous_input = value
        u = min(max(value, self.params["input_min"]), self.params["input_max"])
        branch = self._coefficients if self.rising or not self.params["branches"] else self._cooling
        return {"output": horner(branch, u)}
