"""The thesis bench at constant current: electronic load -> wire -> DAQ, run by the master
as the catalogue's open loop with a constant command, to show and test what the DAQ does to
the feedback signals."""

from pathlib import Path

import numpy as np

from fmus.sma_wire.model import DEFAULTS as WIRE
from harness.common.atomic import save_figure
from harness.master.system import run_system
from harness.ssp.catalogue import open_loop

#: Full-cycle spans of the feedback variables (spec 2.1/2.4), to compare noise across them.
SPAN_RESISTANCE = 4.27  # Ohm/m
SPAN_POWER = 9.4  # W/m

RECORDED = ("strain", "resistance", "resistance_raw", "power", "current")
TRUE = {
    "current": "load.current",
    "resistance": "wire.resistance",
    "power": "wire.power",
    "voltage": "wire.voltage",
    "displacement": "wire.displacement",
}


def run_bench(
    fmu_dir: Path,
    command_mA: float,
    stop: float,
    step: float = 0.01,
    wire: dict | None = None,
    daq: dict | None = None,
    load: dict | None = None,
) -> dict[str, np.ndarray]:
    """Hold `command_mA` for `stop` seconds; return the true and measured signals."""
    wire = dict(wire or {})
    length = wire.get("length", WIRE["length"])
    system = open_loop(
        "bench",
        {"profile": f"0:{command_mA!r}"},
        stop,
        step,
        f"Bench at a constant {command_mA:g} mA",
    )
    sets = [f"load.wire_length={length}", f"daq.wire_length={length}"]
    for component, values in (("wire", wire), ("daq", daq or {}), ("load", load or {})):
        sets += [f"{component}.{k}={v}" for k, v in values.items()]
    table = run_system(system, fmu_dir, sets=sets)
    result = {"time": table["time"].to_numpy()}
    result |= {f"true_{name}": table[column].to_numpy() for name, column in TRUE.items()}
    result |= {f"measured_{name}": table[f"daq.{name}"].to_numpy() for name in RECORDED}
    return result


def noise_figures(result: dict[str, np.ndarray], settle: float) -> dict[str, float]:
    """Standard deviations of the filtered feedback after `settle` s, relative to spans."""
    keep = result["time"] > settle
    r = float(np.std(result["measured_resistance"][keep]))
    p = float(np.std(result["measured_power"][keep]))
    return {
        "resistance std (Ohm/m)": r,
        "power std (W/m)": p,
        "resistance std / span": r / SPAN_RESISTANCE,
        "power std / span": p / SPAN_POWER,
    }


def plot_noise(results: dict[float, dict[str, np.ndarray]], settle: float, png: Path) -> None:
    """Raw and filtered measured resistance per metre against the true one, per current."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(
        1, len(results), figsize=(6 * len(results), 4.2), constrained_layout=True, squeeze=False
    )
    for ax, (command, r) in zip(axes[0], results.items(), strict=True):
        keep = r["time"] > settle
        t = r["time"][keep]
        ax.plot(
            t,
            r["measured_resistance_raw"][keep],
            ".",
            ms=2,
            color="0.6",
            label="raw V / I per sample",
        )
        ax.plot(
            t,
            r["measured_resistance"][keep],
            color="tab:blue",
            label="filtered (3rd-order 5 Hz Butterworth)",
        )
        ax.plot(t, r["true_resistance"][keep], "k--", lw=1, label="true (wire model)")
        figures = noise_figures(r, settle)
        ax.set_title(
            f"{command:g} mA: filtered std {figures['resistance std (Ohm/m)']:.3f} Ohm/m "
            f"({100 * figures['resistance std / span']:.2f} % of span)"
        )
        ax.set_xlabel("time (s)")
        ax.set_ylabel("resistance per length (Ohm/m)")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    save_figure(fig, png, dpi=110)
