"""The electronic load (spec 4): how a current command becomes the current in the wire.

Chain: driver gain `V(mV) = 0.20029 I(mA) - 2.2359` (the bench's linear fit) -> the DAQ's
16-bit analogue output over +-10 V (quantised to the nearest code) -> the load's control law,
the inverse of the driver gain scaled by (1 + gain_error) (the load's +-1 % accuracy class)
-> a unit-gain second-order lag for the load and supply dynamics (*design choice*: 2 Hz,
critically damped). The thesis gives no numbers, only that these dynamics are visible (they
cause the overshoot it saw with power feed-forward). The value is what lets the thesis's
loops work through the DAQ's 5 Hz third-order filter: power feedback responds to current
instantly (P = I^2 R, loop gain Kp dP/dI = 2.4 at 6 W/m), and with a faster actuation path
the power PI limit-cycles (measured: 8 Hz, damping 0.7 -> 220 mA rms; 3 Hz -> 65-120 mA),
while with a slower one (1 Hz) the strain PI does (about 100 mA rms). Only around 2 Hz,
critically damped, do the strain and power PI loops and power feed-forward all settle.
Two more bench dynamics are parameters with stated ranges, off by default (the thesis
gives no numbers for them): `slew_rate`, the fastest the regulated setpoint may move
(electronic loads' CC slew setting: 1e2-1e7 mA/s; the default 1e7 is a bare load), and
`dead_time`, a transport delay of the command (DAQ output update, driver, load latency:
0-0.2 s). Ranges of the lag: natural frequency 0.05-1000 Hz (from a sluggish supply in
constant-current foldback to a bare load's kHz), damping 0.3-3. `sma-cosim calibrate`
fits them like the plant's parameters.
Then limits: the load only sinks current (>= 0), and the supply (32 V, 2 A) cannot push
more than `V_supply / (R_wire + R_shunt)` through the wire and the 1 Ohm shunt, so the
wire's present resistance is an input. An open-circuit fault input forces the current to 0
and resets the lag; its onset and clearing are logged.
"""

from collections.abc import Mapping
from typing import Any

from .._runtime import Model, with_defaults
from .second_order import SecondOrderLag

DEFAULTS: dict[str, Any] = {
    "driver_gain": 0.20029,  # mV per mA
    "driver_offset": -2.2359,  # mV
    "dac_bits": 16,
    "dac_range": 10.0,  # V, symmetric
    "gain_error": 0.0,  # relative, +-1 % class
    "natural_frequency": 2.0,  # Hz
    "damping": 1.0,
    "slew_rate": 1e7,  # mA/s, fastest change of the regulated setpoint
    "dead_time": 0.0,  # s, transport delay of the command
    "supply_voltage": 32.0,  # V
    "supply_current_limit": 2000.0,  # mA
    "shunt_resistance": 1.0,  # Ohm
    "wire_length": 100.0,  # mm
}


class ElectronicLoad(Model):
    state_fields = ("current", "rate", "open", "ramp", "elapsed", "queue")

    def __init__(self, params: Mapping[str, Any] | None = None, log=None) -> None:
        p = with_defaults(DEFAULTS, params, "electronic-load")
        self._lsb = 2.0 * p["dac_range"] / 2 ** p["dac_bits"]  # V per code
        self._max_code = 2 ** (p["dac_bits"] - 1) - 1
        # the constants of every step, read once (the step is the load's hot path)
        self._dac = (p["driver_gain"], p["driver_offset"], self._lsb, self._max_code)
        self._supply = (
            p["wire_length"],
            p["shunt_resistance"],
            p["supply_current_limit"],
            p["supply_voltage"],
        )
        self._lag = SecondOrderLag(p["natural_frequency"], p["damping"])
        super().__init__(p, log)

    def reset(self) -> None:
        self.current = 0.0  # mA
        self.rate = 0.0  # mA/s
        self.open = False
        self.ramp = 0.0  # mA, the slew-limited setpoint
        self.elapsed = 0.0  # s, the load's own clock
        self.queue = []  # [(time, target)] commands not yet through the dead time

    def snapshot(self) -> tuple:
        """The values, and a copy of the queue (appended to and popped in place; its
        (time, target) entries are immutable)."""
        return self._state_values(self), list(self.queue)

    def restore(self, snapshot: tuple) -> None:
        values, queue = snapshot
        for name, value in zip(self.state_fields, values, strict=True):
            setattr(self, name, value)
        self.queue = queue

    def _delayed(self, target: float, dt: float) -> float:
        """The target of `dead_time` ago (the first one until then: the load starts at rest)."""
        delay = self.params["dead_time"]
        if delay <= 0.0:
            return target
        self.queue.append((self.elapsed, target))
        self.elapsed += dt
        due = self.elapsed - delay + 1e-12
        while len(self.queue) > 1 and self.queue[1][0] <= due:
            self.queue.pop(0)
        return self.queue[0][1] if self.queue[0][0] <= due else 0.0

    def control_voltage(self, command_mA: float) -> float:
        """The DAC's output (V) for a current command: driver gain, then quantisation."""
        gain, offset, lsb, top = self._dac
        volts = (gain * command_mA + offset) * 1e-3
        code = round(volts / lsb)
        if code > top:
            code = top
        elif code < -top - 1:
            code = -top - 1
        return code * lsb

    def setpoint(self, control_voltage: float) -> float:
        """The current (mA) the load regulates to for a control voltage (before limits)."""
        p = self.params
        ideal = (control_voltage * 1e3 - p["driver_offset"]) / p["driver_gain"]
        return ideal * (1.0 + p["gain_error"])

    def current_limit(self, resistance_per_m: float) -> float:
        """Most current (mA) the supply can push through wire and shunt."""
        length, shunt, limit, voltage = self._supply
        ohms = max(resistance_per_m, 0.0) * length * 1e-3 + shunt
        return min(limit, 1e3 * voltage / ohms)

    def step(self, inputs: Mapping[str, float], dt: float) -> dict[str, float]:
        volts = self.control_voltage(inputs["current_command"])
        limit = self.current_limit(inputs["wire_resistance"])
        target = min(max(self.setpoint(volts), 0.0), limit)
        is_open = bool(inputs.get("open_circuit", False))
        if is_open != self.open:
            self.warn(
                "open-circuit fault: current forced to 0 mA"
                if is_open
                else "open-circuit fault cleared: current resumes from 0 mA"
            )
            self.open = is_open
            self.current, self.rate, self.ramp = 0.0, 0.0, 0.0
        if dt > 0.0 and not is_open:
            delayed = self._delayed(target, dt)
            step = self.params["slew_rate"] * dt
            self.ramp = min(max(delayed, self.ramp - step), self.ramp + step)
            self.current, self.rate = self._lag.advance(self.current, self.rate, self.ramp, dt)
        flowing = 0.0 if is_open else min(max(self.current, 0.0), limit)
        return {"current": flowing, "control_voltage": volts, "current_limit": limit}


def quantisation_step_mA(params: Mapping[str, Any] | None = None) -> float:
    """The current (mA) of one DAC code: the resolution of the actuation path."""
    p = {**DEFAULTS, **(params or {})}
    return 2.0 * p["dac_range"] / 2 ** p["dac_bits"] * 1e3 / p["driver_gain"]
