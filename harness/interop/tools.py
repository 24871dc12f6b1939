"""The third-party masters that install here, each run as its user would run it.

Every runner takes a packed .ssp and a stop time and returns a table laid out like
`harness.master.algorithm.run`'s: a `time` column and `component.connector` columns, at least every
Real output connector of the SSD. Rows are communication points from the start; each
tool's own quirks of recording are undone here (documented per runner), never its results.

`unavailable(tool)` says, in one line, why a tool cannot run here (not installed, a library
missing), or None.

What each tool reads of our SSDs (docs/interop.md has the user's commands):
- libcosim: components, connections, component-level inline parameter sets, the
  `osp:FixedStepAlgorithm` step; propagates connected outputs during initialisation.
- ecos: components, connections, component-level parameter sets, applied only when
  `init(parameter_set=NAME)` names them (ours are all named after the system); the step
  must be passed (`EcosSimulation(step_size=...)`); propagates outputs in initialisation.
- fmpy `simulate_ssp`: components and connections only; parameters come from an optional
  `parameter_set` argument it cannot apply to String variables, so it runs the
  `sma-cosim export` copy; every connector starts at 0.0, so its first step sees all
  inputs at 0; each row is labelled with the start of the step whose end it records.
- fmu-manipulation-toolbox container: built from the export's SSD (components and links),
  its embedded FMUs' outputs exposed, run as one FMU by fmpy or by a plain C host.
"""

import contextlib
import importlib.util
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd

from harness.interop import TOOLS
from harness.ssp.ssd import System, parse

#: what a user installs for each tool
INSTALL = {
    "libcosim": "pip install libcosimpy",
    "ecos": "pip install ecospy (and Debian's libtbb12)",
    "fmpy-ssp": "pip install fmpy",
    "container-fmpy": "pip install fmu-manipulation-toolbox",
    "container-c-host": "pip install fmu-manipulation-toolbox; a C compiler",
}
_MODULES = {
    "libcosim": "libcosimpy",
    "ecos": "ecospy",
    "fmpy-ssp": "fmpy",
    "container-fmpy": "fmu_manipulation_toolbox",
    "container-c-host": "fmu_manipulation_toolbox",
}


class ToolError(RuntimeError):
    """A tool could not run a loop; the message is the tool's own reason."""


def system_of(ssp: Path) -> System:
    with zipfile.ZipFile(ssp) as zf:
        return parse(zf.read("SystemStructure.ssd"), str(ssp))


def real_connectors(system: System, kind: str) -> list[tuple[str, str]]:
    """(component, connector) of every Real connector of `kind`, in SSD order."""
    return [
        (comp.name, c.name)
        for comp in system.components
        for c in comp.connectors
        if c.kind == kind and c.type == "Real"
    ]


def outputs_of(system: System) -> list[tuple[str, str]]:
    return real_connectors(system, "output")


def real_parameters(system: System) -> list[tuple[str, str]]:
    return real_connectors(system, "parameter")


def connected_inputs(system: System) -> list[tuple[str, str]]:
    ends = {(c.end_element, c.end_connector) for c in system.connections}
    return [end for end in real_connectors(system, "input") if end in ends]


def unavailable(tool: str) -> str | None:
    if tool not in TOOLS:
        return f"unknown tool (tools: {', '.join(TOOLS)})"
    if importlib.util.find_spec(_MODULES[tool]) is None:
        return f"not installed: {INSTALL[tool]}"
    if tool == "ecos":
        try:
            import ecospy  # noqa: F401  (loads libecosc.so, which needs libtbb.so.12)
        except OSError as exc:
            return f"ecospy does not load: {exc} (apt-get install libtbb12)"
    if tool == "container-c-host" and shutil.which("cc") is None:
        return "no C compiler (cc) for the C host"
    return None


def _n_steps(system: System, stop: float) -> int:
    return round((stop - system.start_time) / system.step_size)


# --- libcosim --------------------------------------------------------------------------


def run_libcosim(ssp: Path, stop: float) -> pd.DataFrame:
    from harness.interop.libcosim_run import LibcosimError, run

    try:
        return run(ssp, stop)
    except LibcosimError as exc:
        raise ToolError(str(exc)) from None


# --- ecos ------------------------------------------------------------------------------


@contextlib.contextmanager
def _scratch_temporary_folder():
    """$TMPDIR as a fresh folder, removed afterwards with whatever is in it: ecos unpacks
    every SSP it loads into the temporary folder (`ecos_ssp_<uuid>`, 0.5 MB for a loop)
    and never removes it, so each run would leave one behind."""
    before = os.environ.get("TMPDIR")
    with tempfile.TemporaryDirectory(prefix="sma_cosim_ecos_") as scratch:
        os.environ["TMPDIR"] = scratch  # C++'s temp_directory_path() reads it at each call
        try:
            yield
        finally:
            if before is None:
                os.environ.pop("TMPDIR", None)
            else:
                os.environ["TMPDIR"] = before


