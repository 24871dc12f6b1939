"""The bench models driven directly: filter design, noise, load dynamics and DAQ chain."""

import math
import statistics

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.signal import butter, lfilter, lfilter_zi

from fmus._runtime import ParameterError
from fmus.daq import acquisition
from fmus.daq.acquisition import Acquisition
from fmus.daq.electronic_load import ElectronicLoad, quantisation_step_mA
from fmus.daq.filters import butter_lowpass, filter_step, settle
from fmus.daq.noise import PAIRS_PER_BLOCK, DeviatePairs, GaussianNoise
from fmus.daq.second_order import SecondOrderLag
from fmus.sma_wire.model import SmaWire


@settings(max_examples=80, deadline=None)
@given(
    st.integers(min_value=1, max_value=8),
    st.floats(min_value=0.005, max_value=0.49),
    st.sampled_from([50.0, 100.0, 1000.0]),
)
def test_filter_design_is_scipys_butterworth(order, relative_cutoff, rate):
    cutoff = relative_cutoff * rate
    b, a = butter_lowpass(order, cutoff, rate)
    b_ref, a_ref = butter(order, cutoff, fs=rate)
    assert np.allclose(b, b_ref, rtol=1e-9, atol=1e-14)
    assert np.allclose(a, a_ref, rtol=1e-9, atol=1e-12)


def test_difference_equation_and_steady_start_match_scipy_lfilter():
    b, a = butter_lowpass(3, 5.0, 100.0)
    x = np.random.default_rng(3).normal(2.0, 1.0, 500)
    z = settle(b, a, x[0])
    ours = [filter_step(b, a, z, v) for v in x]
    theirs, _ = lfilter(b, a, x, zi=lfilter_zi(b, a) * x[0])
    assert np.max(np.abs(np.array(ours) - theirs)) < 1e-12


def test_noise_is_seeded_standard_normal():
    draw = lambda seed: [GaussianNoise(seed).gauss() for _ in range(1)]  # noqa: E731
    a, b = GaussianNoise(7), GaussianNoise(7)
    first = [a.gauss() for _ in range(20000)]
    assert first == [b.gauss() for _ in range(20000)]
    assert draw(7) != draw(8)
    assert abs(statistics.fmean(first)) < 0.03
    assert statistics.pstdev(first) == pytest.approx(1.0, abs=0.02)


def _pairs_of(seed: int, count: int) -> list[tuple[int, float, float]]:
    """(state before, cosine, sine) of the first `count` Box-Muller pairs, one draw at a time."""
    noise, pairs = GaussianNoise(seed), []
    for _ in range(count):
        state = noise.state
        pairs.append((state, noise.gauss(), noise.gauss()))
    return pairs


@settings(max_examples=60, deadline=None)
@given(
    st.integers(min_value=0, max_value=2**31 - 1),
    st.lists(st.integers(min_value=0, max_value=3 * PAIRS_PER_BLOCK), min_size=1, max_size=8),
)
def test_deviate_pairs_are_the_noise_draws_from_any_state_in_any_order(seed, starts):
    # forwards, backwards (a rolled-back step) and across blocks: always the draws
    # GaussianNoise makes from that state, and the state after them
    reference = _pairs_of(seed, 3 * PAIRS_PER_BLOCK + 4)
    pairs = DeviatePairs()
    for start in starts:
        for index in range(start, start + 3):
            state, cosine, sine = reference[index]
            assert pairs.pair(state) == (cosine, sine, reference[index + 1][0])


def test_second_order_lag_is_the_exact_step_response():
    lag = SecondOrderLag(8.0, 0.7)
    y = v = 0.0
    ours = []
    for _ in range(100):
        y, v = lag.advance(y, v, 1.0, 0.01)
        ours.append(y)
    w = 2 * math.pi * 8.0
    plant = control.tf([w * w], [1.0, 2 * 0.7 * w, w * w])
    _, ref = control.step_response(plant, T=np.arange(0.0, 1.0001, 0.01))
    assert np.max(np.abs(np.array(ours) - ref[1:])) < 1e-12
    y = v = peak = 0.0
    for _ in range(20000):  # 0.1 ms steps: the continuous peak
        y, v = lag.advance(y, v, 1.0, 1e-4)
        peak = max(peak, y)
    assert peak == pytest.approx(1 + math.exp(-math.pi * 0.7 / math.sqrt(1 - 0.49)), abs=1e-6)


@pytest.mark.parametrize("damping", [0.3, 1.0, 2.5])
def test_second_order_lag_does_not_depend_on_the_step(damping):
    coarse, fine = SecondOrderLag(8.0, damping), SecondOrderLag(8.0, damping)
    yc = vc = yf = vf = 0.0
    for k in range(60):
        u = 1.0 if k < 30 else 0.2
        yc, vc = coarse.advance(yc, vc, u, 0.01)
        for _ in range(10):
            yf, vf = fine.advance(yf, vf, u, 0.001)
        assert yc == pytest.approx(yf, abs=1e-12)


@settings(max_examples=200, deadline=None)
@given(st.floats(min_value=0.0, max_value=2000.0))
def test_driver_dac_and_load_invert_within_half_a_dac_step(command):
    load = ElectronicLoad()
    current = load.setpoint(load.control_voltage(command))
    assert abs(current - command) <= 0.5 * quantisation_step_mA() + 1e-9


