"""Benchmarks (figures, not tests): wall time of catalogue loops, the cost per FMU step of the
FMU binary and runtime on a ring of pass-through FMUs, and our master against libcosim on the
same SSP.

The pass-through FMU is the thinnest model of the project (a command map, y = f(u)), so its
cost per step is what every FMU pays for the master's exchange (set inputs, doStep, get
outputs, record), the binary's Python calls and the runtime's checks (input validation,
rollback snapshot, finite outputs).
"""

import tempfile
import time
from pathlib import Path

from harness.common.paths import DIST_SSP
from harness.master.algorithm import run
from harness.ssp.ssd import Component, Connection, Connector, System, to_xml


def _ring(
    fmu: Path, folder: Path, count: int, steps: int, ports: tuple[str, str], step: float = 0.01
) -> Path:
    """An unpacked SSP of `count` components of `fmu` in a ring, output to next input."""
    inp, out = ports
    (folder / "resources").mkdir(parents=True)
    (folder / "resources" / fmu.name).write_bytes(fmu.read_bytes())
    components = [
        Component(
            f"p{i}",
            f"resources/{fmu.name}",
            [Connector(inp, "input", "Real"), Connector(out, "output", "Real")],
        )
        for i in range(count)
    ]
    connections = [Connection(f"p{i}", out, f"p{(i + 1) % count}", inp) for i in range(count)]
    system = System(
        fmu.stem, "benchmark ring", components, connections, steps * step, step_size=step
    )
    (folder / "SystemStructure.ssd").write_bytes(to_xml(system))
    return folder


def passthrough_cost(count: int = 5, steps: int = 20000) -> dict[str, float]:
    """Microseconds per FMU step (set inputs, doStep, get outputs, record) on a ring of
    `count` pass-through FMUs: the stepping loop alone, and with set-up."""
    from fmus.controllers.slave import CommandMapSlave
    from harness.build.fmus import FmuSource, build_fmu

    with tempfile.TemporaryDirectory(prefix="sma_cosim_bench_") as tmp:
        tmp = Path(tmp)
        fmu = build_fmu(FmuSource("CommandMap", "controllers", CommandMapSlave), tmp / "fmu")
        folder = _ring(fmu, tmp / "ring", count, steps, ("input", "output"))
        started = time.perf_counter()
        result = run(folder)
        wall = time.perf_counter() - started
    return {
        "stepping": 1e6 * result.attrs["wall_time_s"] / (steps * count),
        "with set-up": 1e6 * wall / (steps * count),
    }


def libcosim_ratio(name: str = "strain_pi_ki55") -> tuple[float, float]:
    """(our master's, libcosim's) wall time of stepping catalogue loop `name` through its
    whole stop time, the same SSP in the same process, each with its own algorithm
    (ours: Gauss-Seidel; libcosim: its fixed-step Jacobi-type algorithm)."""
    from harness.interop import libcosim_run

    ssp = DIST_SSP / f"{name}.ssp"
    ours = run(ssp).attrs["wall_time_s"]
    theirs = libcosim_run.run(ssp).attrs["wall_time_s"]
    return ours, theirs


def loop_times(names: list[str]) -> list[tuple[str, float, float, int]]:
    """(loop, simulated s, wall s of the stepping loop, FMU steps) per catalogue loop."""
    rows = []
    for name in names:
        result = run(DIST_SSP / f"{name}.ssp")
        meta = result.attrs
        steps = round((meta["stop"] - meta["start"]) / meta["step"]) * len(meta["order"])
        rows.append((name, meta["stop"] - meta["start"], meta["wall_time_s"], steps))
    return rows
