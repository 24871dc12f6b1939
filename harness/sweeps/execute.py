"""Running the points: in this process (workers=0), or on Dask, a LocalCluster of N
single-threaded worker processes by default or an existing cluster at a scheduler address.

Workers build nothing: the client sends the packed SSP's bytes once (scattered to every
worker); each worker process unpacks it, and each of its FMUs, once into a folder of its
own (`_Unpacked`, removed at the end of a serial sweep or at the process's exit) and runs
every point from there through the master's `Simulation`, so a point loads no new copy of
any binary and the process runs in flat memory however many points it takes. Anything else
a point unpacks goes to a temporary folder of the point's own, removed afterwards.
One thread per worker: pythonfmu embeds one interpreter state per process and its FMUs are
not meant to be stepped from several threads at once.
"""

import atexit
import contextlib
import io
import logging
import math
import os
import shutil
import tempfile
import threading
import time
import traceback
import zipfile
from collections.abc import Callable, Iterable
from pathlib import Path

from harness.master.fmi_host import SlaveInstance
from harness.sweeps.points import Point

_LOCK = threading.Lock()  # one point at a time per process, even if a worker has threads


class _Unpacked:
    """One SSP unpacked once per process, each of its FMUs extracted once, and one instance
    per component kept and lent to every point after an fmi2Reset.

    Why: a fresh extraction per point made the dynamic loader map new copies of every FMU's
    shared libraries, which stay mapped (about 1.5 MB per point), and each instantiate/free
    cycle of pythonfmu 0.7.0's binary leaks besides; with one instance per component reset
    between points, a process runs any number of points in flat memory. fmi2Reset returns an
    instance to its state after instantiation (FMI 2.0, 4.2.4), and every point sets the
    same parameters (the system's and its swept ones), so a point's result is bit for bit
    the one of a fresh instance (tests/sweeps/test_sweep.py checks it)."""

    def __init__(self, ssp: Path | bytes) -> None:
        self.folder = Path(tempfile.mkdtemp(prefix="sma_cosim_sweep_"))
        if isinstance(ssp, bytes) or Path(ssp).is_file():
            data = ssp if isinstance(ssp, bytes) else Path(ssp).read_bytes()
            with zipfile.ZipFile(io.BytesIO(data)) as archive:
                archive.extractall(self.folder / "ssp")
            self.ssp = self.folder / "ssp"
        else:
            self.ssp = Path(ssp)  # an unpacked SSP folder: used as it is
        self._unzipped: dict[Path, str] = {}
        self._instances: dict[tuple[Path, str], _LentInstance] = {}

    def _unzip_dir(self, fmu: Path) -> str:
        if fmu not in self._unzipped:
            target = self.folder / "fmus" / f"{len(self._unzipped)}_{fmu.stem}"
            target.mkdir(parents=True)
            with zipfile.ZipFile(fmu) as archive:
                archive.extractall(target)
            self._unzipped[fmu] = str(target)
        return self._unzipped[fmu]

    def instance(self, fmu: Path, name: str) -> "_LentInstance":
        """The instance of this component, reset if a point used it before (a new one if
        the reset fails)."""
        key = (Path(fmu), name)
        instance = self._instances.get(key)
        if instance is not None:
            try:
                instance.reset()
                instance.log.messages.clear()  # the master reports an instance's log
                return instance
            except Exception:
                instance.free()
        instance = _LentInstance(fmu, name, unzip_dir=self._unzip_dir(Path(fmu)))
        self._instances[key] = instance
        return instance

    def remove(self) -> None:
        for instance in self._instances.values():
            instance.free()
        self._instances.clear()
        shutil.rmtree(self.folder, ignore_errors=True)


class _LentInstance(SlaveInstance):
    """An instance the master closes after each run but the pool keeps: close() is a no-op,
    free() ends it."""

    def close(self) -> None:
        pass

    def free(self) -> None:
        with contextlib.suppress(Exception):
            SlaveInstance.close(self)


_UNPACKED: dict[str, _Unpacked] = {}  # per process: SSP digest (or path) -> its unpacking


def _unpacked(ssp: Path | bytes, digest: str | None) -> _Unpacked:
    key = digest or str(Path(ssp).resolve())
    if key not in _UNPACKED or not _UNPACKED[key].folder.is_dir():
        _UNPACKED[key] = _Unpacked(ssp)
    return _UNPACKED[key]


@atexit.register
def release_unpacked() -> None:
    """Free this process's lent instances and remove its unpacked SSPs and FMUs (end of a
    serial sweep, or the process's exit)."""
    while _UNPACKED:
        _UNPACKED.popitem()[1].remove()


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
    from harness.master.algorithm import Simulation, open_package
    from harness.sweeps.scalars import summary_row

    started = time.perf_counter()
    row: dict = {"point": point.index, **point.values}
    series = None
    with _LOCK:
        try:
            unpacked = _unpacked(ssp, digest)
            with _private_tempdir():
                package = open_package(unpacked.ssp)
                try:
                    simulation = Simulation(package, sets=point.sets(), **options)
                    simulation.instance_factory = unpacked.instance
                    result = simulation.run()
                finally:
                    package.close()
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
    try:
        for point in points:
            done(*run_point(ssp, point, **job))
    finally:
        release_unpacked()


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
                row["wall_s"] = math.nan  # the point never ran
                done(row, None)
            else:
                done(*future.result())
            future.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
