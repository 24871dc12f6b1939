"""The thesis's Bode-type analysis of the wire model (spec 2.4), run by the master.

The catalogue loop `bode_wire` drives the wire FMU alone with `i(t) = 305 + 305 sin(2 pi f t)`
mA (the bench's electronic load would add its own 2 Hz lag to the current, which is not the
model's response). For each frequency the loop runs `cycles` periods and the last one is
judged, as the thesis did over one steady cycle:

- magnitude `M = 20 log10((y_max - y_min) / Y_full)`, Y_full = the full-cycle swing
  (strain_max for strain, 4.27 Ohm/m for resistance, 9.4 W/m for power);
- phase `theta = f (t_peak(y) - t_peak(i)) 360 deg`, the delay wrapped into half a period
  either side, so theta is in [-180, 180) deg, positive when the output peaks after the
  current (a lag). Resistance falls as current rises: its peak, the martensite maximum, comes
  about a quarter period before the current's.

The resistance's swing has two parts: the transformation's (falling as current rises,
lagging as the strain does) and the resistance's rise with temperature at a fixed phase
fraction (in phase with the current). Up to 1 Hz the first dominates and the resistance's
peak leads the current's by about a quarter period (-90 deg). By 2 Hz the transformation's
part has shrunk as the strain's has (-28 dB) below the in-phase part, so the swing is only
0.1 Ohm/m and peaks with the current (0 deg): the jump between 1 and 2 Hz is this change of
the dominant part, not a measuring artefact. `phase_jumps` finds such points; the plot
marks and labels them.

The strain's -3 dB frequency is interpolated on log-frequency between the two frequencies
that bracket it.
"""

import itertools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fmus.sma_wire.model import DEFAULTS as WIRE
from harness.analysis.bench import SPAN_POWER, SPAN_RESISTANCE
from harness.common.atomic import save_figure
from harness.master.algorithm import run

FULL_SWING = {"strain": WIRE["strain_max"], "resistance": SPAN_RESISTANCE, "power": SPAN_POWER}
UNITS = {"strain": "%", "resistance": "Ohm/m", "power": "W/m"}
FREQUENCIES = (0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 1.0, 2.0)  # Hz
QUICK_FREQUENCIES = (0.05, 0.3, 1.0)
CYCLES = 3
STEP = 0.01  # s, communication step (the run ends on a whole step after `cycles` periods)
LOOP = "bode_wire"


@dataclass(frozen=True)
class BodePoint:
    frequency: float  # Hz
    magnitude: dict[str, float]  # dB per variable
    phase: dict[str, float]  # deg per variable, positive = lag


def analyse_cycle(time, current, outputs: dict[str, np.ndarray], frequency: float) -> BodePoint:
    """Magnitude and phase of one steady cycle (the arrays hold exactly that cycle)."""
    time = np.asarray(time)
    period = 1.0 / frequency
    t_i = float(time[int(np.argmax(current))])
    magnitude, phase = {}, {}
    for name, y in outputs.items():
        y = np.asarray(y)
        swing = float(y.max() - y.min())
        magnitude[name] = 20.0 * math.log10(max(swing, 1e-12) / FULL_SWING[name])
        delay = (float(time[int(np.argmax(y))]) - t_i + 0.5 * period) % period - 0.5 * period
        phase[name] = frequency * delay * 360.0
    return BodePoint(frequency, magnitude, phase)


def run_point(ssp: Path, frequency: float, cycles: int = CYCLES, sets=()) -> BodePoint:
    """Run the sine for `cycles` periods at `frequency` and judge the last period."""
    if not (frequency > 0.0 and math.isfinite(frequency)):
        raise ValueError(f"Bode frequency {frequency!r} Hz: must be a positive number")
    stop = math.ceil(cycles / frequency / STEP - 1e-9) * STEP
    result = run(
        ssp,
        sets=[f"command.sine_frequency={frequency!r}", *sets],
        step=STEP,
        stop=round(stop, 9),
        record=["command.command", *(f"wire.{n}" for n in FULL_SWING)],
    )
    last = result["time"].to_numpy() >= stop - 1.0 / frequency - 0.5 * STEP
    cycle = result[last]
    return analyse_cycle(
        cycle["time"].to_numpy(),
        cycle["command.command"].to_numpy(),
        {n: cycle[f"wire.{n}"].to_numpy() for n in FULL_SWING},
        frequency,
    )


