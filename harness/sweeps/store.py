"""Where a sweep keeps its results so that nothing is lost and nothing is counted twice.

Each finished point (succeeded or failed) is one small JSON file, `points/<index>.json`,
written to a temporary name and renamed into place (atomic on one file system): a killed
sweep leaves only whole files. A rerun reuses a point whose file carries the same key (same
SSP bytes, values and options) and runs the rest; the summary is merged from these files at
the end, one row per point of the current definition, so a row can never appear twice.
Time series (`--keep-series`) go to `series/<index>.parquet` the same way.
"""

import json
import math
import os
from pathlib import Path

import pandas as pd

SUMMARY = "summary.parquet"


def _clean(value):
    """JSON has no NaN: store it as null (read back as NaN)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


class PointStore:
    def __init__(self, out: Path | str) -> None:
        self.out = Path(out)
        self.points = self.out / "points"
        self.series = self.out / "series"

    def _path(self, index: int) -> Path:
        return self.points / f"{index:06d}.json"

    def finished(self, index: int, key: str) -> dict | None:
        """The stored row of a finished point with this key, else None."""
        path = self._path(index)
        if not path.is_file():
            return None
        try:
            row = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            return None  # unreadable: run the point again, the new file replaces it
        if row.get("key") != key:
            return None
        return {k: math.nan if v is None and k != "error" else v for k, v in row.items()}

    def save(self, row: dict, series: pd.DataFrame | None = None) -> None:
        index = int(row["point"])
        if series is not None:
            self.series.mkdir(parents=True, exist_ok=True)
            target = self.series / f"{index:06d}.parquet"
            tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp")
            series.attrs = {}
            series.to_parquet(tmp, index=False)
            os.replace(tmp, target)
        self.points.mkdir(parents=True, exist_ok=True)
        target = self._path(index)
        tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps({k: _clean(v) for k, v in row.items()}))  # keeps column order
        os.replace(tmp, target)

    def summary(self, rows: list[dict], columns: list[str], csv: bool = False) -> pd.DataFrame:
        """One row per point, in point order, with the given leading columns; written as
        summary.parquet (and summary.csv on request)."""
        rows = sorted(rows, key=lambda r: r["point"])
        frame = pd.DataFrame(rows)
        ok_first = sorted(rows, key=lambda r: r.get("status") != "ok")  # stable: point order
        order = list(dict.fromkeys(k for r in ok_first for k in r))
        rest = [c for c in order if c not in columns and c not in ("key", "wall_s")]
        frame = frame[[c for c in columns if c in frame.columns] + rest + ["wall_s"]]
        for c in frame.columns:  # Parquet wants one type per column: a mixed one as text
            if frame[c].dtype == object and len({type(v) for v in frame[c].dropna()}) > 1:
                frame[c] = frame[c].map(lambda v: v if v is None else str(v))
        self.out.mkdir(parents=True, exist_ok=True)
        tmp = self.out / f".{SUMMARY}.{os.getpid()}.tmp"
        frame.to_parquet(tmp, index=False)
        os.replace(tmp, self.out / SUMMARY)
        if csv:
            frame.to_csv(self.out / "summary.csv", index=False, float_format="%.17g")
        return frame
