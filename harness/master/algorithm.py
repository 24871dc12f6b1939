"""The fixed-step master algorithm: open an SSP, check it against its FMUs, run it.

Order of work, each step failing with one line that names file, element or value:
1. open a `.ssp` (zip) or an unpacked folder with SystemStructure.ssd; validate the SSD (and
   every bound SSV) against the SSP 1.0 schemas;
2. resolve components (FMU files, model descriptions), connectors (each must be a variable
   of the FMU with the same causality and type) and connections (output -> input, same
   type; a `LinearTransformation` and a unit conversion between the connectors' units are
   applied, value_end = factor * value_start + offset);
3. collect parameter values in SSP order, later ones overriding earlier: each component's
   own bindings, then system-level bindings (names `component.parameter`), then `--ssv`
   files, then `--set` overrides;
4. order the components (Gauss-Seidel): repeatedly take, in SSD order, the first component
   whose inputs all come from components already placed; if none is ready (a feedback
   cycle), take the one with the fewest inputs from unplaced components, so the cycle is
   broken at its connections from unplaced components, which then carry the previous
   step's values. `order=` in the SSD annotation or `--order` override the rule;
5. instantiate every FMU with fmpy's FMU2Slave and initialise them together, as libcosim,
   ecos and the FMU containers do: in initialisation mode each connected input takes its
   source's output (FMI initial unknowns), pass after pass in the stepping order until
   none changes (at most one pass per component), then every FMU leaves initialisation
   mode; then step: Gauss-Seidel sets each
   component's inputs from the latest outputs just before stepping it; Jacobi sets all
   inputs from the outputs at the start of the step, then steps all. Every connector (or a
   chosen subset) is recorded at every communication point.
"""

import contextlib
import functools
import math
import tempfile
import time as _time
import zipfile
import zlib
from ctypes import CDLL, addressof, byref, c_double, c_size_t, c_uint, c_void_p, cast
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from fmus._runtime.units import UNITS
from harness.common import bounds
from harness.master import stepper
from harness.master.fmi_host import FmuCallError, SlaveInstance, model_description
from harness.ssp import ssd as ssd_mod
from harness.ssp import ssv

ALGORITHMS = ("gauss-seidel", "jacobi")
_STATUS = {2: "fmi2Discard", 3: "fmi2Error", 4: "fmi2Fatal", 5: "fmi2Pending"}


class MasterError(RuntimeError):
    pass


@dataclass
class Package:
    """An opened SSP: its folder (extracted if it was a zip) and its system."""

    path: Path
    root: Path
    system: ssd_mod.System
    _tmp: tempfile.TemporaryDirectory | None = None

    def resolve(self, source: str, where: str) -> Path:
        candidate = (self.root / source).resolve()
        if not candidate.is_relative_to(self.root.resolve()):  # issue 16, item 12
            raise ssd_mod.SspError(where, f"source {source!r} lies outside the package")
        if not candidate.is_file():
            raise ssd_mod.SspError(where, f"{source} not found in {self.path}")
        if candidate.suffix.lower() == ".fmu":
            problem = _fmu_problem(candidate)
            if problem:
                raise ssd_mod.SspError(where, f"{source} in {self.path} {problem}")
        return candidate

    def close(self) -> None:
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None


def _fmu_problem(fmu: Path) -> str | None:
    """Why a file cannot be an FMU (not a whole zip archive with a model description)."""
    try:
        with zipfile.ZipFile(fmu) as archive:
            if "modelDescription.xml" not in archive.namelist():
                return "is not an FMU: it has no modelDescription.xml"
            bad = archive.testzip()
    except (zipfile.BadZipFile, OSError, EOFError, zlib.error) as exc:
        return f"is not an FMU (zip archive): {exc}"
    return f"is corrupt: member {bad} fails its CRC check" if bad else None


