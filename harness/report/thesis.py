"""The thesis's own numbers that the report sets beside the simulated ones, as data, each with
where the thesis gives it and the band within which the report calls a simulated value a
match.

Thesis: "Design and analysis of a linear shape memory alloy actuator", PhD thesis, Middle
East Technical University (METU), Mechanical Engineering, 2009. Numbers that are the
plant's own parameters (transformation currents, Rmax, Rmin, 2.95 %) are read from the wire
model's defaults, their one source; the rest (measured step metrics, the spring case, the
actuator) live here only.

Match bands are the report's, not the thesis's: the thesis reads its metrics off plotted,
low-passed responses (to about a second and a few percent), so a simulated step metric
matches when steady-state error and overshoot are within a few percentage points of the
thesis's and a time within a factor of two of it.
"""

from dataclasses import dataclass

from fmus.controllers.pi import INVERSE_POWER_RANGE
from fmus.sma_wire.model import DEFAULTS as WIRE
from harness.ssp.actuator import (
    THESIS_CURRENT_LIMIT_MA,
    THESIS_MAX_DISPLACEMENT_MM,
    THESIS_MAX_STRAIN_PCT,
)

THESIS = (
    "Design and analysis of a linear shape memory alloy actuator, PhD thesis, METU "
    "Mechanical Engineering, 2009"
)


@dataclass(frozen=True)
class Value:
    """One thesis number and the band [low, high] a simulated value must fall in to match."""

    value: float
    unit: str
    low: float
    high: float
    source: str
    text: str = ""  # how the thesis states it, where not just the number

    def matches(self, ours: float) -> bool:
        return self.low <= ours <= self.high

    def shown(self) -> str:
        return self.text or f"{self.value:g} {self.unit}"


def _band(value: float, unit: str, tolerance: float, source: str, text: str = "") -> Value:
    return Value(value, unit, value - tolerance, value + tolerance, source, text)


_RAMP = "thesis, characterisation ramp 0-610-0 mA at 0.22 mA/s, 140 MPa (Fig. 36)"
_CURRENTS = "thesis, transformation currents at 140 MPa (branch centre, derived)"
_R_MAX = WIRE["R_max"]

#: Characterisation at 140 MPa, keyed by the report's quantity names (harness.report.ramps).
CHARACTERISATION_140MPA: dict[str, Value] = {
    "max strain (%)": _band(WIRE["strain_max"], "%", 0.05, _RAMP),
    "half-strain current, heating (mA)": _band(
        (WIRE["I_As"] + WIRE["I_Af"]) / 2,
        "mA",
        15.0,
        _CURRENTS,
        f"{(WIRE['I_As'] + WIRE['I_Af']) / 2:g} mA (As {WIRE['I_As']:g}, Af {WIRE['I_Af']:g})",
    ),
    "half-strain current, cooling (mA)": _band(
        (WIRE["I_Ms"] + WIRE["I_Mf"]) / 2,
        "mA",
        15.0,
        _CURRENTS,
        f"{(WIRE['I_Ms'] + WIRE['I_Mf']) / 2:g} mA (Ms {WIRE['I_Ms']:g}, Mf {WIRE['I_Mf']:g})",
    ),
    "max resistance (Ohm/m)": _band(_R_MAX, "Ohm/m", 0.15, _RAMP),
    "min resistance (Ohm/m)": _band(WIRE["R_A"], "Ohm/m", 0.15, _RAMP),
    "resistance at 0 mA (Ohm/m)": Value(
        _R_MAX * (1 - 0.03),
        "Ohm/m",
        _R_MAX * (1 - 0.035),
        _R_MAX * (1 - 0.025),
        "thesis, resistance at 25 degC (no current), 140 MPa",
        f"2.5-3.5 % below Rmax: {_R_MAX * 0.965:.2f}-{_R_MAX * 0.975:.2f} Ohm/m",
    ),
    "max power (W/m)": Value(
        INVERSE_POWER_RANGE[1],
        "W/m",
        0.95 * INVERSE_POWER_RANGE[1],
        1.05 * INVERSE_POWER_RANGE[1],
        "thesis, full-cycle power change for 0-610 mA, 140 MPa (band: 5 %)",
    ),
}

#: 90 and 210 MPa: the thesis found the recoverable strain practically constant.
MAX_STRAIN_90_210MPA = Value(
    2.95, "%", 2.9, 3.0, "thesis, max recoverable strain for 90-210 MPa", "2.9-3.0 %"
)

