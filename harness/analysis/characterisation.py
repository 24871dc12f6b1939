"""The thesis's open-loop characterisation (spec 3) run on the wire FMU through fmpy.

A triangular current ramp 0 -> peak -> 0 mA at 0.22 mA/s under a constant load; strain,
resistance and power are recorded against current and split into heating and cooling
branches. The same run feeds the plots, the acceptance tests and (later) the inverse-model
fits. The plant is quasi-static on this ramp (0.22 mA/s is far below its rate limits), so a
0.1 s communication step resolves the curves to 0.022 mA.
"""

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from fmpy import simulate_fmu
from fmpy.util import write_csv

from fmus.controllers.command_map import STRAIN_RANGE as STRAIN_TO_RESISTANCE_RANGE
from fmus.controllers.command_map import STRAIN_TO_RESISTANCE as _MAP_STRAIN_TO_RESISTANCE
from fmus.controllers.pi import INVERSE_POWER as _PI_INVERSE_POWER
from fmus.controllers.pi import INVERSE_POWER_RANGE
from harness.common.atomic import replacing, save_figure
from harness.common.bounds import MAX_STEPS
from harness.master.fmi_host import rearm_logger_proxy
from harness.master.fmu_log import FmuLog
from harness.ssp.catalogue import RESISTANCE_MIN_CURRENT

PEAK_MA = 610.0  # spec 3
RAMP_RATE_MA_PER_S = 0.22  # spec 3
OUTPUTS = (
    "current",
    "strain",
    "displacement",
    "resistance",
    "voltage",
    "power",
    "austenite_fraction",
    "stress",
)

# Thesis polynomials (spec 2.1), used to check the plant, not inside it; highest power first
# for np.polyval (their one source is the controller FMUs' defaults, lowest power first).
INVERSE_POWER = tuple(reversed(_PI_INVERSE_POWER))  # C(mA) from P(W/m)
STRAIN_TO_RESISTANCE = tuple(reversed(_MAP_STRAIN_TO_RESISTANCE))  # R(Ohm/m) from strain(%)
#: Below this current a measured V/I is noise over almost nothing (22-31 Ohm/m at a few mA):
#: the floor the resistance loops keep for the same reason.
VALID_MIN_MA = RESISTANCE_MIN_CURRENT


def valid(result: np.ndarray) -> np.ndarray:
    """Samples whose measured resistance means something (I >= VALID_MIN_MA)."""
    return result["current"] >= VALID_MIN_MA


class SimulationError(RuntimeError):
    pass


def triangle(peak_mA: float = PEAK_MA, rate: float = RAMP_RATE_MA_PER_S) -> np.ndarray:
    """The input signal of the ramp as an fmpy input table (linearly interpolated)."""
    t_peak = peak_mA / rate
    inputs = ("current", "force_ext", "T_amb_offset", "h_offset")  # every wire input
    return np.array(
        [
            (0.0, 0.0, 0.0, 0.0, 0.0),
            (t_peak, peak_mA, 0.0, 0.0, 0.0),
            (2 * t_peak, 0.0, 0.0, 0.0, 0.0),
        ],
        dtype=[("time", np.float64), *((name, np.float64) for name in inputs)],
    )


def run_ramp(
    fmu: Path,
    parameters: dict[str, float] | None = None,
    peak_mA: float = PEAK_MA,
    rate: float = RAMP_RATE_MA_PER_S,
    step: float = 0.1,
) -> np.ndarray:
    """Simulate the ramp through fmpy and return fmpy's result table (time + OUTPUTS)."""
    signal = triangle(peak_mA, rate)
    log = FmuLog()
    try:
        result = simulate_fmu(
            str(fmu),
            start_values=dict(parameters or {}),
            input=signal,
            output=list(OUTPUTS),
            stop_time=float(signal["time"][-1]),
            output_interval=step,
            debug_logging=True,
            logger=log,
        )
    except Exception as exc:  # fmpy raises on an FMI status above fmi2Warning
        detail = log.last_error() or str(exc)
        raise SimulationError(f"{fmu}: {detail}") from exc
    finally:
        rearm_logger_proxy()  # simulate_fmu's logger dies with the call
    return result


