"""The report's "Not reproduced" list, derived from this run's results and the thesis's
values (harness/report/thesis.py), never written by hand: every run that failed, every
command step that did not settle (named, with what the run shows about why), every thesis
number outside its match band. Each entry links to the table that is its evidence."""

from dataclasses import dataclass, field

import numpy as np

from harness.analysis.metrics import StepMetrics
from harness.report import page, thesis
from harness.report.runs import BodeResult, LoopResult, RampResult

CURRENT = "controller.current_command"
LIMIT_TOLERANCE_MA = 0.5  # a current within this of its run's extreme is held at a limit


@dataclass(frozen=True)
class Finding:
    title: str
    anchor: str  # id of the evidence in the page
    details: list[str] = field(default_factory=list)


def _tail(t: np.ndarray, start: float, end: float) -> np.ndarray:
    """The steady-state window of a step (metrics: the last 20 %, at least 5 s)."""
    length = end - start
    return (t >= end - max(5.0, 0.2 * length)) & (t < end)


def _why(r: LoopResult, m: StepMetrics, end: float) -> str:
    """What the run shows about an unsettled step."""
    trace = r.trace
    if CURRENT in trace.columns:
        t = trace["time"].to_numpy()
        current = trace[CURRENT].to_numpy()
        held = current[_tail(t, m.start, end)]
        if held.size and np.ptp(held) <= LIMIT_TOLERANCE_MA:
            level = float(held.mean())
            if level > LIMIT_TOLERANCE_MA and abs(level - current.min()) <= LIMIT_TOLERANCE_MA:
                return (
                    f"the controller asks for less than its {level:.0f} mA current floor to the "
                    f"end of the step; at the floor the response stays "
                    f"{m.steady_state_error:.1f} % of the step off: the command is out of reach"
                )
            if abs(level - current.max()) <= LIMIT_TOLERANCE_MA:
                return (
                    f"the controller asks for more than its {level:.0f} mA limit to the end of "
                    f"the step; at the limit the response stays {m.steady_state_error:.1f} % of "
                    "the step off: the command is out of reach"
                )
    if not page.is_inner(m.signal) and r.run.feedback == "indirect":
        # the map's command changes one communication step after the strain command
        inner = [s for s in r.metrics if page.is_inner(s.signal) and 0 <= s.start - m.start < 1]
        if inner and inner[0].settled:
            return (
                "the inner loop settled on the map's command, so the strain error is the "
                "map's: on the branch the wire is on, that command gives another strain "
                f"({m.steady_state_error:.1f} % of the step off: hysteresis)"
            )
    if m.steady_state_error > 2.0:
        return f"it ends {m.steady_state_error:.1f} % of the step off, outside the 2 % band"
    return "it is still leaving the 2 % band at the end of the step (ringing or drifting)"


def _end(r: LoopResult, m: StepMetrics) -> float:
    later = sorted(s.start for s in r.metrics if s.signal == m.signal and s.start > m.start)
    if later:
        return later[0]
    return float(r.trace["time"].iloc[-1]) if len(r.trace) else m.start


def unsettled(loops: list[LoopResult]) -> list[Finding]:
    found = []
    for r in loops:
        if r.error is not None:
            found.append(
                Finding(
                    f"{r.run.key} ({r.run.plant}, {r.run.controller}): the run failed",
                    page.step_table_id(r.run.plant, r.run.feedback),
                    [r.error],
                )
            )
            continue
        bad = [m for m in r.metrics if not m.settled]
        if not bad:
            continue
        unit = page.UNITS[r.run.feedback]
        details = []
        for m in bad:
            inner = page.is_inner(m.signal)
            what = f"{m.signal}: " if r.run.feedback == "indirect" else ""
            to = f"{page.step_from(m):.4g} → {m.command:.4g}"
            details.append(
                f"{what}t = {m.start:g} s, {to}{'' if inner else ' ' + unit}: "
                + _why(r, m, _end(r, m))
            )
        anchor = page.step_table_id(
            r.run.plant, r.run.feedback, inner=all(page.is_inner(m.signal) for m in bad)
        )
        found.append(
            Finding(
                f"{r.run.key} ({r.run.plant}, {r.run.controller}): {len(bad)} of "
                f"{len(r.metrics)} steps"
                + (" (strain and inner loop)" if r.run.feedback == "indirect" else "")
                + " did not settle",
                anchor,
                details,
            )
        )
    return found


def _step_values(m: StepMetrics) -> dict[str, float | None]:
    """A step's metrics by the names of thesis.StepRow."""
    return {
        "sse": m.steady_state_error,
        "overshoot": m.overshoot,
        "rise95": m.rise_time,
        "settle2": m.settling_time,
    }


