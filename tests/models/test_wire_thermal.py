"""The wire's physical heat balance (thermal = true, fmus/sma_wire/thermal.py): the measured
ramp still holds, the heat balance is the physical one, ambient and cooling act in the
expected direction, and sub-stepping is bounded."""

import math

import pytest

from fmus._runtime import ModelError, ParameterError
from fmus.sma_wire.model import BIAS_SPRING, DEFAULTS, SmaWire
from fmus.sma_wire.slave import VARIABLES
from harness.analysis.characterisation import model_ramp, summary
from harness.ssp import ssv
from harness.ssp.catalogue import PARAMETERS

#: The thermal wire of the calibrated bench (its one source: the parameter set).
THERMAL = {k.split(".", 1)[1]: v for k, v in ssv.read(PARAMETERS / "wire_thermal.ssv").items()}


def test_thermal_wire_keeps_the_measured_characterisation_at_140_MPa():
    numbers = summary(model_ramp(THERMAL))
    assert numbers["max strain (%)"] == pytest.approx(2.95, abs=0.05)
    assert numbers["half-strain current, heating (mA)"] == pytest.approx(425.0, abs=10.0)
    assert numbers["half-strain current, cooling (mA)"] == pytest.approx(350.0, abs=10.0)
    assert numbers["max resistance (Ohm/m)"] == pytest.approx(DEFAULTS["R_max"], abs=0.1)
    assert numbers["min resistance (Ohm/m)"] == pytest.approx(DEFAULTS["R_A"], abs=0.1)


def test_steady_temperature_is_the_heat_balance_of_joule_heating_and_convection():
    wire = SmaWire(THERMAL)
    for _ in range(600):  # 60 s at 500 mA: many thermal time constants
        out = wire.step({"current": 500.0}, 0.1)
    conductance = DEFAULTS["h_conv"] * math.pi * DEFAULTS["diameter"] * 1e-3  # W/(m K)
    expected = DEFAULTS["T_amb"] + out["power"] / conductance
    assert out["temperature"] == pytest.approx(expected, rel=1e-6)


def test_thermal_time_constant_is_rho_c_a_over_h_perimeter_outside_the_transformation():
    wire = SmaWire(THERMAL)
    d = DEFAULTS["diameter"] * 1e-3
    tau = (DEFAULTS["density"] * 1e3 * math.pi * d * d / 4 * DEFAULTS["specific_heat"]) / (
        DEFAULTS["h_conv"] * math.pi * d
    )
    current = 150.0  # far below the transformation: no latent heat
    temps = [wire.step({"current": current}, 0.01)["temperature"] for _ in range(round(tau / 0.01))]
    final = DEFAULTS["T_amb"] + wire.outputs(current)["power"] / (DEFAULTS["h_conv"] * math.pi * d)
    rise = (temps[-1] - DEFAULTS["T_amb"]) / (final - DEFAULTS["T_amb"])
    assert rise == pytest.approx(1.0 - math.exp(-1.0), abs=0.01)


@pytest.mark.parametrize("thermal", [False, True], ids=["current model", "thermal model"])
def test_warmer_ambient_gives_more_strain_at_the_same_current(thermal):
    params = THERMAL if thermal else {}

    def strain(extra: dict, offset: float = 0.0) -> float:
        wire = SmaWire({**params, **extra})
        for _ in range(300):
            out = wire.step({"current": 430.0, "T_amb_offset": offset}, 0.1)
        return out["strain"]

    cold = strain({})
    assert strain({"T_amb": 40.0}) > cold + 0.1  # the parameter
    # the input: the same, but for the start (a wire at 25 C warming to 40 C first)
    assert strain({}, offset=15.0) == pytest.approx(strain({"T_amb": 40.0}), rel=1e-3)


