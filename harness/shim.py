"""The FMUs' Linux binary shim (`fmus/_shim/fmi2_shim.c`): compile it and put it in an FMU.

pythonfmu 0.7's Linux binary only loads into a process that already holds the Python C API.
The shim becomes `binaries/linux64/<modelIdentifier>.so`, pythonfmu's binary moves beside it
as `<modelIdentifier>.pythonfmu.so`, and any FMI host can load the FMU: the shim loads the
Python library first when the host has none (see the C source for the rules). Which Python:
the one that builds the FMU, because its standard library is what the FMU code was checked
against; its library path is recorded in the shim at compile time.
"""

import functools
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

import fmpy

from .paths import FMU_SOURCES

SHIM_SOURCE = FMU_SOURCES / "_shim" / "fmi2_shim.c"
FMI_HEADERS = Path(fmpy.__file__).parent / "c-code"
REAL_SUFFIX = ".pythonfmu.so"  # the C source's REAL_SUFFIX
ENV_VAR = "SMA_COSIM_LIBPYTHON"  # the C source's SHIM_ENV


class ShimError(RuntimeError):
    pass


@dataclass(frozen=True)
class PythonLibrary:
    """Where a non-Python host finds the Python library the FMUs run on."""

    version: str  # "3.11"
    soname: str  # "libpython3.11.so.1.0", looked up on the default search path
    path: str  # absolute path recorded at build time ("" if this Python has none)


def build_python() -> PythonLibrary:
    """The Python library of the interpreter running the build."""
    version = f"{sys.version_info.major}.{sys.version_info.minor}"
    soname = sysconfig.get_config_var("INSTSONAME") or f"libpython{version}.so.1.0"
    path = ""
    if sysconfig.get_config_var("Py_ENABLE_SHARED"):
        candidate = Path(sysconfig.get_config_var("LIBDIR") or "") / soname
        if candidate.is_file():
            path = str(candidate)
    return PythonLibrary(version, soname, path)


def compiler() -> str:
    """The C compiler: $CC, cc or gcc."""
    for name in filter(None, (os.environ.get("CC"), "cc", "gcc")):
        found = shutil.which(name)
        if found:
            return found
    raise ShimError(
        "no C compiler (cc, gcc or $CC) to build the FMU binary shim; install one "
        "(Debian: apt-get install gcc)"
    )


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


@functools.lru_cache(maxsize=8)
def _compiled(library: PythonLibrary, source_mtime: float) -> bytes:
    with tempfile.TemporaryDirectory(prefix="sma_cosim_shim_") as tmp:
        out = Path(tmp) / "shim.so"
        command = [
            compiler(),
            "-std=c11",
            "-O2",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-fPIC",
            "-shared",
            "-fvisibility=hidden",
            f"-I{FMI_HEADERS}",
            f"-DSHIM_LIBPYTHON_PATH={_c_string(library.path)}",
            f"-DSHIM_LIBPYTHON_SONAME={_c_string(library.soname)}",
            f"-DSHIM_PYTHON_VERSION={_c_string(library.version)}",
            "-o",
            str(out),
            str(SHIM_SOURCE),
            "-ldl",
            "-pthread",
        ]
        done = subprocess.run(command, capture_output=True, text=True)
        if done.returncode != 0:
            raise ShimError(f"{SHIM_SOURCE}: compilation failed: {done.stderr.strip()}")
        return out.read_bytes()


def compile_shim(library: PythonLibrary | None = None) -> bytes:
    """The shim's shared library for `library` (default: the building Python's)."""
    return _compiled(library or build_python(), SHIM_SOURCE.stat().st_mtime)


def install(fmu: Path, identifier: str, library: PythonLibrary | None = None) -> None:
    """Rewrite `fmu` with the shim as its linux64 binary and pythonfmu's binary beside it."""
    binary = f"binaries/linux64/{identifier}.so"
    moved = f"binaries/linux64/{identifier}{REAL_SUFFIX}"
    shim = compile_shim(library)
    rewritten = fmu.with_suffix(".shim.tmp")
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(rewritten, "w", zipfile.ZIP_DEFLATED) as dst:
        names = src.namelist()
        if binary not in names:
            raise ShimError(f"{fmu}: has no {binary} to put the shim in front of")
        for info in src.infolist():
            data = src.read(info)
            if info.filename == binary:
                moved_info = zipfile.ZipInfo(moved, info.date_time)
                moved_info.external_attr = info.external_attr
                dst.writestr(moved_info, data, zipfile.ZIP_DEFLATED)
                shim_info = zipfile.ZipInfo(binary, info.date_time)
                shim_info.external_attr = info.external_attr
                dst.writestr(shim_info, shim, zipfile.ZIP_DEFLATED)
            else:
                dst.writestr(info, data)
    rewritten.replace(fmu)
