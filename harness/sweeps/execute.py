"""Running the points: in this process (workers=0), or on Dask, a LocalCluster of N
single-threaded worker processes by default or an existing cluster at a scheduler address.

Workers build nothing: the client sends the packed SSP's bytes once (scattered to every
worker); each worker process keeps one copy on its disk under the SSP's digest and runs
each point through the master (`harness.master.run`). Every point runs in a temporary folder
of its own, into which the master unpacks the SSP and fmpy each FMU, removed afterwards, so
concurrent workers never share an unpack folder and a long sweep leaves nothing behind.
One thread per worker: pythonfmu embeds one interpreter state per process and its FMUs are
not meant to be stepped from several threads at once.
"""

import contextlib
import logging
import os
import tempfile
import threading
import time
import traceback
from collections.abc import Callable, Iterable
from pathlib import Path

from ..atomic import write_bytes
from .points import Point

_LOCK = threading.Lock()  # one point at a time per process, even if a worker has threads


def _cached_ssp(data: bytes, digest: str) -> Path:
    """The SSP as a file on this worker's disk (written once, atomically)."""
    folder = Path(tempfile.gettempdir()) / "sma_cosim_sweep_ssp"
    folder.mkdir(exist_ok=True)
    target = folder / f"{digest}.ssp"
    if not target.is_file():
        write_bytes(target, data)
    return target


@contextlib.contextmanager
def _private_tempdir():
    """Point tempfile (used by the master's and fmpy's unpacking) at a fresh folder."""
    saved = tempfile.tempdir
    with tempfile.TemporaryDirectory(prefix="sma_cosim_point_") as folder:
        tempfile.tempdir = folder
        try:
            yield
        finally:
            tempfile.tempdir = saved


def run_point(ssp, point: Point, options: dict, keep_series: bool, digest=None):
    """Run one point; never raises: a failure becomes a row with status 'failed' and the
    error (the FMU's own message when an FMU refused a value). Returns (row, series)."""
    from ..master import run
    from .scalars import summary_row

    started = time.perf_counter()
    row: dict = {"point": point.index, **point.values}
    series = None
    with _LOCK:
        try:
            path = _cached_ssp(ssp, digest) if isinstance(ssp, bytes) else Path(ssp)
            with _private_tempdir():
                result = run(path, sets=point.sets(), **options)
            row.update(status="ok", error=None, **summary_row(result))
            if keep_series:
                series = result
        except Exception as exc:  # recorded, the sweep goes on
            message = " ".join(str(exc).split()) or type(exc).__name__
            if not isinstance(exc, RuntimeError | ValueError | KeyError | OSError):
                message += " | " + " ".join(traceback.format_exc(limit=2).split())
            row.update(status="failed", error=message)
    row["wall_s"] = time.perf_counter() - started
    return row, series


Done = Callable[[dict, object], None]


def run_serial(ssp: Path, points: Iterable[Point], job: dict, done: Done) -> None:
    for point in points:
        done(*run_point(ssp, point, **job))


def run_dask(
    ssp: Path,
    digest: str,
    points: list[Point],
    keys: dict[int, str],
    job: dict,
    done: Done,
    workers: int | None = None,
    scheduler: str | None = None,
) -> None:
    """Submit every point and call `done` as each finishes (in completion order)."""
    from distributed import Client, LocalCluster, as_completed

    if scheduler:
        cluster = None
        client = Client(scheduler, timeout="30s")
    else:
        cluster = LocalCluster(
            n_workers=workers or os.cpu_count() or 1,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.ERROR,
        )
        client = Client(cluster)
    try:
        data = client.scatter(Path(ssp).read_bytes(), broadcast=True)
        futures = [
            client.submit(
                run_point, data, p, digest=digest, key=f"point-{p.index}-{keys[p.index]}", **job
            )
            for p in points
        ]
        for future in as_completed(futures):
            if future.status == "error":
                exc = future.exception()
                index = int(future.key.split("-")[1])
                point = next(p for p in points if p.index == index)
                row = {"point": index, **point.values, "status": "failed"}
                row["error"] = f"worker: {type(exc).__name__}: {' '.join(str(exc).split())}"
                done(row, None)
            else:
                done(*future.result())
            future.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
