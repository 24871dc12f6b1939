"""Reference signals (spec 3, 2.4, 6): step profiles, the characterisation triangle, sines.

Times are seconds since initialisation on the source's own clock; the output at every
communication point t is the signal at t exactly.

- `steps`: a profile string "t0:v0; t1:v1; ..." with strictly increasing times starting at
  0; the value is v_i from t_i on (piecewise constant).
- `triangle`: from `ramp_start` up to `ramp_peak` and back at `ramp_rate`, `ramp_cycles`
  times, then held at `ramp_start` (the thesis characterisation: 0 -> 610 -> 0 mA at
  0.22 mA/s).
- `sine`: `sine_bias + sine_amplitude * sin(2 pi sine_frequency t)` (the Bode experiment:
  305 + 305 sin mA).
"""

import math
from collections.abc import Mapping
from typing import Any

from .._runtime import Model, ParameterError, with_defaults

#: The thesis's command profiles (spec 6, Figures 66-99) and run lengths.
THESIS_PROFILES: dict[str, tuple[str, float]] = {
    "strain": ("0:1.5; 50:2.5; 100:1.0; 150:0", 200.0),  # %
    "resistance": ("0:27.5; 50:26.5; 100:25.5; 150:27.5", 200.0),  # Ohm/m
    "power": ("0:6; 55:8; 110:4; 165:0", 220.0),  # W/m
}

MODES = ("steps", "triangle", "sine")

DEFAULTS: dict[str, Any] = {
    "mode": "steps",
    "profile": THESIS_PROFILES["strain"][0],
    "ramp_start": 0.0,
    "ramp_peak": 610.0,
    "ramp_rate": 0.22,  # per second
    "ramp_cycles": 1,
    "sine_bias": 305.0,
    "sine_amplitude": 305.0,
    "sine_frequency": 0.05,  # Hz
}


def parse_profile(text: str) -> list[tuple[float, float]]:
    """[(time, value), ...] from "t0:v0; t1:v1"; ParameterError quoting the bad token."""
    points: list[tuple[float, float]] = []
    tokens = [t.strip() for t in text.split(";")]
    if tokens and tokens[-1] == "":
        tokens.pop()  # a trailing separator is allowed
    if not tokens:
        raise ParameterError(f"profile {text!r} is empty; expected 'time:value; ...'")
    for token in tokens:
        time_text, sep, value_text = token.partition(":")
        try:
            if not sep:
                raise ValueError
            time, value = float(time_text), float(value_text)
        except ValueError:
            raise ParameterError(
                f"profile token {token!r} is not 'time:value' with two numbers"
            ) from None
        if not (math.isfinite(time) and math.isfinite(value)):
            raise ParameterError(f"profile token {token!r} is not finite")
        if points and time <= points[-1][0]:
            raise ParameterError(
                f"profile token {token!r}: time {time:g} s does not increase "
                f"(previous {points[-1][0]:g} s)"
            )
        if not points and time != 0.0:
            raise ParameterError(f"profile token {token!r}: the first time must be 0")
        points.append((time, value))
    return points


class CommandSource(Model):
    state_fields = ("elapsed", "index")

    def __init__(self, params: Mapping[str, Any] | None = None, log=None) -> None:
        p = with_defaults(DEFAULTS, params, "command-source")
        if p["mode"] not in MODES:
            raise ParameterError(f"mode = {p['mode']!r} is not one of {', '.join(MODES)}")
        self._points = parse_profile(p["profile"]) if p["mode"] == "steps" else []
        if p["mode"] == "triangle" and p["ramp_peak"] == p["ramp_start"]:
            raise ParameterError("ramp_peak must differ from ramp_start")
        super().__init__(p, log)

    def reset(self) -> None:
        self.elapsed = 0.0
        self.index = 0  # current segment of the step profile

    def value(self, t: float) -> float:
        p = self.params
        mode = p["mode"]
        if mode == "steps":
            points, i = self._points, self.index
            tolerance = 1e-9 * max(1.0, t)
            while i + 1 < len(points) and points[i + 1][0] <= t + tolerance:
                i += 1
            while i > 0 and points[i][0] > t + tolerance:
                i -= 1
            self.index = i
            return points[i][1]
        if mode == "triangle":
            span = p["ramp_peak"] - p["ramp_start"]
            half = abs(span) / p["ramp_rate"]
            if t >= 2.0 * half * p["ramp_cycles"]:
                return p["ramp_start"]
            phase = math.fmod(t, 2.0 * half)
            rise = phase if phase <= half else 2.0 * half - phase
            return p["ramp_start"] + math.copysign(p["ramp_rate"] * rise, span)
        return p["sine_bias"] + p["sine_amplitude"] * math.sin(
            2.0 * math.pi * p["sine_frequency"] * t
        )

    def step(self, inputs: Mapping[str, float], dt: float) -> dict[str, float]:
        self.elapsed += dt
        return {"command": self.value(self.elapsed)}
