"""The points of a sweep: a full-factorial grid or a table of samples, each point a dict of
`component.variable` -> value, identified by a key that changes whenever anything that
decides the point's result changes (the SSP's bytes, the values, the run options)."""

import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path

import pandas as pd


class SweepError(ValueError):
    """A bad sweep definition; the message names the grid text, file or column at fault."""


@dataclass(frozen=True)
class Point:
    index: int
    values: dict  # component.variable -> value (float, int, bool or str)

    def sets(self) -> list[str]:
        """The point as the master's `--set` overrides."""
        return [f"{name}={_text(value)}" for name, value in self.values.items()]


def _text(value) -> str:
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _check_name(name: str, where: str) -> str:
    name = name.strip()
    component, _, variable = name.partition(".")
    if not component or not variable:
        raise SweepError(f"{where}: parameter {name!r} must be named component.variable")
    return name


def _value(text: str, where: str):
    text = text.strip()
    if not text:
        raise SweepError(f"{where}: empty value")
    try:
        number = float(text)
    except ValueError:
        return text  # a String or Boolean parameter; the master coerces and checks it
    if not math.isfinite(number):
        raise SweepError(f"{where}: value {text!r} is not finite")
    return number


def parse_grid(texts: list[str]) -> dict[str, list]:
    """`comp.var=v1,v2,...` per axis -> {name: values}, in the order given."""
    axes: dict[str, list] = {}
    for text in texts:
        where = f"--grid {text!r}"
        name, sep, values = text.partition("=")
        if not sep:
            raise SweepError(f"{where}: expected component.variable=v1,v2,...")
        name = _check_name(name, where)
        if name in axes:
            raise SweepError(f"{where}: {name} is swept twice")
        parsed = [_value(v, where) for v in values.split(",")]
        if len(set(map(_text, parsed))) != len(parsed):
            raise SweepError(f"{where}: repeated value")
        axes[name] = parsed
    if not axes:
        raise SweepError("no --grid axis given")
    return axes


def grid_points(axes: dict[str, list]) -> list[Point]:
    """Full factorial: the first axis varies slowest."""
    names = list(axes)
    return [
        Point(i, dict(zip(names, combo, strict=True)))
        for i, combo in enumerate(itertools.product(*axes.values()))
    ]


def sample_points(path: Path | str) -> list[Point]:
    """One point per row of a CSV whose header names the parameters (component.variable)."""
    path = Path(path)
    if not path.is_file():
        raise SweepError(f"{path}: no such sample table")
    try:
        table = pd.read_csv(path, dtype=str, keep_default_na=False)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise SweepError(f"{path}: not a CSV table ({' '.join(str(exc).split())})") from None
    if table.empty:
        raise SweepError(f"{path}: no sample rows")
    names = [_check_name(str(c), f"{path}: column") for c in table.columns]
    if len(set(names)) != len(names):
        raise SweepError(f"{path}: a parameter column appears twice")
    points = []
    for row, values in enumerate(table.itertuples(index=False), start=2):
        parsed = {
            name: _value(str(v), f"{path}: line {row}, column {name}")
            for name, v in zip(names, values, strict=True)
        }
        points.append(Point(row - 2, parsed))
    return points


def file_digest(path: Path | str) -> str:
    """sha256 of a file (a folder: of its files' paths and bytes, in sorted order)."""
    path = Path(path)
    digest = hashlib.sha256()
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for f in files:
        if path.is_dir():
            digest.update(str(f.relative_to(path)).encode())
        digest.update(f.read_bytes())
    return digest.hexdigest()


def point_key(point: Point, ssp_digest: str, options: dict) -> str:
    """What decides the point's result; a finished point is reused only if its key matches."""
    text = json.dumps(
        {"ssp": ssp_digest, "values": point.values, "options": options},
        sort_keys=True,
        default=str,
    )
    return hashlib.sha256(text.encode()).hexdigest()[:16]
