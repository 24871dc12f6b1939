"""The report's characterisation statistics of one ramp, over the valid current range (its
figure is `characterisation.plot`).

Resistance is measured as V/I: near 0 mA the DAQ divides noise by almost nothing and the
reading spikes (22-31 Ohm/m at a few mA), so the statistics of a measured ramp use only
currents of at least `characterisation.VALID_MIN_MA`, the same floor the resistance loops
keep for the same reason. The wire FMU alone computes R at any current (the model,
as the thesis's), so its resistance at 0 mA is reported too.
"""

import numpy as np

from harness.analysis import characterisation as ch


def summary(result: np.ndarray, measured: bool) -> dict[str, float]:
    """The characterisation numbers the thesis quotes; resistance over I >= VALID_MIN_MA;
    `measured`: the table is the DAQ's reading (no resistance at 0 mA)."""
    b = ch.Branches.of(result)
    ok = ch.valid(result)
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
