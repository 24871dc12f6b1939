"""The thesis loops run from their SSPs (140 MPa design, noise on): what the product
reproduces, judged per step on the wire's own output (harness.analysis.metrics). What it does not
reproduce (PI + feed-forward faster than PI on the second heating step; strain via power
within the hysteresis) is stated in the README, not asserted here."""

import numpy as np
import pytest
from numpy.lib.stride_tricks import sliding_window_view

from harness.analysis import metrics
from harness.ssp.catalogue import PARAMETERS

DIRECT = [
    "strain_pi_ki55",
    "strain_pi_ki110",
    "strain_piff",
    "resistance_pi_ki35",
    "resistance_pi_ki70",
    "resistance_piff",
    "power_pi_ki49",
    "power_pi_ki99",
    "power_piff",
]
INDIRECT = ["strain_via_resistance", "strain_via_power", "strain_via_power_branches"]


def _steps(result, signal=None):
    rows = [r for r in metrics.loop_metrics(result) if signal is None or r.signal == signal]
    assert rows, "no command steps found"
    return rows


@pytest.mark.parametrize("loop", DIRECT)
def test_every_step_of_the_direct_loops_settles_within_2_percent(loop_results, loop):
    for step in _steps(loop_results(loop)):
        assert step.settled, step
        assert step.steady_state_error < 2.0, step


def test_feedforward_speeds_up_the_first_heating_step(loop_results):
    pi, ff = _steps(loop_results("strain_pi_ki55")), _steps(loop_results("strain_piff"))
    assert ff[0].rise_time < 0.2 * pi[0].rise_time


def test_higher_integral_gain_rises_faster_on_every_step(loop_results):
    slow, fast = _steps(loop_results("strain_pi_ki55")), _steps(loop_results("strain_pi_ki110"))
    for a, b in zip(slow, fast, strict=True):
        assert b.rise_time < a.rise_time, (a, b)


def test_power_feedforward_overshoots_more_than_pi(loop_results):
    pi, ff = _steps(loop_results("power_pi_ki49")), _steps(loop_results("power_piff"))
    assert max(s.overshoot for s in ff) > max(s.overshoot for s in pi) + 2.0


@pytest.mark.parametrize("loop", ["resistance_pi_ki35", "resistance_pi_ki70", "resistance_piff"])
def test_resistance_loops_are_positive_feedback(loop_results, loop):
    result = loop_results(loop)
    assert result.attrs["parameters"]["controller"]["positive_feedback"] is True
    # more current, less resistance: the last step (a rise of the command) cut the current
    cut = result[result.time > 150.0]["load.current"].mean()
    assert cut < result[(result.time > 100.0) & (result.time < 150.0)]["load.current"].mean()


def test_resistance_feedback_reads_noisier_than_strain_and_power(loop_results):
    def noise(loop):
        return np.mean([s.noise for s in _steps(loop_results(loop))])

    assert noise("resistance_pi_ki35") > 5 * noise("power_pi_ki49")
    assert noise("resistance_pi_ki35") > 5 * noise("strain_pi_ki55")


def test_strain_via_resistance_follows_the_strain_command(loop_results):
    steps = _steps(loop_results("strain_via_resistance"), "strain (indirect)")
    assert [s.command for s in steps] == [1.5, 2.5, 1.0, 0.0]
    for step in steps:
        assert step.steady_state_error < 5.0, step


def test_strain_via_power_moves_the_strain_the_commanded_way_on_every_step(loop_results):
    result = loop_results("strain_via_power")
    steps = _steps(result, "strain (indirect)")
    assert [s.command for s in steps] == [1.5, 2.5, 1.0, 0.0]
    levels = [
        result[(result.time > t + 40.0) & (result.time < t + 50.0)]["wire.strain"].mean()
        for t in (0.0, 50.0, 100.0, 150.0)
    ]
    moves = np.diff([0.0, *levels])
    assert np.all(np.sign(moves) == np.sign(np.diff([0.0, 1.5, 2.5, 1.0, 0.0])))
    assert all(np.isfinite(s.steady_state_error) for s in steps)  # reported by --metrics


def test_strain_via_power_with_branch_maps_follows_the_strain_command(loop_results):
    steps = _steps(loop_results("strain_via_power_branches"), "strain (indirect)")
    assert [s.command for s in steps] == [1.5, 2.5, 1.0, 0.0]
    for step in steps:
        assert step.steady_state_error < 5.0, step


@pytest.mark.parametrize("variant", ["load_90MPa", "load_210MPa", "load_spring"])
@pytest.mark.parametrize("loop", DIRECT)
def test_140_MPa_gains_settle_under_other_loads(loop_results, loop, variant):
    result = loop_results(loop, str(PARAMETERS / f"{variant}.ssv"))
    for step in _steps(result):
        assert step.settled, (variant, step)
        assert step.steady_state_error < 2.0, (variant, step)


def test_jacobi_equals_gauss_seidel_delayed_in_an_open_loop(loop_results):
    # the Bode loop: command -> load -> wire -> DAQ with no feedback, driven over the whole
    # strain range (0-3 %) and 0-610 mA
    gs = loop_results("bode")
    jacobi = loop_results("bode", algorithm="jacobi")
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


@pytest.mark.parametrize("loop", DIRECT + INDIRECT)
def test_jacobi_settles_where_gauss_seidel_does(loop_results, loop):
    gs, jacobi = _steps(loop_results(loop)), _steps(loop_results(loop, algorithm="jacobi"))
    indirect = loop in INDIRECT
    # the extra delays change a hysteretic loop's transient, not where it settles; through
    # a ringing power loop (below) the indirect strain lands up to 10 % of a step apart
    tolerance = 10.0 if "via_power" in loop else 5.0 if indirect else 2.0
    for a, b in zip(gs, jacobi, strict=True):
        assert abs(a.steady_state_error - b.steady_state_error) < tolerance, (a, b)
        # Jacobi adds a step of dead time per link (4 more around the loop): the power loop,
        # whose thesis gain leaves the least margin, then rings on; the others still settle
        if not indirect and not loop.startswith("power"):
            assert b.settled, b
