"""PI gain design on the static-gain plant (spec 5), confirmed with python-control.

With the plant approximated by its linearised static gain K (K1 = 0.014 %/mA, K2 = 0.02
(Ohm/m)/mA, K3 = 0.018 (W/m)/mA), a PI controller `Kp + Ki/s` closes a first-order loop
`T(s) = K (Kp s + Ki) / ((1 + K Kp) s + K Ki)`. Placing its pole with the first-order
Butterworth polynomial `s + wc` at the bandwidth `wc = 2 pi f` gives
`Ki = (K Kp + 1) wc / K`. python-control builds the loop, confirms the pole and reports the
step metrics of the linear model.
"""

import math
from dataclasses import dataclass

import control
import numpy as np

#: The thesis's design (spec 5): plant gain, Kp, and the Ki it chose per bandwidth (Hz).
THESIS_DESIGNS: dict[str, dict] = {
    "strain": {"K": 0.014, "unit": "%", "Kp": 300.0, "Ki": {0.025: 55.0, 0.05: 110.0}},
    "resistance": {"K": 0.02, "unit": "Ohm/m", "Kp": 300.0, "Ki": {0.025: 35.0, 0.05: 70.0}},
    "power": {"K": 0.018, "unit": "W/m", "Kp": 100.0, "Ki": {0.05: 49.0, 0.1: 99.0}},
}


@dataclass(frozen=True)
class PIDesign:
    feedback: str
    plant_gain: float
    kp: float
    bandwidth_hz: float
    ki: float
    pole: float  # rad/s, the closed loop's only pole
    rise_time: float  # s, 10-90 %
    settling_time: float  # s, 2 %
    overshoot: float  # %
    thesis_ki: float | None

    @property
    def ratio(self) -> float | None:
        return None if self.thesis_ki is None else self.ki / self.thesis_ki


def design_pi(feedback: str, kp: float, bandwidth_hz: float) -> PIDesign:
    if feedback not in THESIS_DESIGNS:
        raise ValueError(f"feedback {feedback!r} is not one of {', '.join(THESIS_DESIGNS)}")
    if not (math.isfinite(kp) and kp > 0):
        raise ValueError(f"Kp = {kp} must be a positive number")
    if not (math.isfinite(bandwidth_hz) and bandwidth_hz > 0):
        raise ValueError(f"bandwidth = {bandwidth_hz} Hz must be a positive number")
    thesis = THESIS_DESIGNS[feedback]
    k = thesis["K"]
    wc = 2.0 * math.pi * bandwidth_hz
    ki = (k * kp + 1.0) * wc / k
    loop = control.feedback(control.tf([kp, ki], [1.0, 0.0]) * control.tf([k], [1.0]), 1)
    poles = control.poles(loop)
    if len(poles) != 1 or not np.isclose(poles[0].real, -wc, rtol=1e-9):
        raise RuntimeError(f"closed-loop poles {poles} are not the designed -{wc:.6g} rad/s")
    info = control.step_info(loop, SettlingTimeThreshold=0.02)
    thesis_ki = thesis["Ki"].get(bandwidth_hz) if kp == thesis["Kp"] else None
    return PIDesign(
        feedback,
        k,
        kp,
        bandwidth_hz,
        ki,
        float(poles[0].real),
        info["RiseTime"],
        info["SettlingTime"],
        info["Overshoot"],
        thesis_ki,
    )


def thesis_table() -> list[PIDesign]:
    """Every design the thesis made, recomputed."""
    return [design_pi(name, d["Kp"], f) for name, d in THESIS_DESIGNS.items() for f in d["Ki"]]
