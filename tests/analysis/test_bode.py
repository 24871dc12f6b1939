"""The Bode analysis (spec 2.4): magnitude and phase follow the thesis's definitions, and the
wire model follows the full swing at 0.05 Hz but not at 1 Hz."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from harness.analysis import bode
from harness.cli.main import main


@settings(max_examples=50, deadline=None)
@given(
    frequency=st.floats(0.01, 2.0),
    fraction=st.floats(0.01, 1.0),
    lag=st.floats(-0.45, 0.45),
)
def test_cycle_analysis_recovers_a_known_swing_and_delay(frequency, fraction, lag):
    period = 1.0 / frequency
    t = np.arange(2000) * period / 2000
    current = 305.0 + 305.0 * np.sin(2 * np.pi * frequency * t)
    full = bode.FULL_SWING["strain"]
    strain = 0.5 * fraction * full * (1 + np.sin(2 * np.pi * frequency * (t - lag * period)))
    point = bode.analyse_cycle(t, current, {"strain": strain}, frequency)
    assert point.magnitude["strain"] == pytest.approx(20 * math.log10(fraction), abs=0.01)
    assert point.phase["strain"] == pytest.approx(360.0 * lag, abs=0.5)


def test_crossing_interpolates_on_log_frequency():
    points = [
        bode.BodePoint(0.1, {"strain": 0.0}, {}),
        bode.BodePoint(1.0, {"strain": -6.0}, {}),
    ]
    assert bode.crossing(points) == pytest.approx(10**-0.5)
    assert bode.crossing(points, level=-7.0) is None


def test_wire_strain_follows_at_005_Hz_and_falls_below_minus_6_dB_by_1_Hz(ssp_dir):
    points = bode.sweep(ssp_dir / f"{bode.LOOP}.ssp", (0.05, 0.3, 1.0))
    slow, _, fast = points
    assert slow.magnitude["strain"] > -3.0
    assert fast.magnitude["strain"] < -6.0
    assert 0.05 < bode.crossing(points) < 1.0
    assert fast.phase["strain"] > slow.phase["strain"]  # the rate limits make it lag


def test_resistance_phase_jumps_to_the_current_peak_where_its_swing_is_no_longer_the_transformation(
    ssp_dir,
):
    """The -90 -> 0 deg jump of the resistance's phase between 1 and 2 Hz: its peak moves
    from a quarter period before the current's to the current's own, where the strain (the
    transformation) has fallen by more than 20 dB; the plot marks exactly that point."""
    points = bode.sweep(ssp_dir / f"{bode.LOOP}.ssp", (0.3, 1.0, 2.0))
    _, before, after = points
    assert before.phase["resistance"] < -45.0 and abs(after.phase["resistance"]) < 30.0
    assert after.magnitude["strain"] < -20.0
    assert after.magnitude["resistance"] < before.magnitude["resistance"] - 10.0
    assert bode.phase_jumps(points, "resistance") == [after]
    assert bode.phase_jumps(points, "strain") == []  # it lags smoothly


def test_cli_writes_the_png_and_names_the_crossing(ssp_dir, tmp_path, capsys):
    png = tmp_path / "bode.png"
    args = ["bode", "--frequencies", "0.3", "1", "--out", str(png), "--ssp", str(ssp_dir)]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "strain magnitude crosses -3 dB at" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_refuses_a_non_positive_frequency(capsys):
    assert main(["bode", "--frequencies", "0"]) == 2
    assert "0 Hz is not a positive frequency" in capsys.readouterr().err


def test_cli_refuses_a_folder_without_the_loops(tmp_path, capsys):
    assert main(["bode", "--ssp", str(tmp_path)]) == 2
    assert f"--ssp {tmp_path}: no " in capsys.readouterr().err
