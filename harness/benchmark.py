"""Benchmarks (figures, not tests): wall time of catalogue loops, and the master's cost per
FMU step measured on a chain of trivial pass-through FMUs.

Two pass-through FMUs are measured: a plain pythonfmu slave (y = u), which is the cost of
the master plus pythonfmu's binary, and the same through this project's runtime (variable
table, input validation, rollback snapshot), which is what every project FMU pays.
"""

import tempfile
import time
from pathlib import Path

from pythonfmu.builder import FmuBuilder

from .master import run
from .paths import DIST_SSP
from .ssd import Component, Connection, Connector, System, to_xml

_PLAIN = '''"""Trivial pass-through FMU for benchmarks: y = u."""
from pythonfmu import Fmi2Causality, Fmi2Slave, Real

globals().setdefault("_instantiation_refs", []).append(globals())


class PassThrough(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.y = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        self.y = self.u
        return True
'''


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


def _build_plain(out: Path) -> Path:
    script = out / "PassThrough.py"
    script.write_text(_PLAIN)
    return FmuBuilder.build_FMU(script, dest=out / "plain")


def passthrough_cost(count: int = 5, steps: int = 20000) -> dict[str, float]:
    """Microseconds per FMU step (set inputs, doStep, get outputs, record) for each kind."""
    from .build import FmuSource, build_fmu

    results = {}
    with tempfile.TemporaryDirectory(prefix="sma_cosim_bench_") as tmp:
        tmp = Path(tmp)
        from fmus.controllers.slave import CommandMapSlave

        fmus = {
            "plain pythonfmu": _build_plain(tmp),
            # the project's runtime: a command map is a static y = f(u), the thinnest model
            "project runtime": build_fmu(
                FmuSource("CommandMap", "controllers", CommandMapSlave), tmp / "runtime"
            ),
        }
        ports = {"plain pythonfmu": ("u", "y"), "project runtime": ("input", "output")}
        for label, fmu in fmus.items():
            folder = _ring(fmu, tmp / label.replace(" ", "_"), count, steps, ports[label])
            started = time.perf_counter()
            result = run(folder)
            wall = time.perf_counter() - started
            inner = result.attrs["wall_time_s"]
            results[label] = 1e6 * inner / (steps * count)
            results[f"{label} (incl. set-up)"] = 1e6 * wall / (steps * count)
    return results


def loop_times(names: list[str]) -> list[tuple[str, float, float, int]]:
    """(loop, simulated s, wall s of the stepping loop, FMU steps) per catalogue loop."""
    rows = []
    for name in names:
        result = run(DIST_SSP / f"{name}.ssp")
        meta = result.attrs
        steps = round((meta["stop"] - meta["start"]) / meta["step"]) * len(meta["order"])
        rows.append((name, meta["stop"] - meta["start"], meta["wall_time_s"], steps))
    return rows
