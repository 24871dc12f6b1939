"""The catalogue of thesis loops (spec 3-7) as SSP systems, one source for every SSD.

Each loop is described here once; `sma-cosim build` writes its SSD to ssp/<loop>.ssd (the
committed, human-readable copy; a test keeps it equal to this code) and packs
dist/ssp/<loop>.ssp with the FMUs and parameter sets it needs. Connector types and units come
from the FMUs' own variable declarations. Closed loops are
command -> controller -> electronic load -> wire -> DAQ -> controller, with the controller
designed at 140 MPa (spec 5); load variants are the parameter sets ssp/parameters/load_*.ssv,
applied to any loop with `--ssv`.
"""

from dataclasses import dataclass
from pathlib import Path

from fmus.controllers.command import THESIS_PROFILES
from fmus.controllers.narma import weights_name as narma_weights_name
from fmus.sma_wire.model import BIAS_SPRING, LOAD_CASES_KG
from fmus.sma_wire.model import DEFAULTS as WIRE
from harness.build.archive import write_zip
from harness.ssp import ssv
from harness.ssp.actuator import (
    THESIS_CURRENT_LIMIT_MA,
    characterisation_stop,
    feedforward_parameters,
    on_actuator,
)
from harness.ssp.components import component
from harness.ssp.ssd import Component, Connection, System, to_xml
from harness.ssp.ssd import read as read_ssd

SSP_SOURCES = Path(__file__).resolve().parents[2] / "ssp"
PARAMETERS = SSP_SOURCES / "parameters"

FEEDBACK_UNITS = {"strain": "%", "resistance": "Ohm/m", "power": "W/m"}

#: Resistance loops keep this much current flowing (design choice): resistance is measured
#: as V/I, which at 0 mA does not exist, so a PI that has driven the current to 0 after an
#: overshoot would never see the wire cool and would stay there. The thesis's simulations
#: computed R from a model at any current; its NARMA-L2 controller used the same 100 mA floor.
RESISTANCE_MIN_CURRENT = 100.0  # mA
LOAD_VARIANTS = {
    "load_90MPa": ({"wire.mass": LOAD_CASES_KG[90]}, "Dead weight of 286 g: about 90 MPa"),
    "load_140MPa": ({"wire.mass": LOAD_CASES_KG[140]}, "Dead weight of 450 g: about 140 MPa"),
    "load_210MPa": ({"wire.mass": LOAD_CASES_KG[210]}, "Dead weight of 660 g: about 210 MPa"),
    "load_spring": (
        {f"wire.{k}": v for k, v in BIAS_SPRING.items()},
        "Bias spring of 7.5 N at 3 % strain instead of a dead weight",
    ),
}


def _bench(wire_parameters: dict | None = None) -> list[Component]:
    length = WIRE["length"]
    return [
        component(
            "ElectronicLoad",
            "load",
            {"wire_length": length},
            "Electronic load: driver gain, 16-bit DAC, regulation, supply limits",
        ),
        component(
            "SmaWire",
            "wire",
            {"mass": LOAD_CASES_KG[140], **(wire_parameters or {})},
            "Flexinol 200 HT wire, 100 mm, 450 g dead weight (140 MPa)",
        ),
        component(
            "Daq",
            "daq",
            {"wire_length": length},
            "16-bit DAQ at 100 Hz, noise, 3rd-order 5 Hz low-pass",
        ),
    ]


def _bench_connections(driver: str, driver_output: str) -> list[Connection]:
    return [
        Connection(driver, driver_output, "load", "current_command"),
        Connection("wire", "resistance", "load", "wire_resistance"),
        Connection("load", "current", "wire", "current"),
        Connection("load", "current", "daq", "wire_current"),
        Connection("wire", "voltage", "daq", "wire_voltage"),
        Connection("wire", "displacement", "daq", "wire_displacement"),
    ]


