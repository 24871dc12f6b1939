"""One summary row per run: the step metrics of spec 6 (harness.analysis.metrics) folded into a few
columns, plus the scalars a designer compares points by: peak current, the electrical
energy into the wire(s), and the largest strain error once each step has had time to settle.
"""

import inspect
import itertools
import math

import numpy as np
import pandas as pd

from fmus.sma_wire.model import DEFAULTS as WIRE
from harness.analysis.metrics import loop_metrics, pairs, step_metrics

#: The steady-state window of harness.analysis.metrics: the last `tail` of each step, at least 5 s
#: (read from its signature, so both mean the same window).
_TAIL = inspect.signature(step_metrics).parameters["tail"].default
_MIN_TAIL_S = 5.0

AGGREGATES = (
    "steps",
    "unsettled",
    "max_ss_err",
    "max_overshoot",
    "max_rise",
    "max_settle",
    "max_current",
    "energy",
    "max_strain_error",
)
UNITS = {
    "max_ss_err": "% of step",
    "max_overshoot": "% of step",
    "max_rise": "s",
    "max_settle": "s",
    "max_current": "mA",
    "energy": "J",
    "max_strain_error": "% strain",
}


def _label(text: str) -> str:
    return text.replace(" (indirect)", "").replace(" (inner loop)", "_inner")


def _nan(value) -> float:
    return math.nan if value is None else float(value)


def _current(result: pd.DataFrame) -> np.ndarray | None:
    for column in ("wire.current", "load.current"):
        if column in result.columns:
            return result[column].to_numpy()
    return None


def _n_parallel(result: pd.DataFrame) -> float:
    return float(
        result.attrs.get("parameters", {}).get("wire", {}).get("n_parallel", WIRE["n_parallel"])
    )


def max_strain_error(result: pd.DataFrame) -> float:
    """Largest |strain command - true wire strain| (% strain) over the steady-state window of
    each command step; NaN for a loop whose command is not a strain. A last step shorter than
    the window's 5 s minimum (the stop time landed on or just after a command change) is
    left out: its samples measure the response still moving, not a steady-state error."""
    found = [p for p in pairs(result) if p[2].startswith("strain")]
    if not found or "wire.strain" not in result.columns:
        return math.nan
    command = result[found[0][0]].to_numpy()
    strain = result["wire.strain"].to_numpy()
    dt = float(result["time"].iloc[1] - result["time"].iloc[0])
    changes = [0, *np.flatnonzero(np.diff(command) != 0.0) + 1, len(command)]
    worst = math.nan
    n_min = round(_MIN_TAIL_S / dt)
    for a, b in itertools.pairwise(changes):
        if b == len(command) and a > 0 and b - a < n_min:
            continue  # a step the stop time cut before its steady state: nothing to judge
        n_tail = min(b - a, max(n_min, int(_TAIL * (b - a))))
        error = float(np.max(np.abs(command[b - n_tail : b] - strain[b - n_tail : b])))
        worst = error if math.isnan(worst) else max(worst, error)
    return worst


def summary_row(result: pd.DataFrame) -> dict:
    """Aggregates (over the loop's main command), scalars, and every step's metrics in
    columns named `<signal><n>_<metric>` (n from 1; `_t` is the step's start)."""
    metrics = loop_metrics(result)
    main = pairs(result)[0][2] if pairs(result) else None
    mine = [m for m in metrics if m.signal == main]
    row: dict = {
        "steps": len(mine),
        "unsettled": sum(not m.settled for m in mine),
        "max_ss_err": max((m.steady_state_error for m in mine), default=math.nan),
        "max_overshoot": max((m.overshoot for m in mine), default=math.nan),
        "max_rise": (
            max((_nan(m.rise_time) for m in mine), default=math.nan)
            if all(m.rise_time is not None for m in mine)
            else math.nan
        ),
        "max_settle": (
            max((m.settling_time for m in mine), default=math.nan)
            if all(m.settled for m in mine)
            else math.nan
        ),
    }
    current = _current(result)
    row["max_current"] = float(np.max(np.abs(current))) if current is not None else math.nan
    if current is not None and "wire.voltage" in result.columns:
        dt = np.diff(result["time"].to_numpy())
        power = result["wire.voltage"].to_numpy()[1:] * current[1:] * 1e-3  # W, held per step
        row["energy"] = float(np.sum(np.abs(power) * dt)) * _n_parallel(result)
    else:
        row["energy"] = math.nan
    row["max_strain_error"] = max_strain_error(result)
    counters: dict[str, int] = {}
    for m in metrics:
        label = _label(m.signal)
        counters[label] = counters.get(label, 0) + 1
        prefix = f"{label}{counters[label]}"
        row[f"{prefix}_t"] = m.start
        row[f"{prefix}_ss_err"] = m.steady_state_error
        row[f"{prefix}_overshoot"] = m.overshoot
        row[f"{prefix}_rise"] = _nan(m.rise_time)
        row[f"{prefix}_settle"] = _nan(m.settling_time)
    return row
