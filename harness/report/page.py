"""The report's HTML: one self-contained page (inline CSS, images as files next to it) that
reads on a phone (viewport meta, tables in horizontally scrollable wrappers, figures linking
to their full-size PNG), with valid unique ids, h1 > h2 > h3 headings, a caption on every
table and numbers rounded to what they resolve.

The per-step tables follow the thesis's comparison tables: per plant and feedback variable,
one row per controller, one column group per command step with steady-state error,
overshoot, 95 % rise time and 2 % settling time (defined in the `metrics` section); where
the thesis measured the same step (Table 9), its row stands under ours."""

import html
import os
import re
from pathlib import Path

from harness.analysis.metrics import StepMetrics
from harness.report import thesis
from harness.report.plan import ACTUATOR, PLANTS
from harness.report.runs import BodeResult, LoopResult, RampResult

CSS = """
html { -webkit-text-size-adjust: 100%; }
body { font-family: sans-serif; max-width: 1400px; margin: 1em auto; padding: 0 0.8em;
       line-height: 1.4; overflow-wrap: anywhere; }
.scroll { overflow-x: auto; max-width: 100%; margin: 0.5em 0 1.5em; }
table { border-collapse: collapse; font-size: 0.85em; }
caption { text-align: left; font-size: 0.95em; padding: 0.2em 0; caption-side: top; }
th, td { border: 1px solid #bbb; padding: 2px 6px; text-align: right; overflow-wrap: normal; }
th { background: #eee; } td.label, td:first-child { text-align: left; }
td.bad { background: #fde2e2; } td.good { background: #e3f5e1; }
td.off { background: #fff0c2; } tr.thesis td { font-style: italic; color: #333; }
img { max-width: 100%; height: auto; border: 1px solid #ddd; margin: 0.3em 0; }
figure { margin: 0 0 1.2em; } figcaption { font-size: 0.9em; color: #333; }
code { background: #f4f4f4; padding: 0 3px; }
li { margin: 0.2em 0; }
"""
METRICS_ID = "metrics-and-units"  # slug of its section title
METRIC_HEADS = ("ss err (%)", "overshoot (%)", "rise95 (s)", "settle2 (s)")
#: The metrics' definitions (harness/analysis/metrics.py), shown once and linked from each table.
GLOSSARY = (
    (
        "ss err (%)",
        "steady-state error: mean of the response over the last 20 % of the step "
        "(at least 5 s) minus the command, in % of the step (the command's change)",
    ),
    ("overshoot (%)", "largest excursion of the response beyond the command, in % of the step"),
    (
        "rise95 (s)",
        "time from the command change until the response first covers 95 % of the "
        'step (interpolated between samples); "not reached" if it never does',
    ),
    (
        "settle2 (s)",
        "time after which the response (0.5 s moving average) stays within 2 % of "
        'the step around the command to the end of the step; "not settled" if it leaves that '
        "band again or never enters it",
    ),
    (
        "noise (%)",
        "standard deviation of the DAQ's reading minus the plant's own output over "
        "the steady-state window, in % of the step",
    ),
    (
        "response",
        "the plant's own output (wire.strain / .resistance / .power; on the actuator "
        "the end-effector's mechanism.strain), not the DAQ's reading the controller saw",
    ),
)
PLANT_ORDER = (*PLANTS, ACTUATOR)
FEEDBACK_ORDER = ("strain", "resistance", "power", "indirect")
UNITS = {"strain": "%", "resistance": "Ohm/m", "power": "W/m", "indirect": "%"}
#: Decimals per unit: what the quantity resolves, not what the float holds.
DECIMALS = {"mA": 0, "%": 2, "Ohm/m": 2, "W/m": 2, "mm": 2, "s": 2, "dB": 2, "deg": 1}


def esc(text: object) -> str:
    return html.escape(str(text))


def slug(text: str) -> str:
    """An id from a title: lower case letters, digits and hyphens only."""
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "section"


def num(value: float, unit: str) -> str:
    """A value rounded for its unit, with the unit."""
    return f"{value:.{DECIMALS.get(unit, 3)}f} {unit}".rstrip()


