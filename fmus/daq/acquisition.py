"""The data acquisition (spec 4): what the controller sees of the wire.

Channels, sampled together at `sample_rate` (100 Hz), each through a `adc_bits` (16) ADC over
+-range: wire voltage (through an optional divider), shunt voltage `I * R_shunt` (the
current), LVDT voltage `lvdt_gain * displacement`. Gaussian noise is added before the ADC;
the current channel is by far the noisiest (default 2 mV on the shunt against 0.2 mV on the
others: 100 times the noise power), as in the thesis. Then the thesis signal chains, in its
order:

- resistance: V / I per sample -> low-pass -> / length (Ohm/m). Below `min_current` the
  quotient is noise or undefined: the filtered value is held (before the first valid
  sample, `resistance_start`, the cold wire's 28.19 Ohm/m), so the output is never NaN or
  inf;
- power: V * I per sample -> low-pass -> / length (W/m);
- strain: displacement -> low-pass -> minus the first filtered sample -> / length (%);
- current and voltage: low-passed measured values.

Sampling is a sample-and-hold on the DAQ's own clock: sample k is taken at k / sample_rate
after the start with the input values held at that instant, and the outputs change only
when a sample is taken, so a 1 ms and a 10 ms communication step give the same samples. The
low-pass is a Butterworth (order 3, 5 Hz) designed with the bilinear transform and started
in the steady state of the first sample.
"""

from collections.abc import Mapping
from typing import Any

from .._runtime import Model, ParameterError, with_defaults
from .._runtime.sampling import SampleClock
from .filters import butter_lowpass, filter_step, settle
from .noise import DeviatePairs, GaussianNoise

DEFAULTS: dict[str, Any] = {
    "wire_length": 100.0,  # mm
    "shunt_resistance": 1.0,  # Ohm
    "sample_rate": 100.0,  # Hz
    "adc_bits": 16,
    "range_voltage": 10.0,  # V, symmetric, NI 6036E
    "range_shunt": 5.0,  # V
    "range_lvdt": 10.0,  # V
    "lvdt_gain": 1.0,  # V/mm: 10 V full scale over 10 mm, 0.3 um per ADC code
    "voltage_divider": 1.0,  # wire voltage / ADC voltage
    "noise": True,
    "noise_voltage": 1e-4,  # V rms at the ADC input
    "noise_shunt": 1e-3,  # V rms: noise power 100x the voltage channel's (spec 4)
    "noise_lvdt": 1e-4,  # V rms
    "seed": 1,
    "filter_order": 3,
    "cutoff": 5.0,  # Hz
    "min_current": 10.0,  # mA, below it V/I is not computed
    "resistance_start": 28.19,  # Ohm/m, held until the first valid V/I sample
}

CHANNELS = ("resistance", "power", "displacement", "current", "voltage")
_RESISTANCE, _DISPLACEMENT, _RAW_RESISTANCE = 0, 2, len(CHANNELS)  # indices into `held`


