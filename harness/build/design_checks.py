"""Design-time checks run by `sma-cosim build`: FMU run-time code that re-implements a
library algorithm (it may not import the library) is compared with the library itself."""

from collections.abc import Callable

import numpy as np


class DesignCheckError(RuntimeError):
    pass


def check_daq_filter() -> None:
    """The DAQ's in-FMU Butterworth design equals scipy.signal.butter."""
    from scipy.signal import butter

    from fmus.daq.acquisition import DEFAULTS
    from fmus.daq.filters import butter_lowpass

    cases = {(DEFAULTS["filter_order"], DEFAULTS["cutoff"], DEFAULTS["sample_rate"])}
    cases |= {(n, fc, 100.0) for n in (1, 2, 3, 4, 6, 8) for fc in (0.5, 5.0, 20.0, 45.0)}
    for order, cutoff, rate in sorted(cases):
        b, a = butter_lowpass(order, cutoff, rate)
        b_ref, a_ref = butter(order, cutoff, fs=rate)
        error = max(np.max(np.abs(np.array(b) - b_ref)), np.max(np.abs(np.array(a) - a_ref)))
        if not error < 1e-10:
            raise DesignCheckError(
                f"DAQ filter (order {order}, {cutoff} Hz at {rate} Hz) differs from "
                f"scipy.signal.butter by {error:.3g}"
            )


CHECKS: dict[str, Callable[[], None]] = {"Daq": check_daq_filter}
