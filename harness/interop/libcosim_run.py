"""Run a catalogue `.ssp` in the Open Simulation Platform's libcosim (via `libcosimpy`).

libcosim is a third-party master: it reads the SSD itself (components, connections, the
component-level parameter bindings and the `osp:FixedStepAlgorithm` annotation) and runs
the FMUs in this Python process, in its calling thread (our SSDs set numWorkerThreads="0").
Its fixed-step algorithm steps
every FMU from the outputs of the previous communication point (what our master calls
Jacobi). The result has the layout of `harness.master.algorithm.run`: a `time` column and
one column per Real input and output connector of the SSD, `component.connector`.

libcosimpy 0.0.6's `time_series_real_samples` trims its result by counting zero step
numbers, which drops the last sample whenever step 0 is included, so the samples are read
through libcosimc's C function directly, which returns how many it wrote.
"""

import contextlib
import dataclasses
import json
import math
import time as _time
import zipfile
from ctypes import POINTER, c_double, c_int, c_int64, c_size_t, c_uint32
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path

import numpy as np
import pandas as pd

from harness.common.atomic import replacing, save_figure
from harness.ssp.ssd import parse


class LibcosimError(RuntimeError):
    pass


def _system(ssp: Path):
    with zipfile.ZipFile(ssp) as zf:
        return parse(zf.read("SystemStructure.ssd"), str(ssp))


def _samples(observer, slave: int, vr: int, count: int) -> tuple[np.ndarray, np.ndarray]:
    from libcosimpy._internal import libcosimc, wrap_function
    from libcosimpy.CosimObserver import CosimObserver

    get = wrap_function(
        lib=libcosimc(),
        funcname="cosim_observer_slave_get_real_samples",
        argtypes=[
            POINTER(CosimObserver),
            c_int,
            c_uint32,
            c_int64,
            c_size_t,
            POINTER(c_double),
            POINTER(c_int64),
            POINTER(c_int64),
        ],
        restype=c_int64,
    )
    values = np.empty(count)
    steps = np.empty(count, dtype=np.int64)
    times = np.empty(count, dtype=np.int64)
    buffers = (  # filled in place: no list of Python floats in between
        values.ctypes.data_as(POINTER(c_double)),
        steps.ctypes.data_as(POINTER(c_int64)),
        times.ctypes.data_as(POINTER(c_int64)),
    )
    n = get(observer._CosimObserver__ptr, slave, vr, 0, count, *buffers)
    if n < 0:
        raise LibcosimError(f"libcosim: no samples of variable {vr} of slave {slave}")
    return times[:n] * 1e-9, values[:n]


def _check_initialisation(ssp: Path) -> None:
    """Initialise every component once in this project's master before libcosim does.

    libcosim (as libcosimpy 0.0.6 ships it) throws from a worker thread when an FMU's
    fmi2ExitInitializationMode returns fmi2Error, and the process ends in std::terminate
    (SIGABRT), whatever the caller catches. Our SSDs ask for no worker threads, but an SSD
    may not: a bad parameter therefore becomes a LibcosimError naming the component and the
    FMU's reason, and libcosim never sees it.
    """
    from harness.master import algorithm as master

    package = master.open_package(ssp)
    try:
        master.Simulation(package).check_initialisation()
    except (master.MasterError, ValueError) as exc:
        raise LibcosimError(f"{ssp}: {exc}") from None
    finally:
        package.close()


