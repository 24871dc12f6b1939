"""Checks of output paths done before any work starts: a run, characterisation or sweep
whose results could not be written fails at once, in one line, with nothing written.
(Parameter names and values are checked by the master, and for sweeps by
`harness.sweeps.check`, against the FMUs' model descriptions before the first FMU call.)
"""

import os
from pathlib import Path

from harness.common.errors import UsageError

#: Figure formats the plot options accept, each one matplotlib writes.
IMAGE_SUFFIXES = (".png", ".pdf", ".svg", ".svgz", ".eps", ".ps", ".jpg", ".jpeg", ".tif")


def _writable_folder(path: Path, option: str) -> None:
    """The nearest existing ancestor of `path` must be a folder this process may write in."""
    for parent in path.absolute().parents:
        if parent.exists():
            if not parent.is_dir():
                raise UsageError(f"{option} {path}: {parent} is not a folder")
            if not os.access(parent, os.W_OK | os.X_OK):
                raise UsageError(f"{option} {path}: {parent} is not writable")
            return


def output_csv(text: str, option: str = "--out") -> Path:
    """A results CSV, whose JSON sidecar goes beside it (`run.csv` + `run.json`)."""
    from harness.master.results import sidecar_of

    path = Path(text)
    if path.suffix.lower() != ".csv":
        raise UsageError(
            f"{option} {text}: a results file must end in .csv "
            "(its metadata is written beside it with the suffix .json)"
        )
    for target in (path, sidecar_of(path)):
        if target.is_dir():
            raise UsageError(f"{option} {text}: {target} is a folder")
    _writable_folder(path, option)
    return path


def output_image(text: str, option: str = "--plot") -> Path:
    path = Path(text)
    if path.suffix.lower() not in IMAGE_SUFFIXES:
        raise UsageError(
            f"{option} {text}: unknown figure format {path.suffix or '(none)'!r}; "
            f"use one of {', '.join(IMAGE_SUFFIXES)}"
        )
    if path.is_dir():
        raise UsageError(f"{option} {text}: is a folder")
    _writable_folder(path, option)
    return path


def output_folder(text: str, option: str = "--out") -> Path:
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise UsageError(f"{option} {text}: is a file, not a folder")
    _writable_folder(path / "x", option)
    return path
