"""A device's own sample clock: sample k is due at k * period after initialisation.

Every sampled FMU (DAQ, controllers) counts its samples with this, so the samples are the
same whatever communication step the host uses: a step [t, t + dt) takes the samples due in
it, with the inputs held at their values for the step. The owner keeps the clock's state,
`samples` (taken so far) and `elapsed` (s), among its FMU state fields.
"""

from collections.abc import Callable
from typing import Any


class SampleClock:
    def __init__(self, period: float) -> None:
        self.period = period
        self._tolerance = 1e-6 * period  # float sums of steps must not skip or add a sample

    def due(self, samples: int, elapsed: float, dt: float) -> int:
        """How many samples, counted from index `samples`, fall in [elapsed, elapsed + dt)."""
        end = elapsed + dt - self._tolerance
        count = 0
        while (samples + count) * self.period < end:
            count += 1
        return count

    def advance(self, owner: Any, dt: float, take: Callable[[], object]) -> None:
        """Take the samples due in the owner's step [elapsed, elapsed + dt), then move its
        clock on: `take()` once per sample, `owner.samples` and `owner.elapsed` updated."""
        if dt <= 0.0:
            return
        for _ in range(self.due(owner.samples, owner.elapsed, dt)):
            take()
            owner.samples += 1
        owner.elapsed += dt
