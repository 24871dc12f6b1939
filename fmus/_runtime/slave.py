"""`ModelSlave`: turns a model class and its variable table into a pythonfmu co-simulation slave.

No exception ever leaves this class into pythonfmu's binary. pythonfmu 0.7.0 turns a Python
exception into fmi2Fatal, and its exception path corrupts the host process: it releases
Python references it does not own and, after fmi2FreeInstance, glibc reports heap corruption
(reproduced with a ten-line FMU whose `exit_initialization_mode` raises). So:

- a bad parameter (non-finite, out of range, inconsistent) makes initialisation fail
  *softly*: `fmi2ExitInitializationMode` logs the error (status fmi2Error, naming variable,
  value and allowed range) and latches the instance as failed; every later `fmi2DoStep`
  returns fmi2Discard and repeats the message. The FMI status of fmi2ExitInitializationMode
  itself is fmi2OK, because pythonfmu has no other way to return anything else; hosts that
  watch the log (our harness does) treat the error message as the failure;
- a refused step (non-finite or out-of-range input, a model error, a non-finite output)
  returns False, which pythonfmu maps to fmi2Discard with fmi2LastSuccessfulTime at the start
  of the step; the reason is logged with status fmi2Error and the state is left exactly as
  before, so the instance stays usable;
- get/set of an unknown value reference or of the wrong type logs an error and changes or
  returns nothing (0 for a get) instead of raising.
"""

import atexit
import ctypes
import hashlib
import math
import os
import sys
import uuid
from typing import Any, ClassVar
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real, String

from .model import Model, ModelError, all_finite
from .units import base_unit_attributes
from .variables import ParameterError, Variable, describe_failure

_PYTHONFMU_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}

_TEARDOWN_GUARDED = False


def _guard_library_teardown(resources: str | None, identifier: str) -> None:
    """Release pythonfmu's interpreter state before the process exits.

    pythonfmu 0.7.0's binary resets its global `pyState` from an ELF destructor that runs
    after the C++ exit handlers have destroyed that global: a use-after-free that corrupts
    the heap at exit (valgrind: invalid read in finalizePythonInterpreter; seen as
    "corrupted double-linked list" and SIGABRT after `fmpy simulate` wrote its results).
    Calling the binary's exported `finalizePythonInterpreter` from a Python exit hook
    releases the state while everything is alive, so the late reset finds nothing to free.
    Only in a Python host (a process with a command line): in an interpreter the binary
    embedded itself, the hook would run on the binary's own finalising thread.
    """
    global _TEARDOWN_GUARDED
    if _TEARDOWN_GUARDED or not sys.platform.startswith("linux") or not resources:
        return
    if not getattr(sys, "argv", None) or not sys.argv[0]:
        return
    binary = os.path.join(
        os.path.dirname(resources.rstrip("/")), "binaries", "linux64", f"{identifier}.so"
    )
    try:
        finalize = ctypes.CDLL(binary).finalizePythonInterpreter  # the loaded library
    except (OSError, AttributeError):
        return
    finalize.restype = None
    atexit.register(finalize)
    _TEARDOWN_GUARDED = True


#: What every FMU needs at run time, stated in its model description: the Python version
#: that built it (its shared library is what the linux64 binary shim loads, harness/shim.py).
REQUIREMENTS = (
    f"Needs Python {sys.version_info.major}.{sys.version_info.minor} "
    f"(on Linux its shared library libpython{sys.version_info.major}.{sys.version_info.minor}"
    ", loaded by any FMI host); standard library only, no third-party packages."
)