#: The wire against the bias spring (7.5 N at 3 % strain), 800 mA current limit.
SPRING: dict[str, Value] = {
    "max strain (%)": _band(2.6, "%", 0.1, "thesis, bias-spring experiment, 800 mA limit"),
    "min resistance (Ohm/m)": _band(
        26.4, "Ohm/m", 0.3, "thesis, bias-spring experiment, 800 mA limit"
    ),
}

#: The built actuator: two 430 mm wires, 1 kg, 750 mA; band: 0.5 mm, the project's own.
ACTUATOR: dict[str, Value] = {
    "max strain (%)": _band(
        THESIS_MAX_STRAIN_PCT,
        "%",
        0.1,
        f"thesis, linear actuator with 1 kg at the {THESIS_CURRENT_LIMIT_MA:g} mA limit",
    ),
    "max displacement, LVDT (mm)": _band(
        THESIS_MAX_DISPLACEMENT_MM,
        "mm",
        0.5,
        f"thesis, linear actuator with 1 kg at the {THESIS_CURRENT_LIMIT_MA:g} mA limit",
        f"{THESIS_MAX_DISPLACEMENT_MM:g} mm ({THESIS_MAX_STRAIN_PCT:g} %)",
    ),
}

#: Ramps of the report (harness.report.runs labels) -> the thesis values that apply to them.
RAMP_VALUES: dict[str, dict[str, Value]] = {
    "140 MPa": CHARACTERISATION_140MPA,
    "bench, 140 MPa": CHARACTERISATION_140MPA,
    "90 MPa": {"max strain (%)": MAX_STRAIN_90_210MPA},
    "210 MPa": {"max strain (%)": MAX_STRAIN_90_210MPA},
    "spring": SPRING,
    "actuator": ACTUATOR,
}

#: The rate-limited model's sine response (a model fact, not a measurement): the full cycle
#: up to nearly 0.3 Hz; the band calls "full" anything within 3 dB of the full swing.
BODE_FULL_CYCLE_HZ = 0.3
BODE_FULL_CYCLE = Value(
    0.0, "dB", -3.0, 0.5, "thesis, Bode analysis of its strain model", "full cycle up to ~0.3 Hz"
)


@dataclass(frozen=True)
class StepRow:
    """One measured step of thesis Table 9 (% of the step, s)."""

    start: float  # command before the step (%)
    target: float  # command after it (%)
    sse: float
    overshoot: float
    rise95: float
    settle2: float
    note: str = ""


TABLE_9 = "thesis Table 9, strain feedback experiments, 140 MPa"
_STEPS = ((0.0, 1.5), (1.5, 2.5), (2.5, 1.0), (1.0, 0.0))


def _rows(values, note_at: int | None = None, note: str = "") -> tuple[StepRow, ...]:
    return tuple(
        StepRow(a, b, *v, note=note if i == note_at else "")
        for i, ((a, b), v) in enumerate(zip(_STEPS, values, strict=True))
    )


#: Table 9 keyed by the catalogue loop that is the thesis's controller.
STRAIN_EXPERIMENTS: dict[str, tuple[StepRow, ...]] = {
    "strain_pi_ki55": _rows(
        ((0, 0, 17, 25), (0, 0, 17, 29), (0, 0, 18, 25), (0, 0, 30, 60)), 2, "print unclear"
    ),
    "strain_pi_ki110": _rows(((0, 0, 8, 13), (0, 4, 8, 35), (0, 13, 6, 15), (0, 0, 15, 30))),
    "strain_piff": _rows(((0, 0, 7, 13), (0, 0, 8, 18), (0, 7, 8, 25), (0, 0, 12, 25))),
    "strain_narma": _rows(((0, 9, 3, 8), (0, 0, 3, 5), (0, 2.5, 5, 8), (5, 0, 10, 20))),
}

#: When a simulated step metric matches the thesis's (see the module docstring).
SSE_BAND = 2.0  # percentage points of the step
OVERSHOOT_BAND = 5.0  # percentage points of the step
TIME_FACTOR = 2.0  # a time within [thesis / 2, thesis * 2]


def metric_matches(name: str, ours: float | None, thesis: float) -> bool:
    """Whether one simulated step metric (None: never reached) matches the thesis's."""
    if ours is None:
        return False
    if name == "sse":
        return abs(ours - thesis) <= SSE_BAND
    if name == "overshoot":
        return abs(ours - thesis) <= OVERSHOOT_BAND
    return thesis / TIME_FACTOR <= ours <= thesis * TIME_FACTOR