def short(value: float) -> str:
    """A parameter or command value to 6 significant digits (no float noise)."""
    if isinstance(value, bool) or not isinstance(value, float):
        return str(value)
    return f"{value:.6g}"


def heading(level: int, title: str, anchor: str | None = None) -> str:
    return f'<h{level} id="{anchor or slug(title)}">{esc(title)}</h{level}>'


def image(png: Path, page_dir: Path, caption: str) -> str:
    """A figure that links to its full-size PNG (the page scales it to the screen)."""
    src = esc(os.path.relpath(png, page_dir).replace(os.sep, "/"))
    return (
        f'<figure><a href="{src}"><img src="{src}" alt="{esc(caption)}"></a>'
        f'<figcaption>{esc(caption)} (<a href="{src}">full size</a>)</figcaption></figure>'
    )


def table(head: list[str], rows: list[list[str]], caption: str, raw: bool = False) -> str:
    """A captioned table in a horizontally scrollable wrapper; cells are escaped unless
    `raw` (then rows are <td> markup already); the caption is markup."""
    out = [f'<div class="scroll"><table><caption>{caption}</caption><tr>']
    out += [f"<th>{esc(h)}</th>" for h in head]
    out.append("</tr>")
    for row in rows:
        cells = row if raw else [f"<td>{esc(c)}</td>" for c in row]
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</table></div>")
    return "".join(out)


def glossary() -> str:
    items = "".join(f"<dt><b>{esc(k)}</b></dt><dd>{esc(v)}</dd>" for k, v in GLOSSARY)
    return (
        "<p>Per-step metrics (thesis command profiles), each relative to the step, the "
        "change of the command:</p>"
        f"<dl>{items}</dl><p>Units: current mA, strain %, resistance and power per metre of "
        "wire (Ohm/m, W/m), displacement mm, time s.</p>"
    )


def _see_metrics() -> str:
    return f'(<a href="#{METRICS_ID}">metrics</a>)'


def _cells(m: StepMetrics | None, row: thesis.StepRow | None) -> list[str]:
    if m is None:
        return ['<td class="bad" colspan="4">step not in this run</td>']
    rise = f"{m.rise_time:.2f}" if m.rise_time is not None else "not reached"
    values = [
        ("sse", m.steady_state_error, f"{m.steady_state_error:.2f}"),
        ("overshoot", m.overshoot, f"{m.overshoot:.1f}"),
        ("rise95", m.rise_time, rise),
    ]
    cells = []
    for name, value, text in values:
        off = row is not None and not thesis.metric_matches(name, value, getattr(row, name))
        cells.append(f'<td class="off">{esc(text)}</td>' if off else f"<td>{esc(text)}</td>")
    if m.settling_time is None:
        cells.append('<td class="bad">not settled</td>')
    else:
        off = row is not None and not thesis.metric_matches("settle2", m.settling_time, row.settle2)
        cells.append(f'<td class="{"off" if off else "good"}">{m.settling_time:.2f}</td>')
    return cells


def _thesis_cells(row: thesis.StepRow | None) -> list[str]:
    if row is None:
        return ['<td colspan="4">not measured</td>']
    note = f" ({row.note})" if row.note else ""
    return [
        f"<td>{row.sse:g}</td>",
        f"<td>{row.overshoot:g}</td>",
        f"<td>{row.rise95:g}</td>",
        f"<td>{row.settle2:g}{esc(note)}</td>",
    ]


def is_inner(signal: str) -> bool:
    return signal.endswith("(inner loop)")


def step_from(m: StepMetrics) -> float:
    return m.command - m.step


def thesis_row(loop: str, plant: str, m: StepMetrics) -> thesis.StepRow | None:
    """The thesis's measurement of the same step of the same controller, if it has one."""
    if plant != "140 MPa":
        return None
    for row in thesis.STRAIN_EXPERIMENTS.get(loop, ()):
        if abs(row.start - step_from(m)) < 1e-6 and abs(row.target - m.command) < 1e-6:
            return row
    return None


