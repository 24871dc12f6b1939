"""The SMA wire plant of the thesis (spec section 2): the austenite fraction x and, for the
heat balance in time, the wire's temperature (as an equivalent squared current).

Structure (spec 2.2): heating and cooling branches are sigmoids of current,
`x_h = s(a_A (I - I_A))`, `x_c = s(a_M (I - I_M))`, each at 1 % / 99 % at its start / finish
current. Hysteresis with memory: x moves toward `clamp(x, min(x_h, x_c), max(x_h, x_c))`, so
inside the loop it stays put (horizontal minor loops; tilted by the creep below) and a
current reversal never makes the strain jump. x moves no faster than `rate_heat /
strain_max` rising and `rate_cool / strain_max` falling: the thesis's strain rate limits,
which also give its resistance rate limits (1.356/s * 4.27 Ohm/m = 5.8 vs 6;
0.610/s * 4.27 = 2.6 vs 2.7).

Outputs: strain `e = strain_max * x` (less the elastic stretch of a changing force, below);
resistance per metre `R = R_A + (R_M(I) - R_A)(1 - x)` with the martensite line
`R_M(I) = R_max + R_slope (I - I_As)`; voltage `V = I R L`; power per metre `P = I^2 R`
(Joule heating; it matches the thesis's inverse power polynomial within a few percent).
The thesis prints the martensite slope as 0.046 Ohm/(m mA), which contradicts its own
statement that R at 25 C is 2.5-3.5 % below Rmax; 0.0029 Ohm/(m mA) gives R(0 mA) = 28.19
Ohm/m, 3.0 % below, and is the default.

Load dependence (spec 2.3): stress `s = F / (n A)` with F = dead weight + spring (preload +
rate * displacement) + external force. Clausius-Clapeyron shifts the transformation
temperatures, `T_j(s) = T_j0 + s / C` (C_A for As, Af; C_M for Ms, Mf; T_j0 the stress-free
datasheet values). A steady-state heat balance `T - T_amb = k_j I^2 R` maps temperature to
current; k_j is calibrated per transformation point so that `sigma_ref` (140 MPa) gives
exactly the thesis currents: `I_j(s) = I_j,ref * sqrt((T_j(s) - T_amb) / (T_j(sigma_ref) -
T_amb))` (R at a given transformation point taken as load-independent). Higher stress thus
needs more current, and since C_M < C_A the loop narrows as stress rises.

Compliance: the strain is the contraction from the initial position, and the thesis's
strain_max (2.95 %, constant for 90-210 MPa dead weights) already includes the wire's
elastic response to a constant load. A force that changes with the motion (a bias spring, an
external force input) stretches the wire elastically by dF / (n A E(x)), with the Reuss mix
`1/E = x/E_A + (1-x)/E_M`. Against the thesis's bias spring this alone brings the maximum
strain from 2.95 % to about 2.67 % (measured in the thesis: 2.6 %).

Heat balance in time (design choice): the temperature follows the Joule heating with one
time constant, `tau_thermal dq/dt = I^2 - q` (q in mA^2, the squared current the wire's
temperature corresponds to at steady state), and the branches, the minor-loop creep and
the martensite line are driven by sqrt(q), not by I. 1 s is the order of a 0.2 mm wire in
still air (rho c d / 4h with h ~ 150 W/m^2K gives 1-2 s; the datasheet's activation /
relaxation times are 1 / 2.2 s) and keeps the spec 2.4 sine cycle nearly full at 0.3 Hz.
Without it the strain and resistance loops with the thesis's Kp 300 oscillate: the bench's
lags (load, DAQ filter, sampling) alone leave them with no gain margin.

Minor loops (design choice): inside the hysteresis loop x creeps with the lagged current at
`minor_slope * 4 x (1 - x)` per mA (0.002 at x = 0.5, a fifth of the heating branch's
steepest slope, 0.0092 per mA; nothing at x = 0 or 1, so a cold wire heated below As stays
put): minor loops are tilted, not horizontal. This matters for resistance feedback: with x
frozen, the martensite line makes R rise with current inside the loop, the opposite sign of
the transformation's drop, and a positive-feedback PI drifts across the loop and back
forever (a limit cycle of about 80 mA). The thesis's resistance PI settled, so the real
wire's minor loops cannot be flat; 0.002 is the smallest round value with which every
resistance loop of the catalogue settles at 90, 140 and 210 MPa and against the spring
(0.001 leaves some steps cycling). Setting both parameters to 0 gives the bare structure of
spec 2.2.

Two models (issue 17): `thermal = False` (the default) is everything above, the thesis's
current-driven structure; `thermal = True` replaces the current-driven branches, rate limits
and tau_thermal by a physical heat balance in degC (thermal.py: heat capacity, latent heat,
convection to T_amb, Joule heating), with the same hysteresis structure on temperature.
Both respond to the ambient: here the transformation currents were measured in T_amb_ref
and shift with T_amb (parameter) + T_amb_offset (input).

Time stepping: inputs are held over a step. The heat state is advanced exactly; the branch
bounds are taken at mid-step (first order in the step: 0.015 % strain at most at 10 ms on
full-range current steps; exact with tau_thermal = 0). With
a load that does not depend on the motion (no spring) that is one update per step. With a
spring, the stress depends on x and the step is split into equal sub-steps no longer than
`max_substep` (1 ms by default).
Start: x0 at ambient, or with `standby_current` the wire settled under a current held before
t = 0 (steady heat state, the fraction the hysteresis holds it at, the strain measured from
there): a bench that parks the wire at a standby current (docs/calibration.md).
Heating depends on |I|; the voltage keeps the sign of I. A wire cannot push: negative
tension is treated as slack (0 MPa) for the transformation shift and reported as 0.
"""

