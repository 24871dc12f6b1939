"""The thesis's actuator design method (spec 8) as a design aid: from load and stroke to the
wires, and an SSP of the result (the actuator's strain PI loop) ready to simulate.

Steps, as the thesis designed its actuator (10 N, 10 mm -> two 0.2 mm wires of >= 400 mm):

1. wire length from stroke and the recoverable strain (the plant's `strain_max`, 2.95 %,
   practically constant over 90-210 MPa), plus the bending losses over pulleys as extra
   length: `L = stroke / strain x (1 + bend_loss)`. The thesis went from 333 mm (3 %) to
   "at least 400 mm" with pulleys of >= 10 mm bend radius: bend_loss 0.2 by default;
2. number of wires in parallel from the load at the working stress (190 MPa by default, the
   low end of the recommended 190-200 MPa): `n = ceil(F / (sigma_work A))`;
3. the resulting stress `F / (n A)`, and from the plant's load dependence the currents
   that start and finish the contraction at that stress (other diameters: currents scaled
   by d^1.5, see harness.ssp.actuator.current_scale);
4. the current limit: the thesis's 750 mA over its actuator's finish current, the same
   margin on the new finish current; the supply voltage that limit needs (wires in series,
   1 Ohm shunt) against the bench's 32 V; the holding power;
5. power-to-weight of the active element: the work `F x stroke` done in the datasheet's 1 s
   activation time over the wires' mass (the thesis: about 0.6 W/g).
"""

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

from fmus.daq.electronic_load import DEFAULTS as LOAD
from fmus.sma_wire.model import DEFAULTS as WIRE
from fmus.sma_wire.model import G, SmaWire, cross_section_mm2
from harness.ssp.actuator import (
    THESIS_ACTUATOR,
    THESIS_CURRENT_LIMIT_MA,
    ActuatorDesign,
    current_scale,
    on_actuator,
)
from harness.ssp.ssd import to_xml

#: Wire and design facts of the thesis (spec 1, 8) the method uses.
WORKING_STRESS_MPA = 190.0  # recommended 190-200 MPa
MAX_RECOVERY_STRESS_MPA = 600.0
THESIS_BEND_LOSS = 0.2  # 333 mm -> 400 mm for the pulleys
DENSITY_G_PER_MM3 = 6.45e-3  # 6.45 g/cm^3
ACTIVATION_TIME_S = 1.0  # datasheet
TEMPLATE_LOOP = "strain_pi_ki55"


class DesignError(ValueError):
    """An input the method cannot design for; the message names it."""


@dataclass(frozen=True)
class Design:
    load_N: float
    stroke_mm: float
    diameter_mm: float
    working_stress_MPa: float
    bend_loss: float
    base_length_mm: float  # stroke / recoverable strain
    length_mm: float  # with bending losses
    wires: int
    stress_MPa: float
    currents_mA: dict[str, float]  # Mf, Ms, As, Af at the stress
    current_limit_mA: float
    supply_voltage_V: float  # needed at the limit, wires in series + shunt
    holding_power_W: float  # at the limit, contracted (austenite)
    wire_mass_g: float
    power_to_weight_W_per_g: float

    @property
    def expected_stroke_mm(self) -> float:
        """The end-effector's stroke through a pulley path like the thesis's (the SSP's
        mechanism): the length's allowance is a design margin, this is what it buys."""
        return self.actuator.full_stroke_mm

    @property
    def actuator(self) -> ActuatorDesign:
        return ActuatorDesign(
            length_mm=self.length_mm,
            wires=self.wires,
            mass_kg=self.load_N / G,
            diameter_mm=self.diameter_mm,
            current_limit_mA=self.current_limit_mA,
        )


def _positive(name: str, value: float) -> float:
    if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
        raise DesignError(f"{name} = {value!r}: must be a positive number")
    return float(value)


def _finish_current(diameter_mm: float, stress_MPa: float) -> dict[str, float]:
    plant = SmaWire(ActuatorDesign(diameter_mm=diameter_mm).wire_parameters())
    return plant.transformation_currents(stress_MPa)


