"""`sma-cosim report`: run the whole catalogue and write the reproduction report of the thesis
(an HTML page and its PNGs). It opens with what is *not* reproduced, derived from this run
(harness/report/findings.py) against the thesis's numbers (harness/report/thesis.py), then
the metrics' definitions, the characterisation beside the thesis's values, step responses of
every feedback x controller, load validation, indirect strain control, the actuator, the Bode
analysis, per-step tables in the thesis's layout (its measured rows under ours), and the
model, parameter sets and tool versions used.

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
from harness.analysis.characterisation import VALID_MIN_MA
from harness.common.atomic import write_text
from harness.report import figures, findings, page, plan, runs, thesis
from harness.ssp import ssv
from harness.ssp.actuator import THESIS_ACTUATOR
from harness.ssp.catalogue import LOOPS, PARAMETERS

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
    """The "Not reproduced" list first (derived, each entry linking to its evidence), then
    the counts."""
    found = (
        findings.unsettled(loops)
        + findings.table_9(loops)
        + findings.rankings(loops)
        + findings.ramps(ramps)
        + findings.bode(bode_result)
    )
    settled = sum(m.settled for r in loops for m in r.metrics)
    total = sum(len(r.metrics) for r in loops)
    matched, compared = findings.compared(loops, ramps)
    failed = [r.run.key for r in loops if r.error is not None]
    rows = [
        ["closed-loop runs", f"{len(loops)} ({len(failed)} failed)"],
        ["command steps settled (2 % band)", f"{settled} of {total}"],
        ["thesis values and step metrics matched", f"{matched} of {compared}"],
        ["report wall time", f"{wall:.0f} s"],
    ]
    return (
        page.heading(3, "Not reproduced")
        + "<p>Derived from this run: every run that failed, every command step that did not "
        "settle into its 2 % band, every thesis value (<code>harness/report/thesis.py</code>, "
        f"from {page.esc(thesis.THESIS)}) outside its match band. Each entry links to its "
        "evidence.</p>"
        + findings.html_list(found)
        + page.heading(3, "In numbers")
        + page.table(["figure", "this run"], rows, "This run at a glance")
    )


def _units() -> dict[str, dict[str, str]]:
    """Declared units of every FMU parameter, per FMU: '' where it depends on the loop."""
    from harness.build.fmus import discover

    return {
        s.identifier: {v.name: v.unit or "" for v in s.slave_class.variables} for s in discover()
    }


def _component_units(loop: str, units: dict[str, dict[str, str]]) -> dict[str, str]:
    system = LOOPS[loop].build()
    return {
        f"{c.name}.{name}": unit
        for c in system.components
        for name, unit in units.get(Path(c.source).stem, {}).items()
    }


def _set_units(path: Path, units: dict[str, dict[str, str]]) -> dict[str, str]:
    """Units of a parameter set's names: `wire.mass` by its component, bare names by the
    FMU the set is for (its file name: feedforward_* or map_*)."""
    fmu = {"feedforward": "PIFeedForward", "map": "CommandMap"}.get(path.stem.split("_")[0])
    by_component = {"wire": "SmaWire", "load": "ElectronicLoad", "daq": "Daq"}
    out = {}
    for name in ssv.read(path):
        component, _, bare = name.rpartition(".")
        owner = by_component.get(component) if component else fmu
        out[name] = units.get(owner or "", {}).get(bare, "")
    return out


_UNITS_NOTE = (
    "Units as the FMUs declare them (1: dimensionless); - where the unit depends on the "
    "loop (gains, polynomial coefficients) or the value is a text."
)


def _model_section(loops: list[runs.LoopResult], versions: dict[str, str]) -> str:
    units = _units()
    wire_units = units.get("SmaWire", {})
    parts = [
        "<p>Wire plant (<code>fmus/sma_wire/model.py</code>): one state, the "
        "austenite fraction x; sigmoid heating and cooling branches in current with memory "
        "(tilted minor loops), rate limits from the thesis's strain rates, a 1 s heat balance, "
        "resistance and Joule power per metre from x and the current, Clausius-Clapeyron load "
        "dependence through a steady heat balance. Bench: electronic load (driver gain, 16-bit "
        "DAC, 2 Hz critically damped), DAQ (16-bit, 100 Hz, noise, 3rd-order 5 Hz low-pass). "
        "Controllers: PI, PI + feed-forward (inverse models fitted on the plant), NARMA-L2. "
        "Master: fmpy, fixed step, Gauss-Seidel.</p>",
        page.heading(3, "Wire model defaults"),
        page.table(
            ["parameter", "value", "unit"],
            [[k, page.short(v), wire_units.get(k) or "-"] for k, v in WIRE.items()],
            "Wire FMU parameter defaults (SmaWire). " + _UNITS_NOTE,
        ),
        page.heading(3, "Parameters applied, per plant"),
        "<p>The parameters of the first loop run on each plant.</p>",
    ]
    seen = set()
    for r in loops:
        if r.error is None and r.run.plant not in seen:
            seen.add(r.run.plant)
            caption = f"{page.esc(r.run.plant)}: {page.esc(r.run.loop)}. {_UNITS_NOTE}"
            parts.append(
                f"<details><summary>{page.esc(r.run.plant)} ({page.esc(r.run.loop)})"
                f"</summary>"
                f"{page.parameters_table(r.meta, _component_units(r.run.loop, units), caption)}"
                "</details>"
            )
    parts.append(page.heading(3, "Parameter sets (ssp/parameters/)"))
    for path in sorted(PARAMETERS.glob("*.ssv")):
        values = ssv.read(path)
        set_units = _set_units(path, units)
        parts.append(
            f"<details><summary>{page.esc(path.name)}</summary>"
            + page.table(
                ["parameter", "value", "unit"],
                [[k, page.short(v), set_units.get(k) or "-"] for k, v in values.items()],
                f"{page.esc(path.name)}. {_UNITS_NOTE}",
            )
            + "</details>"
        )
    parts.append(page.heading(3, "Tool versions"))
    parts.append(
        page.table(
            ["tool", "version"], [[k, v] for k, v in versions.items()], "Tools this run used"
        )
    )
    return "".join(parts)


def _characterisation(ramps: list[runs.RampResult], out: Path) -> str:
    parts = [
        f"<p>Statistics and resistance curves of DAQ-measured ramps over currents of at least "
        f"{VALID_MIN_MA:g} mA: resistance is measured as V/I, which near 0 mA "
        "divides the DAQ's noise by almost nothing. The wire FMU alone computes its "
        "resistance at any current, as the thesis's model did. The thesis's polynomials are "
        "drawn over the range they were fitted on.</p>"
    ]
    for r in ramps:
        parts.append(heading_for_ramp(r))
        parts.append(page.ramp_table(r))
        parts.append(page.image(r.png, out, f"{r.label}: {r.source}"))
    return "".join(parts)


def heading_for_ramp(r: runs.RampResult) -> str:
    return page.heading(3, f"Ramp: {r.label}", page.ramp_id(r.label))


def _bode(bode_result: runs.BodeResult, out: Path) -> str:
    f3 = bode_result.crossing_Hz
    text = (
        f"<p>Strain magnitude crosses -3 dB at <b>{f3:.2f} Hz</b>.</p>"
        if f3 is not None
        else "<p>Strain magnitude does not cross -3 dB in the range run.</p>"
    )
    at = {p.frequency: p.magnitude["strain"] for p in bode_result.points}
    full = thesis.BODE_FULL_CYCLE_HZ
    if full in at:
        verdict = "matches" if thesis.BODE_FULL_CYCLE.matches(at[full]) else "does not match"
        text += (
            f"<p>At {full:g} Hz the strain swing is {at[full]:+.2f} dB of the full 0-2.95 %: "
            f"this {verdict} the thesis's model ({page.esc(thesis.BODE_FULL_CYCLE.shown())}; "
            f"band {thesis.BODE_FULL_CYCLE.low:g} to {thesis.BODE_FULL_CYCLE.high:g} dB).</p>"
        )
    if bode_result.bench is not None:
        b = bode_result.bench
        text += (
            f"<p>Through the bench (catalogue loop <code>bode</code>: electronic load and "
            f"DAQ) at {b.frequency:g} Hz: strain {b.magnitude['strain']:+.2f} dB, resistance "
            f"{b.magnitude['resistance']:+.2f} dB, power {b.magnitude['power']:+.2f} dB.</p>"
        )
    return (
        page.image(bode_result.png, out, "Bode analysis of the wire model")
        + text
        + page.bode_table(bode_result)
    )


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
    sections = [
        ("Summary", _summary(loops, ramps, bode_result, wall)),
        ("Metrics and units", page.glossary()),
        ("Characterisation", _characterisation(ramps, out)),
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
            f"{THESIS_ACTUATOR.rate_cool:.2f} %/s (harness/ssp/actuator.py). Its ramp and "
            f'maximum displacement: <a href="#{page.ramp_id(plan.ACTUATOR)}">characterisation'
            "</a>.</p>"
            + _figures(
                [r for r in loops if r.run.plant == plan.ACTUATOR], out, set(plan.FEEDBACKS)
            ),
        ),
        ("Bode analysis", _bode(bode_result, out)),
        ("Per-step tables", page.step_tables(loops)),
        (
            "Model, parameter sets and tool versions",
            _model_section(loops, _versions(loops[0].meta if loops else {})),
        ),
    ]
    index = out / "index.html"
    title = "sma-cosim: reproduction report of the thesis" + (" (quick)" if quick else "")
    intro = f"<p>The thesis: {page.esc(thesis.THESIS)}.</p>"
    write_text(index, page.document(title, sections, intro))
    say(f"report: {len(loops)} loops, {wall:.0f} s")
    return Report(index, [r.run.key for r in loops if r.error is not None])