class Acquisition(Model):
    state_fields = (
        "elapsed",
        "samples",
        "started",
        "origin",
        "last_resistance",
        "rng_state",
        "rng_spare",
        "registers",
        "held",
        "clipped",
    )

    def __init__(self, params: Mapping[str, Any] | None = None, log=None) -> None:
        p = with_defaults(DEFAULTS, params, "DAQ")
        if not p["cutoff"] < p["sample_rate"] / 2.0:
            raise ParameterError(
                f"cutoff = {p['cutoff']} Hz must be below half the sample_rate "
                f"({p['sample_rate']} Hz / 2)"
            )
        self._b, self._a = butter_lowpass(p["filter_order"], p["cutoff"], p["sample_rate"])
        self._clock = SampleClock(1.0 / p["sample_rate"])
        self._length_m = p["wire_length"] * 1e-3
        self._adc = {
            name: (2.0 * p[f"range_{name}"] / 2 ** p["adc_bits"], 2 ** (p["adc_bits"] - 1))
            for name in ("voltage", "shunt", "lvdt")
        }
        self._codes = tuple(self._adc.values())  # (LSB, half the codes) of each channel
        # the per-sample constants, read once (the sample is the DAQ's hot path)
        self._front = (
            p["shunt_resistance"],
            p["voltage_divider"],
            p["lvdt_gain"],
            (p["noise_voltage"], p["noise_shunt"], p["noise_lvdt"]) if p["noise"] else None,
            p["min_current"],
        )
        self._pairs = DeviatePairs()
        super().__init__(p, log)

    def reset(self) -> None:
        self.elapsed = 0.0  # s since the start, on the DAQ's own clock
        self.samples = 0  # samples taken
        self.started = False
        self.origin = 0.0  # mm, first filtered displacement
        self.last_resistance = self.params["resistance_start"] * self._length_m  # Ohm
        noise = GaussianNoise(int(self.params["seed"]))
        self.rng_state, self.rng_spare = noise.state, noise.spare
        # per channel, in CHANNELS' order: the filter's registers; its output (held between
        # samples), then the latest unfiltered V/I
        self.registers = [[0.0] * (len(self._a) - 1) for _ in CHANNELS]
        self.held = [0.0] * (len(CHANNELS) + 1)
        self.held[_RESISTANCE] = self.held[_RAW_RESISTANCE] = self.last_resistance
        self.clipped = []

    # The state's containers are replaced, never changed in place (a sample builds new
    # registers and held values; a clipped channel makes a new list), so the rollback
    # snapshot before every step is the Model's: the values themselves, nothing copied.
    def snapshot(self) -> tuple:
        return self._state_values(self)

    def _convert(self, channel: str, volts: float) -> float:
        lsb, half = self._adc[channel]
        code = round(volts / lsb)
        if code >= half or code < -half:
            if channel not in self.clipped:
                self.clipped = [*self.clipped, channel]
                self.warn(
                    f"ADC channel {channel} clipped at +-{self.params[f'range_{channel}']} V; "
                    "raise its range (or the voltage divider)"
                )
            code = max(-half, min(half - 1, code))
        return code * lsb

    def _sample(self, inputs: Mapping[str, float]) -> None:
        shunt, divider, lvdt_gain, noise_rms, min_current = self._front
        shunt_v = inputs["wire_current"] * 1e-3 * shunt
        wire_v = inputs["wire_voltage"] / divider
        lvdt_v = inputs["wire_displacement"] * lvdt_gain
        if noise_rms is not None:  # GaussianNoise.gauss three times, from a memo of pairs
            state, spare = self.rng_state, self.rng_spare
            pair = self._pairs.pair
            if spare is None:
                g1, g2, state = pair(state)
                g3, spare, state = pair(state)
            else:
                g1, (g2, g3, state), spare = spare, pair(state), None
            self.rng_state, self.rng_spare = state, spare
            wire_v += noise_rms[0] * g1
            shunt_v += noise_rms[1] * g2
            lvdt_v += noise_rms[2] * g3
        # _convert, with its test for a clipped code first: a code in range is the same
        # code times the LSB
        (lsb_v, half_v), (lsb_s, half_s), (lsb_l, half_l) = self._codes
        code = round(wire_v / lsb_v)
        volts = code * lsb_v if -half_v <= code < half_v else self._convert("voltage", wire_v)
        volts *= divider
        code = round(shunt_v / lsb_s)
        amps = code * lsb_s if -half_s <= code < half_s else self._convert("shunt", shunt_v)
        amps /= shunt
        code = round(lvdt_v / lsb_l)
        millimetres = code * lsb_l if -half_l <= code < half_l else self._convert("lvdt", lvdt_v)
        millimetres /= lvdt_gain
        if abs(amps) * 1e3 >= min_current:
            resistance = volts / amps
        elif self.started:
            # V/I is noise at this current: hold the filtered value (feeding the filter its
            # own output keeps it there), not one noisy sample
            resistance = self.held[_RESISTANCE]
        else:
            resistance = self.last_resistance  # resistance_start until the first valid one
        self.last_resistance = resistance
        raw = (resistance, volts * amps, millimetres, amps * 1e3, volts)  # CHANNELS' order
        b, a = self._b, self._a
        registers = self.registers if self.started else [settle(b, a, x) for x in raw]
        new_registers, held = [], []
        if len(b) == 4:  # the default order 3, unrolled: filter_step's operations in order
            b0, b1, b2, b3 = b
            _, a1, a2, a3 = a
            for x, (z0, z1, z2) in zip(raw, registers, strict=True):
                y = b0 * x + z0
                new_registers.append([b1 * x - a1 * y + z1, b2 * x - a2 * y + z2, b3 * x - a3 * y])
                held.append(y)
        else:
            for x, old in zip(raw, registers, strict=True):
                z = old[:]
                held.append(filter_step(b, a, z, x))
                new_registers.append(z)
        if not self.started:
            self.origin = held[_DISPLACEMENT]
            self.started = True
        held.append(resistance)  # _RAW_RESISTANCE
        self.registers, self.held = new_registers, held

    def step(self, inputs: Mapping[str, float], dt: float) -> dict[str, float]:
        for _ in range(self._clock.take(self, dt)):
            self._sample(inputs)
        return self.outputs()

    def outputs(self) -> dict[str, float]:
        resistance, power, displacement, current, voltage, raw = self.held
        length = self._length_m
        displacement -= self.origin
        return {
            "strain": 100.0 * displacement / self.params["wire_length"],
            "resistance": resistance / length,
            "resistance_raw": raw / length,
            "power": power / length,
            "displacement": displacement,
            "current": current,
            "voltage": voltage,
        }
