"""Seeded Gaussian noise from SplitMix64: a one-integer state (cheap to save and restore
with the FMU state) and the same sequence on every Python version and platform.

`GaussianNoise` defines the sequence one draw at a time. `DeviatePairs` gives the same
numbers for the DAQ's hot path, a block of Box-Muller pairs at a time: the block's
SplitMix64 outputs are computed as lanes of one large integer (each 64-bit lane in a 128-bit
slot, so no product reaches the next lane), a few integer operations for the whole block
instead of a dozen per draw, and the floating-point part is the same operations in the same
order as `GaussianNoise.gauss`.
"""

import math
import sys
from array import array
from operator import mul

_MASK = (1 << 64) - 1
_GAMMA = 0x9E3779B97F4A7C15  # SplitMix64's increment
_MIX1, _MIX2 = 0xBF58476D1CE4E5B9, 0x94D049BB133111EB
_UNIT = 1.0 / 9007199254740992.0  # 2**-53
_TWO_PI = 2.0 * math.pi


class GaussianNoise:
    def __init__(self, seed: int) -> None:
        self.state = (seed * _GAMMA) & _MASK
        self.spare: float | None = None

    def _uniform(self) -> float:
        """Uniform in (0, 1]."""
        self.state = (self.state + _GAMMA) & _MASK
        z = self.state
        z = ((z ^ (z >> 30)) * _MIX1) & _MASK
        z = ((z ^ (z >> 27)) * _MIX2) & _MASK
        z ^= z >> 31
        return ((z >> 11) + 1) * _UNIT

    def gauss(self) -> float:
        """A standard normal deviate (Box-Muller, the second one kept for the next call)."""
        if self.spare is not None:
            value, self.spare = self.spare, None
            return value
        radius = math.sqrt(-2.0 * math.log(self._uniform()))
        angle = 2.0 * math.pi * self._uniform()
        self.spare = radius * math.sin(angle)
        return radius * math.cos(angle)


PAIRS_PER_BLOCK = 128
_LANES = 2 * PAIRS_PER_BLOCK  # two uniforms per pair
_PAIR_STEP = (2 * _GAMMA) & _MASK  # the state's advance over one pair
_GAMMA_INVERSE = pow(_GAMMA, -1, 1 << 64)  # counts the draws between two states


def _lanes(values: list[int]) -> int:
    """One integer holding `values` in consecutive 128-bit slots, the first lowest."""
    return int.from_bytes(array("Q", [w for v in values for w in (v, 0)]).tobytes(), sys.byteorder)


_ONES = _lanes([1] * _LANES)
_COUNTS = _lanes(list(range(1, _LANES + 1)))
_LOW_WORDS = _ONES * _MASK  # the low 64 bits of every slot


def _block(state: int) -> tuple[list[float], list[float]]:
    """The cosine and sine deviates of the `PAIRS_PER_BLOCK` pairs drawn from `state`."""
    low = _LOW_WORDS
    z = (state * _ONES + _GAMMA * _COUNTS) & low  # each lane's state after its draw
    z = ((z ^ (z >> 30)) & low) * _MIX1 & low
    z = ((z ^ (z >> 27)) & low) * _MIX2 & low
    z = ((((z ^ (z >> 31)) & low) >> 11) & low) + _ONES
    words = array("Q", z.to_bytes(16 * _LANES, sys.byteorder))  # lane, 0, lane, 0, ...
    radii = list(
        map(math.sqrt, map((-2.0).__mul__, map(math.log, map(_UNIT.__mul__, words[0::4]))))
    )
    angles = list(map(_TWO_PI.__mul__, map(_UNIT.__mul__, words[2::4])))
    return list(map(mul, radii, map(math.cos, angles))), list(
        map(mul, radii, map(math.sin, angles))
    )


class DeviatePairs:
    """`pair(state)`: the two deviates `GaussianNoise.gauss` gives from `state` (with no
    spare) and the state after them. A memo of the pairs after one state: any state may be
    asked for (a rolled-back step asks for earlier ones), the answer is always the same."""

    def __init__(self) -> None:
        self._start = 0  # state the block was drawn from
        self._cosines: list[float] = []
        self._sines: list[float] = []
        self._index = PAIRS_PER_BLOCK  # of the next pair; at the end: draw a new block
        self._next = -1  # the state that pair is for (-1: none)

    def pair(self, state: int) -> tuple[float, float, int]:
        if state != self._next:
            self._seek(state)
        index = self._index
        if index == PAIRS_PER_BLOCK:
            self._start = state
            self._cosines, self._sines = _block(state)
            index = 0
        self._index = index + 1
        self._next = after = (state + _PAIR_STEP) & _MASK
        return self._cosines[index], self._sines[index], after

    def _seek(self, state: int) -> None:
        drawn = ((state - self._start) * _GAMMA_INVERSE) & _MASK  # uniforms since the start
        inside = self._cosines and drawn % 2 == 0 and drawn // 2 < PAIRS_PER_BLOCK
        self._index = drawn // 2 if inside else PAIRS_PER_BLOCK
        self._next = state
