"""The wire's physical heat balance (`thermal = True`): temperature in degC, not current.

Per metre of one wire (A = pi d^2 / 4, perimeter pi d):

    rho c A dT/dt + rho A L_h dx/dt = I^2 R'(x, T) - (h + dh) pi d (T - T_amb - dT_amb)

with Joule heating `I^2 R'`, convection (and radiation, folded into h) to the ambient, the
latent heat `L_h` absorbed as austenite forms (x rising) and released as it reverts. The
transformation is driven by T: heating branch `x_h = s(a_A (T - T_A(s)))`, cooling branch
`x_c = s(a_M (T - T_M(s)))`, centres from the datasheet temperatures shifted by stress
(Clausius-Clapeyron, `T_A(s) = (T_As + T_Af)/2 + s / C_A`, `T_M(s) = (T_Ms + T_Mf)/2 + s /
C_M`), 1 %-99 % spans `width_A`, `width_M`; hysteresis with memory exactly as the
current-driven model does it on current (the target is `clamp(x + creep, min, max)` of the
two branches), with tilted minor loops (`minor_slope_T` per K). The martensite resistance
rises with temperature, `R_M(T) = R_max + R_alpha (T - T_As,eff)` with `T_As,eff` the
heating branch's 1 % temperature at `sigma_ref` (so `R_max` keeps its meaning, the loop's
maximum). No strain-rate limit: the heat balance is the kinetics.

Why the branches are wider than the datasheet's As-Af: the thesis's *measured* ramp has its
heating branch over 300-550 mA and its cooling branch over 250-450 mA at 140 MPa. Under a
steady heat balance with one h, these are 49-140 K and 34-94 K above ambient at h = 85
W/m2K: a lumped (whole-wire) transformation 60-90 K wide, where the datasheet's stress-free
DSC span is 10 K. A real 100 mm wire is not one temperature (cold ends at the clamps,
grain-to-grain spread, the load's hardening of the transformation): the widths are
whole-wire properties and are calibrated on the measured ramp, within the range below.

Parameter ranges (the FMU variable table's min / max; a calibration may not leave them):

- density 6.45 g/cm3, range 6.4-6.5: Flexinol datasheet (spec 1).
- specific_heat 837 J/(kg K), range 450-840: Dynalloy Flexinol technical data (0.2 cal/g C);
  NiTi literature values 0.45-0.84 J/(g K).
- latent_heat 24.2 J/g, range 10-30: Dynalloy (5.78 cal/g); DSC values for NiTi 10-30 J/g.
- h_conv 85 W/(m2 K), range 1-20000: Churchill-Chu natural convection on a horizontal
  0.2 mm cylinder at dT 30-150 K gives Nu 0.55-0.62, h 80-90, plus 2-5 of radiation; still
  air 60-120 (STILL_AIR_H, the thesis bench), forced air 100-1000, liquids 1e3-2e4.
- width_A 81 K, width_M 59.5 K, range 10-150: the datasheet's As-Af / Ms-Mf span (10 K) is
  the lower end; the defaults reproduce the measured ramp's currents at h = 85.
- R_alpha 0.017 Ohm/(m K), range 0-0.05: the thesis's R(25 C) 2.5-3.5 % below R_max.
- minor_slope_T 0.005 1/K, range 0-0.02: the current-driven model's 0.002 per mA at the
  ramp's 0.4 K/mA.
- T_As, T_Af, T_Ms, T_Mf 88/98/72/62 C, range datasheet +- 10 K (batch spread, assumed).

Time stepping: over a sub-step the heat balance is linear in T with the heating held, so T
moves exactly (exponentially) toward its equilibrium with an effective heat capacity
`rho c A + rho A L_h dx/dT` whose latent part is the secant of the x the step produces
(one predictor, two correctors): unconditionally stable for any h (a liquid's tau is
milliseconds) and energy-consistent to the secant.
"""

import math
from collections.abc import Mapping
from typing import Any

_LOGIT_99 = 2.0 * math.log(99.0)

#: Thermal-model parameters (used when `thermal` is true); see the table above.
THERMAL_DEFAULTS: dict[str, Any] = {
    "density": 6.45,  # g/cm^3, Flexinol datasheet
    "specific_heat": 837.0,  # J/(kg K), Dynalloy: 0.2 cal/(g C)
    "latent_heat": 24.2,  # J/g, Dynalloy: 5.78 cal/g
    "h_conv": 85.0,  # W/(m^2 K), still air on a 0.2 mm wire (Churchill-Chu + radiation)
    "width_A": 81.0,  # K, 1-99 % span of the heating branch (whole wire, calibrated on the ramp)
    "width_M": 59.5,  # K, 1-99 % span of the cooling branch
    "R_alpha": 0.017,  # Ohm/(m K), martensite resistance vs temperature
    "minor_slope_T": 0.005,  # 1/K, slope of x inside the hysteresis loop
}

