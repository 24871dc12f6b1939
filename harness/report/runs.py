"""Running the report's experiments with the project's own tools: the master for catalogue
loops, `harness.analysis.characterisation` for the ramp, `harness.analysis.bode` for the
sine sweep, `harness.analysis.metrics` for the per-step figures and
`harness.analysis.plotting` for the pictures."""

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from fmus.sma_wire.model import BIAS_SPRING, LOAD_CASES_KG
from harness.analysis import bode
from harness.analysis import characterisation as ch
from harness.analysis.metrics import StepMetrics, loop_metrics, true_output
from harness.analysis.plotting import plot_run
from harness.master.algorithm import run
from harness.report import ramps
from harness.report.plan import ACTUATOR, LoopRun
from harness.ssp.actuator import THESIS_CURRENT_LIMIT_MA, characterisation_stop

Progress = Callable[[str], None]
QUICK_RAMP_RATE = 10 * ch.RAMP_RATE_MA_PER_S  # still quasi-static: 2.2 mA/s
SPRING_PEAK_MA = 800.0  # the thesis's current limit against the bias spring (spec 5)
#: Wire-alone ramps of spec 3: label -> (wire parameters, peak current).
RAMPS = {
    "90 MPa": ({"mass": LOAD_CASES_KG[90]}, ch.PEAK_MA),
    "140 MPa": ({"mass": LOAD_CASES_KG[140]}, ch.PEAK_MA),
    "210 MPa": ({"mass": LOAD_CASES_KG[210]}, ch.PEAK_MA),
    "spring": (BIAS_SPRING, SPRING_PEAK_MA),
}
KEPT = ("time", "command.command", "controller.current_command", "load.current", "wire.strain")


@dataclass
class LoopResult:
    run: LoopRun
    metrics: list[StepMetrics]
    wall_s: float
    png: Path | None
    trace: pd.DataFrame  # time, command, measured feedback, true strain, current
    meta: dict = field(default_factory=dict)
    error: str | None = None  # why the run failed (then no metrics, picture or trace)


@dataclass
class RampResult:
    label: str
    png: Path
    summary: dict[str, float]
    source: str  # how it was run


def _say(progress: Progress | None, text: str) -> None:
    if progress:
        progress(text)


def run_loops(
    runs: list[LoopRun],
    ssp_dir: Path,
    out: Path,
    progress: Progress | None = None,
    stop: float | None = None,
) -> list[LoopResult]:
    """Run every closed loop (to `stop`, default the SSP's); pictures for the 140 MPa wire,
    indirect control and actuator (load variants are compared in one figure instead)."""
    results = []
    for i, r in enumerate(runs, 1):
        start = time.perf_counter()
        try:
            result = run(ssp_dir / f"{r.loop}.ssp", ssv_files=r.ssv_files(), stop=stop)
        except (RuntimeError, ValueError) as exc:  # the master's, SSP's and FMUs' errors
            error = " ".join(str(exc).split()) or type(exc).__name__
            _say(progress, f"[{i}/{len(runs)}] {r.key}: FAILED: {error}")
            results.append(LoopResult(r, [], 0.0, None, pd.DataFrame(), error=error))
            continue
        wall = time.perf_counter() - start
        png = None
        if r.ssv is None:
            png = out / f"{r.key}.png"
            plot_run(result, png, f"{r.plant}: {r.loop} ({r.controller})")
        sources = dict(reversed(c.split(" -> ")) for c in result.attrs["connections"])
        measured = sources["controller.measurement"]
        kept = [c for c in (*KEPT, measured, "map.output") if c in result.columns]
        trace = result[kept].rename(columns={measured: "measured"})
        rows = loop_metrics(result)
        settled = sum(m.settled for m in rows)
        _say(
            progress,
            f"[{i}/{len(runs)}] {r.key}: {settled}/{len(rows)} steps settled, {wall:.1f} s",
        )
        results.append(LoopResult(r, rows, wall, png, trace, dict(result.attrs)))
    return results


def ramp_table(frame: pd.DataFrame, prefix: str) -> np.ndarray:
    """A master result as the structured table harness.analysis.characterisation reads (current
    from the electronic load, feedback from `prefix`: `daq` measured, `wire` true)."""
    names = ("time", "current", "strain", "resistance", "power", "displacement")
    columns = [
        frame["time"],
        frame["load.current"],
        *(frame[f"{prefix}.{n}"] for n in names[2:]),
    ]
    return np.rec.fromarrays([np.asarray(c, dtype=float) for c in columns], names=names)