def model_ramp(
    params: dict, peak: float = PEAK_MA, rate: float = RAMP_RATE_MA_PER_S, dt: float = 1.0
) -> np.ndarray:
    """The characterisation triangle 0 -> peak -> 0 mA on the wire model itself (the
    quasi-static ramp needs neither bench nor co-simulation; 1 s steps)."""
    from fmus.sma_wire.model import SmaWire

    wire = SmaWire(params)
    t_peak = peak / rate
    n = round(2 * t_peak / dt)
    names = ("time", "current", "strain", "resistance", "power")
    rows = np.zeros(n + 1, dtype=[(k, float) for k in names])
    for k in range(n + 1):
        current = peak - abs(k * dt - t_peak) * rate
        out = wire.step({"current": current}, dt if k else 0.0)
        rows[k] = (k * dt, current, out["strain"], out["resistance"], out["power"])
    return rows


@dataclass(frozen=True)
class Branches:
    """Index masks of the heating (current rising) and cooling parts of a ramp result."""

    heating: np.ndarray
    cooling: np.ndarray

    @classmethod
    def of(cls, result: np.ndarray) -> "Branches":
        peak = int(np.argmax(result["current"]))
        index = np.arange(len(result))
        return cls(index <= peak, index > peak)


def current_at_fraction(result: np.ndarray, mask: np.ndarray, fraction: float) -> float:
    """Current where the strain on one branch crosses `fraction` of its maximum."""
    strain = result["strain"][mask]
    current = result["current"][mask]
    level = fraction * result["strain"].max()
    order = np.argsort(strain, kind="stable")
    return float(np.interp(level, strain[order], current[order]))


def summary(result: np.ndarray) -> dict[str, float]:
    """The characterisation numbers the thesis quotes, measured on one ramp."""
    b = Branches.of(result)
    resistance = result["resistance"]
    return {
        "max strain (%)": float(result["strain"].max()),
        "half-strain current, heating (mA)": current_at_fraction(result, b.heating, 0.5),
        "half-strain current, cooling (mA)": current_at_fraction(result, b.cooling, 0.5),
        "max resistance (Ohm/m)": float(resistance.max()),
        "min resistance (Ohm/m)": float(resistance.min()),
        "resistance at 0 mA (Ohm/m)": float(resistance[0]),
        "max power (W/m)": float(result["power"].max()),
    }


def write_results(result: np.ndarray, csv_path: Path) -> None:
    with replacing(csv_path) as tmp:
        write_csv(str(tmp), result)


def write_all(result: np.ndarray, csv_path: Path, png_path: Path, title: str) -> None:
    """CSV and PNG, both rendered to temporary files first and put in place only when both
    succeeded: a failure leaves the previous pair as it was."""
    with replacing(csv_path) as csv_tmp, replacing(png_path) as png_tmp:
        write_results(result, csv_tmp)
        plot(result, png_tmp, title, format=png_path.suffix.lstrip(".") or "png")


def check_ramp(peak_mA: float, rate: float = RAMP_RATE_MA_PER_S, step: float = 0.1) -> None:
    """Refuse, before any work, a ramp with no sample or more steps than a run may take."""
    if not (math.isfinite(peak_mA) and peak_mA > 0.0):
        raise ValueError(f"--peak-mA {peak_mA!r}: must be a finite current > 0 mA")
    if not (math.isfinite(step) and step > 0.0):
        raise ValueError(f"--step {step!r}: must be a finite number > 0 s")
    duration = 2.0 * peak_mA / rate
    if duration < step:
        raise ValueError(
            f"--peak-mA {peak_mA:g}: the ramp lasts {duration:g} s, less than one --step of "
            f"{step:g} s"
        )
    if duration / step > MAX_STEPS:
        raise ValueError(
            f"--peak-mA {peak_mA:g} with --step {step:g} s is {duration / step:.3g} steps; "
            f"a run takes at most {MAX_STEPS}"
        )


def plot(
    result: np.ndarray,
    png_path: Path,
    title: str,
    format: str | None = None,
    measured: bool = False,
) -> None:
    """Strain, resistance and power against current (heating, cooling), resistance against
    strain, with the thesis's polynomials over their fitted ranges only. `measured`: the
    table is the DAQ's reading, whose resistance is drawn over I >= VALID_MIN_MA only (V/I
    divides noise by almost nothing near 0 mA)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    b = Branches.of(result)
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
        np.polyval(INVERSE_POWER, power),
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
        np.polyval(STRAIN_TO_RESISTANCE, strain),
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
    save_figure(fig, png_path, dpi=110, **({"format": format} if format else {}))
