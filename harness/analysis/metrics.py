"""Per-step performance of a loop (spec 6): steady-state error, overshoot, 95 % rise time and
2 % settling time, each relative to the step (the change of the command).

The response judged is the plant's own output (`wire.strain`, `wire.resistance`,
`wire.power`; on the actuator the end-effector's `mechanism.strain`), which a simulation
knows and the thesis could only estimate: it tells what the controller did to the plant,
not what the sensor noise did to the reading. The feedback the controller saw (the DAQ's,
low-passed at 5 Hz) is compared with it in the `noise` column: the standard deviation of
measured minus true over the steady-state window, in % of the step. (With the 2 % band
of a 1 Ohm/m resistance step at 0.02 Ohm/m and the DAQ's resistance reading scattering by
about as much, settling judged on the reading would measure the noise.) Loops whose
recording lacks the plant's output are judged on the feedback.

Overshoot and rise time are read from the response as it is, so brief spikes count; the
rise time is interpolated between samples. The
steady-state error is the mean over the last `tail` of the step (at least 5 s, 20 % of it).
Settling is judged on a centred moving average of `smoothing` seconds (0.5 s). A step that
has not entered and stayed in the band by its end is reported as not settled (settling time
None). python-control's `step_info` assumes a noise-free response from rest, which these
segments are not, so the definitions are implemented here.
"""

import itertools
from dataclasses import dataclass

import numpy as np
import pandas as pd


@dataclass(frozen=True)
class StepMetrics:
    signal: str
    start: float  # s
    command: float
    step: float  # change of the command
    steady_state_error: float  # % of |step|
    overshoot: float  # % of |step|
    rise_time: float | None  # s to 95 % of the step
    settling_time: float | None  # s into the 2 % band for good
    noise: float | None = None  # std of measured - true in the steady-state window, % of |step|

    @property
    def settled(self) -> bool:
        return self.settling_time is not None


def true_output(result: pd.DataFrame, measured: str) -> str:
    """The plant's own output behind a DAQ reading (`daq.power` -> `wire.power`), if
    recorded; the end-effector's (`mechanism.strain`) where a mechanism moves the LVDT."""
    quantity = measured.split(".", 1)[1]
    for name in (f"mechanism.{quantity}", f"wire.{quantity}"):
        if name in result.columns:
            return name
    return measured


def pairs(result: pd.DataFrame) -> list[tuple[str, str, str]]:
    """(command column, response column, label) for the loop's command(s); the response is
    the wire's own output where recorded (see the module docstring)."""
    connections = result.attrs.get("connections", [])
    sources = {c.split(" -> ")[1]: c.split(" -> ")[0] for c in connections}
    found = []
    feedback = sources.get("controller.measurement")
    if "map.output" in result.columns and "daq.strain" in result.columns:
        found.append(("command.command", true_output(result, "daq.strain"), "strain (indirect)"))
        if feedback:
            inner = true_output(result, feedback)
            found.append(("map.output", inner, f"{feedback.split('.')[1]} (inner loop)"))
    elif feedback and "command.command" in result.columns:
        found.append(("command.command", true_output(result, feedback), feedback.split(".")[1]))
    return found


def measured_column(response: str) -> str:
    return "daq." + response.split(".", 1)[1]


def step_metrics(
    time, command, response, label, smoothing=0.5, tail=0.2, measured=None
) -> list[StepMetrics]:
    """Metrics of each command step; `measured`, if given, is the reading the controller saw
    of the same quantity, for the noise column."""
    time, command, response = map(np.asarray, (time, command, response))
    measured = None if measured is None else np.asarray(measured)
    dt = float(time[1] - time[0])
    window = max(1, round(smoothing / dt))
    kernel = np.ones(window) / window

    def smoothed(y):  # within one step only: the next step must not leak into this one
        padded = np.pad(y, (window // 2, window - 1 - window // 2), mode="edge")
        return np.convolve(padded, kernel, mode="valid")

    changes = [0, *np.flatnonzero(np.diff(command) != 0.0) + 1, len(command)]
    out = []
    previous = float(response[0])
    for a, b in itertools.pairwise(changes):
        target = float(command[a])
        delta = target - previous
        if abs(delta) < 1e-12 or b - a < 2:
            previous = target
            continue
        sign = 1.0 if delta > 0 else -1.0
        seg_t, seg_y = time[a:b] - time[a], response[a:b]
        seg_s = smoothed(seg_y)
        n_tail = max(round(5.0 / dt), int(tail * (b - a)))
        error = abs(float(np.mean(seg_y[-n_tail:])) - target) / abs(delta) * 100.0
        overshoot = max(0.0, float(np.max(sign * (seg_y - target)))) / abs(delta) * 100.0
        rise = _crossing(seg_t, sign * (seg_y - previous), 0.95 * abs(delta))
        outside = np.flatnonzero(np.abs(seg_s - target) > 0.02 * abs(delta))
        if outside.size == 0:
            settle = 0.0
        elif outside[-1] == len(seg_s) - 1:
            settle = None
        else:
            settle = float(seg_t[outside[-1] + 1])
        noise = None
        if measured is not None:
            scatter = measured[a:b][-n_tail:] - seg_y[-n_tail:]
            noise = float(np.std(scatter)) / abs(delta) * 100.0
        out.append(
            StepMetrics(label, float(time[a]), target, delta, error, overshoot, rise, settle, noise)
        )
        previous = target
    return out


def _crossing(t: np.ndarray, y: np.ndarray, level: float) -> float | None:
    """First time y reaches level, interpolated linearly between the two samples around it
    (so two responses that cross within the same 10 ms sample are still told apart)."""
    above = np.flatnonzero(y >= level)
    if not above.size:
        return None
    k = int(above[0])
    if k == 0:
        return float(t[0])
    fraction = (level - y[k - 1]) / (y[k] - y[k - 1])
    return float(t[k - 1] + fraction * (t[k] - t[k - 1]))


def loop_metrics(result: pd.DataFrame, **options) -> list[StepMetrics]:
    rows = []
    for command, response, label in pairs(result):
        reading = measured_column(response)
        measured = result[reading] if reading != response and reading in result else None
        rows += step_metrics(
            result["time"], result[command], result[response], label, measured=measured, **options
        )
    return rows


def format_table(rows: list[StepMetrics]) -> str:
    if not rows:
        return "no command steps to judge (open loop?)"
    lines = [
        f"{'signal':22s} {'t (s)':>7s} {'command':>9s} {'step':>8s} {'ss err %':>9s} "
        f"{'overshoot %':>11s} {'rise95 (s)':>10s} {'settle2 (s)':>11s} {'noise %':>8s}"
    ]
    for m in rows:
        rise = f"{m.rise_time:10.2f}" if m.rise_time is not None else f"{'never':>10s}"
        settle = (
            f"{m.settling_time:11.2f}" if m.settling_time is not None else f"{'not settled':>11s}"
        )
        noise = f"{m.noise:8.2f}" if m.noise is not None else f"{'-':>8s}"
        lines.append(
            f"{m.signal:22s} {m.start:7.1f} {m.command:9.3f} {m.step:+8.3f} "
            f"{m.steady_state_error:9.2f} {m.overshoot:11.2f} {rise} {settle} {noise}"
        )
    return "\n".join(lines)