def run(ssp: Path | str, stop: float | None = None) -> pd.DataFrame:
    """Run `ssp` in libcosim from its start to `stop` (default: the SSD's stop time)."""
    from libcosimpy._internal import get_last_error_message
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    ssp = Path(ssp)
    system = _system(ssp)
    _check_initialisation(ssp)
    stop = float(system.stop_time if stop is None else stop)
    n_steps = round((stop - system.start_time) / system.step_size)
    log_output_level(CosimLogLevel.WARNING)  # FMU errors still show
    try:
        execution = CosimExecution.from_ssp_file(str(ssp))
    except AssertionError:
        raise LibcosimError(f"{ssp}: libcosim: {get_last_error_message()}") from None
    observer = CosimObserver.create_time_series(buffer_size=n_steps + 1)
    execution.add_observer(observer)
    recorded = []  # (column, slave index, value reference), outputs first, as our master
    for kind in ("output", "input"):
        for comp in system.components:
            slave = execution.slave_index_from_instance_name(comp.name)
            refs = {v.name.decode(): v.reference for v in execution.slave_variables(slave)}
            for c in comp.connectors:
                if c.kind == kind and c.type == "Real":
                    recorded.append((f"{comp.name}.{c.name}", slave, refs[c.name]))
                    observer.start_time_series(slave, refs[c.name], CosimVariableType.REAL)
    started = _time.perf_counter()
    if not execution.simulate_until(round(stop * 1e9)):
        raise LibcosimError(f"{ssp}: libcosim stopped: {get_last_error_message()}")
    stepping = _time.perf_counter() - started
    columns: dict[str, np.ndarray] = {}
    time = None
    for column, slave, vr in recorded:
        t, values = _samples(observer, slave, vr, n_steps + 1)
        if time is None:
            time = t
        elif len(t) != len(time) or not np.array_equal(t, time):
            raise LibcosimError(f"{ssp}: libcosim sampled {column} at other times")
        columns[column] = values
    if time is None or not math.isclose(time[-1], stop, abs_tol=1e-9):
        reached = "nothing" if time is None else f"{time[-1]} s"
        raise LibcosimError(f"{ssp}: libcosim recorded up to {reached}, not {stop} s")
    del observer, execution  # frees the FMU instances
    frame = pd.DataFrame({"time": time, **columns})
    with contextlib.suppress(Exception):
        frame.attrs["versions"] = {"libcosimpy": version("libcosimpy")}
    frame.attrs.update(
        {"ssp": str(ssp), "system": system.name, "master": "libcosim", "stop": stop}
        | {"wall_time_s": stepping}
    )
    return frame


#: libcosim against harness.master.algorithm (Jacobi): largest difference allowed, as a fraction of
#: each signal's range over the run. The masters run the same algorithm; what differs is
#: that libcosim passes times as integer nanoseconds (last-bit differences, 1e-13 seen).
TOLERANCE = 1e-9


@dataclass
class Comparison:
    """libcosim's run of an SSP next to harness.master.algorithm's Jacobi run of it."""

    ssp: str
    stop: float
    reached: float
    deviations: dict[str, float]  # column: max |libcosim - harness| / range of the column
    libcosim_s: float
    harness_s: float

    def worst(self, columns=None) -> tuple[str, float]:
        chosen = {c: d for c, d in self.deviations.items() if columns is None or c in columns}
        column = max(chosen, key=chosen.get)
        return column, chosen[column]


def deviations(theirs: pd.DataFrame, ours: pd.DataFrame) -> dict[str, float]:
    """Per column of `ours`: max |libcosim - ours| / the column's range in `ours` (inf if
    the runs have different lengths)."""
    result = {}
    for column in ours.columns[1:]:
        a, b = theirs[column].to_numpy(), ours[column].to_numpy()
        span = float(np.ptp(b)) or max(abs(float(b[0])), 1.0)
        result[column] = float(np.max(np.abs(a - b))) / span if len(a) == len(b) else math.inf
    return result


def compare(ssp: Path | str, stop: float | None = None, ours: pd.DataFrame | None = None):
    """Run `ssp` in libcosim and compare it with harness.master.algorithm's Jacobi run
    (`ours` if given, else run here). Both masters initialise alike (connected inputs from
    their sources' initial outputs), so the runs are compared from t = 0 on."""
    from harness.master import algorithm as master

    ssp = Path(ssp)
    started = _time.perf_counter()
    theirs = run(ssp, stop)
    middle = _time.perf_counter()
    if ours is None:
        ours = master.run(ssp, algorithm="jacobi", stop=stop)
    done = _time.perf_counter()
    return Comparison(
        str(ssp),
        float(theirs.attrs["stop"]),
        float(theirs["time"].iloc[-1]),
        deviations(theirs, ours),
        middle - started,
        done - middle,
    )


