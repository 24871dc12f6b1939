"""Result files: CSV (time plus one column per connector) and a JSON sidecar of metadata.

Numbers are written with 17 significant digits, so a CSV round-trips exactly and the same
run gives byte-identical files; run-dependent figures (wall time) go to the JSON only.
"""

import json
from pathlib import Path

import pandas as pd


def write_csv(result: pd.DataFrame, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    result.to_csv(path, index=False, float_format="%.17g", lineterminator="\n")
    meta = {k: v for k, v in result.attrs.items() if k != "wall_time_s"}
    path.with_suffix(".json").write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")


def read_csv(path: Path) -> pd.DataFrame:
    frame = pd.read_csv(path)
    sidecar = Path(path).with_suffix(".json")
    if sidecar.is_file():
        frame.attrs.update(json.loads(sidecar.read_text()))
    return frame
