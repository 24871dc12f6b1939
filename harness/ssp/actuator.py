"""The thesis's linear actuator (spec 8) as parameter sets of the catalogue's loops.

Two 0.2 mm Flexinol wires of 430 mm net, mechanically in parallel, lift a 1 kg dead weight
(about 156 MPa on each wire) through a Teflon end-effector; an LVDT measures the
end-effector's displacement. Every thesis loop (spec 5) runs on it with a 750 mA current
limit. The actuator is the wire FMU with `n_parallel = 2`, `length = 430`, `mass = 1`, and
the bench around it sized for two wires:

- **Electrical connection: series** (*design choice*). The thesis drives the actuator with
  one current command and one 750 mA limit; in series each wire carries that current, which
  is what the wire FMU's `n_parallel` means (identical wires, one current). In parallel each
  wire would get half, 375 mA, below the 430 mA centre of its heating branch: the actuator
  could not contract. The electronic load therefore sees `n x length` of wire (32 V push
  1.2 A through 2 x 430 mm and the shunt, above the limit), and the DAQ measures the
  voltage across one wire, so its per-metre outputs refer to one wire's length.
- **Slower cooling** (*design choice*): the thesis only says cooling is slower than for a
  single open wire (wound in two layers on polyamide pulleys, part of the surface touches a
  groove or the other layer). `rate_cool` is scaled by the exposed fraction of the surface,
  taken as two thirds: 1.8 -> 1.2 %/s. Heating is Joule heating and stays at 4 %/s.
- **Mechanism**: the `PulleyMechanism` FMU sits between the wire and the DAQ's LVDT input:
  the end-effector moves by the wires' contraction less the bending losses over the pulleys
  (`stroke_loss`, calibrated on the thesis's 2.8 % against the straight wire's 2.95 %; see
  fmus/sma_wire/mechanism.py). The wire FMU stays the single-wire bench's material.
- **LVDT**: the single-wire bench's 1 V/mm gives 10 V at 10 mm, which the actuator's stroke
  exceeds; the actuator's LVDT is scaled so that the full recoverable stroke uses half of
  the +-10 V range.

Strain, resistance and power are per metre of one wire (spec units), so commands and the
thesis's command profiles apply unchanged.
"""

import math
from dataclasses import dataclass, replace
from pathlib import Path

from fmus.daq.acquisition import DEFAULTS as DAQ
from fmus.sma_wire.mechanism import ACTUATOR_MAX_STRAIN
from fmus.sma_wire.mechanism import DEFAULTS as MECHANISM
from fmus.sma_wire.model import DEFAULTS as WIRE
from fmus.sma_wire.model import G
from harness.ssp import ssv
from harness.ssp.components import component
from harness.ssp.ssd import Component, Connection, System

#: Thesis numbers of the built actuator (spec 8): one source for the loops, the design aid,
#: the report and the tests.
THESIS_WIRES = 2
THESIS_LENGTH_MM = 430.0  # net, of the 450 mm wires
THESIS_LOAD_KG = 1.0
THESIS_CURRENT_LIMIT_MA = 750.0
THESIS_MAX_DISPLACEMENT_MM = 12.1  # measured with the 1 kg load at the 750 mA limit
THESIS_MAX_STRAIN_PCT = ACTUATOR_MAX_STRAIN
THESIS_POWER_TO_WEIGHT_W_PER_G = 0.6

#: Exposed fraction of the wound wires' surface (design choice, see the module docstring).
COOLING_EXPOSURE = 2.0 / 3.0
LVDT_RANGE_V = 10.0
LVDT_HEADROOM = 2.0  # full stroke x headroom = LVDT range


@dataclass(frozen=True)
class ActuatorDesign:
    """What changes from the single-wire bench: wires, load, current limit, cooling."""

    length_mm: float = THESIS_LENGTH_MM
    wires: int = THESIS_WIRES
    mass_kg: float = THESIS_LOAD_KG
    diameter_mm: float = WIRE["diameter"]
    current_limit_mA: float = THESIS_CURRENT_LIMIT_MA
    rate_cool: float = WIRE["rate_cool"] * COOLING_EXPOSURE
    stroke_loss: float = MECHANISM["stroke_loss"]

    @property
    def full_stroke_mm(self) -> float:
        """The end-effector's stroke when the wires recover their full strain."""
        return self.strain_scale * WIRE["strain_max"] * self.length_mm / 100.0

    @property
    def strain_scale(self) -> float:
        """The end-effector's strain (what the LVDT feeds back) per unit of wire strain."""
        return 1.0 - self.stroke_loss

    def mechanism_parameters(self) -> dict[str, float]:
        return {"stroke_loss": self.stroke_loss}

    def wire_parameters(self) -> dict[str, float | int]:
        return {
            "length": self.length_mm,
            "diameter": self.diameter_mm,
            "n_parallel": self.wires,
            "mass": self.mass_kg,
            "rate_cool": self.rate_cool,
            **diameter_scaling(self.diameter_mm),
        }

    def load_parameters(self) -> dict[str, float]:
        return {"wire_length": self.wires * self.length_mm}  # wires in series

    def daq_parameters(self) -> dict[str, float]:
        """One wire's length; the LVDT scaled to the stroke; a voltage divider only when one
        wire's largest voltage (limit x R_max x L) would exceed the ADC's range."""
        gain = LVDT_RANGE_V / (LVDT_HEADROOM * self.full_stroke_mm)
        r_max = {**WIRE, **diameter_scaling(self.diameter_mm)}["R_max"]
        volts = 1e-6 * self.current_limit_mA * r_max * self.length_mm
        divider = (
            float(math.ceil(volts / DAQ["range_voltage"])) if volts > DAQ["range_voltage"] else 1.0
        )
        parameters = {"wire_length": self.length_mm, "lvdt_gain": gain}
        return parameters | ({"voltage_divider": divider} if divider > 1.0 else {})

    @property
    def stress_MPa(self) -> float:
        area = self.wires * math.pi * self.diameter_mm**2 / 4.0
        return self.mass_kg * G / area


