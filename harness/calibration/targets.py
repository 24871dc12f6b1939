"""Calibration targets: step metrics (the layout of the thesis's Table 9) and measured time
series (a DAQ export), each turned into weighted, dimensionless residuals.

Step-metric CSV: columns `loop, step, metric, value` and optionally `weight`. `step` is the
1-based index of the command step or its text "a -> b" (the command before and after, in the
loop's units: "0 -> 1.5", "2.5 -> 1"); `metric` is one of `ss_err`, `overshoot` (% of the
step), `rise`, `settle` (s), with the aliases of the thesis (`sse`, `rise95`, `settle2`).
Residuals: times on a log scale, `ln(sim / target) / ln(1.3)` (1 at +-30 %), a step that
never rises or settles counting as the step's whole length; percentages as
`(sim - target) / 10` (1 at 10 points). Both scales are the acceptance lines of issue 17.

Time-series CSV: a `time` column (s) and one column per signal named `component.variable`
as the loop records it (`wire.strain`, `daq.strain`, `load.current`). The simulated signal is
interpolated at the measured times; the residual of each sample is (sim - measured) / the
measured signal's range, divided by sqrt(samples) so that one series weighs as one row.
"""

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

METRICS = {
    "ss_err": "ss_err",
    "sse": "ss_err",
    "overshoot": "overshoot",
    "rise": "rise",
    "rise95": "rise",
    "settle": "settle",
    "settle2": "settle",
}
TIMES = ("rise", "settle")
TIME_TOLERANCE = math.log(1.3)  # a time 30 % off is one unit of residual
PERCENT_TOLERANCE = 10.0  # percentage points


class TargetError(ValueError):
    """A bad target file; the message names the file, line and value at fault."""


@dataclass(frozen=True)
class MetricTarget:
    loop: str
    step: int  # 1-based
    metric: str  # ss_err / overshoot / rise / settle
    value: float
    weight: float = 1.0
    label: str = ""  # the step as written in the file

    def column(self, signal: str) -> str:
        return f"{signal}{self.step}_{self.metric}"

    def residual(self, simulated: float, step_length: float) -> float:
        if self.metric in TIMES:
            sim = step_length if simulated is None or not math.isfinite(simulated) else simulated
            return self.weight * math.log(max(sim, 1e-3) / self.value) / TIME_TOLERANCE
        return self.weight * (simulated - self.value) / PERCENT_TOLERANCE


@dataclass(frozen=True)
class SeriesTarget:
    loop: str
    path: Path
    table: pd.DataFrame
    weight: float = 1.0

    @property
    def signals(self) -> list[str]:
        return [c for c in self.table.columns if c != "time"]

    def residuals(self, result: pd.DataFrame) -> np.ndarray:
        time = self.table["time"].to_numpy()
        parts = []
        for name in self.signals:
            if name not in result.columns:
                raise TargetError(f"{self.path}: the loop {self.loop} records no {name}")
            measured = self.table[name].to_numpy()
            simulated = np.interp(time, result["time"].to_numpy(), result[name].to_numpy())
            scale = float(np.ptp(measured)) or 1.0
            parts.append((simulated - measured) / scale / math.sqrt(len(time)))
        return self.weight * np.concatenate(parts)


def _step_index(text: str, steps: list[tuple[float, float]], where: str) -> int:
    text = text.strip().replace("→", "->").replace("%", "").strip()
    if text.isdigit():
        index = int(text)
        if not 1 <= index <= len(steps):
            raise TargetError(f"{where}: step {index} is not 1..{len(steps)}")
        return index
    before, sep, after = text.partition("->")
    try:
        if not sep:
            raise ValueError
        pair = (float(before), float(after))
    except ValueError:
        raise TargetError(
            f"{where}: step {text!r} is neither an index nor 'a -> b' with two numbers"
        ) from None
    for k, (a, b) in enumerate(steps, start=1):
        if math.isclose(a, pair[0], abs_tol=1e-9) and math.isclose(b, pair[1], abs_tol=1e-9):
            return k
    raise TargetError(f"{where}: the loop has no step {text!r} (its steps: {steps})")


def read_metrics(path: Path | str, steps_of_loop, only=None) -> list[MetricTarget]:
    """Targets of a step-metric CSV; `steps_of_loop(name)` gives a loop's command steps;
    rows of loops not in `only` (if given) are skipped."""
    path = Path(path)
    if not path.is_file():
        raise TargetError(f"{path}: no such target file")
    try:
        table = pd.read_csv(path, dtype=str, keep_default_na=False, comment="#")
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise TargetError(f"{path}: not a CSV table ({' '.join(str(exc).split())})") from None
    table.columns = [c.strip().lower() for c in table.columns]
    missing = {"loop", "step", "metric", "value"} - set(table.columns)
    if missing:
        raise TargetError(f"{path}: missing column(s) {', '.join(sorted(missing))}")
    targets = []
    for line, row in enumerate(table.to_dict("records"), start=2):
        where = f"{path}: line {line}"
        loop = row["loop"].strip()
        if only is not None and loop not in only:
            continue
        metric = METRICS.get(row["metric"].strip().lower())
        if metric is None:
            raise TargetError(f"{where}: metric {row['metric']!r} is not one of {sorted(METRICS)}")
        try:
            value = float(row["value"])
            weight = float(row.get("weight") or 1.0)
        except ValueError:
            raise TargetError(f"{where}: value {row['value']!r} is not a number") from None
        if not math.isfinite(value) or (metric in TIMES and value <= 0.0) or weight < 0.0:
            raise TargetError(f"{where}: value {value} / weight {weight} out of range")
        step = _step_index(row["step"], steps_of_loop(loop), where)
        targets.append(MetricTarget(loop, step, metric, value, weight, row["step"].strip()))
    if not targets:
        raise TargetError(f"{path}: no target rows")
    return targets


def read_series(loop: str, path: Path | str, weight: float = 1.0) -> SeriesTarget:
    path = Path(path)
    if not path.is_file():
        raise TargetError(f"{path}: no such time-series file")
    try:
        table = pd.read_csv(path, comment="#")
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise TargetError(f"{path}: not a CSV table ({' '.join(str(exc).split())})") from None
    if "time" not in table.columns or len(table.columns) < 2:
        raise TargetError(f"{path}: needs a 'time' column and at least one signal column")
    for name in table.columns:
        if name != "time" and "." not in name:
            raise TargetError(f"{path}: column {name!r} must be named component.variable")
        if not np.issubdtype(table[name].dtype, np.number) or not np.isfinite(table[name]).all():
            raise TargetError(f"{path}: column {name!r} holds non-numbers")
    return SeriesTarget(loop, path, table, weight)