class ModelSlave(Fmi2Slave):
    """Base class of every FMU in this project; subclasses only declare.

    Subclasses set `model_class` (a `Model`), `variables` (a tuple of `Variable`) and the
    FMU metadata (`description`, `default_experiment`). Outputs are computed in `do_step`
    from the state at the end of the step with the inputs held over it, so no output depends
    directly on an input at the same communication point (declared as `dependencies=""`).
    """

    model_class: ClassVar[type[Model]]
    variables: ClassVar[tuple[Variable, ...]]
    author = "sma-cosim contributors"
    license = "MIT"
    version = "0.1.0"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._model: Model | None = None
        self._failure: str | None = None  # latched initialisation error
        self._values: dict[str, Any] = {v.name: v.start for v in self.variables}
        self._inputs = [v for v in self.variables if v.causality == "input"]
        self._parameters = [v for v in self.variables if v.causality == "parameter"]
        for var in self.variables:
            self.register_variable(self._pythonfmu_variable(var), nested=False)
        # value reference -> (variable, FMI type), for get/set without pythonfmu's per-call
        # isinstance chain and without its exceptions
        by_name = {v.name: v for v in self.variables}
        self._by_vr = {vr: by_name[sv.name] for vr, sv in self.vars.items()}
        _guard_library_teardown(self.resources, type(self).__name__)

    # --- variable plumbing -------------------------------------------------------------

    def _pythonfmu_variable(self, var: Variable):
        cls = _PYTHONFMU_TYPES[var.type]
        causality = Fmi2Causality[var.causality]
        initial = Fmi2Initial.calculated if var.causality == "output" else None
        return cls(
            var.name,
            causality=causality,
            variability=Fmi2Variability[var.fmi_variability],
            initial=initial,
            description=var.description,
            getter=lambda name=var.name: self._values[name],
            setter=lambda value, v=var: self._set(v, value),
        )

    def _get(self, kind: str, vrs) -> list:
        values = []
        initial = None
        for vr in vrs:
            var = self._by_vr.get(vr)
            if var is None or var.type != kind:
                self._error(f"fmi2Get{kind}: no {kind} variable with value reference {vr}")
                values.append("" if kind == "String" else 0)
                continue
            value = self._values[var.name]
            if value is None:  # not calculated yet: initialisation mode, or it failed
                if initial is None:
                    initial = self._initial_unknowns()
                value = initial.get(var.name, "" if kind == "String" else 0)
            values.append(value)
        return values

    def _initial_unknowns(self) -> dict[str, Any]:
        """Outputs before initialisation has finished, calculated from the parameters and
        inputs as they are now (FMI: outputs are initial unknowns, readable in initialisation
        mode; libcosim reads them there to set connected inputs). Empty if the model cannot be
        built from them yet (then 0: a None would leave a Python error set inside pythonfmu,
        which aborts libcosim's process): the reason is reported by
        fmi2ExitInitializationMode, as logged error, which hosts must watch."""
        try:
            params = {v.name: self._values[v.name] for v in self._parameters}
            outputs = self.model_class(params, log=lambda _message: None).step(
                self._input_values(), 0.0
            )
        except Exception:  # never into pythonfmu
            return {}
        return outputs if all_finite(outputs) is None else {}

    def _put(self, kind: str, vrs, values) -> None:
        for vr, value in zip(vrs, values, strict=False):
            var = self._by_vr.get(vr)
            if var is None or var.type != kind:
                self._error(f"fmi2Set{kind}: no {kind} variable with value reference {vr}")
            else:
                self._set(var, value)

    def get_real(self, vrs):
        return self._get("Real", vrs)

    def get_integer(self, vrs):
        return self._get("Integer", vrs)

    def get_boolean(self, vrs):
        return self._get("Boolean", vrs)

    def get_string(self, vrs):
        return self._get("String", vrs)

    def set_real(self, vrs, values):
        self._put("Real", vrs, values)

    def set_integer(self, vrs, values):
        self._put("Integer", vrs, values)

    def set_boolean(self, vrs, values):
        self._put("Boolean", vrs, values)

    def set_string(self, vrs, values):
        self._put("String", vrs, values)

    def _set(self, var: Variable, value: Any) -> None:
        if var.causality == "output":
            self._warn(f"{var.name} is an output and cannot be set")
            return
        if var.causality == "parameter" and self._model is not None:
            self._warn(
                f"parameter {var.name} is fixed after initialisation; "
                f"new value {value!r} ignored (still {self._values[var.name]!r})"
            )
            return
        try:
            self._values[var.name] = var.coerce(value)
        except (TypeError, ValueError):
            self._error(f"{var.name}: {value!r} is not a {var.type} value; ignored")

    def _warn(self, message: str) -> None:
        self.log(f"{self.instance_name}: {message}", Fmi2Status.warning)

    def _error(self, message: str) -> None:
        self.log(f"{self.instance_name}: {message}", Fmi2Status.error)

    # --- FMI life cycle ----------------------------------------------------------------

    def exit_initialization_mode(self) -> None:
        try:
            failure = self._initialise()
        except Exception as exc:  # a bug, not bad input: report it, never raise into C++
            failure = f"{type(exc).__name__}: {exc}"
        if failure is not None:
            self._failure = f"initialisation failed: {failure}"
            self._error(self._failure)

    def _initialise(self) -> str | None:
        """Build the model from the parameters; the reason it cannot be built, or None."""
        problems = [
            describe_failure(var, self._values[var.name], reason)
            for var in (*self._parameters, *self._inputs)
            if (reason := var.check(self._values[var.name])) is not None
        ]
        if problems:
            return "; ".join(problems)
        params = {v.name: self._values[v.name] for v in self._parameters}
        try:
            model = self.model_class(params, log=self._warn)
            outputs = model.step(self._input_values(), 0.0)
        except (ParameterError, ModelError) as exc:
            return str(exc)
        bad = all_finite(outputs)
        if bad is not None:
            return f"initial output {bad} = {outputs[bad]!r} is not finite"
        self._model = model
        self._values.update(outputs)
        return None

    def _input_values(self) -> dict[str, Any]:
        return {v.name: self._values[v.name] for v in self._inputs}

    def do_step(self, current_time: float, step_size: float) -> bool:
        model = self._model
        if model is None:
            self._error(self._failure or "doStep called before initialisation completed")
            return False
        if not (math.isfinite(step_size) and step_size > 0.0):
            self._error(f"communication step size {step_size!r} s must be finite and > 0")
            return False
        inputs = self._input_values()
        for var in self._inputs:
            reason = var.check(inputs[var.name])
            if reason is not None:
                self._error(
                    f"step at t = {current_time:.9g} s refused, state unchanged: "
                    + describe_failure(var, inputs[var.name], reason)
                )
                return False
        saved = model.snapshot()
        try:
            outputs = model.step(inputs, step_size)
        except Exception as exc:  # ModelError by design; anything else is a bug, reported
            model.restore(saved)
            reason = str(exc) if isinstance(exc, ModelError) else f"{type(exc).__name__}: {exc}"
            self._error(f"step at t = {current_time:.9g} s refused, state unchanged: {reason}")
            return False
        bad = all_finite(outputs)
        if bad is not None:
            model.restore(saved)
            self._error(
                f"step at t = {current_time:.9g} s refused, state unchanged: "
                f"output {bad} would be {outputs[bad]!r}"
            )
            return False
        self._values.update(outputs)
        return True

    # --- FMU state: the variable values plus the model's complete internal state ---------

    def _get_fmu_state(self) -> dict[str, Any]:
        return {
            "values": dict(self._values),
            "model": None if self._model is None else self._model.get_state(),
            "failure": self._failure,
        }

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        try:
            values = {name: state["values"][name] for name in self._values}
            model = self._model
            if state["model"] is not None:
                if model is None:
                    params = {v.name: values[v.name] for v in self._parameters}
                    model = self.model_class(params, log=self._warn)
                model.set_state(state["model"])
            failure = state.get("failure")
        except Exception as exc:  # a state from elsewhere: refuse it, keep ours
            self._error(f"FMU state not restored, state unchanged: {type(exc).__name__}: {exc}")
            return
        self._values = values
        self._model = None if state["model"] is None else model
        self._failure = failure

    # --- model description: units, ranges, structure (run at build time only) -----------

    def to_xml(self, model_options: dict[str, str] | None = None) -> Element:
        root = super().to_xml(model_options or {})
        root.set("guid", f"{{{self._build_guid()}}}")
        root.set("description", f"{root.get('description', '').strip()} {REQUIREMENTS}".strip())
        by_name = {v.name: v for v in self.variables}
        for element in root.iter("ScalarVariable"):
            var = by_name[element.get("name")]
            typed = element[0]
            if var.type in ("Real", "Integer"):
                if var.type == "Real" and var.unit:
                    typed.set("unit", var.unit)
                if math.isfinite(var.min) and not var.min_open:
                    typed.set("min", _number(var.min, var.type))
                if math.isfinite(var.max) and not var.max_open:
                    typed.set("max", _number(var.max, var.type))
        used = sorted({v.unit for v in self.variables if v.type == "Real" and v.unit})
        definitions = Element("UnitDefinitions")
        for name in used:
            unit = SubElement(definitions, "Unit", name=name)
            SubElement(unit, "BaseUnit", base_unit_attributes(name))
        if used:  # the schema wants at least one Unit in a UnitDefinitions element
            cosim = root.find("CoSimulation")
            root.insert(list(root).index(cosim) + 1, definitions)
        structure = root.find("ModelStructure")
        structure.clear()
        indices = [str(i + 1) for i, v in enumerate(self.variables) if v.causality == "output"]
        if indices:
            outputs = SubElement(structure, "Outputs")
            initial = SubElement(structure, "InitialUnknowns")
            for index in indices:
                SubElement(outputs, "Unknown", index=index, dependencies="")
                SubElement(initial, "Unknown", index=index)
        return root

    def _build_guid(self) -> uuid.UUID:
        """A GUID from the FMU's bundled sources, so identical sources give identical FMUs."""
        digest = hashlib.sha256(type(self).__name__.encode())
        if self.resources and os.path.isdir(self.resources):
            for folder, dirs, files in sorted(os.walk(self.resources)):
                dirs[:] = sorted(d for d in dirs if d != "__pycache__")
                for name in sorted(files):
                    path = os.path.join(folder, name)
                    digest.update(os.path.relpath(path, self.resources).encode())
                    with open(path, "rb") as handle:
                        digest.update(handle.read())
        return uuid.UUID(bytes=digest.digest()[:16], version=5)


def _number(value: float, kind: str) -> str:
    return str(int(value)) if kind == "Integer" else repr(float(value))
