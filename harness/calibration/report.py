"""What a calibration writes: the SSV parameter set of the fitted values, `parameters.csv`
(initial, fitted, bounds, the physical range), `rows.csv` (each target against its initial
and fitted value), `report.md` (both tables) and one plot per loop (the command and the
response at the initial and the fitted values, and any measured series)."""

import math
from pathlib import Path

import pandas as pd

from harness.ssp import ssv


def _fmt(value) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "never"
    return f"{value:.3g}"


def target_rows(evaluator, initial, best) -> list[dict]:
    rows = []
    for t in evaluator.metric_targets:
        fitted = evaluator.simulated(t, best)
        start = evaluator.simulated(t, initial)
        if t.metric in ("rise", "settle"):
            ok30 = fitted is not None and abs(fitted / t.value - 1.0) <= 0.3
            ok2 = fitted is not None and 0.5 <= fitted / t.value <= 2.0
            verdict = "within 30 %" if ok30 else ("within x2" if ok2 else "off")
        elif t.metric == "ss_err":
            verdict = "within 2 %" if fitted is not None and abs(fitted - t.value) <= 2 else "off"
        else:
            verdict = (
                "within 10 pts" if fitted is not None and abs(fitted - t.value) <= 10 else "off"
            )
        rows.append(
            {
                "loop": t.loop,
                "step": t.label or str(t.step),
                "metric": t.metric,
                "target": t.value,
                "initial": start,
                "fitted": fitted,
                "verdict": verdict,
            }
        )
    for s in evaluator.series_targets:
        for label, entry in (("initial", initial), ("fitted", best)):
            r = s.residuals(entry.series[s.loop]) / max(s.weight, 1e-12)
            rows_ = {"loop": s.loop, "step": s.path.name, "metric": "rms / range"}
            rows_[label] = float(math.sqrt(float((r**2).sum())))
            if label == "initial":
                pending = rows_
            else:
                pending["fitted"] = rows_["fitted"]
                pending.update(target=0.0, verdict="")
                rows.append(pending)
    return rows


def write_outputs(out, name, specs, values, initial, best, evaluator, ssps, series, plots):
    out = Path(out)
    ssv.write(
        out / f"{name}.ssv",
        name,
        {k: float(v) for k, v in values.items()},
        f"sma-cosim calibrate: {', '.join(ssps)} (cost {best.cost:.4g})",
    )
    params = pd.DataFrame(
        [
            {
                "parameter": p.name,
                "initial": p.initial,
                "fitted": values[p.name],
                "low": p.low,
                "high": p.high,
                "range_min": p.table[0],
                "range_max": p.table[1],
                "at_bound": bool(
                    math.isclose(values[p.name], p.low, rel_tol=1e-3)
                    or math.isclose(values[p.name], p.high, rel_tol=1e-3)
                ),
            }
            for p in specs
        ]
    )
    params.to_csv(out / "parameters.csv", index=False)
    rows = target_rows(evaluator, initial, best)
    pd.DataFrame(rows).to_csv(out / "rows.csv", index=False)
    lines = [
        f"# Calibration `{name}`",
        "",
        f"Loops: {', '.join(ssps)}. Cost (half the sum of squared weighted residuals): "
        f"{initial.cost:.4g} at the initial values, {best.cost:.4g} fitted, "
        f"{len(evaluator.history)} evaluations.",
        "",
        "| parameter | initial | fitted | bounds | physical range | at a bound |",
        "|---|---|---|---|---|---|",
    ]
    for r in params.to_dict("records"):
        lines.append(
            f"| {r['parameter']} | {r['initial']:.5g} | {r['fitted']:.5g} | "
            f"{r['low']:.5g}..{r['high']:.5g} | {r['range_min']:.5g}..{r['range_max']:.5g} | "
            f"{'yes' if r['at_bound'] else ''} |"
        )
    lines += ["", "| loop | step | metric | target | initial | fitted | verdict |"]
    lines.append("|---|---|---|---|---|---|---|")
    for r in rows:
        lines.append(
            f"| {r['loop']} | {r['step']} | {r['metric']} | {_fmt(r['target'])} | "
            f"{_fmt(r['initial'])} | {_fmt(r['fitted'])} | {r['verdict']} |"
        )
    if plots:
        for loop in ssps:
            png = _plot(out, loop, evaluator, initial, best)
            if png is not None:
                lines += ["", f"![{loop}]({png.name})"]
    (out / "report.md").write_text("\n".join(lines) + "\n")
    return rows


def _plot(out: Path, loop: str, evaluator, initial, best) -> Path | None:
    """Command and response at the initial and the fitted values (series need
    --series for the loop, or are rerun here from the cache)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frames = {}
    for label, entry in (("initial", initial), ("fitted", best)):
        frame = entry.series.get(loop)
        if frame is None:
            frame = _rerun(evaluator, loop, entry.values)
        frames[label] = frame
    if any(f is None for f in frames.values()):
        return None
    fitted = frames["fitted"]
    signal = next(
        (c for c in ("wire.strain", "wire.resistance", "wire.power") if c in fitted), None
    )
    if signal is None or "command.command" not in fitted:
        return None
    fig, ax = plt.subplots(figsize=(9, 4), constrained_layout=True)
    ax.plot(fitted["time"], fitted["command.command"], "k--", lw=1, label="command")
    ax.plot(frames["initial"]["time"], frames["initial"][signal], color="tab:gray", label="initial")
    ax.plot(fitted["time"], fitted[signal], color="tab:green", label="fitted")
    for s in evaluator.series_targets:
        if s.loop == loop and signal in s.table:
            ax.plot(s.table["time"], s.table[signal], ".", ms=2, color="tab:red", label="measured")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(signal)
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(f"{loop}: calibration")
    png = out / f"{loop}.png"
    fig.savefig(png, dpi=100)
    plt.close(fig)
    return png


def _rerun(evaluator, loop: str, values: dict):
    from harness.master.algorithm import run

    try:
        return run(
            evaluator.ssps[loop],
            ssv_files=evaluator.ssv_files,
            sets=[f"{k}={v!r}" for k, v in {**evaluator.sets, **values}.items()],
            stop=evaluator.stop,
        )
    except Exception:  # a plot is not worth failing the calibration for
        return None