def test_more_cooling_gives_less_strain_at_the_same_current():
    def strain(offset: float) -> float:
        wire = SmaWire(THERMAL)
        for _ in range(300):
            out = wire.step({"current": 430.0, "h_offset": offset}, 0.1)
        return out["strain"]

    assert strain(50.0) < strain(0.0) - 0.1


def test_latent_heat_slows_the_transformation():
    def time_to_half(latent: float) -> float:
        wire = SmaWire({**THERMAL, "latent_heat": latent})
        for k in range(1, 2000):
            if wire.step({"current": 600.0}, 0.01)["strain"] >= 0.5 * DEFAULTS["strain_max"]:
                return k * 0.01
        return math.inf

    assert time_to_half(30.0) > time_to_half(10.0)


def test_a_tiny_max_substep_is_refused_not_hung():
    wire = SmaWire({**BIAS_SPRING, "max_substep": 1e-300})
    with pytest.raises(ModelError, match="max_substep = 1e-300 s would split"):
        wire.step({"current": 100.0}, 0.01)
    table = {v.name: v for v in VARIABLES}["max_substep"]
    assert table.check(1e-300) is not None  # the FMU refuses it at initialisation


def test_every_thermal_parameter_declares_its_physical_range():
    from fmus.sma_wire.thermal import THERMAL_RANGES

    table = {v.name: v for v in VARIABLES}
    for name, (low, high) in THERMAL_RANGES.items():
        assert (table[name].min, table[name].max) == (low, high)
        assert low <= DEFAULTS[name] <= high


# --- standby_current: the wire starts settled under the bench's standby current ----------


@pytest.mark.parametrize("thermal", [False, True], ids=["current model", "thermal model"])
def test_a_wire_started_at_its_standby_current_stays_where_it_is_while_that_current_holds(
    thermal,
):
    """Settled means steady: holding the standby current moves neither the temperature nor
    the strain, and the strain is reported from the starting position (0)."""
    params = {**(THERMAL if thermal else {}), "standby_current": 259.5}
    wire = SmaWire(params)
    start = wire.outputs(259.5)
    assert start["strain"] == 0.0
    for _ in range(300):  # 30 s
        out = wire.step({"current": 259.5}, 0.1)
    assert out["temperature"] == pytest.approx(start["temperature"], abs=1e-6)
    assert abs(out["strain"]) < 1e-9


def test_standby_temperature_is_the_steady_heat_balance_of_that_current():
    """Starting settled equals heating from ambient for a long time at the same current."""
    settled = SmaWire({**THERMAL, "standby_current": 200.0})
    heated = SmaWire(THERMAL)
    for _ in range(600):  # 60 s: many thermal time constants
        heated.step({"current": 200.0}, 0.1)
    assert settled.temperature > THERMAL.get("T_amb", DEFAULTS["T_amb"]) + 10.0
    assert settled.temperature == pytest.approx(heated.temperature, abs=1e-6)
    assert settled.x == pytest.approx(heated.x, abs=1e-9)


def test_a_wire_heated_from_standby_contracts_sooner_than_one_from_ambient():
    def strain_after(params: dict, seconds: float = 2.0) -> float:
        wire = SmaWire({**THERMAL, **params})
        for _ in range(round(seconds / 0.01)):
            out = wire.step({"current": 500.0}, 0.01)
        return out["strain"]

    assert strain_after({"standby_current": 259.5}) > strain_after({}) + 0.1


def test_standby_current_without_a_steady_state_or_below_zero_is_refused():
    with pytest.raises(ParameterError, match="standby_current = -1"):
        SmaWire({**THERMAL, "standby_current": -1.0})
    with pytest.raises(ParameterError, match="no steady temperature"):
        SmaWire({**THERMAL, "standby_current": 5000.0})


def test_a_standby_current_that_transforms_the_wire_is_logged():
    messages: list[str] = []
    wire = SmaWire({**THERMAL, "standby_current": 400.0}, log=messages.append)
    assert wire.x > 0.01
    assert any("starts partly transformed" in m for m in messages)
