"""The training report's picture: held-out one-step-ahead predictions against the measurement."""

from pathlib import Path

import numpy as np

from harness.common.atomic import save_figure
from harness.narma.data import Examples


def plot_prediction(
    valid: Examples, predicted: np.ndarray, names: list[str], title: str, unit: str, png: Path
) -> None:
    """One panel per record: measured y(k+d) and the model's prediction on held-out blocks
    (all of them for the slow ramp, else the first 20 s), plus the error histogram."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    records = [int(r) for r in np.unique(valid.record)]
    fig, axes = plt.subplots(
        len(records) + 1, 1, figsize=(10, 3.0 * (len(records) + 1)), constrained_layout=True
    )
    for ax, rec in zip(axes, records, strict=False):
        mask = valid.record == rec
        t, y, p = valid.time[mask], valid.target[mask], predicted[mask]
        window = np.full(len(t), True) if names[rec] == "ramp" else t <= t[0] + 20.0
        ax.plot(t[window], y[window], ".", ms=3, color="tab:blue", label="measured y(k+d)")
        style = "." if names[rec] == "ramp" else "-"
        ax.plot(t[window], p[window], style, ms=1, lw=1, color="tab:red", label="f + g u(k+1)")
        ax.set_title(f"{names[rec]}: held-out blocks", fontsize=9)
        ax.set_xlabel("time in record (s)")
        ax.set_ylabel(unit)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    ax = axes[-1]
    ax.hist(predicted - valid.target, bins=80, color="tab:gray")
    ax.set_xlabel(f"prediction error on all held-out examples ({unit})")
    ax.set_ylabel("examples")
    ax.grid(alpha=0.3)
    fig.suptitle(title)
    save_figure(fig, png, dpi=100)