import math
from collections.abc import Mapping
from typing import Any

from .._runtime import Model, ModelError, ParameterError, with_defaults
from .thermal import THERMAL_DEFAULTS, ThermalWire

#: Most sub-steps one communication step may be split into (a tiny max_substep would hang).
MAX_SUBSTEPS = 100_000

G = 9.80665  # m/s^2, standard gravity: dead weights are given in kg
_LOGIT_99 = 2.0 * math.log(99.0)  # a sigmoid of slope a is at 1 % / 99 % over 2 ln 99 / a

#: Thesis values (spec sections 1-2); one source for every constant of the plant.
DEFAULTS: dict[str, Any] = {
    "length": 100.0,  # mm, characterisation specimen
    "diameter": 0.2,  # mm, Flexinol 200 HT
    "n_parallel": 1,  # wires sharing the load
    "mass": 0.45,  # kg, 450 g dead weight = 140 MPa on one 0.2 mm wire (reference data set)
    "spring_rate": 0.0,  # N/mm
    "spring_preload": 0.0,  # N
    "strain_max": 2.95,  # %, max recoverable strain at 140 MPa
    "I_Mf": 250.0,  # mA, transformation currents at sigma_ref
    "I_As": 300.0,
    "I_Ms": 450.0,
    "I_Af": 550.0,
    "sigma_ref": 140.0,  # MPa
    "rate_heat": 4.0,  # %/s, activation (strain rising)
    "rate_cool": 1.8,  # %/s, relaxation (strain falling)
    "R_A": 24.79,  # Ohm/m, austenite
    "R_max": 29.06,  # Ohm/m, martensite at the start of transformation (I_As)
    "R_slope": 0.0029,  # Ohm/(m mA), martensite line (derived, see module docstring)
    "E_M": 28.0,  # GPa
    "E_A": 75.0,  # GPa
    "T_Mf": 62.0,  # degC, stress-free datasheet
    "T_Ms": 72.0,
    "T_As": 88.0,
    "T_Af": 98.0,
    "C_M": 5.8,  # MPa/K, Clausius-Clapeyron slopes measured in the thesis
    "C_A": 7.4,
    "T_amb": 25.0,  # degC, ambient temperature
    "T_amb_ref": 25.0,  # degC, ambient of the characterisation the currents were measured in
    "x0": 0.0,  # initial austenite fraction
    "standby_current": 0.0,  # mA, held before t = 0: the wire starts settled under it
    "minor_slope": 0.002,  # 1/mA, slope of x inside the hysteresis loop (design choice)
    "tau_thermal": 1.0,  # s, time constant of the wire's heat balance (design choice)
    "max_substep": 0.001,  # s
    # --- the physical heat balance (thermal = True; see fmus/sma_wire/thermal.py) ---------
    "thermal": False,  # False: the thesis's current-driven model (spec 2.2); True: physical
    **THERMAL_DEFAULTS,
}