def run_ecos(ssp: Path, stop: float) -> pd.DataFrame:
    """ecos with the parameter set named after the system and the SSD's step; every Real
    output, connected input and parameter read after initialisation and after each step."""
    from ecospy import EcosLib, EcosSimulation
    from ecospy.EcosSimulation import SimulationListener

    system = system_of(ssp)
    EcosLib.set_log_level("warn")
    columns = [*outputs_of(system), *connected_inputs(system), *real_parameters(system)]
    names = [f"{c}::{v}" for c, v in columns]
    rows: list[list[float]] = []

    with (
        _scratch_temporary_folder(),
        EcosSimulation(step_size=system.step_size, ssp_path=str(ssp)) as sim,
    ):

        def sample() -> None:
            rows.append([sim.get_time(), *(sim.get_real(n) for n in names)])

        class Recorder(SimulationListener):
            def post(self, info) -> None:
                sample()

        if not sim.init(start_time=system.start_time, parameter_set=system.name):
            raise ToolError(f"{ssp}: ecos init: {EcosLib.get_last_error()}")
        sample()
        sim.add_listener("sma-cosim", Recorder())
        sim.step(_n_steps(system, stop))
        sim.terminate()
    table = np.array(rows)
    frame = pd.DataFrame(table[:, 1:], columns=[f"{c}.{v}" for c, v in columns])
    frame.insert(0, "time", table[:, 0])
    return frame


# --- fmpy simulate_ssp -----------------------------------------------------------------


def run_fmpy_ssp(ssp: Path, stop: float) -> pd.DataFrame:
    """fmpy's simulate_ssp with the SSD's step. Its row k holds the values after the step
    from t_k to t_k+1 but is labelled t_k: relabelled t_k+1 here; it records no t = 0."""
    from fmpy.ssp.simulation import simulate_ssp

    system = system_of(ssp)
    h, n = system.step_size, _n_steps(system, stop)
    try:
        result = simulate_ssp(str(ssp), start_time=system.start_time, stop_time=stop, step_size=h)
    except Exception as exc:
        raise ToolError(f"{ssp}: fmpy simulate_ssp: {type(exc).__name__}: {exc}") from None
    result = result[:n]  # its `while time < stop` on a summed time may add a step
    frame = pd.DataFrame({name: result[name] for name in result.dtype.names[1:]})
    frame.insert(0, "time", system.start_time + h * np.arange(1, len(result) + 1))
    return frame


# --- fmu-manipulation-toolbox container ------------------------------------------------


def build_container(ssp: Path, folder: Path) -> tuple[Path, dict[str, str]]:
    """The toolbox's container FMU of `ssp` (the export: it ignores bindings) with every
    embedded Real output exposed; returns its path and {container output: column}."""
    import logging

    from fmu_manipulation_toolbox.assembly import Assembly

    logging.getLogger("fmu_manipulation_toolbox").setLevel(logging.CRITICAL)
    system = system_of(ssp)
    folder.mkdir(parents=True, exist_ok=True)
    local = folder / ssp.name
    shutil.copy(ssp, local)
    assembly = Assembly(local.name, fmu_directory=folder, default_step_size=system.step_size)
    root = assembly.root
    sources = {c.name: Path(c.source).name for c in system.components}
    names = {}
    for comp, connector in outputs_of(system):
        fmu = next(n for n in root.fmu_names_list if n.endswith("/" + sources[comp]))
        exposed = f"{comp}_{connector}"
        root.add_output(fmu, connector, exposed)
        names[exposed] = f"{comp}.{connector}"
    assembly.make_fmu()
    return folder / local.with_suffix(".fmu").name, names


def run_container_fmpy(ssp: Path, stop: float) -> pd.DataFrame:
    from fmpy import simulate_fmu

    system = system_of(ssp)
    with tempfile.TemporaryDirectory(prefix="sma_cosim_container_") as tmp:
        try:
            fmu, names = build_container(ssp, Path(tmp))
            result = simulate_fmu(
                str(fmu),
                start_time=system.start_time,
                stop_time=stop,
                step_size=system.step_size,
                output_interval=system.step_size,
                output=list(names),
            )
        except Exception as exc:
            raise ToolError(f"{ssp}: container under fmpy: {type(exc).__name__}: {exc}") from None
    frame = pd.DataFrame({names[n]: result[n] for n in names})
    frame.insert(0, "time", result["time"])
    return frame


