"""A thin fmpy host for one FMU instance: value references by name, FMU log captured.

fmpy's `FMU2Slave` is the FMI call layer; this adds what every caller here needs: names
instead of value references, the log callback (with fmpy's native proxy that formats the
variadic FMI logger arguments), and FMI failures turned into exceptions that carry the FMU's
own error message.

fmpy's native logger proxy (needed to format the variadic FMI logger arguments) forwards to
one process-global C pointer: the Python logger registered last. A logger that is garbage-
collected leaves that pointer dangling (the next FMU message crashes the process), and with
several instances every message goes to the newest one. So every instance here registers the
same permanent dispatcher and is told apart by its `componentEnvironment`, and
`rearm_logger_proxy()` points the proxy back at the dispatcher after calls such as
`fmpy.simulate_fmu` that register a temporary logger of their own.
"""

import contextlib
import functools
import itertools
import os
import shutil
from ctypes import byref, c_void_p
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    calloc,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    free,
)
from fmpy.logging import addLoggerProxy

from harness.master.fmu_log import FmuLog

_LOGS: dict[int, FmuLog] = {}
_ENVIRONMENTS = itertools.count(1)


def _dispatch(environment, instance_name, status, category, message) -> None:
    log = _LOGS.get(environment or 0)
    if log is not None:
        log(environment, instance_name, status, category, message)


_DISPATCH = fmi2CallbackLoggerTYPE(_dispatch)  # module-level: never garbage-collected


def _callbacks(environment: int) -> fmi2CallbackFunctions:
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = _DISPATCH
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    callbacks.componentEnvironment = c_void_p(environment)
    addLoggerProxy(byref(callbacks))
    return callbacks


def rearm_logger_proxy() -> None:
    """Point fmpy's global logger proxy back at the permanent dispatcher."""
    _callbacks(0)


@functools.lru_cache(maxsize=64)
def _description(path: str, _identity: tuple):
    return read_model_description(path)


def model_description(fmu: Path | str):
    """fmpy's model description of `fmu`, parsed once per file version: a run reads each
    FMU's twice (the master's checks, then the instance), a sweep once per point. Keyed by
    the file's inode, size and modification time, so a replaced FMU is read again."""
    status = os.stat(fmu)
    return _description(str(fmu), (status.st_ino, status.st_size, status.st_mtime_ns))


class FmuCallError(RuntimeError):
    """An FMI call returned a non-OK status; the message is the FMU's own, if it gave one."""

    def __init__(self, call: str, detail: str) -> None:
        super().__init__(f"{call}: {detail}")
        self.call = call
        self.detail = detail


class SlaveInstance:
    """One co-simulation instance of an FMU, instantiated with logging on."""

    def __init__(
        self,
        fmu: Path | str,
        instance_name: str = "instance",
        unzip_dir: str | None = None,
        echo: bool = False,
    ) -> None:
        self.fmu = Path(fmu)
        self.description = model_description(fmu)
        self._owns_unzip_dir = unzip_dir is None  # then close() removes the extraction
        self.unzip_dir = unzip_dir or extract(str(fmu))
        self.variables = {v.name: v for v in self.description.modelVariables}
        self.log = FmuLog(echo=echo)
        self._environment = next(_ENVIRONMENTS)
        _LOGS[self._environment] = self.log
        self._callbacks = _callbacks(self._environment)
        self.slave = FMU2Slave(
            guid=self.description.guid,
            unzipDirectory=self.unzip_dir,
            modelIdentifier=self.description.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        try:
            self._call(
                "fmi2Instantiate", self.slave.instantiate, callbacks=self._callbacks, loggingOn=True
            )
        except FmuCallError:
            self._forget()
            raise

    def _forget(self) -> None:
        """Drop the logger and the extraction this instance made."""
        _LOGS.pop(self._environment, None)
        if self._owns_unzip_dir:
            # The loaded binary stays mapped, and FMU code reads its files through the
            # instance's resources path only, so the copy can go (each run used to leave
            # one folder per instance in the temporary directory: gigabytes over a sweep).
            shutil.rmtree(self.unzip_dir, ignore_errors=True)

    def _call(self, name: str, function, *args, **kwargs):
        """Call an FMI function through fmpy, which raises on a status above fmi2Warning:
        that raises FmuCallError with the error the FMU logged during the call."""
        before = len(self.log.messages)
        try:
            return function(*args, **kwargs)
        except Exception as exc:
            raise FmuCallError(name, self.log.last_error(since=before) or str(exc)) from exc

    def vr(self, name: str) -> int:
        try:
            return self.variables[name].valueReference
        except KeyError:
            raise KeyError(f"{self.fmu.name} has no variable {name!r}") from None

    def set(self, **values: float) -> None:
        for name, value in values.items():
            var = self.variables.get(name)
            if var is None:
                raise KeyError(f"{self.fmu.name} has no variable {name!r}")
            if var.type == "Integer":
                self._call(
                    "fmi2SetInteger", self.slave.setInteger, [var.valueReference], [int(value)]
                )
            elif var.type == "Boolean":
                self._call(
                    "fmi2SetBoolean", self.slave.setBoolean, [var.valueReference], [bool(value)]
                )
            elif var.type == "String":
                self._call(
                    "fmi2SetString", self.slave.setString, [var.valueReference], [str(value)]
                )
            else:
                self._call("fmi2SetReal", self.slave.setReal, [var.valueReference], [float(value)])

    def get(self, *names: str) -> list[float]:
        return self._call("fmi2GetReal", self.slave.getReal, [self.vr(n) for n in names])

    def initialize(self, start_time: float = 0.0, **parameters: float) -> None:
        self.enter_initialization(start_time, **parameters)
        self.exit_initialization()

    def enter_initialization(self, start_time: float = 0.0, **parameters: float) -> None:
        """Set up the experiment, enter initialisation mode and set the start values."""
        self._call("fmi2SetupExperiment", self.slave.setupExperiment, startTime=start_time)
        self._call("fmi2EnterInitializationMode", self.slave.enterInitializationMode)
        self.set(**parameters)

    def exit_initialization(self) -> None:
        self._call("fmi2ExitInitializationMode", self.slave.exitInitializationMode)

    def step(self, time: float, step_size: float) -> None:
        self._call("fmi2DoStep", self.slave.doStep, time, step_size)

    def get_state(self):
        return self._call("fmi2GetFMUstate", self.slave.getFMUstate)

    def set_state(self, state) -> None:
        self._call("fmi2SetFMUstate", self.slave.setFMUstate, state)

    def serialize(self, state) -> bytes:
        return bytes(self._call("fmi2SerializeFMUstate", self.slave.serializeFMUstate, state))

    def deserialize(self, data: bytes):
        return self._call("fmi2DeSerializeFMUstate", self.slave.deSerializeFMUstate, data)

    def reset(self) -> None:
        self._call("fmi2Reset", self.slave.reset)

    def close(self) -> None:
        # Terminating a failed instance may fail too; freeing it is what matters.
        with contextlib.suppress(Exception):
            self.slave.terminate()
        self.slave.freeInstance()
        self._forget()

    def __enter__(self) -> "SlaveInstance":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