def design(
    load_N: float,
    stroke_mm: float,
    diameter_mm: float = WIRE["diameter"],
    stress_MPa: float = WORKING_STRESS_MPA,
    bend_loss: float = THESIS_BEND_LOSS,
) -> Design:
    """Apply the thesis's method; DesignError names a bad input."""
    load_N = _positive("load", load_N)
    stroke_mm = _positive("stroke", stroke_mm)
    diameter_mm = _positive("diameter", diameter_mm)
    stress_MPa = _positive("working stress", stress_MPa)
    if stress_MPa > MAX_RECOVERY_STRESS_MPA:
        raise DesignError(
            f"working stress = {stress_MPa:g} MPa: above the wire's max recovery stress "
            f"{MAX_RECOVERY_STRESS_MPA:g} MPa (recommended 190-200 MPa)"
        )
    if not (math.isfinite(bend_loss) and bend_loss >= 0.0):
        raise DesignError(f"bend loss = {bend_loss!r}: must be a number >= 0")
    strain = WIRE["strain_max"] / 100.0
    base = stroke_mm / strain
    length = base * (1.0 + bend_loss)
    area = cross_section_mm2(diameter_mm)
    wires = max(1, math.ceil(load_N / (stress_MPa * area) - 1e-9))
    stress = load_N / (wires * area)
    currents = _finish_current(diameter_mm, stress)
    thesis_af = _finish_current(WIRE["diameter"], THESIS_ACTUATOR.stress_MPa)["Af"]
    scale = THESIS_CURRENT_LIMIT_MA / thesis_af
    limit = 5.0 * round(scale * currents["Af"] / 5.0)  # to the nearest 5 mA
    r_per_mm = 1e-3 * WIRE["R_max"] * (WIRE["diameter"] / diameter_mm) ** 2
    supply = 1e-3 * limit * (wires * length * r_per_mm + LOAD["shunt_resistance"])
    r_a_per_mm = 1e-3 * WIRE["R_A"] * (WIRE["diameter"] / diameter_mm) ** 2
    holding = wires * (1e-3 * limit) ** 2 * r_a_per_mm * length
    mass = DENSITY_G_PER_MM3 * wires * area * length
    work_rate = load_N * stroke_mm * 1e-3 / ACTIVATION_TIME_S
    return Design(
        load_N,
        stroke_mm,
        diameter_mm,
        stress_MPa,
        bend_loss,
        base,
        length,
        wires,
        stress,
        currents,
        limit,
        supply,
        holding,
        mass,
        work_rate / mass,
    )


def describe(d: Design) -> str:
    c = d.currents_mA
    lines = [
        f"requirement           {d.load_N:g} N over {d.stroke_mm:g} mm, "
        f"{d.diameter_mm:g} mm Flexinol wire",
        f"wire length           {d.stroke_mm:g} mm / {WIRE['strain_max']:g} % = "
        f"{d.base_length_mm:.0f} mm, + {100 * d.bend_loss:.0f} % bending losses = "
        f"{d.length_mm:.0f} mm each",
        f"expected stroke       {d.expected_stroke_mm:.1f} mm at full recovery, through "
        f"the thesis's pulley path ({100 * d.actuator.stroke_loss:.1f} % lost)",
        f"wires in parallel     {d.wires} (load / ({d.working_stress_MPa:g} MPa x "
        f"{cross_section_mm2(d.diameter_mm):.4f} mm^2) = "
        f"{d.load_N / (d.working_stress_MPa * cross_section_mm2(d.diameter_mm)):.2f})",
        f"stress                {d.stress_MPa:.1f} MPa per wire",
        f"contraction currents  As {c['As']:.0f} mA, Af {c['Af']:.0f} mA "
        f"(relaxation Ms {c['Ms']:.0f}, Mf {c['Mf']:.0f} mA)",
        f"current limit         {d.current_limit_mA:g} mA (wires in series electrically)",
        f"supply voltage        {d.supply_voltage_V:.1f} V at the limit "
        f"(bench supply {LOAD['supply_voltage']:g} V)",
        f"holding power         {d.holding_power_W:.1f} W at the limit",
        f"active mass           {d.wire_mass_g:.3f} g",
        f"power-to-weight       {d.power_to_weight_W_per_g:.2f} W/g "
        f"({d.load_N:g} N x {d.stroke_mm:g} mm in {ACTIVATION_TIME_S:g} s)",
    ]
    if d.expected_stroke_mm < d.stroke_mm:
        needed = 1.0 / (1.0 - d.actuator.stroke_loss) - 1.0
        lines.append(
            f"warning               {d.expected_stroke_mm:.1f} mm is short of the "
            f"{d.stroke_mm:g} mm stroke: a bend loss of at least {100 * needed:.1f} % covers "
            "the thesis's pulley path"
        )
    if d.supply_voltage_V > LOAD["supply_voltage"]:
        lines.append(
            f"warning               the {LOAD['supply_voltage']:g} V supply cannot push "
            f"{d.current_limit_mA:g} mA through {d.wires} wires in series"
        )
    return "\n".join(lines)


def write_ssp(d: Design, name: str, fmu_dir: Path, out_dir: Path) -> Path:
    """The actuator's strain PI loop for this design, packed as out_dir/<name>.ssp."""
    from harness.ssp.catalogue import LOOPS, pack

    scale = current_scale(d.diameter_mm)
    base = LOOPS[TEMPLATE_LOOP].build()
    gains = base.component("controller").parameters
    system = on_actuator(
        base,
        name,
        d.actuator,
        controller={"Kp": gains["Kp"] * scale, "Ki": gains["Ki"] * scale},
        summary=(
            f"Designed actuator: {d.wires} x {d.length_mm:.0f} mm, {d.diameter_mm:g} mm wires, "
            f"{d.load_N:g} N, strain PI (thesis gains x {scale:.3g}), thesis strain profile"
        ),
    )
    with tempfile.TemporaryDirectory(prefix="sma_cosim_design_") as tmp:
        ssd = Path(tmp) / f"{name}.ssd"
        ssd.write_bytes(to_xml(system))
        return pack(ssd, fmu_dir, out_dir)