def sweep(ssp: Path, frequencies=FREQUENCIES, cycles: int = CYCLES, progress=None, sets=()):
    points = []
    for f in frequencies:
        points.append(run_point(ssp, f, cycles, sets))
        if progress:
            progress(f"bode {f:g} Hz: strain {points[-1].magnitude['strain']:+.2f} dB")
    return points


def crossing(points: list[BodePoint], variable: str = "strain", level: float = -3.0):
    """First frequency (Hz) where the magnitude falls through `level` dB, else None."""
    for a, b in itertools.pairwise(points):
        ma, mb = a.magnitude[variable], b.magnitude[variable]
        if ma >= level > mb:
            w = (ma - level) / (ma - mb)
            return 10 ** (math.log10(a.frequency) + w * math.log10(b.frequency / a.frequency))
    return None


def phase_jumps(points: list[BodePoint], variable: str, jump: float = 60.0) -> list[BodePoint]:
    """The points whose phase of `variable` differs from the previous frequency's by more
    than `jump` degrees: a peak that moved to another part of the cycle, not a smooth lag."""
    return [
        b
        for a, b in itertools.pairwise(points)
        if abs(b.phase[variable] - a.phase[variable]) > jump
    ]


def format_table(points: list[BodePoint]) -> str:
    names = list(FULL_SWING)
    head = f"{'f (Hz)':>8s} " + " ".join(f"{n + ' dB':>14s} {n + ' deg':>14s}" for n in names)
    rows = [head]
    for p in points:
        cells = " ".join(f"{p.magnitude[n]:14.2f} {p.phase[n]:14.1f}" for n in names)
        rows.append(f"{p.frequency:8.3g} {cells}")
    return "\n".join(rows)


def plot(points: list[BodePoint], png: Path, title: str = "Bode analysis of the wire model"):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    f = [p.frequency for p in points]
    fig, (ax_m, ax_p) = plt.subplots(2, 1, figsize=(9, 7), sharex=True, constrained_layout=True)
    for name, color in zip(FULL_SWING, ("tab:blue", "tab:red", "tab:green"), strict=True):
        ax_m.semilogx(f, [p.magnitude[name] for p in points], "o-", color=color, label=name)
        ax_p.semilogx(f, [p.phase[name] for p in points], "o-", color=color, label=name)
        flipped = phase_jumps(points, name)
        if flipped:
            ax_p.semilogx(
                [p.frequency for p in flipped],
                [p.phase[name] for p in flipped],
                "o",
                ms=11,
                mfc="none",
                mec=color,
                label=f"{name}: peak jumps (a different part of the swing dominates)",
            )
            first = flipped[0]
            ax_p.annotate(
                f"{name} {first.magnitude[name]:.0f} dB: peaks with the current",
                (first.frequency, first.phase[name]),
                xytext=(-150, 18),
                textcoords="offset points",
                fontsize=8,
                color=color,
                arrowprops={"arrowstyle": "->", "color": color, "lw": 0.8},
            )
    for level, style in ((-3.0, "--"), (-6.0, ":")):
        ax_m.axhline(level, color="0.4", ls=style, lw=1, label=f"{level:g} dB")
    f3 = crossing(points)
    if f3 is not None:
        ax_m.axvline(f3, color="tab:blue", ls="--", lw=0.8, label=f"strain -3 dB: {f3:.2f} Hz")
    ax_m.set_ylabel("magnitude (dB of the full swing)")
    ax_p.set_ylabel("phase (deg, + = lag)")
    ax_p.set_xlabel("frequency (Hz)")
    for ax in (ax_m, ax_p):
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    fig.suptitle(f"{title}: i = 305 + 305 sin(2 pi f t) mA")
    save_figure(fig, png, dpi=110)
