"""A device's own sample clock: sample k is due at k * period after initialisation.

Every sampled FMU (DAQ, controllers) counts its samples with this, so the samples are the
same whatever communication step the host uses: a step [t, t + dt) takes the samples due in
it, with the inputs held at their values for the step.
"""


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
