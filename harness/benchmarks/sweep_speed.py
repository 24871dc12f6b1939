"""Benchmark (figures, not a test): wall time of one sweep on a Dask LocalCluster with 1 and
with 2 worker processes, and the speed-up. The cluster's start-up is included (that is what a
user waits for); the machine's load average is printed beside, since other work on a shared
machine takes cores away from the workers. `overlap` (the points' own wall times summed,
over the sweep's) shows whether the workers did run side by side."""

import os
import tempfile
import time
from pathlib import Path

from harness.sweeps import grid_points, parse_grid, run_sweep

DEFAULT_GRID = ("controller.Kp=200,300,400", "controller.Ki=30,55,80")


def measure(
    ssp: Path, grid=None, workers=(1, 2), stop: float | None = None, repeat: int = 1
) -> list[dict]:
    """Per worker count: the best wall time over `repeat` fresh sweeps (nothing reused).
    The worker counts take turns (1, 2, 1, 2, ...) so that a change of the machine's load
    falls on both alike."""
    points = grid_points(parse_grid(list(grid or DEFAULT_GRID)))
    best: dict[int, dict] = {}
    for _ in range(repeat):
        for n in workers:
            load = os.getloadavg()[0]
            with tempfile.TemporaryDirectory(prefix="sma_cosim_sweep_bench_") as out:
                started = time.perf_counter()
                summary = run_sweep(
                    ssp, points, out, workers=n, stop=stop, progress=False, log=lambda _: None
                )
                wall = time.perf_counter() - started
            failed = int((summary["status"] != "ok").sum())
            if n not in best or wall < best[n]["wall_s"]:
                best[n] = {"workers": n, "points": len(points), "failed": failed, "wall_s": wall}
                best[n]["load_before"] = load
                # points running at once on average: 2 with two workers that ran side by side
                best[n]["overlap"] = float(summary["wall_s"].sum()) / wall
    rows = [best[n] for n in workers]
    base = rows[0]["wall_s"]
    for row in rows:
        row["speedup"] = base / row["wall_s"]
    return rows
