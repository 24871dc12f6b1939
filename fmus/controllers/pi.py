"""Discrete PI controller (spec 5), optionally with an inverse-model feed-forward.

At every sample (Ts = 0.01 s on the controller's own clock):

    e(k) = r(k) - y(k)          (negative feedback; y(k) - r(k) with positive_feedback,
                                 used for resistance, which falls as current rises)
    u(k) = sat(Kp e(k) + I(k) + Kff F(r(k)))
    I(k+1) = I(k) + Ki Ts e(k)  (forward Euler, Simulink's default discrete integrator)

(the error is first multiplied by `error_scale`, 1 by default: a test of the hypothesis
that the gains act per a unit other than the one they were designed for, docs/calibration.md)
or, with `integrator_method` 1 (backward Euler), `I(k) = I(k-1) + Ki Ts e(k)` before the
output, and 2 (trapezoidal) `I(k) = I(k-1) + Ki Ts (e(k) + e(k-1)) / 2`. Anti-windup (off
by default, as in the thesis) is *clamping*: while the output is saturated and the error
would drive it further into saturation, the integrator holds. P control is Ki = 0. The
output is held between samples; before the first sample it is sat(integrator_start).

The feed-forward F is the plant's inverse model (inverse.py); heating or cooling branch is
chosen by the direction of the last command change.
"""

from collections.abc import Mapping
from typing import Any

from .._runtime import Model, ParameterError, with_defaults
from .._runtime.sampling import SampleClock
from .inverse import BranchInverse

DEFAULTS: dict[str, Any] = {
    "Kp": 300.0,  # mA per unit error: the thesis strain PI
    "Ki": 55.0,  # mA per unit error per second (0.025 Hz design)
    "sample_time": 0.01,  # s
    "positive_feedback": False,
    "output_min": 0.0,  # mA
    "output_max": 650.0,  # mA
    "anti_windup": False,
    "integrator_method": 0,  # 0 forward Euler, 1 backward Euler, 2 trapezoidal
    "integrator_start": 0.0,  # mA
    "error_scale": 1.0,  # multiplies the error before Kp and Ki (1: the gains as designed)
}


class PIController(Model):
    state_fields = ("elapsed", "samples", "integrator", "previous_error", "output")

    def __init__(self, params: Mapping[str, Any] | None = None, log=None) -> None:
        p = with_defaults(self.defaults(), params, "controller")
        if not p["output_min"] < p["output_max"]:
            raise ParameterError(
                f"output_min = {p['output_min']} mA must be below output_max = {p['output_max']} mA"
            )
        if p["integrator_method"] not in (0, 1, 2):
            raise ParameterError(
                f"integrator_method = {p['integrator_method']}: 0 forward Euler, "
                "1 backward Euler, 2 trapezoidal"
            )
        self._clock = SampleClock(p["sample_time"])
        # the control law's constants, read once (a sample is the controller's hot path)
        self._law = (
            p["positive_feedback"],
            p["error_scale"],
            p["Ki"] * p["sample_time"],
            p["integrator_method"],
            p["Kp"],
            p["output_min"],
            p["output_max"],
            p["anti_windup"],
        )
        super().__init__(p, log)

    @classmethod
    def defaults(cls) -> dict[str, Any]:
        return dict(DEFAULTS)

    def reset(self) -> None:
        self.elapsed = 0.0
        self.samples = 0
        self.integrator = float(self.params["integrator_start"])
        self.previous_error = 0.0
        self.output = self._saturate(self.integrator)

    def _saturate(self, u: float) -> float:
        return min(max(u, self.params["output_min"]), self.params["output_max"])

    def feedforward(self, command: float) -> float:
        return 0.0

    def control(self, command: float, measurement: float) -> float:
        """One sample of the control law; returns the (saturated) current command."""
        positive, scale, gain, method, kp, low, high, anti_windup = self._law
        error = measurement - command if positive else command - measurement
        error *= scale
        # integrator increment applied before the output (backward Euler, trapezoidal) or
        # after it (forward Euler: the output uses the errors up to the previous sample)
        before = 0.0 if method == 0 else gain * error
        if method == 2:
            before = 0.5 * gain * (error + self.previous_error)
        after = gain * error if method == 0 else 0.0
        feedforward = self.feedforward(command)
        integral = self.integrator + before
        unsaturated = kp * error + integral + feedforward
        winding = (unsaturated > high and error > 0.0) or (unsaturated < low and error < 0.0)
        if anti_windup and winding:  # clamping: the integrator holds
            integral, after = self.integrator, 0.0
            unsaturated = kp * error + integral + feedforward
        self.integrator = integral + after
        self.previous_error = error
        self.output = min(max(unsaturated, low), high)  # _saturate
        return self.output

    def step(self, inputs: Mapping[str, float], dt: float) -> dict[str, float]:
        for _ in range(self._clock.take(self, dt)):
            self.control(inputs["command"], inputs["measurement"])
        return {"current_command": self.output, "integrator": self.integrator}


#: The thesis's inverse power polynomial (spec 2.1), current (mA) from power (W/m),
#: lowest power first, and the power range it was fitted on (0-610 mA: 0 to 9.4 W/m).
INVERSE_POWER = (68.97, 128.7, -18.82, 2.035, -0.08932, 0.0)
INVERSE_POWER_RANGE = (0.0, 9.4)

FEEDFORWARD_DEFAULTS: dict[str, Any] = {
    **DEFAULTS,
    "Kp": 100.0,  # the thesis power PI + FF
    "Ki": 49.0,
    "Kff": 0.8,
    **{f"heat_c{i}": c for i, c in enumerate(INVERSE_POWER)},
    **{f"cool_c{i}": c for i, c in enumerate(INVERSE_POWER)},
    "inverse_center": 0.0,
    "inverse_scale": 1.0,
    "inverse_min": INVERSE_POWER_RANGE[0],
    "inverse_max": INVERSE_POWER_RANGE[1],
}


class PIFeedForward(PIController):
    """PI plus `Kff` times the inverse model of the command, added before saturation."""

    state_fields = (*PIController.state_fields, "heating", "previous_command")

    def __init__(self, params: Mapping[str, Any] | None = None, log=None) -> None:
        p = {**FEEDFORWARD_DEFAULTS, **(params or {})}
        if not p["inverse_min"] < p["inverse_max"]:
            raise ParameterError(
                f"inverse_min = {p['inverse_min']} must be below inverse_max = {p['inverse_max']}"
            )
        if p["inverse_scale"] == 0.0:
            raise ParameterError("inverse_scale must not be 0")
        self._inverse = BranchInverse.from_params(p)
        super().__init__(p, log)

    @classmethod
    def defaults(cls) -> dict[str, Any]:
        return dict(FEEDFORWARD_DEFAULTS)

    def reset(self) -> None:
        super().reset()
        self.heating = True
        self.previous_command = None

    def feedforward(self, command: float) -> float:
        previous = self.previous_command
        if previous is not None and command != previous:
            # heating when the command moves the way more current moves the variable
            self.heating = (command > previous) != self.params["positive_feedback"]
        self.previous_command = command
        return self.params["Kff"] * self._inverse(command, self.heating)