def _feedforward(feedback: str) -> dict:
    if feedback == "power":
        return {}  # the FMU's default inverse model is the thesis power polynomial
    return ssv.read(PARAMETERS / f"feedforward_{feedback}_140MPa.ssv")


def driven_inputs_only(system: System) -> System:
    """`system` without the input connectors that no connection drives.

    Such an input keeps its start value (or the value its parameter binding gives it) in
    every master, so the SSD need not expose it; and exposed, it breaks third-party
    masters: fmpy's `simulate_ssp` wires an undriven input connector to whatever the
    previous input was connected to (fmpy issue #690: `load.open_circuit` got
    `wire.resistance`), and the toolbox container expects every input to be linked.
    """
    driven = {(c.end_element, c.end_connector) for c in system.connections}
    for comp in system.components:
        comp.connectors = [
            c for c in comp.connectors if c.kind != "input" or (comp.name, c.name) in driven
        ]
    return system


@dataclass(frozen=True)
class Loop:
    name: str
    summary: str
    factory: "callable"

    def build(self) -> System:
        """The loop's system as its SSD describes it: every input connector is driven."""
        return driven_inputs_only(self.factory())


def _thesis_loop(name: str, feedback: str, controller: Component, summary: str) -> System:
    """Command (the thesis profile of `feedback`) -> controller -> bench -> controller."""
    profile, stop = THESIS_PROFILES[feedback]
    command = component(
        "CommandSource",
        "command",
        {"profile": profile},
        f"Thesis {feedback} command profile",
        {"command": FEEDBACK_UNITS[feedback]},
    )
    connections = [
        Connection("command", "command", "controller", "command"),
        Connection("daq", feedback, "controller", "measurement"),
        *_bench_connections("controller", "current_command"),
    ]
    return System(name, summary, [command, controller, *_bench()], connections, stop)


def closed_loop(
    name: str, feedback: str, kp: float, ki: float, feedforward: bool, summary: str
) -> System:
    unit = FEEDBACK_UNITS[feedback]
    params = {"Kp": kp, "Ki": ki}
    if feedback == "resistance":
        params |= {"positive_feedback": True, "output_min": RESISTANCE_MIN_CURRENT}
    if feedforward:
        params |= _feedforward(feedback)
    fmu = "PIFeedForward" if feedforward else "PI"
    units = {"command": unit, "measurement": unit}
    return _thesis_loop(
        name, feedback, component(fmu, "controller", params, summary, units), summary
    )


def narma_loop(name: str, feedback: str, summary: str) -> System:
    """The thesis profile closed through the NARMA-L2 controller trained at 140 MPa."""
    unit = FEEDBACK_UNITS[feedback]
    params = {"weights": narma_weights_name(feedback), "feedback": feedback}
    units = {"command": unit, "measurement": unit, "f_prediction": unit}
    return _thesis_loop(
        name, feedback, component("NarmaL2", "controller", params, summary, units), summary
    )


def indirect_loop(
    name: str, via: str, kp: float, ki: float, summary: str, branches: bool = False
) -> System:
    profile, stop = THESIS_PROFILES["strain"]
    unit = FEEDBACK_UNITS[via]
    fitted = f"map_strain_to_{via}{'_branches' if branches else ''}_140MPa.ssv"
    map_params = ssv.read(PARAMETERS / fitted)
    params = {"Kp": kp, "Ki": ki}
    if via == "resistance":
        params |= {"positive_feedback": True, "output_min": RESISTANCE_MIN_CURRENT}
    components = [
        component(
            "CommandSource",
            "command",
            {"profile": profile},
            "Thesis strain profile",
            {"command": "%"},
        ),
        component(
            "CommandMap",
            "map",
            map_params,
            f"Strain command to {via} command",
            {"input": "%", "output": unit},
        ),
        component(
            "PI",
            "controller",
            params,
            f"{via.capitalize()} PI",
            {"command": unit, "measurement": unit},
        ),
        *_bench(),
    ]
    connections = [
        Connection("command", "command", "map", "input"),
        Connection("map", "output", "controller", "command"),
        Connection("daq", via, "controller", "measurement"),
        *_bench_connections("controller", "current_command"),
    ]
    return System(name, summary, components, connections, stop)