def open_package(path: Path | str) -> Package:
    path = Path(path)
    tmp = None
    if path.is_dir():
        root = path
    elif path.is_file() and zipfile.is_zipfile(path):
        tmp = tempfile.TemporaryDirectory(prefix="sma_cosim_ssp_")
        try:
            with zipfile.ZipFile(path) as zf:
                zf.extractall(tmp.name)
        except (zipfile.BadZipFile, OSError, EOFError, zlib.error) as exc:  # issue 16: name it
            tmp.cleanup()
            raise ssd_mod.SspError(str(path), f"cannot unpack: {exc}") from None
        root = Path(tmp.name)
    elif path.is_file():
        raise ssd_mod.SspError(str(path), "not an SSP archive (zip) or a folder")
    else:
        raise ssd_mod.SspError(str(path), "no such file or folder")
    ssd_path = root / "SystemStructure.ssd"
    if not ssd_path.is_file():
        raise ssd_mod.SspError(str(path), "has no SystemStructure.ssd")
    name = f"{path}/SystemStructure.ssd" if tmp else str(ssd_path)
    system = ssd_mod.parse(ssd_path.read_bytes(), name)
    return Package(path, root, system, tmp)


@dataclass
class _Endpoint:
    component: int
    index: int  # position in that component's input or output list


@dataclass
class _Unit:
    """One FMU instance with its prepared FMI buffers."""

    name: str
    instance: SlaveInstance
    inputs: list[str]
    outputs: list[str]
    input_vrs: object = None
    output_vrs: object = None
    input_values: object = None
    output_values: object = None
    sources: list = field(default_factory=list)  # per input: (unit, out index, factor, offset)
    handle: object = None  # the fmi2Component
    set_real: object = None  # the binary's fmi2SetReal, fmi2DoStep, fmi2GetReal
    do_step: object = None
    get_real: object = None
    n_inputs: object = None  # len(inputs), len(outputs) as c_size_t, for set_real / get_real
    n_outputs: object = None
    fixed: list = field(default_factory=list)  # unconnected inputs: (index, value)


def _conversion(start_unit: str | None, end_unit: str | None, where: str) -> tuple[float, float]:
    """(factor, offset) turning a value in start_unit into end_unit."""
    if not start_unit or not end_unit or start_unit == end_unit:
        return 1.0, 0.0
    if start_unit not in UNITS or end_unit not in UNITS:
        raise ssd_mod.SspError(where, f"cannot convert {start_unit!r} to {end_unit!r}")
    (exp_a, fa, oa), (exp_b, fb, ob) = UNITS[start_unit], UNITS[end_unit]
    if {k: v for k, v in exp_a.items() if v} != {k: v for k, v in exp_b.items() if v}:
        raise ssd_mod.SspError(where, f"unit {start_unit} cannot be connected to {end_unit}")
    return fa / fb, (oa - ob) / fb


def derive_order(system: ssd_mod.System) -> list[str]:
    names = [c.name for c in system.components]
    feeds = {
        n: {
            c.start_element
            for c in system.connections
            if c.end_element == n and c.start_element != n
        }
        for n in names
    }
    placed: list[str] = []
    while len(placed) < len(names):
        remaining = [n for n in names if n not in placed]
        ready = [n for n in remaining if feeds[n] <= set(placed)]
        if ready:
            placed.append(ready[0])
        else:
            placed.append(min(remaining, key=lambda n: len(feeds[n] - set(placed))))
    return placed


def _coerce(value, var, where: str):
    if var.type == "Real":
        if isinstance(value, bool) or not isinstance(value, int | float):
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise MasterError(f"{where}: {value!r} is not a number") from None
        return float(value)
    if var.type == "Integer":
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise MasterError(f"{where}: {value!r} is not an integer") from None
        if not math.isfinite(number) or number != int(number):
            raise MasterError(f"{where}: {value!r} is not an integer")
        try:  # issue 16: fmpy's setInteger would wrap it at 32 bits
            return bounds.int32(int(value) if isinstance(value, int) else int(number), where)
        except bounds.BoundError as exc:
            raise MasterError(str(exc)) from None
    if var.type == "Boolean":
        if isinstance(value, str):
            if value.lower() not in ("true", "false", "1", "0"):
                raise MasterError(f"{where}: {value!r} is not a boolean")
            return value.lower() in ("true", "1")
        return bool(value)
    return str(value)


