"""Seeded Gaussian noise from SplitMix64: a one-integer state (cheap to save and restore
with the FMU state) and the same sequence on every Python version and platform."""

import math

_MASK = (1 << 64) - 1


class GaussianNoise:
    def __init__(self, seed: int) -> None:
        self.state = (seed * 0x9E3779B97F4A7C15) & _MASK
        self.spare: float | None = None

    def _uniform(self) -> float:
        """Uniform in (0, 1]."""
        self.state = (self.state + 0x9E3779B97F4A7C15) & _MASK
        z = self.state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK
        z ^= z >> 31
        return ((z >> 11) + 1) * (1.0 / 9007199254740992.0)

    def gauss(self) -> float:
        """A standard normal deviate (Box-Muller, the second one kept for the next call)."""
        if self.spare is not None:
            value, self.spare = self.spare, None
            return value
        radius = math.sqrt(-2.0 * math.log(self._uniform()))
        angle = 2.0 * math.pi * self._uniform()
        self.spare = radius * math.sin(angle)
        return radius * math.cos(angle)


def normals(state: int, spare: float | None, n: int) -> tuple[list[float], int, float | None]:
    """n deviates of `GaussianNoise.gauss` from (state, spare) and the state after them, in
    local variables: the same numbers, for the DAQ's hot path (three per sample)."""
    out: list[float] = []
    for _ in range(n):
        if spare is not None:
            out.append(spare)
            spare = None
            continue
        state = (state + 0x9E3779B97F4A7C15) & _MASK
        z = ((state ^ (state >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK
        z ^= z >> 31
        u1 = ((z >> 11) + 1) * (1.0 / 9007199254740992.0)
        state = (state + 0x9E3779B97F4A7C15) & _MASK
        z = ((state ^ (state >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK
        z ^= z >> 31
        u2 = ((z >> 11) + 1) * (1.0 / 9007199254740992.0)
        radius = math.sqrt(-2.0 * math.log(u1))
        angle = 2.0 * math.pi * u2
        spare = radius * math.sin(angle)
        out.append(radius * math.cos(angle))
    return out, state, spare