#: The thesis's bias spring (spec 2.3): 7.5 N at 3 % strain of the 100 mm wire, no preload.
BIAS_SPRING = {"mass": 0.0, "spring_rate": 7.5 / 3.0, "spring_preload": 0.0}

#: The thesis's dead-weight load cases on the 100 mm wire (spec 1): kg for ~90/140/210 MPa.
LOAD_CASES_KG = {90: 0.286, 140: 0.45, 210: 0.66}


def cross_section_mm2(diameter_mm: float) -> float:
    return math.pi * diameter_mm**2 / 4.0


def _sigmoid(z: float) -> float:
    if z >= 0.0:
        return 1.0 / (1.0 + math.exp(-z))
    e = math.exp(z)
    return e / (1.0 + e)


class SmaWire(Model):
    """Pure model of one wire (or n identical wires sharing a load, driven by one current)."""

    state_fields = ("x", "heat", "temperature")

    def __init__(self, params: Mapping[str, Any] | None = None, log=None) -> None:
        p = with_defaults(DEFAULTS, params, "wire")
        _check_order(p, "I_Mf", "I_Ms", "cooling branch: Mf current must be below Ms")
        _check_order(p, "I_As", "I_Af", "heating branch: As current must be below Af")
        _check_order(p, "T_Mf", "T_Ms", "Mf temperature must be below Ms")
        _check_order(p, "T_As", "T_Af", "As temperature must be below Af")
        _check_order(p, "R_A", "R_max", "resistance must drop on transformation")
        self._area_total = p["n_parallel"] * cross_section_mm2(p["diameter"])  # mm^2
        self._dead_force = p["mass"] * G + p["spring_preload"]  # N
        # Heat-balance calibration: I_j(s)^2 = k_j (T_j0 + s / C_j - T_amb), k_j from the
        # currents measured at sigma_ref in the characterisation's ambient T_amb_ref.
        self._calibration = {}
        for point, slope in (("Mf", "C_M"), ("Ms", "C_M"), ("As", "C_A"), ("Af", "C_A")):
            rise = p[f"T_{point}"] + p["sigma_ref"] / p[slope] - p["T_amb_ref"]
            if rise <= 0.0:
                raise ParameterError(
                    f"T_{point} = {p[f'T_{point}']} degC shifted to sigma_ref = "
                    f"{p['sigma_ref']} MPa is not above T_amb_ref = {p['T_amb_ref']} degC: "
                    "the heat-balance calibration of the transformation currents needs it to be"
                )
            if p[f"T_{point}"] + p["sigma_ref"] / p[slope] <= p["T_amb"]:
                raise ParameterError(
                    f"T_amb = {p['T_amb']} degC is not below T_{point} = {p[f'T_{point}']} "
                    f"degC shifted to sigma_ref = {p['sigma_ref']} MPa: the wire would never "
                    "transform back"
                )
            self._calibration[point] = (p[f"I_{point}"] ** 2 / rise, p[f"T_{point}"], p[slope])
        # the mechanics' constants, read once (_strain and _stress run every sub-step)
        self._strain_terms = (
            p["E_A"],
            p["E_M"],
            self._area_total,
            p["spring_rate"] * p["length"],
            p["strain_max"],
        )
        self._stress_terms = (p["length"], p["spring_rate"], self._dead_force, self._area_total)
        self._rate_up = p["rate_heat"] / p["strain_max"]
        self._rate_down = p["rate_cool"] / p["strain_max"]
        self._R0 = p["R_max"] - p["R_slope"] * p["I_As"]  # martensite line at 0 mA
        self._branches_cache: tuple[tuple, tuple[float, float, float, float]] | None = None
        self._decay_cache: tuple[float, tuple[float, float] | None] | None = None
        self._thermal = ThermalWire(p, cross_section_mm2(p["diameter"])) if p["thermal"] else None
        self._ambient = p["T_amb"]  # degC, the present ambient (parameter + input offset)
        self.params, self._log = p, log  # _standby_state uses the strain, stress and log
        self._standby = self._standby_state(p)
        # the strain is reported from the position the wire starts in: the standby's
        # settling (a fraction of a percent of the transformation) is not a contraction
        self._strain_origin = self._strain(self._standby[0], 0.0) - self._strain(p["x0"], 0.0)
        super().__init__(p, log)

    def reset(self) -> None:
        # settled under the standby current (x0 at T_amb without one)
        self.x, self.temperature = self._standby  # 1, degC (thermal model)
        # mA^2: the squared current the wire's temperature corresponds to
        self.heat = float(self.params["standby_current"]) ** 2

    def _standby_state(self, p: Mapping[str, Any]) -> tuple[float, float]:
        """(x, T degC): the wire settled under the standby current, from x0 at T_amb. The
        heat balance is steady (thermal: I^2 R(x, T) = G (T - T_amb), R linear in T; the
        current-driven model's heat state is the current squared) and x is where the
        hysteresis holds it, clamp(x0, branches); refused without a steady state, logged
        when it moves x by more than 1 % of the transformation."""
        current = p["standby_current"]
        if current < 0.0:
            raise ParameterError(f"standby_current = {current} mA must not be negative")
        x0, ambient = p["x0"], float(p["T_amb"])
        if current == 0.0:
            return x0, ambient
        x, temperature, thermal = x0, ambient, self._thermal
        for _ in range(50):  # fixed point of (x, T): x moves by far less than 1e-3 per pass
            stress = self._stress(self._strain(x, 0.0), 0.0)
            if thermal is None:
                heating, cooling = self.branch_targets(current, stress)
            else:
                amps2 = (current * 1e-3) ** 2
                conductance = thermal.conductance(0.0)
                r_at_0 = thermal.resistance(x, 0.0)
                r_per_k = thermal.resistance(x, 1.0) - r_at_0
                if conductance <= amps2 * r_per_k:
                    raise ParameterError(
                        f"standby_current = {current} mA has no steady temperature: its "
                        "Joule heating grows with temperature faster than convection removes it"
                    )
                temperature = (conductance * ambient + amps2 * r_at_0) / (
                    conductance - amps2 * r_per_k
                )
                heating, cooling = thermal.branch_targets(temperature, stress)
            settled = min(max(x0, min(heating, cooling)), max(heating, cooling))
            if abs(settled - x) < 1e-12:
                break
            x = settled
        if abs(x - x0) > 0.01:
            held = f"{temperature:.1f} degC" if thermal is not None else "its heat balance"
            self.warn(
                f"standby_current = {current} mA holds the wire at {held} with austenite "
                f"fraction {x:.3f}, not x0 = {x0}: the wire starts partly transformed"
            )
        return x, float(temperature)

    # --- load ---------------------------------------------------------------------------

    def transformation_currents(self, stress: float) -> dict[str, float]:
        """Mf, Ms, As, Af currents (mA) at a tensile stress (MPa); sigma_ref gives the thesis's."""
        return dict(zip(self._calibration, self._currents(stress), strict=True))

    def _currents(self, stress: float) -> list[float]:
        """`transformation_currents`' values, in its order (Mf, Ms, As, Af)."""
        t_amb = self._ambient
        s = max(stress, 0.0)
        return [
            math.sqrt(k * max(t0 + s / c - t_amb, 0.0)) for k, t0, c in self._calibration.values()
        ]

    def _branches(self, stress: float) -> tuple[float, float, float, float]:
        """(I_A, a_A, I_M, a_M): centre and slope of the heating and cooling sigmoids."""
        cached = self._branches_cache
        if cached is not None and cached[0] == (stress, self._ambient):
            return cached[1]
        mf, ms, a_s, af = self._currents(stress)
        heat_width = max(af - a_s, 1e-9)
        cool_width = max(ms - mf, 1e-9)
        result = (0.5 * (a_s + af), _LOGIT_99 / heat_width, 0.5 * (ms + mf), _LOGIT_99 / cool_width)
        self._branches_cache = ((stress, self._ambient), result)
        return result

    def _strain(self, x: float, force_ext: float) -> float:
        e_a, e_m, area, spring_length, strain_max = self._strain_terms
        modulus = 1e3 / (x / e_a + (1.0 - x) / e_m)  # Reuss mix of the phase moduli, MPa
        stiffness = area * modulus  # N per unit strain
        stretch = 100.0 * force_ext / stiffness
        spring = spring_length / stiffness
        return (strain_max * x - stretch) / (1.0 + spring)

    def _stress(self, strain: float, force_ext: float) -> float:
        length, spring_rate, dead_force, area = self._stress_terms
        displacement = strain * length / 100.0
        force = dead_force + spring_rate * displacement + force_ext
        return max(force, 0.0) / area

    # --- dynamics -----------------------------------------------------------------------

    def branch_targets(self, current: float, stress: float) -> tuple[float, float]:
        """(x_h, x_c): the heating and cooling branch fractions at |current| and stress."""
        i_a, a_a, i_m, a_m = self._branches(stress)
        i = abs(current)
        return _sigmoid(a_a * (i - i_a)), _sigmoid(a_m * (i - i_m))

    def _advance(self, x: float, current: float, creep: float, force_ext: float, h: float) -> float:
        stress = self._stress(self._strain(x, force_ext), force_ext)
        x_h, x_c = self.branch_targets(current, stress)
        lo, hi = (x_h, x_c) if x_h <= x_c else (x_c, x_h)
        target = min(max(x + creep, lo), hi)
        if target > x:
            return min(target, x + self._rate_up * h)
        return max(target, x - self._rate_down * h)

    def _decays(self, h: float) -> tuple[float, float] | None:
        """exp(-h/2 / tau), exp(-h / tau) of the exact first-order heat balance over a
        sub-step h (None without a lag), kept for the last h: a host's steps repeat."""
        cached = self._decay_cache
        if cached is not None and cached[0] == h:
            return cached[1]
        tau = self.params["tau_thermal"]
        decays = (math.exp(-(0.5 * h) / tau), math.exp(-h / tau)) if tau > 0.0 else None
        self._decay_cache = (h, decays)
        return decays

    def _substeps(self, dt: float) -> tuple[int, float]:
        """(n, h): equal sub-steps of at most max_substep when the load depends on the
        motion; refused, not hung, when that would be more than MAX_SUBSTEPS."""
        if self.params["spring_rate"] == 0.0:
            return 1, dt
        ratio = dt / self.params["max_substep"]
        if ratio > MAX_SUBSTEPS:
            raise ModelError(
                f"max_substep = {self.params['max_substep']} s would split the {dt} s step "
                f"into more than {MAX_SUBSTEPS} sub-steps: raise max_substep"
            )
        n = max(1, math.ceil(ratio - 1e-9))
        return n, dt / n

    def step(self, inputs: Mapping[str, float], dt: float) -> dict[str, float]:
        current = inputs["current"]
        force_ext = inputs.get("force_ext", 0.0)
        self._ambient = self.params["T_amb"] + inputs.get("T_amb_offset", 0.0)
        if self._thermal is not None:
            return self._step_thermal(current, force_ext, inputs.get("h_offset", 0.0), dt)
        x = self.x
        if dt > 0.0:
            n, h = self._substeps(dt)
            heat = self.heat
            slope = self.params["minor_slope"]
            # the temperature rise is proportional to I^2 R, so the lag acts on I^2 (mA^2),
            # exactly with the current held
            drive = current * current
            decays = self._decays(h)
            for _ in range(n):
                # the branch target follows the temperature at mid-step
                if decays is None:
                    mid, end = math.sqrt(drive), drive
                else:
                    mid = math.sqrt(drive + (heat - drive) * decays[0])
                    end = drive + (heat - drive) * decays[1]
                # only material that can still transform creeps: none at x = 0 or 1
                creep = slope * 4.0 * x * (1.0 - x) * (math.sqrt(end) - math.sqrt(heat))
                x = self._advance(x, mid, creep, force_ext, h)
                heat = end
            self.x, self.heat = x, heat
        return self.outputs(current, force_ext)

    def _step_thermal(
        self, current: float, force_ext: float, h_offset: float, dt: float
    ) -> dict[str, float]:
        """The physical heat balance (thermal.py), sub-stepped like the current model."""
        thermal = self._thermal
        if dt > 0.0:
            n, h = self._substeps(dt)
            amps2 = (current * 1e-3) ** 2
            conductance = thermal.conductance(h_offset)

            def stress_of(x: float) -> float:
                return self._stress(self._strain(x, force_ext), force_ext)

            x, temperature = self.x, self.temperature
            for _ in range(n):
                heating = amps2 * thermal.resistance(x, temperature)
                x, temperature = thermal.advance(
                    x, temperature, heating, self._ambient, conductance, stress_of, h
                )
            self.x, self.temperature = x, temperature
        return self.outputs(current, force_ext)

    def outputs(self, current: float, force_ext: float = 0.0) -> dict[str, float]:
        p = self.params
        x = self.x
        strain = self._strain(x, force_ext)
        if self._thermal is not None:
            resistance = self._thermal.resistance(x, self.temperature)
            temperature = self.temperature
        else:
            # the martensite line rises with temperature, i.e. with the lagged current
            heating = abs(current) if p["tau_thermal"] <= 0.0 else math.sqrt(self.heat)
            r_m = self._R0 + p["R_slope"] * heating
            resistance = p["R_A"] + (r_m - p["R_A"]) * (1.0 - x)
            temperature = self._equivalent_temperature(heating, resistance)
        amps = current * 1e-3
        reported = strain - self._strain_origin
        return {
            "strain": reported,
            "displacement": reported * p["length"] / 100.0,
            "resistance": resistance,
            "voltage": amps * resistance * p["length"] * 1e-3,
            "power": amps * amps * resistance,
            "austenite_fraction": x,
            "stress": self._stress(strain, force_ext),
            "temperature": temperature,
        }

    def _equivalent_temperature(self, current: float, resistance: float) -> float:
        """The current-driven model has no temperature: report the steady-state one its
        (lagged) current would give in the physical heat balance's still air."""
        p = self.params
        conductance = p["h_conv"] * math.pi * p["diameter"] * 1e-3
        return self._ambient + (current * 1e-3) ** 2 * resistance / conductance


def _check_order(p: Mapping[str, Any], low: str, high: str, why: str) -> None:
    if not p[low] < p[high]:
        raise ParameterError(f"{low} = {p[low]} must be below {high} = {p[high]} ({why})")