def _settle_load(load: ElectronicLoad, command, resistance=28.19, seconds=2.0, **extra):
    inputs = {"current_command": command, "wire_resistance": resistance, **extra}
    out = None
    for _ in range(round(seconds / 0.01)):
        out = load.step(inputs, 0.01)
    return out


def test_load_delivers_the_command_within_one_dac_step_after_its_transient():
    load = ElectronicLoad()
    rising = [
        load.step({"current_command": 400.0, "wire_resistance": 28.19}, 0.01)["current"]
        for _ in range(200)
    ]
    assert abs(rising[-1] - 400.0) <= quantisation_step_mA()
    assert rising[10] < 0.8 * 400.0  # the 2 Hz actuation lag is visible at 100 Hz
    assert max(rising) <= 400.0 + quantisation_step_mA()  # critically damped by default


def test_underdamped_load_overshoots_a_fast_step():
    load = ElectronicLoad({"damping": 0.7})
    peak = max(
        load.step({"current_command": 400.0, "wire_resistance": 28.19}, 0.01)["current"]
        for _ in range(200)
    )
    assert peak == pytest.approx(400.0 * (1 + math.exp(-math.pi * 0.7 / math.sqrt(0.51))), rel=0.01)


def test_gain_error_scales_the_regulated_current():
    final = _settle_load(ElectronicLoad({"gain_error": 0.01}), 400.0)["current"]
    assert final == pytest.approx(404.0, abs=quantisation_step_mA())


def test_supply_voltage_limits_the_current_through_a_long_wire():
    load = ElectronicLoad({"wire_length": 2000.0, "supply_voltage": 10.0})
    out = _settle_load(load, 650.0, resistance=28.0)
    expected = 1e3 * 10.0 / (28.0 * 2.0 + 1.0)
    assert out["current_limit"] == pytest.approx(expected)
    assert out["current"] == pytest.approx(expected)


def test_open_circuit_forces_zero_current_and_is_logged():
    messages = []
    load = ElectronicLoad(log=messages.append)
    _settle_load(load, 400.0)
    out = _settle_load(load, 400.0, open_circuit=True, seconds=0.5)
    assert out["current"] == 0.0
    assert messages == ["open-circuit fault: current forced to 0 mA"]
    assert _settle_load(load, 400.0)["current"] == pytest.approx(400.0, abs=2.0)
    assert "cleared" in messages[-1]


def _wire_inputs(current: float, length_mm: float = 100.0) -> dict[str, float]:
    """The quasi-static wire at `current` (heating branch) as DAQ inputs."""
    wire = SmaWire({"length": length_mm})
    for _ in range(20):
        out = wire.step({"current": current}, 1.0)
    return {
        "wire_voltage": out["voltage"],
        "wire_current": current,
        "wire_displacement": out["displacement"],
    }


def _run_daq(params, inputs, seconds, dt=0.01):
    daq = Acquisition(params)
    return [daq.step(inputs, dt) for _ in range(round(seconds / dt))]


def test_resistance_is_far_noisier_than_power_relative_to_their_spans():
    rows = _run_daq({}, _wire_inputs(400.0), 30.0)[500:]
    r = statistics.pstdev([o["resistance"] for o in rows]) / 4.27
    p = statistics.pstdev([o["power"] for o in rows]) / 9.4
    assert r >= 5 * p


def test_zero_current_never_gives_nan_and_holds_the_start_resistance():
    rows = _run_daq({}, {"wire_voltage": 0.0, "wire_current": 0.0, "wire_displacement": 0.0}, 10.0)
    for o in rows:
        assert all(math.isfinite(v) for v in o.values())
    assert rows[-1]["resistance"] == pytest.approx(acquisition.DEFAULTS["resistance_start"])


def test_daq_start_resistance_is_the_cold_wire_of_the_plant():
    cold = SmaWire().step({"current": 0.0}, 0.0)["resistance"]
    assert acquisition.DEFAULTS["resistance_start"] == pytest.approx(cold, abs=5e-3)


def test_samples_do_not_depend_on_the_communication_step():
    inputs = [_wire_inputs(c) for c in (100.0, 400.0, 550.0, 250.0)]
    coarse, fine = Acquisition(), Acquisition()
    for held in inputs:
        for _ in range(40):
            a = coarse.step(held, 0.01)
            for _ in range(10):
                b = fine.step(held, 0.001)
            assert a == b


def test_per_length_outputs_do_not_depend_on_the_wire_length():
    short = _run_daq({"wire_length": 100.0}, _wire_inputs(400.0, 100.0), 20.0)[300:]
    long = _run_daq({"wire_length": 860.0}, _wire_inputs(400.0, 860.0), 20.0)[300:]
    for name in ("resistance", "power", "strain"):
        a = statistics.fmean(o[name] for o in short)
        b = statistics.fmean(o[name] for o in long)
        noise = statistics.pstdev(o[name] for o in short)
        assert abs(a - b) < 3 * noise + 1e-6, name


@pytest.mark.parametrize(
    ("params", "name"),
    [({"cutoff": 50.0}, "cutoff"), ({"filter_order": 0}, "order"), ({"bogus": 1}, "bogus")],
)
def test_bad_daq_parameters_are_refused_naming_them(params, name):
    with pytest.raises((ParameterError, ValueError), match=name):
        Acquisition(params)
