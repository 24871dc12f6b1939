"""Digital Butterworth low-pass filters, designed and run with the standard library only.

The design is scipy's (`scipy.signal.butter(order, cutoff, fs=sample_rate)`): analog
Butterworth prototype, pre-warped cut-off `2 fs tan(pi fc / fs)`, bilinear transform. It is
done here at initialisation so the order, cut-off and sample-rate parameters work in any
FMI tool; `sma-cosim build` checks it against scipy and refuses to build on a mismatch.
The filter runs as a difference equation (transposed direct form II) whose registers are
part of the FMU state.
"""

import cmath
import math

from .._runtime.arithmetic import total


def butter_lowpass(
    order: int, cutoff: float, sample_rate: float
) -> tuple[list[float], list[float]]:
    """(b, a) of the digital Butterworth low-pass, a[0] == 1."""
    if not 1 <= order <= 12:
        raise ValueError(f"filter order {order} must be 1..12")
    if not 0.0 < cutoff < sample_rate / 2.0:
        raise ValueError(f"cut-off {cutoff} Hz must be in (0, {sample_rate / 2.0}) Hz")
    fs2 = 2.0 * sample_rate
    warped = fs2 * math.tan(math.pi * cutoff / sample_rate)
    poles = [
        warped * cmath.exp(1j * math.pi * (2 * k + order + 1) / (2 * order)) for k in range(order)
    ]
    digital_poles = [(fs2 + p) / (fs2 - p) for p in poles]
    denominator = 1.0 + 0.0j
    for p in poles:
        denominator *= fs2 - p
    gain = (warped**order / denominator).real
    b = [gain * c.real for c in _poly([-1.0] * order)]
    a = [c.real for c in _poly(digital_poles)]
    return b, a


def _poly(roots) -> list:
    """Coefficients (highest power first) of the monic polynomial with these roots."""
    coefficients = [1.0 + 0.0j]
    for r in roots:
        coefficients = [
            c - r * prev for c, prev in zip([*coefficients, 0.0], [0.0, *coefficients], strict=True)
        ]
    return coefficients


def settle(b: list[float], a: list[float], x: float) -> list[float]:
    """Registers of the steady state for a constant input x (no start-up transient)."""
    n = len(a) - 1
    y = total(b) / total(a) * x
    z = [0.0] * n
    z[n - 1] = b[n] * x - a[n] * y
    for i in range(n - 2, -1, -1):
        z[i] = b[i + 1] * x - a[i + 1] * y + z[i + 1]
    return z


def filter_step(b: list[float], a: list[float], z: list[float], x: float) -> float:
    """One sample through the filter; updates the registers `z` in place."""
    y = b[0] * x + z[0]
    n = len(z)
    if n == 3:  # the DAQ's default order, unrolled: the same operations in the same order
        z[0] = b[1] * x - a[1] * y + z[1]
        z[1] = b[2] * x - a[2] * y + z[2]
        z[2] = b[3] * x - a[3] * y
        return y
    for i in range(n - 1):
        z[i] = b[i + 1] * x - a[i + 1] * y + z[i + 1]
    z[n - 1] = b[n] * x - a[n] * y
    return y
