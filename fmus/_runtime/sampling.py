"""A device's own sample clock: sample k is due at k * period after initialisation.

Every sampled FMU (DAQ, controllers) counts its samples with this, so the samples are the
same whatever communication step the host uses: a step [t, t + dt) takes the samples due in
it, with the inputs held at their values for the step. The owner keeps the clock's state,
`samples` (taken so far) and `elapsed` (s), among its FMU state fields.

One doStep takes at most `MAX_SAMPLES_PER_STEP` samples: a step that would take more (a
sample rate of 1e12 Hz, or one doStep of 1e300 s) is refused with a ModelError naming the
count, the period and the step, which the FMU returns as fmi2Discard with that reason
logged, instead of looping for hours.
"""

import math
from typing import Any

from .model import ModelError

MAX_SAMPLES_PER_STEP = 1_000_000


class SampleClock:
    def __init__(self, period: float) -> None:
        self.period = period
        self._tolerance = 1e-6 * period  # float sums of steps must not skip or add a sample

    def due(self, samples: int, elapsed: float, dt: float) -> int:
        """How many samples, counted from index `samples`, fall in [elapsed, elapsed + dt)."""
        end = elapsed + dt - self._tolerance
        estimate = end / self.period - samples
        if not estimate <= MAX_SAMPLES_PER_STEP:  # also NaN and inf
            raise ModelError(
                f"a step of {dt:g} s would take {estimate:.3g} samples of {self.period:g} s; "
                f"one doStep takes at most {MAX_SAMPLES_PER_STEP} (use a shorter "
                "communication step or a longer sample period)"
            )
        # the first index k >= samples with k * period >= end, found from the estimate and
        # corrected by the same comparison the definition uses (float rounding)
        count = max(0, math.ceil(estimate))
        while count > 0 and (samples + count - 1) * self.period >= end:
            count -= 1
        while (samples + count) * self.period < end:
            count += 1
        return count

    def take(self, owner: Any, dt: float) -> int:
        """Move the owner's clock over its step [elapsed, elapsed + dt) and return how many
        samples are due in it, for the owner to take in a loop (no callback per sample:
        this is every sampled FMU's hot path). A refused step raises before any change."""
        if dt <= 0.0:
            return 0
        count = self.due(owner.samples, owner.elapsed, dt)
        owner.samples += count
        owner.elapsed += dt
        return count
