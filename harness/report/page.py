"""The report's HTML: one self-contained page (inline CSS, images as files next to it), the
tables in the layout of the thesis's comparison tables: per plant and feedback variable,
one row per controller, one column group per command step with steady-state error,
overshoot, 95 % rise time and 2 % settling time."""

import html
import os
from pathlib import Path

from ..metrics import StepMetrics
from .plan import ACTUATOR, PLANTS
from .runs import BodeResult, LoopResult, RampResult

CSS = """
body { font-family: sans-serif; max-width: 1400px; margin: 1em auto; padding: 0 1em; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.85em; }
th, td { border: 1px solid #bbb; padding: 2px 6px; text-align: right; }
th { background: #eee; } td.label { text-align: left; }
td.bad { background: #fde2e2; } td.good { background: #e3f5e1; }
img { max-width: 100%; border: 1px solid #ddd; margin: 0.3em 0; }
figure { margin: 0 0 1.2em; } figcaption { font-size: 0.9em; color: #333; }
code { background: #f4f4f4; padding: 0 3px; }
"""
METRIC_HEADS = ("ss err %", "overshoot %", "rise95 s", "settle2 s")
PLANT_ORDER = (*PLANTS, ACTUATOR)
FEEDBACK_ORDER = ("strain", "resistance", "power", "indirect")


def esc(text: object) -> str:
    return html.escape(str(text))


def image(png: Path, page_dir: Path, caption: str) -> str:
    src = os.path.relpath(png, page_dir).replace(os.sep, "/")
    return (
        f'<figure><img src="{esc(src)}" alt="{esc(caption)}">'
        f"<figcaption>{esc(caption)}</figcaption></figure>"
    )


def table(head: list[str], rows: list[list[str]], raw: bool = False) -> str:
    """A plain table; cells are escaped unless `raw` (then they are <td> markup already)."""
    out = ["<table><tr>", *(f"<th>{esc(h)}</th>" for h in head), "</tr>"]
    for row in rows:
        cells = row if raw else [f"<td>{esc(c)}</td>" for c in row]
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</table>")
    return "".join(out)


def _cells(m: StepMetrics | None) -> list[str]:
    if m is None:
        return ['<td class="bad" colspan="4">step not in this run</td>']
    rise = f"{m.rise_time:.2f}" if m.rise_time is not None else "not reached"
    if m.settling_time is None:
        settle = '<td class="bad">not settled</td>'
    else:
        settle = f'<td class="good">{m.settling_time:.2f}</td>'
    return [
        f"<td>{m.steady_state_error:.2f}</td>",
        f"<td>{m.overshoot:.1f}</td>",
        f"<td>{esc(rise)}</td>",
        settle,
    ]


def _inner(signal: str) -> bool:
    return signal.endswith("(inner loop)")


def step_table(results: list[LoopResult], inner: bool = False) -> str:
    """Rows: controller (and signal); column groups: command steps. Indirect loops have two
    signals, the strain and the inner loop's, each with its own steps: `inner` picks one."""
    rows: list[tuple[str, dict[float, StepMetrics]]] = []
    steps: dict[float, StepMetrics] = {}
    failed: list[LoopResult] = []
    for r in results:
        if r.error is not None:
            failed.append(r)
            continue
        signals = [s for s in dict.fromkeys(m.signal for m in r.metrics) if _inner(s) == inner]
        for signal in signals:
            label = (
                r.run.controller if signal == r.run.feedback else f"{r.run.controller}: {signal}"
            )
            by_start = {m.start: m for m in r.metrics if m.signal == signal}
            rows.append((label, by_start))
            for start, m in by_start.items():
                steps.setdefault(start, m)
    starts = sorted(steps)
    head1 = '<tr><th rowspan="2">controller</th>' + "".join(
        f'<th colspan="4">t = {t:g} s: to {steps[t].command:g} ({steps[t].step:+g})</th>'
        for t in starts
    )
    head2 = "<tr>" + "".join(f"<th>{h}</th>" for _ in starts for h in METRIC_HEADS) + "</tr>"
    body = [
        f'<tr><td class="label">{esc(label)}</td>'
        + "".join(c for t in starts for c in _cells(by_start.get(t)))
        + "</tr>"
        for label, by_start in rows
    ]
    body += [
        f'<tr><td class="label">{esc(r.run.controller)}</td><td class="bad" '
        f'colspan="{max(4 * len(starts), 1)}">run failed: {esc(r.error)}</td></tr>'
        for r in failed
    ]
    return "<table>" + head1 + "</tr>" + head2 + "".join(body) + "</table>"


def step_tables(results: list[LoopResult]) -> str:
    parts = []
    for plant in PLANT_ORDER:
        for feedback in FEEDBACK_ORDER:
            group = [r for r in results if r.run.plant == plant and r.run.feedback == feedback]
            if not group:
                continue
            if feedback == "indirect":
                parts.append(f"<h4>{esc(plant)}: strain by indirect control</h4>")
                parts.append(step_table(group) + "<p>Their inner loops:</p>")
                parts.append(step_table(group, inner=True))
            else:
                parts.append(f"<h4>{esc(plant)}: {esc(feedback)} feedback</h4>{step_table(group)}")
    return "".join(parts)


def ramp_table(ramps: list[RampResult]) -> str:
    keys = list(dict.fromkeys(k for r in ramps for k in r.summary))
    rows = [
        [k, *(f"{r.summary[k]:.3f}" if k in r.summary else "not measured" for r in ramps)]
        for k in keys
    ]
    return table(["quantity", *(f"{r.label} ({r.source})" for r in ramps)], rows)


def bode_table(b: BodeResult) -> str:
    names = list(b.points[0].magnitude) if b.points else []
    head = ["f (Hz)", *(f"{n} {q}" for n in names for q in ("dB", "phase deg"))]
    rows = [
        [f"{p.frequency:g}", *(f"{v:.2f}" for n in names for v in (p.magnitude[n], p.phase[n]))]
        for p in b.points
    ]
    return table(head, rows)


def parameters_table(meta: dict) -> str:
    rows = [
        [f"{component}.{name}", repr(value)]
        for component, values in meta.get("parameters", {}).items()
        for name, value in values.items()
    ]
    return table(["parameter", "value"], rows)


def document(title: str, sections: list[tuple[str, str]]) -> str:
    body = "".join(f'<h2 id="{esc(k)}">{esc(k)}</h2>{v}' for k, v in sections)
    toc = "".join(f'<li><a href="#{esc(k)}">{esc(k)}</a></li>' for k, _ in sections)
    return (
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{esc(title)}'
        f"</title><style>{CSS}</style></head><body><h1>{esc(title)}</h1><ul>{toc}</ul>"
        f"{body}</body></html>\n"
    )
