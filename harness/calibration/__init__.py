"""`sma-cosim calibrate`: fit FMU parameters of catalogue loops to measured targets.

>>> from harness.calibration import calibrate
>>> calibrate(["strain_pi_ki55"], ["wire.h_conv=60:120"], metrics="table9.csv",
...           out="results/calibration")

Targets (targets.py): step metrics in the layout of the thesis's Table 9 and/or measured
time series. The fit (fit.py): bounded least squares or differential evolution over
parameters kept inside their FMU variables' physical ranges, every point run through the
sweep machinery (in this process, on local worker processes or on a Dask cluster) with an
on-disk cache that makes a killed calibration resume. Results (report.py): an SSV parameter
set of the fitted values, a report (targets against fitted per row, values with bounds) and
plots.
"""

import math
import os
from dataclasses import dataclass
from pathlib import Path

from harness.calibration.fit import Evaluator, FitParameter, fit
from harness.calibration.report import write_outputs
from harness.calibration.targets import TargetError, read_metrics, read_series

__all__ = ["CalibrationResult", "TargetError", "calibrate", "parse_parameter"]


@dataclass
class CalibrationResult:
    values: dict[str, float]
    parameters: list[FitParameter]
    cost: float
    initial_cost: float
    evaluations: int
    out: Path
    rows: list[dict]


def _declared(loop: str) -> dict[str, tuple[str, dict]]:
    """component -> (FMU identifier, {variable name: Variable}) of a catalogue loop."""
    from harness.ssp.catalogue import LOOPS
    from harness.ssp.components import declarations

    if loop not in LOOPS:
        raise TargetError(f"loop {loop!r} is not in the catalogue (sma-cosim list)")
    declarations = declarations()
    system = LOOPS[loop].build()
    out = {}
    for c in system.components:
        fmu = Path(c.source).stem
        out[c.name] = (fmu, declarations[fmu])
    return out


def parse_parameter(text: str, loops: list[str]) -> FitParameter:
    """`component.variable[=low:high[:initial]]`, checked against every loop's FMU tables."""
    name, _, bounds = text.partition("=")
    name = name.strip()
    component, _, variable = name.partition(".")
    table = None
    start = None
    for loop in loops:
        components = _declared(loop)
        if component not in components:
            raise TargetError(f"--param {text!r}: loop {loop} has no component {component!r}")
        fmu, variables = components[component]
        var = variables.get(variable)
        if var is None or var.causality != "parameter" or var.type != "Real":
            raise TargetError(f"--param {text!r}: {fmu} has no Real parameter {variable!r}")
        low = var.min if var.min is not None else -math.inf
        high = var.max if var.max is not None else math.inf
        table = (low, high)
        start = float(var.start)
    assert table is not None and start is not None
    if bounds:
        pieces = bounds.split(":")
        try:
            numbers = [float(p) for p in pieces]
        except ValueError:
            raise TargetError(
                f"--param {text!r}: bounds must be numbers low:high[:initial]"
            ) from None
        if len(numbers) not in (2, 3):
            raise TargetError(f"--param {text!r}: expected low:high or low:high:initial")
        low, high = numbers[0], numbers[1]
        initial = numbers[2] if len(numbers) == 3 else None
    else:
        low, high, initial = table[0], table[1], None
    if not (math.isfinite(low) and math.isfinite(high)) or not low < high:
        raise TargetError(
            f"--param {text!r}: needs finite bounds low < high (the table's range is "
            f"{table[0]}..{table[1]}: give low:high)"
        )
    if low < table[0] or high > table[1]:
        raise TargetError(
            f"--param {text!r}: bounds {low}..{high} leave the parameter's physical range "
            f"{table[0]}..{table[1]} (its FMU variable's min / max)"
        )
    if initial is None:
        initial = start if low <= start <= high else 0.5 * (low + high)
    if not low <= initial <= high:
        raise TargetError(f"--param {text!r}: initial value {initial} is outside {low}..{high}")
    return FitParameter(name, low, high, initial, table)


