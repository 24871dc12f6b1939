"""The linear actuator (spec 8): its loops are the thesis loops on two 430 mm wires carrying
1 kg in series electrically with a 750 mA limit, the pulley path between the wires and the
LVDT, its feed-forward is fitted on the end-effector, its strain PI settles, and its
characterisation gives the thesis's 12.1 mm."""

import itertools

import pytest
from hypothesis import given
from hypothesis import strategies as st

from fmus._runtime import ParameterError
from fmus.sma_wire.mechanism import ACTUATOR_MAX_STRAIN, PulleyMechanism
from fmus.sma_wire.model import DEFAULTS as WIRE
from fmus.sma_wire.model import G, SmaWire, cross_section_mm2
from harness.analysis.inverse_models import write_parameter_sets
from harness.analysis.metrics import loop_metrics
from harness.master.algorithm import run
from harness.ssp import ssv
from harness.ssp.actuator import (
    THESIS_ACTUATOR,
    THESIS_CURRENT_LIMIT_MA,
    THESIS_LENGTH_MM,
    THESIS_MAX_DISPLACEMENT_MM,
    THESIS_WIRES,
    characterisation_stop,
)
from harness.ssp.catalogue import LOOPS, PARAMETERS

ACTUATOR_CLOSED = [n for n in LOOPS if n.startswith("actuator_") and "character" not in n]
FAST_RAMP = 2.2  # mA/s: ten times the thesis's, still quasi-static for the plant


def test_actuator_loops_cover_every_feedback_and_controller():
    for feedback in ("strain", "resistance", "power"):
        for kind in ("pi", "piff"):
            assert f"actuator_{feedback}_{kind}" in LOOPS


@given(
    loss=st.floats(0.0, 0.99),
    contraction=st.floats(-50.0, 50.0),
    strain=st.floats(-10.0, 10.0),
)
def test_pulley_path_passes_on_the_contraction_less_its_loss(loss, contraction, strain):
    out = PulleyMechanism({"stroke_loss": loss}).step(
        {"wire_displacement": contraction, "wire_strain": strain}, 0.01
    )
    assert out["displacement"] == pytest.approx((1.0 - loss) * contraction, abs=1e-12)
    assert out["strain"] == pytest.approx((1.0 - loss) * strain, abs=1e-12)


def test_pulley_path_default_loss_is_the_thesis_actuator_against_the_straight_wire():
    out = PulleyMechanism().step({"wire_displacement": 1.0, "wire_strain": WIRE["strain_max"]}, 0)
    assert out["strain"] == pytest.approx(ACTUATOR_MAX_STRAIN, rel=1e-12)


@pytest.mark.parametrize("loss", [-0.1, 1.0, 1.5])
def test_pulley_path_refuses_a_loss_outside_0_to_1(loss):
    with pytest.raises(ParameterError, match="stroke_loss"):
        PulleyMechanism({"stroke_loss": loss})


@pytest.mark.parametrize("name", [*ACTUATOR_CLOSED, "actuator_characterisation"])
def test_the_lvdt_measures_the_end_effector_behind_the_pulley_path(name):
    system = LOOPS[name].build()
    links = {
        (c.start_element, c.start_connector, c.end_element, c.end_connector)
        for c in system.connections
    }
    assert ("wire", "displacement", "mechanism", "wire_displacement") in links
    assert ("mechanism", "displacement", "daq", "wire_displacement") in links
    assert ("wire", "displacement", "daq", "wire_displacement") not in links
    loss = system.component("mechanism").parameters["stroke_loss"]
    assert loss == THESIS_ACTUATOR.stroke_loss


@pytest.mark.parametrize("name", ACTUATOR_CLOSED)
def test_actuator_loop_is_two_wires_in_series_with_the_750_mA_limit(name):
    system = LOOPS[name].build()
    wire = system.component("wire").parameters
    assert (wire["n_parallel"], wire["length"]) == (THESIS_WIRES, THESIS_LENGTH_MM)
    assert wire["mass"] == THESIS_ACTUATOR.mass_kg
    assert wire["rate_cool"] < WIRE["rate_cool"]
    assert system.component("load").parameters["wire_length"] == THESIS_WIRES * THESIS_LENGTH_MM
    assert system.component("daq").parameters["wire_length"] == THESIS_LENGTH_MM
    assert system.component("controller").parameters["output_max"] == THESIS_CURRENT_LIMIT_MA


