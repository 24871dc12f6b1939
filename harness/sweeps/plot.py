"""The picture of a sweep: a heat map of one metric over two swept parameters (grid cells
annotated with their values, failed points marked), a line plot over one, and for a sample
table with two or more parameters a scatter over the first two, coloured by the metric.

Points where a step never settled are marked (hatched cells, red rings): their metric can
look best (a small overshoot, a short rise) precisely because the loop never got there."""

import math
from pathlib import Path

import numpy as np
import pandas as pd

from harness.common.atomic import save_figure
from harness.sweeps.points import SweepError
from harness.sweeps.scalars import UNITS


def _axis_label(name: str) -> str:
    return name


def _hatched(j: int, i: int):
    from matplotlib.patches import Rectangle

    return Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, hatch="///", edgecolor="tab:red", lw=0)


def plot_summary(
    summary: pd.DataFrame, parameters: list[str], metric: str, png: Path | str, title: str = ""
) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if metric not in summary.columns:
        numeric = [c for c in summary.columns if pd.api.types.is_numeric_dtype(summary[c])]
        raise SweepError(f"--plot-metric {metric!r}: not a summary column ({', '.join(numeric)})")
    png = Path(png)
    ok = summary["status"] == "ok"
    values = summary[metric].where(ok).astype(float)
    unsettled = ok & (summary["unsettled"] > 0) if "unsettled" in summary.columns else ok & False
    marks = "a step never settled within 2 %"
    label = f"{metric} ({UNITS[metric]})" if metric in UNITS else metric
    fig, ax = plt.subplots(figsize=(7.5, 5.5), constrained_layout=True)
    if len(parameters) == 1:
        x = summary[parameters[0]].astype(float)
        order = np.argsort(x.to_numpy())
        ax.plot(x.iloc[order], values.iloc[order], "o-", color="tab:blue", label=metric)
        if unsettled.any():
            ax.plot(
                x[unsettled],
                values[unsettled],
                "o",
                ms=12,
                mfc="none",
                mec="tab:red",
                label=f"unsettled: {marks}",
            )
        for n, xi in enumerate(x[~ok]):
            ax.axvline(xi, color="tab:red", ls=":", lw=1, label="failed" if n == 0 else None)
        if unsettled.any() or (~ok).any():
            ax.legend(loc="best", fontsize=8)
        ax.set_xlabel(_axis_label(parameters[0]))
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    else:
        px, py = parameters[0], parameters[1]
        xs = sorted(summary[px].astype(float).unique())
        ys = sorted(summary[py].astype(float).unique())
        is_grid = len(parameters) == 2 and len(xs) * len(ys) == len(summary)
        if is_grid:
            cells = np.full((len(ys), len(xs)), math.nan)
            failed = np.zeros_like(cells, dtype=bool)
            open_ = np.zeros_like(cells, dtype=bool)
            rows = zip(summary.iterrows(), values, ok, unsettled, strict=True)
            for (_, r), v, good, never in rows:
                i, j = ys.index(float(r[py])), xs.index(float(r[px]))
                cells[i, j] = v
                failed[i, j] = not good
                open_[i, j] = bool(never)
            image = ax.imshow(cells, origin="lower", cmap="viridis", aspect="auto")
            ax.set_xticks(range(len(xs)), [f"{v:g}" for v in xs])
            ax.set_yticks(range(len(ys)), [f"{v:g}" for v in ys])
            finite = cells[np.isfinite(cells)]
            middle = (finite.min() + finite.max()) / 2 if finite.size else 0.0
            for i in range(len(ys)):
                for j in range(len(xs)):
                    text = (
                        "failed"
                        if failed[i, j]
                        else ("n/a" if math.isnan(cells[i, j]) else f"{cells[i, j]:.3g}")
                    )
                    color = "white" if failed[i, j] or not cells[i, j] > middle else "black"
                    if open_[i, j]:
                        text += "\nunsettled"
                        ax.add_patch(_hatched(j, i))
                    ax.text(j, i, text, ha="center", va="center", color=color, fontsize=9)
            if open_.any():
                ax.legend(
                    handles=[_hatched(0, 0)],
                    labels=[f"unsettled: {marks}"],
                    loc="upper center",
                    bbox_to_anchor=(0.5, -0.12),
                    fontsize=8,
                )
        else:
            image = ax.scatter(
                summary[px].astype(float), summary[py].astype(float), c=values, cmap="viridis", s=60
            )
            ax.scatter(
                summary[px][~ok].astype(float),
                summary[py][~ok].astype(float),
                marker="x",
                color="tab:red",
                label="failed",
            )
            ax.scatter(
                summary[px][unsettled].astype(float),
                summary[py][unsettled].astype(float),
                s=160,
                facecolors="none",
                edgecolors="tab:red",
                label=f"unsettled: {marks}",
            )
            if (~ok).any() or unsettled.any():
                ax.legend(loc="best")
        fig.colorbar(image, ax=ax, label=label)
        ax.set_xlabel(_axis_label(px))
        ax.set_ylabel(_axis_label(py))
    ax.set_title(title or f"{metric} over {' x '.join(parameters[:2])}")
    save_figure(fig, png, dpi=110)
    return png
