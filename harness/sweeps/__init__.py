"""Parameter sweeps over an SSP loop: `run_sweep` is the Python face of `sma-cosim sweep`.

>>> from harness.sweeps import grid_points, parse_grid, run_sweep
>>> points = grid_points(parse_grid(["controller.Kp=200,300,400", "controller.Ki=30,55,80"]))
>>> summary = run_sweep("dist/ssp/strain_pi_ki55.ssp", points, "results/sweep", workers=2)

One run per point through the master; one summary row per point (its values, `status`
ok/failed, `error`, the aggregates and scalars of `scalars.summary_row`, `wall_s`), written
to `<out>/summary.parquet` (and `.csv` on request). Interrupted sweeps resume: see `store`.
"""

import sys
from pathlib import Path

import pandas as pd

from harness.sweeps.check import check_points
from harness.sweeps.execute import run_dask, run_point, run_serial
from harness.sweeps.plot import plot_summary
from harness.sweeps.points import (
    Point,
    SweepError,
    file_digest,
    grid_points,
    parse_grid,
    point_key,
    sample_points,
)
from harness.sweeps.scalars import AGGREGATES, UNITS
from harness.sweeps.store import PointStore

__all__ = [
    "AGGREGATES",
    "UNITS",
    "Point",
    "SweepError",
    "grid_points",
    "parse_grid",
    "plot_summary",
    "run_point",
    "run_sweep",
    "sample_points",
]


def _progress(total: int, initial: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(
        total=total,
        initial=initial,
        desc="sweep",
        unit="point",
        disable=not enabled,
        file=sys.stderr,
        dynamic_ncols=True,
    )


def run_sweep(
    ssp: Path | str,
    points: list[Point],
    out: Path | str,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    stop: float | None = None,
    step: float | None = None,
    algorithm: str | None = None,
    ssv_files: tuple = (),
    keep_series: bool = False,
    csv: bool = False,
    retry_failed: bool = False,
    progress: bool = True,
    log=print,
) -> pd.DataFrame:
    """Run every point not finished yet (workers=0: in this process; else on Dask) and
    return the summary, one row per point in point order."""
    ssp = Path(ssp).resolve()
    if not ssp.exists():
        raise SweepError(f"{ssp}: no such SSP")
    if not points:
        raise SweepError("the sweep has no points")
    if workers is not None and workers < 0:
        raise SweepError(f"--workers {workers}: must be 0 (this process) or more")
    options = {
        "stop": stop,
        "step": step,
        "algorithm": algorithm,
        "ssv_files": [str(Path(f).resolve()) for f in ssv_files],
    }
    check_points(ssp, points, options)  # names, types and run options, before any point
    digest = file_digest(ssp)
    keys = {p.index: point_key(p, digest, options) for p in points}
    store = PointStore(out)
    rows: dict[int, dict] = {}
    for p in points:
        row = store.finished(p.index, keys[p.index])
        if row is not None and (row.get("status") == "ok" or not retry_failed):
            if (
                keep_series
                and row.get("status") == "ok"
                and not (store.series / f"{p.index:06d}.parquet").is_file()
            ):
                continue
            rows[p.index] = row
    for line in store.rejected:
        log(f"sweep: {line}: running that point again")
    todo = [p for p in points if p.index not in rows]
    if rows:
        log(
            f"sweep: reusing {len(rows)} finished point(s) of {len(points)} from {store.points}; "
            f"running {len(todo)}"
        )
    failures = sum(r.get("status") != "ok" for r in rows.values())
    bar = _progress(len(points), len(rows), progress)

    def done(row: dict, series) -> None:
        nonlocal failures
        row["key"] = keys[row["point"]]
        store.save(row, series)
        rows[row["point"]] = row
        failures += row["status"] != "ok"
        bar.set_postfix(failed=failures, refresh=False)
        bar.update(1)

    job = {
        "options": {k: v for k, v in options.items() if v not in (None, [])},
        "keep_series": keep_series,
    }
    try:
        if todo and workers == 0:
            run_serial(ssp, todo, job, done)
        elif todo:
            run_dask(ssp, digest, todo, keys, job, done, workers=workers, scheduler=scheduler)
    finally:
        bar.close()
    columns = ["point", *points[0].values, "status", "error"]
    summary = store.summary(list(rows.values()), columns, csv=csv)
    log(
        f"sweep: {len(summary)} point(s), {int((summary['status'] != 'ok').sum())} failed; "
        f"wrote {store.out / 'summary.parquet'}" + (" and summary.csv" if csv else "")
    )
    return summary
