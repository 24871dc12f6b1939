"""The fit: chosen FMU parameters of one or more catalogue loops against targets.

Method (`method="lsq"`, the default): scipy's bounded trust-region least squares (`trf`) on
the weighted residuals of targets.py, in coordinates scaled to [0, 1] over each parameter's
bounds (logarithmic for a range of more than a decade). The residuals are few (tens) and
each evaluation costs a closed-loop run (seconds), so a gradient method whose finite-
difference Jacobian is n + 1 runs done *at once* in parallel needs far fewer runs than a
global search; bounds are hard (never evaluated outside). `method="de"` (scipy's
differential evolution, a population evaluated one generation at a time in parallel) is
there for multimodal problems, at 10-50x the runs. The finite-difference step (5 % of the
scaled range) is large on purpose: the step metrics are piecewise (a rise time moves in
10 ms samples), and a tiny step would measure that staircase, not the slope.

Bounds: a parameter's range is its FMU variable's min / max (the physical range its model
documents); a narrower range may be given, a wider one is refused.

Evaluations go through the sweep machinery (`harness.sweeps.run_sweep`): one sweep per loop
and batch, into `<out>/cache/<loop>`, each point's file named by a digest of its values so
that a rerun of the same calibration (killed or not) reuses every finished evaluation: the
optimiser's path is deterministic, so it asks for the same points again and finds them.
"""

import hashlib
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from harness.calibration.targets import MetricTarget, SeriesTarget, TargetError

DIFF_STEP = 0.05  # of the scaled range


@dataclass(frozen=True)
class FitParameter:
    name: str  # component.variable
    low: float
    high: float
    initial: float
    table: tuple[float, float]  # the FMU variable's own range

    @property
    def log(self) -> bool:
        return self.low > 0.0 and self.high / self.low > 10.0

    def to_unit(self, value: float) -> float:
        if self.log:
            return math.log(value / self.low) / math.log(self.high / self.low)
        return (value - self.low) / (self.high - self.low)

    def from_unit(self, u: float) -> float:
        """The value at scaled coordinate u, to 12 significant digits (so that the same
        point always gets the same cache entry, whatever the round-off of u)."""
        u = min(max(float(u), 0.0), 1.0)
        if u < 1e-8 or u > 1.0 - 1e-8:  # scipy starts strictly inside the bounds
            u = round(u)
        if self.log:
            value = self.low * (self.high / self.low) ** u
        else:
            value = self.low + u * (self.high - self.low)
        return min(max(float(f"{value:.12g}"), self.low), self.high)


@dataclass
class Evaluation:
    values: dict[str, float]
    rows: dict[str, dict]  # loop -> summary row
    series: dict[str, pd.DataFrame | None]
    residuals: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def cost(self) -> float:
        return 0.5 * float(np.sum(self.residuals**2))


def point_index(loop: str, values: dict[str, float]) -> int:
    """A stable index for a point (the sweep store names its files by index)."""
    text = json.dumps({"loop": loop, **{k: repr(v) for k, v in sorted(values.items())}})
    return int(hashlib.sha256(text.encode()).hexdigest()[:12], 16)


