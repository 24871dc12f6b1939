"""The thesis loops run from their SSPs (140 MPa design, noise on): what the product
reproduces. What it does not yet reproduce (resistance PI settling inside 2 %, strain via
power, every Ki 110 step faster than Ki 55) is stated in the README, not asserted here."""

import numpy as np
import pytest
from numpy.lib.stride_tricks import sliding_window_view

from harness import metrics
from harness.catalogue import PARAMETERS


def _steps(result):
    rows = metrics.loop_metrics(result)
    assert rows, "no command steps found"
    return rows


@pytest.mark.parametrize("loop", ["strain_pi_ki55", "strain_pi_ki110", "strain_piff"])
def test_strain_loops_settle_on_every_step(loop_results, loop):
    for step in _steps(loop_results(loop)):
        assert step.settled, step
        assert step.steady_state_error < 2.0, step


def test_feedforward_speeds_up_the_first_heating_step(loop_results):
    pi, ff = _steps(loop_results("strain_pi_ki55")), _steps(loop_results("strain_piff"))
    assert ff[0].rise_time < 0.2 * pi[0].rise_time


def test_higher_integral_gain_rises_faster_from_rest(loop_results):
    slow, fast = _steps(loop_results("strain_pi_ki55")), _steps(loop_results("strain_pi_ki110"))
    assert fast[0].rise_time < slow[0].rise_time


@pytest.mark.parametrize("loop", ["power_pi_ki49", "power_pi_ki99", "power_piff"])
def test_power_loops_settle_on_every_step(loop_results, loop):
    for step in _steps(loop_results(loop)):
        assert step.settled, step
        assert step.steady_state_error < 2.0, step


def test_power_feedforward_overshoots_more_than_pi(loop_results):
    pi, ff = _steps(loop_results("power_pi_ki49")), _steps(loop_results("power_piff"))
    assert max(s.overshoot for s in ff) > max(s.overshoot for s in pi) + 2.0


@pytest.mark.parametrize("loop", ["resistance_pi_ki35", "resistance_pi_ki70"])
def test_resistance_loops_use_positive_feedback_and_track_on_average(loop_results, loop):
    result = loop_results(loop)
    assert result.attrs["parameters"]["controller"]["positive_feedback"] is True
    for step in _steps(result):
        assert step.steady_state_error < 2.0, step


@pytest.mark.parametrize("loop", ["strain_via_resistance", "strain_via_power"])
def test_indirect_loops_report_the_strain_error_of_every_step(loop_results, loop):
    strain = [s for s in _steps(loop_results(loop)) if s.signal == "strain (indirect)"]
    assert [s.command for s in strain] == [1.5, 2.5, 1.0, 0.0]
    assert all(np.isfinite(s.steady_state_error) for s in strain)


@pytest.mark.parametrize(
    ("loop", "variant"),
    [
        ("strain_pi_ki55", "load_90MPa"),
        ("strain_pi_ki55", "load_spring"),
        ("power_pi_ki49", "load_90MPa"),
        ("power_pi_ki49", "load_210MPa"),
        ("power_pi_ki49", "load_spring"),
    ],
)
def test_140_MPa_gains_settle_under_other_loads(loop_results, loop, variant):
    result = loop_results(loop, str(PARAMETERS / f"{variant}.ssv"))
    for step in _steps(result):
        assert step.settled, (variant, step)


def test_jacobi_equals_gauss_seidel_delayed_in_an_open_loop(ssp_dir):
    from harness.master import run

    gs = run(ssp_dir / "characterisation.ssp")
    jacobi = run(ssp_dir / "characterisation.ssp", algorithm="jacobi")
    n = len(gs.attrs["order"])  # Jacobi delays each link of the chain by one step
    # plant and load: exactly a delayed copy; DAQ outputs: within 0.5 % of their span, as
    # the same noise and ADC codes fall on slightly delayed inputs (V/I is left out: near
    # 0 mA the DAQ's hold rule switches at a different sample)
    tolerances = {
        "wire.strain": 1e-6,
        "wire.resistance": 1e-6,
        "load.current": 1e-6,
        "daq.strain": 5e-3,
        "daq.power": 5e-3,
    }
    for column, tolerance in tolerances.items():
        a, b = gs[column].to_numpy(), jacobi[column].to_numpy()
        window = sliding_window_view(np.pad(a, (n, n), mode="edge"), 2 * n + 1)
        outside = np.maximum(window.min(axis=1) - b, b - window.max(axis=1)).clip(min=0)
        assert outside.max() <= tolerance * (a.max() - a.min()), column


@pytest.mark.parametrize("loop", ["strain_pi_ki55", "power_pi_ki49"])
def test_jacobi_settles_where_gauss_seidel_does(loop_results, loop):
    gs, jacobi = _steps(loop_results(loop)), _steps(loop_results(loop, algorithm="jacobi"))
    for a, b in zip(gs, jacobi, strict=True):
        # the extra delays change a hysteretic loop's transient, not where it settles
        assert abs(a.steady_state_error - b.steady_state_error) < 2.0