def step_table_id(plant: str, feedback: str, inner: bool = False) -> str:
    return slug(f"steps {plant} {feedback}{' inner' if inner else ''}")


def step_table(
    results: list[LoopResult], inner: bool = False, caption: str = "", unit: str = ""
) -> str:
    """Rows: controller (and signal), with the thesis's measured row under it where it has
    one; column groups: command steps. Indirect loops have two signals, the strain and the
    inner loop's, each with its own steps: `inner` picks one."""
    rows: list[tuple[LoopResult, str, dict[float, StepMetrics]]] = []
    steps: dict[float, StepMetrics] = {}
    failed: list[LoopResult] = []
    for r in results:
        if r.error is not None:
            failed.append(r)
            continue
        signals = [s for s in dict.fromkeys(m.signal for m in r.metrics) if is_inner(s) == inner]
        for signal in signals:
            label = (
                r.run.controller if signal == r.run.feedback else f"{r.run.controller}: {signal}"
            )
            by_start = {m.start: m for m in r.metrics if m.signal == signal}
            rows.append((r, label, by_start))
            for start, m in by_start.items():
                steps.setdefault(start, m)
    starts = sorted(steps)
    suffix = f" {unit}" if unit else ""
    head1 = '<tr><th rowspan="2">controller</th>' + "".join(
        f'<th colspan="4">t = {t:g} s: {step_from(steps[t]):.4g} → {steps[t].command:.4g}'
        f"{esc(suffix)}</th>"
        for t in starts
    )
    head2 = "<tr>" + "".join(f"<th>{esc(h)}</th>" for _ in starts for h in METRIC_HEADS) + "</tr>"
    body = []
    for r, label, by_start in rows:
        matched = {t: thesis_row(r.run.loop, r.run.plant, m) for t, m in by_start.items()}
        body.append(
            f'<tr><td class="label">{esc(label)}</td>'
            + "".join(c for t in starts for c in _cells(by_start.get(t), matched.get(t)))
            + "</tr>"
        )
        if any(matched.values()):
            body.append(
                f'<tr class="thesis"><td class="label">{esc(label)}: {esc(thesis.TABLE_9)}'
                "</td>"
                + "".join(c for t in starts for c in _thesis_cells(matched.get(t)))
                + "</tr>"
            )
    body += [
        f'<tr><td class="label">{esc(r.run.controller)}</td><td class="bad" '
        f'colspan="{max(4 * len(starts), 1)}">run failed: {esc(r.error)}</td></tr>'
        for r in failed
    ]
    caption = (caption or "Per-step metrics") + f" {_see_metrics()}"
    return (
        f'<div class="scroll"><table><caption>{caption}</caption>'
        + head1
        + "</tr>"
        + head2
        + "".join(body)
        + "</table></div>"
    )


def step_tables(results: list[LoopResult]) -> str:
    parts = [
        "<p>Green: settled; red: not settled; yellow: outside the match band of the "
        "thesis's measured value in the italic row under it (steady-state error and "
        f"overshoot within {thesis.SSE_BAND:g} / {thesis.OVERSHOOT_BAND:g} percentage "
        f"points, times within a factor of {thesis.TIME_FACTOR:g}).</p>"
    ]
    for plant in PLANT_ORDER:
        for feedback in FEEDBACK_ORDER:
            group = [r for r in results if r.run.plant == plant and r.run.feedback == feedback]
            if not group:
                continue
            unit = UNITS[feedback]
            if feedback == "indirect":
                title = f"{plant}: strain by indirect control"
                parts.append(heading(3, title, step_table_id(plant, feedback)))
                parts.append(
                    step_table(group, caption=f"{esc(title)}: the strain ({unit})", unit=unit)
                )
                parts.append(
                    f'<p id="{step_table_id(plant, feedback, True)}">Their inner loops, '
                    "following the map's resistance or power command:</p>"
                )
                for r in group:  # one table each: the inner commands differ per loop
                    inner_unit = "Ohm/m" if "resistance" in r.run.loop else "W/m"
                    parts.append(
                        step_table(
                            [r],
                            inner=True,
                            caption=f"{esc(title)}: the inner loop of {esc(r.run.controller)} "
                            f"({inner_unit})",
                            unit=inner_unit,
                        )
                    )
            else:
                title = f"{plant}: {feedback} feedback"
                parts.append(heading(3, title, step_table_id(plant, feedback)))
                parts.append(
                    step_table(group, caption=f"{esc(title)}, command in {unit}", unit=unit)
                )
    return "".join(parts)