def open_loop(name: str, source: dict, stop: float, step: float, summary: str) -> System:
    components = [
        component("CommandSource", "command", source, summary, {"command": "mA"}),
        *_bench(),
    ]
    return System(
        name, summary, components, _bench_connections("command", "command"), stop, step_size=step
    )


LOOPS: dict[str, Loop] = {}


def _add(name: str, summary: str, build) -> None:
    LOOPS[name] = Loop(name, summary, build)


for _fb, _kp, _kis in (
    ("strain", 300.0, (55.0, 110.0)),
    ("resistance", 300.0, (35.0, 70.0)),
    ("power", 100.0, (49.0, 99.0)),
):
    for _ki in _kis:
        _summary = f"{_fb.capitalize()} feedback, PI Kp {_kp:g} Ki {_ki:g}, thesis profile"
        _add(
            f"{_fb}_pi_ki{_ki:g}",
            _summary,
            lambda n=f"{_fb}_pi_ki{_ki:g}", f=_fb, p=_kp, i=_ki, s=_summary: closed_loop(
                n, f, p, i, False, s
            ),
        )
    _summary = f"{_fb.capitalize()} feedback, PI Kp {_kp:g} Ki {_kis[0]:g} + feed-forward Kff 0.8"
    _add(
        f"{_fb}_piff",
        _summary,
        lambda n=f"{_fb}_piff", f=_fb, p=_kp, i=_kis[0], s=_summary: closed_loop(
            n, f, p, i, True, s
        ),
    )

for _fb in ("strain", "resistance", "power"):
    _summary = f"{_fb.capitalize()} feedback, NARMA-L2 (trained at 140 MPa), thesis profile"
    _add(
        f"{_fb}_narma",
        _summary,
        lambda n=f"{_fb}_narma", f=_fb, s=_summary: narma_loop(n, f, s),
    )

_add(
    "strain_via_resistance",
    "Indirect strain control: strain -> resistance map, resistance PI Kp 300 Ki 70",
    lambda: indirect_loop(
        "strain_via_resistance", "resistance", 300.0, 70.0, LOOPS["strain_via_resistance"].summary
    ),
)
_add(
    "strain_via_power",
    "Indirect strain control: strain -> power map, power PI Kp 100 Ki 99",
    lambda: indirect_loop(
        "strain_via_power", "power", 100.0, 99.0, LOOPS["strain_via_power"].summary
    ),
)
_add(
    "strain_via_power_branches",
    "Indirect strain control via power, heating/cooling-branch map (beyond the thesis)",
    lambda: indirect_loop(
        "strain_via_power_branches",
        "power",
        100.0,
        99.0,
        LOOPS["strain_via_power_branches"].summary,
        branches=True,
    ),
)
_add(
    "characterisation",
    "Open loop: triangle 0 -> 610 -> 0 mA at 0.22 mA/s (thesis Fig. 36)",
    lambda: open_loop(
        "characterisation",
        {"mode": "triangle"},
        5546.0,  # the 5545.45 s triangle, rounded up to whole 0.1 s steps
        0.1,
        LOOPS["characterisation"].summary,
    ),
)
_add(
    "bode",
    "Open loop: current 305 + 305 sin(2 pi 0.05 t) mA, the Bode experiment",
    lambda: open_loop(
        "bode", {"mode": "sine", "sine_frequency": 0.05}, 100.0, 0.01, LOOPS["bode"].summary
    ),
)
_add(
    "bode_wire",
    "Open loop, wire alone: current 305 + 305 sin(2 pi f t) mA (the thesis's Bode "
    "experiment, `sma-cosim bode`)",
    lambda: System(
        "bode_wire",
        LOOPS["bode_wire"].summary,
        [
            component(
                "CommandSource",
                "command",
                {"mode": "sine", "sine_frequency": 0.05},
                "Bode current",
                {"command": "mA"},
            ),
            _bench()[1],
        ],
        [Connection("command", "command", "wire", "current")],
        100.0,
    ),
)