def plot_comparison(ssp: Path | str, png: Path | str, stop: float | None = None) -> None:
    """Feedback and current of one loop: libcosim over our master (Jacobi and the default
    Gauss-Seidel), and libcosim's difference from the Jacobi run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from harness.master import algorithm as master

    ssp = Path(ssp)
    theirs = run(ssp, stop)
    system = _system(ssp)
    jacobi = master.run(ssp, algorithm="jacobi", stop=stop)
    gauss_seidel = master.run(ssp, stop=stop)
    feedback = next(  # what the DAQ feeds back to the (inner) controller
        f"{c.start_element}.{c.start_connector}"
        for c in system.connections
        if (c.end_element, c.end_connector) == ("controller", "measurement")
    )
    command = "controller.command"
    label = feedback.split(".")[1]
    t = theirs["time"]
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for ax, column in zip(axes[:2], (feedback, "load.current"), strict=True):
        if column == feedback:
            ax.plot(t, jacobi[command], color="0.6", lw=0.8, label="command")
        ax.plot(t, jacobi[column], color="tab:blue", lw=1.6, label="master, Jacobi")
        ax.plot(t, theirs[column], color="tab:orange", lw=0.8, ls="--", label="libcosim")
        ax.plot(t, gauss_seidel[column], color="tab:green", lw=0.6, label="master, Gauss-Seidel")
        ax.set_ylabel(column)
        ax.legend(loc="upper right", fontsize=8)
    for column in (feedback, "load.current"):
        diff = (theirs[column] - jacobi[column]).abs()
        axes[2].semilogy(t, diff.clip(lower=1e-17), lw=0.6, label=column)
    axes[2].set_ylabel("|libcosim - Jacobi|")
    axes[2].set_xlabel("time (s)")
    axes[2].legend(loc="upper right", fontsize=8)
    fig.suptitle(f"{system.name}: libcosim against harness.master.algorithm ({label} feedback)")
    fig.tight_layout()
    save_figure(fig, png, dpi=110)


def main(argv: list[str] | None = None) -> None:
    """Print, for each .ssp given, how libcosim's run compares with harness.master.algorithm's."""
    import argparse

    parser = argparse.ArgumentParser(
        "python3 -m harness.interop.libcosim_run", description=main.__doc__
    )
    parser.add_argument("ssp", nargs="*", help="default: dist/ssp/*.ssp")
    parser.add_argument("--plot", metavar="PNG", help="picture of the first SSP's comparison")
    parser.add_argument("--json", action="store_true", help="one JSON comparison per line")
    parser.add_argument(
        "--save",
        metavar="DIR",
        help="only run libcosim: its table of each SSP, in turn, as DIR/<name>.pkl (a pickled "
        "DataFrame, written when that run has finished)",
    )
    args = parser.parse_args(argv)
    paths = args.ssp or sorted(str(p) for p in Path("dist/ssp").glob("*.ssp"))
    if args.save:
        for path in paths:
            with replacing(Path(args.save) / f"{Path(path).stem}.pkl") as tmp:
                run(path).to_pickle(tmp)
        return
    if args.json:
        for path in paths:
            print(json.dumps(dataclasses.asdict(compare(path))), flush=True)
        return
    header = f"{'loop':28s} {'stop (s)':>8s} {'libcosim (s)':>12s} {'harness (s)':>11s}"
    print(f"{header}  worst deviation")
    for path in paths:
        c = compare(path)
        column, worst = c.worst()
        print(
            f"{Path(path).stem:28s} {c.stop:8.1f} {c.libcosim_s:12.2f} {c.harness_s:11.2f}"
            f"  {worst:.1e} ({column})"
        )
    if args.plot and paths:
        plot_comparison(paths[0], args.plot)


if __name__ == "__main__":
    main()
