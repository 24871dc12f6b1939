"""Pictures of a run: command and response against time, and the current, with units."""

from pathlib import Path

import pandas as pd

from .atomic import save_figure
from .metrics import measured_column, pairs

UNITS = {"strain": "%", "resistance": "Ohm/m", "power": "W/m", "current": "mA"}


def _unit(column: str) -> str:
    name = column.split(".")[-1]
    return UNITS.get(name, UNITS.get(name.replace("wire_", ""), ""))


def plot_run(result: pd.DataFrame, png: Path, title: str | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    loops = pairs(result)
    panels = len(loops) + 1
    fig, axes = plt.subplots(
        panels,
        1,
        figsize=(10, 2.6 * panels + 0.6),
        sharex=True,
        constrained_layout=True,
        squeeze=False,
    )
    t = result["time"]
    for ax, (command, response, label) in zip(axes[:, 0], loops, strict=False):
        unit = _unit(response)
        reading = measured_column(response)
        shown = reading if reading in result.columns else response
        ax.plot(t, result[shown], color="tab:blue", lw=1, label=f"measured {shown}")
        ax.plot(
            t,
            result[command],
            color="k",
            lw=1.2,
            ls="--",
            drawstyle="steps-post",
            label=f"command {command}",
        )
        if shown != response:  # the plant's own output, which the metrics judge
            ax.plot(
                t, result[response], color="tab:green", lw=0.8, alpha=0.8, label=f"true {response}"
            )
        ax.set_ylabel(f"{label.split(' ')[0]} ({unit})")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    ax = axes[-1, 0]
    for column, style in (("load.current", "tab:red"), ("controller.current_command", "0.5")):
        if column in result.columns:
            ax.plot(t, result[column], color=style, lw=0.9, label=column)
    ax.set_ylabel("current (mA)")
    ax.set_xlabel("time (s)")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    meta = result.attrs
    fig.suptitle(
        title
        or f"{meta.get('system', '')}: {meta.get('algorithm', '')}, step {meta.get('step', '')} s"
    )
    save_figure(fig, png, dpi=110)