def test_one_kilogram_on_two_wires_is_about_156_MPa_in_the_plant():
    plant = SmaWire(THESIS_ACTUATOR.wire_parameters())
    out = plant.step({"current": 0.0}, 0.01)
    assert out["stress"] == pytest.approx(THESIS_ACTUATOR.stress_MPa, rel=1e-9)
    assert 150.0 < out["stress"] < 160.0


def test_wound_wires_relax_more_slowly_than_an_open_wire():
    def relaxation(params):
        """Strain 2 s after the current is cut, and the fastest fall rate (%/s) on the way."""
        plant = SmaWire(params)
        for _ in range(500):
            plant.step({"current": 700.0}, 0.01)
        strains = [plant.step({"current": 0.0}, 0.01)["strain"] for _ in range(500)]
        fastest = max(a - b for a, b in itertools.pairwise(strains)) / 0.01
        return strains[199], fastest

    same_stress = THESIS_ACTUATOR.stress_MPa * cross_section_mm2(WIRE["diameter"]) / G
    open_strain, open_rate = relaxation({"mass": same_stress})
    wound_strain, wound_rate = relaxation(THESIS_ACTUATOR.wire_parameters())
    assert open_rate == pytest.approx(WIRE["rate_cool"], rel=1e-6)
    assert wound_rate == pytest.approx(THESIS_ACTUATOR.rate_cool, rel=1e-6)
    assert wound_strain > open_strain + 0.2


def test_actuator_strain_pi_settles_on_every_step(loop_results):
    rows = loop_metrics(loop_results("actuator_strain_pi"))
    assert len(rows) == 4
    assert all(m.settled for m in rows), [(m.start, m.settling_time) for m in rows]


def test_actuator_feed_forward_uses_the_750_mA_range(loop_results):
    result = loop_results("actuator_strain_piff")
    command = result["controller.current_command"]
    assert command.max() <= THESIS_CURRENT_LIMIT_MA + 1e-9
    assert command.max() > 650.0  # above the single-wire loops' limit: the new limit is used


@pytest.fixture(scope="module")
def characterisation(ssp_dir):
    return run(
        ssp_dir / "actuator_characterisation.ssp",
        sets=[f"command.ramp_rate={FAST_RAMP}"],
        stop=characterisation_stop(THESIS_CURRENT_LIMIT_MA, FAST_RAMP),
        record=[
            "load.current",
            "wire.displacement",
            "mechanism.displacement",
            "daq.displacement",
            "daq.strain",
        ],
    )


def test_actuator_characterisation_reaches_the_plants_full_stroke_at_750_mA(characterisation):
    result = characterisation
    assert result["load.current"].max() == pytest.approx(THESIS_CURRENT_LIMIT_MA, abs=2.0)
    wires = result["wire.displacement"].max()
    assert wires == pytest.approx(WIRE["strain_max"] * THESIS_LENGTH_MM / 100.0, rel=0.01)
    end = result["mechanism.displacement"].max()
    assert end == pytest.approx((1.0 - THESIS_ACTUATOR.stroke_loss) * wires, rel=1e-9)
    assert result["daq.displacement"].max() == pytest.approx(end, abs=0.05)  # LVDT in range
    assert result["daq.strain"].max() == pytest.approx(100.0 * end / THESIS_LENGTH_MM, abs=0.02)


def test_actuator_characterisation_gives_the_thesis_displacement(characterisation):
    """Met by calibration: the pulley path's loss comes from the thesis's 2.8 % against the
    straight wire's 2.95 %; what this checks is that the wire, at 156 MPa and the 750 mA
    limit, still recovers its full strain and the composition passes it on."""
    assert characterisation["mechanism.displacement"].max() == pytest.approx(
        THESIS_MAX_DISPLACEMENT_MM, abs=0.5
    )


def test_committed_actuator_parameter_sets_are_a_fresh_fit(wire_fmu, tmp_path):
    written = write_parameter_sets(
        wire_fmu,
        tmp_path,
        "actuator",
        THESIS_ACTUATOR.wire_parameters(),
        THESIS_ACTUATOR.strain_scale,
    )
    for path in written:
        fresh, committed = ssv.read(path), ssv.read(PARAMETERS / path.name)
        assert fresh.keys() == committed.keys(), path.name
        for key, value in fresh.items():
            assert committed[key] == pytest.approx(value, rel=1e-9, abs=1e-9), (path.name, key)
