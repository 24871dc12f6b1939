"""Regression references of a loop's outputs: create them from a run, check a run against them.

Files, in the layout of the FMI cross-check results (one folder, named by the loop):
- `<loop>_ref.csv`: `time` then one column per signal (`component.connector`), comma-
  separated, 8 significant digits, at a reduced rate (every `stride`-th communication point,
  the stride from 1, 2, 5, 10, 20, ... keeping at most 1001 rows, so a file stays far below
  the cross-check's 1 MB);
- `<loop>_ref.opt`: the cross-check options (StartTime, StopTime, StepSize, RelTol,
  OutputIntervalLength);
- `<loop>_ref.json`: the SSP's system and parameters, the master's algorithm, step and
  order, the tool versions, the git commit of the sources, and each signal's tolerances.

Default signals: every output that drives a connection (what each FMU hands on) plus the
true and measured strain. Tolerance: a stored sample y_ref(t) passes if the re-run, at some
time within +-`time_tol` of t (default one communication step), lies within
atol + rtol * |y_ref| of it; i.e. the re-run's full-rate samples over t +- time_tol give a
band [min - tol, max + tol] that must contain y_ref(t). So a step delayed by one sample
passes while a moved level does not. Defaults: rtol 1e-3, atol 1e-3 of the signal's span in
the reference. fmpy's `validate_result` was the model (a min/max tube around a signal); it
is not used as is because its band is 10 % of each signal's range and 10 % of samples may
lie outside it, far too loose to catch a 1 % change of a plant constant.
"""

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.ndimage import maximum_filter1d, minimum_filter1d

from harness.common.atomic import PairError, check_pair, save_figure, write_pair, write_text
from harness.references.tolerance import ATOL_OF_SPAN, RTOL

FORMAT = "sma-cosim reference 1"
MAX_ROWS = 1000  # intervals, so at most 1001 rows
EXTRA_SIGNALS = ("wire.strain", "daq.strain")


class ReferenceError(RuntimeError):
    pass


def default_signals(result: pd.DataFrame) -> list[str]:
    """Outputs driving a connection, plus true and measured strain, in column order."""
    sources = {c.split(" -> ")[0] for c in result.attrs.get("connections", [])}
    wanted = sources | set(EXTRA_SIGNALS)
    return [c for c in result.columns if c in wanted]


