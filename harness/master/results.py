"""Result files: CSV (time plus one column per connector) and a JSON sidecar of metadata.

Numbers are written with 17 significant digits, so a CSV round-trips exactly and the same
run gives byte-identical files; run-dependent figures (wall time) go to the JSON only.
The pair is written atomically (`harness.common.atomic.write_pair`): the CSV first, the JSON last,
carrying the CSV's sha256, which `read_csv` checks.
"""

import json
from pathlib import Path

import pandas as pd

from harness.common.atomic import DIGEST_KEY, check_pair, write_pair


def sidecar_of(path: Path | str) -> Path:
    """The metadata file beside a results CSV: `run.csv` -> `run.json`."""
    return Path(path).with_suffix(".json")


def write_csv(result: pd.DataFrame, path: Path) -> None:
    meta = {k: v for k, v in result.attrs.items() if k != "wall_time_s"}
    write_pair(
        path,
        sidecar_of(path),
        lambda tmp: result.to_csv(tmp, index=False, float_format="%.17g", lineterminator="\n"),
        meta,
    )


def read_csv(path: Path) -> pd.DataFrame:
    """The table with its metadata in `attrs`; a CSV whose sidecar names other bytes (an
    interrupted or mixed write) is refused before it is parsed."""
    sidecar = sidecar_of(path)
    meta = {}
    if sidecar.is_file():
        meta = json.loads(sidecar.read_text())
        check_pair(path, meta, sidecar)
        meta.pop(DIGEST_KEY, None)
    frame = pd.read_csv(path)
    frame.attrs.update(meta)
    return frame
