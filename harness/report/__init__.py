"""`sma-cosim report`: run the whole catalogue and write the reproduction report of the thesis
(an HTML page and its PNGs): characterisation, step responses of every feedback x controller,
load validation, indirect strain control, the actuator, the Bode analysis, per-step tables in
the thesis's layout, and the model, parameter sets and tool versions used.

Everything is recomputed from the FMUs on each run, so the report follows the models; `quick`
runs a subset with faster ramps (for the test).
"""

import contextlib
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path

from fmus.sma_wire.model import DEFAULTS as WIRE

from .. import ssv
from ..actuator import (
    THESIS_ACTUATOR,
    THESIS_CURRENT_LIMIT_MA,
    THESIS_MAX_DISPLACEMENT_MM,
    THESIS_MAX_STRAIN_PCT,
)
from ..atomic import write_text
from ..catalogue import PARAMETERS
from . import figures, page, plan, runs

#: Acceptance of the actuator characterisation (issue 9): 12.1 mm within 0.5 mm.
DISPLACEMENT_TOLERANCE_MM = 0.5
BODE_SLOW_HZ, BODE_FAST_HZ = 0.05, 1.0  # issue 9: within 3 dB at 0.05 Hz, < -6 dB by 1 Hz
TOOLS = ("sma-cosim", "fmpy", "pythonfmu", "numpy", "scipy", "pandas", "matplotlib", "lxml")


def _versions(meta: dict) -> dict[str, str]:
    found = {"python": meta.get("versions", {}).get("python", "?")}
    for name in TOOLS:
        with contextlib.suppress(Exception):
            found[name] = version(name)
    with contextlib.suppress(Exception):
        found["git commit"] = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
            cwd=Path(__file__).resolve().parent,
        ).stdout.strip()
    return found


@dataclass(frozen=True)
class Report:
    page: Path  # index.html
    failed: list[str]  # keys of the runs that failed (listed in the page)


def _figures(results: list[runs.LoopResult], out: Path, kinds: set[str]) -> str:
    return "".join(
        page.image(r.png, out, f"{r.run.plant}, {r.run.controller}: {r.meta.get('system', '')}")
        for r in results
        if r.png is not None and r.run.feedback in kinds
    )


def _summary(loops, ramps, bode_result, wall: float) -> str:
    actuator = next((r for r in ramps if r.label == plan.ACTUATOR), None)
    rows = []
    if actuator is not None:
        d = actuator.summary["max displacement, true (mm)"]
        ok = abs(d - THESIS_MAX_DISPLACEMENT_MM) <= DISPLACEMENT_TOLERANCE_MM
        rows.append(
            [
                f"actuator max displacement at {THESIS_CURRENT_LIMIT_MA:g} mA",
                f"{d:.2f} mm ({100 * d / THESIS_ACTUATOR.length_mm:.2f} %), "
                f"LVDT {actuator.summary['max displacement, LVDT (mm)']:.2f} mm; wires "
                f"{actuator.summary['max wire contraction (mm)']:.2f} mm less "
                f"{100 * THESIS_ACTUATOR.stroke_loss:.1f} % bending losses (calibrated)",
                f"{THESIS_MAX_DISPLACEMENT_MM:g} mm ({THESIS_MAX_STRAIN_PCT:g} %)",
                "within 0.5 mm" if ok else "NOT within 0.5 mm",
            ]
        )
    for r in loops:
        if r.run.plant == plan.ACTUATOR and r.run.feedback == "strain":
            settled = sum(m.settled for m in r.metrics)
            rows.append(
                [
                    f"actuator strain {r.run.controller}: steps settled (2 %)",
                    f"{settled} of {len(r.metrics)}" if r.error is None else "run failed",
                    "settles on every step (issue 9)",
                    "yes" if r.error is None and settled == len(r.metrics) else "no",
                ]
            )
    by_f = {p.frequency: p.magnitude["strain"] for p in bode_result.points}
    if BODE_SLOW_HZ in by_f and BODE_FAST_HZ in by_f:
        slow, fast = by_f[BODE_SLOW_HZ], by_f[BODE_FAST_HZ]
        f3 = bode_result.crossing_Hz
        rows.append(
            [
                "Bode strain magnitude",
                f"{slow:+.2f} dB at {BODE_SLOW_HZ:g} Hz, {fast:+.2f} dB at {BODE_FAST_HZ:g} Hz; "
                + (f"-3 dB at {f3:.2f} Hz" if f3 is not None else "no -3 dB crossing"),
                "full cycle up to about 0.3 Hz",
                "within 3 dB, then below -6 dB" if slow > -3.0 and fast < -6.0 else "no",
            ]
        )
    settled = sum(m.settled for r in loops for m in r.metrics)
    total = sum(len(r.metrics) for r in loops)
    rows.append(["closed-loop steps settled (all runs)", f"{settled} of {total}", "-", "-"])
    failed = [r.run.key for r in loops if r.error is not None]
    rows.append(["runs that failed", ", ".join(failed) or "none", "-", "-"])
    rows.append(["report wall time", f"{wall:.0f} s", "-", "-"])
    return page.table(["figure", "this run", "thesis", "verdict"], rows)


