"""Pictures of a run: command and response against time, and the current, with units."""

from pathlib import Path

import pandas as pd

from harness.analysis.metrics import measured_column, pairs
from harness.common.atomic import save_figure

UNITS = {"strain": "%", "resistance": "Ohm/m", "power": "W/m", "current": "mA"}


def _unit(column: str) -> str:
    name = column.split(".")[-1]
    return UNITS.get(name, UNITS.get(name.replace("wire_", ""), ""))


def _quantity(column: str) -> str:
    return column.split(".")[-1]


def _source(column: str) -> str:
    """Where a true (plant) output comes from, in words."""
    return "end-effector" if column.startswith("mechanism.") else "wire"


def figure(result: pd.DataFrame, title: str | None = None):
    """The run's matplotlib figure: one panel per command (command, true output, DAQ
    reading) and the current panel; every axis labelled with its unit."""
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
        quantity = _quantity(response)
        unit = _unit(response)
        reading = measured_column(response)
        # The plant's own output (what the metrics judge) wide and pale underneath, the
        # DAQ's reading thin and dark on top: where they agree both stay visible.
        ax.plot(
            t,
            result[response],
            color="tab:green",
            lw=2.6,
            alpha=0.45,
            zorder=2,
            label=f"true {quantity} ({_source(response)})",
        )
        if reading in result.columns and reading != response:
            ax.plot(
                t,
                result[reading],
                color="tab:blue",
                lw=0.7,
                alpha=0.9,
                zorder=3,
                label=f"measured {quantity} (DAQ)",
            )
        what = f"{quantity} command" + (" (from the strain map)" if command == "map.output" else "")
        ax.plot(
            t,
            result[command],
            color="k",
            lw=1.1,
            ls="--",
            drawstyle="steps-post",
            zorder=4,
            label=what,
        )
        ax.set_ylabel(f"{quantity} ({unit})")
        ax.set_title(label, fontsize=9, loc="left")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    ax = axes[-1, 0]
    # The load's current under the controller's command: drawn wide and pale, the command
    # thin and dashed on top, so a load that follows exactly does not hide the command.
    if "load.current" in result.columns:
        ax.plot(
            t,
            result["load.current"],
            color="tab:red",
            lw=2.2,
            alpha=0.5,
            zorder=2,
            label="load current",
        )
    if "controller.current_command" in result.columns:
        ax.plot(
            t,
            result["controller.current_command"],
            color="k",
            lw=0.7,
            ls="--",
            zorder=3,
            label="current command",
        )
    elif not loops and "command.command" in result.columns:  # open loop: the command source
        ax.plot(
            t,
            result["command.command"],
            color="k",
            lw=0.7,
            ls="--",
            zorder=3,
            label="current command",
        )
    ax.set_ylabel("current (mA)")
    ax.set_xlabel("time (s)")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    meta = result.attrs
    fig.suptitle(
        title
        or f"{meta.get('system', '')}: {meta.get('algorithm', '')}, step {meta.get('step', '')} s"
    )
    return fig


def plot_run(result: pd.DataFrame, png: Path, title: str | None = None) -> None:
    save_figure(figure(result, title), png, dpi=110)
