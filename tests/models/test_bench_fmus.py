"""The electronic-load and DAQ FMUs through fmpy, alone and chained with the wire."""

import math

import numpy as np
import pytest
from scipy.signal import freqz

from fmus.daq.acquisition import DEFAULTS as DAQ
from fmus.daq.electronic_load import quantisation_step_mA
from fmus.daq.filters import butter_lowpass
from harness.analysis.bench import noise_figures, run_bench
from harness.master.fmi_host import FmuCallError, SlaveInstance


def test_load_fmu_settles_within_one_dac_step_of_400_mA(fmu_dir):
    with SlaveInstance(fmu_dir / "ElectronicLoad.fmu", "load") as load:
        load.initialize()
        currents = []
        for k in range(200):
            load.set(current_command=400.0)
            load.step(k * 0.01, 0.01)
            currents.append(load.get("current")[0])
        volts = load.get("control_voltage")[0]
    assert abs(currents[-1] - 400.0) <= quantisation_step_mA()
    assert max(currents) <= 400.0 + quantisation_step_mA()  # critically damped default
    # the control voltage is the driver gain of the command, on the DAC grid
    assert volts * 1e3 == pytest.approx(0.20029 * 400.0 - 2.2359, abs=0.5 * 20e3 / 2**16)


def test_open_circuit_fault_stops_the_current_and_is_logged(fmu_dir):
    with SlaveInstance(fmu_dir / "ElectronicLoad.fmu", "load") as load:
        load.initialize()
        for k in range(100):
            load.set(current_command=400.0, open_circuit=k >= 50)
            load.step(k * 0.01, 0.01)
            out = load.get("current", "control_voltage", "current_limit")
            assert all(math.isfinite(v) for v in out)
        assert out[0] == 0.0
        warnings = [t for label, _, t in load.log.messages if label == "WARNING"]
    assert any("open-circuit fault" in t for t in warnings)


def _daq_gain(fmu_dir, frequency: float) -> float:
    """Steady-state amplitude ratio of the DAQ's low-pass for a displacement sine."""
    amplitude, dt = 1.0, 0.01
    n = 600
    with SlaveInstance(fmu_dir / "Daq.fmu", f"sweep{frequency}") as daq:
        daq.initialize(noise=False)
        out = []
        for k in range(n):
            t = k * dt
            daq.set(wire_displacement=amplitude * math.sin(2 * math.pi * frequency * t))
            daq.step(t, dt)
            out.append(daq.get("displacement")[0])
    t = np.arange(1, n + 1) * dt - dt  # output after step k holds the sample taken at k*dt
    keep = t > 3.0
    basis = np.column_stack(
        [
            np.sin(2 * np.pi * frequency * t[keep]),
            np.cos(2 * np.pi * frequency * t[keep]),
            np.ones(keep.sum()),
        ]
    )
    coef, *_ = np.linalg.lstsq(basis, np.array(out)[keep], rcond=None)
    return float(np.hypot(coef[0], coef[1]) / amplitude)


def test_daq_filter_cuts_off_at_5_hz_measured_through_the_fmu(fmu_dir):
    freqs = np.arange(4.0, 6.01, 0.25)
    gains_db = np.array([20 * np.log10(_daq_gain(fmu_dir, f)) for f in freqs])
    crossing = float(np.interp(-3.0103, gains_db[::-1], freqs[::-1]))
    assert crossing == pytest.approx(DAQ["cutoff"], abs=0.25)


@pytest.mark.parametrize("frequency", [10.0, 20.0])
def test_daq_gain_beyond_cut_off_is_the_designed_butterworth(fmu_dir, frequency):
    b, a = butter_lowpass(DAQ["filter_order"], DAQ["cutoff"], DAQ["sample_rate"])
    _, h = freqz(b, a, worN=[frequency], fs=DAQ["sample_rate"])
    designed = 20 * np.log10(abs(h[0]))
    assert designed == pytest.approx({10.0: -18.8, 20.0: -39.7}[frequency], abs=0.05)
    assert 20 * np.log10(_daq_gain(fmu_dir, frequency)) == pytest.approx(designed, abs=1.0)


@pytest.fixture(scope="module")
def bench_400(fmu_dir):
    return run_bench(fmu_dir, 400.0, 20.0)


def test_resistance_feedback_is_noisier_than_power_relative_to_span(bench_400):
    figures = noise_figures(bench_400, settle=10.0)
    assert figures["resistance std / span"] >= 5 * figures["power std / span"]


def test_same_seed_repeats_the_noise_and_another_seed_changes_it(fmu_dir, bench_400):
    again = run_bench(fmu_dir, 400.0, 20.0)
    other = run_bench(fmu_dir, 400.0, 20.0, daq={"seed": 2})
    assert np.array_equal(again["measured_resistance"], bench_400["measured_resistance"])
    assert not np.array_equal(other["measured_resistance"], bench_400["measured_resistance"])


@pytest.mark.parametrize("command", [0.0, 100.0])
def test_low_and_zero_current_keep_every_output_finite(fmu_dir, command):
    result = run_bench(fmu_dir, command, 10.0)
    for name, values in result.items():
        assert np.all(np.isfinite(values)), name


def test_per_length_outputs_agree_for_100_and_860_mm_of_wire(fmu_dir, bench_400):
    long = run_bench(fmu_dir, 400.0, 20.0, wire={"length": 860.0})
    keep = bench_400["time"] > 10.0
    for name in ("measured_resistance", "measured_power", "measured_strain"):
        a, b = bench_400[name][keep].mean(), long[name][keep].mean()
        noise = bench_400[name][keep].std()
        assert abs(a - b) < 3 * noise + 1e-6, name
    assert np.allclose(long["true_resistance"], bench_400["true_resistance"], rtol=1e-12)


def test_daq_state_restore_repeats_the_noise_bit_for_bit(fmu_dir):
    with SlaveInstance(fmu_dir / "Daq.fmu", "state") as daq:
        daq.initialize(wire_current=400.0, wire_voltage=1.12)

        def run(k0):
            rows = []
            for k in range(k0, k0 + 100):
                daq.step(k * 0.01, 0.01)
                rows.append(daq.get("resistance", "power", "strain", "current"))
            return rows

        run(0)
        state = daq.get_state()
        first = run(100)
        daq.set_state(state)
        second = run(100)
    assert first == second


def test_daq_cut_off_above_nyquist_fails_initialisation_naming_it(fmu_dir):
    with SlaveInstance(fmu_dir / "Daq.fmu", "bad") as daq, pytest.raises(FmuCallError) as err:
        daq.initialize(cutoff=60.0)
    assert "cutoff = 60.0 Hz must be below half the sample_rate" in err.value.detail