def table_9(loops: list[LoopResult]) -> list[Finding]:
    """Strain steps at 140 MPa whose metrics are outside the match band of Table 9."""
    found = []
    names = {"sse": "ss err", "overshoot": "overshoot", "rise95": "rise95", "settle2": "settle2"}
    for r in loops:
        if r.error is not None or r.run.plant != "140 MPa":
            continue
        details, compared = [], 0
        for m in r.metrics:
            row = page.thesis_row(r.run.loop, r.run.plant, m)
            if row is None:
                continue
            for name, value in _step_values(m).items():
                compared += 1
                if thesis.metric_matches(name, value, getattr(row, name)):
                    continue
                unit = "%" if name in ("sse", "overshoot") else "s"
                shown = "never" if value is None else f"{value:.{1 if unit == '%' else 2}f}"
                details.append(
                    f"{row.start:g} → {row.target:g} %: {names[name]} {shown} {unit} against "
                    f"{getattr(row, name):g} {unit}"
                )
        if details:
            found.append(
                Finding(
                    f"{r.run.loop} against {thesis.TABLE_9}: {len(details)} of {compared} "
                    "metrics outside the match band",
                    page.step_table_id(r.run.plant, r.run.feedback),
                    details,
                )
            )
    return found


def rankings(loops: list[LoopResult]) -> list[Finding]:
    """Table 9's order of the controllers by rise time, step by step: where the thesis
    measured one controller rising faster than another, does this run agree?"""
    runs_at = {
        r.run.loop: r
        for r in loops
        if r.error is None and r.run.plant == "140 MPa" and r.run.loop in thesis.STRAIN_EXPERIMENTS
    }
    details = []
    names = sorted(runs_at)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            for row_a, row_b in zip(
                thesis.STRAIN_EXPERIMENTS[a], thesis.STRAIN_EXPERIMENTS[b], strict=True
            ):
                if row_a.rise95 == row_b.rise95:
                    continue
                fast, slow = (a, b) if row_a.rise95 < row_b.rise95 else (b, a)
                ours = {}
                for loop in (fast, slow):
                    for m in runs_at[loop].metrics:
                        if page.thesis_row(loop, "140 MPa", m) in (row_a, row_b):
                            ours[loop] = m.rise_time
                if len(ours) < 2:
                    continue
                fast_ours, slow_ours = ours[fast], ours[slow]
                if fast_ours is not None and (slow_ours is None or fast_ours < slow_ours):
                    continue
                thesis_rise = {a: row_a.rise95, b: row_b.rise95}
                shown = {k: "never" if v is None else f"{v:.2f} s" for k, v in ours.items()}
                details.append(
                    f"{row_a.start:g} → {row_a.target:g} %: the thesis's {fast} rises faster "
                    f"than {slow} ({thesis_rise[fast]:g} against {thesis_rise[slow]:g} s); "
                    f"here {shown[fast]} against {shown[slow]}"
                )
    if not details:
        return []
    return [
        Finding(
            f"the order of the controllers' rise times in {thesis.TABLE_9}: "
            f"{len(details)} step(s) where this run disagrees",
            page.step_table_id("140 MPa", "strain"),
            details,
        )
    ]


def ramps(results: list[RampResult]) -> list[Finding]:
    found = []
    for r in results:
        details = []
        for key, value in thesis.RAMP_VALUES.get(r.label, {}).items():
            if key in r.summary and not value.matches(r.summary[key]):
                unit = value.unit
                details.append(
                    f"{key.removesuffix(f' ({unit})')}: {page.num(r.summary[key], unit)} against "
                    f"{value.shown()} (band {page.num(value.low, unit)} to "
                    f"{page.num(value.high, unit)}; {value.source})"
                )
        if details:
            found.append(
                Finding(
                    f"characterisation, {r.label}: {len(details)} thesis value(s) not matched",
                    page.ramp_id(r.label),
                    details,
                )
            )
    return found


def bode(result: BodeResult) -> list[Finding]:
    at = {p.frequency: p.magnitude["strain"] for p in result.points}
    value = at.get(thesis.BODE_FULL_CYCLE_HZ)
    if value is None or thesis.BODE_FULL_CYCLE.matches(value):
        return []
    return [
        Finding(
            f"Bode: strain {value:+.2f} dB at {thesis.BODE_FULL_CYCLE_HZ:g} Hz against the "
            f"thesis's {thesis.BODE_FULL_CYCLE.shown()}",
            page.slug("Bode analysis"),
        )
    ]


def compared(loops: list[LoopResult], results: list[RampResult]) -> tuple[int, int]:
    """(matched, compared) thesis values and step metrics of this run."""
    total = matched = 0
    for r in results:
        for key, value in thesis.RAMP_VALUES.get(r.label, {}).items():
            if key in r.summary:
                total += 1
                matched += value.matches(r.summary[key])
    for r in loops:
        for m in r.metrics if r.error is None else []:
            row = page.thesis_row(r.run.loop, r.run.plant, m)
            if row is None:
                continue
            for name, value in _step_values(m).items():
                total += 1
                matched += thesis.metric_matches(name, value, getattr(row, name))
    return matched, total


def html_list(findings: list[Finding]) -> str:
    if not findings:
        return "<p>Everything this run compares was reproduced.</p>"
    items = []
    for f in findings:
        details = "".join(f"<li>{page.esc(d)}</li>" for d in f.details)
        items.append(
            f'<li><a href="#{f.anchor}">{page.esc(f.title)}</a>'
            + (f"<ul>{details}</ul>" if details else "")
            + "</li>"
        )
    return "<ul>" + "".join(items) + "</ul>"