# The linear actuator (spec 8, harness/ssp/actuator.py): thesis loops moved onto two 430 mm wires
# carrying 1 kg, with a 750 mA limit; feed-forward uses inverse models fitted on the actuator
# (`sma-cosim fit-inverse --load actuator`); NARMA-L2 keeps the single wire's 140 MPa
# training, valid per metre of wire (the actuator's 156 MPa is a load it was not trained at).
def _actuator_loop(name: str, base: str, summary: str, feedforward: str | None = None, **kw):

    controller = feedforward_parameters(feedforward, PARAMETERS) if feedforward else {}
    return on_actuator(LOOPS[base].build(), name, controller=controller, summary=summary, **kw)


for _fb, _base in (("strain", "ki55"), ("resistance", "ki35"), ("power", "ki49")):
    for _kind, _from, _ff in (
        ("pi", f"{_fb}_pi_{_base}", None),
        ("piff", f"{_fb}_piff", _fb),
        ("narma", f"{_fb}_narma", None),
    ):
        _name = f"actuator_{_fb}_{_kind}"
        _summary = "Actuator (2 x 430 mm, 1 kg, 750 mA): " + LOOPS[_from].summary
        _add(
            _name,
            _summary,
            lambda n=_name, b=_from, s=_summary, f=_ff: _actuator_loop(n, b, s, f),
        )


def _actuator_characterisation():

    return _actuator_loop(
        "actuator_characterisation",
        "characterisation",
        LOOPS["actuator_characterisation"].summary,
        command={"ramp_peak": THESIS_CURRENT_LIMIT_MA},
        stop=characterisation_stop(),
    )


_add(
    "actuator_characterisation",
    "Actuator open loop: triangle 0 -> 750 -> 0 mA at 0.22 mA/s (max displacement)",
    _actuator_characterisation,
)


def fmus_of(system: System) -> list[str]:
    return sorted({Path(c.source).stem for c in system.components})


def write_sources(ssp_dir: Path = SSP_SOURCES) -> list[Path]:
    """Write every loop's SSD and every load variant's SSV; return the paths."""
    written = []
    for loop in LOOPS.values():
        path = ssp_dir / f"{loop.name}.ssd"
        path.write_bytes(to_xml(loop.build()))
        written.append(path)
    for name, (values, description) in LOAD_VARIANTS.items():
        path = ssp_dir / "parameters" / f"{name}.ssv"
        ssv.write(path, name, values, description)
        written.append(path)
    return written


def pack(ssd_path: Path, fmu_dir: Path, out_dir: Path) -> Path:
    """dist/ssp/<loop>.ssp from a committed SSD: SystemStructure.ssd, the FMUs it uses and
    every parameter set of ssp/parameters/ (so `--ssv resources/load_90MPa.ssv` works from
    an unpacked copy). The result is self-contained and relocatable."""
    system = read_ssd(ssd_path)
    out_dir.mkdir(parents=True, exist_ok=True)
    content = {"SystemStructure.ssd": ssd_path.read_bytes()}
    for fmu in fmus_of(system):
        content[f"resources/{fmu}.fmu"] = (fmu_dir / f"{fmu}.fmu").read_bytes()
    for path in sorted(PARAMETERS.glob("*.ssv")):
        content[f"resources/{path.name}"] = path.read_bytes()
    # byte-reproducible (no file dates inside) and atomic, like the FMUs
    return write_zip(out_dir / f"{ssd_path.stem}.ssp", content)


def pack_all(fmu_dir: Path, out_dir: Path) -> list[Path]:
    return [pack(SSP_SOURCES / f"{name}.ssd", fmu_dir, out_dir) for name in LOOPS]