def _unit_of(quantity: str) -> str:
    found = re.search(r"\(([^()]*)\)\s*$", quantity)
    return found.group(1) if found else ""


def ramp_id(label: str) -> str:
    return slug(f"ramp {label}")


def ramp_table(r: RampResult) -> str:
    """One ramp's numbers beside the thesis's, where it gives them."""
    values = thesis.RAMP_VALUES.get(r.label, {})
    rows = []
    for key, ours in r.summary.items():
        unit = _unit_of(key)
        name = key.removesuffix(f" ({unit})") if unit else key
        t = values.get(key)
        if t is None:
            rows.append(
                [
                    f'<td class="label">{esc(name)}</td>',
                    f"<td>{num(ours, unit)}</td>",
                    '<td colspan="3">-</td>',
                ]
            )
            continue
        verdict = "good" if t.matches(ours) else "off"
        rows.append(
            [
                f'<td class="label">{esc(name)}</td>',
                f'<td class="{verdict}">{num(ours, unit)}</td>',
                f"<td>{esc(t.shown())}</td>",
                f"<td>{num(t.low, unit)} to {num(t.high, unit)}</td>",
                f'<td class="label">{esc(t.source)}</td>',
            ]
        )
    caption = (
        f"{esc(r.label)}: {esc(r.source)}. Green: within the match band of the thesis value; "
        "yellow: outside it."
    )
    return table(["quantity", "this run", "thesis", "match band", "source"], rows, caption, True)


def bode_table(b: BodeResult) -> str:
    names = list(b.points[0].magnitude) if b.points else []
    head = ["f (Hz)", *(f"{n} {q}" for n in names for q in ("(dB)", "phase (deg)"))]
    rows = [
        [f"{p.frequency:g}", *(f"{v:.2f}" for n in names for v in (p.magnitude[n], p.phase[n]))]
        for p in b.points
    ]
    caption = (
        "Wire model under 305 + 305 sin(2πft) mA: magnitude 20 log10(swing / full swing), "
        "phase f (t_peak(y) - t_peak(i)) 360° (positive: a lag)"
    )
    return table(head, rows, esc(caption))


def parameters_table(meta: dict, units: dict[str, str], caption: str) -> str:
    rows = [
        [f"{component}.{name}", short(value), units.get(f"{component}.{name}") or "-"]
        for component, values in meta.get("parameters", {}).items()
        for name, value in values.items()
    ]
    return table(["parameter", "value", "unit"], rows, caption)


def document(title: str, sections: list[tuple[str, str]], intro: str = "") -> str:
    """The page: title, table of contents, sections as h2 (their bodies use h3 and below).
    Refuses duplicate ids (a table of contents link must land on one heading)."""
    body = "".join(f"{heading(2, k)}{v}" for k, v in sections)
    toc = "".join(f'<li><a href="#{slug(k)}">{esc(k)}</a></li>' for k, _ in sections)
    ids = re.findall(r'\sid="([^"]*)"', body)
    duplicates = sorted({i for i in ids if ids.count(i) > 1})
    if duplicates:
        raise ValueError(f"report page: duplicate ids {duplicates}")
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        '<link rel="icon" href="data:,">'  # no favicon request: a 404 in every console
        f"<title>{esc(title)}</title><style>{CSS}</style></head><body>"
        f'<h1>{esc(title)}</h1>{intro}<nav aria-label="contents"><ul>{toc}</ul></nav>'
        f"{body}</body></html>\n"
    )
