"""Issue 17's acceptance lines on the thesis's Table 9 (`table9.csv`), judged on simulated
step metrics: the one place that says what "reproduces the experiments" means.

On the PI and PI + FF rows (12 steps, 24 rise and settling times): at least 90 % of the
times within a factor 2 of the measurement and at least 60 % within +-30 %; the overshoot
within 10 percentage points on at least 10 of the 12 rows; no steady-state error above 2 %
where the thesis measured 0. A time the simulation never reaches (no rise, not settled)
counts as off.
"""

import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from harness.analysis.metrics import StepMetrics

TABLE9 = Path(__file__).with_name("table9.csv")
PI_LOOPS = ("strain_pi_ki55", "strain_pi_ki110", "strain_piff")
NARMA_LOOP = "strain_narma"
#: 250 s: the thesis profile's last step (at 150 s, measured settling 60 s) gets 100 s
STOP = 250.0

FACTOR = 2.0  # "within a factor 2"
CLOSE = 0.3  # "within +-30 %"
SHARE_FACTOR = 0.9
SHARE_CLOSE = 0.6
OVERSHOOT_POINTS = 10.0
OVERSHOOT_ROWS = 10 / 12  # "on >= 10 of the 12 rows"
SS_ERR_MAX = 2.0  # % of the step, where the thesis measured 0

METRIC_OF = {  # table9.csv metric -> StepMetrics attribute
    "ss_err": "steady_state_error",
    "overshoot": "overshoot",
    "rise": "rise_time",
    "settle": "settling_time",
}


def measured(loops: Iterable[str] = PI_LOOPS) -> dict[tuple[str, int], dict[str, float]]:
    """(loop, 1-based step) -> {metric: measured value} of Table 9."""
    from harness.calibration import _steps
    from harness.calibration.targets import read_metrics

    wanted = set(loops)
    out: dict[tuple[str, int], dict[str, float]] = {}
    for t in read_metrics(TABLE9, lambda lp: _steps(lp)[0], only=wanted):
        out.setdefault((t.loop, t.step), {})[t.metric] = t.value
    return out


def value(metrics: StepMetrics, metric: str) -> float | None:
    v = getattr(metrics, METRIC_OF[metric])
    return None if v is None or not math.isfinite(v) else float(v)


def time_ratio(simulated: float | None, target: float) -> float | None:
    return None if simulated is None else simulated / target


@dataclass(frozen=True)
class Acceptance:
    times: int
    within_factor: int
    within_close: int
    overshoot_rows: int
    overshoot_ok: int
    zero_ss_rows: int
    ss_ok: int
    worst_ss_err: float

    @property
    def lines(self) -> dict[str, tuple[int, int, bool]]:
        """acceptance line -> (count, needed, met)."""
        need = {
            "within a factor 2": math.ceil(SHARE_FACTOR * self.times - 1e-9),
            "within +-30 %": math.ceil(SHARE_CLOSE * self.times - 1e-9),
            "overshoot within 10 points": math.ceil(OVERSHOOT_ROWS * self.overshoot_rows - 1e-9),
            "steady-state error <= 2 %": self.zero_ss_rows,
        }
        have = {
            "within a factor 2": self.within_factor,
            "within +-30 %": self.within_close,
            "overshoot within 10 points": self.overshoot_ok,
            "steady-state error <= 2 %": self.ss_ok,
        }
        return {k: (have[k], need[k], have[k] >= need[k]) for k in need}

    @property
    def met(self) -> bool:
        return all(ok for _, _, ok in self.lines.values())

    def summary(self) -> str:
        return "; ".join(
            f"{k}: {have} / {need} needed{'' if ok else ' (NOT MET)'}"
            for k, (have, need, ok) in self.lines.items()
        )


def judge(
    simulated: dict[str, list[StepMetrics]],
    targets: dict[tuple[str, int], dict[str, float]] | None = None,
) -> Acceptance:
    """Count the acceptance lines of the rows in `targets` (Table 9's PI and PI + FF rows
    by default) on the simulated metrics of each loop."""

    def lookup(loop: str, step: int, metric: str) -> float | None:
        steps = simulated[loop]
        return value(steps[step - 1], metric) if step <= len(steps) else None

    return judge_values(lookup, targets)


def judge_values(lookup, targets=None) -> Acceptance:
    """As `judge`, with `lookup(loop, step, metric)` giving the simulated value or None
    (a calibration's evaluations give their values this way)."""
    targets = measured() if targets is None else targets
    times = factor = close = orows = ook = zrows = sok = 0
    worst = 0.0
    for (loop, step), row in targets.items():
        for metric in ("rise", "settle"):
            times += 1
            r = time_ratio(lookup(loop, step, metric), row[metric])
            if r is not None and 1.0 / FACTOR <= r <= FACTOR:
                factor += 1
            if r is not None and abs(r - 1.0) <= CLOSE:
                close += 1
        orows += 1
        over = lookup(loop, step, "overshoot")
        if over is not None and abs(over - row["overshoot"]) <= OVERSHOOT_POINTS:
            ook += 1
        if row["ss_err"] == 0.0:
            zrows += 1
            sse = lookup(loop, step, "ss_err")
            if sse is not None:
                worst = max(worst, sse)
            if sse is not None and sse <= SS_ERR_MAX:
                sok += 1
    return Acceptance(times, factor, close, orows, ook, zrows, sok, worst)


# --- the open-loop facts a calibration must keep (issue 17: the README's characterisation) --

#: quantity of characterisation.summary -> (thesis value, tolerance); the resistances are
#: the wire model's R_max / R_A (the thesis's measured 29.06 / 24.79 Ohm/m).
CHARACTERISATION = {
    "max strain (%)": (2.95, 0.05),
    "half-strain current, heating (mA)": (425.0, 10.0),
    "half-strain current, cooling (mA)": (350.0, 10.0),
    "max resistance (Ohm/m)": (29.06, 0.1),
    "min resistance (Ohm/m)": (24.79, 0.1),
}
SPRING_CURRENT = 800.0  # mA, the thesis's spring case (2.6 %, 26.4 Ohm/m measured)
#: s, the wire's sub-step on the ramp: at 0.22 mA/s the ramp is quasi-static, and 50 ms
#: gives the numbers of the 1 ms default to the third decimal (measured) at 1/20 the cost
RAMP_SUBSTEP = 0.05


def wire_parameters(values: dict) -> dict:
    """`wire.x` entries of a parameter set as the wire model's own names."""
    return {k.split(".", 1)[1]: v for k, v in values.items() if k.startswith("wire.")}


def characterise(values: dict) -> dict[str, float]:
    """The characterisation numbers at 140 MPa and the spring case of a parameter set."""
    from fmus.sma_wire.model import BIAS_SPRING
    from harness.analysis.characterisation import model_ramp, summary

    # the ramp starts from 0 mA, a cold wire: a set's standby current is not part of it
    params = {**wire_parameters(values), "max_substep": RAMP_SUBSTEP, "standby_current": 0.0}
    numbers = summary(model_ramp(params))
    spring = model_ramp({**params, **BIAS_SPRING}, peak=SPRING_CURRENT)
    numbers["spring: max strain (%)"] = float(spring["strain"].max())
    numbers["spring: min resistance (Ohm/m)"] = float(spring["resistance"].min())
    return numbers


def characterisation_holds(numbers: dict[str, float]) -> dict[str, bool]:
    return {k: abs(numbers[k] - v) <= tol for k, (v, tol) in CHARACTERISATION.items()}