C_HOST_SOURCE = Path(__file__).resolve().parents[2] / "tests" / "c_host" / "fmi2_host.c"


def _c_host(folder: Path) -> Path:
    from harness.build import binary as fmu_binary

    if not C_HOST_SOURCE.is_file():
        raise ToolError(f"{C_HOST_SOURCE}: the C host's source is not here (a source tree)")
    host = folder / "fmi2_host"
    subprocess.run(
        [
            fmu_binary.compiler(),
            "-std=c11",
            "-O2",
            f"-I{fmu_binary.FMI_HEADERS}",
            "-o",
            str(host),
            str(C_HOST_SOURCE),
            "-ldl",
        ],
        check=True,
        capture_output=True,
    )
    return host


def run_container_c_host(ssp: Path, stop: float) -> pd.DataFrame:
    """The container in the project's plain C host (tests/c_host/fmi2_host.c: no Python
    in the process), stepped from the start to `stop`, every exposed output printed."""
    from fmpy import extract, read_model_description

    system = system_of(ssp)
    with tempfile.TemporaryDirectory(prefix="sma_cosim_container_c_") as tmp:
        tmp = Path(tmp)
        fmu, names = build_container(ssp, tmp / "build")
        md = read_model_description(str(fmu))
        refs = {v.name: v.valueReference for v in md.modelVariables}
        outputs = list(names)
        script = tmp / "script.txt"
        lines = [f"output {refs[n]}" for n in outputs]
        lines += [f"step {system.step_size!r}", "initial"] + ["row"] * _n_steps(system, stop)
        script.write_text("\n".join(lines) + "\n")
        unpacked = Path(extract(str(fmu), unzipdir=str(tmp / "unpacked")))
        done = subprocess.run(
            [
                str(_c_host(tmp)),
                str(unpacked),
                md.coSimulation.modelIdentifier,
                md.guid,
                str(script),
            ],
            capture_output=True,
            text=True,
        )
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or [""])[-1]
        status = (
            f"killed by {signal.Signals(-done.returncode).name}"
            if done.returncode < 0
            else f"exit status {done.returncode}"
        )
        raise ToolError(f"{ssp}: the container in the C host: {status}: {last}".rstrip(": "))
    table = np.loadtxt(done.stdout.splitlines(), ndmin=2)
    frame = pd.DataFrame(table[:, 1:], columns=[names[n] for n in outputs])
    frame.insert(0, "time", table[:, 0])
    return frame


RUNNERS = {
    "libcosim": run_libcosim,
    "ecos": run_ecos,
    "fmpy-ssp": run_fmpy_ssp,
    "container-fmpy": run_container_fmpy,
    "container-c-host": run_container_c_host,
}

#: which SSP each tool is given: the catalogue's (bindings applied by the tool) or the
#: `sma-cosim export` copy (parameters in the FMUs)
USES_EXPORT = {"fmpy-ssp", "container-fmpy", "container-c-host"}


def stop_time(spec: str, system: System) -> float:
    """STOP of the command line: '-' the SSD's stop time, 'steps=N' at most N communication
    steps from the start, else seconds."""
    if spec == "-":
        return system.stop_time
    if spec.startswith("steps="):
        steps = int(spec.removeprefix("steps="))
        return min(system.stop_time, system.start_time + steps * system.step_size)
    return float(spec)


def main(argv: list[str] | None = None) -> int:
    """`python3 -m harness.interop.tools TOOL OUT STOP SSP...`: run each SSP in TOOL (one
    process per tool: the FMUs' Python modules stay loaded), writing OUT/<ssp stem>.pkl or,
    when the tool cannot run it, OUT/<ssp stem>.err with the reason. STOP: see stop_time."""
    tool, out, stop, *ssps = argv if argv is not None else sys.argv[1:]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for ssp in map(Path, ssps):
        limit = stop_time(stop, system_of(ssp))
        try:
            frame = RUNNERS[tool](ssp, limit)
        except Exception as exc:  # the reason goes in the matrix, the next loop runs
            reason = " ".join(str(exc).replace(str(ssp), ssp.name).split()) or type(exc).__name__
            (out / f"{ssp.stem}.err").write_text(reason)
            continue
        if len(frame) and not math.isclose(frame["time"].iloc[-1], limit, abs_tol=1e-6):
            (out / f"{ssp.stem}.err").write_text(
                f"{tool} stopped at {frame['time'].iloc[-1]:g} s, not {limit:g} s"
            )
            continue
        frame.to_pickle(out / f"{ssp.stem}.pkl")
    return 0


if __name__ == "__main__":
    sys.exit(main())
