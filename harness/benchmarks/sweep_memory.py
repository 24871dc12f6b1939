"""Peak memory of a serial sweep against its number of points (issue 16: flat memory).

Runs `sma-cosim sweep LOOP --workers 0` in a fresh process for each point count, over a
grid of proportional gains, and prints each process's peak resident set size (the
kernel's ru_maxrss of the child). A per-point leak shows as a peak growing with the points;
flat memory means the largest sweep's peak stays within a few MB of the smallest's.

    python3 -m harness.benchmarks.sweep_memory --points 10 2000
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time


def peak_rss_mb(loop: str, points: int, stop: float) -> tuple[float, float]:
    """(peak RSS in MB, wall time in s) of one serial sweep in a child process."""
    gains = ",".join(f"{200.0 + 100.0 * k / points:.6f}" for k in range(points))
    with tempfile.TemporaryDirectory(prefix="sma_cosim_membench_") as out:
        argv = [sys.executable, "-m", "harness.cli.main", "sweep", loop]
        argv += ["--grid", f"controller.Kp={gains}", "--workers", "0", "--stop", str(stop)]
        argv += ["--no-plot", "--no-progress", "--out", out]
        started = time.perf_counter()
        child = subprocess.Popen(argv, stdout=subprocess.DEVNULL)
        _, status, usage = os.wait4(child.pid, 0)
        wall = time.perf_counter() - started
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"the sweep of {points} points failed: {' '.join(argv[:8])} ...")
    return usage.ru_maxrss / 1024.0, wall


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--loop", default="strain_pi_ki55", help="catalogue loop or SSP")
    parser.add_argument("--points", type=int, nargs="+", default=[10, 2000])
    parser.add_argument("--stop", type=float, default=1.0, help="stop time of each run (s)")
    args = parser.parse_args(argv)
    print(f"{'points':>7s} {'peak RSS (MB)':>14s} {'wall (s)':>9s} {'ms / point':>11s}")
    peaks = []
    for n in args.points:
        peak, wall = peak_rss_mb(args.loop, n, args.stop)
        peaks.append(peak)
        print(f"{n:7d} {peak:14.1f} {wall:9.1f} {1e3 * wall / n:11.1f}", flush=True)
    print(
        f"peak RSS growth, {args.points[0]} -> {args.points[-1]} points: "
        f"{peaks[-1] - peaks[0]:+.1f} MB"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