#: Physical ranges (min, max) of the thermal parameters: the variable table's limits.
THERMAL_RANGES: dict[str, tuple[float, float]] = {
    "density": (6.4, 6.5),
    "specific_heat": (450.0, 840.0),
    "latent_heat": (10.0, 30.0),
    "h_conv": (1.0, 20000.0),
    "width_A": (10.0, 150.0),
    "width_M": (10.0, 150.0),
    "R_alpha": (0.0, 0.05),
    "minor_slope_T": (0.0, 0.02),
}

#: Ranges of the stress-free transformation temperatures around the datasheet's values.
TEMPERATURE_TOLERANCE = 10.0  # K

#: Still air around a 0.2 mm wire (the thesis bench): the fit range of h_conv.
STILL_AIR_H = (60.0, 120.0)


def _sigmoid(z: float) -> float:
    if z >= 0.0:
        return 1.0 / (1.0 + math.exp(-z))
    e = math.exp(z)
    return e / (1.0 + e)


class ThermalWire:
    """Heat-balance physics of one wire; the owner (SmaWire) keeps the state (x, T)."""

    def __init__(self, p: Mapping[str, Any], area_mm2: float) -> None:
        d = p["diameter"] * 1e-3  # m
        area = area_mm2 * 1e-6  # m^2, one wire
        mass = p["density"] * 1e3 * area  # kg/m
        self.capacity = mass * p["specific_heat"]  # J/(m K)
        self.latent = mass * p["latent_heat"] * 1e3  # J/m per unit of x
        self.perimeter = math.pi * d  # m
        self.centre_A0 = 0.5 * (p["T_As"] + p["T_Af"])
        self.centre_M0 = 0.5 * (p["T_Ms"] + p["T_Mf"])
        self.slope_A = _LOGIT_99 / p["width_A"]
        self.slope_M = _LOGIT_99 / p["width_M"]
        self.C_A, self.C_M = p["C_A"], p["C_M"]
        self.T_Rmax = self.centre_A0 + p["sigma_ref"] / p["C_A"] - 0.5 * p["width_A"]
        self.p = p

    def centres(self, stress: float) -> tuple[float, float]:
        """(T_A, T_M): the branch centres (degC) at a tensile stress (MPa)."""
        s = max(stress, 0.0)
        return self.centre_A0 + s / self.C_A, self.centre_M0 + s / self.C_M

    def branch_targets(self, temperature: float, stress: float) -> tuple[float, float]:
        t_a, t_m = self.centres(stress)
        return (
            _sigmoid(self.slope_A * (temperature - t_a)),
            _sigmoid(self.slope_M * (temperature - t_m)),
        )

    def martensite_resistance(self, temperature: float) -> float:
        p = self.p
        return p["R_max"] + p["R_alpha"] * (temperature - self.T_Rmax)

    def resistance(self, x: float, temperature: float) -> float:
        r_a = self.p["R_A"]
        return r_a + (self.martensite_resistance(temperature) - r_a) * (1.0 - x)

    def conductance(self, h_offset: float) -> float:
        """Loss per metre and kelvin, W/(m K); h never below 1e-3 W/(m^2 K)."""
        return max(self.p["h_conv"] + h_offset, 1e-3) * self.perimeter

    def advance(
        self,
        x: float,
        temperature: float,
        heating_w_per_m: float,
        ambient: float,
        conductance: float,
        stress_of,
        h: float,
    ) -> tuple[float, float]:
        """(x, T) after a sub-step of h seconds with the heating held."""
        t_eq = ambient + heating_w_per_m / conductance
        slope = self.p["minor_slope_T"]

        def fraction(t_new: float) -> float:
            creep = slope * 4.0 * x * (1.0 - x) * (t_new - temperature)
            x_h, x_c = self.branch_targets(t_new, stress_of(x))
            lo, hi = (x_h, x_c) if x_h <= x_c else (x_c, x_h)
            return min(max(x + creep, lo), hi)

        def temperature_after(capacity: float) -> float:
            return t_eq + (temperature - t_eq) * math.exp(-h * conductance / capacity)

        t_new = temperature_after(self.capacity)
        x_new = fraction(t_new)
        for _ in range(2):
            change = t_new - temperature
            latent = self.latent * (x_new - x) / change if abs(change) > 1e-12 else 0.0
            t_new = temperature_after(self.capacity + max(latent, 0.0))
            x_new = fraction(t_new)
        return x_new, t_new
