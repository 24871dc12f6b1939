"""The ambient temperature as a parameter and as a disturbance input (the thesis's future
work, spec 9): the strain PI loop on the thermal wire at 25 C, at 40 C (`--set
wire.T_amb=40`) and with a +15 K step of the ambient at 75 s fed into `wire.T_amb_offset` by
a CommandSource. A warmer wire needs less current for the same strain."""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from harness.common.atomic import save_figure
from harness.master.system import run_system
from harness.ssp.catalogue import LOOPS, PARAMETERS, driven_inputs_only
from harness.ssp.components import component
from harness.ssp.ssd import Connection, System

LOOP = "strain_pi_ki55"
STEP_AT = 75.0  # s, mid-way through the 2.5 % step
STEP_K = 15.0
WINDOW = (90.0, 100.0)  # s, the end of the 2.5 % step


@dataclass(frozen=True)
class AmbientCase:
    label: str
    result: pd.DataFrame

    def mean_current(self, window=WINDOW) -> float:
        t = self.result["time"]
        mask = (t >= window[0]) & (t < window[1])
        return float(self.result.loc[mask, "load.current"].mean())


def _with_ambient_input(system: System) -> System:
    source = component(
        "CommandSource",
        "ambient",
        {"profile": f"0:0; {STEP_AT:g}:{STEP_K:g}"},
        f"Ambient disturbance: +{STEP_K:g} K at {STEP_AT:g} s",
        {"command": "K"},
    )
    connections = [*system.connections, Connection("ambient", "command", "wire", "T_amb_offset")]
    return driven_inputs_only(
        System(
            system.name + "_ambient",
            system.description,
            [source, *system.components],
            connections,
            system.stop_time,
        )
    )


def run_cases(fmu_dir: Path, stop: float = 150.0) -> list[AmbientCase]:
    ssv = [str(PARAMETERS / "wire_thermal.ssv")]
    system = LOOPS[LOOP].build()
    # the loop with every connector: its SSD leaves the ambient input out, undriven
    full = LOOPS[LOOP].factory()
    cases = [
        ("T_amb 25 C", system, []),
        ("T_amb 40 C (parameter)", system, ["wire.T_amb=40"]),
        (f"+{STEP_K:g} K at {STEP_AT:g} s (input)", _with_ambient_input(full), []),
    ]
    return [
        AmbientCase(label, run_system(s, fmu_dir, ssv_files=ssv, sets=sets, stop=stop))
        for label, s, sets in cases
    ]


def plot(cases: list[AmbientCase], png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 6), sharex=True, constrained_layout=True)
    for case, colour in zip(cases, ("tab:blue", "tab:red", "tab:orange"), strict=True):
        r = case.result
        top.plot(r["time"], r["wire.strain"], color=colour, label=case.label)
        bottom.plot(
            r["time"],
            r["load.current"],
            color=colour,
            label=f"{case.label}: {case.mean_current():.0f} mA at {WINDOW[0]:g}-{WINDOW[1]:g} s",
        )
    top.plot(r["time"], r["command.command"], "k--", lw=1, label="command")
    top.set_ylabel("strain (%)")
    bottom.set_ylabel("current (mA)")
    bottom.set_xlabel("time (s)")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    top.set_title("Strain PI Ki 55 on the thermal wire: a warmer ambient needs less current")
    save_figure(fig, png, dpi=100)


def currents(cases: list[AmbientCase]) -> np.ndarray:
    return np.array([c.mean_current() for c in cases])


if __name__ == "__main__":  # python3 -m harness.calibration.ambient [FMU_DIR] [PNG]
    import sys

    fmus = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("dist/fmus")
    out = Path(sys.argv[2]) if len(sys.argv) > 2 else Path("results/ambient.png")
    found = run_cases(fmus)
    plot(found, out)
    for case in found:
        print(f"{case.label:28s} {case.mean_current():7.1f} mA at {WINDOW[0]:g}-{WINDOW[1]:g} s")
    print(f"wrote {out}")