class Evaluator:
    """Runs batches of parameter values on every loop through the sweep machinery."""

    def __init__(
        self,
        ssps: dict[str, Path],
        cache: Path,
        step_lengths: dict[str, list[float]],
        metric_targets: list[MetricTarget],
        series_targets: list[SeriesTarget],
        *,
        workers: int = 0,
        scheduler: str | None = None,
        ssv_files: tuple = (),
        sets: dict[str, object] | None = None,
        stop: float | None = None,
        log: Callable[[str], None] = print,
    ) -> None:
        self.ssps, self.cache = ssps, Path(cache)
        self.step_lengths = step_lengths
        self.metric_targets, self.series_targets = metric_targets, series_targets
        self.workers, self.scheduler = workers, scheduler
        self.ssv_files, self.sets, self.stop = ssv_files, dict(sets or {}), stop
        self.log = log
        self.history: list[Evaluation] = []
        self._memo: dict[tuple, Evaluation] = {}

    @staticmethod
    def _signal(row: dict) -> str:
        """The label of the loop's main command in its summary row (`strain` of
        `strain1_rise`; an indirect loop's inner loop is `<label>_inner`)."""
        labels = [k[: -len("1_t")] for k in row if k.endswith("1_t")]
        outer = [label for label in labels if not label.endswith("_inner")]
        if not outer:
            raise TargetError("the loop has no command steps to judge (an open loop?)")
        return outer[0]

    def batch(self, batch: list[dict[str, float]]) -> list[Evaluation]:
        from harness.sweeps import Point, run_sweep

        keys = [tuple(sorted(v.items())) for v in batch]
        todo = [v for k, v in zip(keys, batch, strict=True) if k not in self._memo]
        unique = list({tuple(sorted(v.items())): v for v in todo}.values())
        results: dict[tuple, Evaluation] = {
            tuple(sorted(v.items())): Evaluation(v, {}, {}) for v in unique
        }
        keep = {t.loop for t in self.series_targets}
        for loop, ssp in self.ssps.items():
            if not unique:
                break
            points = [Point(point_index(loop, v), {**self.sets, **v}) for v in unique]
            summary = run_sweep(
                ssp,
                points,
                self.cache / loop,
                workers=0 if self.workers <= 1 and not self.scheduler else self.workers,
                scheduler=self.scheduler,
                stop=self.stop,
                ssv_files=self.ssv_files,
                keep_series=loop in keep,
                progress=True,
                log=lambda _m: None,
            )
            for v, point in zip(unique, points, strict=True):
                row = summary[summary["point"] == point.index].iloc[0].to_dict()
                if row.get("status") != "ok":
                    raise TargetError(f"{loop} at {v}: the run failed: {row.get('error')}")
                entry = results[tuple(sorted(v.items()))]
                entry.rows[loop] = row
                series = None
                if loop in keep:
                    path = self.cache / loop / "series" / f"{point.index:06d}.parquet"
                    series = pd.read_parquet(path)
                entry.series[loop] = series
        for key, entry in results.items():
            entry.residuals = self.residuals(entry)
            self._memo[key] = entry
            self.history.append(entry)
            self.log(
                f"eval {len(self.history):4d}: cost {entry.cost:10.4f}  "
                + "  ".join(f"{k}={v:.5g}" for k, v in entry.values.items())
            )
        return [self._memo[k] for k in keys]

    def simulated(self, target: MetricTarget, entry: Evaluation) -> float | None:
        row = entry.rows[target.loop]
        value = row.get(target.column(self._signal(row)))
        if value is None or (isinstance(value, float) and math.isnan(value)):
            return None
        return float(value)

    def residuals(self, entry: Evaluation) -> np.ndarray:
        parts = []
        for t in self.metric_targets:
            lengths = self.step_lengths[t.loop]
            length = lengths[t.step - 1] if t.step <= len(lengths) else lengths[-1]
            sim = self.simulated(t, entry)
            if sim is None and t.metric not in ("rise", "settle"):
                raise TargetError(f"{t.loop}: no step {t.step} in the run (is --stop too short?)")
            parts.append(np.array([t.residual(sim, length)]))
        for s in self.series_targets:
            parts.append(s.residuals(entry.series[s.loop]))
        return np.concatenate(parts) if parts else np.zeros(0)


def fit(
    parameters: list[FitParameter],
    evaluator: Evaluator,
    method: str = "lsq",
    max_evaluations: int = 200,
    seed: int = 1,
):
    """Minimise the residuals; returns (best values, the best Evaluation, scipy's result)."""
    from scipy.optimize import differential_evolution, least_squares

    def values_of(u) -> dict[str, float]:
        return {p.name: p.from_unit(ui) for p, ui in zip(parameters, u, strict=True)}

    u0 = np.array([p.to_unit(p.initial) for p in parameters])
    if method == "lsq":
        cache: dict[tuple, np.ndarray] = {}

        def fun(u):
            key = tuple(np.round(u, 12))
            if key not in cache:
                cache[key] = evaluator.batch([values_of(u)])[0].residuals
            return cache[key]

        def jac(u):
            base = fun(u)
            shifted = []
            for i in range(len(u)):
                v = np.array(u, dtype=float)
                # step inward at the upper bound so no point leaves the range
                v[i] = v[i] + DIFF_STEP if v[i] + DIFF_STEP <= 1.0 else v[i] - DIFF_STEP
                shifted.append(v)
            evaluations = evaluator.batch([values_of(v) for v in shifted])
            columns = [
                (e.residuals - base) / (v[i] - u[i])
                for i, (e, v) in enumerate(zip(evaluations, shifted, strict=True))
            ]
            return np.column_stack(columns)

        result = least_squares(
            fun,
            u0,
            jac=jac,
            bounds=(np.zeros(len(u0)), np.ones(len(u0))),
            method="trf",
            x_scale=1.0,
            max_nfev=max(1, max_evaluations // (len(u0) + 1)),
            xtol=1e-4,
            ftol=1e-6,
        )
        u_best = result.x
    elif method == "de":

        def cost(u):
            return evaluator.batch([values_of(u)])[0].cost

        def parallel_map(func, population):
            evaluations = evaluator.batch([values_of(u) for u in population])
            return [e.cost for e in evaluations]

        popsize = 6
        generations = max(1, max_evaluations // (popsize * len(u0)) - 1)
        result = differential_evolution(
            cost,
            [(0.0, 1.0)] * len(u0),
            x0=u0,
            popsize=popsize,
            maxiter=generations,
            seed=seed,
            polish=False,
            workers=parallel_map,
            updating="deferred",
            tol=1e-3,
        )
        u_best = result.x
    else:
        raise TargetError(f"method {method!r} is not lsq or de")
    best = min(evaluator.history, key=lambda e: e.cost)
    chosen = evaluator.batch([values_of(u_best)])[0]
    if chosen.cost <= best.cost:
        best = chosen
    return best.values, best, result
