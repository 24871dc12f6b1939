"""Where a sweep keeps its results so that nothing is lost and nothing is counted twice.

Each finished point (succeeded or failed) is one small JSON file, `points/<index>.json`,
written atomically (harness.common.atomic): a killed sweep leaves only whole files. A rerun reuses
a point whose file carries the same key (same SSP bytes, values and options) and runs the
rest; a file that cannot be read, is no row, or names another point is run again and said
so, never trusted. The summary is merged from these files at the end, one row per point of
the current definition, so a row can never appear twice.
Time series (`--keep-series`) go to `series/<index>.parquet` the same way.
"""

import json
import math
from pathlib import Path

import pandas as pd

from harness.common.atomic import replacing, write_text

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
        self.rejected: list[str] = []  # point files found unusable, with the reason

    def _path(self, index: int) -> Path:
        return self.points / f"{index:06d}.json"

    def finished(self, index: int, key: str) -> dict | None:
        """The stored row of a finished point with this key, else None. A file that cannot
        be read, is not a row, or belongs to another point counts as not done: the point
        runs again and its new file replaces this one; `rejected` says which and why."""
        path = self._path(index)
        if not path.is_file():
            return None
        try:
            row = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            return self._reject(path, f"unreadable ({type(exc).__name__})")
        if not isinstance(row, dict):
            return self._reject(path, f"holds a JSON {type(row).__name__}, not a point's row")
        if row.get("point") != index or isinstance(row.get("point"), bool):
            return self._reject(path, f"its point field is {row.get('point')!r}, not {index}")
        if row.get("key") != key:
            return None  # another definition of this point: an expected rerun
        if row.get("status") not in ("ok", "failed"):
            return self._reject(path, f"its status is {row.get('status')!r}")
        return {k: math.nan if v is None and k != "error" else v for k, v in row.items()}

    def _reject(self, path: Path, reason: str) -> None:
        self.rejected.append(f"{path}: {reason}")
        return None

    def save(self, row: dict, series: pd.DataFrame | None = None) -> None:
        index = int(row["point"])
        if series is not None:
            series.attrs = {}
            with replacing(self.series / f"{index:06d}.parquet") as tmp:
                series.to_parquet(tmp, index=False)
        # keeps column order
        write_text(self._path(index), json.dumps({k: _clean(v) for k, v in row.items()}))

    def summary(self, rows: list[dict], columns: list[str], csv: bool = False) -> pd.DataFrame:
        """One row per point, in point order, with the given leading columns; written as
        summary.parquet (and summary.csv on request)."""
        rows = sorted(rows, key=lambda r: r["point"])
        frame = pd.DataFrame(rows)
        if "wall_s" not in frame.columns:  # no point reached a worker that could run it
            frame["wall_s"] = math.nan
        ok_first = sorted(rows, key=lambda r: r.get("status") != "ok")  # stable: point order
        order = list(dict.fromkeys(k for r in ok_first for k in r))
        rest = [c for c in order if c not in columns and c not in ("key", "wall_s")]
        frame = frame[[c for c in columns if c in frame.columns] + rest + ["wall_s"]]
        for c in frame.columns:  # Parquet wants one type per column: a mixed one as text
            if frame[c].dtype == object and len({type(v) for v in frame[c].dropna()}) > 1:
                frame[c] = frame[c].map(lambda v: v if v is None else str(v))
        with replacing(self.out / SUMMARY) as tmp:
            frame.to_parquet(tmp, index=False)
        if csv:
            with replacing(self.out / "summary.csv") as tmp:
                frame.to_csv(tmp, index=False, float_format="%.17g")
        return frame
