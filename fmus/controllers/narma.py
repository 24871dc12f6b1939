"""NARMA-L2 neural controller (spec 5; Narendra & Mukhopadhyay, MATLAB's NARMA-L2 block).

The plant is identified (by `harness/narma`) in companion form, d = 2:

    y(k+d) ~ f[Y(k), U(k)] + g[Y(k), U(k)] * u(k+1)
    Y(k) = y(k), y(k - T), ..., y(k - (n_y - 1) T)       (measured feedback)
    U(k) = u(k), u(k - T), ..., u(k - (n_u - 1) T)       (this controller's past currents)

with the delay lines tapped every T = `tap` samples of the 100 Hz clock (a design choice
stored in the weight file: with T = 1 sample the model looks 20 ms ahead, where the
electronic load has not yet passed a change of current to the wire, g is about zero and
the law chatters between its limits; 0.1 s taps look 0.2 s ahead, the bench's loop delay).
A u tap is the mean current over its tap interval, u(k+1) the current held for the next
one. f and g are one-hidden-layer networks (tanh neurons, linear output) on normalised
values. At every 100 Hz sample k the controller has just read y(k), knows its own past
outputs, and inverts the model for the next current:

    u(k+1) = (y_ref(k+d) - f) / g,   clamped to [output_min, output_max] (100-650 mA)

with y_ref(k+d) the command as it is now (the command source gives no preview).

Guard for small |g| (the network's gain can come close to zero, or change sign, where the
training data did not excite it): g is replaced by `g_sign * max(g_sign * g, g_min)`,
in normalised units, with `g_sign` the direction the feedback moves when the current
rises (+1 for strain and power, -1 for resistance; stored in the weight file). The law then
asks for a large, finite correction in the direction the plant responds, which the current
limits bound; it never divides by zero or inverts the direction of control.
The floor trades steady-state error against chattering. Wherever the guard acts, the law
no longer solves f + g u = y_ref, and the loop settles where f + g_min u = y_ref instead,
off by (g_min - g) u; wherever it does not, the law amplifies the feedback's noise by 1/g.
Through the 1 s thermal lag a 0.1 s current block barely reaches the 0.2 s-ahead strain:
the strain networks' g is about 0.05 where the strain loop settles at 1.5 and 1 % and 0.01
at 2.5 % (median |g| over the training data 0.008). Measured on the strain loop at 140 MPa
(largest steady-state error of the four steps, % of the step; largest standard deviation
of the current command over the last 30 s of a hold, mA):

    g_min   0.1    0.05   0.04   0.03   0.025  0.02   0.015  0.01
    error   5.74   3.23   2.65   1.94   1.48   1.18   1.10   1.09
    chatter 0.3    0.5    0.6    0.6    0.8    0.8    156    176

0.1 replaced g at every set-point and left two steps unsettled; at 0.015 and below the law
chatters across most of its range at 2.5 %, where g is 0.01 (the electronic load filters it
to +-9 mA). 0.02 is the smallest floor that does not chatter.

Weights, normalisation and the training report come from a versioned JSON file
(`narma_weights/`, written by `sma-cosim train-narma`); `weights` names it, relative to that
folder or absolute. Standard library only: this runs inside the FMU.
"""

import json
import math
import os
from collections.abc import Mapping
from typing import Any

from .._runtime import Model, ParameterError, with_defaults
from .._runtime.arithmetic import dot, total
from .._runtime.sampling import SampleClock