def stride_for(n_steps: int, max_rows: int = MAX_ROWS) -> int:
    """The smallest of 1, 2, 5, 10, 20, 50, ... that keeps at most max_rows intervals."""
    stride, k = 1, 0
    while n_steps // stride > max_rows:
        k += 1
        stride = (1, 2, 5)[k % 3] * 10 ** (k // 3)
    return stride


def paths(folder: Path | str, name: str) -> tuple[Path, Path, Path]:
    folder = Path(folder)
    return folder / f"{name}_ref.csv", folder / f"{name}_ref.json", folder / f"{name}_ref.opt"


def create(
    result: pd.DataFrame,
    folder: Path | str,
    name: str | None = None,
    signals: list[str] | None = None,
    rtol: float = RTOL,
    atol_of_span: float = ATOL_OF_SPAN,
    tolerances: dict[str, tuple[float, float]] | None = None,
    time_tol: float | None = None,
) -> Path:
    """Store a run as a reference; `tolerances` overrides (atol, rtol) per signal."""
    meta = result.attrs
    name = name or meta["system"]
    signals = signals or default_signals(result)
    missing = [s for s in signals if s not in result.columns]
    if missing:
        raise ReferenceError(f"--signals: no such connector(s) {', '.join(missing)}")
    unknown = set(tolerances or {}) - set(signals)
    if unknown:
        raise ReferenceError(f"--tol: {', '.join(sorted(unknown))} is not a stored signal")
    stride = stride_for(len(result) - 1)
    table = result[["time", *signals]].iloc[::stride]
    tol = {}
    for s in signals:
        y = table[s].to_numpy()
        span = float(np.max(y) - np.min(y))
        scale = span if span > 0 else max(abs(float(y[0])), 1e-9)
        atol, rel = (tolerances or {}).get(s, (atol_of_span * scale, rtol))
        tol[s] = {"atol": float(atol), "rtol": float(rel)}
    csv, sidecar, opt = paths(folder, name)
    step = float(meta["step"])
    info = {
        "format": FORMAT,
        "system": meta["system"],
        "ssp": Path(str(meta.get("ssp", ""))).name,
        "algorithm": meta["algorithm"],
        "step": step,
        "start": meta["start"],
        "stop": meta["stop"],
        "order": meta["order"],
        "stride": stride,
        "time_tolerance": float(time_tol if time_tol is not None else step),
        "parameters": meta["parameters"],
        "versions": meta["versions"],
        "source": _source_tree(),
        "signals": tol,
        "rows": len(table),
    }
    write_text(
        opt,
        f"StartTime,{meta['start']:g}\nStopTime,{meta['stop']:g}\nStepSize,{step:g}\n"
        f"RelTol,{rtol:g}\nOutputIntervalLength,{step * stride:g}\n",
    )
    # the CSV first, the JSON (with the CSV's sha256) last: never a mismatched pair
    write_pair(
        csv,
        sidecar,
        lambda tmp: table.to_csv(tmp, index=False, float_format="%.8g", lineterminator="\n"),
        info,
        indent=1,
    )
    return csv


def _source_tree() -> str | None:
    """The git commit the FMUs were built from (+ "-dirty" with uncommitted changes)."""
    import subprocess

    here = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(
            ["git", "describe", "--always", "--dirty", "--abbrev=12"],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=10,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    if commit.returncode != 0:
        return None
    return commit.stdout.strip() or None


@dataclass
class Reference:
    name: str
    table: pd.DataFrame
    info: dict

    @property
    def signals(self) -> list[str]:
        return list(self.info["signals"])


def load(folder: Path | str, name: str) -> Reference:
    """A stored reference, checked whole: a broken, truncated or mismatched CSV/JSON pair is
    refused naming the file, never compared (a truncated CSV would pass on what is left)."""
    csv, sidecar, _ = paths(folder, name)
    if not csv.is_file() or not sidecar.is_file():
        raise ReferenceError(
            f"{csv}: no reference for {name}; create it with "
            f"`sma-cosim reference create {name} --out {Path(folder)}`"
        )
    info = _read_info(sidecar)
    try:
        check_pair(csv, info, sidecar)
    except PairError as exc:
        raise ReferenceError(str(exc)) from None
    try:
        table = pd.read_csv(csv)
    except (OSError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise ReferenceError(f"{csv}: not a CSV table ({' '.join(str(exc).split())})") from None
    missing = [s for s in info["signals"] if s not in table.columns]
    if len(table.columns) == 0 or table.columns[0] != "time" or missing:
        raise ReferenceError(f"{csv}: expected columns time, {', '.join(info['signals'])}")
    _check_table(csv, table, info)
    return Reference(name, table, info)


def _read_info(sidecar: Path) -> dict:
    try:
        info = json.loads(sidecar.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ReferenceError(f"{sidecar}: not a JSON file ({' '.join(str(exc).split())})") from None
    if not isinstance(info, dict) or info.get("format") != FORMAT:
        raise ReferenceError(f"{sidecar}: not a {FORMAT!r} file")
    for key in ("step", "start", "stop", "time_tolerance", "stride"):
        value = info.get(key)
        number = isinstance(value, int | float) and not isinstance(value, bool)
        if not number or not math.isfinite(value):
            raise ReferenceError(f"{sidecar}: {key} = {value!r} is not a number")
    if not (info["step"] > 0 and info["stop"] > info["start"] and info["stride"] >= 1):
        raise ReferenceError(f"{sidecar}: step, start, stop or stride out of range")
    signals = info.get("signals")
    if not isinstance(signals, dict) or not signals:
        raise ReferenceError(f"{sidecar}: signals must map each signal to its tolerances")
    for signal, tol in signals.items():
        if not isinstance(tol, dict) or not all(
            isinstance(tol.get(k), int | float) and tol[k] >= 0 for k in ("atol", "rtol")
        ):
            raise ReferenceError(f"{sidecar}: signal {signal}: atol and rtol must be numbers >= 0")
    return info


def _check_table(csv: Path, table: pd.DataFrame, info: dict) -> None:
    """The CSV must hold every sample the JSON's run implies: the rows from start to stop
    at the stored stride, numeric, with the times where they belong."""
    bad = [c for c in table.columns if not pd.api.types.is_numeric_dtype(table[c])]
    if bad:
        raise ReferenceError(f"{csv}: column {bad[0]} holds values that are not numbers")
    n_steps = round((info["stop"] - info["start"]) / info["step"])
    stride = int(info["stride"])
    rows = n_steps // stride + 1
    if len(table) != rows or ("rows" in info and info["rows"] != rows):
        raise ReferenceError(
            f"{csv}: {len(table)} rows, but the run it records ({info['start']:g}-"
            f"{info['stop']:g} s every {info['step'] * stride:g} s) has {rows}: truncated or "
            "edited; create it again"
        )
    t = table["time"].to_numpy(dtype=float)
    expected = info["start"] + info["step"] * stride * np.arange(rows)
    off = np.abs(t - expected) > 1e-7 * np.maximum(1.0, np.abs(expected))
    if off.any():
        i = int(np.argmax(off))
        raise ReferenceError(f"{csv}: row {i + 2} has time {t[i]:g} s, expected {expected[i]:g} s")


@dataclass
class Verdict:
    signal: str
    passed: bool
    samples: int
    outside: int = 0
    worst: float = 0.0  # largest distance outside the band
    worst_time: float = math.nan
    note: str = ""
    band: tuple | None = None  # (time, lo, hi) of the re-run, for the plot

    def line(self) -> str:
        if self.note:
            return f"{self.signal:28s} FAIL  {self.note}"
        if self.passed:
            return f"{self.signal:28s} pass  {self.samples} samples within tolerance"
        return (
            f"{self.signal:28s} FAIL  {self.outside} of {self.samples} samples outside, "
            f"worst by {self.worst:.4g} at t = {self.worst_time:g} s"
        )


def compare(
    reference: Reference, result: pd.DataFrame, time_tol: float | None = None
) -> list[Verdict]:
    """Per-signal verdicts of a run against a reference."""
    info = reference.info
    t_ref = reference.table["time"].to_numpy()
    t = result["time"].to_numpy()
    if t[0] > t_ref[0] + 1e-9 or t[-1] < t_ref[-1] - 1e-9:
        return [
            Verdict(
                s,
                False,
                len(t_ref),
                note=f"run covers {t[0]:g}-{t[-1]:g} s, reference {t_ref[0]:g}-{t_ref[-1]:g} s",
            )
            for s in reference.signals
        ]
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    tau = info["time_tolerance"] if time_tol is None else time_tol
    size = 2 * round(tau / dt) + 1
    verdicts = []
    for s, tol in info["signals"].items():
        if s not in result.columns:
            verdicts.append(Verdict(s, False, len(t_ref), note="missing from the run"))
            continue
        y = result[s].to_numpy(dtype=float)
        lo_run = minimum_filter1d(y, size=size, mode="nearest")
        hi_run = maximum_filter1d(y, size=size, mode="nearest")
        y_ref = reference.table[s].to_numpy(dtype=float)
        width = tol["atol"] + tol["rtol"] * np.abs(y_ref)
        lo = np.interp(t_ref, t, lo_run) - width
        hi = np.interp(t_ref, t, hi_run) + width
        excess = np.maximum(lo - y_ref, y_ref - hi)
        bad = ~(excess <= 0)  # NaN counts as outside
        verdict = Verdict(s, not bad.any(), len(t_ref), int(bad.sum()))
        if bad.any():
            excess = np.where(np.isnan(excess), np.inf, excess)
            i = int(np.argmax(excess))
            verdict.worst, verdict.worst_time = float(excess[i]), float(t_ref[i])
            verdict.band = (t_ref, lo, hi)
        verdicts.append(verdict)
    return verdicts


def parameter_changes(reference: Reference, result: pd.DataFrame) -> list[str]:
    """`component.parameter: reference -> run` for every parameter that differs."""
    old, new = reference.info.get("parameters", {}), result.attrs.get("parameters", {})
    lines = []
    for comp in sorted(set(old) | set(new)):
        a, b = old.get(comp, {}), new.get(comp, {})
        for key in sorted(set(a) | set(b)):
            if a.get(key) != b.get(key):
                lines.append(f"{comp}.{key}: {a.get(key, '(unset)')} -> {b.get(key, '(unset)')}")
    return lines


def plot_failures(
    reference: Reference, result: pd.DataFrame, verdicts: list[Verdict], folder: Path | str
) -> list[Path]:
    """One PNG per failing signal: reference samples, the run, and the tolerance band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = Path(folder)
    written = []
    for v in verdicts:
        if v.passed or v.signal not in result.columns:
            continue
        fig, (ax, dev) = plt.subplots(
            2, 1, figsize=(10, 6), sharex=True, constrained_layout=True, height_ratios=(3, 2)
        )
        t_ref, lo, hi = v.band
        y_ref = reference.table[v.signal].to_numpy()
        y_run = np.interp(t_ref, result["time"], result[v.signal])
        outside = ~((lo <= y_ref) & (y_ref <= hi))
        ax.plot(result["time"], result[v.signal], color="tab:blue", lw=0.8, label="run")
        ax.plot(t_ref, y_ref, "k.", ms=2.5, label="reference")
        ax.plot(t_ref[outside], y_ref[outside], "rx", ms=5, label="outside the band")
        unit = result.attrs.get("units", {}).get(v.signal)  # the master records them
        ax.set_ylabel(f"{v.signal} ({unit})" if unit else f"{v.signal} (no unit)")
        ax.set_title(
            f"{reference.name}: {v.signal}, {v.outside} of {v.samples} reference samples outside"
        )
        dev.fill_between(
            t_ref, lo - y_run, hi - y_run, color="tab:green", alpha=0.3, label="tolerance band"
        )
        dev.plot(t_ref, y_ref - y_run, "k.", ms=2.5, label="reference - run")
        dev.plot(t_ref[outside], (y_ref - y_run)[outside], "rx", ms=5)
        dev.set_ylabel(f"reference - run ({unit})" if unit else "reference - run")
        dev.set_xlabel("time (s)")
        for a in (ax, dev):
            a.grid(alpha=0.3)
            a.legend(loc="best", fontsize=8)
        png = folder / f"{reference.name}_{v.signal.replace('.', '_')}.png"
        save_figure(fig, png, dpi=100)
        written.append(png)
    return written


def run_options(reference: Reference) -> dict:
    """The master options that reproduce the reference's run (algorithm, step, stop)."""
    info = reference.info
    return {"algorithm": info["algorithm"], "step": info["step"], "stop": info["stop"]}
