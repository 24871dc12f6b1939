"""The actuator's mechanism (spec 8): the pulley path between the wires and the end-effector.

The thesis wound its two wires over grooved polyamide pulleys (bend radius >= 10 mm) and
fixed them to ground at one end and to a Teflon end-effector at the other; an LVDT measured
the end-effector. The straight 100 mm wire recovers 2.95 % at 140 MPa, and its recoverable
strain does not depend on stress (spec 1: 2.9-3.0 % for 90-210 MPa), yet the actuator
reached only 2.8 % (12.1 mm of 430 mm) at 1 kg. The difference is the mechanism's, not the
wire material's: wire bent over a pulley and held in its groove by friction does not pass
all of its contraction on. The thesis's design method calls this the bending losses.

`stroke_loss` is the fraction of the wires' contraction that does not reach the
end-effector: `displacement = (1 - stroke_loss) * wire_displacement`, and the end-effector's
strain (its displacement per net wire length, what a perfect LVDT chain reports) is
`(1 - stroke_loss) * wire_strain`. Its default is the
thesis's own pair of measurements, `1 - 2.8 / 2.95 = 0.051` (*calibration*: a measured
figure of the built actuator, as the bias spring's 2.6 % and 26.4 Ohm/m are calibration
targets of the spring load). It is not a prediction of the 12.1 mm, and a pulley path of
another geometry needs its own value (0 is an ideal, lossless path).

Left out, for want of any thesis number: friction forces on the wires (they would add to the
tension while contracting and subtract while relaxing), the end-effector's inertia (with the
wires' stiffness, ~11 N/mm for 2 x 430 mm in austenite, and 1 kg it resonates near 17 Hz,
well above anything the 100 Hz bench resolves) and a pulley block's transmission ratio.
"""

from collections.abc import Mapping
from typing import Any

from .._runtime import Model, ParameterError, with_defaults
from .model import DEFAULTS as WIRE

#: Max strain the thesis measured on its actuator, 1 kg at the 750 mA limit (spec 8), in %.
ACTUATOR_MAX_STRAIN = 2.8

DEFAULTS: dict[str, Any] = {
    "stroke_loss": 1.0 - ACTUATOR_MAX_STRAIN / WIRE["strain_max"],
}


class PulleyMechanism(Model):
    """Wire contraction and strain in, the end-effector's out; no state."""

    def __init__(self, params: Mapping[str, Any] | None = None, log=None) -> None:
        p = with_defaults(DEFAULTS, params, "mechanism")
        if not 0.0 <= p["stroke_loss"] < 1.0:
            raise ParameterError(
                f"stroke_loss = {p['stroke_loss']}: must be in [0, 1) (the fraction of the "
                "wires' contraction lost on the way to the end-effector)"
            )
        super().__init__(p, log)

    def reset(self) -> None:
        pass

    def step(self, inputs: Mapping[str, float], dt: float) -> dict[str, float]:
        passed = 1.0 - self.params["stroke_loss"]
        return {
            "displacement": passed * inputs["wire_displacement"],
            "strain": passed * inputs["wire_strain"],
        }