def _at(call: str, t: float) -> str:
    """A stepping call named with the time it failed at, as errors print it."""
    return f"{call} at t = {t:.6g} s"


@functools.cache
def _versions() -> dict[str, str | None]:
    """The versions a result records, looked up once per process (a lookup reads the
    installed packages' metadata: a tenth of a short run)."""
    import platform
    from importlib.metadata import version

    def v(name):
        with contextlib.suppress(Exception):
            return version(name)
        return None

    names = ("sma-cosim", "fmpy", "pythonfmu", "numpy", "pandas")
    return {"python": platform.python_version(), **{name: v(name) for name in names}}


class Simulation:
    """A checked, parameterised system ready to run (instantiation happens in `run`)."""

    def __init__(
        self,
        package: Package,
        ssv_files=(),
        sets=(),
        algorithm=None,
        order=None,
        step=None,
        stop=None,
        record=None,
    ) -> None:
        self.package = package
        system = package.system
        self.name = system.name
        self.where = str(package.path)
        self.algorithm = algorithm or system.algorithm
        if self.algorithm not in ALGORITHMS:
            raise MasterError(f"algorithm {self.algorithm!r} is not one of {', '.join(ALGORITHMS)}")
        self.step = float(step if step is not None else system.step_size)
        self.start = system.start_time
        self.stop = float(stop if stop is not None else system.stop_time)
        if not (math.isfinite(self.step) and self.step > 0):
            raise MasterError(f"step {self.step!r} s must be a positive number")
        if not (math.isfinite(self.stop) and self.stop > self.start):
            raise MasterError(f"stop time {self.stop!r} s must be after the start {self.start}")
        try:  # issue 16: at least one step, at most bounds.MAX_STEPS, before any work
            bounds.steps(self.start, self.stop, self.step)
        except bounds.BoundError as exc:
            raise MasterError(str(exc)) from None
        self.descriptions = {}
        self.fmu_paths = {}
        for comp in system.components:
            where = f"{self.where}: component {comp.name}"
            path = package.resolve(comp.source, where)
            self.fmu_paths[comp.name] = path
            md = model_description(path)
            variables = {v.name: v for v in md.modelVariables}
            self.descriptions[comp.name] = variables
            for c in comp.connectors:
                var = variables.get(c.name)
                if var is None:
                    raise ssd_mod.SspError(
                        f"{where}", f"connector {c.name!r} is not a variable of {path.name}"
                    )
                if var.causality != c.kind and not (
                    c.kind == "parameter" and var.causality == "input"
                ):
                    raise ssd_mod.SspError(
                        where,
                        f"connector {c.name} is declared {c.kind} but "
                        f"is {var.causality} in {path.name}",
                    )
                if var.type != c.type:
                    raise ssd_mod.SspError(
                        where,
                        f"connector {c.name} is declared {c.type} but is {var.type} in {path.name}",
                    )
        self.connections = self._check_connections(system)
        self.parameters = self._collect_parameters(system, ssv_files, sets)
        self.order = list(order) if order else (system.order or derive_order(system))
        names = [c.name for c in system.components]
        if sorted(self.order) != sorted(names):
            raise MasterError(
                f"order {','.join(self.order)} must name each of {', '.join(names)} exactly once"
            )
        self.record = record
        # issue 16: what makes an instance, (FMU path, name) -> SlaveInstance; a sweep lends
        # reset instances instead (harness.sweeps.execute) so points leak nothing
        self.instance_factory = SlaveInstance

    def _check_connections(self, system):
        checked = []
        seen_inputs = {}
        for c in system.connections:
            where = f"{self.where}: connection {c.label()}"
            for element, connector in (
                (c.start_element, c.start_connector),
                (c.end_element, c.end_connector),
            ):
                comp = system.component(element)
                if comp is None:
                    raise ssd_mod.SspError(where, f"unknown component {element!r}")
                if comp.connector(connector) is None:
                    raise ssd_mod.SspError(
                        where, f"component {element} has no connector {connector!r}"
                    )
            start = system.component(c.start_element).connector(c.start_connector)
            end = system.component(c.end_element).connector(c.end_connector)
            if start.kind != "output":
                raise ssd_mod.SspError(
                    where,
                    f"starts at {start.kind} {c.start_connector}; a "
                    "connection must start at an output",
                )
            if end.kind != "input":
                raise ssd_mod.SspError(
                    where,
                    f"ends at {end.kind} {c.end_connector}; a connection must end at an input",
                )
            if start.type != end.type:
                raise ssd_mod.SspError(where, f"type mismatch: {start.type} to {end.type}")
            if start.type != "Real":
                raise ssd_mod.SspError(where, f"{start.type} connections are not supported")
            key = (c.end_element, c.end_connector)
            if key in seen_inputs:
                raise ssd_mod.SspError(where, f"input already driven by {seen_inputs[key]}")
            seen_inputs[key] = c.label()
            factor, offset = _conversion(
                start.unit or self.descriptions[c.start_element][c.start_connector].unit,
                end.unit or self.descriptions[c.end_element][c.end_connector].unit,
                where,
            )
            checked.append((c, c.factor * factor, c.factor * offset + c.offset))
        return checked

    def _set_parameter(self, values, component, name, value, where):
        variables = self.descriptions.get(component)
        if variables is None:
            raise MasterError(
                f"{where}: unknown component {component!r} (components: "
                f"{', '.join(self.descriptions)})"
            )
        var = variables.get(name)
        if var is None or var.causality not in ("parameter", "input"):
            raise MasterError(f"{where}: {component} has no parameter {name!r}")
        values.setdefault(component, {})[name] = _coerce(value, var, f"{where}: {component}.{name}")

    def _collect_parameters(self, system, ssv_files, sets):
        values: dict[str, dict] = {}
        for comp in system.components:
            for key, value in comp.parameters.items():
                self._set_parameter(values, comp.name, key, value, f"{self.where}: {comp.name}")
            for source in comp.parameter_sources:
                path = self.package.resolve(source, f"{self.where}: {comp.name}")
                for key, value in self._read_ssv(path).items():
                    self._set_parameter(values, comp.name, key, value, str(path))
        system_files = [self.package.resolve(s, self.where) for s in system.parameter_sources]
        for path in [*system_files, *map(Path, ssv_files)]:
            for key, value in self._read_ssv(path).items():
                component, _, name = key.partition(".")
                if not name:
                    raise MasterError(f"{path}: parameter {key!r} must be named component.name")
                self._set_parameter(values, component, name, value, str(path))
        for text in sets:
            key, sep, value = text.partition("=")
            component, _, name = key.strip().partition(".")
            if not sep or not name:
                raise MasterError(f"--set {text!r}: expected component.variable=value")
            self._set_parameter(values, component, name, value.strip(), f"--set {text!r}")
        return values

    @staticmethod
    def _read_ssv(path: Path) -> dict:
        if not Path(path).is_file():
            raise MasterError(f"{path}: no such parameter set")
        try:
            return ssv.read(path)
        except ssv.SsvError as exc:
            raise MasterError(str(exc)) from None

    # --- running -----------------------------------------------------------------------

    def run(self, progress=None) -> pd.DataFrame:
        system = self.package.system
        units: dict[str, _Unit] = {}
        try:
            for comp in system.components:
                units[comp.name] = self._instantiate(comp, leave_initialisation=False)
            row = self._buffers(units)
            self._wire(units)
            self._initialise(units)
            return self._loop(units, row, progress)
        finally:
            for unit in units.values():
                unit.instance.close()

    def check_initialisation(self) -> None:
        """Instantiate and initialise each component once, then free it: a MasterError names
        the first component whose parameters its FMU refuses."""
        for comp in self.package.system.components:
            self._instantiate(comp).instance.close()

    def _instantiate(self, comp, leave_initialisation: bool = True) -> _Unit:
        """The component's instance with its parameters set, in initialisation mode unless
        `leave_initialisation`."""
        try:
            instance = self.instance_factory(self.fmu_paths[comp.name], comp.name)
        except FmuCallError as exc:
            raise MasterError(f"component {comp.name}: {exc}") from None
        try:
            parameters = self.parameters.get(comp.name, {})
            instance.enter_initialization(start_time=self.start, **parameters)
            if leave_initialisation:
                instance.exit_initialization()
        except FmuCallError as exc:
            instance.close()
            raise MasterError(f"component {comp.name}: {exc.detail}") from None
        inputs = [c.name for c in comp.connectors if c.kind == "input" and c.type == "Real"]
        outputs = [c.name for c in comp.connectors if c.kind == "output" and c.type == "Real"]
        unit = _Unit(comp.name, instance, inputs, outputs)
        try:  # the instance is not in `units` yet: nothing else would free it
            unit.input_vrs = (c_uint * len(inputs))(*[instance.vr(n) for n in inputs])
            unit.output_vrs = (c_uint * len(outputs))(*[instance.vr(n) for n in outputs])
        except BaseException:
            instance.close()
            raise
        # fmpy's wrappers raise on a bad status before the FMU's message can be read: the
        # stepping loop calls the library's functions directly. fmi2Set/GetReal go through
        # a second handle on the same library without argument types, so each call passes
        # ready ctypes objects instead of converting its arguments (over half its cost)
        dll = instance.slave.dll
        plain = CDLL(dll._name, handle=dll._handle)
        unit.handle = c_void_p(instance.slave.component)
        unit.set_real, unit.get_real = plain.fmi2SetReal, plain.fmi2GetReal
        unit.do_step = plain.fmi2DoStep  # times passed as c_double
        unit.n_inputs, unit.n_outputs = c_size_t(len(inputs)), c_size_t(len(outputs))
        return unit

    @staticmethod
    def _buffers(units) -> np.ndarray:
        """Every unit's output values, then every unit's input values, in one C array in
        the order of the recorded columns: a row of the result is one array copy. The
        returned numpy view shares the array's memory."""
        n_out = sum(len(u.outputs) for u in units.values())
        n_in = sum(len(u.inputs) for u in units.values())
        row = (c_double * max(n_out + n_in, 1))()
        o, i = 0, n_out
        for unit in units.values():
            unit.output_values = (c_double * len(unit.outputs)).from_buffer(row, 8 * o)
            unit.input_values = (c_double * len(unit.inputs)).from_buffer(row, 8 * i)
            o, i = o + len(unit.outputs), i + len(unit.inputs)
        return np.frombuffer(row, count=n_out + n_in)

    def _wire(self, units) -> None:
        for unit in units.values():
            unit.sources = [None] * len(unit.inputs)
        for c, factor, offset in self.connections:
            target = units[c.end_element]
            source = units[c.start_element]
            target.sources[target.inputs.index(c.end_connector)] = (
                source,
                source.outputs.index(c.start_connector),
                factor,
                offset,
            )
        for unit in units.values():
            # unconnected inputs keep the value the parameters gave them (or their start)
            unit.fixed = (
                [
                    (i, v)
                    for i, v in enumerate(unit.instance.get(*unit.inputs))
                    if unit.sources[i] is None
                ]
                if unit.inputs
                else []
            )
            for i, value in unit.fixed:
                unit.input_values[i] = value

    def _initialise(self, units) -> None:
        """Connected inputs from their sources' initial outputs until a pass changes none,
        then every FMU leaves initialisation mode (the instances are in `units`: `run`
        frees them whatever fails)."""
        order = [units[n] for n in self.order]
        for unit in order:
            self._read_outputs(unit, self.start)
        for _ in range(len(order)):
            changed = False
            for unit in order:
                before = list(unit.input_values)
                self._fill_inputs([unit], "fmi2SetReal in initialisation mode")
                changed |= list(unit.input_values) != before
                self._read_outputs(unit, self.start)
            if not changed:
                break
        for unit in order:
            try:
                unit.instance.exit_initialization()
            except FmuCallError as exc:
                raise MasterError(f"component {unit.name}: {exc.detail}") from None

    def _loop(self, units, row, progress) -> pd.DataFrame:
        order = [units[n] for n in self.order]
        n_steps = round((self.stop - self.start) / self.step)
        if abs(n_steps * self.step - (self.stop - self.start)) > 1e-9 * max(1.0, self.stop):
            raise MasterError(
                f"stop time {self.stop} s is not a whole number of {self.step} s "
                "steps from the start"
            )
        columns = [f"{u.name}.{n}" for u in units.values() for n in u.outputs]
        columns += [f"{u.name}.{n}" for u in units.values() for n in u.inputs]
        table = np.empty((n_steps + 1, len(columns)))
        for unit in units.values():
            self._read_outputs(unit, 0.0)
        self._fill_inputs(units.values())
        table[0] = row
        kernel = stepper.kernel()
        started = _time.perf_counter()
        if kernel is None:
            self._step_in_python(order, row, table, n_steps, progress)
        else:
            self._step_in_c(kernel, order, row, table, n_steps, progress)
        elapsed = _time.perf_counter() - started
        h = self.step
        frame = pd.DataFrame(table, columns=columns)
        frame.insert(0, "time", self.start + h * np.arange(n_steps + 1))
        if self.record:
            missing = [c for c in self.record if c not in frame.columns]
            if missing:
                raise MasterError(f"--record: unknown connector(s) {', '.join(missing)}")
            frame = frame[["time", *self.record]]
        frame.attrs.update(self.metadata(elapsed))
        frame.attrs["stepper"] = "Python" if kernel is None else "C"
        frame.attrs["units"] = self.units_of(frame.columns)
        return frame

    def _step_in_c(self, kernel, order, row, table, n_steps, progress) -> None:
        """stepper.c's loop, in chunks ending where the Python loop reports progress
        (after steps 0, 1000, 2000, ... and the last), so that progress is reported alike
        and a signal is handled within a chunk's time."""
        base = row.ctypes.data
        units = (stepper.Unit * len(order))()
        links = []
        for plain, unit in zip(units, order, strict=True):
            ins = (addressof(unit.input_values) - base) // 8
            first = len(links)
            for i, source in enumerate(unit.sources):
                if source is not None:
                    src, index, factor, offset = source
                    at = (addressof(src.output_values) - base) // 8 + index
                    links.append(stepper.Link(ins + i, at, factor, offset))
            plain.component = unit.handle.value
            plain.set_real, plain.do_step, plain.get_real = (
                cast(f, c_void_p).value for f in (unit.set_real, unit.do_step, unit.get_real)
            )
            plain.in_vrs, plain.n_in = addressof(unit.input_vrs), len(unit.inputs)
            plain.ins = addressof(unit.input_values)
            plain.out_vrs, plain.n_out = addressof(unit.output_vrs), len(unit.outputs)
            plain.outs = addressof(unit.output_values)
            plain.first_link, plain.n_links = first, len(links) - first
        links = (stepper.Link * max(len(links), 1))(*links)
        failure = stepper.Failure()
        jacobi = int(self.algorithm == "jacobi")
        first = 0
        while first < n_steps:
            end = min(n_steps, 1 if first == 0 else first + 1000)
            status = kernel(
                *(units, len(order), links, base, row.size, table.ctypes.data),
                *(first, end, self.start, self.step, jacobi, byref(failure)),
            )
            if status > 1:
                t = self.start + failure.step * self.step
                call = stepper.CALLS[failure.call]
                if failure.call == stepper.STEP:
                    call = _at(call, t)
                elif failure.call == stepper.GET:
                    call = _at(call, t + self.step)
                self._fail(order[failure.unit], call, status)
            first = end
            if progress is not None:
                progress(end, n_steps)

    def _step_in_python(self, order, row, table, n_steps, progress) -> None:
        """The stepping loop without a C compiler: stepper.c's operations, in Python."""
        h = self.step
        jacobi = self.algorithm == "jacobi"
        # Gauss-Seidel's inner loop, unrolled per unit: its cost is most of the master's
        plan = [
            (
                unit,
                [
                    (i, s[0].output_values, s[1], s[2], s[3])
                    for i, s in enumerate(unit.sources)
                    if s
                ],
                *(unit.set_real, unit.handle, unit.input_vrs, unit.n_inputs, unit.input_values),
                *(unit.do_step, unit.get_real, unit.output_vrs, unit.n_outputs),
                unit.output_values,
            )
            for unit in order
        ]
        step = c_double(h)
        for k in range(n_steps):
            t = self.start + k * h
            now = c_double(t)
            if jacobi:
                self._fill_inputs(order)
                for unit in order:
                    self._do_step(unit, t, h)
                for unit in order:
                    self._read_outputs(unit, t + h)
            else:
                for (
                    unit,
                    links,
                    set_real,
                    c,
                    in_vrs,
                    n_in,
                    ins,
                    do_step,
                    get_real,
                    out_vrs,
                    n_out,
                    outs,
                ) in plan:
                    for i, src, index, factor, offset in links:
                        ins[i] = factor * src[index] + offset
                    if n_in.value and (status := set_real(c, in_vrs, n_in, ins)) > 1:
                        self._fail(unit, "fmi2SetReal", status)
                    if (status := do_step(c, now, step, 1)) > 1:
                        self._fail(unit, _at("fmi2DoStep", t), status)
                    if n_out.value and (status := get_real(c, out_vrs, n_out, outs)) > 1:
                        self._fail(unit, _at("fmi2GetReal", t + h), status)
            table[k + 1] = row
            if progress is not None and (k % 1000 == 0 or k == n_steps - 1):
                progress(k + 1, n_steps)

    def units_of(self, columns) -> dict[str, str]:
        """`component.variable` -> the FMU's declared unit, for the columns that have one
        (plots label their axes from it; "time" is in s)."""
        units = {"time": "s"}
        for column in columns:
            component, _, name = str(column).partition(".")
            var = self.descriptions.get(component, {}).get(name)
            if var is not None and getattr(var, "unit", None):
                units[column] = var.unit
        return units

    def _fill_inputs(self, units, call: str = "fmi2SetReal") -> None:
        for unit in units:
            values = unit.input_values
            for i, source in enumerate(unit.sources):
                if source is not None:
                    src, index, factor, offset = source
                    values[i] = factor * src.output_values[index] + offset
            if unit.inputs:
                status = unit.set_real(unit.handle, unit.input_vrs, unit.n_inputs, values)
                if status > 1:
                    self._fail(unit, call, status)

    def _do_step(self, unit, t, h) -> None:
        status = unit.do_step(unit.handle, c_double(t), c_double(h), 1)
        if status > 1:
            self._fail(unit, _at("fmi2DoStep", t), status)

    def _read_outputs(self, unit, t) -> None:
        if unit.outputs:
            status = unit.get_real(unit.handle, unit.output_vrs, unit.n_outputs, unit.output_values)
            if status > 1:
                self._fail(unit, _at("fmi2GetReal", t), status)

    def _fail(self, unit, call, status) -> None:
        label = _STATUS.get(status, str(status))
        detail = unit.instance.log.last_error() or "the FMU logged no reason"
        raise MasterError(f"component {unit.name}: {call} returned {label}: {detail}")

    def metadata(self, elapsed: float | None = None) -> dict:
        return {
            "ssp": str(self.package.path),
            "system": self.name,
            "algorithm": self.algorithm,
            "step": self.step,
            "start": self.start,
            "stop": self.stop,
            "order": list(self.order),
            "connections": [c.label() for c, _, _ in self.connections],
            "parameters": {c: dict(p) for c, p in self.parameters.items()},
            "versions": dict(_versions()),
            **({"wall_time_s": elapsed} if elapsed is not None else {}),
        }


def run(
    ssp: Path | str,
    *,
    ssv_files=(),
    sets=(),
    algorithm=None,
    order=None,
    step=None,
    stop=None,
    record=None,
    progress=None,
) -> pd.DataFrame:
    """Run an SSP (a .ssp file or an unpacked folder) and return the recorded table.

    The table has a `time` column and one column per connector, `component.connector`;
    `table.attrs` holds the metadata (system, parameters, algorithm, step, order, versions).
    """
    package = open_package(ssp)
    try:
        simulation = Simulation(package, ssv_files, sets, algorithm, order, step, stop, record)
        return simulation.run(progress)
    finally:
        package.close()
