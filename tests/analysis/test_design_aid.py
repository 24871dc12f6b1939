"""The design aid applies the thesis's method (spec 8): 10 N / 10 mm gives its design, any
requirement gives enough wires at no more than the working stress and enough length for the
stroke, bad inputs are refused in one line, and the SSP it writes runs."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fmus.sma_wire.model import DEFAULTS as WIRE
from fmus.sma_wire.model import cross_section_mm2
from harness.analysis.design_aid import WORKING_STRESS_MPA, DesignError, describe, design, write_ssp
from harness.analysis.metrics import loop_metrics
from harness.cli.main import main
from harness.master.algorithm import run
from harness.ssp.actuator import THESIS_CURRENT_LIMIT_MA, THESIS_POWER_TO_WEIGHT_W_PER_G


def test_ten_newtons_over_ten_mm_is_the_thesis_design():
    d = design(10.0, 10.0)
    assert d.wires == 2 and d.diameter_mm == 0.2
    assert d.length_mm >= 400.0
    assert d.current_limit_mA == THESIS_CURRENT_LIMIT_MA
    assert 150.0 < d.stress_MPa < WORKING_STRESS_MPA
    assert d.power_to_weight_W_per_g == pytest.approx(THESIS_POWER_TO_WEIGHT_W_PER_G, abs=0.1)


@settings(max_examples=60, deadline=None)
@given(
    load=st.floats(0.5, 200.0),
    stroke=st.floats(1.0, 100.0),
    diameter=st.sampled_from([0.1, 0.15, 0.2, 0.25, 0.3]),
    stress=st.floats(50.0, 300.0),
    bend=st.floats(0.0, 0.5),
)
def test_any_design_carries_its_load_at_the_working_stress_and_makes_its_stroke(
    load, stroke, diameter, stress, bend
):
    d = design(load, stroke, diameter, stress, bend)
    area = cross_section_mm2(diameter)
    assert d.stress_MPa <= stress * (1 + 1e-9)
    assert d.wires == 1 or load / ((d.wires - 1) * area) > stress  # no wire more than needed
    assert d.length_mm * WIRE["strain_max"] / 100.0 == pytest.approx(stroke * (1 + bend))
    assert d.currents_mA["As"] < d.currents_mA["Af"] <= d.current_limit_mA
    assert math.isfinite(d.supply_voltage_V) and d.holding_power_W > 0.0


def test_design_warns_when_the_pulley_path_eats_into_the_stroke():
    short, enough = design(10, 10, bend_loss=0.0), design(10, 10)
    assert short.expected_stroke_mm < 10.0 < enough.expected_stroke_mm
    assert "short of the 10 mm stroke" in describe(short)
    assert "short of" not in describe(enough)


def test_more_bending_loss_means_longer_wires():
    assert design(10, 10, bend_loss=0.4).length_mm > design(10, 10).length_mm
    assert design(10, 10, bend_loss=0.0).length_mm < 400.0 < design(10, 10).length_mm


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"load_N": 0.0, "stroke_mm": 10.0}, "load = 0.0"),
        ({"load_N": 10.0, "stroke_mm": math.nan}, "stroke = nan"),
        ({"load_N": 10.0, "stroke_mm": 10.0, "stress_MPa": 650.0}, "max recovery stress"),
        ({"load_N": 10.0, "stroke_mm": 10.0, "bend_loss": -0.1}, "bend loss = -0.1"),
    ],
)
def test_bad_requirements_are_refused_naming_the_value(kwargs, fragment):
    with pytest.raises(DesignError, match=fragment.replace("(", r"\(")):
        design(**kwargs)


def test_cli_prints_the_design_and_writes_a_runnable_ssp(fmu_dir, tmp_path, capsys):
    code = main(
        [
            "design-actuator",
            "--load-N",
            "10",
            "--stroke-mm",
            "10",
            "--fmus",
            str(fmu_dir),
            "--out",
            str(tmp_path),
        ]
    )
    out = capsys.readouterr().out
    assert code == 0
    assert "wires in parallel     2" in out and "407 mm each" in out
    ssp = tmp_path / "actuator_10N_10mm.ssp"
    result = run(ssp)
    assert result.attrs["parameters"]["wire"]["n_parallel"] == 2
    rows = loop_metrics(result)
    assert len(rows) == 4 and all(m.settled for m in rows)


def test_cli_bad_value_is_one_line_and_exit_2(capsys):
    assert main(["design-actuator", "--load-N", "-5", "--stroke-mm", "10"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["sma-cosim design-actuator: error: load = -5.0: must be a positive number"]


def test_thicker_wire_ssp_scales_the_plant(fmu_dir, tmp_path):
    d = design(30.0, 10.0, diameter_mm=0.3)
    ssp = write_ssp(d, "thick", fmu_dir, tmp_path)
    result = run(ssp, stop=20.0)
    wire = result.attrs["parameters"]["wire"]
    assert wire["diameter"] == 0.3 and wire["I_Af"] > WIRE["I_Af"] and wire["R_A"] < WIRE["R_A"]
    assert result.attrs["parameters"]["controller"]["output_max"] == d.current_limit_mA