def _steps(loop: str) -> tuple[list[tuple[float, float]], list[float]]:
    """(before, after) of each command step and the length (s) of each step."""
    from fmus.controllers.command import parse_profile
    from harness.ssp.catalogue import LOOPS

    system = LOOPS[loop].build()
    command = next((c for c in system.components if c.name == "command"), None)
    profile = (command.parameters.get("profile") if command else None) or ""
    if not profile:
        return [], [system.stop_time]
    points = parse_profile(str(profile))
    ends = [t for t, _ in points[1:]] + [system.stop_time]
    steps, lengths, previous = [], [], 0.0
    for (start, value), end in zip(points, ends, strict=True):
        if value != previous:
            steps.append((previous, value))
            lengths.append(end - start)
        previous = value
    return steps, lengths


def calibrate(
    loops: list[str],
    parameters: list[str],
    *,
    metrics: str | Path | None = None,
    series: list[tuple[str, str | Path, float]] = (),
    out: str | Path = "results/calibration",
    ssv_files: tuple = (),
    sets: dict[str, object] | None = None,
    method: str = "lsq",
    max_evaluations: int = 200,
    workers: int = 0,
    scheduler: str | None = None,
    stop: float | None = None,
    name: str = "calibrated",
    ssp_of=None,
    plots: bool = True,
    log=print,
) -> CalibrationResult:
    """Fit `parameters` ("component.variable[=low:high[:initial]]") of `loops` to the
    targets; write `<out>/<name>.ssv`, `report.md`, `rows.csv`, `parameters.csv`, plots."""
    if not loops:
        raise TargetError("give at least one loop")
    if not parameters:
        raise TargetError("give at least one --param to fit")
    if metrics is None and not series:
        raise TargetError("give targets: --metrics CSV and/or --series LOOP=CSV")
    specs = [parse_parameter(p, loops) for p in parameters]
    if len({p.name for p in specs}) != len(specs):
        raise TargetError("a --param is given twice")
    steps = {loop: _steps(loop) for loop in loops}
    metric_targets = (
        read_metrics(metrics, lambda lp: steps[lp][0], only=set(loops)) if metrics else []
    )
    if metrics and not metric_targets:
        raise TargetError(f"{metrics}: no rows for the loops {', '.join(loops)}")
    series_targets = []
    for loop, path, weight in series:
        if loop not in loops:
            raise TargetError(f"--series {loop}={path}: {loop} is not among the fitted loops")
        series_targets.append(read_series(loop, path, weight))
    if ssp_of is None:
        from harness.ssp.workspace import ssp_path

        ssp_of = ssp_path
    ssps = {loop: Path(ssp_of(loop)) for loop in loops}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cluster = None
    if workers > 1 and scheduler is None:
        cluster = _local_cluster(workers)
        scheduler = cluster.scheduler_address
    try:
        evaluator = Evaluator(
            ssps,
            out / "cache",
            {loop: steps[loop][1] for loop in loops},
            metric_targets,
            series_targets,
            workers=workers,
            scheduler=scheduler,
            ssv_files=tuple(str(Path(f).resolve()) for f in ssv_files),
            sets=sets,
            stop=stop,
            log=log,
        )
        initial = evaluator.batch([{p.name: p.from_unit(p.to_unit(p.initial)) for p in specs}])[0]
        values, best, _ = fit(specs, evaluator, method, max_evaluations)
    finally:
        if cluster is not None:
            cluster.close()
    rows = write_outputs(
        out, name, specs, values, initial, best, evaluator, ssps, series_targets, plots
    )
    log(
        f"calibrate: cost {initial.cost:.4g} -> {best.cost:.4g} in {len(evaluator.history)} "
        f"evaluation(s); wrote {out / (name + '.ssv')} and {out / 'report.md'}"
    )
    return CalibrationResult(
        values, specs, best.cost, initial.cost, len(evaluator.history), out, rows
    )


def _local_cluster(workers: int):
    import logging

    from distributed import LocalCluster

    return LocalCluster(
        n_workers=min(workers, os.cpu_count() or 1),
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=logging.ERROR,
    )
