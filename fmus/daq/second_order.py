"""Exact zero-order-hold discretisation of `y'' + 2 z w y' + w^2 y = w^2 u`.

For an input held over a step the update is exact for any step length, so results do not
depend on the communication step. The 2x2 matrix exponential is closed-form
(Cayley-Hamilton), covering under-, critically and over-damped cases.
"""

import math


def _expm2(a11: float, a12: float, a21: float, a22: float, t: float):
    s = 0.5 * (a11 + a22)
    q = a11 * a22 - a12 * a21 - s * s  # eigenvalues s +- sqrt(-q)
    es = math.exp(s * t)
    if q > 1e-12 * (s * s + 1.0):
        r = math.sqrt(q)
        c, k = math.cos(r * t), math.sin(r * t) / r
    elif q < -1e-12 * (s * s + 1.0):
        r = math.sqrt(-q)
        c, k = math.cosh(r * t), math.sinh(r * t) / r
    else:
        c, k = 1.0, t
    return (
        es * (c + k * (a11 - s)),
        es * k * a12,
        es * k * a21,
        es * (c + k * (a22 - s)),
    )


class SecondOrderLag:
    """Unit-gain second-order lag; state (y, dy/dt)."""

    def __init__(self, natural_frequency_hz: float, damping: float) -> None:
        self.w = 2.0 * math.pi * natural_frequency_hz
        self.zeta = damping
        self._cache: dict[float, tuple[float, float, float, float]] = {}

    def _matrices(self, h: float) -> tuple[float, float, float, float]:
        cached = self._cache.get(h)
        if cached is None:
            w, z = self.w, self.zeta
            cached = _expm2(0.0, 1.0, -w * w, -2.0 * z * w, h)
            if len(self._cache) < 64:
                self._cache[h] = cached
        return cached

    def advance(self, y: float, v: float, u: float, h: float) -> tuple[float, float]:
        p11, p12, p21, p22 = self._matrices(h)
        # the deviation from the equilibrium (u, 0) of the held input evolves as e' = A e
        e = y - u
        return u + p11 * e + p12 * v, p21 * e + p22 * v