THESIS_ACTUATOR = ActuatorDesign()

_CURRENTS = ("I_Mf", "I_As", "I_Ms", "I_Af")


def current_scale(diameter_mm: float) -> float:
    """Current of a `diameter_mm` wire over the 0.2 mm one's at the same temperature: the
    steady heat balance I^2 R' = h pi d (T - T_amb) with R' ~ 1/d^2 gives I ~ d^1.5."""
    return (diameter_mm / WIRE["diameter"]) ** 1.5


def diameter_scaling(diameter_mm: float) -> dict[str, float]:
    """Plant parameters of another diameter from the 0.2 mm calibration (*design choice*):
    resistance per metre ~ 1/d^2 (same resistivity), transformation currents ~ d^1.5."""
    if diameter_mm == WIRE["diameter"]:
        return {}
    r, i = (WIRE["diameter"] / diameter_mm) ** 2, current_scale(diameter_mm)
    return {
        **{name: WIRE[name] * i for name in _CURRENTS},
        "R_A": WIRE["R_A"] * r,
        "R_max": WIRE["R_max"] * r,
        "R_slope": WIRE["R_slope"] * r / i,
    }


def _rebuilt(comp: Component, parameters: dict, description: str | None = None) -> Component:
    """`comp` with more parameters bound (and their connectors declared)."""

    units = {c.name: c.unit for c in comp.connectors if c.unit}
    return component(
        Path(comp.source).stem,
        comp.name,
        {**comp.parameters, **parameters},
        description if description is not None else comp.description,
        units,
    )


def on_actuator(
    system: System,
    name: str,
    design: ActuatorDesign = THESIS_ACTUATOR,
    controller: dict | None = None,
    command: dict | None = None,
    stop: float | None = None,
    summary: str | None = None,
) -> System:
    """A catalogue loop moved onto the actuator: same controller and command, the actuator's
    wire, load and DAQ, the current limit on the controller (plus `controller` and `command`
    overrides)."""
    wire_text = (
        f"{design.wires} x {design.length_mm:g} mm Flexinol wires, mechanically in parallel, "
        f"in series electrically, {design.mass_kg:g} kg ({design.stress_MPa:.0f} MPa)"
    )
    changes = {
        "load": (design.load_parameters(), None),
        "wire": (design.wire_parameters(), wire_text),
        "daq": (design.daq_parameters(), None),
    }
    if system.component("controller") is not None:
        changes["controller"] = (
            {"output_max": design.current_limit_mA, **(controller or {})},
            None,
        )
    if command:
        changes["command"] = (command, None)
    components = [
        _rebuilt(c, *changes[c.name]) if c.name in changes else c for c in system.components
    ]
    components, connections = _with_mechanism(components, system.connections, design)
    return replace(
        system,
        name=name,
        description=summary or system.description,
        components=components,
        connections=connections,
        stop_time=stop if stop is not None else system.stop_time,
    )


def _with_mechanism(
    components: list[Component], connections: list[Connection], design: ActuatorDesign
) -> tuple[list[Component], list[Connection]]:
    """The pulley path put between the wire's contraction and the LVDT, right after the
    wire (so Gauss-Seidel steps it before the DAQ samples it)."""

    lvdt = Connection("wire", "displacement", "daq", "wire_displacement")
    if lvdt not in connections:
        raise ValueError("the loop has no wire.displacement -> daq.wire_displacement link")
    mechanism = component(
        "PulleyMechanism",
        "mechanism",
        design.mechanism_parameters(),
        f"Pulley path to the end-effector, {100 * design.stroke_loss:.1f} % bending losses",
    )
    at = next(i for i, c in enumerate(components) if c.name == "wire") + 1
    rewired = [c for c in connections if c != lvdt] + [
        Connection("wire", "displacement", "mechanism", "wire_displacement"),
        Connection("wire", "strain", "mechanism", "wire_strain"),
        Connection("mechanism", "displacement", "daq", "wire_displacement"),
    ]
    return [*components[:at], mechanism, *components[at:]], rewired


def feedforward_parameters(feedback: str, parameters_dir: Path) -> dict:
    """The actuator's fitted inverse model (power: the thesis polynomial, per metre)."""
    if feedback == "power":
        return {}
    return ssv.read(parameters_dir / f"feedforward_{feedback}_actuator.ssv")


def characterisation_stop(peak_mA: float = THESIS_CURRENT_LIMIT_MA, rate: float = 0.22) -> float:
    """The triangle's length rounded up to whole 0.1 s steps."""
    return math.ceil(20.0 * peak_mA / rate) / 10.0