WEIGHTS_FORMAT = "sma-cosim/narma-l2"
WEIGHTS_VERSION = 1
WEIGHTS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "narma_weights")
#: The weight folder's place inside a package root (`fmus`, or `_smacosim_NarmaL2` in an FMU):
#: the root folder's name on disk (in an FMU the module's name carries a build tag too)
WEIGHTS_SUBDIR = (
    os.path.basename(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
    "controllers",
    "narma_weights",
)


def weights_dir_in(resources: str) -> str:
    """The weight folder of an FMU whose resources are unpacked at `resources`.

    Python caches the FMU's modules by name, so a second instance of the FMU unpacked
    elsewhere (and the first folder removed) runs this module from the first folder: the
    files must be looked up in the instance's own resources, not next to `__file__`.
    """
    return os.path.join(resources, *WEIGHTS_SUBDIR)


FEEDBACKS = ("strain", "resistance", "power")
DELAY = 2  # d of the companion form (spec 5)


def weights_name(feedback: str, stress_MPa: int = 140) -> str:
    return f"narma_{feedback}_{stress_MPa}MPa.json"


DEFAULTS: dict[str, Any] = {
    "weights": weights_name("strain"),
    "feedback": "strain",
    "sample_time": 0.01,  # s
    "output_min": 100.0,  # mA: the thesis's NARMA-L2 minimum current
    "output_max": 650.0,  # mA
    "g_min": 0.02,  # floor of |g|, normalised units (see the guard above)
}


class Network:
    """One hidden layer of tanh neurons and a linear output: out = W2 . tanh(W1 x + b1) + b2."""

    def __init__(self, w1: list[list[float]], b1: list[float], w2: list[float], b2: float):
        self._neurons = tuple(zip(w1, b1, w2, strict=True))  # (W1 row, b1, W2) per neuron
        self.b2 = b2

    def __call__(self, x: list[float]) -> float:
        out, tanh = self.b2, math.tanh
        for row, bias, weight in self._neurons:
            out += weight * tanh(bias + dot(row, x))
        return out


def _number(value: object, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{where} = {value!r} is not a finite number")
    return float(value)


def _vector(value: object, size: int, where: str) -> list[float]:
    if not isinstance(value, list) or len(value) != size:
        raise ValueError(f"{where} must be a list of {size} numbers")
    return [_number(v, f"{where}[{i}]") for i, v in enumerate(value)]


def _network(data: object, n_in: int, where: str) -> Network:
    if not isinstance(data, dict):
        raise ValueError(f"{where} must be an object with W1, b1, W2, b2")
    w1 = data.get("W1")
    if not isinstance(w1, list) or not w1:
        raise ValueError(f"{where}.W1 must be a non-empty list of rows")
    hidden = len(w1)
    rows = [_vector(row, n_in, f"{where}.W1[{j}]") for j, row in enumerate(w1)]
    return Network(
        rows,
        _vector(data.get("b1"), hidden, f"{where}.b1"),
        _vector(data.get("W2"), hidden, f"{where}.W2"),
        _number(data.get("b2"), f"{where}.b2"),
    )


class NarmaWeights:
    """A parsed, checked weight file; ValueError names the first problem."""

    def __init__(self, data: Mapping[str, Any]) -> None:
        if data.get("format") != WEIGHTS_FORMAT:
            raise ValueError(f"format is {data.get('format')!r}, expected {WEIGHTS_FORMAT!r}")
        if data.get("format_version") != WEIGHTS_VERSION:
            raise ValueError(
                f"format_version {data.get('format_version')!r} is not supported "
                f"(this controller reads version {WEIGHTS_VERSION})"
            )
        self.feedback = data.get("feedback")
        if self.feedback not in FEEDBACKS:
            raise ValueError(f"feedback {self.feedback!r} is not one of {', '.join(FEEDBACKS)}")
        if data.get("d") != DELAY:
            raise ValueError(f"d = {data.get('d')!r}, this controller implements d = {DELAY}")
        self.n_y, self.n_u, self.tap = data.get("n_y"), data.get("n_u"), data.get("tap")
        for name, value in (("n_y", self.n_y), ("n_u", self.n_u), ("tap", self.tap)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} = {value!r} must be an integer >= 1")
        self.sample_time = _number(data.get("sample_time"), "sample_time")
        norm = data.get("normalisation")
        if not isinstance(norm, dict):
            raise ValueError("normalisation must be an object")
        self.y_center = _number(norm.get("y_center"), "normalisation.y_center")
        self.y_scale = _number(norm.get("y_scale"), "normalisation.y_scale")
        self.u_center = _number(norm.get("u_center"), "normalisation.u_center")
        self.u_scale = _number(norm.get("u_scale"), "normalisation.u_scale")
        if self.y_scale <= 0.0 or self.u_scale <= 0.0:
            raise ValueError("normalisation scales must be > 0")
        n_in = self.n_y + self.n_u
        self.f = _network(data.get("f"), n_in, "f")
        self.g = _network(data.get("g"), n_in, "g")
        self.g_sign = _number(data.get("g_sign"), "g_sign")
        if self.g_sign not in (1.0, -1.0):
            raise ValueError(f"g_sign = {self.g_sign!r} must be 1 or -1")
        self.g_typical = _number(data.get("g_typical"), "g_typical")
        if self.g_typical <= 0.0:
            raise ValueError(f"g_typical = {self.g_typical!r} must be > 0")


def resolve(name: str, folder: str = WEIGHTS_DIR) -> str:
    return name if os.path.isabs(name) else os.path.join(folder, name)


def load_weights(name: str, feedback: str | None = None, folder: str = WEIGHTS_DIR) -> NarmaWeights:
    """Read and check a weight file; ParameterError naming the file and the problem."""
    path = resolve(name, folder)
    try:
        with open(path, encoding="utf-8") as handle:
            data = json.load(handle)
    except FileNotFoundError:
        raise ParameterError(f"weight file {path}: not found") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ParameterError(f"weight file {path}: unreadable or not JSON ({exc})") from None
    if not isinstance(data, dict):
        raise ParameterError(f"weight file {path}: not a JSON object")
    try:
        weights = NarmaWeights(data)
    except ValueError as exc:
        raise ParameterError(f"weight file {path}: {exc}") from None
    if feedback is not None and weights.feedback != feedback:
        raise ParameterError(
            f"weight file {path}: trained for {weights.feedback} feedback, "
            f"but this controller is set up for {feedback} (parameter feedback)"
        )
    return weights


class NarmaL2(Model):
    state_fields = ("elapsed", "samples", "y_line", "u_line", "output", "f_value", "g_value")

    def __init__(
        self, params: Mapping[str, Any] | None = None, log=None, weights_dir: str = WEIGHTS_DIR
    ) -> None:
        p = with_defaults(DEFAULTS, params, "NARMA-L2")
        if p["feedback"] not in FEEDBACKS:
            raise ParameterError(
                f"feedback = {p['feedback']!r} is not one of {', '.join(FEEDBACKS)}"
            )
        if not p["output_min"] < p["output_max"]:
            raise ParameterError(
                f"output_min = {p['output_min']} mA must be below output_max = {p['output_max']} mA"
            )
        self.weights = load_weights(p["weights"], p["feedback"], weights_dir)
        if abs(self.weights.sample_time - p["sample_time"]) > 1e-12:
            raise ParameterError(
                f"weight file {resolve(p['weights'], weights_dir)}: trained at a sample time of "
                f"{self.weights.sample_time:g} s, but sample_time = {p['sample_time']:g} s"
            )
        self._clock = SampleClock(p["sample_time"])
        super().__init__(p, log)

    def reset(self) -> None:
        self.elapsed = 0.0
        self.samples = 0
        # 100 Hz histories, newest first, normalised; filled at the first sample
        self.y_line: list[float] = []
        self.u_line: list[float] = []
        self.output = float(self.params["output_min"])
        self.f_value = 0.0  # f and g of the latest sample, in physical units
        self.g_value = 0.0

    def snapshot(self) -> tuple:
        """The values themselves: a sample replaces the delay lines, never changes them."""
        return self._state_values(self)

    def network_inputs(self) -> list[float]:
        """The delay lines as the networks see them: y samples and mean currents per tap."""
        w, tap = self.weights, self.weights.tap
        ys = [self.y_line[i * tap] for i in range(w.n_y)]
        us = [total(self.u_line[i * tap : (i + 1) * tap]) / tap for i in range(w.n_u)]
        return ys + us

    def control(self, command: float, measurement: float) -> float:
        """One sample: shift y(k) into the delay line, return u(k+1) in mA."""
        w, p = self.weights, self.params
        y = (measurement - w.y_center) / w.y_scale
        if not self.y_line:  # before any history: the plant at rest at this sample
            self.y_line = [y] * ((w.n_y - 1) * w.tap + 1)
            self.u_line = [(self.output - w.u_center) / w.u_scale] * (w.n_u * w.tap)
        else:
            self.y_line = [y, *self.y_line[:-1]]
        x = self.network_inputs()
        f, g = w.f(x), w.g(x)
        g_used = w.g_sign * max(w.g_sign * g, p["g_min"])
        reference = (command - w.y_center) / w.y_scale
        u = w.u_center + w.u_scale * (reference - f) / g_used
        self.output = min(max(u, p["output_min"]), p["output_max"])
        self.u_line = [(self.output - w.u_center) / w.u_scale, *self.u_line[:-1]]
        self.f_value = w.y_center + w.y_scale * f
        self.g_value = g * w.y_scale / w.u_scale
        return self.output

    def step(self, inputs: Mapping[str, float], dt: float) -> dict[str, float]:
        for _ in range(self._clock.take(self, dt)):
            self.control(inputs["command"], inputs["measurement"])
        return {
            "current_command": self.output,
            "f_prediction": self.f_value,
            "g_gain": self.g_value,
        }
