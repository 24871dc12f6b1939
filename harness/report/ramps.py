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
    """The characterisation numbers the thesis quotes (`characterisation.summary`), over
    I >= VALID_MIN_MA; `measured`: the table is the DAQ's reading (no resistance at 0 mA,
    where only the model has one)."""
    out = ch.summary(result[ch.valid(result)])
    del out["resistance at 0 mA (Ohm/m)"]  # of the subset: at VALID_MIN_MA, not at 0 mA
    if not measured:
        out["resistance at 0 mA (Ohm/m)"] = float(result["resistance"][0])
    return out
