"""The report's characterisation statistics and figure of one ramp, over the valid current
range.

Resistance is measured as V/I: near 0 mA the DAQ divides noise by almost nothing and the
reading spikes (22-31 Ohm/m at a few mA), so the statistics and the resistance curves of a
measured ramp use only currents of at least `VALID_MIN_MA`, the same floor the resistance
loops keep for the same reason. The wire FMU alone computes R at any current (the model,
as the thesis's), so its resistance at 0 mA is reported too. The thesis's polynomials are
drawn only over the range they were fitted on.
"""

from pathlib import Path

import numpy as np

from fmus.controllers.command_map import STRAIN_RANGE as STRAIN_TO_RESISTANCE_RANGE
from fmus.controllers.pi import INVERSE_POWER_RANGE

from .. import characterisation as ch
from ..atomic import save_figure
from ..catalogue import RESISTANCE_MIN_CURRENT

VALID_MIN_MA = RESISTANCE_MIN_CURRENT  # mA


def valid(result: np.ndarray) -> np.ndarray:
    return result["current"] >= VALID_MIN_MA


def summary(result: np.ndarray, measured: bool) -> dict[str, float]:
    """The characterisation numbers the thesis quotes; resistance over I >= VALID_MIN_MA;
    `measured`: the table is the DAQ's reading (no resistance at 0 mA)."""
    b = ch.Branches.of(result)
    ok = valid(result)
    resistance = result["resistance"][ok]
    out = {
        "max strain (%)": float(result["strain"].max()),
        "half-strain current, heating (mA)": ch.current_at_fraction(result, b.heating, 0.5),
        "half-strain current, cooling (mA)": ch.current_at_fraction(result, b.cooling, 0.5),
        "max resistance (Ohm/m)": float(resistance.max()),
        "min resistance (Ohm/m)": float(resistance.min()),
        "max power (W/m)": float(result["power"].max()),
    }
    if not measured:
        out["resistance at 0 mA (Ohm/m)"] = float(result["resistance"][0])
    return out


def plot(result: np.ndarray, png: Path, title: str, measured: bool) -> None:
    """Strain, resistance and power against current (heating, cooling), resistance against
    strain, with the thesis's polynomials over their fitted ranges."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    b = ch.Branches.of(result)
    ok = valid(result) if measured else np.ones(len(result), dtype=bool)
    range_note = f", I >= {VALID_MIN_MA:g} mA" if measured else ""
    fig, axes = plt.subplots(2, 2, figsize=(11, 8), constrained_layout=True)
    current = result["current"]
    panels = (
        (axes[0, 0], "strain", "strain (%)", np.ones(len(result), dtype=bool)),
        (axes[0, 1], "resistance", f"resistance per length (Ohm/m){range_note}", ok),
        (axes[1, 0], "power", "power per length (W/m)", np.ones(len(result), dtype=bool)),
    )
    for ax, name, label, mask in panels:
        for branch, color, text in (
            (b.heating, "tab:red", "heating"),
            (b.cooling, "tab:blue", "cooling"),
        ):
            m = branch & mask
            ax.plot(current[m], result[name][m], color=color, lw=1, label=text)
        ax.set_xlabel("current (mA)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    low, high = INVERSE_POWER_RANGE
    power = np.linspace(low, min(high, float(result["power"].max())), 200)
    axes[1, 0].plot(
        np.polyval(ch.INVERSE_POWER, power),
        power,
        "k--",
        lw=1,
        label=f"thesis inverse polynomial ({low:g}-{high:g} W/m)",
    )
    ax = axes[1, 1]
    for branch, color, text in (
        (b.heating, "tab:red", "heating"),
        (b.cooling, "tab:blue", "cooling"),
    ):
        m = branch & ok
        ax.plot(result["strain"][m], result["resistance"][m], color=color, lw=1, label=text)
    low, high = STRAIN_TO_RESISTANCE_RANGE
    strain = np.linspace(low, min(high, float(result["strain"].max())), 200)
    ax.plot(
        strain,
        np.polyval(ch.STRAIN_TO_RESISTANCE, strain),
        "k--",
        lw=1,
        label=f"thesis strain-resistance polynomial ({low:g}-{high:g} %)",
    )
    ax.set_xlabel("strain (%)")
    ax.set_ylabel(f"resistance per length (Ohm/m){range_note}")
    ax.grid(alpha=0.3)
    for ax in (axes[0, 0], axes[1, 0], axes[1, 1]):
        ax.legend(fontsize=8)
    fig.suptitle(title)
    save_figure(fig, png, dpi=100)