def wire_ramps(fmu_dir: Path, out: Path, quick: bool, progress: Progress | None = None):
    """The thesis ramp on the wire FMU alone (fmpy), per load case (quick: 140 MPa only,
    ten times faster)."""
    rate = QUICK_RAMP_RATE if quick else ch.RAMP_RATE_MA_PER_S
    results = []
    for label, (parameters, peak) in RAMPS.items():
        if quick and label != "140 MPa":
            continue
        start = time.perf_counter()
        table = ch.run_ramp(fmu_dir / "SmaWire.fmu", parameters, peak_mA=peak, rate=rate)
        png = out / f"characterisation_{label.replace(' ', '')}.png"
        title = f"Wire FMU, ramp 0-{peak:g}-0 mA at {rate:g} mA/s, {label}"
        ch.plot(table, png, title, measured=False)
        results.append(
            RampResult(
                label,
                png,
                ramps.summary(table, measured=False),
                f"wire FMU alone (fmpy), {rate:g} mA/s",
            )
        )
        _say(progress, f"characterisation {label}: {time.perf_counter() - start:.1f} s")
    return results


def bench_ramps(ssp_dir: Path, out: Path, quick: bool, progress: Progress | None = None):
    """The catalogue's open-loop ramps through the bench (single wire, actuator), as the
    DAQ measures them; the actuator's also gives its max displacement (LVDT, end-effector
    and wires)."""
    rate = QUICK_RAMP_RATE if quick else ch.RAMP_RATE_MA_PER_S
    results = []
    for loop, label, peak in (
        ("characterisation", "bench, 140 MPa", ch.PEAK_MA),
        (f"{ACTUATOR}_characterisation", ACTUATOR, THESIS_CURRENT_LIMIT_MA),
    ):
        if quick and loop == "characterisation":
            continue
        start = time.perf_counter()
        frame = run(
            ssp_dir / f"{loop}.ssp",
            sets=[f"command.ramp_rate={rate!r}"],
            stop=characterisation_stop(peak, rate),
        )
        table = ramp_table(frame, "daq")
        png = out / f"{loop}.png"
        title = f"{loop}: ramp 0-{peak:g}-0 mA at {rate:g} mA/s, DAQ-measured"
        ch.plot(table, png, title, measured=True)
        summary = ramps.summary(table, measured=True)
        summary["max displacement, LVDT (mm)"] = float(frame["daq.displacement"].max())
        true = true_output(frame, "daq.displacement")  # the end-effector's on the actuator
        summary["max displacement, true (mm)"] = float(frame[true].max())
        if true != "wire.displacement":
            summary["max wire contraction (mm)"] = float(frame["wire.displacement"].max())
        results.append(RampResult(label, png, summary, f"catalogue loop {loop}, {rate:g} mA/s"))
        _say(progress, f"{loop}: {time.perf_counter() - start:.1f} s")
    return results


@dataclass
class BodeResult:
    points: list[bode.BodePoint]
    crossing_Hz: float | None
    png: Path
    bench: bode.BodePoint | None  # the catalogue's bench sine (through load and DAQ)


def bode_sweep(ssp_dir: Path, out: Path, quick: bool, progress: Progress | None = None):
    frequencies = bode.QUICK_FREQUENCIES if quick else bode.FREQUENCIES
    points = bode.sweep(ssp_dir / f"{bode.LOOP}.ssp", frequencies, progress=progress)
    png = out / "bode.png"
    bode.plot(points, png)
    bench = None
    if not quick:  # the catalogue's `bode` loop: the same sine through the bench
        frame = run(ssp_dir / "bode.ssp")
        f = float(frame.attrs["parameters"]["command"]["sine_frequency"])
        last = frame["time"] >= frame["time"].iloc[-1] - 1.0 / f
        cycle = frame[last]
        bench = bode.analyse_cycle(
            cycle["time"].to_numpy(),
            cycle["load.current"].to_numpy(),
            {n: cycle[f"daq.{n}"].to_numpy() for n in bode.FULL_SWING},
            f,
        )
        _say(progress, f"bode (bench) {f:g} Hz: strain {bench.magnitude['strain']:+.2f} dB")
    return BodeResult(points, bode.crossing(points), png, bench)
