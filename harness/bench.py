"""The thesis bench at constant current: electronic load -> wire -> DAQ, three FMUs in a
fixed Gauss-Seidel chain. A stand-in until the SSP master (issue 5) runs the real loops; it
exists to show and test what the DAQ does to the feedback signals."""

from pathlib import Path

import numpy as np

from fmus.sma_wire.model import DEFAULTS as WIRE

from .fmi_host import SlaveInstance

#: Full-cycle spans of the feedback variables (spec 2.1/2.4), to compare noise across them.
SPAN_RESISTANCE = 4.27  # Ohm/m
SPAN_POWER = 9.4  # W/m

RECORDED = ("strain", "resistance", "resistance_raw", "power", "current")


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
    fmu_dir = Path(fmu_dir)
    wire = dict(wire or {})
    length = wire.get("length", WIRE["length"])
    with (
        SlaveInstance(fmu_dir / "ElectronicLoad.fmu", "load") as l_fmu,
        SlaveInstance(fmu_dir / "SmaWire.fmu", "wire") as w_fmu,
        SlaveInstance(fmu_dir / "Daq.fmu", "daq") as d_fmu,
    ):
        l_fmu.initialize(**{"wire_length": length, **(load or {})})
        w_fmu.initialize(**wire)
        d_fmu.initialize(**{"wire_length": length, **(daq or {})})
        n = round(stop / step)
        rows = np.empty((n, 3 + 3 + len(RECORDED)))
        resistance = w_fmu.get("resistance")[0]
        for k in range(n):
            t = k * step
            l_fmu.set(current_command=command_mA, wire_resistance=resistance)
            l_fmu.step(t, step)
            (current,) = l_fmu.get("current")
            w_fmu.set(current=current)
            w_fmu.step(t, step)
            voltage, resistance, displacement, power = w_fmu.get(
                "voltage", "resistance", "displacement", "power"
            )
            d_fmu.set(wire_voltage=voltage, wire_current=current, wire_displacement=displacement)
            d_fmu.step(t, step)
            rows[k, :6] = (t + step, current, resistance, power, voltage, displacement)
            rows[k, 6:] = d_fmu.get(*RECORDED)
    names = (
        "time",
        *(f"true_{n}" for n in ("current", "resistance", "power", "voltage", "displacement")),
        *(f"measured_{n}" for n in RECORDED),
    )
    return {name: rows[:, i] for i, name in enumerate(names)}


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
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=110)
    plt.close(fig)