def _model_section(loops: list[runs.LoopResult], versions: dict[str, str]) -> str:
    parts = [
        "<p>Wire plant (<code>fmus/sma_wire/model.py</code>, spec 2.2): one state, the "
        "austenite fraction x; sigmoid heating and cooling branches in current with memory "
        "(horizontal minor loops), rate limits from the thesis's strain rates, resistance and "
        "Joule power per metre from x and the current, Clausius-Clapeyron load dependence "
        "through a steady heat balance. Bench: electronic load (driver gain, 16-bit DAC, "
        "2 Hz critically damped), DAQ (16-bit, 100 Hz, noise, 3rd-order 5 Hz low-pass). "
        "Controllers: PI, PI + feed-forward (inverse models fitted on the plant), NARMA-L2 "
        "where built. Master: fmpy, fixed step, Gauss-Seidel.</p>",
        "<h3>Wire model defaults</h3>",
        page.table(["parameter", "value"], [[k, repr(v)] for k, v in WIRE.items()]),
        "<h3>Parameters applied, per plant (first loop run on it)</h3>",
    ]
    seen = set()
    for r in loops:
        if r.error is None and r.run.plant not in seen:
            seen.add(r.run.plant)
            parts.append(
                f"<details><summary>{page.esc(r.run.plant)} ({page.esc(r.run.loop)})"
                f"</summary>{page.parameters_table(r.meta)}</details>"
            )
    parts.append("<h3>Parameter sets (<code>ssp/parameters/</code>)</h3>")
    for path in sorted(PARAMETERS.glob("*.ssv")):
        values = ssv.read(path)
        parts.append(
            f"<details><summary>{page.esc(path.name)}</summary>"
            + page.table(["parameter", "value"], [[k, repr(v)] for k, v in values.items()])
            + "</details>"
        )
    parts.append("<h3>Tool versions</h3>")
    parts.append(page.table(["tool", "version"], [[k, v] for k, v in versions.items()]))
    return "".join(parts)


def build_report(
    out: Path,
    fmu_dir: Path,
    ssp_dir: Path,
    quick: bool = False,
    progress: Callable[[str], None] | None = None,
) -> Report:
    """Run everything, write out/index.html and its PNGs; a loop that fails is listed in
    the page (and in the result) instead of stopping the report."""
    start = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda _text: None)
    loop_runs = plan.closed_loop_runs(quick)
    say(f"report: {len(loop_runs)} closed-loop runs, ramps and the Bode sweep -> {out}")
    ramps = runs.wire_ramps(fmu_dir, out, quick, say) + runs.bench_ramps(ssp_dir, out, quick, say)
    loops = runs.run_loops(loop_runs, ssp_dir, out, say, plan.QUICK_STOP if quick else None)
    bode_result = runs.bode_sweep(ssp_dir, out, quick, say)
    validation = figures.load_validation(loops, out / "load_validation.png")
    wall = time.perf_counter() - start
    f3 = bode_result.crossing_Hz
    bode_text = (
        f"<p>Strain magnitude crosses -3 dB at <b>{f3:.2f} Hz</b>.</p>"
        if f3 is not None
        else "<p>Strain magnitude does not cross -3 dB in the range run.</p>"
    )
    if bode_result.bench is not None:
        b = bode_result.bench
        bode_text += (
            f"<p>Through the bench (catalogue loop <code>bode</code>: electronic load and "
            f"DAQ) at {b.frequency:g} Hz: strain {b.magnitude['strain']:+.2f} dB, resistance "
            f"{b.magnitude['resistance']:+.2f} dB, power {b.magnitude['power']:+.2f} dB.</p>"
        )
    sections = [
        ("Summary", _summary(loops, ramps, bode_result, wall)),
        (
            "Characterisation",
            page.ramp_table(ramps)
            + "".join(page.image(r.png, out, f"{r.label}: {r.source}") for r in ramps),
        ),
        (
            "Step responses, 140 MPa",
            _figures([r for r in loops if r.run.plant == "140 MPa"], out, set(plan.FEEDBACKS)),
        ),
        (
            "Load validation",
            page.image(validation, out, "Responses on every plant") if validation else "",
        ),
        ("Indirect strain control", _figures(loops, out, {"indirect"})),
        (
            "Actuator",
            f"<p>{page.esc(THESIS_ACTUATOR.wires)} x {THESIS_ACTUATOR.length_mm:g} mm wires, "
            f"{THESIS_ACTUATOR.mass_kg:g} kg ({THESIS_ACTUATOR.stress_MPa:.0f} MPa), in series "
            f"electrically, {THESIS_ACTUATOR.current_limit_mA:g} mA limit, cooling "
            f"{THESIS_ACTUATOR.rate_cool:.2f} %/s (harness/actuator.py).</p>"
            + _figures(
                [r for r in loops if r.run.plant == plan.ACTUATOR], out, set(plan.FEEDBACKS)
            ),
        ),
        (
            "Bode analysis",
            page.image(bode_result.png, out, "Bode analysis of the wire model")
            + bode_text
            + page.bode_table(bode_result),
        ),
        ("Per-step tables", page.step_tables(loops)),
        (
            "Model, parameter sets and tool versions",
            _model_section(loops, _versions(loops[0].meta if loops else {})),
        ),
    ]
    index = out / "index.html"
    title = "sma-cosim: reproduction report of the thesis" + (" (quick)" if quick else "")
    write_text(index, page.document(title, sections))
    say(f"report: {len(loops)} loops, {wall:.0f} s")
    return Report(index, [r.run.key for r in loops if r.error is not None])
